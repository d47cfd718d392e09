//! Hostile inputs found in review, one test each: sizes taken from the input (samples, grids,
//! files), output folders the scenario's name would put elsewhere, output folders that cannot
//! be made, long messages, and runs that diverge.

mod common;

use std::path::Path;
use std::process::{Command, Output};

use common::{assert_input_error, smesc, text, tmp};

/// Runs `smesc ARGS` in `dir`.
fn smesc_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_smesc"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("the smesc binary runs")
}

fn quadratic(name: &str, extra: &str) -> String {
    format!(
        "name = {name:?}\nt_end = 0.2\ndt = 1e-3\n\n[plant]\nkind = \"static\"\n\
         objective = \"-(x1^2 + x2^2)\"\nx0 = [-1.0, 1.0]\noptimum = [0.0, 0.0]\n\n\
         [controller]\nmethod = \"monitoring\"\n{extra}"
    )
}

#[test]
fn sweep_refuses_sample_counts_beyond_its_limit_before_allocating() {
    for n in ["1000000000000", "18446744073709551615"] {
        let o = smesc(&[
            "sweep",
            "scenarios/thesis-fig-2.8.toml",
            "--samples",
            n,
            "--out",
            tmp("samples").to_str().unwrap(),
        ]);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{n}: {err}");
        assert!(err.contains("--samples"), "{err}");
        assert!(err.contains("1..=1000000"), "the allowed range: {err}");
    }
}

