//! A [`Device`] made into the loop's [`Connection`]: setpoints written in device units, checked
//! by their readbacks, the measurement read after its settle time, averaged and combined; the
//! connection reopened with backoff when it is lost; the safe stop checked by its readbacks.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use smesc_expr::Expr;
use smesc_link::FaultKind;
use smesc_loop::{
    Connection, Loop, LoopError, LoopField, PlantFault, PlantInfo, Reading, StopOutcome,
};

use crate::device::{ChannelId, Device, DeviceFault, DeviceFaultKind};
use crate::spec::{ConnectorSpec, Kind};

/// The longest sleep between two looks at the interrupt flag.
const SLICE: Duration = Duration::from_millis(10);

impl Device for Box<dyn Device> {
    fn describe(&self) -> String {
        (**self).describe()
    }
    fn resolve(
        &mut self,
        channel: &crate::spec::Channel,
        key: &str,
    ) -> Result<ChannelId, DeviceFault> {
        (**self).resolve(channel, key)
    }
    fn write(&mut self, id: ChannelId, value: f64, deadline: Instant) -> Result<(), DeviceFault> {
        (**self).write(id, value, deadline)
    }
    fn read(
        &mut self,
        ids: &[ChannelId],
        out: &mut [f64],
        deadline: Instant,
    ) -> Result<(), DeviceFault> {
        (**self).read(ids, out, deadline)
    }
    fn limits(
        &mut self,
        id: ChannelId,
        deadline: Instant,
    ) -> Result<Option<(f64, f64)>, DeviceFault> {
        (**self).limits(id, deadline)
    }
    fn reconnect(&mut self, deadline: Instant) -> Result<(), DeviceFault> {
        (**self).reconnect(deadline)
    }
    fn close(&mut self) {
        (**self).close();
    }
}

/// A device as the plant of a loop.
pub struct DeviceConnection<D: Device> {
    device: D,
    spec: ConnectorSpec,
    setpoints: Vec<ChannelId>,
    /// The readback ids of the inputs that have one, and those inputs' indices.
    readbacks: Vec<ChannelId>,
    readback_of: Vec<usize>,
    readings: Vec<ChannelId>,
    expr: Option<Expr>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    interrupt: Option<Arc<AtomicBool>>,
    /// Set by a fault that lost the connection: the next request reconnects first.
    lost: bool,
    /// The earliest time of the next reconnection attempt, and the wait after it.
    retry_at: Instant,
    backoff: Duration,
    /// The largest time a readback took to agree.
    pub(crate) readback_latency_max: Duration,
    scratch: Vec<f64>,
    values: Vec<f64>,
}

impl<D: Device> std::fmt::Debug for DeviceConnection<D> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DeviceConnection")
            .field("device", &self.device.describe())
            .finish_non_exhaustive()
    }
}

fn plant_fault(f: DeviceFault) -> PlantFault {
    let kind = match f.kind {
        DeviceFaultKind::Timeout => FaultKind::Timeout,
        DeviceFaultKind::Disconnected => FaultKind::Disconnected,
        DeviceFaultKind::Refused | DeviceFaultKind::Type | DeviceFaultKind::Address => {
            FaultKind::Device
        }
        DeviceFaultKind::Readback => FaultKind::Readback,
        DeviceFaultKind::Interrupted => FaultKind::Interrupted,
    };
    PlantFault {
        kind,
        // A lost connection is reopened at the next sample: the loop holds its input and
        // counts the fault, and stops safely past `faults_in_a_row`.
        fatal: false,
        message: f.message,
    }
}

/// Replaces the reading names of `src` by `x1..xk`, whole identifiers only.
fn substitute(src: &str, names: &[String]) -> String {
    let mut out = String::with_capacity(src.len() + 8);
    let mut chars = src.char_indices().peekable();
    while let Some((i, c)) = chars.next() {
        if c.is_ascii_alphabetic() || c == '_' {
            let mut end = i + c.len_utf8();
            while let Some(&(j, d)) = chars.peek() {
                if d.is_ascii_alphanumeric() || d == '_' {
                    end = j + d.len_utf8();
                    chars.next();
                } else {
                    break;
                }
            }
            let word = &src[i..end];
            match names.iter().position(|n| n == word) {
                Some(k) => out.push_str(&format!("x{}", k + 1)),
                None => out.push_str(word),
            }
        } else {
            out.push(c);
        }
    }
    out
}

