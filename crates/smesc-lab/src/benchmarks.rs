//! A suite of benchmark problems defined by others (`benchmarks/*.toml`, `docs/benchmarks.md`):
//! every method on every problem from a seeded set of starting points, and a leaderboard.
//!
//! A problem file holds a `[problem]` table (name, source, the known optimum, the box the
//! starting points are drawn from, how many, the seed, the short horizon, and optionally a
//! drift of the optimum) and a `[scenario]` table, a scenario file's keys with the methods'
//! documented tunings. A drifting optimum (`drift_amplitude`, `drift_omega`) shifts the input:
//! the map is evaluated at `y = h(x - a sin(w t))` element by element, so the optimum is
//! `x*(t) = optimum + a sin(w t)` with the same `y*`. A scenario says the same with the time `t`
//! in its objective, each `x_i` written `(x_i - a_i*sin(w_i*t))`, and runs step for step as the
//! suite's drifting map (tested below); the suite keeps its own plant for the metrics against
//! the moving optimum.

use std::path::{Path, PathBuf};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use smesc_analysis::quantile;
use smesc_core::Controller;
use smesc_plants::Plant;
use smesc_sim::engine::{simulate, Flow, Measurement, Observer, Setup, Stepped, StopReason};
use smesc_sim::observe::tail_start;
use smesc_sim::overrides::parse_value;
use smesc_sim::{run_method, MapSpec, Method, RunOptions, Scenario};

use crate::{Field, LabError};

/// The most starting points a problem may ask for (`starts`): the points are drawn, each of
/// `n` inputs, before the first run.
pub const MAX_STARTS: usize = 10_000;

/// The `[problem]` table.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ProblemKeys {
    /// Short name.
    pub name: String,
    /// Who defined it, where.
    pub source: String,
    /// The optimum (at `t = 0` for a drifting one).
    pub optimum: Vec<f64>,
    /// `y` at the optimum.
    pub y_optimum: f64,
    /// The box the starting points are drawn from, one `[min, max]` per input; without it the
    /// scenario's `x0` is the only start.
    pub starts_box: Option<Vec<[f64; 2]>>,
    /// How many starting points (full horizon).
    pub starts: Option<usize>,
    /// Seed of the starting points.
    pub seed: Option<u64>,
    /// The simulated time of the short horizon (s).
    pub short_t_end: f64,
    /// Drift amplitude `a` per input.
    pub drift_amplitude: Option<Vec<f64>>,
    /// Drift angular frequency `w` per input (rad/s).
    pub drift_omega: Option<Vec<f64>>,
}

/// One problem, read.
#[derive(Clone, Debug)]
pub struct Problem {
    /// The `[problem]` table.
    pub keys: ProblemKeys,
    /// The scenario.
    pub scenario: Scenario,
    /// The file.
    pub file: PathBuf,
}

/// How long the suite runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Horizon {
    /// Each problem's `short_t_end`, two starting points.
    Short,
    /// The scenario's `t_end`, every starting point.
    Full,
}

