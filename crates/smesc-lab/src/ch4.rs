//! The chapter 4.5 study: the two LTI scenarios of the thesis under each reading of what the
//! text leaves open (the initial input, the period rule of the time scaling, the restart of
//! the monitoring function, the sign memory, the gain, the reference's saturation). Each reading
//! is written as a scenario and run through the simulator; `examples/ch4.rs` prints the table.

use smesc_core::{PeriodRule, Restart, SignMemory};
use smesc_sim::{run, run::run_open_loop, RunOptions, RunOutput, Scenario, Summary};

use crate::tune::DISCRETIZATION_MARGIN;
use crate::LabError;

/// Which plant of ch. 4.5.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ch4Plant {
    /// Eq. (4.23): `A = [[0,1],[-4,-2]]`, `B = C = I`.
    One,
    /// Eq. (4.28): `A = [[0,1],[-40,-20]]`, `B = 10 I`, `C = I`.
    Two,
}

/// A plant of ch. 4.5 and the time-scaling factor applied to the controller (`eta = 1`: the
/// controller unscaled, the thesis' scenario 1 "in the time-scale t = tau").
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Case {
    /// The plant.
    pub plant: Ch4Plant,
    /// The time-scaling factor (the thesis: 1 for scenario 1, 0.01 in Fig. 4.4, 0.1 in Fig. 4.6).
    pub eta: f64,
}

impl Case {
    /// The thesis' scenario 1 (controller unscaled).
    pub const ONE: Self = Self {
        plant: Ch4Plant::One,
        eta: 1.0,
    };

    /// Scenario 2 with the controller scaled by `eta`.
    #[must_use]
    pub fn two(eta: f64) -> Self {
        Self {
            plant: Ch4Plant::Two,
            eta,
        }
    }

    /// Short name for tables.
    #[must_use]
    pub fn name(self) -> String {
        let p = match self.plant {
            Ch4Plant::One => "S1",
            Ch4Plant::Two => "S2",
        };
        format!("{p} eta={}", self.eta)
    }

    /// The `[plant]` table: `A`, `B`, `C = I`, `z(0) = (3, -1.5)`, the objective of eq. (4.25)
    /// with epsilon = 0.1, RK4.
    fn plant_table(self, rest: bool) -> String {
        let (a, b) = match self.plant {
            Ch4Plant::One => ("[[0.0, 1.0], [-4.0, -2.0]]", "[[1.0, 0.0], [0.0, 1.0]]"),
            Ch4Plant::Two => ("[[0.0, 1.0], [-40.0, -20.0]]", "[[10.0, 0.0], [0.0, 10.0]]"),
        };
        format!(
            "[plant]\nkind = \"lti\"\na = {a}\nb = {b}\nc = [[1.0, 0.0], [0.0, 1.0]]\n\
             z0 = [3.0, -1.5]\ninitial = \"{}\"\nintegrator = \"rk4\"\n\
             objective = \"5 - (z1^2 + z2^2 - 2*0.1*z1*z2)\"\noptimum = [0.0, 0.0]\n",
            if rest { "rest" } else { "zero" }
        )
    }
}

/// The gain of a reading, before scaling.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Gain {
    /// A constant `rho` (the thesis: 5).
    Constant(f64),
    /// Eq. (2.17) with (4.19): `rho = eta [(p + lambda |e|)/L_h + gamma]`.
    Bounded {
        /// `L_h` (the thesis' `k_pmin` = 5).
        lh: f64,
        /// `gamma` (the thesis: 0.1).
        gamma: f64,
    },
}

/// One reading of ch. 4.5: every choice the text leaves open.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reading {
    /// `v(0) = 0` (with `x(0) = z0`) or the plant at rest at `z0`.
    pub rest: bool,
    /// How the search period scales.
    pub period: PeriodRule,
    /// Restart of the monitoring function at direction changes.
    pub restart: Restart,
    /// One sign estimate or one per direction.
    pub sign_memory: SignMemory,
    /// The gain before scaling.
    pub gain: Gain,
    /// The reference's saturation (the thesis: 10).
    pub ramp_limit: f64,
}

impl Reading {
    /// The text as printed: `v(0) = 0`, `Ts * eta`, the ch. 2 controller, `rho = 5`, limit 10.
    pub const PRINTED: Self = Self {
        rest: false,
        period: PeriodRule::Multiply,
        restart: Restart::EveryDirection,
        sign_memory: SignMemory::Shared,
        gain: Gain::Constant(5.0),
        ramp_limit: 10.0,
    };

