//! `smesc._smesc`: the native part of the `smesc` Python package (`python/smesc/`). It binds
//! the controllers of `smesc-core` through `smesc-sim`'s method registry (so a method is built
//! from the same keys, with the same defaults and checks, as in a scenario file, and a method
//! added to the registry appears here without binding code) and the simulator's `run`.

mod controller;
mod convert;
mod errors;
mod keys;
mod scenario;

use pyo3::prelude::*;

/// The native part of the smesc package; import `smesc` instead.
#[pymodule]
fn _smesc(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<controller::PyController>()?;
    m.add_class::<controller::PyStep>()?;
    m.add_function(wrap_pyfunction!(controller::methods, m)?)?;
    m.add_function(wrap_pyfunction!(controller::defaults, m)?)?;
    m.add_function(wrap_pyfunction!(scenario::run, m)?)?;
    m.add("ConfigError", py.get_type::<errors::ConfigError>())?;
    m.add("SnapshotError", py.get_type::<errors::SnapshotError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
