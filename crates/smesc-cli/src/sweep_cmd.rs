//! `smesc sweep`: Monte Carlo runs from random initial conditions, optionally over a grid of
//! controller keys, in parallel: global-convergence statistics.

use std::path::PathBuf;

use clap::Args;
use indicatif::ProgressStyle;
use smesc_lab::shard::{ShardManifest, SweepDefinition};
use smesc_lab::sweep::{statistics, write_rows_csv, Plan, StatsTable};
use smesc_sim::Method;

use crate::compare_cmd::methods_or_thesis;
use crate::output::{default_out, ensure_dir, write_json, write_with};
use crate::run_cmd::{load, Sets};
use crate::status::{CountStatus, Status, StatusArgs};
use crate::vocab::{parse_box, parse_grid, parse_shard};

/// Run many initial conditions (and optionally a grid of controller keys) and report, per
/// method, how often and how fast each converges.
///
/// Initial conditions are drawn uniformly from a box with a seeded generator, the same ones for
/// every method and grid point; runs go in parallel on all cores. A run succeeds when its final
/// error ||x - x*|| is below the scenario's tolerance (the scenario must give the optimum).
/// Results are identical for the same seed whatever the number of threads.
///
/// With --shard I/N only shard I (0 to N-1) of N runs: every N-th run of the sweep from the
/// I-th, with the same initial conditions and seeds as the whole sweep. It writes DIR/runs.csv
/// with its own rows and DIR/shard.json; `smesc merge` gathers the N shard folders into the
/// runs.csv and stats.json the whole sweep writes on one machine (docs/cluster.md).
///
/// While it runs, a status on standard error (standard output is unchanged): on a terminal a
/// bar of the runs done, with the time elapsed and left; elsewhere nothing unless
/// --status-every, then `sweep: K of N done` per period; --status json writes one JSON object
/// per line instead (keys done, total, current, elapsed_s).
///
/// Example: smesc sweep scenarios/thesis-fig-2.8.toml --samples 200 --box=-3:3
///          --methods monitoring,gradient --grid mu=0.05,0.1,0.2
#[derive(Debug, Args)]
pub(crate) struct SweepArgs {
    /// The scenario file (TOML); it must give `plant.optimum`.
    scenario: PathBuf,
    /// Comma-separated methods [default: the scenario's own].
    #[arg(long, value_delimiter = ',')]
    methods: Vec<Method>,
    /// Number of initial conditions, 1 to 1000000; a sweep has at most 1000000 runs (grid
    /// points x methods x samples) and at most 100000 grid points.
    #[arg(long, default_value_t = 200)]
    samples: usize,
    /// The box of initial conditions: MIN:MAX for every input, or one MIN:MAX per input,
    /// comma-separated (e.g. --box -3:3 or --box -3:3,-1:1).
    #[arg(
        long = "box",
        value_name = "MIN:MAX[,MIN:MAX...]",
        default_value = "-3:3",
        allow_hyphen_values = true
    )]
    bounds: String,
    /// Seed of the initial-condition generator.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// A grid over a controller key, KEY=V1,V2,... (KEY may omit the `controller.` prefix);
    /// repeat the flag for a Cartesian product.
    #[arg(long, value_name = "KEY=V1,V2,...", allow_hyphen_values = true)]
    grid: Vec<String>,
    /// Worker threads, 1 to 1024 (0: all cores) [default: all cores]. The results are the
    /// same whatever the count.
    #[arg(long, value_parser = clap::value_parser!(u16).range(0..=MAX_THREADS))]
    threads: Option<u16>,
    /// Override the scenario's t_end (s), e.g. to shorten a large sweep.
    #[arg(long)]
    t_end: Option<f64>,
    /// Output folder [default: out/<scenario name>-sweep].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Print the statistics as JSON on stdout instead of the text table.
    #[arg(long)]
    json: bool,
    /// Run only shard I of N (I from 0 to N-1): every N-th run from the I-th; gather the
    /// shards' folders with `smesc merge`.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    #[command(flatten)]
    sets: Sets,
    #[command(flatten)]
    status: StatusArgs,
}

/// The most worker threads a sweep starts: far past any core count, and far below the
/// threads a system lets one process start (more only wait for a core, and their pool fails).
const MAX_THREADS: i64 = 1024;

