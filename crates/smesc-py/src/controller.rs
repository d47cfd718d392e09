//! `smesc.Controller`: any method of the registry, built from a `[controller]`-like table, with
//! the plant input and the rates owned by the object, the core's step (limited when bounds are
//! set), and snapshots of the whole state.
//!
//! A controller built from a table or a scenario is held to the table's own bounds (`lower`,
//! `upper`, `max_rate`, read by the scenario reader's [`ControllerTable::limits`]): bounds given
//! in Python, at construction or later, can only narrow them.

use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyTuple};
use smesc_core::{Controller as _, Fault, Goal, Limits, Slice, Step};
use smesc_sim::methods::{AnyController, ControllerTable};
use smesc_sim::{with_controller, ControllerSpec, InputLimits, Method};

use crate::convert::table_of;
use crate::errors::{config_error, key_error, snapshot_error};
use crate::keys;
use crate::scenario::load;

/// An extremum seeking controller of any method that smesc's method registry knows
/// (`smesc.methods()`), built from the keys of a scenario's ``[controller]`` table.
///
/// The controller owns the plant input ``x`` and the rates ``u``. Each ``step(y)`` takes one
/// measurement of the objective at the current ``x`` and returns the input to apply next. A
/// measurement that is ``None``, NaN or infinite holds the input (the step reports the fault).
///
/// ``Controller(method, x0, dt=1e-4, *, lower=None, upper=None, max_rate=None, **keys)``:
/// ``keys`` are the scenario file's ``[controller]`` keys (``mu=0.1``, ``rho=5.0``,
/// ``lambda_=1.0`` for the key ``lambda``, a Python keyword, ``modulation={"lh": 1.0,
/// "gamma": 0.5}``, per-method tables such as ``newton={"gain": 2.0}``); keys left out take
/// the method's defaults, exactly as in a scenario file (``config`` lists them all).
/// ``lower``, ``upper`` (a number for every input or one per input; ``-inf`` / ``inf`` leave a
/// side open) and ``max_rate`` (> 0, the largest ``|dx_i/dt|``) bound the inputs: every step
/// then keeps each input in its box and within its rate. A controller built from a table or a
/// scenario keeps that table's ``lower``, ``upper`` and ``max_rate``; bounds given in Python can
/// only narrow them.
#[pyclass(module = "smesc._smesc", name = "Controller")]
pub struct PyController {
    method: Method,
    spec: ControllerSpec,
    /// The `[controller]` keys it was built from, defaults filled in (`config`).
    keys: toml::Table,
    controller: AnyController,
    dt: f64,
    x0: Vec<f64>,
    x: Vec<f64>,
    u: Vec<f64>,
    k: u64,
    last: Option<Step>,
    /// The bounds in force: `table_bounds` narrowed by the ones given in Python.
    bounds: Option<InputLimits>,
    /// The bounds of the table or scenario it was built from, which no bound given in Python
    /// widens.
    table_bounds: Option<InputLimits>,
}

impl PyController {
    fn build(
        table: toml::Table,
        method: Option<&str>,
        x0: Vec<f64>,
        dt: f64,
        bounds: BoundArgs<'_, '_>,
    ) -> PyResult<Self> {
        let mut table = table;
        if let Some(m) = method {
            table.insert("method".into(), toml::Value::String(m.into()));
        }
        let read = ControllerTable::from_table(table).map_err(key_error)?;
        Self::from_read(&read, read.method(), x0, dt, bounds)
    }

    fn from_read(
        table: &ControllerTable,
        method: Method,
        x0: Vec<f64>,
        dt: f64,
        bounds: BoundArgs<'_, '_>,
    ) -> PyResult<Self> {
        check_x(&x0, None, "x0")?;
        if !(dt.is_finite() && dt > 0.0) {
            return Err(config_error(
                Some("dt"),
                format!("key `dt`: must be a finite time > 0 s, got {dt}"),
            ));
        }
        let spec = table.spec(method, x0.len(), dt).map_err(key_error)?;
        let table_bounds = table.limits(method, x0.len()).map_err(key_error)?;
        let keys = keys::resolved(table, method, x0.len(), dt).map_err(key_error)?;
        Self::from_spec(method, spec, keys, x0, dt, table_bounds, bounds)
    }

    fn from_spec(
        method: Method,
        spec: ControllerSpec,
        keys: toml::Table,
        x0: Vec<f64>,
        dt: f64,
        table_bounds: Option<InputLimits>,
        bounds: BoundArgs<'_, '_>,
    ) -> PyResult<Self> {
        let controller = spec.build().map_err(key_error)?;
        let n = x0.len();
        let bounds = narrow(table_bounds.as_ref(), bounds.read(n)?)?;
        Ok(Self {
            method,
            spec,
            keys,
            controller,
            dt,
            x: x0.clone(),
            x0,
            u: vec![0.0; n],
            k: 0,
            last: None,
            bounds,
            table_bounds,
        })
    }

