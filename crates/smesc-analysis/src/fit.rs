//! Least-squares fits: power laws `y = C x^k` on a log-log scale, straight lines and parabolas.
//!
//! For the residual-oscillation scaling study: Theorem 1 (thesis ch. 2.7) claims oscillations
//! of `O(mu^2)` for the monitoring-function method, and ch. 3 claims `O(eps)` for periodic
//! switching; fitting measured amplitudes against `mu` (or `eps`) gives the exponent `k`.
//!
//! The fit is ordinary least squares of `ln y = ln C + k ln x`:
//!
//! ```text
//! k = S_xy / S_xx,   ln C = mean(ln y) - k mean(ln x),   r^2 = 1 - SS_res / SS_tot
//! ```
//!
//! with `S_xy = sum (ln x - mean ln x)(ln y - mean ln y)`, `S_xx` likewise, and `SS_res`,
//! `SS_tot` the residual and total sums of squares of `ln y`. When all `y` are equal
//! (`SS_tot = 0`) the fit is exact and `r^2 = 1`.

use serde::{Deserialize, Serialize};

use crate::error::FitError;

/// A fitted power law `y = c x^k`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PowerLawFit {
    /// The exponent `k` (slope on the log-log scale).
    pub k: f64,
    /// The prefactor `C`.
    pub c: f64,
    /// Coefficient of determination of the fit of `ln y`.
    pub r_squared: f64,
    /// Number of points fitted.
    pub n: usize,
}

impl PowerLawFit {
    /// `C x^k`.
    pub fn predict(&self, x: f64) -> f64 {
        self.c * x.powf(self.k)
    }
}

/// Fits `y = C x^k` to the points `(x[i], y[i])`.
///
/// Errors if the lengths differ, there are fewer than 2 points, a value is not finite and
/// strictly positive, or all `x` are equal.
pub fn fit_power_law(x: &[f64], y: &[f64]) -> Result<PowerLawFit, FitError> {
    if x.len() != y.len() {
        return Err(FitError::LengthMismatch {
            x: x.len(),
            y: y.len(),
        });
    }
    let n = x.len();
    if n < 2 {
        return Err(FitError::TooFewPoints { n });
    }
    for (index, (&xi, &yi)) in x.iter().zip(y).enumerate() {
        let ok = |v: f64| v.is_finite() && v > 0.0;
        if !ok(xi) || !ok(yi) {
            return Err(FitError::NonPositive {
                index,
                x: xi,
                y: yi,
            });
        }
    }
    let logs = || x.iter().zip(y).map(|(xi, yi)| (xi.ln(), yi.ln()));
    let nf = n as f64;
    let (sx, sy) = logs().fold((0.0, 0.0), |(a, b), (lx, ly)| (a + lx, b + ly));
    let (mx, my) = (sx / nf, sy / nf);
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for (lx, ly) in logs() {
        let (dx, dy) = (lx - mx, ly - my);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    if sxx == 0.0 {
        return Err(FitError::DegenerateX);
    }
    let k = sxy / sxx;
    let ln_c = my - k * mx;
    let ss_res: f64 = logs()
        .map(|(lx, ly)| {
            let r = ly - (ln_c + k * lx);
            r * r
        })
        .sum();
    let r_squared = if syy == 0.0 {
        1.0
    } else {
        (1.0 - ss_res / syy).clamp(0.0, 1.0)
    };
    Ok(PowerLawFit {
        k,
        c: ln_c.exp(),
        r_squared,
        n,
    })
}

/// A fitted straight line `y = slope x + intercept`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LineFit {
    /// The slope.
    pub slope: f64,
    /// The value at `x = 0`.
    pub intercept: f64,
}

/// Least-squares line through the points `(x[i], y[i])`:
/// `slope = S_xy / S_xx`, `intercept = mean(y) - slope mean(x)`.
///
/// `None` if the lengths differ, there is no point, or all `x` are equal (`S_xx = 0`, which
/// includes a single point). A NaN anywhere gives NaN coefficients, not `None`.
#[must_use]
pub fn fit_line(x: &[f64], y: &[f64]) -> Option<LineFit> {
    if x.len() != y.len() || x.is_empty() {
        return None;
    }
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut sxx, mut sxy) = (0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        sxx += (a - mx) * (a - mx);
        sxy += (a - mx) * (b - my);
    }
    (sxx > 0.0).then(|| {
        let slope = sxy / sxx;
        LineFit {
            slope,
            intercept: my - slope * mx,
        }
    })
}

