//! `smesc serve` refuses options out of range before it listens: exit code 2 and a message
//! naming the flag and its range. A server that started anyway is killed after 10 s.

mod common;

use std::io::Read;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Runs `smesc serve ARGS` (on a free port); its exit code and stderr.
fn serve(args: &[&str]) -> (Option<i32>, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_smesc"))
        .arg("serve")
        .args(["--port", "0"])
        .args(args)
        .current_dir(common::repo())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the smesc binary runs");
    let t = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if t.elapsed() > Duration::from_secs(10) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("smesc serve {args:?} started serving instead of refusing");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    (status.code(), err)
}

#[test]
fn serve_options_out_of_range_exit_2_naming_the_flag_and_its_range() {
    for (args, message) in [
        (
            &["--max-steps", "0"][..],
            "--max-steps: must be at least 1, got 0",
        ),
        (
            &["--max-concurrent-runs", "0"][..],
            "--max-concurrent-runs: must be at least 1, got 0",
        ),
        (
            &["--max-connections", "0"][..],
            "--max-connections: must be at least 1, got 0",
        ),
        (
            &["--read-timeout", "0"][..],
            "--read-timeout: must be at least 1 ms",
        ),
        (
            &["--max-step-time", "0"][..],
            "--max-step-time: must be at least 1 ms",
        ),
        (
            &["--max-run-time=-5"][..],
            "--max-run-time: must be a number of seconds, at least 0.001, got -5",
        ),
        (
            &["--max-body-bytes", "100"][..],
            "--max-body-bytes: must be at least 1024 bytes",
        ),
    ] {
        let (code, err) = serve(args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains(message), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

#[test]
fn serve_outside_the_repository_lists_the_shipped_scenarios() {
    use std::io::{BufRead, BufReader, Write};
    let cwd = std::env::temp_dir().join(format!("smesc-serve-cwd-{}", std::process::id()));
    std::fs::create_dir_all(&cwd).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_smesc"))
        .args(["serve", "--port", "0"])
        .current_dir(&cwd)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the smesc binary runs");
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let addr = line
        .trim()
        .strip_prefix("smesc serve: listening on http://")
        .and_then(|a| a.strip_suffix('/'))
        .unwrap_or_else(|| panic!("{line:?}"))
        .to_string();
    let mut stream = std::net::TcpStream::connect(&addr).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    write!(
        stream,
        "GET /api/scenarios HTTP/1.1\r\nhost: localhost\r\nconnection: close\r\n\r\n"
    )
    .unwrap();
    let mut reply = String::new();
    let read = stream.read_to_string(&mut reply);
    let _ = child.kill();
    let _ = child.wait();
    let _ = std::fs::remove_dir_all(&cwd);
    read.unwrap();
    assert!(reply.starts_with("HTTP/1.1 200"), "{reply}");
    for file in [
        "thesis-fig-2.8.toml",
        "thesis-fig-3.2.toml",
        "thesis-fig-2.6-ic2.toml",
    ] {
        assert!(reply.contains(&format!("\"file\":\"{file}\"")), "{reply}");
    }

    // A folder given that is not one is still refused.
    let (code, err) = serve(&["--scenarios", "no-such-folder"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("--scenarios no-such-folder: not a folder"),
        "{err}"
    );
}
