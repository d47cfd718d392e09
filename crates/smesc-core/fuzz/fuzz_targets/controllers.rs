//! Builds a controller of each kind from fuzzed parameters (those `new` accepts), and every
//! method of the core's registry from its defaults, optionally
//! with fuzzed limits, feeds it a fuzzed measurement stream (NaN, +-inf, 1e308 and subnormals
//! included) and checks after every step the invariants the controllers promise:
//!
//! - a non-finite measurement moves nothing: `theta` unchanged, `u = 0`, the fault reported,
//!   and the dither estimate unchanged;
//! - with limits: an input inside its box stays inside, one outside moves towards it, no input
//!   moves faster than its rate limit, and a rate reported by a sliding-mode controller is
//!   within its limit;
//! - monitoring: `|e| <= phi` after every step whose error and `phi` are finite (eq. 2.23);
//! - a snapshot restores bit for bit: a second controller restored from it makes the same next
//!   steps; and restoring fuzzed words never panics and, when refused, changes nothing.
#![no_main]

use libfuzzer_sys::arbitrary::{Result, Unstructured};
use libfuzzer_sys::fuzz_target;
use smesc_core::{
    Controller, Fault, Goal, GradientConfig, GradientEsc, Limits, MonitoringConfig, MonitoringEsc,
    MonitoringModulation, NewtonConfig, NewtonEsc, Restart, SignMemory, Step, SwitchingConfig,
    SwitchingEsc, SwitchingLaw, SwitchingModulation,
};

const MAX_N: usize = 4;

/// A value near `default`, or any `f64` at all.
fn param(u: &mut Unstructured<'_>, default: f64) -> Result<f64> {
    Ok(match u.int_in_range(0u8..=3)? {
        0 => default,
        1 => default * f64::from(u.int_in_range(1u16..=1000)?) / 100.0,
        2 => -default,
        _ => f64::from_bits(u.arbitrary()?),
    })
}

/// A measurement: mostly moderate, sometimes one of the hard cases.
fn measurement(u: &mut Unstructured<'_>, y: f64) -> Result<f64> {
    Ok(match u.int_in_range(0u8..=15)? {
        0 => f64::NAN,
        1 => f64::INFINITY,
        2 => f64::NEG_INFINITY,
        3 => 1e308,
        4 => -1e308,
        5 => 5e-324,
        6 => -2.2250738585072014e-308 / 3.0,
        7 => f64::from_bits(u.arbitrary()?),
        _ => y,
    })
}

fn goal(u: &mut Unstructured<'_>) -> Result<Goal> {
    Ok(if u.arbitrary()? { Goal::Max } else { Goal::Min })
}

fn monitoring(u: &mut Unstructured<'_>, n: usize) -> Result<Option<MonitoringEsc>> {
    let d = MonitoringConfig::thesis_ch2_8(n);
    let modulation = if u.arbitrary()? {
        MonitoringModulation::Constant(param(u, 5.0)?)
    } else {
        MonitoringModulation::Bounded {
            lh: param(u, 0.5)?,
            gamma: param(u, 1.0)?,
        }
    };
    let cfg = MonitoringConfig {
        dt_s: param(u, 1e-3)?,
        period_s: param(u, 0.5 * n as f64)?,
        ramp: param(u, d.ramp)?,
        ramp_start: if u.arbitrary()? {
            Some(param(u, -2.0)?)
        } else {
            None
        },
        ramp_limit: if u.arbitrary()? {
            Some(param(u, 5.0)?)
        } else {
            None
        },
        ramp_lead: if u.arbitrary()? {
            Some(param(u, 0.05)?)
        } else {
            None
        },
        lambda: param(u, d.lambda)?,
        mu: param(u, d.mu)?,
        modulation,
        goal: goal(u)?,
        initial_sign: if u.arbitrary()? { 1.0 } else { -1.0 },
        restart: if u.arbitrary()? {
            Restart::Never
        } else {
            Restart::EveryDirection
        },
        sign_memory: if u.arbitrary()? {
            SignMemory::PerDirection
        } else {
            SignMemory::Shared
        },
        inputs: n,
    };
    Ok(MonitoringEsc::new(cfg).ok())
}

