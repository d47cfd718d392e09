//! The parts the dither-based baselines (ch. 1.2.2) share: the sinusoidal dither and its
//! checks, the default frequencies, the first-order filters, and [`DitherFront`], the front end
//! of a step both controllers run (the clock, the high-pass on `y`, the demodulated gradient,
//! and the estimate `theta_hat` with the dithered plant input it sets).
//!
//! Filters are discretized exactly for an input held constant over each sample (zero-order
//! hold): `w / (s + w)` becomes `x(k+1) = exp(-w dt) x(k) + (1 - exp(-w dt)) u(k)`, stable for
//! every `dt`. The high-pass `s / (s + w)` is `u - x` with `x` that low-pass state.

use crate::error::{finite, positive, ConfigError};
use crate::lane::Lane;
use crate::limits::{Free, Limiter, Limits};
use crate::math::abs;
use crate::schedule::Goal;
use crate::state::{Fnv, Reader, StateError, Writer};
use crate::{Fault, Slice, Step};

/// The relative tolerance the default frequencies are generated with and that the configs
/// default to, for up to [`COINCIDENCE_FREE_INPUTS`] inputs.
pub(crate) const DEFAULT_COINCIDENCE_TOL: f64 = 0.01;

/// The most inputs whose default frequencies avoid every coincidence the Newton controller
/// checks at the default tolerance, and the most for which it checks the relations of its
/// Hessian estimate. The greedy search of `default_frequencies` reaches ratio 9.17 at 8
/// inputs and 69.8 at 12: the sums of pairs and triples soon cover the band below the Nyquist
/// frequency, so no larger coincidence-free set fits there.
pub const COINCIDENCE_FREE_INPUTS: usize = 8;

/// The default coincidence tolerance for `n` inputs: 1% up to [`COINCIDENCE_FREE_INPUTS`],
/// then `0.25 / n`, below the relative spacing (at least `1 / (2 n)`) of the grid
/// [`default_frequencies`] lays out for them.
#[must_use]
pub(crate) fn default_coincidence_tol(n: usize) -> f64 {
    if n <= COINCIDENCE_FREE_INPUTS {
        DEFAULT_COINCIDENCE_TOL
    } else {
        0.25 / n as f64
    }
}

/// `true` when `a` and `b` (both > 0) agree within the relative tolerance `tol`.
#[inline]
fn close(a: f64, b: f64, tol: f64) -> bool {
    abs(a - b) <= tol * if a > b { a } else { b }
}

/// Refuses frequency combinations that would leave a non-averaging term in the demodulated
/// estimates (see [`ConfigError::DitherCoincidence`]). `hessian` adds the relations that matter
/// to the Hessian estimate of the Newton controller, checked for up to
/// [`COINCIDENCE_FREE_INPUTS`] inputs only (beyond them no set below the Nyquist frequency
/// avoids them, see there). `w` must be positive.
pub(crate) fn check_coincidences<const N: usize>(
    w: &[f64],
    tol: f64,
    hessian: bool,
) -> Result<(), ConfigError> {
    let n = w.len();
    let hessian = hessian && n <= COINCIDENCE_FREE_INPUTS;
    frequencies_apart(w, tol)?;
    let sorted = Sorted::<N>::new(w);
    for i in 0..n {
        for j in i..n {
            let s = w[i] + w[j];
            if let Some(k) = sorted.first_close(s, tol) {
                return Err(coincidence(
                    [Some(i), Some(j), None],
                    [Some(k), None],
                    s,
                    w[k],
                ));
            }
        }
    }
    if !hessian {
        return Ok(());
    }
    pair_sums_apart(w, tol)?;
    for i in 0..n {
        for j in i..n {
            for k in j..n {
                let s = w[i] + w[j] + w[k];
                if let Some(l) = sorted.first_close(s, tol) {
                    return Err(coincidence(
                        [Some(i), Some(j), Some(k)],
                        [Some(l), None],
                        s,
                        w[l],
                    ));
                }
            }
        }
    }
    Ok(())
}

/// The error naming the frequencies of a coincidence: the sum of those on the `left` against
/// the sum of those on the `right`.
fn coincidence(
    left: [Option<usize>; 3],
    right: [Option<usize>; 2],
    left_rad_s: f64,
    right_rad_s: f64,
) -> ConfigError {
    ConfigError::DitherCoincidence {
        left,
        right,
        left_rad_s,
        right_rad_s,
    }
}

/// No two frequencies within the tolerance of each other.
fn frequencies_apart(w: &[f64], tol: f64) -> Result<(), ConfigError> {
    let n = w.len();
    for i in 0..n {
        for j in i + 1..n {
            if close(w[i], w[j], tol) {
                return Err(coincidence(
                    [Some(i), None, None],
                    [Some(j), None],
                    w[i],
                    w[j],
                ));
            }
        }
    }
    Ok(())
}

/// The Newton controller's relation between pairs: no two sums `w_i + w_j`, `w_k + w_l` of
/// four different frequencies within the tolerance (pairs sharing an index reduce to one
/// frequency against another, checked before). `n^4 / 8` comparisons, made for up to
/// [`COINCIDENCE_FREE_INPUTS`] inputs only.
fn pair_sums_apart(w: &[f64], tol: f64) -> Result<(), ConfigError> {
    let n = w.len();
    for i in 0..n {
        for j in i..n {
            let s = w[i] + w[j];
            for k in i..n {
                let l0 = if k == i { j + 1 } else { k };
                for l in l0..n {
                    if k == i || k == j || l == i || l == j {
                        continue;
                    }
                    let r = w[k] + w[l];
                    if close(s, r, tol) {
                        return Err(coincidence(
                            [Some(i), Some(j), None],
                            [Some(k), Some(l)],
                            s,
                            r,
                        ));
                    }
                }
            }
        }
    }
    Ok(())
}

/// The frequencies in increasing order with their indices, so that the first index whose
/// frequency is close to a sum is found by a binary search rather than a scan of every
/// frequency: the pair sums' check is then `n^2 log n` rather than `n^3` (at 128 inputs the
/// scan was most of building a dither controller), and the triple sums' `n^3 log n`.
struct Sorted<const N: usize> {
    by_value: [(f64, usize); N],
    n: usize,
}

impl<const N: usize> Sorted<N> {
    /// `w` (at most `N` values) sorted.
    fn new(w: &[f64]) -> Self {
        let mut by_value = [(0.0, 0); N];
        for (slot, (i, &v)) in by_value.iter_mut().zip(w.iter().enumerate()) {
            *slot = (v, i);
        }
        let n = w.len().min(N);
        by_value[..n].sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
        Self { by_value, n }
    }

