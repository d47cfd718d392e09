//! Scheinker's bounded extremum seeking, in the discrete form that Xopt ships as its
//! `ExtremumSeekingGenerator` (A. Scheinker, E.-C. Huang, C. Taylor, "Extremum seeking-based
//! control system for particle accelerator beam loss minimization", IEEE TCST 2022, and
//! A. Scheinker, M. Krstic, "Minimum-seeking for CLFs: universal semiglobally stabilizing
//! feedback under unknown control directions", IEEE TAC 2013, for the bounded update law).
//!
//! The continuous law is `theta_i' = sqrt(alpha w_i) cos(w_i t + k C(theta))` for a cost `C` to
//! minimize. Averaged over the fast dither it is the gradient flow
//! `theta' = -(k alpha / 2) grad C`, whatever the sign or size of `C`, and the rate of every input
//! is bounded by `sqrt(alpha w_i)` by construction, however badly `C` behaves: the property the
//! method is named for.

use crate::error::{finite, positive, ConfigError};
use crate::lane::Lane;
use crate::limits::{Free, Limiter, Limits};
use crate::schedule::Goal;
use crate::state::{Fnv, Kind, Reader, StateError, Writer, FRAME_WORDS};
use crate::{Controller, Fault, Slice, Step};

/// Parameters of [`BoundedEsc`]; every field is checked by [`BoundedEsc::new`].
///
/// The dither layout is Xopt's: inputs are taken in pairs `(0, 1), (2, 3), ...`; pair `j` has
/// the frequency `w_j`, spaced evenly from `frequency_low_rad_s` (the first pair) to
/// `frequency_high_rad_s` (the last), and its first input moves with the cosine, its second with
/// the sine of the same phase. With `m = ceil(n / 2)` pairs, `w_j = low + j (high - low) / (m -
/// 1)` (`low` when `m = 1`), as `numpy.linspace(low, high, m)` computes it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoundedEsConfig {
    /// Number of inputs `n` (>= 1).
    pub inputs: usize,
    /// Sample time `dt` (s, > 0).
    pub dt_s: f64,
    /// Feedback gain `k` (> 0): the phase, in rad, that one unit of the cost adds to every
    /// dither. Xopt's default is 2.
    pub gain: f64,
    /// The dither amplitude `a` (> 0), in the units of `theta`: `alpha_i = w_i a^2`, so the rate
    /// bound `sqrt(alpha_i w_i)` is `a w_i` and the dither `theta_i` makes around its average
    /// has amplitude `a` (Xopt's `oscillation_size`, default 0.1 in its normalized units).
    pub oscillation_size: f64,
    /// Frequency of the first pair of inputs (rad/s, > 0).
    pub frequency_low_rad_s: f64,
    /// Frequency of the last pair (rad/s, >= `frequency_low_rad_s`, below the Nyquist frequency
    /// `pi / dt`).
    pub frequency_high_rad_s: f64,
    /// The factor in `(0, 1]` the amplitude is multiplied by after every step that moved the
    /// inputs (Xopt's `decay_rate`); 1 keeps it constant.
    pub decay: f64,
    /// Maximize or minimize the measured `y`. The law minimizes the cost `C = -y` when
    /// maximizing and `C = y` when minimizing.
    pub goal: Goal,
}

impl BoundedEsConfig {
    /// Xopt's defaults (`ExtremumSeekingGenerator`, v2): `k = 2`, `oscillation_size = 0.1`,
    /// `decay_rate = 1`, frequencies from 1 to 1.75 rad/s, `dt = 2 pi / (10 w_max)` (ten steps per
    /// period of the fastest dither), minimizing.
    #[must_use]
    pub fn xopt(inputs: usize) -> Self {
        let high = 1.75;
        Self {
            inputs,
            dt_s: 2.0 * core::f64::consts::PI / (10.0 * high),
            gain: 2.0,
            oscillation_size: 0.1,
            frequency_low_rad_s: 1.0,
            frequency_high_rad_s: high,
            decay: 1.0,
            goal: Goal::Min,
        }
    }

