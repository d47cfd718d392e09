//! `K` runs of one controller in lockstep, in structure-of-arrays form: the monitoring
//! function ([`MonitoringLanes`], with the norm observer [`MonitoringObserverLanes`]), the
//! periodic switching function ([`SwitchingLanes`]), the dither baselines ([`GradientLanes`],
//! [`NewtonLanes`]) with their unit-vector laws ([`GradientUnitVectorLanes`],
//! [`NewtonUnitVectorLanes`]), and bounded ES ([`BoundedEsLanes`]).
//!
//! The runs of a sweep share their configuration and start together, so they share the clock
//! (with the search direction and the ramp's slope, or the dither's oscillator); what differs
//! per run (the sign estimate, the monitoring anchor `w`, the reference `r`, the filters'
//! states and estimates, the input) is an array of `K`. One step of all `K` runs is then a loop
//! over the lanes without a branch that differs between them, which the compiler turns into
//! vector instructions, and `K` independent chains hide one chain's latency.
//!
//! Every lane computes what the single controller ([`MonitoringEsc`], [`SwitchingEsc`],
//! [`GradientEsc`], ...) computes for its run alone, from the same source: each law is written
//! over the number type, `f64` in the single controller and `[f64; K]` here, so the lanes give
//! bit for bit the same input, rate and switching. The lanes handle the common case only:
//! finite measurements and no limits (the ramp with its lead, `ramp_lead`, or without); for
//! the monitoring function a constant gain (the sign memory shared or per direction). A step
//! the lanes do not cover (a non-finite measurement in any lane, a periodic switching function
//! that skips a band) is refused and changes nothing, so the caller can hand the runs to
//! single controllers from their start.

use crate::bounded_es::{bounded_rate, phase_offset};
use crate::dither::{demodulate, dithered, highpass, DitherFront, Phase};
use crate::error::ConfigError;
use crate::gradient::rate;
use crate::lane::Lane;
use crate::limits::euler;
use crate::monitoring::{
    initial_negative, monitor, sliding_law, swap_sign_slot, MonitoringConfig, MonitoringModulation,
    Restart, SearchGains, SignMemory,
};
use crate::monitoring_observer::{observe, observed_gain};
use crate::newton::{
    demodulation, guard_acts, hessian_update, newton_rate, riccati_next, scaled_identity,
};
use crate::schedule::{CyclicClock, Lead, Pull, Ramp, Tracker};
use crate::switching::periodic_switch;
use crate::unit_vector::{ascent, newton_ascent, unit_into};
use crate::{
    BoundedEsConfig, BoundedEsc, GradientConfig, GradientEsc, GradientUnitVectorEsc, MonitoringEsc,
    MonitoringObserverConfig, MonitoringObserverEsc, NewtonConfig, NewtonEsc, NewtonUnitVectorEsc,
    SwitchingConfig, SwitchingEsc,
};

/// Whether any of `values` is NaN or infinite, without a branch per value: `v - v` is +0 for a
/// finite `v` and NaN otherwise, so a loop over lanes vectorizes.
#[inline(always)]
#[must_use]
#[allow(clippy::eq_op)]
fn any_not_finite(values: &[f64]) -> bool {
    values.iter().fold(false, |bad, v| bad | (v - v != 0.0))
}

/// `K` monitoring-function controllers of one configuration, stepped together.
#[derive(Clone, Debug)]
pub struct MonitoringLanes<const K: usize> {
    clock: CyclicClock,
    ramp: Ramp,
    sense: f64,
    rho: f64,
    mu: f64,
    decay: f64,
    restart_every_direction: bool,
    started: bool,
    sign: [f64; K],
    anchor: [f64; K],
    reference: [f64; K],
    /// With per-direction sign memory, each lane's memory of the other directions' signs (as
    /// the single controller keeps it) and the direction whose sign is `sign`.
    per_direction: bool,
    negative: [u64; K],
    sign_slot: usize,
}

/// What one step of the lanes did: the search direction and, per lane, the rate applied to it
/// and whether the sign estimate switched. The other inputs' rates are zero.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LaneStep<const K: usize> {
    /// The step's time (s).
    pub t_s: f64,
    /// The active direction (0-based).
    pub direction: usize,
    /// Whether the direction changed at this step.
    pub direction_changed: bool,
    /// The rate `u` of the active input, per lane.
    pub u: [f64; K],
    /// Whether the lane's sign estimate switched, per lane.
    pub switched: [bool; K],
}

/// Why a step of the lanes was refused. Nothing changed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LaneError {
    /// The measurement of lane `lane` (the first such) was not finite.
    NonFinite {
        /// The lane.
        lane: usize,
    },
    /// The sliding variable of lane `lane` (the first such) would move by a whole band or more
    /// in this step, which a single controller reports as [`crate::Fault::BandSkipped`].
    BandSkipped {
        /// The lane.
        lane: usize,
    },
    /// `theta` did not have one column per input.
    Columns {
        /// The number of inputs `n`.
        expected: usize,
        /// The columns given.
        got: usize,
    },
}

impl<const K: usize> MonitoringLanes<K> {
    /// `K` controllers of `config`, before their first step. Refused: every configuration
    /// [`MonitoringEsc::new`] refuses, the bounded modulation (as
    /// [`ConfigError::OutOfRange`]), and `K = 0`.
    pub fn new(config: MonitoringConfig) -> Result<Self, ConfigError> {
        MonitoringEsc::new(config)?;
        Self::of_search(
            SearchGains::from(&config),
            config.restart == Restart::EveryDirection,
            config.sign_memory,
        )
    }

    /// The lanes of a search that a controller's constructor accepted: its `gains`, whether
    /// the monitoring function restarts at every direction, and its sign memory; refused as
    /// [`MonitoringLanes::new`] says.
    fn of_search(
        gains: SearchGains,
        restart_every_direction: bool,
        sign_memory: SignMemory,
    ) -> Result<Self, ConfigError> {
        let MonitoringModulation::Constant(rho) = gains.modulation else {
            return Err(ConfigError::OutOfRange {
                name: "modulation",
                value: f64::NAN,
                allowed: "lanes take a constant rho only",
            });
        };
        let (clock, ramp, sense) = shared_clock::<K>(
            gains.inputs,
            gains.dt_s,
            gains.period_s,
            gains.ramp,
            gains.goal,
            gains.ramp_lead,
        )?;
        Ok(Self {
            clock,
            ramp,
            sense,
            rho,
            mu: gains.mu,
            decay: libm::exp(-gains.lambda * gains.dt_s),
            restart_every_direction,
            started: false,
            sign: [gains.initial_sign; K],
            anchor: [0.0; K],
            reference: [0.0; K],
            per_direction: sign_memory == SignMemory::PerDirection,
            negative: [initial_negative(gains.initial_sign); K],
            sign_slot: 0,
        })
    }

    /// The number of inputs `n` of every lane.
    #[must_use]
    pub fn inputs(&self) -> usize {
        self.clock.n()
    }

    /// One step of every lane: `y[j]` is lane `j`'s measurement at its input, `theta[i][j]` its
    /// input `i` (`theta` has `n` columns), moved along the active direction as
    /// [`MonitoringEsc`]'s step moves it.
    ///
    /// # Errors
    /// [`LaneError::NonFinite`] when a measurement is not finite, [`LaneError::Columns`] when
    /// `theta` does not have `n` columns; nothing changes then.
    #[inline(always)]
    pub fn step(&mut self, y: &[f64; K], theta: &mut [[f64; K]]) -> Result<LaneStep<K>, LaneError> {
        self.step_with(y, theta, &mut Plain)
    }

    /// [`MonitoringLanes::step`] with a variant's `hook`.
    #[inline(always)]
    fn step_with<H: LaneGain<K>>(
        &mut self,
        y: &[f64; K],
        theta: &mut [[f64; K]],
        hook: &mut H,
    ) -> Result<LaneStep<K>, LaneError> {
        check(self.clock.n(), y, theta)?;
        let t_s = self.clock.t();
        let (direction, direction_changed) = self.clock.direction();
        let restart = direction_changed && self.new_direction(direction);
        let first = !self.started;
        let (sense, rho, mu, decay, dt) =
            (self.sense, self.rho, self.mu, self.decay, self.clock.dt());
        let column = &mut theta[direction];
        let y = <[f64; K]>::splat(sense).mul(*y);
        if first {
            for j in 0..K {
                self.reference[j] = self.ramp.first_value(y[j]);
            }
        }
        let r = self.reference;
        let e = y.sub(r);
        let abs_e = e.abs();
        let anchor = if restart { abs_e } else { self.anchor };
        let (sign, anchor, switched) = monitor(abs_e, anchor, self.sign, mu);
        let u = sliding_law(hook.gain(Lane::splat(rho)), sign, e);
        for j in 0..K {
            column[j] += dt * u[j];
            self.reference[j] = self.ramp.next_value(r[j]);
        }
        pull_references(&self.ramp, &mut self.reference, e);
        hook.applied(u);
        self.sign = sign;
        self.anchor = anchor.mul(Lane::splat(decay));
        self.started = true;
        self.clock.tick();
        Ok(LaneStep {
            t_s,
            direction,
            direction_changed,
            u,
            switched,
        })
    }

