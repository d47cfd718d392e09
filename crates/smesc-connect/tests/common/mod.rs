//! What the connector tests share: the test servers (`server.rs`), the ch. 2.8 plant and
//! controller of their scenarios, a loop run from a scenario text (plain, probed for its
//! readback latency, or against the stdio plant), `smesc run` of the same text to compare with,
//! the files a run writes, and the checks of a faulted run.

#![allow(dead_code)]

mod server;

use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

pub use server::*;
use smesc_connect::{Device, DeviceConnection};
use smesc_loop::{Connection, Loop, LoopError, LoopOptions, LoopReport, PlantFault, Reading};
use smesc_sim::{Scenario, StopReason};

/// The `[plant]` and `[controller]` tables of scenarios/thesis-fig-2.8.toml, `controller` more
/// lines of `[controller]`.
pub fn ch28_tables(controller: &str) -> String {
    format!(
        r#"
[plant]
kind = "static"
objective = "-(x1^2 + (x2 - x1^2)^2)"
x0 = [-1.5, -1.5]
optimum = [0.0, 0.0]

[controller]
method = "monitoring"
goal = "max"
period = 1.0
ramp = 3.0
ramp_limit = 5.0
lambda = 1.0
mu = 0.1
rho = 5.0
initial_sign = -1.0
{controller}
"#
    )
}

/// The options of a run into `out` (overwritten).
pub fn options(out: &Path) -> LoopOptions {
    LoopOptions {
        out: Some(out.to_path_buf()),
        overwrite: true,
        ..LoopOptions::default()
    }
}

/// Runs the loop of the scenario `text` (its `[loop.plant]` a device) with its output in
/// `out`, through the connector, as `smesc loop` does.
pub fn run_loop(text: &str, out: &Path) -> Result<LoopReport, LoopError> {
    let scenario = Scenario::from_toml(text, "test.toml").map_err(LoopError::ScenarioFile)?;
    let lp = Loop::new(scenario, options(out))?;
    smesc_connect::run_announced(lp, false, false)
}

/// `smesc run` of the scenario `text`, recording its trace.
pub fn sim(text: &str) -> smesc_sim::RunOutput {
    let s = Scenario::from_toml(text, "test.toml").unwrap();
    smesc_sim::run(&s, smesc_sim::RunOptions::default()).unwrap()
}

/// A run's trace as the CSV `trace.csv` holds.
pub fn csv(run: &smesc_sim::RunOutput) -> String {
    let mut csv = Vec::new();
    run.trace.write_csv(&mut csv).unwrap();
    String::from_utf8(csv).unwrap()
}

/// `smesc run`'s trace of the scenario `text`, as CSV.
pub fn sim_trace(text: &str) -> String {
    csv(&sim(text))
}

/// The rows of a trace CSV text as numbers, with its header.
pub fn parse_trace(text: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    (header, rows)
}

/// The rows of the trace CSV in `dir` as numbers, with its header.
pub fn trace(dir: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    parse_trace(&std::fs::read_to_string(dir.join("trace.csv")).unwrap())
}

/// The faults log of the run in `dir` (empty where there is none).
pub fn faults_csv(dir: &Path) -> String {
    std::fs::read_to_string(dir.join("faults.csv")).unwrap_or_default()
}

/// The run stopped for `reason`.
pub fn assert_stopped(report: &LoopReport, reason: StopReason) {
    let (r, d) = (&report.summary.run, &report.summary.details);
    assert_eq!(r.stop_reason, reason, "{}", d.stop_detail);
}

/// The run stopped for its faults, `n` of them of `kind`.
pub fn assert_faults_stop(report: &LoopReport, kind: &str, n: u64) {
    assert_stopped(report, StopReason::Faults);
    let d = &report.summary.details;
    assert_eq!(d.faults.get(kind).copied(), Some(n), "{:?}", d.faults);
}

/// The device's connection, with the largest readback latency it saw kept where the test can
/// read it once the loop has consumed the connection.
struct Probe {
    inner: DeviceConnection<Box<dyn Device>>,
    latency: Arc<Mutex<Duration>>,
}

impl Connection for Probe {
    fn sample(&mut self, inputs: &[f64], deadline: Instant) -> Result<Reading, PlantFault> {
        let r = self.inner.sample(inputs, deadline);
        *self.latency.lock().unwrap() = self.inner.readback_latency_max();
        r
    }
    fn stop(&mut self, inputs: &[f64], reason: &str) -> Result<(), PlantFault> {
        self.inner.stop(inputs, reason)
    }
}

/// A run through a probed connection.
pub struct Probed {
    pub report: LoopReport,
    /// The largest readback latency of its samples.
    pub latency: Duration,
    /// The wall clock of opening the connection, and of the run after it.
    pub opening: Duration,
    pub running: Duration,
}

impl Probed {
    /// Samples per second of the run's wall clock (`with_opening`: from before the connection
    /// opens).
    pub fn rate(&self, with_opening: bool) -> f64 {
        let wall = if with_opening {
            self.opening + self.running
        } else {
            self.running
        };
        self.report.summary.details.samples as f64 / wall.as_secs_f64()
    }
}

/// Runs `text` (as [`run_loop`]) through a connection that keeps its readback latency.
pub fn run_probed(text: &str, out: &Path) -> Probed {
    let s = Scenario::from_toml(text, "test.toml").unwrap();
    let lp = Loop::new(s, options(out)).unwrap();
    let started = Instant::now();
    let (inner, info) = smesc_connect::open(&lp).unwrap();
    let opening = started.elapsed();
    let latency = Arc::new(Mutex::new(Duration::ZERO));
    let probe = Probe {
        inner,
        latency: Arc::clone(&latency),
    };
    let started = Instant::now();
    let report = lp.run(probe, info).unwrap();
    let running = started.elapsed();
    let latency = *latency.lock().unwrap();
    Probed {
        report,
        latency,
        opening,
        running,
    }
}

/// Runs the scenario `text` without its `[loop.plant]` table, against the stdio plant
/// examples/plants/ch28_plant.py run by `python`: the report and the samples per second (from
/// before the loop is made to its summary).
pub fn run_stdio(text: &str, python: &str, out: &Path) -> (LoopReport, f64) {
    let head = &text[..text.find("[loop.plant]").unwrap()];
    let s = Scenario::from_toml(head, "test.toml").unwrap();
    let cmd = format!(
        "{python} {}",
        root().join("examples/plants/ch28_plant.py").display()
    );
    let started = Instant::now();
    let report = Loop::new(s, options(out))
        .unwrap()
        .run_link(Some(smesc_link::Endpoint::command_line(&cmd).unwrap()))
        .unwrap();
    let rate = report.summary.details.samples as f64 / started.elapsed().as_secs_f64();
    (report, rate)
}
