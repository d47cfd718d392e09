//! The status the long commands print on standard error while they run (`--status`,
//! `--status-every`): plain lines away from a terminal when asked, JSON lines, nothing by
//! default, a line rewritten in place on a terminal; standard output unchanged. The plant is the
//! shipped Python example; every wait is bounded.

mod common;

use std::io::Read;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{assert_input_error, repo, smesc, text, tmp};

fn plant() -> String {
    format!(
        "python3 {}",
        repo().join("examples/plants/ch28_plant.py").display()
    )
}

/// `smesc loop` on the ch. 2.8 scenario and the example plant for 1 s of wall time (real time
/// at dt = 1 ms, late answers tolerated), with `extra` flags.
fn loop_args(out: &Path, extra: &[&str]) -> Vec<String> {
    let mut args: Vec<String> = [
        "loop",
        "scenarios/thesis-fig-2.8.toml",
        "--plant-cmd",
        &plant(),
        "--out",
        out.to_str().unwrap(),
        "--overwrite",
        "--set",
        "dt=0.001",
        "--set",
        "loop.t_end=1.0",
        "--set",
        "loop.pacing=realtime",
        "--set",
        "loop.reply_timeout=0.5",
        "--set",
        "loop.faults_in_a_row=100000",
    ]
    .iter()
    .map(|s| (*s).to_string())
    .collect();
    args.extend(extra.iter().map(|s| (*s).to_string()));
    args
}

fn smesc_loop(name: &str, extra: &[&str]) -> std::process::Output {
    let out = tmp(name);
    let args = loop_args(&out, extra);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    smesc(&args)
}

/// The samples of the plain status lines of `smesc loop` in `stderr`.
fn status_samples(stderr: &str) -> Vec<u64> {
    stderr
        .lines()
        .filter_map(|l| l.strip_prefix("samples "))
        .map(|l| l.split(' ').next().unwrap().parse().unwrap())
        .collect()
}

#[test]
fn loop_status_every_prints_plain_lines_of_increasing_samples_and_keeps_stdout_json() {
    let o = smesc_loop("plain", &["--status-every", "0.2", "--json"]);
    let err = text(&o.stderr);
    assert!(o.status.success(), "{err}");
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).expect("--json is JSON");
    let samples = status_samples(&err);
    // 1 s of wall time at one line per 0.2 s: the first sample's, about four more, the stop's.
    assert!(samples.len() >= 4, "{err}");
    assert!(samples.windows(2).all(|w| w[0] < w[1]), "{samples:?}");
    assert_eq!(samples[0], 1);
    assert_eq!(
        Some(*samples.last().unwrap()),
        summary["loop"]["samples"].as_u64()
    );
    let last = err.lines().rfind(|l| l.starts_with("samples ")).unwrap();
    assert!(last.ends_with("realtime  stopped: end"), "{last}");
    assert!(last.contains("t 1/1 s"), "{last}");
    assert!(!err.contains('\r'), "{err:?}");
}

#[test]
fn loop_status_json_lines_parse_with_their_keys() {
    let o = smesc_loop("json", &["--status", "json", "--status-every", "0.2"]);
    let err = text(&o.stderr);
    assert!(o.status.success(), "{err}");
    let lines: Vec<serde_json::Value> = err
        .lines()
        .filter(|l| l.starts_with('{'))
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{l}: {e}")))
        .collect();
    assert!(lines.len() >= 4, "{err}");
    for v in &lines {
        for key in [
            "samples",
            "t",
            "t_end",
            "y",
            "best_y",
            "x",
            "faults",
            "faults_in_a_row",
            "late",
            "skipped",
            "pacing",
            "elapsed_s",
            "samples_per_s",
            "stop",
        ] {
            assert!(v.get(key).is_some(), "{key} missing: {v}");
        }
        assert_eq!(v["pacing"], "realtime");
        assert_eq!(v["t_end"], 1.0);
        assert_eq!(v["x"].as_array().unwrap().len(), 2);
    }
    let samples: Vec<u64> = lines
        .iter()
        .map(|v| v["samples"].as_u64().unwrap())
        .collect();
    assert!(samples.windows(2).all(|w| w[0] < w[1]), "{samples:?}");
    let last = lines.last().unwrap();
    assert_eq!(last["stop"], "end");
    assert!(lines[..lines.len() - 1].iter().all(|v| v["stop"].is_null()));
    assert_eq!(last["t"], 1.0);
    // The ch. 2.8 map is maximized: the best is at least the last measurement.
    assert!(last["best_y"].as_f64().unwrap() >= last["y"].as_f64().unwrap());
    // The human summary on stdout, as without a status.
    let out = text(&o.stdout);
    assert!(out.contains("stopped: end (t_end = 1 s reached)"), "{out}");
    assert!(!out.contains("\"samples\""), "{out}");
}

