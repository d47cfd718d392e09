//! Everything `smesc prm` reports about a grid of `(beta, mu', chi)`: the sector check
//! ([`sector::check`]), where it fails, how well eq. (2.34) is a fixed point, and the curves
//! `F(chi)` and `|F(chi)| / |chi|` of a few `(beta, mu')` pairs to draw.
//!
//! [`analyse`] does it all in one call; [`report`] and [`curves`] are its two halves.

use serde::{Deserialize, Serialize};

use super::sector::{self, Axis, SectorGrid, SectorReport};
use super::{Prm, Reading};
use crate::error::PrmError;

/// Bounding ranges `(lowest, highest)` of a set of grid points.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Region {
    /// `beta`.
    pub beta: (f64, f64),
    /// `mu'`.
    pub mu_prime: (f64, f64),
    /// `m = mu' / beta^2`.
    pub m: (f64, f64),
    /// `|chi|`.
    pub abs_chi: (f64, f64),
}

impl Region {
    /// The empty region: every range is `(inf, -inf)`, so that the first point added sets it.
    #[must_use]
    pub fn empty() -> Self {
        let e = (f64::INFINITY, f64::NEG_INFINITY);
        Self {
            beta: e,
            mu_prime: e,
            m: e,
            abs_chi: e,
        }
    }

    /// Widens the ranges to take in the point `(beta, mu', chi)`.
    pub fn add(&mut self, beta: f64, mu_prime: f64, chi: f64) {
        let grow = |r: &mut (f64, f64), v: f64| *r = (r.0.min(v), r.1.max(v));
        grow(&mut self.beta, beta);
        grow(&mut self.mu_prime, mu_prime);
        grow(&mut self.m, mu_prime / (beta * beta));
        grow(&mut self.abs_chi, chi.abs());
    }
}

/// The printed map's own fixed point at one `(beta, mu')`, against eq. (2.34).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExampleFixedPoint {
    /// `beta`.
    pub beta: f64,
    /// `mu'`.
    pub mu_prime: f64,
    /// `-mu' / (2 beta)`.
    pub eq_2_34: f64,
    /// A fixed point of the map in `[-1, 0]`, if there is one.
    pub fixed_point: Option<f64>,
}

/// The grid report: the sector check, the failing region and the fixed point check.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridReport {
    /// The reading of eq. (2.33) used.
    pub reading: Reading,
    /// The sector check.
    pub sector: SectorReport,
    /// Bounding ranges of the failing points (`None` if none failed).
    pub failing_region: Option<Region>,
    /// Bounding ranges of the points where `F` is undefined.
    pub undefined_region: Option<Region>,
    /// Largest `|f(x*) - x*|` over the `(beta, mu')` pairs with `x* = -mu'/(2 beta)`
    /// (`None` where `f` is undefined there).
    pub fixed_point_residual: Option<f64>,
    /// `|f(x*) - x*| / |x*|` at that pair.
    pub fixed_point_relative_residual: Option<f64>,
    /// For the printed reading: the map's own fixed point at `beta = 1, mu' = 0.1` (the thesis
    /// ch. 2.8 values), against eq. 2.34's `-0.05`.
    pub example_fixed_point: Option<ExampleFixedPoint>,
}