    fn inputs(&self) -> usize {
        self.x0.len()
    }

    fn step_once(&mut self, y: f64) -> Step {
        let Self {
            controller,
            x,
            u,
            bounds,
            ..
        } = self;
        let step = match bounds {
            Some(b) => {
                let limits = b.limits();
                with_controller!(controller, c => c.step_limited(y, x, u, &limits))
            }
            None => with_controller!(controller, c => c.step(y, x, u)),
        };
        if !matches!(
            step.fault,
            Some(Fault::WrongLength { .. } | Fault::LimitsUnsupported)
        ) {
            self.k += 1;
        }
        self.last = Some(step);
        step
    }

    fn words(&self) -> usize {
        with_controller!(&self.controller, c => c.state_len())
    }

    fn set_bounds(&mut self, b: BoundArgs<'_, '_>) -> PyResult<()> {
        self.bounds = narrow(self.table_bounds.as_ref(), b.read(self.inputs())?)?;
        Ok(())
    }

    fn bound_args<'py>(&self, py: Python<'py>) -> PyResult<OwnedBoundArgs<'py>> {
        let Some(b) = &self.bounds else {
            return Ok(OwnedBoundArgs::default());
        };
        let arr = |v: &[f64]| PyArray1::from_slice(py, v).into_any();
        Ok(OwnedBoundArgs {
            lower: Some(arr(&b.lower)),
            upper: Some(arr(&b.upper)),
            max_rate: b.max_rate.as_deref().map(arr),
        })
    }
}

/// The `lower`, `upper`, `max_rate` arguments as given (None, a number or a sequence).
#[derive(Clone, Copy, Default)]
struct BoundArgs<'a, 'py> {
    lower: Option<&'a Bound<'py, PyAny>>,
    upper: Option<&'a Bound<'py, PyAny>>,
    max_rate: Option<&'a Bound<'py, PyAny>>,
}

#[derive(Default)]
struct OwnedBoundArgs<'py> {
    lower: Option<Bound<'py, PyAny>>,
    upper: Option<Bound<'py, PyAny>>,
    max_rate: Option<Bound<'py, PyAny>>,
}

impl<'py> OwnedBoundArgs<'py> {
    fn borrow(&self) -> BoundArgs<'_, 'py> {
        BoundArgs {
            lower: self.lower.as_ref(),
            upper: self.upper.as_ref(),
            max_rate: self.max_rate.as_ref(),
        }
    }
}

impl<'a, 'py> BoundArgs<'a, 'py> {
    /// Checked bounds for `n` inputs, or `None` when none is given. A side left out is open,
    /// a rate left out free.
    fn read(&self, n: usize) -> PyResult<Option<InputLimits>> {
        let given = |v: Option<&'a Bound<'py, PyAny>>| v.filter(|v| !v.is_none());
        let (lower, upper, rate) = (given(self.lower), given(self.upper), given(self.max_rate));
        if lower.is_none() && upper.is_none() && rate.is_none() {
            return Ok(None);
        }
        let bounds = InputLimits {
            lower: per_input(lower, "lower", n, f64::NEG_INFINITY)?,
            upper: per_input(upper, "upper", n, f64::INFINITY)?,
            max_rate: rate
                .map(|r| per_input(Some(r), "max_rate", n, f64::INFINITY))
                .transpose()?,
        };
        if let Err(e) = Limits::new(&bounds.lower, &bounds.upper, bounds.max_rate.as_deref()) {
            let key = match e {
                smesc_core::ConfigError::InvalidElement { name, .. }
                | smesc_core::ConfigError::LengthMismatch { name, .. } => name,
                _ => "lower",
            };
            return Err(config_error(Some(key), e.to_string()));
        }
        Ok(Some(bounds))
    }
}

/// The bounds `given` in Python within the table's own: each box the intersection of the two,
/// each rate the smaller. A side or rate that is not given is the table's.
fn narrow(
    table: Option<&InputLimits>,
    given: Option<InputLimits>,
) -> PyResult<Option<InputLimits>> {
    let (Some(table), Some(given)) = (table, given.as_ref()) else {
        return Ok(given.or_else(|| table.cloned()));
    };
    let mut out = table.intersect(&given.lower, &given.upper).map_err(|i| {
        let (lo, hi) = (table.lower[i], table.upper[i]);
        let (key, value, side, bound, at) = if given.upper[i] < lo {
            ("upper", given.upper[i], "below", "lower", lo)
        } else {
            ("lower", given.lower[i], "above", "upper", hi)
        };
        config_error(
            Some(key),
            format!(
                "`{key}` for input {} = {value} is {side} the table's `controller.{bound}` = \
                 {at}: bounds given here can only narrow the table's [{lo}, {hi}] (to widen \
                 it, change the table, or the scenario with an override)",
                i + 1,
            ),
        )
    })?;
    out.max_rate = match (&table.max_rate, &given.max_rate) {
        (Some(a), Some(b)) => Some(a.iter().zip(b).map(|(a, b)| a.min(*b)).collect()),
        (a, b) => a.clone().or_else(|| b.clone()),
    };
    Ok(Some(out))
}

