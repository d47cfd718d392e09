//! `smesc tune` and `smesc bench-suite` end to end: the JSON they print, the tuned scenario
//! `tune` writes, and the exit code 2 for bad input.

mod common;

use common::{smesc, smesc_json, text, tmp};

#[test]
fn tune_prints_each_gain_with_its_condition_and_writes_a_scenario_that_runs() {
    let dir = tmp("tune");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("tuned.toml");
    let v = smesc_json(&[
        "tune",
        "scenarios/successors-ch2.8.toml",
        "--box=-1.5:1.5",
        "--json",
        "--write",
        file.to_str().unwrap(),
    ]);
    assert_eq!(v["method"], "periodic-switching");
    let keys: Vec<&str> = v["choices"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["key"].as_str().unwrap())
        .collect();
    assert_eq!(keys, ["epsilon", "rho", "ramp", "lambda", "period"]);
    assert!((v["probe"]["grad_max"].as_f64().unwrap() - 25.5).abs() < 1e-6);
    let rho = v["choices"][1]["value"].as_f64().unwrap();
    assert!((rho - 0.1 / (1.25 * 25.5e-4)).abs() < 1e-6);
    let run = smesc_json(&[
        "run",
        file.to_str().unwrap(),
        "--json",
        "--out",
        dir.join("run").to_str().unwrap(),
        "--set",
        "t_end=2.0",
    ]);
    assert_eq!(run["method"], "periodic-switching");
    assert!(run["error_final"].as_f64().unwrap() < 0.1);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn tune_method_hybrid_prints_the_search_the_local_law_and_the_detector() {
    let dir = tmp("tune-hybrid");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("tuned.toml");
    let args = [
        "tune",
        "scenarios/hybrid-ch2.8.toml",
        "--method",
        "hybrid",
        "--box=-1.5:1.5",
    ];
    let mut json = args.to_vec();
    json.extend(["--json", "--write", file.to_str().unwrap()]);
    let v = smesc_json(&json);
    assert_eq!(v["method"], "hybrid");
    let choices = v["choices"].as_array().unwrap();
    let keys: Vec<&str> = choices.iter().map(|c| c["key"].as_str().unwrap()).collect();
    assert_eq!(
        keys,
        [
            "mu",
            "rho",
            "ramp",
            "lambda",
            "period",
            "oscillation_size",
            "gain",
            "settle_range"
        ]
    );
    let value = |key: &str| {
        choices.iter().find(|c| c["key"] == key).unwrap()["value"]
            .as_f64()
            .unwrap()
    };
    assert!((value("mu") - 25.5 * 3.0 / 72.0).abs() < 1e-6);
    assert!((value("gain") - 3.0 / (25.5 * 0.0025)).abs() < 1e-4);
    assert!((value("settle_range") - 0.883883).abs() < 1e-6);
    assert!(choices
        .iter()
        .all(|c| !c["condition"].as_str().unwrap().is_empty()));
    // The text report: one line per choice, with its condition.
    let o = smesc(&args);
    assert_eq!(o.status.code(), Some(0));
    let out = text(&o.stdout);
    assert!(
        out.contains("  gain     = 47.06        D / (L a^2)"),
        "{out}"
    );
    assert!(out.contains("  settle_range = 0.8839"), "{out}");
    let run = smesc_json(&[
        "run",
        file.to_str().unwrap(),
        "--json",
        "--out",
        dir.join("run").to_str().unwrap(),
    ]);
    assert_eq!(run["method"], "hybrid");
    // Measured: 410 steps from (-1.5, -1.5).
    let steps = run["reach_time"].as_f64().unwrap() / 1e-4;
    assert!(steps < 450.0, "{steps}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_tuning_input_exits_2_naming_the_option() {
    let o = smesc(&[
        "tune",
        "scenarios/successors-ch2.8.toml",
        "--box=-1.5:1.5",
        "--grad-bound=-1",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("--grad-bound"),
        "{}",
        text(&o.stderr)
    );
    let o = smesc(&["tune", "scenarios/bench-pv.toml", "--box=0:30"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("--grad-bound"),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn bench_suite_prints_a_leaderboard() {
    let v = smesc_json(&[
        "bench-suite",
        "--horizon",
        "short",
        "--methods",
        "newton,monitoring",
        "--json",
    ]);
    let rows = v.as_array().unwrap();
    assert!(rows
        .iter()
        .any(|r| r["problem"] == "oxictl" && r["method"] == "newton"));
    assert!(rows
        .iter()
        .all(|r| r["method"] == "newton" || r["method"] == "monitoring"));
}

#[test]
fn a_run_stopped_by_divergence_has_no_tracking_loss_and_fails() {
    // Newton's Riccati filter diverges on the PV plant at 11.36 s of 30: the run never reaches
    // the last fifth, so it has no tail to score, and it counts as a failure. (The PV problem
    // alone, in a folder of its own: Newton on the steering problems' 100 inputs takes long.)
    let dir = tmp("suite-pv");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(
        common::repo().join("benchmarks/pv-kc200gt.toml"),
        dir.join("pv-kc200gt.toml"),
    )
    .unwrap();
    let v = smesc_json(&[
        "bench-suite",
        "--dir",
        dir.to_str().unwrap(),
        "--horizon",
        "full",
        "--methods",
        "newton",
        "--json",
    ]);
    let pv = v
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["problem"] == "pv-kc200gt")
        .unwrap();
    assert_eq!(pv["runs"], 1, "{pv}");
    assert_eq!(pv["successes"], 0, "{pv}");
    assert_eq!(pv["diverged"], 1, "{pv}");
    assert!(pv["tracking_loss"].is_null(), "{pv}");
}

#[test]
fn tune_on_a_plant_with_dynamics_emits_only_settings_its_own_conditions_accept() {
    // The ch. 4 LTI plant, |dh/dz_i| <= 12 over the box, settling in 0.4 s: rho is small
    // (0.0167), so the ch. 3.4 lambda = 5 would make sliding need |dh/dx_i| > 301.
    let v = smesc_json(&[
        "tune",
        "scenarios/thesis-ch4-s1.toml",
        "--box=-4:4",
        "--grad-bound",
        "12",
        "--settling-time",
        "0.4",
        "--json",
    ]);
    let value = |key: &str| {
        v["choices"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["key"] == key)
            .unwrap_or_else(|| panic!("no {key}: {v}"))["value"]
            .as_f64()
            .unwrap()
    };
    let (rho, p, lambda) = (value("rho"), value("ramp"), value("lambda"));
    assert!((rho - 0.1 / (1.25 * 12.0 * 0.4)).abs() < 1e-9, "{v}");
    // The sliding condition holds where |dh/dx_i| > (p + lambda) / rho, at most L / 2 = 6.
    assert!((p + lambda) / rho <= 6.0, "{v}");
    assert!(lambda <= p, "{v}");
    let checks = v["checks"].as_array().expect("the self-check");
    let names: Vec<&str> = checks
        .iter()
        .map(|c| c["condition"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "noise band",
            "discretization band",
            "sliding condition",
            "switching interval",
            "sub-interval"
        ]
    );
    assert!(checks.iter().all(|c| c["holds"] == true), "{v}");
    // The monitoring function on a steeper map: its switchings would come faster than the
    // plant settles, and tune refuses, naming the condition and its numbers.
    let o = smesc(&[
        "tune",
        "scenarios/thesis-ch4-s1.toml",
        "--method",
        "monitoring",
        "--box=-4:4",
        "--grad-bound",
        "100",
        "--settling-time",
        "0.4",
    ]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("switching interval"), "{err}");
    assert!(err.contains(">= the lag tau = 0.4 s"), "{err}");
    assert!(
        o.stdout.is_empty(),
        "no settings are printed: {}",
        text(&o.stdout)
    );
}

#[test]
fn tune_removes_a_ramp_limit_its_probe_contradicts_and_says_so() {
    let dir = tmp("tune-limit");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("limit.toml");
    // A maximum of 2.05 at (0.5, -0.3), and a reference saturated at 0.
    std::fs::write(
        &file,
        "name = \"limited\"\nt_end = 3.0\n[plant]\nkind = \"static\"\nobjective = \"2.05 - (x1 - 0.5)^2 - (x2 + 0.3)^2\"\nx0 = [-1.5, 1.5]\noptimum = [0.5, -0.3]\n[controller]\nmethod = \"monitoring\"\ngoal = \"max\"\nramp_limit = 0.0\ninitial_sign = 1.0\n",
    )
    .unwrap();
    let tuned = dir.join("tuned.toml");
    let o = smesc(&[
        "tune",
        file.to_str().unwrap(),
        "--box=-2:2",
        "--write",
        tuned.to_str().unwrap(),
    ]);
    let out = text(&o.stdout);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        out.contains("removed ramp_limit = 0.0: the reference would saturate at 0, below the best y the probe measured (1.710 at [0, 0]); the written scenario does not saturate it"),
        "{out}"
    );
    assert!(
        out.contains("kept goal = \"max\": not a value the rule sets"),
        "{out}"
    );
    let written = std::fs::read_to_string(&tuned).unwrap();
    assert!(!written.contains("ramp_limit"), "{written}");
    let run = smesc_json(&[
        "run",
        tuned.to_str().unwrap(),
        "--json",
        "--out",
        dir.join("run").to_str().unwrap(),
    ]);
    // With the limit at 0 it stalled at y = -0.21, 1.5 from x*; without it y ends within 0.05
    // of 2.05. The switching law's limit cycle would reach sqrt(2) 160 * 0.1 / 71.7 = 0.32 at
    // the discretization's rho; the rule lowers rho to 50.7, where it reaches the tolerance
    // 0.1 (the report's bound). Measured: 0.014 from x*, within 0.1 for good from 0.17 s.
    assert!(run["y_error_final"].as_f64().unwrap() < 0.05, "{run}");
    assert!(run["error_final"].as_f64().unwrap() < 0.05, "{run}");
    assert!(run["reach_time"].as_f64().unwrap() < 0.5, "{run}");
    assert!(
        out.contains("predicted final error: at most 0.1000"),
        "{out}"
    );
    assert!(
        out.contains("lowered from 160.0000 (at which it would reach 0.3157)"),
        "{out}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn tune_probes_ten_inputs_on_a_latin_hypercube_and_names_the_flags_when_a_grid_is_too_big() {
    let dir = tmp("tune-ten");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("ten.toml");
    let terms: Vec<String> = (1..=10).map(|i| format!("(x{i} - 0.5)^2")).collect();
    std::fs::write(
        &file,
        format!(
            "name = \"ten\"\nt_end = 1.0\n[plant]\nkind = \"static\"\nobjective = \"{}\"\nx0 = [{}]\noptimum = [{}]\n[controller]\nmethod = \"periodic-switching\"\ngoal = \"min\"\n",
            terms.join(" + "),
            ["-1.0"; 10].join(", "),
            ["0.5"; 10].join(", ")
        ),
    )
    .unwrap();
    let v = smesc_json(&["tune", file.to_str().unwrap(), "--box=-2:2", "--json"]);
    assert_eq!(v["probe"]["design"], "latin-hypercube", "{v}");
    assert_eq!(v["probe"]["points"], 3125);
    assert_eq!(v["probe"]["measurements"], 1 + 3125 * 21);
    // |dh/dx_i| = 2 |x_i - 0.5| is 5 at x_i = -2; the slice nearest the edge is 4 / 6250 away.
    let l = v["probe"]["grad_max"].as_f64().unwrap();
    assert!((4.99..=5.0).contains(&l), "{l}");
    let o = smesc(&["tune", file.to_str().unwrap(), "--box=-2:2", "--probe", "5"]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--probe 3 (at most 3 points per input over 10 inputs)"),
        "{err}"
    );
    assert!(err.contains("--grad-bound L"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bench_suite_writes_its_table_between_the_page_s_markers() {
    let dir = tmp("write-docs");
    std::fs::create_dir_all(&dir).unwrap();
    let page = dir.join("page.md");
    std::fs::write(
        &page,
        "# before\n<!-- bench-suite table (--horizon full): old -->\n| stale |\n<!-- end of the bench-suite table -->\nafter\n",
    )
    .unwrap();
    let args = [
        "bench-suite",
        "--horizon",
        "short",
        "--methods",
        "newton",
        "--write-docs",
        page.to_str().unwrap(),
    ];
    let o = smesc(&args);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let table = text(&o.stdout);
    assert_eq!(
        std::fs::read_to_string(&page).unwrap(),
        format!("# before\n<!-- bench-suite table (--horizon short): written by smesc bench-suite --write-docs -->\n{table}<!-- end of the bench-suite table -->\nafter\n")
    );
    std::fs::write(&page, "# no markers\n").unwrap();
    let o = smesc(&args);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains(&format!(
            "--write-docs {}: has no leaderboard",
            page.display()
        )),
        "{}",
        text(&o.stderr)
    );
    assert!(o.stdout.is_empty());
    std::fs::remove_dir_all(&dir).ok();
}

/// `y = -sum (x_i - 0.5)^2` in `n` inputs from `x_i = -1`, as a scenario file's text.
fn bowl_text(n: usize) -> String {
    let terms: Vec<String> = (1..=n).map(|i| format!("(x{i} - 0.5)^2")).collect();
    format!(
        "name = \"bowl-{n}\"\nt_end = 1.0\n[plant]\nkind = \"static\"\nobjective = \"-({})\"\nx0 = [{}]\noptimum = [{}]\n[controller]\nmethod = \"periodic-switching\"\ngoal = \"max\"\n",
        terms.join(" + "),
        vec!["-1.0"; n].join(", "),
        vec!["0.5"; n].join(", ")
    )
}

#[test]
fn tune_takes_128_inputs_in_bounded_time_and_sizes_the_cycle_in_n_dimensions() {
    let dir = tmp("tune-128");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("bowl.toml");
    std::fs::write(&file, bowl_text(128)).unwrap();
    let tuned = dir.join("tuned.toml");
    let started = std::time::Instant::now();
    let v = smesc_json(&[
        "tune",
        file.to_str().unwrap(),
        "--box=-2:2",
        "--json",
        "--write",
        tuned.to_str().unwrap(),
    ]);
    // Measured: 1.5 s (the test build).
    assert!(started.elapsed().as_secs_f64() < 60.0);
    assert_eq!(v["probe"]["design"], "latin-hypercube", "{v}");
    assert_eq!(v["probe"]["measurements"], 1 + 3125 * 257);
    assert_eq!(v["knowledge"]["tolerance"], 0.1);
    // The cycle's reach in 128 inputs, sqrt(128) rho eps / (p + lambda), is the tolerance.
    let bound = v["predicted_final_error"].as_f64().unwrap();
    assert!((bound - 0.1).abs() < 1e-9, "{bound}");
    let value = |key: &str| {
        v["choices"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["key"] == key)
            .unwrap()["value"]
            .as_f64()
            .unwrap()
    };
    let l = v["probe"]["grad_max"].as_f64().unwrap();
    assert!((value("epsilon") - 0.1 * l / (2.0 * 128f64.sqrt())).abs() < 1e-12);
    let run = smesc_json(&[
        "run",
        tuned.to_str().unwrap(),
        "--json",
        "--out",
        dir.join("run").to_str().unwrap(),
        "--set",
        "t_end=0.01",
    ]);
    assert_eq!(run["n"], 128);
    std::fs::remove_dir_all(&dir).ok();
}

/// A problem file of `n` inputs for `bench-suite`.
fn problem_text(n: usize, starts: usize) -> String {
    let list = |v: &str| format!("[{}]", vec![v; n].join(", "));
    let scenario = bowl_text(n)
        .replace("[plant]", "[scenario.plant]")
        .replace("[controller]", "[scenario.controller]");
    format!(
        "[problem]\nname = \"bowl-{n}\"\nsource = \"a test\"\noptimum = {}\ny_optimum = 0.0\nstarts_box = {}\nstarts = {starts}\nseed = 3\nshort_t_end = 0.2\n[scenario]\n{scenario}",
        list("0.5"),
        list("[-1.0, 1.0]")
    )
}

#[test]
fn bench_suite_runs_problems_of_many_inputs() {
    let dir = tmp("bench-many");
    for n in [32, 129] {
        let sub = dir.join(format!("n{n}"));
        std::fs::create_dir_all(&sub).unwrap();
        std::fs::write(sub.join("bowl.toml"), problem_text(n, 3)).unwrap();
    }
    let suite = |n: usize| {
        smesc_json(&[
            "bench-suite",
            "--dir",
            dir.join(format!("n{n}")).to_str().unwrap(),
            "--horizon",
            "short",
            "--methods",
            "gradient,periodic-switching",
            "--json",
        ])
    };
    let v = suite(32);
    let rows = v.as_array().unwrap();
    assert_eq!(rows.len(), 2, "{v}");
    for r in rows {
        assert_eq!(r["problem"], "bowl-32");
        assert_eq!(r["runs"], 2, "{r}");
        assert!(r["error"].is_null(), "{r}");
        assert!(r["error_median"].as_f64().unwrap().is_finite());
    }
    // 129 inputs: the sliding-mode laws run, a dither method says why it does not.
    let v = suite(129);
    let row = |m: &str| {
        v.as_array()
            .unwrap()
            .iter()
            .find(|r| r["method"] == m)
            .unwrap()
            .clone()
    };
    assert_eq!(row("periodic-switching")["runs"], 2);
    let e = row("gradient")["error"].as_str().unwrap().to_string();
    assert!(e.contains("plant.x0") && e.contains("1 to 128"), "{e}");
    // The starting points are drawn before the first run: their number is capped.
    std::fs::write(dir.join("n32").join("bowl.toml"), problem_text(32, 10_001)).unwrap();
    let o = smesc(&[
        "bench-suite",
        "--dir",
        dir.join("n32").to_str().unwrap(),
        "--horizon",
        "short",
    ]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("bowl.toml") && err.contains("starts must be at most 10000, got 10001"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
