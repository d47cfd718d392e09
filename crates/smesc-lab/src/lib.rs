#![warn(missing_docs)]
#![doc = include_str!("../README.md")]

pub mod benchmarks;
pub mod ch4;
pub mod compare;
pub mod error;
pub mod field;
pub mod figures;
pub mod numfmt;
pub mod plots;
pub mod prm;
pub mod scaling;
pub mod shard;
pub mod sweep;
pub mod text;
pub mod tune;

pub use error::LabError;
pub use field::{Field, Message};
