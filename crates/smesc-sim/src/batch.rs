//! Many runs of one scenario in lockstep: the runs of a sweep or a Monte Carlo study differ only
//! in where they start (and in the seed of their measurement noise), so a batch of them steps
//! together, one step of every run per iteration.
//!
//! One run is a serial chain (map, controller, map, ...), so its speed is bound by latency. A
//! batch interleaves `K` independent chains, which the core overlaps, and evaluates an
//! expression map for all `K` points at once ([`crate::map::Expression::eval_batch`], columns of
//! the inputs gathered per step), so the evaluator's interpretive overhead is paid once per
//! step of the batch rather than once per run.
//!
//! Every run of a batch reports what [`crate::run_method`] reports for it alone, bit for bit,
//! except the wall-clock fields (`wall_time_s`, `steps_per_second`), which are the batch's
//! share: each run gets the batch's wall time divided by the number of runs. Each run has its
//! own controller, noise generator and observers, stepped in the single-run engine's order
//! (output, noise, `measured`, controller, `stepped`); only the map's evaluation is shared.
//!
//! A run drops out of the batch when its observers stop it, or when it has diverged: its map
//! gave a non-finite output and the controller held (every controller holds its input on a
//! non-finite measurement, with `u = 0`, no switching and
//! [`Fault::NonFiniteMeasurement`]). On a static map the held input gives the same output at
//! every later step, so neither the map nor the controller is evaluated again: the run's
//! observers alone see its remaining steps, with the held step's report, as they would alone.
//! A map of the time `t` may give a finite output again later, so its runs stay in the batch.
//!
//! The runs of a batch share their step and `dt`, so they share the time: an expression of `t`
//! is evaluated for all of them at once at that time.
//!
//! Plants with dynamics (a `[plant]` with a model) are run one at a time through
//! [`crate::run_method`]: their state does not batch without changing the plant models.
//!
//! The common sweep (the monitoring function with or without the norm observer, or the periodic
//! switching laws; no trace kept, no input limits) goes first to `lanes`, which steps
//! eight runs at a time in structure-of-arrays form and gives a group back to the loop here,
//! from its start, at the first step it cannot handle.

use std::time::Instant;

use smesc_core::{Controller, Fault, Limits, Step};

use crate::engine::{measure, Flow, Measurement, Noise, Observer, Stepped, StopReason};
use crate::error::{KeyError, ScenarioError};
use crate::lanes::Part;
use crate::lockstep::{Batch, Ended};
use crate::map::{rosenbrock, MapSpec};
use crate::methods::{AnyController, InputLimits, Method};
use crate::observe::{tail_start, Divergence, Faults, Metrics, Recorder, TraceOut};
use crate::plants::StaticMap;
use crate::report::RunOutput;
use crate::run::{faults, run_method, RunOptions};
use crate::scenario::Scenario;
use crate::with_controller;
use smesc_plants::Plant;

/// Where one run of a batch starts: its initial input and, if the scenario has measurement
/// noise, the seed of its noise (`None` keeps the scenario's seed).
#[derive(Clone, Debug, PartialEq)]
pub struct Start {
    /// `plant.x0` of this run.
    pub x0: Vec<f64>,
    /// `noise.seed` of this run.
    pub noise_seed: Option<u64>,
}

impl Start {
    /// The scenario this run is: `base` with its `x0` and noise seed.
    #[must_use]
    pub fn scenario(&self, base: &Scenario) -> Scenario {
        let mut s = base.clone();
        s.plant.x0.clone_from(&self.x0);
        if let (Some(noise), Some(seed)) = (&mut s.noise, self.noise_seed) {
            noise.seed = seed;
        }
        s
    }
}

/// The most runs a sweep steps in one lockstep batch.
pub const MAX_BATCH: usize = 32;

/// How many runs each lockstep batch of a sweep of `runs` runs on `threads` workers takes: at
/// most [`MAX_BATCH`], and at most a `threads`-th of the runs, so that no worker is left idle.
/// Within that, small enough that each worker has four batches to take, so that a core that runs
/// faster than the other (a busy or shared core) takes more of them instead of waiting for it;
/// but not below 16 runs, the widest lane group of the sweeps' fast path, which a smaller
/// batch would leave part empty. Which batch a run goes in never changes its result.
#[must_use]
pub fn batch_len(runs: usize, threads: usize) -> usize {
    let threads = threads.max(1);
    let even = runs.div_ceil(threads);
    let fine = runs
        .div_ceil(4 * threads)
        .max(crate::lanes::EXPRESSION_LANES);
    MAX_BATCH.min(even).min(fine).max(1)
}

