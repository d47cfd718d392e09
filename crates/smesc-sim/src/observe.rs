//! The observers of the loop that make a run's report: the metrics ([`Metrics`]), the fault
//! counts and discretization diagnostics ([`Faults`]), the decimated trace ([`Recorder`]), the
//! tracking of a moving optimum ([`Tracker`]), live streaming of recorded samples ([`Live`]),
//! and cancellation from another thread ([`Cancel`]). Each sees every step through [`Observer`]; their per-step methods are inlined
//! into the loop.

use std::sync::atomic::{AtomicBool, Ordering};

use smesc_core::Fault;

use crate::engine::{Flow, Measurement, Observer, Stepped, StopReason};
use crate::map::MapSpec;
use crate::methods::Signal;
pub use crate::report::Diverged;
use crate::report::{
    Discretization, EndState, Residual, Trace, TraceLayout, TraceRow, TraceSink, Tracking,
};
use crate::scenario::DivergenceSpec;

/// Squared Euclidean distance.
#[inline(always)]
fn dist2(x: &[f64], opt: &[f64]) -> f64 {
    x.iter().zip(opt).map(|(a, b)| (a - b) * (a - b)).sum()
}

/// The first step of the final `tail_fraction` of a run of `steps` steps.
#[must_use]
pub fn tail_start(steps: u64, tail_fraction: f64) -> u64 {
    ((1.0 - tail_fraction) * steps as f64).floor() as u64
}

/// Reach times, the residual over the tail, control effort and sign switchings.
pub struct Metrics {
    tolerance: f64,
    tolerance2: f64,
    tail_start: u64,
    last_outside: Option<f64>,
    first_inside: Option<f64>,
    y_lo: f64,
    y_hi: f64,
    x_lo: Vec<f64>,
    x_hi: Vec<f64>,
    effort: f64,
    switches: u64,
}

/// What [`Metrics`] measured.
#[derive(Clone, Debug)]
pub struct MetricsReport {
    /// The time after which the position stayed within the tolerance of the optimum, if it
    /// ended within it.
    pub reach_time: Option<f64>,
    /// The first time the position came within the tolerance.
    pub first_reach_time: Option<f64>,
    /// Peak-to-peak of `y` and each input over the tail.
    pub residual: Residual,
    /// The integral of `sum_i |u_i|`.
    pub control_effort: f64,
    /// Sign switchings the controller reported.
    pub switches: u64,
}

impl Metrics {
    /// Metrics of a run of `n` inputs, reach tolerance `tolerance`, the residual taken from
    /// step `tail_start` on.
    #[must_use]
    pub fn new(n: usize, tolerance: f64, tail_start: u64) -> Self {
        Self {
            tolerance,
            tolerance2: tolerance * tolerance,
            tail_start,
            last_outside: None,
            first_inside: None,
            y_lo: f64::INFINITY,
            y_hi: f64::NEG_INFINITY,
            x_lo: vec![f64::INFINITY; n],
            x_hi: vec![f64::NEG_INFINITY; n],
            effort: 0.0,
            switches: 0,
        }
    }

    /// These metrics with what was measured elsewhere, by the lanes of a batch
    /// ([`crate::lanes`]): the last time outside the tolerance and the first inside, the tail's
    /// extrema of `y` and of each input (`(lo, hi)`), the effort sum and the switchings.
    #[must_use]
    pub(crate) fn with_measured(
        mut self,
        last_outside: Option<f64>,
        first_inside: Option<f64>,
        y: (f64, f64),
        x: (Vec<f64>, Vec<f64>),
        effort: f64,
        switches: u64,
    ) -> Self {
        self.last_outside = last_outside;
        self.first_inside = first_inside;
        (self.y_lo, self.y_hi) = y;
        (self.x_lo, self.x_hi) = x;
        self.effort = effort;
        self.switches = switches;
        self
    }

