//! Writing results: files are written as soon as they exist, so an error later in a command
//! never loses what was already computed.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::Serialize;

use crate::InputError;

pub(crate) use smesc_lab::numfmt::fmt_num;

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
    println!("  wrote {}", names.join(", "));
}
