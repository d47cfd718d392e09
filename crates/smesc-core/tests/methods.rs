//! The methods beyond the thesis: bounded ES (Scheinker, in Xopt's form), the gradient and
//! Newton unit-vector laws (arXiv 2508.08485) and the monitoring function with a norm observer
//! (arXiv 2405.15879). Each test says which claim of its source it checks.

use smesc_core::{
    BoundedEsConfig, BoundedEsc, ConfigError, Controller, Fault, Goal, GradientConfig,
    GradientUnitVectorEsc, Limits, MonitoringConfig, MonitoringEsc, MonitoringModulation,
    MonitoringObserverConfig, MonitoringObserverEsc, NewtonConfig, NewtonUnitVectorEsc, StateError,
    DEFAULT_SPEED,
};

/// The quadratic of the unit-vector tests: maximum 0 at (1, -0.5), Hessian
/// `-[[2, 2], [2, 20]]` (condition number about 12, coupled).
fn quad(x: &[f64; 2]) -> f64 {
    let (a, b) = (x[0] - 1.0, x[1] + 0.5);
    -(a * a + 10.0 * b * b + 2.0 * a * b)
}

fn grad_quad(x: &[f64; 2]) -> [f64; 2] {
    let (a, b) = (x[0] - 1.0, x[1] + 0.5);
    [-(2.0 * a + 2.0 * b), -(20.0 * b + 2.0 * a)]
}

const START: [f64; 2] = [-1.0, 1.0];
const OPT: [f64; 2] = [1.0, -0.5];

fn dist(x: &[f64; 2], y: &[f64; 2]) -> f64 {
    (x[0] - y[0]).hypot(x[1] - y[1])
}

/// Distance of `x` from the straight line through `START` and `OPT`.
fn off_segment(x: &[f64; 2]) -> f64 {
    let (dx, dy) = (OPT[0] - START[0], OPT[1] - START[1]);
    ((x[0] - START[0]) * dy - (x[1] - START[1]) * dx).abs() / dx.hypot(dy)
}

/// Runs a unit-vector controller on `quad` for `steps` at dt = 1e-4: the first time its
/// estimate is within 0.1 of the optimum, and the largest distance of the estimate from the
/// straight segment before then.
fn run_uv<C: Controller>(c: &mut C, est: impl Fn(&C) -> [f64; 2], steps: usize) -> (f64, f64) {
    let (mut th, mut u) = (START, [0.0; 2]);
    let mut reached = f64::INFINITY;
    let mut deviation: f64 = 0.0;
    for k in 0..steps {
        c.step(quad(&th), &mut th, &mut u);
        let e = est(c);
        if reached.is_infinite() {
            deviation = deviation.max(off_segment(&e));
            if dist(&e, &OPT) < 0.1 {
                reached = (k + 1) as f64 * 1e-4;
            }
        }
    }
    (reached, deviation)
}

/// arXiv 2508.08485, the Newton scheme: the average system reaches the optimum in finite time,
/// moving straight at it at the relay speed `k`. From (-1, 1) to (1, -0.5) the distance is 2.5,
/// so the estimate should first be within 0.1 at `(2.5 - 0.1) / k = 4.8 s` for `k = 0.5`; the
/// dither, the estimators' transient (the Hessian estimate starts at zero) and the residual
/// ripple add a little. Measured: 4.93 s, the path at most 0.15 off the segment.
#[test]
fn paper_2508_08485_newton_unit_vector_reaches_the_optimum_at_the_relay_speed() {
    let config = NewtonUnitVectorEsc::<2>::default_config();
    assert_eq!(config.gain, DEFAULT_SPEED);
    let mut c = NewtonUnitVectorEsc::new(config).unwrap();
    let (reached, deviation) = run_uv(&mut c, |c| *c.estimate(), 80_000);
    let predicted = (dist(&START, &OPT) - 0.1) / DEFAULT_SPEED;
    println!("newton-unit-vector: reached {reached} s (predicted {predicted} s), {deviation} off the segment");
    assert!(
        reached >= predicted - 0.05 && reached <= 1.1 * predicted,
        "reached at {reached} s, finite-time prediction {predicted} s"
    );
    assert!(deviation < 0.2, "Newton path {deviation} off the segment");
}

