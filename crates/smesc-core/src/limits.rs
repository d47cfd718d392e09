//! Hard bounds and rate limits on the plant inputs, enforced inside the step.
//!
//! The controllers hold no heap and the sliding-mode ones work for any `n`, so the limits are
//! borrowed from the caller for each step ([`Controller::step_limited`](crate::Controller::step_limited)):
//! a [`Limits`] is three slices checked once by [`Limits::new`], cheap to copy, and free to
//! change between steps (a schedule of bounds, say). Plain `step` is the same step with no
//! limits: its code path has no trace of them, so it costs what it did before.
//!
//! What every method guarantees, for a step with a finite measurement and a finite `theta`:
//!
//! - an input inside its box `[lower_i, upper_i]` stays inside it;
//! - an input outside its box (a start outside, or bounds moved by the caller) moves straight
//!   towards it, by at most `max_rate_i dt`, and never away from it; without a rate limit it
//!   lands on the bound at once;
//! - `|theta_i(k+1) - theta_i(k)| <= max_rate_i dt`, compared in `f64` as written;
//! - the reported rates `u` (and [`Step::u`](crate::Step::u)) are the rates actually applied,
//!   `|u_i| <= max_rate_i`.
//!
//! A step with a non-finite measurement moves nothing, as without limits.
//!
//! What each method does at a bound is described at [`Controller::step_limited`](crate::Controller::step_limited).

use crate::error::ConfigError;
use crate::lane::Lane;
use crate::math::abs;

/// Per-input hard bounds and optional rate limits, borrowed from the caller.
///
/// `lower[i] <= upper[i]`; `-inf` as a lower or `+inf` as an upper bound leaves that side
/// open, and equal bounds pin the input. `max_rate[i] > 0` bounds `|d theta_i / dt|`; `+inf`
/// leaves that input's rate free, and `None` every input's. Built only by [`Limits::new`], so a
/// `Limits` in hand is valid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits<'a> {
    lower: &'a [f64],
    upper: &'a [f64],
    max_rate: Option<&'a [f64]>,
}

impl<'a> Limits<'a> {
    /// Checks the limits: the three slices of one length `n >= 1`, no NaN, `lower[i]` not
    /// `+inf`, `upper[i]` not `-inf`, `lower[i] <= upper[i]`, `max_rate[i] > 0` (`+inf`
    /// allowed).
    ///
    /// # Errors
    /// [`ConfigError::NoInputs`] for empty slices, [`ConfigError::LengthMismatch`] naming
    /// `upper` or `max_rate`, [`ConfigError::InvalidElement`] naming `lower`, `upper` or
    /// `max_rate` and the index.
    pub fn new(
        lower: &'a [f64],
        upper: &'a [f64],
        max_rate: Option<&'a [f64]>,
    ) -> Result<Self, ConfigError> {
        let n = lower.len();
        if n == 0 {
            return Err(ConfigError::NoInputs);
        }
        if upper.len() != n {
            return Err(ConfigError::LengthMismatch {
                name: "upper",
                expected: n,
                got: upper.len(),
            });
        }
        for (index, (&lo, &hi)) in lower.iter().zip(upper).enumerate() {
            if lo.is_nan() || lo == f64::INFINITY {
                return Err(ConfigError::InvalidElement {
                    name: "lower",
                    index,
                    value: lo,
                    allowed: "must be a number or -inf (no lower bound)",
                });
            }
            if hi.is_nan() || hi == f64::NEG_INFINITY {
                return Err(ConfigError::InvalidElement {
                    name: "upper",
                    index,
                    value: hi,
                    allowed: "must be a number or +inf (no upper bound)",
                });
            }
            if lo > hi {
                return Err(ConfigError::InvalidElement {
                    name: "lower",
                    index,
                    value: lo,
                    allowed: "must be <= upper[index]",
                });
            }
        }
        if let Some(rate) = max_rate {
            if rate.len() != n {
                return Err(ConfigError::LengthMismatch {
                    name: "max_rate",
                    expected: n,
                    got: rate.len(),
                });
            }
            for (index, &r) in rate.iter().enumerate() {
                if r.is_nan() || r <= 0.0 {
                    return Err(ConfigError::InvalidElement {
                        name: "max_rate",
                        index,
                        value: r,
                        allowed: "must be > 0 (+inf for no limit)",
                    });
                }
            }
        }
        Ok(Self {
            lower,
            upper,
            max_rate,
        })
    }

    /// Number of inputs the limits are for.
    #[must_use]
    pub fn inputs(&self) -> usize {
        self.lower.len()
    }