impl<D: Device> DeviceConnection<D> {
    /// Resolves every address of `spec` on `device`, reads the inputs' current setpoints and
    /// the device's limits, and returns the connection with what it says of the plant.
    ///
    /// # Errors
    /// A [`LoopError::Device`] naming the device and the key of the address that failed; a
    /// bad `expr` names `loop.plant.output.expr`.
    pub fn new(
        mut device: D,
        spec: ConnectorSpec,
        interrupt: Option<Arc<AtomicBool>>,
    ) -> Result<(Self, PlantInfo), LoopError> {
        let endpoint = device.describe();
        let err = |e: DeviceFault| LoopError::Device {
            endpoint: endpoint.clone(),
            message: e.message,
            refusal: false,
        };
        let mut setpoints = Vec::with_capacity(spec.inputs.len());
        let (mut readbacks, mut readback_of) = (Vec::new(), Vec::new());
        for (i, input) in spec.inputs.iter().enumerate() {
            let key = format!("loop.plant.inputs[{}]", i + 1);
            setpoints.push(
                device
                    .resolve(&input.setpoint, &format!("{key}.setpoint"))
                    .map_err(err)?,
            );
            if let Some(rb) = &input.readback {
                readbacks.push(
                    device
                        .resolve(rb, &format!("{key}.readback"))
                        .map_err(err)?,
                );
                readback_of.push(i);
            }
        }
        let mut readings = Vec::with_capacity(spec.output.readings.len());
        for (i, r) in spec.output.readings.iter().enumerate() {
            let key = if spec.output.readings.len() == 1 && spec.output.expr.is_none() {
                "loop.plant.output.address".to_string()
            } else {
                format!("loop.plant.output.readings[{}].address", i + 1)
            };
            readings.push(device.resolve(&r.channel, &key).map_err(err)?);
        }
        let expr = match &spec.output.expr {
            None => None,
            Some(src) => {
                let names: Vec<String> = spec
                    .output
                    .readings
                    .iter()
                    .map(|r| r.name.clone())
                    .collect();
                let e = Expr::parse(&substitute(src, &names), names.len()).map_err(|e| {
                    LoopError::Device {
                        endpoint: endpoint.clone(),
                        message: format!(
                            "loop.plant.output.expr: {e} (the readings {} are x1..x{} there)",
                            names.join(", "),
                            names.len()
                        ),
                        refusal: false,
                    }
                })?;
                if e.uses_time() {
                    return Err(LoopError::Device {
                        endpoint: endpoint.clone(),
                        message: "loop.plant.output.expr: the time `t` is not a variable here                                   (the measurement is a function of the readings only)"
                            .into(),
                        refusal: false,
                    });
                }
                Some(e)
            }
        };
        let timeout = Duration::from_secs_f64(spec.timeout_s);
        // Where the inputs are now: their setpoints as the device holds them.
        let mut now = vec![0.0; setpoints.len()];
        device
            .read(&setpoints, &mut now, Instant::now() + timeout)
            .map_err(err)?;
        let mut values = Vec::with_capacity(now.len());
        let (mut lower, mut upper) = (Vec::new(), Vec::new());
        for (i, input) in spec.inputs.iter().enumerate() {
            values.push(input.setpoint.to_engineering(now[i]));
            let (mut lo, mut hi) = (
                input.lower.unwrap_or(f64::NEG_INFINITY),
                input.upper.unwrap_or(f64::INFINITY),
            );
            if let Some((a, b)) = device
                .limits(setpoints[i], Instant::now() + timeout)
                .map_err(err)?
            {
                let (a, b) = (
                    input.setpoint.to_engineering(a),
                    input.setpoint.to_engineering(b),
                );
                lo = lo.max(a.min(b));
                hi = hi.min(a.max(b));
            }
            if lo > hi {
                return Err(LoopError::Device {
                    endpoint,
                    message: format!(
                        "input {} ({}): the device's limits and loop.plant.inputs[{}].lower/upper \
                         do not overlap",
                        input.name,
                        input.setpoint.address,
                        i + 1
                    ),
                    refusal: true,
                });
            }
            lower.push(lo);
            upper.push(hi);
        }
        let info = PlantInfo {
            name: Some(format!("{} device", spec.kind.name())),
            endpoint: endpoint.clone(),
            inputs: spec.inputs.iter().map(|i| i.name.clone()).collect(),
            values,
            lower: lower.clone(),
            upper: upper.clone(),
            units: vec![None; spec.inputs.len()],
        };
        let n_readings = readings.len();
        let backoff = Duration::from_secs_f64(spec.reconnect_backoff_s);
        Ok((
            Self {
                device,
                spec,
                setpoints,
                readbacks,
                readback_of,
                readings,
                expr,
                lower,
                upper,
                interrupt,
                lost: false,
                retry_at: Instant::now(),
                backoff,
                readback_latency_max: Duration::ZERO,
                scratch: Vec::with_capacity(n_readings),
                values: vec![0.0; n_readings],
            },
            info,
        ))
    }