/// A fitted parabola `y = y_opt + q (x - x_opt)^2`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParabolaFit {
    /// The vertex' `x`: the directional optimum `x*` when the data is an objective along one
    /// input.
    pub x_opt: f64,
    /// The vertex' `y`.
    pub y_opt: f64,
    /// The coefficient of `x^2`: negative for a maximum, positive for a minimum.
    pub q: f64,
}

impl ParabolaFit {
    /// The curvature `c^2 = |q|` of `y~ = c^2 x~^2` (thesis ch. 2.7).
    #[must_use]
    pub fn c2(&self) -> f64 {
        self.q.abs()
    }
}

/// Least-squares parabola `y = a + b x + q x^2` through the points `(x[i], y[i])`, returned in
/// vertex form.
///
/// `x` is centred on its mean before the 3 x 3 normal equations are solved (with partial
/// pivoting), so that a narrow oscillation far from `x = 0` stays well conditioned. `None` with
/// fewer than 5 points or different lengths, when the normal equations are singular (fewer
/// than three distinct `x`), or when `q` comes out zero or not finite (a straight line, or a
/// NaN in the data).
#[must_use]
pub fn fit_parabola(x: &[f64], y: &[f64]) -> Option<ParabolaFit> {
    if x.len() != y.len() || x.len() < 5 {
        return None;
    }
    let n = x.len() as f64;
    let mx = x.iter().sum::<f64>() / n;
    // Power sums s[k] = sum d^k (k = 0..4) and t[k] = sum d^k y (k = 0..2), d = x - mean(x).
    let mut s = [0.0f64; 5];
    let mut t = [0.0f64; 3];
    for (&xi, &yi) in x.iter().zip(y) {
        let d = xi - mx;
        let mut p = 1.0;
        for k in 0..5 {
            s[k] += p;
            if k < 3 {
                t[k] += p * yi;
            }
            p *= d;
        }
    }
    let m = [[s[0], s[1], s[2]], [s[1], s[2], s[3]], [s[2], s[3], s[4]]];
    let [a, b, q] = solve3(m, t)?;
    if q == 0.0 || !q.is_finite() {
        return None;
    }
    let xs = -b / (2.0 * q);
    Some(ParabolaFit {
        x_opt: xs + mx,
        y_opt: a + b * xs + q * xs * xs,
        q,
    })
}

