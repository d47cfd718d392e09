//! Following a moving optimum with the sliding-mode laws and a reference lead (`ramp_lead`), on
//! a map written in Rust: `J(u, t) = 25 - (5 - u - sin t)^2`, maximized, so `u*(t) = 5 - sin t`
//! and `J* = 25` at every time.

use smesc_core::{
    ConfigError, Controller, MonitoringConfig, MonitoringEsc, MonitoringObserverConfig,
    MonitoringObserverEsc, StateError, SwitchingConfig, SwitchingEsc,
};

const DT: f64 = 1e-3;
const STARTS: [f64; 6] = [0.0, 2.0, 4.0, 6.0, 8.0, 10.0];

fn optimum(t: f64) -> f64 {
    5.0 - t.sin()
}

fn output(u: f64, t: f64) -> f64 {
    let d = optimum(t) - u;
    25.0 - d * d
}

/// What a run measured.
struct Run {
    /// Largest `|u - u*(t)|` from `settle_s` on.
    worst: f64,
    /// Mean `|J* - J|` over the last fifth of the run.
    loss: f64,
    /// Smallest `e_k + delta (2 + v_k / p)`, with `v_k` the largest fall of `y` per second up
    /// to step `k`: the lead's bound holds where it is >= 0.
    margin: f64,
    /// Largest `|e| - phi`: the monitoring function's own bound holds where it is <= 0.
    over_phi: f64,
}

fn run(c: &mut dyn Controller, u0: f64, lead: f64, p: f64) -> Run {
    const SECONDS: f64 = 20.0;
    const SETTLE_S: f64 = 10.0;
    let mut x = [u0];
    let mut u = [0.0];
    let steps = (SECONDS / DT).round() as usize;
    let (mut worst, mut loss, mut tail) = (0.0f64, 0.0, 0usize);
    let (mut margin, mut over_phi) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut fall, mut last) = (0.0f64, f64::NAN);
    for k in 0..steps {
        let t = k as f64 * DT;
        let y = output(x[0], t);
        if last.is_finite() {
            fall = fall.max((last - y) / DT);
        }
        last = y;
        let s = c.step(y, &mut x, &mut u);
        margin = margin.min(s.e + lead * (2.0 + fall / p));
        over_phi = over_phi.max(s.e.abs() - s.signal);
        let t_next = t + DT;
        if t_next >= SETTLE_S {
            worst = worst.max((x[0] - optimum(t_next)).abs());
        }
        if k >= steps * 4 / 5 {
            loss += (25.0 - output(x[0], t_next)).abs();
            tail += 1;
        }
    }
    Run {
        worst,
        loss: loss / tail as f64,
        margin,
        over_phi,
    }
}

/// The ch. 2.8 tuning (`rho = 5`, `p = 3`, `mu = 0.1`, `lambda = 1`, `Ts = 1 s`) at `dt = 1e-3`,
/// the reference unsaturated, as the suite runs `brunton-kutz-moving`.
fn monitoring(lead: Option<f64>) -> MonitoringConfig {
    MonitoringConfig {
        dt_s: DT,
        ramp_limit: None,
        ramp_lead: lead,
        ..MonitoringConfig::thesis_ch2_8(1)
    }
}

#[test]
fn with_a_lead_the_monitoring_law_stays_near_the_moving_optimum_from_every_start() {
    for u0 in STARTS {
        let r = run(
            &mut MonitoringEsc::new(monitoring(Some(2.0))).unwrap(),
            u0,
            2.0,
            3.0,
        );
        // Measured: |u - u*| at most 0.21-0.22 from 10 s on, loss 0.0051-0.0055 (bounded ES's on
        // the same problem in the suite is 0.015).
        assert!(r.worst < 0.25, "start {u0}: |u - u*| up to {}", r.worst);
        assert!(r.loss < 0.01, "start {u0}: tracking loss {}", r.loss);
    }
}

