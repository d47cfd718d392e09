//! EPICS devices, over Channel Access or PV Access, through a small Python gateway process
//! (`epics_gateway.py`, built into the binary): caproto's threading client for CA, p4p's for
//! PVA. The gateway only moves values; everything else is the connection's.
//!
//! The gateway speaks JSON lines on its stdin and stdout (the module's docstring defines them):
//! one request, one answer carrying the request's `id`. Every read of an answer ends by its
//! deadline; an answer that comes after its request timed out is skipped by its `id`. A gateway
//! that exits or closes its stdout is [`DeviceFaultKind::Disconnected`]; reconnecting starts a
//! new one.

use std::collections::VecDeque;
use std::io::{BufRead, BufReader, Write};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde_json::{json, Value};
use smesc_loop::LoopError;

use crate::device::{ChannelId, Device, DeviceFault, DeviceFaultKind};
use crate::spec::{Channel, ConnectorSpec};

/// The gateway's source, run as `<python> -c <source> ca|pva [--server host:port]`.
const GATEWAY: &str = include_str!("epics_gateway.py");

/// How many of the gateway's last stderr lines are kept for the messages.
const STDERR_LINES: usize = 12;

/// How long a closing gateway may take to leave after its stdin closed.
const CLOSE_GRACE: Duration = Duration::from_millis(300);

/// One running gateway process.
struct Gateway {
    child: Child,
    stdin: Option<ChildStdin>,
    lines: Receiver<String>,
    stderr: Arc<Mutex<VecDeque<String>>>,
}

impl Gateway {
    fn tail(&self) -> String {
        let lines = self.stderr.lock().map(|l| l.clone()).unwrap_or_default();
        if lines.is_empty() {
            String::new()
        } else {
            format!(
                "; its last words: {}",
                lines.into_iter().collect::<Vec<_>>().join(" | ")
            )
        }
    }

    fn kill(&mut self) {
        self.stdin = None;
        let _ = self.child.kill();
        let _ = self.child.wait();
    }

    /// Closes its stdin, which ends it, and kills it if it has not left within the grace.
    fn close(&mut self) {
        self.stdin = None;
        let end = Instant::now() + CLOSE_GRACE;
        while Instant::now() < end {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        self.kill();
    }
}

impl Drop for Gateway {
    fn drop(&mut self) {
        self.kill();
    }
}

/// An EPICS device: the PVs resolved so far, and the gateway that reaches them.
pub(crate) struct EpicsDevice {
    protocol: String,
    python: String,
    server: Option<String>,
    timeout: Duration,
    /// How long a gateway may take to start (`loop.connect_timeout`).
    start_timeout: Duration,
    gateway: Option<Gateway>,
    names: Vec<String>,
    next_id: u64,
}

impl std::fmt::Debug for EpicsDevice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EpicsDevice")
            .field("endpoint", &self.describe())
            .finish_non_exhaustive()
    }
}

fn remaining(deadline: Instant) -> Duration {
    deadline.saturating_duration_since(Instant::now())
}

impl EpicsDevice {
    /// Starts the gateway for `spec` (its `protocol`, `python` and server) within `timeout`.
    ///
    /// # Errors
    /// [`LoopError::Device`] when the interpreter cannot be started, lacks the protocol's
    /// package (caproto, p4p), or the gateway does not say it is ready within `timeout`.
    pub(crate) fn connect(spec: &ConnectorSpec, timeout: Duration) -> Result<Self, LoopError> {
        let mut dev = Self {
            protocol: spec.protocol.clone(),
            python: spec.python.clone(),
            server: spec.epics_server.clone(),
            timeout: Duration::from_secs_f64(spec.timeout_s),
            start_timeout: timeout,
            gateway: None,
            names: Vec::new(),
            next_id: 0,
        };
        dev.start(Instant::now() + timeout)
            .map_err(|e| LoopError::Device {
                endpoint: dev.describe(),
                message: e.message,
                refusal: false,
            })?;
        Ok(dev)
    }