/// arXiv 2508.08485, the gradient scheme: the unit-vector law follows the steepest-ascent curve
/// of the map, reparametrized to the speed `k`, so its path is the exact gradient flow's, curved
/// on an ill-conditioned map where Newton's is straight. The exact flow `x' = grad h / |grad h|`
/// from (-1, 1) is integrated here; the controller's estimate should stay within 0.1 of its
/// largest distance from the segment (measured: flow 0.790, controller 0.835) and arrive after the
/// flow's arc length over `k` (the curve is longer than the segment; measured 6.09 s against
/// 5.83 s).
#[test]
fn paper_2508_08485_gradient_unit_vector_follows_the_steepest_ascent_curve() {
    // The exact normalized gradient flow, Euler with a step of 1e-4 in arc length.
    let (mut x, mut arc, mut flow_dev) = (START, 0.0, 0.0_f64);
    while dist(&x, &OPT) >= 0.1 {
        let g = grad_quad(&x);
        let n = g[0].hypot(g[1]);
        x = [x[0] + 1e-4 * g[0] / n, x[1] + 1e-4 * g[1] / n];
        arc += 1e-4;
        flow_dev = flow_dev.max(off_segment(&x));
    }
    let mut c = GradientUnitVectorEsc::new(GradientUnitVectorEsc::<2>::default_config()).unwrap();
    let (reached, deviation) = run_uv(&mut c, |c| *c.estimate(), 100_000);
    assert!(
        (deviation - flow_dev).abs() < 0.1,
        "controller {deviation} off the segment, the exact flow {flow_dev}"
    );
    let predicted = arc / DEFAULT_SPEED;
    println!("gradient-unit-vector: reached {reached} s (arc / k = {predicted} s), {deviation} off the segment, the flow {flow_dev}");
    assert!(
        reached >= 0.95 * predicted && reached <= 1.35 * predicted,
        "reached at {reached} s, arc length / k = {predicted} s"
    );
    // And the Newton law's path is much straighter on the same map.
    let mut n = NewtonUnitVectorEsc::new(NewtonUnitVectorEsc::<2>::default_config()).unwrap();
    let (_, newton_dev) = run_uv(&mut n, |c| *c.estimate(), 80_000);
    assert!(newton_dev < deviation / 4.0, "{newton_dev} vs {deviation}");
}

/// The unit-vector law moves the estimate at exactly the relay speed whenever the direction is
/// defined and no bound holds it: `|theta_hat(k+1) - theta_hat(k)| = k dt`.
#[test]
fn unit_vector_speed_is_the_relay_gain() {
    let mut c = GradientUnitVectorEsc::new(GradientConfig::<2> {
        gain: 0.7,
        ..GradientUnitVectorEsc::<2>::default_config()
    })
    .unwrap();
    let (mut th, mut u) = (START, [0.0; 2]);
    c.step(quad(&th), &mut th, &mut u);
    for _ in 0..5_000 {
        let before = *c.estimate();
        c.step(quad(&th), &mut th, &mut u);
        let moved = dist(&before, c.estimate());
        if u != [0.0; 2] {
            assert!((moved - 0.7 * 1e-4).abs() < 1e-12, "moved {moved}");
            assert!((u[0].hypot(u[1]) - 0.7).abs() < 1e-12);
        }
    }
}

/// Unit-vector laws with limits: the plant input stays in the box, and with the optimum's
/// `x1 = 1` beyond the bound `x1 <= 0.5` the estimate ends on the anti-windup edge
/// `0.5 - a = 0.45` while `x2` keeps the full speed and settles near the constrained optimum
/// `argmax_x2 h(0.45, x2) = -0.5 - (0.45 - 1) / 10 = -0.445`.
#[test]
fn unit_vector_laws_respect_limits_and_find_the_constrained_optimum() {
    let (lo, hi) = ([-2.0, -2.0], [0.5, 2.0]);
    let limits = Limits::new(&lo, &hi, None).unwrap();
    let mut g = GradientUnitVectorEsc::new(GradientUnitVectorEsc::<2>::default_config()).unwrap();
    let mut n = NewtonUnitVectorEsc::new(NewtonUnitVectorEsc::<2>::default_config()).unwrap();
    for (name, c) in [
        ("gradient", &mut g as &mut dyn Controller),
        ("newton", &mut n as &mut dyn Controller),
    ] {
        let (mut th, mut u) = (START, [0.0; 2]);
        let mut avg = [0.0; 2];
        for k in 0..150_000 {
            c.step_limited(quad(&th), &mut th, &mut u, &limits);
            assert!(limits.contains(&th), "{name}: {th:?}");
            if k >= 140_000 {
                avg[0] += th[0] / 10_000.0;
                avg[1] += th[1] / 10_000.0;
            }
        }
        let x2_star = -0.5 - (0.45 - 1.0) / 10.0;
        assert!(avg[0] > 0.4, "{name}: x1 averaged {}", avg[0]);
        assert!(
            (avg[1] - x2_star).abs() < 0.05,
            "{name}: x2 {} vs {x2_star}",
            avg[1]
        );
    }
}