    /// The lower bounds.
    #[must_use]
    pub fn lower(&self) -> &'a [f64] {
        self.lower
    }

    /// The upper bounds.
    #[must_use]
    pub fn upper(&self) -> &'a [f64] {
        self.upper
    }

    /// The rate limits, if any.
    #[must_use]
    pub fn max_rate(&self) -> Option<&'a [f64]> {
        self.max_rate
    }

    /// Whether every input of `theta` lies in its box (`false` if the length differs).
    #[must_use]
    pub fn contains(&self, theta: &[f64]) -> bool {
        theta.len() == self.lower.len()
            && theta
                .iter()
                .zip(self.lower.iter().zip(self.upper))
                .all(|(&t, (&lo, &hi))| lo <= t && t <= hi)
    }

    /// `(lower, upper, max_rate)` of input `i`; an index past the end (never used) gives an
    /// open box.
    #[inline(always)]
    pub(crate) fn of(&self, i: usize) -> (f64, f64, f64) {
        let lo = self.lower.get(i).copied().unwrap_or(f64::NEG_INFINITY);
        let hi = self.upper.get(i).copied().unwrap_or(f64::INFINITY);
        let rate = match self.max_rate {
            Some(r) => r.get(i).copied().unwrap_or(f64::INFINITY),
            None => f64::INFINITY,
        };
        (lo, hi, rate)
    }
}

/// `x` clamped to `[lo, hi]` (NaN stays NaN).
#[inline(always)]
pub(crate) fn clamp(x: f64, lo: f64, hi: f64) -> f64 {
    if x < lo {
        lo
    } else if x > hi {
        hi
    } else {
        x
    }
}

/// The neighbouring `f64` of a finite `x` on the side of `target`.
#[inline]
fn toward(x: f64, target: f64) -> f64 {
    if x == target || !x.is_finite() {
        return x;
    }
    let bits = x.to_bits();
    let up = target > x;
    let next = if x == 0.0 {
        // The smallest subnormal of the right sign.
        if up {
            1
        } else {
            (1 << 63) | 1
        }
    } else if (x > 0.0) == up {
        bits + 1
    } else {
        bits - 1
    };
    f64::from_bits(next)
}

/// Moves `from` towards `to` by at most `step` (>= 0; `+inf` for no limit), so that the
/// computed `|result - from| <= step` holds exactly, not only up to the rounding of
/// `from + step`.
#[inline]
pub(crate) fn slew(from: f64, to: f64, step: f64) -> f64 {
    if abs(to - from) <= step {
        return to;
    }
    let mut next = if to > from { from + step } else { from - step };
    // `from + step` may round away from `from`; a few ulps back are always enough.
    let mut guard = 0;
    while abs(next - from) > step && guard < 8 {
        next = toward(next, from);
        guard += 1;
    }
    next
}

/// How a step moves an input: freely (plain `step`) or within [`Limits`] (`step_limited`).
/// Both are inlined into the step, so the free one compiles to `theta += dt * u` as before.
pub(crate) trait Limiter: Copy {
    /// Moves the active input of a sliding-mode controller by the law's rate `ui` and returns
    /// the rate applied.
    fn advance(&self, i: usize, theta: &mut f64, ui: f64, dt: f64) -> f64;

    /// Moves every other input that lies outside its box towards it, writing the rate it moved
    /// at into `u` (zero for the free limiter, which does nothing).
    fn settle(&self, theta: &mut [f64], u: &mut [f64], active: usize, dt: f64);

    /// The dither baselines' estimate: `theta_hat_i + dt u_i`, kept where the dither fits in
    /// the box; returns the new estimate and the rate applied.
    fn estimate(&self, i: usize, theta_hat: f64, ui: f64, dt: f64, amplitude: f64) -> (f64, f64);

    /// The dither baselines' plant input: `target` clipped to the box and reached from the
    /// previous input `from` within the rate limit.
    fn input(&self, i: usize, from: f64, target: f64, dt: f64) -> f64;

    /// Whether the estimate `theta_hat_i` is held by its bound against a rate `ui`: at the
    /// lower end of its range with `ui < 0`, at the upper with `ui > 0`, or pinned in a box
    /// narrower than the dither. Always `false` without limits.
    fn holds(&self, i: usize, theta_hat: f64, ui: f64, amplitude: f64) -> bool;
}

/// No limits: plain `step`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Free;

/// One forward-Euler step `x + dt u` of an input or an estimate, for one run or for lanes.
#[inline(always)]
pub(crate) fn euler<L: Lane>(x: L, u: L, dt: f64) -> L {
    x.add(L::splat(dt).mul(u))
}

impl Limiter for Free {
    #[inline(always)]
    fn advance(&self, _: usize, theta: &mut f64, ui: f64, dt: f64) -> f64 {
        *theta = euler(*theta, ui, dt);
        ui
    }

    #[inline(always)]
    fn settle(&self, _: &mut [f64], _: &mut [f64], _: usize, _: f64) {}

    #[inline(always)]
    fn estimate(&self, _: usize, theta_hat: f64, ui: f64, dt: f64, _: f64) -> (f64, f64) {
        (euler(theta_hat, ui, dt), ui)
    }

    #[inline(always)]
    fn input(&self, _: usize, _: f64, target: f64, _: f64) -> f64 {
        target
    }