    /// The smallest index `k` with `close(s, w[k], tol)`, as a scan of `k = 0, 1, ...` finds it.
    ///
    /// Only the frequencies in `[s (1 - tol), s / (1 - tol)]`, widened by `1e-9 s` on each
    /// side, can be close to `s`: `close` itself decides among them, so the rounding of the
    /// window's ends never changes the answer. For `tol >= 0.5` every frequency is a
    /// candidate.
    fn first_close(&self, s: f64, tol: f64) -> Option<usize> {
        let values = &self.by_value[..self.n];
        let (lo, hi) = if tol < 0.5 {
            (s * ((1.0 - tol) - 1e-9), s * (1.0 / (1.0 - tol) + 1e-9))
        } else {
            (f64::NEG_INFINITY, f64::INFINITY)
        };
        let start = values.partition_point(|&(v, _)| v < lo);
        values[start..]
            .iter()
            .take_while(|&&(v, _)| v <= hi)
            .filter(|&&(v, _)| close(s, v, tol))
            .map(|&(_, k)| k)
            .min()
    }
}

/// Default dither frequencies for `n` inputs in the first `n` entries (the rest zero).
///
/// Up to [`COINCIDENCE_FREE_INPUTS`] inputs: `base * r_i`, `r = (1, 1.3, ...)`, each further
/// ratio the smallest multiple of 0.01 at least 0.3 above the previous one that passes every
/// check of [`check_coincidences`] (the Newton set, which includes the gradient one) at the
/// default tolerance. Deterministic; `n = 2` gives `(base, 1.3 base)`, and the first `m`
/// frequencies for `n` inputs are those for `m`.
///
/// Above: the even grid `10 base (1 + i / n)`, `i = 0..n`, in `[10 base, 20 base)`. Every sum
/// of two or three frequencies lies at or above `20 base`, above every frequency, so the
/// gradient's relations hold; neighbours lie `10 base / n` apart (relative spacing at least
/// `1 / (2 n)`, above the default tolerance [`default_coincidence_tol`]).
pub(crate) fn default_frequencies<const N: usize>(base: f64, n: usize) -> [f64; N] {
    let n = n.min(N);
    let mut w = [0.0; N];
    if n > COINCIDENCE_FREE_INPUTS {
        for (i, wi) in w.iter_mut().enumerate().take(n) {
            *wi = 10.0 * base * (1.0 + i as f64 / n as f64);
        }
        return w;
    }
    let mut ratio = [0.0; COINCIDENCE_FREE_INPUTS];
    // Hundredths of the ratio, so the search grid is exact.
    let mut next: u32 = 100;
    for m in 0..n {
        loop {
            ratio[m] = f64::from(next) / 100.0;
            next += 1;
            if check_coincidences::<COINCIDENCE_FREE_INPUTS>(
                &ratio[..=m],
                DEFAULT_COINCIDENCE_TOL,
                true,
            )
            .is_ok()
            {
                break;
            }
        }
        next += 29;
    }
    for (wi, ri) in w.iter_mut().zip(ratio).take(n) {
        *wi = base * ri;
    }
    w
}

/// `2 pi` as an unevaluated sum `TWO_PI_HI + TWO_PI_LO`, good to about `2^-106` relative.
const TWO_PI_HI: f64 = core::f64::consts::TAU;
const TWO_PI_LO: f64 = 2.449_293_598_294_706_4e-16;

/// `a + b` exactly, as the rounded sum and its error (Knuth's two-sum).
#[inline]
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

/// `a * b` exactly, as the rounded product and its error (Dekker's product, without a fused
/// multiply-add), for finite operands whose product neither overflows nor underflows.
#[inline]
fn two_prod(a: f64, b: f64) -> (f64, f64) {
    #[inline]
    fn split(x: f64) -> (f64, f64) {
        let c = 134_217_729.0 * x; // 2^27 + 1
        let hi = c - (c - x);
        (hi, x - hi)
    }
    let p = a * b;
    let ((ah, al), (bh, bl)) = (split(a), split(b));
    (p, ((ah * bh - p) + ah * bl + al * bh) + al * bl)
}

/// `sin` and `cos` of every input's dither phase `w_i k dt` at one step `k`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Phase<const N: usize> {
    pub(crate) sin: [f64; N],
    pub(crate) cos: [f64; N],
}

/// The sinusoidal dither `S_i = a_i sin(w_i t)`, with its checked parameters, on the first
/// `n <= N` entries of its arrays (the rest stay unused).
///
/// The sines come from an oscillator rather than from a `sin` per input and step: from step
/// `k` to `k + 1` the pair `(sin, cos)` of `w_i k dt` turns by the fixed rotation
/// `(cos(w_i dt), sin(w_i dt))`, four products and two sums, and every [`Dither::RESYNC`] steps
/// it is set afresh from the phase `w_i k dt` reduced modulo `2 pi` in double-length
/// arithmetic ([`Dither::phase_at`]). Between resyncs the rounding of the rotation adds at
/// most a few units in the last place per step, so the sines stay within `1e-12` of the exact
/// `sin(w_i k dt)` at every step (tested over `1e8` steps: `5.7e-14` at most), and a closed
/// loop on it stays within `1e-11` of the same loop on the exact sine over `1e7` steps (tested:
/// `4.9e-14` for the gradient, `7.7e-12` for the Newton controller on the ch. 2.8 map); and since the phase is reduced
/// exactly, they do not lose accuracy as `t` grows, as `sin(w_i * (k * dt))` in `f64` does (its
/// argument is rounded to `ulp(w_i t)`: `4e-13` at `w t = 2600`, `2e-9` at `w t = 1.3e7`). The
/// value at step `k` depends on `k` alone (the last resync, then the rotations since), so a
/// restored snapshot continues bit for bit.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Dither<const N: usize> {
    amplitude: [f64; N],
    dt: f64,
    /// The inputs in use, `1..=N`.
    n: usize,
    /// `cos(w_i dt)` and `sin(w_i dt)`: one step's rotation.
    turn_cos: [f64; N],
    turn_sin: [f64; N],
    /// `w_i dt / (2 pi)`, the turns per step, as an unevaluated sum `[hi, lo]`.
    turns: [[f64; 2]; N],
}

impl<const N: usize> Dither<N> {
    /// Steps from one resync of the oscillator to the next (a power of two).
    pub(crate) const RESYNC: u64 = 1024;