    /// The report, given how the run ended: `error_final` is the final distance from the
    /// optimum, `y_final` the final output.
    #[must_use]
    pub fn report(
        &self,
        dt: f64,
        t_end: f64,
        error_final: Option<f64>,
        y_final: f64,
    ) -> MetricsReport {
        let reach_time = error_final.and_then(|err| {
            (err < self.tolerance && y_final.is_finite())
                .then(|| self.last_outside.map_or(0.0, |t| t + dt))
        });
        MetricsReport {
            reach_time,
            first_reach_time: self.first_inside.or_else(|| reach_time.map(|_| t_end)),
            residual: Residual {
                from_t: self.tail_start as f64 * dt,
                y_ptp: ptp(self.y_lo, self.y_hi),
                x_ptp: self
                    .x_lo
                    .iter()
                    .zip(&self.x_hi)
                    .map(|(&lo, &hi)| ptp(lo, hi))
                    .collect(),
            },
            control_effort: self.effort * dt,
            switches: self.switches,
        }
    }
}

/// Peak-to-peak from the extrema of a window: NaN when the window held no value to take them
/// from (`lo` and `hi` still at their starting `inf` and `-inf`; `min` and `max` pass NaN by).
fn ptp(lo: f64, hi: f64) -> f64 {
    if hi >= lo {
        hi - lo
    } else {
        f64::NAN
    }
}

/// Saved observer state that does not fit the observer restoring it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("the saved state has {got} words, {expected} expected")]
pub struct StateLength {
    /// Words the observer's state has.
    pub expected: usize,
    /// Words given.
    pub got: usize,
}

fn push_opt(out: &mut Vec<u64>, v: Option<f64>) {
    out.push(u64::from(v.is_some()));
    out.push(v.unwrap_or(0.0).to_bits());
}

fn read_opt(flag: u64, bits: u64) -> Option<f64> {
    (flag != 0).then(|| f64::from_bits(bits))
}

impl Metrics {
    /// The running state as plain words (every `f64` by its bits), so that a run resumed from
    /// a checkpoint reports exactly what the uninterrupted run would. The configuration
    /// (tolerance, tail start) is not included: it comes from the scenario.
    #[must_use]
    pub fn save_state(&self) -> Vec<u64> {
        let mut w = Vec::with_capacity(8 + 2 * self.x_lo.len());
        push_opt(&mut w, self.last_outside);
        push_opt(&mut w, self.first_inside);
        w.extend([
            self.y_lo.to_bits(),
            self.y_hi.to_bits(),
            self.effort.to_bits(),
            self.switches,
        ]);
        w.extend(self.x_lo.iter().chain(&self.x_hi).map(|v| v.to_bits()));
        w
    }

    /// Restores the state [`Metrics::save_state`] wrote for the same number of inputs.
    ///
    /// # Errors
    /// [`StateLength`] when the number of words is not this state's; nothing changes then.
    pub fn restore_state(&mut self, words: &[u64]) -> Result<(), StateLength> {
        let n = self.x_lo.len();
        let expected = 8 + 2 * n;
        if words.len() != expected {
            return Err(StateLength {
                expected,
                got: words.len(),
            });
        }
        self.last_outside = read_opt(words[0], words[1]);
        self.first_inside = read_opt(words[2], words[3]);
        self.y_lo = f64::from_bits(words[4]);
        self.y_hi = f64::from_bits(words[5]);
        self.effort = f64::from_bits(words[6]);
        self.switches = words[7];
        for i in 0..n {
            self.x_lo[i] = f64::from_bits(words[8 + i]);
            self.x_hi[i] = f64::from_bits(words[8 + n + i]);
        }
        Ok(())
    }
}

impl Observer for Metrics {
    #[inline(always)]
    fn measured(&mut self, m: &Measurement<'_>) {
        if let Some((opt, _)) = m.optimum {
            let near = dist2(m.position, opt) < self.tolerance2 && m.y_true.is_finite();
            if !near {
                self.last_outside = Some(m.t);
            } else if self.first_inside.is_none() {
                self.first_inside = Some(m.t);
            }
        }
        if m.k >= self.tail_start {
            self.y_lo = self.y_lo.min(m.y_true);
            self.y_hi = self.y_hi.max(m.y_true);
            for i in 0..self.x_lo.len() {
                self.x_lo[i] = self.x_lo[i].min(m.x[i]);
                self.x_hi[i] = self.x_hi[i].max(m.x[i]);
            }
        }
    }

    #[inline(always)]
    fn stepped(&mut self, s: &Stepped<'_>) -> Flow {
        self.switches += u64::from(s.step.switched);
        self.effort += s.u.iter().map(|v| v.abs()).sum::<f64>();
        Flow::Continue(())
    }
}