/// Reads one problem file.
///
/// # Errors
/// [`LabError::File`] naming the file and key for a bad `[problem]` table; the scenario's
/// own errors for `[scenario]`.
pub fn read_problem(path: &Path) -> Result<Problem, LabError> {
    let file = path.display().to_string();
    let bad = |message: String| LabError::File {
        file: file.clone(),
        message,
    };
    let text = std::fs::read_to_string(path).map_err(LabError::io(file.clone()))?;
    let mut table: toml::Table = text.parse().map_err(|e| bad(format!("{e}")))?;
    let problem = table
        .remove("problem")
        .ok_or_else(|| bad("missing the [problem] table".into()))?;
    let keys: ProblemKeys = problem
        .try_into()
        .map_err(|e| bad(format!("[problem]: {e}")))?;
    let scenario = table
        .remove("scenario")
        .and_then(|v| v.as_table().cloned())
        .ok_or_else(|| bad("missing the [scenario] table".into()))?;
    if let Some(k) = table.keys().next() {
        return Err(bad(format!(
            "unknown table `{k}`: a problem file has [problem] and [scenario]"
        )));
    }
    let scenario = Scenario::from_document(scenario, &format!("{file} [scenario]"))?;
    let n = scenario.inputs();
    let len_ok = |v: &Option<Vec<f64>>| v.as_ref().map_or(true, |v| v.len() == n);
    if keys.optimum.len() != n || !len_ok(&keys.drift_amplitude) || !len_ok(&keys.drift_omega) {
        return Err(bad(format!(
            "[problem]: optimum, drift_amplitude and drift_omega need one value per input ({n})"
        )));
    }
    if keys.drift_amplitude.is_some() != keys.drift_omega.is_some() {
        return Err(bad(
            "[problem]: give drift_amplitude and drift_omega together".into(),
        ));
    }
    if keys.drift_amplitude.is_some() && scenario.plant.model.is_some() {
        return Err(bad("[problem]: a drift applies to a static map only".into()));
    }
    if let Some(b) = &keys.starts_box {
        if b.len() != n
            || b.iter()
                .any(|[lo, hi]| !(lo.is_finite() && hi.is_finite() && lo <= hi))
        {
            return Err(bad(format!(
                "[problem]: starts_box needs {n} finite [min, max] pairs with min <= max"
            )));
        }
    }
    if keys.starts.is_some_and(|k| k > MAX_STARTS) {
        return Err(bad(format!(
            "[problem]: starts must be at most {MAX_STARTS}, got {}",
            keys.starts.unwrap_or(0)
        )));
    }
    if !(keys.short_t_end.is_finite() && keys.short_t_end > 0.0) {
        return Err(bad("[problem]: short_t_end must be a time > 0 s".into()));
    }
    Ok(Problem {
        keys,
        scenario,
        file: path.to_path_buf(),
    })
}

/// Reads every `*.toml` of `dir`, in name order.
///
/// # Errors
/// The first file that does not read.
pub fn read_dir(dir: &Path) -> Result<Vec<Problem>, LabError> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(LabError::io(dir.display().to_string()))?
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    files.iter().map(|f| read_problem(f)).collect()
}

/// The problem files of a suite folder ([`read_dir`]), refusing a folder that holds none.
///
/// # Errors
/// As [`read_dir`]; [`LabError::Option`] naming the folder ([`Field::Dir`]) when there is no `*.toml` in it.
pub fn read_suite(dir: &Path) -> Result<Vec<Problem>, LabError> {
    let problems = read_dir(dir)?;
    if problems.is_empty() {
        return Err(LabError::option_value(
            Field::Dir,
            dir.display().to_string(),
            "no problem files (*.toml)",
        ));
    }
    Ok(problems)
}

/// The methods a suite runs: those given, each once in the order first given, or every method
/// ([`Method::ALL`]) when none is.
#[must_use]
pub fn suite_methods(given: &[Method]) -> Vec<Method> {
    if given.is_empty() {
        return Method::ALL.to_vec();
    }
    let mut out = Vec::new();
    for m in given {
        if !out.contains(m) {
            out.push(*m);
        }
    }
    out
}

impl Problem {
    /// The starting points: the scenario's `x0`, then draws from the box.
    #[must_use]
    pub fn starts(&self, horizon: Horizon) -> Vec<Vec<f64>> {
        let mut out = vec![self.scenario.plant.x0.clone()];
        let Some(b) = &self.keys.starts_box else {
            return out;
        };
        let count = match horizon {
            Horizon::Short => 2,
            Horizon::Full => self.keys.starts.unwrap_or(5).max(1),
        };
        let mut rng = ChaCha8Rng::seed_from_u64(self.keys.seed.unwrap_or(1));
        while out.len() < count {
            out.push(b.iter().map(|[lo, hi]| rng.gen_range(*lo..=*hi)).collect());
        }
        out
    }
}

/// What one run measured.
#[derive(Clone, Debug, Serialize)]
pub struct Outcome {
    /// Steps until within the tolerance of the optimum for good.
    pub reach_steps: Option<u64>,
    /// Final distance from the optimum (where the run stopped, if it stopped early).
    pub error_final: f64,
    /// Mean of `|y* - y|` over the tail (the last fifth) for a moving optimum; `None` for a
    /// fixed one, and for a run that stopped before the end (it has no whole tail).
    pub tracking_loss: Option<f64>,
    /// Why the run ended: `end`, or `diverged` when it left the divergence bound (a failure,
    /// whatever its error at that step).
    pub stop: StopReason,
}