    /// Short description for tables.
    #[must_use]
    pub fn describe(&self) -> String {
        let gain = match self.gain {
            Gain::Constant(r) => format!("rho={r}"),
            Gain::Bounded { lh, gamma } => format!("rho=(p+l|e|)/{lh}+{gamma}"),
        };
        format!(
            "{:<4} {:<8} {:<7} {:<6} {:<20} rmax={}",
            if self.rest { "rest" } else { "v0=0" },
            self.period.name(),
            match self.restart {
                Restart::EveryDirection => "restart",
                Restart::Never => "no-rst",
            },
            match self.sign_memory {
                SignMemory::Shared => "U",
                SignMemory::PerDirection => "U_i",
            },
            gain,
            self.ramp_limit
        )
    }

    /// The scenario of this reading on `case`, `duration_s` long at `dt`: the controller
    /// parameters of ch. 4.5 before scaling (`p = 5`, `lambda = 20`, `mu = 0.1`, `Ts = 1 s`,
    /// `r(0) = y(0)`), scaled by the case's `eta`.
    pub fn scenario(&self, case: Case, duration_s: f64, dt: f64) -> Result<Scenario, LabError> {
        let gain = match self.gain {
            Gain::Constant(r) => format!("rho = {r:?}\n"),
            Gain::Bounded { lh, gamma } => {
                format!("[controller.modulation]\nlh = {lh:?}\ngamma = {gamma:?}\n")
            }
        };
        let text = format!(
            "name = \"ch4 {} {}\"\nt_end = {duration_s:?}\ndt = {dt:?}\n{}\n\
             [controller]\nmethod = \"monitoring\"\nperiod = 1.0\nramp = 5.0\n\
             ramp_limit = {:?}\nlambda = 20.0\nmu = 0.1\neta = {:?}\nperiod_rule = \"{}\"\n\
             restart = {}\nsign_memory = \"{}\"\n{gain}",
            case.name(),
            self.describe()
                .split_whitespace()
                .collect::<Vec<_>>()
                .join(" "),
            case.plant_table(self.rest),
            self.ramp_limit,
            case.eta,
            match self.period {
                PeriodRule::Divide => "divide",
                PeriodRule::Multiply => "multiply",
                PeriodRule::Keep => "keep",
            },
            self.restart == Restart::EveryDirection,
            match self.sign_memory {
                SignMemory::Shared => "shared",
                SignMemory::PerDirection => "per-direction",
            },
        );
        Ok(Scenario::from_toml(&text, "<ch. 4.5 study>")?)
    }
}

/// One row of the study.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// The closed loop.
    pub closed: Summary,
    /// The open loop (the input held) from the same initial state.
    pub open: Summary,
}

/// Runs `reading` on `case` for `duration_s` at `dt`, and the open loop beside it. "At the
/// optimum" is `||z - z*|| < 0.1`.
pub fn experiment(
    case: Case,
    reading: &Reading,
    duration_s: f64,
    dt: f64,
) -> Result<Outcome, LabError> {
    let s = reading.scenario(case, duration_s, dt)?;
    let quiet = RunOptions { record: false };
    Ok(Outcome {
        closed: run(&s, quiet)?.summary,
        open: run_open_loop(&s, quiet)?.summary,
    })
}

/// Every reading the study tries: both initial inputs, the three period rules, restart or not,
/// shared or per-direction signs, three gains, two saturation levels.
#[must_use]
pub fn readings() -> Vec<Reading> {
    let mut readings = Vec::new();
    for rest in [false, true] {
        for period in [PeriodRule::Divide, PeriodRule::Multiply, PeriodRule::Keep] {
            for restart in [Restart::EveryDirection, Restart::Never] {
                for sign_memory in [SignMemory::Shared, SignMemory::PerDirection] {
                    for gain in [
                        Gain::Constant(5.0),
                        Gain::Constant(50.0),
                        Gain::Bounded {
                            lh: 5.0,
                            gamma: 0.1,
                        },
                    ] {
                        for ramp_limit in [10.0, 5.5] {
                            readings.push(Reading {
                                rest,
                                period,
                                restart,
                                sign_memory,
                                gain,
                                ramp_limit,
                            });
                        }
                    }
                }
            }
        }
    }
    readings
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The printed reading of scenario 2 at eta = 0.01 is the shipped scenario
    /// `thesis-ch4-s2-eta0.01.toml`: the same controller and plant.
    #[test]
    fn a_reading_is_a_scenario() {
        let s = Reading::PRINTED
            .scenario(Case::two(0.01), 10.0, 1e-3)
            .unwrap();
        let spec = s.controller_spec(s.method).unwrap();
        let c = spec.monitoring().unwrap();
        // p, lambda, rho times eta; Ts times eta (as printed).
        assert!((c.ramp - 5.0 * 0.01).abs() < 1e-15);
        assert!((c.lambda - 20.0 * 0.01).abs() < 1e-15);
        assert!((c.period_s - 0.01).abs() < 1e-15);
        assert_eq!(s.plant.x0, vec![0.0, 0.0], "v(0) = 0 as printed");
        let rest = Reading {
            rest: true,
            ..Reading::PRINTED
        }
        .scenario(Case::two(0.01), 10.0, 1e-3)
        .unwrap();
        // At rest at z0 = (3, -1.5): B v = -A x0 with A = [[0,1],[-40,-20]], B = 10 I.
        assert_eq!(rest.plant.x0, vec![0.15, 9.0]);
        assert_eq!(readings().len(), 2 * 3 * 2 * 2 * 3 * 2);
    }
}

