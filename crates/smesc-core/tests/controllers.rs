//! Behaviour of the two sliding-mode controllers against what the thesis proves, on maps
//! written in Rust (the simulator's own tests run the shipped scenario files).

use proptest::prelude::*;
use smesc_core::{
    ConfigError, Controller, Fault, Goal, MonitoringConfig, MonitoringEsc, MonitoringModulation,
    PeriodRule, Restart, SignMemory, SwitchingConfig, SwitchingEsc, SwitchingLaw,
    SwitchingModulation, MAX_PER_DIRECTION_INPUTS,
};

/// The thesis' Rosenbrock-type map, eq. (2.39).
fn rosenbrock(x: &[f64]) -> f64 {
    let a = x[1] - x[0] * x[0];
    -(x[0] * x[0] + a * a)
}

fn run(c: &mut dyn Controller, h: &dyn Fn(&[f64]) -> f64, x: &mut [f64], seconds: f64) {
    let mut u = vec![0.0; x.len()];
    let steps = (seconds / c.dt_s()).round() as usize;
    for _ in 0..steps {
        c.step(h(x), x, &mut u);
    }
}

fn norm(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>().sqrt()
}

#[test]
fn invalid_parameters_are_refused_by_name() {
    let ok = MonitoringConfig::thesis_ch2_8(2);
    let cases: [(MonitoringConfig, &str); 8] = [
        (MonitoringConfig { mu: 0.0, ..ok }, "mu"),
        (MonitoringConfig { mu: -0.1, ..ok }, "mu"),
        (MonitoringConfig { lambda: 0.0, ..ok }, "lambda"),
        (
            MonitoringConfig {
                lambda: f64::NAN,
                ..ok
            },
            "lambda",
        ),
        (
            MonitoringConfig {
                period_s: 0.0,
                ..ok
            },
            "period",
        ),
        (MonitoringConfig { dt_s: -1e-4, ..ok }, "dt"),
        (
            MonitoringConfig {
                ramp: f64::NAN,
                ..ok
            },
            "ramp",
        ),
        (
            MonitoringConfig {
                modulation: MonitoringModulation::Constant(f64::INFINITY),
                ..ok
            },
            "rho",
        ),
    ];
    for (cfg, name) in cases {
        let err = MonitoringEsc::new(cfg).unwrap_err();
        let text = err.to_string();
        assert!(text.contains(&format!("`{name}`")), "{name}: {text}");
    }
    assert_eq!(
        MonitoringEsc::new(MonitoringConfig { inputs: 0, ..ok }).unwrap_err(),
        ConfigError::NoInputs
    );
    assert!(MonitoringEsc::new(MonitoringConfig {
        initial_sign: 0.5,
        ..ok
    })
    .is_err());
    assert!(MonitoringEsc::new(MonitoringConfig {
        ramp_start: Some(f64::NAN),
        ..ok
    })
    .is_err());

    let ok = SwitchingConfig::thesis_ch3_4(2);
    let cases: [(SwitchingConfig, &str); 6] = [
        (SwitchingConfig { epsilon: 0.0, ..ok }, "epsilon"),
        (
            SwitchingConfig {
                epsilon: f64::NAN,
                ..ok
            },
            "epsilon",
        ),
        (
            SwitchingConfig {
                law: SwitchingLaw::Integral { lambda: -5.0 },
                ..ok
            },
            "lambda",
        ),
        (
            SwitchingConfig {
                period_s: f64::NAN,
                ..ok
            },
            "period",
        ),
        (SwitchingConfig { dt_s: 0.0, ..ok }, "dt"),
        (
            SwitchingConfig {
                modulation: SwitchingModulation::Bounded {
                    lh: 0.0,
                    delta: 0.1,
                },
                ..ok
            },
            "lh",
        ),
    ];
    for (cfg, name) in cases {
        let text = SwitchingEsc::new(cfg).unwrap_err().to_string();
        assert!(text.contains(&format!("`{name}`")), "{name}: {text}");
    }
}

#[test]
fn eq_3_11_modulation_gives_the_thesis_gain() {
    // Ch. 3.4: p = 0.5, lambda = 5, L_h = 0.6, delta = 0.1 gives rho = 5.5 / 0.6 + 0.1 = 9.27,
    // which the thesis rounds to 9.3.
    let c = SwitchingEsc::new(SwitchingConfig {
        modulation: SwitchingModulation::Bounded {
            lh: 0.6,
            delta: 0.1,
        },
        ..SwitchingConfig::thesis_ch3_4(2)
    })
    .unwrap();
    assert!((c.rho() - (0.5 + 5.0) / 0.6 - 0.1).abs() < 1e-12);
    assert!((c.rho() - 9.3).abs() < 0.05);
}

