//! `smesc bench-suite`: every method on every benchmark problem, and the leaderboard.

use std::path::PathBuf;

use clap::Args;
use smesc_lab::benchmarks::{markdown, read_suite, run_suite, suite_methods, Horizon};
use smesc_sim::Method;

/// Run every method on every problem of a benchmark folder and print a leaderboard.
///
/// Each problem file (benchmarks/*.toml, docs/benchmarks.md) names its source, its known
/// optimum, a seeded box of starting points and the scenario with the methods' documented
/// tunings. Per problem and method: success (final error below the scenario's tolerance) over
/// the starting points, steps until within the tolerance for good (median, 90th percentile over
/// the successes), the median final error, and the tracking loss |y* - y| over the last fifth.
///
/// Example: smesc bench-suite --horizon short --methods monitoring,periodic-switching,bounded-es
#[derive(Debug, Args)]
pub(crate) struct BenchSuiteArgs {
    /// The folder of problem files.
    #[arg(long, value_name = "DIR", default_value = "benchmarks")]
    dir: PathBuf,
    /// Comma-separated methods [default: all nine].
    #[arg(long, value_delimiter = ',')]
    methods: Vec<Method>,
    /// short: each problem's short_t_end and two starting points; full: the whole scenario and
    /// every starting point.
    #[arg(long, value_enum, default_value = "full")]
    horizon: Horizon,
    /// Print the leaderboard as JSON on stdout instead of the Markdown table.
    #[arg(long)]
    json: bool,
}

pub(crate) fn run(args: &BenchSuiteArgs) -> anyhow::Result<()> {
    let problems = read_suite(&args.dir).map_err(|e| crate::InputError(e.into()))?;
    let entries = run_suite(&problems, &suite_methods(&args.methods), args.horizon);
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&entries)?);
    } else {
        out!("{}", markdown(&entries));
    }
    Ok(())
}
