#![warn(missing_docs)]
#![doc = include_str!("../README.md")]

// The layers, each using only those above it: the file as written (spec, and the deserializer
// behind it), checked models of its parts (map, methods, plants), the checked scenario and its
// variants.
pub mod error;
mod reader;
pub mod spec;

pub mod map;
pub mod methods;
pub mod plants;

pub mod overrides;
pub mod scenario;

pub use error::{KeyError, ScenarioError};
pub use map::MapSpec;
pub use methods::{ControllerSpec, InputLimits, Method, Signal};
pub use plants::{Kind, PlantSpec, Quantities, Quantity};
pub use scenario::{DivergenceSpec, MetricsSpec, NoiseSpec, Scenario};

#[doc(hidden)]
pub use smesc_core as __core;