    /// At a change of direction, as the single controller's hook makes it: with per-direction
    /// sign memory each lane files its sign under the direction it leaves and takes up the one
    /// of `direction`; returns whether the monitoring function restarts. Out of line: a
    /// direction changes once in thousands of steps.
    #[cold]
    #[inline(never)]
    fn new_direction(&mut self, direction: usize) -> bool {
        if self.per_direction {
            for j in 0..K {
                self.sign[j] = swap_sign_slot(
                    &mut self.negative[j],
                    self.sign[j],
                    self.sign_slot,
                    direction,
                );
            }
            self.sign_slot = direction;
        }
        self.restart_every_direction || self.clock.first_step()
    }
}

/// What a variant of the monitoring law adds to its lanes' step, as [`GainHook`] does to the
/// single controller's: a term of the gain, per lane, and what the applied rates drive.
///
/// [`GainHook`]: crate::monitoring::GainHook
trait LaneGain<const K: usize> {
    fn gain(&self, rho: [f64; K]) -> [f64; K];
    fn applied(&mut self, u: [f64; K]);
}

/// The ch. 2 law's lanes: the gain as it is.
struct Plain;

impl<const K: usize> LaneGain<K> for Plain {
    #[inline(always)]
    fn gain(&self, rho: [f64; K]) -> [f64; K] {
        rho
    }
    #[inline(always)]
    fn applied(&mut self, _: [f64; K]) {}
}

/// The norm observer of [`MonitoringObserverEsc`], one per lane.
#[derive(Clone, Debug)]
struct ObserverLanes<const K: usize> {
    decay: f64,
    pole: f64,
    gain: f64,
    norm: [f64; K],
}

impl<const K: usize> LaneGain<K> for ObserverLanes<K> {
    #[inline(always)]
    fn gain(&self, rho: [f64; K]) -> [f64; K] {
        observed_gain(rho, self.gain, self.norm)
    }
    #[inline(always)]
    fn applied(&mut self, u: [f64; K]) {
        self.norm = observe(self.norm, self.decay, u, self.pole);
    }
}

/// `K` monitoring-function controllers with the norm observer ([`MonitoringObserverEsc`]) of
/// one configuration, stepped together: the lanes of the ch. 2 law, whose gain each lane's
/// observer raises.
#[derive(Clone, Debug)]
pub struct MonitoringObserverLanes<const K: usize> {
    lanes: MonitoringLanes<K>,
    observer: ObserverLanes<K>,
}

impl<const K: usize> MonitoringObserverLanes<K> {
    /// `K` controllers of `config`, before their first step. Refused: every configuration
    /// [`MonitoringObserverEsc::new`] refuses, and what [`MonitoringLanes::new`] refuses (the
    /// bounded modulation, `K = 0`).
    pub fn new(config: MonitoringObserverConfig) -> Result<Self, ConfigError> {
        let single = MonitoringObserverEsc::new(config)?;
        // The observer variant restarts the monitoring function at every direction and shares
        // one sign estimate.
        let lanes =
            MonitoringLanes::of_search(SearchGains::from(&config), true, SignMemory::Shared)?;
        let (decay, pole, gain) = single.observer_constants();
        Ok(Self {
            lanes,
            observer: ObserverLanes {
                decay,
                pole,
                gain,
                norm: [0.0; K],
            },
        })
    }

    /// The number of inputs `n` of every lane.
    #[must_use]
    pub fn inputs(&self) -> usize {
        self.lanes.inputs()
    }

    /// One step of every lane, as [`MonitoringLanes::step`] makes it, moving each lane's active
    /// input as [`MonitoringObserverEsc`]'s step moves it.
    ///
    /// # Errors
    /// As [`MonitoringLanes::step`]; nothing changes then.
    #[inline(always)]
    pub fn step(&mut self, y: &[f64; K], theta: &mut [[f64; K]]) -> Result<LaneStep<K>, LaneError> {
        self.lanes.step_with(y, theta, &mut self.observer)
    }
}

/// The clock, the ramp (with its lead, if one is set) and the sense the `K` lanes share;
/// refused for `K = 0`. Each lane keeps its own reference.
fn shared_clock<const K: usize>(
    inputs: usize,
    dt_s: f64,
    period_s: f64,
    ramp: (f64, Option<f64>, Option<f64>),
    goal: crate::Goal,
    lead: Option<f64>,
) -> Result<(CyclicClock, Ramp, f64), ConfigError> {
    if K == 0 {
        return Err(ConfigError::NoInputs);
    }
    Ok(Tracker::new(inputs, dt_s, period_s, ramp, goal)?
        .with_lead(lead)?
        .into_parts())
}

/// Pulls each lane's advanced reference towards its output as [`Lead`] pulls one run's, from
/// the lane's internal error `e`, when a lead is set. One test a step, outside the lanes' loop:
/// a select per lane in that loop cost the sweeps 2.5% of their instructions without a lead,
/// and two bodies of the whole step chosen by the test cost 10%.
#[inline(always)]
fn pull_references<const K: usize>(ramp: &Ramp, reference: &mut [f64; K], e: [f64; K]) {
    if ramp.leads() {
        for j in 0..K {
            reference[j] = Lead.pulled(ramp, reference[j], e[j]);
        }
    }
}

/// Refuses `c` unless it has `n` columns.
#[inline(always)]
fn columns<const K: usize>(n: usize, c: &[[f64; K]]) -> Result<(), LaneError> {
    if c.len() != n {
        return Err(LaneError::Columns {
            expected: n,
            got: c.len(),
        });
    }
    Ok(())
}

/// The checks every lanes' step makes first: `theta` has `n` columns and every measurement is
/// finite.
#[inline(always)]
fn check<const K: usize>(n: usize, y: &[f64; K], theta: &[[f64; K]]) -> Result<(), LaneError> {
    columns(n, theta)?;
    if any_not_finite(y) {
        let lane = y.iter().position(|v| !v.is_finite()).unwrap_or(0);
        return Err(LaneError::NonFinite { lane });
    }
    Ok(())
}

/// `K` periodic-switching controllers (ch. 3) of one configuration, stepped together: the
/// thesis' law (eq. 3.2) or Salamah and Özgüner's (Remark 2), with either gain (a constant, or
/// eq. 3.11's, which is a constant too).
#[derive(Clone, Debug)]
pub struct SwitchingLanes<const K: usize> {
    clock: CyclicClock,
    ramp: Ramp,
    sense: f64,
    lambda: f64,
    inv_eps: f64,
    epsilon: f64,
    rho: f64,
    started: bool,
    reference: [f64; K],
    integral: [f64; K],
    last_sigma: [f64; K],
    last_sign: [f64; K],
}

impl<const K: usize> SwitchingLanes<K> {
    /// `K` controllers of `config`, before their first step. Refused: every configuration
    /// [`SwitchingEsc::new`] refuses, and `K = 0`.
    pub fn new(config: SwitchingConfig) -> Result<Self, ConfigError> {
        let single = SwitchingEsc::new(config)?;
        let (clock, ramp, sense) = shared_clock::<K>(
            config.inputs,
            config.dt_s,
            config.period_s,
            (config.ramp, config.ramp_start, config.ramp_limit),
            config.goal,
            config.ramp_lead,
        )?;
        let (lambda, inv_eps) = single.law_constants();
        Ok(Self {
            clock,
            ramp,
            sense,
            lambda,
            inv_eps,
            epsilon: config.epsilon,
            rho: single.rho(),
            started: false,
            reference: [0.0; K],
            integral: [0.0; K],
            last_sigma: [0.0; K],
            last_sign: [0.0; K],
        })
    }

    /// The number of inputs `n` of every lane.
    #[must_use]
    pub fn inputs(&self) -> usize {
        self.clock.n()
    }

