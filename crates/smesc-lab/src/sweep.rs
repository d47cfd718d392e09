//! Monte Carlo runs from random initial conditions, optionally over a grid of controller keys,
//! in parallel: global-convergence statistics.
//!
//! Initial conditions are drawn in order from one seeded generator before any run starts, and
//! rows are collected in job order, so the results do not depend on the number of threads.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use smesc_sim::csvline::CsvLine;
use smesc_sim::overrides::describe;
use smesc_sim::{run_batch, Method, RunOptions, Scenario, Start};

use crate::numfmt::fmt_num;
use crate::{Field, LabError, Message};

/// One run of the sweep.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct RunRow {
    /// The method.
    pub method: Method,
    /// The grid point, `key=value, ...` (empty without a grid).
    pub grid: String,
    /// Index of the initial condition.
    pub sample: usize,
    /// The initial condition.
    pub x0: Vec<f64>,
    /// Whether the final error is below the tolerance.
    pub success: bool,
    /// Final distance from the optimum.
    pub error_final: Option<f64>,
    /// Reach time (s).
    pub reach_time: Option<f64>,
    /// First time below the tolerance (s).
    pub first_reach_time: Option<f64>,
    /// Final noise-free objective.
    pub y_final: f64,
}

/// Statistics of one method at one grid point.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Stats {
    /// The method.
    pub method: Method,
    /// The grid point.
    pub grid: String,
    /// Runs.
    pub runs: usize,
    /// Runs that ended within the tolerance.
    pub successes: usize,
    /// `successes / runs`.
    pub success_rate: f64,
    /// Median reach time over the runs that reached (s).
    pub reach_time_median: Option<f64>,
    /// 90th percentile of the reach time over the runs that reached (s).
    pub reach_time_p90: Option<f64>,
    /// Median of the first time below the tolerance, over the runs that got there (s).
    pub first_reach_time_median: Option<f64>,
    /// Largest final error over all runs (NaN counts as infinite).
    pub worst_error: f64,
    /// The grid keys this method does not read: it ran once for the grid points that
    /// differ only in them, and `grid` names only the keys it reads ([`Plan::note_ignored`]).
    pub ignored_grid_keys: Vec<String>,
    /// How many grid points this row stands for (1 when the method reads every grid key).
    pub grid_points: usize,
}

/// A box over the inputs: one `(lower, upper)` range per input, each finite with
/// `lower <= upper` (a sweep's initial conditions, the box `smesc tune` probes).
#[derive(Clone, Debug, PartialEq)]
pub struct Bounds(Vec<(f64, f64)>);

impl Bounds {
    /// The box of `ranges`, one per input.
    ///
    /// # Errors
    /// [`LabError::Option`] naming [`Field::Bounds`] when there is no range, or one is not
    /// finite with `lower <= upper`.
    pub fn new(ranges: Vec<(f64, f64)>) -> Result<Self, LabError> {
        if ranges.is_empty() {
            return Err(LabError::option(
                Field::Bounds,
                "gives no range; give one (lower, upper) per input",
            ));
        }
        for (i, &(lo, hi)) in ranges.iter().enumerate() {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(LabError::option(
                    Field::Bounds,
                    format!("input {} needs finite lower <= upper, got {lo}:{hi}", i + 1),
                ));
            }
        }
        Ok(Self(ranges))
    }

    /// The box with the range `(lower, upper)` on every one of `n` inputs.
    ///
    /// # Errors
    /// As [`Bounds::new`].
    pub fn uniform(lower: f64, upper: f64, n: usize) -> Result<Self, LabError> {
        Self::new(vec![(lower, upper); n])
    }

    /// The ranges, one per input.
    #[must_use]
    pub fn ranges(&self) -> &[(f64, f64)] {
        &self.0
    }

    /// The number of inputs.
    #[must_use]
    pub fn inputs(&self) -> usize {
        self.0.len()
    }

    /// Refuses a box that is not one of `n` inputs.
    ///
    /// # Errors
    /// [`LabError::Option`] naming [`Field::Bounds`].
    pub fn check_inputs(&self, n: usize) -> Result<(), LabError> {
        if self.0.len() == n {
            Ok(())
        } else {
            Err(LabError::option(
                Field::Bounds,
                format!("gives {} ranges; the scenario has {n} inputs", self.0.len()),
            ))
        }
    }
}

/// A grid over scenario keys: `(dotted key, values)` per axis ([`grid_key`] for a key given
/// without its table).
pub type Grid = Vec<(String, Vec<toml::Value>)>;