    fn package(&self) -> &'static str {
        if self.protocol == "pva" {
            "p4p"
        } else {
            "caproto"
        }
    }

    /// Starts a gateway and waits for its ready line.
    fn start(&mut self, deadline: Instant) -> Result<(), DeviceFault> {
        if let Some(mut old) = self.gateway.take() {
            old.kill();
        }
        let mut cmd = Command::new(&self.python);
        cmd.arg("-c").arg(GATEWAY).arg(&self.protocol);
        if let Some(s) = &self.server {
            cmd.arg("--server").arg(s);
        }
        let mut child = cmd
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| {
                DeviceFault::new(
                    DeviceFaultKind::Disconnected,
                    format!(
                        "cannot start the EPICS gateway with loop.plant.python = {:?}: {e}",
                        self.python
                    ),
                )
            })?;
        let stdin = child.stdin.take();
        let (tx, lines) = mpsc::channel();
        if let Some(out) = child.stdout.take() {
            std::thread::spawn(move || {
                for line in BufReader::new(out).lines() {
                    let Ok(line) = line else { break };
                    if tx.send(line).is_err() {
                        break;
                    }
                }
            });
        }
        let stderr = Arc::new(Mutex::new(VecDeque::new()));
        if let Some(err) = child.stderr.take() {
            let keep = Arc::clone(&stderr);
            std::thread::spawn(move || {
                for line in BufReader::new(err).lines() {
                    let Ok(line) = line else { break };
                    if let Ok(mut k) = keep.lock() {
                        if k.len() == STDERR_LINES {
                            k.pop_front();
                        }
                        k.push_back(line);
                    }
                }
            });
        }
        let gw = Gateway {
            child,
            stdin,
            lines,
            stderr,
        };
        let first = match gw.lines.recv_timeout(remaining(deadline)) {
            Ok(line) => line,
            Err(RecvTimeoutError::Timeout) => {
                return Err(DeviceFault::new(
                    DeviceFaultKind::Timeout,
                    format!(
                        "the EPICS gateway ({} with {}) did not start within its timeout{}",
                        self.python,
                        self.package(),
                        gw.tail()
                    ),
                ))
            }
            Err(RecvTimeoutError::Disconnected) => {
                // Give the stderr reader a moment to take the last words.
                std::thread::sleep(Duration::from_millis(50));
                return Err(DeviceFault::new(
                    DeviceFaultKind::Disconnected,
                    format!(
                        "the EPICS gateway ({}) exited before it was ready{}",
                        self.python,
                        gw.tail()
                    ),
                ));
            }
        };
        let ready: Value = serde_json::from_str(&first).unwrap_or(Value::Null);
        if ready["ok"].as_bool() != Some(true) {
            let why = ready["error"].as_str().unwrap_or(&first).to_string();
            let message = if ready["missing"].is_string() {
                format!(
                    "loop.plant.protocol = \"{}\" needs the Python package {} in \
                     loop.plant.python = {:?}: {why}",
                    self.protocol,
                    self.package(),
                    self.python
                )
            } else {
                format!("the EPICS gateway did not start: {why}{}", gw.tail())
            };
            return Err(DeviceFault::new(DeviceFaultKind::Disconnected, message));
        }
        self.gateway = Some(gw);
        Ok(())
    }

    /// Sends `req` (its `id` and `timeout` added) and waits for its answer until `deadline`.
    /// A failed answer becomes the fault of its `kind`.
    fn request(&mut self, mut req: Value, deadline: Instant) -> Result<Value, DeviceFault> {
        let what = describe_request(&req);
        let Some(gw) = self.gateway.as_mut() else {
            return Err(DeviceFault::new(
                DeviceFaultKind::Disconnected,
                format!("no EPICS gateway running ({what})"),
            ));
        };
        self.next_id += 1;
        let id = self.next_id;
        req["id"] = json!(id);
        // The gateway's own timeout ends first, so that its answer names what it waited for.
        req["timeout"] = json!(remaining(deadline).as_secs_f64() * 0.8);
        let mut line = req.to_string();
        line.push('\n');
        let sent = gw
            .stdin
            .as_mut()
            .map(|s| s.write_all(line.as_bytes()).and_then(|()| s.flush()));
        if !matches!(sent, Some(Ok(()))) {
            let tail = gw.tail();
            return Err(DeviceFault::new(
                DeviceFaultKind::Disconnected,
                format!("the EPICS gateway is gone ({what}){tail}"),
            ));
        }
        loop {
            match gw.lines.recv_timeout(remaining(deadline)) {
                Ok(text) => {
                    let Ok(ans) = serde_json::from_str::<Value>(&text) else {
                        continue;
                    };
                    if ans["id"].as_u64() != Some(id) {
                        // A late answer to a request that timed out, or a stray line.
                        continue;
                    }
                    if ans["ok"].as_bool() == Some(true) {
                        return Ok(ans);
                    }
                    let kind = match ans["kind"].as_str() {
                        Some("timeout") => DeviceFaultKind::Timeout,
                        Some("type") => DeviceFaultKind::Type,
                        Some("address") => DeviceFaultKind::Address,
                        _ => DeviceFaultKind::Refused,
                    };
                    let msg = ans["error"].as_str().unwrap_or("failed").to_string();
                    return Err(DeviceFault::new(kind, msg));
                }
                Err(RecvTimeoutError::Timeout) => {
                    return Err(DeviceFault::new(
                        DeviceFaultKind::Timeout,
                        format!("{} {what}: no answer by the deadline", self.proto_name()),
                    ))
                }
                Err(RecvTimeoutError::Disconnected) => {
                    std::thread::sleep(Duration::from_millis(20));
                    let tail = gw.tail();
                    return Err(DeviceFault::new(
                        DeviceFaultKind::Disconnected,
                        format!("the EPICS gateway exited ({what}){tail}"),
                    ));
                }
            }
        }
    }

    fn proto_name(&self) -> &'static str {
        if self.protocol == "pva" {
            "PVA"
        } else {
            "CA"
        }
    }
}

