//! Monitoring-function ESC with cyclic search (thesis ch. 2, eqs 2.7-2.22).

use crate::error::{finite, positive, ConfigError};
use crate::lane::Lane;
use crate::limits::{Free, Limiter, Limits};
use crate::math::abs;
use crate::schedule::{fingerprint_lead, fingerprint_schedule, Goal, Lead, PeriodRule, Tracker};
use crate::state::{Fnv, Kind, Reader, StateError, Writer, FRAME_WORDS};
use crate::{Controller, Step};

/// What happens to the monitoring function when the cyclic search changes direction.
///
/// The [`Default`] is the thesis' behaviour, [`Restart::EveryDirection`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Restart {
    /// `w = |e|` at every direction change (eq. 2.20 with `t_{1,i} = tau_i`): each direction's
    /// search starts a fresh monitoring function.
    #[default]
    EveryDirection,
    /// `phi` runs on across direction changes; only a switching (`|e| >= phi`) re-anchors it
    /// (and the first step, which starts it).
    Never,
}

/// Whether the estimate `U` of the control direction's sign is shared by every direction or
/// kept per direction.
///
/// The [`Default`] is the thesis' behaviour, [`SignMemory::Shared`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum SignMemory {
    /// One `U` for every direction: a direction starts with the sign the previous one ended on.
    #[default]
    Shared,
    /// Each direction remembers its own `U` from its previous sub-interval (all start at
    /// `initial_sign`). Kept as a bitmask in a `u64`, so at most
    /// [`MAX_PER_DIRECTION_INPUTS`] inputs.
    PerDirection,
}

/// The most inputs [`SignMemory::PerDirection`] can hold: one bit of a `u64` per direction.
pub const MAX_PER_DIRECTION_INPUTS: usize = 64;

/// How the monitoring-function controller sets its gain `rho`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MonitoringModulation {
    /// A constant gain, as in the thesis' own simulations (ch. 2.8).
    Constant(f64),
    /// Eqs (2.15) and (2.17): `rho = (p + lambda |e|) / lh + gamma`, from a lower bound `lh` of
    /// the directional derivative outside the low-controllability region (assumption A4).
    Bounded {
        /// `L_h`, the lower bound of `|dh/dx_i|` (> 0).
        lh: f64,
        /// `gamma`, the margin (> 0).
        gamma: f64,
    },
}

/// Parameters of [`MonitoringEsc`]. [`MonitoringConfig::thesis_ch2_8`] gives the thesis'
/// example values; every field is checked by [`MonitoringEsc::new`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MonitoringConfig {
    /// Number of inputs `n` (>= 1).
    pub inputs: usize,
    /// Sample time `dt` (s, > 0).
    pub dt_s: f64,
    /// Cyclic search period `Ts` (s, > 0); each direction is searched for `Ts / n`.
    pub period_s: f64,
    /// Ramp slope `p` (> 0, in units of `y` per second; its sign follows `goal`).
    pub ramp: f64,
    /// Start of the ramp; `None` starts it at the first measurement (eq. 2.9).
    pub ramp_start: Option<f64>,
    /// Saturation of the ramp; `None` leaves it unbounded.
    pub ramp_limit: Option<f64>,
    /// Lead `delta` (> `ramp * dt`, units of `y`) that holds the reference near the output, for
    /// an extremum that moves: `r' = p - (p / delta) (r - y - delta)_+` (mirrored when
    /// minimizing); `None`, the thesis' ramp, lets it run on past the extremum.
    pub ramp_lead: Option<f64>,
    /// `lambda` (> 0): the decay rate of the monitoring function.
    pub lambda: f64,
    /// `mu` (> 0): the jump of the monitoring function at each switching; it sets the residual
    /// oscillation and must exceed the measurement noise.
    pub mu: f64,
    /// The gain `rho`.
    pub modulation: MonitoringModulation,
    /// Maximize or minimize.
    pub goal: Goal,
    /// The initial estimate `U` of the control direction's sign, `+1` or `-1`.
    pub initial_sign: f64,
    /// Restart of the monitoring function at direction changes; the thesis restarts it at
    /// every one ([`Restart::EveryDirection`]).
    pub restart: Restart,
    /// One sign estimate for every direction, or one per direction; the thesis shares one
    /// ([`SignMemory::Shared`]).
    pub sign_memory: SignMemory,
}