/// Bounded ES (Scheinker): `|theta_i'| <= sqrt(alpha w_i) = a w_i` at every step, whatever the
/// measurement does: here it jumps by 1e6 between steps.
#[test]
fn bounded_es_rates_are_bounded_whatever_the_cost() {
    let cfg = BoundedEsConfig::xopt(5);
    let mut c = BoundedEsc::new(cfg).unwrap();
    let (mut th, mut u) = ([0.0; 5], [0.0; 5]);
    let mut seed: u64 = 7;
    for _ in 0..10_000 {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let y = ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2e6;
        let before = th;
        c.step(y, &mut th, &mut u);
        for i in 0..5 {
            let bound = cfg.oscillation_size * c.frequency(i);
            assert!(th[i].is_finite());
            assert!(u[i].abs() <= bound * (1.0 + 1e-15), "u[{i}] = {}", u[i]);
            assert!((th[i] - before[i]).abs() <= cfg.dt_s * bound * (1.0 + 1e-12));
        }
    }
}

/// A finite measurement so large that the phase `k C` overflows is held like a non-finite
/// one, so the input stays finite and the bound holds.
#[test]
fn bounded_es_holds_on_a_phase_that_overflows() {
    let mut c = BoundedEsc::new(BoundedEsConfig::xopt(2)).unwrap();
    let (mut th, mut u) = ([0.1, 0.2], [0.0; 2]);
    c.step(1.0, &mut th, &mut u);
    let before = th;
    let s = c.step(1e308, &mut th, &mut u);
    assert_eq!(s.fault, Some(Fault::NonFiniteMeasurement));
    assert_eq!((th, u), (before, [0.0; 2]));
    c.step(1.0, &mut th, &mut u);
    assert!(th.iter().all(|v| v.is_finite()) && th != before);
}

/// The dither layout is Xopt's: pairs share `numpy.linspace(1, 1.75, ceil(n / 2))`.
#[test]
fn bounded_es_frequencies_are_paired_as_xopt_spaces_them() {
    let c = BoundedEsc::new(BoundedEsConfig::xopt(5)).unwrap();
    let w: Vec<f64> = (0..5).map(|i| c.frequency(i)).collect();
    assert_eq!(w, [1.0, 1.0, 1.0 + 0.375, 1.0 + 0.375, 1.75]);
    let one = BoundedEsc::new(BoundedEsConfig::xopt(2)).unwrap();
    assert_eq!((one.frequency(0), one.frequency(1)), (1.0, 1.0));
    assert_eq!(
        BoundedEsConfig::xopt(1).dt_s,
        2.0 * std::f64::consts::PI / (10.0 * 1.75)
    );
}

/// Bounded ES averages to the gradient flow `theta' = -(k alpha / 2) C'(theta)`, `alpha =
/// w a^2` (Scheinker and Krstic). On `C = c (x - x*)^2` that is a decay at the rate
/// `k w a^2 c`; after five time constants the average over a dither period is within
/// `0.6 e^-5 = 0.004` of `x*`, plus the averaging error, here asserted below 0.02.
#[test]
fn bounded_es_averages_to_gradient_descent() {
    let cfg = BoundedEsConfig {
        dt_s: 2e-3,
        frequency_low_rad_s: 50.0,
        frequency_high_rad_s: 50.0,
        oscillation_size: 0.1,
        gain: 2.0,
        ..BoundedEsConfig::xopt(1)
    };
    let (c2, x_star) = (1.0_f64, 0.3_f64);
    let rate = cfg.gain * cfg.frequency_low_rad_s * cfg.oscillation_size.powi(2) * c2;
    let t_end = 5.0 / rate;
    let steps = (t_end / cfg.dt_s).round() as usize;
    let period = (2.0 * std::f64::consts::PI / 50.0 / cfg.dt_s).round() as usize;
    let mut c = BoundedEsc::new(cfg).unwrap();
    let (mut th, mut u) = ([x_star + 0.6], [0.0]);
    let mut mean = 0.0;
    for k in 0..steps {
        c.step(c2 * (th[0] - x_star).powi(2), &mut th, &mut u);
        if k + period >= steps {
            mean += th[0] / period as f64;
        }
    }
    assert!(
        (mean - x_star).abs() < 0.02,
        "mean {mean} after {t_end} s (rate {rate} 1/s)"
    );
}