    /// Xopt's layout at a given sample time: the same ratio `high / low = 1.75` and ten steps per
    /// period of the fastest dither, `w_high = 2 pi / (10 dt)`; the other fields as
    /// [`BoundedEsConfig::xopt`].
    #[must_use]
    pub fn at_dt(inputs: usize, dt_s: f64) -> Self {
        let high = 2.0 * core::f64::consts::PI / (10.0 * dt_s);
        Self {
            dt_s,
            frequency_low_rad_s: high / 1.75,
            frequency_high_rad_s: high,
            ..Self::xopt(inputs)
        }
    }

    /// FNV-1a of every field, each `f64` by its bits: the fingerprint a snapshot carries.
    fn fingerprint(&self) -> u64 {
        let mut h = Fnv::new();
        h.word(self.inputs as u64)
            .f64(self.dt_s)
            .f64(self.gain)
            .f64(self.oscillation_size)
            .f64(self.frequency_low_rad_s)
            .f64(self.frequency_high_rad_s)
            .f64(self.decay)
            .word(self.goal as u64);
        h.finish()
    }
}

/// Bounded extremum seeking (Scheinker). Each step `k`, at `t = k dt`, with the cost
/// `C = -y` (maximizing) or `C = y` (minimizing) measured at the current `theta`:
///
/// 1. for every input `i` of pair `j = floor(i / 2)`:
///    `u_i = A a w_j cos(w_j t + k C)` for even `i`, `A a w_j sin(w_j t + k C)` for odd `i`;
/// 2. `theta_i += dt u_i` (forward Euler: exactly Xopt's
///    `p + amplitude dt cos(dt i w + k C) sqrt(alpha w)` with `alpha = w a^2`);
/// 3. `A *= decay` (`A = 1` at the start).
///
/// Xopt works on inputs normalized to `[-1, 1]` by their bounds and clips every step to that
/// box. Here `theta` is in the caller's units; [`Controller::step_limited`] with the box gives
/// the clipping (the normalization is the caller's: with bounds `[-1, 1]` the two coincide).
///
/// In the [`Step`] report: `signal` is the phase `k C` the cost adds to every dither (rad);
/// `reference` is the previous measurement and `e = y - reference` the change the last move
/// caused (zero at the first step); `direction = 0`; `u = u_0`; `sign` is the goal's sense;
/// `rho = A a w_max`, the bound on every input's rate at this step; `switched = false`;
/// `direction_changed` only until the first finite measurement.
///
/// A non-finite `y` (or one so large that `k C` overflows) leaves `theta` and the amplitude
/// untouched (`u = 0`) and is reported as [`Fault::NonFiniteMeasurement`]; time still advances,
/// so the dither stays in phase with the clock.
#[derive(Clone, Debug)]
pub struct BoundedEsc {
    config: BoundedEsConfig,
    sense: f64,
    /// `(w_high - w_low) / (m - 1)`, or 0 with one pair.
    spacing: f64,
    pairs: usize,
    k: u64,
    amplitude: f64,
    started: bool,
    last_y: f64,
}

