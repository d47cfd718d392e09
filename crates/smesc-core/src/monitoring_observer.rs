//! Monitoring-function ESC with a norm state observer in the modulation (N. O. Aminde,
//! T. R. Oliveira, L. Hsu, "Global output-feedback extremum seeking control with source seeking
//! experiments", arXiv 2405.15879, 2024), with the thesis' cyclic search for `n > 1` inputs and
//! the time scaling of ch. 4 for arbitrary relative degree.
//!
//! The ch. 2 controller assumes the output answers the input at once: `e' = dh/dx_i u_i - p`.
//! Behind a dynamic plant `x' = A x + B v`, `z = C x`, `y = h(z)`, the output's rate also carries
//! the unmeasured state, `y' = dh/dz C (A x + B v)`, so the gain must dominate a term that grows
//! with `|x|`. Without measuring `x`, a first-order filter driven by the control's magnitude,
//! the norm observer `x_n' = -lambda_o x_n + |u|`, bounds it (up to constants and a decaying
//! term: for a Hurwitz `A` with decay rate above `lambda_o`, `|x(t)| <= c1 x_n(t) + c2 e^{-lambda_o
//! t}`), and the modulation adds it: `rho = rho_0 + c_o x_n` with `rho_0` the thesis' constant or
//! bounded modulation (eqs 2.15, 2.17).
//!
//! Because `|u| = rho` along the active direction, the observer and the gain form a loop,
//! `x_n' = (c_o - lambda_o) x_n + rho_0`, which is stable only for `c_o < lambda_o`: the
//! constructor refuses the rest. At a constant `rho_0` the loop settles at `x_n = rho_0 /
//! (lambda_o - c_o)`, `rho = rho_0 lambda_o / (lambda_o - c_o)`; the observer raises the gain while
//! the search moves and lets it relax as `rho_0` falls (with the bounded modulation, as `|e|`
//! falls).
//!
//! Reaching the global extremum past local ones (the paper's tuning rules, as this
//! implementation understands them from the same authors' monitoring-function analysis): around
//! a directional extremum the input oscillates with an amplitude that grows with `mu rho /
//! (lambda |e|)` (the thesis' ch. 2.7 residual, see `docs/algorithms.md`), so a `mu` and `rho`
//! large enough, and a reference that is not saturated below the global value, make the
//! oscillation around a local extremum wider than its basin and the output then follows the ramp
//! past it. `docs/methods.md` has the measured numbers on the multimodal quartic.

use crate::error::{finite, positive, ConfigError};
use crate::lane::Lane;
use crate::limits::{Free, Limits};
use crate::monitoring::{GainHook, MonitoringLaw, MonitoringModulation, SearchGains};
use crate::schedule::{Goal, PeriodRule, Tracker};
use crate::state::{Fnv, Kind, Reader, StateError, Writer, FRAME_WORDS};
use crate::{Controller, Step};

/// Parameters of [`MonitoringObserverEsc`]; every field is checked by
/// [`MonitoringObserverEsc::new`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MonitoringObserverConfig {
    /// Number of inputs `n` (>= 1).
    pub inputs: usize,
    /// Sample time `dt` (s, > 0).
    pub dt_s: f64,
    /// Cyclic search period `Ts` (s, > 0); each direction is searched for `Ts / n` (with
    /// `n = 1`, the paper's SISO case, it only restarts the monitoring function every `Ts`).
    pub period_s: f64,
    /// Ramp slope `p` (> 0).
    pub ramp: f64,
    /// Start of the ramp; `None` starts it at the first measurement.
    pub ramp_start: Option<f64>,
    /// Saturation of the ramp; `None` leaves it unbounded.
    pub ramp_limit: Option<f64>,
    /// Lead `delta` (> `ramp * dt`, units of `y`) that holds the reference near the output, for
    /// an extremum that moves: `r' = p - (p / delta) (r - y - delta)_+` (mirrored when
    /// minimizing); `None`, the thesis' ramp, lets it run on past the extremum.
    pub ramp_lead: Option<f64>,
    /// `lambda` (> 0): the decay rate of the monitoring function.
    pub lambda: f64,
    /// `mu` (> 0): the jump of the monitoring function at each switching.
    pub mu: f64,
    /// `rho_0`, the modulation without the observer term.
    pub modulation: MonitoringModulation,
    /// `lambda_o` (> 0, 1/s): the pole of the norm observer `x_n' = -lambda_o x_n + |u|`.
    pub observer_pole: f64,
    /// `c_o` (>= 0, below `observer_pole`): the weight of the observer in `rho = rho_0 + c_o
    /// x_n`. Zero gives back the ch. 2 controller.
    pub observer_gain: f64,
    /// Maximize or minimize.
    pub goal: Goal,
    /// The initial estimate `U` of the control direction's sign, `+1` or `-1`.
    pub initial_sign: f64,
}

