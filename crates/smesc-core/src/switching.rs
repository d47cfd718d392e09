//! Periodic-switching-function ESC with cyclic search (thesis ch. 3, eqs 3.1-3.11), and the
//! Salamah–Özgüner law it is compared against (Remark 2), which with `n = 1` is the
//! Drakunov–Özgüner law of eq. (1.7).

use crate::error::{finite, positive, ConfigError};
use crate::lane::Lane;
use crate::limits::{Free, Limiter, Limits};
use crate::math::abs;
use crate::schedule::{
    fingerprint_lead, fingerprint_schedule, Bare, Goal, Lead, PeriodRule, Pull, Tracker,
};
use crate::state::{Fnv, Kind, Reader, StateError, Writer, FRAME_WORDS};
use crate::{Controller, Fault, Step};

/// Which sliding variable the periodic switching function acts on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SwitchingLaw {
    /// The thesis' law (eq. 3.2): `sigma = e + lambda * int sgn(e) dt`, whose integral term keeps
    /// the output tracking the reference across search directions.
    Integral {
        /// `lambda` (> 0).
        lambda: f64,
    },
    /// Salamah and Özgüner's law: `sigma = e`, no integral term (Remark 2).
    SalamahOzguner,
}

/// How the periodic-switching controller sets its gain `rho`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SwitchingModulation {
    /// A constant gain.
    Constant(f64),
    /// Eq. (3.11): `rho = (p + lambda) / lh + delta` (with `lambda = 0` for the
    /// Salamah–Özgüner law).
    Bounded {
        /// `L_h`, the lower bound of `|dh/dx_i|` (> 0).
        lh: f64,
        /// `delta`, the margin (> 0).
        delta: f64,
    },
}

/// Parameters of [`SwitchingEsc`]. [`SwitchingConfig::thesis_ch3_4`] gives the thesis' example
/// values; every field is checked by [`SwitchingEsc::new`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SwitchingConfig {
    /// Number of inputs `n` (>= 1).
    pub inputs: usize,
    /// Sample time `dt` (s, > 0).
    pub dt_s: f64,
    /// Cyclic search period `Ts` (s, > 0).
    pub period_s: f64,
    /// Ramp slope `p` (> 0).
    pub ramp: f64,
    /// Start of the reference `y_m(0)`; `None` starts it at the first measurement.
    pub ramp_start: Option<f64>,
    /// Saturation of the reference; `None` leaves it unbounded.
    pub ramp_limit: Option<f64>,
    /// Lead `delta` (> `ramp * dt`, units of `y`) that holds the reference near the output, for
    /// an extremum that moves: `r' = p - (p / delta) (r - y - delta)_+` (mirrored when
    /// minimizing); `None`, the thesis' ramp, lets it run on past the extremum.
    pub ramp_lead: Option<f64>,
    /// Width `eps` of the sliding bands (> 0): manifolds lie at `sigma = k eps`.
    pub epsilon: f64,
    /// The sliding variable.
    pub law: SwitchingLaw,
    /// The gain `rho`.
    pub modulation: SwitchingModulation,
    /// Maximize or minimize.
    pub goal: Goal,
}

impl SwitchingConfig {
    /// The thesis' ch. 3.4 example with `n` inputs: `p = 0.5`, `eps = 0.02`, `Ts = 0.5 s`,
    /// `lambda = 5`, `y_m(0) = -2`, `rho = (p + lambda) / 0.6 + 0.1 = 9.27` (the thesis rounds
    /// it to 9.3, which is what this uses), `dt = 1e-4 s`. The thesis saturates the reference
    /// (Fig. 3.3) without giving the level; 0 (= y*) is used here.
    #[must_use]
    pub fn thesis_ch3_4(inputs: usize) -> Self {
        Self {
            inputs,
            dt_s: 1e-4,
            period_s: 0.5,
            ramp: 0.5,
            ramp_start: Some(-2.0),
            ramp_limit: Some(0.0),
            ramp_lead: None,
            epsilon: 0.02,
            law: SwitchingLaw::Integral { lambda: 5.0 },
            modulation: SwitchingModulation::Constant(9.3),
            goal: Goal::Max,
        }
    }