/// Faults the controller reported: non-finite measurements, and the band skips of a sampled
/// switching law with what caused them.
pub struct Faults<'a> {
    non_finite: u64,
    epsilon: f64,
    dt: f64,
    /// The map, when the plant is a static map: the band-skip diagnostics then estimate the
    /// gradient the sampled law met.
    map: Option<&'a MapSpec>,
    skips: Option<Discretization>,
    /// Standard deviation of the measurement noise (0 without noise): a noise jump can cross a
    /// band on its own, and the diagnostics then say so rather than blame `dt`.
    noise_std: f64,
}

impl<'a> Faults<'a> {
    /// Counts the faults of a controller whose band width is `epsilon` (NaN for none), sampled
    /// every `dt`; `map` is the static map, if the plant is one.
    #[must_use]
    pub fn new(epsilon: f64, dt: f64, map: Option<&'a MapSpec>) -> Self {
        Self {
            non_finite: 0,
            epsilon,
            dt,
            map,
            skips: None,
            noise_std: 0.0,
        }
    }

    /// The same, for measurements with additive noise of standard deviation `std`.
    #[must_use]
    pub fn with_noise(mut self, std: f64) -> Self {
        self.noise_std = if std.is_finite() { std.max(0.0) } else { 0.0 };
        self
    }

    /// Steps whose measurement was not finite.
    #[must_use]
    pub fn non_finite(&self) -> u64 {
        self.non_finite
    }

    /// The discretization warning, if any band was skipped, with its message for a run of
    /// `steps` steps.
    #[must_use]
    pub fn discretization(&self, steps: u64) -> Option<Discretization> {
        let mut d = self.skips.clone()?;
        let head = format!(
            "the sliding variable jumped over a whole band in {} of {steps} steps (first at t = \
             {:.4} s; largest jump {:.4} >= eps = {})",
            d.band_skips, d.first_t, d.max_jump, d.epsilon
        );
        // The difference of two noisy samples has std sqrt(2) sigma; +-4 of those.
        let sigma = self.noise_std;
        let noise_jump = 4.0 * std::f64::consts::SQRT_2 * sigma;
        let noise_remedy = format!(
            "A smaller dt does not help (the noise is per sample). A band of epsilon >= 8 sigma \
             = {:.3} keeps the noise from crossing it, but the limit cycle widens with the band \
             (about sqrt(n) rho epsilon / (p + lambda) from the optimum): where that is wider \
             than the tolerance, lower the noise first (an average of k samples has sigma / \
             sqrt(k)). The tuner, given the noise level, says which band and which noise level \
             keep the error within the tolerance (docs/tuning.md).",
            8.0 * sigma
        );
        if self.map.is_some() {
            let motion_skips = d.rho_grad_dt >= d.epsilon;
            if sigma > 0.0 && !motion_skips {
                d.suggested_dt = f64::NAN;
                d.message = format!(
                    "{head}, but the input's own motion moves it by at most rho * |dh/dx_i| * dt \
                     = {:.4} per step, below eps: the jumps are the measurement noise (std \
                     {sigma}; two samples differ by up to 4 sqrt(2) sigma = {noise_jump:.4}). \
                     {noise_remedy}",
                    d.rho_grad_dt
                );
            } else {
                d.suggested_dt = if d.rho_grad_dt > 0.0 {
                    self.dt * 0.5 * d.epsilon / d.rho_grad_dt
                } else {
                    f64::NAN
                };
                let why = if motion_skips {
                    format!(
                        "rho * |dh/dx_i| * dt reached {:.4}, above eps, so the sampled law can \
                         skip the manifold it should slide on",
                        d.rho_grad_dt
                    )
                } else {
                    format!(
                        "rho * |dh/dx_i| * dt reached {:.4}, below eps: the jumps come from the \
                         reference or the integral term rather than the input's motion",
                        d.rho_grad_dt
                    )
                };
                let noise = if sigma > 0.0 && noise_jump >= d.epsilon {
                    format!(
                        " The noise (std {sigma}, up to {noise_jump:.4} between two samples) \
                         can cross a band too: a band of epsilon >= 8 sigma = {:.3} keeps it out, and \
                         widens the limit cycle with it.",
                        8.0 * sigma
                    )
                } else {
                    String::new()
                };
                d.message = format!("{head}: {why}. Try dt <= {:.2e} s.{noise}", d.suggested_dt);
            }
        } else if sigma > 0.0 && noise_jump >= d.epsilon {
            d.message = format!(
                "{head}: the measurement noise (std {sigma}) alone moves it by up to \
                 {noise_jump:.4} between two samples, above eps, and the plant's lag can add its \
                 own jumps. {noise_remedy} If the jumps persist without noise, try a smaller dt."
            );
        } else {
            d.message = format!(
                "{head}: the sampled law can skip the manifold it should slide on. Try a smaller dt."
            );
        }
        Some(d)
    }
}