    /// One step of every lane, as [`MonitoringLanes::step`] makes it, moving each lane's active
    /// input as [`SwitchingEsc`]'s step moves it.
    ///
    /// # Errors
    /// [`LaneError::NonFinite`] when a measurement is not finite, [`LaneError::BandSkipped`]
    /// when a lane's sliding variable would jump a whole band, [`LaneError::Columns`] when
    /// `theta` does not have `n` columns; nothing changes then.
    #[inline(always)]
    pub fn step(&mut self, y: &[f64; K], theta: &mut [[f64; K]]) -> Result<LaneStep<K>, LaneError> {
        check(self.clock.n(), y, theta)?;
        let first = !self.started;
        let y = <[f64; K]>::splat(self.sense).mul(*y);
        let r = if first {
            core::array::from_fn(|j| self.ramp.first_value(y[j]))
        } else {
            self.reference
        };
        let e = y.sub(r);
        let dt = self.clock.dt();
        let (sigma, integral, sign) =
            periodic_switch(e, self.integral, self.lambda, dt, self.inv_eps);
        if !first {
            let jump = sigma.sub(self.last_sigma).abs();
            let skipped = jump.ge(Lane::splat(self.epsilon));
            if skipped.iter().fold(false, |any, &s| any | s) {
                let lane = skipped.iter().position(|&s| s).unwrap_or(0);
                return Err(LaneError::BandSkipped { lane });
            }
        }
        let t_s = self.clock.t();
        let (direction, direction_changed) = self.clock.direction();
        let u = <[f64; K]>::splat(self.rho).mul(sign);
        let column = &mut theta[direction];
        for j in 0..K {
            column[j] += dt * u[j];
            self.reference[j] = self.ramp.next_value(r[j]);
        }
        pull_references(&self.ramp, &mut self.reference, e);
        let switched = core::array::from_fn(|j| !first && sign[j] != self.last_sign[j]);
        self.integral = integral;
        self.last_sigma = sigma;
        self.last_sign = sign;
        self.started = true;
        self.clock.tick();
        Ok(LaneStep {
            t_s,
            direction,
            direction_changed,
            u,
            switched,
        })
    }
}

/// Refuses `K = 0` lanes (as [`ConfigError::OutOfRange`]).
fn some_lanes<const K: usize>() -> Result<(), ConfigError> {
    if K == 0 {
        return Err(ConfigError::OutOfRange {
            name: "lanes",
            value: 0.0,
            allowed: "must be at least 1",
        });
    }
    Ok(())
}

/// The dither front of `K` lanes of one configuration, as [`DitherFront`] is a single dither
/// controller's: the clock and the dither's oscillator, shared (one phase per input for every
/// lane); per lane the high-pass state, the gradient estimate and the estimate `theta_hat`.
/// A step is [`FrontLanes::begin`], the law's own work and [`FrontLanes::finish`].
#[derive(Clone, Debug)]
struct FrontLanes<const N: usize, const K: usize> {
    /// The front end a single controller of the configuration built, never stepped: its
    /// checked parameters.
    params: DitherFront<N>,
    k: u64,
    phase: Phase<N>,
    started: bool,
    low: [f64; K],
    theta_hat: [[f64; K]; N],
    gradient: [[f64; K]; N],
}

impl<const N: usize, const K: usize> FrontLanes<N, K> {
    /// The lanes of `params` before their first step; refused for `K = 0`.
    fn new(params: DitherFront<N>) -> Result<Self, ConfigError> {
        some_lanes::<K>()?;
        Ok(Self {
            phase: params.dither().phase_at(0),
            params,
            k: 0,
            started: false,
            low: [0.0; K],
            theta_hat: [[0.0; K]; N],
            gradient: [[0.0; K]; N],
        })
    }

    #[inline(always)]
    fn inputs(&self) -> usize {
        self.params.inputs()
    }

    /// Starts a step as [`DitherFront::begin`] and [`DitherFront::demodulate_gradient`] do:
    /// at the first step `theta` becomes `theta_hat(0)` and the high-pass starts at the first
    /// measurement; every lane's `y` goes through the high-pass, and the gradient estimates take
    /// `M_i y_hp` (`demod` holds `M_i` at this step) through their low-pass. Returns the step's
    /// time and `y_hp`.
    ///
    /// # Errors
    /// When `theta` or `u` does not have `n` columns or a measurement is not finite; nothing
    /// changes then.
    #[inline(always)]
    fn begin(
        &mut self,
        y: &[f64; K],
        theta: &[[f64; K]],
        u: &[[f64; K]],
        demod: &[f64; N],
    ) -> Result<(f64, [f64; K]), LaneError> {
        let n = self.inputs();
        check(n, y, theta)?;
        columns(n, u)?;
        let y = <[f64; K]>::splat(self.params.sense()).mul(*y);
        if !self.started {
            for (th, column) in self.theta_hat.iter_mut().zip(theta) {
                *th = *column;
            }
            self.low = y;
            self.started = true;
        }
        let (highpass_pole, gradient_pole) = self.params.poles();
        let (y_hp, _) = highpass(&mut self.low, highpass_pole, y);
        for i in 0..n {
            demodulate(&mut self.gradient[i], gradient_pole, demod[i], y_hp);
        }
        Ok((crate::math::step_time(self.k, self.params.dt()), y_hp))
    }

    /// Ends the step as [`DitherFront::finish`] does with no limits: `theta_hat += dt u`, the
    /// clock and the oscillator on by one step, then `theta = theta_hat + S(t + dt)`.
    #[inline(always)]
    fn finish(&mut self, u: &[[f64; K]], theta: &mut [[f64; K]]) {
        let n = self.inputs();
        let dither = self.params.dither();
        let dt = dither.dt();
        for (th, &ui) in self.theta_hat.iter_mut().zip(u).take(n) {
            *th = euler(*th, ui, dt);
        }
        self.k = self.k.wrapping_add(1);
        dither.advance(&mut self.phase, self.k, n);
        let a = dither.amplitude();
        for i in 0..n {
            theta[i] = dithered(self.theta_hat[i], a[i], self.phase.sin[i]);
        }
    }
}

/// `K` gradient-based dither controllers ([`GradientEsc`], Fig. 1.5) of one configuration,
/// stepped together, with capacity `N` and the `n` inputs in use.
///
/// Every lane computes what the single controller computes for its run from the same source:
/// the dither front's high-pass, demodulation, Euler step and dithered input and the gradient
/// law's rate, each written over `Lane`. The lanes move every input at every step, as the
/// single controller does, with no limits.
#[derive(Clone, Debug)]
pub struct GradientLanes<const N: usize, const K: usize> {
    front: FrontLanes<N, K>,
    gain: f64,
    /// `2 / a_i`.
    demod: [f64; N],
}

impl<const N: usize, const K: usize> GradientLanes<N, K> {
    /// `K` controllers of `config` with `n` inputs in use, before their first step. Refused:
    /// every configuration [`GradientEsc::with_inputs`] refuses, and `K = 0` (as
    /// [`ConfigError::OutOfRange`]).
    pub fn new(config: GradientConfig<N>, n: usize) -> Result<Self, ConfigError> {
        let single = GradientEsc::with_inputs(config, n)?;
        Ok(Self {
            front: FrontLanes::new(*single.front())?,
            gain: config.gain,
            demod: *single.demodulation(),
        })
    }

    /// The number of inputs `n` of every lane.
    #[must_use]
    pub fn inputs(&self) -> usize {
        self.front.inputs()
    }

    /// One step of every lane: `y[j]` is lane `j`'s measurement at its input, `theta[i][j]` its
    /// input `i`, set to `theta_hat + S(t + dt)` as [`GradientEsc`]'s step sets it, and `u[i][j]`
    /// the rate of its estimate. Returns the step's time (s).
    ///
    /// # Errors
    /// [`LaneError::NonFinite`] when a measurement is not finite, [`LaneError::Columns`] when
    /// `theta` or `u` does not have `n` columns; nothing changes then.
    #[inline(always)]
    pub fn step(
        &mut self,
        y: &[f64; K],
        theta: &mut [[f64; K]],
        u: &mut [[f64; K]],
    ) -> Result<f64, LaneError> {
        let front = &mut self.front;
        let n = front.inputs();
        let mut demod = [0.0; N];
        for i in 0..n {
            demod[i] = self.demod[i] * front.phase.sin[i];
        }
        let (t_s, _) = front.begin(y, theta, u, &demod)?;
        for i in 0..n {
            u[i] = rate(self.gain, front.gradient[i]);
        }
        front.finish(u, theta);
        Ok(t_s)
    }
}