impl MonitoringConfig {
    /// The thesis' ch. 2.8 example with `n` inputs: `rho = 5`, `p = 3`, `r(0) = y(0)`,
    /// reference saturated at 5, `lambda = 1`, `Ts = 1 s`, `mu = 0.1`, `dt = 1e-4 s`, `U(0) = +1`,
    /// the monitoring function restarted at every direction change and one shared sign.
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
            goal: Goal::Max,
            initial_sign: 1.0,
            restart: Restart::EveryDirection,
            sign_memory: SignMemory::Shared,
        }
    }

    /// The `eta`-scaled version of this configuration for dynamic maps (ch. 4, Remark 3 and
    /// eq. 4.19): `p`, `lambda` and `rho` multiplied by `eta` (for the bounded modulation
    /// `rho = (p + lambda |e|)/L_h + gamma`, the margin `gamma` is multiplied and `p`, `lambda`
    /// already are, which gives `rho = eta [(p + lambda |e|)/L_h + gamma]`), the period per
    /// `rule`. `mu`, the ramp's start and limit, `dt` and every other field are kept: they are
    /// not rates.
    ///
    /// Nothing is checked here; [`MonitoringEsc::new`] checks the result (an `eta` that is not
    /// finite and > 0 gives a refused `ramp`, `lambda` or `period`).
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
            period_s: rule.apply(self.period_s, eta),
            ..*self
        }
    }

    /// FNV-1a of every field, each `f64` by its bits: the fingerprint a snapshot carries.
    fn fingerprint(&self) -> u64 {
        let mut h = Fnv::new();
        SearchGains::from(self).fingerprint(&mut h);
        h.f64(self.initial_sign)
            .word(self.restart as u64)
            .word(self.sign_memory as u64);
        h.finish()
    }
}

/// The monitoring-function controller (ch. 2). Each step, with `e = y - r`:
///
/// 1. at a new search direction, restart the monitoring function: `w = |e|` (with
///    [`Restart::Never`], only at the first step); with [`SignMemory::PerDirection`], take up
///    the new direction's own sign estimate;
/// 2. `phi = w + mu` (eq. 2.20); if `|e| >= phi`, flip the sign estimate `U` and set `w = |e|`
///    (the switching times of eq. 2.21), so `|e| <= phi` holds after every step (eq. 2.23);
/// 3. `u_i = -rho U sgn(e)` along the active direction (eq. 2.16), `theta_i += dt u_i`;
/// 4. `w *= exp(-lambda dt)`, `r += p dt` up to the saturation.
#[derive(Clone, Debug)]
pub struct MonitoringEsc {
    config: MonitoringConfig,
    law: MonitoringLaw,
    memory: SignSlots,
}

/// What the monitoring law takes from a configuration, the keys [`MonitoringConfig`] and
/// [`MonitoringObserverConfig`](crate::MonitoringObserverConfig) share: the search, the
/// reference and its lead, `lambda`, `mu`, the modulation and the initial sign.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SearchGains {
    pub(crate) inputs: usize,
    pub(crate) dt_s: f64,
    pub(crate) period_s: f64,
    /// The ramp's slope, start and limit.
    pub(crate) ramp: (f64, Option<f64>, Option<f64>),
    pub(crate) ramp_lead: Option<f64>,
    pub(crate) goal: Goal,
    pub(crate) lambda: f64,
    pub(crate) mu: f64,
    pub(crate) modulation: MonitoringModulation,
    pub(crate) initial_sign: f64,
}

impl SearchGains {
    /// Folds the shared keys but the initial sign into a configuration fingerprint, in the
    /// order both controllers' fingerprints start with: the schedule, the lead (only when
    /// set), `lambda`, `mu`, the modulation.
    pub(crate) fn fingerprint(&self, h: &mut Fnv) {
        fingerprint_schedule(
            h,
            self.inputs,
            self.dt_s,
            self.period_s,
            self.ramp,
            self.goal,
        );
        fingerprint_lead(h, self.ramp_lead);
        h.f64(self.lambda).f64(self.mu);
        match self.modulation {
            MonitoringModulation::Constant(rho) => h.word(0).f64(rho),
            MonitoringModulation::Bounded { lh, gamma } => h.word(1).f64(lh).f64(gamma),
        };
    }
}