impl Faults<'_> {
    /// What has been counted, as plain words (every `f64` by its bits), to carry over a run
    /// resumed from a checkpoint.
    #[must_use]
    pub fn save_state(&self) -> Vec<u64> {
        let mut w = vec![self.non_finite];
        match &self.skips {
            None => w.extend([0; 5]),
            Some(d) => w.extend([
                1,
                d.band_skips,
                d.first_t.to_bits(),
                d.max_jump.to_bits(),
                d.rho_grad_dt.to_bits(),
            ]),
        }
        w
    }

    /// Restores what [`Faults::save_state`] wrote.
    ///
    /// # Errors
    /// [`StateLength`] when the number of words is not this state's; nothing changes then.
    pub fn restore_state(&mut self, words: &[u64]) -> Result<(), StateLength> {
        if words.len() != 6 {
            return Err(StateLength {
                expected: 6,
                got: words.len(),
            });
        }
        self.non_finite = words[0];
        self.skips = (words[1] != 0).then(|| Discretization {
            band_skips: words[2],
            first_t: f64::from_bits(words[3]),
            max_jump: f64::from_bits(words[4]),
            epsilon: self.epsilon,
            rho_grad_dt: f64::from_bits(words[5]),
            suggested_dt: f64::NAN,
            message: String::new(),
        });
        Ok(())
    }
}

impl Observer for Faults<'_> {
    #[inline(always)]
    fn stepped(&mut self, s: &Stepped<'_>) -> Flow {
        if let Some(fault) = s.step.fault {
            self.count(fault, s.t, s.x, s.step.direction, s.step.rho);
        }
        Flow::Continue(())
    }
}

impl Faults<'_> {
    /// Counts `fault`, reported by the step at `t` that left the input at `x`, moving
    /// `direction` at the gain `rho`. Out of line: most steps report none.
    #[cold]
    #[inline(never)]
    fn count(&mut self, fault: Fault, t: f64, x: &[f64], direction: usize, rho: f64) {
        match fault {
            Fault::NonFiniteMeasurement => self.non_finite += 1,
            Fault::BandSkipped { jump } => {
                let (epsilon, map) = (self.epsilon, self.map);
                let d = self.skips.get_or_insert_with(|| Discretization {
                    band_skips: 0,
                    first_t: t,
                    max_jump: 0.0,
                    epsilon,
                    rho_grad_dt: if map.is_some() { 0.0 } else { f64::NAN },
                    suggested_dt: f64::NAN,
                    message: String::new(),
                });
                d.band_skips += 1;
                d.max_jump = d.max_jump.max(jump);
                if let Some(map) = map {
                    if d.band_skips <= 1000 {
                        // Diagnostics only: the gradient the sampled law met, from the true map.
                        let grad = map.partial_estimate(x, direction).abs();
                        d.rho_grad_dt = d.rho_grad_dt.max(rho * grad * self.dt);
                    }
                }
            }
            _ => {}
        }
    }
}

/// A countdown to the next recorded step: every `every`-th step from the first, without a
/// division per step.
#[derive(Clone, Copy, Debug)]
struct Decimation {
    every: u64,
    /// Steps until the next recorded one, counting this one: 1 records this step.
    until: u64,
}

impl Decimation {
    fn new(every: usize) -> Self {
        Self {
            every: every.max(1) as u64,
            until: 1,
        }
    }

    /// A countdown that records no step (none within `2^64 - 1` of them).
    fn never() -> Self {
        Self {
            every: u64::MAX,
            until: u64::MAX,
        }
    }

    /// Whether this step is recorded; call once per step.
    #[inline(always)]
    fn tick(&mut self) -> bool {
        self.until -= 1;
        if self.until == 0 {
            self.until = self.every;
            true
        } else {
            false
        }
    }
}

/// At most this many rows are reserved up front; the trace grows as it is filled beyond that,
/// so its memory follows what was recorded, not what `t_end / dt` announces.
const RESERVE_ROWS: usize = 1 << 16;