/// `K` Newton-based dither controllers ([`NewtonEsc`], Fig. 1.6, eq. 1.8) of one
/// configuration, stepped together, with capacity `N` and the `n` inputs in use.
///
/// On [`GradientLanes`]' front each lane keeps its own Hessian estimate and Riccati estimate
/// `Gamma` of its inverse (`N x N` per lane), computed by the single controller's own Hessian
/// update, Riccati step and rate, written over `Lane`. The guard acts per lane as the single
/// controller's does: a lane whose `Gamma` leaves it starts again from `initial_gamma I`
/// ([`NewtonLanes::guarded`] says which did at the last step).
#[derive(Clone, Debug)]
pub struct NewtonLanes<const N: usize, const K: usize> {
    front: FrontLanes<N, K>,
    gain: f64,
    hessian_pole: f64,
    /// `dt` times the Riccati rate.
    riccati: f64,
    gamma_limit: f64,
    /// `Gamma(0) = initial_gamma I`, where the guard sends a lane back.
    reset: [[f64; N]; N],
    hessian: [[[f64; K]; N]; N],
    gamma: [[[f64; K]; N]; N],
    /// The Riccati step's `H Gamma` and its result before the guard (scratch: every entry
    /// read is written first).
    product: [[[f64; K]; N]; N],
    next: [[[f64; K]; N]; N],
    guarded: [bool; K],
}

impl<const N: usize, const K: usize> NewtonLanes<N, K> {
    /// `K` controllers of `config` with `n` inputs in use, before their first step. Refused:
    /// every configuration [`NewtonEsc::with_inputs`] refuses, and `K = 0` (as
    /// [`ConfigError::OutOfRange`]).
    pub fn new(config: NewtonConfig<N>, n: usize) -> Result<Self, ConfigError> {
        let single = NewtonEsc::with_inputs(config, n)?;
        let reset = scaled_identity(config.initial_gamma, n);
        let gamma = reset.map(|row| row.map(|v| [v; K]));
        Ok(Self {
            front: FrontLanes::new(*single.front())?,
            gain: config.gain,
            hessian_pole: single.hessian_pole(),
            riccati: config.dt_s * config.riccati,
            gamma_limit: config.gamma_limit,
            reset,
            hessian: [[[0.0; K]; N]; N],
            gamma,
            product: [[[0.0; K]; N]; N],
            next: [[[0.0; K]; N]; N],
            guarded: [false; K],
        })
    }

    /// The number of inputs `n` of every lane.
    #[must_use]
    pub fn inputs(&self) -> usize {
        self.front.inputs()
    }

    /// Which lanes' guard acted at the last step (their single controller reported
    /// [`crate::Fault::RiccatiGuard`]).
    #[must_use]
    pub fn guarded(&self) -> [bool; K] {
        self.guarded
    }

    /// One step of every lane, as [`GradientLanes::step`] makes it, with the Newton law's rate
    /// as [`NewtonEsc`]'s step computes it. Returns the step's time (s).
    ///
    /// # Errors
    /// As [`GradientLanes::step`]; nothing changes then.
    #[inline(always)]
    pub fn step(
        &mut self,
        y: &[f64; K],
        theta: &mut [[f64; K]],
        u: &mut [[f64; K]],
    ) -> Result<f64, LaneError> {
        let n = self.front.inputs();
        let (d, demod) = demodulation(&self.front.phase.sin, self.front.params.amplitude(), n);
        let (t_s, y_hp) = self.front.begin(y, theta, u, &demod)?;
        hessian_update(
            &mut self.hessian,
            &d,
            self.front.params.amplitude(),
            self.hessian_pole,
            y_hp,
            n,
        );
        let next = &mut self.next;
        let sq = riccati_next(
            &self.gamma,
            &self.hessian,
            self.riccati,
            &mut self.product,
            next,
            n,
        );
        // The guard, per lane.
        for j in 0..K {
            self.guarded[j] = guard_acts(libm::sqrt(sq[j]), self.gamma_limit);
        }
        for ((row, next_row), reset_row) in self
            .gamma
            .iter_mut()
            .zip(next.iter())
            .zip(&self.reset)
            .take(n)
        {
            for ((g, v), &reset) in row.iter_mut().zip(next_row).zip(reset_row).take(n) {
                for j in 0..K {
                    g[j] = if self.guarded[j] { reset } else { v[j] };
                }
            }
        }
        for i in 0..n {
            u[i] = newton_rate(&self.gamma[i], &self.front.gradient, self.gain, n);
        }
        self.front.finish(u, theta);
        Ok(t_s)
    }
}

/// Dither lanes with gain zero as the estimator of a unit-vector law: their step, their front
/// and the direction the law moves each lane's estimate along (in the maximized sense), written
/// into the first `n` columns of `d`.
trait EstimatorLanes<const N: usize, const K: usize>: Clone {
    fn step(
        &mut self,
        y: &[f64; K],
        theta: &mut [[f64; K]],
        u: &mut [[f64; K]],
    ) -> Result<f64, LaneError>;
    fn front(&self) -> &FrontLanes<N, K>;
    fn direction_into(&self, d: &mut [[f64; K]; N]);
}

/// [`EstimatorLanes`] for the dither lanes type `$lanes`, whose direction `$direction` writes.
macro_rules! estimator_lanes {
    ($lanes:ident, |$self:ident, $d:ident| $direction:block) => {
        impl<const N: usize, const K: usize> EstimatorLanes<N, K> for $lanes<N, K> {
            #[inline(always)]
            fn step(
                &mut self,
                y: &[f64; K],
                theta: &mut [[f64; K]],
                u: &mut [[f64; K]],
            ) -> Result<f64, LaneError> {
                $lanes::step(self, y, theta, u)
            }
            #[inline(always)]
            fn front(&self) -> &FrontLanes<N, K> {
                &self.front
            }
            #[inline(always)]
            fn direction_into(&$self, $d: &mut [[f64; K]; N]) $direction
        }
    };
}

estimator_lanes!(GradientLanes, |self, d| {
    let (g, sense) = (&self.front.gradient, self.front.params.sense());
    for (di, gi) in d.iter_mut().zip(g).take(self.front.inputs()) {
        *di = ascent(*gi, sense);
    }
});

estimator_lanes!(NewtonLanes, |self, d| {
    // The single controller's product of `Gamma` and `G` in the user's units, each the
    // internal estimate times the sense: a sense of -1 flips the sign of both factors of every
    // product, which leaves each product, and so the sum, the same bit for bit. The lanes take
    // the internal estimates as they are.
    let n = self.front.inputs();
    for (di, row) in d.iter_mut().zip(&self.gamma).take(n) {
        *di = newton_ascent(row, &self.front.gradient, &[true; N], n);
    }
});

/// The unit-vector law's lanes on the estimator lanes `E` (gain zero): each lane's own
/// estimate, moved at the relay speed `k` along its estimator's direction by the single law's
/// `unit`, over whole lanes.
#[derive(Clone, Debug)]
struct UnitVectorLanes<E, const N: usize, const K: usize> {
    estimator: E,
    gain: f64,
    started: bool,
    theta_hat: [[f64; K]; N],
    /// What the estimator writes as its input, the dither (its own estimate stays at zero, the
    /// zero it reads at its first step), and its rates, unused; the estimator's direction and
    /// the law's rates: scratch kept between steps, whose first `n` columns a step writes
    /// before it reads them.
    dither: [[f64; K]; N],
    unused: [[f64; K]; N],
    direction: [[f64; K]; N],
    rates: [[f64; K]; N],
}

impl<E: EstimatorLanes<N, K>, const N: usize, const K: usize> UnitVectorLanes<E, N, K> {
    #[inline(always)]
    fn step(
        &mut self,
        y: &[f64; K],
        theta: &mut [[f64; K]],
        u: &mut [[f64; K]],
    ) -> Result<f64, LaneError> {
        let n = self.estimator.front().inputs();
        columns(n, theta)?;
        columns(n, u)?;
        // The estimator's own estimate stays at zero, so what it writes is the dither.
        let t_s = self
            .estimator
            .step(y, &mut self.dither[..n], &mut self.unused[..n])?;
        if !self.started {
            for (th, column) in self.theta_hat.iter_mut().zip(theta.iter()) {
                *th = *column;
            }
            self.started = true;
        }
        let dt = self.estimator.front().params.dt();
        self.estimator.direction_into(&mut self.direction);
        unit_into(&self.direction, self.gain, n, &mut self.rates);
        let rates = &self.rates;
        for i in 0..n {
            let th = euler(self.theta_hat[i], rates[i], dt);
            self.theta_hat[i] = th;
            u[i] = rates[i];
            theta[i] = th.add(self.dither[i]);
        }
        Ok(t_s)
    }
}

