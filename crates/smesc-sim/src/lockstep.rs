//! What the lockstep batch ([`crate::batch`]) and its fast path ([`crate::lanes`]) share: the
//! batch's runs (their scenarios, controller specs, limits, method and options), how one run
//! ended, and the report of a run built from that, as the single-run engine gives it.

use crate::engine::{Outcome, StopReason};
use crate::methods::{ControllerSpec, InputLimits, Method};
use crate::observe::{Diverged, Faults, Metrics, Recorder};
use crate::plants::StaticMap;
use crate::report::{EndState, RunOutput, Trace};
use crate::run::{Run, RunOptions};
use crate::scenario::Scenario;
use smesc_plants::Plant;

/// The runs of one lockstep batch.
pub(crate) struct Batch<'a> {
    pub(crate) variants: &'a [Scenario],
    pub(crate) specs: &'a [ControllerSpec],
    pub(crate) limits: &'a [Option<InputLimits>],
    pub(crate) method: Method,
    pub(crate) options: RunOptions,
}

impl<'a> Batch<'a> {
    /// Runs `range` of this batch, as a batch of their own.
    pub(crate) fn part(&self, range: std::ops::Range<usize>) -> Batch<'a> {
        Batch {
            variants: &self.variants[range.clone()],
            specs: &self.specs[range.clone()],
            limits: &self.limits[range],
            method: self.method,
            options: self.options,
        }
    }

    /// Run `j`'s output, as the single-run engine reports it: its end state, summary and
    /// trace.
    pub(crate) fn output(
        &self,
        j: usize,
        ended: Ended,
        metrics: &Metrics,
        faults: &Faults<'_>,
        recorder: Option<Recorder>,
        divergence: Option<Diverged>,
    ) -> RunOutput {
        let s = &self.variants[j];
        let n = s.inputs();
        let t_end = ended.steps as f64 * s.dt_s;
        let h = |x: &[f64], t| s.plant.map.eval_at(x, t);
        let mut plant = StaticMap::new(h, n, s.plant.optimum.as_deref());
        let y = plant.final_output(&ended.x, t_end);
        let mut o = vec![0.0; n];
        let end = Outcome {
            steps: ended.steps,
            t_end,
            position: ended.x.clone(),
            optimum: plant.optimum_into(t_end, &mut o).map(|ys| (o, ys)),
            x: ended.x,
            y,
            stop: ended.stop,
            wall_time_s: ended.wall_time_s,
        };
        let trace = match recorder {
            Some(r) => r.finish(EndState {
                t: end.t_end,
                y: end.y,
                x: end.x.clone(),
                position: Vec::new(),
            }),
            None => Trace::new(n, self.method.signal(), s.noise.is_some()),
        };
        let run = Run {
            scenario: s,
            method: self.method,
            spec: &self.specs[j],
            limits: self.limits[j].as_ref(),
            options: self.options,
            cancel: None,
            open_loop: true,
        };
        let summary = run.summary(&end, metrics, faults, None, None, &trace);
        RunOutput {
            trace,
            summary,
            divergence,
        }
    }
}

/// How one run of a batch ended: its input, the steps it took and why it stopped, and its share
/// of the batch's wall time.
pub(crate) struct Ended {
    pub(crate) x: Vec<f64>,
    pub(crate) steps: u64,
    pub(crate) stop: StopReason,
    pub(crate) wall_time_s: f64,
}
