//! A scenario's run: the controller and the plant built from it, the loop of
//! [`crate::engine`] with the observers of [`crate::observe`], and the [`Summary`] put
//! together from what they measured.

use std::sync::atomic::{AtomicBool, Ordering};

use smesc_core::Controller;
use smesc_plants::Plant;

use crate::engine::{
    simulate, Flow, Hold, Measurement, Observer, Outcome, Setup, Stepped, StopReason,
};
use crate::error::ScenarioError;
use crate::map::{rosenbrock, MapSpec};
use crate::methods::{ControllerSpec, InputLimits, Method};
use crate::observe::{
    tail_start, Cancel, Divergence, Faults, Live, Metrics, Recorder, Sample, Streamer, TraceOut,
    Tracker,
};
use crate::plants::{Model, StaticMap};
use crate::report::{
    finite_fraction, measurement_warnings, EndState, RunOutput, Summary, Trace, TraceLayout,
    TraceSink,
};
use crate::scenario::{MetricsSpec, Scenario};
use crate::with_controller;

/// Options that do not belong in the scenario.
#[derive(Clone, Copy, Debug)]
pub struct RunOptions {
    /// Record the trace (off for sweeps and benchmarks, which need only the summary).
    pub record: bool,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self { record: true }
    }
}

/// Runs the scenario's own method.
pub fn run(scenario: &Scenario, options: RunOptions) -> Result<RunOutput, ScenarioError> {
    run_method(scenario, scenario.method, options)
}

/// Runs `method` on the scenario's plant (the method's keys from the scenario, or defaults).
pub fn run_method(
    scenario: &Scenario,
    method: Method,
    options: RunOptions,
) -> Result<RunOutput, ScenarioError> {
    observed(scenario, method, options, None, ())
}

