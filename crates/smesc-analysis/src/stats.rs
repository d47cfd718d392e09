//! Order statistics shared by the studies: the sweep's reach-time median and 90th percentile,
//! the benchmark suite's step and error medians.

/// The `q`-quantile (`0 <= q <= 1`) of values sorted ascending, `None` for no value.
///
/// The definition is linear interpolation between closest ranks (Hyndman and Fan's type 7, the
/// default of R's `quantile` and of numpy's `percentile`): with `m` values, position
/// `h = q (m - 1)` and `lo = floor(h)`, the quantile is `v[lo] + (h - lo) (v[lo + 1] - v[lo])`.
/// A median of an even count is so the mean of the two middle values. A position that falls
/// on a value, or between two equal values, gives that value (also an infinite one, where the
/// formula would give NaN); between a finite and an infinite value it gives the infinity.
#[must_use]
pub fn quantile(sorted: &[f64], q: f64) -> Option<f64> {
    if sorted.is_empty() {
        return None;
    }
    let pos = q.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    let (a, b) = (sorted[lo], sorted[hi]);
    let frac = pos - lo as f64;
    Some(if frac == 0.0 || a == b {
        a
    } else {
        a + (b - a) * frac
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_interpolate_between_closest_ranks() {
        let v = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile(&v, 0.5), Some(2.5));
        assert_eq!(quantile(&v, 0.0), Some(1.0));
        assert_eq!(quantile(&v, 1.0), Some(4.0));
        // h = 0.9 * 3 = 2.7: 3 + 0.7 * (4 - 3).
        assert!((quantile(&v, 0.9).unwrap() - 3.7).abs() < 1e-12);
        assert_eq!(quantile(&[7.0], 0.9), Some(7.0));
        assert_eq!(quantile(&[], 0.5), None);
        // As numpy.percentile([10, 20, 40], 25): 10 + 0.5 * 10.
        assert_eq!(quantile(&[10.0, 20.0, 40.0], 0.25), Some(15.0));
    }

    #[test]
    fn infinite_values_give_infinity_not_nan() {
        let inf = f64::INFINITY;
        assert_eq!(quantile(&[2.0, inf, inf], 0.75), Some(inf));
        assert_eq!(quantile(&[2.0, inf], 0.5), Some(inf));
        assert_eq!(quantile(&[2.0, inf], 0.0), Some(2.0));
        assert_eq!(quantile(&[-inf, -inf, 1.0], 0.25), Some(-inf));
    }
}