#[test]
fn without_a_lead_the_monitoring_law_loses_the_moving_optimum() {
    for u0 in STARTS {
        let r = run(
            &mut MonitoringEsc::new(monitoring(None)).unwrap(),
            u0,
            0.0,
            3.0,
        );
        // The reference runs away from J* = 25 (e reaches -35 to -61 by 20 s) and the input
        // strays 0.6 to 1.6 from u*(t) (loss 0.13 to 0.46).
        assert!(r.worst > 0.5, "start {u0}: |u - u*| only up to {}", r.worst);
        assert!(r.loss > 0.1, "start {u0}: tracking loss {}", r.loss);
        assert!(r.margin < -30.0, "start {u0}: e stayed above {}", r.margin);
    }
}

#[test]
fn the_lead_bounds_the_error_at_every_step() {
    for lead in [0.01, 0.05, 0.2, 0.5, 2.0, 10.0] {
        for u0 in STARTS {
            let r = run(
                &mut MonitoringEsc::new(monitoring(Some(lead))).unwrap(),
                u0,
                lead,
                3.0,
            );
            assert!(r.margin >= -1e-9, "lead {lead}, start {u0}: {}", r.margin);
            assert!(
                r.over_phi <= 1e-9,
                "lead {lead}, start {u0}: {}",
                r.over_phi
            );
            let observer = MonitoringObserverConfig {
                dt_s: DT,
                ramp_limit: None,
                ramp_lead: Some(lead),
                ..MonitoringObserverConfig::thesis_ch2_8(1)
            };
            let r = run(
                &mut MonitoringObserverEsc::new(observer).unwrap(),
                u0,
                lead,
                3.0,
            );
            assert!(r.margin >= -1e-9, "observer, lead {lead}, start {u0}");
            assert!(r.over_phi <= 1e-9, "observer, lead {lead}, start {u0}");
            // The periodic-switching law reads the same reference.
            let switching = SwitchingConfig {
                dt_s: DT,
                ramp_start: None,
                ramp_limit: None,
                ramp_lead: Some(lead),
                ..SwitchingConfig::thesis_ch3_4(1)
            };
            let r = run(&mut SwitchingEsc::new(switching).unwrap(), u0, lead, 0.5);
            assert!(r.margin >= -1e-9, "switching, lead {lead}, start {u0}");
        }
    }
}

#[test]
fn a_stalled_output_holds_the_reference_two_leads_ahead() {
    // A constant output: r climbs at p until it leads by delta, then settles where the ramp and
    // the leak balance, r - y = 2 delta, so e = -2 delta.
    let mut c = MonitoringEsc::new(monitoring(Some(0.5))).unwrap();
    let (mut x, mut u) = ([0.0], [0.0]);
    let mut last = c.step(7.0, &mut x, &mut u);
    assert_eq!(last.e, 0.0);
    for _ in 0..20_000 {
        let (mut x, mut u) = ([0.0], [0.0]);
        last = c.step(7.0, &mut x, &mut u);
    }
    assert!((last.e + 1.0).abs() < 1e-9, "e = {}", last.e);
    assert!((last.reference - 8.0).abs() < 1e-9);
    // Minimizing, the reference leads below the output.
    let mut c = MonitoringEsc::new(MonitoringConfig {
        goal: smesc_core::Goal::Min,
        ..monitoring(Some(0.5))
    })
    .unwrap();
    for _ in 0..20_000 {
        let (mut x, mut u) = ([0.0], [0.0]);
        last = c.step(7.0, &mut x, &mut u);
    }
    assert!(
        (last.reference - 6.0).abs() < 1e-9,
        "r = {}",
        last.reference
    );
    assert!((last.e - 1.0).abs() < 1e-9, "e = {}", last.e);
}