/// One number for every input, or one per input.
fn per_input(v: Option<&Bound<'_, PyAny>>, key: &str, n: usize, open: f64) -> PyResult<Vec<f64>> {
    let Some(v) = v else {
        return Ok(vec![open; n]);
    };
    if let Ok(x) = v.extract::<f64>() {
        return Ok(vec![x; n]);
    }
    let values: Vec<f64> = v.extract().map_err(|_| {
        config_error(
            Some(key),
            format!("`{key}` must be a number or a sequence of {n} numbers"),
        )
    })?;
    if values.len() != n {
        return Err(config_error(
            Some(key),
            format!(
                "`{key}` has {} elements; give one per input ({n}) or a single number",
                values.len()
            ),
        ));
    }
    Ok(values)
}

/// Inputs: `n` finite numbers (`n` given, or any `n >= 1`).
fn check_x(x: &[f64], n: Option<usize>, name: &str) -> PyResult<()> {
    match n {
        Some(n) if x.len() != n => {
            return Err(PyValueError::new_err(format!(
                "`{name}` has {} elements, the controller has n = {n} inputs",
                x.len()
            )))
        }
        None if x.is_empty() => {
            return Err(config_error(
                Some(name),
                format!("`{name}` must hold at least one input"),
            ))
        }
        _ => {}
    }
    if let Some(i) = x.iter().position(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "`{name}[{i}]` = {} is not finite",
            x[i]
        )));
    }
    Ok(())
}

fn goal_name(g: Goal) -> &'static str {
    match g {
        Goal::Max => "max",
        Goal::Min => "min",
    }
}

