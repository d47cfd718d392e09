//! Gradient-based multivariable ESC (thesis ch. 1.2.2, Fig. 1.5), the classic dither baseline
//! the thesis compares against in Fig. 2.12.

use crate::dither::{self, fingerprint_dither, nonnegative_gain, Dither, DitherFront, DitherStep};
use crate::error::ConfigError;
use crate::lane::Lane;
use crate::limits::{Limiter, Limits};
use crate::schedule::Goal;
use crate::state::{Fnv, Kind, Reader, StateError, Writer, FRAME_WORDS};
use crate::{Controller, Fault, Step};

/// Parameters of [`GradientEsc`]; every field is checked by [`GradientEsc::new`].
///
/// The [`Default`] values work on the thesis' ch. 2.8 map `y = -(x1^2 + (x2 - x1^2)^2)`:
/// `dt = 1e-4 s`, `a_i = 0.05`, `w = (100, 130) rad/s` for two inputs (more inputs get further
/// frequencies, see [`GradientConfig::frequency`]), high-pass `10 rad/s`, low-pass `10 rad/s`,
/// `k = 0.5`, maximize, coincidence tolerance 1%.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GradientConfig<const N: usize> {
    /// Sample time `dt` (s, > 0).
    pub dt_s: f64,
    /// Dither amplitudes `a_i` (> 0), in the units of `theta`.
    pub amplitude: [f64; N],
    /// Dither frequencies `w_i` (rad/s, > 0, below `pi / dt`). The default is
    /// `100 * (1, 1.3, r_2, ...)`: each further ratio is the smallest multiple of 0.01 at least
    /// 0.3 above the previous one that avoids every coincidence the Newton controller checks
    /// (a superset of this controller's), so it is deterministic and coincidence-free.
    pub frequency: [f64; N],
    /// Cut-off `w_h` (rad/s, > 0, below every dither frequency) of the high-pass `s/(s + w_h)`
    /// on `y`.
    pub highpass: f64,
    /// Cut-off `w_l` (rad/s, > 0) of the optional low-pass `w_l/(s + w_l)` on the gradient
    /// estimate; `None` integrates the raw demodulated product.
    pub lowpass: Option<f64>,
    /// Integrator gain `k` (>= 0): `theta_hat' = k G_hat`. Zero holds `theta_hat` still, which
    /// leaves a pure gradient estimator.
    pub gain: f64,
    /// Maximize or minimize.
    pub goal: Goal,
    /// Relative tolerance of the dither-coincidence checks, in `[0, 1)`.
    pub coincidence_tol: f64,
}

impl<const N: usize> GradientConfig<N> {
    /// FNV-1a of every field (of the arrays, the first `n` entries), each `f64` by its bits:
    /// the fingerprint a snapshot carries.
    pub(crate) fn fingerprint(&self, n: usize) -> u64 {
        let mut h = Fnv::new();
        fingerprint_dither(
            &mut h,
            self.dt_s,
            &self.amplitude,
            &self.frequency,
            self.highpass,
            self.goal,
            self.coincidence_tol,
            n,
        );
        h.opt(self.lowpass).f64(self.gain);
        h.finish()
    }
}

impl<const N: usize> Default for GradientConfig<N> {
    /// The defaults for `N` inputs, [`GradientConfig::for_inputs`]`(N)`.
    fn default() -> Self {
        Self::for_inputs(N)
    }
}

impl<const N: usize> GradientConfig<N> {
    /// The defaults for `n` inputs in a config of capacity `N` (for
    /// [`GradientEsc::with_inputs`]): the first `n` entries of the arrays hold the default
    /// amplitudes and frequencies for `n` inputs, the rest are unused. Up to
    /// [`COINCIDENCE_FREE_INPUTS`](crate::COINCIDENCE_FREE_INPUTS) inputs these are the
    /// coincidence-free frequencies and the 1% tolerance; above, the even grid in
    /// `[10 w_0, 20 w_0)` with the tolerance `0.25 / n` (see the crate's docs). `n` above `N`
    /// is taken as `N`.
    #[must_use]
    pub fn for_inputs(n: usize) -> Self {
        let n = n.min(N);
        Self {
            dt_s: 1e-4,
            amplitude: [0.05; N],
            frequency: crate::dither::default_frequencies(100.0, n),
            highpass: 10.0,
            lowpass: Some(10.0),
            gain: 0.5,
            goal: Goal::Max,
            coincidence_tol: crate::dither::default_coincidence_tol(n),
        }
    }
}

