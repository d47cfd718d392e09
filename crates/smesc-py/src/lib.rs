//! `smesc._smesc`: the native part of the `smesc` Python package (`python/smesc/`). It binds
//! the controllers of `smesc-core` through `smesc-sim`'s method registry (so a method is built
//! from the same keys, with the same defaults and checks, as in a scenario file, and a method
//! added to the registry appears here without binding code) and the simulator's `run`.

mod controller;
mod convert;
mod errors;
mod keys;
mod scenario;

use std::ffi::OsString;

use pyo3::prelude::*;

/// Runs the `smesc` command line on `argv` (the program's name first) and returns its exit
/// code, with the GIL released: the console script `smesc` (`smesc._cli`) is this. The tool
/// may end the process itself (`smesc loop` stopped by a signal): only that script calls it.
#[pyfunction(name = "_cli_main")]
fn cli_main(py: Python<'_>, argv: Vec<OsString>) -> i32 {
    py.detach(|| smesc_cli::main_with_args(argv))
}

/// The native part of the smesc package; import `smesc` instead.
#[pymodule]
fn _smesc(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<controller::PyController>()?;
    m.add_class::<controller::PyStep>()?;
    m.add_function(wrap_pyfunction!(controller::methods, m)?)?;
    m.add_function(wrap_pyfunction!(controller::defaults, m)?)?;
    m.add_function(wrap_pyfunction!(scenario::run, m)?)?;
    m.add_function(wrap_pyfunction!(cli_main, m)?)?;
    m.add("ConfigError", py.get_type::<errors::ConfigError>())?;
    m.add("SnapshotError", py.get_type::<errors::SnapshotError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
