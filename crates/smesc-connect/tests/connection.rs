//! The connection every protocol shares, on an in-process device: the loop through it is
//! `smesc run` bit for bit; readbacks are waited for, and one that never agrees is a fault;
//! readings are combined and averaged; integer registers are rounded and scaled; a lost
//! connection is reopened with backoff; the safe stop is written and checked.

use std::collections::HashMap;
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use smesc_connect::{
    Channel, ChannelId, ConnectorSpec, Device, DeviceConnection, DeviceFault, DeviceFaultKind,
};
use smesc_link::FaultKind;
use smesc_loop::{Connection, Loop, LoopOptions, PlantInfo};
use smesc_sim::{RunOptions, Scenario, StopReason};

/// What the device saw and how it misbehaves.
#[derive(Default)]
struct State {
    values: HashMap<String, f64>,
    writes: Vec<(String, f64)>,
    /// Reads of a readback before it follows its setpoint.
    lag_reads: u32,
    pending: HashMap<String, u32>,
    /// A readback that never moves.
    stuck: Option<String>,
    /// Requests that fail as a lost connection, from this request on, for `down` requests.
    down_from: Option<usize>,
    down: usize,
    requests: usize,
    reconnects: usize,
    /// Readings returned in turn for `v` (averaging).
    v_sequence: Vec<f64>,
}

struct Fake {
    addrs: Vec<String>,
    state: Arc<Mutex<State>>,
}

fn ch28(x1: f64, x2: f64) -> f64 {
    let d = x2 - x1 * x1;
    -(x1 * x1 + d * d)
}

impl Fake {
    fn new(x0: [f64; 2]) -> (Self, Arc<Mutex<State>>) {
        let mut s = State::default();
        for (i, x) in x0.iter().enumerate() {
            s.values.insert(format!("sp{}", i + 1), *x);
            s.values.insert(format!("rb{}", i + 1), *x);
        }
        let state = Arc::new(Mutex::new(s));
        (
            Self {
                addrs: Vec::new(),
                state: Arc::clone(&state),
            },
            state,
        )
    }

    fn request(&self) -> Result<(), DeviceFault> {
        let mut s = self.state.lock().unwrap();
        s.requests += 1;
        if let Some(from) = s.down_from {
            if s.requests >= from && s.requests < from + s.down {
                return Err(DeviceFault::new(
                    DeviceFaultKind::Disconnected,
                    "connection reset by peer",
                ));
            }
        }
        Ok(())
    }
}

impl Device for Fake {
    fn describe(&self) -> String {
        "fake://device".into()
    }

    fn resolve(&mut self, channel: &Channel, _key: &str) -> Result<ChannelId, DeviceFault> {
        self.addrs.push(channel.address.clone());
        Ok(self.addrs.len() - 1)
    }

    fn write(&mut self, id: ChannelId, value: f64, _: Instant) -> Result<(), DeviceFault> {
        self.request()?;
        let mut s = self.state.lock().unwrap();
        let a = self.addrs[id].clone();
        s.writes.push((a.clone(), value));
        s.values.insert(a.clone(), value);
        let rb = a.replace("sp", "rb");
        if s.stuck.as_deref() != Some(&rb) {
            let lag = s.lag_reads;
            s.pending.insert(rb, lag);
        }
        Ok(())
    }

    fn read(&mut self, ids: &[ChannelId], out: &mut [f64], _: Instant) -> Result<(), DeviceFault> {
        self.request()?;
        let mut s = self.state.lock().unwrap();
        for (o, &id) in out.iter_mut().zip(ids) {
            let a = self.addrs[id].clone();
            *o = match a.as_str() {
                "y" => ch28(s.values["sp1"], s.values["sp2"]),
                "v" => {
                    if s.v_sequence.is_empty() {
                        2.0
                    } else {
                        s.v_sequence.remove(0)
                    }
                }
                "i" => 3.0,
                rb if rb.starts_with("rb") => {
                    let left = s.pending.get(rb).copied();
                    match left {
                        Some(0) => {
                            s.pending.remove(rb);
                            let v = s.values[&rb.replace("rb", "sp")];
                            s.values.insert(rb.to_string(), v);
                        }
                        Some(k) => {
                            s.pending.insert(rb.to_string(), k - 1);
                        }
                        None => {}
                    }
                    s.values[rb]
                }
                other => s.values[other],
            };
        }
        Ok(())
    }

    fn reconnect(&mut self, _: Instant) -> Result<(), DeviceFault> {
        self.state.lock().unwrap().reconnects += 1;
        self.request()
    }
}

const PLANT: &str = r#"
[loop.plant]
kind = "modbus"
poll = 0.0
[[loop.plant.inputs]]
setpoint = "sp1"
readback = "rb1"
settle_time = 0.05
[[loop.plant.inputs]]
setpoint = "sp2"
readback = "rb2"
settle_time = 0.05
[loop.plant.output]
address = "y"
"#;