#[test]
fn sweep_draws_initial_conditions_from_a_box_wider_than_f64_can_subtract() {
    let out = tmp("widebox");
    let o = smesc(&[
        "sweep",
        "scenarios/thesis-fig-2.8.toml",
        "--samples",
        "4",
        "--box=-1e308:1e308",
        "--t-end",
        "0.01",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = text(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    // Every method row has finite initial conditions inside the box.
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 4);
    for r in rows {
        let f: Vec<&str> = r.split(',').collect();
        for v in &f[3..5] {
            let x: f64 = v.parse().unwrap();
            assert!(x.is_finite() && x.abs() <= 1e308, "{r}");
        }
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn sweep_refuses_a_grid_over_its_limit_of_points() {
    let values: Vec<String> = (1..=50).map(|i| format!("0.{i:02}")).collect();
    let v = values.join(",");
    let (mu, rho, lambda) = (format!("mu={v}"), format!("rho={v}"), format!("lambda={v}"));
    let out = tmp("biggrid");
    let o = smesc(&[
        "sweep",
        "scenarios/thesis-fig-2.8.toml",
        "--samples",
        "1",
        "--grid",
        &mu,
        "--grid",
        &rho,
        "--grid",
        &lambda,
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    // 50^3 = 125000 points over the limit of 100000.
    assert!(
        err.contains("50 x 50 x 50 values make 125000 grid points"),
        "{err}"
    );
    assert!(err.contains("100000"), "{err}");
}

#[test]
fn prm_refuses_a_grid_of_ten_to_the_fifteen_points() {
    assert_input_error(
        &[
            "prm",
            "--beta",
            "0.1:10:100000",
            "--mu-prime",
            "0.001:1:100000",
            "--chi",
            "1e-6:10:100000",
            "--out",
            tmp("prm15").to_str().unwrap(),
        ],
        "--beta 0.1:10:100000",
    );
    assert_input_error(&["prm", "--beta", "1:10:1000000000000000"], "per axis");
}

#[test]
fn a_scenario_name_cannot_put_the_default_output_folder_outside_out() {
    for (i, name) in ["../../x", "/tmp/smesc-abs-name", "..", "a/../../b"]
        .iter()
        .enumerate()
    {
        let root = tmp(&format!("names-{i}"));
        let work = root.join("a").join("b");
        std::fs::create_dir_all(&work).unwrap();
        std::fs::write(work.join("s.toml"), quadratic(name, "")).unwrap();
        let o = smesc_in(&work, &["run", "s.toml"]);
        assert!(o.status.success(), "{name}: {}", text(&o.stderr));
        // Everything written is under a/b/out/, in one folder named after the scenario.
        let outs: Vec<_> = std::fs::read_dir(work.join("out"))
            .unwrap()
            .flatten()
            .map(|e| e.path())
            .collect();
        assert_eq!(outs.len(), 1, "{name}: {outs:?}");
        assert!(outs[0].join("summary.json").is_file(), "{name}: {outs:?}");
        let top: Vec<_> = std::fs::read_dir(&root).unwrap().flatten().collect();
        assert_eq!(top.len(), 1, "{name}: wrote beside a/: {top:?}");
        let in_a: Vec<_> = std::fs::read_dir(root.join("a"))
            .unwrap()
            .flatten()
            .collect();
        assert_eq!(in_a.len(), 1, "{name}: wrote beside b/: {in_a:?}");
        assert!(!Path::new("/tmp/smesc-abs-name/summary.json").exists());
        let _ = std::fs::remove_dir_all(&root);
    }
}

#[test]
fn an_output_folder_that_cannot_be_made_is_bad_input() {
    let dir = tmp("outfile");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("a-file");
    std::fs::write(&file, "x").unwrap();
    let under = file.join("sub");
    for out in [file.to_str().unwrap(), under.to_str().unwrap()] {
        for cmd in [
            vec!["run", "scenarios/thesis-fig-2.8.toml", "--out", out],
            vec![
                "sweep",
                "scenarios/thesis-fig-2.8.toml",
                "--samples",
                "1",
                "--out",
                out,
            ],
            vec!["prm", "--out", out],
        ] {
            assert_input_error(&cmd, "--out");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_half_megabyte_key_gives_a_short_message() {
    let dir = tmp("bigkey");
    std::fs::create_dir_all(&dir).unwrap();
    let key = "k".repeat(1 << 19);
    let path = dir.join("s.toml");
    std::fs::write(&path, quadratic("big", &format!("{key} = 1.0\n"))).unwrap();
    let o = smesc(&[
        "run",
        path.to_str().unwrap(),
        "--out",
        dir.join("o").to_str().unwrap(),
    ]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2));
    assert!(err.contains("controller.kkkk"), "names the key");
    // The key is quoted in at most a few hundred bytes, not three times half a megabyte.
    assert!(err.len() < 4096, "{} bytes", err.len());
    // A half-megabyte line the TOML reader cannot read is quoted as briefly.
    std::fs::write(&path, format!("name = \"{key}")).unwrap();
    let o = smesc(&["run", path.to_str().unwrap()]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2));
    assert!(err.len() < 16 * 1024, "{} bytes", err.len());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_scenario_file_larger_than_the_cap_is_refused_naming_file_and_cap() {
    let o = smesc(&["run", "/dev/zero"]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("/dev/zero"), "{err}");
    assert!(err.contains(&format!("{} bytes", 1 << 20)), "{err}");
    // Just over the cap, as a regular file.
    let dir = tmp("bigfile");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("big.toml");
    let mut body = quadratic("big", "");
    body.push_str(&"#".repeat((1 << 20) + 1 - body.len()));
    std::fs::write(&path, &body).unwrap();
    assert_input_error(&["run", path.to_str().unwrap()], "larger than the limit");
    // At the cap it is read.
    body.pop();
    std::fs::write(&path, &body).unwrap();
    let o = smesc(&[
        "run",
        path.to_str().unwrap(),
        "--out",
        dir.join("o").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Runs a scenario that must diverge: exit code 3, the message, the summary's stop reason and
/// the trace so far.
fn assert_diverges(label: &str, toml: &str, what: &str) -> serde_json::Value {
    let t_total: f64 = toml
        .lines()
        .find_map(|l| l.strip_prefix("t_end = "))
        .and_then(|v| v.parse().ok())
        .expect("the scenario gives t_end");
    let dir = tmp(&format!("diverge-{label}"));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("s.toml");
    std::fs::write(&path, toml).unwrap();
    let out = dir.join("o");
    let o = smesc(&[
        "run",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{label}: {err}");
    // "the run diverged: x1 = 3.2e9 left the bound ..." or "... diverged: y became inf ...".
    assert!(err.contains(&format!("diverged: {what}")), "{label}: {err}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["stop_reason"], "diverged", "{label}");
    let t_end = summary["t_end"].as_f64().unwrap();
    assert!(
        t_end < t_total,
        "{label}: stopped early, at {t_end} of {t_total} s"
    );
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    assert!(
        trace.lines().count() >= 2,
        "{label}: the trace so far is kept"
    );
    let _ = std::fs::remove_dir_all(&dir);
    summary
}

#[test]
fn runs_that_diverge_stop_with_exit_code_3() {
    // rho = 1e300: the first ramp step throws x past 1e9 * max(1, |x0|).
    assert_diverges("rho", &quadratic("rho", "rho = 1e300\n"), "x");
    // A gain of 1e12 on the gradient method.
    let gradient = quadratic("gain", "").replace(
        "method = \"monitoring\"",
        "method = \"gradient\"\ngain = 1e12",
    );
    assert_diverges("gain", &gradient, "x");
    // exp(exp(x1)) near x1 = 6.5 (y ~ 1e289, overflowing at 6.56): the gradient estimate
    // throws x1 to ~1e285 in one step.
    let exp = quadratic("exp", "")
        .replace("method = \"monitoring\"", "method = \"gradient\"")
        .replace("-(x1^2 + x2^2)", "exp(exp(x1))")
        .replace("x0 = [-1.0, 1.0]", "x0 = [6.5, 1.0]")
        .replace("t_end = 0.2", "t_end = 20.0")
        .replace("optimum = [0.0, 0.0]\n", "");
    let s = assert_diverges("exp", &exp, "x");
    assert_eq!(s["steps"], 2, "at the first step that leaves the bound");
}

#[test]
fn divergence_bound_is_set_by_the_scenario() {
    // The same run with the test off goes to the end; its input overflowed, so its
    // measurements are not finite from there on, and a run of mostly non-finite measurements
    // exits 3 with its summary written (README, exit codes).
    let dir = tmp("diverge-off");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("s.toml");
    let toml = format!(
        "{}\n[divergence]\nenabled = false\n",
        quadratic("off", "rho = 1e300\n")
    );
    std::fs::write(&path, toml).unwrap();
    let out = dir.join("o");
    let o = smesc(&[
        "run",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o.stderr));
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(s["stop_reason"], "end");
    assert_eq!(s["steps"], 200);
    assert!(s["measurements_finite"].as_f64().unwrap() < 0.5, "{s}");
    // A bound of 1.5 x the initial scale max(1, |x0|) = 1 stops a run whose x leaves [-1.5, 1.5]
    // on its way to the optimum at (5, 5).
    let toml = format!(
        "{}\n[divergence]\nfactor = 1.5\n",
        quadratic("tight", "rho = 50.0\nramp = 100.0\nramp_limit = 1000.0\n")
            .replace("-(x1^2 + x2^2)", "-((x1 - 5)^2 + (x2 - 5)^2)")
            .replace("optimum = [0.0, 0.0]", "optimum = [5.0, 5.0]")
            .replace("t_end = 0.2", "t_end = 2.0")
    );
    std::fs::write(&path, toml).unwrap();
    let o = smesc(&[
        "run",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(err.contains("bound |x"), "{err}");
    assert!(err.contains("1.5e0"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Runs `smesc ARGS` for at most `limit`: a command that is still going then is killed, and
/// `None` says it hung.
fn smesc_within(limit: std::time::Duration, args: &[&str]) -> Option<Output> {
    let mut child = Command::new(env!("CARGO_BIN_EXE_smesc"))
        .args(args)
        .current_dir(common::repo())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the smesc binary runs");
    let start = std::time::Instant::now();
    while start.elapsed() < limit {
        if child.try_wait().expect("wait").is_some() {
            return Some(child.wait_with_output().expect("output"));
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let _ = child.kill();
    let _ = child.wait();
    None
}

/// A FIFO nobody writes to would hold `smesc run` in `open` for ever: it is refused as not a
/// regular file, naming it, at once; so is a folder.
#[cfg(unix)]
#[test]
fn a_scenario_that_is_not_a_regular_file_is_refused_without_waiting() {
    let dir = tmp("fifo");
    std::fs::create_dir_all(&dir).unwrap();
    let fifo = dir.join("pipe.toml");
    assert!(Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    for cmd in ["run", "sweep", "compare"] {
        let o = smesc_within(
            std::time::Duration::from_secs(30),
            &[cmd, fifo.to_str().unwrap()],
        )
        .unwrap_or_else(|| panic!("smesc {cmd} of a FIFO hung"));
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("pipe.toml: is a FIFO"), "{err}");
        assert!(err.contains("must be a regular file"), "{err}");
    }
    assert_input_error(&["run", dir.to_str().unwrap()], "is a folder");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A run of 10^9 steps recording every step would write a trace of some 160 GB: it is refused
/// before it starts, naming record_every, the estimate and the flag, and writes no trace.
#[test]
fn a_trace_that_would_fill_the_disk_is_refused_before_the_run() {
    let dir = tmp("tracecap");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("long.toml");
    let long = quadratic("long", "")
        .replace("t_end = 0.2", "t_end = 1e5")
        .replace("dt = 1e-3", "dt = 1e-4\nrecord_every = 1");
    std::fs::write(&path, long).unwrap();
    let out = dir.join("o");
    for (cmd, size) in [("run", "160.0 GB"), ("compare", "800.0 GB for 5 methods")] {
        let o = smesc_within(
            std::time::Duration::from_secs(60),
            &[cmd, path.to_str().unwrap(), "--out", out.to_str().unwrap()],
        )
        .expect("refused at once, not run");
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{cmd}: {err}");
        assert!(err.contains("record_every = 1"), "{err}");
        // 10^9 + 1 rows of 10 values at 16 bytes each, for each method compared.
        assert!(err.contains(&format!("about {size}")), "{err}");
        assert!(err.contains("1000000001 rows of 10 values"), "{err}");
        assert!(!out.join("trace.csv").exists() && !out.join("monitoring").exists());
    }
    // A short run over a cap set low names the cap and the flag; at a cap it fits, it runs.
    let short = dir.join("short.toml");
    std::fs::write(&short, quadratic("short", "")).unwrap();
    let o = smesc(&[
        "run",
        short.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--max-trace-bytes",
        "2k",
    ]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    // 200 steps at record_every = 10: 21 rows of 10 values.
    assert!(err.contains("21 rows of 10 values"), "{err}");
    assert!(err.contains("cap of 2000 bytes"), "{err}");
    assert!(err.contains("--max-trace-bytes"), "{err}");
    let o = smesc(&[
        "run",
        short.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--max-trace-bytes",
        "4k",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let csv = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    assert_eq!(csv.lines().count(), 22);
    assert!(
        csv.len() <= 4000,
        "the estimate bounds the file: {} bytes",
        csv.len()
    );
    // A cap raised past the disk still stops at the free space of the output's file system:
    // 2 x 10^10 rows of 22 values are some 7 TB.
    let wide = dir.join("wide.toml");
    let x8 = (1..=8)
        .map(|i| format!("x{i}^2"))
        .collect::<Vec<_>>()
        .join(" + ");
    std::fs::write(
        &wide,
        quadratic("wide", "")
            .replace("-(x1^2 + x2^2)", &format!("-({x8})"))
            .replace("[-1.0, 1.0]", "[1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]")
            .replace(
                "optimum = [0.0, 0.0]",
                "optimum = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]",
            )
            .replace("t_end = 0.2", "t_end = 2e6")
            .replace("dt = 1e-3", "dt = 1e-4\nrecord_every = 1"),
    )
    .unwrap();
    let o = smesc_within(
        std::time::Duration::from_secs(60),
        &[
            "run",
            wide.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--max-trace-bytes",
            "1000T",
        ],
    )
    .expect("refused at once, not run");
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("free on the file system of"), "{err}");
    assert!(err.contains("about 7.0 TB"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Worker threads far past the machine are refused as a bad --threads, with the range, before
/// any thread starts.
#[test]
fn sweep_refuses_thread_counts_past_its_limit() {
    for n in ["1025", "100000", "18446744073709551616"] {
        let o = smesc_within(
            std::time::Duration::from_secs(30),
            &[
                "sweep",
                "scenarios/thesis-fig-2.8.toml",
                "--samples",
                "2",
                "--threads",
                n,
                "--out",
                tmp("threads").to_str().unwrap(),
            ],
        )
        .expect("refused at once");
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{n}: {err}");
        assert!(err.contains("--threads"), "{err}");
        if n.len() < 10 {
            assert!(err.contains("0..=1024"), "the allowed range: {err}");
        }
    }
}

/// `--out` naming a file is a bad --out for every command that takes one: exit code 2, the
/// flag named, the reason said once.
#[test]
fn an_out_that_is_a_file_is_a_bad_out_for_every_command() {
    let dir = tmp("out-is-a-file");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("a-file");
    std::fs::write(&file, "in the way").unwrap();
    let f = file.to_str().unwrap();
    let s = "scenarios/thesis-fig-2.8.toml";
    let commands: Vec<Vec<&str>> = vec![
        vec!["run", s, "--out", f],
        vec!["compare", s, "--out", f],
        vec!["sweep", s, "--samples", "2", "--out", f],
        vec!["scaling", s, "--param", "mu", "--values", "0.1", "--out", f],
        vec!["prm", "--out", f],
        vec!["figures", "--quick", "--out", f],
        vec!["merge", "scenarios", "--out", f],
        vec!["loop", s, "--plant-cmd", "true", "--out", f],
    ];
    for args in commands {
        let o = smesc(&args);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(&format!("--out {f}")), "{args:?}: {err}");
        assert!(err.lines().count() == 1, "{args:?}: {err}");
        assert!(
            err.matches("File exists").count() <= 1 && !err.contains("panicked"),
            "{args:?}: {err}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A trace that cannot be created (a folder in its place) does not lose the run: the summary
/// is written, and the exit code says the trace was not.
#[test]
fn the_summary_is_written_when_the_trace_cannot_be_created() {
    let formats: &[&str] = if cfg!(feature = "parquet") {
        &["csv", "parquet"]
    } else {
        &["csv"]
    };
    for format in formats {
        let out = tmp(&format!("tracedir-{format}"));
        std::fs::create_dir_all(out.join(format!("trace.{format}"))).unwrap();
        let o = smesc(&[
            "run",
            "scenarios/thesis-fig-2.8.toml",
            "--out",
            out.to_str().unwrap(),
            "--trace-format",
            format,
        ]);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(
            err.contains("the summary was written; the trace was not"),
            "{err}"
        );
        assert!(err.contains(&format!("trace.{format}")), "{err}");
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary["steps"], 200_000);
        assert_eq!(summary["trace_rows"], 0);
        assert!(summary["error_final"].as_f64().unwrap() < 0.1);
        let _ = std::fs::remove_dir_all(&out);
    }
}

/// A `[controller.gradient]` table with equal frequencies in a file that runs `monitoring`:
/// the run goes on, and says on standard error that the gradient method would not run.
#[test]
fn a_table_of_a_method_not_run_that_would_fail_warns() {
    let dir = tmp("warn-table");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("w.toml");
    std::fs::write(
        &path,
        quadratic("w", "[controller.gradient]\nfrequencies = [50.0, 50.0]\n"),
    )
    .unwrap();
    for cmd in [&["run"][..], &["sweep", "--samples", "2"][..]] {
        let mut args = cmd.to_vec();
        let out = dir.join("o");
        args.extend([path.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        let o = smesc(&args);
        let err = text(&o.stderr);
        assert!(o.status.success(), "{err}");
        assert!(
            err.contains("warning: ")
                && err.contains("the gradient method would not run")
                && err.contains("`controller.gradient.frequencies`"),
            "{cmd:?}: {err}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