    /// Checks `n` (`1..=N`), `dt`, the first `n` amplitudes and frequencies (positive,
    /// finite, below the Nyquist frequency `pi / dt`), their coincidences, and that the
    /// high-pass cut-off lies below every dither frequency in use.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        dt: f64,
        amplitude: [f64; N],
        frequency: [f64; N],
        highpass: f64,
        tol: f64,
        hessian: bool,
        n: usize,
    ) -> Result<Self, ConfigError> {
        check_inputs::<N>(n)?;
        positive("dt", dt)?;
        let (Some(used_a), Some(used_w)) = (amplitude.get(..n), frequency.get(..n)) else {
            return Err(ConfigError::NoInputs);
        };
        for (name, values) in [("amplitude", used_a), ("frequency", used_w)] {
            for (index, &value) in values.iter().enumerate() {
                if !(value.is_finite() && value > 0.0) {
                    return Err(ConfigError::InvalidElement {
                        name,
                        index,
                        value,
                        allowed: "must be a finite number > 0",
                    });
                }
            }
        }
        let nyquist = core::f64::consts::PI / dt;
        for (index, &value) in used_w.iter().enumerate() {
            if value >= nyquist {
                return Err(ConfigError::InvalidElement {
                    name: "frequency",
                    index,
                    value,
                    allowed: "must lie below the Nyquist frequency pi / dt",
                });
            }
        }
        if !(finite("coincidence_tol", tol)? >= 0.0 && tol < 1.0) {
            return Err(ConfigError::OutOfRange {
                name: "coincidence_tol",
                value: tol,
                allowed: "must lie in [0, 1)",
            });
        }
        check_coincidences::<N>(used_w, tol, hessian)?;
        let lowest = used_w.iter().fold(f64::INFINITY, |m, &w| m.min(w));
        if positive("highpass", highpass)? >= lowest {
            return Err(ConfigError::OutOfRange {
                name: "highpass",
                value: highpass,
                allowed: "must lie below every dither frequency",
            });
        }
        let mut dither = Self {
            amplitude,
            dt,
            n,
            turn_cos: [1.0; N],
            turn_sin: [0.0; N],
            turns: [[0.0; 2]; N],
        };
        for i in 0..n {
            // The step's angle `w dt = d_hi + d_lo` exactly, then its turns `q + q_lo` by one
            // step of long division by `2 pi`; `d_hi - p` is exact (Sterbenz), `p ~ d_hi`.
            let (d_hi, d_lo) = two_prod(frequency[i], dt);
            let q = d_hi / TWO_PI_HI;
            let (p, p_err) = two_prod(q, TWO_PI_HI);
            let rest = (((d_hi - p) - p_err) + d_lo) - q * TWO_PI_LO;
            let (hi, lo) = two_sum(q, rest / TWO_PI_HI);
            dither.turns[i] = [hi, lo];
            // cos and sin of `d_hi + d_lo`, to first order in `d_lo` (`d_lo^2 < 1e-32`).
            let (s, c) = libm::sincos(d_hi);
            dither.turn_sin[i] = s + c * d_lo;
            dither.turn_cos[i] = c - s * d_lo;
        }
        Ok(dither)
    }

    #[inline(always)]
    pub(crate) fn dt(&self) -> f64 {
        self.dt
    }

    #[inline(always)]
    pub(crate) fn amplitude(&self) -> &[f64; N] {
        &self.amplitude
    }

    /// The inputs in use, `1..=N`.
    #[inline(always)]
    pub(crate) fn inputs(&self) -> usize {
        // `min` tells the optimizer what `new` checked: loops over `..n` need no bounds checks.
        self.n.min(N)
    }

    /// `sin` and `cos` of `w_i k dt`, from the phase reduced modulo `2 pi`: the turns
    /// `k (w_i dt) / (2 pi)` in double length, their fractional part centred on zero, times
    /// `2 pi`. Exact up to the rounding of that last product and of `sincos` (a few `1e-16`)
    /// for `k < 2^53`.
    #[cold]
    #[inline(never)]
    pub(crate) fn phase_at(&self, k: u64) -> Phase<N> {
        let kf = k as f64;
        let mut phase = Phase {
            sin: [0.0; N],
            cos: [1.0; N],
        };
        for i in 0..self.inputs() {
            let [hi, lo] = self.turns[i];
            let (p, p_err) = two_prod(kf, hi);
            // `p >= 0` lies below 2^63 (fewer than half a turn per step, `k < 2^64`); its
            // integer part is dropped exactly.
            let whole = p as u64 as f64;
            let mut f = (p - whole) + (p_err + kf * lo);
            if f >= 0.5 {
                f -= 1.0;
            } else if f < -0.5 {
                f += 1.0;
            }
            let angle = TWO_PI_HI * f + TWO_PI_LO * f;
            let (s, c) = libm::sincos(angle);
            phase.sin[i] = s;
            phase.cos[i] = c;
        }
        phase
    }

    /// Moves `phase` from step `k - 1` to step `k`: the rotation, or a resync when `k` is a
    /// multiple of [`Dither::RESYNC`]. `n` is [`Dither::inputs`], passed in so that a caller that knows it is `N` lets the
    /// loop be unrolled as for an exact controller.
    #[inline(always)]
    pub(crate) fn advance(&self, phase: &mut Phase<N>, k: u64, n: usize) {
        if k % Self::RESYNC == 0 {
            *phase = self.phase_at(k);
            return;
        }
        for i in 0..n.min(N) {
            let (s, c) = (phase.sin[i], phase.cos[i]);
            let (ts, tc) = (self.turn_sin[i], self.turn_cos[i]);
            phase.sin[i] = s * tc + c * ts;
            phase.cos[i] = c * tc - s * ts;
        }
    }

    /// The oscillator at step `k` as a run from step 0 reaches it: the last resync at or
    /// before `k`, then a rotation per step (at most [`Dither::RESYNC`] - 1 of them).
    pub(crate) fn phase_replayed(&self, k: u64) -> Phase<N> {
        let start = k - k % Self::RESYNC;
        let mut phase = self.phase_at(start);
        for j in start + 1..=k {
            self.advance(&mut phase, j, self.inputs());
        }
        phase
    }

    /// Writes the plant input `theta_i = theta_hat_i + a_i sin(w_i k dt)`, with `phase` at
    /// step `k`, through the limiter (clipped to the box and rate-limited from the previous
    /// `theta_i`), for the first `n` entries (`theta` has at least `n`).
    #[inline(always)]
    pub(crate) fn apply<L: Limiter>(
        &self,
        phase: &Phase<N>,
        theta_hat: &[f64; N],
        theta: &mut [f64],
        lim: L,
        n: usize,
    ) {
        let n = n.min(N).min(theta.len());
        for i in 0..n {
            let target = dithered(theta_hat[i], self.amplitude[i], phase.sin[i]);
            theta[i] = lim.input(i, theta[i], target, self.dt);
        }
    }
}

/// Refuses a number of inputs outside `1..=N`.
pub(crate) fn check_inputs<const N: usize>(n: usize) -> Result<(), ConfigError> {
    if n == 0 {
        return Err(ConfigError::NoInputs);
    }
    if n > N {
        return Err(ConfigError::TooManyInputs {
            name: "inputs",
            inputs: n,
            max: N,
        });
    }
    Ok(())
}

/// `exp(-w dt)`, the pole of the exact discretization of `w / (s + w)`.
#[inline]
pub(crate) fn pole(w: f64, dt: f64) -> f64 {
    libm::exp(-w * dt)
}

/// One exactly discretized low-pass step: `x <- p x + (1 - p) u`, for one run or for lanes.
#[inline(always)]
pub(crate) fn lowpass<L: Lane>(x: &mut L, p: f64, u: L) {
    *x = L::splat(p).mul(*x).add(L::splat(1.0 - p).mul(u));
}

/// One step of the high-pass `s / (s + w_h)` of pole `p` whose low-pass part is `low`: returns
/// `(y - low, low)`, the high-passed sample and the part it removed, then `low` takes one
/// low-pass step towards `y`.
#[inline(always)]
pub(crate) fn highpass<L: Lane>(low: &mut L, p: f64, y: L) -> (L, L) {
    let removed = *low;
    lowpass(low, p, y);
    (y.sub(removed), removed)
}

