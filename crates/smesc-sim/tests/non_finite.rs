//! A run whose measurements are mostly not finite says so: the fraction of finite measurements,
//! warnings in words, and a residual that is undefined (NaN, `null` in `summary.json`) rather
//! than `-inf` when the tail holds no finite sample.

use smesc_sim::{run, RunOptions, Scenario, StopReason};

fn scenario(objective: &str, x0: &str) -> Scenario {
    let text = format!(
        "name = \"nan\"\nt_end = 2.0\ndt = 1e-3\n\n[plant]\nkind = \"static\"\n\
         objective = \"{objective}\"\nx0 = {x0}\n\n[controller]\nmethod = \"monitoring\"\n"
    );
    Scenario::from_toml(&text, "nan.toml").unwrap()
}

#[test]
fn an_all_nan_run_reports_no_finite_measurement_and_no_residual() {
    // sqrt(x1) is NaN at x1 = -1.5, and the controller holds its input at a NaN.
    let out = run(
        &scenario("sqrt(x1) + x2", "[-1.5, -1.5]"),
        RunOptions::default(),
    )
    .unwrap();
    let s = &out.summary;
    assert_eq!(s.stop_reason, StopReason::End);
    assert_eq!(s.steps, 2000);
    assert_eq!(s.non_finite_measurements, 2000);
    assert_eq!(s.measurements_finite, Some(0.0));
    assert!(s.mostly_non_finite());
    assert!(s.residual.y_ptp.is_nan(), "{:?}", s.residual);
    assert_eq!(s.residual.x_ptp, vec![0.0, 0.0], "the input was held");
    assert_eq!(s.warnings.len(), 2, "{:?}", s.warnings);
    assert!(
        s.warnings[0].contains("not finite at 2000 of 2000 steps (100%)"),
        "{}",
        s.warnings[0]
    );
    assert!(
        s.warnings[1].contains("no finite measurement from t = 1.600 s"),
        "{}",
        s.warnings[1]
    );
    let json = serde_json::to_value(s).unwrap();
    assert_eq!(json["residual"]["y_ptp"], serde_json::Value::Null);
    assert_eq!(json["measurements_finite"], 0.0);
    assert_eq!(json["warnings"].as_array().unwrap().len(), 2);
}

#[test]
fn a_finite_run_has_no_measurement_warning() {
    let out = run(
        &scenario("-(x1^2 + x2^2)", "[-0.5, 0.5]"),
        RunOptions::default(),
    )
    .unwrap();
    let s = &out.summary;
    assert_eq!(s.measurements_finite, Some(1.0));
    assert!(!s.mostly_non_finite());
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    assert!(s.residual.y_ptp.is_finite() && s.residual.y_ptp >= 0.0);
}