fn scenario(extra: &str) -> Scenario {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let text = std::fs::read_to_string(root.join("scenarios/thesis-fig-2.8.toml")).unwrap();
    Scenario::from_toml(&format!("{text}\n{extra}\n{PLANT}"), "fake.toml").unwrap()
}

/// The connector spec of a `[loop.plant]` table in `text`, for two inputs.
fn spec_of(text: &str) -> ConnectorSpec {
    let t: toml::Table = toml::from_str(text).unwrap();
    ConnectorSpec::from_table(t["loop"]["plant"].as_table().unwrap(), 2).unwrap()
}

/// The loop of `s` with its output in `dir`, and the connection to `device` it runs through.
fn loop_over(s: &Scenario, device: Fake, dir: &Path) -> (Loop, DeviceConnection<Fake>, PlantInfo) {
    let lp = Loop::new(
        s.clone(),
        LoopOptions {
            out: Some(dir.to_path_buf()),
            ..LoopOptions::default()
        },
    )
    .unwrap();
    let (conn, info) = DeviceConnection::new(device, spec(s), None).unwrap();
    (lp, conn, info)
}

fn spec(s: &Scenario) -> ConnectorSpec {
    let table = Loop::new(s.clone(), LoopOptions::default())
        .unwrap()
        .spec()
        .device
        .clone()
        .unwrap();
    ConnectorSpec::from_table(&table, 2).unwrap()
}

/// The ch. 2.8 controller through the connection, in lockstep, on a device that computes the
/// map with the same operations: the trace is `smesc run`'s, bit for bit, with every readback
/// waited for (two reads late each).
#[test]
fn lockstep_through_a_device_is_smesc_run_bit_for_bit() {
    let sets: Vec<_> = ["t_end=1.5", "record_every=1"]
        .iter()
        .map(|t| smesc_sim::overrides::parse_assignment(t).unwrap())
        .collect();
    let s = scenario("").with_overrides(&sets).unwrap();
    let (device, state) = Fake::new([-1.5, -1.5]);
    state.lock().unwrap().lag_reads = 2;
    let dir = tempfile::tempdir().unwrap();
    let (lp, conn, info) = loop_over(&s, device, dir.path());
    assert_eq!(info.values, vec![-1.5, -1.5]);
    let report = lp.run(conn, info).unwrap();
    let sim = smesc_sim::run(&s, RunOptions::default()).unwrap();
    let mut csv = Vec::new();
    sim.trace.write_csv(&mut csv).unwrap();
    let trace = std::fs::read_to_string(dir.path().join("trace.csv")).unwrap();
    assert_eq!(trace, String::from_utf8(csv).unwrap());
    assert_eq!(report.summary.run.x_final, sim.summary.x_final);
    assert_eq!(report.summary.details.faults_total, 0);
    // Every sample wrote both setpoints once, and the stop wrote them once more.
    let writes = state.lock().unwrap().writes.len() as u64;
    assert_eq!(writes, 2 * report.summary.details.samples + 2);
}

/// A readback that never reaches its setpoint: every sample is a `readback` fault after the
/// settle time (the input held), and past `faults_in_a_row` the loop stops safely; the stop's
/// write reaches the device.
#[test]
fn a_readback_that_never_agrees_faults_and_stops_safely() {
    let s = scenario("[loop]\nfaults_in_a_row = 3\n");
    let (device, state) = Fake::new([-1.5, -1.5]);
    {
        let mut st = state.lock().unwrap();
        st.stuck = Some("rb2".into());
        st.values.insert("rb2".into(), 0.0);
    }
    let dir = tempfile::tempdir().unwrap();
    let (lp, conn, info) = loop_over(&s, device, dir.path());
    let started = Instant::now();
    let report = lp.run(conn, info).unwrap();
    let r = &report.summary;
    assert_eq!(r.run.stop_reason, StopReason::Faults);
    assert_eq!(r.details.faults_total, 3);
    // Three settle times of 0.05 s, and the stop's own.
    assert!(started.elapsed() < Duration::from_secs(2));
    let faults = std::fs::read_to_string(dir.path().join("faults.csv")).unwrap();
    assert_eq!(faults.matches(",readback,").count(), 3, "{faults}");
    assert!(faults.contains("readback of x2 (rb2)"), "{faults}");
    // The stop was written (the last two writes, at the held input) and not acknowledged.
    let st = state.lock().unwrap();
    let last: Vec<_> = st.writes.iter().rev().take(2).cloned().collect();
    assert_eq!(last, vec![("sp2".into(), -1.5), ("sp1".into(), -1.5)]);
    // Written, not confirmed by the readback.
    assert!(r.details.stop_delivered && !r.details.stop_acknowledged);
}

