#![warn(missing_docs)]
#![doc = include_str!("../README.md")]

// The layers, each using only those above it: the scenario, read and checked (the modules of
// `smesc-scenario`, under their names here), the report types, the loop (engine) and its
// observers, the run that ties them together, and the run's folder on disk and the archive of
// such folders.
pub use smesc_scenario::{error, map, methods, overrides, plants, scenario, spec};

pub mod budget;
pub mod csvline;
pub mod numfmt;
#[cfg(feature = "parquet")]
pub mod parquet;
pub mod report;

pub mod engine;
pub mod observe;

pub mod run;

pub mod archive;
pub mod folder;

pub mod batch;
mod lanes;
mod lockstep;

pub use archive::{Archive, ArchiveError, RunDir, RunEntry};
pub use batch::{batch_len, run_batch, Start, MAX_BATCH};
pub use engine::StopReason;
pub use error::{KeyError, ScenarioError};
pub use folder::{FolderError, TraceFormat};
pub use map::MapSpec;
pub use methods::{ControllerSpec, InputLimits, Method, Signal};
pub use observe::Sample;
pub use plants::{Kind, PlantSpec, Quantities, Quantity};
pub use report::{
    finite_fraction, measurement_warnings, CsvSink, Discretization, EndState, Residual, RunOutput,
    Summary, Trace, TraceCsv, TraceLayout, TraceRow, TraceSink, Tracking, MOSTLY_NON_FINITE,
};
pub use run::{run, run_cancellable, run_method, run_observed, run_streamed, RunOptions, Streamed};
pub use scenario::{DivergenceSpec, MetricsSpec, NoiseSpec, Scenario};
pub use smesc_scenario::with_controller;
