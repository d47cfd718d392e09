//! What the connector tests share: the Python that runs the test servers, a server process
//! that says its port and is killed when dropped, and a loop run from a scenario text.

#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use smesc_loop::{Loop, LoopError, LoopOptions, LoopReport};
use smesc_sim::Scenario;

/// The repository's root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The Python of the test servers: `SMESC_CONNECT_PYTHON`, or `target/connect-venv` (made by
/// `scripts/test.sh` from `tests/requirements.txt`). `None` outside CI when there is none (the
/// test then says so and passes); under CI (`CI` set) a missing one is a failure.
pub fn python() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("SMESC_CONNECT_PYTHON") {
        return Some(PathBuf::from(p));
    }
    let venv = root().join("target/connect-venv/bin/python");
    if venv.exists() {
        return Some(venv);
    }
    assert!(
        std::env::var_os("CI").is_none(),
        "no test environment for the connector servers: run scripts/test.sh, which makes \
         target/connect-venv"
    );
    eprintln!("skipped: no target/connect-venv (scripts/test.sh makes it)");
    None
}

/// A test server: a Python script of `tests/servers/` that prints `READY <port>` on its first
/// line of stdout once it listens on 127.0.0.1. Killed when dropped; its stderr goes to `log`.
pub struct Server {
    child: Child,
    /// The port it listens on.
    pub port: u16,
    /// Its log file (stderr).
    pub log: PathBuf,
}

impl Server {
    /// Starts `tests/servers/<script>` with `args`, with the EPICS variables of a loopback-only
    /// network, and waits up to 30 s for its `READY <port>` line.
    pub fn start(python: &Path, script: &str, args: &[&str], log: &Path) -> Server {
        let path = root()
            .join("crates/smesc-connect/tests/servers")
            .join(script);
        let mut child = Command::new(python)
            .arg(&path)
            .args(args)
            .envs(loopback_epics())
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(std::fs::File::create(log).unwrap())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {}: {e}", path.display()));
        let stdout = child.stdout.take().unwrap();
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                let _ = tx.send(line);
            }
        });
        let port = loop {
            match rx.recv_timeout(Duration::from_secs(30)) {
                Ok(line) => {
                    if let Some(p) = line.strip_prefix("READY ") {
                        break p.trim().parse().unwrap();
                    }
                }
                Err(_) => {
                    let _ = child.kill();
                    panic!(
                        "{script} did not say READY in 30 s; its log:\n{}",
                        std::fs::read_to_string(log).unwrap_or_default()
                    );
                }
            }
        };
        Server {
            child,
            port,
            log: log.to_path_buf(),
        }
    }

    /// Kills the server now (a server lost mid-run).
    pub fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }

    /// Its log so far.
    pub fn log_text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.kill();
    }
}

/// The EPICS environment of a loopback-only network (no broadcasts, no other address).
pub fn loopback_epics() -> Vec<(&'static str, &'static str)> {
    vec![
        ("EPICS_CA_ADDR_LIST", "127.0.0.1"),
        ("EPICS_CA_AUTO_ADDR_LIST", "NO"),
        ("EPICS_CAS_INTF_ADDR_LIST", "127.0.0.1"),
        ("EPICS_CAS_BEACON_ADDR_LIST", "127.0.0.1"),
        ("EPICS_CAS_AUTO_BEACON_ADDR_LIST", "NO"),
        ("EPICS_PVA_ADDR_LIST", "127.0.0.1"),
        ("EPICS_PVA_AUTO_ADDR_LIST", "NO"),
        ("EPICS_PVAS_INTF_ADDR_LIST", "127.0.0.1"),
        ("EPICS_PVAS_BEACON_ADDR_LIST", "127.0.0.1"),
        ("EPICS_PVAS_AUTO_BEACON_ADDR_LIST", "NO"),
    ]
}

/// Runs the loop of the scenario `text` (its `[loop.plant]` a device) with its output in
/// `out`, through the connector, as `smesc loop` does.
pub fn run_loop(text: &str, out: &Path) -> Result<LoopReport, LoopError> {
    let scenario = Scenario::from_toml(text, "test.toml").map_err(LoopError::ScenarioFile)?;
    let options = LoopOptions {
        out: Some(out.to_path_buf()),
        overwrite: true,
        ..LoopOptions::default()
    };
    let lp = Loop::new(scenario, options)?;
    smesc_connect::run_announced(lp, false, false)
}

/// The rows of a trace CSV as numbers, with its header.
pub fn trace(dir: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(dir.join("trace.csv")).unwrap();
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