/// The band rule of the region study: the monitoring function's `mu` above the change the
/// plant's lag lets `y` make, `mu = 1.25 eta rho_0 L tau` (the quasi-static condition of
/// `smesc tune`, `docs/tuning.md`, with the time-scaled gain `eta rho_0`), where `L` bounds
/// `|dy/dv|` (e.g. `|grad h(z0)| |G|` through the DC gain `G`) and `tau` is the lag the plant's
/// `y` trails its input by (its slowest time constant, or its settling time for a bound with more
/// margin).
#[must_use]
pub fn region_mu(eta: f64, rho0: f64, slope: f64, tau: f64) -> f64 {
    DISCRETIZATION_MARGIN * eta * rho0 * slope * tau
}

/// The gains the region study gives a ch. 4.5 scenario at each `eta`, from what is known of
/// the plant and the map before the first run (`docs/tuning.md`, "Chapter 4"):
///
/// - `mu` by [`region_mu`] with the plant's slowest time constant `tau`;
/// - `lambda` by the switching-interval condition: where the sliding condition fails (near a
///   directional extremum) the monitoring function switches every `mu / (eta lambda |e|)` s,
///   which must not be shorter than `tau`, or `y` answers the direction before the last
///   switching and the search walks downhill; with `mu` from the band rule this is
///   `lambda <= 1.25 rho_0 L / |e|_max`, `|e|_max` the largest `|y - r|` (the reference's
///   saturation less the lowest `y`), and never above the thesis' `lambda = 20`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RegionRule {
    /// The unscaled monitoring gain `rho_0` (the thesis' 5).
    pub rho0: f64,
    /// The bound `L` on `|dy/dv|`.
    pub slope: f64,
    /// The plant's slowest time constant (s).
    pub tau: f64,
    /// The largest `|e| = |y - r|` the run meets (the saturation less the lowest `y`).
    pub e_max: f64,
}

impl RegionRule {
    /// The largest `lambda` the rule gives: the thesis' ch. 4.5 value.
    pub const LAMBDA_MAX: f64 = 20.0;

    /// `mu` at `eta`.
    #[must_use]
    pub fn mu(&self, eta: f64) -> f64 {
        region_mu(eta, self.rho0, self.slope, self.tau)
    }

    /// `lambda` (the same at every `eta`: both sides of its condition scale with `eta`).
    #[must_use]
    pub fn lambda(&self) -> f64 {
        (DISCRETIZATION_MARGIN * self.rho0 * self.slope / self.e_max).min(Self::LAMBDA_MAX)
    }
}

/// One point of the region of convergence.
#[derive(Clone, Debug, serde::Serialize)]
pub struct RegionPoint {
    /// The time-scaling factor.
    pub eta: f64,
    /// The initial state `z(0)` (the plant at rest there).
    pub z0: Vec<f64>,
    /// The band the rule gave.
    pub mu: f64,
    /// The `lambda` the rule gave.
    pub lambda: f64,
    /// Final `||z - z*||`: one point of the limit cycle the run ends in.
    pub error_final: Option<f64>,
    /// The largest `||z - z*||` over the last fifth of the run, from the recorded trace: the
    /// reach of the limit cycle, what "stays within" is judged by.
    pub tail_max: Option<f64>,
    /// Final `y`.
    pub y_final: f64,
    /// First time within the tolerance.
    pub first_reach_time: Option<f64>,
    /// Within the tolerance for good from then on.
    pub reach_time: Option<f64>,
}