    /// The device.
    pub fn device(&self) -> &D {
        &self.device
    }

    /// The largest time a readback took to agree with its setpoint so far.
    #[must_use]
    pub fn readback_latency_max(&self) -> Duration {
        self.readback_latency_max
    }

    fn interrupted(&self) -> bool {
        self.interrupt
            .as_ref()
            .is_some_and(|f| f.load(Ordering::SeqCst))
    }

    /// Sleeps `d`, in slices, returning early (false) when the interrupt flag is set.
    fn sleep(&self, d: Duration) -> bool {
        let end = Instant::now() + d;
        loop {
            if self.interrupted() {
                return false;
            }
            let now = Instant::now();
            if now >= end {
                return true;
            }
            std::thread::sleep((end - now).min(SLICE));
        }
    }

    fn request_deadline(&self) -> Instant {
        Instant::now() + Duration::from_secs_f64(self.spec.timeout_s)
    }

    /// Reconnects if the connection was lost, no sooner than the backoff allows.
    fn ensure_connected(&mut self) -> Result<(), DeviceFault> {
        if !self.lost {
            return Ok(());
        }
        let now = Instant::now();
        let timeout = Duration::from_secs_f64(self.spec.timeout_s);
        // A wait for the backoff that fits in a request is waited, so that back-to-back
        // samples (lockstep) do not all fail before the next attempt is due.
        if now < self.retry_at && self.retry_at - now <= timeout && !self.sleep(self.retry_at - now)
        {
            return Err(interrupted());
        }
        let now = Instant::now();
        if now < self.retry_at {
            return Err(DeviceFault::new(
                DeviceFaultKind::Disconnected,
                format!(
                    "the connection to {} is lost; the next attempt to reopen it is in {:.3} s",
                    self.device.describe(),
                    (self.retry_at - now).as_secs_f64()
                ),
            ));
        }
        match self.device.reconnect(self.request_deadline()) {
            Ok(()) => {
                self.lost = false;
                self.backoff = Duration::from_secs_f64(self.spec.reconnect_backoff_s);
                Ok(())
            }
            Err(e) => {
                self.retry_at = Instant::now() + self.backoff;
                self.backoff =
                    (self.backoff * 2).min(Duration::from_secs_f64(self.spec.reconnect_max_s));
                Err(e)
            }
        }
    }

    fn note(&mut self, r: Result<(), DeviceFault>) -> Result<(), DeviceFault> {
        if let Err(e) = &r {
            if e.kind == DeviceFaultKind::Disconnected && !self.lost {
                self.lost = true;
                self.retry_at = Instant::now() + self.backoff;
            }
        }
        r
    }

    /// Writes `inputs` (engineering units) and waits until every readback agrees.
    fn apply(&mut self, inputs: &[f64]) -> Result<(), DeviceFault> {
        self.ensure_connected()?;
        self.write_setpoints(inputs)?;
        self.await_readbacks(inputs)
    }

    fn write_setpoints(&mut self, inputs: &[f64]) -> Result<(), DeviceFault> {
        for i in 0..inputs.len() {
            let raw = self.spec.inputs[i].setpoint.to_device(inputs[i]);
            let deadline = self.request_deadline();
            let r = self
                .device
                .write(self.setpoints[i], raw, deadline)
                .map_err(|e| match e.kind {
                    // A value the address cannot hold: say which input asked for it.
                    DeviceFaultKind::Type => DeviceFault::new(
                        e.kind,
                        format!("input {}: {}", self.spec.inputs[i].name, e.message),
                    ),
                    _ => e,
                });
            self.note(r)?;
        }
        Ok(())
    }

