//! Scalar helpers that `core` lacks without `std`.

/// `sgn(0) = 0`, as the thesis uses it.
#[inline(always)]
#[must_use]
pub(crate) fn sgn(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}

#[inline(always)]
#[must_use]
pub(crate) fn abs(v: f64) -> f64 {
    f64::from_bits(v.to_bits() & !(1u64 << 63))
}

/// Sets every rate in `u` to zero, with plain stores for the few inputs a plant usually has
/// (a call to `memset` for two numbers costs more than the rest of a step's bookkeeping).
#[inline(always)]
pub(crate) fn clear(u: &mut [f64]) {
    match u {
        [] => {}
        [a] => *a = 0.0,
        [a, b] => (*a, *b) = (0.0, 0.0),
        [a, b, c] => (*a, *b, *c) = (0.0, 0.0, 0.0),
        [a, b, c, d] => (*a, *b, *c, *d) = (0.0, 0.0, 0.0, 0.0),
        _ => u.fill(0.0),
    }
}

/// `k dt`, the time of step `k`, for `k` below `2^63` (a run of that many steps is out of
/// reach): the top bit cleared, `k` converts as a signed integer, one instruction on common
/// targets where an unsigned conversion takes six.
#[inline(always)]
#[must_use]
pub fn step_time(k: u64, dt: f64) -> f64 {
    #[allow(clippy::cast_possible_wrap)]
    let k = (k & (u64::MAX >> 1)) as i64;
    k as f64 * dt
}

/// `sgn(sin(pi * x))` without a `sin`: on `(k, k + 1)` the sine has the sign `(-1)^k`, and it is
/// zero at the integers.
///
/// `floor` and the parity come from one truncating conversion (a single instruction on common
/// targets, where `libm::floor` and `fmod` are software loops). Beyond `|x| = 2^62` every `f64` is
/// an even integer, where the sine is taken as zero.
#[inline(always)]
#[must_use]
pub(crate) fn sgn_sin_pi(x: f64) -> f64 {
    const LIMIT: f64 = 4_611_686_018_427_387_904.0; // 2^62
                                                    // NaN fails the comparison too.
    if abs(x) >= LIMIT || x.is_nan() {
        return 0.0;
    }
    let mut k = x as i64;
    if (k as f64) > x {
        k -= 1;
    }
    if k as f64 == x {
        0.0
    } else if k & 1 == 0 {
        1.0
    } else {
        -1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_time_is_the_unsigned_product_below_2_63() {
        let dt = 1e-4;
        let ks = [
            0,
            1,
            7,
            200_000,
            (1 << 53) - 1,
            1 << 53,
            (1 << 53) + 1,
            1 << 62,
            i64::MAX as u64,
        ];
        for k in ks {
            assert_eq!(
                step_time(k, dt).to_bits(),
                (k as f64 * dt).to_bits(),
                "k = {k}"
            );
        }
    }

    #[test]
    fn clear_zeroes_every_length() {
        for n in 0..9 {
            let mut u = [1.5; 8];
            let len = n.min(8);
            clear(&mut u[..len]);
            assert!(u[..len].iter().all(|&v| v == 0.0), "n = {n}");
            assert!(
                u[len..].iter().all(|&v| v == 1.5),
                "n = {n}: past the slice"
            );
        }
    }

    #[test]
    fn sgn_sin_pi_matches_the_sine() {
        let mut x = -7.3;
        while x < 7.3 {
            let s = libm::sin(core::f64::consts::PI * x);
            assert_eq!(sgn_sin_pi(x), sgn(s), "x = {x}");
            x += 0.0137;
        }
        assert_eq!(sgn_sin_pi(3.0), 0.0);
        assert_eq!(sgn_sin_pi(-2.0), 0.0);
        assert_eq!(sgn_sin_pi(-0.5), -1.0);
        assert_eq!(sgn_sin_pi(-1.5), 1.0);
        assert_eq!(sgn_sin_pi(1e300), 0.0);
        assert_eq!(sgn_sin_pi(f64::NAN), 0.0);
        // Near the integers, on both sides.
        for k in [-1_000_001.0, -3.0, 0.0, 7.0, 123_456_789.0_f64] {
            let below = k - 1e-7;
            let above = k + 1e-7;
            assert_eq!(
                sgn_sin_pi(below),
                sgn(libm::sin(core::f64::consts::PI * (below - k)))
                    * if (k as i64) % 2 == 0 { 1.0 } else { -1.0 }
            );
            assert_eq!(
                sgn_sin_pi(above),
                if (k as i64) % 2 == 0 { 1.0 } else { -1.0 }
            );
        }
    }

    #[test]
    fn abs_and_sgn() {
        assert_eq!(abs(-2.5), 2.5);
        assert_eq!(sgn(-0.0), 0.0);
        assert_eq!(sgn(1e-300), 1.0);
    }
}