/// Runs `method` on `scenario` from every start in lockstep; the outputs come back in the
/// order of `starts`, each what [`run_method`] gives for [`Start::scenario`] (see the module's
/// doc for the wall-clock fields).
///
/// # Errors
/// A start whose `x0` does not have one finite value per input (reported as `plant.x0`), and
/// whatever [`run_method`] refuses for the scenario.
pub fn run_batch(
    scenario: &Scenario,
    method: Method,
    starts: &[Start],
    options: RunOptions,
) -> Result<Vec<RunOutput>, ScenarioError> {
    let n = scenario.inputs();
    for (i, s) in starts.iter().enumerate() {
        if s.x0.len() != n || s.x0.iter().any(|v| !v.is_finite()) {
            return Err(KeyError::new(
                "plant.x0",
                format!(
                    "start {i} gives {:?}: a batch start needs {n} finite values, one per input",
                    s.x0
                ),
            )
            .in_file(&scenario.file));
        }
    }
    let variants: Vec<Scenario> = starts.iter().map(|s| s.scenario(scenario)).collect();
    if scenario.plant.model.is_some() || variants.is_empty() {
        return variants
            .iter()
            .map(|s| run_method(s, method, options))
            .collect();
    }
    let mut specs = Vec::with_capacity(variants.len());
    let mut limits = Vec::with_capacity(variants.len());
    let mut controllers = Vec::with_capacity(variants.len());
    for s in &variants {
        let spec = s.controller_spec(method)?;
        limits.push(s.input_limits(method)?);
        controllers.push(spec.build().map_err(|e| e.in_file(&s.file))?);
        specs.push(spec);
    }
    let batch = Batch {
        variants: &variants,
        specs: &specs,
        limits: &limits,
        method,
        options,
    };
    let controllers = match crate::lanes::run(&batch, controllers) {
        Ok(parts) => {
            let mut outputs = Vec::with_capacity(starts.len());
            for part in parts {
                match part {
                    Part::Done(done) => outputs.extend(done),
                    // A group the lanes gave back, from its start.
                    Part::General { runs, controllers } => {
                        outputs.extend(batch.part(runs).general_any(controllers));
                    }
                }
            }
            return Ok(outputs);
        }
        Err(controllers) => controllers,
    };
    Ok(batch.general_any(controllers))
}

/// One run of a batch: its controller, input, rate, noise and observers.
struct Lane<'a, C> {
    controller: C,
    x: Vec<f64>,
    u: Vec<f64>,
    noise: Option<Noise>,
    observers: (Metrics, Faults<'a>, TraceOut<'static>, Divergence),
    limits: Option<Limits<'a>>,
    /// Steps taken.
    steps: u64,
    stop: StopReason,
    /// The report of the step at which the run diverged and held.
    held: Option<Step>,
}

/// How the batch evaluates the map at the active runs' inputs.
trait BatchMap {
    /// `out[p] = h(lanes[active[p]].x, t)`.
    fn eval<C>(&mut self, lanes: &[Lane<'_, C>], active: &[usize], t: f64, out: &mut [f64]);
}

/// A map evaluated run by run (a built-in: it inlines into the loop).
struct EachRun<H>(H);

impl<H: Fn(&[f64], f64) -> f64> BatchMap for EachRun<H> {
    #[inline(always)]
    fn eval<C>(&mut self, lanes: &[Lane<'_, C>], active: &[usize], t: f64, out: &mut [f64]) {
        for (o, &j) in out.iter_mut().zip(active) {
            *o = (self.0)(&lanes[j].x, t);
        }
    }
}

/// An expression evaluated for every active run at once, from columns of their inputs; `T`:
/// at the step's time (an expression of `t`), or not reading it.
struct Columns<'e, const T: bool> {
    expr: &'e crate::map::Expression,
    cols: Vec<Vec<f64>>,
}

impl<const T: bool> BatchMap for Columns<'_, T> {
    #[inline(always)]
    fn eval<C>(&mut self, lanes: &[Lane<'_, C>], active: &[usize], t: f64, out: &mut [f64]) {
        for (i, col) in self.cols.iter_mut().enumerate() {
            col.clear();
            col.extend(active.iter().map(|&j| lanes[j].x[i]));
        }
        if T {
            self.expr.eval_columns_at(&self.cols, t, out);
        } else {
            self.expr.eval_columns(&self.cols, out);
        }
    }
}

impl Batch<'_> {
    fn with_controller<C: Controller + 'static>(
        &self,
        first: C,
        rest: impl Iterator<Item = AnyController>,
    ) -> Vec<RunOutput> {
        let mut controllers = vec![first];
        controllers.extend(rest.map(|a| {
            a.take::<C>()
                .expect("one method builds one controller type")
        }));
        self.general(controllers)
    }

