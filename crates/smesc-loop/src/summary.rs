//! What a loop reports in `summary.json`: every field of a simulation's summary (the same
//! names and meanings, so a run on the plant reads like `smesc run`'s), and a `loop` object with
//! what only a real plant has: the samples, the faults by kind, late ticks, how the stop went.

use std::collections::BTreeMap;
use std::fmt;

use serde::Serialize;
use smesc_sim::numfmt::{fmt_num, fmt_vec};
use smesc_sim::{StopReason, Summary};

/// `summary.json` of a loop.
#[derive(Clone, Debug, Serialize)]
pub struct LoopSummary {
    /// The simulator's fields. `plant` is `"link"`; `steps` and `t_end` count from the start
    /// of the run across resumes; `y_final` is the measurement at the final input when the
    /// loop took one (`loop.final_measured`), else `null`; `cancelled` is true whenever the
    /// run stopped before `t_end`.
    #[serde(flatten)]
    pub run: Summary,
    /// The real plant's side.
    #[serde(rename = "loop")]
    pub details: LoopDetails,
}

/// The effective bounds the controller kept the inputs in.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BoundsReport {
    /// Lower bound of each input (the scenario's and the plant's, whichever is higher; `null`
    /// for none).
    pub lower: Vec<Option<f64>>,
    /// Upper bound of each input (`null` for none).
    pub upper: Vec<Option<f64>>,
    /// The rate limit of each input (`null` for none); absent when there is none at all.
    pub max_rate: Option<Vec<Option<f64>>>,
}

/// The loop's own report.
#[derive(Clone, Debug, Serialize)]
pub struct LoopDetails {
    /// `realtime` or `lockstep`.
    pub pacing: String,
    /// The sample period (s): the controller's `dt`.
    pub sample_period_s: f64,
    /// Where the plant is (its command line or `tcp://HOST:PORT`).
    pub endpoint: String,
    /// The plant's name, if it gave one.
    pub plant_name: Option<String>,
    /// The input names.
    pub inputs: Vec<String>,
    /// The plant's inputs when the run first started.
    pub initial_inputs: Vec<f64>,
    /// Samples asked of the plant, the final measurement included.
    pub samples: u64,
    /// Samples answered with a usable measurement.
    pub answered: u64,
    /// Failed samples, by kind (`timeout`, `non-finite`, `malformed`, `sequence`, `exited`,
    /// `disconnected`, ...).
    pub faults: BTreeMap<String, u64>,
    /// All failed samples.
    pub faults_total: u64,
    /// The longest run of failed samples in a row.
    pub longest_fault_run: u64,
    /// Answers the plant marked degraded (used).
    pub degraded: u64,
    /// Samples whose inputs the link had to clamp into the plant's bounds (0 when the
    /// controller keeps them in its bounds, which include the plant's).
    pub clamped: u64,
    /// Late answers to failed samples, discarded.
    pub stale_discarded: u64,
    /// Real time: samples whose tick came late because the previous sample's work overran the
    /// period; every one is also a row of `faults.csv`.
    pub late: u64,
    /// Real time: grid points skipped after late ticks (no sample was taken for them).
    pub skipped: u64,
    /// Real time: the largest overrun (s).
    pub max_overrun_s: f64,
    /// Real time: the sum of the overruns (s).
    pub total_overrun_s: f64,
    /// The mean round trip of an answered sample (s).
    pub mean_round_trip_s: f64,
    /// The longest round trip of an answered sample (s).
    pub max_round_trip_s: f64,
    /// The best measurement and the input it was measured at.
    pub best_y: Option<f64>,
    /// The input of `best_y`.
    pub best_x: Option<Vec<f64>>,
    /// The last usable measurement.
    pub last_y: Option<f64>,
    /// Whether `y_final` was measured at the final input.
    pub final_measured: bool,
    /// The stop reason in words.
    pub stop_detail: String,
    /// `last`, `best` or `initial`.
    pub on_stop: String,
    /// The input the plant was sent in the stop (clamped into the bounds).
    pub stop_inputs: Vec<f64>,
    /// Whether the stop was handed to the transport (false when the plant was already gone).
    pub stop_sent: bool,
    /// Whether the stop was written to the plant without error (it may not have answered).
    pub stop_delivered: bool,
    /// Whether the plant answered the stop with `stopped`.
    pub stop_acknowledged: bool,
    /// How far the stop got, one word: `acknowledged`, `delivered` (written, no `stopped`),
    /// `sent` (handed over, its writing not confirmed), `not-sent`.
    pub stop_status: String,
    /// Why the stop was not acknowledged, when it was not.
    pub stop_error: Option<String>,
    /// Stray lines (not a message, over the line limit, out of place) skipped while a
    /// measurement was awaited; the wait went on for the answer.
    pub stray_lines: u64,
    /// Samples sent to ramp the plant from its inputs to a resumed run's input at the rate
    /// limits, before the run's first sample (not in the trace; 0 for a fresh run).
    pub ramp_samples: u64,
    /// Samples taken while an operator held the inputs or sent them to the best input (0
    /// without one): the controller did not step at them.
    pub paused_samples: u64,
    /// The bounds enforced, if any.
    pub bounds: Option<BoundsReport>,
    /// Sessions with a plant this run has had (1, plus one per resume).
    pub sessions: u64,
    /// The step this session resumed at (`null` for a fresh start).
    pub resumed_at_step: Option<u64>,
    /// Trace rows moved aside on resume (written after the checkpoint resumed from).
    pub rows_moved_aside: u64,
    /// The step of the last checkpoint (the one written at this stop).
    pub checkpoint_step: u64,
}

