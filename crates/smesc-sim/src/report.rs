//! What a run reports: the decimated [`Trace`] and the [`Summary`] (the content of
//! `summary.json`), and the trace's CSV form.

use serde::Serialize;

use crate::engine::StopReason;
use crate::methods::{Method, Signal};

/// The state at the end of a run, after the last step: the trace's final CSV row.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EndState {
    /// Time (s).
    pub t: f64,
    /// Noise-free objective.
    pub y: f64,
    /// Inputs.
    pub x: Vec<f64>,
    /// The plant's position (empty for a static map).
    pub position: Vec<f64>,
}

/// The recorded samples of a run, one column per signal (every `record_every`-th step), and the
/// state at the end.
#[derive(Clone, Debug, Default)]
pub struct Trace {
    /// The controller's own signal column.
    pub signal_kind: Signal,
    /// Time (s).
    pub t: Vec<f64>,
    /// The measurement the controller used (with noise, if any).
    pub y: Vec<f64>,
    /// The noise-free map value, recorded only when the scenario has noise.
    pub y_true: Option<Vec<f64>>,
    /// Reference.
    pub reference: Vec<f64>,
    /// Tracking error `y - reference`.
    pub e: Vec<f64>,
    /// Inputs, one column per input.
    pub x: Vec<Vec<f64>>,
    /// Rates, one column per input.
    pub u: Vec<Vec<f64>>,
    /// The monitoring function or the sliding variable.
    pub signal: Vec<f64>,
    /// Active search direction (1-based, as in the thesis figures).
    pub direction: Vec<u32>,
    /// Letter of the position columns: `z` for an LTI plant, `p` for a benchmark plant's
    /// operating point (voltage, tip-speed ratio and pitch, slip, dilution rate).
    pub position_name: &'static str,
    /// The plant's position, one column per component; empty for a static map (whose position
    /// is `x`).
    pub position: Vec<Vec<f64>>,
    /// The state at the end of the run; written as the CSV's last row, whose reference, error,
    /// rates and signal are NaN and direction 0.
    pub end: Option<EndState>,
}

impl Trace {
    /// An empty trace of `n` inputs.
    pub(crate) fn new(n: usize, signal_kind: Signal, noisy: bool) -> Self {
        Self {
            signal_kind,
            y_true: noisy.then(Vec::new),
            x: vec![Vec::new(); n],
            u: vec![Vec::new(); n],
            position_name: "p",
            ..Self::default()
        }
    }

    /// Name of the signal column: `phi`, `sigma` or `grad_norm`.
    #[must_use]
    pub fn signal_name(&self) -> &'static str {
        self.signal_kind.name()
    }

    /// Number of recorded samples (not counting the end state).
    #[must_use]
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Whether no sample was recorded.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Rows of the CSV form after its header: the samples and the end state.
    #[must_use]
    pub fn csv_rows(&self) -> usize {
        self.len() + usize::from(self.end.is_some())
    }

    /// Writes the trace as CSV with a header row: `t, y, [y_true,] r, e, x1..xn, u1..un,
    /// signal, direction[, z1..zp | p1..pk]` (the position columns of a dynamic plant), one row
    /// per sample and the end state last.
    pub fn write_csv(&self, w: &mut impl std::io::Write) -> std::io::Result<()> {
        let n = self.x.len();
        let position =
            (!self.position.is_empty()).then_some((self.position_name, self.position.len()));
        w.write_all(
            TraceCsv::header(n, self.signal_kind, self.y_true.is_some(), position).as_bytes(),
        )?;
        let mut csv = TraceCsv::new(n, self.y_true.is_some(), self.position.len());
        let mut x = vec![0.0; n];
        let mut u = vec![0.0; n];
        let mut p = vec![0.0; self.position.len()];
        for k in 0..self.len() {
            for (v, col) in x.iter_mut().zip(&self.x) {
                *v = col[k];
            }
            for (v, col) in u.iter_mut().zip(&self.u) {
                *v = col[k];
            }
            for (v, col) in p.iter_mut().zip(&self.position) {
                *v = col[k];
            }
            let row = TraceRow {
                t: self.t[k],
                y: self.y[k],
                y_true: self.y_true.as_ref().map(|yt| yt[k]),
                reference: self.reference[k],
                e: self.e[k],
                x: &x,
                u: &u,
                signal: self.signal[k],
                direction: self.direction[k],
                position: &p,
            };
            w.write_all(csv.row(&row).as_bytes())?;
        }
        if let Some(end) = &self.end {
            w.write_all(csv.end_row(end).as_bytes())?;
        }
        Ok(())
    }
}