impl Outcome {
    /// Whether the run ran to its end and ended within `tolerance` of the optimum.
    #[must_use]
    pub fn success(&self, tolerance: f64) -> bool {
        self.stop == StopReason::End && self.error_final < tolerance
    }
}

/// One cell of the leaderboard.
#[derive(Clone, Debug, Serialize)]
pub struct Entry {
    /// The problem.
    pub problem: String,
    /// The method.
    pub method: Method,
    /// Runs made.
    pub runs: usize,
    /// Runs that ran to the end and ended within the tolerance.
    pub successes: usize,
    /// Runs that stopped at the divergence bound before the end (failures).
    pub diverged: usize,
    /// Median steps to the tolerance for good, over the successes.
    pub steps_median: Option<f64>,
    /// 90th percentile of those.
    pub steps_p90: Option<f64>,
    /// Median final error over all runs.
    pub error_median: f64,
    /// Mean tracking loss (`|y* - y|` over the tail) over the runs that reached the end;
    /// `None` for a fixed optimum or when no run did.
    pub tracking_loss: Option<f64>,
    /// Why the method could not run, if it could not.
    pub error: Option<String>,
}

/// The drifting static map: `y = h(x - a sin(w t))`.
struct Drifting<'a> {
    map: &'a MapSpec,
    optimum: &'a [f64],
    y_optimum: f64,
    amplitude: &'a [f64],
    omega: &'a [f64],
    shifted: Vec<f64>,
}

impl Plant for Drifting<'_> {
    fn inputs(&self) -> usize {
        self.optimum.len()
    }
    fn position_dim(&self) -> usize {
        self.optimum.len()
    }
    fn initial_input(&self, _theta: &mut [f64]) {}
    fn output(&mut self, theta: &[f64], t: f64) -> f64 {
        for i in 0..theta.len() {
            self.shifted[i] = theta[i] - self.amplitude[i] * (self.omega[i] * t).sin();
        }
        self.map.eval(&self.shifted)
    }
    fn advance(&mut self, _theta: &[f64], _t: f64, _dt: f64) {}
    fn position_is_input(&self) -> bool {
        true
    }
    fn position_into(&self, theta: &[f64], out: &mut [f64]) {
        out.copy_from_slice(theta);
    }
    fn optimum_into(&self, _t: f64, out: &mut [f64]) -> Option<f64> {
        // The loop evaluates this at schedule changes only; the observer below follows the
        // drift itself.
        out.copy_from_slice(self.optimum);
        Some(self.y_optimum)
    }
    fn reset(&mut self) {}
}

/// Reach for good, final error and tracking loss against the moving optimum.
struct Follow<'a> {
    optimum: &'a [f64],
    y_optimum: f64,
    amplitude: &'a [f64],
    omega: &'a [f64],
    tolerance2: f64,
    tail: u64,
    last_outside: Option<u64>,
    loss: f64,
    count: u64,
}

impl Follow<'_> {
    fn dist2(&self, x: &[f64], t: f64) -> f64 {
        (0..x.len())
            .map(|i| {
                let d = x[i] - self.optimum[i] - self.amplitude[i] * (self.omega[i] * t).sin();
                d * d
            })
            .sum()
    }
}

impl Observer for Follow<'_> {
    fn measured(&mut self, m: &Measurement<'_>) {
        if !(self.dist2(m.x, m.t) < self.tolerance2 && m.y_true.is_finite()) {
            self.last_outside = Some(m.k);
        }
        if m.k >= self.tail {
            self.loss += (self.y_optimum - m.y_true).abs();
            self.count += 1;
        }
    }
    fn stepped(&mut self, _s: &Stepped<'_>) -> Flow {
        Flow::Continue(())
    }
}

