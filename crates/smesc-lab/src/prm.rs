//! The parabolic recurrence method of thesis ch. 2.7 as a study: the plots of the point map
//! over a sector grid, and the map's prediction against a run at full resolution. The
//! numerics live in `smesc_analysis::prm`.

use std::fmt;
use std::path::{Path, PathBuf};

use serde::Serialize;
use smesc_analysis::prm::grid::{self, GridAnalysis, GridReport, MapCurves, Segment};
use smesc_analysis::{compare_trace, CompareError, CompareOptions, Comparison};
use smesc_analysis::{Axis, Reading, SectorGrid, SectorPoint, Spacing, TraceColumns};
use smesc_plot::{plot_lines, Axes, Formats, Line, LineStyle, PlotOptions, Rgb, PALETTE};
use smesc_sim::{Method, RunOptions, Scenario};

use crate::numfmt::fmt_num;
use crate::plots::GRAY;
use crate::{Field, LabError};

/// The sector condition (eq. 2.37) over `grid`, with the curves to draw; an oversized or
/// malformed grid is refused before any work.
pub fn sector(grid: &SectorGrid) -> Result<GridAnalysis, LabError> {
    Ok(grid::analyse(grid)?)
}

/// One line per segment in one colour and style, the first carrying the legend entry.
fn curve<'a>(segs: &'a [Segment], label: String, color: Rgb, style: LineStyle) -> Vec<Line<'a>> {
    let mut label = Some(label);
    let line = |s: &'a Segment| Line::new(label.take().unwrap_or_default(), &s.x, &s.y);
    segs.iter()
        .map(line)
        .map(|l| l.color(color).style(style))
        .collect()
}

/// Draws `prm_F` (the map `F(chi)` of each plotted pair with the sector bounds, PNG and SVG)
/// and `prm_ratio` (`|F(chi)| / |chi|` against the bound 1, log `|chi|`) into `dir`.
pub fn plot_map(c: &MapCurves, dir: &Path) -> Result<Vec<PathBuf>, LabError> {
    let reading = match c.reading {
        Reading::AsPrinted => "eq. 2.33 as printed",
        _ => "corrected eq. 2.33",
    };
    let (x, up, dn) = ([-c.span, c.span], [-c.span, c.span], [c.span, -c.span]);
    let dashed = |label, x, y| Line::new(label, x, y).style(LineStyle::Dashed).color(GRAY);
    let mut f_lines = vec![dashed("|F| = |chi|", &x[..], &up[..]), dashed("", &x, &dn)];
    let one = [1.0, 1.0];
    let mut r_lines = vec![dashed("sector bound 1", &c.abs_chi[..], &one[..])];
    for (i, p) in c.pairs.iter().enumerate() {
        let (color, label) = (
            PALETTE[i % PALETTE.len()],
            format!("beta = {}, mu' = {}", fmt_num(p.beta), fmt_num(p.mu_prime)),
        );
        f_lines.extend(curve(&p.f, label.clone(), color, LineStyle::Solid));
        let positive = format!("{label}, chi > 0");
        r_lines.extend(curve(&p.ratio_positive, positive, color, LineStyle::Solid));
        let negative = format!("{label}, chi < 0");
        r_lines.extend(curve(&p.ratio_negative, negative, color, LineStyle::Dashed));
    }
    let mut written = plot_lines(
        &f_lines,
        &Axes::new("chi = x~ - x* (a.u.)", "F(chi) (a.u.)"),
        &PlotOptions {
            formats: Formats::Both,
            ..PlotOptions::titled(format!(
                "Parabolic recurrence F(chi) = f(chi + x*) - x* ({reading})"
            ))
        },
        dir,
        "prm_F",
    )
    .map_err(LabError::plot("cannot draw prm_F"))?;
    written.extend(
        plot_lines(
            &r_lines,
            &Axes {
                log_x: true,
                ..Axes::new("|chi| (a.u.)", "|F(chi)| / |chi|")
            },
            &PlotOptions::titled(format!("Sector condition |F(chi)| < |chi| ({reading})")),
            dir,
            "prm_ratio",
        )
        .map_err(LabError::plot("cannot draw prm_ratio"))?,
    );
    Ok(written)
}

