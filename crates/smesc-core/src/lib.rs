#![no_std]
#![warn(missing_docs)]
#![doc = include_str!("../README.md")]

mod bounded_es;
mod dither;
mod error;
mod gradient;
mod hybrid;
mod lane;
mod lanes;
mod limits;
mod math;
pub use math::step_time;
mod monitoring;
mod monitoring_observer;
mod newton;
mod schedule;
mod state;
mod switching;
mod unit_vector;

pub use bounded_es::{BoundedEsConfig, BoundedEsc};
pub use dither::COINCIDENCE_FREE_INPUTS;
pub use error::{ConfigError, Fault, Slice};
pub use gradient::{GradientConfig, GradientEsc};
pub use hybrid::{HybridConfig, HybridEsc, HybridPhase};
pub use lanes::{
    BoundedEsLanes, GradientLanes, GradientUnitVectorLanes, LaneError, LaneStep, MonitoringLanes,
    MonitoringObserverLanes, NewtonLanes, NewtonUnitVectorLanes, SwitchingLanes,
};
pub use limits::Limits;
pub use monitoring::{
    MonitoringConfig, MonitoringEsc, MonitoringModulation, Restart, SignMemory,
    MAX_PER_DIRECTION_INPUTS,
};
pub use monitoring_observer::{MonitoringObserverConfig, MonitoringObserverEsc};
pub use newton::{NewtonConfig, NewtonEsc};
pub use schedule::{Goal, PeriodRule};
pub use state::StateError;
pub use switching::{SwitchingConfig, SwitchingEsc, SwitchingLaw, SwitchingModulation};
pub use unit_vector::{
    GradientUnitVectorEsc, NewtonUnitVectorEsc, DEFAULT_GRADIENT_LOWPASS, DEFAULT_SPEED,
};

/// The registry of methods: every method of the core, one line each, in the order tables list
/// them. Everything that must cover every method is generated from this list: the simulator's
/// `Method` enum with its names and dispatch, the `#[no_panic]` proof, the fuzz target, the
/// `no_std` canary, and the names snapshots give in their errors.
///
/// `for_each_method!(callback!(args..))` calls `callback!` with `(args..)` and then, for each
/// method, its documentation, its variant name, a snake-case name, the name scenario files use,
/// the code its snapshots carry (methods of one controller type share it), the controller type
/// for two inputs and an expression that builds that controller from its defaults:
///
/// ```text
/// (args..)
/// $(#[doc = ".."])* Variant variant "name" (kind code): Type = build;
/// ...
/// ```
///
/// A method added to the core is its own module, its `mod` and `pub use` lines above and one
/// line here.
#[macro_export]
macro_rules! for_each_method {
    ($cb:tt $(:: $rest:ident)* ! ($($args:tt)*)) => {
        $cb $(:: $rest)* ! {
            ($($args)*)
            /// Monitoring-function ESC with cyclic search (ch. 2).
            Monitoring monitoring "monitoring" (kind 1):
                $crate::MonitoringEsc =
                $crate::MonitoringEsc::new($crate::MonitoringConfig::thesis_ch2_8(2));
            /// Periodic-switching-function ESC with cyclic search (ch. 3).
            PeriodicSwitching periodic_switching "periodic-switching" (kind 2):
                $crate::SwitchingEsc =
                $crate::SwitchingEsc::new($crate::SwitchingConfig::thesis_ch3_4(2));
            /// The Salamah–Özgüner periodic switching law (`sigma = e`, Remark 2).
            SalamahOzguner salamah_ozguner "salamah-ozguner" (kind 2):
                $crate::SwitchingEsc = $crate::SwitchingEsc::new($crate::SwitchingConfig {
                    law: $crate::SwitchingLaw::SalamahOzguner,
                    ..$crate::SwitchingConfig::thesis_ch3_4(2)
                });
            /// Gradient-based ESC with sinusoidal dithers (ch. 1.2.2, Fig. 1.5).
            Gradient gradient "gradient" (kind 3):
                $crate::GradientEsc<2> =
                $crate::GradientEsc::<2>::new($crate::GradientConfig::default());
            /// Newton-based ESC with sinusoidal dithers (Fig. 1.6, eq. 1.8).
            Newton newton "newton" (kind 4):
                $crate::NewtonEsc<2> = $crate::NewtonEsc::<2>::new($crate::NewtonConfig::default());
            /// Monitoring-function ESC with a norm state observer in its gain (arXiv 2405.15879).
            MonitoringObserver monitoring_observer "monitoring-observer" (kind 8):
                $crate::MonitoringObserverEsc = $crate::MonitoringObserverEsc::new(
                    $crate::MonitoringObserverConfig::thesis_ch2_8(2),
                );
            /// Gradient-based unit-vector ESC (arXiv 2508.08485).
            GradientUnitVector gradient_unit_vector "gradient-unit-vector" (kind 6):
                $crate::GradientUnitVectorEsc<2> = $crate::GradientUnitVectorEsc::<2>::new(
                    $crate::GradientUnitVectorEsc::<2>::default_config(),
                );
            /// Newton-based unit-vector ESC (arXiv 2508.08485).
            NewtonUnitVector newton_unit_vector "newton-unit-vector" (kind 7):
                $crate::NewtonUnitVectorEsc<2> = $crate::NewtonUnitVectorEsc::<2>::new(
                    $crate::NewtonUnitVectorEsc::<2>::default_config(),
                );
            /// Scheinker's bounded extremum seeking, in Xopt's form.
            BoundedEs bounded_es "bounded-es" (kind 5):
                $crate::BoundedEsc =
                $crate::BoundedEsc::new($crate::BoundedEsConfig::at_dt(2, 1e-4));
            /// A monitoring-function search handing over to bounded ES near an extremum.
            Hybrid hybrid "hybrid" (kind 9):
                $crate::HybridEsc = $crate::HybridEsc::new($crate::HybridConfig::ch2_8(2));
        }
    };
}

