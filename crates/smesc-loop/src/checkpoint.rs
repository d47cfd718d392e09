//! The checkpoint of a loop (`checkpoint.json`): the controller's core snapshot, its input, the
//! observers' running state and how far the trace and the fault log had been written, so that
//! `--resume` continues the run exactly where the checkpoint was taken.
//!
//! It is written atomically: to a temporary file in the same folder, synced, then renamed over
//! the old one (and the folder synced), so a reader finds the previous checkpoint or the new
//! one, whole, whenever the process dies.

use std::collections::BTreeMap;
use std::fs::{self, File};
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use smesc_sim::Method;

use crate::error::LoopError;

/// The checkpoint's file name in the output folder.
pub const CHECKPOINT_FILE: &str = "checkpoint.json";
/// What a checkpoint's `format` field says.
pub const CHECKPOINT_FORMAT: &str = "smesc-loop checkpoint";
/// The version of the layout below; a change of meaning increments it.
pub const CHECKPOINT_VERSION: u32 = 1;

/// How far a file of the output folder had been written at a checkpoint.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct FileMark {
    /// Bytes of the file (header included), rows of a finished run's end state excluded.
    pub bytes: u64,
    /// Data rows (after the header) in those bytes.
    pub rows: u64,
    /// Bytes of the end-state row written after them when the run stopped (0 for a periodic
    /// checkpoint): a resumed run drops it, since the run goes on from there.
    pub end_row_bytes: u64,
}

/// The best measurement so far.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Best {
    /// The best `y` (highest when maximizing, lowest when minimizing).
    pub y: f64,
    /// The input it was measured at.
    pub x: Vec<f64>,
    /// When (s of the run's time).
    pub t: f64,
}

/// The loop's own running state: what the summary reports beyond the simulator's metrics, and
/// what the stop criteria remember.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LoopState {
    /// The plant's inputs when the run first started (`on_stop = "initial"`).
    pub initial: Vec<f64>,
    /// The best measurement.
    pub best: Option<Best>,
    /// Stall detection: the best `y` when it last improved by more than the tolerance, and
    /// the step it did.
    pub stall_anchor: Option<(f64, u64)>,
    /// Samples that failed since the last good one.
    pub faults_in_a_row: u64,
    /// The longest run of failed samples.
    pub longest_fault_run: u64,
    /// Failed samples by kind (`timeout`, `non-finite`, ...).
    pub faults: BTreeMap<String, u64>,
    /// Samples asked of the plant (the final measurement included).
    pub samples: u64,
    /// Samples answered with a usable measurement.
    pub answered: u64,
    /// Answers the plant called degraded (used).
    pub degraded: u64,
    /// Samples whose inputs the link clamped into the plant's bounds.
    pub clamped: u64,
    /// Late answers to failed samples, discarded.
    pub stale_discarded: u64,
    /// Real time: ticks whose previous work overran the period.
    pub late: u64,
    /// Real time: grid points skipped after late ticks.
    pub skipped: u64,
    /// Real time: the largest overrun (s).
    pub max_overrun_s: f64,
    /// Real time: the sum of the overruns (s).
    pub total_overrun_s: f64,
    /// The largest round trip of an answered sample (s).
    pub max_round_trip_s: f64,
    /// The sum of the answered samples' round trips (s).
    pub total_round_trip_s: f64,
    /// The last usable measurement.
    pub last_y: Option<f64>,
    /// Sessions with a plant this run has had (1, plus one per resume).
    pub sessions: u64,
    /// Wall-clock time of the loops so far (s).
    pub wall_time_s: f64,
    /// Stray lines skipped while measurements were awaited.
    #[serde(default)]
    pub stray_lines: u64,
    /// Samples sent on the ramps in at the starts of sessions.
    #[serde(default)]
    pub ramp_samples: u64,
    /// Samples taken with the inputs held or sent to the best input by an operator.
    #[serde(default)]
    pub paused_samples: u64,
}

/// Everything a resumed run needs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// [`CHECKPOINT_FORMAT`].
    pub format: String,
    /// [`CHECKPOINT_VERSION`].
    pub version: u32,
    /// The scenario's name.
    pub scenario: String,
    /// The controller method.
    pub method: Method,
    /// Number of inputs.
    pub n: usize,
    /// The sample period (s).
    pub dt: f64,
    /// Steps taken: the resumed run's first step.
    pub next_step: u64,
    /// The run's time at the checkpoint, `next_step * dt` (s).
    pub t: f64,
    /// The controller's input after its last step: the resumed run's first sample.
    pub theta: Vec<f64>,
    /// The controller's core snapshot ([`smesc_core::Controller::save_state`]).
    pub controller: Vec<u64>,
    /// The simulator's metrics ([`smesc_sim::observe::Metrics::save_state`]).
    pub metrics: Vec<u64>,
    /// The simulator's fault counts ([`smesc_sim::observe::Faults::save_state`]).
    pub faults: Vec<u64>,
    /// The loop's own state.
    pub state: LoopState,
    /// `trace.csv` at the checkpoint.
    pub trace: FileMark,
    /// `faults.csv` at the checkpoint.
    pub fault_log: FileMark,
    /// Why the run stopped, for a checkpoint written at a stop (`None`: periodic).
    pub stop_reason: Option<String>,
}

