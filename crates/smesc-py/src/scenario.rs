//! Scenarios from Python (a path or TOML text, with overrides) and `run`: the simulator's own
//! run, its summary as `summary.json` has it and its trace as the columns of `trace.csv`.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use numpy::PyArray1;
use pyo3::exceptions::{PyOSError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyList, PyString, PyTuple};
use smesc_sim::overrides::parse_assignment;
use smesc_sim::{
    FolderError, Method, RunOptions, RunOutput, Scenario, ScenarioError, Trace, TraceFormat,
};

use crate::convert::to_toml;
use crate::errors::{config_error, scenario_error};

/// Reads a scenario: a `str` holding a newline is TOML text, any other `str` or an
/// `os.PathLike` is a file. `overrides` is a mapping of dotted keys to values
/// (`{"controller.mu": 0.2}`), or a sequence of `"KEY=VALUE"` strings as `--set` takes, or of
/// `(key, value)` pairs.
pub(crate) fn load(
    source: &Bound<'_, PyAny>,
    overrides: Option<&Bound<'_, PyAny>>,
) -> PyResult<Scenario> {
    let scenario = if let Ok(s) = source.cast::<PyString>() {
        let text: String = s.extract()?;
        if text.contains('\n') {
            Scenario::from_toml(&text, "<scenario>")
        } else {
            Scenario::from_file(std::path::Path::new(&text))
        }
    } else {
        let path: std::path::PathBuf = source.extract().map_err(|_| {
            PyTypeError::new_err("the scenario is a path (str or os.PathLike) or TOML text")
        })?;
        Scenario::from_file(&path)
    }
    .map_err(scenario_error)?;
    let sets = match overrides {
        None => return Ok(scenario),
        Some(o) if o.is_none() => return Ok(scenario),
        Some(o) => assignments(o)?,
    };
    if sets.is_empty() {
        return Ok(scenario);
    }
    scenario.with_overrides(&sets).map_err(scenario_error)
}

