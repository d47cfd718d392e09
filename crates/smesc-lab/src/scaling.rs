//! How the residual oscillation around the optimum scales with a parameter: one run per value,
//! a power-law fit of the residual peak-to-peak, against the power law the thesis claims.

use std::path::{Path, PathBuf};

use serde::Serialize;
use smesc_analysis::{fit_power_law, PowerLawFit};
use smesc_plot::{plot_lines, Axes, Line, LineStyle, PlotOptions, PALETTE};
use smesc_sim::{RunOptions, Scenario};

use crate::numfmt::fmt_num;
use crate::plots::GRAY;
use crate::{Field, LabError};

/// Whether the reference saturates in the runs of a scaling study.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Saturation {
    /// As the scenario has it (saturated if it gives `controller.ramp_limit`).
    #[default]
    AsWritten,
    /// `controller.ramp_limit` removed: the reference keeps rising.
    Off,
    /// Both: saturated, then not.
    Both,
}

/// What a scaling study runs.
#[derive(Clone, Debug, PartialEq)]
pub struct ScalingOptions {
    /// The parameter: `mu`, `epsilon` (or `eps`), `lambda`, `rho`, `ramp`, `period`, `dt`,
    /// `t_end`, or any dotted scenario key.
    pub param: String,
    /// Its values: at least two, all > 0.
    pub values: Vec<f64>,
    /// The reference's saturation.
    pub saturation: Saturation,
    /// Overrides the scenario's `t_end` (s).
    pub t_end: Option<f64>,
    /// Overrides `metrics.tail_fraction`.
    pub tail_fraction: Option<f64>,
}

/// One run of the study.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    /// The parameter's value.
    pub value: f64,
    /// Residual peak-to-peak of `y`.
    pub y_ptp: f64,
    /// Residual peak-to-peak of each `x_i`.
    pub x_ptp: Vec<f64>,
    /// The largest of `x_ptp`.
    pub x_ptp_max: f64,
    /// Final `||x - x*||`.
    pub error_final: Option<f64>,
    /// Reach time (s).
    pub reach_time: Option<f64>,
    /// Start of the residual window (s).
    pub residual_from_t: f64,
}

/// A power-law fit, or why there is none.
#[derive(Clone, Debug, Serialize)]
pub struct Fit {
    /// The fit.
    pub fit: Option<PowerLawFit>,
    /// Why there is no fit, if there is none.
    pub error: Option<String>,
}

impl Fit {
    /// The fit of `y = C x^k`, or the reason it cannot be made.
    #[must_use]
    pub fn of(x: &[f64], y: &[f64]) -> Self {
        match fit_power_law(x, y) {
            Ok(f) => Self {
                fit: Some(f),
                error: None,
            },
            Err(e) => Self {
                fit: None,
                error: Some(e.to_string()),
            },
        }
    }
}

/// The runs with or without saturation.
#[derive(Clone, Debug, Serialize)]
pub struct SeriesReport {
    /// Whether the reference saturated (the scenario has a `controller.ramp_limit`).
    pub saturated: bool,
    /// In words.
    pub label: String,
    /// One row per value.
    pub rows: Vec<Row>,
    /// Fit of the `y` peak-to-peak.
    pub fit_y: Fit,
    /// Fit of the largest `x_i` peak-to-peak.
    pub fit_x: Fit,
    /// Fit of each `x_i` peak-to-peak.
    pub fit_x_each: Vec<Fit>,
}

/// The study: `scaling.json`.
#[derive(Clone, Debug, Serialize)]
pub struct ScalingReport {
    /// Scenario name.
    pub scenario: String,
    /// The parameter as asked for.
    pub param: String,
    /// Its scenario key.
    pub key: String,
    /// The exponent the thesis claims, if it claims one for this parameter.
    pub claimed_exponent: Option<f64>,
    /// The claim in words, with where the thesis makes it.
    pub claim: Option<&'static str>,
    /// One series per saturation variant.
    pub series: Vec<SeriesReport>,
}

/// The scenario key behind a parameter name.
pub fn param_key(name: &str) -> Result<String, LabError> {
    Ok(match name {
        "mu" => "controller.mu".into(),
        "epsilon" | "eps" => "controller.epsilon".into(),
        "lambda" | "rho" | "ramp" | "period" => format!("controller.{name}"),
        "dt" | "t_end" => name.into(),
        k if k.contains('.') => k.into(),
        other => {
            return Err(LabError::option_value(
                Field::Param,
                other,
                "expected mu, epsilon, lambda, rho, ramp, period, dt or a dotted scenario key",
            ))
        }
    })
}