#[test]
fn a_lead_below_one_ramp_step_is_refused_by_name() {
    // p dt = 3e-3: the leak would take more than the whole excess off in one step.
    for lead in [3e-3, 1e-3, 0.0, -1.0, f64::NAN, f64::INFINITY] {
        let err = MonitoringEsc::new(monitoring(Some(lead))).unwrap_err();
        let name = match err {
            ConfigError::NotPositive { name, .. }
            | ConfigError::OutOfRange { name, .. }
            | ConfigError::NotFinite { name } => name,
            other => panic!("{lead}: {other:?}"),
        };
        assert_eq!(name, "ramp_lead", "{lead}");
    }
    assert!(MonitoringEsc::new(monitoring(Some(3.1e-3))).is_ok());
    let err = SwitchingEsc::new(SwitchingConfig {
        ramp_lead: Some(0.0),
        ..SwitchingConfig::thesis_ch3_4(1)
    })
    .unwrap_err();
    assert!(matches!(
        err,
        ConfigError::NotPositive {
            name: "ramp_lead",
            ..
        }
    ));
}

#[test]
fn a_snapshot_restores_only_into_the_same_lead() {
    let mut a = MonitoringEsc::new(monitoring(Some(2.0))).unwrap();
    let (mut x, mut u) = ([1.0], [0.0]);
    for k in 0..1000 {
        a.step(output(x[0], k as f64 * DT), &mut x, &mut u);
    }
    let mut words = vec![0u64; a.state_len()];
    a.save_state(&mut words).unwrap();
    let mut same = MonitoringEsc::new(monitoring(Some(2.0))).unwrap();
    same.restore_state(&words).unwrap();
    let (mut xa, mut ua, mut xb, mut ub) = (x, u, x, u);
    for k in 1000..3000 {
        let t = k as f64 * DT;
        let sa = a.step(output(xa[0], t), &mut xa, &mut ua);
        let sb = same.step(output(xb[0], t), &mut xb, &mut ub);
        assert_eq!(sa.reference.to_bits(), sb.reference.to_bits());
        assert_eq!(xa[0].to_bits(), xb[0].to_bits());
    }
    for other in [None, Some(1.0)] {
        let mut b = MonitoringEsc::new(monitoring(other)).unwrap();
        assert!(
            matches!(b.restore_state(&words), Err(StateError::WrongConfig { .. })),
            "{other:?}"
        );
    }
}

#[test]
fn lanes_follow_the_moving_optimum_with_the_lead_as_single_runs_do() {
    // Four runs from four starts in lanes, against one controller each, for the whole 20 s:
    // the same input at every step, bit for bit, and each within 0.25 of u*(t) from 10 s on,
    // as single runs from every start are (the test above).
    let lead = monitoring(Some(2.0));
    let mut lanes = smesc_core::MonitoringLanes::<4>::new(lead).unwrap();
    let mut singles: [MonitoringEsc; 4] =
        core::array::from_fn(|_| MonitoringEsc::new(lead).unwrap());
    let starts = [STARTS[0], STARTS[1], STARTS[3], STARTS[5]];
    let mut theta = [starts];
    let mut xs = starts.map(|u0| [u0]);
    let mut u = [0.0];
    let mut worst = 0.0f64;
    for k in 0..20_000 {
        let t = k as f64 * DT;
        let y = core::array::from_fn(|j| output(theta[0][j], t));
        lanes.step(&y, &mut theta).unwrap();
        for j in 0..4 {
            singles[j].step(output(xs[j][0], t), &mut xs[j], &mut u);
            assert_eq!(
                theta[0][j].to_bits(),
                xs[j][0].to_bits(),
                "k = {k}, lane {j}"
            );
            if t + DT >= 10.0 {
                worst = worst.max((theta[0][j] - optimum(t + DT)).abs());
            }
        }
    }
    assert!(worst < 0.25, "|u - u*| up to {worst}");
    // A lead the single controller refuses, the lanes refuse by the same name.
    let err = smesc_core::MonitoringLanes::<4>::new(monitoring(Some(1e-3))).unwrap_err();
    assert!(
        matches!(
            err,
            ConfigError::OutOfRange {
                name: "ramp_lead",
                ..
            }
        ),
        "{err:?}"
    );
}