impl Trace {
    /// The largest distance from `optimum` of the recorded position (the inputs `x` for a
    /// static map) over the samples from `from_t` on: the reach of the cycle a run ends in.
    /// `None` without a sample there.
    #[must_use]
    pub fn largest_distance(&self, optimum: &[f64], from_t: f64) -> Option<f64> {
        let columns = if self.position.is_empty() {
            &self.x
        } else {
            &self.position
        };
        let start = self.t.iter().position(|&t| t >= from_t)?;
        (start..self.t.len())
            .map(|k| {
                columns
                    .iter()
                    .zip(optimum)
                    .map(|(col, o)| (col[k] - o).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .reduce(f64::max)
    }

    /// The columns of this trace.
    #[must_use]
    pub fn layout(&self) -> TraceLayout {
        TraceLayout {
            n: self.x.len(),
            signal: self.signal_kind,
            noisy: self.y_true.is_some(),
            position: (!self.position.is_empty())
                .then_some((self.position_name, self.position.len())),
        }
    }

    /// Hands the recorded trace to `sink` row by row, as a run streaming to it would have
    /// (the end state last, when there is one).
    ///
    /// # Errors
    /// The sink's I/O error.
    pub fn write_to(&self, sink: &mut dyn TraceSink) -> std::io::Result<()> {
        sink.begin(&self.layout())?;
        let n = self.x.len();
        let (mut x, mut u) = (vec![0.0; n], vec![0.0; n]);
        let mut p = vec![0.0; self.position.len()];
        for k in 0..self.len() {
            for (v, col) in x.iter_mut().zip(&self.x) {
                *v = col[k];
            }
            for (v, col) in u.iter_mut().zip(&self.u) {
                *v = col[k];
            }
            for (v, col) in p.iter_mut().zip(&self.position) {
                *v = col[k];
            }
            sink.row(&TraceRow {
                t: self.t[k],
                y: self.y[k],
                y_true: self.y_true.as_ref().map(|yt| yt[k]),
                reference: self.reference[k],
                e: self.e[k],
                x: &x,
                u: &u,
                signal: self.signal[k],
                direction: self.direction[k],
                position: &p,
            })?;
        }
        match &self.end {
            Some(end) => sink.finish(end),
            // A trace without an end state still has to be closed: its last row is the last sample.
            None => Err(std::io::Error::other("the trace has no end state")),
        }
    }
}

/// One row of a trace, as [`Trace::write_csv`] lays it out.
#[derive(Clone, Copy, Debug)]
pub struct TraceRow<'a> {
    /// Time (s).
    pub t: f64,
    /// The measurement the controller used.
    pub y: f64,
    /// The noise-free output (written only by a trace of a noisy run).
    pub y_true: Option<f64>,
    /// Reference.
    pub reference: f64,
    /// Tracking error.
    pub e: f64,
    /// Inputs at `t`.
    pub x: &'a [f64],
    /// Rates applied from `t`.
    pub u: &'a [f64],
    /// The controller's own signal.
    pub signal: f64,
    /// Active direction, 1-based.
    pub direction: u32,
    /// The plant's position (empty for a static map).
    pub position: &'a [f64],
}

/// Formats the rows of a trace's CSV one at a time, in the layout of [`Trace::write_csv`], for
/// a trace written as it is recorded (a real-plant loop appends every row as it happens).
#[derive(Debug)]
pub struct TraceCsv {
    n: usize,
    noisy: bool,
    position: usize,
    line: String,
}

impl TraceCsv {
    /// The header line (with its newline) of a trace of `n` inputs whose signal column is
    /// `signal`, with a `y_true` column when `noisy`, and the position columns of a dynamic
    /// plant (their letter and number).
    #[must_use]
    pub fn header(
        n: usize,
        signal: Signal,
        noisy: bool,
        position: Option<(&str, usize)>,
    ) -> String {
        let layout = TraceLayout {
            n,
            signal,
            noisy,
            position: None,
        };
        let mut columns = layout.columns();
        if let Some((name, dim)) = position {
            columns.extend((1..=dim).map(|i| format!("{name}{i}")));
        }
        crate::csvline::header(columns)
    }

    /// Rows of `n` inputs, with a `y_true` column when `noisy` and `position` position columns.
    #[must_use]
    pub fn new(n: usize, noisy: bool, position: usize) -> Self {
        Self {
            n,
            noisy,
            position,
            line: String::with_capacity(64 + 48 * n),
        }
    }

    /// One sample's line, with its newline.
    pub fn row(&mut self, r: &TraceRow<'_>) -> &str {
        use std::fmt::Write as _;
        let line = &mut self.line;
        line.clear();
        push(line, r.t);
        push(line, r.y);
        if self.noisy {
            push(line, r.y_true.unwrap_or(f64::NAN));
        }
        push(line, r.reference);
        push(line, r.e);
        for &v in r.x.iter().take(self.n) {
            push(line, v);
        }
        for &v in r.u.iter().take(self.n) {
            push(line, v);
        }
        push(line, r.signal);
        let _ = write!(line, ",{}", r.direction);
        for &p in r.position.iter().take(self.position) {
            push(line, p);
        }
        line.push('\n');
        // The first value's leading comma.
        &self.line[1..]
    }

    /// The end state's line, with its newline: reference, error, rates and signal NaN,
    /// direction 0.
    pub fn end_row(&mut self, end: &EndState) -> &str {
        let line = &mut self.line;
        line.clear();
        push(line, end.t);
        push(line, end.y);
        if self.noisy {
            push(line, end.y);
        }
        push(line, f64::NAN);
        push(line, f64::NAN);
        for &v in end.x.iter().take(self.n) {
            push(line, v);
        }
        for _ in 0..self.n {
            push(line, f64::NAN);
        }
        push(line, f64::NAN);
        line.push_str(",0");
        for &p in end.position.iter().take(self.position) {
            push(line, p);
        }
        line.push('\n');
        &self.line[1..]
    }
}

/// Appends `,v`: the shortest round-trip decimal of a finite value, `NaN`, `inf` or `-inf`.
/// `ryu` is several times faster than the standard formatter, which otherwise dominates a
/// whole `smesc run`.
#[inline]
fn push(line: &mut String, v: f64) {
    line.push(',');
    if v.is_finite() {
        line.push_str(ryu::Buffer::new().format_finite(v));
    } else if v.is_nan() {
        line.push_str("NaN");
    } else if v > 0.0 {
        line.push_str("inf");
    } else {
        line.push_str("-inf");
    }
}

/// The columns of a trace: how many inputs, which signal, whether there is a `y_true` column
/// and the position columns of a dynamic plant.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TraceLayout {
    /// Number of inputs.
    pub n: usize,
    /// The controller's own signal column.
    pub signal: Signal,
    /// Whether the run is noisy (a `y_true` column follows `y`).
    pub noisy: bool,
    /// The letter and number of the position columns (`None` for a static map).
    pub position: Option<(&'static str, usize)>,
}

impl TraceLayout {
    /// The column names, in the order of [`TraceCsv::header`].
    #[must_use]
    pub fn columns(&self) -> Vec<String> {
        let mut c = vec!["t".to_string(), "y".to_string()];
        if self.noisy {
            c.push("y_true".into());
        }
        c.extend(["r".to_string(), "e".to_string()]);
        c.extend((1..=self.n).map(|i| format!("x{i}")));
        c.extend((1..=self.n).map(|i| format!("u{i}")));
        c.extend([self.signal.name().to_string(), "direction".to_string()]);
        if let Some((name, dim)) = self.position {
            c.extend((1..=dim).map(|i| format!("{name}{i}")));
        }
        c
    }

    /// The number of position columns.
    #[must_use]
    pub fn position_dim(&self) -> usize {
        self.position.map_or(0, |(_, d)| d)
    }
}

/// Where a trace goes while the run records it, one row at a time, so that a long run's trace
/// never has to fit in memory: [`CsvSink`] writes the CSV of [`Trace::write_csv`], other sinks
/// other formats with the same columns.
pub trait TraceSink {
    /// Before the first row.
    ///
    /// # Errors
    /// The sink's I/O error.
    fn begin(&mut self, layout: &TraceLayout) -> std::io::Result<()>;

    /// One recorded sample.
    ///
    /// # Errors
    /// The sink's I/O error.
    fn row(&mut self, row: &TraceRow<'_>) -> std::io::Result<()>;

    /// The end state (the last row; reference, error, rates and signal NaN, direction 0), and
    /// everything still buffered written out.
    ///
    /// # Errors
    /// The sink's I/O error.
    fn finish(&mut self, end: &EndState) -> std::io::Result<()>;
}

/// The sink of a trace file that could not be created: it fails at once with that error, and
/// the run goes on without a trace (its summary is still written).
#[derive(Debug)]
pub struct FailedSink(Option<std::io::Error>);

impl FailedSink {
    /// A sink that fails with `error` when the trace begins.
    #[must_use]
    pub fn new(error: std::io::Error) -> Self {
        Self(Some(error))
    }
}

impl TraceSink for FailedSink {
    fn begin(&mut self, _: &TraceLayout) -> std::io::Result<()> {
        Err(self
            .0
            .take()
            .unwrap_or_else(|| std::io::Error::other("the trace file was not created")))
    }
    fn row(&mut self, _: &TraceRow<'_>) -> std::io::Result<()> {
        Ok(())
    }
    fn finish(&mut self, _: &EndState) -> std::io::Result<()> {
        Ok(())
    }
}

/// Writes a trace as CSV while it is recorded, in the layout of [`Trace::write_csv`].
#[derive(Debug)]
pub struct CsvSink<W: std::io::Write> {
    w: W,
    csv: Option<TraceCsv>,
}

impl<W: std::io::Write> CsvSink<W> {
    /// Writes into `w` (buffer it: one `write` per row).
    pub fn new(w: W) -> Self {
        Self { w, csv: None }
    }

    /// The writer, once finished.
    pub fn into_inner(self) -> W {
        self.w
    }
}

impl<W: std::io::Write> TraceSink for CsvSink<W> {
    fn begin(&mut self, layout: &TraceLayout) -> std::io::Result<()> {
        self.w.write_all(
            TraceCsv::header(layout.n, layout.signal, layout.noisy, layout.position).as_bytes(),
        )?;
        self.csv = Some(TraceCsv::new(layout.n, layout.noisy, layout.position_dim()));
        Ok(())
    }

    fn row(&mut self, row: &TraceRow<'_>) -> std::io::Result<()> {
        let csv = self.csv.as_mut().ok_or_else(not_begun)?;
        self.w.write_all(csv.row(row).as_bytes())
    }

    fn finish(&mut self, end: &EndState) -> std::io::Result<()> {
        let csv = self.csv.as_mut().ok_or_else(not_begun)?;
        self.w.write_all(csv.end_row(end).as_bytes())?;
        self.w.flush()
    }
}

fn not_begun() -> std::io::Error {
    std::io::Error::other("a trace row was written before the trace began")
}

/// A warning that the sampled periodic switching law jumped over whole sliding bands.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Discretization {
    /// Steps at which `|sigma(k) - sigma(k-1)| >= eps`.
    pub band_skips: u64,
    /// Time of the first such step (s).
    pub first_t: f64,
    /// The largest jump seen.
    pub max_jump: f64,
    /// The band width `eps`.
    pub epsilon: f64,
    /// The largest `rho * |dh/dx_i| * dt` found at those steps (from a finite difference of the
    /// map, which the controller itself never sees).
    pub rho_grad_dt: f64,
    /// A step small enough that `rho * |dh/dx_i| * dt` stays below `eps / 2` at those points.
    pub suggested_dt: f64,
    /// The warning in words.
    pub message: String,
}

/// Residual oscillation over the tail of the run.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Residual {
    /// Start of the measured window (s).
    pub from_t: f64,
    /// Peak-to-peak of `y`; NaN (`null` in `summary.json`) when the window holds no finite
    /// measurement.
    pub y_ptp: f64,
    /// Peak-to-peak of each input; NaN (`null`) when the window holds no sample.
    pub x_ptp: Vec<f64>,
}

/// A run whose measurement was not finite at more than this fraction of its steps has no
/// result: [`Summary::mostly_non_finite`] (`smesc run` then exits with code 3, the page warns).
pub const MOSTLY_NON_FINITE: f64 = 0.5;

/// The fraction of `steps` whose measurement was finite, `non_finite` of them not; `None` for
/// a run of no step.
#[must_use]
pub fn finite_fraction(steps: u64, non_finite: u64) -> Option<f64> {
    (steps > 0).then(|| 1.0 - non_finite.min(steps) as f64 / steps as f64)
}

/// The warnings about a run's measurements, in words: most of them not finite (over
/// [`MOSTLY_NON_FINITE`] of the steps), a residual undefined for want of a finite measurement.
#[must_use]
pub fn measurement_warnings(steps: u64, non_finite: u64, residual: &Residual) -> Vec<String> {
    let mut warnings = Vec::new();
    if finite_fraction(steps, non_finite).is_some_and(|f| 1.0 - f > MOSTLY_NON_FINITE) {
        warnings.push(format!(
            "the measurement was not finite at {non_finite} of {steps} steps ({:.0}%): the \
             controller held its input at each, so the run says nothing about the optimum; \
             check that the objective is defined at x0 and around it",
            100.0 * non_finite as f64 / steps as f64
        ));
    }
    // Inputs sampled in the window, but no finite output: a run stopped before the window
    // began has no residual either, and nothing to warn about.
    if residual.y_ptp.is_nan() && residual.x_ptp.iter().all(|v| !v.is_nan()) {
        warnings.push(format!(
            "the residual oscillation of y is undefined: no finite measurement from t = {} s \
             to the end",
            crate::numfmt::fmt_num(residual.from_t)
        ));
    }
    warnings
}

/// How a plant with a known (possibly moving) optimum was tracked.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Tracking {
    /// Times at which the plant's schedule changed the optimum (s).
    pub change_times: Vec<f64>,
    /// For each change, the delay until the run was at the optimum again (before the next
    /// change or the end); `null` if it was not.
    pub reacquire_times: Vec<Option<f64>>,
    /// What "at the optimum" means: `|y - y*| < y_tolerance` or `||p - p*|| < tolerance`.
    pub criterion: String,
    /// Mean loss of objective over the run, `y*(t) - y(t)` (`y(t) - y*(t)` when minimizing).
    pub mean_loss: f64,
    /// The same over the final `tail_fraction` of the run.
    pub tail_mean_loss: f64,
}