/// The dotted scenario key of a grid axis: a key without a dot is under `controller.`.
#[must_use]
pub fn grid_key(key: &str) -> String {
    let key = key.trim();
    if key.contains('.') {
        key.to_string()
    } else {
        format!("controller.{key}")
    }
}

/// Every combination of the grid's values (one empty combination without a grid).
#[must_use]
pub fn combinations(grid: &Grid) -> Vec<Vec<(String, toml::Value)>> {
    let mut out = vec![Vec::new()];
    for (key, values) in grid {
        out = out
            .into_iter()
            .flat_map(|combo| {
                values.iter().map(move |v| {
                    let mut c = combo.clone();
                    c.push((key.clone(), v.clone()));
                    c
                })
            })
            .collect();
    }
    out
}

/// At most this many initial conditions ([`Field::Samples`]).
pub const MAX_SAMPLES: usize = 1_000_000;
/// At most this many grid points (the product of the grid's value counts).
pub const MAX_GRID_POINTS: usize = 100_000;
/// At most this many runs in one sweep (grid points x methods x samples): each keeps a row of
/// results in memory.
pub const MAX_RUNS: usize = 1_000_000;

/// The number of grid points, refused over [`MAX_GRID_POINTS`] before any is built.
pub fn grid_points(grid: &Grid) -> Result<usize, LabError> {
    let mut points: usize = 1;
    for (key, values) in grid {
        if values.is_empty() {
            return Err(LabError::option(
                Field::Grid,
                format!("`{key}` has no values"),
            ));
        }
        points = points.saturating_mul(values.len());
    }
    if points > MAX_GRID_POINTS {
        let counts: Vec<String> = grid.iter().map(|(_, v)| v.len().to_string()).collect();
        return Err(LabError::option(
            Field::Grid,
            format!(
                "{} values make {} grid points, more than the limit of {MAX_GRID_POINTS}",
                counts.join(" x "),
                if points == usize::MAX {
                    "too many".to_string()
                } else {
                    points.to_string()
                }
            ),
        ));
    }
    Ok(points)
}

/// Initial conditions: drawn in order from one seeded generator, so every thread count sees
/// the same ones. A range too wide for `hi - lo` to be finite (`-1e308:1e308`) is drawn as
/// `lo (1 - u) + hi u` with `u` uniform in `[0, 1)`.
#[must_use]
pub fn initial_conditions(bounds: &[(f64, f64)], samples: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..samples)
        .map(|_| {
            bounds
                .iter()
                .map(|&(lo, hi)| {
                    if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
                        lo
                    } else if (hi - lo).is_finite() {
                        rng.gen_range(lo..hi)
                    } else {
                        let u: f64 = rng.gen();
                        (lo * (1.0 - u) + hi * u).clamp(lo, hi)
                    }
                })
                .collect()
        })
        .collect()
}

/// A sweep, checked and ready to run: the grid points (each a scenario), the methods and the
/// initial conditions.
#[derive(Clone, Debug)]
pub struct Plan {
    /// `(label, scenario)` per grid point.
    pub points: Vec<(String, Scenario)>,
    /// The methods.
    pub methods: Vec<Method>,
    /// The initial conditions.
    pub initial_conditions: Vec<Vec<f64>>,
    /// Per method (in the order of `methods`), the grid points it runs at and their labels
    /// restricted to the keys it reads: one point per distinct combination of those keys, the
    /// first in grid order. A method runs at every point when it reads every grid key.
    pub runs_of: Vec<Vec<(usize, String)>>,
    /// Per method, the grid keys it does not read.
    pub ignored_keys: Vec<Vec<String>>,
    /// Per method and grid point, the point's label restricted to the keys the method reads.
    pub labels: Vec<Vec<String>>,
}

/// A row of a method that skipped grid keys ([`Plan::grid_notes`]).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub struct GridNote {
    /// The method.
    pub method: Method,
    /// The row's grid label (the keys the method reads).
    pub grid: String,
    /// The grid keys the method does not read.
    pub ignored_grid_keys: Vec<String>,
    /// How many grid points the row stands for.
    pub grid_points: usize,
}

/// Sets [`Stats::ignored_grid_keys`] and [`Stats::grid_points`] of the rows `notes` name.
pub fn apply_grid_notes(stats: &mut [Stats], notes: &[GridNote]) {
    let by_row: std::collections::HashMap<(Method, &str), &GridNote> = notes
        .iter()
        .map(|n| ((n.method, n.grid.as_str()), n))
        .collect();
    for st in stats.iter_mut() {
        if let Some(n) = by_row.get(&(st.method, st.grid.as_str())) {
            st.ignored_grid_keys.clone_from(&n.ignored_grid_keys);
            st.grid_points = n.grid_points;
        }
    }
}