#[test]
fn loop_without_a_terminal_or_a_flag_prints_no_status() {
    let o = smesc_loop("quiet", &["--json"]);
    let err = text(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(status_samples(&err).is_empty(), "{err}");
    assert!(!err.contains("samples"), "{err}");
    serde_json::from_slice::<serde_json::Value>(&o.stdout).expect("--json is JSON");
    let o = smesc_loop(
        "off",
        &["--status", "off", "--status-every", "0.1", "--json"],
    );
    assert!(o.status.success());
    assert!(!text(&o.stderr).contains("samples"), "{}", text(&o.stderr));
}

/// A standard error whose reader has gone (a closed pipe) fails every status write: the loop
/// runs to its end all the same, with its summary.
#[test]
fn a_closed_stderr_does_not_stop_the_loop() {
    let out = tmp("closed");
    let args = loop_args(&out, &["--status-every", "0.01"]);
    let mut child = Command::new(env!("CARGO_BIN_EXE_smesc"))
        .args(&args)
        .current_dir(repo())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stderr.take());
    let mut stdout = String::new();
    child
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut stdout)
        .unwrap();
    let start = Instant::now();
    let status = loop {
        if let Some(st) = child.try_wait().unwrap() {
            break st;
        }
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "smesc did not exit"
        );
        std::thread::sleep(Duration::from_millis(10));
    };
    assert_eq!(status.code(), Some(0), "{stdout}");
    assert!(stdout.contains("stopped: end"), "{stdout}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["stop_reason"], "end");
}

/// On a terminal (a pseudo-terminal made by `script`), the status is one line rewritten in
/// place, ended before the summary starts; `--status off` has none.
#[test]
fn loop_status_on_a_terminal_is_one_line_rewritten_in_place() {
    if Command::new("script").arg("--version").output().is_err() {
        eprintln!("no `script` here: the terminal's line is covered by the unit tests only");
        return;
    }
    let run = |name: &str, extra: &[&str]| {
        let out = tmp(name);
        let words: Vec<String> = loop_args(&out, extra)
            .iter()
            .map(|a| format!("'{}'", a.replace('\'', r"'\''")))
            .collect();
        // A wide terminal, so that the whole line fits.
        let cmd = format!(
            "stty rows 50 cols 200 2>/dev/null; {} {}",
            env!("CARGO_BIN_EXE_smesc"),
            words.join(" ")
        );
        let o = Command::new("script")
            .args(["-q", "-e", "-c", &cmd, "/dev/null"])
            .current_dir(repo())
            .stdin(Stdio::null())
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", text(&o.stdout));
        text(&o.stdout)
    };
    let tty = run("tty", &["--status-every", "0.2"]);
    let rewrites = tty.matches("\rsamples ").count() + tty.matches("\x1b[2Ksamples ").count();
    assert!(rewrites >= 3, "{tty:?}");
    // The last status, then a new line, then the summary.
    let stop = tty
        .rfind("realtime  stopped: end")
        .expect("the stop's status");
    let summary = tty
        .find("thesis-fig-2.8: monitoring with n = 2")
        .expect("the summary");
    assert!(stop < summary, "{tty:?}");
    let between = &tty[stop + "realtime  stopped: end".len()..summary];
    assert!(
        between.trim_matches(' ').starts_with("\r\n") || between.starts_with('\n'),
        "{between:?}"
    );
    let off = run("tty-off", &["--status", "off"]);
    assert!(!off.contains("samples 1  t 0/1 s"), "{off:?}");
    assert!(!off.contains("\x1b["), "{off:?}");
    assert!(
        off.contains("thesis-fig-2.8: monitoring with n = 2"),
        "{off:?}"
    );
}

#[test]
fn status_flags_out_of_range_are_input_errors() {
    let out = tmp("flags");
    let o = out.to_str().unwrap();
    for bad in ["0", "-1", "1e9", "soon"] {
        assert_input_error(
            &[
                "run",
                "scenarios/thesis-fig-2.8.toml",
                "--out",
                o,
                "--status-every",
                bad,
            ],
            "--status-every",
        );
    }
    assert_input_error(
        &[
            "run",
            "scenarios/thesis-fig-2.8.toml",
            "--out",
            o,
            "--status-every",
            "0",
        ],
        "0.01 to 86400",
    );
    assert_input_error(
        &[
            "sweep",
            "scenarios/thesis-fig-2.8.toml",
            "--out",
            o,
            "--status",
            "jsn",
        ],
        "--status jsn: expected auto, off or json",
    );
}

/// A `--json` summary without its wall-clock fields.
fn same_summary(stdout: &[u8]) -> serde_json::Value {
    let mut v: serde_json::Value = serde_json::from_slice(stdout).expect("--json is JSON");
    let m = v.as_object_mut().unwrap();
    assert!(m.remove("wall_time_s").is_some());
    assert!(m.remove("steps_per_second").is_some());
    v
}

