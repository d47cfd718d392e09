//! The number type a control law's arithmetic is written over: one run (`f64`) or `K` runs of
//! one configuration in lockstep (`[f64; K]`, one value per run). A law written over [`Lane`]
//! is the same source for a single controller and for the lanes of a sweep, and gives each lane
//! bit for bit what the single controller gives its run: every operation is the same
//! floating-point operation, lane by lane.
//!
//! For `[f64; K]` each operation is a loop over the lanes without a branch that differs between
//! them (a comparison gives a mask, a choice is a select), which the compiler turns into vector
//! instructions; for `f64` each is the plain operation.

use crate::math::{abs, sgn, sgn_sin_pi};

/// One value per run: `f64` for one run, `[f64; K]` for `K` runs.
pub(crate) trait Lane: Copy {
    /// The result of a comparison: `bool`, or one per lane.
    type Mask: Copy;
    /// Every lane `v`.
    fn splat(v: f64) -> Self;
    /// `self + o`.
    fn add(self, o: Self) -> Self;
    /// `self - o`.
    fn sub(self, o: Self) -> Self;
    /// `self * o`.
    fn mul(self, o: Self) -> Self;
    /// `self / o`.
    fn div(self, o: Self) -> Self;
    /// `-self`.
    fn neg(self) -> Self;
    /// `|self|`.
    fn abs(self) -> Self;
    /// `sgn(self)`, with `sgn(0) = 0`: the same `1`, `-1` or `+0` for every finite value.
    fn sgn(self) -> Self;
    /// `sgn(sin(pi self))`, without a `sin` (see `math::sgn_sin_pi`).
    fn sgn_sin_pi(self) -> Self;
    /// `sqrt(self)`, `libm`'s.
    fn sqrt(self) -> Self;
    /// `cos(self)`, `libm`'s.
    fn cos(self) -> Self;
    /// `sin(self)`, `libm`'s.
    fn sin(self) -> Self;
    /// `self >= o`.
    fn ge(self, o: Self) -> Self::Mask;
    /// `self > o`.
    fn gt(self, o: Self) -> Self::Mask;
    /// `a` where `m` holds, else `b`.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// [`Lane::select`] of two values on one mask: for `f64` one branch, as an `if` that sets
    /// both would be.
    #[inline(always)]
    fn select_pair(m: Self::Mask, a: (Self, Self), b: (Self, Self)) -> (Self, Self) {
        (Self::select(m, a.0, b.0), Self::select(m, a.1, b.1))
    }
}

impl Lane for f64 {
    type Mask = bool;
    #[inline(always)]
    fn splat(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        self + o
    }
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        self - o
    }
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        self * o
    }
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        self / o
    }
    #[inline(always)]
    fn neg(self) -> Self {
        -self
    }
    #[inline(always)]
    fn abs(self) -> Self {
        abs(self)
    }
    #[inline(always)]
    fn sgn(self) -> Self {
        sgn(self)
    }
    #[inline(always)]
    fn sgn_sin_pi(self) -> Self {
        sgn_sin_pi(self)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        libm::sqrt(self)
    }
    #[inline(always)]
    fn cos(self) -> Self {
        libm::cos(self)
    }
    #[inline(always)]
    fn sin(self) -> Self {
        libm::sin(self)
    }
    #[inline(always)]
    fn ge(self, o: Self) -> bool {
        self >= o
    }
    #[inline(always)]
    fn gt(self, o: Self) -> bool {
        self > o
    }
    #[inline(always)]
    fn select(m: bool, a: Self, b: Self) -> Self {
        if m {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn select_pair(m: bool, a: (Self, Self), b: (Self, Self)) -> (Self, Self) {
        if m {
            a
        } else {
            b
        }
    }
}

/// [`sgn`] as arithmetic on two comparisons, so that a loop over lanes has no branch.
#[inline(always)]
fn sgn_select(v: f64) -> f64 {
    let plus = if v > 0.0 { 1.0 } else { 0.0 };
    let minus = if v < 0.0 { 1.0 } else { 0.0 };
    plus - minus
}

impl<const K: usize> Lane for [f64; K] {
    type Mask = [bool; K];
    #[inline(always)]
    fn splat(v: f64) -> Self {
        [v; K]
    }
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        core::array::from_fn(|j| self[j] + o[j])
    }
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        core::array::from_fn(|j| self[j] - o[j])
    }
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        core::array::from_fn(|j| self[j] * o[j])
    }
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        core::array::from_fn(|j| self[j] / o[j])
    }
    #[inline(always)]
    fn neg(self) -> Self {
        core::array::from_fn(|j| -self[j])
    }
    #[inline(always)]
    fn abs(self) -> Self {
        core::array::from_fn(|j| abs(self[j]))
    }
    #[inline(always)]
    fn sgn(self) -> Self {
        core::array::from_fn(|j| sgn_select(self[j]))
    }
    #[inline(always)]
    fn sgn_sin_pi(self) -> Self {
        core::array::from_fn(|j| sgn_sin_pi(self[j]))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        core::array::from_fn(|j| libm::sqrt(self[j]))
    }
    #[inline(always)]
    fn cos(self) -> Self {
        core::array::from_fn(|j| libm::cos(self[j]))
    }
    #[inline(always)]
    fn sin(self) -> Self {
        core::array::from_fn(|j| libm::sin(self[j]))
    }
    #[inline(always)]
    fn ge(self, o: Self) -> [bool; K] {
        core::array::from_fn(|j| self[j] >= o[j])
    }
    #[inline(always)]
    fn gt(self, o: Self) -> [bool; K] {
        core::array::from_fn(|j| self[j] > o[j])
    }
    #[inline(always)]
    fn select(m: [bool; K], a: Self, b: Self) -> Self {
        core::array::from_fn(|j| if m[j] { a[j] } else { b[j] })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_branch_free_sign_is_sgn() {
        for v in [-2.5, -1e-300, -0.0, 0.0, 1e-300, 3.0, f64::MAX, f64::MIN] {
            assert_eq!(<[f64; 1]>::sgn([v])[0].to_bits(), sgn(v).to_bits(), "{v}");
        }
    }

    #[test]
    fn each_lane_is_the_scalar_operation() {
        let a = [1.5, -0.25, 0.0, -3.0];
        let b = [0.5, -0.25, -2.0, 7.0];
        let lanes = [
            a.add(b),
            a.sub(b),
            a.mul(b),
            a.div(b),
            a.neg(),
            a.abs(),
            a.sgn(),
            a.sgn_sin_pi(),
            <[f64; 4]>::select(a.ge(b), a, b),
        ];
        for j in 0..4 {
            let (x, y) = (a[j], b[j]);
            let single = [
                x.add(y),
                x.sub(y),
                x.mul(y),
                x.div(y),
                x.neg(),
                Lane::abs(x),
                Lane::sgn(x),
                Lane::sgn_sin_pi(x),
                f64::select(x.ge(y), x, y),
            ];
            for (l, s) in lanes.iter().zip(single) {
                assert_eq!(l[j].to_bits(), s.to_bits(), "lane {j}");
            }
        }
    }
}
