//! A controller's configuration as the `[controller]` keys of a scenario file: what
//! `Controller.config` and `smesc.methods(defaults=True)` return.
//!
//! The values are read back from the configuration the scenario reader built
//! ([`ControllerTable::spec`]), so every default is the reader's own: a key left out shows the
//! value the method took for it. A table of these keys, given back to the reader, builds the
//! same controller.

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use smesc_core::{
    Goal, MonitoringModulation, PeriodRule, Restart, SignMemory, SwitchingLaw, SwitchingModulation,
};
use smesc_sim::methods::ControllerTable;
use smesc_sim::spec::{PeriodRuleKey, SignMemoryKey};
use smesc_sim::{ControllerSpec, KeyError, Method};
use toml::{Table, Value};

/// The keys that scale a sliding-mode method's time (ch. 4): read from the table as given, as
/// the configuration the reader builds holds only their product.
const SCALING: [&str; 2] = ["eta", "period_rule"];

/// The input bounds: held by the Python controller apart from the rest of its configuration
/// (`lower`, `upper`, `max_rate`), as bounds given in Python narrow them.
pub(crate) const BOUNDS: [&str; 3] = ["lower", "upper", "max_rate"];

/// `eta` when the table gives none: no scaling (the time scaling by 1 is the identity).
const UNSCALED: f64 = 1.0;

/// The keys and values `method`'s controller for `n` inputs at `dt_s` is built from with
/// `table`: the keys given and the defaults of the others, `method` first. Keys without a value
/// (an unsaturated reference's `ramp_limit`) are left out, and so are the input bounds.
pub(crate) fn resolved(
    table: &ControllerTable,
    method: Method,
    n: usize,
    dt_s: f64,
) -> Result<Table, KeyError> {
    let mut given = table.merged(method);
    let scaling: Vec<(&str, Option<Value>)> =
        SCALING.iter().map(|k| (*k, given.remove(*k))).collect();
    for k in BOUNDS {
        given.remove(k);
    }
    given.insert("method".into(), Value::String(method.name().into()));
    let unscaled = ControllerTable::from_table(given)?.spec(method, n, dt_s)?;
    let mut keys = Table::new();
    keys.insert("method".into(), Value::String(method.name().into()));
    keys.extend(spec_keys(&unscaled));
    if method.keys().contains(&"eta") {
        for (k, v) in scaling {
            let v = match (k, v) {
                ("eta", Some(Value::Integer(i))) => Value::Float(i as f64),
                (_, Some(v)) => v,
                ("eta", None) => Value::Float(UNSCALED),
                (_, None) => Value::String(period_rule_word(PeriodRule::default()).into()),
            };
            keys.insert(k.into(), v);
        }
    }
    Ok(keys)
}

/// Every key `method` reads, in the registry's order, with the value the scenario reader gives
/// it when the table leaves it out (for `n` inputs at `dt_s`), or `None` where it has none.
pub(crate) fn defaults(
    method: Method,
    n: usize,
    dt_s: f64,
) -> Result<Vec<(&'static str, Option<Value>)>, KeyError> {
    let mut table = Table::new();
    table.insert("method".into(), Value::String(method.name().into()));
    let resolved = resolved(&ControllerTable::from_table(table)?, method, n, dt_s)?;
    Ok(method
        .keys()
        .iter()
        .map(|k| (*k, resolved.get(*k).cloned()))
        .collect())
}

fn float(v: f64) -> Value {
    Value::Float(v)
}

fn floats(v: &[f64]) -> Value {
    Value::Array(v.iter().copied().map(float).collect())
}

fn goal_word(g: Goal) -> &'static str {
    match g {
        Goal::Max => "max",
        Goal::Min => "min",
    }
}

fn period_rule_word(r: PeriodRule) -> &'static str {
    PeriodRuleKey::ALL
        .iter()
        .find(|k| PeriodRule::from(**k) == r)
        .map_or("divide", |k| k.name())
}

fn sign_memory_word(s: SignMemory) -> &'static str {
    SignMemoryKey::ALL
        .iter()
        .find(|k| SignMemory::from(**k) == s)
        .map_or("shared", |k| k.name())
}

fn modulation_table(pairs: [(&str, f64); 2]) -> Value {
    Value::Table(
        pairs
            .iter()
            .map(|(k, v)| ((*k).into(), float(*v)))
            .collect(),
    )
}

/// The reference's keys of a sliding-mode method: `period`, `ramp`, and `ramp_start` and
/// `ramp_limit` when set.
fn reference(
    t: &mut Table,
    period_s: f64,
    ramp: f64,
    ramp_start: Option<f64>,
    ramp_limit: Option<f64>,
) {
    t.insert("period".into(), float(period_s));
    t.insert("ramp".into(), float(ramp));
    if let Some(s) = ramp_start {
        t.insert("ramp_start".into(), float(s));
    }
    if let Some(l) = ramp_limit {
        t.insert("ramp_limit".into(), float(l));
    }
}

fn monitoring_gain(t: &mut Table, m: MonitoringModulation) {
    match m {
        MonitoringModulation::Constant(rho) => {
            t.insert("rho".into(), float(rho));
        }
        MonitoringModulation::Bounded { lh, gamma } => {
            t.insert(
                "modulation".into(),
                modulation_table([("lh", lh), ("gamma", gamma)]),
            );
        }
    }
}

