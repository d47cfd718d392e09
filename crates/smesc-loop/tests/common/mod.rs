//! What the loop tests share: the ch. 2.8 scenario, an in-process plant, the Python plants.

#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use smesc_link::{Endpoint, FaultKind};
use smesc_loop::{Connection, Loop, LoopOptions, LoopReport, PlantFault, PlantInfo, Reading};
use smesc_sim::overrides::parse_assignment;
use smesc_sim::{MapSpec, RunOptions, Scenario};

pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The thesis' ch. 2.8 scenario (`scenarios/thesis-fig-2.8.toml`) with `sets` applied.
pub fn ch28(sets: &[&str]) -> Scenario {
    let s = Scenario::from_file(&repo().join("scenarios/thesis-fig-2.8.toml")).unwrap();
    with(&s, sets)
}

pub fn with(s: &Scenario, sets: &[&str]) -> Scenario {
    let parsed: Vec<_> = sets.iter().map(|t| parse_assignment(t).unwrap()).collect();
    if parsed.is_empty() {
        return s.clone();
    }
    s.with_overrides(&parsed).unwrap_or_else(|e| panic!("{e}"))
}

/// `smesc run`'s trace of `s`, as CSV text.
pub fn sim_trace(s: &Scenario) -> String {
    let out = smesc_sim::run(s, RunOptions::default()).unwrap();
    let mut csv = Vec::new();
    out.trace.write_csv(&mut csv).unwrap();
    String::from_utf8(csv).unwrap()
}

pub fn read(dir: &Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

pub fn summary_json(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&read(dir, "summary.json")).unwrap()
}

/// What an in-process plant saw.
#[derive(Clone, Debug, Default)]
pub struct Seen {
    /// Every input it was asked to apply.
    pub inputs: Vec<Vec<f64>>,
    /// The stop: inputs and reason.
    pub stop: Option<(Vec<f64>, String)>,
}

/// A plant in this process: the scenario's own map, with faults at chosen samples.
pub struct MapPlant {
    pub map: MapSpec,
    pub seen: Arc<Mutex<Seen>>,
    /// `(sample index, fault)`: the sample of that index (counted in this session) fails.
    pub faults: Vec<(u64, PlantFault)>,
    pub count: u64,
}

impl MapPlant {
    pub fn new(s: &Scenario) -> (Self, Arc<Mutex<Seen>>) {
        let seen = Arc::new(Mutex::new(Seen::default()));
        (
            Self {
                map: s.plant.map.clone(),
                seen: Arc::clone(&seen),
                faults: Vec::new(),
                count: 0,
            },
            seen,
        )
    }

    pub fn info(s: &Scenario, values: &[f64]) -> PlantInfo {
        PlantInfo::new(
            "in-process map",
            (1..=s.inputs()).map(|i| format!("x{i}")).collect(),
            values.to_vec(),
        )
    }
}

impl Connection for MapPlant {
    fn sample(&mut self, inputs: &[f64], _deadline: Instant) -> Result<Reading, PlantFault> {
        let k = self.count;
        self.count += 1;
        self.seen.lock().unwrap().inputs.push(inputs.to_vec());
        if let Some((_, f)) = self.faults.iter().find(|(i, _)| *i == k) {
            return Err(f.clone());
        }
        Ok(Reading {
            y: self.map.eval(inputs),
            degraded: false,
            clamped: false,
            round_trip: std::time::Duration::ZERO,
        })
    }

    fn stop(&mut self, inputs: &[f64], reason: &str) -> Result<(), PlantFault> {
        self.seen.lock().unwrap().stop = Some((inputs.to_vec(), reason.to_string()));
        Ok(())
    }
}

pub fn timeout_fault() -> PlantFault {
    PlantFault {
        kind: FaultKind::Timeout,
        fatal: false,
        message: "no answer".into(),
    }
}

/// Runs `s` on the in-process map plant from `x0` in `dir`.
pub fn run_in_process(s: &Scenario, dir: &Path, x0: &[f64]) -> (LoopReport, Seen) {
    let (plant, seen) = MapPlant::new(s);
    let lp = Loop::new(s.clone(), options(dir)).unwrap();
    let report = lp.run(plant, MapPlant::info(s, x0)).unwrap();
    let seen = seen.lock().unwrap().clone();
    (report, seen)
}

pub fn options(dir: &Path) -> LoopOptions {
    LoopOptions {
        out: Some(dir.to_path_buf()),
        overwrite: true,
        ..LoopOptions::default()
    }
}

pub fn python_plant() -> String {
    format!(
        "python3 {}",
        repo().join("examples/plants/ch28_plant.py").display()
    )
}

pub fn faulty(mode: &str, extra: &str) -> String {
    format!(
        "python3 {} {mode} {extra}",
        repo()
            .join("crates/smesc-link/tests/plants/faulty.py")
            .display()
    )
}

pub fn endpoint(cmd: &str) -> Option<Endpoint> {
    Some(Endpoint::command_line(cmd).unwrap())
}

/// A plant started as a TCP server on 127.0.0.1; its port, read from its first line.
pub struct TcpPlant {
    pub child: Child,
    pub port: u16,
}

impl TcpPlant {
    pub fn start(cmd: &str) -> Self {
        let Some(Endpoint::Command { argv, .. }) = endpoint(cmd) else {
            unreachable!("a command line")
        };
        let mut child = Command::new(&argv[0])
            .args(&argv[1..])
            .arg("--tcp")
            .arg("0")
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        let port = line
            .trim()
            .parse()
            .unwrap_or_else(|_| panic!("port: {line:?}"));
        Self { child, port }
    }

    pub fn addr(&self) -> String {
        format!("127.0.0.1:{}", self.port)
    }
}

impl Drop for TcpPlant {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The data rows of a trace (header and end row excluded), each split into fields.
pub fn rows(trace: &str) -> Vec<Vec<String>> {
    let mut rows: Vec<Vec<String>> = trace
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    // The end state: direction 0.
    if rows
        .last()
        .is_some_and(|r| r.last().map(String::as_str) == Some("0"))
    {
        rows.pop();
    }
    rows
}

pub fn col(trace: &str, name: &str) -> Vec<f64> {
    let header: Vec<&str> = trace.lines().next().unwrap().split(',').collect();
    let i = header.iter().position(|h| *h == name).unwrap();
    rows(trace).iter().map(|r| r[i].parse().unwrap()).collect()
}