/// A public unit-vector lanes type on its estimator lanes.
macro_rules! unit_vector_lanes {
    ($(#[$doc:meta])* $name:ident, $single:ident, $estimator:ident, $config:ident) => {
        $(#[$doc])*
        #[derive(Clone, Debug)]
        pub struct $name<const N: usize, const K: usize>(
            UnitVectorLanes<$estimator<N, K>, N, K>,
        );

        impl<const N: usize, const K: usize> $name<N, K> {
            #[doc = concat!(
                "`K` controllers of `config` (whose `gain` is the relay speed `k`) with `n` ",
                "inputs in use, before their first step. Refused: every configuration [`",
                stringify!($single),
                "::with_inputs`] refuses, and `K = 0`."
            )]
            pub fn new(config: $config<N>, n: usize) -> Result<Self, ConfigError> {
                $single::with_inputs(config, n)?;
                Ok(Self(UnitVectorLanes {
                    estimator: $estimator::new($config { gain: 0.0, ..config }, n)?,
                    gain: config.gain,
                    started: false,
                    theta_hat: [[0.0; K]; N],
                    dither: [[0.0; K]; N],
                    unused: [[0.0; K]; N],
                    direction: [[0.0; K]; N],
                    rates: [[0.0; K]; N],
                }))
            }

            /// The number of inputs `n` of every lane.
            #[must_use]
            pub fn inputs(&self) -> usize {
                self.0.estimator.front().inputs()
            }

            #[doc = concat!(
                "One step of every lane, as the estimator's lanes make it: `theta` is set to ",
                "each lane's `theta_hat + S(t + dt)` and `u` to the rate of its estimate, as [`",
                stringify!($single),
                "`]'s step sets them. Returns the step's time (s).\n\n# Errors\n",
                "[`LaneError::NonFinite`] when a measurement is not finite, ",
                "[`LaneError::Columns`] when `theta` or `u` does not have `n` columns; nothing ",
                "changes then."
            )]
            #[inline(always)]
            pub fn step(
                &mut self,
                y: &[f64; K],
                theta: &mut [[f64; K]],
                u: &mut [[f64; K]],
            ) -> Result<f64, LaneError> {
                self.0.step(y, theta, u)
            }
        }
    };
}

unit_vector_lanes!(
    /// `K` gradient-based unit-vector controllers ([`GradientUnitVectorEsc`], arXiv
    /// 2508.08485) of one configuration, stepped together, with capacity `N` and the `n`
    /// inputs in use.
    ///
    /// As the single controller runs the gradient controller with gain zero as its estimator
    /// and moves its own estimate at the relay speed `k` along the estimated ascent, these
    /// lanes run [`GradientLanes`] with gain zero and move every lane's estimate by the single
    /// controller's own unit-vector law, written over `Lane`.
    GradientUnitVectorLanes,
    GradientUnitVectorEsc,
    GradientLanes,
    GradientConfig
);

unit_vector_lanes!(
    /// `K` Newton-based unit-vector controllers ([`NewtonUnitVectorEsc`], arXiv 2508.08485) of
    /// one configuration, stepped together, with capacity `N` and the `n` inputs in use: the
    /// Newton direction `-Gamma G_hat` of [`NewtonLanes`] with gain zero, as
    /// [`GradientUnitVectorLanes`] does with the gradient.
    NewtonUnitVectorLanes,
    NewtonUnitVectorEsc,
    NewtonLanes,
    NewtonConfig
);

/// `K` bounded-ES controllers ([`BoundedEsc`], Scheinker's law in Xopt's form) of one
/// configuration, stepped together.
///
/// The lanes share the clock and the amplitude factor `A`, which decays by the same factor
/// after every step of every lane; each lane's cost sets its own phase `k C`, so every lane
/// takes its own `cos` and `sin` per input (`libm`'s, as the single controller does, from the
/// same source: the phase and rate of `bounded_es`, written over `Lane`).
#[derive(Clone, Debug)]
pub struct BoundedEsLanes<const K: usize> {
    /// The controller the configuration built, never stepped: its checked parameters.
    params: BoundedEsc,
    k: u64,
    amplitude: f64,
}

impl<const K: usize> BoundedEsLanes<K> {
    /// `K` controllers of `config`, before their first step. Refused: every configuration
    /// [`BoundedEsc::new`] refuses, and `K = 0` (as [`ConfigError::OutOfRange`]).
    pub fn new(config: BoundedEsConfig) -> Result<Self, ConfigError> {
        some_lanes::<K>()?;
        Ok(Self {
            params: BoundedEsc::new(config)?,
            k: 0,
            amplitude: 1.0,
        })
    }

    /// The number of inputs `n` of every lane.
    #[must_use]
    pub fn inputs(&self) -> usize {
        self.params.config().inputs
    }