impl BoundedEsc {
    /// Builds the controller, refusing any parameter outside its range: `n = 0`; a `dt`,
    /// `gain`, `oscillation_size` or frequency that is not finite and > 0; a high frequency
    /// below the low one or at or above the Nyquist frequency `pi / dt`; a `decay` outside
    /// `(0, 1]`.
    pub fn new(config: BoundedEsConfig) -> Result<Self, ConfigError> {
        if config.inputs == 0 {
            return Err(ConfigError::NoInputs);
        }
        positive("dt", config.dt_s)?;
        positive("gain", config.gain)?;
        positive("oscillation_size", config.oscillation_size)?;
        positive("frequency_low", config.frequency_low_rad_s)?;
        positive("frequency_high", config.frequency_high_rad_s)?;
        if config.frequency_high_rad_s < config.frequency_low_rad_s {
            return Err(ConfigError::OutOfRange {
                name: "frequency_high",
                value: config.frequency_high_rad_s,
                allowed: "must be >= frequency_low",
            });
        }
        if config.frequency_high_rad_s >= core::f64::consts::PI / config.dt_s {
            return Err(ConfigError::OutOfRange {
                name: "frequency_high",
                value: config.frequency_high_rad_s,
                allowed: "must lie below the Nyquist frequency pi / dt",
            });
        }
        if !(finite("decay", config.decay)? > 0.0 && config.decay <= 1.0) {
            return Err(ConfigError::OutOfRange {
                name: "decay",
                value: config.decay,
                allowed: "must lie in (0, 1]",
            });
        }
        let pairs = config.inputs.div_ceil(2);
        let spacing = if pairs > 1 {
            (config.frequency_high_rad_s - config.frequency_low_rad_s) / (pairs - 1) as f64
        } else {
            0.0
        };
        Ok(Self {
            sense: config.goal.sense(),
            spacing,
            pairs,
            config,
            k: 0,
            amplitude: 1.0,
            started: false,
            last_y: 0.0,
        })
    }

    /// The parameters this controller was built with.
    #[must_use]
    pub fn config(&self) -> &BoundedEsConfig {
        &self.config
    }

    /// The dither frequency of input `i` (rad/s): that of its pair, as `numpy.linspace` spaces
    /// them (the last pair exactly at the high frequency).
    #[must_use]
    pub fn frequency(&self, i: usize) -> f64 {
        let j = i / 2;
        if j + 1 >= self.pairs && self.pairs > 1 {
            self.config.frequency_high_rad_s
        } else {
            j as f64 * self.spacing + self.config.frequency_low_rad_s
        }
    }

    /// The amplitude factor `A` the next step will use (1 without decay).
    #[must_use]
    pub fn amplitude(&self) -> f64 {
        self.amplitude
    }

    /// Words of a snapshot ([`Controller::save_state`]): the frame (tag, inputs, configuration
    /// fingerprint, checksum), the step count, the amplitude factor, whether started and the
    /// last measurement.
    pub const STATE_LEN: usize = FRAME_WORDS + 4;

    /// One step, moving the inputs through the limiter `lim` ([`Free`] for `step`).
    #[inline(always)]
    fn advance<L: Limiter>(&mut self, y: f64, theta: &mut [f64], u: &mut [f64], lim: L) -> Step {
        let (n, theta_len) = (self.config.inputs, theta.len());
        let t_s = self.k as f64 * self.config.dt_s;
        let (Some(theta), Some(u)) = (theta.get_mut(..n), u.get_mut(..n)) else {
            let slice = if theta_len < n {
                Slice::Theta
            } else {
                Slice::U
            };
            return Step::refused(t_s, Fault::WrongLength { slice, expected: n });
        };
        u.fill(0.0);
        let first = !self.started;
        let rho = self.amplitude * self.config.oscillation_size * self.config.frequency_high_rad_s;
        let phase_offset = phase_offset(self.config.gain, self.sense, y);
        // A finite measurement so large that `k C` overflows has no phase either: it is held
        // like a non-finite one, so the rate bound holds for every input.
        if !phase_offset.is_finite() {
            self.k = self.k.wrapping_add(1);
            return Step {
                t_s,
                reference: if first { f64::NAN } else { self.last_y },
                e: f64::NAN,
                signal: f64::NAN,
                direction: 0,
                u: 0.0,
                sign: self.sense,
                rho,
                switched: false,
                direction_changed: first,
                fault: Some(Fault::NonFiniteMeasurement),
            };
        }
        let reference = if first { y } else { self.last_y };
        let dt = self.config.dt_s;
        let scale = self.amplitude * self.config.oscillation_size;
        for (i, (th, ui)) in theta.iter_mut().zip(u.iter_mut()).enumerate() {
            let w = self.frequency(i);
            *ui = lim.advance(i, th, bounded_rate(scale, w, t_s, phase_offset, i), dt);
        }
        self.amplitude *= self.config.decay;
        self.started = true;
        self.last_y = y;
        self.k = self.k.wrapping_add(1);
        Step {
            t_s,
            reference,
            e: y - reference,
            signal: phase_offset,
            direction: 0,
            u: u.first().copied().unwrap_or(0.0),
            sign: self.sense,
            rho,
            switched: false,
            direction_changed: first,
            fault: None,
        }
    }
}