fn describe_request(req: &Value) -> String {
    let op = req["op"].as_str().unwrap_or("?");
    match op {
        "put" => format!("put to {}", req["pv"].as_str().unwrap_or("?")),
        "limits" => format!("limits of {}", req["pv"].as_str().unwrap_or("?")),
        _ => {
            let pvs: Vec<&str> = req["pvs"]
                .as_array()
                .map(|a| a.iter().filter_map(Value::as_str).collect())
                .unwrap_or_default();
            format!("{op} of {}", pvs.join(", "))
        }
    }
}

impl Device for EpicsDevice {
    fn describe(&self) -> String {
        match &self.server {
            Some(s) => format!("{}://{s}", self.protocol),
            None => format!("{}://(the EPICS address list)", self.protocol),
        }
    }

    fn resolve(&mut self, channel: &Channel, key: &str) -> Result<ChannelId, DeviceFault> {
        let name = channel.address.clone();
        if name.chars().any(|c| c.is_whitespace() || c.is_control()) {
            return Err(DeviceFault::new(
                DeviceFaultKind::Address,
                format!("{key}: {name:?} is not a PV name (no spaces or control characters)"),
            ));
        }
        if let Some(i) = self.names.iter().position(|n| *n == name) {
            return Ok(i);
        }
        let deadline = Instant::now() + self.timeout;
        let ans = self
            .request(json!({"op": "connect", "pvs": [name]}), deadline)
            .map_err(|e| {
                let kind = match e.kind {
                    DeviceFaultKind::Timeout => DeviceFaultKind::Address,
                    k => k,
                };
                DeviceFault::new(
                    kind,
                    format!("{key}: {} (searched at {})", e.message, self.describe()),
                )
            })?;
        if ans["numeric"][0].as_bool() != Some(true) {
            return Err(DeviceFault::new(
                DeviceFaultKind::Type,
                format!(
                    "{key}: {} PV {name} is of type {}, not a number",
                    self.proto_name(),
                    ans["types"][0].as_str().unwrap_or("?")
                ),
            ));
        }
        self.names.push(name);
        Ok(self.names.len() - 1)
    }

    fn write(&mut self, id: ChannelId, value: f64, deadline: Instant) -> Result<(), DeviceFault> {
        let name = self.names[id].clone();
        if !value.is_finite() {
            return Err(DeviceFault::new(
                DeviceFaultKind::Type,
                format!(
                    "{} put of {value} to {name}: not a finite number",
                    self.proto_name()
                ),
            ));
        }
        self.request(
            json!({"op": "put", "pv": name, "value": value, "wait": true}),
            deadline,
        )
        .map(|_| ())
    }

    fn read(
        &mut self,
        ids: &[ChannelId],
        out: &mut [f64],
        deadline: Instant,
    ) -> Result<(), DeviceFault> {
        let pvs: Vec<String> = ids.iter().map(|&i| self.names[i].clone()).collect();
        let req = json!({"op": "get", "pvs": pvs});
        let ans = self.request(req, deadline)?;
        let values = ans["values"].as_array().map(Vec::as_slice).unwrap_or(&[]);
        if values.len() != out.len() {
            return Err(DeviceFault::new(
                DeviceFaultKind::Type,
                format!(
                    "the EPICS gateway answered {} values for {} PVs",
                    values.len(),
                    out.len()
                ),
            ));
        }
        for (k, (o, v)) in out.iter_mut().zip(values).enumerate() {
            *o = v.as_f64().ok_or_else(|| {
                DeviceFault::new(
                    DeviceFaultKind::Type,
                    format!("{} of {} is {v}, not a number", self.proto_name(), pvs[k]),
                )
            })?;
        }
        Ok(())
    }

    fn limits(
        &mut self,
        id: ChannelId,
        deadline: Instant,
    ) -> Result<Option<(f64, f64)>, DeviceFault> {
        let name = self.names[id].clone();
        let ans = self.request(json!({"op": "limits", "pv": name}), deadline)?;
        Ok(ans["limits"]
            .as_array()
            .and_then(|l| Some((l.first()?.as_f64()?, l.get(1)?.as_f64()?))))
    }

    fn reconnect(&mut self, deadline: Instant) -> Result<(), DeviceFault> {
        // A new gateway imports its client library again, which takes longer than a request:
        // it has the start's time (`loop.connect_timeout`).
        self.start(deadline.max(Instant::now() + self.start_timeout))
    }

    fn close(&mut self) {
        if let Some(mut gw) = self.gateway.take() {
            gw.close();
        }
    }
}