/// The sector check of `grid` and what the grid report adds to it.
///
/// The failing and undefined regions take a second pass over the grid, made only when some
/// point failed or was undefined; a NaN ratio counts as failing, as in [`sector::check`].
pub fn report(grid: &SectorGrid) -> Result<GridReport, PrmError> {
    let sector = sector::check(grid)?;
    let signs: &[f64] = if grid.both_signs {
        &[1.0, -1.0]
    } else {
        &[1.0]
    };
    let (mut fail, mut undef) = (Region::empty(), Region::empty());
    let mut worst: Option<(f64, f64)> = None;
    for beta in grid.beta.values() {
        for mu_prime in grid.mu_prime.values() {
            let prm = Prm::new(beta, mu_prime)?.with_reading(grid.reading);
            let xs = prm.fixed_point();
            if let Some(f) = prm.map(xs) {
                let r = (f - xs).abs();
                if !matches!(worst, Some((w, _)) if w >= r) {
                    worst = Some((r, r / xs.abs()));
                }
            }
            if sector.failing == 0 && sector.undefined == 0 {
                continue;
            }
            for c in grid.chi.values() {
                for &s in signs {
                    let chi = s * c;
                    if chi == 0.0 {
                        continue;
                    }
                    match prm.shifted(chi) {
                        None => undef.add(beta, mu_prime, chi),
                        Some(f) if f.abs() / chi.abs() < 1.0 => {}
                        Some(_) => fail.add(beta, mu_prime, chi),
                    }
                }
            }
        }
    }
    let example_fixed_point = if grid.reading == Reading::AsPrinted {
        let prm = Prm::new(1.0, 0.1)?.with_reading(Reading::AsPrinted);
        Some(ExampleFixedPoint {
            beta: 1.0,
            mu_prime: 0.1,
            eq_2_34: prm.fixed_point(),
            fixed_point: prm.find_fixed_point(-1.0, 0.0),
        })
    } else {
        None
    };
    Ok(GridReport {
        reading: grid.reading,
        failing_region: (sector.failing > 0).then_some(fail),
        undefined_region: (sector.undefined > 0).then_some(undef),
        fixed_point_residual: worst.map(|w| w.0),
        fixed_point_relative_residual: worst.map(|w| w.1),
        example_fixed_point,
        sector,
    })
}

/// A stretch of a curve where it is defined and finite.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates, one per abscissa.
    pub y: Vec<f64>,
}

/// Splits the points `(x, y)` into the maximal runs where `y` is `Some` and finite, so that a
/// curve drawn from them leaves gaps where it is undefined. Empty runs are dropped.
#[must_use]
pub fn segments(points: impl IntoIterator<Item = (f64, Option<f64>)>) -> Vec<Segment> {
    let mut out = vec![Segment::default()];
    for (x, y) in points {
        match y {
            Some(y) if y.is_finite() => {
                let last = out.last_mut().expect("never empty");
                last.x.push(x);
                last.y.push(y);
            }
            _ => {
                if !out.last().expect("never empty").x.is_empty() {
                    out.push(Segment::default());
                }
            }
        }
    }
    out.retain(|s| !s.x.is_empty());
    out
}

/// The `(beta, mu')` pairs worth drawing: the smallest and largest `m = mu'/beta^2` of the grid
/// (its corners `(beta max, mu' min)` and `(beta min, mu' max)`), the pair of the largest ratio,
/// and the thesis' `(1, 0.1)` when it lies inside the grid; a pair within `1e-12` (relative) of
/// an earlier one is left out.
#[must_use]
pub fn plotted_pairs(grid: &SectorGrid, sector: &SectorReport) -> Vec<(f64, f64)> {
    let mut pairs = vec![
        (grid.beta.max, grid.mu_prime.min),
        (grid.beta.min, grid.mu_prime.max),
    ];
    if let Some(p) = &sector.max_ratio {
        pairs.push((p.beta, p.mu_prime));
    }
    let inside = |v: f64, a: &Axis| v >= a.min && v <= a.max;
    if inside(1.0, &grid.beta) && inside(0.1, &grid.mu_prime) {
        pairs.push((1.0, 0.1));
    }
    let mut out: Vec<(f64, f64)> = Vec::new();
    for p in pairs {
        if !out
            .iter()
            .any(|q| (q.0 - p.0).abs() <= 1e-12 * p.0 && (q.1 - p.1).abs() <= 1e-12 * p.1)
        {
            out.push(p);
        }
    }
    out
}

/// Points of the `F(chi)` curves, evenly spaced over `[-span, span]`.
pub const F_CURVE_POINTS: usize = 801;

/// Points of the ratio curves, log-spaced over `|chi|`.
pub const RATIO_CURVE_POINTS: usize = 300;

/// The curves of one `(beta, mu')` pair.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairCurves {
    /// `beta`.
    pub beta: f64,
    /// `mu'`.
    pub mu_prime: f64,
    /// `F(chi)` against `chi`.
    pub f: Vec<Segment>,
    /// `|F(chi)| / |chi|` against `|chi|`, for `chi > 0`.
    pub ratio_positive: Vec<Segment>,
    /// The same for `chi < 0`; empty unless the grid tests both signs.
    pub ratio_negative: Vec<Segment>,
}