fn run_one(problem: &Problem, method: Method, x0: &[f64], t_end: f64) -> Result<Outcome, LabError> {
    let x0_value = toml::Value::Array(x0.iter().map(|v| toml::Value::Float(*v)).collect());
    let sets = vec![
        ("plant.x0".to_string(), x0_value),
        ("t_end".to_string(), parse_value(&t_end.to_string())),
    ];
    let s = problem.scenario.with_overrides(&sets)?;
    let tol = s.metrics.tolerance;
    match (&problem.keys.drift_amplitude, &problem.keys.drift_omega) {
        (Some(a), Some(w)) => {
            let steps = s.steps();
            let mut follow = Follow {
                optimum: &problem.keys.optimum,
                y_optimum: problem.keys.y_optimum,
                amplitude: a,
                omega: w,
                tolerance2: tol * tol,
                tail: tail_start(steps, 0.2),
                last_outside: None,
                loss: 0.0,
                count: 0,
            };
            let end = drifting_run(problem, &s, method, (a, w), &mut follow)?;
            let error = follow.dist2(&end.x, end.t_end).sqrt();
            let whole = end.stop == StopReason::End;
            Ok(Outcome {
                reach_steps: (whole && error < tol && end.y.is_finite())
                    .then(|| follow.last_outside.map_or(0, |k| k + 1)),
                error_final: error,
                tracking_loss: (whole && follow.count > 0)
                    .then(|| follow.loss / follow.count as f64),
                stop: end.stop,
            })
        }
        _ => {
            let out = run_method(&s, method, RunOptions { record: false })?.summary;
            let error = out.error_final.unwrap_or(f64::NAN);
            let whole = out.stop_reason == StopReason::End;
            Ok(Outcome {
                reach_steps: out
                    .reach_time
                    .filter(|_| whole)
                    .map(|t| (t / s.dt_s).round() as u64),
                error_final: error,
                // A fixed optimum has no tracking loss to speak of; a model's moving one does,
                // over a tail the run reached: a run stopped early scores none.
                tracking_loss: out
                    .tracking
                    .as_ref()
                    .filter(|_| whole)
                    .map(|t| t.tail_mean_loss.abs()),
                stop: out.stop_reason,
            })
        }
    }
}

/// One run of `method` on the drifting map of `problem`, from the scenario `s`'s `x0`, watched
/// by `observer`.
fn drifting_run<O: Observer>(
    problem: &Problem,
    s: &Scenario,
    method: Method,
    (amplitude, omega): (&[f64], &[f64]),
    observer: &mut O,
) -> Result<smesc_sim::engine::Outcome, LabError> {
    let controller = s.build_controller(method)?;
    let limits = s.input_limits(method)?;
    let x0 = &s.plant.x0;
    let mut plant = Drifting {
        map: &s.plant.map,
        optimum: &problem.keys.optimum,
        y_optimum: problem.keys.y_optimum,
        amplitude,
        omega,
        shifted: vec![0.0; x0.len()],
    };
    let setup = Setup {
        x0,
        steps: s.steps(),
        dt_s: s.dt_s,
        noise: s.noise,
        change_times: &[],
        first_step: 0,
        limits: limits.as_ref().map(smesc_sim::InputLimits::limits),
    };
    Ok(smesc_sim::with_controller!(controller, c => {
        let mut c = c;
        drive(&mut c, &mut plant, &setup, observer)
    }))
}

fn drive<C: Controller, O: Observer>(
    c: &mut C,
    plant: &mut Drifting<'_>,
    setup: &Setup<'_>,
    observer: &mut O,
) -> smesc_sim::engine::Outcome {
    simulate(c, plant, setup, observer)
}