/// Whether `method` reads the scenario key `key` (a dotted key as a grid axis names it): every
/// key outside `[controller]` is read by every method; `controller.K` when `K` is one of the
/// method's keys ([`Method::keys`]); `controller.<m>.K` when `m` is this method.
#[must_use]
pub fn method_reads(method: Method, key: &str) -> bool {
    let Some(rest) = key.strip_prefix("controller.") else {
        return true;
    };
    let first = rest.split('.').next().unwrap_or(rest);
    if let Some(other) = Method::ALL.iter().find(|m| m.name() == first) {
        return *other == method;
    }
    method.keys().contains(&first)
}

impl Plan {
    /// Checks a sweep of `methods` on `scenario` over `grid`, from `samples` initial conditions
    /// drawn from `bounds` with `seed`: the scenario must give the optimum, and every
    /// controller of every grid point is built before anything runs.
    pub fn new(
        scenario: &Scenario,
        methods: &[Method],
        bounds: &Bounds,
        samples: usize,
        seed: u64,
        grid: &Grid,
    ) -> Result<Self, LabError> {
        if scenario.plant.optimum.is_none() {
            return Err(smesc_sim::KeyError::new(
                "plant.optimum",
                "a sweep measures convergence, so the scenario must give the optimum",
            )
            .in_file(&scenario.file)
            .into());
        }
        bounds.check_inputs(scenario.inputs())?;
        if !(1..=MAX_SAMPLES).contains(&samples) {
            return Err(LabError::option(
                Field::Samples,
                format!("must be in 1..={MAX_SAMPLES}, got {samples}"),
            ));
        }
        let n_points = grid_points(grid)?;
        let runs = n_points
            .saturating_mul(methods.len().max(1))
            .saturating_mul(samples);
        if runs > MAX_RUNS {
            return Err(LabError::option(
                Field::Samples,
                Message::from(format!(
                    "{n_points} grid point(s) x {} method(s) x {samples} samples = {runs} runs, \
                     more than the limit of {MAX_RUNS}; give fewer ",
                    methods.len()
                ))
                .field(Field::Samples)
                .text(", ")
                .field(Field::Grid)
                .text(" values or ")
                .field(Field::Methods),
            ));
        }
        let mut points = Vec::with_capacity(n_points);
        let combos = combinations(grid);
        let mut runs_of = Vec::with_capacity(methods.len());
        let mut ignored_keys = Vec::with_capacity(methods.len());
        let mut labels = Vec::with_capacity(methods.len());
        for &m in methods {
            let mut seen = std::collections::HashSet::new();
            let mut mine = Vec::new();
            let mut all = Vec::with_capacity(combos.len());
            for (p, combo) in combos.iter().enumerate() {
                let read: Vec<(String, toml::Value)> = combo
                    .iter()
                    .filter(|(k, _)| method_reads(m, k))
                    .cloned()
                    .collect();
                let label = describe(&read);
                if seen.insert(label.clone()) {
                    mine.push((p, label.clone()));
                }
                all.push(label);
            }
            runs_of.push(mine);
            labels.push(all);
            ignored_keys.push(
                grid.iter()
                    .filter(|(k, _)| !method_reads(m, k))
                    .map(|(k, _)| k.clone())
                    .collect(),
            );
        }
        for combo in combos {
            let s = if combo.is_empty() {
                scenario.clone()
            } else {
                scenario.with_overrides(&combo)?
            };
            for m in methods {
                s.build_controller(*m)?;
            }
            points.push((describe(&combo), s));
        }
        Ok(Self {
            points,
            methods: methods.to_vec(),
            initial_conditions: initial_conditions(bounds.ranges(), samples, seed),
            runs_of,
            ignored_keys,
            labels,
        })
    }

    /// Number of runs.
    #[must_use]
    pub fn runs(&self) -> usize {
        self.runs_of.iter().map(Vec::len).sum::<usize>() * self.initial_conditions.len()
    }