/// Bad parameters are refused by name.
#[test]
fn new_methods_refuse_bad_parameters_by_name() {
    let b = BoundedEsConfig::xopt(2);
    for (cfg, name) in [
        (BoundedEsConfig { gain: 0.0, ..b }, "gain"),
        (
            BoundedEsConfig {
                oscillation_size: f64::NAN,
                ..b
            },
            "oscillation_size",
        ),
        (BoundedEsConfig { decay: 1.5, ..b }, "decay"),
        (
            BoundedEsConfig {
                frequency_high_rad_s: 0.5,
                ..b
            },
            "frequency_high",
        ),
        (
            BoundedEsConfig {
                frequency_high_rad_s: 100.0,
                ..b
            },
            "frequency_high",
        ),
    ] {
        let e = BoundedEsc::new(cfg).unwrap_err();
        assert!(e.to_string().contains(name), "{e}");
    }
    assert_eq!(
        BoundedEsc::new(BoundedEsConfig { inputs: 0, ..b }).unwrap_err(),
        ConfigError::NoInputs
    );
    let m = MonitoringObserverConfig::thesis_ch2_8(2);
    let e = MonitoringObserverEsc::new(MonitoringObserverConfig {
        observer_gain: 2.0,
        ..m
    })
    .unwrap_err();
    assert!(
        matches!(
            e,
            ConfigError::OutOfRange {
                name: "observer_gain",
                ..
            }
        ),
        "{e}"
    );
    let e = MonitoringObserverEsc::new(MonitoringObserverConfig {
        observer_pole: -1.0,
        ..m
    })
    .unwrap_err();
    assert!(e.to_string().contains("observer_pole"), "{e}");
    let e = NewtonUnitVectorEsc::new(NewtonConfig::<2> {
        gain: -1.0,
        ..NewtonConfig::default()
    })
    .unwrap_err();
    assert!(e.to_string().contains("gain"), "{e}");
}

/// With `c_o = 0` the observer drops out and the controller is the thesis' ch. 2 one, step for
/// step, bit for bit (the ch. 2.8 run).
#[test]
fn monitoring_observer_without_observer_is_the_ch2_controller() {
    let m = MonitoringConfig::thesis_ch2_8(2);
    let mut a = MonitoringEsc::new(m).unwrap();
    let mut b = MonitoringObserverEsc::new(MonitoringObserverConfig {
        observer_gain: 0.0,
        ..MonitoringObserverConfig::thesis_ch2_8(2)
    })
    .unwrap();
    let h = |x: &[f64; 2]| -(x[0] * x[0] + (x[1] - x[0] * x[0]).powi(2));
    let (mut ta, mut ua, mut tb, mut ub) = ([-1.5, -1.5], [0.0; 2], [-1.5, -1.5], [0.0; 2]);
    for _ in 0..60_000 {
        let sa = a.step(h(&ta), &mut ta, &mut ua);
        let sb = b.step(h(&tb), &mut tb, &mut ub);
        assert_eq!(sa, sb);
        assert_eq!(ta, tb);
    }
}

/// The observer and the gain form the loop `x_n' = (c_o - lambda_o) x_n + rho_0` (with
/// `|u| = rho`), which settles at `x_n = rho_0 / (lambda_o - c_o)`, `rho = rho_0 lambda_o /
/// (lambda_o - c_o)`: with `rho_0 = 5`, `lambda_o = 2`, `c_o = 1`, at `x_n = 5`, `rho = 10`.
#[test]
fn norm_observer_loop_settles_where_its_equation_says() {
    let cfg = MonitoringObserverConfig::thesis_ch2_8(2);
    let MonitoringModulation::Constant(rho0) = cfg.modulation else {
        panic!("constant modulation expected")
    };
    let mut c = MonitoringObserverEsc::new(cfg).unwrap();
    let h = |x: &[f64; 2]| -(x[0] * x[0] + (x[1] - x[0] * x[0]).powi(2));
    let (mut th, mut u) = ([-1.5, -1.5], [0.0; 2]);
    let mut last = None;
    // Ten time constants of the loop, 1 / (lambda_o - c_o) = 1 s.
    for _ in 0..100_000 {
        last = Some(c.step(h(&th), &mut th, &mut u));
    }
    let xn = rho0 / (cfg.observer_pole - cfg.observer_gain);
    assert!((c.observer() - xn).abs() < 1e-3 * xn, "{}", c.observer());
    let rho = last.unwrap().rho;
    let want = rho0 * cfg.observer_pole / (cfg.observer_pole - cfg.observer_gain);
    assert!((rho - want).abs() < 1e-3 * want, "rho {rho} vs {want}");
}