/// Runs every method on every problem (in parallel over the runs) and returns the leaderboard,
/// problem by problem, best first: most successes, then fewest median steps.
#[must_use]
pub fn run_suite(problems: &[Problem], methods: &[Method], horizon: Horizon) -> Vec<Entry> {
    let mut jobs = Vec::new();
    for (pi, p) in problems.iter().enumerate() {
        for &m in methods {
            for x0 in p.starts(horizon) {
                jobs.push((pi, m, x0));
            }
        }
    }
    let results: Vec<Result<Outcome, String>> = jobs
        .par_iter()
        .map(|(pi, m, x0)| {
            let p = &problems[*pi];
            let t_end = match horizon {
                Horizon::Short => p.keys.short_t_end.min(p.scenario.t_end_s),
                Horizon::Full => p.scenario.t_end_s,
            };
            run_one(p, *m, x0, t_end).map_err(|e| e.to_string())
        })
        .collect();
    let mut entries = Vec::new();
    for (pi, p) in problems.iter().enumerate() {
        let mut rows: Vec<Entry> = methods
            .iter()
            .map(|&m| {
                let mine: Vec<&Result<Outcome, String>> = jobs
                    .iter()
                    .zip(&results)
                    .filter(|((j, jm, _), _)| *j == pi && *jm == m)
                    .map(|(_, r)| r)
                    .collect();
                let error = mine.iter().find_map(|r| r.as_ref().err().cloned());
                let ok: Vec<&Outcome> = mine.iter().filter_map(|r| r.as_ref().ok()).collect();
                let tol = p.scenario.metrics.tolerance;
                let mut steps: Vec<f64> = ok
                    .iter()
                    .filter(|o| o.success(tol))
                    .filter_map(|o| o.reach_steps.map(|s| s as f64))
                    .collect();
                steps.sort_by(f64::total_cmp);
                let mut errs: Vec<f64> = ok.iter().map(|o| o.error_final).collect();
                errs.sort_by(f64::total_cmp);
                Entry {
                    problem: p.keys.name.clone(),
                    method: m,
                    runs: ok.len(),
                    successes: ok.iter().filter(|o| o.success(tol)).count(),
                    diverged: ok.iter().filter(|o| o.stop == StopReason::Diverged).count(),
                    steps_median: quantile(&steps, 0.5),
                    steps_p90: quantile(&steps, 0.9),
                    error_median: quantile(&errs, 0.5).unwrap_or(f64::NAN),
                    tracking_loss: {
                        let losses: Vec<f64> = ok.iter().filter_map(|o| o.tracking_loss).collect();
                        (!losses.is_empty())
                            .then(|| losses.iter().sum::<f64>() / losses.len() as f64)
                    },
                    error,
                }
            })
            .collect();
        rows.sort_by(|a, b| {
            b.successes
                .cmp(&a.successes)
                .then(
                    a.steps_median
                        .unwrap_or(f64::INFINITY)
                        .total_cmp(&b.steps_median.unwrap_or(f64::INFINITY)),
                )
                .then(a.error_median.total_cmp(&b.error_median))
        });
        entries.extend(rows);
    }
    entries
}

fn num(v: f64) -> String {
    if v.is_finite() && v.abs() < 1e4 {
        format!("{v:.3}")
    } else {
        format!("{v:.2e}")
    }
}

/// The leaderboard as a Markdown table.
#[must_use]
pub fn markdown(entries: &[Entry]) -> String {
    let f = |v: Option<f64>| v.map_or_else(|| "-".to_string(), |x| format!("{x:.0}"));
    let mut out = String::from(
        "| problem | method | success | steps median | steps p90 | final error (median) | tracking loss |\n|---|---|---|---|---|---|---|\n",
    );
    for e in entries {
        if let Some(err) = &e.error {
            if e.runs == 0 {
                out.push_str(&format!(
                    "| {} | {} | does not run: {} | | | | |\n",
                    e.problem,
                    e.method,
                    err.find("key `")
                        .map_or(err.as_str(), |i| &err[i..])
                        .replace('|', "/")
                ));
                continue;
            }
        }
        let diverged = if e.diverged > 0 {
            format!(" ({} diverged)", e.diverged)
        } else {
            String::new()
        };
        out.push_str(&format!(
            "| {} | {} | {}/{}{} | {} | {} | {} | {} |\n",
            e.problem,
            e.method,
            e.successes,
            e.runs,
            diverged,
            f(e.steps_median),
            f(e.steps_p90),
            num(e.error_median),
            e.tracking_loss.map_or_else(|| "-".to_string(), num)
        ));
    }
    out
}

/// The first words of the comment line that opens the leaderboard in a Markdown page
/// ([`write_table`]); the rest of the line names the horizon it was made with.
pub const TABLE_BEGIN: &str = "<!-- bench-suite table";
/// The comment line that closes it.
pub const TABLE_END: &str = "<!-- end of the bench-suite table -->";

fn table_bounds(doc: &str) -> Option<(usize, usize, usize)> {
    let begin = doc
        .match_indices(TABLE_BEGIN)
        .find(|(i, _)| *i == 0 || doc.as_bytes()[i - 1] == b'\n')?
        .0;
    let body = begin + doc[begin..].find('\n')? + 1;
    let end = body + doc[body..].find(TABLE_END)?;
    Some((begin, body, end))
}

/// The comment line that opens a leaderboard made on `horizon`.
#[must_use]
pub fn table_begin(horizon: Horizon) -> String {
    let h = match horizon {
        Horizon::Short => "short",
        Horizon::Full => "full",
    };
    format!("{TABLE_BEGIN} (--horizon {h}): written by smesc bench-suite --write-docs -->")
}