    /// One step of every lane: `theta[i][j] += dt u[i][j]` with the rates [`BoundedEsc`]'s step
    /// computes for lane `j`'s measurement `y[j]`. Returns the step's time (s).
    ///
    /// # Errors
    /// [`LaneError::NonFinite`] when a measurement is not finite or so large that its phase
    /// `k C` is not (which a single controller holds as non-finite), [`LaneError::Columns`]
    /// when `theta` or `u` does not have `n` columns; nothing changes then.
    #[inline(always)]
    pub fn step(
        &mut self,
        y: &[f64; K],
        theta: &mut [[f64; K]],
        u: &mut [[f64; K]],
    ) -> Result<f64, LaneError> {
        let c = *self.params.config();
        check(c.inputs, y, theta)?;
        columns(c.inputs, u)?;
        let offset = phase_offset(c.gain, self.params.sense(), *y);
        if any_not_finite(&offset) {
            let lane = offset.iter().position(|v| !v.is_finite()).unwrap_or(0);
            return Err(LaneError::NonFinite { lane });
        }
        let t_s = self.k as f64 * c.dt_s;
        let scale = self.amplitude * c.oscillation_size;
        for (i, (column, ui)) in theta.iter_mut().zip(u.iter_mut()).enumerate() {
            *ui = bounded_rate(scale, self.params.frequency(i), t_s, offset, i);
            *column = euler(*column, *ui, c.dt_s);
        }
        self.amplitude *= c.decay;
        self.k = self.k.wrapping_add(1);
        Ok(t_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Controller;

    /// The Rosenbrock-type map of ch. 2.8.
    fn h(x1: f64, x2: f64) -> f64 {
        let a = x2 - x1 * x1;
        -(x1 * x1 + a * a)
    }

    const K: usize = 4;

    /// How far a comparison of lanes with single controllers went.
    struct Compared<L> {
        /// Switchings over all lanes.
        switchings: u64,
        /// The first refusal, with the measurements refused and the lanes just before and just
        /// after it.
        refused: Option<(LaneError, [f64; K], L, L)>,
    }

    /// Steps `lanes` (through `step`) and one single controller per lane from `starts` on the
    /// map `h` for at most `steps` steps, comparing every step's time, direction, rate and
    /// switching and every input bit for bit, and `also` after each step. At a refusal the
    /// inputs must be untouched; the comparison stops there.
    fn against_single<L: Clone, C: Controller>(
        mut lanes: L,
        singles: &mut [C; K],
        starts: [[f64; 2]; K],
        steps: usize,
        step: impl Fn(&mut L, &[f64; K], &mut [[f64; K]]) -> Result<LaneStep<K>, LaneError>,
        also: impl Fn(&L, &[C; K]),
    ) -> Compared<L> {
        let mut theta = columns_of(starts);
        let mut xs = starts;
        let mut u = [0.0; 2];
        let mut switchings = 0;
        for k in 0..steps {
            let y: [f64; K] = core::array::from_fn(|j| h(theta[0][j], theta[1][j]));
            let (before, inputs) = (lanes.clone(), theta);
            let got = match step(&mut lanes, &y, &mut theta) {
                Ok(got) => got,
                Err(e) => {
                    assert_eq!(theta, inputs, "a refused step moved the inputs");
                    return Compared {
                        switchings,
                        refused: Some((e, y, before, lanes)),
                    };
                }
            };
            for j in 0..K {
                let step = singles[j].step(h(xs[j][0], xs[j][1]), &mut xs[j], &mut u);
                assert_eq!(step.fault, None, "k = {k}");
                assert_eq!(got.t_s.to_bits(), step.t_s.to_bits(), "k = {k}");
                assert_eq!(got.direction, step.direction, "k = {k}");
                assert_eq!(got.direction_changed, step.direction_changed, "k = {k}");
                assert_eq!(got.u[j].to_bits(), step.u.to_bits(), "k = {k}, lane {j}");
                assert_eq!(got.switched[j], step.switched, "k = {k}, lane {j}");
                switchings += u64::from(step.switched);
                for i in 0..2 {
                    assert_eq!(theta[i][j].to_bits(), xs[j][i].to_bits(), "k = {k}");
                }
            }
            also(&lanes, singles);
        }
        Compared {
            switchings,
            refused: None,
        }
    }

    /// The lanes' inputs of two-input `starts`, one column per input.
    fn columns_of(starts: [[f64; 2]; K]) -> [[f64; K]; 2] {
        [0, 1].map(|i| starts.map(|x| x[i]))
    }

    /// Four starts near ch. 3.4's, (-1.5, 1.5), where the switching lanes keep every band.
    const SWITCHING_STARTS: [[f64; 2]; K] = [[-1.5, 1.5], [-1.2, 1.0], [-0.8, 1.2], [-1.0, 0.5]];

    /// Starts of the ch. 2.8 map, in and out of the search's first quadrant.
    const STARTS: [[f64; 2]; K] = [[-1.5, -1.5], [-1.5, 1.5], [1.5, 1.5], [0.3, -0.7]];

    fn lanes_against_single(config: MonitoringConfig, steps: usize) -> u64 {
        let lanes = MonitoringLanes::<K>::new(config).unwrap();
        let mut singles = core::array::from_fn(|_| MonitoringEsc::new(config).unwrap());
        let c = against_single(
            lanes,
            &mut singles,
            STARTS,
            steps,
            MonitoringLanes::step,
            |_, _| {},
        );
        assert!(c.refused.is_none());
        c.switchings
    }

    #[test]
    fn every_observer_lane_is_the_single_controller_bit_for_bit() {
        let config = MonitoringObserverConfig::thesis_ch2_8(2);
        let lanes = MonitoringObserverLanes::<K>::new(config).unwrap();
        let mut singles = core::array::from_fn(|_| MonitoringObserverEsc::new(config).unwrap());
        // Two seconds: four direction changes, the observer's term grown to about rho_0; the
        // observer's state compared after every step too.
        let c = against_single(
            lanes,
            &mut singles,
            STARTS,
            20_000,
            MonitoringObserverLanes::step,
            |lanes, singles| {
                for (j, single) in singles.iter().enumerate() {
                    assert_eq!(
                        lanes.observer.norm[j].to_bits(),
                        single.observer().to_bits()
                    );
                }
            },
        );
        assert!(c.refused.is_none());
        // 230 switchings over the four lanes: the comparison covers them.
        assert!(c.switchings > 100, "{} switchings", c.switchings);
        // The observer's term is in the gain: |u| = rho_0 + c_o x_n is above rho_0 = 5.
        assert!(singles[0].observer() > 1.0, "{}", singles[0].observer());
        let bounded = MonitoringObserverConfig {
            modulation: MonitoringModulation::Bounded {
                lh: 1.0,
                gamma: 1.0,
            },
            ..config
        };
        assert!(MonitoringObserverLanes::<4>::new(bounded).is_err());
    }

    #[test]
    fn every_lane_is_the_single_controller_bit_for_bit() {
        // Two seconds of ch. 2.8: four direction changes, and 227 switchings over the four
        // lanes.
        let switchings = lanes_against_single(MonitoringConfig::thesis_ch2_8(2), 20_000);
        assert!(switchings > 100, "{switchings} switchings");
        let never = MonitoringConfig {
            restart: Restart::Never,
            ramp_start: Some(1.0),
            ramp_limit: None,
            goal: crate::Goal::Min,
            initial_sign: -1.0,
            ..MonitoringConfig::thesis_ch2_8(2)
        };
        lanes_against_single(never, 5_000);
    }

    /// The inputs of `K` lanes stepped from `starts` on the map `f` for `steps` steps by
    /// `step`.
    fn inputs_after<L>(
        mut lanes: L,
        starts: [[f64; 2]; K],
        f: fn(f64, f64) -> f64,
        steps: usize,
        step: impl Fn(&mut L, &[f64; K], &mut [[f64; K]]) -> Result<LaneStep<K>, LaneError>,
    ) -> [[f64; K]; 2] {
        let mut theta = columns_of(starts);
        for _ in 0..steps {
            let y = core::array::from_fn(|j| f(theta[0][j], theta[1][j]));
            step(&mut lanes, &y, &mut theta).unwrap();
        }
        theta
    }

    #[test]
    fn every_lane_with_per_direction_sign_memory_is_the_single_controller_bit_for_bit() {
        // Two seconds of ch. 2.8 (four direction changes), each direction keeping its own sign
        // estimate; with the monitoring function restarted at every direction and never, and
        // from the negative initial sign.
        let shared = MonitoringConfig::thesis_ch2_8(2);
        let per = MonitoringConfig {
            sign_memory: SignMemory::PerDirection,
            ..shared
        };
        let switchings = lanes_against_single(per, 20_000);
        assert!(switchings > 100, "{switchings} switchings");
        let after = |config| {
            let lanes = MonitoringLanes::<K>::new(config).unwrap();
            inputs_after(lanes, STARTS, h, 20_000, MonitoringLanes::step)
        };
        assert_ne!(after(per), after(shared), "the memory never acted");
        for (restart, initial_sign) in [(Restart::Never, 1.0), (Restart::EveryDirection, -1.0)] {
            let c = MonitoringConfig {
                restart,
                initial_sign,
                ..per
            };
            lanes_against_single(c, 20_000);
        }
    }

    #[test]
    fn every_lane_with_a_lead_is_the_single_controller_bit_for_bit() {
        // The ch. 2.8 search with the reference held within 0.01 of the output: five seconds,
        // past the optimum, where the bare ramp runs ahead of the output and the lead pulls it
        // back.
        let bare = MonitoringConfig::thesis_ch2_8(2);
        let lead = MonitoringConfig {
            ramp_lead: Some(0.01),
            ..bare
        };
        // 18 switchings over the four lanes.
        let switchings = lanes_against_single(lead, 50_000);
        assert!(switchings > 10, "{switchings} switchings");
        let after = |config| {
            let lanes = MonitoringLanes::<K>::new(config).unwrap();
            inputs_after(lanes, STARTS, h, 50_000, MonitoringLanes::step)
        };
        assert_ne!(after(lead), after(bare), "the lead never pulled");

        // The observer variant with the same lead.
        let bare = MonitoringObserverConfig::thesis_ch2_8(2);
        let lead = MonitoringObserverConfig {
            ramp_lead: Some(0.01),
            ..bare
        };
        let mut singles = core::array::from_fn(|_| MonitoringObserverEsc::new(lead).unwrap());
        let lanes = MonitoringObserverLanes::<K>::new(lead).unwrap();
        let c = against_single(
            lanes,
            &mut singles,
            STARTS,
            50_000,
            MonitoringObserverLanes::step,
            |_, _| {},
        );
        assert!(c.refused.is_none());
        let after = |config| {
            let lanes = MonitoringObserverLanes::<K>::new(config).unwrap();
            inputs_after(lanes, STARTS, h, 50_000, MonitoringObserverLanes::step)
        };
        assert_ne!(after(lead), after(bare), "the lead never pulled");
    }

    /// Lanes of `config` against single controllers for `steps` steps of the map `h` from
    /// [`SWITCHING_STARTS`] (see [`against_single`]). Returns the switchings counted,
    /// and the first refusal if a step was refused: nothing of the lanes changed then, and for
    /// a skipped band the lane's single controller reports the skip.
    fn switching_against_single(config: SwitchingConfig, steps: usize) -> (u64, Option<LaneError>) {
        let lanes = SwitchingLanes::<K>::new(config).unwrap();
        let mut singles = core::array::from_fn(|_| SwitchingEsc::new(config).unwrap());
        let c = against_single(
            lanes,
            &mut singles,
            SWITCHING_STARTS,
            steps,
            SwitchingLanes::step,
            |_, _| {},
        );
        let Some((e, y, before, after)) = c.refused else {
            return (c.switchings, None);
        };
        assert_eq!(after.last_sigma, before.last_sigma);
        assert_eq!(after.integral, before.integral);
        assert_eq!(after.clock.t(), before.clock.t());
        if let LaneError::BandSkipped { lane } = e {
            // The single controller, at the same state, reports the skip (its input plays no
            // part in it).
            let step = singles[lane].step(y[lane], &mut [0.0; 2], &mut [0.0; 2]);
            assert!(matches!(step.fault, Some(crate::Fault::BandSkipped { .. })));
        }
        (c.switchings, Some(e))
    }

    #[test]
    fn every_switching_lane_is_the_single_controller_bit_for_bit() {
        // Two seconds of ch. 3.4 (eight direction changes), the thesis' law and Salamah and
        // Özgüner's, each switching thousands of times.
        let (n, refused) = switching_against_single(SwitchingConfig::thesis_ch3_4(2), 20_000);
        assert_eq!(refused, None);
        assert!(n > 1_000, "{n} switchings");
        let so = SwitchingConfig {
            law: crate::SwitchingLaw::SalamahOzguner,
            goal: crate::Goal::Max,
            ..SwitchingConfig::thesis_ch3_4(2)
        };
        let (n, refused) = switching_against_single(so, 20_000);
        assert_eq!(refused, None);
        assert!(n > 1_000, "{n} switchings");
    }

    #[test]
    fn every_switching_lane_with_a_lead_is_the_single_controller_bit_for_bit() {
        // The ch. 3.4 configuration for five seconds, as the test above runs it, with the
        // reference held within 0.01 of the output.
        let bare = SwitchingConfig::thesis_ch3_4(2);
        let lead = SwitchingConfig {
            ramp_lead: Some(0.01),
            ..bare
        };
        let (n, refused) = switching_against_single(lead, 50_000);
        assert_eq!(refused, None);
        assert!(n > 1_000, "{n} switchings");
        let after = |config| {
            let lanes = SwitchingLanes::<K>::new(config).unwrap();
            inputs_after(lanes, SWITCHING_STARTS, h, 50_000, SwitchingLanes::step)
        };
        assert_ne!(after(lead), after(bare), "the lead never pulled");
    }

    #[test]
    fn a_skipped_band_is_refused_and_changes_nothing() {
        // A band ten times too narrow for dt: the sliding variable jumps over it.
        let narrow = SwitchingConfig {
            epsilon: 1e-6,
            ..SwitchingConfig::thesis_ch3_4(2)
        };
        let (_, refused) = switching_against_single(narrow, 20_000);
        assert!(
            matches!(refused, Some(LaneError::BandSkipped { .. })),
            "{refused:?}"
        );
        assert!(SwitchingLanes::<0>::new(SwitchingConfig::thesis_ch3_4(2)).is_err());
    }

    /// `config` in arrays of capacity 8, its first `M` entries in use.
    fn widen<const M: usize>(config: GradientConfig<M>) -> GradientConfig<8> {
        let (mut amplitude, mut frequency) = ([0.0; 8], [0.0; 8]);
        amplitude[..M].copy_from_slice(&config.amplitude);
        frequency[..M].copy_from_slice(&config.frequency);
        GradientConfig {
            dt_s: config.dt_s,
            amplitude,
            frequency,
            highpass: config.highpass,
            lowpass: config.lowpass,
            gain: config.gain,
            goal: config.goal,
            coincidence_tol: config.coincidence_tol,
        }
    }

    /// Steps dither lanes (through `step`) and single controllers of exact capacity `M` from
    /// `starts` on the map `f` for `steps` steps, comparing every step's time, every rate and
    /// every input bit for bit; returns the lanes' inputs at the end.
    fn dither_against_single<const M: usize, C: Controller>(
        mut step: impl FnMut(
            &[f64; K],
            &mut [[f64; K]],
            &mut [[f64; K]],
        ) -> Result<(f64, [bool; K]), LaneError>,
        singles: &mut [C; K],
        starts: [[f64; M]; K],
        f: impl Fn(&[f64; M]) -> f64,
        steps: usize,
    ) -> ([[f64; M]; K], u64) {
        let mut theta = [[0.0; K]; M];
        let mut rates = [[0.0; K]; M];
        let mut xs = starts;
        for j in 0..K {
            for i in 0..M {
                theta[i][j] = starts[j][i];
            }
        }
        let mut u = [0.0; M];
        let mut guards = 0;
        for k in 0..steps {
            let y: [f64; K] = core::array::from_fn(|j| f(&core::array::from_fn(|i| theta[i][j])));
            let (t, guarded) = step(&y, &mut theta, &mut rates).unwrap();
            for j in 0..K {
                let step = singles[j].step(f(&xs[j]), &mut xs[j], &mut u);
                let guard = matches!(step.fault, Some(crate::Fault::RiccatiGuard { .. }));
                assert!(step.fault.is_none() || guard, "k = {k}: {:?}", step.fault);
                assert_eq!(guarded[j], guard, "k = {k}, lane {j}");
                guards += u64::from(guard);
                assert_eq!(t.to_bits(), step.t_s.to_bits(), "k = {k}");
                for i in 0..M {
                    assert_eq!(rates[i][j].to_bits(), u[i].to_bits(), "k = {k}, lane {j}");
                    assert_eq!(theta[i][j].to_bits(), xs[j][i].to_bits(), "k = {k}");
                }
            }
        }
        (xs, guards)
    }

    /// [`dither_against_single`] for the gradient law: lanes of capacity 8 against
    /// [`GradientEsc`]s of capacity `M`.
    fn gradient_against_single<const M: usize>(
        config: GradientConfig<M>,
        starts: [[f64; M]; K],
        f: impl Fn(&[f64; M]) -> f64,
        steps: usize,
    ) -> [[f64; M]; K] {
        let mut lanes = GradientLanes::<8, K>::new(widen(config), M).unwrap();
        let mut singles: [GradientEsc<M>; K] =
            core::array::from_fn(|_| GradientEsc::new(config).unwrap());
        dither_against_single(
            |y, theta, u| Ok((lanes.step(y, theta, u)?, [false; K])),
            &mut singles,
            starts,
            f,
            steps,
        )
        .0
    }

    /// `config` in arrays of capacity 8, its first `M` entries in use.
    fn widen_newton<const M: usize>(config: NewtonConfig<M>) -> NewtonConfig<8> {
        let g = widen(GradientConfig {
            dt_s: config.dt_s,
            amplitude: config.amplitude,
            frequency: config.frequency,
            highpass: config.highpass,
            lowpass: None,
            gain: config.gain,
            goal: config.goal,
            coincidence_tol: config.coincidence_tol,
        });
        NewtonConfig {
            dt_s: config.dt_s,
            amplitude: g.amplitude,
            frequency: g.frequency,
            highpass: config.highpass,
            gradient_lowpass: config.gradient_lowpass,
            hessian_lowpass: config.hessian_lowpass,
            riccati: config.riccati,
            initial_gamma: config.initial_gamma,
            gamma_limit: config.gamma_limit,
            gain: config.gain,
            goal: config.goal,
            coincidence_tol: config.coincidence_tol,
        }
    }

    #[test]
    fn every_newton_lane_is_the_single_controller_bit_for_bit_guard_and_all() {
        // The defaults on the ch. 2.8 map for 3 s, from starts where the Hessian differs.
        let config = NewtonConfig::<2>::default();
        let run = |config: NewtonConfig<2>, steps| {
            let mut lanes = NewtonLanes::<8, K>::new(widen_newton(config), 2).unwrap();
            let mut singles: [NewtonEsc<2>; K] =
                core::array::from_fn(|_| NewtonEsc::new(config).unwrap());
            dither_against_single(
                |y, theta, u| {
                    let t = lanes.step(y, theta, u)?;
                    Ok((t, lanes.guarded()))
                },
                &mut singles,
                STARTS,
                |x| h(x[0], x[1]),
                steps,
            )
        };
        let (ends, guards) = run(config, 30_000);
        assert_eq!(guards, 0);
        // The Newton law (k = 10) has brought every lane within 0.1 of the optimum.
        for x in ends {
            assert!(x[0].hypot(x[1]) < 0.1, "{x:?}");
        }
        // A guard barely above |Gamma(0)| = 0.0071: it acts, in each lane where and when it
        // acts in the lane's single controller.
        let tight = NewtonConfig {
            gamma_limit: 0.0075,
            ..config
        };
        let (_, guards) = run(tight, 5_000);
        assert!(guards > 0, "the guard never acted");
    }

    #[test]
    fn every_newton_unit_vector_lane_is_the_single_controller_bit_for_bit() {
        // Maximizing the ch. 2.8 map and minimizing its negative: the lanes' direction takes
        // `Gamma` and `G` without the sense the single controller multiplies both by.
        let max = NewtonUnitVectorEsc::<2>::default_config();
        let min = NewtonConfig {
            goal: crate::Goal::Min,
            ..max
        };
        for (config, sign) in [(max, 1.0), (min, -1.0)] {
            let mut lanes = NewtonUnitVectorLanes::<8, K>::new(widen_newton(config), 2).unwrap();
            let mut singles: [NewtonUnitVectorEsc<2>; K] =
                core::array::from_fn(|_| NewtonUnitVectorEsc::new(config).unwrap());
            relay_against_single(|y, theta, u| lanes.step(y, theta, u), &mut singles, sign);
        }
    }

    #[test]
    fn every_bounded_es_lane_is_the_single_controller_bit_for_bit() {
        // Maximizing the ch. 2.8 map with a slow decay, for 3 s; and three inputs (a pair and a
        // lone cosine) minimizing a quadratic.
        let config = BoundedEsConfig {
            goal: crate::Goal::Max,
            decay: 0.99999,
            ..BoundedEsConfig::at_dt(2, 1e-4)
        };
        let mut lanes = BoundedEsLanes::<K>::new(config).unwrap();
        let mut singles: [BoundedEsc; K] =
            core::array::from_fn(|_| BoundedEsc::new(config).unwrap());
        let (ends, _) = dither_against_single(
            |y, theta, u| Ok((lanes.step(y, theta, u)?, [false; K])),
            &mut singles,
            STARTS,
            |x| h(x[0], x[1]),
            30_000,
        );
        // Averaged, the law climbs the map: every lane's output has risen.
        for (x, x0) in ends.iter().zip(STARTS) {
            assert!(h(x[0], x[1]) > h(x0[0], x0[1]), "{x:?} from {x0:?}");
        }
        let three = BoundedEsConfig::at_dt(3, 1e-3);
        let mut lanes = BoundedEsLanes::<K>::new(three).unwrap();
        let mut singles: [BoundedEsc; K] =
            core::array::from_fn(|_| BoundedEsc::new(three).unwrap());
        let q = |x: &[f64; 3]| (x[0] - 0.5).powi(2) + x[1] * x[1] + (x[2] + 0.5).powi(2);
        let starts = [
            [0.0; 3],
            [1.0, 1.0, 1.0],
            [-1.0, 0.5, 0.0],
            [0.3, -0.3, -1.0],
        ];
        dither_against_single(
            |y, theta, u| Ok((lanes.step(y, theta, u)?, [false; K])),
            &mut singles,
            starts,
            q,
            10_000,
        );
        // A measurement whose phase overflows is refused, as non-finite.
        let mut theta = [[0.0; K]; 3];
        let mut u = [[0.0; K]; 3];
        assert_eq!(
            lanes.step(&[0.0, f64::MAX, 0.0, 0.0], &mut theta, &mut u),
            Err(LaneError::NonFinite { lane: 1 })
        );
    }

    #[test]
    fn every_gradient_unit_vector_lane_is_the_single_controller_bit_for_bit() {
        // The defaults (speed 0.5, the gradient low-pass) on the ch. 2.8 map for 3 s, and
        // minimizing its negative.
        let max = GradientUnitVectorEsc::<2>::default_config();
        let min = GradientConfig {
            goal: crate::Goal::Min,
            ..max
        };
        for (config, sign) in [(max, 1.0), (min, -1.0)] {
            let mut lanes = GradientUnitVectorLanes::<8, K>::new(widen(config), 2).unwrap();
            let mut singles: [GradientUnitVectorEsc<2>; K] =
                core::array::from_fn(|_| GradientUnitVectorEsc::new(config).unwrap());
            relay_against_single(|y, theta, u| lanes.step(y, theta, u), &mut singles, sign);
        }
    }

    /// [`dither_against_single`] for a unit-vector law (relay speed 0.5) on `sign` times the
    /// ch. 2.8 map for 3 s from [`STARTS`]: every lane's input ends at least 0.5 nearer the
    /// optimum at the origin than it started, or within 0.2 of it.
    fn relay_against_single<C: Controller>(
        mut step: impl FnMut(&[f64; K], &mut [[f64; K]], &mut [[f64; K]]) -> Result<f64, LaneError>,
        singles: &mut [C; K],
        sign: f64,
    ) {
        let (ends, _) = dither_against_single(
            |y, theta, u| Ok((step(y, theta, u)?, [false; K])),
            singles,
            STARTS,
            |x| sign * h(x[0], x[1]),
            30_000,
        );
        for (x, x0) in ends.iter().zip(STARTS) {
            let r = |p: &[f64; 2]| (p[0] * p[0] + p[1] * p[1]).sqrt();
            assert!(r(x) < r(&x0) - 0.5 || r(x) < 0.2, "{x:?} from {x0:?}");
        }
    }

    #[test]
    fn every_gradient_lane_is_the_single_controller_bit_for_bit() {
        // The ch. 2.8 map for 3 s (2.9 resyncs of the oscillator), with the gradient's
        // low-pass and without, maximizing as the thesis does and minimizing its negative.
        let with = GradientConfig::<2>::default();
        let without = GradientConfig {
            lowpass: None,
            ..with
        };
        for config in [with, without] {
            gradient_against_single(config, STARTS, |x| h(x[0], x[1]), 30_000);
        }
        let min = GradientConfig {
            goal: crate::Goal::Min,
            ..with
        };
        gradient_against_single(min, STARTS, |x| -h(x[0], x[1]), 30_000);
        // Three inputs on a quadratic with its maximum at (1, -1, 0.5): each lane ends within
        // 0.1 of it (2 s at k = 2).
        let three = GradientConfig {
            gain: 2.0,
            ..GradientConfig::<3>::default()
        };
        let q =
            |x: &[f64; 3]| -((x[0] - 1.0).powi(2) + (x[1] + 1.0).powi(2) + (x[2] - 0.5).powi(2));
        let starts = [
            [0.0; 3],
            [0.5, 0.0, 0.0],
            [1.5, -1.5, 0.0],
            [0.8, -0.5, 1.0],
        ];
        let ends = gradient_against_single(three, starts, q, 20_000);
        for x in ends {
            assert!(-q(&x) < 0.01, "{x:?}");
        }
    }

    #[test]
    fn a_gradient_step_without_a_column_per_input_or_a_finite_measurement_is_refused() {
        let mut lanes = GradientLanes::<2, 2>::new(GradientConfig::default(), 2).unwrap();
        let (mut theta, mut u) = ([[1.0, 2.0], [3.0, 4.0]], [[0.0; 2]; 2]);
        assert_eq!(
            lanes.step(&[0.5, f64::INFINITY], &mut theta, &mut u),
            Err(LaneError::NonFinite { lane: 1 })
        );
        assert_eq!(
            lanes.step(&[0.5, 0.5], &mut theta, &mut u[..1]),
            Err(LaneError::Columns {
                expected: 2,
                got: 1
            })
        );
        assert_eq!(theta, [[1.0, 2.0], [3.0, 4.0]]);
        assert!(!lanes.front.started);
        assert!(GradientLanes::<2, 0>::new(GradientConfig::default(), 2).is_err());
        assert!(GradientLanes::<2, 2>::new(GradientConfig::default(), 3).is_err());
        let mut relay =
            GradientUnitVectorLanes::<2, 2>::new(GradientUnitVectorEsc::<2>::default_config(), 2)
                .unwrap();
        assert_eq!(
            relay.step(&[f64::NAN, 0.5], &mut theta, &mut u),
            Err(LaneError::NonFinite { lane: 0 })
        );
        assert_eq!(theta, [[1.0, 2.0], [3.0, 4.0]]);
        assert!(!relay.0.started);
    }

    #[test]
    fn any_not_finite_finds_nan_and_infinities() {
        assert!(!any_not_finite(&[
            0.0,
            -0.0,
            1.0,
            f64::MAX,
            f64::MIN_POSITIVE
        ]));
        assert!(!any_not_finite(&[]));
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert!(any_not_finite(&[1.0, bad, 2.0]), "{bad}");
        }
    }

    #[test]
    fn a_non_finite_measurement_is_refused_and_changes_nothing() {
        let mut lanes = MonitoringLanes::<2>::new(MonitoringConfig::thesis_ch2_8(2)).unwrap();
        let mut theta = [[1.0, 2.0], [3.0, 4.0]];
        let before = lanes.clone();
        assert_eq!(
            lanes.step(&[0.5, f64::NAN], &mut theta),
            Err(LaneError::NonFinite { lane: 1 })
        );
        assert_eq!(theta, [[1.0, 2.0], [3.0, 4.0]]);
        assert_eq!(lanes.clock.t(), before.clock.t());
        assert!(!lanes.started);
        // Too few columns: refused too.
        assert_eq!(
            lanes.step(&[0.5, 0.5], &mut theta[..1]),
            Err(LaneError::Columns {
                expected: 2,
                got: 1
            })
        );
    }

    #[test]
    fn what_the_lanes_do_not_cover_is_refused() {
        let bounded = MonitoringConfig {
            modulation: MonitoringModulation::Bounded {
                lh: 1.0,
                gamma: 1.0,
            },
            ..MonitoringConfig::thesis_ch2_8(2)
        };
        assert!(MonitoringLanes::<4>::new(bounded).is_err());
        // Per-direction sign memory over more inputs than its bitmask holds, as the single
        // controller refuses it.
        let per = MonitoringConfig {
            sign_memory: SignMemory::PerDirection,
            ..MonitoringConfig::thesis_ch2_8(crate::MAX_PER_DIRECTION_INPUTS + 1)
        };
        assert!(matches!(
            MonitoringLanes::<4>::new(per),
            Err(ConfigError::TooManyInputs {
                name: "sign_memory",
                ..
            })
        ));
        assert!(MonitoringLanes::<0>::new(MonitoringConfig::thesis_ch2_8(2)).is_err());
        let bad = MonitoringConfig {
            mu: -1.0,
            ..MonitoringConfig::thesis_ch2_8(2)
        };
        assert!(MonitoringLanes::<4>::new(bad).is_err());
    }
}
