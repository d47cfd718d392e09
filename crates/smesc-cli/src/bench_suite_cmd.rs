//! `smesc bench-suite`: every method on every benchmark problem, and the leaderboard.

use std::path::PathBuf;

use clap::Args;
use smesc_lab::benchmarks::{
    markdown, read_page, read_suite, run_suite, suite_methods, write_page, Horizon,
};
use smesc_sim::Method;

/// Run every method on every problem of a benchmark folder and print a leaderboard.
///
/// Each problem file (benchmarks/*.toml, docs/benchmarks.md) names its source, its known
/// optimum, a seeded box of starting points and the scenario with the methods' documented
/// tunings. Per problem and method: success (final error below the scenario's tolerance) over
/// the starting points, steps until within the tolerance for good (median, 90th percentile over
/// the successes), the median final error, and the tracking loss |y* - y| over the last fifth.
/// A run stopped at the divergence bound fails, and has no tracking loss.
///
/// Example: smesc bench-suite --horizon short --methods monitoring,periodic-switching,bounded-es
#[derive(Debug, Args)]
pub(crate) struct BenchSuiteArgs {
    /// The folder of problem files.
    #[arg(long, value_name = "DIR", default_value = "benchmarks")]
    dir: PathBuf,
    /// Comma-separated methods [default: every method].
    #[arg(long, value_delimiter = ',')]
    methods: Vec<Method>,
    /// short: each problem's short_t_end and two starting points; full: the whole scenario and
    /// every starting point.
    #[arg(long, value_enum, default_value = "full")]
    horizon: Horizon,
    /// Print the leaderboard as JSON on stdout instead of the Markdown table.
    #[arg(long)]
    json: bool,
    /// Also write the Markdown table into this page, between its `<!-- bench-suite table`
    /// line and `<!-- end of the bench-suite table -->` (docs/benchmarks.md).
    #[arg(long, value_name = "FILE")]
    write_docs: Option<PathBuf>,
}

pub(crate) fn run(args: &BenchSuiteArgs) -> anyhow::Result<()> {
    let input = |e: smesc_lab::LabError| crate::InputError(e.into());
    let problems = read_suite(&args.dir).map_err(input)?;
    // The page is read and its markers checked before the suite runs.
    let page = args
        .write_docs
        .as_deref()
        .map(read_page)
        .transpose()
        .map_err(input)?;
    let entries = run_suite(&problems, &suite_methods(&args.methods), args.horizon);
    let table = markdown(&entries);
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&entries)?);
    } else {
        out!("{table}");
    }
    if let (Some(path), Some(doc)) = (&args.write_docs, page) {
        write_page(path, &doc, &table, args.horizon)?;
        eprintln!(
            "wrote the table ({} rows) into {}",
            entries.len(),
            path.display()
        );
    }
    Ok(())
}