/// One input's gradient estimate `G_hat_i = m_i y_hp`, through the low-pass of pole `pole` if
/// there is one; `m_i` is the demodulation signal at this step.
#[inline(always)]
pub(crate) fn demodulate<L: Lane>(g: &mut L, pole: Option<f64>, m: f64, y_hp: L) {
    let raw = L::splat(m).mul(y_hp);
    match pole {
        Some(p) => lowpass(g, p, raw),
        None => *g = raw,
    }
}

/// The plant input `theta_hat_i + a_i sin(w_i t)` of one input, `s` the sine.
#[inline(always)]
pub(crate) fn dithered<L: Lane>(theta_hat: L, a: f64, s: f64) -> L {
    theta_hat.add(L::splat(a * s))
}

/// The high-pass `s / (s + w_h)` on `y`: output `y - x`, then `x` takes one low-pass step.
/// [`HighPass::begin`] sets `x = y(0)`, as if `y` had been constant before the first sample, so
/// the output starts at zero instead of at `y(0)`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct HighPass {
    pole: f64,
    low: f64,
}

impl HighPass {
    pub(crate) fn new(w: f64, dt: f64) -> Self {
        Self {
            pole: pole(w, dt),
            low: 0.0,
        }
    }

    #[inline(always)]
    pub(crate) fn begin(&mut self, y: f64) {
        self.low = y;
    }

    /// Returns `(y_hp, x)`: the high-passed sample and the low-pass part it removed.
    #[inline(always)]
    pub(crate) fn apply(&mut self, y: f64) -> (f64, f64) {
        highpass(&mut self.low, self.pole, y)
    }

    /// The pole `exp(-w_h dt)`.
    #[inline(always)]
    pub(crate) fn pole(&self) -> f64 {
        self.pole
    }

    #[inline(always)]
    pub(crate) fn low(&self) -> f64 {
        self.low
    }

    /// Forgets the state: `x = 0`, as built.
    #[inline(always)]
    pub(crate) fn reset(&mut self) {
        self.low = 0.0;
    }
}

/// Checks the integrator gain `k` (finite, >= 0) and returns it.
pub(crate) fn nonnegative_gain(gain: f64) -> Result<f64, ConfigError> {
    if finite("gain", gain)? < 0.0 {
        return Err(ConfigError::OutOfRange {
            name: "gain",
            value: gain,
            allowed: "must be >= 0",
        });
    }
    Ok(gain)
}

/// Folds the parameters both baselines share into a configuration fingerprint: the number of
/// inputs in use and their entries only, so a controller of capacity `N` running `n` inputs
/// has the fingerprint of an exact one for `n`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn fingerprint_dither(
    h: &mut Fnv,
    dt: f64,
    amplitude: &[f64],
    frequency: &[f64],
    highpass: f64,
    goal: Goal,
    coincidence_tol: f64,
    n: usize,
) {
    h.word(n as u64).f64(dt);
    for &a in amplitude.iter().take(n) {
        h.f64(a);
    }
    for &w in frequency.iter().take(n) {
        h.f64(w);
    }
    h.f64(highpass).word(goal as u64).f64(coincidence_tol);
}

/// Euclidean norm.
#[inline]
pub(crate) fn norm(v: &[f64]) -> f64 {
    libm::sqrt(v.iter().map(|x| x * x).sum())
}

/// A dither controller of capacity `N` as the shared step dispatch sees it: its step over the
/// first `n` inputs, and its state apart from its parameters.
pub(crate) trait DitherStep<const N: usize>: Clone {
    /// The inputs in use, `1..=N`.
    fn inputs_in_use(&self) -> usize;

    /// Whether every input of the capacity is in use, `n = N`.
    ///
    /// Newton overrides it with its front's compare of the stored count, which skips the
    /// `min`. Gradient keeps this default: with the same override its limited step measured 246.4
    /// instructions against 240.4 (cachegrind, `benches/step.rs`), its free step 110.4 either way.
    #[inline(always)]
    fn at_capacity(&self) -> bool {
        self.inputs_in_use() == N
    }

    /// The step over the first `n <= N` inputs, through the limiter `lim`.
    fn advance_n<L: Limiter>(
        &mut self,
        y: f64,
        theta: &mut [f64],
        u: &mut [f64],
        lim: L,
        n: usize,
    ) -> Step;

    /// Takes what a step changes (clock, oscillator, filters, estimates) from `other`, a
    /// copy of this controller that stepped; the parameters are left as they are.
    fn take_state(&mut self, other: &Self);

    /// The report of a step refused with `fault`, nothing moved.
    fn refused(&mut self, fault: Fault) -> Step;
}

/// `Controller::step` of a dither controller: with every input of the capacity in use, the
/// body with `n` the constant `N`, inlined, so it compiles as an exact controller's; else the
/// body for `n`, out of line ([`step_part`]).
#[inline(always)]
pub(crate) fn step<C: DitherStep<N>, const N: usize>(
    c: &mut C,
    y: f64,
    theta: &mut [f64],
    u: &mut [f64],
) -> Step {
    if c.at_capacity() {
        c.advance_n(y, theta, u, Free, N)
    } else {
        step_part(c, y, theta, u, Free, c.inputs_in_use())
    }
}

/// `Controller::step_limited` of a dither controller: limits for another number of inputs
/// than `n` are refused, then the dispatch of [`step`].
#[inline(always)]
pub(crate) fn step_limited<C: DitherStep<N>, const N: usize>(
    c: &mut C,
    y: f64,
    theta: &mut [f64],
    u: &mut [f64],
    limits: &Limits<'_>,
) -> Step {
    if limits.inputs() == N && c.at_capacity() {
        // The exact body, which the compiler then knows takes limits for `N` inputs.
        return c.advance_n(y, theta, u, limits, N);
    }
    let n = c.inputs_in_use();
    if limits.inputs() != n {
        c.refused(Fault::WrongLength {
            slice: Slice::Limits,
            expected: n,
        })
    } else {
        step_part(c, y, theta, u, limits, n)
    }
}

/// The step for `n < N` inputs. The call out of line must not be able to write the
/// controller's parameters: a caller's loop that inlines the exact body keeps them in
/// registers only if nothing in the loop may store to them (with `&mut` to the whole
/// controller passed out, every parameter was loaded again at every step, 10 to 15% more
/// instructions at two inputs). So for the small capacities, where the copy is cheap and the
/// exact body is the one that matters, the step runs on a copy and only the state is taken
/// back; the large ones step in place.
#[inline(always)]
fn step_part<C: DitherStep<N>, L: Limiter, const N: usize>(
    c: &mut C,
    y: f64,
    theta: &mut [f64],
    u: &mut [f64],
    lim: L,
    n: usize,
) -> Step {
    if N <= COINCIDENCE_FREE_INPUTS {
        let (stepped, report) = advance_copy(c, y, theta, u, lim, n);
        c.take_state(&stepped);
        report
    } else {
        advance_part(c, y, theta, u, lim, n)
    }
}

