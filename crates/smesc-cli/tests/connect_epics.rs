//! `smesc loop` on the shipped EPICS example scenario (`examples/connectors/epics.toml`)
//! against the test soft IOC over Channel Access on 127.0.0.1: the built binary, exit 0, the
//! summary written and parsed.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The connector tests' Python (`SMESC_CONNECT_PYTHON`, or `target/connect-venv` made by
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
        "no target/connect-venv: run scripts/test.sh"
    );
    eprintln!("skipped: no target/connect-venv (scripts/test.sh makes it)");
    None
}

/// The IOC, killed when dropped.
struct Ioc(std::process::Child);

impl Drop for Ioc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn smesc_loop_runs_the_epics_example_against_a_ca_ioc() {
    let Some(python) = python() else { return };
    let dir = std::env::temp_dir().join(format!("smesc-connect-epics-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let mut child = Command::new(&python)
        .arg(repo().join("crates/smesc-connect/tests/servers/epics_ca_server.py"))
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(dir.join("ioc.log")).unwrap())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let ioc = Ioc(child);
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let port: u16 = loop {
        let line = rx
            .recv_timeout(Duration::from_secs(30))
            .expect("the IOC did not say READY in 30 s");
        if let Some(p) = line.strip_prefix("READY ") {
            break p.trim().parse().unwrap();
        }
    };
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