/// Solves `m x = v` by LU decomposition with partial pivoting (nalgebra's); `None` for a
/// singular system, one whose pivot is zero or below `1e-300` in magnitude.
fn solve3(m: [[f64; 3]; 3], v: [f64; 3]) -> Option<[f64; 3]> {
    let lu = nalgebra::Matrix3::from_fn(|r, c| m[r][c]).lu();
    if lu
        .u()
        .diagonal()
        .iter()
        .any(|p| p.abs() < 1e-300 || p.is_nan())
    {
        return None;
    }
    let x = lu.solve(&nalgebra::Vector3::from(v))?;
    Some([x[0], x[1], x[2]])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_3x3_solver_solves_a_regular_system_and_refuses_a_singular_one() {
        // x = (1, -2, 0.5); the first pivot is 0, so rows must be swapped.
        let m = [[0.0, 2.0, 1.0], [1.0, 1.0, 1.0], [4.0, -1.0, 2.0]];
        let x = solve3(m, [-3.5, -0.5, 7.0]).unwrap();
        for (got, want) in x.iter().zip([1.0, -2.0, 0.5]) {
            assert!((got - want).abs() < 1e-14, "{x:?}");
        }
        // The third row twice the first; rows that differ by a factor only.
        let singular = [[1.0, 2.0, 3.0], [0.0, 1.0, 4.0], [2.0, 4.0, 6.0]];
        assert_eq!(solve3(singular, [1.0, 2.0, 3.0]), None);
        let rank_one = [[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.5, 1.0, 1.5]];
        assert_eq!(solve3(rank_one, [1.0, 2.0, 3.0]), None);
        assert_eq!(solve3([[0.0; 3]; 3], [0.0; 3]), None);
        // Five samples at one x: the normal system is singular, so there is no fit.
        assert!(fit_parabola(&[1.0; 5], &[0.0, 1.0, 2.0, 3.0, 4.0]).is_none());
        let x = [-2.0, -1.0, 0.0, 1.0, 2.0, 3.0];
        let y: Vec<f64> = x
            .iter()
            .map(|v: &f64| 1.0 - 0.5 * (v - 0.7).powi(2))
            .collect();
        let fit = fit_parabola(&x, &y).unwrap();
        assert!((fit.x_opt - 0.7).abs() < 1e-12 && (fit.y_opt - 1.0).abs() < 1e-12);
        assert!((fit.q + 0.5).abs() < 1e-12);
    }

    #[test]
    fn exact_power_laws() {
        let x: Vec<f64> = (1..=8).map(|i| 0.025 * f64::from(i)).collect();
        for &(c, k) in &[
            (1.0, 2.0),
            (0.37, 1.0),
            (12.5, -0.5),
            (3.0, 0.0),
            (2e-3, 3.7),
        ] {
            let y: Vec<f64> = x.iter().map(|&xi| c * xi.powf(k)).collect();
            let fit = fit_power_law(&x, &y).unwrap();
            assert!((fit.k - k).abs() < 1e-12, "k {} vs {k}", fit.k);
            assert!((fit.c / c - 1.0).abs() < 1e-12, "C {} vs {c}", fit.c);
            assert!((fit.r_squared - 1.0).abs() < 1e-12);
            assert_eq!(fit.n, 8);
            assert!((fit.predict(0.3) / (c * 0.3f64.powf(k)) - 1.0).abs() < 1e-12);
        }
    }

    /// Multiplicative noise of +-5 % (a fixed pseudo-random sequence) on `y = 0.8 x^2` over
    /// two decades: the exponent comes back within 0.02 and `r^2 > 0.999`.
    #[test]
    fn noisy_power_law() {
        let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut noise = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let x: Vec<f64> = (0..40)
            .map(|i| 0.01 * 10f64.powf(f64::from(i) / 19.5))
            .collect();
        let y: Vec<f64> = x
            .iter()
            .map(|&xi| 0.8 * xi * xi * (1.0 + 0.05 * noise()))
            .collect();
        let fit = fit_power_law(&x, &y).unwrap();
        assert!((fit.k - 2.0).abs() < 0.02, "k = {}", fit.k);
        assert!((fit.c / 0.8 - 1.0).abs() < 0.05, "C = {}", fit.c);
        assert!(
            fit.r_squared > 0.999 && fit.r_squared < 1.0,
            "{}",
            fit.r_squared
        );
    }

    /// The three mu of the independent simulation's monitoring-method residual (y peak-to-peak
    /// 0.003, 0.013, 0.022 for mu = 0.05, 0.1, 0.2): closer to linear than quadratic.
    #[test]
    fn residual_study_numbers() {
        let fit = fit_power_law(&[0.05, 0.1, 0.2], &[0.003, 0.013, 0.022]).unwrap();
        assert!((fit.k - 1.44).abs() < 0.01, "k = {}", fit.k);
        assert!(
            fit.r_squared > 0.9 && fit.r_squared < 0.95,
            "{}",
            fit.r_squared
        );
    }

    #[test]
    fn errors() {
        assert_eq!(
            fit_power_law(&[1.0], &[1.0]),
            Err(FitError::TooFewPoints { n: 1 })
        );
        assert_eq!(
            fit_power_law(&[], &[]),
            Err(FitError::TooFewPoints { n: 0 })
        );
        assert_eq!(
            fit_power_law(&[1.0, 2.0], &[1.0]),
            Err(FitError::LengthMismatch { x: 2, y: 1 })
        );
        assert!(matches!(
            fit_power_law(&[1.0, 0.0], &[1.0, 1.0]),
            Err(FitError::NonPositive { index: 1, .. })
        ));
        assert!(matches!(
            fit_power_law(&[1.0, 2.0], &[-1.0, 1.0]),
            Err(FitError::NonPositive { index: 0, .. })
        ));
        assert!(matches!(
            fit_power_law(&[1.0, f64::NAN], &[1.0, 1.0]),
            Err(FitError::NonPositive { index: 1, .. })
        ));
        assert_eq!(
            fit_power_law(&[2.0, 2.0], &[1.0, 3.0]),
            Err(FitError::DegenerateX)
        );
    }

    #[test]
    fn line_through_exact_points() {
        // y = -0.75 x + 2.5 at x = -2, 0.5, 1, 7.
        let x = [-2.0, 0.5, 1.0, 7.0];
        let y: Vec<f64> = x.iter().map(|&v| -0.75 * v + 2.5).collect();
        let l = fit_line(&x, &y).unwrap();
        assert!(
            (l.slope - -0.75).abs() < 1e-15 && (l.intercept - 2.5).abs() < 1e-15,
            "{l:?}"
        );
        // Least squares through (0, 0), (1, 1), (2, 1): mean x = 1, mean y = 2/3,
        // S_xy = 1, S_xx = 2, so slope 1/2 and intercept 2/3 - 1/2 = 1/6.
        let l = fit_line(&[0.0, 1.0, 2.0], &[0.0, 1.0, 1.0]).unwrap();
        assert!((l.slope - 0.5).abs() < 1e-15 && (l.intercept - 1.0 / 6.0).abs() < 1e-15);
    }

    #[test]
    fn line_degenerate_inputs() {
        assert_eq!(fit_line(&[], &[]), None);
        assert_eq!(fit_line(&[3.0], &[1.0]), None);
        assert_eq!(fit_line(&[3.0, 3.0, 3.0], &[1.0, 2.0, 3.0]), None);
        assert_eq!(fit_line(&[1.0, 2.0], &[1.0]), None);
        // A flat y is a fine line: slope 0.
        let l = fit_line(&[1.0, 2.0, 4.0], &[5.0, 5.0, 5.0]).unwrap();
        assert_eq!((l.slope, l.intercept), (0.0, 5.0));
        // NaN in y propagates rather than being dropped.
        assert!(fit_line(&[1.0, 2.0], &[1.0, f64::NAN])
            .unwrap()
            .slope
            .is_nan());
    }

    #[test]
    fn parabola_vertex_form_is_recovered() {
        // y = 3 - 1.25 (x - 0.4)^2 sampled far from x = 0 (x in 100.0 ..= 100.8): centring keeps
        // the fit exact to rounding.
        for (x_opt, y_opt, q) in [(0.4, 3.0, -1.25), (100.4, -2.0, 0.5), (-7.0, 0.0, -4e3)] {
            let x: Vec<f64> = (0..9).map(|k| x_opt - 0.4 + 0.1 * f64::from(k)).collect();
            let y: Vec<f64> = x.iter().map(|&v| y_opt + q * (v - x_opt).powi(2)).collect();
            let p = fit_parabola(&x, &y).unwrap();
            assert!((p.x_opt - x_opt).abs() < 1e-9, "{p:?}");
            assert!(
                (p.y_opt - y_opt).abs() < 1e-9 * (1.0 + y_opt.abs()),
                "{p:?}"
            );
            assert!((p.q / q - 1.0).abs() < 1e-9, "{p:?}");
            assert_eq!(p.c2(), p.q.abs());
        }
    }

    #[test]
    fn parabola_degenerate_inputs() {
        let x = [0.0, 1.0, 2.0, 3.0, 4.0];
        // Fewer than five points, or lengths that differ.
        assert_eq!(fit_parabola(&x[..4], &x[..4]), None);
        assert_eq!(fit_parabola(&x, &x[..4]), None);
        // A straight line: with small integers every sum is exact, so q is exactly 0.
        let line: Vec<f64> = x.iter().map(|&v| 2.0 * v + 1.0).collect();
        assert_eq!(fit_parabola(&x, &line), None);
        // A flat y is exactly q = 0.
        assert_eq!(fit_parabola(&x, &[1.0; 5]), None);
        // All x equal: the normal equations are singular.
        assert_eq!(fit_parabola(&[2.0; 5], &x), None);
        // A NaN in the data.
        assert_eq!(fit_parabola(&x, &[0.0, 1.0, f64::NAN, 1.0, 0.0]), None);
    }
}
