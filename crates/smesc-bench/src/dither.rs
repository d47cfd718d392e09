//! The problems on which the dither baselines are measured against another Rust ESC crate
//! (`benches/dither.rs`): each is a map, a start and the `smesc-core` configuration; the other
//! crate is given the same amplitudes, frequencies, cut-offs, gains and `dt`.
//!
//! | problem | map | inputs | methods |
//! |---|---|---|---|
//! | `ch2.8` | the thesis' ch. 2.8 map `-(x1^2 + (x2 - x1^2)^2)`, maximized from (-1.5, -1.5) | 2 | gradient |
//! | `quartic` | `x^4 + x^3 - 2x^2 - 3x` of `scenarios/multimodal-quartic.toml`, minimized from -2 | 1 | gradient, Newton |
//! | `bowl3` | a coupled three-input quadratic, minimized from (1, -1, 0.5) | 3 | gradient |

use smesc_core::{Controller, Goal, GradientConfig, GradientEsc, NewtonConfig, NewtonEsc, Step};

/// Steps of one measured run: long enough that the setup does not show, short enough that
/// every run stays near its start's transient.
pub const STEPS: u64 = 20_000;

/// The thesis' ch. 2.8 objective.
#[inline(always)]
#[must_use]
pub fn rosenbrock(x: &[f64; 2]) -> f64 {
    let a = x[1] - x[0] * x[0];
    -(x[0] * x[0] + a * a)
}

/// The quartic of `scenarios/multimodal-quartic.toml`.
#[inline(always)]
#[must_use]
pub fn quartic(x: f64) -> f64 {
    let x2 = x * x;
    x2 * x2 + x2 * x - 2.0 * x2 - 3.0 * x
}

/// A coupled three-input bowl with its minimum at `(0.2, -0.1, 0.3)`.
#[inline(always)]
#[must_use]
pub fn bowl3(x: &[f64; 3]) -> f64 {
    let (a, b, c) = (x[0] - 0.2, x[1] + 0.1, x[2] - 0.3);
    2.0 * a * a + b * b + 1.5 * c * c + 0.5 * a * b - 0.3 * b * c
}

/// The gradient configuration of the ch. 2.8 problem: the core's defaults (a = 0.05,
/// w = (100, 130) rad/s, high-pass 10 rad/s, low-pass 10 rad/s, k = 0.5, dt = 1e-4).
#[must_use]
pub fn gradient_ch2_8() -> GradientConfig<2> {
    GradientConfig::default()
}

/// The gradient configuration of the quartic: the scenario's `[controller.gradient]`.
#[must_use]
pub fn gradient_quartic() -> GradientConfig<1> {
    GradientConfig {
        amplitude: [0.05],
        frequency: [100.0],
        highpass: 10.0,
        lowpass: Some(10.0),
        gain: 0.5,
        goal: Goal::Min,
        ..GradientConfig::default()
    }
}

/// The Newton configuration of the quartic: the scenario's `[controller.newton]` (k = 5,
/// w = 1000 rad/s, high-pass 50 rad/s), the Hessian low-pass at its default 10 rad/s.
#[must_use]
pub fn newton_quartic() -> NewtonConfig<1> {
    NewtonConfig {
        amplitude: [0.05],
        frequency: [1000.0],
        highpass: 50.0,
        gain: 5.0,
        goal: Goal::Min,
        ..NewtonConfig::default()
    }
}

/// The gradient configuration of the three-input bowl: the defaults (w = 100, 130 and a third from the default rule),
/// minimizing, k = 0.2.
#[must_use]
pub fn gradient_bowl3() -> GradientConfig<3> {
    GradientConfig {
        gain: 0.2,
        goal: Goal::Min,
        ..GradientConfig::default()
    }
}

/// Runs `steps` steps of a fresh copy of `c` on the map `h` from `x0`, every step's report
/// kept from being optimized away; returns the sum of the final inputs.
#[inline(always)]
pub fn run<C: Controller + Clone, const N: usize>(
    c: &C,
    h: impl Fn(&[f64; N]) -> f64,
    x0: [f64; N],
    steps: u64,
) -> f64 {
    let mut c = c.clone();
    let (mut x, mut u) = (x0, [0.0; N]);
    for _ in 0..steps {
        let s: Step = c.step(h(&x), &mut x, &mut u);
        core::hint::black_box(&s);
    }
    x.iter().sum()
}

/// The gradient controller of the ch. 2.8 problem.
#[must_use]
pub fn gradient_ch2_8_esc() -> GradientEsc<2> {
    GradientEsc::new(gradient_ch2_8()).expect("valid configuration")
}

/// The gradient controller of the quartic.
#[must_use]
pub fn gradient_quartic_esc() -> GradientEsc<1> {
    GradientEsc::new(gradient_quartic()).expect("valid configuration")
}

/// The Newton controller of the quartic.
#[must_use]
pub fn newton_quartic_esc() -> NewtonEsc<1> {
    NewtonEsc::new(newton_quartic()).expect("valid configuration")
}

/// The gradient controller of the three-input bowl.
#[must_use]
pub fn gradient_bowl3_esc() -> GradientEsc<3> {
    GradientEsc::new(gradient_bowl3()).expect("valid configuration")
}
