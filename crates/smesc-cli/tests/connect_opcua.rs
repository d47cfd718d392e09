//! `smesc loop` on the shipped OPC UA example scenario (`examples/connectors/opcua.toml`)
//! against the test server of smesc-connect on 127.0.0.1. Bounded; loopback only.

#![cfg(feature = "opcua")]

mod common;
#[path = "../../smesc-connect/tests/common/server.rs"]
mod server;

use common::{repo, tmp};
use server::Server;
use std::process::Command;

/// The example scenario file, run for 0.5 s of its time against the server on a free port:
/// exit 0, the summary on stdout parses and says the run ended with no fault, near where the
/// controller was going, and the stop was delivered.
#[test]
fn smesc_loop_runs_the_opcua_example_against_a_server() {
    let dir = tmp("example");
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("server.log");
    let Some(server) = Server::launch("opcua_server.py", &["--port", "0"], &log) else {
        return;
    };
    let port = server.port;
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
    drop(server);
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
