//! `smesc merge`: the shards of a sweep (`smesc sweep --shard I/N`, on as many machines as
//! there are shards) gathered into the `runs.csv` and `stats.json` the whole sweep writes on one
//! machine.

use std::path::{Path, PathBuf};

use clap::Args;
use smesc_lab::shard::merge_dirs;
use smesc_lab::sweep::StatsTable;

use crate::output::ensure_dir;
use crate::sweep_cmd::write_sweep;

/// Gather the shards of a sweep into one runs.csv and stats.json.
///
/// Each folder is the output of `smesc sweep --shard I/N` (its runs.csv and shard.json); every
/// shard 0..N-1 of the same sweep must be there exactly once. The rows are put back in the
/// order the sweep runs them on one machine, so runs.csv and stats.json are the same, byte for
/// byte, as those of `smesc sweep` with the same seed on one machine.
///
/// Example: smesc merge out/shards/* --out out/sweep
#[derive(Debug, Args)]
pub(crate) struct MergeArgs {
    /// The shard folders.
    #[arg(required = true, value_name = "SHARD_DIR")]
    shards: Vec<PathBuf>,
    /// Output folder [default: out/<scenario name>-sweep].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Print the statistics as JSON on stdout instead of the text table.
    #[arg(long)]
    json: bool,
}

pub(crate) fn run(args: &MergeArgs) -> anyhow::Result<()> {
    if let Some(out) = &args.out {
        crate::output::refuse_non_folder(out)?;
    }
    let (first, rows) = merge_dirs(&args.shards)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| Path::new("out").join(format!("{}-sweep", first.scenario)));
    ensure_dir(&out)?;
    let Some(stats) = write_sweep(&out, &rows, first.n, args.json, &first.grid_notes)? else {
        return Ok(());
    };
    outln!(
        "{}: {} runs gathered from {} shards",
        first.scenario,
        rows.len(),
        first.shards
    );
    out!("{}", StatsTable(&stats));
    outln!("  wrote {}/runs.csv, stats.json", out.display());
    Ok(())
}
