//! `smesc run` with many inputs on a dither method: 32 run (on a capacity bucket with the
//! inputs set at run time), 129 are refused before the run, naming `x0` and the range.

mod common;

use common::*;

/// A bowl of `n` inputs, `y = -sum (x_i - 0.1)^2`, from the origin, for `method`.
fn bowl(n: usize, method: &str, t_end: f64) -> String {
    let terms: Vec<String> = (1..=n).map(|i| format!("(x{i} - 0.1)^2")).collect();
    let zeros = vec!["0.0"; n].join(", ");
    let optimum = vec!["0.1"; n].join(", ");
    format!(
        "name = \"bowl-{n}\"\nt_end = {t_end}\ndt = 1e-4\n\n[plant]\nkind = \"static\"\n\
         objective = \"-({})\"\nx0 = [{zeros}]\noptimum = [{optimum}]\n\n[controller]\n\
         method = \"{method}\"\n",
        terms.join(" + ")
    )
}

#[test]
fn thirty_two_inputs_run_and_129_are_refused_with_exit_2() {
    let dir = tmp("many-inputs");
    std::fs::create_dir_all(&dir).unwrap();
    let scenario = dir.join("bowl-32.toml");
    std::fs::write(&scenario, bowl(32, "gradient", 4.0)).unwrap();
    let out = dir.join("out");
    let o = smesc(&[
        "run",
        scenario.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let (stdout, stderr) = (text(&o.stdout), text(&o.stderr));
    assert_eq!(o.status.code(), Some(0), "{stdout}\n{stderr}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["n"], 32);
    assert_eq!(summary["steps"], 40_000);
    assert_eq!(summary["x_final"].as_array().unwrap().len(), 32);
    // From |x - c| = 0.1 sqrt(32) = 0.57 to the dither's own norm, about 0.05 sqrt(16) = 0.2
    // (measured 0.198 after 4 s; the gradient law's error falls as exp(-t)).
    let err = summary["error_final"].as_f64().unwrap();
    assert!(err < 0.3, "{err}");
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    assert!(
        trace.lines().next().unwrap().contains("x32"),
        "{}",
        &trace[..200]
    );

    for method in [
        "gradient",
        "newton",
        "gradient-unit-vector",
        "newton-unit-vector",
    ] {
        let scenario = dir.join(format!("bowl-129-{method}.toml"));
        std::fs::write(&scenario, bowl(129, method, 1.0)).unwrap();
        let out = dir.join(format!("out-129-{method}"));
        let o = smesc(&[
            "run",
            scenario.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        let stderr = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{method}: {stderr}");
        assert!(
            stderr.contains("plant.x0") && stderr.contains("1 to 128 inputs, x0 has 129"),
            "{method}: {stderr}"
        );
        assert!(!out.join("summary.json").exists(), "{method}");
    }
}