/// Keeps the recorded steps of a run in a [`Trace`] (in a [`TraceOut`], which says which steps).
pub struct Recorder {
    trace: Trace,
}

impl Recorder {
    /// Records `n` inputs, a position of `position_dim` components named `position_name` (0 for
    /// a static map), the noise-free `y` too when `noisy`; about `expected_rows` rows.
    #[must_use]
    pub fn new(
        n: usize,
        signal: Signal,
        noisy: bool,
        position: Option<(&'static str, usize)>,
        expected_rows: usize,
    ) -> Self {
        let mut trace = Trace::new(n, signal, noisy);
        if let Some((name, dim)) = position {
            trace.position_name = name;
            trace.position = vec![Vec::new(); dim];
        }
        let rows = expected_rows.min(RESERVE_ROWS);
        let reserve = |c: &mut Vec<f64>| c.reserve(rows);
        reserve(&mut trace.t);
        reserve(&mut trace.y);
        trace.y_true.iter_mut().for_each(reserve);
        reserve(&mut trace.reference);
        reserve(&mut trace.e);
        trace.x.iter_mut().for_each(reserve);
        trace.u.iter_mut().for_each(reserve);
        reserve(&mut trace.signal);
        trace.direction.reserve(rows);
        trace.position.iter_mut().for_each(reserve);
        Self { trace }
    }

    /// The trace, ending with the run's end state.
    #[must_use]
    pub fn finish(mut self, end: EndState) -> Trace {
        self.trace.end = Some(end);
        self.trace
    }
}

impl Recorder {
    /// The first half of a recorded row: what was measured.
    #[inline(always)]
    fn measured(&mut self, m: &Measurement<'_>) {
        let trace = &mut self.trace;
        trace.t.push(m.t);
        trace.y.push(m.y);
        if let Some(yt) = &mut trace.y_true {
            yt.push(m.y_true);
        }
        for (col, &v) in trace.x.iter_mut().zip(m.x) {
            col.push(v);
        }
        for (col, &p) in trace.position.iter_mut().zip(m.position) {
            col.push(p);
        }
    }

    /// The second half: what the controller did.
    #[inline(always)]
    fn stepped(&mut self, s: &Stepped<'_>) {
        let trace = &mut self.trace;
        trace.reference.push(s.step.reference);
        trace.e.push(s.step.e);
        for (col, &v) in trace.u.iter_mut().zip(s.u) {
            col.push(v);
        }
        trace.signal.push(s.step.signal);
        trace.direction.push(s.step.direction as u32 + 1);
    }
}

/// Hands the recorded steps of a run (in a [`TraceOut`], which says which) to a [`TraceSink`]
/// as they happen, so the trace streams to disk instead of filling memory. The first error of
/// the sink ends the recording, not the run: the run's summary is still made, and
/// [`Streamer::finish`] returns the error.
pub struct Streamer<'s> {
    sink: &'s mut dyn TraceSink,
    t: f64,
    y: f64,
    y_true: f64,
    x: Vec<f64>,
    position: Vec<f64>,
    rows: usize,
    error: Option<std::io::Error>,
}

impl<'s> Streamer<'s> {
    /// Streams a trace of `layout` to `sink`.
    pub fn new(sink: &'s mut dyn TraceSink, layout: &TraceLayout) -> Self {
        let error = sink.begin(layout).err();
        Self {
            sink,
            t: 0.0,
            y: 0.0,
            y_true: 0.0,
            x: vec![0.0; layout.n],
            position: vec![0.0; layout.position_dim()],
            rows: 0,
            error,
        }
    }

    /// Writes the end state and finishes the sink: the rows written after the header (the end
    /// state included), or the first error of the sink.
    ///
    /// # Errors
    /// The sink's first I/O error.
    pub fn finish(self, end: &EndState) -> std::io::Result<usize> {
        if let Some(e) = self.error {
            return Err(e);
        }
        self.sink.finish(end)?;
        Ok(self.rows + 1)
    }
}