/// Runs `base` (a ch. 4.5 scenario from rest, `monitoring-observer` or `monitoring`, e.g.
/// `scenarios/paper-2405.15879-s2.toml`, with the gains the rule does not set) at every `eta`
/// and `z0`, with `mu` and `lambda` from `rule` and `t_end = horizon / eta`, in parallel.
///
/// # Errors
/// The first run that cannot be set up.
pub fn region(
    base: &Scenario,
    etas: &[f64],
    z0s: &[Vec<f64>],
    rule: &RegionRule,
    horizon: f64,
) -> Result<Vec<RegionPoint>, LabError> {
    use rayon::prelude::*;
    let jobs: Vec<(f64, Vec<f64>)> = etas
        .iter()
        .flat_map(|&e| z0s.iter().map(move |z| (e, z.clone())))
        .collect();
    let lambda = rule.lambda();
    jobs.par_iter()
        .map(|(eta, z0)| {
            let mu = rule.mu(*eta);
            let arr =
                |v: &[f64]| toml::Value::Array(v.iter().map(|x| toml::Value::Float(*x)).collect());
            let sets = vec![
                ("controller.eta".to_string(), toml::Value::Float(*eta)),
                ("controller.mu".to_string(), toml::Value::Float(mu)),
                ("controller.lambda".to_string(), toml::Value::Float(lambda)),
                ("t_end".to_string(), toml::Value::Float(horizon / eta)),
                ("plant.z0".to_string(), arr(z0)),
            ];
            let s = base.with_overrides(&sets)?;
            let RunOutput {
                trace,
                summary: out,
                ..
            } = run(&s, RunOptions { record: true })?;
            let tail_max = match (out.optimum.as_deref(), trace.t.last()) {
                (Some(opt), Some(&t_last)) => trace.largest_distance(opt, 0.8 * t_last),
                _ => None,
            };
            Ok(RegionPoint {
                eta: *eta,
                z0: z0.clone(),
                mu,
                lambda,
                error_final: out.error_final,
                tail_max,
                y_final: out.y_final,
                first_reach_time: out.first_reach_time,
                reach_time: out.reach_time,
            })
        })
        .collect()
}

/// Draws the region of convergence into `dir/{stem}.png` and `.svg`: the largest `||z - z*||`
/// over the last fifth of each run ([`RegionPoint::tail_max`], or the final error where there is
/// none) against `eta` (both axes logarithmic), one line with markers for each scenario and
/// initial state of `studies` (a label and the points [`region`] returned), and the tolerance
/// `tolerance` as a dashed line: a point below it stayed within it. Runs without a finite value
/// are left out of their line.
///
/// # Errors
/// [`LabError::Plot`] when the figure cannot be drawn or written.
pub fn plot_region(
    studies: &[(&str, &[RegionPoint])],
    tolerance: f64,
    dir: &std::path::Path,
    stem: &str,
) -> Result<Vec<std::path::PathBuf>, LabError> {
    use smesc_plot::{plot_lines, Axes, Line, LineStyle, PlotOptions};
    // One series per (study, z0), in the order the points came.
    let mut series: Vec<(String, Vec<f64>, Vec<f64>)> = Vec::new();
    for (label, points) in studies {
        for p in *points {
            let name = format!("{label}, z0 = ({})", fmt_z0(&p.z0));
            let i = match series.iter().position(|(n, _, _)| *n == name) {
                Some(i) => i,
                None => {
                    series.push((name, Vec::new(), Vec::new()));
                    series.len() - 1
                }
            };
            if let Some(err) = p
                .tail_max
                .or(p.error_final)
                .filter(|e| e.is_finite() && *e > 0.0)
            {
                series[i].1.push(p.eta);
                series[i].2.push(err);
            }
        }
    }
    let etas = studies.iter().flat_map(|(_, ps)| ps.iter().map(|p| p.eta));
    let (lo, hi) = etas.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), e| {
        (lo.min(e), hi.max(e))
    });
    let band = [lo, hi];
    let level = [tolerance, tolerance];
    let mut lines: Vec<Line<'_>> = series
        .iter()
        .filter(|(_, x, _)| !x.is_empty())
        .map(|(name, x, y)| Line::new(name.clone(), x, y).style(LineStyle::SolidWithMarkers))
        .collect();
    if lo.is_finite() {
        lines.push(
            Line::new(format!("tolerance {tolerance}"), &band, &level).style(LineStyle::Dashed),
        );
    }
    plot_lines(
        &lines,
        &Axes::new("eta (time scaling)", "largest ||z - z*||, last fifth").log_log(),
        &PlotOptions::titled("Ch. 4.5 from rest: distance to z* at the end against eta"),
        dir,
        stem,
    )
    .map_err(LabError::plot(format!("cannot draw {stem}")))
}

fn fmt_z0(z0: &[f64]) -> String {
    z0.iter()
        .map(|v| v.to_string())
        .collect::<Vec<_>>()
        .join(", ")
}
