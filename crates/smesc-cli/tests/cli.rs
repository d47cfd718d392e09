//! The `smesc` binary as a user meets it: exit codes, files written, messages.

mod common;
use common::*;

#[test]
fn run_writes_trace_and_summary() {
    let out = tmp("run");
    let o = smesc(&[
        "run",
        "scenarios/thesis-fig-2.8.toml",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    assert!(
        stdout.contains("thesis-fig-2.8: monitoring with n = 2"),
        "{stdout}"
    );
    assert!(stdout.contains("||x - x*||"), "{stdout}");

    let csv = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    assert!(csv.starts_with("t,y,r,e,x1,x2,u1,u2,phi,direction\n"));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for key in [
        "method",
        "n",
        "steps",
        "t_end",
        "x_final",
        "y_final",
        "error_final",
        "reach_time",
    ] {
        assert!(summary.get(key).is_some(), "summary lacks {key}: {summary}");
    }
    assert_eq!(summary["method"], "monitoring");
    assert_eq!(summary["n"], 2);
    assert_eq!(summary["steps"], 200_000);
    assert!(summary["error_final"].as_f64().unwrap() < 0.1);
    let _ = std::fs::remove_dir_all(&out);
}

/// A reader that goes away before anything is printed (`smesc run ... | head -1`) does not make
/// `smesc` panic: the run ends as it would, with its files written and exit code 0, plain and
/// with `--json`.
#[test]
fn a_closed_standard_output_loses_nothing() {
    for flags in [&[][..], &["--json"][..]] {
        let out = tmp(&format!("closed-stdout{}", flags.len()));
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_smesc"))
            .args([
                "run",
                "scenarios/thesis-fig-3.2.toml",
                "--out",
                out.to_str().unwrap(),
            ])
            .args(flags)
            .current_dir(repo())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("the smesc binary runs");
        // The read end closes at once: every write to standard output fails.
        drop(child.stdout.take());
        let o = child.wait_with_output().expect("smesc ends");
        let err = text(&o.stderr);
        assert!(!err.contains("panicked"), "{flags:?}: {err}");
        assert!(o.status.success(), "{flags:?}: {err}");
        assert!(
            !err.contains("warning: standard output"),
            "{flags:?}: a closed pipe is quiet: {err}"
        );
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary["method"], "periodic-switching", "{flags:?}");
        assert!(out.join("trace.csv").exists(), "{flags:?}");
        let _ = std::fs::remove_dir_all(&out);
    }
}

#[test]
fn json_flag_prints_the_summary() {
    let out = tmp("json");
    let o = smesc(&[
        "run",
        "scenarios/thesis-fig-3.2.toml",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("stdout is JSON alone");
    assert_eq!(v["method"], "periodic-switching");
    assert_eq!(v["x_final"].as_array().unwrap().len(), 2);
    assert!(out.join("trace.csv").exists());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn the_discretization_warning_reaches_the_user() {
    let out = tmp("disc");
    let o = smesc(&[
        "run",
        "scenarios/discretization-ch3.4.toml",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    let err = text(&o.stderr);
    assert!(
        err.contains("warning:") && err.contains("eps = 0.02") && err.contains("dt <="),
        "{err}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(v["discretization"]["band_skips"].as_u64().unwrap() > 0);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_input_exits_2_with_the_file_and_key() {
    let dir = tmp("bad");
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    let good = std::fs::read_to_string(repo().join("scenarios/thesis-fig-2.8.toml")).unwrap();
    for (from, to, expect) in [
        (
            "mu = 0.1",
            "mu = -0.1",
            "key `controller.mu`: `mu` must be > 0, got -0.1",
        ),
        ("mu = 0.1", "muu = 0.1", "muu"),
        (
            "x0 = [-1.5, -1.5]",
            "x0 = [-1.5, -1.5, 0.0]",
            "plant.optimum",
        ),
    ] {
        std::fs::write(&bad, good.replace(from, to)).unwrap();
        let o = smesc(&[
            "run",
            bad.to_str().unwrap(),
            "--out",
            dir.join("o").to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(2), "{to}");
        let err = text(&o.stderr);
        assert!(
            err.starts_with("error: ") && err.contains("bad.toml") && err.contains(expect),
            "{to}: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
    let o = smesc(&["run", "no/such/file.toml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("no/such/file.toml"));
    let o = smesc(&["run"]);
    assert_eq!(o.status.code(), Some(2), "clap usage error");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_unwritable_output_folder_is_a_clear_error() {
    let o = smesc(&[
        "run",
        "scenarios/thesis-fig-2.8.toml",
        "--out",
        "/proc/smesc-cannot-write",
    ]);
    // An output folder that cannot be made is bad input, found before the run.
    assert_eq!(o.status.code(), Some(2));
    let err = text(&o.stderr);
    assert!(err.contains("/proc/smesc-cannot-write"), "{err}");
}

#[test]
fn help_teaches() {
    let o = smesc(&["run", "--help"]);
    assert!(o.status.success());
    let help = text(&o.stdout);
    assert!(
        help.contains("trace.csv") && help.contains("summary.json") && help.contains("--json"),
        "{help}"
    );
}

/// The message after `error: ` says each of its parts once: a library error that quotes its
/// cause and also returns it as its source is not printed as `X: X`.
fn assert_said_once(err: &str) {
    let line = err
        .lines()
        .find_map(|l| l.strip_prefix("error: "))
        .unwrap_or_else(|| panic!("no error line: {err}"));
    let parts: Vec<&str> = line.split(": ").map(str::trim).collect();
    for (i, part) in parts.iter().enumerate() {
        assert!(
            part.len() < 4 || !parts[i + 1..].contains(part),
            "`{part}` is said twice: {line}"
        );
    }
}

#[test]
fn scenario_errors_say_each_cause_once() {
    let dir = tmp("once-scenario");
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    let good = std::fs::read_to_string(repo().join("scenarios/thesis-fig-2.8.toml")).unwrap();
    std::fs::write(&bad, good.replace("mu = 0.1", "mu = -0.1")).unwrap();
    let bad = bad.to_str().unwrap();
    let o_dir = dir.join("o");
    let o_dir = o_dir.to_str().unwrap();
    for args in [
        &["run", bad, "--out", o_dir][..],
        &["run", "no/such/file.toml"][..],
        &["compare", bad, "--out", o_dir][..],
        &[
            "loop",
            bad,
            "--plant-cmd",
            "python3 -c pass",
            "--out",
            o_dir,
        ][..],
        &[
            "loop",
            "no/such/file.toml",
            "--plant-cmd",
            "python3 -c pass",
        ][..],
    ] {
        let o = smesc(args);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_said_once(&err);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A plant with two inputs for a scenario of one: the handshake refuses it, saying so once.
#[test]
fn a_plant_of_the_wrong_size_is_said_once() {
    let dir = tmp("once-loop");
    std::fs::create_dir_all(&dir).unwrap();
    let one = dir.join("one.toml");
    std::fs::write(
        &one,
        "name = \"one\"\nt_end = 0.01\n[plant]\nkind = \"static\"\nobjective = \"-(x1^2)\"\n\
         x0 = [0.5]\n[controller]\nmethod = \"monitoring\"\n",
    )
    .unwrap();
    let plant = format!(
        "python3 {}",
        repo().join("examples/plants/ch28_plant.py").display()
    );
    let o = smesc(&[
        "loop",
        one.to_str().unwrap(),
        "--plant-cmd",
        &plant,
        "--out",
        dir.join("o").to_str().unwrap(),
    ]);
    let err = text(&o.stderr);
    // A plant refused by the handshake: exit code 4 (docs/loop.md).
    assert_eq!(o.status.code(), Some(4), "{err}");
    assert!(
        err.contains("the plant has 2 inputs (x1, x2); the scenario expects 1"),
        "{err}"
    );
    assert_said_once(&err);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `smesc serve` on a port another socket holds: one message naming the address and the reason.
#[test]
fn serve_on_a_busy_port_is_said_once() {
    let busy = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = busy.local_addr().unwrap().port().to_string();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_smesc"))
        .args(["serve", "--host", "127.0.0.1", "--port", &port])
        .current_dir(repo())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the smesc binary runs");
    let start = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > std::time::Duration::from_secs(20) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("smesc serve listened on a port already taken");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let o = child.wait_with_output().unwrap();
    let err = text(&o.stderr);
    assert_ne!(o.status.code(), Some(0), "{err}");
    assert!(err.contains(&format!("127.0.0.1:{port}")), "{err}");
    assert_said_once(&err);
    drop(busy);
}

/// A misspelt key, method, plant kind or word: the message leads with the nearest right one,
/// and still lists what is allowed.
#[test]
fn a_misspelling_gets_the_nearest_word() {
    let dir = tmp("nearest");
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("typo.toml");
    let good = std::fs::read_to_string(repo().join("scenarios/thesis-fig-2.8.toml")).unwrap();
    for (from, to, key, hint, list) in [
        (
            "mu = 0.1",
            "muu = 0.1",
            "controller.muu",
            "did you mean `controller.mu`?",
            "ramp_limit",
        ),
        (
            "method = \"monitoring\"",
            "method = \"monitorng\"",
            "controller.method",
            "did you mean \"monitoring\"?",
            "\"bounded-es\"",
        ),
        (
            "kind = \"static\"",
            "kind = \"statc\"",
            "plant.kind",
            "did you mean \"static\"?",
            "\"chemostat\"",
        ),
        (
            "goal = \"max\"",
            "goal = \"maxx\"",
            "controller.goal",
            "did you mean \"max\"?",
            "\"min\"",
        ),
        (
            "dt = 1e-4",
            "dtt = 1e-4",
            "dtt",
            "did you mean `dt`?",
            "`divergence`",
        ),
        (
            "objective = ",
            "objectiv = ",
            "plant.objectiv",
            "did you mean `plant.objective`?",
            "x0",
        ),
    ] {
        assert!(good.contains(from), "{from}");
        std::fs::write(&bad, good.replacen(from, to, 1)).unwrap();
        let o = smesc(&[
            "run",
            bad.to_str().unwrap(),
            "--out",
            dir.join("o").to_str().unwrap(),
        ]);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{to}: {err}");
        let at = err
            .find(&format!("key `{key}`: "))
            .unwrap_or_else(|| panic!("{to}: no key `{key}`: {err}"));
        let at_hint = err
            .find(hint)
            .unwrap_or_else(|| panic!("{to}: no `{hint}`: {err}"));
        let at_list = err
            .rfind(list)
            .unwrap_or_else(|| panic!("{to}: no list with {list}: {err}"));
        assert!(
            at < at_hint && at_hint < at_list,
            "{to}: the hint leads: {err}"
        );
    }
    // Nothing near enough: no guess, the list alone.
    std::fs::write(&bad, good.replace("mu = 0.1", "zzzzqq = 0.1")).unwrap();
    let o = smesc(&["run", bad.to_str().unwrap()]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(!err.contains("did you mean"), "{err}");
    assert!(err.contains("ramp_limit"), "{err}");
    // An override is read as the file is.
    let o = smesc(&[
        "run",
        "scenarios/thesis-fig-2.8.toml",
        "--set",
        "controller.rhoo=3",
    ]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("did you mean `controller.rho`?"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Values that start with a minus sign are taken as values, with or without `=`.
#[test]
fn negative_values_need_no_equals_sign() {
    let out = tmp("negative");
    let sweep = smesc_json(&[
        "sweep",
        "scenarios/thesis-fig-2.8.toml",
        "--box",
        "-2:2",
        "--samples",
        "2",
        "--t-end",
        "0.5",
        "--threads",
        "1",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let with_equals = smesc_json(&[
        "sweep",
        "scenarios/thesis-fig-2.8.toml",
        "--box=-2:2",
        "--samples",
        "2",
        "--t-end",
        "0.5",
        "--threads",
        "1",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(sweep, with_equals);
    let runs = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    assert_eq!(runs.lines().count(), 3, "{runs}");
    // The initial conditions come from the box given, not the default -3:3.
    for row in runs.lines().skip(1) {
        let cells: Vec<&str> = row.split(',').collect();
        for x0 in &cells[3..5] {
            let x0: f64 = x0.parse().unwrap();
            assert!((-2.0..=2.0).contains(&x0), "{row}");
        }
    }
    let tune = smesc(&[
        "tune",
        "scenarios/thesis-fig-2.8.toml",
        "--box",
        "-2:2",
        "--json",
    ]);
    assert!(tune.status.success(), "{}", text(&tune.stderr));
    // A negative value reaches the study's own check, which names the flag and the range.
    let o = smesc(&[
        "scaling",
        "scenarios/thesis-fig-2.8.toml",
        "--param",
        "mu",
        "--values",
        "-0.1",
        "0.2",
        "--json",
    ]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--values: -0.1 is not > 0"), "{err}");
    let _ = std::fs::remove_dir_all(&out);
}

/// The studies name the fields they refuse (`bounds`, `samples`, `grad_bound`); the command
/// line names its flags, with the same messages as when the studies spoke of flags themselves.
#[test]
fn the_studies_refusals_name_the_flags() {
    let sweep = "scenarios/thesis-fig-2.8.toml";
    let tune = "scenarios/successors-ch2.8.toml";
    let cases: &[(&[&str], &str)] = &[
        (
            &["sweep", sweep, "--box", "3:-3"],
            "error: --box: `3:-3`: needs finite MIN <= MAX, got 3:-3",
        ),
        (
            &["sweep", sweep, "--grid", "mu"],
            "error: --grid: `mu` is not KEY=V1,V2,...",
        ),
        (
            &["sweep", sweep, "--shard", "5/5"],
            "error: --shard: `5/5`: needs N >= 1 and I from 0 to N-1, got I = 5, N = 5",
        ),
        (
            &["sweep", sweep, "--samples", "0"],
            "error: --samples: must be in 1..=1000000, got 0",
        ),
        (
            &["tune", tune, "--box=-1:1,0:1,0:2"],
            "error: --box: `-1:1,0:1,0:2`: gives 3 ranges; give one for all inputs or one per input (2)",
        ),
        (
            &["tune", tune, "--box=1:1"],
            "error: --box: input 1 needs finite bounds with lower < upper, got 1:1",
        ),
        (
            &["tune", tune, "--box=-1:1", "--probe", "1"],
            "error: --probe: needs at least 2 points per input, got 1",
        ),
        (
            &["tune", tune, "--box=-1:1", "--grad-bound=-1"],
            "error: --grad-bound: must be a finite number > 0, got -1",
        ),
        (
            &["tune", tune, "--box=-1:1", "--grad-bound", "3", "--noise=-1"],
            "error: --noise: must be a finite number >= 0, got -1",
        ),
        (
            &["tune", tune, "--box=-1:1", "--grad-bound", "3", "--method", "newton"],
            "error: --method: the rule tunes the sliding-mode methods",
        ),
        (
            &[
                "tune",
                tune,
                "--box=-1:1",
                "--grad-bound",
                "3",
                "--method",
                "periodic-switching",
                "--basin",
                "0.5",
            ],
            "error: --basin: the rule for local extrema is the monitoring function's",
        ),
        (
            &["scaling", sweep, "--param", "nonsense", "--values", "0.1,0.2"],
            "error: --param nonsense: expected mu, epsilon",
        ),
    ];
    for (args, start) in cases {
        let o = smesc(args);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.starts_with(start), "{args:?}: {err}");
    }
}