impl Streamer<'_> {
    /// The first half of a streamed row, kept until the second comes.
    #[inline(always)]
    fn measured(&mut self, m: &Measurement<'_>) {
        self.t = m.t;
        self.y = m.y;
        self.y_true = m.y_true;
        self.x.copy_from_slice(m.x);
        let dim = self.position.len();
        self.position.copy_from_slice(&m.position[..dim]);
    }

    /// The row written, or the sink's first error kept (and no row written after it).
    #[inline(always)]
    fn stepped(&mut self, s: &Stepped<'_>) {
        if self.error.is_some() {
            return;
        }
        let row = TraceRow {
            t: self.t,
            y: self.y,
            y_true: Some(self.y_true),
            reference: s.step.reference,
            e: s.step.e,
            x: &self.x,
            u: s.u,
            signal: s.step.signal,
            direction: s.step.direction as u32 + 1,
            position: &self.position,
        };
        match self.sink.row(&row) {
            Ok(()) => self.rows += 1,
            Err(e) => self.error = Some(e),
        }
    }
}

/// Where a run's trace goes, every `record_every`-th step: kept ([`Recorder`]), streamed
/// ([`Streamer`]) or nowhere. One observer for the three, so a step tests once whether it is
/// recorded (a countdown), and a run that keeps no trace counts down from a number it never
/// reaches.
pub struct TraceOut<'s> {
    decimation: Decimation,
    recording: bool,
    to: To<'s>,
}

// One per run, never in a collection: boxing the recorder would only add a load per row.
#[allow(clippy::large_enum_variant)]
enum To<'s> {
    Nowhere,
    Keep(Recorder),
    Stream(Streamer<'s>),
}

impl<'s> TraceOut<'s> {
    /// No trace.
    #[must_use]
    pub fn nowhere() -> Self {
        Self {
            decimation: Decimation::never(),
            recording: false,
            to: To::Nowhere,
        }
    }

    /// Every `record_every`-th step kept in `recorder`.
    #[must_use]
    pub fn keep(recorder: Recorder, record_every: usize) -> Self {
        Self {
            decimation: Decimation::new(record_every),
            recording: false,
            to: To::Keep(recorder),
        }
    }

    /// Every `record_every`-th step streamed to `streamer`.
    #[must_use]
    pub fn stream(streamer: Streamer<'s>, record_every: usize) -> Self {
        Self {
            decimation: Decimation::new(record_every),
            recording: false,
            to: To::Stream(streamer),
        }
    }

    /// What the trace went to: the recorder and the streamer, whichever it was.
    #[must_use]
    pub fn finish(self) -> (Option<Recorder>, Option<Streamer<'s>>) {
        match self.to {
            To::Nowhere => (None, None),
            To::Keep(r) => (Some(r), None),
            To::Stream(st) => (None, Some(st)),
        }
    }
}

impl Observer for TraceOut<'_> {
    #[inline(always)]
    fn measured(&mut self, m: &Measurement<'_>) {
        self.recording = self.decimation.tick();
        if self.recording {
            match &mut self.to {
                To::Nowhere => {}
                To::Keep(r) => r.measured(m),
                To::Stream(st) => st.measured(m),
            }
        }
    }

    #[inline(always)]
    fn stepped(&mut self, s: &Stepped<'_>) -> Flow {
        if self.recording {
            match &mut self.to {
                To::Nowhere => {}
                To::Keep(r) => r.stepped(s),
                To::Stream(st) => st.stepped(s),
            }
        }
        Flow::Continue(())
    }
}

/// Stops a run whose inputs or output leave the bound of a [`DivergenceSpec`]: a non-finite
/// input, an infinite output, or one beyond `factor` times the initial scale
/// (`max(1, max_i |x0_i|)` for the inputs, `max(1, |y(0)|)` for the output). A NaN output is
/// not divergence: it is a faulty measurement, counted by [`Faults`], at which the controller
/// holds its input.
pub struct Divergence {
    enabled: bool,
    factor: f64,
    x_bound: f64,
    /// NaN until the first finite output sets it.
    y_bound: f64,
    y_true: f64,
    found: Option<Diverged>,
}

impl Divergence {
    /// The test of `spec` for a run from `x0`.
    #[must_use]
    pub fn new(spec: DivergenceSpec, x0: &[f64]) -> Self {
        Self {
            enabled: spec.enabled,
            factor: spec.factor,
            x_bound: Self::input_bound(spec.factor, x0),
            y_bound: f64::NAN,
            y_true: 0.0,
            found: None,
        }
    }

