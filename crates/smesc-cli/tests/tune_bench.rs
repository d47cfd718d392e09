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