fn assignments(o: &Bound<'_, PyAny>) -> PyResult<Vec<(String, toml::Value)>> {
    let mut sets = Vec::new();
    if o.hasattr("items")? && !o.is_instance_of::<PyString>() {
        for item in o.call_method0("items")?.try_iter()? {
            let (k, v): (String, Bound<'_, PyAny>) = item?.extract()?;
            let value = to_toml(&v, &k)?;
            sets.push((k, value));
        }
        return Ok(sets);
    }
    if o.is_instance_of::<PyString>() {
        return Err(PyTypeError::new_err(
            "overrides: give a dict {\"controller.mu\": 0.2} or a list of \"KEY=VALUE\" strings",
        ));
    }
    for item in o.try_iter()? {
        let item = item?;
        if let Ok(s) = item.cast::<PyString>() {
            let (k, v) = parse_assignment(&s.extract::<String>()?)
                .map_err(|m| config_error(None, format!("overrides: {m}")))?;
            sets.push((k, v));
        } else if item.is_instance_of::<PyTuple>() || item.is_instance_of::<PyList>() {
            let (k, v): (String, Bound<'_, PyAny>) = item.extract()?;
            let value = to_toml(&v, &k)?;
            sets.push((k, value));
        } else {
            return Err(PyTypeError::new_err(format!(
                "overrides: {} is neither \"KEY=VALUE\" nor a (key, value) pair",
                item.repr()?
            )));
        }
    }
    Ok(sets)
}

/// The trace's columns in the order and with the names of `trace.csv`, the end state as the
/// last row (NaN reference, error, rates and signal; direction 0), as `Trace::write_csv` writes
/// them.
fn columns<'py>(py: Python<'py>, trace: &Trace) -> Vec<(String, Bound<'py, PyAny>)> {
    let end = trace.end.as_ref();
    let nan = f64::NAN;
    let col = |values: &[f64], last: Option<f64>| {
        let mut v = Vec::with_capacity(values.len() + 1);
        v.extend_from_slice(values);
        if let Some(l) = last {
            v.push(l);
        }
        PyArray1::from_vec(py, v).into_any()
    };
    let at_end = |f: &dyn Fn(&smesc_sim::EndState) -> f64| end.map(f);
    let mut out = vec![
        ("t".to_string(), col(&trace.t, at_end(&|e| e.t))),
        ("y".to_string(), col(&trace.y, at_end(&|e| e.y))),
    ];
    if let Some(yt) = &trace.y_true {
        out.push(("y_true".into(), col(yt, at_end(&|e| e.y))));
    }
    out.push(("r".into(), col(&trace.reference, end.map(|_| nan))));
    out.push(("e".into(), col(&trace.e, end.map(|_| nan))));
    for (i, x) in trace.x.iter().enumerate() {
        out.push((format!("x{}", i + 1), col(x, at_end(&|e| e.x[i]))));
    }
    for (i, u) in trace.u.iter().enumerate() {
        out.push((format!("u{}", i + 1), col(u, end.map(|_| nan))));
    }
    out.push((
        trace.signal_name().into(),
        col(&trace.signal, end.map(|_| nan)),
    ));
    let mut direction: Vec<i64> = trace.direction.iter().map(|&d| i64::from(d)).collect();
    if end.is_some() {
        direction.push(0);
    }
    out.push((
        "direction".into(),
        PyArray1::from_vec(py, direction).into_any(),
    ));
    for (i, p) in trace.position.iter().enumerate() {
        let last = end.and_then(|e| e.position.get(i).copied());
        let last = if end.is_some() {
            Some(last.unwrap_or(nan))
        } else {
            None
        };
        out.push((format!("{}{}", trace.position_name, i + 1), col(p, last)));
    }
    out
}

/// How often a run's caller looks for a signal (Ctrl-C) while the run goes on.
const SIGNAL_POLL: Duration = Duration::from_millis(20);

/// Runs `method` on a thread of its own, the GIL released, while this thread looks for signals
/// every [`SIGNAL_POLL`]: a signal's Python handler runs here (Ctrl-C raises
/// `KeyboardInterrupt`), and when it raises, the run is cancelled (it stops within one step),
/// joined, and the exception raised. A run on another thread than Python's main one sees no
/// signal, as Python's own code does not.
fn interruptible(
    py: Python<'_>,
    s: &Scenario,
    method: Method,
    options: RunOptions,
) -> PyResult<Result<RunOutput, ScenarioError>> {
    let cancel = AtomicBool::new(false);
    let cancel = &cancel;
    std::thread::scope(|scope| {
        let (done, finished) = mpsc::channel();
        let worker = std::thread::Builder::new()
            .name("smesc-run".into())
            .spawn_scoped(scope, move || {
                let out = smesc_sim::run_cancellable(s, method, options, cancel, |_| true);
                // The receiver only goes away once this thread is joined.
                let _ = done.send(());
                out
            })
            .map_err(|e| {
                pyo3::exceptions::PyRuntimeError::new_err(format!(
                    "cannot start the run's thread: {e}"
                ))
            })?;
        py.detach(move || {
            let interrupted = loop {
                match finished.recv_timeout(SIGNAL_POLL) {
                    Err(mpsc::RecvTimeoutError::Timeout) => {}
                    Ok(()) | Err(mpsc::RecvTimeoutError::Disconnected) => break None,
                }
                if let Err(signal) = Python::attach(|py| py.check_signals()) {
                    cancel.store(true, Ordering::Relaxed);
                    break Some(signal);
                }
            };
            let out = worker
                .join()
                .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
            interrupted.map_or(Ok(out), Err)
        })
    })
}

/// What `run` hands to the Python layer: the summary as JSON text (exactly `summary.json`'s
/// fields and values), the trace's columns, and the scenario's warnings.
type RunResult<'py> = (String, Vec<(String, Bound<'py, PyAny>)>, Vec<String>);

/// Runs a scenario as ``smesc run`` does (``smesc.run`` wraps this); with `out`, also writes
/// the run's folder as ``smesc run --out`` does.
#[pyfunction]
#[pyo3(signature = (scenario, overrides = None, *, method = None, record = true, out = None, trace_format = "csv"))]
pub fn run<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    overrides: Option<&Bound<'py, PyAny>>,
    method: Option<&str>,
    record: bool,
    out: Option<PathBuf>,
    trace_format: &str,
) -> PyResult<RunResult<'py>> {
    let format = TraceFormat::parse(trace_format)
        .map_err(|m| PyValueError::new_err(format!("trace_format: {m}")))?;
    if out.is_some() && !record {
        return Err(PyValueError::new_err(
            "out: a run's folder holds its trace; give record=True (the default) or no out",
        ));
    }
    if !format.is_available() {
        return Err(PyValueError::new_err(
            FolderError::Unavailable { format }.to_string(),
        ));
    }
    let s = load(scenario, overrides)?;
    let method = match method {
        Some(m) => Method::parse(m).map_err(|e| config_error(Some("method"), e))?,
        None => s.method,
    };
    let output = interruptible(py, &s, method, RunOptions { record })?.map_err(scenario_error)?;
    if let Some(dir) = &out {
        py.detach(|| smesc_sim::folder::write_run(&output, dir, format))
            .map_err(|e| PyOSError::new_err(e.to_string()))?;
    }
    let summary = serde_json::to_string(&output.summary)
        .map_err(|e| PyTypeError::new_err(format!("the summary does not serialize: {e}")))?;
    let cols = if record {
        columns(py, &output.trace)
    } else {
        Vec::new()
    };
    Ok((summary, cols, s.warnings.clone()))
}