/// What one controller step did, in the user's sense of the objective.
///
/// `goal = Min` controllers work on `-y` internally; `reference` and `e` are reported back in the
/// user's own units, so `e = y - reference` always holds for the reported values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    /// Time of the measurement this step used, `k * dt` (s).
    pub t_s: f64,
    /// The reference the output is made to track (`r` in ch. 2, `y_m` in ch. 3); for the dither
    /// baselines, the slow part of `y` their high-pass removed.
    pub reference: f64,
    /// Tracking error `e = y - reference`.
    pub e: f64,
    /// The controller's own switching signal: the monitoring function `phi` (ch. 2, eq. 2.20),
    /// or the sliding variable `sigma` (ch. 3, eq. 3.2); for the dither baselines, the norm of
    /// the gradient estimate.
    pub signal: f64,
    /// Active search direction, `0..n`; always `0` for the dither baselines, which move every
    /// input at once.
    pub direction: usize,
    /// The rate applied along the active direction (`u_i`, the other components are zero
    /// unless `step_limited` moved an input outside its box towards it), after any rate limit
    /// and bound; for the dither baselines, `u_0`, the rate of `theta_hat_0`.
    pub u: f64,
    /// The sign that multiplies the modulation: the estimate `U` of the control direction
    /// (monitoring) or `sgn(sin(pi sigma / eps))` (periodic switching); for the dither
    /// baselines, the goal's sense (`+1` maximizing, `-1` minimizing).
    pub sign: f64,
    /// The modulation gain `rho` used at this step; for the dither baselines, the integrator
    /// gain `k`.
    pub rho: f64,
    /// Whether `sign` changed at this step.
    pub switched: bool,
    /// Whether this step began a new search direction (for the dither baselines: only until the
    /// first finite measurement).
    pub direction_changed: bool,
    /// Set when the step could not use its measurement, or saw a discretization problem.
    pub fault: Option<Fault>,
}