/// `lowpass`: its cut-off, or 0 for none (as a scenario file turns it off).
fn lowpass(w: Option<f64>) -> Value {
    float(w.unwrap_or(0.0))
}

/// The scenario keys of a configuration the reader built (without the time scaling, which the
/// caller adds).
fn spec_keys(spec: &ControllerSpec) -> Table {
    let mut t = Table::new();
    match spec {
        ControllerSpec::Monitoring(c) => {
            t.insert("goal".into(), Value::String(goal_word(c.goal).into()));
            reference(&mut t, c.period_s, c.ramp, c.ramp_start, c.ramp_limit);
            t.insert("lambda".into(), float(c.lambda));
            t.insert("mu".into(), float(c.mu));
            monitoring_gain(&mut t, c.modulation);
            t.insert("initial_sign".into(), float(c.initial_sign));
            t.insert(
                "restart".into(),
                Value::Boolean(c.restart == Restart::EveryDirection),
            );
            t.insert(
                "sign_memory".into(),
                Value::String(sign_memory_word(c.sign_memory).into()),
            );
        }
        ControllerSpec::Switching(c) => {
            t.insert("goal".into(), Value::String(goal_word(c.goal).into()));
            reference(&mut t, c.period_s, c.ramp, c.ramp_start, c.ramp_limit);
            if let SwitchingLaw::Integral { lambda } = c.law {
                t.insert("lambda".into(), float(lambda));
            }
            t.insert("epsilon".into(), float(c.epsilon));
            match c.modulation {
                SwitchingModulation::Constant(rho) => {
                    t.insert("rho".into(), float(rho));
                }
                SwitchingModulation::Bounded { lh, delta } => {
                    t.insert(
                        "modulation".into(),
                        modulation_table([("lh", lh), ("delta", delta)]),
                    );
                }
            }
        }
        ControllerSpec::Gradient(g) | ControllerSpec::GradientUnitVector(g) => {
            let c = &g.config;
            t.insert("goal".into(), Value::String(goal_word(c.goal).into()));
            t.insert("gain".into(), float(c.gain));
            t.insert("amplitudes".into(), floats(&g.amplitude));
            t.insert("frequencies".into(), floats(&g.frequency));
            t.insert("highpass".into(), float(c.highpass));
            t.insert("lowpass".into(), lowpass(c.lowpass));
        }
        ControllerSpec::Newton(g) | ControllerSpec::NewtonUnitVector(g) => {
            let c = &g.config;
            t.insert("goal".into(), Value::String(goal_word(c.goal).into()));
            t.insert("gain".into(), float(c.gain));
            t.insert("amplitudes".into(), floats(&g.amplitude));
            t.insert("frequencies".into(), floats(&g.frequency));
            t.insert("highpass".into(), float(c.highpass));
            t.insert("lowpass".into(), lowpass(c.gradient_lowpass));
            t.insert("hessian_lowpass".into(), float(c.hessian_lowpass));
            t.insert("riccati_rate".into(), float(c.riccati));
            t.insert("initial_gamma".into(), float(c.initial_gamma));
            t.insert("gamma_limit".into(), float(c.gamma_limit));
        }
        ControllerSpec::MonitoringObserver(c) => {
            t.insert("goal".into(), Value::String(goal_word(c.goal).into()));
            reference(&mut t, c.period_s, c.ramp, c.ramp_start, c.ramp_limit);
            t.insert("lambda".into(), float(c.lambda));
            t.insert("mu".into(), float(c.mu));
            monitoring_gain(&mut t, c.modulation);
            t.insert("initial_sign".into(), float(c.initial_sign));
            t.insert("observer_pole".into(), float(c.observer_pole));
            t.insert("observer_gain".into(), float(c.observer_gain));
        }
        ControllerSpec::BoundedEs(c) => {
            t.insert("goal".into(), Value::String(goal_word(c.goal).into()));
            t.insert("gain".into(), float(c.gain));
            t.insert("oscillation_size".into(), float(c.oscillation_size));
            t.insert("frequency_low".into(), float(c.frequency_low_rad_s));
            t.insert("frequency_high".into(), float(c.frequency_high_rad_s));
            t.insert("decay".into(), float(c.decay));
        }
    }
    t
}

/// A TOML value as Python: floats as `float`, integers as `int`, arrays as `list`, tables as
/// `dict`, dates as their TOML text.
pub(crate) fn to_py<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Float(f) => f.into_pyobject(py)?.into_any(),
        Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        Value::Boolean(b) => b.into_pyobject(py)?.to_owned().into_any(),
        Value::String(s) => s.into_pyobject(py)?.into_any(),
        Value::Datetime(d) => d.to_string().into_pyobject(py)?.into_any(),
        Value::Array(a) => {
            let list = PyList::empty(py);
            for item in a {
                list.append(to_py(py, item)?)?;
            }
            list.into_any()
        }
        Value::Table(t) => table_to_py(py, t)?.into_any(),
    })
}

/// A TOML table as a `dict`, in the table's order.
pub(crate) fn table_to_py<'py>(py: Python<'py>, t: &Table) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in t {
        d.set_item(k, to_py(py, v)?)?;
    }
    Ok(d)
}
