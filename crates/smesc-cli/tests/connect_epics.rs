//! `smesc loop` on the shipped EPICS example scenario (`examples/connectors/epics.toml`)
//! against the test soft IOC over Channel Access on 127.0.0.1: the built binary, exit 0, the
//! summary written and parsed.

mod common;
#[path = "../../smesc-connect/tests/common/server.rs"]
mod server;

use common::{repo, tmp};
use server::{python, Server};
use std::process::Command;

#[test]
fn smesc_loop_runs_the_epics_example_against_a_ca_ioc() {
    let Some(python) = python() else { return };
    let dir = tmp("example");
    std::fs::create_dir_all(&dir).unwrap();
    let ioc = Server::start(&python, "epics_ca_server.py", &[], &dir.join("ioc.log"));
    let port = ioc.port;
    let out = dir.join("out");
    // The example, at the IOC's port and with the tests' Python.
    let example = std::fs::read_to_string(repo().join("examples/connectors/epics.toml")).unwrap();
    assert!(example.contains("port = 5064") && example.contains("python = \"python3\""));
    let text = example
        .replace("port = 5064", &format!("port = {port}"))
        .replace(
            "python = \"python3\"",
            &format!("python = {:?}", python.display().to_string()),
        );
    let file = dir.join("epics.toml");
    std::fs::write(&file, text).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_smesc"))
        .current_dir(repo())
        .arg("loop")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .args([
            "--set",
            "loop.t_end=0.2",
            "--set",
            "loop.connect_timeout=30",
        ])
        .output()
        .unwrap();
    drop(ioc);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{stderr}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["stop_reason"], "end", "{s}");
    assert_eq!(s["steps"], 40);
    assert_eq!(s["loop"]["endpoint"], format!("ca://127.0.0.1:{port}"));
    assert_eq!(s["loop"]["faults_total"], 0);
    assert_eq!(s["loop"]["stop_delivered"], true);
    let _ = std::fs::remove_dir_all(&dir);
}