/// Readings combined by the expression and averaged: `v * i` with `v` read as 1, 2, 3, 4 and
/// `i` as 3 is y = 7.5; the setpoints of an `i16` register of 0.01 units are written rounded.
#[test]
fn readings_are_combined_averaged_and_integer_setpoints_rounded() {
    let text = r#"
[loop.plant]
kind = "modbus"
[[loop.plant.inputs]]
setpoint = "sp1"
type = "i16"
scale = 0.01
[[loop.plant.inputs]]
setpoint = "sp2"
[loop.plant.output]
readings = [{ name = "v", address = "v" }, { name = "i", address = "i" }]
expr = "v * i"
average = 4
"#;
    let spec = spec_of(text);
    let (device, state) = Fake::new([100.0, 0.5]);
    state.lock().unwrap().v_sequence = vec![1.0, 2.0, 3.0, 4.0];
    let (mut conn, info) = DeviceConnection::new(device, spec, None).unwrap();
    // 100 counts of 0.01.
    assert_eq!(info.values, vec![1.0, 0.5]);
    let r = conn
        .sample(&[0.123_4, 0.25], Instant::now() + Duration::from_secs(1))
        .unwrap();
    assert_eq!(r.y, 7.5);
    let st = state.lock().unwrap();
    assert_eq!(
        st.writes,
        vec![("sp1".to_string(), 12.0), ("sp2".to_string(), 0.25)]
    );
}

/// The measurement is a function of the readings alone: an expression of the time `t` is
/// refused, naming the key, before anything is written.
#[test]
fn an_output_expression_of_the_time_is_refused() {
    let text = r#"
[loop.plant]
kind = "modbus"
[[loop.plant.inputs]]
setpoint = "sp1"
[[loop.plant.inputs]]
setpoint = "sp2"
[loop.plant.output]
readings = [{ name = "v", address = "v" }]
expr = "v * sin(t)"
"#;
    let (device, state) = Fake::new([1.0, 0.5]);
    let Err(e) = DeviceConnection::new(device, spec_of(text), None) else {
        panic!("an expression of t was taken");
    };
    let m = e.to_string();
    assert!(
        m.contains("loop.plant.output.expr: the time `t` is not a variable here"),
        "{m}"
    );
    assert!(state.lock().unwrap().writes.is_empty());
}

/// A lost connection: the sample that finds it fails as `disconnected` (the input held, not
/// fatal); the next ones reopen it, each first waiting out the backoff when it is shorter than a
/// request's `timeout` (so that lockstep samples do not all fail before an attempt is due), the
/// wait doubling after a failed attempt; once reopened, the samples succeed.
#[test]
fn a_lost_connection_is_reopened_with_backoff() {
    let text = PLANT.replace("poll = 0.0", "poll = 0.0\nreconnect_backoff = 0.05");
    let spec = spec_of(&text);
    let (device, state) = Fake::new([0.0, 0.0]);
    let (mut conn, _) = DeviceConnection::new(device, spec, None).unwrap();
    let deadline = || Instant::now() + Duration::from_secs(1);
    conn.sample(&[0.1, 0.1], deadline()).unwrap();
    {
        let mut st = state.lock().unwrap();
        st.down_from = Some(st.requests + 1);
        st.down = 2;
    }
    let f = conn.sample(&[0.1, 0.1], deadline()).unwrap_err();
    assert_eq!((f.kind, f.fatal), (FaultKind::Disconnected, false));
    assert_eq!(state.lock().unwrap().reconnects, 0);
    // The attempt, after the backoff, fails (the outage's second request).
    let t0 = Instant::now();
    let f = conn.sample(&[0.1, 0.1], deadline()).unwrap_err();
    assert_eq!(f.kind, FaultKind::Disconnected);
    assert!(
        t0.elapsed() >= Duration::from_millis(45),
        "{:?}",
        t0.elapsed()
    );
    assert_eq!(state.lock().unwrap().reconnects, 1);
    let r = conn.sample(&[0.2, 0.1], deadline()).unwrap();
    assert_eq!(r.y, ch28(0.2, 0.1));
    assert_eq!(state.lock().unwrap().reconnects, 2);
}

/// A backoff longer than a request's `timeout` is not waited in a sample: the sample fails at
/// once, saying when the next attempt is due.
#[test]
fn a_backoff_longer_than_a_request_fails_the_sample_at_once() {
    let text = PLANT.replace(
        "poll = 0.0",
        "poll = 0.0\nreconnect_backoff = 5.0\ntimeout = 0.5",
    );
    let spec = spec_of(&text);
    let (device, state) = Fake::new([0.0, 0.0]);
    let (mut conn, _) = DeviceConnection::new(device, spec, None).unwrap();
    let deadline = || Instant::now() + Duration::from_secs(1);
    {
        let mut st = state.lock().unwrap();
        st.down_from = Some(st.requests + 1);
        st.down = 1;
    }
    assert!(conn.sample(&[0.1, 0.1], deadline()).is_err());
    let t0 = Instant::now();
    let f = conn.sample(&[0.1, 0.1], deadline()).unwrap_err();
    assert!(
        t0.elapsed() < Duration::from_millis(400),
        "{:?}",
        t0.elapsed()
    );
    assert!(f.message.contains("next attempt"), "{}", f.message);
    assert_eq!(state.lock().unwrap().reconnects, 0);
}