/// The power law the thesis claims for the residual against a scenario key.
#[must_use]
pub fn claimed_exponent(key: &str) -> Option<(f64, &'static str)> {
    match key {
        "controller.mu" => Some((2.0, "O(mu^2), Theorem 1")),
        "controller.epsilon" => Some((1.0, "O(epsilon), ch. 3.4")),
        _ => None,
    }
}

/// The series to run, saturated or not, for a scenario whose reference has a limit
/// (`has_limit`) or not.
pub fn variants(
    saturation: Saturation,
    has_limit: bool,
    file: &str,
) -> Result<Vec<bool>, LabError> {
    Ok(match saturation {
        Saturation::AsWritten => vec![has_limit],
        Saturation::Off => vec![false],
        Saturation::Both if has_limit => vec![true, false],
        Saturation::Both => {
            return Err(LabError::option_value(
                Field::Saturation,
                "both",
                format!("{file} has no controller.ramp_limit, so its reference never saturates"),
            ))
        }
    })
}

/// The scenario with `controller.ramp_limit` removed.
fn without_saturation(s: &Scenario) -> Result<Scenario, LabError> {
    Ok(s.without_keys(&["controller.ramp_limit"])?)
}

/// Runs `base` once per value of the parameter (and per saturation variant), and fits the
/// residuals.
pub fn study(base: &Scenario, opts: &ScalingOptions) -> Result<ScalingReport, LabError> {
    let key = param_key(&opts.param)?;
    if opts.values.len() < 2 {
        return Err(LabError::option(
            Field::Values,
            "needs at least two values to fit",
        ));
    }
    if let Some(v) = opts.values.iter().find(|v| !(v.is_finite() && **v > 0.0)) {
        return Err(LabError::option(
            Field::Values,
            format!("{v} is not > 0 (a log-log fit needs positive values)"),
        ));
    }
    let mut sets = Vec::new();
    if let Some(t) = opts.t_end {
        sets.push(("t_end".to_string(), toml::Value::Float(t)));
    }
    if let Some(f) = opts.tail_fraction {
        sets.push(("metrics.tail_fraction".into(), toml::Value::Float(f)));
    }
    let limit = base.controller_spec(base.method)?.ramp_limit();
    let mut series = Vec::new();
    for saturated in variants(opts.saturation, limit.is_some(), &base.file)? {
        let scenario = if saturated || limit.is_none() {
            base.clone()
        } else {
            without_saturation(base)?
        };
        let label = match limit {
            Some(l) if saturated => format!("reference saturated at {}", fmt_num(l)),
            _ => "reference not saturated".to_string(),
        };
        let mut rows = Vec::new();
        for &v in &opts.values {
            let mut all = sets.clone();
            all.push((key.clone(), toml::Value::Float(v)));
            let out = smesc_sim::run(
                &scenario.with_overrides(&all)?,
                RunOptions { record: false },
            )?;
            let r = &out.summary.residual;
            rows.push(Row {
                value: v,
                y_ptp: r.y_ptp,
                x_ptp_max: r.x_ptp.iter().copied().fold(f64::NAN, f64::max),
                x_ptp: r.x_ptp.clone(),
                error_final: out.summary.error_final,
                reach_time: out.summary.reach_time,
                residual_from_t: r.from_t,
            });
        }
        let column = |f: &dyn Fn(&Row) -> f64| rows.iter().map(f).collect::<Vec<f64>>();
        let xs = column(&|r| r.value);
        let fit_x_each = (0..base.inputs())
            .map(|i| Fit::of(&xs, &column(&|r| r.x_ptp[i])))
            .collect();
        series.push(SeriesReport {
            saturated,
            label,
            fit_y: Fit::of(&xs, &column(&|r| r.y_ptp)),
            fit_x: Fit::of(&xs, &column(&|r| r.x_ptp_max)),
            fit_x_each,
            rows,
        });
    }
    let claim = claimed_exponent(&key);
    Ok(ScalingReport {
        scenario: base.name.clone(),
        param: opts.param.clone(),
        key,
        claimed_exponent: claim.map(|c| c.0),
        claim: claim.map(|c| c.1),
        series,
    })
}

