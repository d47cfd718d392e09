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
