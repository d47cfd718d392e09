//! The disk a run's trace may take, checked before the run: a long run at a small
//! `record_every` would otherwise fill the file system it writes to.

use std::path::{Path, PathBuf};

use crate::scenario::{Scenario, TraceEstimate};

/// A trace that would take more than its cap or than the free space where it is written.
#[derive(Debug, thiserror::Error)]
#[error(
    "{file}: record_every = {record_every}: the trace would take about {}{each} ({rows} rows of \
     {columns} values over {steps} steps), more than {}; raise record_every or shorten t_end",
    size_text(*bytes),
    self.limit_text(),
    each = if *traces > 1 { format!(" for {traces} methods") } else { String::new() },
)]
pub struct TraceTooLarge {
    /// The scenario file.
    pub file: String,
    /// Its `record_every`.
    pub record_every: usize,
    /// The estimated bytes of all the traces.
    pub bytes: u64,
    /// Rows and values per row of one trace.
    pub rows: u64,
    /// Values in a row.
    pub columns: usize,
    /// Steps of the run.
    pub steps: u64,
    /// Traces written (one per method).
    pub traces: usize,
    /// The cap in bytes.
    pub cap: u64,
    /// The bytes free on the output's file system, where it can be told.
    pub free: Option<u64>,
    /// The output folder.
    pub dir: PathBuf,
}

impl TraceTooLarge {
    /// Whether the free space, not the cap, is what the trace passes.
    #[must_use]
    pub fn by_free_space(&self) -> bool {
        self.free.is_some_and(|f| f < self.cap)
    }

    fn limit_text(&self) -> String {
        match self.free {
            Some(f) if f < self.cap => format!(
                "the {} free on the file system of {} (the cap is {})",
                size_text(f),
                self.dir.display(),
                size_text(self.cap)
            ),
            _ => format!("the cap of {} bytes ({})", self.cap, size_text(self.cap)),
        }
    }
}

/// Refuses, before it starts, a run whose `traces` trace files (one per method) would take
/// more than `cap` bytes or more than the space free where `dir` is. The size is the
/// scenario's [`Scenario::trace_estimate`] at `bytes_per_value`
/// ([`TraceEstimate::CSV_BYTES_PER_VALUE`], [`TraceEstimate::PARQUET_BYTES_PER_VALUE`]).
///
/// # Errors
///
/// [`TraceTooLarge`] with the estimate and the limit it passes.
pub fn check_trace_size(
    scenario: &Scenario,
    traces: usize,
    bytes_per_value: u64,
    dir: &Path,
    cap: u64,
) -> Result<TraceEstimate, Box<TraceTooLarge>> {
    let est = scenario.trace_estimate();
    let bytes = est
        .bytes(bytes_per_value)
        .saturating_mul(traces.max(1) as u64);
    let free = free_bytes(dir);
    if bytes <= cap && free.map_or(true, |f| bytes <= f) {
        return Ok(est);
    }
    Err(Box::new(TraceTooLarge {
        file: scenario.file.clone(),
        record_every: scenario.record_every,
        bytes,
        rows: est.rows,
        columns: est.columns,
        steps: scenario.steps(),
        traces,
        cap,
        free,
        dir: dir.to_path_buf(),
    }))
}

/// The bytes free to an unprivileged writer on the file system of `dir`; `None` where that
/// cannot be told.
fn free_bytes(dir: &Path) -> Option<u64> {
    #[cfg(unix)]
    {
        let st = rustix::fs::statvfs(dir).ok()?;
        Some(st.f_bavail.saturating_mul(st.f_frsize))
    }
    #[cfg(not(unix))]
    {
        let _ = dir;
        None
    }
}

/// `bytes` in words: `4.0 GB`, `12.5 MB`, `800 bytes`.
#[must_use]
pub fn size_text(bytes: u64) -> String {
    const UNITS: [(&str, f64); 4] = [("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)];
    UNITS.iter().find(|(_, s)| bytes as f64 >= *s).map_or_else(
        || format!("{bytes} bytes"),
        |(u, s)| format!("{:.1} {u}", bytes as f64 / s),
    )
}

#[cfg(test)]
mod tests {
    use super::size_text;

    #[test]
    fn sizes_read_in_decimal_units() {
        assert_eq!(size_text(800), "800 bytes");
        assert_eq!(size_text(12_500_000), "12.5 MB");
        assert_eq!(size_text(4_000_000_000), "4.0 GB");
    }
}