/// `From<&$config> for SearchGains`, for a configuration with the search's fields under the
/// same names: both monitoring controllers' configurations.
macro_rules! search_gains_from {
    ($config:ty) => {
        impl From<&$config> for $crate::monitoring::SearchGains {
            fn from(c: &$config) -> Self {
                Self {
                    inputs: c.inputs,
                    dt_s: c.dt_s,
                    period_s: c.period_s,
                    ramp: (c.ramp, c.ramp_start, c.ramp_limit),
                    ramp_lead: c.ramp_lead,
                    goal: c.goal,
                    lambda: c.lambda,
                    mu: c.mu,
                    modulation: c.modulation,
                    initial_sign: c.initial_sign,
                }
            }
        }
    };
}
pub(crate) use search_gains_from;

search_gains_from!(MonitoringConfig);

/// The monitoring law of ch. 2 (eqs. 2.16, 2.20-2.23) on the cyclic search: what
/// [`MonitoringEsc`] and the observer variant ([`MonitoringObserverEsc`](crate::MonitoringObserverEsc))
/// share. What differs between them is a [`GainHook`]: what a new direction does, a term added
/// to the gain, and what the applied rate drives.
#[derive(Clone, Debug)]
pub(crate) struct MonitoringLaw {
    pub(crate) track: Tracker,
    decay: f64,
    /// `U` of the active direction (of every direction, when shared).
    pub(crate) sign: f64,
    /// The monitoring function's anchor `w`.
    pub(crate) anchor: f64,
    mu: f64,
    lambda: f64,
    modulation: MonitoringModulation,
}

/// The monitoring function's test at one sample (eqs. 2.20-2.23), over any [`Lane`]: the sign
/// estimate `U` switches, and the anchor `w` restarts at `|e|`, when `|e| >= phi = w + mu`. Returns
/// `U`, `w` and whether `U` switched. With [`sliding_law`], the one source of the law for a
/// single controller ([`MonitoringLaw::advance`]) and for the lanes of a sweep
/// ([`MonitoringLanes`]).
///
/// [`MonitoringLanes`]: crate::MonitoringLanes
#[inline(always)]
pub(crate) fn monitor<L: Lane>(abs_e: L, anchor: L, sign: L, mu: f64) -> (L, L, L::Mask) {
    let switched = abs_e.ge(anchor.add(L::splat(mu)));
    let (sign, anchor) = L::select_pair(switched, (sign.neg(), abs_e), (sign, anchor));
    (sign, anchor, switched)
}

/// The sliding-mode law along the active direction (eq. 2.16): the rate `-rho U sgn(e)`.
#[inline(always)]
pub(crate) fn sliding_law<L: Lane>(rho: L, sign: L, e: L) -> L {
    rho.neg().mul(sign).mul(e.sgn())
}

/// What a variant of the monitoring law adds to it.
pub(crate) trait GainHook {
    /// At a new search direction, before the measurement is looked at: whether the monitoring
    /// function restarts (`w = |e|`); may take up the direction's own sign estimate.
    fn new_direction(&mut self, law: &mut MonitoringLaw, direction: usize) -> bool;
    /// The gain with the variant's term, from the modulation's `rho`.
    fn gain(&self, rho: f64) -> f64;
    /// The rate applied along the active direction, after the limits.
    fn applied(&mut self, u: f64);
}

/// The ch. 2 controller's hook: the restart and sign-memory options of ch. 4.
#[derive(Clone, Debug)]
struct SignSlots {
    restart: Restart,
    sign_memory: SignMemory,
    /// Per-direction memory: bit `i` set means `U_i = -1`, for every direction except
    /// `sign_slot`, whose sign is the law's `sign`.
    negative: u64,
    sign_slot: usize,
}

