//! [`LoopControl`]: a handle through which another thread (an operator's console) pauses,
//! resumes, stops or sends home a running loop, and reads how it goes.
//!
//! The loop checks the handle once per sample, between the measurement and the controller's
//! step, so a command takes effect at the next sample:
//!
//! - **pause**: the inputs are held exactly where they are; sampling goes on at the held input
//!   (the plot stays live, faults are still seen and counted), the controller is not stepped,
//!   and the samples are counted (`loop.paused_samples`). Paused samples are the run's samples:
//!   its time `k dt` goes on and they count towards `t_end` and `samples`; the stall window
//!   does not run while paused.
//! - **resume**: the controller steps again, from the input the plant holds.
//! - **go to best**: the input moves from where it is to the best one measured so far, each
//!   sample by at most `max_rate * dt` per input and within the bounds (in one sample without
//!   a rate limit), the controller not stepped; once there, the loop is paused.
//! - **stop**: the loop's safe stop (`stop_reason = "cancelled"`), leaving the plant at the
//!   input that the stop names (`last`, `best` or `initial`, as `[loop] on_stop`).

use std::collections::VecDeque;
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::{Mutex, MutexGuard};

use serde::Serialize;
use smesc_core::{Controller, Limits, StateError, Step};

use crate::spec::OnStop;

/// Samples kept for [`LoopControl::drain_samples`] before the oldest are dropped.
pub const SAMPLE_BUFFER: usize = 65_536;

const RUNNING: u8 = 0;
const PAUSED: u8 = 1;
const GOING_TO_BEST: u8 = 2;

const NO_STOP: u8 = 0;

/// The bounds and rate limits of a step: lower, upper, max_rate.
type Bounds<'b> = (&'b [f64], &'b [f64], Option<&'b [f64]>);

/// What the controller does at each sample, as the operator set it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// The controller steps (the default).
    Running,
    /// The inputs are held; sampling goes on.
    Paused,
    /// The inputs move to the best measured input at the rate limits, then hold.
    GoingToBest,
}

impl Mode {
    /// The word of the status (`running`, `paused`, `going-to-best`).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Running => "running",
            Self::Paused => "paused",
            Self::GoingToBest => "going-to-best",
        }
    }
}

/// One sample, as the console plots it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LiveSample {
    /// The run's step.
    pub k: u64,
    /// The run's time `k dt` (s).
    pub t: f64,
    /// The measurement (`None` when the sample failed).
    pub y: Option<f64>,
    /// The input the plant was sampled at.
    pub x: Vec<f64>,
    /// The best measurement so far.
    pub best_y: Option<f64>,
    /// The fault's kind, when the sample failed.
    pub fault: Option<String>,
    /// The mode the sample was taken in.
    pub mode: Mode,
}

/// A snapshot of a loop, for a console to show.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ControlStatus {
    /// Whether the loop has taken its first sample.
    pub started: bool,
    /// The mode (`running`, `paused`, `going-to-best`) the next sample is taken in: an
    /// operator's command shows here at once, while `x` and the counts are still those of the
    /// last sample taken (each [`LiveSample`] says the mode it was taken in). `None` before the
    /// first sample.
    pub mode: Option<Mode>,
    /// Whether the inputs are held (`mode` is `paused`).
    pub paused: bool,
    /// `realtime` or `lockstep`.
    pub pacing: String,
    /// The sample period (s).
    pub dt: f64,
    /// Samples taken (this run's, a resumed run's before it included).
    pub samples: u64,
    /// Samples taken while paused or going to the best input.
    pub paused_samples: u64,
    /// The run's time of the last sample (s).
    pub t: f64,
    /// The last measurement (`None` when it failed).
    pub y: Option<f64>,
    /// The input of the last sample.
    pub x: Vec<f64>,
    /// The best measurement and the input it was measured at.
    pub best_y: Option<f64>,
    /// The input of `best_y`.
    pub best_x: Option<Vec<f64>>,
    /// Failed samples since the last good one.
    pub faults_in_a_row: u64,
    /// Failed samples in all.
    pub faults_total: u64,
    /// The last fault, in words.
    pub last_fault: Option<String>,
    /// Real time: samples whose tick came late.
    pub late: u64,
    /// The stop the operator asked for, until the loop has stopped.
    pub stop_requested: Option<String>,
    /// Whether the loop has stopped (its summary is written).
    pub stopped: bool,
    /// The stop kind (`stop_reason`), once stopped.
    pub stop_reason: Option<String>,
    /// The stop's words (`loop.stop_detail`).
    pub stop_detail: Option<String>,
    /// The input the plant was left at (`loop.stop_inputs`).
    pub stop_inputs: Option<Vec<f64>>,
    /// How far the stop got (`loop.stop_status`).
    pub stop_status: Option<String>,
}

#[derive(Default)]
struct Shared {
    status: ControlStatus,
    samples: VecDeque<LiveSample>,
    dropped: u64,
}

