//! Bit-exact golden traces of every controller: every step's report, rate and plant input,
//! folded into a 64-bit FNV-1a hash, and the final state compared bit for bit. The expected
//! values of the sliding-mode controllers were recorded before the monitoring options,
//! snapshots and input limits were added; a refactoring that changes any rounding anywhere
//! fails here.
//!
//! The dither baselines' values were recorded when their dither moved from a `sin` per input
//! and step to an oscillator (`dither.rs`: a rotation per step, resynchronized from the exactly
//! reduced phase every 1024 steps), which changed the last bits of every sine and so of the
//! trajectory. [`close_to_previous`] says by how much: each final state, after 20 000 steps,
//! lies within `1e-11` (relative to the value, or absolute below 1) of the one recorded with
//! the per-step `sin`; the largest change was `8.6e-12` on an entry of `Gamma` near `-100`,
//! and `2.4e-14` on a plant input. The oscillator is the more accurate of the two: it stays
//! within `6e-14` of the exact `sin(w k dt)` (tested over `1e8` steps), while `sin(w * (k *
//! dt))` in `f64` carries the rounding of its argument, `ulp(w t) / 2 = 2.3e-13` at the end of
//! these runs.
//!
//! `libm` is pure Rust and Rust does not contract `a * b + c` into fused multiply-adds, so the
//! bits do not depend on the platform.

use smesc_core::{
    Controller, Fault, Goal, GradientConfig, GradientEsc, MonitoringConfig, MonitoringEsc,
    MonitoringModulation, MonitoringObserverConfig, MonitoringObserverEsc, NewtonConfig, NewtonEsc,
    Step, SwitchingConfig, SwitchingEsc, SwitchingLaw, SwitchingModulation,
};

/// The thesis' ch. 2.8 objective `y = -(x1^2 + (x2 - x1^2)^2)`.
fn rosenbrock(x: &[f64]) -> f64 {
    -(x[0] * x[0] + (x[1] - x[0] * x[0]).powi(2))
}

/// The stiff quadratic `y = -(1/2)(x1^2 + 100 x2^2)` on which the Riccati guard acts.
fn stiff(x: &[f64]) -> f64 {
    -0.5 * (x[0] * x[0] + 100.0 * x[1] * x[1])
}

/// A coupled three-input bowl with its minimum at `(0.2, -0.1, 0.3)`.
fn bowl3(x: &[f64]) -> f64 {
    let (a, b, c) = (x[0] - 0.2, x[1] + 0.1, x[2] - 0.3);
    2.0 * a * a + b * b + 1.5 * c * c + 0.5 * a * b - 0.3 * b * c
}

struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }

    fn word(&mut self, w: u64) {
        for byte in w.to_le_bytes() {
            self.0 ^= u64::from(byte);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    fn f(&mut self, v: f64) {
        self.word(v.to_bits());
    }

    fn step(&mut self, s: &Step, theta: &[f64], u: &[f64]) {
        for v in [s.t_s, s.reference, s.e, s.signal, s.u, s.sign, s.rho] {
            self.f(v);
        }
        self.word(s.direction as u64);
        self.word(u64::from(s.switched) | u64::from(s.direction_changed) << 1);
        match s.fault {
            None => self.word(0),
            Some(Fault::NonFiniteMeasurement) => self.word(1),
            Some(Fault::BandSkipped { jump }) => {
                self.word(2);
                self.f(jump);
            }
            Some(Fault::RiccatiGuard { norm }) => {
                self.word(3);
                self.f(norm);
            }
            Some(other) => panic!("unexpected fault {other:?}"),
        }
        for &v in theta.iter().chain(u) {
            self.f(v);
        }
    }
}

/// What a traced run ended with.
#[derive(Debug)]
struct Trace {
    hash: u64,
    guards: usize,
    held: usize,
    /// Bits of `theta`, then `theta_hat`, then the gradient estimate.
    state: Vec<u64>,
}

/// Runs `steps` steps from `x0`; `nan_every` replaces every such measurement (from step 0) by
/// NaN; `replay` steps after a reset from `x0` again are folded into the same hash.
fn trace<C: Controller, const N: usize>(
    c: &mut C,
    f: fn(&[f64]) -> f64,
    x0: [f64; N],
    steps: usize,
    nan_every: Option<usize>,
    replay: usize,
    state: impl Fn(&C) -> Vec<f64>,
) -> Trace {
    let mut h = Fnv::new();
    let (mut guards, mut held) = (0, 0);
    let mut theta = x0;
    let mut run = |c: &mut C, theta: &mut [f64; N], steps: usize| {
        let mut u = [0.0; N];
        for k in 0..steps {
            let y = match nan_every {
                Some(m) if k % m == 0 => f64::NAN,
                _ => f(theta),
            };
            let s = c.step(y, theta, &mut u);
            match s.fault {
                Some(Fault::RiccatiGuard { .. }) => guards += 1,
                Some(Fault::NonFiniteMeasurement) => held += 1,
                _ => {}
            }
            h.step(&s, theta, &u);
        }
    };
    run(c, &mut theta, steps);
    let mut end: Vec<f64> = theta.to_vec();
    end.extend(state(c));
    if replay > 0 {
        c.reset();
        let mut again = x0;
        run(c, &mut again, replay);
    }
    Trace {
        hash: h.0,
        guards,
        held,
        state: end.into_iter().map(f64::to_bits).collect(),
    }
}

fn gradient_state<const N: usize>(c: &GradientEsc<N>) -> Vec<f64> {
    let mut v = c.estimate().to_vec();
    v.extend(c.gradient());
    v
}

fn newton_state<const N: usize>(c: &NewtonEsc<N>) -> Vec<f64> {
    let mut v = c.estimate().to_vec();
    v.extend(c.gradient());
    v.extend(c.hessian().iter().flatten());
    v.extend(c.inverse_hessian().iter().flatten());
    v
}

/// A recorded trace.
struct Golden {
    hash: u64,
    guards: usize,
    held: usize,
    state: &'static [u64],
}

fn check(name: &str, got: &Trace, want: &Golden) {
    if std::env::var_os("SMESC_PRINT_GOLDEN").is_some() {
        println!(
            "{name}: Golden {{ hash: {:#018x}, guards: {}, held: {}, state: &{:#018x?} }}",
            got.hash, got.guards, got.held, got.state
        );
    }
    assert_eq!(
        (got.hash, got.guards, got.held, &got.state[..]),
        (want.hash, want.guards, want.held, want.state),
        "{name}: the trace changed"
    );
}

/// The change from the per-step `sin` to the oscillator: every final value within `tol` of the
/// previous one, relative to its size (absolute below 1).
fn close_to_previous(name: &str, got: &Trace, previous: &[u64], tol: f64) {
    assert_eq!(got.state.len(), previous.len(), "{name}");
    for (i, (&g, &p)) in got.state.iter().zip(previous).enumerate() {
        let (g, p) = (f64::from_bits(g), f64::from_bits(p));
        let change = (g - p).abs() / p.abs().max(1.0);
        assert!(
            change <= tol,
            "{name}: final value {i} is {g:e}, was {p:e} with a sin per step: {change:e} > {tol:e}"
        );
    }
}

/// See the module's doc.
const SINE_TO_OSCILLATOR: f64 = 1e-11;

#[test]
fn gradient_defaults_on_the_ch_2_8_map() {
    let mut c = GradientEsc::<2>::new(GradientConfig::default()).unwrap();
    let got = trace(
        &mut c,
        rosenbrock,
        [-1.5, -1.5],
        20_000,
        None,
        0,
        gradient_state,
    );
    close_to_previous(
        "gradient ch. 2.8",
        &got,
        PREVIOUS_GRADIENT_CH_2_8,
        SINE_TO_OSCILLATOR,
    );
    check("gradient ch. 2.8", &got, &GOLDEN_GRADIENT_CH_2_8);
}

#[test]
fn gradient_unfiltered_minimizing_with_held_steps_and_a_reset() {
    let mut c = GradientEsc::<3>::new(GradientConfig {
        lowpass: None,
        goal: Goal::Min,
        gain: 0.2,
        ..GradientConfig::default()
    })
    .unwrap();
    let got = trace(
        &mut c,
        bowl3,
        [1.0, -1.0, 0.5],
        20_000,
        Some(997),
        1_500,
        gradient_state,
    );
    close_to_previous(
        "gradient variant",
        &got,
        PREVIOUS_GRADIENT_VARIANT,
        SINE_TO_OSCILLATOR,
    );
    check("gradient variant", &got, &GOLDEN_GRADIENT_VARIANT);
}

#[test]
fn newton_defaults_on_the_ch_2_8_map() {
    let mut c = NewtonEsc::<2>::new(NewtonConfig::default()).unwrap();
    let got = trace(
        &mut c,
        rosenbrock,
        [-1.5, -1.5],
        20_000,
        None,
        0,
        newton_state,
    );
    close_to_previous(
        "Newton ch. 2.8",
        &got,
        PREVIOUS_NEWTON_CH_2_8,
        SINE_TO_OSCILLATOR,
    );
    check("Newton ch. 2.8", &got, &GOLDEN_NEWTON_CH_2_8);
}

#[test]
fn newton_defaults_on_the_stiff_quadratic_where_the_guard_acts() {
    let mut c = NewtonEsc::<2>::new(NewtonConfig::default()).unwrap();
    let got = trace(&mut c, stiff, [-1.5, -1.5], 20_000, None, 0, newton_state);
    assert!(got.guards >= 1, "{got:?}");
    close_to_previous(
        "Newton stiff",
        &got,
        PREVIOUS_NEWTON_STIFF,
        SINE_TO_OSCILLATOR,
    );
    check("Newton stiff", &got, &GOLDEN_NEWTON_STIFF);
}

#[test]
fn newton_filtered_minimizing_with_held_steps_and_a_reset() {
    let mut c = NewtonEsc::<3>::new(NewtonConfig {
        gradient_lowpass: Some(20.0),
        goal: Goal::Min,
        gain: 5.0,
        ..NewtonConfig::default()
    })
    .unwrap();
    let got = trace(
        &mut c,
        bowl3,
        [1.0, -1.0, 0.5],
        20_000,
        Some(997),
        1_500,
        newton_state,
    );
    close_to_previous(
        "Newton variant",
        &got,
        PREVIOUS_NEWTON_VARIANT,
        SINE_TO_OSCILLATOR,
    );
    check("Newton variant", &got, &GOLDEN_NEWTON_VARIANT);
}

/// The sliding-mode controllers keep no estimate beyond `theta`.
fn no_state<C>(_: &C) -> Vec<f64> {
    Vec::new()
}

#[test]
fn monitoring_ch_2_8_from_the_first_initial_condition() {
    // Fig. 2.6, x0 = (-1.5, -1.5), the whole 20 s of the thesis' run.
    let mut c = MonitoringEsc::new(MonitoringConfig::thesis_ch2_8(2)).unwrap();
    let got = trace(&mut c, rosenbrock, [-1.5, -1.5], 200_000, None, 0, no_state);
    // A readable check beside the hash: the run ends near x* = 0 (the thesis' Fig. 2.6).
    let end: Vec<f64> = got.state.iter().map(|&b| f64::from_bits(b)).collect();
    assert!(end[0].hypot(end[1]) < 0.1, "{end:?}");
    check("monitoring ch. 2.8", &got, &GOLDEN_MONITORING_CH_2_8);
}

#[test]
fn monitoring_bounded_minimizing_wrong_sign_with_held_steps_and_a_reset() {
    let mut c = MonitoringEsc::new(MonitoringConfig {
        inputs: 3,
        period_s: 0.6,
        ramp_start: Some(20.0),
        ramp_limit: None,
        lambda: 2.0,
        modulation: MonitoringModulation::Bounded {
            lh: 0.5,
            gamma: 1.0,
        },
        goal: Goal::Min,
        initial_sign: -1.0,
        ..MonitoringConfig::thesis_ch2_8(3)
    })
    .unwrap();
    let got = trace(
        &mut c,
        bowl3,
        [1.0, -1.0, 0.5],
        60_000,
        Some(997),
        1_500,
        no_state,
    );
    check("monitoring variant", &got, &GOLDEN_MONITORING_VARIANT);
}

#[test]
fn switching_ch_3_4_from_fig_3_2s_initial_condition() {
    // Fig. 3.2, x0 = (-1.5, 1.5).
    let mut c = SwitchingEsc::new(SwitchingConfig::thesis_ch3_4(2)).unwrap();
    let got = trace(&mut c, rosenbrock, [-1.5, 1.5], 200_000, None, 0, no_state);
    check("switching ch. 3.4", &got, &GOLDEN_SWITCHING_CH_3_4);
}

#[test]
fn switching_bounded_and_salamah_ozguner_minimizing_with_held_steps_and_a_reset() {
    let base = SwitchingConfig {
        inputs: 3,
        ramp_start: Some(5.0),
        ramp_limit: Some(-0.5),
        goal: Goal::Min,
        ..SwitchingConfig::thesis_ch3_4(3)
    };
    let mut c = SwitchingEsc::new(SwitchingConfig {
        modulation: SwitchingModulation::Bounded {
            lh: 0.6,
            delta: 0.1,
        },
        ..base
    })
    .unwrap();
    let got = trace(
        &mut c,
        bowl3,
        [1.0, -1.0, 0.5],
        60_000,
        Some(997),
        1_500,
        no_state,
    );
    check("switching bounded", &got, &GOLDEN_SWITCHING_BOUNDED);
    let mut c = SwitchingEsc::new(SwitchingConfig {
        law: SwitchingLaw::SalamahOzguner,
        ..base
    })
    .unwrap();
    let got = trace(
        &mut c,
        bowl3,
        [1.0, -1.0, 0.5],
        60_000,
        Some(997),
        1_500,
        no_state,
    );
    check("Salamah-Ozguner", &got, &GOLDEN_SALAMAH_OZGUNER);
}

/// With a reference lead (`ramp_lead`) and no saturation, the ramp runs past the output once
/// it has reached the maximum, and the lead pulls it back: each law that takes the key.
/// Recorded before the lead's pull became a compare and a branch (it was an excess clipped at
/// zero), which left every bit as it was.
#[test]
fn the_lead_pulls_the_reference_back_bit_for_bit() {
    let config = MonitoringConfig {
        ramp_limit: None,
        ramp_lead: Some(0.05),
        ..MonitoringConfig::thesis_ch2_8(2)
    };
    let mut m = MonitoringEsc::new(config).unwrap();
    let got = trace(&mut m, rosenbrock, [-1.5, -1.5], 100_000, None, 0, no_state);
    check("monitoring with a lead", &got, &GOLDEN_MONITORING_LEAD);
    // The pull acted: without the lead the same run differs.
    let mut bare = MonitoringEsc::new(MonitoringConfig {
        ramp_lead: None,
        ..config
    })
    .unwrap();
    let without = trace(
        &mut bare,
        rosenbrock,
        [-1.5, -1.5],
        100_000,
        None,
        0,
        no_state,
    );
    assert_ne!(got.hash, without.hash);
    let mut o = MonitoringObserverEsc::new(MonitoringObserverConfig {
        ramp_limit: None,
        ramp_lead: Some(0.05),
        goal: Goal::Min,
        ..MonitoringObserverConfig::thesis_ch2_8(3)
    })
    .unwrap();
    let got = trace(
        &mut o,
        bowl3,
        [1.0, -1.0, 0.5],
        60_000,
        Some(997),
        1_500,
        no_state,
    );
    check("observer with a lead", &got, &GOLDEN_OBSERVER_LEAD);
    let config = SwitchingConfig {
        ramp_limit: None,
        ramp_lead: Some(0.05),
        ..SwitchingConfig::thesis_ch3_4(2)
    };
    let mut s = SwitchingEsc::new(config).unwrap();
    let got = trace(&mut s, rosenbrock, [-1.5, 1.5], 100_000, None, 0, no_state);
    check("switching with a lead", &got, &GOLDEN_SWITCHING_LEAD);
    let mut bare = SwitchingEsc::new(SwitchingConfig {
        ramp_lead: None,
        ..config
    })
    .unwrap();
    let without = trace(
        &mut bare,
        rosenbrock,
        [-1.5, 1.5],
        100_000,
        None,
        0,
        no_state,
    );
    assert_ne!(got.hash, without.hash);
}

const GOLDEN_MONITORING_LEAD: Golden = Golden {
    hash: 0xbc1bbedfd29cbecf,
    guards: 0,
    held: 0,
    state: &[0x3fd55810624dcb3e, 0xbfe8624dd2f1acd8],
};
const GOLDEN_OBSERVER_LEAD: Golden = Golden {
    hash: 0xdf041e00da52971c,
    guards: 0,
    held: 63,
    state: &[0x3fe1686258e33cc0, 0x3fc2bb5cb66cae09, 0x3fea5a0ddd3e90f7],
};
const GOLDEN_SWITCHING_LEAD: Golden = Golden {
    hash: 0xeaa9e756cc27afad,
    guards: 0,
    held: 0,
    state: &[0x3f815379fa983a3e, 0x3f84c447c30cd761],
};

const GOLDEN_GRADIENT_CH_2_8: Golden = Golden {
    hash: 0x6afa6e83420f418d,
    guards: 0,
    held: 0,
    state: &[
        0xbfb98a778ed5eaf1,
        0xbfaeef727056267e,
        0xbfacb9b1608c9f6f,
        0xbfb83690395442f7,
        0x3fbdba9342a07395,
        0x3fcc05e9691bb910,
    ],
};
const GOLDEN_GRADIENT_VARIANT: Golden = Golden {
    hash: 0x8ea015ee74e0492a,
    guards: 0,
    held: 23,
    state: &[
        0x3fd7ba02f0f29ff2,
        0xbfe0adeb46c99d04,
        0x3fd22403b481a9de,
        0x3fda856aa89686c0,
        0xbfe1c5c626eec2fb,
        0x3fd443a516ba231f,
        0x40097c4777ff58ef,
        0xc0041a6adec6cff4,
        0x40039c6c7e432b8d,
    ],
};
const GOLDEN_NEWTON_CH_2_8: Golden = Golden {
    hash: 0x4e01c1faf3d38aa1,
    guards: 0,
    held: 0,
    state: &[
        0x3fa7bd92b245c2e4,
        0xbfa77a97aba74764,
        0xbf2188ab45e5261c,
        0x3f571ec777453c71,
        0xbfb66342b2b9f9e9,
        0x3fb6cbf2dcc2caf0,
        0xc00016faa627c1f8,
        0x3f7cf7f0fc04700c,
        0x3f7cf7f0fc04700c,
        0xc000135d6754709b,
        0xbfdff23043ee99ca,
        0x3f3d9192812d81f5,
        0x3f3d9192812d81f5,
        0xbfdfec6ae1dd1d16,
    ],
};
const GOLDEN_NEWTON_STIFF: Golden = Golden {
    hash: 0x4c5381ff60769336,
    guards: 1,
    held: 0,
    state: &[
        0x3fa5724736a7c582,
        0xbfa82c782b836df8,
        0xbf72e6a1371f1441,
        0x3f0c56ef780d3e49,
        0xc001a58d87caee44,
        0x4001f8123aef6f3d,
        0xbff1d0fb8204b9e4,
        0x3fc4a32029de1d54,
        0x3fc4a32029de1d54,
        0xc0591c22df715fa1,
        0xbff00164338dc7ef,
        0x3f32ce825fbd69cc,
        0x3f32ce825fbd69cc,
        0xbf846d0b7db122af,
    ],
};
const GOLDEN_NEWTON_VARIANT: Golden = Golden {
    hash: 0x7d753decf852f500,
    guards: 0,
    held: 23,
    state: &[
        0x3fcf8d3ad9928f8a,
        0xbfc2da220757e9b2,
        0x3fd08d79927d5448,
        0x3fc99974022fa587,
        0xbfb99a7d1aff1ac1,
        0x3fd332b01b4a346a,
        0x3f48c60eb7c34b90,
        0xbf5391515f10ff16,
        0xbf50c87b4d26cef8,
        0x401015830b992339,
        0x3fe07ea5ffe03e1f,
        0xbfbb129dfdd87c9f,
        0x3fe07ea5ffe03e1f,
        0x40002ff0bd9f7ad7,
        0xbfd416d2ad71c7d1,
        0xbfbb129dfdd87c9f,
        0xbfd416d2ad71c7d1,
        0x4008367a1af620cc,
        0x3fd07ca52c4c0a13,
        0xbfb06b5b66c17e63,
        0xbf815a38d1e9d97d,
        0xbfb06b5b66c17e63,
        0x3fe0b9a866688e56,
        0x3fa985e30b4c2cb3,
        0xbf815a38d1e9d97d,
        0x3fa985e30b4c2cb3,
        0x3fd59d700d2c496d,
    ],
};
const GOLDEN_MONITORING_CH_2_8: Golden = Golden {
    hash: 0x7d4df9413e5df1fa,
    guards: 0,
    held: 0,
    state: &[0xbf9810624dd36d30, 0xbf978d4fdf3bdfec],
};
const GOLDEN_MONITORING_VARIANT: Golden = Golden {
    hash: 0xe2aa5a75d036c195,
    guards: 0,
    held: 63,
    state: &[0x3ff7b41a19bc4ed7, 0xbfe09fb3f40fd5b4, 0x3fd1877ad601b371],
};
const GOLDEN_SWITCHING_CH_3_4: Golden = Golden {
    hash: 0xb863b0198943fe57,
    guards: 0,
    held: 0,
    state: &[0xbf8c62a1b5c77482, 0x3f661e4f765e7487],
};
const GOLDEN_SWITCHING_BOUNDED: Golden = Golden {
    hash: 0xd831c87542da9b3f,
    guards: 0,
    held: 63,
    state: &[0x3ff26aafe8d80d1b, 0xbfecea8278a40f18, 0x3fcafe1da7b0b2d9],
};
const GOLDEN_SALAMAH_OZGUNER: Golden = Golden {
    hash: 0xeb4d4e6cbc1aa84e,
    guards: 0,
    held: 63,
    state: &[0x3fe0ac710cb29629, 0xbfd0624dd2f1aac0, 0x3fc9ab4b72c51a18],
};

/// The final states of the dither baselines' traces when the dither came from `libm::sin(w_i *
/// (k * dt))` at every step (hashes recorded before the oscillator): see [`close_to_previous`].
const PREVIOUS_GRADIENT_CH_2_8: &[u64] = &[
    0xbfb98a778ed5ec4f,
    0xbfaeef727056191c,
    0xbfacb9b1608ca1d2,
    0xbfb8369039543ca9,
    0x3fbdba9342a078e6,
    0x3fcc05e9691bb2d8,
];
const PREVIOUS_GRADIENT_VARIANT: &[u64] = &[
    0x3fd7ba02f0f29fa8,
    0xbfe0adeb46c99c70,
    0x3fd22403b481aa63,
    0x3fda856aa8968682,
    0xbfe1c5c626eec273,
    0x3fd443a516ba239c,
    0x40097c4777ff587e,
    0xc0041a6adec6cfc0,
    0x40039c6c7e432abb,
];
const PREVIOUS_NEWTON_CH_2_8: &[u64] = &[
    0x3fa7bd92b245c30e,
    0xbfa77a97aba747c9,
    0xbf2188ab45e52b78,
    0x3f571ec777453ad5,
    0xbfb66342b2b9f9d0,
    0x3fb6cbf2dcc2cc09,
    0xc00016faa627c025,
    0x3f7cf7f0fc045e73,
    0x3f7cf7f0fc045e73,
    0xc000135d67546f38,
    0xbfdff23043ee9d83,
    0x3f3d9192812e6636,
    0x3f3d9192812e6636,
    0xbfdfec6ae1dd2072,
];
const PREVIOUS_NEWTON_STIFF: &[u64] = &[
    0x3fa5724736a7cbf4,
    0xbfa82c782b836e4a,
    0xbf72e6a1371ee224,
    0x3f0c56ef780d589a,
    0xc001a58d87caf032,
    0x4001f8123aef7225,
    0xbff1d0fb8204c0c6,
    0x3fc4a32029de2a6f,
    0x3fc4a32029de2a6f,
    0xc0591c22df715d41,
    0xbff00164338dc6e4,
    0x3f32ce825fbd3ee3,
    0x3f32ce825fbd3ee3,
    0xbf846d0b7db124ee,
];
const PREVIOUS_NEWTON_VARIANT: &[u64] = &[
    0x3fcf8d3ad9928f98,
    0xbfc2da220757e9ca,
    0x3fd08d79927d540f,
    0x3fc99974022fa58a,
    0xbfb99a7d1aff1ac4,
    0x3fd332b01b4a346c,
    0x3f48c60eb7c35918,
    0xbf5391515f11150c,
    0xbf50c87b4d26b7ca,
    0x401015830b992165,
    0x3fe07ea5ffe03c56,
    0xbfbb129dfdd86bad,
    0x3fe07ea5ffe03c56,
    0x40002ff0bd9f7957,
    0xbfd416d2ad71c4d7,
    0xbfbb129dfdd86bad,
    0xbfd416d2ad71c4d7,
    0x4008367a1af61e4a,
    0x3fd07ca52c4c0c17,
    0xbfb06b5b66c18077,
    0xbf815a38d1e9e621,
    0xbfb06b5b66c18077,
    0x3fe0b9a866689029,
    0x3fa985e30b4c2fb2,
    0xbf815a38d1e9e621,
    0x3fa985e30b4c2fb2,
    0x3fd59d700d2c4b8f,
];