/// The curves to draw for a grid ([`curves`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapCurves {
    /// The reading of eq. (2.33) used.
    pub reading: Reading,
    /// The largest `|chi|` of the grid: `F` is drawn over `[-span, span]`, with the sector
    /// bounds `F = +-chi`.
    pub span: f64,
    /// The ends of the `|chi|` range of the ratio curves.
    pub abs_chi: [f64; 2],
    /// One entry per pair of [`plotted_pairs`].
    pub pairs: Vec<PairCurves>,
}

/// The curves of the [`plotted_pairs`]: `F(chi)` at [`F_CURVE_POINTS`] points over
/// `[-span, span]`, and the ratio at [`RATIO_CURVE_POINTS`] points log-spaced from the grid's
/// smallest `|chi|` (or `1e-6 span` when the grid reaches 0) to `span`, so that the curves are
/// smooth whatever the grid's own `N`. Undefined stretches leave gaps ([`segments`]).
pub fn curves(grid: &SectorGrid, sector: &SectorReport) -> Result<MapCurves, PrmError> {
    let span = grid.chi.max.abs().max(grid.chi.min.abs());
    let n = F_CURVE_POINTS;
    let chis: Vec<f64> = (0..n)
        .map(|k| -span + 2.0 * span * k as f64 / (n - 1) as f64)
        .collect();
    let lo = if grid.chi.min > 0.0 {
        grid.chi.min
    } else {
        span * 1e-6
    };
    let abs_chi: Vec<f64> = Axis::log(lo.min(span), span, RATIO_CURVE_POINTS)
        .values()
        .collect();
    let mut pairs = Vec::new();
    for (beta, mu_prime) in plotted_pairs(grid, sector) {
        let prm = Prm::new(beta, mu_prime)?.with_reading(grid.reading);
        let ratio = |sign: f64| {
            segments(
                abs_chi
                    .iter()
                    .map(|&c| (c, prm.shifted(sign * c).map(|f| f.abs() / c))),
            )
        };
        pairs.push(PairCurves {
            beta,
            mu_prime,
            f: segments(chis.iter().map(|&c| (c, prm.shifted(c)))),
            ratio_positive: ratio(1.0),
            ratio_negative: if grid.both_signs {
                ratio(-1.0)
            } else {
                Vec::new()
            },
        });
    }
    Ok(MapCurves {
        reading: grid.reading,
        span,
        abs_chi: [abs_chi[0], abs_chi[abs_chi.len() - 1]],
        pairs,
    })
}

/// The grid report and the curves to draw.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridAnalysis {
    /// See [`report`].
    pub report: GridReport,
    /// See [`curves`].
    pub curves: MapCurves,
}