/// Writes the rows of every series as CSV (`n` inputs; the parameter's column named as asked
/// for, quoted as RFC 4180 says when the name needs it).
pub fn write_csv(r: &ScalingReport, n: usize, w: &mut impl std::io::Write) -> std::io::Result<()> {
    let mut csv = csv::Writer::from_writer(w);
    let mut header = vec![
        "saturated".to_string(),
        r.param.clone(),
        "y_ptp".into(),
        "x_ptp_max".into(),
    ];
    header.extend((1..=n).map(|i| format!("x{i}_ptp")));
    header.extend(["error_final".into(), "reach_time".into()]);
    csv.write_record(&header)?;
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
    for s in &r.series {
        for row in &s.rows {
            let mut record = vec![
                s.saturated.to_string(),
                row.value.to_string(),
                row.y_ptp.to_string(),
                row.x_ptp_max.to_string(),
            ];
            record.extend(row.x_ptp.iter().map(f64::to_string));
            record.extend([opt(row.error_final), opt(row.reach_time)]);
            csv.write_record(&record)?;
        }
    }
    csv.flush()
}

/// A line on log-log axes given by its two ends, `([x0, x1], [y0, y1])`.
pub type TwoPoints = ([f64; 2], [f64; 2]);

/// `(min, max)` of `x`.
fn span(x: &[f64]) -> (f64, f64) {
    let lo = x.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (lo, hi)
}

/// The fitted line over the span of `x`, as two points.
#[must_use]
pub fn fitted_line(fit: &PowerLawFit, x: &[f64]) -> TwoPoints {
    let (lo, hi) = span(x);
    ([lo, hi], [fit.predict(lo), fit.predict(hi)])
}

/// A line of slope `k` on log-log axes through the geometric middle of the positive, finite
/// points `(x, y)`, over the span of `x`; `None` without such points.
#[must_use]
pub fn claimed_line(k: f64, x: &[f64], y: &[f64]) -> Option<TwoPoints> {
    let logs: Vec<(f64, f64)> = x
        .iter()
        .zip(y)
        .filter(|(a, b)| **a > 0.0 && **b > 0.0 && b.is_finite())
        .map(|(a, b)| (a.ln(), b.ln()))
        .collect();
    if logs.is_empty() {
        return None;
    }
    let m = logs.len() as f64;
    let (mx, my) = logs
        .iter()
        .fold((0.0, 0.0), |(p, q), (a, b)| (p + a / m, q + b / m));
    let (lo, hi) = span(x);
    let f = |v: f64| (my + k * (v.ln() - mx)).exp();
    Some(([lo, hi], [f(lo), f(hi)]))
}

/// Draws `scaling_y` and `scaling_x` into `dir`: the measured points of each series, their fits
/// (dashed) and the thesis' slope through the first series.
pub fn plot(r: &ScalingReport, dir: &Path) -> Result<Vec<PathBuf>, LabError> {
    let mut written = Vec::new();
    for what in ["y", "x"] {
        let stem = format!("scaling_{what}");
        let pick = |row: &Row| {
            if what == "y" {
                row.y_ptp
            } else {
                row.x_ptp_max
            }
        };
        let pts: Vec<(Vec<f64>, Vec<f64>)> = r
            .series
            .iter()
            .map(|s| {
                let valid = s
                    .rows
                    .iter()
                    .filter(|row| pick(row).is_finite() && pick(row) > 0.0);
                valid.map(|row| (row.value, pick(row))).unzip()
            })
            .collect();
        let fits: Vec<Option<(TwoPoints, String)>> = r
            .series
            .iter()
            .map(|s| {
                let fit = if what == "y" { &s.fit_y } else { &s.fit_x };
                let x: Vec<f64> = s.rows.iter().map(|row| row.value).collect();
                let legend =
                    |p: &PowerLawFit| format!("fit: k = {:.2}, r^2 = {:.3}", p.k, p.r_squared);
                fit.fit.as_ref().map(|p| (fitted_line(p, &x), legend(p)))
            })
            .collect();
        let claim = r.claimed_exponent.zip(r.series.first()).and_then(|(k, s)| {
            let x: Vec<f64> = s.rows.iter().map(|row| row.value).collect();
            let y: Vec<f64> = s.rows.iter().map(pick).collect();
            claimed_line(k, &x, &y)
        });
        let mut lines = Vec::new();
        for (i, ((s, (x, y)), fit)) in r.series.iter().zip(&pts).zip(&fits).enumerate() {
            let c = PALETTE[i % PALETTE.len()];
            let label = format!("{what} ptp, {}", s.label);
            lines.push(Line::new(label, x, y).style(LineStyle::Markers).color(c));
            if let Some(((fx, fy), legend)) = fit {
                lines.push(
                    Line::new(legend.clone(), fx, fy)
                        .style(LineStyle::Dashed)
                        .color(c),
                );
            }
        }
        if let (Some((cx, cy)), Some(text)) = (&claim, r.claim) {
            lines.push(Line::new(format!("thesis: {text}"), cx, cy).color(GRAY));
        }
        let y_label = if what == "y" {
            "residual y peak-to-peak (a.u.)"
        } else {
            "residual x peak-to-peak, largest x_i (a.u.)"
        };
        let title = format!("{}: residual {what} against {}", r.scenario, r.param);
        written.extend(
            plot_lines(
                &lines,
                &Axes::new(format!("{} (a.u.)", r.param), y_label).log_log(),
                &PlotOptions::titled(title),
                dir,
                &stem,
            )
            .map_err(LabError::plot(format!("cannot draw {stem}")))?,
        );
    }
    Ok(written)
}