impl Step {
    /// The report of a step that was not taken (the slices or limits did not fit): the time
    /// the step would have had, the fault, and NaN or zero for everything else.
    #[cold]
    pub(crate) fn refused(t_s: f64, fault: Fault) -> Self {
        Self {
            t_s,
            reference: f64::NAN,
            e: f64::NAN,
            signal: f64::NAN,
            direction: 0,
            u: 0.0,
            sign: 0.0,
            rho: 0.0,
            switched: false,
            direction_changed: false,
            fault: Some(fault),
        }
    }
}

/// A sampled-data extremum seeking controller.
pub trait Controller {
    /// Number of plant inputs `n`.
    fn inputs(&self) -> usize;

    /// Sample period `dt` (s).
    fn dt_s(&self) -> f64;

    /// Takes one measurement `y` of the objective, writes the rate `u` (length `n`) and moves
    /// the plant input `theta` (length `n`). The sliding-mode controllers integrate the rate
    /// into it: `theta += dt * u`. The dither baselines ([`GradientEsc`], [`NewtonEsc`])
    /// integrate it into their estimate instead, `theta_hat += dt * u`, and set
    /// `theta = theta_hat + S(t + dt)` with the dither `S_i(t) = a_i sin(w_i t)`, taking the
    /// caller's `theta` as `theta_hat(0)` at the first step.
    ///
    /// A non-finite `y` leaves `theta` and the controller's estimates untouched (`u` is zero)
    /// and is reported as [`Fault::NonFiniteMeasurement`]; time and the reference still advance.
    ///
    /// `theta` and `u` must hold at least [`Controller::inputs`] elements (only the first `n`
    /// are used). A shorter one is reported as [`Fault::WrongLength`] and the step is not
    /// taken: `theta`, `u` and the controller stay as they were, and time does not advance.
    ///
    /// # Panics
    /// Never, whatever `y` and the slices hold: `step`, `step_limited`, `save_state` and
    /// `restore_state` of every controller are proven free of panic paths in an optimized
    /// build (`crates/smesc-nopanic/check.sh`), and fuzzed (`crates/smesc-core/fuzz`). Slices
    /// of the wrong length are [`Fault::WrongLength`].
    fn step(&mut self, y: f64, theta: &mut [f64], u: &mut [f64]) -> Step;

