//! Python values to TOML values, so a table built in Python meets exactly the reader of a
//! scenario file (its keys, types, ranges and error messages).

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyMapping, PyString, PyTuple};

/// Deepest nesting of tables and arrays taken from Python (a scenario has three levels).
const MAX_DEPTH: usize = 16;

/// A Python value as TOML: `bool`, `int`, `float` (and anything with `__float__`, such as
/// numpy's scalars), `str`, a mapping with string keys (a table), or a sequence (an array:
/// list, tuple, numpy array). `None` has no TOML form and is an error naming `key`.
pub(crate) fn to_toml(value: &Bound<'_, PyAny>, key: &str) -> PyResult<toml::Value> {
    to_toml_at(value, key, 0)
}

fn to_toml_at(value: &Bound<'_, PyAny>, key: &str, depth: usize) -> PyResult<toml::Value> {
    if depth > MAX_DEPTH {
        return Err(PyTypeError::new_err(format!(
            "`{key}`: nested more than {MAX_DEPTH} levels deep"
        )));
    }
    if value.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(value.extract()?));
    }
    if value.is_instance_of::<PyInt>() {
        return match value.extract::<i64>() {
            Ok(i) => Ok(toml::Value::Integer(i)),
            Err(_) => Err(PyTypeError::new_err(format!(
                "`{key}`: the integer {value} does not fit in 64 bits"
            ))),
        };
    }
    if value.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(value.extract()?));
    }
    if value.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(value.extract()?));
    }
    if let Ok(dict) = value.cast::<PyDict>() {
        return table_of(dict.as_any(), key, depth).map(toml::Value::Table);
    }
    if value.is_instance_of::<PyList>() || value.is_instance_of::<PyTuple>() {
        return array_of(value, key, depth);
    }
    if value.is_none() {
        return Err(PyTypeError::new_err(format!(
            "`{key}`: None has no value in a scenario; leave the key out instead"
        )));
    }
    if value.cast::<PyMapping>().is_ok() {
        return table_of(value, key, depth).map(toml::Value::Table);
    }
    // numpy scalars: integers have `__index__`, floats `__float__`.
    if value.hasattr("__index__")? && !value.hasattr("__len__")? {
        if let Ok(i) = value.call_method0("__index__")?.extract::<i64>() {
            return Ok(toml::Value::Integer(i));
        }
    }
    if value.hasattr("__float__")? && !value.hasattr("__len__")? {
        let f: f64 = value.call_method0("__float__")?.extract()?;
        return Ok(toml::Value::Float(f));
    }
    if value.hasattr("__len__")? && value.hasattr("__iter__")? {
        return array_of(value, key, depth);
    }
    Err(PyTypeError::new_err(format!(
        "`{key}`: cannot use a {} as a scenario value (give a number, a string, a bool, a \
         list or a dict)",
        value.get_type().name()?
    )))
}

fn array_of(value: &Bound<'_, PyAny>, key: &str, depth: usize) -> PyResult<toml::Value> {
    let mut out = Vec::new();
    for (i, item) in value.try_iter()?.enumerate() {
        out.push(to_toml_at(&item?, &format!("{key}[{i}]"), depth + 1)?);
    }
    Ok(toml::Value::Array(out))
}

/// A mapping with string keys as a TOML table; `key` names it in errors ("" at the top).
pub(crate) fn table_of(value: &Bound<'_, PyAny>, key: &str, depth: usize) -> PyResult<toml::Table> {
    let mut table = toml::Table::new();
    let items = value.call_method0("items")?;
    for item in items.try_iter()? {
        let (k, v): (Bound<'_, PyAny>, Bound<'_, PyAny>) = item?.extract()?;
        let Ok(name) = k.extract::<String>() else {
            return Err(PyTypeError::new_err(format!(
                "`{key}`: table keys must be strings, got {}",
                k.repr()?
            )));
        };
        let dotted = if key.is_empty() {
            name.clone()
        } else {
            format!("{key}.{name}")
        };
        table.insert(name, to_toml_at(&v, &dotted, depth + 1)?);
    }
    Ok(table)
}