/// FNV-1a over 64-bit words, byte by byte (little-endian): the checksum of the binding's part
/// of a snapshot, the same function the core seals its words with.
fn fnv1a(words: &[u64]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for w in words {
        for b in w.to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

#[pymethods]
impl PyController {
    #[new]
    #[pyo3(signature = (method, x0, dt = 1e-4, *, lower = None, upper = None, max_rate = None, **keys))]
    fn new(
        method: &str,
        x0: Vec<f64>,
        dt: f64,
        lower: Option<&Bound<'_, PyAny>>,
        upper: Option<&Bound<'_, PyAny>>,
        max_rate: Option<&Bound<'_, PyAny>>,
        keys: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let mut table = match keys {
            Some(k) => table_of(k.as_any(), "controller", 0)?,
            None => toml::Table::new(),
        };
        // `lambda` is a Python keyword: `lambda_=` names the same key.
        if let Some(v) = table.remove("lambda_") {
            if table.contains_key("lambda") {
                return Err(config_error(
                    Some("controller.lambda"),
                    "`lambda_=` and `lambda` name the same key; give it once".into(),
                ));
            }
            table.insert("lambda".into(), v);
        }
        if table.contains_key("method") {
            return Err(config_error(
                Some("controller.method"),
                "the method is the first argument; do not pass `method=` again".into(),
            ));
        }
        Self::build(
            table,
            Some(method),
            x0,
            dt,
            BoundArgs {
                lower,
                upper,
                max_rate,
            },
        )
    }

    /// Builds a controller from a ``[controller]`` table given as a mapping, as a scenario file
    /// holds it: ``{"method": "monitoring", "mu": 0.1, "periodic-switching": {...}}``.
    /// ``method`` runs another method than the table names, with that method's keys from the
    /// table (as ``smesc compare`` does). The table's ``lower``, ``upper`` and ``max_rate``
    /// bound the inputs; the arguments of the same names can only narrow them.
    #[classmethod]
    #[pyo3(signature = (table, x0, dt = 1e-4, *, method = None, lower = None, upper = None, max_rate = None))]
    #[allow(clippy::too_many_arguments)]
    fn from_table(
        _cls: &Bound<'_, pyo3::types::PyType>,
        table: &Bound<'_, PyAny>,
        x0: Vec<f64>,
        dt: f64,
        method: Option<&str>,
        lower: Option<&Bound<'_, PyAny>>,
        upper: Option<&Bound<'_, PyAny>>,
        max_rate: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let table = table_of(table, "controller", 0)?;
        Self::build(
            table,
            method,
            x0,
            dt,
            BoundArgs {
                lower,
                upper,
                max_rate,
            },
        )
    }

    /// Builds the controller of a scenario (a path, or TOML text when the string holds a
    /// newline), with ``overrides`` applied as ``smesc run --set`` would: its ``x0`` is the
    /// plant's ``x0``, its ``dt`` the scenario's. ``method`` runs another method than the file
    /// selects. The scenario's ``controller.lower``, ``upper`` and ``max_rate`` bound the
    /// inputs, as in ``smesc run``; the arguments of the same names can only narrow them.
    #[classmethod]
    #[pyo3(signature = (scenario, overrides = None, *, method = None, lower = None, upper = None, max_rate = None))]
    #[allow(clippy::too_many_arguments)]
    fn from_scenario(
        _cls: &Bound<'_, pyo3::types::PyType>,
        scenario: &Bound<'_, PyAny>,
        overrides: Option<&Bound<'_, PyAny>>,
        method: Option<&str>,
        lower: Option<&Bound<'_, PyAny>>,
        upper: Option<&Bound<'_, PyAny>>,
        max_rate: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let s = load(scenario, overrides)?;
        let method = match method {
            Some(m) => Method::parse(m).map_err(|e| config_error(Some("method"), e))?,
            None => s.method,
        };
        let spec = s
            .controller_spec(method)
            .map_err(crate::errors::scenario_error)?;
        let table_bounds = s
            .input_limits(method)
            .map_err(crate::errors::scenario_error)?;
        let keys = keys::resolved(&s.controller, method, s.plant.x0.len(), s.dt_s)
            .map_err(|e| crate::errors::scenario_error(e.in_file(&s.file)))?;
        Self::from_spec(
            method,
            spec,
            keys,
            s.plant.x0.clone(),
            s.dt_s,
            table_bounds,
            BoundArgs {
                lower,
                upper,
                max_rate,
            },
        )
    }

    /// Takes one measurement ``y`` of the objective at the current input and returns the input
    /// to apply next (a new array). ``None``, NaN and infinities hold the input.
    #[pyo3(signature = (y, /))]
    fn step<'py>(&mut self, py: Python<'py>, y: Option<f64>) -> Bound<'py, PyArray1<f64>> {
        self.step_once(y.unwrap_or(f64::NAN));
        PyArray1::from_slice(py, &self.x)
    }

    /// Takes one measurement, as ``step``, and returns the step's report instead of the input.
    #[pyo3(signature = (y, /))]
    fn step_report(&mut self, y: Option<f64>) -> PyStep {
        PyStep(self.step_once(y.unwrap_or(f64::NAN)))
    }

    /// The method's name, as in scenario files.
    #[getter]
    fn method(&self) -> &'static str {
        self.method.name()
    }

    /// Number of inputs.
    #[getter]
    fn n(&self) -> usize {
        self.inputs()
    }

    /// Sample period (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.dt
    }

    /// ``"max"`` or ``"min"``.
    #[getter]
    fn goal(&self) -> &'static str {
        goal_name(self.spec.goal())
    }

    /// Name of the controller's own signal (``Step.signal``, the trace column): ``phi``,
    /// ``sigma`` or ``grad_norm``.
    #[getter]
    fn signal_name(&self) -> &'static str {
        self.method.signal_name()
    }

    /// Steps taken since construction or ``reset()`` (a restored snapshot brings its own).
    #[getter]
    fn k(&self) -> u64 {
        self.k
    }

    /// Time of the next measurement, ``k * dt`` (s).
    #[getter]
    fn t(&self) -> f64 {
        self.k as f64 * self.dt
    }

    /// The plant input now: what the last step asked for, or ``x0`` (a new array). Setting it
    /// moves the input the next step starts from (for example to the plant's actual inputs).
    #[getter]
    fn x<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.x)
    }

    #[setter(x)]
    fn set_x(&mut self, x: Vec<f64>) -> PyResult<()> {
        check_x(&x, Some(self.inputs()), "x")?;
        self.x = x;
        Ok(())
    }

    /// The input the controller started from.
    #[getter]
    fn x0<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.x0)
    }

    /// The rates ``u`` of the last step (zero before the first).
    #[getter]
    fn u<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.u)
    }

    /// The last step's report, or ``None`` before the first step.
    #[getter]
    fn last(&self) -> Option<PyStep> {
        self.last.map(PyStep)
    }

    /// Lower bounds of the inputs, or ``None`` without bounds. Set to a number, a sequence or
    /// ``None`` (the other limits stay). A controller built from a table or scenario stays
    /// within that table's bounds: a wider value is narrowed to them, ``None`` returns to them.
    #[getter]
    fn lower<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.bounds
            .as_ref()
            .map(|b| PyArray1::from_slice(py, &b.lower))
    }

    #[setter(lower)]
    fn set_lower(&mut self, py: Python<'_>, v: Option<Bound<'_, PyAny>>) -> PyResult<()> {
        let mut o = self.bound_args(py)?;
        o.lower = v;
        let b = o.borrow();
        self.set_bounds(b)
    }

    /// Upper bounds of the inputs, or ``None`` without bounds.
    #[getter]
    fn upper<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.bounds
            .as_ref()
            .map(|b| PyArray1::from_slice(py, &b.upper))
    }

    #[setter(upper)]
    fn set_upper(&mut self, py: Python<'_>, v: Option<Bound<'_, PyAny>>) -> PyResult<()> {
        let mut o = self.bound_args(py)?;
        o.upper = v;
        let b = o.borrow();
        self.set_bounds(b)
    }

    /// Rate limits ``max |dx_i/dt|`` of the inputs, or ``None`` without.
    #[getter]
    fn max_rate<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.bounds
            .as_ref()
            .and_then(|b| b.max_rate.as_deref())
            .map(|r| PyArray1::from_slice(py, r))
    }

    #[setter(max_rate)]
    fn set_max_rate(&mut self, py: Python<'_>, v: Option<Bound<'_, PyAny>>) -> PyResult<()> {
        let mut o = self.bound_args(py)?;
        o.max_rate = v;
        let b = o.borrow();
        self.set_bounds(b)
    }

    /// Replaces all three limits at once (each ``None``, a number or one per input); with all
    /// ``None`` the inputs are unbounded, or held to the bounds of the table or scenario the
    /// controller was built from.
    #[pyo3(signature = (lower = None, upper = None, max_rate = None))]
    fn set_limits(
        &mut self,
        lower: Option<&Bound<'_, PyAny>>,
        upper: Option<&Bound<'_, PyAny>>,
        max_rate: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        self.set_bounds(BoundArgs {
            lower,
            upper,
            max_rate,
        })
    }

    /// Number of 64-bit words of the core's state snapshot.
    #[getter]
    fn state_len(&self) -> usize {
        self.words()
    }

    /// The controller's whole state as bytes: the core's snapshot words (its ``save_state``:
    /// tag, ``n``, configuration fingerprint, state, checksum), then the steps taken ``k``,
    /// the input ``x``, the rates ``u`` and a checksum of those, every word a little-endian
    /// ``u64`` (floats by their bits). ``restore`` on a controller of the same method, ``n``
    /// and keys continues exactly as this one would, bit for bit.
    fn snapshot<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let len = self.words();
        let mut words = vec![0u64; len + 2 * self.inputs() + 2];
        let written = with_controller!(&self.controller, c => c.save_state(&mut words[..len]))
            .map_err(snapshot_error)?;
        debug_assert_eq!(written, len);
        let mut i = len;
        words[i] = self.k;
        i += 1;
        for &v in self.x.iter().chain(&self.u) {
            words[i] = v.to_bits();
            i += 1;
        }
        words[i] = fnv1a(&words[len..i]);
        let bytes: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
        Ok(PyBytes::new(py, &bytes))
    }

    /// Restores a snapshot taken by ``snapshot()`` of a controller of the same method, ``n``
    /// and configuration. Nothing changes when it is refused (``SnapshotError``, naming the
    /// first check that failed).
    fn restore(&mut self, data: &[u8]) -> PyResult<()> {
        let (len, n) = (self.words(), self.inputs());
        let want = 8 * (len + 2 * n + 2);
        if data.len() != want {
            return Err(snapshot_error(format!(
                "the snapshot has {} bytes; a snapshot of this controller ({}, n = {n}) has {want}",
                data.len(),
                self.method
            )));
        }
        let words: Vec<u64> = data
            .chunks_exact(8)
            .map(|c| u64::from_le_bytes(c.try_into().expect("chunks of 8")))
            .collect();
        let tail = &words[len..];
        if fnv1a(&tail[..tail.len() - 1]) != tail[tail.len() - 1] {
            return Err(snapshot_error(
                "the checksum of the inputs and rates does not match: damaged".to_string(),
            ));
        }
        let k = tail[0];
        let x: Vec<f64> = tail[1..=n].iter().map(|&w| f64::from_bits(w)).collect();
        let u: Vec<f64> = tail[n + 1..=2 * n]
            .iter()
            .map(|&w| f64::from_bits(w))
            .collect();
        if x.iter().chain(&u).any(|v| !v.is_finite()) {
            return Err(snapshot_error(
                "the snapshot's inputs or rates are not finite".to_string(),
            ));
        }
        let controller = &mut self.controller;
        with_controller!(controller, c => c.restore_state(&words[..len]))
            .map_err(snapshot_error)?;
        self.k = k;
        self.x = x;
        self.u = u;
        self.last = None;
        Ok(())
    }

    /// Returns the controller to its state before the first step, at ``x0`` (bounds stay).
    fn reset(&mut self) {
        let controller = &mut self.controller;
        with_controller!(controller, c => c.reset());
        self.x.clone_from(&self.x0);
        self.u.iter_mut().for_each(|v| *v = 0.0);
        self.k = 0;
        self.last = None;
    }

    /// The ``[controller]`` keys the controller was built from, every default filled in, as a
    /// new dict: ``{"method": "monitoring", "goal": "max", "period": 1.0, ...}`` (floats as
    /// floats, lists as lists, nested tables as dicts; keys without a value, such as an unset
    /// ``ramp_limit``, are left out). The input bounds in force are ``lower``, ``upper`` and
    /// ``max_rate``, one value per input, each left out when open on every input.
    /// ``Controller.from_table(c.config, c.x0, c.dt)`` builds the same controller, bounds
    /// included.
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let bound = |k: &str| -> Option<&[f64]> {
            let b = self.bounds.as_ref()?;
            let v = match k {
                "lower" => &b.lower,
                "upper" => &b.upper,
                _ => b.max_rate.as_ref()?,
            };
            v.iter().any(|v| v.is_finite()).then_some(v.as_slice())
        };
        for k in std::iter::once("method").chain(self.method.keys().iter().copied()) {
            if keys::BOUNDS.contains(&k) {
                if let Some(v) = bound(k) {
                    d.set_item(k, v.to_vec())?;
                }
            } else if let Some(v) = self.keys.get(k) {
                d.set_item(k, keys::to_py(py, v)?)?;
            }
        }
        Ok(d)
    }

    /// Pickling (and ``copy.deepcopy``): the controller is rebuilt from its keys, ``x0``,
    /// ``dt`` and the bounds of its table, narrowed to the bounds in force, then restored from
    /// its snapshot; the last step's report comes along. The copy continues exactly as the
    /// original would, bit for bit.
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyTuple>,))> {
        let py = slf.py();
        let this = slf.borrow();
        let mut table = this.keys.clone();
        if let Some(b) = &this.table_bounds {
            let list = |v: &[f64]| toml::Value::Array(v.iter().map(|&x| x.into()).collect());
            table.insert("lower".into(), list(&b.lower));
            table.insert("upper".into(), list(&b.upper));
            if let Some(r) = &b.max_rate {
                table.insert("max_rate".into(), list(r));
            }
        }
        let table = toml::to_string(&table).map_err(|e| {
            PyValueError::new_err(format!("the controller's keys do not serialize: {e}"))
        })?;
        let bounds = this.bound_args(py)?;
        let state = PyTuple::new(
            py,
            [
                PICKLE_VERSION.into_pyobject(py)?.into_any(),
                table.into_pyobject(py)?.into_any(),
                this.x0.clone().into_pyobject(py)?.into_any(),
                this.dt.into_pyobject(py)?.into_any(),
                bounds.lower.unwrap_or_else(|| py.None().into_bound(py)),
                bounds.upper.unwrap_or_else(|| py.None().into_bound(py)),
                bounds.max_rate.unwrap_or_else(|| py.None().into_bound(py)),
                this.snapshot(py)?.into_any(),
                match this.last {
                    Some(step) => step_state(py, &step)?.into_any(),
                    None => py.None().into_bound(py),
                },
            ],
        )?;
        Ok((slf.get_type().getattr("_from_pickle")?, (state,)))
    }

    /// The controller a pickle holds (what ``__reduce__`` wrote).
    #[classmethod]
    #[pyo3(name = "_from_pickle")]
    fn from_pickle(
        _cls: &Bound<'_, pyo3::types::PyType>,
        state: &Bound<'_, PyTuple>,
    ) -> PyResult<Self> {
        #[allow(clippy::type_complexity)]
        let (version, table, x0, dt, lower, upper, max_rate, snapshot, last): (
            u32,
            String,
            Vec<f64>,
            f64,
            Bound<'_, PyAny>,
            Bound<'_, PyAny>,
            Bound<'_, PyAny>,
            Vec<u8>,
            Bound<'_, PyAny>,
        ) = state
            .extract()
            .map_err(|e| PyValueError::new_err(format!("not a pickled smesc.Controller: {e}")))?;
        if version != PICKLE_VERSION {
            return Err(PyValueError::new_err(format!(
                "a pickled smesc.Controller of format {version}; this smesc reads format \
                 {PICKLE_VERSION}"
            )));
        }
        let table: toml::Table = toml::from_str(&table).map_err(|e| {
            PyValueError::new_err(format!("a pickled smesc.Controller's keys: {e}"))
        })?;
        let bounds = BoundArgs {
            lower: Some(&lower),
            upper: Some(&upper),
            max_rate: Some(&max_rate),
        };
        let mut c = Self::build(table, None, x0, dt, bounds)?;
        c.restore(&snapshot)?;
        c.last = if last.is_none() {
            None
        } else {
            Some(step_from_state(&last)?)
        };
        Ok(c)
    }

    fn __repr__(&self) -> String {
        format!(
            "Controller(method='{}', n={}, dt={}, k={}, x={:?}{})",
            self.method.name(),
            self.inputs(),
            self.dt,
            self.k,
            self.x,
            if self.bounds.is_some() {
                ", bounded"
            } else {
                ""
            }
        )
    }
}