#[test]
fn a_non_finite_measurement_holds_the_input_and_keeps_the_state() {
    // The switching law starts from the thesis' ch. 3.4 initial condition: from (-1.5, -1.5) it
    // needs a finer step (see the simulator's discretization test).
    for (mut c, x0) in [
        (
            Box::new(MonitoringEsc::new(MonitoringConfig::thesis_ch2_8(2)).unwrap())
                as Box<dyn Controller>,
            [-1.5, -1.5],
        ),
        (
            Box::new(SwitchingEsc::new(SwitchingConfig::thesis_ch3_4(2)).unwrap()),
            [-1.5, 1.5],
        ),
    ] {
        let mut x = x0;
        let mut u = [0.0; 2];
        run(c.as_mut(), &rosenbrock, &mut x, 0.3);
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let before = x;
            let s = c.step(bad, &mut x, &mut u);
            assert_eq!(s.fault, Some(Fault::NonFiniteMeasurement));
            assert_eq!(x, before, "input held");
            assert_eq!(u, [0.0, 0.0]);
        }
        // The next finite measurement is handled normally and nothing became NaN.
        let s = c.step(rosenbrock(&x), &mut x, &mut u);
        assert!(s.fault.is_none() && s.e.is_finite() && s.signal.is_finite());
        run(c.as_mut(), &rosenbrock, &mut x, 19.7);
        assert!(norm(&x) < 0.1, "still converges after faults: {x:?}");
    }
}

/// Proposition 1(a): started with the wrong sign estimate, the monitoring function corrects it
/// before `tau_i + eps` with `eps < mu / gamma`, gamma the growth rate of |e| (eq. 2.25):
/// `d|e|/dt = rho |k_p1| - p sgn(e)`, at least `rho |k_p1| - p`.
#[test]
fn proposition_1a_wrong_sign_is_corrected_within_the_proof_bound() {
    let cfg = MonitoringConfig {
        initial_sign: -1.0,
        ..MonitoringConfig::thesis_ch2_8(2)
    };
    let mut c = MonitoringEsc::new(cfg).unwrap();
    let mut x = [-1.5_f64, -1.5];
    let mut u = [0.0; 2];
    // k_p1 = dh/dx1 = -(2 x1 - 4 x1 (x2 - x1^2)) = 25.5 at x0, so the correct U is +1.
    let kp1 = -(2.0 * x[0] - 4.0 * x[0] * (x[1] - x[0] * x[0]));
    assert!((kp1 - 25.5).abs() < 1e-12);
    let bound = cfg.mu / (5.0 * kp1 - cfg.ramp);
    let mut first_switch = None;
    for _ in 0..100 {
        let s = c.step(rosenbrock(&x), &mut x, &mut u);
        if s.switched {
            first_switch = Some((s.t_s, s.sign));
            break;
        }
    }
    let (t, sign) = first_switch.expect("the sign estimate must switch");
    // One step for sgn(0) = 0 at the start (e(0) = 0) and one for detecting the crossing late.
    assert!(
        t <= bound + 2.0 * cfg.dt_s,
        "switched at {t} s, bound {bound} s"
    );
    assert!(bound < 1e-3, "the thesis' 'within a ms': {bound}");
    assert_eq!(sign, 1.0, "U = sgn(k_p1) after the switch");
    // Then sliding mode: |e| stays below mu for the rest of the first sub-interval's tracking.
    let mut worst: f64 = 0.0;
    for _ in 0..1000 {
        let s = c.step(rosenbrock(&x), &mut x, &mut u);
        assert!(
            !s.switched,
            "no further switching while tracking, t = {}",
            s.t_s
        );
        worst = worst.max(s.e.abs());
    }
    assert!(worst < cfg.mu, "|e| in sliding mode {worst}");
}