impl LoopSummary {
    /// The exit status of a command that ran this loop: 0 when a criterion ended the run (end,
    /// samples, target, stall), 3 when the plant failed (faults, plant lost), 130 when
    /// interrupted, 1 when the output could not be written.
    #[must_use]
    pub fn exit_code(&self) -> u8 {
        match self.run.stop_reason {
            StopReason::Faults | StopReason::PlantLost => 3,
            StopReason::Interrupted => 130,
            StopReason::WriteFailed => 1,
            _ => 0,
        }
    }
}

/// The human summary: the run, why it stopped, the final and best inputs, the faults, late
/// samples (real time only) and where the plant was left. Numbers to 6 decimals, inputs to 5.
impl fmt::Display for LoopSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (r, d) = (&self.run, &self.details);
        writeln!(
            f,
            "{}: {} with n = {} on {} ({}), {} samples ({} s at dt = {} s)",
            r.name, r.method, r.n, d.endpoint, d.pacing, r.steps, r.t_end, r.dt
        )?;
        writeln!(f, "  stopped: {} ({})", r.stop_reason.name(), d.stop_detail)?;
        writeln!(f, "  {}", r.x_final_text())?;
        let y = if d.final_measured {
            fmt_num(r.y_final)
        } else {
            format!(
                "not measured (last y = {})",
                d.last_y.map_or("-".into(), fmt_num)
            )
        };
        writeln!(f, "  y_final = {y}")?;
        if let (Some(y), Some(x)) = (d.best_y, &d.best_x) {
            writeln!(f, "  best y = {} at {}", fmt_num(y), fmt_vec(x))?;
        }
        if d.faults_total == 0 {
            writeln!(f, "  faults: none")?;
        } else {
            let kinds: Vec<String> = d.faults.iter().map(|(k, n)| format!("{k} {n}")).collect();
            writeln!(
                f,
                "  faults: {} ({}); longest run {}",
                d.faults_total,
                kinds.join(", "),
                d.longest_fault_run
            )?;
        }
        if d.pacing == "realtime" {
            writeln!(
                f,
                "  late samples: {} (max overrun {:.3} ms), grid points skipped: {}",
                d.late,
                d.max_overrun_s * 1e3,
                d.skipped
            )?;
        }
        let (to, how) = (fmt_vec(&d.stop_inputs), &d.on_stop);
        match (&d.stop_error, d.stop_delivered) {
            (None, _) => writeln!(f, "  plant left at {to} ({how})"),
            (Some(e), true) => writeln!(
                f,
                "  plant sent the stop to {to} ({how}), not acknowledged: {e}"
            ),
            (Some(e), false) => writeln!(f, "  plant NOT told to go to {to} ({how}): {e}"),
        }
    }
}