    /// Waits until the readback of every input that has one agrees with `inputs`.
    fn await_readbacks(&mut self, inputs: &[f64]) -> Result<(), DeviceFault> {
        if self.readbacks.is_empty() {
            return Ok(());
        }
        let start = Instant::now();
        let mut read = vec![0.0; self.readbacks.len()];
        loop {
            let deadline = self.request_deadline();
            let r = self.device.read(&self.readbacks, &mut read, deadline);
            self.note(r)?;
            let elapsed = start.elapsed();
            let mut pending = false;
            for (j, &i) in self.readback_of.iter().enumerate() {
                let input = &self.spec.inputs[i];
                let rb = input
                    .readback
                    .as_ref()
                    .map_or(read[j], |c| c.to_engineering(read[j]));
                // The value the device can hold: the setpoint after its encoding's rounding.
                let target = input
                    .setpoint
                    .to_engineering(input.setpoint.to_device(inputs[i]));
                // A NaN readback never agrees.
                let agrees = (rb - target).abs() <= input.tolerance;
                if agrees {
                    continue;
                }
                pending = true;
                if elapsed.as_secs_f64() >= input.settle_time_s {
                    return Err(DeviceFault::new(
                        DeviceFaultKind::Readback,
                        format!(
                            "readback of {} ({}) is {rb}, not within {} of the setpoint {target} \
                             after {:.3} s (settle_time {} s)",
                            input.name,
                            input.readback.as_ref().map_or("", |c| c.address.as_str()),
                            input.tolerance,
                            elapsed.as_secs_f64(),
                            input.settle_time_s
                        ),
                    ));
                }
            }
            if !pending {
                self.readback_latency_max = self.readback_latency_max.max(elapsed);
                return Ok(());
            }
            if !self.sleep(Duration::from_secs_f64(self.spec.poll_s)) {
                return Err(interrupted());
            }
        }
    }

    /// Reads the measurement: its settle time, then `average` readings combined and averaged.
    fn measure(&mut self) -> Result<f64, DeviceFault> {
        let out = self.spec.output.clone();
        if out.settle_s > 0.0 && !self.sleep(Duration::from_secs_f64(out.settle_s)) {
            return Err(interrupted());
        }
        let mut sum = 0.0;
        for k in 0..out.average {
            if k > 0
                && out.average_interval_s > 0.0
                && !self.sleep(Duration::from_secs_f64(out.average_interval_s))
            {
                return Err(interrupted());
            }
            let deadline = self.request_deadline();
            let mut values = std::mem::take(&mut self.values);
            let r = self.device.read(&self.readings, &mut values, deadline);
            self.values = values;
            self.note(r)?;
            self.scratch.clear();
            for (r, &v) in out.readings.iter().zip(&self.values) {
                self.scratch.push(r.channel.to_engineering(v));
            }
            let y = match &self.expr {
                Some(e) => e.eval(&self.scratch),
                None => self.scratch[0],
            };
            if out.average == 1 {
                return Ok(y);
            }
            sum += y;
        }
        Ok(sum / f64::from(out.average))
    }
}

fn interrupted() -> DeviceFault {
    DeviceFault::new(DeviceFaultKind::Interrupted, "interrupted")
}

impl<D: Device> Connection for DeviceConnection<D> {
    fn sample(&mut self, inputs: &[f64], _deadline: Instant) -> Result<Reading, PlantFault> {
        let start = Instant::now();
        let mut x = inputs.to_vec();
        let mut clamped = false;
        for i in 0..x.len() {
            let c = x[i].clamp(self.lower[i], self.upper[i]);
            if c != x[i] {
                clamped = true;
                x[i] = c;
            }
        }
        let r = self.apply(&x).and_then(|()| self.measure());
        match r {
            Ok(y) if y.is_finite() => Ok(Reading {
                y,
                degraded: false,
                clamped,
                round_trip: start.elapsed(),
            }),
            Ok(y) => Err(PlantFault {
                kind: FaultKind::NonFinite,
                fatal: false,
                message: format!("the measurement is {y}"),
            }),
            Err(e) if e.kind == DeviceFaultKind::Interrupted => Err(PlantFault {
                kind: FaultKind::Interrupted,
                fatal: false,
                message: "interrupted while the sample waited".into(),
            }),
            Err(e) if e.kind == DeviceFaultKind::Readback => Err(PlantFault {
                kind: FaultKind::Readback,
                fatal: false,
                message: e.message,
            }),
            Err(e) => Err(plant_fault(e)),
        }
    }

    fn stop(&mut self, inputs: &[f64], reason: &str) -> Result<(), PlantFault> {
        let outcome = self.stop_kind(inputs, "end", reason);
        match outcome.error {
            None => Ok(()),
            Some(message) => Err(PlantFault {
                kind: FaultKind::Readback,
                fatal: false,
                message,
            }),
        }
    }