    /// [`Controller::step`] with hard bounds and rate limits on the plant inputs (see
    /// [`Limits`]). With limits that never bind (an open box and no rate limit) it is the same
    /// step, bit for bit.
    ///
    /// For a step with a finite `y` and a finite `theta`: an input inside its box stays inside;
    /// one outside moves straight towards it by at most `max_rate_i dt` (onto it without a rate
    /// limit); `|theta_i(k+1) - theta_i(k)| <= max_rate_i dt`; and `u` (and [`Step::u`]) report
    /// the rates actually applied. A non-finite `y` moves nothing. Limits of another length
    /// than `n` are reported as [`Fault::WrongLength`] with the step not taken.
    ///
    /// What the methods do at a bound:
    ///
    /// - **Monitoring function (ch. 2).** The law is unchanged; only the active input's rate is
    ///   clipped to `max_rate_i` and its position to the box. An input pinned at a bound holds
    ///   `y` still while the reference keeps rising, so `|e|` grows until it meets the monitoring
    ///   function and the sign estimate flips, exactly as at a directional maximum: if the
    ///   bound lies uphill the input chatters on it (the constrained maximum along that
    ///   direction), if downhill it leaves it and climbs. The search therefore never stalls on a
    ///   bound, and the other directions keep converging in their own sub-intervals. Holding
    ///   the reference while an input is pinned was considered and rejected: `e` would freeze,
    ///   `phi` decay to `mu`, and an input pinned at a downhill bound with `|e| < mu` would stay
    ///   there for its whole sub-interval. A rate limit below `p / |dh/dx_i|` leaves the output
    ///   unable to follow the ramp; the monitoring function then switches more often and the
    ///   search slows, but the right sign is kept longer than the wrong one, so it still climbs.
    /// - **Periodic switching (ch. 3).** The same clipping. At a bound `y` stops following the
    ///   reference, the integral term keeps `sigma` moving through the bands, so `u` keeps
    ///   alternating and the input leaves a downhill bound; at an uphill one it chatters on the
    ///   bound. Nothing is frozen, for the same reason as above.
    /// - **Inputs of the sliding-mode controllers outside the active direction** do not move,
    ///   except that one outside its box moves towards it.
    /// - **Dither baselines (ch. 1.2.2).** The plant input is `theta = theta_hat + S`, so the
    ///   estimate `theta_hat_i` is kept in `[lower_i + a_i, upper_i - a_i]`, where the whole
    ///   dither fits in the box (or in the middle of a box narrower than `2 a_i`, whose dither
    ///   is then clipped): this is the anti-windup, the estimate never runs beyond what the
    ///   plant can be given. `u` is the rate of `theta_hat` applied after that clamp. The plant
    ///   input is `theta_hat + S` clipped to the box and reached from the previous `theta`
    ///   within the rate limit; a rate limit below `a_i w_i` distorts the dither and biases the
    ///   estimates. An optimum outside the box leaves `theta_hat_i` at `a_i` inside the bound,
    ///   and the dither keeps estimating the other inputs' gradient.
    ///
    /// The default implementation (for controllers outside the core) does nothing and reports
    /// [`Fault::LimitsUnsupported`].
    fn step_limited(
        &mut self,
        y: f64,
        theta: &mut [f64],
        u: &mut [f64],
        limits: &Limits<'_>,
    ) -> Step {
        let _ = (y, theta, u, limits);
        Step::refused(f64::NAN, Fault::LimitsUnsupported)
    }

    /// Returns the controller to its state before the first step.
    fn reset(&mut self);

    /// Number of `u64` words of a snapshot of this controller's state (see
    /// [`Controller::save_state`]). It depends on the controller and `n` only, not on the time
    /// the snapshot is taken. The default, for controllers without snapshots, is 0.
    fn state_len(&self) -> usize {
        0
    }

    /// Writes a snapshot of the controller's state into `out` (at least
    /// [`Controller::state_len`] words) and returns the number of words written.
    ///
    /// The snapshot is plain words, heap-free and endian-neutral: a tag (the format's magic
    /// number, its version and the kind of controller), `n`, a fingerprint of the whole
    /// configuration, the state with every `f64` stored by its bits, and a checksum. A
    /// controller built with the same configuration and restored from it continues exactly
    /// as this one would, bit for bit. The caller's `theta` is not part of it: store the plant
    /// input beside the snapshot.
    ///
    /// # Errors
    /// [`StateError::BufferTooShort`] if `out` is shorter than the snapshot; the default
    /// implementation returns [`StateError::Unsupported`].
    fn save_state(&self, out: &mut [u64]) -> Result<usize, StateError> {
        let _ = out;
        Err(StateError::Unsupported)
    }

    /// Restores the state from a snapshot written by [`Controller::save_state`] of a controller
    /// of the same kind, `n` and configuration. Nothing changes when it is refused.
    ///
    /// # Errors
    /// The first check that fails, in this order: [`StateError::NotASnapshot`],
    /// [`StateError::UnsupportedVersion`], [`StateError::WrongController`],
    /// [`StateError::WrongInputs`], [`StateError::WrongLength`], [`StateError::WrongConfig`],
    /// [`StateError::ChecksumMismatch`], [`StateError::InvalidField`]; the default
    /// implementation returns [`StateError::Unsupported`].
    fn restore_state(&mut self, words: &[u64]) -> Result<(), StateError> {
        let _ = words;
        Err(StateError::Unsupported)
    }
}