/// The handle a loop is run with ([`crate::LoopOptions::control`]); share it in an `Arc`.
#[derive(Default)]
pub struct LoopControl {
    mode: AtomicU8,
    /// The mode of the controller's last step.
    stepped: AtomicU8,
    /// 0 for none, else 1 + the index of the [`OnStop`].
    stop: AtomicU8,
    shared: Mutex<Shared>,
}

impl std::fmt::Debug for LoopControl {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LoopControl")
            .field("mode", &self.mode())
            .field("stop", &self.stop_requested())
            .finish_non_exhaustive()
    }
}

fn stop_code(to: OnStop) -> u8 {
    match to {
        OnStop::Last => 1,
        OnStop::Best => 2,
        OnStop::Initial => 3,
    }
}

impl LoopControl {
    /// A handle of a loop that runs.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    fn shared(&self) -> MutexGuard<'_, Shared> {
        self.shared.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Holds the inputs from the next sample on (sampling goes on).
    pub fn pause(&self) {
        self.mode.store(PAUSED, Ordering::SeqCst);
    }

    /// Steps the controller again from the next sample on.
    pub fn resume(&self) {
        self.mode.store(RUNNING, Ordering::SeqCst);
    }

    /// Moves the inputs to the best measured input at the rate limits, then holds them.
    pub fn go_to_best(&self) {
        self.mode.store(GOING_TO_BEST, Ordering::SeqCst);
    }

    /// Stops the loop safely after the sample in flight, leaving the plant at `to`. The first
    /// stop asked for is the one made.
    pub fn stop(&self, to: OnStop) {
        let _ =
            self.stop
                .compare_exchange(NO_STOP, stop_code(to), Ordering::SeqCst, Ordering::SeqCst);
        self.shared().status.stop_requested = Some(to.name().into());
    }

    /// The mode the next sample is taken in.
    #[must_use]
    pub fn mode(&self) -> Mode {
        match self.mode.load(Ordering::SeqCst) {
            PAUSED => Mode::Paused,
            GOING_TO_BEST => Mode::GoingToBest,
            _ => Mode::Running,
        }
    }

    /// The stop asked for, if any.
    #[must_use]
    pub fn stop_requested(&self) -> Option<OnStop> {
        match self.stop.load(Ordering::SeqCst) {
            1 => Some(OnStop::Last),
            2 => Some(OnStop::Best),
            3 => Some(OnStop::Initial),
            _ => None,
        }
    }

    /// The loop now.
    #[must_use]
    pub fn status(&self) -> ControlStatus {
        let mut s = self.shared().status.clone();
        if s.started && !s.stopped {
            let mode = self.mode();
            s.mode = Some(mode);
            s.paused = mode == Mode::Paused;
        }
        s
    }

    /// The samples taken since the last call, oldest first (at most [`SAMPLE_BUFFER`]; older
    /// ones are dropped and counted in [`LoopControl::dropped_samples`]).
    #[must_use]
    pub fn drain_samples(&self) -> Vec<LiveSample> {
        self.shared().samples.drain(..).collect()
    }

    /// Samples dropped because nobody drained them in time.
    #[must_use]
    pub fn dropped_samples(&self) -> u64 {
        self.shared().dropped
    }

    pub(crate) fn begin(&self, pacing: &str, dt: f64) {
        let mut sh = self.shared();
        sh.status.pacing = pacing.into();
        sh.status.dt = dt;
    }

    /// One sample of the run, taken in `mode`.
    pub(crate) fn record(&self, sample: LiveSample, update: impl FnOnce(&mut ControlStatus)) {
        let mut sh = self.shared();
        let st = &mut sh.status;
        st.started = true;
        st.t = sample.t;
        st.y = sample.y;
        st.x.clone_from(&sample.x);
        st.best_y = sample.best_y;
        update(st);
        if sh.samples.len() >= SAMPLE_BUFFER {
            sh.samples.pop_front();
            sh.dropped += 1;
        }
        sh.samples.push_back(sample);
    }

    /// The loop has stopped: how, and where it left the plant.
    pub(crate) fn finish(&self, reason: &str, detail: &str, inputs: &[f64], status: &str) {
        let mut sh = self.shared();
        let st = &mut sh.status;
        st.stopped = true;
        st.mode = None;
        st.paused = false;
        st.stop_requested = None;
        st.stop_reason = Some(reason.into());
        st.stop_detail = Some(detail.into());
        st.stop_inputs = Some(inputs.to_vec());
        st.stop_status = Some(status.into());
    }

    /// The best input so far, for the way there.
    fn best_x(&self) -> Option<Vec<f64>> {
        self.shared().status.best_x.clone()
    }

    /// The mode the controller's last step was taken in.
    pub(crate) fn stepped_mode(&self) -> Mode {
        match self.stepped.load(Ordering::SeqCst) {
            PAUSED => Mode::Paused,
            GOING_TO_BEST => Mode::GoingToBest,
            _ => Mode::Running,
        }
    }