    /// The `eta`-scaled version of this configuration for dynamic maps, the counterpart of
    /// [`MonitoringConfig::time_scaled`](crate::MonitoringConfig::time_scaled) (ch. 4, Remark 3, eq. 4.19): `p`, `lambda` and a
    /// constant `rho` (or the margin `delta`, so that the bounded `rho = (p + lambda)/L_h +
    /// delta` is scaled as a whole) multiplied by `eta`, the period per `rule`; `epsilon`, the
    /// reference's start and limit, `dt` and the goal kept.
    ///
    /// Nothing is checked here; [`SwitchingEsc::new`] checks the result.
    #[must_use]
    pub fn time_scaled(&self, eta: f64, rule: PeriodRule) -> Self {
        Self {
            period_s: rule.apply(self.period_s, eta),
            ramp: self.ramp * eta,
            law: match self.law {
                SwitchingLaw::Integral { lambda } => SwitchingLaw::Integral {
                    lambda: lambda * eta,
                },
                SwitchingLaw::SalamahOzguner => SwitchingLaw::SalamahOzguner,
            },
            modulation: match self.modulation {
                SwitchingModulation::Constant(rho) => SwitchingModulation::Constant(rho * eta),
                SwitchingModulation::Bounded { lh, delta } => SwitchingModulation::Bounded {
                    lh,
                    delta: delta * eta,
                },
            },
            ..*self
        }
    }

    /// FNV-1a of every field, each `f64` by its bits: the fingerprint a snapshot carries.
    fn fingerprint(&self) -> u64 {
        let mut h = Fnv::new();
        fingerprint_schedule(
            &mut h,
            self.inputs,
            self.dt_s,
            self.period_s,
            (self.ramp, self.ramp_start, self.ramp_limit),
            self.goal,
        );
        fingerprint_lead(&mut h, self.ramp_lead);
        h.f64(self.epsilon);
        match self.law {
            SwitchingLaw::Integral { lambda } => h.word(0).f64(lambda),
            SwitchingLaw::SalamahOzguner => h.word(1),
        };
        match self.modulation {
            SwitchingModulation::Constant(rho) => h.word(0).f64(rho),
            SwitchingModulation::Bounded { lh, delta } => h.word(1).f64(lh).f64(delta),
        };
        h.finish()
    }
}

/// The periodic switching function at one sample (eqs. 3.1-3.2), over any [`Lane`]: with `e`
/// the error and `I` the integral, the sliding variable `sigma = e + lambda I`, the integral
/// after the step `I + dt sgn(e)`, and the sign `sgn(sin(pi sigma / eps))` the gain is applied
/// with. The one source of the law for a single controller ([`SwitchingEsc`]) and for the lanes
/// of a sweep ([`SwitchingLanes`]).
///
/// [`SwitchingLanes`]: crate::SwitchingLanes
#[inline(always)]
pub(crate) fn periodic_switch<L: Lane>(
    e: L,
    integral: L,
    lambda: f64,
    dt: f64,
    inv_eps: f64,
) -> (L, L, L) {
    let sigma = e.add(L::splat(lambda).mul(integral));
    let integral = integral.add(L::splat(dt).mul(e.sgn()));
    (sigma, integral, sigma.mul(L::splat(inv_eps)).sgn_sin_pi())
}

/// The periodic-switching controller (ch. 3). Each step, with `e = y - y_m`:
///
/// 1. `sigma = e + lambda I` (eq. 3.2), then `I += dt sgn(e)`;
/// 2. `u_i = rho sgn(sin(pi sigma / eps))` along the active direction (eq. 3.1);
/// 3. `y_m += p dt` up to the saturation.
///
/// It reports [`Fault::BandSkipped`] when `sigma` moves by a whole band `eps` or more in one
/// step: the sampled law can then jump over the manifold it should slide on.
#[derive(Clone, Debug)]
pub struct SwitchingEsc {
    config: SwitchingConfig,
    track: Tracker,
    lambda: f64,
    inv_eps: f64,
    rho: f64,
    integral: f64,
    last_sigma: f64,
    last_sign: f64,
}

impl SwitchingEsc {
    /// Builds the controller, refusing any parameter outside its range.
    pub fn new(config: SwitchingConfig) -> Result<Self, ConfigError> {
        let track = Tracker::new(
            config.inputs,
            config.dt_s,
            config.period_s,
            (config.ramp, config.ramp_start, config.ramp_limit),
            config.goal,
        )?
        .with_lead(config.ramp_lead)?;
        positive("epsilon", config.epsilon)?;
        let lambda = match config.law {
            SwitchingLaw::Integral { lambda } => positive("lambda", lambda)?,
            SwitchingLaw::SalamahOzguner => 0.0,
        };
        let rho = match config.modulation {
            SwitchingModulation::Constant(rho) => positive("rho", rho)?,
            SwitchingModulation::Bounded { lh, delta } => {
                positive("lh", lh)?;
                positive("delta", delta)?;
                (config.ramp + lambda) / lh + delta
            }
        };
        finite("rho", rho)?;
        Ok(Self {
            inv_eps: 1.0 / config.epsilon,
            config,
            track,
            lambda,
            rho,
            integral: 0.0,
            last_sigma: 0.0,
            last_sign: 0.0,
        })
    }

    /// The parameters this controller was built with.
    #[must_use]
    pub fn config(&self) -> &SwitchingConfig {
        &self.config
    }

