//! What a protocol has to provide: the [`Device`] trait.

use std::fmt;
use std::time::Instant;

use crate::spec::Channel;

/// An address the device has resolved ([`Device::resolve`]): an index into the device's own
/// table of addresses.
pub type ChannelId = usize;

/// One device, reached over its protocol. Calls are blocking and end by their `deadline`
/// (a device that has not answered by then returns [`DeviceFaultKind::Timeout`]).
///
/// Values are in the device's own units (a register's integer, a node's value): the scale and
/// offset to engineering units are applied by [`crate::DeviceConnection`].
pub trait Device: Send {
    /// Where the device is, for reports and the summary (`modbus://127.0.0.1:5020/1`).
    fn describe(&self) -> String;

    /// Checks `channel` (its address, data type and encoding) and returns its id. Called for
    /// every setpoint, readback and reading before the first sample; `key` is the scenario key
    /// it came from (`loop.plant.inputs[1].setpoint`), to be named in the error.
    ///
    /// # Errors
    /// A [`DeviceFault`] naming `key` for an address this protocol cannot have (a malformed
    /// node id, a register type that cannot be written) or that the device does not have.
    fn resolve(&mut self, channel: &Channel, key: &str) -> Result<ChannelId, DeviceFault>;

    /// Writes `value` (device units) to the resolved address `id`.
    ///
    /// # Errors
    /// A [`DeviceFault`]: no answer by `deadline`, an exception or bad status, the connection
    /// lost.
    fn write(&mut self, id: ChannelId, value: f64, deadline: Instant) -> Result<(), DeviceFault>;

    /// Reads the addresses `ids` into `out` (same length), in device units.
    ///
    /// # Errors
    /// As [`Device::write`]; a value that cannot be read as a number is
    /// [`DeviceFaultKind::Type`].
    fn read(
        &mut self,
        ids: &[ChannelId],
        out: &mut [f64],
        deadline: Instant,
    ) -> Result<(), DeviceFault>;

    /// The device's own limits of the address `id` (device units), where it has them (an OPC
    /// UA node's `EURange`, an EPICS record's `DRVL`/`DRVH` or control limits); `None` where it
    /// has none (a Modbus register).
    ///
    /// # Errors
    /// As [`Device::read`].
    fn limits(
        &mut self,
        id: ChannelId,
        deadline: Instant,
    ) -> Result<Option<(f64, f64)>, DeviceFault> {
        let _ = (id, deadline);
        Ok(None)
    }

    /// Opens the connection again after a [`DeviceFaultKind::Disconnected`] fault. The
    /// resolved ids stay valid.
    ///
    /// # Errors
    /// A [`DeviceFault`] when the device cannot be reached by `deadline`.
    fn reconnect(&mut self, deadline: Instant) -> Result<(), DeviceFault>;

    /// Ends the session (closes sockets, ends a gateway process). Called once, after the stop.
    fn close(&mut self) {}
}

/// What went wrong talking to a device.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DeviceFaultKind {
    /// No answer by the deadline.
    Timeout,
    /// The device answered with an error: a Modbus exception code, an OPC UA bad status, an
    /// EPICS put or get that failed. The message names the code.
    Refused,
    /// The connection is gone (refused, reset, closed): the next sample reconnects.
    Disconnected,
    /// The value is not of the type the scenario says (a string node, a register that cannot
    /// hold the value), or cannot be encoded (out of the type's range).
    Type,
    /// The address is not one the protocol can have, or the device does not have it.
    Address,
    /// A readback did not agree with its setpoint within its settle time (reported by the
    /// connection, not by a device).
    Readback,
    /// The interrupt flag ended a wait (reported by the connection, not by a device).
    Interrupted,
}

impl DeviceFaultKind {
    /// The kind's name in the fault log's message (`timeout`, `refused`, ...).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            DeviceFaultKind::Timeout => "timeout",
            DeviceFaultKind::Refused => "refused",
            DeviceFaultKind::Disconnected => "disconnected",
            DeviceFaultKind::Type => "type",
            DeviceFaultKind::Address => "address",
            DeviceFaultKind::Readback => "readback",
            DeviceFaultKind::Interrupted => "interrupted",
        }
    }
}

/// A failed request to a device: its kind and what happened, in words (naming the address and
/// the protocol's own code: `Modbus exception 2 (illegal data address) writing hr:40`,
/// `OPC UA BadNodeIdUnknown reading ns=2;s=X1`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DeviceFault {
    /// The kind.
    pub kind: DeviceFaultKind,
    /// What happened.
    pub message: String,
}

impl DeviceFault {
    /// A fault of `kind` saying `message`.
    #[must_use]
    pub fn new(kind: DeviceFaultKind, message: impl Into<String>) -> Self {
        Self {
            kind,
            message: message.into(),
        }
    }
}

impl fmt::Display for DeviceFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for DeviceFault {}