impl MonitoringLaw {
    /// The law's checks, in the order the controllers refuse parameters: the search's clock and
    /// reference, `lambda`, `mu`, the modulation, `initial_sign`, the lead.
    pub(crate) fn new(gains: SearchGains) -> Result<Self, ConfigError> {
        let SearchGains {
            inputs,
            dt_s,
            period_s,
            ramp,
            ramp_lead,
            goal,
            lambda,
            mu,
            modulation,
            initial_sign,
        } = gains;
        let track = Tracker::new(inputs, dt_s, period_s, ramp, goal)?;
        positive("lambda", lambda)?;
        positive("mu", mu)?;
        match modulation {
            MonitoringModulation::Constant(rho) => {
                positive("rho", rho)?;
            }
            MonitoringModulation::Bounded { lh, gamma } => {
                positive("lh", lh)?;
                positive("gamma", gamma)?;
            }
        }
        if finite("initial_sign", initial_sign)? != 1.0 && initial_sign != -1.0 {
            return Err(ConfigError::OutOfRange {
                name: "initial_sign",
                value: initial_sign,
                allowed: "must be 1 or -1",
            });
        }
        let track = track.with_lead(ramp_lead)?;
        Ok(Self {
            track,
            decay: libm::exp(-lambda * dt_s),
            sign: initial_sign,
            anchor: 0.0,
            mu,
            lambda,
            modulation,
        })
    }

    /// Back to the first step, with `U = initial_sign`.
    pub(crate) fn reset(&mut self, initial_sign: f64) {
        self.track.reset();
        self.sign = initial_sign;
        self.anchor = 0.0;
    }

    /// One step, moving the active input through the limiter `lim` ([`Free`] for `step`);
    /// the lead's test is in the step whether or not a lead is set (see [`Lead`]).
    #[inline(always)]
    pub(crate) fn advance<L: Limiter, H: GainHook>(
        &mut self,
        y: f64,
        theta: &mut [f64],
        u: &mut [f64],
        lim: L,
        hook: &mut H,
    ) -> Step {
        let (n, theta_len) = (self.track.n(), theta.len());
        let (Some(theta), Some(u)) = (theta.get_mut(..n), u.get_mut(..n)) else {
            return self.track.refused_slices(theta_len);
        };
        let tick = self.track.begin(u);
        let (direction, direction_changed) = (tick.direction, tick.direction_changed);
        let restart = direction_changed && hook.new_direction(self, direction);
        if !y.is_finite() {
            return self.track.held(tick, self.anchor + self.mu, self.sign, 0.0);
        }
        let (e, _) = self.track.error(y);
        let abs_e = abs(e);
        if restart {
            self.anchor = abs_e;
        }
        let (sign, anchor, switched) = monitor(abs_e, self.anchor, self.sign, self.mu);
        // Only a switch changes them: no stores on the common path.
        if switched {
            (self.sign, self.anchor) = (sign, anchor);
        }
        let phi = self.anchor + self.mu;
        let rho = hook.gain(self.rho(abs_e));
        let law = sliding_law(rho, self.sign, e);
        let applied = self.track.apply(theta, u, direction, law, lim);
        hook.applied(applied);
        self.anchor *= self.decay;
        Step {
            t_s: tick.t_s,
            reference: self.track.end_after(e, Lead),
            e: self.track.sense() * e,
            signal: phi,
            direction,
            u: applied,
            sign: self.sign,
            rho,
            switched,
            direction_changed,
            fault: None,
        }
    }

    #[inline(always)]
    fn rho(&self, abs_e: f64) -> f64 {
        match self.modulation {
            MonitoringModulation::Constant(rho) => rho,
            MonitoringModulation::Bounded { lh, gamma } => {
                (self.track.rate() + self.lambda * abs_e) / lh + gamma
            }
        }
    }
}

impl GainHook for SignSlots {
    /// Out of line: a direction change comes once in thousands of steps, and keeping the
    /// options' tests off the common path keeps the step as cheap as without them.
    #[cold]
    #[inline(never)]
    fn new_direction(&mut self, law: &mut MonitoringLaw, direction: usize) -> bool {
        if self.sign_memory == SignMemory::PerDirection {
            self.switch_sign_slot(&mut law.sign, direction);
        }
        self.restart == Restart::EveryDirection || law.track.first_step()
    }

    #[inline(always)]
    fn gain(&self, rho: f64) -> f64 {
        rho
    }

    #[inline(always)]
    fn applied(&mut self, _: f64) {}
}

impl SignSlots {
    fn new(config: &MonitoringConfig) -> Self {
        Self {
            restart: config.restart,
            sign_memory: config.sign_memory,
            negative: initial_negative(config.initial_sign),
            sign_slot: 0,
        }
    }

    /// With per-direction memory, files the active sign under its direction and takes up the
    /// sign of `direction`.
    #[inline(always)]
    fn switch_sign_slot(&mut self, sign: &mut f64, direction: usize) {
        *sign = swap_sign_slot(&mut self.negative, *sign, self.sign_slot, direction);
        self.sign_slot = direction;
    }
}