    /// The `(grid point, method, label)` combinations that run, point by point and within a
    /// point in the order of the methods; a method skips the points that differ from an earlier
    /// one only in keys it does not read.
    #[must_use]
    pub fn point_methods(&self) -> Vec<(usize, Method, &str)> {
        let mut out = Vec::new();
        let mut next = vec![0; self.methods.len()];
        for p in 0..self.points.len() {
            for (mi, m) in self.methods.iter().enumerate() {
                if let Some((q, label)) = self.runs_of[mi].get(next[mi]) {
                    if *q == p {
                        out.push((p, *m, label.as_str()));
                        next[mi] += 1;
                    }
                }
            }
        }
        out
    }

    /// The methods that ignore some grid keys: `(method, ignored keys, grid points it ran at,
    /// grid points in all)`, for the sweep's report.
    #[must_use]
    pub fn skipped(&self) -> Vec<(Method, &[String], usize, usize)> {
        self.methods
            .iter()
            .enumerate()
            .filter(|(mi, _)| !self.ignored_keys[*mi].is_empty())
            .map(|(mi, m)| {
                (
                    *m,
                    self.ignored_keys[mi].as_slice(),
                    self.runs_of[mi].len(),
                    self.points.len(),
                )
            })
            .collect()
    }

    /// For each method that does not read some grid keys, one note per row it makes: the grid
    /// point's label (the keys it reads), the keys it skipped and how many grid points the row
    /// stands for. A shard's manifest carries them, so that merged statistics say the same.
    #[must_use]
    pub fn grid_notes(&self) -> Vec<GridNote> {
        let mut out = Vec::new();
        for (mi, m) in self.methods.iter().enumerate() {
            if self.ignored_keys[mi].is_empty() {
                continue;
            }
            let mut counts: std::collections::HashMap<&str, usize> =
                std::collections::HashMap::new();
            for l in &self.labels[mi] {
                *counts.entry(l.as_str()).or_insert(0) += 1;
            }
            for (_, label) in &self.runs_of[mi] {
                out.push(GridNote {
                    method: *m,
                    grid: label.clone(),
                    ignored_grid_keys: self.ignored_keys[mi].clone(),
                    grid_points: counts.get(label.as_str()).copied().unwrap_or(0),
                });
            }
        }
        out
    }

    /// Fills in the statistics' [`Stats::ignored_grid_keys`] and [`Stats::grid_points`] from
    /// this plan ([`Plan::grid_notes`], [`apply_grid_notes`]).
    pub fn note_ignored(&self, stats: &mut [Stats]) {
        apply_grid_notes(stats, &self.grid_notes());
    }

    /// Runs every job on the current rayon pool, calling `progress` with the number of runs
    /// finished after each; rows come back in job order whatever the threads did.
    ///
    /// The runs of one method at one grid point go in lockstep batches
    /// ([`smesc_sim::run_batch`], of [`smesc_sim::batch_len`] runs), each run reporting what it
    /// would alone; the batches are the parallel jobs.
    pub fn run(&self, progress: &(dyn Fn(usize) + Sync)) -> Result<Vec<RunRow>, LabError> {
        let ics = &self.initial_conditions;
        let batch = smesc_sim::batch_len(ics.len(), rayon::current_num_threads());
        let jobs: Vec<(usize, Method, &str, usize)> = self
            .point_methods()
            .into_iter()
            .flat_map(|(p, m, label)| {
                (0..ics.len())
                    .step_by(batch)
                    .map(move |first| (p, m, label, first))
            })
            .collect();
        let finished = std::sync::atomic::AtomicUsize::new(0);
        let rows: Vec<Vec<RunRow>> = jobs
            .par_iter()
            .map(|&(p, method, label, first)| {
                let base = &self.points[p].1;
                let samples = first..(first + batch).min(ics.len());
                let starts: Vec<Start> = samples
                    .clone()
                    .map(|i| Start {
                        x0: ics[i].clone(),
                        noise_seed: base.noise.map(|n| n.seed.wrapping_add(i as u64)),
                    })
                    .collect();
                let outs = run_batch(base, method, &starts, RunOptions { record: false })?;
                let rows: Vec<RunRow> = samples
                    .zip(outs)
                    .map(|(i, out)| {
                        progress(finished.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1);
                        let sm = out.summary;
                        RunRow {
                            method,
                            grid: label.to_string(),
                            sample: i,
                            x0: ics[i].clone(),
                            success: sm.error_final.is_some_and(|e| e < base.metrics.tolerance),
                            error_final: sm.error_final,
                            reach_time: sm.reach_time,
                            first_reach_time: sm.first_reach_time,
                            y_final: sm.y_final,
                        }
                    })
                    .collect();
                Ok::<_, LabError>(rows)
            })
            .collect::<Result<_, _>>()?;
        Ok(rows.into_iter().flatten().collect())
    }

