//! Bounds on the inputs end to end: the scenario keys `controller.lower`, `upper`, `max_rate`
//! through `smesc run` (the simulator) and `smesc loop` (a real plant), with the plant's own
//! bounds from its handshake intersected. The core's part (what `step_limited` does at a bound,
//! and its property test over random maps) is in `smesc-core`.

mod common;

use common::*;
use smesc_loop::Loop;
use smesc_sim::{run, Method, RunOptions, Scenario, StopReason};

fn trace_of(s: &Scenario) -> String {
    sim_trace(s)
}

/// Every recorded input within `[lo, hi]`, and the final one.
fn assert_in_box(trace: &str, lo: &[f64], hi: &[f64], what: &str) {
    for (i, (l, h)) in lo.iter().zip(hi).enumerate() {
        let x = col(trace, &format!("x{}", i + 1));
        let (min, max) = x
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(*v), b.max(*v))
            });
        assert!(
            *l <= min && max <= *h,
            "{what}: x{} in [{min}, {max}], outside [{l}, {h}]",
            i + 1
        );
    }
}

/// The thesis' ch. 2.8 run with a box that contains the optimum (0, 0): it is still found, as
/// without the box (||x(20 s)|| = 0.033 unbounded), and no sample leaves the box. The box cuts
/// into the climb from (-1.5, -1.5) (x2 would otherwise pass 1.2), so the bound is active.
#[test]
fn the_optimum_inside_the_box_is_still_found() {
    let s = ch28(&[
        "controller.lower=[-1.6, -1.6]",
        "controller.upper=[1.0, 0.5]",
    ]);
    let out = run(&s, RunOptions::default()).unwrap();
    let err = out.summary.error_final.unwrap();
    assert!(err < 0.1, "||x - x*|| = {err}");
    let mut csv = Vec::new();
    out.trace.write_csv(&mut csv).unwrap();
    assert_in_box(
        &String::from_utf8(csv).unwrap(),
        &[-1.6, -1.6],
        &[1.0, 0.5],
        "ch2.8 boxed",
    );
}

/// An optimum outside the box ends at the nearest bound: with x1 >= 0.5 the ch. 2.8 map
/// `-(x1^2 + (x2 - x1^2)^2)` is highest at x1 = 0.5 (the bound) and x2 = x1^2 = 0.25 (free),
/// where y = -0.25. The monitoring law chatters on the bound (the input is clipped there each
/// step, so it sits exactly on it) and slides along x2 as without bounds.
#[test]
fn an_optimum_outside_the_box_ends_at_the_nearest_bound() {
    for method in ["monitoring", "periodic-switching"] {
        let s = ch28(&[
            &format!("controller.method=\"{method}\""),
            "controller.lower=[0.5, -2.0]",
            "controller.upper=[2.0, 2.0]",
            "plant.x0=[1.5, 1.5]",
            "plant.optimum=[0.5, 0.25]",
            "t_end=30.0",
        ]);
        let out = run(&s, RunOptions::default()).unwrap();
        let x = &out.summary.x_final;
        assert!(x[0] >= 0.5 && x[0] - 0.5 < 0.02, "{method}: x1 = {}", x[0]);
        assert!((x[1] - 0.25).abs() < 0.1, "{method}: x2 = {}", x[1]);
        assert!(
            (out.summary.y_final + 0.25).abs() < 0.02,
            "{method}: y = {}",
            out.summary.y_final
        );
        let mut csv = Vec::new();
        out.trace.write_csv(&mut csv).unwrap();
        let trace = String::from_utf8(csv).unwrap();
        assert_in_box(&trace, &[0.5, -2.0], &[2.0, 2.0], method);
        // The bound was reached and held: the last fifth of the run sits on x1 = 0.5 at least
        // once per search period.
        let x1 = col(&trace, "x1");
        let tail = &x1[x1.len() * 4 / 5..];
        assert!(tail.contains(&0.5), "{method}: x1 never on the bound");
    }
}

/// Every method keeps every sample in the box and within the rate limit: `|x(k+1) - x(k)| <=
/// max_rate dt` at every step (the trace records every step).
#[test]
fn no_sample_of_any_method_leaves_the_box_or_exceeds_the_rate() {
    let (lo, hi, rate) = ([-1.6, -1.55], [0.3, 0.4], [2.0, 3.0]);
    for method in Method::ALL {
        let s = ch28(&[
            &format!("controller.method=\"{}\"", method.name()),
            "controller.lower=[-1.6, -1.55]",
            "controller.upper=[0.3, 0.4]",
            "controller.max_rate=[2.0, 3.0]",
            "t_end=3.0",
            "record_every=1",
        ]);
        let trace = trace_of(&s);
        assert_in_box(&trace, &lo, &hi, method.name());
        for i in 0..2 {
            let x = col(&trace, &format!("x{}", i + 1));
            let dt = 1e-4;
            let worst = x
                .windows(2)
                .map(|w| (w[1] - w[0]).abs())
                .fold(0.0, f64::max);
            assert!(
                worst <= rate[i] * dt,
                "{method}: x{} moved {worst} in one step, limit {}",
                i + 1,
                rate[i] * dt
            );
        }
    }
}