impl MonitoringObserverConfig {
    /// The thesis' ch. 2.8 parameters (`rho_0 = 5`, `p = 3`, `lambda = 1`, `Ts = 1 s`,
    /// `mu = 0.1`, reference saturated at 5, `dt = 1e-4 s`) with a norm observer of pole
    /// `lambda_o = 2` and weight `c_o = 1`, which settles at `rho = 2 rho_0` while the search
    /// moves.
    #[must_use]
    pub fn thesis_ch2_8(inputs: usize) -> Self {
        Self {
            inputs,
            dt_s: 1e-4,
            period_s: 1.0,
            ramp: 3.0,
            ramp_start: None,
            ramp_limit: Some(5.0),
            ramp_lead: None,
            lambda: 1.0,
            mu: 0.1,
            modulation: MonitoringModulation::Constant(5.0),
            observer_pole: 2.0,
            observer_gain: 1.0,
            goal: Goal::Max,
            initial_sign: 1.0,
        }
    }

    /// The `eta`-scaled configuration for plants of arbitrary relative degree (ch. 4, Remark 3,
    /// eq. 4.19, as [`MonitoringConfig::time_scaled`](crate::MonitoringConfig::time_scaled)):
    /// `p`, `lambda`, a constant `rho_0` (or the bounded modulation's `gamma`), the observer's
    /// pole and its weight multiplied by `eta` (so `x_n` keeps its size and `c_o x_n` scales
    /// with the gain), the period per `rule`; `mu`, the ramp's start and limit and `dt` kept.
    /// Nothing is checked here.
    #[must_use]
    pub fn time_scaled(&self, eta: f64, rule: PeriodRule) -> Self {
        let modulation = match self.modulation {
            MonitoringModulation::Constant(rho) => MonitoringModulation::Constant(rho * eta),
            MonitoringModulation::Bounded { lh, gamma } => MonitoringModulation::Bounded {
                lh,
                gamma: gamma * eta,
            },
        };
        Self {
            ramp: self.ramp * eta,
            lambda: self.lambda * eta,
            modulation,
            observer_pole: self.observer_pole * eta,
            observer_gain: self.observer_gain * eta,
            period_s: rule.apply(self.period_s, eta),
            ..*self
        }
    }

    fn fingerprint(&self) -> u64 {
        let mut h = Fnv::new();
        SearchGains::from(self).fingerprint(&mut h);
        h.f64(self.observer_pole)
            .f64(self.observer_gain)
            .f64(self.initial_sign);
        h.finish()
    }
}

crate::monitoring::search_gains_from!(MonitoringObserverConfig);

/// The monitoring-function controller with a norm observer in its gain. Each step, with
/// `e = y - r`:
///
/// 1. at a new search direction, restart the monitoring function, `w = |e|` (eq. 2.20 with
///    `t_{1,i} = tau_i`); the sign estimate `U` is shared by every direction;
/// 2. `phi = w + mu`; if `|e| >= phi`, flip `U` and set `w = |e|` (eq. 2.21), so `|e| <= phi`
///    after every step (eq. 2.23);
/// 3. `rho = rho_0 + c_o x_n`, with `rho_0` constant or `(p + lambda |e|) / L_h + gamma`;
/// 4. `u_i = -rho U sgn(e)` along the active direction (eq. 2.16), `theta_i += dt u_i`;
/// 5. the observer, discretized exactly for `|u|` held over the step:
///    `x_n <- exp(-lambda_o dt) x_n + (1 - exp(-lambda_o dt)) |u| / lambda_o`;
/// 6. `w *= exp(-lambda dt)`, `r += p dt` up to the saturation.
///
/// The [`Step`] report is the monitoring controller's (`signal = phi`, `sign = U`,
/// `rho` the gain with the observer term); [`MonitoringObserverEsc::observer`] reads `x_n`. A
/// non-finite `y` holds `theta`, `U`, `phi` and `x_n`. Limits act as for the ch. 2 controller,
/// and the observer is driven by the rate actually applied.
#[derive(Clone, Debug)]
pub struct MonitoringObserverEsc {
    config: MonitoringObserverConfig,
    law: MonitoringLaw,
    observer: NormObserver,
}

