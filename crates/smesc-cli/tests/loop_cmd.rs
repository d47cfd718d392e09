//! `smesc loop` as a user meets it: the scenario's `[loop]` table, a `kill -9` of smesc in the
//! middle of a run and `--resume`, Ctrl-C and SIGTERM. The plant is the shipped Python example
//! (`examples/plants/ch28_plant.py`) or the misbehaving test plant of `smesc-link`. Every wait is
//! bounded; loopback only.

use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("smesc-loop-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn smesc(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_smesc"));
    c.args(args).current_dir(repo());
    c
}

fn output(args: &[&str]) -> Output {
    smesc(args).output().unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// A Python plant of the repository, `script` with `args`, as a `--plant-cmd`.
fn python_plant(script: &str, args: &str) -> String {
    let cmd = format!("python3 {} {args}", repo().join(script).display());
    cmd.trim_end().to_string()
}

fn plant() -> String {
    python_plant("examples/plants/ch28_plant.py", "")
}

/// `smesc loop SCENARIO --plant-cmd PLANT --out OUT` started with its output discarded; in a
/// process group of its own when `own_group` (a Ctrl-C at a terminal goes to the whole group).
fn spawn_loop(path: &Path, plant: &str, out: &Path, own_group: bool) -> Child {
    let mut cmd = smesc(&[
        "loop",
        path.to_str().unwrap(),
        "--plant-cmd",
        plant,
        "--out",
        out.to_str().unwrap(),
    ]);
    cmd.stdout(Stdio::null()).stderr(Stdio::null());
    if own_group {
        cmd.process_group(0);
    }
    cmd.spawn().unwrap()
}

/// The ch. 2.8 scenario with these lines appended (a `[loop]` table), written to `dir`.
fn scenario(dir: &Path, extra: &str) -> PathBuf {
    let text = std::fs::read_to_string(repo().join("scenarios/thesis-fig-2.8.toml")).unwrap();
    let path = dir.join("scenario.toml");
    std::fs::write(&path, format!("{text}\n{extra}\n")).unwrap();
    path
}

/// `smesc run`'s trace of the scenario at `path` over the loop's `t_end` (`[loop] t_end`),
/// every step recorded, as text.
fn sim_trace(path: &Path, dir: &Path, t_end: f64) -> String {
    let out = dir.join("sim");
    let o = output(&[
        "run",
        path.to_str().unwrap(),
        "--set",
        "record_every=1",
        "--set",
        &format!("t_end={t_end:?}"),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    std::fs::read_to_string(out.join("trace.csv")).unwrap()
}

fn read(dir: &Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&read(dir, "summary.json")).unwrap()
}

fn checkpoint_step(dir: &Path) -> Option<u64> {
    let t = std::fs::read_to_string(dir.join("checkpoint.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&t).ok()?;
    v["next_step"].as_u64()
}

fn rows_written(dir: &Path) -> usize {
    std::fs::read(dir.join("trace.csv")).map_or(0, |b| bytecount(&b).saturating_sub(1))
}

fn bytecount(b: &[u8]) -> usize {
    b.iter().filter(|&&c| c == b'\n').count()
}

/// Waits (at most 60 s) until the run has a checkpoint and `beyond` rows after it.
fn wait_past_checkpoint(child: &mut Child, dir: &Path, beyond: usize) -> u64 {
    let start = Instant::now();
    loop {
        assert!(
            child.try_wait().unwrap().is_none(),
            "smesc loop ended early: {}",
            read(dir, "summary.json")
        );
        if let Some(k) = checkpoint_step(dir) {
            if rows_written(dir) > k as usize + beyond {
                return k;
            }
        }
        assert!(start.elapsed() < Duration::from_secs(60), "no progress");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn signal(sig: &str, target: &str) {
    let st = Command::new("kill")
        .args([sig, "--", target])
        .status()
        .unwrap();
    assert!(st.success(), "kill {sig} {target}");
}

fn wait(child: &mut Child) -> std::process::ExitStatus {
    let start = Instant::now();
    loop {
        if let Some(st) = child.try_wait().unwrap() {
            return st;
        }
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "smesc did not exit"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// `smesc run` reads the same file and ignores `[loop]`, typo and all; `smesc loop` checks
/// it: the typo is an input error naming the key (exit code 2).
#[test]
fn run_ignores_the_loop_table_and_loop_names_a_typo() {
    let dir = tmp("typo");
    let path = scenario(&dir, "[loop]\nreply_timout = 1.0");
    let out = dir.join("out");
    let o = output(&[
        "run",
        path.to_str().unwrap(),
        "--set",
        "t_end=0.1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let o = output(&["loop", path.to_str().unwrap(), "--plant-cmd", &plant()]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("loop.reply_timout"), "{err}");
    let o = output(&[
        "loop",
        "scenarios/thesis-fig-2.8.toml",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--plant-cmd"), "{err}");
}

/// A `kill -9` of smesc in the middle of a lockstep run loses nothing that was written: every
/// row of the trace is whole and is the simulation's row (bit for bit), at least up to the last
/// checkpoint. `--resume` then moves the rows written after the checkpoint aside and finishes
/// the run, whose trace is the uninterrupted run's.
#[test]
fn kill_9_mid_run_then_resume_continues_the_same_trace() {
    let dir = tmp("kill9");
    let path = scenario(
        &dir,
        "[loop]\nt_end = 3.0\ncheckpoint_every = 0.1\nplant_log = \"plant.log\"",
    );
    let out = dir.join("out");
    let mut child = spawn_loop(&path, &plant(), &out, false);
    let k = wait_past_checkpoint(&mut child, &out, 200);
    child.kill().unwrap(); // SIGKILL
    let st = wait(&mut child);
    assert_eq!(std::os::unix::process::ExitStatusExt::signal(&st), Some(9));

    let sim = sim_trace(&path, &dir, 3.0);
    let sim_lines: Vec<&str> = sim.lines().collect();
    let written = read(&out, "trace.csv");
    assert!(written.ends_with('\n'), "a row was cut");
    let lines: Vec<&str> = written.lines().collect();
    assert!(lines.len() > k as usize + 200);
    assert_eq!(
        lines[..],
        sim_lines[..lines.len()],
        "the rows written are the run's"
    );
    assert!(
        !out.join("summary.json").exists(),
        "killed: no summary of a stop that did not happen"
    );

    let o = output(&[
        "loop",
        "--resume",
        out.to_str().unwrap(),
        "--plant-cmd",
        &plant(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(
        read(&out, "trace.csv"),
        sim,
        "the resumed run is the uninterrupted one"
    );
    let aside = read(&out, &format!("trace.after-step-{k}.csv"));
    let aside: Vec<&str> = aside.lines().collect();
    assert_eq!(aside[0], sim_lines[0], "the header");
    assert_eq!(aside[1..], sim_lines[1 + k as usize..lines.len()]);
    let s = summary(&out);
    assert_eq!(s["stop_reason"], "end");
    assert_eq!(s["steps"], 30_000);
    assert_eq!(s["loop"]["resumed_at_step"], k);
    assert_eq!(s["loop"]["sessions"], 2);
    assert_eq!(
        s["loop"]["rows_moved_aside"],
        (lines.len() - 1 - k as usize) as u64
    );
}

/// Ctrl-C at the terminal (SIGINT to smesc's whole process group) stops the loop safely: the
/// plant, in a group of its own, is still there to receive its stop at the last input; smesc
/// exits 130 with the summary and a checkpoint, and `--resume` finishes the same run.
#[test]
fn ctrl_c_stops_safely_and_resume_finishes_the_run() {
    let dir = tmp("sigint");
    let record = dir.join("stop-received.json");
    let faulty = python_plant(
        "crates/smesc-link/tests/plants/faulty.py",
        &format!("ok --record {}", record.display()),
    );
    let path = scenario(&dir, "[loop]\nt_end = 2.0\ncheckpoint_every = 0.1");
    let out = dir.join("out");
    let mut child = spawn_loop(&path, &faulty, &out, true);
    wait_past_checkpoint(&mut child, &out, 100);
    signal("-INT", &format!("-{}", child.id()));
    let st = wait(&mut child);
    assert_eq!(st.code(), Some(130));
    let s = summary(&out);
    assert_eq!(s["stop_reason"], "interrupted");
    assert_eq!(s["loop"]["stop_delivered"], true, "{s}");
    assert_eq!(s["loop"]["final_measured"], false);
    assert_eq!(s["loop"]["stop_acknowledged"], true, "{s}");
    let stop: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
    // The plant is left at the last input it was sampled at: the trace's last sample.
    let trace = read(&out, "trace.csv");
    let last: Vec<f64> = trace
        .lines()
        .rev()
        .find(|l| !l.ends_with(",0"))
        .unwrap()
        .split(',')
        .skip(4)
        .take(2)
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(stop["inputs"], serde_json::json!(last));
    assert_eq!(stop["kind"], "interrupted");
    assert!(
        stop["reason"].as_str().unwrap().starts_with("interrupted"),
        "{stop}"
    );

    let o = output(&[
        "loop",
        "--resume",
        out.to_str().unwrap(),
        "--plant-cmd",
        &plant(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(read(&out, "trace.csv"), sim_trace(&path, &dir, 2.0));
    assert_eq!(summary(&out)["loop"]["rows_moved_aside"], 0);
}

/// SIGTERM (a service manager stopping smesc) is a safe stop too.
#[test]
fn sigterm_stops_safely() {
    let dir = tmp("sigterm");
    let path = scenario(&dir, "[loop]\nt_end = 2.0\non_stop = \"initial\"");
    let out = dir.join("out");
    let mut child = spawn_loop(&path, &plant(), &out, false);
    let start = Instant::now();
    while rows_written(&out) < 1000 {
        assert!(start.elapsed() < Duration::from_secs(60) && child.try_wait().unwrap().is_none());
        std::thread::sleep(Duration::from_millis(20));
    }
    signal("-TERM", &child.id().to_string());
    assert_eq!(wait(&mut child).code(), Some(130));
    let s = summary(&out);
    assert_eq!(s["stop_reason"], "interrupted");
    assert_eq!(s["loop"]["stop_inputs"], serde_json::json!([-1.5, -1.5]));
    assert_eq!(s["loop"]["stop_delivered"], true);
}

/// Ctrl-C while the plant has not answered its handshake (which may take a day here): smesc
/// exits at once with status 130, nothing sent to the plant's inputs.
#[test]
fn ctrl_c_during_the_handshake_exits_at_once() {
    let dir = tmp("sigint-handshake");
    let log = dir.join("plant.jsonl");
    let mute = python_plant(
        "crates/smesc-loop/tests/plants/recorder.py",
        &format!("--log {} --mute", log.display()),
    );
    let path = scenario(&dir, "[loop]\nhandshake_timeout = 86400");
    let out = dir.join("out");
    let mut child = spawn_loop(&path, &mute, &out, true);
    // The plant has read the hello: smesc waits for its answer.
    let start = Instant::now();
    while !std::fs::read_to_string(&log).is_ok_and(|t| t.contains("hello")) {
        assert!(start.elapsed() < Duration::from_secs(30), "no hello sent");
        std::thread::sleep(Duration::from_millis(20));
    }
    signal("-INT", &format!("-{}", child.id()));
    let signalled = Instant::now();
    let st = wait(&mut child);
    let took = signalled.elapsed();
    assert_eq!(st.code(), Some(130));
    assert!(took < Duration::from_millis(500), "{took:?}");
    assert!(!std::fs::read_to_string(&log).unwrap().contains("sample"));
}