/// Gradient-based multivariable ESC (Fig. 1.5). Each step `k`, at `t = k dt`, with `y` the
/// measurement at `theta = theta_hat + S(t)` (maximized; `-y` when minimizing):
///
/// 1. `y_hp = HP(y)`, the high-pass `s/(s + w_h)`;
/// 2. `G_hat_i = (2 / a_i) sin(w_i t) y_hp` (the demodulation `M(t)`), then the optional
///    low-pass `w_l/(s + w_l)`;
/// 3. `u = k G_hat`, `theta_hat += dt u` (forward Euler, like the other controllers);
/// 4. `theta = theta_hat + S(t + dt)`, `S_i = a_i sin(w_i t)`, for the next measurement.
///
/// Unlike the sliding-mode controllers this one **sets** `theta` rather than adding `dt u` to
/// it, because the plant input carries the dither. The estimate of the optimizer is
/// `theta_hat`, read with [`GradientEsc::estimate`]. The first step takes the caller's `theta`
/// as `theta_hat(0)` (and `S(0) = 0`); later changes the caller makes to `theta` are
/// overwritten. The `u` slice receives the rate of `theta_hat`.
///
/// The filters are the exact zero-order-hold discretization of the first-order transfer
/// functions (pole `exp(-w dt)`); the high-pass starts from `y(0)`, as if `y` had been constant
/// before the first sample, so `y_hp(0) = 0`.
///
/// In the [`Step`] report: `e = y_hp` and `reference = y - y_hp` (the slow part the high-pass
/// removed), both in the user's units; `signal = |G_hat|` (Euclidean norm); `direction = 0`;
/// `u = u_0`; `sign` is the goal's sense (`+1` maximize, `-1` minimize); `rho = k`;
/// `switched = false`; `direction_changed` only at the first step.
///
/// A non-finite `y` leaves `theta`, `theta_hat` and every filter untouched (`u = 0`) and is
/// reported as [`Fault::NonFiniteMeasurement`](crate::Fault::NonFiniteMeasurement); time still
/// advances, so the dither resumes in phase with the clock at the next step.
#[derive(Clone, Debug)]
pub struct GradientEsc<const N: usize> {
    config: GradientConfig<N>,
    front: DitherFront<N>,
    /// `2 / a_i`, the demodulation's gain, divided once rather than every step.
    demod: [f64; N],
}

impl<const N: usize> GradientEsc<N> {
    /// Builds the controller for `N` inputs, refusing any parameter outside its range: `N = 0`,
    /// non-finite or non-positive `dt`, amplitudes, frequencies or cut-offs, a negative gain, a
    /// high-pass cut-off at or above a dither frequency, a frequency at or above `pi / dt`, and
    /// the dither coincidences `w_i = w_j`, `w_i + w_j = w_k`, `2 w_i = w_j` within
    /// `coincidence_tol`.
    pub fn new(config: GradientConfig<N>) -> Result<Self, ConfigError> {
        Self::with_inputs(config, N)
    }

    /// Builds the controller for `n` inputs, `1 <= n <= N`: `N` is a capacity and only the
    /// first `n` entries of the config's arrays are read (the rest are ignored). Every step
    /// works on the first `n` entries in the order an exact `GradientEsc::<n>` does, so the two
    /// give the same trajectory bit for bit, and `theta`, `u` and the limits hold `n` inputs.
    /// Refuses what [`GradientEsc::new`] refuses, and `n = 0` or `n > N`.
    pub fn with_inputs(config: GradientConfig<N>, n: usize) -> Result<Self, ConfigError> {
        let dither = Dither::new(
            config.dt_s,
            config.amplitude,
            config.frequency,
            config.highpass,
            config.coincidence_tol,
            false,
            n,
        )?;
        let front = DitherFront::new(
            dither,
            config.highpass,
            config.lowpass,
            "lowpass",
            config.goal,
        )?;
        nonnegative_gain(config.gain)?;
        let mut demod = [0.0; N];
        for (d, &a) in demod.iter_mut().zip(&config.amplitude).take(n) {
            *d = 2.0 / a;
        }
        Ok(Self {
            config,
            front,
            demod,
        })
    }

    /// The parameters this controller was built with.
    #[must_use]
    pub fn config(&self) -> &GradientConfig<N> {
        &self.config
    }

    /// The estimate `theta_hat` of the optimizer (the plant input without the dither); with
    /// `n < N` inputs the entries past `n` stay zero.
    #[must_use]
    pub fn estimate(&self) -> &[f64; N] {
        self.front.estimate()
    }

    /// The gradient estimate `G_hat` used at the last step (after the optional low-pass), in the
    /// user's units: it estimates `dy/dtheta` whichever the goal.
    #[must_use]
    pub fn gradient(&self) -> [f64; N] {
        self.front.gradient()
    }