/// The observer's hook into the monitoring law: its term in the gain, driven by the applied
/// rate.
#[derive(Clone, Debug)]
struct NormObserver {
    /// `exp(-observer_pole dt)`.
    decay: f64,
    pole: f64,
    gain: f64,
    /// `x_n`.
    norm: f64,
}

impl GainHook for NormObserver {
    #[inline(always)]
    fn new_direction(&mut self, _: &mut MonitoringLaw, _: usize) -> bool {
        true
    }

    #[inline(always)]
    fn gain(&self, rho: f64) -> f64 {
        observed_gain(rho, self.gain, self.norm)
    }

    #[inline(always)]
    fn applied(&mut self, u: f64) {
        self.norm = observe(self.norm, self.decay, u, self.pole);
    }
}

/// The gain with the observer's term, `rho + c_o x_n` (step 3), over any [`Lane`]: the one
/// source for [`MonitoringObserverEsc`] and its lanes
/// ([`MonitoringObserverLanes`](crate::MonitoringObserverLanes)).
#[inline(always)]
pub(crate) fn observed_gain<L: Lane>(rho: L, gain: f64, norm: L) -> L {
    rho.add(L::splat(gain).mul(norm))
}

/// The observer after a step at the rate `u` (step 5): `p x_n + (1 - p) |u| / lambda_o`, with
/// `p = exp(-lambda_o dt)`, over any [`Lane`].
#[inline(always)]
pub(crate) fn observe<L: Lane>(norm: L, decay: f64, u: L, pole: f64) -> L {
    let fresh = L::splat(1.0 - decay).mul(u.abs()).div(L::splat(pole));
    L::splat(decay).mul(norm).add(fresh)
}

impl MonitoringObserverEsc {
    /// Builds the controller, refusing any parameter outside its range, and an observer whose
    /// loop with the gain would diverge (`observer_gain >= observer_pole`).
    pub fn new(config: MonitoringObserverConfig) -> Result<Self, ConfigError> {
        let law = MonitoringLaw::new(SearchGains::from(&config))?;
        positive("observer_pole", config.observer_pole)?;
        if !(finite("observer_gain", config.observer_gain)? >= 0.0
            && config.observer_gain < config.observer_pole)
        {
            return Err(ConfigError::OutOfRange {
                name: "observer_gain",
                value: config.observer_gain,
                allowed: "must lie in [0, observer_pole): with |u| = rho the observer and the \
                          gain form the loop x_n' = (observer_gain - observer_pole) x_n + rho_0",
            });
        }
        Ok(Self {
            law,
            observer: NormObserver {
                decay: libm::exp(-config.observer_pole * config.dt_s),
                pole: config.observer_pole,
                gain: config.observer_gain,
                norm: 0.0,
            },
            config,
        })
    }

    /// The parameters this controller was built with.
    #[must_use]
    pub fn config(&self) -> &MonitoringObserverConfig {
        &self.config
    }

    /// The observer's `exp(-lambda_o dt)`, `lambda_o` and `c_o`, for its lanes.
    pub(crate) fn observer_constants(&self) -> (f64, f64, f64) {
        let o = &self.observer;
        (o.decay, o.pole, o.gain)
    }

    /// The norm observer's state `x_n`.
    #[must_use]
    pub fn observer(&self) -> f64 {
        self.observer.norm
    }

    /// Words of a snapshot ([`Controller::save_state`]): the frame, the clock and the
    /// reference, then `U`, the monitoring anchor `w` and the observer `x_n`.
    pub const STATE_LEN: usize = FRAME_WORDS + Tracker::STATE_WORDS + 3;
}

impl Controller for MonitoringObserverEsc {
    fn inputs(&self) -> usize {
        self.law.track.n()
    }

    fn dt_s(&self) -> f64 {
        self.law.track.dt()
    }

    #[inline(always)]
    fn step(&mut self, y: f64, theta: &mut [f64], u: &mut [f64]) -> Step {
        self.law.advance(y, theta, u, Free, &mut self.observer)
    }

    #[inline(always)]
    fn step_limited(
        &mut self,
        y: f64,
        theta: &mut [f64],
        u: &mut [f64],
        limits: &Limits<'_>,
    ) -> Step {
        if limits.inputs() != self.law.track.n() {
            return self.law.track.refused_limits();
        }
        self.law.advance(y, theta, u, limits, &mut self.observer)
    }

    fn reset(&mut self) {
        self.law.reset(self.config.initial_sign);
        self.observer.norm = 0.0;
    }

    fn state_len(&self) -> usize {
        Self::STATE_LEN
    }

