//! `smesc serve` refuses options out of range before it listens: exit code 2 and a message
//! naming the flag and its range. A server that started anyway is killed after 10 s. With a
//! token, drawn or given, it answers only requests that carry it.

mod common;

use std::io::Read;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Runs `smesc serve ARGS` (on a free port); its exit code and stderr.
fn serve(args: &[&str]) -> (Option<i32>, String) {
    serve_env(args, &[])
}

/// [`serve`] with the environment variables `env` set (and `SMESC_TOKEN` unset unless given).
fn serve_env(args: &[&str], env: &[(&str, &str)]) -> (Option<i32>, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_smesc"))
        .arg("serve")
        .env_remove("SMESC_TOKEN")
        .envs(env.iter().copied())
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

#[test]
fn serve_refuses_bad_tokens_and_host_names_naming_the_flag() {
    let long = "0123456789abcdef";
    for (args, env, message) in [
        (
            &["--token", "short"][..],
            None,
            "--token: must be at least 16 characters, each a letter, a digit or one of - . _ ~; got 5 characters",
        ),
        // Off loopback too, before anything listens.
        (
            &["--host", "0.0.0.0", "--token", "abc"][..],
            None,
            "--token: must be at least 16 characters",
        ),
        (
            &[][..],
            Some("short"),
            "SMESC_TOKEN: must be at least 16 characters",
        ),
        (
            &["--view-token", "has spaces in it, and more"][..],
            None,
            "--view-token: must be at least 16 characters",
        ),
        (
            &["--token", long, "--view-token", long][..],
            None,
            "--view-token: must differ from the access token (--token)",
        ),
        (
            &["--allow-host", "lab.example", "--allow-host", "lab.example/x"][..],
            None,
            "--allow-host: must be a host name or an address, optionally with :PORT",
        ),
    ] {
        let env: Vec<(&str, &str)> = env.map(|t| ("SMESC_TOKEN", t)).into_iter().collect();
        let (code, err) = serve_env(args, &env);
        assert_eq!(code, Some(2), "{args:?} {env:?}: {err}");
        assert!(err.contains(message), "{args:?} {env:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

/// Starts `smesc serve --port 0 ARGS` and reads the lines it prints first: the address
/// (`127.0.0.1:PORT`) and the second line, if `lines` is 2.
fn started(
    args: &[&str],
    env: &[(&str, &str)],
    lines: usize,
) -> (std::process::Child, String, String) {
    use std::io::{BufRead, BufReader};
    let mut child = Command::new(env!("CARGO_BIN_EXE_smesc"))
        .args(["serve", "--port", "0"])
        .args(args)
        .env_remove("SMESC_TOKEN")
        .envs(env.iter().copied())
        .current_dir(common::repo())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("the smesc binary runs");
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut first = String::new();
    out.read_line(&mut first).unwrap();
    let addr = first
        .trim()
        .strip_prefix("smesc serve: listening on http://")
        .and_then(|a| a.strip_suffix('/'))
        .unwrap_or_else(|| panic!("{first:?}"))
        .to_string();
    let mut second = String::new();
    if lines == 2 {
        out.read_line(&mut second).unwrap();
    }
    (child, addr, second.trim().to_string())
}

/// `GET path` with the header lines `headers`; the status line and the body.
fn get(addr: &str, path: &str, headers: &str) -> String {
    use std::io::Write;
    let mut stream = std::net::TcpStream::connect(addr).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    write!(
        stream,
        "GET {path} HTTP/1.1\r\nhost: {addr}\r\nconnection: close\r\n{headers}\r\n"
    )
    .unwrap();
    let mut reply = String::new();
    stream.read_to_string(&mut reply).unwrap();
    reply
}

#[test]
fn a_bad_plant_flag_or_file_exits_2_naming_it() {
    for (args, message) in [
        (
            &["--plant", "rig"][..],
            "error: --plant: `rig` is not NAME=tcp:HOST:PORT or NAME=cmd:COMMAND",
        ),
        (
            &["--plant", "rig=udp:h:1"][..],
            "error: --plant: plant rig: `udp:h:1` is neither tcp:HOST:PORT nor cmd:COMMAND",
        ),
        (
            &[
                "--plant",
                "a=tcp:127.0.0.1:1",
                "--plant",
                "a=tcp:127.0.0.1:2",
            ][..],
            "error: --plant: plant a is named twice",
        ),
        (
            &["--plants", "no/such/plants.toml"][..],
            "error: --plants: no/such/plants.toml: cannot read",
        ),
    ] {
        let (code, err) = serve(args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.starts_with(message), "{args:?}: {err}");
    }
}

/// One HTTP/1.1 request to 127.0.0.1:`port`; the reply's body.
fn http(port: u16, method: &str, path: &str, body: &str) -> String {
    use std::io::Write;
    let mut s = std::net::TcpStream::connect(("127.0.0.1", port)).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    write!(
        s,
        "{method} {path} HTTP/1.1\r\nhost: localhost\r\nconnection: close\r\ncontent-type: application/json\r\ncontent-length: {}\r\n\r\n{body}",
        body.len()
    )
    .unwrap();
    let mut reply = String::new();
    s.read_to_string(&mut reply).unwrap();
    reply
}

#[test]
fn serve_with_a_view_token_draws_the_access_token_and_prints_the_address_to_open() {
    let (mut child, addr, open) = started(&["--view-token", "viewer-0123456789"], &[], 2);
    let token = open
        .strip_prefix(&format!("smesc serve: open http://{addr}/?token="))
        .unwrap_or_else(|| panic!("{open:?}"))
        .to_string();
    let checks = std::panic::catch_unwind(|| {
        assert_eq!(token.len(), 32, "{token}");
        assert!(token.bytes().all(|b| b.is_ascii_hexdigit()), "{token}");
        assert!(get(&addr, "/api/limits", "").starts_with("HTTP/1.1 401"));
        let ok = get(
            &addr,
            "/api/limits",
            &format!("authorization: Bearer {token}\r\n"),
        );
        assert!(ok.starts_with("HTTP/1.1 200"), "{ok}");
        let view = get(
            &addr,
            "/api/limits",
            "authorization: Bearer viewer-0123456789\r\n",
        );
        assert!(view.starts_with("HTTP/1.1 200"), "{view}");
        let open = get(&addr, &format!("/?token={token}"), "");
        assert!(open.starts_with("HTTP/1.1 303"), "{open}");
    });
    let _ = child.kill();
    let _ = child.wait();
    checks.unwrap();
}

#[test]
fn serve_takes_its_token_from_the_environment_and_does_not_print_it() {
    let token = "from-the-environment-42";
    let (mut child, addr, line) = started(&[], &[("SMESC_TOKEN", token)], 2);
    let checks = std::panic::catch_unwind(|| {
        assert!(!line.contains(token), "{line}");
        assert!(
            line.starts_with("smesc serve: requests need the token given"),
            "{line}"
        );
        assert!(get(&addr, "/api/limits", "").starts_with("HTTP/1.1 401"));
        let ok = get(
            &addr,
            "/api/limits",
            &format!(
                "cookie: smesc_token_{}={token}\r\n",
                addr.rsplit(':').next().unwrap()
            ),
        );
        assert!(ok.starts_with("HTTP/1.1 200"), "{ok}");
    });
    let _ = child.kill();
    let _ = child.wait();
    checks.unwrap();
}

#[test]
fn serve_help_documents_the_security_flags() {
    let out = common::smesc(&["serve", "--help"]);
    assert!(out.status.success());
    let help = String::from_utf8_lossy(&out.stdout);
    for needle in [
        "--allow-host <NAME>",
        "--token <TOKEN>",
        "--view-token <TOKEN>",
        "SMESC_TOKEN",
        "Authorization: Bearer TOKEN",
        "?token=",
        "Origin",
    ] {
        assert!(help.contains(needle), "{needle}: {help}");
    }
}

#[test]
fn sigterm_stops_every_live_plant_safely_then_exits_130() {
    use std::io::BufRead;
    let out = common::repo().join("target/tmp-serve-sigterm");
    let _ = std::fs::remove_dir_all(&out);
    let plant = format!(
        "p=cmd:python3 {}",
        common::repo()
            .join("examples/plants/ch28_plant.py")
            .display()
    );
    let mut child = Command::new(env!("CARGO_BIN_EXE_smesc"))
        .args(["serve", "--port", "0", "--plant", &plant, "--plants-out"])
        .arg(out.join("plain"))
        .arg("--archive")
        .arg(out.join("archive"))
        .current_dir(common::repo())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    std::io::BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let port: u16 = line
        .trim()
        .trim_end_matches('/')
        .rsplit(':')
        .next()
        .and_then(|p| p.parse().ok())
        .unwrap_or_else(|| panic!("no port in {line:?}"));
    let toml =
        std::fs::read_to_string(common::repo().join("scenarios/thesis-fig-2.8.toml")).unwrap();
    let body = serde_json::json!({ "toml": toml, "sets": ["loop.t_end=10000"] }).to_string();
    let reply = http(port, "POST", "/api/plants/p/start", &body);
    assert!(reply.starts_with("HTTP/1.1 200"), "{reply}");
    let t = Instant::now();
    while !http(port, "GET", "/api/plants/p/run", "").contains("\"samples\":1") {
        assert!(t.elapsed() < Duration::from_secs(20), "no samples");
        std::thread::sleep(Duration::from_millis(50));
    }
    let killed = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let t = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            t.elapsed() < Duration::from_secs(20),
            "still serving 20 s after SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert_eq!(status.code(), Some(130), "{err}");
    assert!(
        err.contains("smesc serve: stopped 1 live plant; exiting"),
        "{err}"
    );
    // The signal is announced as the server's, not as `smesc loop`'s.
    assert!(
        err.contains(
            "smesc serve: stopping after the sample in flight of each live plant (again to exit \
             at once)"
        ) && !err.contains("smesc loop:"),
        "{err}"
    );
    // The run is a folder of the archive, finished: no `.running` marker left.
    assert!(!out.join("plain").exists());
    let run = std::fs::read_dir(out.join("archive"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    assert!(!run.join(".running").exists());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["stop_reason"], "interrupted");
    assert_eq!(summary["loop"]["stop_status"], "acknowledged");
    let _ = std::fs::remove_dir_all(&out);
}