#[test]
fn minimization_finds_a_shifted_bowl() {
    let bowl = |x: &[f64]| 3.0 + (x[0] - 1.0).powi(2) + 2.0 * (x[1] + 2.0).powi(2);
    let mut c = MonitoringEsc::new(MonitoringConfig {
        goal: Goal::Min,
        ramp_limit: None,
        ..MonitoringConfig::thesis_ch2_8(2)
    })
    .unwrap();
    let mut x = [-2.0, 1.0];
    run(&mut c, &bowl, &mut x, 20.0);
    let err = ((x[0] - 1.0).powi(2) + (x[1] + 2.0).powi(2)).sqrt();
    assert!(err < 0.05, "monitoring min: {x:?}");

    // y(0) = 30 is 27 above the minimum: a steeper ramp than the thesis' 0.5 gets there in 9 s.
    let mut c = SwitchingEsc::new(SwitchingConfig {
        goal: Goal::Min,
        ramp: 3.0,
        ramp_start: None,
        ramp_limit: None,
        ..SwitchingConfig::thesis_ch3_4(2)
    })
    .unwrap();
    let mut x = [-2.0, 1.0];
    let mut u = [0.0; 2];
    let mut last = None;
    for _ in 0..200_000 {
        last = Some(c.step(bowl(&x), &mut x, &mut u));
    }
    let err = ((x[0] - 1.0).powi(2) + (x[1] + 2.0).powi(2)).sqrt();
    assert!(err < 0.05, "switching min: {x:?}");
    // Reported values are in the user's sense: e = y - reference.
    let s = last.unwrap();
    assert!(s.e.is_finite() && s.reference.is_finite());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Eq. (2.23), |e(t)| <= phi(t), after every step, with the monitoring function built as
    /// eq. (2.20) says: phi >= mu, and between switchings and direction changes phi - mu decays
    /// exactly as exp(-lambda dt).
    #[test]
    fn monitoring_function_bounds_the_error(
        a in 0.2f64..5.0, b in 0.2f64..5.0, c in -0.9f64..0.9,
        x0 in prop::array::uniform2(-3.0f64..3.0),
        mu in 0.01f64..0.5, lambda in 0.1f64..5.0, rho in 0.5f64..20.0,
        p in 0.1f64..5.0, period in 0.2f64..2.0, sign in prop::bool::ANY,
        bounded in prop::bool::ANY, options in (prop::bool::ANY, prop::bool::ANY),
    ) {
        let cross = c * (a * b).sqrt();
        let h = move |x: &[f64]| -(a * x[0] * x[0] + b * x[1] * x[1] + 2.0 * cross * x[0] * x[1]) + x[0];
        let cfg = MonitoringConfig {
            inputs: 2,
            dt_s: 1e-3,
            period_s: period,
            ramp: p,
            ramp_start: None,
            ramp_limit: Some(10.0),
            ramp_lead: None,
            lambda,
            mu,
            modulation: if bounded {
                MonitoringModulation::Bounded { lh: 0.5, gamma: rho / 10.0 }
            } else {
                MonitoringModulation::Constant(rho)
            },
            goal: Goal::Max,
            initial_sign: if sign { 1.0 } else { -1.0 },
            restart: if options.0 { Restart::Never } else { Restart::EveryDirection },
            sign_memory: if options.1 { SignMemory::PerDirection } else { SignMemory::Shared },
        };
        let decay = (-lambda * cfg.dt_s).exp();
        let mut esc = MonitoringEsc::new(cfg).unwrap();
        let mut x = x0;
        let mut u = [0.0; 2];
        let mut prev_phi: Option<f64> = None;
        for _ in 0..5_000 {
            let s = esc.step(h(&x), &mut x, &mut u);
            prop_assert!(s.e.is_finite() && s.signal.is_finite());
            prop_assert!(s.e.abs() <= s.signal, "|e| = {} > phi = {} at t = {}", s.e.abs(), s.signal, s.t_s);
            prop_assert!(s.signal >= mu);
            if let Some(prev) = prev_phi {
                let restarted = s.direction_changed && cfg.restart == Restart::EveryDirection;
                if !s.switched && !restarted {
                    let expected = (prev - mu) * decay + mu;
                    prop_assert!((s.signal - expected).abs() <= 1e-12 * (1.0 + prev), "phi {} vs {}", s.signal, expected);
                } else if s.switched {
                    // A switching restarts phi a jump mu above the error.
                    prop_assert!((s.signal - (s.e.abs() + mu)).abs() <= 1e-12 * (1.0 + s.signal));
                }
            }
            prev_phi = Some(s.signal);
        }
    }

    /// Eqs (3.1)-(3.2): the applied sign is sgn(sin(pi sigma / eps)) and sigma advances by
    /// de + lambda dt sgn(e) per step.
    #[test]
    fn switching_law_follows_eqs_3_1_and_3_2(
        x0 in prop::array::uniform2(-2.0f64..2.0),
        eps in 0.005f64..0.2, lambda in 0.1f64..10.0, rho in 1.0f64..20.0,
        so in prop::bool::ANY,
    ) {
        let mut esc = SwitchingEsc::new(SwitchingConfig {
            epsilon: eps,
            law: if so { SwitchingLaw::SalamahOzguner } else { SwitchingLaw::Integral { lambda } },
            modulation: SwitchingModulation::Constant(rho),
            ..SwitchingConfig::thesis_ch3_4(2)
        }).unwrap();
        let lam = if so { 0.0 } else { lambda };
        let mut x = x0;
        let mut u = [0.0; 2];
        let mut prev: Option<(f64, f64)> = None;
        for _ in 0..5_000 {
            let s = esc.step(rosenbrock(&x), &mut x, &mut u);
            let expected = (std::f64::consts::PI * s.signal / eps).sin();
            let expected = if expected > 0.0 { 1.0 } else if expected < 0.0 { -1.0 } else { 0.0 };
            // Away from the manifolds themselves, where rounding may decide the sine's sign.
            let frac = (s.signal / eps).rem_euclid(1.0);
            if frac > 1e-9 && frac < 1.0 - 1e-9 {
                prop_assert_eq!(s.sign, expected);
            }
            prop_assert_eq!(u[s.direction], rho * s.sign);
            if let Some((sigma, e)) = prev {
                let step = (s.e - e) + lam * 1e-4 * e.signum() * f64::from(u8::from(e != 0.0));
                prop_assert!((s.signal - sigma - step).abs() < 1e-9);
            }
            prev = Some((s.signal, s.e));
        }
    }
}