/// What one controller step did (the core's ``Step``), in the user's sense of the objective.
#[pyclass(module = "smesc._smesc", name = "Step", frozen)]
#[derive(Clone, Copy)]
pub struct PyStep(Step);

fn fault_kind(f: &Fault) -> &'static str {
    match f {
        Fault::NonFiniteMeasurement => "non-finite-measurement",
        Fault::BandSkipped { .. } => "band-skipped",
        Fault::RiccatiGuard { .. } => "riccati-guard",
        Fault::WrongLength { .. } => "wrong-length",
        Fault::LimitsUnsupported => "limits-unsupported",
        _ => "other",
    }
}

/// The format of a pickled controller's state (`PyController::__reduce__`).
const PICKLE_VERSION: u32 = 1;

/// A step's report as a tuple of plain values, for pickles: its fields in order, the fault as
/// `None` or `(kind, ...)` with the fault's own values.
fn step_state<'py>(py: Python<'py>, s: &Step) -> PyResult<Bound<'py, PyTuple>> {
    let fault = match s.fault {
        None => py.None().into_bound(py),
        Some(f) => {
            let kind = fault_kind(&f);
            match f {
                Fault::BandSkipped { jump: v } | Fault::RiccatiGuard { norm: v } => {
                    (kind, v).into_pyobject(py)?.into_any()
                }
                Fault::WrongLength { slice, expected } => {
                    (kind, slice.name(), expected).into_pyobject(py)?.into_any()
                }
                _ => (kind,).into_pyobject(py)?.into_any(),
            }
        }
    };
    (
        s.t_s,
        s.reference,
        s.e,
        s.signal,
        s.direction,
        s.u,
        s.sign,
        s.rho,
        s.switched,
        s.direction_changed,
        fault,
    )
        .into_pyobject(py)
}