/// The phase `k C` the cost `C = -sense y` adds to every dither; for one run or for lanes.
#[inline(always)]
pub(crate) fn phase_offset<L: Lane>(gain: f64, sense: f64, y: L) -> L {
    L::splat(gain).mul(L::splat(-sense).mul(y))
}

/// The bounded law's rate of input `i` at `t_s`, of dither frequency `w`, with the amplitude
/// `scale = A a` and the cost's phase `offset`: `scale w cos(w t + offset)` for even `i`, the
/// sine for odd `i`; for one run or for lanes.
#[inline(always)]
pub(crate) fn bounded_rate<L: Lane>(scale: f64, w: f64, t_s: f64, offset: L, i: usize) -> L {
    let phase = L::splat(w * t_s).add(offset);
    let wave = if i % 2 == 0 { phase.cos() } else { phase.sin() };
    L::splat(scale * w).mul(wave)
}

impl BoundedEsc {
    /// `+1` maximizing, `-1` minimizing.
    #[inline(always)]
    pub(crate) fn sense(&self) -> f64 {
        self.sense
    }
}

impl Controller for BoundedEsc {
    fn inputs(&self) -> usize {
        self.config.inputs
    }

    fn dt_s(&self) -> f64 {
        self.config.dt_s
    }

    #[inline]
    fn step(&mut self, y: f64, theta: &mut [f64], u: &mut [f64]) -> Step {
        self.advance(y, theta, u, Free)
    }

    #[inline]
    fn step_limited(
        &mut self,
        y: f64,
        theta: &mut [f64],
        u: &mut [f64],
        limits: &Limits<'_>,
    ) -> Step {
        if limits.inputs() != self.config.inputs {
            return Step::refused(
                self.k as f64 * self.config.dt_s,
                Fault::WrongLength {
                    slice: Slice::Limits,
                    expected: self.config.inputs,
                },
            );
        }
        self.advance(y, theta, u, limits)
    }

    fn reset(&mut self) {
        self.k = 0;
        self.amplitude = 1.0;
        self.started = false;
        self.last_y = 0.0;
    }

    fn state_len(&self) -> usize {
        Self::STATE_LEN
    }

    fn save_state(&self, out: &mut [u64]) -> Result<usize, StateError> {
        let mut w = Writer::begin(
            out,
            Self::STATE_LEN,
            Kind::BoundedEs,
            self.config.inputs,
            self.config.fingerprint(),
        )?;
        w.u64(self.k);
        w.f64(self.amplitude);
        w.bool(self.started);
        w.f64(self.last_y);
        Ok(w.finish())
    }

    fn restore_state(&mut self, words: &[u64]) -> Result<(), StateError> {
        let mut r = Reader::begin(
            words,
            Self::STATE_LEN,
            Kind::BoundedEs,
            self.config.inputs,
            self.config.fingerprint(),
        )?;
        let at = r.position();
        let k = r.u64();
        let amplitude = r.f64();
        let started = r.bool("started")?;
        let last_y = r.f64();
        if k > 1 << 53 {
            return Err(StateError::InvalidField {
                name: "k",
                index: at,
            });
        }
        if !(0.0..=1.0).contains(&amplitude) {
            return Err(StateError::InvalidField {
                name: "amplitude",
                index: at + 1,
            });
        }
        if started && !last_y.is_finite() {
            return Err(StateError::InvalidField {
                name: "last_y",
                index: at + 3,
            });
        }
        self.k = k;
        self.amplitude = amplitude;
        self.started = started;
        self.last_y = last_y;
        Ok(())
    }
}