/// What a run reports: the content of `summary.json`.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub name: String,
    /// Controller method, written as its name.
    pub method: Method,
    /// Number of inputs.
    pub n: usize,
    /// Steps simulated.
    pub steps: u64,
    /// Simulated time (s).
    pub t_end: f64,
    /// Fixed step (s).
    pub dt: f64,
    /// Inputs at the end.
    pub x_final: Vec<f64>,
    /// Noise-free objective at the end.
    pub y_final: f64,
    /// The optimum, when the scenario gives it.
    pub optimum: Option<Vec<f64>>,
    /// `h(x*)`, when the optimum is given.
    pub y_optimum: Option<f64>,
    /// `||x_final - x*||`.
    pub error_final: Option<f64>,
    /// `|y_final - y*|`.
    pub y_error_final: Option<f64>,
    /// First time after which `||x - x*||` stays below `tolerance` to the end; `null` if it
    /// does not end below it.
    pub reach_time: Option<f64>,
    /// First time `||x - x*||` came below `tolerance` (it may leave again); `null` if never.
    pub first_reach_time: Option<f64>,
    /// The reach tolerance.
    pub tolerance: f64,
    /// Residual oscillation over the final `tail_fraction` of the run.
    pub residual: Residual,
    /// Control effort: the integral of `sum_i |u_i|` over the run.
    pub control_effort: f64,
    /// Number of sign switchings (`U` flips for the monitoring method, changes of
    /// `sgn(sin(pi sigma / eps))` for the switching laws).
    pub switches: u64,
    /// Steps whose measurement was NaN or infinite (input held).
    pub non_finite_measurements: u64,
    /// The fraction of the steps whose measurement was finite; `null` for a run of no step.
    pub measurements_finite: Option<f64>,
    /// What makes the result doubtful, in words ([`measurement_warnings`]): measurements mostly
    /// not finite, a residual undefined. Empty for a sound run.
    pub warnings: Vec<String>,
    /// Set when the periodic switching law skipped sliding bands.
    pub discretization: Option<Discretization>,
    /// Rows in the trace file after its header (the samples and the end state).
    pub trace_rows: usize,
    /// Trace decimation.
    pub record_every: usize,
    /// Whether `record_every` was chosen automatically (the scenario does not give it): the
    /// default 10, raised for a long run so that the trace stays within 100,000 rows.
    pub record_every_auto: bool,
    /// Whether an observer stopped the run before `t_end` (`steps` and `t_end` then say where).
    pub cancelled: bool,
    /// Why the run ended: `end` (it reached `t_end`), `cancelled`, `diverged` (an input or the
    /// output left the `[divergence]` bound).
    pub stop_reason: StopReason,
    /// Wall-clock time of the loop (s).
    pub wall_time_s: f64,
    /// Simulated steps per wall-clock second.
    pub steps_per_second: f64,
    /// The plant kind: `static`, `lti`, `pv`, `pv-string`, `wind`, `abs`, `chemostat`. For a
    /// dynamic plant `optimum`, `error_final`, `reach_time` and `first_reach_time` refer to its
    /// position (`z` for LTI, see `z_final`) and its known optimum at the end, `x_final` is the
    /// controller's input.
    pub plant: String,
    /// A dynamic plant's position at the end (`z = C x` for an LTI plant).
    pub z_final: Option<Vec<f64>>,
    /// LTI plants: `y` at the end of the same run with `u = 0` (the input held at `x0`), so a
    /// result can be judged against what the plant does by itself.
    pub open_loop_y_final: Option<f64>,
    /// Plants with a known optimum: re-acquisition after schedule changes and the mean loss.
    pub tracking: Option<Tracking>,
}