#[test]
fn run_status_says_the_time_the_pace_and_y_and_leaves_stdout_alone() {
    let out = tmp("run");
    let o = out.to_str().unwrap();
    let base = [
        "run",
        "scenarios/thesis-fig-2.8.toml",
        "--out",
        o,
        "--set",
        "t_end=4",
        "--json",
    ];
    let quiet = smesc(&base);
    assert!(quiet.status.success(), "{}", text(&quiet.stderr));
    assert_eq!(text(&quiet.stderr), "");
    let plain = smesc(&[&base[..], &["--status-every", "0.01"]].concat());
    let err = text(&plain.stderr);
    assert!(plain.status.success(), "{err}");
    assert_eq!(same_summary(&plain.stdout), same_summary(&quiet.stdout));
    let lines: Vec<&str> = err.lines().collect();
    assert!(lines.len() >= 2, "{err}");
    assert!(
        lines
            .iter()
            .all(|l| l.starts_with("t ") && l.contains(" steps/s")),
        "{err}"
    );
    assert!(lines[0].starts_with("t 0/4 s  y -16.31"), "{err}");
    assert!(lines.last().unwrap().starts_with("t 4/4 s"), "{err}");
    assert!(lines.last().unwrap().ends_with("done"), "{err}");
    let json = smesc(&[&base[..], &["--status", "json", "--plot=svg"]].concat());
    let err = text(&json.stderr);
    assert!(json.status.success(), "{err}");
    let objects: Vec<serde_json::Value> = err
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{l}: {e}")))
        .collect();
    let ts: Vec<f64> = objects.iter().map(|v| v["t"].as_f64().unwrap()).collect();
    assert!(ts.windows(2).all(|w| w[0] <= w[1]), "{ts:?}");
    let last = objects.last().unwrap();
    assert_eq!(last["done"], true);
    assert_eq!(last["steps"], 40_000);
    assert_eq!(last["t_end"], 4.0);
    assert!(last["steps_per_s"].as_f64().unwrap() > 0.0);
    let summary: serde_json::Value = serde_json::from_slice(&json.stdout).unwrap();
    assert_eq!(last["y"], summary["y_final"]);
    assert_eq!(last["x"], summary["x_final"]);
}

#[test]
fn sweep_status_counts_the_runs() {
    let out = tmp("sweep");
    let o = smesc(&[
        "sweep",
        "scenarios/thesis-fig-2.8.toml",
        "--samples",
        "6",
        "--t-end",
        "1",
        "--threads",
        "2",
        "--out",
        out.to_str().unwrap(),
        "--json",
        "--status",
        "json",
        "--status-every",
        "0.01",
    ]);
    let err = text(&o.stderr);
    assert!(o.status.success(), "{err}");
    serde_json::from_slice::<serde_json::Value>(&o.stdout).expect("--json is JSON");
    let objects: Vec<serde_json::Value> = err
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{l}: {e}")))
        .collect();
    assert!(!objects.is_empty(), "{err}");
    assert!(objects.iter().all(|v| v["total"] == 6), "{err}");
    // Runs finish on two threads: counts may be reported out of order, never beyond the total.
    let done: Vec<u64> = objects
        .iter()
        .map(|v| v["done"].as_u64().unwrap())
        .collect();
    assert!(done.iter().all(|&d| (1..=6).contains(&d)), "{done:?}");
    assert_eq!(*done.last().unwrap(), 6);
}

#[test]
fn figures_status_names_the_figure_in_progress_and_counts_them() {
    let out = tmp("figures");
    let o = smesc(&[
        "figures",
        "--quick",
        "--format",
        "svg",
        "--out",
        out.to_str().unwrap(),
        "--status",
        "json",
        "--status-every",
        "0.01",
    ]);
    let err = text(&o.stderr);
    assert!(o.status.success(), "{err}");
    let objects: Vec<serde_json::Value> = err
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{l}: {e}")))
        .collect();
    let total = objects[0]["total"].as_u64().unwrap();
    assert!(total >= 16, "{err}");
    assert_eq!(objects[0]["done"], 0);
    assert_eq!(objects[0]["current"], "Fig. 2.6");
    let done: Vec<u64> = objects
        .iter()
        .map(|v| v["done"].as_u64().unwrap())
        .collect();
    assert!(done.windows(2).all(|w| w[0] <= w[1]), "{done:?}");
    let last = objects.last().unwrap();
    assert_eq!(last["done"], total);
    assert!(last["current"].is_null());
    // Standard output as without a status: one line per figure, then the index.
    let stdout = text(&o.stdout);
    let figures = stdout.lines().filter(|l| l.starts_with("Fig. ")).count();
    assert_eq!(figures as u64, total, "{stdout}");
    assert!(stdout.trim_end().ends_with("index.md"), "{stdout}");
}