    /// [`Batch::general`] for controllers of one method, not yet stepped.
    fn general_any(&self, controllers: Vec<AnyController>) -> Vec<RunOutput> {
        let mut rest = controllers.into_iter();
        let Some(first) = rest.next() else {
            return Vec::new();
        };
        with_controller!(first, c => self.with_controller(c, rest))
    }

    /// The general lockstep loop, for any controller, map and observer set.
    pub(crate) fn general<C: Controller>(&self, controllers: Vec<C>) -> Vec<RunOutput> {
        let s = &self.variants[0];
        let n = s.inputs();
        let map = &s.plant.map;
        match map {
            MapSpec::Rosenbrock => self.drive(controllers, EachRun(|x: &[f64], _| rosenbrock(x))),
            MapSpec::Expression(e) if e.uses_time() => self.drive(
                controllers,
                Columns::<true> {
                    expr: e,
                    cols: vec![Vec::with_capacity(self.variants.len()); n],
                },
            ),
            MapSpec::Expression(e) => self.drive(
                controllers,
                Columns::<false> {
                    expr: e,
                    cols: vec![Vec::with_capacity(self.variants.len()); n],
                },
            ),
            map => self.drive(controllers, EachRun(|x: &[f64], _| map.eval(x))),
        }
    }

    /// The lockstep loop of [`crate::engine::simulate`] for a static map, and the reports.
    fn drive<C: Controller, M: BatchMap>(&self, controllers: Vec<C>, mut map: M) -> Vec<RunOutput> {
        let base = &self.variants[0];
        let n = base.inputs();
        let dt = base.dt_s;
        let steps = base.steps();
        let tail = tail_start(steps, base.metrics.tail_fraction);
        let h = |x: &[f64], t| base.plant.map.eval_at(x, t);
        let plant = StaticMap::new(h, n, base.plant.optimum.as_deref());
        let timed = base.plant.map.uses_time();
        let mut opt = vec![0.0; n];
        let y_star = plant.optimum_into(0.0, &mut opt);
        let optimum = y_star.map(|ys| (&opt[..], ys));

        let mut lanes: Vec<Lane<'_, C>> = controllers
            .into_iter()
            .enumerate()
            .map(|(j, controller)| {
                let s = &self.variants[j];
                Lane {
                    controller,
                    x: s.plant.x0.clone(),
                    u: vec![0.0; n],
                    noise: Noise::of(s.noise),
                    observers: (
                        Metrics::new(n, s.metrics.tolerance, tail),
                        faults(s, &self.specs[j], true),
                        if self.options.record {
                            TraceOut::keep(
                                Recorder::new(
                                    n,
                                    self.method.signal(),
                                    s.noise.is_some(),
                                    None,
                                    usize::try_from(steps / s.record_every as u64 + 2)
                                        .unwrap_or(usize::MAX),
                                ),
                                s.record_every,
                            )
                        } else {
                            TraceOut::nowhere()
                        },
                        Divergence::new(s.divergence, &s.plant.x0),
                    ),
                    limits: self.limits[j].as_ref().map(InputLimits::limits),
                    steps: 0,
                    stop: StopReason::End,
                    held: None,
                }
            })
            .collect();

        let started = Instant::now();
        let mut active: Vec<usize> = (0..lanes.len()).collect();
        let mut ys = vec![0.0; lanes.len()];
        let mut leaving = false;
        for k in 0..steps {
            if active.is_empty() {
                break;
            }
            let t = smesc_core::step_time(k, dt);
            let ys = &mut ys[..active.len()];
            map.eval(&lanes, &active, t, ys);
            for (&y_true, &j) in ys.iter().zip(&active) {
                let lane = &mut lanes[j];
                let y = measure(&mut lane.noise, y_true);
                lane.observers.measured(&Measurement {
                    k,
                    t,
                    y,
                    y_true,
                    x: &lane.x,
                    position: &lane.x,
                    optimum,
                    changes: 0,
                });
                // A diverged run is recognized before the controller moves `x`: the held step
                // must leave it bit for bit where it was.
                let before =
                    (!y_true.is_finite() && !self.options.record && !timed).then(|| lane.x.clone());
                let step = match &lane.limits {
                    None => lane.controller.step(y, &mut lane.x, &mut lane.u),
                    Some(l) => lane.controller.step_limited(y, &mut lane.x, &mut lane.u, l),
                };
                lane.steps = k + 1;
                let flow = lane.observers.stepped(&Stepped {
                    k,
                    t,
                    y,
                    step: &step,
                    x: &lane.x,
                    u: &lane.u,
                    controller: &lane.controller,
                });
                if let Flow::Break(reason) = flow {
                    lane.stop = reason;
                    leaving = true;
                } else if let Some(before) = before {
                    if held(&step, &before, &lane.x, &lane.u) {
                        lane.held = Some(step);
                        leaving = true;
                    }
                }
            }
            if leaving {
                active.retain(|&j| lanes[j].stop == StopReason::End && lanes[j].held.is_none());
                leaving = false;
            }
        }
        // The diverged runs' remaining steps, seen by their observers alone.
        for lane in &mut lanes {
            let Some(step) = lane.held else { continue };
            let y_true = base.plant.map.eval(&lane.x);
            for k in lane.steps..steps {
                let t = smesc_core::step_time(k, dt);
                let y = measure(&mut lane.noise, y_true);
                lane.observers.measured(&Measurement {
                    k,
                    t,
                    y,
                    y_true,
                    x: &lane.x,
                    position: &lane.x,
                    optimum,
                    changes: 0,
                });
                let step = Step { t_s: t, ..step };
                lane.steps = k + 1;
                if let Flow::Break(reason) = lane.observers.stepped(&Stepped {
                    k,
                    t,
                    y,
                    step: &step,
                    x: &lane.x,
                    u: &lane.u,
                    controller: &lane.controller,
                }) {
                    lane.stop = reason;
                    break;
                }
            }
        }
        let wall_time_s = started.elapsed().as_secs_f64() / lanes.len() as f64;

        lanes
            .into_iter()
            .enumerate()
            .map(|(j, lane)| {
                let (metrics, faults, trace_out, divergence) = lane.observers;
                let recorder = trace_out.finish().0;
                self.output(
                    j,
                    Ended {
                        x: lane.x,
                        steps: lane.steps,
                        stop: lane.stop,
                        wall_time_s,
                    },
                    &metrics,
                    &faults,
                    recorder,
                    divergence.found(),
                )
            })
            .collect()
    }
}