/// Per-direction sign memory (`negative`, bit `i` set for `U_i = -1`): files `sign` under the
/// direction `slot` it was active in and returns the sign filed under `direction`. For one
/// run and for each lane of [`crate::MonitoringLanes`].
#[inline(always)]
pub(crate) fn swap_sign_slot(negative: &mut u64, sign: f64, slot: usize, direction: usize) -> f64 {
    let old = 1u64 << (slot & 63);
    if sign < 0.0 {
        *negative |= old;
    } else {
        *negative &= !old;
    }
    if *negative >> (direction & 63) & 1 == 1 {
        -1.0
    } else {
        1.0
    }
}

impl MonitoringEsc {
    /// Builds the controller, refusing any parameter outside its range.
    pub fn new(config: MonitoringConfig) -> Result<Self, ConfigError> {
        let law = MonitoringLaw::new(SearchGains::from(&config))?;
        if config.sign_memory == SignMemory::PerDirection
            && config.inputs > MAX_PER_DIRECTION_INPUTS
        {
            return Err(ConfigError::TooManyInputs {
                name: "sign_memory",
                inputs: config.inputs,
                max: MAX_PER_DIRECTION_INPUTS,
            });
        }
        Ok(Self {
            law,
            memory: SignSlots::new(&config),
            config,
        })
    }

    /// The parameters this controller was built with.
    #[must_use]
    pub fn config(&self) -> &MonitoringConfig {
        &self.config
    }

    /// Tests only: the fingerprint of the configuration, which a snapshot carries.
    #[cfg(test)]
    pub(crate) fn fingerprint_for_tests(&self) -> u64 {
        self.config.fingerprint()
    }

    /// Words of a snapshot ([`Controller::save_state`]), the same for every configuration: the
    /// frame (tag, inputs, configuration fingerprint, checksum), the clock and the ramp (step
    /// count, boundary count, reference, started), and the sign estimate, the monitoring
    /// anchor `w`, the per-direction sign mask and the direction it was last filed for.
    pub const STATE_LEN: usize = FRAME_WORDS + Tracker::STATE_WORDS + 4;
}

impl Controller for MonitoringEsc {
    fn inputs(&self) -> usize {
        self.law.track.n()
    }

    fn dt_s(&self) -> f64 {
        self.law.track.dt()
    }

    // Always inlined: the step is the hot loop of every simulation and firmware loop.
    #[inline(always)]
    fn step(&mut self, y: f64, theta: &mut [f64], u: &mut [f64]) -> Step {
        self.law.advance(y, theta, u, Free, &mut self.memory)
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
        self.law.advance(y, theta, u, limits, &mut self.memory)
    }

    fn state_len(&self) -> usize {
        Self::STATE_LEN
    }

    fn save_state(&self, out: &mut [u64]) -> Result<usize, StateError> {
        let mut w = Writer::begin(
            out,
            Self::STATE_LEN,
            Kind::Monitoring,
            self.law.track.n(),
            self.config.fingerprint(),
        )?;
        self.law.track.save(&mut w);
        w.f64(self.law.sign);
        w.f64(self.law.anchor);
        w.u64(self.memory.negative);
        w.u64(self.memory.sign_slot as u64);
        Ok(w.finish())
    }

    fn restore_state(&mut self, words: &[u64]) -> Result<(), StateError> {
        let mut r = Reader::begin(
            words,
            Self::STATE_LEN,
            Kind::Monitoring,
            self.law.track.n(),
            self.config.fingerprint(),
        )?;
        let mut next = self.clone();
        next.law.track.restore(&mut r)?;
        next.law.sign = r.sign("sign", false)?;
        next.law.anchor = r.f64();
        next.memory.negative = r.u64();
        next.memory.sign_slot = r.index("sign_slot", self.law.track.n())?;
        *self = next;
        Ok(())
    }

    fn reset(&mut self) {
        self.law.reset(self.config.initial_sign);
        self.memory = SignSlots::new(&self.config);
    }
}

/// The per-direction sign memory at the start: every direction at `initial_sign`.
pub(crate) fn initial_negative(initial_sign: f64) -> u64 {
    if initial_sign < 0.0 {
        u64::MAX
    } else {
        0
    }
}