    /// The bound on every input of a run from `x0`: `factor max(1, max_i |x0_i|)`.
    #[must_use]
    pub(crate) fn input_bound(factor: f64, x0: &[f64]) -> f64 {
        factor * x0.iter().fold(1.0_f64, |m, v| m.max(v.abs()))
    }

    /// The bound on the output, from the first finite one `y0`: `factor max(1, |y0|)`.
    #[must_use]
    pub(crate) fn output_bound(factor: f64, y0: f64) -> f64 {
        factor * y0.abs().max(1.0)
    }

    /// Where the run diverged, if it did.
    #[must_use]
    pub fn found(self) -> Option<Diverged> {
        self.found
    }
}

impl Observer for Divergence {
    #[inline(always)]
    fn measured(&mut self, m: &Measurement<'_>) {
        self.y_true = m.y_true;
    }

    #[inline(always)]
    fn stepped(&mut self, s: &Stepped<'_>) -> Flow {
        // One comparison per value on the common path (`|v| <= bound` fails for NaN too, and
        // `|y| < y_bound` while the bound is not set); the output's test (a non-finite y is a
        // fault of the measurement, an infinite one divergence) and the setting of its bound
        // only run when the cheap test fails.
        let (y, b) = (self.y_true, self.x_bound);
        // One or two inputs, the most common runs, without the loop's overhead.
        let x_inside = match s.x {
            [x1] => x1.abs() <= b,
            [x1, x2] => x1.abs() <= b && x2.abs() <= b,
            xs => xs.iter().all(|v| v.abs() <= b),
        };
        let inside = x_inside && (y.abs() < self.y_bound || y.is_nan());
        if inside || !self.enabled {
            return Flow::Continue(());
        }
        self.stepped_outside(s.k, s.t, s.x)
    }
}

impl Divergence {
    /// The test of [`Observer::stepped`] in full, where its quick test failed, at step `k`
    /// (time `t`) with the input `x` after it. It takes the fields it needs, not the
    /// [`Stepped`]: a call out of line with a reference to that would keep it in memory on
    /// every step.
    #[cold]
    #[inline(never)]
    fn stepped_outside(&mut self, k: u64, t: f64, x: &[f64]) -> Flow {
        let at = |what: String, value: f64, bound: f64| Diverged {
            step: k,
            t,
            what,
            value,
            bound,
        };
        let y = self.y_true;
        if self.y_bound.is_nan() && y.is_finite() {
            // The first finite output: the scale of the output's bound.
            self.y_bound = Self::output_bound(self.factor, y);
        }
        let y_bound = if self.y_bound.is_nan() {
            f64::INFINITY
        } else {
            self.y_bound
        };
        if let Some(i) = x.iter().position(|v| v.is_nan() || v.abs() > self.x_bound) {
            self.found = Some(at(format!("x{}", i + 1), x[i], self.x_bound));
        } else if y.is_infinite() || y.abs() > y_bound {
            self.found = Some(at("y".into(), y, y_bound));
        } else {
            return Flow::Continue(());
        }
        Flow::Break(StopReason::Diverged)
    }
}

/// One recorded sample, as handed to a live observer while a run is under way.
#[derive(Clone, Copy, Debug)]
pub struct Sample<'a> {
    /// Time (s).
    pub t: f64,
    /// Measurement.
    pub y: f64,
    /// Reference.
    pub reference: f64,
    /// Tracking error.
    pub e: f64,
    /// Inputs at `t`.
    pub x: &'a [f64],
    /// Rates applied from `t`.
    pub u: &'a [f64],
    /// Monitoring function or sliding variable.
    pub signal: f64,
    /// Active direction, 1-based.
    pub direction: u32,
}

/// Hands every `record_every`-th step to a callback as it happens; the callback returning
/// `false` stops the run.
pub struct Live<F> {
    callback: F,
    decimation: Decimation,
    recording: bool,
    x_at_t: Vec<f64>,
}

impl<F: FnMut(&Sample<'_>) -> bool> Live<F> {
    /// Streams a run of `n` inputs to `callback`.
    pub fn new(n: usize, record_every: usize, callback: F) -> Self {
        Self {
            callback,
            decimation: Decimation::new(record_every),
            recording: false,
            x_at_t: vec![0.0; n],
        }
    }
}

