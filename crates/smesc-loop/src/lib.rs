#![warn(missing_docs)]
#![doc = include_str!("../README.md")]

pub mod checkpoint;
mod command;
mod control;
mod error;
pub mod journal;
mod observe;
mod plant;
mod run;
pub mod spec;
mod status;
mod summary;

pub use checkpoint::{Checkpoint, FileMark, LoopState};
pub use command::{endpoint, parse_sets, stop_on_signals, stop_on_signals_as};
pub use control::{ControlStatus, LiveSample, LoopControl, Mode, SAMPLE_BUFFER};
pub use error::{LoopError, LoopField};
pub use plant::{Connection, LinkConnection, PlantFault, PlantInfo, Reading, StopOutcome};
pub use run::{Loop, LoopOptions, LoopReport, SCENARIO_FILE, SUMMARY_FILE};
pub use spec::{LoopSpec, OnStop, Stall};
pub use status::{short_num, LoopStatus, StatusHook, Throttle};
pub use summary::{BoundsReport, LoopDetails, LoopSummary};