    /// The most runs a sweep steps in lockstep ([`smesc_sim::MAX_BATCH`]); fewer when that
    /// leaves a core idle or the cores unbalanced ([`smesc_sim::batch_len`]).
    pub const BATCH: usize = smesc_sim::MAX_BATCH;

    /// [`Plan::run`] on a pool of `threads` workers (0: one per core).
    pub fn run_on(
        &self,
        threads: usize,
        progress: &(dyn Fn(usize) + Sync),
    ) -> Result<Vec<RunRow>, LabError> {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| LabError::Threads(e.to_string()))?
            .install(|| self.run(progress))
    }
}

/// One shard of a sweep, `index` of `count` (0-based): it runs every `count`-th job of the
/// sweep from the `index`-th. The shards of a sweep together run each job exactly once, with
/// the same initial conditions and noise seeds as the whole sweep on one machine.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// Which shard, `0..count`.
    pub index: usize,
    /// How many shards.
    pub count: usize,
}

impl Shard {
    /// The whole sweep as one shard.
    pub const ALL: Self = Self { index: 0, count: 1 };

    /// Shard `index` of `count`.
    ///
    /// # Errors
    /// [`LabError::Option`] naming [`Field::Shard`] unless `count >= 1` and
    /// `index < count`.
    pub fn new(index: usize, count: usize) -> Result<Self, LabError> {
        if count == 0 || index >= count {
            return Err(LabError::option(
                Field::Shard,
                format!("needs a count >= 1 and an index from 0 to count - 1, got index {index}, count {count}"),
            ));
        }
        Ok(Self { index, count })
    }

    /// Whether job number `job` (in job order) is this shard's.
    #[must_use]
    pub fn owns(&self, job: usize) -> bool {
        job % self.count == self.index
    }
}

impl Plan {
    /// The runs of one shard of the sweep, in the sweep's order: `(grid point, method, initial
    /// condition)`, every `count`-th run from the `index`-th, so that shards get a like share
    /// of every grid point and method.
    #[must_use]
    pub fn shard_jobs(&self, shard: Shard) -> Vec<(usize, Method, usize)> {
        let ics = self.initial_conditions.len();
        self.point_methods()
            .into_iter()
            .flat_map(|(p, m, _)| (0..ics).map(move |i| (p, m, i)))
            .enumerate()
            .filter_map(|(k, job)| shard.owns(k).then_some(job))
            .collect()
    }

    /// [`Plan::run_on`] for the runs of one shard only; rows come back in the sweep's order.
    /// Each run is a batch of one ([`smesc_sim::run_batch`] reports every run as it would
    /// alone), with the initial condition and noise seed it has in the whole sweep.
    pub fn run_shard_on(
        &self,
        threads: usize,
        shard: Shard,
        progress: &(dyn Fn(usize) + Sync),
    ) -> Result<Vec<RunRow>, LabError> {
        let jobs = self.shard_jobs(shard);
        let ics = &self.initial_conditions;
        let finished = std::sync::atomic::AtomicUsize::new(0);
        let one = |&(p, method, i): &(usize, Method, usize)| -> Result<RunRow, LabError> {
            let base = &self.points[p].1;
            let mi = self.methods.iter().position(|m| *m == method).unwrap_or(0);
            let label = &self.labels[mi][p];
            let start = Start {
                x0: ics[i].clone(),
                noise_seed: base.noise.map(|n| n.seed.wrapping_add(i as u64)),
            };
            let out = run_batch(base, method, &[start], RunOptions { record: false })?
                .into_iter()
                .next()
                .expect("one run per start");
            progress(finished.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1);
            let sm = out.summary;
            Ok(RunRow {
                method,
                grid: label.clone(),
                sample: i,
                x0: ics[i].clone(),
                success: sm.error_final.is_some_and(|e| e < base.metrics.tolerance),
                error_final: sm.error_final,
                reach_time: sm.reach_time,
                first_reach_time: sm.first_reach_time,
                y_final: sm.y_final,
            })
        };
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| LabError::Threads(e.to_string()))?
            .install(|| jobs.par_iter().map(one).collect())
    }
}

/// The statistics as a text table, one line per method and grid point, as `smesc sweep`
/// prints it.
pub struct StatsTable<'a>(pub &'a [Stats]);

