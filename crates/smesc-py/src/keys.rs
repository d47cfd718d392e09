//! A controller's configuration as the `[controller]` keys of a scenario file: what
//! `Controller.config` and `smesc.methods(defaults=True)` return.
//!
//! The values are read back from the configuration the scenario reader built
//! ([`ControllerTable::spec`]), so every default is the reader's own: a key left out shows the
//! value the method took for it. A table of these keys, given back to the reader, builds the
//! same controller.

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use smesc_core::PeriodRule;
use smesc_sim::methods::ControllerTable;
use smesc_sim::spec::PeriodRuleKey;
use smesc_sim::{KeyError, Method};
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
    keys.extend(unscaled.to_keys());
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

fn period_rule_word(r: PeriodRule) -> &'static str {
    PeriodRuleKey::ALL
        .iter()
        .find(|k| PeriodRule::from(**k) == r)
        .map_or("divide", |k| k.name())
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