#[cold]
#[inline(never)]
fn advance_copy<C: DitherStep<N>, L: Limiter, const N: usize>(
    c: &C,
    y: f64,
    theta: &mut [f64],
    u: &mut [f64],
    lim: L,
    n: usize,
) -> (C, Step) {
    let mut stepped = c.clone();
    let report = stepped.advance_n(y, theta, u, lim, n);
    (stepped, report)
}

/// [`DitherStep::advance_n`] for `n < N`, out of line so the exact body stays the one inlined.
#[inline(never)]
fn advance_part<C: DitherStep<N>, L: Limiter, const N: usize>(
    c: &mut C,
    y: f64,
    theta: &mut [f64],
    u: &mut [f64],
    lim: L,
    n: usize,
) -> Step {
    c.advance_n(y, theta, u, lim, n)
}

/// The front end both dither baselines share, on the internal (maximized) quantity `sense * y`:
/// the dither and the step count, the high-pass on `y` and its first-step start, the
/// demodulated gradient estimate with its optional low-pass, the estimate `theta_hat` and the
/// plant input `theta = theta_hat + S(t)` it sets. A controller adds only its own law for the
/// rate `u`.
///
/// A step is [`DitherFront::begin`], then for a non-finite `y` [`DitherFront::held`], else
/// [`DitherFront::demodulate_gradient`], the controller's own work, and
/// [`DitherFront::finish`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct DitherFront<const N: usize> {
    dither: Dither<N>,
    gradient_pole: Option<f64>,
    sense: f64,
    /// Tests only: take the exactly reduced phase at every step instead of the oscillator.
    #[cfg(test)]
    exact: bool,
    /// What a step changes, in one piece, so that [`DitherFront::take_state`] is one copy.
    state: FrontState<N>,
}

/// The part of a [`DitherFront`] a step changes.
#[derive(Clone, Copy, Debug)]
struct FrontState<const N: usize> {
    k: u64,
    /// The dither's oscillator at step `k`.
    phase: Phase<N>,
    started: bool,
    highpass: HighPass,
    theta_hat: [f64; N],
    gradient: [f64; N],
}

/// Where a step is: its time, whether no finite measurement had started the controller before
/// it (reported as `direction_changed`), and, unless its measurement was non-finite, what the
/// high-pass made of it.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Tick<const N: usize> {
    pub(crate) t_s: f64,
    pub(crate) first: bool,
    pub(crate) measured: Option<Measured<N>>,
}

/// A finite measurement through the high-pass, with the dither at its time.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Measured<const N: usize> {
    /// `y_hp`, internal.
    pub(crate) y_hp: f64,
    /// The slow part `y - y_hp` the high-pass removed, internal.
    pub(crate) low: f64,
    /// `sin(w_i t)`.
    pub(crate) sines: [f64; N],
}

impl<const N: usize> DitherFront<N> {
    /// `dither` carries the checked `dt`, amplitudes and frequencies, `highpass` is the cut-off
    /// it was checked against; `gradient_lowpass` (checked here, reported as `lowpass_name`) is
    /// the optional low-pass on the gradient estimate.
    pub(crate) fn new(
        dither: Dither<N>,
        highpass: f64,
        gradient_lowpass: Option<f64>,
        lowpass_name: &'static str,
        goal: Goal,
    ) -> Result<Self, ConfigError> {
        let gradient_pole = match gradient_lowpass {
            Some(w) => Some(pole(positive(lowpass_name, w)?, dither.dt())),
            None => None,
        };
        Ok(Self {
            state: FrontState {
                k: 0,
                phase: dither.phase_at(0),
                started: false,
                highpass: HighPass::new(highpass, dither.dt()),
                theta_hat: [0.0; N],
                gradient: [0.0; N],
            },
            #[cfg(test)]
            exact: false,
            dither,
            gradient_pole,
            sense: goal.sense(),
        })
    }

    #[inline(always)]
    pub(crate) fn dt(&self) -> f64 {
        self.dither.dt()
    }

    #[inline(always)]
    pub(crate) fn amplitude(&self) -> &[f64; N] {
        self.dither.amplitude()
    }

    /// The inputs in use, `1..=N`.
    #[inline(always)]
    pub(crate) fn inputs(&self) -> usize {
        self.dither.inputs()
    }

    /// Whether every input of the capacity is in use: one compare, where `inputs() == N` takes
    /// the `min` of [`Dither::inputs`] as well.
    #[inline(always)]
    pub(crate) fn at_capacity(&self) -> bool {
        self.dither.n == N
    }

    /// `+1` maximizing, `-1` minimizing.
    #[inline(always)]
    pub(crate) fn sense(&self) -> f64 {
        self.sense
    }

    /// The dither, with its checked parameters.
    #[inline(always)]
    pub(crate) fn dither(&self) -> &Dither<N> {
        &self.dither
    }

    /// The poles of the high-pass on `y` and of the optional low-pass on the gradient estimate.
    #[inline(always)]
    pub(crate) fn poles(&self) -> (f64, Option<f64>) {
        (self.state.highpass.pole(), self.gradient_pole)
    }

    /// The estimate `theta_hat` of the optimizer (entries past `n` stay zero).
    #[inline(always)]
    pub(crate) fn estimate(&self) -> &[f64; N] {
        &self.state.theta_hat
    }

    /// The internal (maximized) gradient estimate of the last step.
    #[inline(always)]
    pub(crate) fn internal_gradient(&self) -> &[f64; N] {
        &self.state.gradient
    }

    /// The gradient estimate in the user's units: it estimates `dy/dtheta` whichever the goal.
    #[inline]
    pub(crate) fn gradient(&self) -> [f64; N] {
        let mut g = self.state.gradient;
        for gi in g.iter_mut().take(self.inputs()) {
            *gi *= self.sense;
        }
        g
    }

    /// Starts a step: its time, and the rates cleared. A finite `y` is high-passed; at the
    /// first one the caller's `theta` becomes `theta_hat(0)` and the high-pass starts from it
    /// (`y_hp(0) = 0`). `theta` and `u` hold the `n` inputs in use.
    #[inline(always)]
    pub(crate) fn begin(&mut self, y: f64, theta: &[f64], u: &mut [f64]) -> Tick<N> {
        // The signed conversion: three instructions where `k as f64` takes six.
        let t_s = crate::math::step_time(self.state.k, self.dither.dt());
        let first = !self.state.started;
        u.fill(0.0);
        if !y.is_finite() {
            return Tick {
                t_s,
                first,
                measured: None,
            };
        }
        let yi = self.sense * y;
        if first {
            for (th, &t) in self.state.theta_hat.iter_mut().zip(theta) {
                *th = t;
            }
            self.state.highpass.begin(yi);
            self.state.started = true;
        }
        let (y_hp, low) = self.state.highpass.apply(yi);
        Tick {
            t_s,
            first,
            measured: Some(Measured {
                y_hp,
                low,
                sines: self.state.phase.sin,
            }),
        }
    }