/// [`report`] and [`curves`] of `grid`, which is first checked by [`SectorGrid::validate`]
/// (so an oversized grid is refused before any work).
pub fn analyse(grid: &SectorGrid) -> Result<GridAnalysis, PrmError> {
    let report = report(grid)?;
    let curves = curves(grid, &report.sector)?;
    Ok(GridAnalysis { report, curves })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::prm::sector::{Spacing, MAX_GRID_POINTS};

    fn one_pair(beta: f64, mu_prime: f64, chi: Axis, reading: Reading) -> SectorGrid {
        SectorGrid {
            beta: Axis::linear(beta, beta, 1),
            mu_prime: Axis::linear(mu_prime, mu_prime, 1),
            chi,
            both_signs: true,
            reading,
            max_failures: 10,
        }
    }

    #[test]
    fn segments_split_at_gaps() {
        let pts = [
            (0.0, Some(1.0)),
            (1.0, Some(2.0)),
            (2.0, None),
            (3.0, Some(f64::NAN)),
            (4.0, Some(5.0)),
            (5.0, Some(f64::INFINITY)),
        ];
        let s = segments(pts);
        assert_eq!(s.len(), 2);
        assert_eq!(
            (s[0].x.as_slice(), s[0].y.as_slice()),
            (&[0.0, 1.0][..], &[1.0, 2.0][..])
        );
        assert_eq!(
            (s[1].x.as_slice(), s[1].y.as_slice()),
            (&[4.0][..], &[5.0][..])
        );
        // Nothing defined: no segment at all.
        assert!(segments([(0.0, None), (1.0, Some(f64::NAN))]).is_empty());
        assert!(segments(std::iter::empty()).is_empty());
    }

    #[test]
    fn region_bounds_points() {
        let mut r = Region::empty();
        r.add(2.0, 0.1, -0.5);
        r.add(1.0, 0.4, 0.25);
        assert_eq!(r.beta, (1.0, 2.0));
        assert_eq!(r.mu_prime, (0.1, 0.4));
        // m = mu' / beta^2: 0.1 / 4 and 0.4 / 1.
        assert_eq!(r.m, (0.1 / 4.0, 0.4));
        assert_eq!(r.abs_chi, (0.25, 0.5));
    }

    /// The corrected map: nothing fails, eq. (2.34) is a fixed point to rounding, and there is
    /// no printed-map example.
    #[test]
    fn corrected_report() {
        let mut grid = SectorGrid::standard();
        (grid.beta.n, grid.mu_prime.n, grid.chi.n) = (6, 6, 8);
        let r = report(&grid).unwrap();
        assert!(r.sector.holds);
        assert_eq!(r.sector.checked, 6 * 6 * 8 * 2);
        assert_eq!((r.failing_region, r.undefined_region), (None, None));
        assert!(r.fixed_point_residual.unwrap() < 1e-15);
        assert!(r.fixed_point_relative_residual.unwrap() < 1e-12);
        assert_eq!(r.example_fixed_point, None);
    }

    /// The printed reading at `beta = 2, mu' = 0.1`: `x2` is complex where
    /// `beta^2 + 4 K2 < 0`, `K2 = x1'^2 (1 - beta) + mu'`, i.e. `|x1'| > sqrt(1.1)`. For
    /// `chi > 0`, `x1 = chi - 0.025` and eq. (2.32) gives `x1' = -1 + sqrt((chi + 0.975)^2 + 0.1)`,
    /// so the undefined region starts at `chi = sqrt((1 + sqrt(1.1))^2 - 0.1) - 0.975 = 1.049`
    /// (for `chi < 0` only beyond 3). The map's own fixed point at `(1, 0.1)` is
    /// `(1 - sqrt(1.4)) / 2` (with `beta = 1` the printed `x2` does not depend on `x1'`).
    #[test]
    fn printed_report() {
        let grid = one_pair(2.0, 0.1, Axis::log(1e-3, 10.0, 41), Reading::AsPrinted);
        let r = report(&grid).unwrap();
        assert!(!r.sector.holds);
        let u = r.undefined_region.unwrap();
        assert_eq!((u.beta, u.mu_prime), ((2.0, 2.0), (0.1, 0.1)));
        assert_eq!(u.abs_chi.1, 10.0);
        let start = ((1.0 + 1.1f64.sqrt()).powi(2) - 0.1).sqrt() - 0.975;
        // The grid is 10^(-3 + k/10): point 30 is 1, point 31 is 10^0.1 = 1.259.
        assert!(grid.chi.value(30) < start && start < grid.chi.value(31));
        assert_eq!(u.abs_chi.0, grid.chi.value(31), "{u:?}");
        // Eq. (2.34) is not the printed map's fixed point: f(-0.025) is far from -0.025.
        assert!(r.fixed_point_residual.unwrap() > 0.02);
        let e = r.example_fixed_point.unwrap();
        assert_eq!((e.beta, e.mu_prime, e.eq_2_34), (1.0, 0.1, -0.05));
        let fp = e.fixed_point.unwrap();
        assert!((fp - (1.0 - 1.4f64.sqrt()) / 2.0).abs() < 1e-14, "{fp}");
    }

    /// A failing region's ranges are exactly those of the failing points: with one pair and
    /// the printed reading, every failing `|chi|` lies inside the reported range.
    #[test]
    fn failing_region_matches_the_failures() {
        let grid = SectorGrid {
            max_failures: usize::MAX,
            ..one_pair(30.0, 0.01, Axis::log(1.0, 1000.0, 8), Reading::AsPrinted)
        };
        let r = report(&grid).unwrap();
        let reg = r.failing_region.unwrap();
        let f = &r.sector.failures;
        assert_eq!(f.len(), r.sector.failing);
        let lo = f.iter().map(|p| p.chi.abs()).fold(f64::INFINITY, f64::min);
        let hi = f.iter().map(|p| p.chi.abs()).fold(0.0, f64::max);
        assert_eq!(reg.abs_chi, (lo, hi));
        assert_eq!(reg.m, (0.01 / 900.0, 0.01 / 900.0));
    }

    #[test]
    fn pairs_to_draw() {
        let mut grid = SectorGrid::standard();
        (grid.beta.n, grid.mu_prime.n, grid.chi.n) = (5, 5, 5);
        let sector = sector::check(&grid).unwrap();
        // The largest ratio is at the smallest m, the corner (beta max, mu' min): not repeated.
        assert_eq!(
            plotted_pairs(&grid, &sector),
            [(10.0, 0.001), (0.1, 1.0), (1.0, 0.1)]
        );
        // (1, 0.1) outside the grid is not drawn.
        grid.beta = Axis::log(2.0, 3.0, 2);
        let sector = sector::check(&grid).unwrap();
        assert_eq!(plotted_pairs(&grid, &sector), [(3.0, 0.001), (2.0, 1.0)]);
    }

    /// The drawn curves: `F(0) = 0` at the middle of `[-span, span]`, the ratio tends to
    /// `((1-m)/(1+m))^2` at small `|chi|`, and the printed reading leaves gaps.
    #[test]
    fn curves_of_the_map() {
        let grid = one_pair(1.0, 0.1, Axis::log(1e-6, 2.0, 5), Reading::Corrected);
        let a = analyse(&grid).unwrap();
        let c = &a.curves;
        assert_eq!((c.span, c.abs_chi), (2.0, [1e-6, 2.0]));
        assert_eq!(c.pairs.len(), 1);
        let p = &c.pairs[0];
        assert_eq!((p.beta, p.mu_prime), (1.0, 0.1));
        assert_eq!(p.f.len(), 1);
        let f = &p.f[0];
        assert_eq!(f.x.len(), F_CURVE_POINTS);
        assert_eq!((f.x[0], f.x[400], f.x[800]), (-2.0, 0.0, 2.0));
        assert!(f.y[400].abs() < 1e-15);
        let kappa = ((1.0 - 0.1) / (1.0 + 0.1_f64)).powi(2);
        for r in [&p.ratio_positive, &p.ratio_negative] {
            assert_eq!(r.len(), 1);
            assert_eq!(r[0].x.len(), RATIO_CURVE_POINTS);
            assert!((r[0].y[0] - kappa).abs() < 1e-5, "{}", r[0].y[0]);
            assert!(r[0].y.iter().all(|&v| v < 1.0));
        }
        // One sign only: no negative curve.
        let pos = SectorGrid {
            both_signs: false,
            ..grid
        };
        assert!(analyse(&pos).unwrap().curves.pairs[0]
            .ratio_negative
            .is_empty());
        // The printed reading at beta = 2 is undefined beyond |x1'| = sqrt(1.1): F has gaps at
        // both ends of [-10, 10], so its defined stretch stops short of them.
        let printed = one_pair(2.0, 0.1, Axis::linear(-10.0, 10.0, 3), Reading::AsPrinted);
        let c = analyse(&printed).unwrap().curves;
        let f = &c.pairs[0].f;
        assert!(!f.is_empty());
        assert!(f[0].x[0] > -10.0 && f[f.len() - 1].x.last().unwrap() < &10.0);
        // chi reaching 0: the ratio curves start at 1e-6 of the span.
        assert_eq!(c.abs_chi, [10.0 * 1e-6, 10.0]);
    }

    /// A grid over the cap is refused before any point is evaluated.
    #[test]
    fn oversized_grid_is_refused_by_analyse() {
        let mut grid = SectorGrid::standard();
        (grid.beta.n, grid.mu_prime.n, grid.chi.n) = (100_000, 100_000, 100_000);
        assert_eq!(grid.beta.spacing, Spacing::Log);
        let err = analyse(&grid).unwrap_err();
        assert!(
            matches!(
                err,
                PrmError::GridTooLarge {
                    cap: MAX_GRID_POINTS,
                    ..
                }
            ),
            "{err:?}"
        );
    }
}