fn switching(u: &mut Unstructured<'_>, n: usize) -> Result<Option<SwitchingEsc>> {
    let d = SwitchingConfig::thesis_ch3_4(n);
    let cfg = SwitchingConfig {
        dt_s: param(u, 1e-3)?,
        period_s: param(u, 0.5 * n as f64)?,
        ramp: param(u, d.ramp)?,
        ramp_start: if u.arbitrary()? {
            Some(param(u, -2.0)?)
        } else {
            None
        },
        ramp_limit: if u.arbitrary()? {
            Some(param(u, 0.0)?)
        } else {
            None
        },
        ramp_lead: if u.arbitrary()? {
            Some(param(u, 0.05)?)
        } else {
            None
        },
        epsilon: param(u, d.epsilon)?,
        law: if u.arbitrary()? {
            SwitchingLaw::SalamahOzguner
        } else {
            SwitchingLaw::Integral {
                lambda: param(u, 5.0)?,
            }
        },
        modulation: if u.arbitrary()? {
            SwitchingModulation::Constant(param(u, 9.3)?)
        } else {
            SwitchingModulation::Bounded {
                lh: param(u, 0.6)?,
                delta: param(u, 0.1)?,
            }
        },
        goal: goal(u)?,
        inputs: n,
    };
    Ok(SwitchingEsc::new(cfg).ok())
}

fn gradient<const N: usize>(u: &mut Unstructured<'_>) -> Result<Option<GradientEsc<N>>> {
    let d = GradientConfig::<N>::default();
    let mut cfg = GradientConfig::<N> {
        dt_s: param(u, d.dt_s)?,
        highpass: param(u, d.highpass)?,
        lowpass: if u.arbitrary()? {
            Some(param(u, 10.0)?)
        } else {
            None
        },
        gain: param(u, d.gain)?,
        goal: goal(u)?,
        ..d
    };
    for a in &mut cfg.amplitude {
        *a = param(u, *a)?;
    }
    Ok(GradientEsc::new(cfg).ok())
}

fn newton<const N: usize>(u: &mut Unstructured<'_>) -> Result<Option<NewtonEsc<N>>> {
    let d = NewtonConfig::<N>::default();
    let mut cfg = NewtonConfig::<N> {
        dt_s: param(u, d.dt_s)?,
        highpass: param(u, d.highpass)?,
        gradient_lowpass: if u.arbitrary()? {
            Some(param(u, 20.0)?)
        } else {
            None
        },
        hessian_lowpass: param(u, d.hessian_lowpass)?,
        riccati: param(u, d.riccati)?,
        initial_gamma: param(u, d.initial_gamma)?,
        gamma_limit: param(u, d.gamma_limit)?,
        gain: param(u, d.gain)?,
        goal: goal(u)?,
        ..d
    };
    for a in &mut cfg.amplitude {
        *a = param(u, *a)?;
    }
    Ok(NewtonEsc::new(cfg).ok())
}

/// Every field of a report as bits, so a NaN compares equal to the same NaN.
fn bits(s: &Step) -> ([u64; 7], usize, bool, bool, (u8, u64)) {
    let fault = match s.fault {
        None => (0, 0),
        Some(Fault::NonFiniteMeasurement) => (1, 0),
        Some(Fault::BandSkipped { jump }) => (2, jump.to_bits()),
        Some(Fault::RiccatiGuard { norm }) => (3, norm.to_bits()),
        Some(_) => (4, 0),
    };
    (
        [s.t_s, s.reference, s.e, s.signal, s.u, s.sign, s.rho].map(f64::to_bits),
        s.direction,
        s.switched,
        s.direction_changed,
        fault,
    )
}

/// The objective the fuzzed stream mostly follows: a concave quadratic with its maximum at
/// `x_i = 0.3 i`.
fn objective(x: &[f64]) -> f64 {
    -x.iter()
        .enumerate()
        .map(|(i, v)| (v - 0.3 * i as f64).powi(2))
        .sum::<f64>()
}

fn pad<const N: usize>(v: &[f64; N]) -> [u64; MAX_N] {
    let mut out = [0; MAX_N];
    for (o, x) in out.iter_mut().zip(v) {
        *o = x.to_bits();
    }
    out
}