/// Runs `method`, handing every recorded sample to `observer` as soon as it exists (whether or
/// not the trace is kept); the run stops early, and its summary says `cancelled`, when the
/// observer returns `false`.
pub fn run_observed(
    scenario: &Scenario,
    method: Method,
    options: RunOptions,
    observer: impl FnMut(&Sample<'_>) -> bool,
) -> Result<RunOutput, ScenarioError> {
    let live = Live::new(scenario.inputs(), scenario.record_every, observer);
    observed(scenario, method, options, None, live)
}

/// [`run_observed`] that also stops within one step once `cancel` is raised (by another thread:
/// a web page that went away, a user), however rarely the run records: the flag is read after
/// every step (a relaxed load). The summary then says `stop_reason = "cancelled"`, and the open
/// loop of a plant that reports one is not run.
pub fn run_cancellable(
    scenario: &Scenario,
    method: Method,
    options: RunOptions,
    cancel: &AtomicBool,
    observer: impl FnMut(&Sample<'_>) -> bool,
) -> Result<RunOutput, ScenarioError> {
    let live = Live::new(scenario.inputs(), scenario.record_every, observer);
    let extra = (Cancel::new(Some(cancel)), live);
    observed(scenario, method, options, Some(cancel), extra)
}

fn observed(
    scenario: &Scenario,
    method: Method,
    options: RunOptions,
    cancel: Option<&AtomicBool>,
    extra: impl Observer,
) -> Result<RunOutput, ScenarioError> {
    observed_into(scenario, method, options, cancel, extra, &mut None)
}

/// The run of `method` with `extra` watching beside the report's observers, its trace
/// streaming into `stream` where one is given.
fn observed_into(
    scenario: &Scenario,
    method: Method,
    options: RunOptions,
    cancel: Option<&AtomicBool>,
    extra: impl Observer,
    stream: &mut Option<Stream<'_>>,
) -> Result<RunOutput, ScenarioError> {
    let spec = scenario.controller_spec(method)?;
    let limits = scenario.input_limits(method)?;
    let controller = spec.build().map_err(|e| e.in_file(&scenario.file))?;
    let run = Run {
        scenario,
        method,
        spec: &spec,
        limits: limits.as_ref(),
        options,
        cancel,
        open_loop: true,
    };
    with_controller!(controller, c => run.with_controller(c, extra, stream))
}

/// A run whose trace went to a [`TraceSink`] while it ran.
#[derive(Debug)]
pub struct Streamed {
    /// The summary, and a trace without samples (the rows went to the sink).
    pub output: RunOutput,
    /// The sink's first error, if writing the trace failed (the run itself went on to its end
    /// and its summary is whole).
    pub trace_error: Option<std::io::Error>,
}

/// Runs `method`, writing its trace to `sink` as it is recorded (every `record_every`-th step,
/// then the end state) instead of keeping it: the memory of a run does not grow with its
/// length. The summary's `trace_rows` counts the rows the sink took.
pub fn run_streamed(
    scenario: &Scenario,
    method: Method,
    sink: &mut dyn TraceSink,
) -> Result<Streamed, ScenarioError> {
    let mut stream = Some(Stream { sink, error: None });
    let options = RunOptions { record: false };
    let output = observed_into(scenario, method, options, None, (), &mut stream)?;
    Ok(Streamed {
        output,
        trace_error: stream.and_then(|s| s.error),
    })
}

/// A sink to stream the trace into, and what became of it.
struct Stream<'s> {
    sink: &'s mut dyn TraceSink,
    error: Option<std::io::Error>,
}

/// The open loop: the scenario's plant with its input held at `x0` (a controller that does
/// nothing), without measurement noise, for as long as the scenario runs. Its summary's
/// `method` is the scenario's, whose keys the metrics read.
pub fn run_open_loop(scenario: &Scenario, options: RunOptions) -> Result<RunOutput, ScenarioError> {
    let spec = scenario.controller_spec(scenario.method)?;
    let mut quiet = scenario.clone();
    quiet.noise = None;
    let run = Run {
        scenario: &quiet,
        method: scenario.method,
        spec: &spec,
        limits: None,
        options,
        cancel: None,
        open_loop: false,
    };
    run.with_controller(Hold::new(scenario.inputs(), scenario.dt_s), (), &mut None)
}

impl<O: Observer> Observer for Option<O> {
    #[inline(always)]
    fn measured(&mut self, m: &Measurement<'_>) {
        if let Some(o) = self {
            o.measured(m);
        }
    }
    #[inline(always)]
    fn stepped(&mut self, s: &Stepped<'_>) -> Flow {
        match self {
            Some(o) => o.stepped(s),
            None => Flow::Continue(()),
        }
    }
}

/// The tracker's place among a run's observers: a [`Tracker`] where the plant has a model (its
/// optimum may move), nothing for a static map. Chosen where the loop is monomorphized, so a
/// static map's loop carries no test for it per step.
trait TrackerSlot<'a>: Observer {
    fn new(change_times: &'a [f64], sense: f64, metrics: &MetricsSpec, tail: u64) -> Self;
    fn into_tracker(self) -> Option<Tracker<'a>>;
}

impl TrackerSlot<'_> for () {
    fn new(_: &[f64], _: f64, _: &MetricsSpec, _: u64) -> Self {}
    fn into_tracker(self) -> Option<Tracker<'static>> {
        None
    }
}

impl<'a> TrackerSlot<'a> for Tracker<'a> {
    fn new(change_times: &'a [f64], sense: f64, metrics: &MetricsSpec, tail: u64) -> Self {
        Tracker::new(
            change_times,
            sense,
            metrics.tolerance,
            metrics.y_tolerance,
            tail,
        )
    }
    fn into_tracker(self) -> Option<Tracker<'a>> {
        Some(self)
    }
}

pub(crate) struct Run<'a> {
    pub(crate) scenario: &'a Scenario,
    pub(crate) method: Method,
    pub(crate) spec: &'a ControllerSpec,
    /// The input bounds, enforced at every step (`None`: plain steps).
    pub(crate) limits: Option<&'a InputLimits>,
    pub(crate) options: RunOptions,
    /// Raised from outside: stop after the step it is seen.
    pub(crate) cancel: Option<&'a AtomicBool>,
    /// Also run the open loop of a plant whose model asks for it.
    pub(crate) open_loop: bool,
}

