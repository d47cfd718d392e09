//! `smesc prm`: the sector condition on a grid, and the map against a simulation.

mod common;
use common::*;

#[test]
fn small_grid_holds_and_prints_the_largest_ratio() {
    let out = tmp("grid");
    let o = smesc(&[
        "prm",
        "--beta",
        "0.1:10:12",
        "--mu-prime",
        "0.001:1:12",
        "--chi",
        "1e-6:10:20",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let s = text(&o.stdout);
    assert!(s.contains("HOLDS: at 5760 of 5760 points"), "{s}");
    assert!(s.contains("largest |F(chi)|/|chi| = 0.9999"), "{s}");
    assert!(s.contains("fails: nowhere"), "{s}");
    for f in [
        "prm.json",
        "prm_F.png",
        "prm_F.svg",
        "prm_ratio.png",
        "prm_ratio.svg",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("prm.json")).unwrap()).unwrap();
    assert_eq!(v["sector"]["holds"], true);
    let ratio = v["sector"]["max_ratio"]["ratio"].as_f64().unwrap();
    assert!(ratio < 1.0 && ratio > 0.999, "{ratio}");
    // Eq. 2.34 is the fixed point of the corrected map to rounding.
    assert!(
        v["fixed_point_relative_residual"].as_f64().unwrap() < 1e-12,
        "{v}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn printed_reading_fails_and_has_another_fixed_point() {
    let out = tmp("printed");
    let o = smesc(&[
        "prm",
        "--reading",
        "as-printed",
        "--beta",
        "0.1:10:10",
        "--mu-prime",
        "0.001:1:10",
        "--chi",
        "1e-4:10:10",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("stdout is JSON");
    assert_eq!(v["sector"]["holds"], false);
    assert!(v["sector"]["failing"].as_u64().unwrap() > 0);
    assert!(
        v["sector"]["undefined"].as_u64().unwrap() > 0,
        "x2 complex somewhere"
    );
    let fp = v["example_fixed_point"]["fixed_point"].as_f64().unwrap();
    assert!(
        (fp - -0.05).abs() > 0.01,
        "printed map's fixed point {fp} is not eq. 2.34"
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_flags_exit_2_with_a_message() {
    for (args, needle) in [
        (&["prm", "--beta", "1:2"][..], "--beta 1:2"),
        (&["prm", "--chi", "0:1:5:log"][..], "log axis needs MIN > 0"),
        (&["prm", "--mu-prime", "1:0.1:5"][..], "MIN <= MAX"),
        (&["prm", "--reading", "typo"][..], "corrected or as-printed"),
        (&["prm", "--beta", "0:1:3:lin"][..], "must be > 0"),
        (
            &["prm", "--compare-sim", "scenarios/thesis-fig-3.2.toml"][..],
            "monitoring-function scenario",
        ),
        (
            &[
                "prm",
                "--compare-sim",
                "scenarios/thesis-fig-2.8.toml",
                "--direction",
                "3",
            ][..],
            "--direction 3",
        ),
    ] {
        assert_input_error(args, needle);
    }
}

/// The map's prediction against the ch. 2.8 run near its optimum. Reference (an independent
/// simulation): turning points at +-0.0508 against 0.0500 predicted, contraction per cycle
/// 0.68 against 0.67. Measured here (direction 2, where c^2 = 1): turning points -0.0510 /
/// +0.0504 against +-0.0500, contraction 0.662 against 0.670; (direction 1, c^2 = 1.05 since
/// x2 sits near -0.025): -0.0505 / +0.0508 against 0.0500, contraction 0.646 against 0.656.
#[test]
fn compare_sim_agrees_with_the_map() {
    let out = tmp("sim");
    for (direction, c2) in [("2", 1.0), ("1", 1.05)] {
        let o = smesc(&[
            "prm",
            "--compare-sim",
            "scenarios/thesis-fig-2.8.toml",
            "--direction",
            direction,
            "--json",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", text(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("stdout is JSON");
        let f = |p: &str| {
            v.pointer(p)
                .and_then(|x| x.as_f64())
                .unwrap_or_else(|| panic!("{p}: {v}"))
        };
        // What the run gives for the map's parameters.
        assert!((f("/estimated/rho") - 5.0).abs() < 1e-9);
        assert!(
            (f("/estimated/e_abs") - 5.0).abs() < 0.01,
            "reference saturated at 5, y ~ 0"
        );
        assert!(f("/estimated/r_dot").abs() < 1e-9);
        assert!(
            (f("/estimated/c2") - c2).abs() < 0.01,
            "c^2 = {}",
            f("/estimated/c2")
        );
        assert!(f("/estimated/x_opt").abs() < 2e-3);
        // Prediction: beta = b / (rho c^2) near 1, mu' near 0.1, turning points near 0.05.
        let pred = f("/prediction/amplitude_x");
        assert!((pred - 0.05).abs() < 0.003, "{pred}");
        // Turning points within 3 % of the prediction (the detection is one step late, so each
        // leg overshoots by up to rho dt = 5e-4: a bias of about +1 %).
        let (left, right) = (
            f("/measured/turning_points/0"),
            f("/measured/turning_points/1"),
        );
        assert!(left < 0.0 && right > 0.0);
        for tp in [left.abs(), right] {
            assert!(
                (tp / pred - 1.0).abs() < 0.03,
                "turning point {tp} against {pred}"
            );
            assert!(
                (tp - 0.0508).abs() < 0.0008,
                "turning point {tp} against the reference 0.0508"
            );
        }
        let ratio = f("/amplitude_ratio");
        assert!(ratio > 1.0 && ratio < 1.03, "amplitude ratio {ratio}");
        // Contraction per cycle within 0.03 of ((1-m)/(1+m))^2.
        let (k, kp) = (
            f("/measured/contraction_per_cycle"),
            f("/prediction/contraction_per_cycle"),
        );
        assert!((k - kp).abs() < 0.03, "contraction {k} against {kp}");
        assert!(
            (kp - 0.67).abs() < 0.02 && (k - 0.67).abs() < 0.04,
            "{k} {kp}"
        );
        // One cycle lasts 2 mu' / (beta rho) = 0.04 s.
        assert!((f("/measured/period_s") / f("/prediction/period_s") - 1.0).abs() < 0.03);
    }
    assert!(out.join("prm_sim.json").exists() && out.join("prm_sim.png").exists());
    let _ = std::fs::remove_dir_all(&out);
}

/// A 10^15-point grid used to be accepted and run for ever. The size is now capped,
/// per axis and in total, before anything is allocated; the error names the flags, the size
/// asked for and the cap, and exits 2.
#[test]
fn oversized_grids_exit_2_before_any_work() {
    let n15 = 10u64.pow(15);
    let chi = format!("1e-6:10:{n15}");
    assert_input_error(
        &["prm", "--chi", &chi],
        &format!("--chi {chi}: N = {n15} is more than the cap of 1000000 points per axis"),
    );
    // Each axis under its cap, the product 10^5 x 10^5 x 10^5 x 2 signs over 10^8.
    let n = 100_000u64;
    let (b, m, c) = (
        format!("0.1:10:{n}"),
        format!("0.001:1:{n}"),
        format!("1e-6:10:{n}"),
    );
    assert_input_error(
        &["prm", "--beta", &b, "--mu-prime", &m, "--chi", &c],
        &format!(
            "--beta {b} --mu-prime {m} --chi {c}: the grid has {n} x {n} x {n} x 2 = {} points \
             (beta x mu' x chi x signs of chi), more than the cap of {}",
            n * n * n * 2,
            10u64.pow(8)
        ),
    );
}

/// `--spacing` and `--reading` take a closed set of words, with `lin` kept as a spelling of
/// `linear`; anything else exits 2 naming the words.
#[test]
fn closed_word_flags_keep_their_spellings() {
    let out = tmp("words");
    for (word, json) in [("lin", "linear"), ("linear", "linear"), ("log", "log")] {
        let v = smesc_json(&[
            "prm",
            "--spacing",
            word,
            "--beta",
            "1:2:2",
            "--mu-prime",
            "0.1:0.2:2",
            "--chi",
            "0.1:1:3",
            "--json",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(v["sector"]["grid"]["chi"]["spacing"], json, "{word}");
        assert_eq!(v["reading"], "corrected");
    }
    assert_input_error(
        &["prm", "--spacing", "logarithmic"],
        "--spacing logarithmic: expected log or linear",
    );
    assert_input_error(
        &["prm", "--reading", "printed"],
        "--reading printed: expected corrected or as-printed",
    );
    let _ = std::fs::remove_dir_all(&out);
}