    fn save_state(&self, out: &mut [u64]) -> Result<usize, StateError> {
        let mut w = Writer::begin(
            out,
            Self::STATE_LEN,
            Kind::MonitoringObserver,
            self.law.track.n(),
            self.config.fingerprint(),
        )?;
        self.law.track.save(&mut w);
        w.f64(self.law.sign);
        w.f64(self.law.anchor);
        w.f64(self.observer.norm);
        Ok(w.finish())
    }

    fn restore_state(&mut self, words: &[u64]) -> Result<(), StateError> {
        let mut r = Reader::begin(
            words,
            Self::STATE_LEN,
            Kind::MonitoringObserver,
            self.law.track.n(),
            self.config.fingerprint(),
        )?;
        let mut next = self.clone();
        next.law.track.restore(&mut r)?;
        next.law.sign = r.sign("sign", false)?;
        next.law.anchor = r.f64();
        let at = r.position();
        next.observer.norm = r.f64();
        if !(next.observer.norm.is_finite() && next.observer.norm >= 0.0) {
            return Err(StateError::InvalidField {
                name: "observer",
                index: at,
            });
        }
        *self = next;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{MonitoringConfig, MonitoringEsc};

    /// The fingerprints a snapshot carries, as recorded before the two controllers built their
    /// law from one shared part of their configurations.
    #[test]
    fn fingerprints_are_those_recorded() {
        let lead = |c: MonitoringConfig| MonitoringConfig {
            ramp_lead: Some(0.5),
            ..c
        };
        let monitoring = [
            MonitoringConfig::thesis_ch2_8(2),
            lead(MonitoringConfig::thesis_ch2_8(3)),
            MonitoringConfig {
                modulation: MonitoringModulation::Bounded {
                    lh: 0.5,
                    gamma: 1.0,
                },
                goal: Goal::Min,
                initial_sign: -1.0,
                ..MonitoringConfig::thesis_ch2_8(2)
            },
        ];
        let observer = [
            MonitoringObserverConfig::thesis_ch2_8(2),
            MonitoringObserverConfig {
                ramp_lead: Some(0.5),
                modulation: MonitoringModulation::Bounded {
                    lh: 0.5,
                    gamma: 1.0,
                },
                goal: Goal::Min,
                ..MonitoringObserverConfig::thesis_ch2_8(3)
            },
        ];
        let got: [u64; 5] = [
            MonitoringEsc::new(monitoring[0])
                .unwrap()
                .fingerprint_for_tests(),
            MonitoringEsc::new(monitoring[1])
                .unwrap()
                .fingerprint_for_tests(),
            MonitoringEsc::new(monitoring[2])
                .unwrap()
                .fingerprint_for_tests(),
            observer[0].fingerprint(),
            observer[1].fingerprint(),
        ];
        let want = [
            0xda67_4332_e255_f548,
            0xfa2d_2e39_c6f1_a482,
            0x0228_3d2f_58fc_5d40,
            0x4398_c7ff_5bc4_b5b5,
            0x4ce7_ef57_3172_5577,
        ];
        assert_eq!(got, want, "{got:#018x?}");
    }

    /// The checks run in the order they did: the search, `lambda`, `mu`, the modulation,
    /// `initial_sign`, then the lead, then each controller's own keys.
    #[test]
    fn the_first_bad_key_is_the_one_named() {
        let bad = MonitoringObserverConfig {
            lambda: -1.0,
            ramp_lead: Some(0.0),
            observer_pole: -1.0,
            ..MonitoringObserverConfig::thesis_ch2_8(2)
        };
        let name = |e: ConfigError| match e {
            ConfigError::NotPositive { name, .. }
            | ConfigError::OutOfRange { name, .. }
            | ConfigError::NotFinite { name } => name,
            other => panic!("{other:?}"),
        };
        let err = |c| name(MonitoringObserverEsc::new(c).unwrap_err());
        assert_eq!(err(bad), "lambda");
        assert_eq!(
            err(MonitoringObserverConfig { lambda: 1.0, ..bad }),
            "ramp_lead"
        );
        assert_eq!(
            err(MonitoringObserverConfig {
                lambda: 1.0,
                ramp_lead: None,
                ..bad
            }),
            "observer_pole"
        );
        let bad = MonitoringConfig {
            initial_sign: 0.5,
            ramp_lead: Some(0.0),
            ..MonitoringConfig::thesis_ch2_8(2)
        };
        let err = |c| name(MonitoringEsc::new(c).unwrap_err());
        assert_eq!(err(bad), "initial_sign");
        assert_eq!(
            err(MonitoringConfig {
                initial_sign: 1.0,
                ..bad
            }),
            "ramp_lead"
        );
    }
}