impl<F: FnMut(&Sample<'_>) -> bool> Observer for Live<F> {
    #[inline(always)]
    fn measured(&mut self, m: &Measurement<'_>) {
        self.recording = self.decimation.tick();
        if self.recording {
            self.x_at_t.copy_from_slice(m.x);
        }
    }

    #[inline(always)]
    fn stepped(&mut self, s: &Stepped<'_>) -> Flow {
        if !self.recording {
            return Flow::Continue(());
        }
        let go = (self.callback)(&Sample {
            t: s.t,
            y: s.y,
            reference: s.step.reference,
            e: s.step.e,
            x: &self.x_at_t,
            u: s.u,
            signal: s.step.signal,
            direction: s.step.direction as u32 + 1,
        });
        if go {
            Flow::Continue(())
        } else {
            Flow::Break(StopReason::Cancelled)
        }
    }
}

/// Stops the run, as [`StopReason::Cancelled`], once a flag shared with another thread is
/// raised: checked after every step (a relaxed load), so a run stops within one step of being
/// asked to, however rarely it records. Without a flag it does nothing.
pub struct Cancel<'a> {
    flag: Option<&'a AtomicBool>,
}

impl<'a> Cancel<'a> {
    /// Watches `flag`, if any.
    #[must_use]
    pub fn new(flag: Option<&'a AtomicBool>) -> Self {
        Self { flag }
    }
}

impl Observer for Cancel<'_> {
    #[inline(always)]
    fn stepped(&mut self, _s: &Stepped<'_>) -> Flow {
        match self.flag {
            Some(flag) if flag.load(Ordering::Relaxed) => Flow::Break(StopReason::Cancelled),
            _ => Flow::Continue(()),
        }
    }
}

/// How a plant with a known, possibly moving optimum was tracked: the re-acquisition after
/// each schedule change and the loss of objective.
pub struct Tracker<'a> {
    change_times: &'a [f64],
    sense: f64,
    tolerance2: f64,
    y_tolerance: Option<f64>,
    tail_start: u64,
    known: bool,
    reacquire: Vec<Option<f64>>,
    loss: f64,
    loss_tail: f64,
    tail_count: u64,
}

impl<'a> Tracker<'a> {
    /// Tracks the optimum moving at `change_times`, for a controller of goal sense `sense`
    /// (`+1` maximizing): at the optimum means `|y - y*| < y_tolerance`, or without it
    /// `||p - p*|| < tolerance`.
    #[must_use]
    pub fn new(
        change_times: &'a [f64],
        sense: f64,
        tolerance: f64,
        y_tolerance: Option<f64>,
        tail_start: u64,
    ) -> Self {
        Self {
            change_times,
            sense,
            tolerance2: tolerance * tolerance,
            y_tolerance,
            tail_start,
            known: false,
            reacquire: vec![None; change_times.len()],
            loss: 0.0,
            loss_tail: 0.0,
            tail_count: 0,
        }
    }

    /// The report for a run of `steps` steps whose reach tolerance is `tolerance`; `None` when
    /// the plant's optimum was not known at the start.
    #[must_use]
    pub fn report(self, steps: u64, tolerance: f64) -> Option<Tracking> {
        self.known.then(|| Tracking {
            change_times: self.change_times.to_vec(),
            reacquire_times: self.reacquire,
            criterion: match self.y_tolerance {
                Some(yt) => format!("|y - y*| < {yt}"),
                None => format!("||p - p*|| < {tolerance}"),
            },
            mean_loss: if steps > 0 {
                self.loss / steps as f64
            } else {
                0.0
            },
            tail_mean_loss: if self.tail_count > 0 {
                self.loss_tail / self.tail_count as f64
            } else {
                0.0
            },
        })
    }
}

impl Observer for Tracker<'_> {
    #[inline(always)]
    fn measured(&mut self, m: &Measurement<'_>) {
        let Some((opt, ys)) = m.optimum else {
            return;
        };
        if m.k == 0 {
            self.known = true;
        }
        let at = match self.y_tolerance {
            Some(yt) => (m.y_true - ys).abs() < yt,
            None => dist2(m.position, opt) < self.tolerance2 && m.y_true.is_finite(),
        };
        if at && m.changes > 0 {
            let j = m.changes - 1;
            if self.reacquire[j].is_none() {
                self.reacquire[j] = Some(m.t - self.change_times[j]);
            }
        }
        let l = self.sense * (ys - m.y_true);
        self.loss += l;
        if m.k >= self.tail_start {
            self.loss_tail += l;
            self.tail_count += 1;
        }
    }
}
