//! A `#![no_std]` crate that uses every controller of `smesc-core`, so the workspace build fails
//! if the core ever reaches for `std` or `alloc`. It holds no code of its own beyond the
//! fixed-size control loops a microcontroller would run: one firmware-style step per method of
//! the core's registry (a module per method, generated from `for_each_method!`, so a method
//! added there is compiled here without an edit), and the loops below with the options a
//! firmware build would set.
#![no_std]

pub use smesc_core::*;

/// A module per method of the core's registry: its two-input controller from its defaults, and
/// one sample of a fixed-size loop on a two-input plant.
macro_rules! firmware {
    (() $($(#[$doc:meta])* $variant:ident $snake:ident $name:literal (kind $code:literal): $ty:ty = $build:expr;)*) => {
        $(
            $(#[$doc])*
            pub mod $snake {
                use smesc_core::{ConfigError, Controller, Step};

                /// The method's two-input controller, built from its defaults.
                pub fn build() -> Result<$ty, ConfigError> {
                    $build
                }

                /// One sample: the state lives in the caller's arrays, nothing is allocated.
                pub fn step(esc: &mut $ty, y: f64, theta: &mut [f64; 2], u: &mut [f64; 2]) -> Step {
                    esc.step(y, theta, u)
                }
            }
        )*

        /// Words a firmware checkpoint buffer holds: the longest two-input snapshot of the
        /// registry's methods.
        pub const CHECKPOINT_WORDS: usize = {
            let mut most = 0;
            $(if <$ty>::STATE_LEN > most {
                most = <$ty>::STATE_LEN;
            })*
            most
        };
    };
}
smesc_core::for_each_method!(firmware!());

/// One sample of a fixed-size loop on a two-input plant with the monitoring-function controller
/// (ch. 2), as firmware would write it: the state lives in the caller's arrays, nothing is
/// allocated.
pub fn firmware_step(
    esc: &mut MonitoringEsc,
    y: f64,
    theta: &mut [f64; 2],
    u: &mut [f64; 2],
) -> Step {
    esc.step(y, theta, u)
}

/// The same for the periodic-switching controller (ch. 3).
pub fn firmware_step_switching(
    esc: &mut SwitchingEsc,
    y: f64,
    theta: &mut [f64; 2],
    u: &mut [f64; 2],
) -> Step {
    esc.step(y, theta, u)
}

/// The same for the gradient dither baseline (Fig. 1.5).
pub fn firmware_step_gradient(
    esc: &mut GradientEsc<2>,
    y: f64,
    theta: &mut [f64; 2],
    u: &mut [f64; 2],
) -> Step {
    esc.step(y, theta, u)
}

/// The same for the Newton dither baseline (Fig. 1.6).
pub fn firmware_step_newton(
    esc: &mut NewtonEsc<2>,
    y: f64,
    theta: &mut [f64; 2],
    u: &mut [f64; 2],
) -> Step {
    esc.step(y, theta, u)
}

/// A firmware build of capacity 8 that runs the inputs it finds at start-up: `n` of them
/// (`1..=8`), stepping `theta[..n]` and `u[..n]`.
pub fn firmware_build_gradient_for(n: usize) -> Result<GradientEsc<8>, ConfigError> {
    GradientEsc::with_inputs(GradientConfig::for_inputs(n), n)
}

/// The step of a capacity-8 gradient controller with its `n` inputs in use.
pub fn firmware_step_gradient_n(
    esc: &mut GradientEsc<8>,
    y: f64,
    theta: &mut [f64; 8],
    u: &mut [f64; 8],
) -> Step {
    let n = esc.inputs();
    esc.step(y, &mut theta[..n], &mut u[..n])
}

/// Builds each controller from its thesis or default values with the options a firmware build
/// would set, so the constructors and configuration types are compiled without `std` too.
pub fn build_all(
) -> Result<(MonitoringEsc, SwitchingEsc, GradientEsc<2>, NewtonEsc<2>), ConfigError> {
    let monitoring = MonitoringEsc::new(MonitoringConfig {
        restart: Restart::Never,
        sign_memory: SignMemory::PerDirection,
        ..MonitoringConfig::thesis_ch2_8(2)
    })?;
    let switching =
        SwitchingEsc::new(SwitchingConfig::thesis_ch3_4(2).time_scaled(0.5, PeriodRule::Divide))?;
    let gradient = GradientEsc::new(GradientConfig::default())?;
    let newton = NewtonEsc::new(NewtonConfig::default())?;
    Ok((monitoring, switching, gradient, newton))
}

/// Writes a checkpoint of any controller into a fixed buffer, as firmware would before
/// storing it in flash.
pub fn firmware_checkpoint(
    esc: &dyn Controller,
    words: &mut [u64; CHECKPOINT_WORDS],
) -> Result<usize, StateError> {
    esc.save_state(words)
}

/// Resumes any controller from a checkpoint of `len` words.
pub fn firmware_resume(
    esc: &mut dyn Controller,
    words: &[u64; CHECKPOINT_WORDS],
    len: usize,
) -> Result<(), StateError> {
    esc.restore_state(words.get(..len).unwrap_or(&[]))
}

/// One sample of any controller with the plant's actuator limits, as firmware keeps them:
/// bounds and rate limits in fixed arrays, checked once at start-up by [`Limits::new`].
pub fn firmware_step_limited(
    esc: &mut dyn Controller,
    y: f64,
    theta: &mut [f64; 2],
    u: &mut [f64; 2],
    limits: &Limits<'_>,
) -> Step {
    esc.step_limited(y, theta, u, limits)
}

/// The same for the monitoring function with a norm observer (arXiv 2405.15879).
pub fn firmware_step_monitoring_observer(
    esc: &mut MonitoringObserverEsc,
    y: f64,
    theta: &mut [f64; 2],
    u: &mut [f64; 2],
) -> Step {
    esc.step(y, theta, u)
}

/// The same for the gradient unit-vector law (arXiv 2508.08485).
pub fn firmware_step_gradient_unit_vector(
    esc: &mut GradientUnitVectorEsc<2>,
    y: f64,
    theta: &mut [f64; 2],
    u: &mut [f64; 2],
) -> Step {
    esc.step(y, theta, u)
}

/// The same for the Newton unit-vector law (arXiv 2508.08485).
pub fn firmware_step_newton_unit_vector(
    esc: &mut NewtonUnitVectorEsc<2>,
    y: f64,
    theta: &mut [f64; 2],
    u: &mut [f64; 2],
) -> Step {
    esc.step(y, theta, u)
}

/// The same for bounded extremum seeking (Scheinker, in Xopt's form).
pub fn firmware_step_bounded(
    esc: &mut BoundedEsc,
    y: f64,
    theta: &mut [f64; 2],
    u: &mut [f64; 2],
) -> Step {
    esc.step(y, theta, u)
}

/// The controllers beyond the thesis, built from their defaults with the options a firmware
/// build would set (time scaling for a plant with dynamics, a decaying bounded-ES dither).
pub fn build_successors() -> Result<
    (
        MonitoringObserverEsc,
        GradientUnitVectorEsc<2>,
        NewtonUnitVectorEsc<2>,
        BoundedEsc,
    ),
    ConfigError,
> {
    let observer = MonitoringObserverEsc::new(
        MonitoringObserverConfig::thesis_ch2_8(2).time_scaled(0.5, PeriodRule::Divide),
    )?;
    let gradient = GradientUnitVectorEsc::new(GradientUnitVectorEsc::<2>::default_config())?;
    let newton = NewtonUnitVectorEsc::new(NewtonUnitVectorEsc::<2>::default_config())?;
    let bounded = BoundedEsc::new(BoundedEsConfig {
        goal: Goal::Max,
        decay: 0.99999,
        ..BoundedEsConfig::at_dt(2, 1e-4)
    })?;
    Ok((observer, gradient, newton, bounded))
}

/// Four two-input plants stepped together with the monitoring-function controller in lanes
/// (structure of arrays, as a multi-channel firmware would keep them): `theta[i][j]` is input
/// `i` of plant `j`.
pub fn firmware_step_lanes(
    lanes: &mut MonitoringLanes<4>,
    y: &[f64; 4],
    theta: &mut [[f64; 4]; 2],
) -> Result<LaneStep<4>, LaneError> {
    lanes.step(y, theta)
}

/// The lanes of the thesis' ch. 2.8 configuration.
pub fn build_lanes() -> Result<MonitoringLanes<4>, ConfigError> {
    MonitoringLanes::new(MonitoringConfig::thesis_ch2_8(2))
}

/// The same four plants with the periodic-switching controller in lanes.
pub fn firmware_step_switching_lanes(
    lanes: &mut SwitchingLanes<4>,
    y: &[f64; 4],
    theta: &mut [[f64; 4]; 2],
) -> Result<LaneStep<4>, LaneError> {
    lanes.step(y, theta)
}

/// The lanes of the thesis' ch. 3.4 configuration.
pub fn build_switching_lanes() -> Result<SwitchingLanes<4>, ConfigError> {
    SwitchingLanes::new(SwitchingConfig::thesis_ch3_4(2))
}

/// The same four plants with the monitoring function and its norm observer in lanes.
pub fn firmware_step_observer_lanes(
    lanes: &mut MonitoringObserverLanes<4>,
    y: &[f64; 4],
    theta: &mut [[f64; 4]; 2],
) -> Result<LaneStep<4>, LaneError> {
    lanes.step(y, theta)
}

/// The observer lanes of the ch. 2.8 configuration with the norm observer.
pub fn build_observer_lanes() -> Result<MonitoringObserverLanes<4>, ConfigError> {
    MonitoringObserverLanes::new(MonitoringObserverConfig::thesis_ch2_8(2))
}

/// The same four plants with the gradient baseline in lanes (capacity two, both inputs in use):
/// every input moves at every step, `u[i][j]` is the rate of plant `j`'s estimate `i`.
pub fn firmware_step_gradient_lanes(
    lanes: &mut GradientLanes<2, 4>,
    y: &[f64; 4],
    theta: &mut [[f64; 4]; 2],
    u: &mut [[f64; 4]; 2],
) -> Result<f64, LaneError> {
    lanes.step(y, theta, u)
}

/// The gradient lanes of the baseline's defaults.
pub fn build_gradient_lanes() -> Result<GradientLanes<2, 4>, ConfigError> {
    GradientLanes::new(GradientConfig::default(), 2)
}

/// The same four plants with the gradient unit-vector law in lanes.
pub fn firmware_step_gradient_unit_vector_lanes(
    lanes: &mut GradientUnitVectorLanes<2, 4>,
    y: &[f64; 4],
    theta: &mut [[f64; 4]; 2],
    u: &mut [[f64; 4]; 2],
) -> Result<f64, LaneError> {
    lanes.step(y, theta, u)
}

/// The unit-vector lanes of the law's defaults.
pub fn build_gradient_unit_vector_lanes() -> Result<GradientUnitVectorLanes<2, 4>, ConfigError> {
    GradientUnitVectorLanes::new(GradientUnitVectorEsc::<2>::default_config(), 2)
}

/// The same four plants with the Newton baseline in lanes: per plant its own Hessian estimate
/// and `Gamma`, in fixed-size arrays.
pub fn firmware_step_newton_lanes(
    lanes: &mut NewtonLanes<2, 4>,
    y: &[f64; 4],
    theta: &mut [[f64; 4]; 2],
    u: &mut [[f64; 4]; 2],
) -> Result<f64, LaneError> {
    lanes.step(y, theta, u)
}

/// The Newton lanes of the baseline's defaults.
pub fn build_newton_lanes() -> Result<NewtonLanes<2, 4>, ConfigError> {
    NewtonLanes::new(NewtonConfig::default(), 2)
}

/// The same four plants with the Newton unit-vector law in lanes.
pub fn firmware_step_newton_unit_vector_lanes(
    lanes: &mut NewtonUnitVectorLanes<2, 4>,
    y: &[f64; 4],
    theta: &mut [[f64; 4]; 2],
    u: &mut [[f64; 4]; 2],
) -> Result<f64, LaneError> {
    lanes.step(y, theta, u)
}

/// The unit-vector lanes of the Newton law's defaults.
pub fn build_newton_unit_vector_lanes() -> Result<NewtonUnitVectorLanes<2, 4>, ConfigError> {
    NewtonUnitVectorLanes::new(NewtonUnitVectorEsc::<2>::default_config(), 2)
}

/// The same four plants with bounded ES in lanes.
pub fn firmware_step_bounded_es_lanes(
    lanes: &mut BoundedEsLanes<4>,
    y: &[f64; 4],
    theta: &mut [[f64; 4]; 2],
    u: &mut [[f64; 4]; 2],
) -> Result<f64, LaneError> {
    lanes.step(y, theta, u)
}

/// The bounded-ES lanes of Xopt's layout at the thesis' sample time.
pub fn build_bounded_es_lanes() -> Result<BoundedEsLanes<4>, ConfigError> {
    BoundedEsLanes::new(BoundedEsConfig::at_dt(2, 1e-4))
}