#[test]
fn monitoring_with_n_inputs_on_coupled_quadratics() {
    // n = 3..6, a non-separable quadratic with a unique maximum away from the origin:
    // y = -(x - c)^T Q (x - c), Q = I + 0.3 (ones - I) / (n - 1) (positive definite).
    for n in 3..=6 {
        let c: Vec<f64> = (0..n).map(|i| 0.5 + 0.25 * i as f64).collect();
        let cc = c.clone();
        let h = move |x: &[f64]| {
            let d: Vec<f64> = x.iter().zip(&cc).map(|(a, b)| a - b).collect();
            let s: f64 = d.iter().sum();
            let sq: f64 = d.iter().map(|v| v * v).sum();
            let k = 0.3 / (n as f64 - 1.0);
            -((1.0 - k) * sq + k * s * s)
        };
        let mut esc = MonitoringEsc::new(MonitoringConfig {
            period_s: 0.5 * n as f64,
            ..MonitoringConfig::thesis_ch2_8(n)
        })
        .unwrap();
        let mut x = vec![-1.0; n];
        run(&mut esc, &h, &mut x, 30.0);
        let err = x
            .iter()
            .zip(&c)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(err < 0.1, "n = {n}: ||x - x*|| = {err}");
    }
}

#[test]
fn per_direction_sign_memory_is_refused_above_its_limit() {
    let cfg = |n| MonitoringConfig {
        sign_memory: SignMemory::PerDirection,
        ..MonitoringConfig::thesis_ch2_8(n)
    };
    let err = MonitoringEsc::new(cfg(MAX_PER_DIRECTION_INPUTS + 1)).unwrap_err();
    assert_eq!(
        err,
        ConfigError::TooManyInputs {
            name: "sign_memory",
            inputs: 65,
            max: 64
        }
    );
    let text = err.to_string();
    assert!(text.contains("`sign_memory`") && text.contains("64") && text.contains("65"));
    // The shared sign has no limit; the per-direction one holds exactly 64.
    assert!(MonitoringEsc::new(MonitoringConfig::thesis_ch2_8(65)).is_ok());
    let mut c = MonitoringEsc::new(MonitoringConfig {
        period_s: 64.0 * 10.0 * 1e-4,
        ..cfg(64)
    })
    .unwrap();
    // Every direction, bit 63 included, gets a turn: 2 periods of 64 sub-intervals of 10 steps.
    let (mut x, mut u) = ([0.5; 64], [0.0; 64]);
    let mut seen = [0usize; 64];
    for _ in 0..2 * 640 {
        let s = c.step(-x.iter().map(|v| v * v).sum::<f64>(), &mut x, &mut u);
        seen[s.direction] += 1;
    }
    assert_eq!(seen, [20; 64]);
}