/// The report [`step_state`] wrote.
fn step_from_state(state: &Bound<'_, PyAny>) -> PyResult<Step> {
    let bad = |what: &str| PyValueError::new_err(format!("not a pickled smesc.Step: {what}"));
    #[allow(clippy::type_complexity)]
    let (t_s, reference, e, signal, direction, u, sign, rho, switched, direction_changed, fault): (
        f64,
        f64,
        f64,
        f64,
        usize,
        f64,
        f64,
        f64,
        bool,
        bool,
        Bound<'_, PyAny>,
    ) = state.extract().map_err(|e: PyErr| bad(&e.to_string()))?;
    let fault = if fault.is_none() {
        None
    } else {
        let kind: String = fault.get_item(0)?.extract()?;
        let value = |i: usize| -> PyResult<f64> { fault.get_item(i)?.extract() };
        Some(match kind.as_str() {
            "non-finite-measurement" => Fault::NonFiniteMeasurement,
            "band-skipped" => Fault::BandSkipped { jump: value(1)? },
            "riccati-guard" => Fault::RiccatiGuard { norm: value(1)? },
            "wrong-length" => {
                let slice: String = fault.get_item(1)?.extract()?;
                let slice = [Slice::Theta, Slice::U, Slice::Limits]
                    .into_iter()
                    .find(|s| s.name() == slice)
                    .ok_or_else(|| bad(&format!("slice `{slice}`")))?;
                Fault::WrongLength {
                    slice,
                    expected: fault.get_item(2)?.extract()?,
                }
            }
            "limits-unsupported" => Fault::LimitsUnsupported,
            other => return Err(bad(&format!("fault `{other}`"))),
        })
    };
    Ok(Step {
        t_s,
        reference,
        e,
        signal,
        direction,
        u,
        sign,
        rho,
        switched,
        direction_changed,
        fault,
    })
}

