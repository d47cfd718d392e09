//! `smesc loop` on the shipped Modbus example scenario (`examples/connectors/modbus.toml`)
//! against the connector tests' Modbus server on 127.0.0.1, as a user runs it.

mod common;
#[path = "../../smesc-connect/tests/common/server.rs"]
mod server;

use common::{repo, tmp};
use server::Server;
use std::process::Command;

#[test]
fn smesc_loop_runs_the_modbus_example_against_a_server() {
    let dir = tmp("example");
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("server.log");
    let Some(server) = Server::launch("modbus_server.py", &["--port", "0"], &log) else {
        return;
    };
    let port = server.port;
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
