//! `smesc loop` on the shipped Modbus example scenario (`examples/connectors/modbus.toml`)
//! against the connector tests' Modbus server on 127.0.0.1, as a user runs it.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The Python of the connector servers (`target/connect-venv`, made by scripts/test.sh).
fn python() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("SMESC_CONNECT_PYTHON") {
        return Some(PathBuf::from(p));
    }
    let venv = repo().join("target/connect-venv/bin/python");
    if venv.exists() {
        return Some(venv);
    }
    assert!(
        std::env::var_os("CI").is_none(),
        "no target/connect-venv: run scripts/test.sh, which makes it"
    );
    eprintln!("skipped: no target/connect-venv (scripts/test.sh makes it)");
    None
}

/// A child killed when dropped.
struct Killed(std::process::Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn smesc_loop_runs_the_modbus_example_against_a_server() {
    let Some(py) = python() else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("smesc-connect-modbus-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let mut child = Command::new(py)
        .arg(repo().join("crates/smesc-connect/tests/servers/modbus_server.py"))
        .args(["--port", "0"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(dir.join("server.log")).unwrap())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let server = Killed(child);
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let port: u16 = loop {
        let line = rx
            .recv_timeout(Duration::from_secs(30))
            .expect("the Modbus server said READY within 30 s");
        if let Some(p) = line.strip_prefix("READY ") {
            break p.trim().parse().unwrap();
        }
    };
    let out = dir.join("run");
    let o = Command::new(env!("CARGO_BIN_EXE_smesc"))
        .current_dir(repo())
        .args(["loop", "examples/connectors/modbus.toml", "--out"])
        .arg(&out)
        .args([
            "--set",
            &format!("loop.plant.port={port}"),
            "--set",
            "t_end=0.5",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{stderr}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["stop_reason"], "end", "{summary}");
    assert_eq!(
        summary["loop"]["endpoint"],
        format!("modbus://127.0.0.1:{port}/1")
    );
    // 100 samples at dt = 5e-3 and the final measurement, none failed.
    assert_eq!(summary["loop"]["samples"], 101, "{summary}");
    assert_eq!(summary["loop"]["faults_total"], 0, "{summary}");
    drop(server);
    let _ = std::fs::remove_dir_all(&dir);
}