/// The report in words, as `smesc scaling` prints it: a table per series (at most 6 inputs'
/// columns) and the fits.
pub struct ReportText<'a> {
    /// The report.
    pub report: &'a ScalingReport,
    /// Inputs of the scenario.
    pub n: usize,
}

fn fmt_fit(f: &Fit, param: &str) -> String {
    match (&f.fit, &f.error) {
        (Some(p), _) => format!(
            "k = {:.3} (r^2 = {:.4}): ptp = {} {param}^{:.3}",
            p.k,
            p.r_squared,
            fmt_num(p.c),
            p.k
        ),
        (None, Some(e)) => format!("no fit: {e}"),
        (None, None) => "no fit".into(),
    }
}

impl std::fmt::Display for ReportText<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (r, n) = (self.report, self.n);
        writeln!(
            f,
            "{}: residual oscillation against {} ({})",
            r.scenario, r.param, r.key
        )?;
        for s in &r.series {
            let from = s.rows.first().map_or(f64::NAN, |row| row.residual_from_t);
            writeln!(f, "  {} (residual from t = {} s):", s.label, fmt_num(from))?;
            let mut head = format!("    {:>10}  {:>10}  {:>10}", r.param, "y ptp", "x ptp max");
            for i in 1..=n.min(6) {
                head.push_str(&format!("  {:>10}", format!("x{i} ptp")));
            }
            writeln!(f, "{head}")?;
            for row in &s.rows {
                let mut line = format!(
                    "    {:>10}  {:>10}  {:>10}",
                    fmt_num(row.value),
                    fmt_num(row.y_ptp),
                    fmt_num(row.x_ptp_max)
                );
                for v in row.x_ptp.iter().take(6) {
                    line.push_str(&format!("  {:>10}", fmt_num(*v)));
                }
                writeln!(f, "{line}")?;
            }
            writeln!(f, "    fit y ptp:     {}", fmt_fit(&s.fit_y, &r.param))?;
            writeln!(f, "    fit x ptp max: {}", fmt_fit(&s.fit_x, &r.param))?;
            for (i, fit) in s.fit_x_each.iter().enumerate().take(6) {
                writeln!(f, "    fit x{} ptp:    {}", i + 1, fmt_fit(fit, &r.param))?;
            }
        }
        if let Some(c) = r.claim {
            writeln!(f, "  the thesis claims {c}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_parameter_named_with_a_comma_is_one_quoted_column() {
        let fit = || Fit {
            fit: None,
            error: Some("too few points".into()),
        };
        let series = |saturated| SeriesReport {
            saturated,
            label: String::new(),
            rows: vec![Row {
                value: 0.5,
                y_ptp: 1e-17,
                x_ptp: vec![0.25, 0.1 + 0.2],
                x_ptp_max: 0.1 + 0.2,
                error_final: None,
                reach_time: Some(3.0),
                residual_from_t: 16.0,
            }],
            fit_y: fit(),
            fit_x: fit(),
            fit_x_each: vec![fit(), fit()],
        };
        let mut report = ScalingReport {
            scenario: "s".into(),
            param: "controller.mu".into(),
            key: "controller.mu".into(),
            claimed_exponent: None,
            claim: None,
            series: vec![series(false), series(true)],
        };
        let mut out = Vec::new();
        write_csv(&report, 2, &mut out).unwrap();
        assert_eq!(
            String::from_utf8(out).unwrap(),
            "saturated,controller.mu,y_ptp,x_ptp_max,x1_ptp,x2_ptp,error_final,reach_time\n\
             false,0.5,0.00000000000000001,0.30000000000000004,0.25,0.30000000000000004,,3\n\
             true,0.5,0.00000000000000001,0.30000000000000004,0.25,0.30000000000000004,,3\n"
        );
        report.param = "plant.\"odd, key\"".into();
        let mut out = Vec::new();
        write_csv(&report, 2, &mut out).unwrap();
        let cells = crate::shard::tests::rfc4180(&String::from_utf8(out).unwrap());
        assert_eq!(cells[0].len(), 8);
        assert_eq!(cells[0][1], "plant.\"odd, key\"");
        assert_eq!(cells[2][0], "true");
    }

    #[test]
    fn parameter_names_map_to_scenario_keys() {
        assert_eq!(param_key("mu").unwrap(), "controller.mu");
        assert_eq!(param_key("eps").unwrap(), "controller.epsilon");
        assert_eq!(param_key("rho").unwrap(), "controller.rho");
        assert_eq!(param_key("dt").unwrap(), "dt");
        assert_eq!(param_key("plant.noise.sigma").unwrap(), "plant.noise.sigma");
        let e = param_key("nonsense").unwrap_err();
        assert!(e.is_input());
        assert!(
            e.to_string().starts_with("param nonsense: expected mu"),
            "{e}"
        );
        assert_eq!(claimed_exponent("controller.mu").map(|c| c.0), Some(2.0));
        assert_eq!(
            claimed_exponent("controller.epsilon").map(|c| c.0),
            Some(1.0)
        );
        assert_eq!(claimed_exponent("controller.rho"), None);
    }

    #[test]
    fn saturation_picks_the_series_to_run() {
        let v = |s, limit| variants(s, limit, "s.toml").unwrap();
        assert_eq!(v(Saturation::AsWritten, true), [true]);
        assert_eq!(v(Saturation::AsWritten, false), [false]);
        assert_eq!(v(Saturation::Off, true), [false]);
        assert_eq!(v(Saturation::Both, true), [true, false]);
        let e = variants(Saturation::Both, false, "s.toml").unwrap_err();
        assert!(
            e.is_input() && e.to_string().contains("never saturates"),
            "{e}"
        );
    }

    #[test]
    fn a_fit_or_the_reason_there_is_none() {
        // ptp = 0.5 mu^2: exponent 2, prefactor 0.5.
        let x = [0.05, 0.1, 0.2];
        let y: Vec<f64> = x.iter().map(|m| 0.5 * m * m).collect();
        let f = Fit::of(&x, &y);
        let p = f.fit.as_ref().expect("a clean power law fits");
        assert!((p.k - 2.0).abs() < 1e-9 && (p.c - 0.5).abs() < 1e-9 && f.error.is_none());
        let (fx, fy) = fitted_line(p, &x);
        assert_eq!(fx, [0.05, 0.2]);
        assert!((fy[1] - 0.5 * 0.2 * 0.2).abs() < 1e-12);
        let none = Fit::of(&[0.1], &[0.2]);
        assert!(none.fit.is_none() && none.error.is_some());
    }

    #[test]
    fn the_claimed_slope_runs_through_the_geometric_middle() {
        // Points on y = x (slope 1), drawn with slope 2: through (sqrt(0.1 * 0.4), same).
        let (x, y) = ([0.1, 0.4, 0.2], [0.1, 0.4, f64::NAN]);
        let (cx, cy) = claimed_line(2.0, &x, &y).unwrap();
        let mid: f64 = (0.1f64 * 0.4).sqrt();
        assert_eq!(cx, [0.1, 0.4]);
        assert!((cy[0] - mid * (0.1 / mid).powi(2)).abs() < 1e-12, "{cy:?}");
        assert!((cy[1] - mid * (0.4 / mid).powi(2)).abs() < 1e-12, "{cy:?}");
        assert!(
            claimed_line(2.0, &[0.1], &[0.0]).is_none(),
            "no positive point"
        );
    }
}