    /// Writes the stop's input (clamped into the device's bounds) and checks its readbacks:
    /// delivered when every write succeeded, acknowledged (`error` is `None`) when every
    /// readback agreed within its settle time; not sent when the device could not be reached.
    fn stop_kind(&mut self, inputs: &[f64], _kind: &str, _reason: &str) -> StopOutcome {
        // The stop is written whatever the interrupt flag says: it is the safe stop.
        let flag = self.interrupt.take();
        if self.lost {
            // One attempt to reach the device again, now.
            self.retry_at = Instant::now();
        }
        let mut x = inputs.to_vec();
        for i in 0..x.len() {
            x[i] = x[i].clamp(self.lower[i], self.upper[i]);
        }
        let failed = |e: DeviceFault| format!("the stop at {x:?}: {}", e.message);
        let outcome = match self
            .ensure_connected()
            .map_err(|e| (false, e))
            .and_then(|()| self.write_setpoints(&x).map_err(|e| (true, e)))
        {
            Err((sent, e)) => StopOutcome {
                sent: sent && e.kind != DeviceFaultKind::Disconnected,
                delivered: false,
                error: Some(failed(e)),
            },
            Ok(()) => StopOutcome {
                sent: true,
                delivered: true,
                error: self.await_readbacks(&x).err().map(failed),
            },
        };
        self.interrupt = flag;
        self.device.close();
        outcome
    }
}

/// Opens the device of the loop's `[loop.plant]` table: the connector of its `kind`, every
/// address resolved, the current setpoints and limits read.
///
/// # Errors
/// [`LoopError::Scenario`] naming the file and the key for a bad table; [`LoopError::Device`]
/// when the device cannot be reached, lacks an address, or does not fit the scenario;
/// [`LoopError::NoPlant`] when the scenario has no `[loop.plant]` table.
pub fn open(lp: &Loop) -> Result<(DeviceConnection<Box<dyn Device>>, PlantInfo), LoopError> {
    let table = lp.spec().device.as_ref().ok_or(LoopError::NoPlant)?;
    let scenario = lp.scenario();
    let spec = ConnectorSpec::from_table(table, scenario.inputs())
        .map_err(|e| LoopError::Scenario(e.in_file(&scenario.file)))?;
    let connect = Duration::from_secs_f64(lp.spec().connect_timeout_s);
    let device: Box<dyn Device> = match spec.kind {
        #[cfg(feature = "modbus")]
        Kind::Modbus => Box::new(crate::modbus::ModbusDevice::connect(&spec, connect)?),
        #[cfg(feature = "opcua")]
        Kind::Opcua => Box::new(crate::opcua::OpcuaDevice::connect(&spec, connect)?),
        #[cfg(feature = "epics")]
        Kind::Epics => Box::new(crate::epics::EpicsDevice::connect(&spec, connect)?),
        #[allow(unreachable_patterns)]
        other => {
            return Err(LoopError::Scenario(
                smesc_sim::KeyError::new(
                    "loop.plant.kind",
                    format!(
                        "\"{}\" is not built into this smesc (build it with the feature \"{}\")",
                        other.name(),
                        other.name()
                    ),
                )
                .in_file(&scenario.file),
            ))
        }
    };
    DeviceConnection::new(device, spec, lp.interrupt())
}

/// Runs the loop on the device of its `[loop.plant]` table, as `smesc loop` does
/// ([`Loop::run_announced_with`]); `endpoint_given` says a command line also named a plant
/// (`--plant-cmd`, `--connect`), which is refused: the table says where the plant is.
///
/// # Errors
/// As [`open`] and [`Loop::run`]; [`LoopError::Option`] naming [`LoopField::Endpoint`] when
/// `endpoint_given`.
pub fn run_announced(
    lp: Loop,
    endpoint_given: bool,
    announce: bool,
) -> Result<smesc_loop::LoopReport, LoopError> {
    if endpoint_given {
        return Err(LoopError::option(
            LoopField::Endpoint,
            "the scenario's [loop.plant] table names the plant (a device); give one or the other",
        ));
    }
    lp.run_announced_with(open, announce)
}

#[cfg(test)]
mod tests {
    use super::substitute;

    #[test]
    fn reading_names_become_variables_as_whole_words() {
        let names = vec!["v".to_string(), "i".to_string(), "loss_2".to_string()];
        assert_eq!(substitute("v * i", &names), "x1 * x2");
        assert_eq!(
            substitute("-(loss_2 + sin(v)) * vi", &names),
            "-(x3 + sin(x1)) * vi"
        );
    }
}
