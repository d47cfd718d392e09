//! The tuning rule of `smesc tune` (docs/tuning.md): its arithmetic, and what its gains do on
//! the thesis' ch. 2.8 map and on the quartic with a local minimum, measured against the
//! thesis' own tuning and the step counts `docs/tuning.md` quotes for tuned dither methods.

use std::path::{Path, PathBuf};

use smesc_lab::tune::{probe, tune, tuned_scenario, Knowledge};
use smesc_sim::{run_method, Method, RunOptions, Scenario, Summary};

fn scenario(name: &str) -> Scenario {
    let path: PathBuf = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(name);
    Scenario::from_file(&path).expect("shipped scenario")
}

fn with(s: &Scenario, sets: &[(&str, &str)]) -> Scenario {
    let parsed: Vec<_> = sets
        .iter()
        .map(|(k, v)| ((*k).to_string(), smesc_sim::overrides::parse_value(v)))
        .collect();
    s.with_overrides(&parsed).expect("override")
}

fn knowledge(lower: f64, upper: f64, n: usize, grad_bound: f64) -> Knowledge {
    Knowledge {
        lower: vec![lower; n],
        upper: vec![upper; n],
        grad_bound,
        noise_std: 0.0,
        settling_time: 0.0,
        dt: Some(1e-4),
        resolution: 0.1,
        basin: None,
        y0: None,
        y_best: None,
        tolerance: None,
    }
}