#[pymethods]
impl PyStep {
    /// Pickling: the report's fields, the fault's kind and values.
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyTuple>,))> {
        let state = step_state(slf.py(), &slf.get().0)?;
        Ok((slf.get_type().getattr("_from_pickle")?, (state,)))
    }

    /// The report a pickle holds.
    #[classmethod]
    #[pyo3(name = "_from_pickle")]
    fn from_pickle(
        _cls: &Bound<'_, pyo3::types::PyType>,
        state: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        step_from_state(state).map(PyStep)
    }

    /// Two reports are equal when every field is, to the bit (NaN equals NaN here).
    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<PyStep>()
            .is_ok_and(|o| step_key(&self.0) == step_key(&o.get().0))
    }

    fn __hash__(&self) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        step_key(&self.0).hash(&mut h);
        h.finish()
    }

    /// Time of the measurement this step used, ``k * dt`` (s).
    #[getter]
    fn t(&self) -> f64 {
        self.0.t_s
    }
    /// The reference the output is made to track (``r`` in ch. 2, ``y_m`` in ch. 3); for the
    /// dither baselines the slow part of ``y``.
    #[getter]
    fn reference(&self) -> f64 {
        self.0.reference
    }
    /// Tracking error ``e = y - reference``.
    #[getter]
    fn e(&self) -> f64 {
        self.0.e
    }
    /// The controller's own signal: ``phi`` (monitoring), ``sigma`` (switching laws) or the
    /// norm of the gradient estimate (dither baselines).
    #[getter]
    fn signal(&self) -> f64 {
        self.0.signal
    }
    /// Active search direction, 0-based (the trace's ``direction`` column is 1-based).
    #[getter]
    fn direction(&self) -> usize {
        self.0.direction
    }
    /// The rate applied along the active direction.
    #[getter]
    fn u(&self) -> f64 {
        self.0.u
    }
    /// The sign multiplying the modulation (the control-direction estimate, or
    /// ``sgn(sin(pi sigma / eps))``).
    #[getter]
    fn sign(&self) -> f64 {
        self.0.sign
    }
    /// The modulation gain used at this step.
    #[getter]
    fn rho(&self) -> f64 {
        self.0.rho
    }
    /// Whether ``sign`` changed at this step.
    #[getter]
    fn switched(&self) -> bool {
        self.0.switched
    }
    /// Whether this step began a new search direction.
    #[getter]
    fn direction_changed(&self) -> bool {
        self.0.direction_changed
    }
    /// The fault in words, or ``None``.
    #[getter]
    fn fault(&self) -> Option<String> {
        self.0.fault.map(|f| f.to_string())
    }
    /// The fault's kind (``"non-finite-measurement"``, ``"band-skipped"``,
    /// ``"riccati-guard"``, ...), or ``None``.
    #[getter]
    fn fault_kind(&self) -> Option<&'static str> {
        self.0.fault.as_ref().map(fault_kind)
    }

    /// The report as a plain dict.
    fn as_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let s = &self.0;
        d.set_item("t", s.t_s)?;
        d.set_item("reference", s.reference)?;
        d.set_item("e", s.e)?;
        d.set_item("signal", s.signal)?;
        d.set_item("direction", s.direction)?;
        d.set_item("u", s.u)?;
        d.set_item("sign", s.sign)?;
        d.set_item("rho", s.rho)?;
        d.set_item("switched", s.switched)?;
        d.set_item("direction_changed", s.direction_changed)?;
        d.set_item("fault", self.fault())?;
        d.set_item("fault_kind", self.fault_kind())?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let s = &self.0;
        format!(
            "Step(t={}, reference={}, e={}, signal={}, direction={}, u={}, sign={}, rho={}, \
             switched={}, direction_changed={}, fault={:?})",
            s.t_s,
            s.reference,
            s.e,
            s.signal,
            s.direction,
            s.u,
            s.sign,
            s.rho,
            if s.switched { "True" } else { "False" },
            if s.direction_changed { "True" } else { "False" },
            self.fault_kind()
        )
    }
}

