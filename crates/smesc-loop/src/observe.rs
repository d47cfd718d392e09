//! The loop's observer of the engine: it writes every recorded sample and every fault as it
//! happens, keeps the simulator's metrics, the best measurement and the fault counts, applies
//! the stop criteria, and writes the periodic checkpoints.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::Receiver;
use std::sync::Arc;
use std::time::Duration;

use smesc_core::Goal;
use smesc_sim::engine::{Flow, Measurement, Observer, Stepped, StopReason};
use smesc_sim::observe::{Faults, Metrics};
use smesc_sim::{Method, TraceRow};

use crate::checkpoint::{Best, Checkpoint, LoopState, CHECKPOINT_FORMAT, CHECKPOINT_VERSION};
use crate::control::{LiveSample, LoopControl, Mode};
use crate::journal::Journal;
use crate::plant::SampleEvent;
use crate::status::StatusFeed;

/// The fixed parts of every checkpoint of a run.
#[derive(Clone, Debug)]
pub(crate) struct Header {
    pub scenario: String,
    pub method: Method,
    pub n: usize,
    pub dt: f64,
}

/// What ends a run early, checked after every step.
#[derive(Clone, Debug)]
pub(crate) struct Criteria {
    /// `+1` maximizing, `-1` minimizing.
    pub sense: f64,
    pub samples: Option<u64>,
    pub target: Option<f64>,
    /// `(window in steps, tolerance)`.
    pub stall: Option<(u64, f64)>,
    pub faults_in_a_row: u64,
    pub interrupt: Option<Arc<AtomicBool>>,
    /// An operator's handle: its stop, and what it is told of each sample.
    pub control: Option<Arc<LoopControl>>,
}

impl Criteria {
    pub(crate) fn sense_of(goal: Goal) -> f64 {
        match goal {
            Goal::Max => 1.0,
            Goal::Min => -1.0,
        }
    }
}

/// The observer of a real-plant run.
pub(crate) struct LoopObserver {
    pub header: Header,
    pub dir: std::path::PathBuf,
    pub events: Receiver<SampleEvent>,
    pub journal: Journal,
    pub metrics: Metrics,
    pub faults: Faults<'static>,
    pub state: LoopState,
    pub criteria: Criteria,
    pub record_every: u64,
    pub checkpoint_every: u64,
    /// Why the run is stopping, in words, once a criterion has fired.
    pub stop_detail: Option<String>,
    /// The first write that failed (the run then stops).
    pub write_error: Option<String>,
    /// Where the run's status goes, if anywhere.
    pub status: Option<StatusFeed>,
    /// The sample of the step in progress: its event, and the input it was measured at.
    event: Option<SampleEvent>,
    x_at_t: Vec<f64>,
    y_true: f64,
    words: Vec<u64>,
    /// What this step's measurement did to the criteria.
    target_hit: bool,
}