/// Every new controller holds its input on a non-finite measurement and continues bit for bit
/// from a snapshot.
#[test]
fn new_methods_hold_on_nan_and_resume_from_snapshots() {
    fn check<C: Controller + Clone>(name: &str, mut c: C, mut fresh: C) {
        let h = |x: &[f64]| -(x[0] * x[0] + (x[1] - x[0] * x[0]).powi(2));
        let (mut th, mut u) = ([-1.5, -1.5], [0.0; 2]);
        for _ in 0..3_000 {
            c.step(h(&th), &mut th, &mut u);
        }
        let before = th;
        let s = c.step(f64::NAN, &mut th, &mut u);
        assert_eq!(s.fault, Some(Fault::NonFiniteMeasurement), "{name}");
        assert_eq!(th, before, "{name}");
        assert_eq!(u, [0.0; 2], "{name}");
        let mut words = [0u64; 256];
        let len = c.save_state(&mut words).unwrap();
        assert_eq!(len, c.state_len(), "{name}");
        fresh.restore_state(&words[..len]).unwrap();
        let mut th2 = th;
        let mut u2 = [0.0; 2];
        for _ in 0..3_000 {
            let a = c.step(h(&th), &mut th, &mut u);
            let b = fresh.step(h(&th2), &mut th2, &mut u2);
            assert_eq!(a, b, "{name}");
        }
        // Damaged or foreign snapshots are refused.
        words[len - 1] ^= 1;
        assert_eq!(
            fresh.restore_state(&words[..len]),
            Err(StateError::ChecksumMismatch),
            "{name}"
        );
        assert!(matches!(
            fresh.restore_state(&words[..len - 1]),
            Err(StateError::WrongLength { .. })
        ));
    }
    let b = BoundedEsConfig {
        goal: Goal::Max,
        ..BoundedEsConfig::at_dt(2, 1e-4)
    };
    check(
        "bounded-es",
        BoundedEsc::new(b).unwrap(),
        BoundedEsc::new(b).unwrap(),
    );
    let m = MonitoringObserverConfig::thesis_ch2_8(2);
    check(
        "monitoring-observer",
        MonitoringObserverEsc::new(m).unwrap(),
        MonitoringObserverEsc::new(m).unwrap(),
    );
    let g = GradientUnitVectorEsc::<2>::default_config();
    check(
        "gradient-unit-vector",
        GradientUnitVectorEsc::new(g).unwrap(),
        GradientUnitVectorEsc::new(g).unwrap(),
    );
    let n = NewtonUnitVectorEsc::<2>::default_config();
    check(
        "newton-unit-vector",
        NewtonUnitVectorEsc::new(n).unwrap(),
        NewtonUnitVectorEsc::new(n).unwrap(),
    );
    // A gradient unit-vector snapshot does not restore a Newton one.
    let gc = GradientUnitVectorEsc::new(g).unwrap();
    let mut words = [0u64; 256];
    let len = gc.save_state(&mut words).unwrap();
    let mut nc = NewtonUnitVectorEsc::new(n).unwrap();
    assert!(matches!(
        nc.restore_state(&words[..len]),
        Err(StateError::WrongController { .. })
    ));
}

/// Limits: bounded ES and the monitoring observer keep the input in the box.
#[test]
fn bounded_es_and_observer_stay_in_the_box() {
    let (lo, hi) = ([-0.2, -1.0], [1.0, 0.1]);
    let limits = Limits::new(&lo, &hi, Some(&[3.0, 3.0])).unwrap();
    let h = |x: &[f64]| -(x[0] * x[0] + (x[1] - x[0] * x[0]).powi(2));
    let mut b = BoundedEsc::new(BoundedEsConfig {
        goal: Goal::Max,
        ..BoundedEsConfig::at_dt(2, 1e-4)
    })
    .unwrap();
    let mut m = MonitoringObserverEsc::new(MonitoringObserverConfig::thesis_ch2_8(2)).unwrap();
    for c in [&mut b as &mut dyn Controller, &mut m as &mut dyn Controller] {
        let (mut th, mut u) = ([0.5, 0.0], [0.0; 2]);
        for _ in 0..50_000 {
            let prev = th;
            c.step_limited(h(&th), &mut th, &mut u, &limits);
            assert!(limits.contains(&th));
            assert!((th[0] - prev[0]).abs() <= 3.0 * 1e-4 && (th[1] - prev[1]).abs() <= 3.0 * 1e-4);
        }
    }
}