/// Every controller key `tuning` chose (all but `dt`, a scenario key) is in `shipped`'s table
/// of its method, to 6 significant digits.
fn assert_holds_the_tuned_keys(shipped: &Scenario, tuning: &smesc_lab::tune::Tuning) {
    let mine = shipped.controller.merged(shipped.method);
    for c in tuning.choices.iter().filter(|c| c.key != "dt") {
        let (_, v) = mine
            .iter()
            .find(|(k, _)| *k == c.key)
            .unwrap_or_else(|| panic!("{} missing from {}", c.key, shipped.name));
        let v = v.as_float().unwrap();
        assert!(
            (v - c.value).abs() <= 1e-5 * c.value.abs(),
            "{}: shipped {v}, tuned {}",
            c.key,
            c.value
        );
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * (1.0 + b.abs())
}

#[test]
fn each_gain_follows_its_condition() {
    let k = knowledge(-1.5, 1.5, 2, 25.5);
    let t = tune(Method::PeriodicSwitching, &k).unwrap();
    let rho = 0.1 / (1.25 * 25.5 * 1e-4);
    assert!(close(t.value("epsilon").unwrap(), 0.1));
    assert!(close(t.value("rho").unwrap(), rho));
    // The discretization condition with its margin: rho L dt = 0.8 eps.
    assert!(close(t.value("rho").unwrap() * 25.5 * 1e-4, 0.8 * 0.1));
    assert!(close(t.value("ramp").unwrap(), rho * 25.5 / 12.0));
    assert!(close(t.value("lambda").unwrap(), 5.0));
    assert!(close(t.value("period").unwrap(), 2.0 * 3.0 / (2.0 * rho)));
    assert_eq!(t.value("dt"), None, "dt was given, so it is not chosen");
    // Without a probe the climb is bounded by L D_1 / 2.
    let p = rho * 25.5 / 12.0;
    assert!(close(t.predicted_reach_s, 25.5 * 6.0 / 2.0 / p + 3.0 / rho));

    // Noise above the resolution sets the band: 8 sigma.
    let noisy = Knowledge {
        noise_std: 0.05,
        ..k.clone()
    };
    let t = tune(Method::PeriodicSwitching, &noisy).unwrap();
    assert!(close(t.value("epsilon").unwrap(), 8.0 * 0.05));
    assert!(close(t.value("rho").unwrap(), 0.4 / (1.25 * 25.5 * 1e-4)));

    // A plant that settles in 0.44 s: the lag is the settling time (quasi-static), the period
    // gives each direction a hundred of them, and a free dt is a hundredth of it.
    let slow = Knowledge {
        settling_time: 0.44,
        dt: None,
        ..k.clone()
    };
    let t = tune(Method::Monitoring, &slow).unwrap();
    assert!(close(t.value("dt").unwrap(), 0.0044));
    assert!(close(t.value("rho").unwrap(), 0.1 / (1.25 * 25.5 * 0.44)));
    // Half the box per sub-interval (D / (2 rho) = 210 s) is longer than a hundred lags (44 s).
    let rho = 0.1 / (1.25 * 25.5 * 0.44);
    assert!(close(t.value("period").unwrap(), 2.0 * 3.0 / (2.0 * rho)));

    // The basin condition slows the ramp: p = mu rho n / (4 lambda W Ts).
    let basin = Knowledge {
        basin: Some(0.4),
        ..knowledge(-2.0, 2.0, 1, 33.0)
    };
    let t = tune(Method::Monitoring, &basin).unwrap();
    let rho = 0.1 / (1.25 * 33.0 * 1e-4);
    let ts = 4.0 / (2.0 * rho);
    assert!(close(
        t.value("ramp").unwrap(),
        0.1 * rho / (4.0 * 5.0 * 0.4 * ts)
    ));
}

#[test]
fn bad_knowledge_names_the_field() {
    let k = knowledge(-1.5, 1.5, 2, 25.5);
    let err = |k: &Knowledge, m: Method| tune(m, k).unwrap_err().to_string();
    assert!(err(
        &Knowledge {
            grad_bound: 0.0,
            ..k.clone()
        },
        Method::PeriodicSwitching
    )
    .starts_with("grad_bound: must be a finite number > 0"));
    assert!(err(
        &Knowledge {
            noise_std: -1.0,
            ..k.clone()
        },
        Method::PeriodicSwitching
    )
    .starts_with("noise: "));
    assert!(err(
        &Knowledge {
            upper: vec![1.5, -2.0],
            ..k.clone()
        },
        Method::PeriodicSwitching
    )
    .starts_with("bounds: input 2"));
    assert!(err(&k, Method::Newton).starts_with("method: "));
    assert!(err(
        &Knowledge {
            basin: Some(0.4),
            ..k.clone()
        },
        Method::PeriodicSwitching
    )
    .starts_with("basin: "));
    let s = scenario("bench-pv.toml");
    let e = probe(&s, &[0.0], &[30.0], 5, true).unwrap_err().to_string();
    assert!(
        e.starts_with("probe: ") && e.ends_with("bound with grad_bound"),
        "{e}"
    );
    assert!(!e.contains("--"), "{e}");
}

#[test]
fn the_probe_finds_the_steepest_corner_of_the_ch_2_8_box() {
    let s = scenario("successors-ch2.8.toml");
    let p = probe(&s, &[-1.5, -1.5], &[1.5, 1.5], 5, true).unwrap();
    // |dh/dx1| = |2 x1 - 4 x1 (x2 - x1^2)| = 3 + 6 * 3.75 at (+-1.5, -1.5).
    assert!(
        (p.grad_max - (3.0 + 6.0 * 3.75)).abs() < 1e-6,
        "{}",
        p.grad_max
    );
    assert_eq!(p.points, 25);
    assert_eq!(p.measurements, 1 + 25 * 5);
    assert!(p.y_best.abs() < 1e-12, "the grid holds the optimum");
    assert!((p.y0 - -(2.25 + 3.75f64.powi(2))).abs() < 1e-12);
}

/// The yardsticks of `docs/tuning.md`, in steps at dt = 1e-4 until within 0.1 of x* for good,
/// over the three ch. 2.8 starting points: smesc's tuned Newton and a tuned gradient ESC.
const NEWTON_STEPS: [f64; 2] = [3766.0, 4153.0];
const PEER_GRADIENT_STEPS: [f64; 2] = [6901.0, 10577.0];

fn steps(s: &Summary) -> f64 {
    (s.reach_time.expect("reached") / s.dt).round()
}

#[test]
fn the_rule_s_gains_on_the_ch_2_8_map_against_the_thesis_and_the_dither_methods() {
    // The shipped tuned scenario holds exactly the rule's values.
    let base = scenario("successors-ch2.8.toml");
    let p = probe(&base, &[-1.5, -1.5], &[1.5, 1.5], 5, true).unwrap();
    let k = Knowledge {
        grad_bound: p.grad_max,
        y0: Some(p.y0),
        y_best: Some(p.y_best),
        ..knowledge(-1.5, 1.5, 2, p.grad_max)
    };
    let t = tune(Method::PeriodicSwitching, &k).unwrap();
    let tuned = scenario("tuned-ch2.8.toml");
    let spec = tuned.controller_spec(Method::PeriodicSwitching).unwrap();
    let cfg = spec.switching().unwrap();
    assert!((cfg.epsilon - t.value("epsilon").unwrap()).abs() < 1e-9);
    assert!((spec.period_s().unwrap() - t.value("period").unwrap()).abs() < 1e-5);
    // The written scenario reads back with the rule's method selected.
    let written = Scenario::from_toml(&tuned_scenario(&base, &t).unwrap(), "w.toml").unwrap();
    assert_eq!(written.method, Method::PeriodicSwitching);

    let thesis = run_method(
        &scenario("thesis-fig-2.8.toml"),
        Method::Monitoring,
        RunOptions { record: false },
    )
    .unwrap()
    .summary;
    let thesis_err = thesis.error_final.unwrap();
    let thesis_y = thesis.residual.y_ptp;
    let mut all = Vec::new();
    for x0 in ["[-1.5,-1.5]", "[-1.5,1.5]", "[1.5,1.5]"] {
        let s = with(&tuned, &[("plant.x0", x0)]);
        let out = run_method(&s, Method::PeriodicSwitching, RunOptions { record: false })
            .unwrap()
            .summary;
        let n = steps(&out);
        eprintln!(
            "x0 = {x0}: {n} steps, error {:.4}, y p-p {:.4} (thesis: {} steps, {thesis_err:.4}, {thesis_y:.4})",
            out.error_final.unwrap(),
            out.residual.y_ptp,
            steps(&thesis)
        );
        // Measured: 4,199, 5,361, 5,485 steps; final error 0.011-0.013; y p-p 0.0018-0.0021.
        assert!(n < PEER_GRADIENT_STEPS[0], "{n} steps");
        assert!(out.error_final.unwrap() <= thesis_err);
        assert!(out.residual.y_ptp <= thesis_y);
        // The prediction (climb / p + Ts, 0.340 s) is the right order: the runs take 1.2-1.6x.
        let ratio = out.reach_time.unwrap() / t.predicted_reach_s;
        assert!((1.0..2.0).contains(&ratio), "reach / predicted = {ratio}");
        all.push(n);
    }
    // Not fewer steps than the tuned Newton: the slowest of the three takes about 1.3x its
    // worst. The reach is bounded below by the climb |y* - y(x0)| / p, and p = rho L / 12 with
    // rho = eps / (1.25 L dt) gives p = eps / (15 dt): the discretization condition caps the
    // ramp at eps / (15 dt) whatever L is, 16.3 / 66.7 = 0.245 s = 2,447 steps for the climb
    // alone from (-1.5, -1.5).
    assert!(all.iter().any(|&n| n > NEWTON_STEPS[1]));
    // And 35 times fewer than the thesis' own tuning.
    assert!(steps(&thesis) > 35.0 * all.iter().copied().fold(0.0, f64::max));
}

/// What holds the rule back from the tuned Newton on ch. 2.8 (docs/tuning.md, "What limits
/// the speed"). Near x* the periodic switching law stays in a limit cycle whose reach in x is
/// `A = rho eps / (p + lambda)`, about `12 eps / L` with the rule's `p = rho L / 12`; its speed
/// there is that of a gradient flow with gain `rho^2 / (p + lambda)`, and the discretization
/// condition ties `rho` to `eps / (1.25 L dt)`, so the gain is `A / (1.25 L dt)`: a faster
/// approach needs a wider cycle. Measured with the rule at three bands: the tail's reach is
/// `A` within 15 %, and the slowest start's steps times `A` stays near 260 (258-276), so
/// fewer steps than Newton's 3,766 would need `A >= 0.07`, a cycle of 0.07-0.14 (it doubles at
/// some bands, e.g. 0.116-0.122 at eps = 0.125) against the 0.1 ball.
#[test]
fn the_rule_s_speed_is_paid_for_with_the_width_of_its_limit_cycle() {
    let base = scenario("successors-ch2.8.toml");
    let p = probe(&base, &[-1.5, -1.5], &[1.5, 1.5], 5, true).unwrap();
    for eps in [0.05, 0.1, 0.15] {
        let k = Knowledge {
            resolution: eps,
            y0: Some(p.y0),
            y_best: Some(p.y_best),
            ..knowledge(-1.5, 1.5, 2, p.grad_max)
        };
        let t = tune(Method::PeriodicSwitching, &k).unwrap();
        let tuned = Scenario::from_toml(&tuned_scenario(&base, &t).unwrap(), "t.toml").unwrap();
        let a = 12.0 * eps / p.grad_max;
        let mut slowest: f64 = 0.0;
        for x0 in ["[-1.5,-1.5]", "[-1.5,1.5]", "[1.5,1.5]"] {
            let s = with(
                &tuned,
                &[("plant.x0", x0), ("t_end", "6.0"), ("record_every", "1")],
            );
            let out = run_method(&s, Method::PeriodicSwitching, RunOptions::default()).unwrap();
            let reach = out
                .trace
                .t
                .iter()
                .enumerate()
                .filter(|(_, &t)| t >= 2.0)
                .fold(0.0f64, |m, (i, _)| {
                    m.max(out.trace.x[0][i].hypot(out.trace.x[1][i]))
                });
            eprintln!(
                "eps = {eps}, x0 = {x0}: {} steps, tail reach {reach:.4}, A = {a:.4}",
                steps(&out.summary)
            );
            // Measured: 0.026-0.027 (eps 0.05), 0.046-0.051 (0.1), 0.065-0.077 (0.15).
            assert!(reach > 0.85 * a && reach < 1.15 * a, "reach {reach}, A {a}");
            slowest = slowest.max(steps(&out.summary));
        }
        // Measured: 11,613 x 0.0235 = 273, 5,485 x 0.0471 = 258, 3,903 x 0.0706 = 276.
        let product = slowest * a;
        assert!(
            (240.0..300.0).contains(&product),
            "{slowest} steps x A = {product}"
        );
    }
}

#[test]
fn the_rule_with_a_basin_passes_the_local_minimum_of_the_quartic() {
    let base = scenario("multimodal-quartic.toml");
    let p = probe(&base, &[-2.0], &[2.0], 5, false).unwrap();
    // |h'| = |4u^3 + 3u^2 - 4u - 3| is largest at u = 2: 32 + 12 - 8 - 3.
    assert!((p.grad_max - 33.0).abs() < 1e-6);
    let k = Knowledge {
        basin: Some(0.4),
        ..knowledge(-2.0, 2.0, 1, p.grad_max)
    };
    let t = tune(Method::Monitoring, &k).unwrap();
    let tuned = scenario("tuned-quartic.toml");
    let cfg = *tuned
        .controller_spec(Method::Monitoring)
        .unwrap()
        .monitoring()
        .unwrap();
    assert!((cfg.ramp - t.value("ramp").unwrap()).abs() < 1e-4);
    assert!((cfg.mu - t.value("mu").unwrap()).abs() < 1e-12);
    for x0 in ["[-1.5]", "[-2.0]"] {
        let s = with(&tuned, &[("plant.x0", x0)]);
        let out = run_method(&s, Method::Monitoring, RunOptions::default()).unwrap();
        let tail = (out.trace.t.len() * 4) / 5;
        let x = &out.trace.x[0][tail..];
        let lo = x.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let mean = x.iter().sum::<f64>() / x.len() as f64;
        eprintln!(
            "x0 = {x0}: first within 0.1 of 1 at {:?} s, tail x in [{lo:.3}, {hi:.3}], mean {mean:.3}",
            out.summary.first_reach_time
        );
        // In the global basin for the whole tail: right of the barrier at -0.75 and of -0.6,
        // where the map is back below the local minimum's value.
        assert!(lo > -0.6, "tail min {lo}");
        // The price of the rule: the oscillation it keeps wider than the basin (W = 0.4) is
        // about as wide around the global minimum, so x keeps leaving the 0.1 ball. Measured:
        // tail x in [0.917, 1.184] (mean 1.024) from -1.5 and [0.650, 1.028] (mean 0.845)
        // from -2: the rule promises the global basin and a residual of the order of W, no
        // more.
        assert!((mean - 1.0).abs() < 0.4, "tail mean {mean}");
        assert!(hi - lo > 0.2 && hi - lo < 2.0 * 0.4, "tail p-p {}", hi - lo);
        assert!(out.summary.first_reach_time.unwrap() < 5.0);
    }
}

/// `y = -sum (x_i - 0.5)^2` in `n` inputs from `x_i = -1`, with measurement noise `std`.
fn bowl(n: usize, t_end: f64, std: f64) -> Scenario {
    let terms: Vec<String> = (1..=n).map(|i| format!("(x{i} - 0.5)^2")).collect();
    let text = format!(
        "name = \"quadratic-{n}\"\nt_end = {t_end}\n[plant]\nkind = \"static\"\nobjective = \"-({})\"\nx0 = [{}]\noptimum = [{}]\n[controller]\nmethod = \"periodic-switching\"\ngoal = \"max\"\n[noise]\nstd = {std}\nseed = 7\n",
        terms.join(" + "),
        vec!["-1.0"; n].join(", "),
        vec!["0.5"; n].join(", ")
    );
    Scenario::from_toml(&text, &format!("quadratic-{n}")).unwrap()
}

fn request(n: usize) -> smesc_lab::tune::Request {
    smesc_lab::tune::Request {
        method: None,
        bounds: Some(smesc_lab::sweep::Bounds::uniform(-2.0, 2.0, n).unwrap()),
        grad_bound: None,
        probe: None,
        noise: None,
        settling_time: 0.0,
        free_dt: false,
        resolution: smesc_lab::tune::DEFAULT_RESOLUTION,
        basin: None,
    }
}

/// The tuned scenario run at `noise` with `seed`.
fn run_tuned(s: &Scenario, r: &smesc_lab::tune::Report, noise: f64, seed: i64) -> Summary {
    let tuned = Scenario::from_toml(&tuned_scenario(s, &r.tuning).unwrap(), "tuned").unwrap();
    let tuned = with(
        &tuned,
        &[
            ("noise.std", &noise.to_string()),
            ("noise.seed", &seed.to_string()),
        ],
    );
    run_method(
        &tuned,
        Method::PeriodicSwitching,
        RunOptions { record: false },
    )
    .unwrap()
    .summary
}

/// The switching laws' limit cycle reaches `A = rho b / (p + lambda)` along each input, so up
/// to `sqrt(n) A` from `x*`: the rule sizes it to the tolerance in `n` dimensions. On two
/// inputs (ch. 2.8) the cycle is already within it and nothing changes; with a wide slope
/// range `rho` is lowered until `sqrt(n) A` is the tolerance; with a narrow one `rho` stops at
/// the sliding condition's floor `2 (p + lambda) / L` and the band is lowered to
/// `tolerance L / (2 sqrt(n))`, as far as the noise band allows.
#[test]
fn the_limit_cycle_is_sized_by_its_reach_in_n_inputs() {
    let sized = |k: &Knowledge| {
        tune(
            Method::PeriodicSwitching,
            &Knowledge {
                tolerance: Some(0.1),
                ..k.clone()
            },
        )
        .unwrap()
    };
    let k = knowledge(-1.5, 1.5, 2, 25.5);
    let (before, after) = (tune(Method::PeriodicSwitching, &k).unwrap(), sized(&k));
    assert_eq!(
        before.choices, after.choices,
        "ch. 2.8's cycle, 0.062, fits"
    );
    assert!(close(
        after.predicted_final_error.unwrap(),
        2f64.sqrt() * 12.0 * 0.1 / 25.5 / (1.0 + 12.0 * 5.0 / (0.1 / (1.25 * 1e-4)))
    ));

    // Ten inputs, L = 20: rho from 40 down to 0.1 (p + lambda) / (sqrt(10) 0.1).
    let t = sized(&knowledge(-2.0, 2.0, 10, 20.0));
    let (p, lambda) = (40.0 * 20.0 / 12.0, 5.0);
    assert!(close(t.value("epsilon").unwrap(), 0.1));
    assert!(close(t.value("ramp").unwrap(), p));
    assert!(close(
        t.value("rho").unwrap(),
        0.1 * (p + lambda) / (10f64.sqrt() * 0.1)
    ));
    assert!(close(t.predicted_final_error.unwrap(), 0.1));
    assert!(close(
        t.value("period").unwrap(),
        10.0 * 4.0 / (2.0 * t.value("rho").unwrap())
    ));
    assert!(t.checks.iter().all(|c| c.holds));

    // Ten inputs, L = 5: the floor binds, the band falls to 0.1 * 5 / (2 sqrt(10)) = 0.0791.
    let t = sized(&knowledge(-2.0, 2.0, 10, 5.0));
    let b = 0.1 * 5.0 / (2.0 * 10f64.sqrt());
    let p = b / (1.25 * 5.0 * 1e-4) * 5.0 / 12.0;
    assert!(close(t.value("epsilon").unwrap(), b));
    assert!(close(t.value("rho").unwrap(), (p + 5.0) / 2.5));
    // The ramp's condition is the sliding condition at the lowered rho: the steeper half.
    let ramp = t.choices.iter().find(|c| c.key == "ramp").unwrap();
    assert!(
        ramp.condition
            .ends_with("wherever |dh/dx_i| > (p + lambda) / rho = 2.5000"),
        "{}",
        ramp.condition
    );
    assert!(close(t.predicted_final_error.unwrap(), 0.1));
    // With noise std 0.01 the band is the noise band, 0.08, and the cycle's bound stays above.
    let noisy = Knowledge {
        noise_std: 0.01,
        ..knowledge(-2.0, 2.0, 10, 5.0)
    };
    let t = sized(&noisy);
    assert!(close(t.value("epsilon").unwrap(), 0.08));
    assert!(close(
        t.predicted_final_error.unwrap(),
        10f64.sqrt() * 0.08 / 2.5
    ));
    let advice = smesc_lab::tune::advice(&t, 0.1).expect("advice");
    // The advice names the request's fields; a caller spells them (here as flags).
    let flags = advice.render(&|f| format!("--{}", f.key()));
    assert!(
        flags.contains("--noise 0.00988211 --resolution 0.0790569"),
        "{flags}"
    );
    assert!(
        advice
            .to_string()
            .contains("tune with noise 0.00988211 resolution 0.0790569"),
        "{advice}"
    );
    // Monitoring has no such cycle: unchanged.
    let k = knowledge(-2.0, 2.0, 10, 5.0);
    assert_eq!(
        tune(Method::Monitoring, &k).unwrap().choices,
        tune(
            Method::Monitoring,
            &Knowledge {
                tolerance: Some(0.1),
                ..k.clone()
            }
        )
        .unwrap()
        .choices
    );
}

/// `smesc tune`'s settings on the bowl in 10 and 32 inputs without noise: the probe is the
/// Latin hypercube, the cycle's bound is the tolerance, and the runs end within it for good.
#[test]
fn ten_and_thirty_two_inputs_reach_the_tolerance_for_good_at_the_tuned_settings() {
    use smesc_lab::tune::tune_scenario;
    for (n, t_end) in [(10, 10.0), (32, 30.0)] {
        let s = bowl(n, t_end, 0.0);
        let r = tune_scenario(&s, &request(n)).unwrap();
        let p = r.probe.as_ref().unwrap();
        assert_eq!(p.design, "latin-hypercube");
        assert_eq!(p.measurements, 1 + 3125 * (1 + 2 * n));
        let bound = r.tuning.predicted_final_error.unwrap();
        let out = run_tuned(&s, &r, 0.0, 7);
        eprintln!(
            "n = {n}: L = {:.4}, eps {:.4}, rho {:.4}, ramp {:.4}, Ts {:.4}, bound {bound:.4}, predicted reach {:.3} s; final error {:.4}, reach for good {:?} s",
            r.tuning.knowledge.grad_bound,
            r.tuning.value("epsilon").unwrap(),
            r.tuning.value("rho").unwrap(),
            r.tuning.value("ramp").unwrap(),
            r.tuning.value("period").unwrap(),
            r.tuning.predicted_reach_s,
            out.error_final.unwrap(),
            out.reach_time
        );
        assert!(bound <= 0.1 + 1e-9, "{bound}");
        assert!(r.tuning.advice.is_none());
        // Measured: n = 10, final error 0.0351, for good from 2.53 s (predicted 1.24 s);
        // n = 32, 0.0452 from 13.8 s (predicted 6.25 s).
        assert!(out.error_final.unwrap() < 0.05);
        let reach = out.reach_time.expect("reached for good");
        assert!(reach < 3.0 * r.tuning.predicted_reach_s, "{reach}");
    }
}

/// Ten inputs, `smesc tune`'s settings at four noise levels. At std 0.005 and 0.002 the band
/// that fits the cycle (0.0790) is above the noise band, the bound is the tolerance, a band
/// crossing spans more samples than the noise needs, and the runs stay within 0.1 for good
/// from about 2.5-3.4 s of 20. At std 0.01 the noise band `8 sigma = 0.08` sets the band and
/// the bound stays at 0.101; at the ramp of the sliding condition a band is crossed in 14
/// samples and the noise, averaged over so few, moves each switching instant: the runs keep
/// leaving the ball until 18-20 s. The noise condition slows the ramp until a crossing spans
/// `(6 * 8 sigma / eps)^2 = 36` samples, and the runs stay within 0.1 from 7.9-8.6 s. At std
/// 0.02 the same condition holds, but the band 0.16 puts the cycle's bound at 0.20: the runs
/// end within 0.1 and keep leaving it until the last second.
#[test]
fn a_noisy_ten_input_quadratic_at_the_tuned_settings() {
    use smesc_lab::tune::tune_scenario;
    let s = bowl(10, 20.0, 0.01);
    let r = tune_scenario(&s, &request(10)).unwrap();
    let bound = r.tuning.predicted_final_error.unwrap();
    assert!((bound - 0.1012).abs() < 1e-4, "{bound}");
    let advice = r.tuning.advice.as_ref().expect("advice").to_string();
    assert!(
        advice.contains("noise 0.00987958 resolution 0.0790367"),
        "{advice}"
    );
    let json = serde_json::to_value(&r).unwrap();
    assert_eq!(json["advice"], advice.as_str());
    // Samples per band crossing, eps / ((p + lambda) dt).
    let crossing = |r: &smesc_lab::tune::Report| {
        let v = |k: &str| r.tuning.value(k).unwrap();
        v("epsilon") / ((v("ramp") + v("lambda")) * 1e-4)
    };
    let k = crossing(&r);
    assert!((k - 36.0).abs() < 1e-6, "{k} samples per crossing");
    let ramp = r.tuning.choices.iter().find(|c| c.key == "ramp").unwrap();
    assert!(
        ramp.condition.starts_with("the noise"),
        "{}",
        ramp.condition
    );
    // The self-check tests the averaging too, a sixth condition only when there is noise.
    let names: Vec<&str> = r.tuning.checks.iter().map(|c| c.condition).collect();
    assert_eq!(names.len(), 6, "{names:?}");
    assert_eq!(names[5], "noise averaging");
    assert!(
        r.tuning.checks.iter().all(|c| c.holds),
        "{:?}",
        r.tuning.checks
    );
    let quiet = tune_scenario(&bowl(10, 20.0, 0.0), &request(10)).unwrap();
    assert_eq!(quiet.tuning.checks.len(), 5);
    assert!((r.tuning.value("ramp").unwrap() - (0.08 / 36e-4 - 5.0)).abs() < 1e-9);
    // rho at the sliding condition's floor 2 (p + lambda) / L for the slower ramp.
    let floor = 2.0 * (0.08 / 36e-4) / r.tuning.knowledge.grad_bound;
    assert!((r.tuning.value("rho").unwrap() - floor).abs() < 1e-9);
    let measure = |r: &smesc_lab::tune::Report, sigma: f64| -> Vec<(f64, Option<f64>)> {
        [7, 8, 9]
            .iter()
            .map(|&seed| {
                let out = run_tuned(&s, r, sigma, seed);
                eprintln!(
                    "noise {sigma} seed {seed}: eps {:.4} rho {:.4} ramp {:.4} bound {:.4}: final error {:.4}, reach for good {:?}, first {:?}",
                    r.tuning.value("epsilon").unwrap(),
                    r.tuning.value("rho").unwrap(),
                    r.tuning.value("ramp").unwrap(),
                    r.tuning.predicted_final_error.unwrap(),
                    out.error_final.unwrap(),
                    out.reach_time,
                    out.first_reach_time
                );
                (out.error_final.unwrap(), out.reach_time)
            })
            .collect()
    };
    // Measured: final errors 0.0474, 0.0398, 0.0409; for good from 8.61, 8.55, 7.93 s (at the
    // sliding condition's ramp 53.3, 14 samples a crossing: 19.80, 18.17, 19.74 s).
    for (e, reach) in measure(&r, 0.01) {
        assert!(e < 0.08, "{e}");
        assert!(reach.expect("reached for good") < 10.5, "{reach:?}");
    }
    // Measured: std 0.005, final 0.0592, 0.0587, 0.0519, for good from 2.83, 3.40, 2.69 s;
    // std 0.002, final 0.0409-0.0422, for good from 2.53-2.55 s. A crossing spans 13.7
    // samples, more than the noise condition's (6 * 8 sigma / eps)^2 = 9.2 and 1.5: the
    // sliding condition's ramp eps / (15 dt) is kept.
    for sigma in [0.005, 0.002] {
        let r = tune_scenario(&bowl(10, 20.0, sigma), &request(10)).unwrap();
        assert!(r.tuning.predicted_final_error.unwrap() <= 0.1 + 1e-9);
        assert!(r.tuning.advice.is_none());
        let eps = r.tuning.value("epsilon").unwrap();
        assert!((r.tuning.value("ramp").unwrap() - eps / 15e-4).abs() < 1e-9);
        for (e, reach) in measure(&r, sigma) {
            assert!(e < 0.07, "{e}");
            assert!(reach.expect("reached") < 4.0, "{reach:?}");
        }
    }
    // Std 0.02: a crossing of 36 samples again, but the band 8 sigma = 0.16 puts the cycle's
    // bound, 2 sqrt(n) eps / L, at 0.20: what stops it is the cycle, not the noise's
    // averaging. Measured: final errors 0.0844, 0.0842, 0.0747, within 0.1 for good only from
    // 20.00, 19.95, 19.92 s of 20.
    let s = bowl(10, 20.0, 0.02);
    let r = tune_scenario(&s, &request(10)).unwrap();
    assert!((crossing(&r) - 36.0).abs() < 1e-6);
    let bound = r.tuning.predicted_final_error.unwrap();
    assert!((bound - 0.2024).abs() < 1e-3, "{bound}");
    for (e, reach) in measure(&r, 0.02) {
        assert!(e < 0.1, "{e}");
        assert!(reach.map_or(true, |t| t > 15.0), "{reach:?}");
    }
}

/// The probe's work is known and capped before anything is allocated: `1 + points (1 + 2 n)`
/// measurements, the whole Latin hypercube of 3125 points up to 399 inputs (803,126
/// measurements at 128), fewer points beyond, and a refusal naming the bound to give when even
/// 100 points would exceed the cap (or a grid's count overflows).
#[test]
fn the_probe_s_work_is_bounded_before_it_starts() {
    use smesc_lab::tune::{
        default_design, planned_measurements, probe_points, Design, MAX_PROBE_MEASUREMENTS,
    };
    assert_eq!(default_design(5), Design::Grid(5));
    assert_eq!(default_design(6), Design::LatinHypercube(3125));
    assert_eq!(default_design(128), Design::LatinHypercube(3125));
    assert_eq!(
        planned_measurements(default_design(128), 128),
        Some(803_126)
    );
    assert_eq!(default_design(399), Design::LatinHypercube(3125));
    assert_eq!(default_design(400), Design::LatinHypercube(3121));
    assert!(planned_measurements(default_design(400), 400).unwrap() <= MAX_PROBE_MEASUREMENTS);
    assert_eq!(planned_measurements(Design::Grid(2), 64), None);
    let s = bowl(64, 1.0, 0.0);
    let (lo, hi) = (vec![-2.0; 64], vec![2.0; 64]);
    let e = probe_points(&s, &lo, &hi, Design::Grid(2), true)
        .unwrap_err()
        .to_string();
    assert_eq!(e, "probe: a probe of 64 inputs would take too many measurements, above the cap of 2500000: give a bound on |dh/dx_i| over the box with grad_bound L (then no probe runs)");
    let e = probe_points(&s, &lo, &hi, Design::LatinHypercube(99), true)
        .unwrap_err()
        .to_string();
    assert_eq!(e, "probe: a probe of 64 inputs would take 12901 measurements for the fewest points of a Latin hypercube (100), above the cap of 2500000: give a bound on |dh/dx_i| over the box with grad_bound L (then no probe runs)");
    // 128 inputs: the probe of `smesc tune`, in bounded time.
    let s = bowl(128, 1.0, 0.0);
    let started = std::time::Instant::now();
    let r = smesc_lab::tune::tune_scenario(&s, &request(128)).unwrap();
    let p = r.probe.as_ref().unwrap();
    assert_eq!((p.points, p.measurements), (3125, 803_126));
    assert!((4.99..=5.0).contains(&p.grad_max), "{}", p.grad_max);
    assert!(r.tuning.predicted_final_error.unwrap() <= 0.1 + 1e-9);
    eprintln!(
        "128 inputs: tuned in {:.2} s; eps {:.5}, rho {:.4}, ramp {:.4}, Ts {:.3} s",
        started.elapsed().as_secs_f64(),
        r.tuning.value("epsilon").unwrap(),
        r.tuning.value("rho").unwrap(),
        r.tuning.value("ramp").unwrap(),
        r.tuning.value("period").unwrap()
    );
}

/// The hybrid's rule (docs/tuning.md, "The hybrid"): a coarse search whose band comes from the
/// box and the slope, its cycle `12 mu / L` a sixth of the box, with the monitoring rule's
/// `rho`, ramp and `lambda` and half the box per sub-interval; bounded ES's dither a few % of
/// the box within half the tolerance, its gain `D / (L a^2)`; the detector's width the search's
/// cycle in `n` inputs with 25 % margin.
#[test]
fn the_hybrid_s_rule_sizes_a_coarse_search_its_local_law_and_its_detector() {
    let k = Knowledge {
        tolerance: Some(0.1),
        ..knowledge(-1.5, 1.5, 2, 25.5)
    };
    let t = tune(Method::Hybrid, &k).unwrap();
    assert_eq!(t.method, Method::Hybrid);
    let mu = 25.5 * 3.0 / 72.0;
    let rho = mu / (1.25 * 25.5 * 1e-4);
    let p = rho * 25.5 / 12.0;
    assert!(close(t.value("mu").unwrap(), mu));
    assert!(close(t.value("rho").unwrap(), rho));
    assert!(close(t.value("ramp").unwrap(), p));
    assert!(close(t.value("lambda").unwrap(), 5.0));
    // Half the box per sub-interval, 45 samples: above the hybrid's floor of 25.
    assert!(close(t.value("period").unwrap(), 2.0 * 3.0 / (2.0 * rho)));
    // min(0.02 D, tol / 2) for one pair of inputs.
    assert!(close(t.value("oscillation_size").unwrap(), 0.05));
    assert!(close(t.value("gain").unwrap(), 3.0 / (25.5 * 0.05 * 0.05)));
    assert!(close(
        t.value("settle_range").unwrap(),
        1.25 * 2f64.sqrt() * rho * mu / p
    ));
    assert!(t.checks.iter().all(|c| c.holds), "{:?}", t.checks);
    for c in &t.choices {
        assert!(!c.condition.is_empty(), "{}", c.key);
    }
    // The detector's width is the search's cycle, 12 mu / L per input, in n inputs.
    assert!(close(
        t.value("settle_range").unwrap(),
        1.25 * 2f64.sqrt() * 12.0 * mu / 25.5
    ));

    // Five inputs: three pairs share the tolerance, the box's 2 % is wider.
    let t = tune(
        Method::Hybrid,
        &Knowledge {
            tolerance: Some(0.1),
            ..knowledge(-2.0, 2.0, 5, 10.0)
        },
    )
    .unwrap();
    let a = 0.1 / (2.0 * 3f64.sqrt());
    assert!(close(t.value("oscillation_size").unwrap(), a));
    assert!(close(t.value("gain").unwrap(), 4.0 / (10.0 * a * a)));

    // Half the box at rho is 45 lags whatever L and D (D / (2 rho) = 1.25 L tau 72 / (2 L)),
    // so only noise above the coarse band, which sets the band and so a faster rho, brings the
    // sub-interval to its floor of 25 lags: here 12.
    let noisy = Knowledge {
        noise_std: 0.5,
        ..k.clone()
    };
    let t = tune(Method::Hybrid, &noisy).unwrap();
    assert!(close(t.value("mu").unwrap(), 4.0));
    // And the gain is capped so the noise band moves the dither's phase by one radian.
    assert!(close(t.value("gain").unwrap(), 1.0 / 4.0));
    assert!(close(t.value("period").unwrap(), 2.0 * 25.0 * 1e-4));
    assert!(t.checks.iter().all(|c| c.holds), "{:?}", t.checks);
    // The basin condition is met by the coarse search's own ramp up to W = D / (1080 lambda dt)
    // = 1.85 D (the cap over rho L / 12 is 3 mu n / (lambda W L Ts)); a wider basin slows the
    // ramp as for monitoring, which widens the search's cycle and so the detector's width.
    let t = tune(
        Method::Hybrid,
        &Knowledge {
            basin: Some(7.0),
            tolerance: Some(0.1),
            ..knowledge(-2.0, 2.0, 1, 33.0)
        },
    )
    .unwrap();
    assert!(close(
        t.value("ramp").unwrap(),
        33.0 * 4.0 / 72.0 / (1.25 * 1e-4) / 12.0
    ));
    let basin = Knowledge {
        basin: Some(10.0),
        tolerance: Some(0.1),
        ..knowledge(-2.0, 2.0, 1, 33.0)
    };
    let t = tune(Method::Hybrid, &basin).unwrap();
    let (mu, rho) = (33.0 * 4.0 / 72.0, 33.0 * 4.0 / 72.0 / (1.25 * 33.0 * 1e-4));
    let ts = 4.0 / (2.0 * rho);
    let p = mu * rho / (4.0 * 5.0 * 10.0 * ts);
    assert!(p < rho * 33.0 / 12.0);
    assert!(close(t.value("ramp").unwrap(), p));
    assert!(close(t.value("settle_range").unwrap(), 1.25 * rho * mu / p));
}

/// Steps until within 0.1 of x* for good (and the final error) from each start.
fn hybrid_runs(s: &Scenario, starts: &[&str]) -> Vec<(f64, f64)> {
    starts
        .iter()
        .map(|x0| {
            let out = run_method(
                &with(s, &[("plant.x0", x0)]),
                Method::Hybrid,
                RunOptions { record: false },
            )
            .unwrap()
            .summary;
            let n = steps(&out);
            eprintln!(
                "{}: x0 = {x0}: {n} steps, final error {:.4}",
                s.name,
                out.error_final.unwrap()
            );
            (n, out.error_final.unwrap())
        })
        .collect()
}

/// A base scenario, the shipped tuned one, the box's half width, three starts, the steps
/// measured from them and the steps of the methods to beat.
type Case = (
    &'static str,
    &'static str,
    f64,
    [&'static str; 3],
    [f64; 3],
    [f64; 3],
);

/// The shipped `tuned-hybrid-*.toml` hold the settings of one `smesc tune --method hybrid`
/// call, written as the tool writes them, and reach in fewer steps than bounded ES's best run
/// of a grid on the ch. 2.8 map (636, 712, 953) and than the best gradient methods on the
/// quartic, the global minimum from every start.
#[test]
fn the_tuned_hybrid_scenarios_are_one_tune_call_and_reach_in_fewer_steps() {
    use smesc_lab::tune::tune_scenario;
    let cases: [Case; 2] = [
        (
            "hybrid-ch2.8.toml",
            "tuned-hybrid-ch2.8.toml",
            1.5,
            ["[-1.5,-1.5]", "[-1.5,1.5]", "[1.5,1.5]"],
            // Measured 410, 290, 198; bounded ES's best of a grid 636, 712, 953.
            [410.0, 290.0, 198.0],
            [636.0, 712.0, 953.0],
        ),
        (
            "hybrid-quartic.toml",
            "tuned-hybrid-quartic.toml",
            2.0,
            ["[-2.0]", "[-1.5]", "[0.0]"],
            // Measured 589, 207, 169; the best gradient methods 2,256, 2,193, 881.
            [589.0, 207.0, 169.0],
            [2256.0, 2193.0, 881.0],
        ),
    ];
    for (base, shipped, half, starts, measured, others) in cases {
        let base = scenario(base);
        let r = tune_scenario(
            &base,
            &smesc_lab::tune::Request {
                method: Some(Method::Hybrid),
                bounds: Some(
                    smesc_lab::sweep::Bounds::uniform(-half, half, base.inputs()).unwrap(),
                ),
                ..request(base.inputs())
            },
        )
        .unwrap();
        let shipped = scenario(shipped);
        assert_eq!(shipped.method, Method::Hybrid);
        assert_holds_the_tuned_keys(&shipped, &r.tuning);
        // The tool's own file runs as the shipped one does.
        let written =
            Scenario::from_toml(&tuned_scenario(&base, &r.tuning).unwrap(), "w.toml").unwrap();
        let runs = hybrid_runs(&shipped, &starts);
        assert_eq!(runs, hybrid_runs(&written, &starts));
        for ((n, e), (m, other)) in runs.iter().zip(measured.iter().zip(others)) {
            assert!(
                *n <= 1.1 * m && *n < other,
                "{n} steps (measured {m}, against {other})"
            );
            // Within 0.1 of the global optimum at the end: the dither's amplitude, 0.05.
            assert!(*e < 0.06, "{e}");
        }
    }
}

/// With noise std 0.01 on the ch. 2.8 map the rule's gain is 1 / (8 sigma) = 12.5, not 47: at
/// 47 the noise moves the dither's phase k C by 3.8 rad over the noise band and the runs
/// reach 0.1 for good only at 19,275 steps of 20,000 (seed 7); at 12.5 they do in 615, 496
/// and 268 steps.
#[test]
fn a_noisy_ch_2_8_map_caps_the_hybrid_s_gain_by_the_noise() {
    use smesc_lab::tune::tune_scenario;
    let base = scenario("hybrid-ch2.8.toml");
    let r = tune_scenario(
        &base,
        &smesc_lab::tune::Request {
            method: Some(Method::Hybrid),
            bounds: Some(smesc_lab::sweep::Bounds::uniform(-1.5, 1.5, 2).unwrap()),
            noise: Some(0.01),
            ..request(2)
        },
    )
    .unwrap();
    assert!(close(r.tuning.value("gain").unwrap(), 12.5));
    let tuned = Scenario::from_toml(&tuned_scenario(&base, &r.tuning).unwrap(), "t.toml").unwrap();
    let tuned = with(&tuned, &[("noise.std", "0.01"), ("noise.seed", "7")]);
    let runs = hybrid_runs(&tuned, &["[-1.5,-1.5]", "[-1.5,1.5]", "[1.5,1.5]"]);
    // Measured 615, 496, 268 steps, final errors 0.041-0.042.
    for ((n, e), m) in runs.iter().zip([615.0, 496.0, 268.0]) {
        assert!(*n <= 1.1 * m, "{n} steps (measured {m})");
        assert!(*e < 0.06, "{e}");
    }
}

/// The ch. 2.8 map behind a first-order lag of 0.05 s on each input
/// (`scenarios/lag-ch2.8.toml`: an LTI plant, `A = -20 I`, `B = 20 I`, `C = I`, so the static
/// map is the ch. 2.8 map). A plant with dynamics is not probed: `smesc tune --box=-1.5:1.5
/// --grad-bound 25.5 --settling-time 0.2 --free-dt` (the settling time 4 time constants) gives
/// the keys of `scenarios/tuned-lag-ch2.8.toml`, the quasi-static condition `rho L tau = 0.8
/// eps` with `tau = 0.2 s` and `dt = tau / 100`, and from the three ch. 2.8 starts the tuned
/// runs are within 0.1 of z* for good.
#[test]
fn a_first_order_lag_on_the_ch_2_8_map_at_the_tuned_settings() {
    use smesc_lab::tune::tune_scenario;
    let base = scenario("lag-ch2.8.toml");
    let r = tune_scenario(
        &base,
        &smesc_lab::tune::Request {
            bounds: Some(smesc_lab::sweep::Bounds::uniform(-1.5, 1.5, 2).unwrap()),
            grad_bound: Some(25.5),
            settling_time: 0.2,
            free_dt: true,
            ..request(2)
        },
    )
    .unwrap();
    assert!(r.probe.is_none());
    let rho = 0.1 / (1.25 * 25.5 * 0.2);
    assert!(close(r.tuning.value("rho").unwrap(), rho));
    assert!(close(r.tuning.value("ramp").unwrap(), rho * 25.5 / 12.0));
    // lambda capped at p: 5 would need |dh/dx_i| > 319 to slide, above the bound.
    assert!(close(r.tuning.value("lambda").unwrap(), rho * 25.5 / 12.0));
    assert!(close(
        r.tuning.value("period").unwrap(),
        2.0 * 3.0 / (2.0 * rho)
    ));
    assert!(close(r.tuning.value("dt").unwrap(), 0.002));
    let shipped = scenario("tuned-lag-ch2.8.toml");
    assert_eq!(shipped.method, Method::PeriodicSwitching);
    assert!(close(shipped.dt_s, 0.002));
    assert_holds_the_tuned_keys(&shipped, &r.tuning);
    // Measured (t_end 2,500 s at dt = 2e-3): within 0.1 for good after 513,737, 901,354 and
    // 887,847 steps (1,027, 1,803, 1,776 s); final errors 0.0034, 0.0048, 0.0074.
    for (x0, measured) in [
        ("[-1.5,-1.5]", 513_737.0),
        ("[-1.5,1.5]", 901_354.0),
        ("[1.5,1.5]", 887_847.0),
    ] {
        let out = run_method(
            &with(&shipped, &[("plant.x0", x0)]),
            Method::PeriodicSwitching,
            RunOptions { record: false },
        )
        .unwrap()
        .summary;
        let n = steps(&out);
        let e = out.error_final.unwrap();
        eprintln!("lag, x0 = {x0}: {n} steps, final error {e:.4}");
        assert!(n <= 1.1 * measured, "{n} steps (measured {measured})");
        assert!(e < 0.02, "{e}");
    }
}
