//! `smesc loop` on the shipped OPC UA example scenario (`examples/connectors/opcua.toml`)
//! against the test server of smesc-connect on 127.0.0.1. Bounded; loopback only.

#![cfg(feature = "opcua")]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The test servers' Python (`SMESC_CONNECT_PYTHON` or `target/connect-venv`, made by
/// scripts/test.sh); `None` outside CI when there is none.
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
        "no target/connect-venv: scripts/test.sh makes it"
    );
    eprintln!("skipped: no target/connect-venv (scripts/test.sh makes it)");
    None
}

/// The example scenario file, run for 0.5 s of its time against the server on a free port:
/// exit 0, the summary on stdout parses and says the run ended with no fault, near where the
/// controller was going, and the stop was delivered.
#[test]
fn smesc_loop_runs_the_opcua_example_against_a_server() {
    let Some(py) = python() else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("smesc-connect-opcua-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let script = repo().join("crates/smesc-connect/tests/servers/opcua_server.py");
    let mut server = Command::new(py)
        .arg(&script)
        .args(["--port", "0"])
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(dir.join("server.log")).unwrap())
        .spawn()
        .unwrap();
    let stdout = server.stdout.take().unwrap();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let port: u16 = loop {
        let line = rx
            .recv_timeout(Duration::from_secs(30))
            .unwrap_or_else(|_| {
                let _ = server.kill();
                panic!("the OPC UA server did not say READY in 30 s")
            });
        if let Some(p) = line.strip_prefix("READY ") {
            break p.trim().parse().unwrap();
        }
    };
    let out = dir.join("out");
    let result = Command::new(env!("CARGO_BIN_EXE_smesc"))
        .current_dir(repo())
        .arg("loop")
        .arg("examples/connectors/opcua.toml")
        .arg("--set")
        .arg(format!(
            "loop.plant.endpoint=\"opc.tcp://127.0.0.1:{port}/smesc/\""
        ))
        .args(["--set", "loop.t_end=0.5", "--json", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let _ = server.kill();
    let _ = server.wait();
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(0), "{stderr}");
    let summary: serde_json::Value = serde_json::from_slice(&result.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&result.stdout)));
    assert_eq!(summary["stop_reason"], "end", "{summary}");
    assert_eq!(summary["loop"]["faults_total"], 0, "{summary}");
    assert_eq!(summary["loop"]["stop_delivered"], true, "{summary}");
    let endpoint = summary["loop"]["endpoint"].as_str().unwrap();
    assert_eq!(endpoint, format!("opc.tcp://127.0.0.1:{port}/smesc/"));
    // 0.5 s at dt = 5 ms: 100 samples and the final measurement, from where the server is,
    // x0 = (-1.5, -1.5).
    assert_eq!(summary["loop"]["samples"], 101, "{summary}");
    assert_eq!(
        summary["loop"]["initial_inputs"],
        serde_json::json!([-1.5, -1.5])
    );
    assert!(out.join("trace.csv").exists());
    let _ = std::fs::remove_dir_all(&dir);
}
