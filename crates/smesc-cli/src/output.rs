//! Writing results: files are written as soon as they exist, so an error later in a command
//! never loses what was already computed.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;
use serde::Serialize;

use crate::InputError;

pub(crate) use smesc_lab::numfmt::fmt_num;

/// Set once standard output has failed: the rest of what a command prints is dropped.
static STDOUT_GONE: AtomicBool = AtomicBool::new(false);

/// Writes to standard output. A reader that went away (`smesc run ... | head -1`) or any other
/// failure of standard output does not stop the command, as `print!` would by panicking: the
/// rest of what it prints is dropped, and its files are still written and its exit code kept.
/// A failure other than a closed pipe is said once on standard error.
pub(crate) fn write_stdout(args: std::fmt::Arguments<'_>) {
    if STDOUT_GONE.load(Ordering::Relaxed) {
        return;
    }
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_fmt(args) {
        STDOUT_GONE.store(true, Ordering::Relaxed);
        if e.kind() != std::io::ErrorKind::BrokenPipe {
            let _ = writeln!(std::io::stderr(), "warning: standard output failed: {e}");
        }
    }
}

/// Creates `dir` (and its parents) and checks that a file can be written in it. A folder that
/// cannot be made or written (a file in the way, a read-only place) is bad input: exit code 2,
/// found before anything runs.
pub(crate) fn ensure_dir(dir: &Path) -> anyhow::Result<()> {
    let bad = |what: &str, e: std::io::Error| {
        anyhow::Error::from(InputError(anyhow::anyhow!(
            "--out {}: {what}: {e}",
            dir.display()
        )))
    };
    std::fs::create_dir_all(dir).map_err(|e| bad("cannot create the output folder", e))?;
    let probe = dir.join(".smesc-write-test");
    File::create(&probe).map_err(|e| bad("cannot write in the output folder", e))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// `--out` naming something that is there and is not a folder (a file) is bad input, found
/// before anything starts; for commands whose library makes the folder itself.
pub(crate) fn refuse_non_folder(dir: &Path) -> anyhow::Result<()> {
    match std::fs::metadata(dir) {
        Ok(m) if !m.is_dir() => Err(InputError(anyhow::anyhow!(
            "--out {}: is not a folder (a file is in the way); name a folder, new or existing",
            dir.display()
        ))
        .into()),
        _ => Ok(()),
    }
}

/// `--max-trace-bytes`, shared by the commands that write a run's trace.
#[derive(Debug, Clone, Copy, clap::Args)]
pub(crate) struct TraceCap {
    /// The most bytes a run's trace files may take, estimated before the run from t_end / dt,
    /// record_every and the columns: a number of bytes, or with a suffix k, M, G or T (powers
    /// of 1000), e.g. 20G. A run over it, or over the free space of the output folder's file
    /// system, is refused before it starts (exit code 2).
    #[arg(long, value_name = "BYTES", default_value = "4G", value_parser = parse_bytes)]
    pub max_trace_bytes: u64,
}

/// A size in bytes, as `parse_size` reads it: `4000000000`, `4G`, `20 GB` (powers of 1000),
/// `4GiB` (of 1024).
pub(crate) fn parse_bytes(text: &str) -> Result<u64, String> {
    parse_size::parse_size(text).map_err(|e| {
        format!("{e}: a number of bytes, optionally with a unit such as k, M, G or T (e.g. 20G), got {text:?}")
    })
}

/// Refuses, before it starts, a run whose `traces` trace files (one per method) would take
/// more than `--max-trace-bytes` or the free space where `dir` is ([`smesc_sim::budget`]):
/// bad input, exit code 2.
pub(crate) fn check_trace_size(
    scenario: &smesc_sim::Scenario,
    traces: usize,
    bytes_per_value: u64,
    dir: &Path,
    cap: TraceCap,
) -> anyhow::Result<()> {
    smesc_sim::budget::check_trace_size(scenario, traces, bytes_per_value, dir, cap.max_trace_bytes)
        .map(drop)
        .map_err(|e| {
            let raise = if e.by_free_space() {
                ""
            } else {
                "; --max-trace-bytes raises the cap"
            };
            InputError(anyhow::anyhow!("{e}{raise}")).into()
        })
}

/// The default output folder: `out/<the scenario's name as one folder name><suffix>`, always
/// inside `out/` whatever the name says (see [`smesc_sim::Scenario::folder_name`]).
pub(crate) fn default_out(scenario: &smesc_sim::Scenario, suffix: &str) -> PathBuf {
    Path::new("out").join(format!("{}{suffix}", scenario.folder_name()))
}

/// Writes `value` as pretty JSON to `path`.
pub(crate) fn write_json(path: &Path, value: &impl Serialize) -> anyhow::Result<PathBuf> {
    write_with(path, |w| {
        serde_json::to_writer_pretty(&mut *w, value)?;
        w.write_all(b"\n")?;
        Ok(())
    })
}

/// Writes a file through a buffered writer, naming the path in any error.
pub(crate) fn write_with(
    path: &Path,
    body: impl FnOnce(&mut BufWriter<File>) -> anyhow::Result<()>,
) -> anyhow::Result<PathBuf> {
    let file = File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    let mut w = BufWriter::new(file);
    body(&mut w).with_context(|| format!("cannot write {}", path.display()))?;
    w.flush()
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(path.to_path_buf())
}

/// `  wrote a, b, c`.
pub(crate) fn print_wrote(paths: &[PathBuf]) {
    let names: Vec<String> = paths.iter().map(|p| p.display().to_string()).collect();
    outln!("  wrote {}", names.join(", "));
}