/// The leaderboard a Markdown page holds between its [`TABLE_BEGIN`] line and [`TABLE_END`],
/// with the opening line.
#[must_use]
pub fn documented_table(doc: &str) -> Option<(&str, &str)> {
    let (begin, body, end) = table_bounds(doc)?;
    Some((doc[begin..body].trim_end(), &doc[body..end]))
}

/// `doc` with the leaderboard between its markers replaced by `table`, made on `horizon`.
///
/// # Errors
/// A message naming the markers when `doc` lacks them.
pub fn write_table(doc: &str, table: &str, horizon: Horizon) -> Result<String, String> {
    let (begin, _, end) = table_bounds(doc).ok_or_else(|| {
        format!("has no leaderboard to replace: a line starting `{TABLE_BEGIN}` and, after it, `{TABLE_END}`")
    })?;
    Ok(format!(
        "{}{}\n{table}{}",
        &doc[..begin],
        table_begin(horizon),
        &doc[end..]
    ))
}

/// Reads the Markdown page `path` that [`write_page`] will write the leaderboard into, refusing
/// one without the markers before anything runs.
///
/// # Errors
/// [`LabError::Option`] naming the page ([`Field::Page`]) when the page cannot be read or lacks them.
pub fn read_page(path: &Path) -> Result<String, LabError> {
    let bad = |m: String| LabError::option_value(Field::Page, path.display().to_string(), m);
    let doc = std::fs::read_to_string(path).map_err(|e| bad(format!("cannot read it: {e}")))?;
    write_table(&doc, "", Horizon::Full).map_err(bad)?;
    Ok(doc)
}