    /// `lambda` (0 for the Salamah–Özgüner law) and `1 / eps`, for [`crate::SwitchingLanes`].
    pub(crate) fn law_constants(&self) -> (f64, f64) {
        (self.lambda, self.inv_eps)
    }

    /// The gain `rho` in use (constant, or from eq. 3.11).
    #[must_use]
    pub fn rho(&self) -> f64 {
        self.rho
    }

    /// One step through the limiter `lim` ([`Free`] for `step`), with or without the lead.
    #[inline(always)]
    fn advance<L: Limiter>(&mut self, y: f64, theta: &mut [f64], u: &mut [f64], lim: L) -> Step {
        if self.track.leads() {
            self.advance_with(y, theta, u, lim, Lead)
        } else {
            self.advance_with(y, theta, u, lim, Bare)
        }
    }

    /// One step, moving the active input through the limiter `lim`, the reference pulled as
    /// `pull` says.
    #[inline(always)]
    fn advance_with<L: Limiter, P: Pull>(
        &mut self,
        y: f64,
        theta: &mut [f64],
        u: &mut [f64],
        lim: L,
        pull: P,
    ) -> Step {
        let (n, theta_len) = (self.track.n(), theta.len());
        let (Some(theta), Some(u)) = (theta.get_mut(..n), u.get_mut(..n)) else {
            return self.track.refused_slices(theta_len);
        };
        let tick = self.track.begin(u);
        if !y.is_finite() {
            return self
                .track
                .held(tick, self.last_sigma, self.last_sign, self.rho);
        }
        let direction = tick.direction;
        let (e, first) = self.track.error(y);
        let (sigma, integral, sign) =
            periodic_switch(e, self.integral, self.lambda, self.track.dt(), self.inv_eps);
        self.integral = integral;
        let applied = self.track.apply(theta, u, direction, self.rho * sign, lim);

        let jump = abs(sigma - self.last_sigma);
        let fault = if !first && jump >= self.config.epsilon {
            Some(Fault::BandSkipped { jump })
        } else {
            None
        };
        let switched = !first && sign != self.last_sign;
        self.last_sigma = sigma;
        self.last_sign = sign;

        Step {
            t_s: tick.t_s,
            reference: self.track.end_after(e, pull),
            e: self.track.sense() * e,
            signal: sigma,
            direction,
            u: applied,
            sign,
            rho: self.rho,
            switched,
            direction_changed: tick.direction_changed,
            fault,
        }
    }

    /// Words of a snapshot ([`Controller::save_state`]), the same for every configuration: the
    /// frame (tag, inputs, configuration fingerprint, checksum), the clock and the reference
    /// (step count, boundary count, reference, started), and the integral `I`, the last
    /// sliding variable and the last sign.
    pub const STATE_LEN: usize = FRAME_WORDS + Tracker::STATE_WORDS + 3;
}

impl Controller for SwitchingEsc {
    fn inputs(&self) -> usize {
        self.track.n()
    }

    fn dt_s(&self) -> f64 {
        self.track.dt()
    }

    // Always inlined: the step is the hot loop of every simulation and firmware loop.
    #[inline(always)]
    fn step(&mut self, y: f64, theta: &mut [f64], u: &mut [f64]) -> Step {
        self.advance(y, theta, u, Free)
    }

    #[inline(always)]
    fn step_limited(
        &mut self,
        y: f64,
        theta: &mut [f64],
        u: &mut [f64],
        limits: &Limits<'_>,
    ) -> Step {
        if limits.inputs() != self.track.n() {
            return self.track.refused_limits();
        }
        self.advance(y, theta, u, limits)
    }

    fn state_len(&self) -> usize {
        Self::STATE_LEN
    }

    fn save_state(&self, out: &mut [u64]) -> Result<usize, StateError> {
        let mut w = Writer::begin(
            out,
            Self::STATE_LEN,
            Kind::Switching,
            self.track.n(),
            self.config.fingerprint(),
        )?;
        self.track.save(&mut w);
        w.f64(self.integral);
        w.f64(self.last_sigma);
        w.f64(self.last_sign);
        Ok(w.finish())
    }

    fn restore_state(&mut self, words: &[u64]) -> Result<(), StateError> {
        let mut r = Reader::begin(
            words,
            Self::STATE_LEN,
            Kind::Switching,
            self.track.n(),
            self.config.fingerprint(),
        )?;
        let mut next = self.clone();
        next.track.restore(&mut r)?;
        next.integral = r.f64();
        next.last_sigma = r.f64();
        next.last_sign = r.sign("last_sign", true)?;
        *self = next;
        Ok(())
    }

    fn reset(&mut self) {
        self.track.reset();
        self.integral = 0.0;
        self.last_sigma = 0.0;
        self.last_sign = 0.0;
    }
}
