//! The dither methods with many inputs: up to 8 on exact controllers, above on capacity buckets
//! with the inputs in use set at run time, up to `MAX_BASELINE_INPUTS` = 128.

use smesc_sim::methods::MAX_BASELINE_INPUTS;
use smesc_sim::{run, RunOptions, Scenario, Summary};

mod common;
use common::bowl;

/// The dither amplitude every input gets by default.
const AMPLITUDE: f64 = 0.05;

fn summary(text: &str) -> Summary {
    let s = Scenario::from_toml(text, "bowl.toml").unwrap_or_else(|e| panic!("{e}"));
    run(&s, RunOptions { record: false }).unwrap().summary
}

/// Runs `method` on the bowl at each `n` for `t_end(n)` and checks that it ends inside the
/// ball the dither alone keeps the plant input in, `|x - c| <= 1.25 a sqrt(n) + 0.01` (the
/// dither's largest norm is `a sqrt(n)`, its mean about `a sqrt(n / 2)`), from a start `|c|` of
/// 0.17 (n = 1), 0.25, 0.43, 0.80 and 1.60 (n = 128).
fn converges(method: &str, ns: &[usize], t_end: fn(usize) -> f64, extra: &str) {
    for &n in ns {
        let e0 = (1..=n)
            .map(|i| (0.2 * (i as f64).sin()).powi(2))
            .sum::<f64>()
            .sqrt();
        let s = summary(&bowl(method, n, t_end(n), extra));
        assert_eq!(s.n, n);
        let err = s.error_final.unwrap();
        let ball = 1.25 * AMPLITUDE * (n as f64).sqrt() + 0.01;
        assert!(
            err <= ball && err < 0.7 * e0,
            "{method}, n = {n}: |x - c| = {err} from {e0}, the dither's ball {ball}"
        );
        assert!(s.first_reach_time.is_some() || n > 8, "{method}, n = {n}");
    }
}

// Budgets. The gradient law moves `theta_hat' = k G = -2 k e` (k = 0.5): the error falls as
// exp(-t) once the filters settle, so 6 s bring 1.6 below 0.005. The unit-vector laws move at
// the relay speed (1 unit/s here), so 1.6 takes 1.6 s; 6 s and 2.5 s leave room for the
// estimate's own transient. Newton's law converges at the rate k = 10 once Gamma has tracked
// the Hessian estimate (the filters at 10 rad/s), whatever n: 2 s. At 128 inputs a Newton step
// costs about 0.9 ms (the Riccati update is n^3), which is what keeps those runs short.
// Measured |x - c| at the end, n = 1, 2, 8, 32, 128 (the ball: 0.073, 0.098, 0.187, 0.36, 0.72):
// gradient 0.002, 0.039, 0.118, 0.199, 0.399; gradient unit vector 0.001, 0.052, 0.164, 0.206,
// 0.441; Newton 0.046, 0.066, 0.111, 0.196, 0.436; Newton unit vector 0.032, 0.059, 0.120,
// 0.200, 0.399. From 32 inputs on they sit at the dither's own norm, a sqrt(n / 2) = 0.2, 0.4.

#[test]
fn gradient_converges_on_a_bowl_from_1_to_128_inputs() {
    converges("gradient", &[1, 2, 8, 32, 128], |_| 6.0, "");
}

#[test]
fn gradient_unit_vector_converges_on_a_bowl_from_1_to_128_inputs() {
    converges(
        "gradient-unit-vector",
        &[1, 2, 8, 32, 128],
        |_| 6.0,
        "gain = 1.0\n",
    );
}

#[test]
fn newton_converges_on_a_bowl_from_1_to_32_inputs() {
    converges("newton", &[1, 2, 8, 32], |_| 2.0, "");
}

#[test]
fn newton_unit_vector_converges_on_a_bowl_from_1_to_32_inputs() {
    converges(
        "newton-unit-vector",
        &[1, 2, 8, 32],
        |_| 2.5,
        "gain = 1.0\n",
    );
}

/// The 128-input Newton controllers in a thread of a 2 MB stack: the 2 x 128 x 128 Hessian and
/// `Gamma` (256 KB) are built and stepped in it without overflowing.
fn in_small_stack(f: fn()) {
    std::thread::Builder::new()
        .stack_size(2 << 20)
        .spawn(f)
        .unwrap()
        .join()
        .unwrap();
}

#[test]
fn newton_converges_on_a_bowl_of_128_inputs_in_a_2_mb_stack() {
    in_small_stack(|| converges("newton", &[128], |_| 2.0, ""));
}

#[test]
fn newton_unit_vector_converges_on_a_bowl_of_128_inputs_in_a_2_mb_stack() {
    in_small_stack(|| converges("newton-unit-vector", &[128], |_| 2.5, "gain = 1.0\n"));
}

#[test]
fn more_inputs_than_the_largest_capacity_are_refused_naming_x0() {
    assert_eq!(MAX_BASELINE_INPUTS, 128);
    for method in [
        "gradient",
        "newton",
        "gradient-unit-vector",
        "newton-unit-vector",
    ] {
        let text = bowl(method, 129, 1.0, "");
        let e = Scenario::from_toml(&text, "bowl.toml")
            .and_then(|s| {
                s.controller_spec(smesc_sim::Method::parse(method).unwrap())
                    .map(|_| s)
            })
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("plant.x0") && e.contains("1 to 128 inputs") && e.contains("129"),
            "{method}: {e}"
        );
    }
    // Every capacity bucket's edge runs: 9 (the first above the exact controllers), 16, 17,
    // 64, 65 and 128.
    for n in [9, 16, 17, 64, 65, 128] {
        let s = summary(&bowl("gradient", n, 0.01, ""));
        assert_eq!((s.n, s.steps), (n, 100));
    }
}

/// Every method runs 128 inputs from a scenario file, with its defaults, for 4 s on the bowl from
/// `|x - c|` = 1.605. The dither methods converge (above; Newton's two at 128 inputs run in
/// their own tests in a small stack). The methods with a cyclic search give each direction
/// `period / n` of the period, so at 128 inputs they have only started (monitoring 1.49, its
/// observer variant 1.19, periodic switching 0.85); the Salamah–Özgüner law at its ch. 3.4
/// gains ends farther than it started (2.16; why is not studied here). Measured, asserted
/// within 10%.
#[test]
fn every_method_runs_128_inputs_from_a_scenario_file() {
    use smesc_sim::Method;
    let measured = [
        (Method::Monitoring, 1.489),
        (Method::PeriodicSwitching, 0.850),
        (Method::SalamahOzguner, 2.163),
        (Method::Gradient, 0.395),
        (Method::MonitoringObserver, 1.189),
        (Method::GradientUnitVector, 0.400),
        (Method::BoundedEs, 0.809),
        (Method::Hybrid, 0.404),
    ];
    for m in Method::ALL {
        if matches!(m, Method::Newton | Method::NewtonUnitVector) {
            continue;
        }
        let want = measured
            .iter()
            .find(|(k, _)| *k == m)
            .map(|(_, w)| *w)
            .unwrap_or_else(|| panic!("{m} has no measured row: add it"));
        let s = summary(&bowl(m.name(), 128, 4.0, ""));
        assert_eq!(s.n, 128, "{m}");
        let err = s.error_final.unwrap();
        assert!(
            (err - want).abs() <= 0.1 * want,
            "{m}: |x - c| = {err}, measured {want}"
        );
    }
}