impl LoopObserver {
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        header: Header,
        dir: std::path::PathBuf,
        events: Receiver<SampleEvent>,
        journal: Journal,
        metrics: Metrics,
        faults: Faults<'static>,
        state: LoopState,
        criteria: Criteria,
        record_every: u64,
        checkpoint_every: u64,
    ) -> Self {
        let n = header.n;
        Self {
            header,
            dir,
            events,
            journal,
            metrics,
            faults,
            state,
            criteria,
            record_every,
            checkpoint_every,
            stop_detail: None,
            write_error: None,
            status: None,
            event: None,
            x_at_t: vec![0.0; n],
            y_true: f64::NAN,
            words: Vec::new(),
            target_hit: false,
        }
    }

    /// Counts a sample's event, logs what went wrong with it, and returns whether it measured.
    pub(crate) fn account(&mut self, event: &SampleEvent, t: f64, k: u64) {
        let st = &mut self.state;
        st.samples += 1;
        if let Some((overrun, skipped)) = event.late {
            st.late += 1;
            st.skipped += skipped;
            let s = overrun.as_secs_f64();
            st.max_overrun_s = st.max_overrun_s.max(s);
            st.total_overrun_s += s;
            let message = format!(
                "the previous sample's work overran the period by {:.3} ms; {skipped} grid \
                 points skipped",
                s * 1e3
            );
            self.log(t, k, "late", false, &message);
        }
        match &event.outcome {
            Ok(r) => {
                let st = &mut self.state;
                st.answered += 1;
                st.faults_in_a_row = 0;
                st.degraded += u64::from(r.degraded);
                st.clamped += u64::from(r.clamped);
                let rt = r.round_trip.as_secs_f64();
                st.max_round_trip_s = st.max_round_trip_s.max(rt);
                st.total_round_trip_s += rt;
                st.last_y = Some(r.y);
            }
            Err(f) => {
                let st = &mut self.state;
                *st.faults.entry(f.kind.name().to_string()).or_insert(0) += 1;
                st.faults_in_a_row += 1;
                st.longest_fault_run = st.longest_fault_run.max(st.faults_in_a_row);
                let (kind, fatal, message) = (f.kind.name(), f.fatal, f.message.clone());
                self.log(t, k, kind, fatal, &message);
            }
        }
    }

    fn log(&mut self, t: f64, k: u64, kind: &str, fatal: bool, message: &str) {
        if let Err(e) = self.journal.fault(t, k, kind, fatal, message) {
            self.write_error
                .get_or_insert_with(|| format!("writing the fault log failed: {e}"));
        }
    }

    /// The best measurement, the stall anchor and the target, for a measured `y` at `x`.
    fn judge(&mut self, y: f64, x: &[f64], t: f64, k: u64) {
        let sense = self.criteria.sense;
        let st = &mut self.state;
        if st.best.as_ref().map_or(true, |b| sense * (y - b.y) > 0.0) {
            st.best = Some(Best {
                y,
                x: x.to_vec(),
                t,
            });
        }
        if let Some((_, tolerance)) = self.criteria.stall {
            let best = st.best.as_ref().map_or(y, |b| b.y);
            match st.stall_anchor {
                None => st.stall_anchor = Some((best, k)),
                Some((anchor, _)) if sense * (best - anchor) > tolerance => {
                    st.stall_anchor = Some((best, k));
                }
                Some(_) => {}
            }
        }
        if let Some(target) = self.criteria.target {
            self.target_hit = sense * (y - target) >= 0.0;
        }
    }

    /// The reason to stop after step `k`, if any, with its words.
    fn verdict(&mut self, k: u64, y: f64) -> Option<StopReason> {
        if let Some(e) = &self.write_error {
            self.stop_detail = Some(e.clone());
            return Some(StopReason::WriteFailed);
        }
        let interrupted = self
            .criteria
            .interrupt
            .as_ref()
            .is_some_and(|f| f.load(Ordering::SeqCst));
        if let Some(Err(f)) = self.event.as_ref().map(|e| &e.outcome) {
            if f.fatal {
                self.stop_detail = Some(format!("{}: {}", f.kind.name(), f.message));
                return Some(StopReason::PlantLost);
            }
            if !interrupted && self.state.faults_in_a_row >= self.criteria.faults_in_a_row {
                self.stop_detail = Some(format!(
                    "{} samples in a row failed; the last: {}: {}",
                    self.state.faults_in_a_row,
                    f.kind.name(),
                    f.message
                ));
                return Some(StopReason::Faults);
            }
        }
        if interrupted {
            self.stop_detail = Some("a signal (Ctrl-C or SIGTERM) asked the loop to stop".into());
            return Some(StopReason::Interrupted);
        }
        if let Some(control) = &self.criteria.control {
            if let Some(to) = control.stop_requested() {
                self.stop_detail = Some(format!(
                    "the operator stopped the run, to the {} input",
                    to.name()
                ));
                return Some(StopReason::Cancelled);
            }
            // The stall window does not run while the inputs are held.
            if control.stepped_mode() != Mode::Running {
                if let Some((anchor, _)) = self.state.stall_anchor {
                    self.state.stall_anchor = Some((anchor, k));
                }
            }
        }
        if self.target_hit {
            self.stop_detail = Some(format!(
                "y = {y} reached the target {}",
                self.criteria.target.unwrap_or(f64::NAN)
            ));
            return Some(StopReason::Target);
        }
        if let (Some((window, tolerance)), Some((anchor, since))) =
            (self.criteria.stall, self.state.stall_anchor)
        {
            if k + 1 - since >= window {
                self.stop_detail = Some(format!(
                    "the best y ({anchor}) did not improve by more than {tolerance} over {window} \
                     samples",
                ));
                return Some(StopReason::Stall);
            }
        }
        if self.criteria.samples.is_some_and(|s| k + 1 >= s) {
            self.stop_detail = Some(format!("{} samples taken", k + 1));
            return Some(StopReason::Samples);
        }
        None
    }

    /// A checkpoint of the run after `steps` steps, with the controller's snapshot in `words`
    /// and its input `theta`.
    pub(crate) fn checkpoint(
        &self,
        steps: u64,
        theta: &[f64],
        controller: Vec<u64>,
        stop: Option<StopReason>,
        end_row_bytes: u64,
    ) -> Checkpoint {
        let (mut trace, fault_log) = self.journal.marks();
        trace.end_row_bytes = end_row_bytes;
        Checkpoint {
            format: CHECKPOINT_FORMAT.into(),
            version: CHECKPOINT_VERSION,
            scenario: self.header.scenario.clone(),
            method: self.header.method,
            n: self.header.n,
            dt: self.header.dt,
            next_step: steps,
            t: steps as f64 * self.header.dt,
            theta: theta.to_vec(),
            controller,
            metrics: self.metrics.save_state(),
            faults: self.faults.save_state(),
            state: self.state.clone(),
            trace,
            fault_log,
            stop_reason: stop.map(|s| s.name().to_string()),
        }
    }

    fn periodic_checkpoint(&mut self, s: &Stepped<'_>) {
        let len = s.controller.state_len();
        self.words.resize(len, 0);
        if let Err(e) = s.controller.save_state(&mut self.words) {
            self.write_error
                .get_or_insert_with(|| format!("the controller's snapshot failed: {e}"));
            return;
        }
        let words = self.words.clone();
        let c = self.checkpoint(s.k + 1, s.x, words, None, 0);
        if let Err(e) = c.write(&self.dir) {
            self.write_error
                .get_or_insert_with(|| format!("writing the checkpoint failed: {e}"));
        }
    }

    /// Tells the operator's handle of the sample of step `s`.
    fn publish(&mut self, control: &LoopControl, s: &Stepped<'_>) {
        let mode = control.stepped_mode();
        if mode != Mode::Running {
            self.state.paused_samples += 1;
        }
        let fault = self.event.as_ref().and_then(|e| e.outcome.as_ref().err());
        let sample = LiveSample {
            k: s.k,
            t: s.t,
            y: s.y.is_finite().then_some(s.y),
            x: self.x_at_t.clone(),
            best_y: self.state.best.as_ref().map(|b| b.y),
            fault: fault.map(|f| f.kind.name().to_string()),
            mode,
        };
        let st = &self.state;
        control.record(sample, |status| {
            status.samples = st.samples;
            status.paused_samples = st.paused_samples;
            status.faults_in_a_row = st.faults_in_a_row;
            status.faults_total = st.faults.values().sum();
            status.late = st.late;
            // A new best is rare: the copy is made only then.
            let best = st.best.as_ref().map(|b| b.x.as_slice());
            if status.best_x.as_deref() != best {
                status.best_x = best.map(<[f64]>::to_vec);
            }
            if let Some(f) = fault {
                status.last_fault = Some(format!("{}: {}", f.kind.name(), f.message));
            }
        });
    }

    /// Adds the loop's wall time of this session.
    pub(crate) fn add_wall_time(&mut self, d: Duration) {
        self.state.wall_time_s += d.as_secs_f64();
    }
}