impl Checkpoint {
    /// Reads the checkpoint of the folder `dir`.
    ///
    /// # Errors
    /// [`LoopError::Checkpoint`] when it is missing, not JSON of this layout, or of another
    /// format or version.
    pub fn read(dir: &Path) -> Result<Self, LoopError> {
        let path = dir.join(CHECKPOINT_FILE);
        let text = fs::read_to_string(&path).map_err(|e| {
            LoopError::checkpoint(&path, format!("cannot read the checkpoint: {e}"))
        })?;
        let c: Checkpoint = serde_json::from_str(&text)
            .map_err(|e| LoopError::checkpoint(&path, format!("not a loop checkpoint: {e}")))?;
        if c.format != CHECKPOINT_FORMAT || c.version != CHECKPOINT_VERSION {
            return Err(LoopError::checkpoint(
                &path,
                format!(
                    "format `{}` version {}, this build reads `{CHECKPOINT_FORMAT}` version \
                     {CHECKPOINT_VERSION}",
                    c.format, c.version
                ),
            ));
        }
        Ok(c)
    }

    /// Writes the checkpoint into `dir` atomically.
    ///
    /// # Errors
    /// [`LoopError::Io`] naming the file; the previous checkpoint is then still whole.
    pub fn write(&self, dir: &Path) -> Result<PathBuf, LoopError> {
        let text = serde_json::to_string_pretty(self)
            .map_err(|e| LoopError::io(dir.join(CHECKPOINT_FILE), std::io::Error::other(e)))?;
        write_atomic(dir, CHECKPOINT_FILE, text.as_bytes())
    }
}

/// Writes `bytes` to `dir/name` atomically: a temporary file, synced, renamed over the old
/// one, then the folder synced so that the rename itself is durable.
///
/// # Errors
/// [`LoopError::Io`] naming the file.
pub fn write_atomic(dir: &Path, name: &str, bytes: &[u8]) -> Result<PathBuf, LoopError> {
    let path = dir.join(name);
    let tmp = dir.join(format!(".{name}.tmp"));
    let io = |e| LoopError::io(&path, e);
    {
        let mut f = File::create(&tmp).map_err(io)?;
        f.write_all(bytes).map_err(io)?;
        f.sync_all().map_err(io)?;
    }
    fs::rename(&tmp, &path).map_err(io)?;
    // Not every platform can open a folder to sync it; the rename is atomic without it.
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn sample(theta: Vec<f64>, y: f64) -> Checkpoint {
        Checkpoint {
            format: CHECKPOINT_FORMAT.into(),
            version: CHECKPOINT_VERSION,
            scenario: "s".into(),
            method: Method::Monitoring,
            n: theta.len(),
            dt: 1e-4,
            next_step: 7,
            t: 7e-4,
            theta: theta.clone(),
            controller: vec![u64::MAX, 0, 1 << 63],
            metrics: vec![f64::INFINITY.to_bits(), f64::NAN.to_bits()],
            faults: vec![0; 6],
            state: LoopState {
                best: Some(Best {
                    y,
                    x: theta,
                    t: 1e-4,
                }),
                ..LoopState::default()
            },
            trace: FileMark::default(),
            fault_log: FileMark::default(),
            stop_reason: None,
        }
    }

    proptest! {
        // The checkpoint's numbers must come back as the same doubles, bit for bit: a resumed
        // run continues from them.
        #[test]
        fn numbers_round_trip_bit_for_bit(
            bits in proptest::collection::vec(any::<u64>(), 1..6),
            y in any::<f64>().prop_filter("finite", |v| v.is_finite()),
        ) {
            let theta: Vec<f64> = bits
                .iter()
                .map(|&b| f64::from_bits(b))
                .map(|v| if v.is_finite() { v } else { -0.0 })
                .collect();
            let c = sample(theta.clone(), y);
            let back: Checkpoint =
                serde_json::from_str(&serde_json::to_string_pretty(&c).unwrap()).unwrap();
            let same = |a: &[f64], b: &[f64]| {
                a.iter().zip(b).all(|(p, q)| p.to_bits() == q.to_bits())
            };
            prop_assert!(same(&back.theta, &theta));
            prop_assert_eq!(back.state.best.as_ref().unwrap().y.to_bits(), y.to_bits());
            prop_assert_eq!(&back.controller, &c.controller);
            prop_assert_eq!(&back.metrics, &c.metrics);
        }
    }

    #[test]
    fn the_method_is_written_as_its_name_and_an_unknown_one_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let mut c = sample(vec![0.5], 1.0);
        c.method = Method::PeriodicSwitching;
        c.write(dir.path()).unwrap();
        let path = dir.path().join(CHECKPOINT_FILE);
        let text = fs::read_to_string(&path).unwrap();
        assert!(
            text.contains("\"method\": \"periodic-switching\""),
            "{text}"
        );
        assert_eq!(Checkpoint::read(dir.path()).unwrap().method, c.method);
        fs::write(&path, text.replace("periodic-switching", "sliding")).unwrap();
        let e = Checkpoint::read(dir.path()).unwrap_err().to_string();
        assert!(
            e.contains("not a loop checkpoint: unknown method \"sliding\"")
                && e.contains("\"monitoring\", \"periodic-switching\""),
            "{e}"
        );
    }

    #[test]
    fn written_atomically_and_read_back() {
        let dir = tempfile::tempdir().unwrap();
        let c = sample(vec![-1.5, 0.25], -3.0);
        c.write(dir.path()).unwrap();
        assert_eq!(Checkpoint::read(dir.path()).unwrap(), c);
        // No temporary file is left behind.
        let names: Vec<_> = fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        assert_eq!(names, [CHECKPOINT_FILE]);
        // Another format is refused with what it is.
        let mut other = c.clone();
        other.version = 99;
        other.write(dir.path()).unwrap();
        let e = Checkpoint::read(dir.path()).unwrap_err().to_string();
        assert!(e.contains("version 99"), "{e}");
        fs::write(dir.path().join(CHECKPOINT_FILE), "{\"format\": 1").unwrap();
        let e = Checkpoint::read(dir.path()).unwrap_err().to_string();
        assert!(e.contains("not a loop checkpoint"), "{e}");
    }
}