    /// Words of a snapshot ([`Controller::save_state`]) at the capacity, `n = N`: the frame
    /// (tag, inputs, configuration fingerprint, checksum), the step count, whether started,
    /// the high-pass state, `theta_hat` and the gradient estimate: `4 + 3 + 2 N`. A snapshot
    /// holds the `n` inputs in use, `4 + 3 + 2 n` words ([`Controller::state_len`]), so a
    /// buffer of `STATE_LEN` words fits any `n`.
    pub const STATE_LEN: usize = FRAME_WORDS + DitherFront::<N>::STATE_WORDS;
}

impl<const N: usize> DitherStep<N> for GradientEsc<N> {
    #[inline(always)]
    fn inputs_in_use(&self) -> usize {
        self.front.inputs()
    }

    #[inline(always)]
    fn take_state(&mut self, other: &Self) {
        self.front.take_state(&other.front);
    }

    #[inline]
    fn refused(&mut self, fault: Fault) -> Step {
        self.front.refused(fault)
    }

    #[inline(always)]
    fn advance_n<L: Limiter>(
        &mut self,
        y: f64,
        theta: &mut [f64],
        u: &mut [f64],
        lim: L,
        n: usize,
    ) -> Step {
        // What the constructor checked, restated for the optimizer (and a no-op for n = N).
        let n = n.min(N);
        let theta_len = theta.len();
        let (Some(theta), Some(u)) = (theta.get_mut(..n), u.get_mut(..n)) else {
            return self.front.refused_slices(theta_len);
        };
        let gain = self.config.gain;
        let tick = self.front.begin(y, theta, u);
        let Some(measured) = tick.measured else {
            return self.front.held(&tick, gain, n);
        };
        let mut m = [0.0; N];
        for i in 0..n {
            m[i] = self.demod[i] * measured.sines[i];
        }
        self.front.demodulate_gradient(&m, measured.y_hp, n);
        for (ui, &g) in u.iter_mut().zip(self.front.internal_gradient()) {
            *ui = rate(gain, g);
        }
        self.front
            .finish(&tick, &measured, u, theta, gain, None, lim, n)
    }
}

/// The gradient law's rate of one input, `u_i = k G_hat_i`, for one run or for lanes.
#[inline(always)]
pub(crate) fn rate<L: Lane>(gain: f64, g: L) -> L {
    L::splat(gain).mul(g)
}

impl<const N: usize> GradientEsc<N> {
    /// The front end, for the lanes to read the parameters it checked.
    #[inline(always)]
    pub(crate) fn front(&self) -> &DitherFront<N> {
        &self.front
    }

    /// The demodulation gains `2 / a_i`.
    #[inline(always)]
    pub(crate) fn demodulation(&self) -> &[f64; N] {
        &self.demod
    }

    /// Tests only: the shared front end, to switch its dither to the exact reference.
    #[cfg(test)]
    pub(crate) fn front_mut(&mut self) -> &mut DitherFront<N> {
        &mut self.front
    }
}

impl<const N: usize> Controller for GradientEsc<N> {
    fn inputs(&self) -> usize {
        self.front.inputs()
    }

    fn dt_s(&self) -> f64 {
        self.front.dt()
    }

    #[inline]
    fn step(&mut self, y: f64, theta: &mut [f64], u: &mut [f64]) -> Step {
        dither::step(self, y, theta, u)
    }

    #[inline]
    fn step_limited(
        &mut self,
        y: f64,
        theta: &mut [f64],
        u: &mut [f64],
        limits: &Limits<'_>,
    ) -> Step {
        dither::step_limited(self, y, theta, u, limits)
    }

    fn state_len(&self) -> usize {
        FRAME_WORDS + self.front.state_words()
    }

    fn save_state(&self, out: &mut [u64]) -> Result<usize, StateError> {
        let n = self.front.inputs();
        let mut w = Writer::begin(
            out,
            self.state_len(),
            Kind::Gradient,
            n,
            self.config.fingerprint(n),
        )?;
        self.front.save(&mut w);
        Ok(w.finish())
    }

    fn restore_state(&mut self, words: &[u64]) -> Result<(), StateError> {
        let n = self.front.inputs();
        let mut r = Reader::begin(
            words,
            self.state_len(),
            Kind::Gradient,
            n,
            self.config.fingerprint(n),
        )?;
        let mut front = self.front;
        front.restore(&mut r)?;
        self.front = front;
        Ok(())
    }

    fn reset(&mut self) {
        self.front.reset();
    }
}