impl std::fmt::Display for StatsTable<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "  {:<19} {:<24} {:>8} {:>10} {:>10} {:>10} {:>11}",
            "method", "grid", "success", "reach med", "reach p90", "first med", "worst err"
        )?;
        for s in self.0 {
            let num = |v: Option<f64>| v.map_or_else(|| "-".into(), fmt_num);
            writeln!(
                f,
                "  {:<19} {:<24} {:>7.1}% {:>10} {:>10} {:>10} {:>11}",
                s.method,
                if s.grid.is_empty() { "-" } else { &s.grid },
                100.0 * s.success_rate,
                num(s.reach_time_median),
                num(s.reach_time_p90),
                num(s.first_reach_time_median),
                fmt_num(s.worst_error)
            )?;
        }
        Ok(())
    }
}

/// The `q`-quantile of sorted values, interpolating linearly between closest ranks: the one
/// definition of the studies ([`smesc_analysis::stats::quantile`]).
pub use smesc_analysis::stats::quantile;

/// Statistics per method and grid point, in the order they first appear.
#[must_use]
pub fn statistics(rows: &[RunRow]) -> Vec<Stats> {
    // One pass groups the rows by (method, grid point), in the order they first appear: the
    // work is linear in the rows, whatever the number of groups.
    let mut index: std::collections::HashMap<(Method, &str), usize> =
        std::collections::HashMap::new();
    let mut groups: Vec<((Method, &str), Vec<&RunRow>)> = Vec::new();
    for r in rows {
        let k = (r.method, r.grid.as_str());
        let i = *index.entry(k).or_insert_with(|| {
            groups.push((k, Vec::new()));
            groups.len() - 1
        });
        groups[i].1.push(r);
    }
    groups
        .into_iter()
        .map(|((method, grid), group)| {
            let grid = grid.to_string();
            let successes = group.iter().filter(|r| r.success).count();
            let mut reach: Vec<f64> = group.iter().filter_map(|r| r.reach_time).collect();
            reach.sort_by(f64::total_cmp);
            let mut first: Vec<f64> = group.iter().filter_map(|r| r.first_reach_time).collect();
            first.sort_by(f64::total_cmp);
            let worst_error = group
                .iter()
                .map(|r| {
                    r.error_final
                        .filter(|e| e.is_finite())
                        .unwrap_or(f64::INFINITY)
                })
                .fold(0.0, f64::max);
            Stats {
                runs: group.len(),
                successes,
                success_rate: successes as f64 / group.len().max(1) as f64,
                reach_time_median: quantile(&reach, 0.5),
                reach_time_p90: quantile(&reach, 0.9),
                first_reach_time_median: quantile(&first, 0.5),
                worst_error,
                method,
                grid,
                ignored_grid_keys: Vec::new(),
                grid_points: 1,
            }
        })
        .collect()
}