#[test]
fn the_options_default_to_the_thesis_behaviour() {
    let t = MonitoringConfig::thesis_ch2_8(2);
    assert_eq!(t.restart, Restart::default());
    assert_eq!(t.sign_memory, SignMemory::default());
    assert_eq!(Restart::default(), Restart::EveryDirection);
    assert_eq!(SignMemory::default(), SignMemory::Shared);
}

/// On `y = x1 - x2` the rate must raise `x1` and lower `x2`: `u_i = -rho U sgn(e)` climbs only
/// if `U` takes opposite signs in the two directions. A shared estimate then has to switch at
/// every direction change; per-direction estimates learn both signs in the first period and
/// never switch again.
#[test]
fn per_direction_signs_are_learnt_once() {
    let run = |sign_memory| {
        let mut c = MonitoringEsc::new(MonitoringConfig {
            ramp_limit: None,
            sign_memory,
            ..MonitoringConfig::thesis_ch2_8(2)
        })
        .unwrap();
        let (mut x, mut u) = ([0.0, 0.0], [0.0; 2]);
        let (mut changes, mut late_switches, mut all_switches) = (0, 0, 0);
        for _ in 0..100_000 {
            let s = c.step(x[0] - x[1], &mut x, &mut u);
            changes += usize::from(s.direction_changed);
            all_switches += usize::from(s.switched);
            if s.t_s >= 1.0 {
                late_switches += usize::from(s.switched);
            }
        }
        (changes, late_switches, all_switches, x)
    };
    let (changes, late, _, x) = run(SignMemory::Shared);
    // 10 s at Ts = 1 s: 20 sub-intervals, and after the first second one switching per change.
    assert_eq!(changes, 20);
    assert_eq!(late, 18, "shared: one switching per later direction change");
    // Both inputs climb at rho = 5 while tracking the ramp p = 3: each moves in its own half of
    // the time, by about p / |dh/dx_i| * 5 s = 15 (less the switching transients).
    assert!(x[0] > 10.0 && x[1] < -10.0, "{x:?}");
    let (_, late, all, x) = run(SignMemory::PerDirection);
    assert_eq!(
        late, 0,
        "per-direction: no switching after the first period"
    );
    assert!(all <= 2, "at most one correction per direction: {all}");
    assert!(x[0] > 10.0 && x[1] < -10.0, "{x:?}");
}

/// With `Restart::Never` the monitoring function runs on across a direction change: at the
/// change `phi` is the last step's `phi` times `exp(-lambda dt)`, not `|e| + mu`.
#[test]
fn restart_never_keeps_the_monitoring_function_across_directions() {
    for restart in [Restart::EveryDirection, Restart::Never] {
        let cfg = MonitoringConfig {
            restart,
            ..MonitoringConfig::thesis_ch2_8(2)
        };
        let mut c = MonitoringEsc::new(cfg).unwrap();
        let (mut x, mut u) = ([-1.5, -1.5], [0.0; 2]);
        let mut last_phi = f64::NAN;
        let mut checked = 0;
        for _ in 0..100_000 {
            let s = c.step(rosenbrock(&x), &mut x, &mut u);
            if s.direction_changed && s.t_s > 0.0 && !s.switched {
                let want = match restart {
                    Restart::EveryDirection => s.e.abs() + cfg.mu,
                    Restart::Never => (last_phi - cfg.mu) * (-cfg.lambda * cfg.dt_s).exp() + cfg.mu,
                };
                assert!(
                    (s.signal - want).abs() <= 1e-12 * want,
                    "{restart:?} at {} s: phi = {}, expected {want}",
                    s.t_s,
                    s.signal
                );
                checked += 1;
            }
            last_phi = s.signal;
        }
        assert!(
            checked >= 10,
            "{restart:?}: {checked} changes without a switching"
        );
    }
}