/// `prm_sim.json`: the comparison, headed by the scenario's name.
#[derive(Serialize)]
pub struct SimReport<'a> {
    /// Scenario name.
    pub scenario: &'a str,
    /// The comparison.
    #[serde(flatten)]
    pub comparison: &'a Comparison,
}

/// Which part of a run [`compare_sim`] compares with the map.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SimOptions {
    /// The search direction (1-based).
    pub direction: usize,
    /// How many of its last complete sub-intervals.
    pub intervals: usize,
}

/// Runs a monitoring-function scenario at full resolution (every step recorded) and compares
/// the turning points of `x_i` in the last sub-intervals of one direction with the map's
/// prediction from the parameters estimated from the run.
pub fn compare_sim(scenario: &Scenario, opts: SimOptions) -> Result<Comparison, LabError> {
    if scenario.method != Method::Monitoring {
        return Err(LabError::option_value(
            Field::Scenario,
            scenario.file.clone(),
            format!(
                "needs a monitoring-function scenario, this one is {}",
                scenario.method
            ),
        ));
    }
    let (n, d) = (scenario.inputs(), opts.direction);
    if d == 0 || d > n {
        return Err(LabError::option_value(
            Field::Direction,
            d.to_string(),
            format!("the scenario has {n} inputs (1..={n})"),
        ));
    }
    if opts.intervals == 0 {
        return Err(LabError::option(Field::Intervals, "must be at least 1"));
    }
    let full = scenario.with_overrides(&[("record_every".into(), toml::Value::Integer(1))])?;
    let out = smesc_sim::run(&full, RunOptions { record: true })?;
    let spec = scenario.controller_spec(Method::Monitoring)?;
    let cfg = spec.monitoring().ok_or_else(|| {
        LabError::Unmeasurable(
            "the parabolic recurrence method describes the monitoring controller".into(),
        )
    })?;
    let tr = &out.trace;
    let columns = TraceColumns {
        t: &tr.t,
        direction: &tr.direction,
        x: &tr.x[d - 1],
        u: &tr.u[d - 1],
        y: tr.y_true.as_ref().unwrap_or(&tr.y),
        e: &tr.e,
        reference: &tr.reference,
    };
    let options = CompareOptions {
        direction: d as u32,
        intervals: opts.intervals,
        lambda: cfg.lambda,
        mu: cfg.mu,
    };
    compare_trace(&columns, &options).map_err(|e| {
        LabError::Unmeasurable(match e {
            CompareError::TooFewReversals { t_start, t_end, reversals, .. } => format!(
                "direction {d} in [{}, {}] s has {reversals} sign reversals of u{d}; the map needs an oscillation about a directional extremum (is the run near its optimum at the end?)",
                fmt_num(t_start),
                fmt_num(t_end)
            ),
            e => e.to_string(),
        })
    })
}