pub(crate) fn run(args: &SweepArgs) -> anyhow::Result<()> {
    let mut sets = args.sets.clone();
    if let Some(t) = args.t_end {
        sets.set.push(format!("t_end={t:?}"));
    }
    let scenario = load(&args.scenario, &sets)?;
    let methods = if args.methods.is_empty() {
        vec![scenario.method]
    } else {
        methods_or_thesis(&args.methods)
    };
    let bounds = parse_box(&args.bounds, scenario.inputs())?;
    let grid = parse_grid(&args.grid)?;
    let shard = args.shard.as_deref().map(parse_shard).transpose()?;
    let plan = Plan::new(&scenario, &methods, &bounds, args.samples, args.seed, &grid)?;

    let out = args
        .out
        .clone()
        .unwrap_or_else(|| default_out(&scenario, "-sweep"));
    ensure_dir(&out)?;
    let total = match shard {
        Some(sh) => plan.shard_jobs(sh).len(),
        None => plan.runs(),
    };
    let status = Status::new(&args.status);
    let count = CountStatus::new(&status, "sweep", total);
    if let Some(bar) = status.line_bar() {
        bar.set_length(total as u64);
        bar.set_style(
            ProgressStyle::with_template(
                "{bar:40} {pos}/{len} runs, {elapsed} elapsed, {eta} left",
            )
            .expect("valid template"),
        );
    }
    let started = std::time::Instant::now();
    let on_done = |done: usize| match status.line_bar() {
        Some(bar) => bar.set_position(done as u64),
        None => count.progress(done, None),
    };
    let threads = usize::from(args.threads.unwrap_or(0));
    let rows = match shard {
        Some(sh) => plan.run_shard_on(threads, sh, &on_done)?,
        None => plan.run_on(threads, &on_done)?,
    };
    match status.line_bar() {
        Some(bar) => bar.finish_and_clear(),
        None => count.finish(),
    }
    let wall = started.elapsed().as_secs_f64();
    if let Some(sh) = shard {
        write_with(&out.join("runs.csv"), |w| {
            Ok(write_rows_csv(&rows, scenario.inputs(), w)?)
        })?;
        let manifest = ShardManifest::new(
            &plan,
            &scenario,
            &SweepDefinition {
                bounds: bounds.ranges(),
                samples: args.samples,
                seed: args.seed,
                grid: &grid,
            },
            sh,
            rows.len(),
        );
        write_json(&out.join("shard.json"), &manifest)?;
        if args.json {
            outln!("{}", serde_json::to_string_pretty(&manifest)?);
        } else {
            outln!(
                "{}: shard {}/{}: {} of {} runs in {:.1} s; wrote {}/runs.csv, shard.json \
                 (gather the shards with smesc merge)",
                scenario.name,
                sh.index,
                sh.count,
                rows.len(),
                plan.runs(),
                wall,
                out.display()
            );
        }
        return Ok(());
    }
    let Some(stats) = write_sweep(
        &out,
        &rows,
        scenario.inputs(),
        args.json,
        &plan.grid_notes(),
    )?
    else {
        return Ok(());
    };
    outln!(
        "{}: {} runs ({} initial conditions in {}, {} method(s), {} grid point(s)) in {:.1} s",
        scenario.name,
        rows.len(),
        plan.initial_conditions.len(),
        args.bounds,
        methods.len(),
        plan.points.len(),
        wall
    );
    out!("{}", StatsTable(&stats));
    for (method, keys, ran, points) in plan.skipped() {
        outln!(
            "  {method} does not read {}: run at {ran} of the {points} grid points, once per value of the keys it reads",
            keys.join(", ")
        );
    }
    outln!(
        "  success: ||x(t_end) - x*|| < {}; reach: below it from then on (s); first: first time below it (s)",
        scenario.metrics.tolerance
    );
    outln!("  wrote {}/runs.csv, stats.json", out.display());
    Ok(())
}

/// Writes a sweep's DIR/runs.csv and DIR/stats.json; with `json`, prints the statistics as JSON
/// and gives `None`, else gives them for the table.
pub(crate) fn write_sweep(
    out: &std::path::Path,
    rows: &[smesc_lab::sweep::RunRow],
    n: usize,
    json: bool,
    notes: &[smesc_lab::sweep::GridNote],
) -> anyhow::Result<Option<Vec<smesc_lab::sweep::Stats>>> {
    let mut stats = statistics(rows);
    smesc_lab::sweep::apply_grid_notes(&mut stats, notes);
    write_with(&out.join("runs.csv"), |w| Ok(write_rows_csv(rows, n, w)?))?;
    write_json(&out.join("stats.json"), &stats)?;
    if json {
        outln!("{}", serde_json::to_string_pretty(&stats)?);
        return Ok(None);
    }
    Ok(Some(stats))
}