    #[inline(always)]
    fn holds(&self, _: usize, _: f64, _: f64, _: f64) -> bool {
        false
    }
}

impl Limiter for &Limits<'_> {
    #[inline]
    fn advance(&self, i: usize, theta: &mut f64, ui: f64, dt: f64) -> f64 {
        let (lo, hi, rate) = self.of(i);
        let from = *theta;
        // A rate that is not a number (a gain that overflowed on an absurd measurement) moves
        // nothing; an infinite one is clipped like any other.
        let uc = if ui.is_nan() {
            0.0
        } else {
            clamp(ui, -rate, rate)
        };
        let free = from + dt * uc;
        let next = slew(from, clamp(free, lo, hi), rate * dt);
        *theta = next;
        if next == free {
            uc
        } else {
            clamp((next - from) / dt, -rate, rate)
        }
    }

    #[inline]
    fn settle(&self, theta: &mut [f64], u: &mut [f64], active: usize, dt: f64) {
        for (i, (th, ui)) in theta.iter_mut().zip(u.iter_mut()).enumerate() {
            let (lo, hi, rate) = self.of(i);
            if i == active || (lo <= *th && *th <= hi) {
                continue;
            }
            let from = *th;
            let next = slew(from, clamp(from, lo, hi), rate * dt);
            *th = next;
            *ui = clamp((next - from) / dt, -rate, rate);
        }
    }

    #[inline]
    fn estimate(&self, i: usize, theta_hat: f64, ui: f64, dt: f64, amplitude: f64) -> (f64, f64) {
        let (lo, hi, _) = self.of(i);
        let mut free = theta_hat + dt * ui;
        if free.is_nan() {
            // See `advance`: a rate that is not a number holds the estimate.
            free = theta_hat;
        }
        // Anti-windup: the estimate stays where the whole dither fits in the box, or in the
        // middle of a box narrower than the dither.
        let next = if hi - lo >= 2.0 * amplitude {
            clamp(free, lo + amplitude, hi - amplitude)
        } else {
            0.5 * lo + 0.5 * hi
        };
        if next == theta_hat + dt * ui {
            (next, ui)
        } else {
            (next, (next - theta_hat) / dt)
        }
    }

    #[inline]
    fn input(&self, i: usize, from: f64, target: f64, dt: f64) -> f64 {
        let (lo, hi, rate) = self.of(i);
        let target = if target.is_nan() { from } else { target };
        slew(from, clamp(target, lo, hi), rate * dt)
    }

    #[inline]
    fn holds(&self, i: usize, theta_hat: f64, ui: f64, amplitude: f64) -> bool {
        let (lo, hi, _) = self.of(i);
        if hi - lo < 2.0 * amplitude {
            return true;
        }
        (ui < 0.0 && theta_hat <= lo + amplitude) || (ui > 0.0 && theta_hat >= hi - amplitude)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slew_never_exceeds_its_step_even_after_rounding() {
        // 1e6 + 1e-7 rounds: the computed difference would exceed 1e-7 by a fraction of an ulp.
        for (from, to, step) in [
            (1e6, 2e6, 1e-7),
            (-1e6, -2e6, 3e-7),
            (0.1, 0.7, 0.2),
            (1.0, -1.0, 1e-3),
            (5.0, 5.0, 1.0),
            (0.0, 1.0, 5e-324),
        ] {
            let got = slew(from, to, step);
            assert!(abs(got - from) <= step, "{from} -> {to} by {step}: {got}");
            assert!(
                (got - from) * (to - from) >= 0.0,
                "moves towards the target"
            );
        }
        assert_eq!(slew(0.1, 0.2, f64::INFINITY), 0.2);
        assert_eq!(slew(0.1, 0.2, 0.5), 0.2);
    }

    #[test]
    fn toward_steps_one_ulp() {
        assert_eq!(toward(1.0, 2.0), 1.0 + f64::EPSILON);
        assert_eq!(toward(1.0, 0.0), 1.0 - f64::EPSILON / 2.0);
        assert_eq!(toward(-1.0, 0.0), -1.0 + f64::EPSILON / 2.0);
        assert_eq!(toward(0.0, -1.0), -5e-324);
        assert_eq!(toward(0.0, 1.0), 5e-324);
    }

    #[test]
    fn the_free_limiter_is_the_plain_integrator() {
        let mut th = 0.3;
        assert_eq!(Free.advance(0, &mut th, 5.0, 1e-4), 5.0);
        assert_eq!(th, 0.3 + 1e-4 * 5.0);
        // And infinite limits act as none, bit for bit.
        let (lo, hi) = ([f64::NEG_INFINITY], [f64::INFINITY]);
        let l = Limits::new(&lo, &hi, None).unwrap();
        let mut a = 0.3;
        assert_eq!((&l).advance(0, &mut a, 5.0, 1e-4), 5.0);
        assert_eq!(a.to_bits(), th.to_bits());
    }
}