    /// The whole step for a non-finite measurement: `theta`, `theta_hat` and every filter are
    /// held (`u = 0`), only time moves on, so the dither resumes in phase with the clock.
    #[inline]
    pub(crate) fn held(&mut self, tick: &Tick<N>, rho: f64, n: usize) -> Step {
        let n = n.min(N);
        self.tick(n);
        Step {
            t_s: tick.t_s,
            reference: self.sense * self.state.highpass.low(),
            e: f64::NAN,
            signal: norm(&self.state.gradient[..n]),
            direction: 0,
            u: 0.0,
            sign: self.sense,
            rho,
            switched: false,
            direction_changed: tick.first,
            fault: Some(Fault::NonFiniteMeasurement),
        }
    }

    /// The gradient estimate `G_hat_i = m_i y_hp`, then the optional low-pass. `m` is the
    /// demodulation signal `M_i(t) = (2 / a_i) sin(w_i t)` as the controller rounds it.
    #[inline(always)]
    pub(crate) fn demodulate_gradient(&mut self, m: &[f64; N], y_hp: f64, n: usize) {
        for (gi, &mi) in self.state.gradient.iter_mut().zip(m).take(n) {
            demodulate(gi, self.gradient_pole, mi, y_hp);
        }
    }

    /// Ends a step: `theta_hat += dt u` (forward Euler), then `theta = theta_hat + S(t + dt)`
    /// for the next measurement, both through the limiter, and the report (see the
    /// controllers' docs). `u` becomes the rate of `theta_hat` the limiter applied. `u` and
    /// `theta` hold the `n` inputs in use.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn finish<L: Limiter>(
        &mut self,
        tick: &Tick<N>,
        measured: &Measured<N>,
        u: &mut [f64],
        theta: &mut [f64],
        rho: f64,
        fault: Option<Fault>,
        lim: L,
        n: usize,
    ) -> Step {
        let dt = self.dither.dt();
        let a = self.dither.amplitude();
        let n = n.min(N);
        for (i, ui) in u.iter_mut().enumerate().take(n) {
            let (th, r) = lim.estimate(i, self.state.theta_hat[i], *ui, dt, a[i]);
            self.state.theta_hat[i] = th;
            *ui = r;
        }
        self.tick(n);
        self.dither
            .apply(&self.state.phase, &self.state.theta_hat, theta, lim, n);
        Step {
            t_s: tick.t_s,
            reference: self.sense * measured.low,
            e: self.sense * measured.y_hp,
            signal: norm(&self.state.gradient[..n]),
            direction: 0,
            u: u.first().copied().unwrap_or(0.0),
            sign: self.sense,
            rho,
            switched: false,
            direction_changed: tick.first,
            fault,
        }
    }

    /// Takes what a step changes from `other`, a copy of this front end that stepped: the
    /// clock, the oscillator, whether started, the high-pass, `theta_hat` and the gradient
    /// estimate.
    #[inline(always)]
    pub(crate) fn take_state(&mut self, other: &Self) {
        self.state = other.state;
    }

    /// Moves the clock and the oscillator on by one step.
    #[inline(always)]
    fn tick(&mut self, n: usize) {
        self.state.k = self.state.k.wrapping_add(1);
        #[cfg(test)]
        if self.exact {
            self.state.phase = self.dither.phase_at(self.state.k);
            return;
        }
        self.dither.advance(&mut self.state.phase, self.state.k, n);
    }

    /// Tests only: from now on the dither is the exactly reduced `sin(w_i k dt)` of
    /// [`Dither::phase_at`] at every step, the reference the oscillator is measured against.
    #[cfg(test)]
    pub(crate) fn use_exact_phase(&mut self) {
        self.exact = true;
        self.state.phase = self.dither.phase_at(self.state.k);
    }

    /// The report of a step refused because `theta` or `u` is shorter than `n`.
    #[cold]
    pub(crate) fn refused_slices(&self, theta_len: usize) -> Step {
        let n = self.inputs();
        let slice = if theta_len < n {
            Slice::Theta
        } else {
            Slice::U
        };
        self.refused(Fault::WrongLength { slice, expected: n })
    }

    /// The report of a step refused with `fault`.
    #[cold]
    pub(crate) fn refused(&self, fault: Fault) -> Step {
        Step::refused(
            crate::math::step_time(self.state.k, self.dither.dt()),
            fault,
        )
    }

    /// Snapshot words at the capacity `N`: the step count, whether started, the high-pass
    /// state, `theta_hat` and the gradient estimate.
    pub(crate) const STATE_WORDS: usize = 3 + 2 * N;

    /// Snapshot words for the `n` inputs in use: `3 + 2 n`.
    #[inline]
    pub(crate) fn state_words(&self) -> usize {
        3 + 2 * self.inputs()
    }

    pub(crate) fn save(&self, w: &mut Writer<'_>) {
        let n = self.inputs();
        w.u64(self.state.k);
        w.bool(self.state.started);
        w.f64(self.state.highpass.low);
        w.f64s(&self.state.theta_hat[..n]);
        w.f64s(&self.state.gradient[..n]);
    }

    pub(crate) fn restore(&mut self, r: &mut Reader<'_>) -> Result<(), StateError> {
        self.state.k = r.u64();
        self.state.phase = self.dither.phase_replayed(self.state.k);
        self.state.started = r.bool("started")?;
        self.state.highpass.low = r.f64();
        let n = self.inputs();
        r.f64s(&mut self.state.theta_hat[..n]);
        r.f64s(&mut self.state.gradient[..n]);
        Ok(())
    }

    /// Returns to the state before the first step.
    pub(crate) fn reset(&mut self) {
        self.state.k = 0;
        self.state.phase = self.dither.phase_at(0);
        self.state.started = false;
        self.state.theta_hat = [0.0; N];
        self.state.gradient = [0.0; N];
        self.state.highpass.reset();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_frequencies_start_at_base_and_pass_the_checks() {
        assert_eq!(default_frequencies::<2>(100.0, 2), [100.0, 130.0]);
        assert_eq!(default_frequencies::<2>(1000.0, 2), [1000.0, 1300.0]);
        let w = default_frequencies::<8>(1.0, 8);
        for m in 1..8 {
            assert!(w[m] >= w[m - 1] + 0.3 - 1e-12, "{w:?}");
        }
        assert!(check_coincidences::<8>(&w, DEFAULT_COINCIDENCE_TOL, true).is_ok());
    }

    /// The checks as first written, scanning every frequency for each sum (the checks that did
    /// not change, of single frequencies and of pairs of pairs, by the same
    /// [`frequencies_apart`] and [`pair_sums_apart`]): what the sorted search of
    /// [`check_coincidences`] must give back, error for error.
    fn coincidences_by_scan(w: &[f64], tol: f64, hessian: bool) -> Result<(), ConfigError> {
        let n = w.len();
        let hessian = hessian && n <= COINCIDENCE_FREE_INPUTS;
        frequencies_apart(w, tol)?;
        for i in 0..n {
            for j in i..n {
                let s = w[i] + w[j];
                for (k, &wk) in w.iter().enumerate() {
                    if close(s, wk, tol) {
                        return Err(coincidence(
                            [Some(i), Some(j), None],
                            [Some(k), None],
                            s,
                            wk,
                        ));
                    }
                }
            }
        }
        if !hessian {
            return Ok(());
        }
        pair_sums_apart(w, tol)?;
        for i in 0..n {
            for j in i..n {
                for k in j..n {
                    let s = w[i] + w[j] + w[k];
                    for (l, &wl) in w.iter().enumerate() {
                        if close(s, wl, tol) {
                            return Err(coincidence(
                                [Some(i), Some(j), Some(k)],
                                [Some(l), None],
                                s,
                                wl,
                            ));
                        }
                    }
                }
            }
        }
        Ok(())
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(2000))]

        /// Random sets of up to 24 frequencies, some with a frequency moved onto a pair's or a
        /// triple's sum to within a few tolerances (either side of the edge), at tolerances
        /// from 0 to 0.9: the sorted search reports what the scan reports.
        #[test]
        fn the_sorted_search_reports_the_coincidence_a_scan_reports(
            w in proptest::collection::vec(1.0f64..100.0, 1..24),
            tol in proptest::sample::select(&[0.0f64, 1e-3, 0.01, 0.05, 0.3, 0.6, 0.9][..]),
            hessian in proptest::bool::ANY,
            planted in proptest::option::of((0usize..24, 0usize..24, 0usize..24, 0usize..24, -3.0f64..3.0, proptest::bool::ANY)),
        ) {
            let mut w = w;
            let n = w.len();
            if let Some((i, j, k, at, d, triple)) = planted {
                let (i, j, k, at) = (i % n, j % n, k % n, at % n);
                let sum = w[i] + w[j] + if triple { w[k] } else { 0.0 };
                // (kept positive, as the checks require)
                w[at] = (sum * (1.0 + d * tol.max(1e-12))).max(1e-3);
            }
            let got = check_coincidences::<24>(&w, tol, hessian);
            proptest::prop_assert_eq!(got, coincidences_by_scan(&w, tol, hessian), "{:?}", w);
        }
    }

    #[test]
    fn coincidences_are_found() {
        assert!(check_coincidences::<3>(&[1.0, 1.3, 2.3], 0.01, false).is_err());
        assert!(check_coincidences::<3>(&[1.0, 1.3, 2.0], 0.01, false).is_err());
        assert!(check_coincidences::<3>(&[1.0, 1.3, 1.6], 0.01, false).is_ok());
        // 1.0 + 1.6 = 2 * 1.3 only matters to the Hessian estimate.
        assert!(check_coincidences::<3>(&[1.0, 1.3, 1.6], 0.01, true).is_err());
        assert!(check_coincidences::<3>(&[1.0, 1.3, 3.3], 0.01, true).is_err());
    }

    #[test]
    fn two_sum_and_two_prod_are_exact() {
        // 1 + 2^-60 and (1 + 2^-30)^2 = 1 + 2^-29 + 2^-60 do not fit in one f64.
        let tiny = 1.0 / (1u64 << 60) as f64;
        assert_eq!(two_sum(1.0, tiny), (1.0, tiny));
        let a = 1.0 + 1.0 / (1u64 << 30) as f64;
        assert_eq!(two_prod(a, a), (1.0 + 2.0 / (1u64 << 30) as f64, tiny));
        // The f64 nearest 0.1 times 3 is 0.30000000000000001665..., which rounds up to 0.30000000000000004440...; the error
        // is exactly -2^-55.
        let (p, e) = two_prod(0.1, 3.0);
        assert_eq!(p, 0.300_000_000_000_000_04);
        assert_eq!(e, -(2f64.powi(-55)));
    }

    /// `f64` as `(m, e)` with `m` odd (or 0): `x = m 2^e` exactly.
    fn parts(x: f64) -> (u128, i32) {
        let bits = x.to_bits();
        let exp = ((bits >> 52) & 0x7ff) as i32;
        let mut m = bits & ((1 << 52) - 1);
        let mut e = if exp == 0 { -1074 } else { exp - 1075 };
        if exp != 0 {
            m |= 1 << 52;
        }
        let tz = m.trailing_zeros().min(63);
        m >>= tz;
        e += tz as i32;
        (u128::from(m), e)
    }

    /// `sin(k w dt)` of the exact real product of the three numbers, by another route than
    /// the oscillator's: the product as an integer times a power of two, reduced modulo `2 pi`
    /// once, in double length.
    fn exact_sin(k: u64, w: f64, dt: f64) -> f64 {
        let ((mw, ew), (md, ed)) = (parts(w), parts(dt));
        let n = u128::from(k) * mw * md;
        assert!(
            n < 1 << 106,
            "the test's reference needs k w dt in 106 bits"
        );
        let e = ew + ed;
        let a = (n >> 53) as f64 * 2f64.powi(53 + e);
        let b = (n & ((1 << 53) - 1)) as f64 * 2f64.powi(e);
        let (t_hi, t_lo) = two_sum(a, b);
        let q = libm::floor(t_hi / TWO_PI_HI);
        let (p, p_err) = two_prod(q, TWO_PI_HI);
        let r = (((t_hi - p) - p_err) + t_lo) - q * TWO_PI_LO;
        libm::sin(r)
    }

    #[test]
    fn the_reference_sine_agrees_with_libm_where_the_argument_is_exact() {
        // w dt = 1300 * 2^-13 is exact, and so is k w dt: libm's sin of it is the reference.
        let dt = 1.0 / 8192.0;
        for k in [0u64, 1, 7, 1023, 1024, 99_999, 12_345_678, 100_000_000] {
            let x = k as f64 * (1300.0 * dt);
            assert!(
                (exact_sin(k, 1300.0, dt) - libm::sin(x)).abs() < 1e-15,
                "k = {k}"
            );
        }
    }

    /// Runs the oscillator for `steps` steps and returns the largest `|sin - exact|` over every
    /// `every`-th step and every step of the last resync interval.
    fn oscillator_error(w: [f64; 2], dt: f64, steps: u64, every: u64) -> f64 {
        let d = Dither::new(dt, [1.0; 2], w, 0.1, 0.01, false, 2).unwrap();
        let mut phase = d.phase_at(0);
        let mut worst: f64 = 0.0;
        for k in 1..=steps {
            d.advance(&mut phase, k, 2);
            if k % every == 0 || k + Dither::<2>::RESYNC > steps {
                for i in 0..2 {
                    worst = worst.max((phase.sin[i] - exact_sin(k, w[i], dt)).abs());
                }
            }
        }
        worst
    }

    #[test]
    fn the_dither_stays_within_1e_12_of_the_sine_over_1e8_steps() {
        // The thesis' dt with the gradient's and the Newton controller's default frequencies,
        // and a dt for which w dt is exact.
        let a = oscillator_error([100.0, 1300.0], 1e-4, 100_000_000, 997);
        assert!(a < 1e-12, "dt = 1e-4: {a:e}");
        let b = oscillator_error([130.0, 1000.0], 1.0 / 8192.0, 100_000_000, 1009);
        assert!(b < 1e-12, "dt = 2^-13: {b:e}");
    }

    /// Runs `c` and a copy of it whose dither is the exact reference ([`Dither::phase_at`] at
    /// every step) for `steps` steps on the ch. 2.8 map from (-1.5, -1.5); returns the largest
    /// difference of the plant inputs over the run and the final estimate of the exact run.
    fn closed_loop_drift<C: crate::Controller + Clone>(
        c: &C,
        front: fn(&mut C) -> &mut DitherFront<2>,
        steps: u64,
    ) -> (f64, [f64; 2]) {
        let map = |x: &[f64; 2]| {
            let a = x[1] - x[0] * x[0];
            -(x[0] * x[0] + a * a)
        };
        let (mut fast, mut exact) = (c.clone(), c.clone());
        front(&mut exact).use_exact_phase();
        let (mut x, mut xe, mut u) = ([-1.5; 2], [-1.5; 2], [0.0; 2]);
        let mut worst: f64 = 0.0;
        for _ in 0..steps {
            fast.step(map(&x), &mut x, &mut u);
            exact.step(map(&xe), &mut xe, &mut u);
            for i in 0..2 {
                worst = worst.max((x[i] - xe[i]).abs());
            }
        }
        (worst, *front(&mut exact).estimate())
    }

    #[test]
    fn closed_loops_on_the_oscillator_stay_within_1e_11_of_the_exact_sine_over_1e7_steps() {
        // 1e7 steps of dt = 1e-4 (1000 s): each loop converges to the maximum at the origin
        // and stays there, so a sine error below 1e-12 (the test above) perturbs a contracting
        // loop and cannot accumulate; both inputs stay within 1e-11 of the exact-sine run at
        // every step.
        let steps = 10_000_000;
        let g = crate::GradientEsc::<2>::new(crate::GradientConfig::default()).unwrap();
        let (drift, end) = closed_loop_drift(&g, crate::GradientEsc::front_mut, steps);
        assert!(drift < 1e-11, "gradient: {drift:e}");
        assert!(
            end.iter().all(|v| v.abs() < 0.05),
            "gradient ends at {end:?}"
        );
        let n = crate::NewtonEsc::<2>::new(crate::NewtonConfig::default()).unwrap();
        let (drift, end) = closed_loop_drift(&n, crate::NewtonEsc::front_mut, steps);
        assert!(drift < 1e-11, "Newton: {drift:e}");
        assert!(end.iter().all(|v| v.abs() < 0.05), "Newton ends at {end:?}");
    }

    #[test]
    fn a_replayed_phase_is_the_one_a_run_reaches() {
        let d = Dither::new(1e-4, [0.05; 3], [100.0, 130.0, 171.0], 10.0, 0.01, false, 3).unwrap();
        let mut phase = d.phase_at(0);
        for k in 1..=5000u64 {
            d.advance(&mut phase, k, 3);
            if k % 311 == 0 || k % 1024 <= 1 || k % 1024 == 1023 {
                assert_eq!(d.phase_replayed(k), phase, "k = {k}");
            }
        }
        // Far out, and at the end of the clock, the replay stays bounded and finite.
        for k in [u64::MAX, u64::MAX - 1024, 1 << 53] {
            let p = d.phase_replayed(k);
            assert!(p.sin.iter().chain(&p.cos).all(|v| v.abs() <= 1.0 + 1e-12));
        }
    }

    /// Runs `cap` (a capacity above 3 running 3 inputs) and `exact` (an exact controller for 3)
    /// side by side, through `step` and, on every third step, `step_limited` with a box the run
    /// presses against; both must agree bit for bit at every step, and so must their snapshots.
    fn same_as_exact<A: crate::Controller, B: crate::Controller>(cap: &mut A, exact: &mut B) {
        let map = |x: &[f64]| -((x[0] - 0.3).powi(2) + (x[1] + 0.2).powi(2) + x[2] * x[2]);
        let (lo, hi, rate) = ([-1.6; 3], [0.2; 3], [50.0; 3]);
        let limits = crate::Limits::new(&lo, &hi, Some(&rate)).unwrap();
        let (mut xa, mut xb) = ([-1.5, 1.0, 0.5], [-1.5, 1.0, 0.5]);
        let (mut ua, mut ub) = ([0.0; 3], [0.0; 3]);
        for k in 0..3000 {
            let (a, b) = if k % 3 == 0 {
                (
                    cap.step_limited(map(&xa), &mut xa, &mut ua, &limits),
                    exact.step_limited(map(&xb), &mut xb, &mut ub, &limits),
                )
            } else {
                (
                    cap.step(map(&xa), &mut xa, &mut ua),
                    exact.step(map(&xb), &mut xb, &mut ub),
                )
            };
            assert_eq!(a, b, "step {k}");
            for i in 0..3 {
                assert_eq!(xa[i].to_bits(), xb[i].to_bits(), "step {k}, theta[{i}]");
                assert_eq!(ua[i].to_bits(), ub[i].to_bits(), "step {k}, u[{i}]");
            }
        }
        let (mut wa, mut wb) = ([0u64; 512], [0u64; 512]);
        let len = cap.save_state(&mut wa).unwrap();
        assert_eq!(len, exact.save_state(&mut wb).unwrap());
        assert_eq!(wa[..len], wb[..len]);
    }

    #[test]
    fn a_small_capacity_running_fewer_inputs_steps_as_the_exact_controller() {
        // Capacities up to 8 step a copy for n < N and take its state back: every part a step
        // changes must come back, or the runs part.
        use crate::{
            GradientConfig, GradientEsc, GradientUnitVectorEsc, NewtonConfig, NewtonEsc,
            NewtonUnitVectorEsc,
        };
        let g8 = GradientConfig::<8>::for_inputs(3);
        let g3 = GradientConfig::<3>::for_inputs(3);
        same_as_exact(
            &mut GradientEsc::<8>::with_inputs(g8, 3).unwrap(),
            &mut GradientEsc::<3>::new(g3).unwrap(),
        );
        same_as_exact(
            &mut GradientUnitVectorEsc::<4>::with_inputs(GradientConfig::<4>::for_inputs(3), 3)
                .unwrap(),
            &mut GradientUnitVectorEsc::<3>::new(g3).unwrap(),
        );
        let n8 = NewtonConfig::<8>::for_inputs(3);
        let n3 = NewtonConfig::<3>::for_inputs(3);
        same_as_exact(
            &mut NewtonEsc::<8>::with_inputs(n8, 3).unwrap(),
            &mut NewtonEsc::<3>::new(n3).unwrap(),
        );
        same_as_exact(
            &mut NewtonUnitVectorEsc::<5>::with_inputs(NewtonConfig::<5>::for_inputs(3), 3)
                .unwrap(),
            &mut NewtonUnitVectorEsc::<3>::new(n3).unwrap(),
        );
    }

    #[test]
    fn highpass_starts_at_zero_and_removes_a_constant() {
        let mut hp = HighPass::new(10.0, 1e-3);
        hp.begin(5.0);
        for _ in 0..100 {
            assert_eq!(hp.apply(5.0).0, 0.0);
        }
        assert_eq!(hp.low(), 5.0);
    }
}