/// Draws `prm_sim`: the measured turning points of `x_i - x_i*` in each analysed sub-interval
/// against the predicted `+-mu' / (2 beta)`.
pub fn plot_turning_points(
    scenario: &str,
    c: &Comparison,
    dir: &Path,
) -> Result<Vec<PathBuf>, LabError> {
    let (d, a) = (c.direction, c.prediction.amplitude_x);
    let ends: Vec<_> = c
        .intervals
        .iter()
        .map(|iv| [iv.t_start, iv.t_end])
        .collect();
    let (up, dn) = ([a, a], [-a, -a]);
    let first = |k: usize, label: String| if k == 0 { label } else { String::new() };
    let mut lines = Vec::new();
    for (k, iv) in c.intervals.iter().enumerate() {
        let label = first(k, format!("turning points of x{d} - x{d}*"));
        lines.push(
            Line::new(label, &iv.turning_times, &iv.turning_points)
                .style(LineStyle::SolidWithMarkers)
                .color(PALETTE[0]),
        );
    }
    for (k, t) in ends.iter().enumerate() {
        let label = first(k, "predicted +-mu'/(2 beta)".to_string());
        for (label, y) in [(label, &up), (String::new(), &dn)] {
            lines.push(
                Line::new(label, &t[..], &y[..])
                    .style(LineStyle::Dashed)
                    .color(PALETTE[3]),
            );
        }
    }
    plot_lines(
        &lines,
        &Axes::new("time (s)", format!("x{d} - x{d}* (a.u.)")),
        &PlotOptions::titled(format!(
            "{scenario}: turning points against the parabolic recurrence"
        )),
        dir,
        "prm_sim",
    )
    .map_err(LabError::plot("cannot draw prm_sim"))
}

// ---------------------------------------------------------------------------------------------
// The reports in words, as `smesc prm` prints them.

/// The sector-condition report in words: `format!("{}", GridText(&report))`.
pub struct GridText<'a>(pub &'a GridReport);

/// The map-against-the-run comparison in words, naming the scenario.
pub struct ComparisonText<'a> {
    /// The scenario's name.
    pub scenario: &'a str,
    /// The comparison.
    pub comparison: &'a Comparison,
}

fn describe_axis(name: &str, a: &Axis) -> String {
    let sp = match a.spacing {
        Spacing::Log => "log",
        Spacing::Linear => "linear",
    };
    format!(
        "{name} {}..{} ({} {sp})",
        fmt_num(a.min),
        fmt_num(a.max),
        a.n
    )
}

fn fmt_range(r: (f64, f64)) -> String {
    format!("[{}, {}]", fmt_num(r.0), fmt_num(r.1))
}

fn fmt_point(p: &SectorPoint) -> String {
    format!(
        "beta = {}, mu' = {} (m = mu'/beta^2 = {}), chi = {}: F(chi) = {}, ratio {}",
        fmt_num(p.beta),
        fmt_num(p.mu_prime),
        fmt_num(p.m),
        fmt_num(p.chi),
        fmt_num(p.f_chi),
        p.ratio
    )
}

fn within(f: &mut fmt::Formatter<'_>, reg: &grid::Region) -> fmt::Result {
    writeln!(
        f,
        "    within beta {}, mu' {}, m {}, |chi| {}",
        fmt_range(reg.beta),
        fmt_range(reg.mu_prime),
        fmt_range(reg.m),
        fmt_range(reg.abs_chi)
    )
}