/// Remark 3, eq. (4.19): the rates `p`, `lambda`, `rho` are multiplied by `eta`, the period
/// follows the rule, and `mu`, `eps`, the ramp's start and limit and `dt` are kept.
#[test]
fn eq_4_19_time_scaling_of_both_configurations() {
    let eta = 0.01;
    let m = MonitoringConfig {
        restart: Restart::Never,
        sign_memory: SignMemory::PerDirection,
        ..MonitoringConfig::thesis_ch2_8(2)
    };
    let s = m.time_scaled(eta, PeriodRule::Multiply);
    assert_eq!(s.ramp, 3.0 * eta);
    assert_eq!(s.lambda, 1.0 * eta);
    assert_eq!(s.modulation, MonitoringModulation::Constant(5.0 * eta));
    assert_eq!(s.period_s, 1.0 * eta);
    assert_eq!(
        (
            s.mu,
            s.ramp_start,
            s.ramp_limit,
            s.dt_s,
            s.restart,
            s.sign_memory
        ),
        (
            m.mu,
            m.ramp_start,
            m.ramp_limit,
            m.dt_s,
            m.restart,
            m.sign_memory
        )
    );
    assert_eq!(m.time_scaled(eta, PeriodRule::Divide).period_s, 1.0 / eta);
    assert_eq!(m.time_scaled(eta, PeriodRule::Keep).period_s, 1.0);
    let b = MonitoringConfig {
        modulation: MonitoringModulation::Bounded {
            lh: 5.0,
            gamma: 0.1,
        },
        ..m
    };
    assert_eq!(
        b.time_scaled(0.5, PeriodRule::Keep).modulation,
        MonitoringModulation::Bounded {
            lh: 5.0,
            gamma: 0.1 * 0.5
        }
    );

    let w = SwitchingConfig::thesis_ch3_4(2);
    let s = w.time_scaled(eta, PeriodRule::Divide);
    assert_eq!(s.ramp, 0.5 * eta);
    assert_eq!(s.law, SwitchingLaw::Integral { lambda: 5.0 * eta });
    assert_eq!(s.modulation, SwitchingModulation::Constant(9.3 * eta));
    assert_eq!(s.period_s, 0.5 / eta);
    assert_eq!(
        (s.epsilon, s.ramp_start, s.ramp_limit, s.dt_s, s.goal),
        (w.epsilon, w.ramp_start, w.ramp_limit, w.dt_s, w.goal)
    );
    let so = SwitchingConfig {
        law: SwitchingLaw::SalamahOzguner,
        modulation: SwitchingModulation::Bounded {
            lh: 0.6,
            delta: 0.1,
        },
        ..w
    };
    let s = so.time_scaled(eta, PeriodRule::Multiply);
    assert_eq!(s.law, SwitchingLaw::SalamahOzguner);
    assert_eq!(
        s.modulation,
        SwitchingModulation::Bounded {
            lh: 0.6,
            delta: 0.1 * eta
        }
    );
    // The bounded gain (p + lambda)/L_h + delta is scaled as a whole.
    let c = SwitchingEsc::new(SwitchingConfig {
        law: SwitchingLaw::Integral { lambda: 5.0 },
        ..so
    })
    .unwrap();
    let cs = SwitchingEsc::new(c.config().time_scaled(eta, PeriodRule::Keep)).unwrap();
    assert!((cs.rho() - eta * c.rho()).abs() < 1e-15);
    assert_eq!(PeriodRule::default(), PeriodRule::Divide);
    assert_eq!(
        PeriodRule::ALL.map(PeriodRule::name),
        ["Ts*eta", "Ts/eta", "Ts"]
    );
}

/// Found by the fuzz target: with a `dt` so large that `k dt` overflows to infinity within a
/// run, the search clock kept crossing boundaries forever. The step must return whatever
/// the parameters.
#[test]
fn a_time_beyond_the_f64_range_does_not_hang_the_step() {
    let dt = 1e305;
    for mut c in [
        Box::new(
            MonitoringEsc::new(MonitoringConfig {
                dt_s: dt,
                period_s: 2.0 * dt,
                ..MonitoringConfig::thesis_ch2_8(2)
            })
            .unwrap(),
        ) as Box<dyn Controller>,
        Box::new(
            SwitchingEsc::new(SwitchingConfig {
                dt_s: dt,
                period_s: 2.0 * dt,
                ..SwitchingConfig::thesis_ch3_4(2)
            })
            .unwrap(),
        ),
    ] {
        let (mut x, mut u) = ([0.1, 0.2], [0.0; 2]);
        // k dt passes f64::MAX = 1.8e308 at k = 1798.
        let mut last = None;
        for _ in 0..3_000 {
            last = Some(c.step(-0.5, &mut x, &mut u));
        }
        let s = last.unwrap();
        assert!(s.t_s.is_infinite() && s.direction < 2, "{s:?}");
    }
}
