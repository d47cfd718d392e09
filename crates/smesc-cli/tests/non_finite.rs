//! `smesc run` on a run whose measurements are mostly not finite: the summary and the trace
//! are written, the warnings reach the user, no peak-to-peak reads `-inf`, and the exit code
//! is 3 (the run ended without its result).

mod common;

use common::*;

#[test]
fn a_run_of_nan_measurements_exits_3_and_says_why() {
    let dir = tmp("nan-run");
    std::fs::create_dir_all(&dir).unwrap();
    let scenario = dir.join("nan.toml");
    std::fs::write(
        &scenario,
        "name = \"nan\"\nt_end = 2.0\ndt = 1e-3\n\n[plant]\nkind = \"static\"\n\
         objective = \"sqrt(x1) + x2\"\nx0 = [-1.5, -1.5]\n\n[controller]\nmethod = \"monitoring\"\n",
    )
    .unwrap();
    let out = dir.join("out");
    let o = smesc(&[
        "run",
        scenario.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let (stdout, stderr) = (text(&o.stdout), text(&o.stderr));
    assert_eq!(o.status.code(), Some(3), "{stdout}\n{stderr}");
    assert!(!stdout.contains("inf"), "{stdout}");
    assert!(
        stdout.contains("y peak-to-peak undefined (no finite measurement)"),
        "{stdout}"
    );
    assert!(
        stderr.contains("not finite at 2000 of 2000 steps (100%)"),
        "{stderr}"
    );
    assert!(
        stderr.contains("the run ended without a result"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["measurements_finite"], 0.0);
    assert_eq!(summary["residual"]["y_ptp"], serde_json::Value::Null);
    assert_eq!(summary["non_finite_measurements"], 2000);
    assert_eq!(summary["warnings"].as_array().map(Vec::len), Some(2));
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    assert_eq!(
        trace.lines().count(),
        1 + 201,
        "header, 200 samples and the end state"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
