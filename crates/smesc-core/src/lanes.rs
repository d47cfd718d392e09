//! `K` runs of one monitoring-function controller ([`MonitoringLanes`], with the norm observer
//! [`MonitoringObserverLanes`]) or one periodic-switching controller ([`SwitchingLanes`]) in
//! lockstep, in structure-of-arrays form.
//!
//! The runs of a sweep share their configuration and start together, so they share the clock,
//! the search direction and the ramp's slope; what differs per run (the sign estimate, the
//! monitoring anchor `w`, the reference `r`, the input) is an array of `K`. One step of all `K`
//! runs is then a loop over the lanes without a branch that differs between them, which the
//! compiler turns into vector instructions, and `K` independent chains hide one chain's latency.
//!
//! Every lane computes what [`MonitoringEsc`] ([`MonitoringObserverEsc`], [`SwitchingEsc`])
//! computes for its run alone, from the same source: each law is one function generic over the
//! number type, `f64` in the single controller and `[f64; K]` here, so the lanes give bit for
//! bit the same input, rate and switching. The lanes handle the common case only: finite
//! measurements, no limits, the bare ramp; for the monitoring function a constant gain and one
//! shared sign estimate. A step the lanes do not cover (a non-finite measurement in any lane, a
//! periodic switching function that skips a band) is refused and changes nothing, so the
//! caller can hand the runs to single controllers from their start.

use crate::error::ConfigError;
use crate::lane::Lane;
use crate::monitoring::{
    monitor, sliding_law, MonitoringConfig, MonitoringModulation, Restart, SearchGains, SignMemory,
};
use crate::monitoring_observer::{observe, observed_gain};
use crate::schedule::{CyclicClock, Ramp, Tracker};
use crate::switching::periodic_switch;
use crate::{
    MonitoringEsc, MonitoringObserverConfig, MonitoringObserverEsc, SwitchingConfig, SwitchingEsc,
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
    /// [`MonitoringEsc::new`] refuses, the bounded modulation and per-direction sign memory
    /// (as [`ConfigError::OutOfRange`]), and `K = 0`.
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
        if sign_memory != SignMemory::Shared {
            return Err(ConfigError::OutOfRange {
                name: "sign_memory",
                value: f64::NAN,
                allowed: "lanes share one sign estimate per run only",
            });
        }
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
        let restart_anchor = self.restart_every_direction || self.clock.first_step();
        let (direction, direction_changed) = self.clock.direction();
        let restart = direction_changed && restart_anchor;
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
    /// bounded modulation, a lead, `K = 0`).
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

/// The clock, the ramp and the sense the `K` lanes share: refused for a lead (`ramp_lead`,
/// which the lanes do not take, as [`ConfigError::OutOfRange`]) and for `K = 0`.
fn shared_clock<const K: usize>(
    inputs: usize,
    dt_s: f64,
    period_s: f64,
    ramp: (f64, Option<f64>, Option<f64>),
    goal: crate::Goal,
    lead: Option<f64>,
) -> Result<(CyclicClock, Ramp, f64), ConfigError> {
    if let Some(lead) = lead {
        return Err(ConfigError::OutOfRange {
            name: "ramp_lead",
            value: lead,
            allowed: "lanes take the bare ramp only (ramp_lead unset)",
        });
    }
    if K == 0 {
        return Err(ConfigError::NoInputs);
    }
    Ok(Tracker::new(inputs, dt_s, period_s, ramp, goal)?.into_parts())
}

/// The checks every lanes' step makes first: `theta` has `n` columns and every measurement is
/// finite.
#[inline(always)]
fn check<const K: usize>(n: usize, y: &[f64; K], theta: &[[f64; K]]) -> Result<(), LaneError> {
    if theta.len() != n {
        return Err(LaneError::Columns {
            expected: n,
            got: theta.len(),
        });
    }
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
    /// [`SwitchingEsc::new`] refuses, a lead (`ramp_lead`, as [`ConfigError::OutOfRange`]), and
    /// `K = 0`.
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
        let mut theta = [[0.0; K]; 2];
        let mut xs = starts;
        for j in 0..K {
            theta[0][j] = starts[j][0];
            theta[1][j] = starts[j][1];
        }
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

    /// Lanes of `config` against single controllers for `steps` steps of the ch. 3 map from
    /// four starts near the thesis' (see [`against_single`]). Returns the switchings counted,
    /// and the first refusal if a step was refused: nothing of the lanes changed then, and for
    /// a skipped band the lane's single controller reports the skip.
    fn switching_against_single(config: SwitchingConfig, steps: usize) -> (u64, Option<LaneError>) {
        let starts = [[-1.5, 1.5], [-1.2, 1.0], [-0.8, 1.2], [-1.0, 0.5]];
        let lanes = SwitchingLanes::<K>::new(config).unwrap();
        let mut singles = core::array::from_fn(|_| SwitchingEsc::new(config).unwrap());
        let c = against_single(
            lanes,
            &mut singles,
            starts,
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
        let lead = SwitchingConfig {
            ramp_lead: Some(0.1),
            ..SwitchingConfig::thesis_ch3_4(2)
        };
        assert!(SwitchingLanes::<4>::new(lead).is_err());
        assert!(SwitchingLanes::<0>::new(SwitchingConfig::thesis_ch3_4(2)).is_err());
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
        let per = MonitoringConfig {
            sign_memory: SignMemory::PerDirection,
            ..MonitoringConfig::thesis_ch2_8(2)
        };
        assert!(MonitoringLanes::<4>::new(per).is_err());
        assert!(MonitoringLanes::<0>::new(MonitoringConfig::thesis_ch2_8(2)).is_err());
        let bad = MonitoringConfig {
            mu: -1.0,
            ..MonitoringConfig::thesis_ch2_8(2)
        };
        assert!(MonitoringLanes::<4>::new(bad).is_err());
    }
}
