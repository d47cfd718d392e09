//! Python exceptions for smesc's errors: `smesc.ConfigError` (a `ValueError`) for a bad key,
//! value or scenario, with the dotted key in its `key` attribute; `smesc.SnapshotError` (a
//! `ValueError`) for a snapshot that cannot be restored; `OSError` for a file that cannot be
//! read.
//!
//! Both are declared in the module `smesc`, which exports them: pickle finds them there by
//! name, so they pickle (their `key` too) and travel between processes.

use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyValueError};
use pyo3::prelude::*;
use smesc_sim::{KeyError, ScenarioError};

pyo3::create_exception!(
    smesc,
    ConfigError,
    PyValueError,
    "A scenario or controller key is unknown, of the wrong type, or out of its range. The \
     message names the key (its attribute `key`, e.g. 'controller.mu') and the allowed range."
);

pyo3::create_exception!(
    smesc,
    SnapshotError,
    PyValueError,
    "A snapshot was refused: another method, number of inputs or configuration, or damaged \
     bytes. The controller is unchanged."
);

/// A `ConfigError` with its `key` attribute.
pub(crate) fn config_error(key: Option<&str>, message: String) -> PyErr {
    Python::attach(|py| {
        let err = ConfigError::new_err(message);
        let _ = err.value(py).setattr("key", key);
        err
    })
}

pub(crate) fn key_error(e: KeyError) -> PyErr {
    config_error(Some(&e.key), e.to_string())
}

pub(crate) fn scenario_error(e: ScenarioError) -> PyErr {
    match &e {
        ScenarioError::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound => {
            PyFileNotFoundError::new_err(e.to_string())
        }
        ScenarioError::Io { .. } => PyOSError::new_err(e.to_string()),
        _ => config_error(e.key(), e.to_string()),
    }
}

pub(crate) fn snapshot_error(e: impl std::fmt::Display) -> PyErr {
    SnapshotError::new_err(e.to_string())
}