/// Writes `doc` (read by [`read_page`]) back to `path` with `table`, made on `horizon`, between
/// its markers.
///
/// # Errors
/// [`LabError::File`] when the page cannot be written.
pub fn write_page(path: &Path, doc: &str, table: &str, horizon: Horizon) -> Result<(), LabError> {
    let text = write_table(doc, table, horizon)
        .map_err(|m| LabError::option_value(Field::Page, path.display().to_string(), m))?;
    std::fs::write(path, text).map_err(LabError::io(path.display().to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `src` with each input `x<i>` replaced by `(x<i> - a_i*sin(w_i*t))`: the drift of the
    /// suite's keys written in the objective.
    fn drift_in_objective(src: &str, a: &[f64], w: &[f64]) -> String {
        let b = src.as_bytes();
        let mut out = String::new();
        let mut i = 0;
        while i < b.len() {
            let start = i;
            if b[i].is_ascii_alphanumeric() || b[i] == b'_' || b[i] == b'.' {
                // a name, or a number (with its exponent)
                while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_' || b[i] == b'.')
                {
                    i += 1;
                }
            } else {
                i += 1;
            }
            let word = &src[start..i];
            match word.strip_prefix('x').and_then(|k| k.parse::<usize>().ok()) {
                Some(k) => out.push_str(&format!(
                    "(x{k} - ({:?})*sin(({:?})*t))",
                    a[k - 1],
                    w[k - 1]
                )),
                None => out.push_str(word),
            }
        }
        out
    }

    /// Every step's measurement, noise-free output and input.
    #[derive(Default)]
    struct Every {
        y: Vec<f64>,
        y_true: Vec<f64>,
        x: Vec<Vec<f64>>,
    }

    impl Observer for Every {
        fn measured(&mut self, m: &Measurement<'_>) {
            self.y.push(m.y);
            self.y_true.push(m.y_true);
            self.x.push(m.x.to_vec());
        }
    }

    /// `a` and `b` equal to the bit, or the first step where they differ.
    fn same(a: &[f64], b: &[f64], what: &str) {
        assert_eq!(a.len(), b.len(), "{what}: lengths");
        if let Some(k) = (0..a.len()).find(|&k| a[k].to_bits() != b[k].to_bits()) {
            panic!("{what}: step {k}: {} against {}", a[k], b[k]);
        }
    }

    #[test]
    fn the_drift_keys_run_as_the_drift_written_with_t_in_the_objective() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../benchmarks");
        let cases = [
            // one input, a = -1, w = 1: J = 25 - (5 - u - sin t)^2
            ("brunton-kutz-moving", Method::BoundedEs, 5.0),
            ("brunton-kutz-moving", Method::Monitoring, 5.0),
            // ten inputs, noise, input bounds
            ("xopt-drifting-quadratic", Method::BoundedEs, 72.0),
            ("xopt-drifting-quadratic", Method::Monitoring, 72.0),
        ];
        for (name, method, t_end) in cases {
            let problem = read_problem(&dir.join(format!("{name}.toml"))).unwrap();
            let (a, w) = (
                problem.keys.drift_amplitude.clone().unwrap(),
                problem.keys.drift_omega.clone().unwrap(),
            );
            let rest = problem.scenario.plant.map.describe();
            let moving = drift_in_objective(&rest, &a, &w);
            let sets = |objective: &str| {
                vec![
                    ("t_end".to_string(), parse_value(&t_end.to_string())),
                    ("record_every".to_string(), toml::Value::Integer(1)),
                    (
                        "plant.objective".to_string(),
                        toml::Value::String(objective.to_string()),
                    ),
                ]
            };
            // the suite's run: its drifting plant over the map at rest
            let s = problem.scenario.with_overrides(&sets(&rest)).unwrap();
            let mut suite = Every::default();
            let end = drifting_run(&problem, &s, method, (&a, &w), &mut suite).unwrap();
            // the ordinary run of the scenario whose objective says the drift with t
            let file = problem.scenario.with_overrides(&sets(&moving)).unwrap();
            assert!(file.plant.map.uses_time(), "{moving}");
            let out = run_method(&file, method, RunOptions { record: true }).unwrap();
            let tr = &out.trace;
            let what = format!("{name}, {}", method.name());
            assert_eq!(out.summary.steps, s.steps(), "{what}: the whole run");
            assert_eq!(tr.t.len(), suite.y.len(), "{what}");
            same(&tr.y, &suite.y, &format!("{what}: y"));
            if let Some(y_true) = &tr.y_true {
                same(y_true, &suite.y_true, &format!("{what}: y_true"));
            }
            for (i, col) in tr.x.iter().enumerate() {
                let suite_col: Vec<f64> = suite.x.iter().map(|x| x[i]).collect();
                same(col, &suite_col, &format!("{what}: x{}", i + 1));
            }
            same(&out.summary.x_final, &end.x, &format!("{what}: x_final"));
            assert_eq!(
                out.summary.y_final.to_bits(),
                end.y.to_bits(),
                "{what}: y_final"
            );
            // and the optimum moved: the drift is not zero over the run
            let last = tr.t[tr.t.len() - 1];
            assert!(
                (0..a.len()).any(|i| (a[i] * (w[i] * last).sin()).abs() > 0.05),
                "{what}"
            );
        }
    }

    #[test]
    fn suite_methods_default_to_every_method_and_keep_the_first_of_repeats() {
        assert_eq!(suite_methods(&[]), Method::ALL.to_vec());
        let given = [Method::Newton, Method::Monitoring, Method::Newton];
        assert_eq!(suite_methods(&given), [Method::Newton, Method::Monitoring]);
    }

    #[test]
    fn a_suite_folder_without_problems_is_refused_naming_it() {
        let dir = std::env::temp_dir().join(format!("smesc-empty-suite-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let e = read_suite(&dir).expect_err("refused");
        assert!(e.is_input());
        assert_eq!(
            e.to_string(),
            format!("dir {}: no problem files (*.toml)", dir.display())
        );
        std::fs::remove_dir_all(&dir).ok();
        let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../benchmarks");
        assert!(!read_suite(&shipped).unwrap().is_empty());
    }

    #[test]
    fn the_table_between_the_markers_is_replaced_and_the_rest_kept() {
        let doc = format!(
            "# t\n\ntext\n{} (--horizon short): old -->\n| a |\n| b |\n{TABLE_END}\n\nafter\n",
            TABLE_BEGIN
        );
        let new = write_table(&doc, "| c |\n", Horizon::Full).unwrap();
        assert_eq!(
            new,
            format!(
                "# t\n\ntext\n{}\n| c |\n{TABLE_END}\n\nafter\n",
                table_begin(Horizon::Full)
            )
        );
        let (begin, table) = documented_table(&new).unwrap();
        assert_eq!(begin, table_begin(Horizon::Full));
        assert_eq!(table, "| c |\n");
        let e = write_table("# no markers\n", "| c |\n", Horizon::Full).unwrap_err();
        assert!(e.contains(TABLE_END), "{e}");
    }
}