/// Writes the runs as CSV: `method, grid, sample, x0_1..x0_n, success, error_final,
/// reach_time, first_reach_time, y_final`, a missing value empty. The grid label is always in
/// double quotes; a method or label that holds a comma, a quote or a line break is quoted as
/// RFC 4180 says (quotes inside doubled), so any CSV reader reads the fields back.
pub fn write_rows_csv(
    rows: &[RunRow],
    n: usize,
    w: &mut impl std::io::Write,
) -> std::io::Result<()> {
    let mut line = CsvLine::new();
    line.texts(["method", "grid", "sample"])
        .texts((1..=n).map(|i| format!("x0_{i}")))
        .texts([
            "success",
            "error_final",
            "reach_time",
            "first_reach_time",
            "y_final",
        ]);
    w.write_all(line.end())?;
    let opt = |v: Option<f64>| v.map_or_else(String::new, |x| x.to_string());
    for r in rows {
        line.clear();
        line.text(r.method.name())
            .quoted(&r.grid)
            .number(&r.sample.to_string());
        for x in &r.x0 {
            line.number(&x.to_string());
        }
        line.number(if r.success { "true" } else { "false" })
            .number(&opt(r.error_final))
            .number(&opt(r.reach_time))
            .number(&opt(r.first_reach_time))
            .number(&r.y_final.to_string());
        w.write_all(line.end())?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_method_reads_its_own_keys_and_every_key_outside_the_controller() {
        assert!(method_reads(Method::Monitoring, "controller.mu"));
        assert!(!method_reads(Method::Gradient, "controller.mu"));
        assert!(method_reads(Method::Gradient, "controller.gain"));
        assert!(method_reads(Method::Gradient, "controller.gradient.gain"));
        assert!(!method_reads(Method::Newton, "controller.gradient.gain"));
        assert!(method_reads(Method::Gradient, "t_end"));
        assert!(method_reads(Method::Gradient, "noise.std"));
    }

    #[test]
    fn boxes_grids_and_shards_refuse_bad_values_naming_the_field() {
        let b = Bounds::new(vec![(-3.0, 3.0), (0.0, 1.0)]).unwrap();
        assert_eq!(b.ranges(), &[(-3.0, 3.0), (0.0, 1.0)]);
        assert_eq!(
            Bounds::uniform(-3.0, 3.0, 2).unwrap().ranges(),
            &[(-3.0, 3.0); 2]
        );
        let e = Bounds::new(vec![(3.0, -3.0)]).unwrap_err().to_string();
        assert_eq!(e, "bounds: input 1 needs finite lower <= upper, got 3:-3");
        let e = Bounds::new(vec![(0.0, f64::NAN)]).unwrap_err().to_string();
        assert!(e.starts_with("bounds: input 1 "), "{e}");
        assert!(Bounds::new(Vec::new())
            .unwrap_err()
            .to_string()
            .starts_with("bounds: "));
        let e = b.check_inputs(3).unwrap_err().to_string();
        assert_eq!(e, "bounds: gives 2 ranges; the scenario has 3 inputs");

        assert_eq!(grid_key("mu"), "controller.mu");
        assert_eq!(grid_key(" noise.std "), "noise.std");
        let g: Grid = vec![
            ("controller.mu".into(), vec![0.05.into(), 0.1.into()]),
            ("controller.rho".into(), vec![5.into()]),
        ];
        assert_eq!(combinations(&g).len(), 2);
        assert_eq!(combinations(&Vec::new()).len(), 1);
        let empty: Grid = vec![("controller.mu".into(), Vec::new())];
        let e = grid_points(&empty).unwrap_err();
        assert!(e.is_input());
        assert_eq!(e.to_string(), "grid: `controller.mu` has no values");

        assert_eq!(Shard::new(2, 5).unwrap(), Shard { index: 2, count: 5 });
        for (i, n) in [(5, 5), (1, 0), (0, 0)] {
            let e = Shard::new(i, n).unwrap_err().to_string();
            assert!(e.starts_with("shard: needs a count >= 1"), "{i}/{n}: {e}");
            assert!(!e.contains("--"), "{e}");
        }
    }

    #[test]
    fn a_plan_refuses_a_box_of_another_dimension_naming_the_field() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scenarios/compare-ch2.8.toml"
        );
        let s = Scenario::from_file(std::path::Path::new(path)).unwrap();
        let one = Bounds::uniform(-1.0, 1.0, 1).unwrap();
        let e = Plan::new(&s, &[Method::Monitoring], &one, 3, 1, &Vec::new()).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!(
                "bounds: gives 1 ranges; the scenario has {} inputs",
                s.inputs()
            )
        );
        let two = Bounds::uniform(-1.0, 1.0, s.inputs()).unwrap();
        let e = Plan::new(&s, &[Method::Monitoring], &two, 0, 1, &Vec::new()).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!("samples: must be in 1..={MAX_SAMPLES}, got 0")
        );
        let e = Plan::new(&s, &Method::ALL, &two, MAX_SAMPLES, 1, &Vec::new()).unwrap_err();
        let m = e.to_string();
        assert!(
            m.ends_with("give fewer samples, grid values or methods"),
            "{m}"
        );
    }

    #[test]
    fn shards_split_the_jobs() {
        // Every job in exactly one of 3 shards.
        let owners: Vec<usize> = (0..10)
            .map(|k| {
                (0..3)
                    .filter(|&i| Shard { index: i, count: 3 }.owns(k))
                    .count()
            })
            .collect();
        assert_eq!(owners, vec![1; 10]);
    }

    #[test]
    fn quantiles_interpolate() {
        let v = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile(&v, 0.5), Some(2.5));
        assert_eq!(quantile(&v, 0.0), Some(1.0));
        assert_eq!(quantile(&v, 1.0), Some(4.0));
        assert_eq!(quantile(&[], 0.5), None);
    }

    /// The batched sweep gives every run what the single-run engine gives it, on one thread
    /// and on two.
    #[test]
    fn batched_rows_are_the_single_runs_rows() {
        use smesc_sim::overrides::parse_assignment;
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scenarios/compare-ch2.8.toml"
        );
        let sets: Vec<_> = ["t_end=1.5", "noise.std=0.01", "noise.seed=5"]
            .iter()
            .map(|a| parse_assignment(a).unwrap())
            .collect();
        let s = Scenario::from_file(std::path::Path::new(path))
            .unwrap()
            .with_overrides(&sets)
            .unwrap();
        let b = Bounds::uniform(-2.0, 2.0, 2).unwrap();
        let plan = Plan::new(&s, &Method::THESIS, &b, 7, 42, &Vec::new()).unwrap();
        let one = plan.run_on(1, &|_| {}).unwrap();
        assert_eq!(one, plan.run_on(2, &|_| {}).unwrap());
        assert_eq!(one.len(), 5 * 7);
        for row in &one {
            let method = row.method;
            let mut alone = s.clone();
            alone.plant.x0.clone_from(&row.x0);
            if let Some(n) = &mut alone.noise {
                n.seed = n.seed.wrapping_add(row.sample as u64);
            }
            let sm = smesc_sim::run_method(&alone, method, RunOptions { record: false })
                .unwrap()
                .summary;
            let bits = |v: Option<f64>| v.map(f64::to_bits);
            assert_eq!(bits(row.error_final), bits(sm.error_final), "{row:?}");
            assert_eq!(bits(row.reach_time), bits(sm.reach_time), "{row:?}");
            assert_eq!(bits(row.first_reach_time), bits(sm.first_reach_time));
            assert_eq!(row.y_final.to_bits(), sm.y_final.to_bits(), "{row:?}");
        }
    }

    #[test]
    fn initial_conditions_are_seeded() {
        let b = [(-3.0, 3.0), (-1.0, 1.0)];
        let a = initial_conditions(&b, 50, 9);
        assert_eq!(a, initial_conditions(&b, 50, 9));
        assert_ne!(a, initial_conditions(&b, 50, 10));
        assert!(a
            .iter()
            .all(|x| (-3.0..3.0).contains(&x[0]) && (-1.0..1.0).contains(&x[1])));
    }

    #[test]
    fn a_box_wider_than_f64_can_subtract_draws_inside_it() {
        let b = [(-1e308, 1e308), (-f64::MAX, f64::MAX)];
        let a = initial_conditions(&b, 200, 3);
        assert!(a.iter().flatten().all(|x| x.is_finite()));
        assert!(a.iter().all(|x| x[0].abs() <= 1e308));
        // Not all at one end: the draws spread over the box.
        assert!(a.iter().any(|x| x[0] > 1e307) && a.iter().any(|x| x[0] < -1e307));
        // A box whose width is finite draws exactly as before.
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let first: f64 = rng.gen_range(-3.0..3.0);
        assert_eq!(initial_conditions(&[(-3.0, 3.0)], 1, 3)[0][0], first);
    }

    #[test]
    fn grids_over_the_point_limit_are_refused_before_they_are_built() {
        let values = |k: usize| (0..k).map(|i| toml::Value::Float(i as f64)).collect();
        let ok: Grid = vec![("controller.mu".into(), values(40)); 3];
        assert_eq!(grid_points(&ok).unwrap(), 40 * 40 * 40);
        let big: Grid = vec![("controller.mu".into(), values(1000)); 7];
        let e = grid_points(&big).unwrap_err().to_string();
        assert!(e.starts_with("grid: "), "{e}");
        assert!(
            e.contains("too many") && e.contains(&MAX_GRID_POINTS.to_string()),
            "{e}"
        );
    }

    #[test]
    fn statistics_group_many_grid_points_in_first_seen_order() {
        // 64000 grid points (three grids of 40 values), two runs each, interleaved: the
        // grouping is one pass over the rows.
        let points = 40 * 40 * 40;
        let rows: Vec<RunRow> = (0..2 * points)
            .map(|i| RunRow {
                method: Method::Monitoring,
                grid: format!("p={}", i % points),
                sample: i / points,
                x0: vec![0.0],
                success: i % 2 == 0,
                error_final: Some((i / points) as f64),
                reach_time: None,
                first_reach_time: None,
                y_final: 0.0,
            })
            .collect();
        let stats = statistics(&rows);
        assert_eq!(stats.len(), points);
        for (k, s) in stats.iter().enumerate() {
            assert_eq!(s.grid, format!("p={k}"));
            assert_eq!(s.runs, 2);
            // Rows k and k + points: success alternates with i, and points is even.
            assert_eq!(s.successes, if k % 2 == 0 { 2 } else { 0 });
            assert_eq!(s.worst_error, 1.0);
        }
    }
}