impl Run<'_> {
    fn cancelled(&self) -> bool {
        self.cancel.is_some_and(|c| c.load(Ordering::Relaxed))
    }

    /// `extra` watches the loop beside the report's own observers: a live callback and a
    /// cancel flag where the caller has them, `()` where it has none, so a run without them
    /// carries no test for them per step.
    fn with_controller<C: Controller, X: Observer>(
        &self,
        mut controller: C,
        extra: X,
        stream: &mut Option<Stream<'_>>,
    ) -> Result<RunOutput, ScenarioError> {
        let plant = &self.scenario.plant;
        let (n, optimum) = (plant.x0.len(), plant.optimum.as_deref());
        let Some(model) = &plant.model else {
            // One monomorphized loop per map kind, so a built-in map inlines into the step.
            return Ok(match &plant.map {
                MapSpec::Rosenbrock => {
                    let mut p = StaticMap::new(|x: &[f64], _| rosenbrock(x), n, optimum);
                    self.drive::<_, _, _, ()>(&mut controller, &mut p, None, extra, stream)
                }
                // A map of the time gets it; one without never touches it.
                MapSpec::Expression(e) if e.uses_time() => {
                    let mut p = StaticMap::new(|x: &[f64], t| e.eval_at(x, t), n, optimum);
                    self.drive::<_, _, _, ()>(&mut controller, &mut p, None, extra, stream)
                }
                MapSpec::Expression(e) => {
                    let mut p = StaticMap::new(|x: &[f64], _| e.eval(x), n, optimum);
                    self.drive::<_, _, _, ()>(&mut controller, &mut p, None, extra, stream)
                }
                map => {
                    let mut p = StaticMap::new(|x: &[f64], _| map.eval(x), n, optimum);
                    self.drive::<_, _, _, ()>(&mut controller, &mut p, None, extra, stream)
                }
            });
        };
        let in_file = |e: crate::error::KeyError| e.in_file(&self.scenario.file);
        let mut p = model.build(&plant.x0).map_err(in_file)?;
        let mut out = self.drive::<_, _, _, Tracker<'_>>(
            &mut controller,
            &mut *p,
            Some(model),
            extra,
            stream,
        );
        if model.open_loop && self.open_loop && !self.cancelled() {
            // The same plant with the input held at x0, as long as the run went.
            let mut open = model.build(&plant.x0).map_err(in_file)?;
            let setup = Setup {
                x0: &plant.x0,
                steps: out.summary.steps,
                dt_s: self.scenario.dt_s,
                noise: None,
                change_times: &model.change_times,
                first_step: 0,
                limits: None,
            };
            let end = simulate(
                &mut Hold::new(n, self.scenario.dt_s),
                &mut *open,
                &setup,
                &mut Cancel::new(self.cancel),
            );
            // An open loop cut short would compare the run with the wrong end.
            if end.stop != StopReason::Cancelled {
                out.summary.open_loop_y_final = Some(end.y);
            }
        }
        Ok(out)
    }

    /// The loop with the report's observers, and the report.
    fn drive<'m, C: Controller, P: Plant + ?Sized, X: Observer, T: TrackerSlot<'m>>(
        &self,
        controller: &mut C,
        plant: &mut P,
        model: Option<&'m Model>,
        extra: X,
        stream: &mut Option<Stream<'_>>,
    ) -> RunOutput {
        let s = self.scenario;
        let n = s.inputs();
        let steps = s.steps();
        let tail = tail_start(steps, s.metrics.tail_fraction);
        let change_times = model.map_or(&[][..], |m| &m.change_times);
        let position = model.map(|m| (m.position_name, plant.position_dim()));
        let layout = TraceLayout {
            n,
            signal: self.method.signal(),
            noisy: s.noise.is_some(),
            position,
        };
        let trace_out = match stream.as_mut() {
            Some(st) => TraceOut::stream(Streamer::new(&mut *st.sink, &layout), s.record_every),
            None if self.options.record => TraceOut::keep(
                Recorder::new(
                    n,
                    self.method.signal(),
                    s.noise.is_some(),
                    position,
                    usize::try_from(steps / s.record_every as u64 + 2).unwrap_or(usize::MAX),
                ),
                s.record_every,
            ),
            None => TraceOut::nowhere(),
        };
        let mut observers = (
            Metrics::new(n, s.metrics.tolerance, tail),
            faults(s, self.spec, model.is_none()),
            trace_out,
            extra,
            T::new(change_times, self.spec.goal().sense(), &s.metrics, tail),
            Divergence::new(s.divergence, &s.plant.x0),
        );
        let setup = Setup {
            x0: &s.plant.x0,
            steps,
            dt_s: s.dt_s,
            noise: s.noise,
            change_times,
            first_step: 0,
            limits: self.limits.map(InputLimits::limits),
        };
        let end = simulate(controller, plant, &setup, &mut observers);
        let (metrics, faults, trace_out, _, tracker, divergence) = observers;
        let (recorder, streamer) = trace_out.finish();
        let end_state = || EndState {
            t: end.t_end,
            y: end.y,
            x: end.x.clone(),
            position: if model.is_some() {
                end.position.clone()
            } else {
                Vec::new()
            },
        };
        let streamed_rows = streamer.map(|st| st.finish(&end_state()));
        let trace = match recorder {
            Some(r) => r.finish(end_state()),
            None => {
                let mut t = Trace::new(n, self.method.signal(), s.noise.is_some());
                if let Some((name, _)) = position {
                    t.position_name = name;
                }
                t
            }
        };
        let tracker = tracker.into_tracker();
        let mut summary = self.summary(&end, &metrics, &faults, tracker, model, &trace);
        match streamed_rows {
            Some(Ok(rows)) => summary.trace_rows = rows,
            Some(Err(e)) => {
                summary.trace_rows = 0;
                if let Some(st) = stream.as_mut() {
                    st.error = Some(e);
                }
            }
            None => {}
        }
        RunOutput {
            trace,
            summary,
            divergence: divergence.found(),
        }
    }

    /// The summary of a finished run (also [`crate::batch`]'s, so a batched run reports what
    /// the run alone would).
    pub(crate) fn summary(
        &self,
        end: &Outcome,
        metrics: &Metrics,
        faults: &Faults<'_>,
        tracker: Option<Tracker<'_>>,
        model: Option<&Model>,
        trace: &Trace,
    ) -> Summary {
        let s = self.scenario;
        let error_final = end.optimum.as_ref().map(|(opt, _)| {
            end.position
                .iter()
                .zip(opt)
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
                .sqrt()
        });
        let y_optimum = end.optimum.as_ref().map(|(_, y)| *y);
        let m = metrics.report(s.dt_s, end.t_end, error_final, end.y);
        let wall = end.wall_time_s;
        let non_finite = faults.non_finite();
        let warnings = measurement_warnings(end.steps, non_finite, &m.residual);
        Summary {
            name: s.name.clone(),
            method: self.method,
            n: s.inputs(),
            steps: end.steps,
            t_end: end.t_end,
            dt: s.dt_s,
            x_final: end.x.clone(),
            y_final: end.y,
            optimum: end.optimum.as_ref().map(|(opt, _)| opt.clone()),
            y_optimum,
            error_final,
            y_error_final: y_optimum.map(|ys| (end.y - ys).abs()),
            reach_time: m.reach_time,
            first_reach_time: m.first_reach_time,
            tolerance: s.metrics.tolerance,
            residual: m.residual,
            control_effort: m.control_effort,
            switches: m.switches,
            non_finite_measurements: non_finite,
            measurements_finite: finite_fraction(end.steps, non_finite),
            warnings,
            discretization: faults.discretization(end.steps),
            trace_rows: trace.csv_rows(),
            record_every: s.record_every,
            record_every_auto: s.record_every_auto,
            cancelled: end.stop == StopReason::Cancelled,
            stop_reason: end.stop,
            wall_time_s: wall,
            steps_per_second: if wall > 0.0 {
                end.steps as f64 / wall
            } else {
                f64::INFINITY
            },
            plant: s.plant.kind_name().to_string(),
            z_final: model.map(|_| end.position.clone()),
            open_loop_y_final: None,
            tracking: tracker.and_then(|t| t.report(end.steps, s.metrics.tolerance)),
        }
    }
}