impl Summary {
    /// Whether the measurement was not finite at more than [`MOSTLY_NON_FINITE`] of the steps:
    /// the run has no result to speak of.
    #[must_use]
    pub fn mostly_non_finite(&self) -> bool {
        self.measurements_finite
            .is_some_and(|f| 1.0 - f > MOSTLY_NON_FINITE)
    }

    /// The final input in words, as every printed summary gives it: `x_final = [..]`, and with a
    /// known optimum `   x* = [..]   ||x - x*|| = ..` after it ([`crate::numfmt::fmt_num`]).
    #[must_use]
    pub fn x_final_text(&self) -> String {
        use crate::numfmt::{fmt_num, fmt_vec};
        match (&self.optimum, self.error_final) {
            (Some(opt), Some(err)) => format!(
                "x_final = {}   x* = {}   ||x - x*|| = {}",
                fmt_vec(&self.x_final),
                fmt_vec(opt),
                fmt_num(err)
            ),
            _ => format!("x_final = {}", fmt_vec(&self.x_final)),
        }
    }
}

/// A finished run: the trace and the summary.
#[derive(Clone, Debug)]
pub struct RunOutput {
    /// The decimated trace.
    pub trace: Trace,
    /// The summary.
    pub summary: Summary,
    /// Where the run diverged, when it stopped for that (`stop_reason = "diverged"`).
    pub divergence: Option<Diverged>,
}

