#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

mod error;
mod link;
mod pacer;
pub mod protocol;
mod transport;

pub use error::{FaultKind, LinkError, LinkFault, SequenceFault};
pub use link::{
    Delivery, Handshake, Link, LinkOptions, LinkStats, Reply, Session, Stamp, StopReport,
};
pub use pacer::{Pacer, PacerStats, Tick};
pub use protocol::{Pacing, Status};
pub use transport::{Endpoint, Stderr};
