//! Modbus TCP devices. Not yet built: connecting reports so.

use std::time::Duration;

use smesc_loop::LoopError;

use crate::device::{ChannelId, Device, DeviceFault, DeviceFaultKind};
use crate::spec::{Channel, ConnectorSpec};

/// A Modbus TCP device.
#[derive(Debug)]
pub(crate) struct ModbusDevice;

impl ModbusDevice {
    pub(crate) fn connect(spec: &ConnectorSpec, timeout: Duration) -> Result<Self, LoopError> {
        let _ = (spec, timeout);
        Err(LoopError::Device {
            endpoint: "modbus".into(),
            message: "the Modbus TCP connector is not built yet".into(),
            refusal: false,
        })
    }
}

impl Device for ModbusDevice {
    fn describe(&self) -> String {
        "modbus".into()
    }
    fn resolve(&mut self, channel: &Channel, key: &str) -> Result<ChannelId, DeviceFault> {
        Err(DeviceFault::new(
            DeviceFaultKind::Address,
            format!("{key}: {} is not supported yet", channel.address),
        ))
    }
    fn write(&mut self, _: ChannelId, _: f64, _: std::time::Instant) -> Result<(), DeviceFault> {
        Err(DeviceFault::new(
            DeviceFaultKind::Disconnected,
            "not connected",
        ))
    }
    fn read(
        &mut self,
        _: &[ChannelId],
        _: &mut [f64],
        _: std::time::Instant,
    ) -> Result<(), DeviceFault> {
        Err(DeviceFault::new(
            DeviceFaultKind::Disconnected,
            "not connected",
        ))
    }
    fn reconnect(&mut self, _: std::time::Instant) -> Result<(), DeviceFault> {
        Err(DeviceFault::new(
            DeviceFaultKind::Disconnected,
            "not connected",
        ))
    }
}
