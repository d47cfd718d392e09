//! `smesc compare` and `smesc sweep` against what was measured, and the thesis' global
//! convergence claim tested over many initial conditions.

mod common;
use common::{smesc_json as smesc, tmp};

use serde_json::Value;

fn row<'a>(rows: &'a Value, method: &str) -> &'a Value {
    rows.as_array()
        .unwrap()
        .iter()
        .find(|r| r["method"] == method)
        .unwrap_or_else(|| panic!("no row for {method}: {rows}"))
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// Fig 2.12 and Table 1's claim, on the ch. 2.8 map from (-1.5, -1.5), each method with its own
/// tuning (`scenarios/compare-ch2.8.toml`, dt = 5e-5). Measured (s), time after which
/// ||x - x*|| < 0.1 to the end / first time below 0.1:
/// newton 0.973 / 0.749, gradient 2.940 / 1.840, periodic-switching 3.982 / 3.981,
/// monitoring 19.52 / 6.07 (each restart of its monitoring function at a direction change
/// sends x briefly out of the 0.1 band, see the residual test in smesc-sim), and the
/// Salamah–Özgüner law never gets there (final error 1.99). So with these tunings the dither
/// baselines are faster here than the sliding-mode methods: the thesis' "sliding mode is
/// faster" depends on the initial condition and the tuning.
#[test]
fn compare_lists_five_methods_in_the_measured_order() {
    let out = tmp("compare");
    let rows = smesc(&[
        "compare",
        "scenarios/compare-ch2.8.toml",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(rows.as_array().unwrap().len(), 5);
    for r in rows.as_array().unwrap() {
        for key in [
            "error_final",
            "residual_y",
            "residual_x",
            "control_effort",
            "steps_per_second",
        ] {
            assert!(
                num(&r[key]).is_finite(),
                "{}: {key} = {}",
                r["method"],
                r[key]
            );
        }
    }
    let reach = |m: &str| num(&row(&rows, m)["reach_time"]);
    let first = |m: &str| num(&row(&rows, m)["first_reach_time"]);
    assert!(reach("newton") < reach("gradient"));
    assert!(reach("gradient") < reach("periodic-switching"));
    assert!(reach("periodic-switching") < reach("monitoring"));
    assert!(first("newton") < first("gradient"));
    assert!(first("gradient") < first("periodic-switching"));
    assert!(first("periodic-switching") < first("monitoring"));
    assert!((0.8..1.2).contains(&reach("newton")), "{}", reach("newton"));
    assert!(
        (2.6..3.3).contains(&reach("gradient")),
        "{}",
        reach("gradient")
    );
    assert!((3.5..4.5).contains(&reach("periodic-switching")));
    assert!((5.0..7.0).contains(&first("monitoring")));
    let so = row(&rows, "salamah-ozguner");
    assert!(
        so["reach_time"].is_null() && num(&so["error_final"]) > 1.0,
        "{so}"
    );
    for m in ["monitoring", "periodic-switching", "gradient", "newton"] {
        assert!(num(&row(&rows, m)["error_final"]) < 0.1, "{m}");
        assert!(out.join(m).join("trace.csv").exists());
    }
    assert!(out.join("compare.csv").exists() && out.join("compare.json").exists());
    let _ = std::fs::remove_dir_all(&out);
}

/// Global convergence (Theorem 1): 200 initial conditions drawn from [-3, 3]^2 on the ch. 2.8
/// map. The monitoring method converges from every one of them, given time for its ramp
/// (y(0) is as low as -153 in that box and the ramp climbs at p = 3, so t_end = 60 s).
#[test]
fn sweep_monitoring_converges_from_every_initial_condition() {
    let out = tmp("sweep-mon");
    let stats = smesc(&[
        "sweep",
        "scenarios/compare-ch2.8.toml",
        "--samples",
        "200",
        "--box=-3:3",
        "--methods",
        "monitoring",
        "--t-end",
        "60",
        "--set",
        "dt=1e-4",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let s = row(&stats, "monitoring");
    assert_eq!(s["runs"], 200);
    assert_eq!(s["successes"], 200, "{s}");
    assert!(num(&s["worst_error"]) < 0.05, "{s}");
    // Measured: first below 0.1 after a median 6.0 s.
    assert!(
        (4.0..9.0).contains(&num(&s["first_reach_time_median"])),
        "{s}"
    );
    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    assert_eq!(csv.lines().count(), 201);
    let _ = std::fs::remove_dir_all(&out);
}

/// The other four methods over the same 200 initial conditions, 20 s, dt = 1e-4. Measured:
/// newton 200/200, gradient 135/200 (the rest diverge: the dither estimates break down on the
/// steep walls of the map), periodic-switching 107/200 (from far out rho |dh/dx_i| dt exceeds
/// eps and the sampled law skips sliding bands), salamah-ozguner 0/200 (it stalls once its
/// reference saturates, as in Fig 3.3).
#[test]
fn sweep_success_rates_of_the_other_methods_are_as_measured() {
    let out = tmp("sweep-rest");
    let stats = smesc(&[
        "sweep",
        "scenarios/compare-ch2.8.toml",
        "--samples",
        "200",
        "--box=-3:3",
        "--methods",
        "periodic-switching,salamah-ozguner,gradient,newton",
        "--t-end",
        "20",
        "--set",
        "dt=1e-4",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let successes = |m: &str| row(&stats, m)["successes"].as_u64().unwrap();
    assert_eq!(successes("newton"), 200);
    assert_eq!(successes("salamah-ozguner"), 0);
    assert!(
        (130..=140).contains(&successes("gradient")),
        "{}",
        successes("gradient")
    );
    assert!(
        (102..=112).contains(&successes("periodic-switching")),
        "{}",
        successes("periodic-switching")
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn sweep_results_do_not_depend_on_the_thread_count() {
    let run = |threads: &str, name: &str| {
        let out = tmp(name);
        smesc(&[
            "sweep",
            "scenarios/thesis-fig-2.8.toml",
            "--samples",
            "16",
            "--box=-2:2",
            "--methods",
            "monitoring,gradient",
            "--t-end",
            "3",
            "--threads",
            threads,
            "--grid",
            "mu=0.05,0.2",
            "--json",
            "--out",
            out.to_str().unwrap(),
        ]);
        let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
        let _ = std::fs::remove_dir_all(&out);
        csv
    };
    let one = run("1", "t1");
    let two = run("2", "t2");
    assert_eq!(one, two);
    // 16 initial conditions x (monitoring at 2 grid points + gradient, which has no mu, once),
    // plus the header.
    assert_eq!(one.lines().count(), 49);
    assert!(one.contains("controller.mu=0.05") && one.contains("controller.mu=0.2"));
}

#[test]
fn a_grid_key_a_method_does_not_read_runs_that_method_once() {
    let out = tmp("grid-skip");
    let stats = smesc(&[
        "sweep",
        "scenarios/thesis-fig-2.8.toml",
        "--samples",
        "4",
        "--box=-2:2",
        "--methods",
        "monitoring,gradient",
        "--t-end",
        "1",
        "--grid",
        "mu=0.05,0.1,0.2",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let rows = stats.as_array().unwrap();
    let of = |m: &str| rows.iter().filter(|r| r["method"] == m).collect::<Vec<_>>();
    // monitoring reads mu: three grid points, three rows.
    let mon = of("monitoring");
    assert_eq!(mon.len(), 3, "{stats}");
    assert!(mon
        .iter()
        .all(|r| r["ignored_grid_keys"] == serde_json::json!([])));
    assert!(mon.iter().all(|r| r["grid_points"] == 1 && r["runs"] == 4));
    // gradient does not: one row, standing for the three points, its grid naming no key.
    let grad = of("gradient");
    assert_eq!(grad.len(), 1, "{stats}");
    assert_eq!(grad[0]["grid"], "", "{stats}");
    assert_eq!(grad[0]["runs"], 4);
    assert_eq!(grad[0]["grid_points"], 3);
    assert_eq!(
        grad[0]["ignored_grid_keys"],
        serde_json::json!(["controller.mu"])
    );
    // The text report says so.
    let o = common::smesc(&[
        "sweep",
        "scenarios/thesis-fig-2.8.toml",
        "--samples",
        "2",
        "--box=-2:2",
        "--methods",
        "monitoring,gradient",
        "--t-end",
        "1",
        "--grid",
        "mu=0.05,0.1,0.2",
        "--out",
        out.to_str().unwrap(),
    ]);
    let text = common::text(&o.stdout);
    assert!(
        text.contains(
            "gradient does not read controller.mu: run at 1 of the 3 grid points, once per value of the keys it reads"
        ),
        "{text}"
    );
    assert!(text.contains(": 8 runs ("), "{text}");
    let _ = std::fs::remove_dir_all(&out);
}

/// Where (A2), a unique extremum, fails: the quartic u^4 + u^3 - 2u^2 - 3u, minimum sought,
/// local minimum at u = -1 behind a barrier 0.016 high at u = -0.75, global one at u = 1.
/// Measured from u0 = -2: every method, the sliding-mode ones included, stops at the local
/// minimum (final u = -0.999, -1.015, -0.980, -0.986, -1.037 for monitoring, periodic
/// switching, Salamah–Özgüner, gradient, Newton): the sliding-mode methods' residual
/// oscillation (0.02 in u) is far too small to cross the barrier. From u0 = 0 all five find
/// the global minimum.
#[test]
fn multimodal_quartic_every_method_stops_at_the_local_minimum() {
    let out = tmp("quartic");
    let rows = smesc(&[
        "compare",
        "scenarios/multimodal-quartic.toml",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    for r in rows.as_array().unwrap() {
        let x = num(&r["error_final"]);
        // error_final is measured from the global minimum u = 1: 2 means u = -1.
        assert!((x - 2.0).abs() < 0.05, "{}: ||u - 1|| = {x}", r["method"]);
        assert!((num(&r["y_final"]) - 1.0).abs() < 0.01, "{r}");
    }
    let rows = smesc(&[
        "compare",
        "scenarios/multimodal-quartic.toml",
        "--set",
        "plant.x0=[0.0]",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    for r in rows.as_array().unwrap() {
        assert!(
            num(&r["error_final"]) < 0.05,
            "{}: from u0 = 0",
            r["method"]
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}