/// A report's fields to the bit (so NaN equals NaN), for equality and hashing.
type StepKey = (
    [u64; 7],
    usize,
    bool,
    bool,
    Option<(&'static str, u64, &'static str, usize)>,
);

fn step_key(s: &Step) -> StepKey {
    let fault = s.fault.map(|f| {
        let kind = fault_kind(&f);
        match f {
            Fault::BandSkipped { jump: v } | Fault::RiccatiGuard { norm: v } => {
                (kind, v.to_bits(), "", 0)
            }
            Fault::WrongLength { slice, expected } => (kind, 0, slice.name(), expected),
            _ => (kind, 0, "", 0),
        }
    });
    (
        [s.t_s, s.reference, s.e, s.signal, s.u, s.sign, s.rho].map(f64::to_bits),
        s.direction,
        s.switched,
        s.direction_changed,
        fault,
    )
}

/// `(key, default)` pairs, `None` for a key without a default value.
type Defaults<'py> = Vec<(&'static str, Option<Bound<'py, PyAny>>)>;

/// The keys of ``method`` with the value each takes when a ``[controller]`` table leaves it out,
/// for ``n`` inputs sampled every ``dt`` s, in the registry's order: ``[(key, default), ...]``,
/// ``None`` for a key without a default value (an unset ``ramp_limit``, the bounds).
#[pyfunction]
#[pyo3(signature = (method, n = 2, dt = 1e-4))]
pub fn defaults<'py>(py: Python<'py>, method: &str, n: usize, dt: f64) -> PyResult<Defaults<'py>> {
    let m = Method::parse(method).map_err(|e| config_error(Some("controller.method"), e))?;
    if n == 0 {
        return Err(config_error(
            Some("n"),
            "`n` is the number of inputs, at least 1".into(),
        ));
    }
    if !(dt.is_finite() && dt > 0.0) {
        return Err(config_error(
            Some("dt"),
            format!("key `dt`: must be a finite time > 0 s, got {dt}"),
        ));
    }
    keys::defaults(m, n, dt)
        .map_err(key_error)?
        .into_iter()
        .map(|(k, v)| Ok((k, v.map(|v| keys::to_py(py, &v)).transpose()?)))
        .collect()
}

/// The methods the registry knows, each with its trace signal and its keys:
/// ``[(name, signal, [keys...]), ...]``.
#[pyfunction]
pub fn methods() -> Vec<(&'static str, &'static str, Vec<&'static str>)> {
    Method::ALL
        .iter()
        .map(|m| (m.name(), m.signal_name(), m.keys().to_vec()))
        .collect()
}