impl Observer for LoopObserver {
    fn measured(&mut self, m: &Measurement<'_>) {
        // The plant sent exactly one event for this sample, before the loop called us.
        let event = self.events.try_recv().ok();
        if let Some(e) = &event {
            self.account(e, m.t, m.k);
        }
        self.event = event;
        self.target_hit = false;
        if m.y.is_finite() {
            self.judge(m.y, m.x, m.t, m.k);
        }
        self.x_at_t.copy_from_slice(&m.x[..self.header.n]);
        self.y_true = m.y_true;
        self.metrics.measured(m);
        self.faults.measured(m);
    }

    fn stepped(&mut self, s: &Stepped<'_>) -> Flow {
        // Neither ever stops a run.
        let _ = self.metrics.stepped(s);
        let _ = self.faults.stepped(s);
        if s.k % self.record_every == 0 {
            let row = TraceRow {
                t: s.t,
                y: s.y,
                y_true: None,
                reference: s.step.reference,
                e: s.step.e,
                x: &self.x_at_t,
                u: s.u,
                signal: s.step.signal,
                direction: s.step.direction as u32 + 1,
                position: &[],
            };
            if let Err(e) = self.journal.row(&row) {
                self.write_error
                    .get_or_insert_with(|| format!("writing the trace failed: {e}"));
            }
        }
        if let Some(feed) = &mut self.status {
            feed.sampled(&self.state, s.t, s.y, &self.x_at_t);
        }
        if let Some(control) = self.criteria.control.clone() {
            self.publish(&control, s);
        }
        if let Some(reason) = self.verdict(s.k, s.y) {
            return Flow::Break(reason);
        }
        if (s.k + 1) % self.checkpoint_every == 0 {
            self.periodic_checkpoint(s);
            if let Some(e) = &self.write_error {
                self.stop_detail = Some(e.clone());
                return Flow::Break(StopReason::WriteFailed);
            }
        }
        Flow::Continue(())
    }
}