/// No estimate to check beyond the trait's (a method's dither estimate is private).
fn no_estimate<C>(_: &C) -> Option<[u64; MAX_N]> {
    None
}

/// Runs `c` on a fuzzed stream and checks the invariants. `estimate` gives a dither
/// baseline's estimate (which a non-finite measurement must leave unchanged); `sliding` says
/// that `u` is the rate of `theta` itself, so a rate limit bounds it.
fn exercise<C: Controller + Clone>(
    u: &mut Unstructured<'_>,
    mut c: C,
    monitoring: bool,
    sliding: bool,
    estimate: impl Fn(&C) -> Option<[u64; MAX_N]>,
) -> Result<()> {
    let n = c.inputs();
    let dt = c.dt_s();
    // Limits: none, or fuzzed (kept only if `Limits::new` accepts them).
    let (mut lower, mut upper, mut rate) = ([0.0; MAX_N], [0.0; MAX_N], [0.0; MAX_N]);
    for i in 0..n {
        lower[i] = param(u, -1.0)?;
        upper[i] = param(u, 1.0)?;
        rate[i] = param(u, 10.0)?;
    }
    let with_rate = u.arbitrary::<bool>()?;
    let limits = if u.arbitrary::<bool>()? {
        Limits::new(&lower[..n], &upper[..n], with_rate.then_some(&rate[..n])).ok()
    } else {
        None
    };
    let mut theta = [0.0; MAX_N];
    for t in theta.iter_mut().take(n) {
        let v = param(u, 0.5)?;
        *t = if v.is_finite() { v } else { 0.0 };
    }
    let mut rates = [0.0; MAX_N];
    let steps = u.int_in_range(1u16..=2000)?;
    for k in 0..steps {
        let y = measurement(u, objective(&theta[..n]))?;
        let before = theta;
        let est_before = estimate(&c);
        let s = match &limits {
            Some(l) => c.step_limited(y, &mut theta[..n], &mut rates[..n], l),
            None => c.step(y, &mut theta[..n], &mut rates[..n]),
        };
        assert!(
            !matches!(
                s.fault,
                Some(Fault::WrongLength { .. } | Fault::LimitsUnsupported)
            ),
            "{s:?}"
        );
        if !y.is_finite() {
            assert_eq!(s.fault, Some(Fault::NonFiniteMeasurement));
            assert_eq!(before.map(f64::to_bits), theta.map(f64::to_bits));
            assert!(rates[..n].iter().all(|&r| r == 0.0));
            assert_eq!(est_before, estimate(&c));
        }
        if let Some(l) = &limits {
            for i in 0..n {
                let (lo, hi) = (l.lower()[i], l.upper()[i]);
                let (b, a) = (before[i], theta[i]);
                let off = |v: f64| {
                    if v < lo {
                        lo - v
                    } else if v > hi {
                        v - hi
                    } else {
                        0.0
                    }
                };
                if off(b) == 0.0 {
                    assert!(lo <= a && a <= hi, "step {k}: {b} -> {a} left [{lo}, {hi}]");
                } else {
                    assert!(
                        off(a) <= off(b),
                        "step {k}: {b} -> {a} away from [{lo}, {hi}]"
                    );
                }
                if let Some(r) = l.max_rate() {
                    assert!(
                        (a - b).abs() <= r[i] * dt,
                        "step {k}: {b} -> {a} over {}",
                        r[i]
                    );
                    if sliding {
                        assert!(rates[i].abs() <= r[i], "step {k}: u = {}", rates[i]);
                    }
                }
            }
        }
        if monitoring && s.fault.is_none() && s.e.is_finite() && s.signal.is_finite() {
            assert!(
                s.e.abs() <= s.signal,
                "step {k}: |e| = {} > phi = {}",
                s.e.abs(),
                s.signal
            );
        }
        // Now and then: a snapshot, restored into a copy that has run differently, must make
        // the same next steps; fuzzed words must never restore into anything but a refusal
        // that changes nothing, or a state that then steps without panicking.
        if u.int_in_range(0u8..=63)? == 0 {
            let mut words = [0u64; 64];
            let len = c
                .save_state(&mut words)
                .expect("the buffer holds every snapshot");
            assert_eq!(len, c.state_len());
            let mut copy = c.clone();
            copy.reset();
            copy.restore_state(&words[..len]).expect("its own snapshot");
            let (mut ta, mut tb) = (theta, theta);
            let (mut ua, mut ub) = ([0.0; MAX_N], [0.0; MAX_N]);
            let mut probe = c.clone();
            for _ in 0..u.int_in_range(1u8..=20)? {
                let y = measurement(u, objective(&ta[..n]))?;
                let sa = probe.step(y, &mut ta[..n], &mut ua[..n]);
                let sb = copy.step(y, &mut tb[..n], &mut ub[..n]);
                assert_eq!(bits(&sa), bits(&sb));
                assert_eq!(ta.map(f64::to_bits), tb.map(f64::to_bits));
            }
            // Fuzzed damage: one word changed.
            let i = u.int_in_range(0..=len - 1)?;
            let mut bad = words;
            bad[i] = u.arbitrary()?;
            let mut target = c.clone();
            if target.restore_state(&bad[..len]).is_err() {
                let mut after = [0u64; 64];
                target.save_state(&mut after).unwrap();
                assert_eq!(
                    words[..len],
                    after[..len],
                    "a refused restore changed the state"
                );
            } else {
                let (mut t, mut r) = (theta, [0.0; MAX_N]);
                target.step(objective(&t[..n]), &mut t[..n], &mut r[..n]);
            }
        }
    }
    Ok(())
}