impl fmt::Display for GridText<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let r = self.0;
        let s = &r.sector;
        let g = &s.grid;
        let reading = match r.reading {
            Reading::Corrected => "corrected reading of eq. 2.33 (beta x1')",
            Reading::AsPrinted => "eq. 2.33 as printed (beta x1'^2)",
        };
        writeln!(f, "sector condition |F(chi)| < |chi| (eq. 2.37), {reading}")?;
        writeln!(
            f,
            "  grid: {}, {}, {}{}: {} points",
            describe_axis("beta", &g.beta),
            describe_axis("mu'", &g.mu_prime),
            describe_axis("chi", &g.chi),
            if g.both_signs { " and -chi" } else { "" },
            g.points()
        )?;
        let verdict = if s.holds { "HOLDS" } else { "DOES NOT HOLD" };
        writeln!(
        f,
        "  {verdict}: at {} of {} points where F is defined, and for {} of {} (beta, mu') pairs at every chi",
        s.holding, s.checked, s.pairs_holding, s.pairs
    )?;
        match &s.max_ratio {
            Some(p) => writeln!(
                f,
                "  largest |F(chi)|/|chi| = {} at {}",
                p.ratio,
                fmt_point(p)
            )?,
            None => writeln!(f, "  no point was checked")?,
        }
        if s.failing == 0 {
            writeln!(f, "  fails: nowhere on the grid")?;
        } else {
            writeln!(f, "  fails at {} points", s.failing)?;
            if let Some(reg) = &r.failing_region {
                within(f, reg)?;
            }
            for p in s.failures.iter().take(5) {
                writeln!(f, "    e.g. {}", fmt_point(p))?;
            }
        }
        if s.undefined > 0 {
            writeln!(
                f,
                "  F undefined (eq. 2.33 has no real root) at {} points",
                s.undefined
            )?;
            if let Some(reg) = &r.undefined_region {
                within(f, reg)?;
            }
        }
        if let (Some(a), Some(rel)) = (r.fixed_point_residual, r.fixed_point_relative_residual) {
            writeln!(
        f,
            "  fixed point x* = -mu'/(2 beta) (eq. 2.34): largest |f(x*) - x*| = {a:.3e} ({rel:.3e} of |x*|)"
        )?;
        }
        if let Some(e) = &r.example_fixed_point {
            writeln!(
        f,
            "  at beta = {}, mu' = {}: eq. 2.34 gives {}, the printed map's own fixed point is {}",
            e.beta,
            e.mu_prime,
            fmt_num(e.eq_2_34),
            e.fixed_point.map_or("none in [-1, 0]".into(), fmt_num)
        )?;
        }
        Ok(())
    }
}

impl fmt::Display for ComparisonText<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (scenario, c) = (self.scenario, self.comparison);
        let e = &c.estimated;
        let p = &c.prediction;
        let m = &c.measured;
        let d = c.direction;
        writeln!(
        f,
        "{scenario}: parabolic recurrence against the run, direction x{d}, last {} sub-intervals ({} to {} s)",
        c.intervals.len(),
        fmt_num(c.intervals.first().map_or(f64::NAN, |i| i.t_start)),
        fmt_num(c.intervals.last().map_or(f64::NAN, |i| i.t_end)),
    )?;
        writeln!(
        f,
        "  from the run: rho = {} (mean |u{d}|), |e| = {} (at the switchings), r_dot = {}, c^2 = {} and x{d}* = {} (parabola fit), lambda = {}, mu = {}",
        fmt_num(e.rho),
        fmt_num(e.e_abs),
        fmt_num(e.r_dot),
        fmt_num(e.c2),
        fmt_num(e.x_opt),
        fmt_num(e.lambda),
        fmt_num(e.mu)
    )?;
        writeln!(
        f,
        "  map: b = lambda |e| + r_dot = {}, beta = b / (rho c^2) = {}, mu' = mu / c^2 = {}, m = mu'/beta^2 = {}",
        fmt_num(p.b),
        fmt_num(p.beta),
        fmt_num(p.mu_prime),
        fmt_num(p.m)
    )?;
        writeln!(
        f,
        "  limit-cycle turning points about x{d}*: measured {} / +{}, predicted +-{} (eq. 2.34): ratio {}",
        fmt_num(m.turning_points[0]),
        fmt_num(m.turning_points[1]),
        fmt_num(p.amplitude_x),
        fmt_num(c.amplitude_ratio)
    )?;
        match m.contraction_per_cycle {
        Some(k) => writeln!(
        f,
            "  contraction per cycle: measured {} (fit over {} pairs of successive turning points), predicted ((1-m)/(1+m))^2 = {}",
            fmt_num(k),
            m.contraction_pairs,
            fmt_num(p.contraction_per_cycle)
        )?,
        None => writeln!(
        f,
            "  contraction per cycle: not measurable (no transient large enough), predicted {}",
            fmt_num(p.contraction_per_cycle)
        )?,
    }
        if let Some(t) = m.period_s {
            writeln!(
                f,
                "  limit-cycle period: measured {} s, predicted 2 mu' / (beta rho) = {} s",
                fmt_num(t),
                fmt_num(p.period_s)
            )?;
        }
        Ok(())
    }
}