/// The fault counter of a run of `spec` on `s`: the method's own band `epsilon` and the
/// scenario's noise (to tell noise jumps from discretization), and the map for the
/// discretization diagnosis when the plant is a static map. One place for the single run and
/// [`crate::batch`], so the two report the same.
pub(crate) fn faults<'a>(s: &'a Scenario, spec: &ControllerSpec, static_map: bool) -> Faults<'a> {
    Faults::new(
        spec.epsilon().unwrap_or(f64::NAN),
        s.dt_s,
        static_map.then_some(&s.plant.map),
    )
    .with_noise(s.noise.map_or(0.0, |n| n.std))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    /// A shipped scenario, with `sets` over it.
    fn shipped(name: &str, sets: &[(&str, &str)]) -> Scenario {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../scenarios")
            .join(name);
        let sets: Vec<_> = sets
            .iter()
            .map(|(k, v)| ((*k).to_string(), crate::overrides::parse_value(v)))
            .collect();
        Scenario::from_file(&path)
            .unwrap()
            .with_overrides(&sets)
            .unwrap()
    }

    /// The thesis' ch. 2.8 example: 200,000 steps.
    fn ch2_8() -> Scenario {
        shipped("thesis-fig-2.8.toml", &[])
    }

    /// Fig. 4.1's LTI plant (with its open loop), 600 s of 1e-4 s steps: 6e6 steps.
    fn lti() -> Scenario {
        shipped(
            "fig-4.1-ic1.toml",
            &[("t_end", "600.0"), ("record_every", "1000000000")],
        )
    }

    /// Runs the scenario's own method, recorded, watching `flag`.
    fn watched(s: &Scenario, flag: &AtomicBool) -> RunOutput {
        run_cancellable(s, s.method, RunOptions::default(), flag, |_| true).unwrap()
    }

    #[test]
    fn a_flag_never_raised_changes_nothing() {
        let s = ch2_8();
        let plain = run(&s, RunOptions::default()).unwrap();
        let watched = watched(&s, &AtomicBool::new(false));
        assert_eq!(watched.summary.steps, 200_000);
        assert_eq!(watched.summary.stop_reason, StopReason::End);
        assert_eq!(
            watched.summary.x_final, plain.summary.x_final,
            "bit for bit"
        );
        assert_eq!(watched.summary.y_final, plain.summary.y_final);
        assert_eq!(watched.trace.csv_rows(), plain.trace.csv_rows());
    }

    #[test]
    fn a_flag_raised_before_the_run_stops_it_after_its_first_step() {
        let s = ch2_8();
        let out = watched(&s, &AtomicBool::new(true));
        // The flag is read after each step: the first step is taken, no other.
        assert_eq!(out.summary.steps, 1);
        assert_eq!(out.summary.stop_reason, StopReason::Cancelled);
        assert!(out.summary.cancelled);
    }

    #[test]
    fn a_flag_raised_by_another_thread_stops_a_long_run_and_skips_its_open_loop() {
        let s = lti();
        let flag = Arc::new(AtomicBool::new(false));
        let raise = Arc::clone(&flag);
        let raiser = std::thread::spawn(move || {
            std::thread::sleep(std::time::Duration::from_millis(50));
            raise.store(true, Ordering::Relaxed);
        });
        let out = watched(&s, &flag);
        raiser.join().unwrap();
        assert_eq!(out.summary.stop_reason, StopReason::Cancelled);
        assert!(
            (1..6_000_000).contains(&out.summary.steps),
            "{} steps",
            out.summary.steps
        );
        // The open loop of a cancelled run would be cut short too: it is not reported.
        assert_eq!(out.summary.open_loop_y_final, None);
        // The trace ends at the step the run stopped after.
        let end = out.trace.end.as_ref().unwrap();
        assert!(
            (end.t - out.summary.steps as f64 * 1e-4).abs() < 1e-9,
            "{}",
            end.t
        );
    }
}