    fn set_stepped(&self, mode: Mode) {
        let code = match mode {
            Mode::Running => RUNNING,
            Mode::Paused => PAUSED,
            Mode::GoingToBest => GOING_TO_BEST,
        };
        self.stepped.store(code, Ordering::SeqCst);
    }

    /// Going to the best input is done: hold there.
    fn arrived(&self) {
        let _ =
            self.mode
                .compare_exchange(GOING_TO_BEST, PAUSED, Ordering::SeqCst, Ordering::SeqCst);
    }
}

/// A controller under a [`LoopControl`]: the controller's own step while running, a held
/// input while paused, a move at the rate limits while going to the best input. The mode of
/// each step is told to the control ([`LoopControl::stepped_mode`]).
pub(crate) struct Controlled<'a, K> {
    inner: K,
    control: Option<&'a LoopControl>,
    /// The last report of the controller's own step (a held sample repeats it, with no rate).
    last: Option<Step>,
    target: Option<Vec<f64>>,
}

impl<'a, K: Controller> Controlled<'a, K> {
    pub(crate) fn new(inner: K, control: Option<&'a LoopControl>) -> Self {
        Self {
            inner,
            control,
            last: None,
            target: None,
        }
    }

    fn mode(&self) -> Mode {
        let Some(c) = self.control else {
            return Mode::Running;
        };
        let mode = c.mode();
        c.set_stepped(mode);
        mode
    }

    /// The report of a step the controller did not take.
    fn held(&self, y: f64, u: &[f64]) -> Step {
        let mut s = self.last.unwrap_or(Step {
            t_s: 0.0,
            reference: f64::NAN,
            e: f64::NAN,
            signal: f64::NAN,
            direction: 0,
            u: 0.0,
            sign: 0.0,
            rho: 0.0,
            switched: false,
            direction_changed: false,
            fault: None,
        });
        s.e = y - s.reference;
        s.u = u.get(s.direction).copied().unwrap_or(0.0);
        s.switched = false;
        s.direction_changed = false;
        s.fault = None;
        s
    }

    /// The step of a mode other than running: holds, or moves towards the best input by at
    /// most `max_step` per input, within `[lower, upper]`.
    fn hold_or_go(
        &mut self,
        mode: Mode,
        y: f64,
        theta: &mut [f64],
        u: &mut [f64],
        bounds: Option<Bounds<'_>>,
    ) -> Step {
        let n = self.inner.inputs().min(theta.len()).min(u.len());
        let dt = self.inner.dt_s();
        u.iter_mut().for_each(|v| *v = 0.0);
        if mode == Mode::GoingToBest {
            if self.target.is_none() {
                self.target = self.control.and_then(LoopControl::best_x);
            }
            let mut there = true;
            if let Some(target) = self.target.as_deref().filter(|t| t.len() >= n) {
                for i in 0..n {
                    let (mut goal, mut step) = (target[i], f64::INFINITY);
                    if let Some((lower, upper, rate)) = bounds {
                        goal = goal.clamp(lower[i], upper[i]);
                        step = rate.map_or(f64::INFINITY, |r| r[i] * dt);
                    }
                    let d = (goal - theta[i]).clamp(-step, step);
                    if d != 0.0 {
                        let next = if d.abs() == step { theta[i] + d } else { goal };
                        u[i] = (next - theta[i]) / dt;
                        theta[i] = next;
                    }
                    there &= theta[i] == goal;
                }
            }
            if there {
                self.target = None;
                if let Some(c) = self.control {
                    c.arrived();
                }
            }
        }
        self.held(y, u)
    }
}

impl<K: Controller> Controller for Controlled<'_, K> {
    fn inputs(&self) -> usize {
        self.inner.inputs()
    }

    fn dt_s(&self) -> f64 {
        self.inner.dt_s()
    }

    #[inline(always)]
    fn step(&mut self, y: f64, theta: &mut [f64], u: &mut [f64]) -> Step {
        let mode = self.mode();
        if mode == Mode::Running {
            let s = self.inner.step(y, theta, u);
            self.last = Some(s);
            self.target = None;
            return s;
        }
        self.hold_or_go(mode, y, theta, u, None)
    }

    #[inline(always)]
    fn step_limited(
        &mut self,
        y: f64,
        theta: &mut [f64],
        u: &mut [f64],
        limits: &Limits<'_>,
    ) -> Step {
        let mode = self.mode();
        if mode == Mode::Running {
            let s = self.inner.step_limited(y, theta, u, limits);
            self.last = Some(s);
            self.target = None;
            return s;
        }
        let bounds = Some((limits.lower(), limits.upper(), limits.max_rate()));
        self.hold_or_go(mode, y, theta, u, bounds)
    }

    fn reset(&mut self) {
        self.inner.reset();
    }

    fn state_len(&self) -> usize {
        self.inner.state_len()
    }

    fn save_state(&self, out: &mut [u64]) -> Result<usize, StateError> {
        self.inner.save_state(out)
    }

    fn restore_state(&mut self, words: &[u64]) -> Result<(), StateError> {
        self.inner.restore_state(words)
    }
}
