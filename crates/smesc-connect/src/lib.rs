//! Native connectors: a device that speaks a control system's protocol (Modbus TCP, OPC UA,
//! EPICS Channel Access or PV Access) as the plant of `smesc loop`, described in the scenario's
//! `[loop.plant]` table (`docs/connectors.md`).
//!
//! Every protocol implements one small trait, [`Device`]: resolve an address, write a value,
//! read values, report an address's limits. Everything else is shared and lives in
//! [`DeviceConnection`], the loop's [`smesc_loop::Connection`]: the scale and offset to
//! engineering units, the readback check (a setpoint counts as applied only when its readback
//! agrees within its tolerance within its settle time), the settle time before the
//! measurement, the average of k readings, the expression that combines several readings, the
//! reconnection with backoff, and the safe stop that writes the `on_stop` input and checks its
//! readback.

mod connection;
mod device;
mod spec;

#[cfg(feature = "epics")]
mod epics;
#[cfg(feature = "modbus")]
mod modbus;
#[cfg(feature = "opcua")]
mod opcua;

pub use connection::{open, run_announced, DeviceConnection};
pub use device::{ChannelId, Device, DeviceFault, DeviceFaultKind};
pub use spec::{
    Channel, ConnectorSpec, Encoding, InputSpec, Kind, OutputSpec, ReadingSpec, SpecError,
    WordOrder,
};