/// Where a run left its divergence bound.
#[derive(Clone, Debug, PartialEq)]
pub struct Diverged {
    /// The step at which it was found (0-based).
    pub step: u64,
    /// Its time (s).
    pub t: f64,
    /// What left the bound: `x1`..`xn` (an input after the step) or `y` (the noise-free
    /// output measured before it).
    pub what: String,
    /// Its value there (NaN or infinite for the non-finite test).
    pub value: f64,
    /// The bound on its magnitude (infinite when only non-finite values count).
    pub bound: f64,
}

impl std::fmt::Display for Diverged {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.value.is_finite() {
            write!(
                f,
                "{} = {:e} left the bound |{}| <= {:e} at t = {} s (step {})",
                self.what, self.value, self.what, self.bound, self.t, self.step
            )
        } else {
            write!(
                f,
                "{} became {} at t = {} s (step {})",
                self.what, self.value, self.t, self.step
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_trace_header_names_every_column_in_order() {
        assert_eq!(
            TraceCsv::header(2, Signal::Sigma, true, Some(("z", 3))),
            "t,y,y_true,r,e,x1,x2,u1,u2,sigma,direction,z1,z2,z3\n"
        );
        assert_eq!(
            TraceCsv::header(1, Signal::Phi, false, None),
            "t,y,r,e,x1,u1,phi,direction\n"
        );
    }
}
