//! The connector test servers (Python scripts of `crates/smesc-connect/tests/servers/`): the
//! Python that runs them and a server process that says its port and is killed when dropped.
//! Std only: the `smesc` binary's tests start the same servers through this file.

#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

/// The repository's root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The Python of the test servers: `SMESC_CONNECT_PYTHON`, or `target/connect-venv` (made by
/// `scripts/test.sh` from `crates/smesc-connect/tests/requirements.txt`). `None` outside CI
/// when there is none (the test then says so and passes); under CI (`CI` set) a missing one is
/// a failure.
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
    /// [`Server::start`] with the test servers' [`python`]; `None` where there is none.
    pub fn launch(script: &str, args: &[&str], log: &Path) -> Option<Server> {
        Some(Server::start(&python()?, script, args, log))
    }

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