/// Every method of the core's registry, with its two-input defaults: the fuzzed measurements,
/// limits and snapshots of [`exercise`] (the parameters are fuzzed for the four kinds above).
macro_rules! registry {
    (($u:expr) $($(#[$doc:meta])* $variant:ident $snake:ident $name:literal (kind $code:literal): $ty:ty = $build:expr;)*) => {{
        let names = [$($name),*];
        let pick = $u.choose_index(names.len())?;
        let mut i = 0;
        $(
            if i == pick {
                let c: $ty = $build.expect("the registry's defaults are valid");
                return exercise($u, c, false, false, no_estimate);
            }
            i += 1;
        )*
        let _ = i;
        Ok(())
    }};
}

fn registry(u: &mut Unstructured<'_>) -> Result<()> {
    smesc_core::for_each_method!(registry!(u))
}

fn run(data: &[u8]) -> Result<()> {
    let mut u = Unstructured::new(data);
    let kind = u.int_in_range(0u8..=4)?;
    let n = u.int_in_range(1usize..=MAX_N)?;
    match (kind, n) {
        (4, _) => registry(&mut u)?,
        (0, _) => {
            if let Some(c) = monitoring(&mut u, n)? {
                exercise(&mut u, c, true, true, no_estimate)?;
            }
        }
        (1, _) => {
            if let Some(c) = switching(&mut u, n)? {
                exercise(&mut u, c, false, true, no_estimate)?;
            }
        }
        (2, 1) => {
            if let Some(c) = gradient::<1>(&mut u)? {
                exercise(&mut u, c, false, false, |c| Some(pad(c.estimate())))?;
            }
        }
        (2, 2) => {
            if let Some(c) = gradient::<2>(&mut u)? {
                exercise(&mut u, c, false, false, |c| Some(pad(c.estimate())))?;
            }
        }
        (2, _) => {
            if let Some(c) = gradient::<3>(&mut u)? {
                exercise(&mut u, c, false, false, |c| Some(pad(c.estimate())))?;
            }
        }
        (3, 1) => {
            if let Some(c) = newton::<1>(&mut u)? {
                exercise(&mut u, c, false, false, |c| Some(pad(c.estimate())))?;
            }
        }
        (3, 2) => {
            if let Some(c) = newton::<2>(&mut u)? {
                exercise(&mut u, c, false, false, |c| Some(pad(c.estimate())))?;
            }
        }
        (_, _) => {
            if let Some(c) = newton::<3>(&mut u)? {
                exercise(&mut u, c, false, false, |c| Some(pad(c.estimate())))?;
            }
        }
    }
    Ok(())
}

fuzz_target!(|data: &[u8]| {
    // Running out of fuzz bytes ends a case early; that is not a finding.
    let _ = run(data);
});