/// One number applies to every input; a bad bound names its key and input.
#[test]
fn bound_keys_are_checked_and_named() {
    let s = ch28(&["controller.upper=0.5"]);
    let l = s.input_limits(Method::Monitoring).unwrap().unwrap();
    assert_eq!(
        (l.upper.clone(), l.lower.clone()),
        (vec![0.5, 0.5], vec![f64::NEG_INFINITY; 2])
    );
    let base = ch28(&[]);
    let bad = |set: &str| {
        let parsed = smesc_sim::overrides::parse_assignment(set).unwrap();
        base.with_overrides(&[parsed]).unwrap_err().to_string()
    };
    let e = bad("controller.lower=[0.0, 2.0, 1.0]");
    assert!(
        e.contains("controller.lower") && e.contains("one per input (2)"),
        "{e}"
    );
    let e = bad("controller.max_rate=0.0");
    assert!(
        e.contains("controller.max_rate") && e.contains("input 1"),
        "{e}"
    );
    let e = base
        .with_overrides(&[
            smesc_sim::overrides::parse_assignment("controller.lower=[0.0, 2.0]").unwrap(),
            smesc_sim::overrides::parse_assignment("controller.upper=[1.0, 1.0]").unwrap(),
        ])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("controller.lower") && e.contains("input 2"),
        "{e}"
    );
    // Per-method tables carry them too, and a problem there says where (a method the file
    // does not select only warns).
    let s = with(&base, &["controller.newton.max_rate=-1.0"]);
    assert!(
        s.warnings
            .iter()
            .any(|w| w.contains("controller.newton.max_rate")),
        "{:?}",
        s.warnings
    );
}

/// The loop on a plant that announces bounds [-1, 1] on both inputs and measures y = x1 (the
/// faulty test plant's `bounded` mode, starting at 0): maximizing drives x1 to its upper bound,
/// which the controller then holds (the scenario gives no bounds: the plant's are enforced by
/// the controller, so the link never has to clamp a sample).
#[test]
fn the_plants_bounds_are_kept_by_the_controller() {
    let s = ch28(&["t_end=0.5", "record_every=1", "plant.x0=[0.0, 0.0]"]);
    let dir = tempfile::tempdir().unwrap();
    let report = Loop::new(s, options(dir.path()))
        .unwrap()
        .run_link(endpoint(&faulty("bounded", "")))
        .unwrap();
    let (r, d) = (&report.summary.run, &report.summary.details);
    assert_eq!(r.stop_reason, StopReason::End, "{}", d.stop_detail);
    assert_eq!(d.clamped, 0);
    let b = d.bounds.as_ref().unwrap();
    assert_eq!(b.lower, [Some(-1.0), Some(-1.0)]);
    assert_eq!(b.upper, [Some(1.0), Some(1.0)]);
    let trace = read(dir.path(), "trace.csv");
    assert_in_box(&trace, &[-1.0, -1.0], &[1.0, 1.0], "plant bounds");
    let x1 = col(&trace, "x1");
    assert_eq!(
        x1.iter().copied().fold(f64::MIN, f64::max),
        1.0,
        "x1 reached its bound"
    );
}

/// The scenario's bounds and the plant's intersect; when they do not meet, the loop refuses to
/// start and names the input.
#[test]
fn the_scenario_and_plant_bounds_intersect() {
    let s = ch28(&[
        "t_end=0.1",
        "controller.upper=[0.5, 5.0]",
        "plant.x0=[0.0, 0.0]",
    ]);
    let dir = tempfile::tempdir().unwrap();
    let report = Loop::new(s, options(dir.path()))
        .unwrap()
        .run_link(endpoint(&faulty("bounded", "")))
        .unwrap();
    let b = report.summary.details.bounds.clone().unwrap();
    assert_eq!(b.upper, [Some(0.5), Some(1.0)]);
    let s = ch28(&["t_end=0.1", "controller.lower=[2.0, 0.0]"]);
    let dir = tempfile::tempdir().unwrap();
    let e = Loop::new(s, options(dir.path()))
        .unwrap()
        .run_link(endpoint(&faulty("bounded", "")))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("input 1 (`x1`)") && e.contains("do not overlap"),
        "{e}"
    );
}

/// `smesc run` and `smesc loop` enforce the same bounds the same way: the lockstep loop's trace
/// with a box and a rate limit is the simulation's, bit for bit.
#[test]
fn the_loop_and_the_simulation_bound_alike() {
    let s = ch28(&[
        "t_end=2.0",
        "record_every=1",
        "controller.lower=[-1.6, -1.55]",
        "controller.upper=[0.3, 0.4]",
        "controller.max_rate=4.0",
    ]);
    let dir = tempfile::tempdir().unwrap();
    let (report, seen) = run_in_process(&s, dir.path(), &[-1.5, -1.5]);
    assert_eq!(read(dir.path(), "trace.csv"), trace_of(&s));
    // What the plant received, every sample: inside the box.
    for x in &seen.inputs {
        assert!(
            (-1.6..=0.3).contains(&x[0]) && (-1.55..=0.4).contains(&x[1]),
            "{x:?}"
        );
    }
    assert_eq!(report.summary.details.clamped, 0);
}
