#![warn(missing_docs)]
#![doc = include_str!("../README.md")]

mod error;
pub mod fit;
pub mod prm;
pub mod stats;

pub use error::{AxisSpecError, CompareError, FitError, PrmError};
pub use fit::{fit_line, fit_parabola, fit_power_law, LineFit, ParabolaFit, PowerLawFit};
pub use prm::compare::{compare_trace, CompareOptions, Comparison, TraceColumns};
pub use prm::grid::{GridAnalysis, GridReport};
pub use prm::sector::{
    Axis, SectorGrid, SectorPoint, SectorReport, Spacing, UndefinedPoint, MAX_AXIS_POINTS,
    MAX_GRID_POINTS,
};
pub use prm::{Cycle, Orbit, Prediction, Prm, Reading, SimUnits};
pub use stats::quantile;