/// Whether `step` held the run where it was: a non-finite measurement, the input bit for bit
/// unchanged, no rate and no switching.
fn held(step: &Step, before: &[f64], x: &[f64], u: &[f64]) -> bool {
    step.fault == Some(Fault::NonFiniteMeasurement)
        && !step.switched
        && u.iter().all(|v| v.to_bits() == 0)
        && before
            .iter()
            .zip(x)
            .all(|(a, b)| a.to_bits() == b.to_bits())
}

#[cfg(test)]
mod tests {
    use super::{batch_len, MAX_BATCH};

    #[test]
    fn a_sweep_splits_into_full_lane_groups_with_work_for_every_core() {
        // 64 runs on two workers: four batches of 16, two for each if the cores are equal.
        assert_eq!(batch_len(64, 2), 16);
        assert_eq!(batch_len(64, 1), 16);
        // Large sweeps in batches of the most, small ones one batch per worker.
        assert_eq!(batch_len(10_000, 2), MAX_BATCH);
        assert_eq!(batch_len(20, 2), 10);
        assert_eq!(batch_len(3, 8), 1);
        assert_eq!(batch_len(0, 0), 1);
        for runs in 1..200 {
            for threads in 1..9 {
                let b = batch_len(runs, threads);
                assert!((1..=MAX_BATCH).contains(&b));
                assert!(
                    b <= runs.div_ceil(threads),
                    "{runs} runs, {threads} threads"
                );
            }
        }
    }
}
