//! `smesc run`.

use std::path::{Path, PathBuf};

use clap::Args;
use smesc_sim::{FolderError, RunOptions, RunOutput, Scenario, TraceFormat};

use smesc_plot::Formats;

use crate::output::{check_trace_size, default_out, ensure_dir, print_wrote, TraceCap};
use crate::status::{RunStatus, Status, StatusArgs};
use crate::words::Words;
use crate::{Diverged, InputError};

/// Simulate one scenario and write its trace and summary.
///
/// Writes DIR/trace.csv (a header row, then columns t, y, r, e, x1..xn, u1..un, the controller's
/// signal phi or sigma, and the active search direction; y_true follows y when the scenario has
/// noise) and DIR/summary.json (method, n, steps, t_end, x_final, y_final, and with a known
/// optimum error_final, reach_time and the residual oscillation). Load the CSV with
/// `pandas.read_csv` or MATLAB's `readtable`; --trace-format parquet writes DIR/trace.parquet
/// with the same columns instead (`pandas.read_parquet`, `polars.read_parquet`).
///
/// The trace is written while the run goes, so memory does not grow with the run's length.
/// Without `record_every` in the scenario every 10th step is recorded, or fewer for a long run
/// so that the trace has at most 100,000 rows (the summary's record_every and
/// record_every_auto say which).
///
/// A run whose inputs or output leave the scenario's divergence bound (`[divergence]`: by
/// default non-finite, or beyond 1e9 times the initial scale) stops there with
/// stop_reason = "diverged"; its summary and trace so far are written and the exit code is 3.
/// So is the exit code of a run whose measurement was not finite (NaN, infinite) at more than
/// half of its steps: it ran to its end with the input held, and has no result (the summary's
/// measurements_finite and warnings say so).
///
/// A run whose trace would take more than --max-trace-bytes (4 GB unless told), or more than
/// the free space where DIR is, is refused before it starts, with exit code 2: raise
/// record_every or the flag.
///
/// While it runs, a status on standard error (standard output is unchanged): on a terminal one
/// line rewritten about once a second (t / t_end, y, steps per second, wall time); elsewhere
/// nothing unless --status-every; --status json writes one JSON object per line instead (keys
/// t, t_end, steps, steps_per_s, y, x, elapsed_s, done).
///
/// Example: smesc run scenarios/thesis-fig-2.8.toml
#[derive(Debug, Args)]
pub(crate) struct RunArgs {
    /// The scenario file (TOML).
    scenario: PathBuf,
    /// Output folder [default: out/<scenario name>].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Print the summary as JSON on stdout instead of the human summary.
    #[arg(long)]
    json: bool,
    /// Also write plots into DIR: plot_y (y with the reference), plot_x (each x_i), plot_u
    /// (each u_i), plot_phi (phi with |e|) or plot_sigma, and for n = 2 plot_contour (the level
    /// sets of the map with the trajectory); as PNG and SVG, or only the format given
    /// (--plot=png, --plot=svg).
    #[arg(long, value_name = "FORMAT", num_args = 0..=1, require_equals = true, default_missing_value = "both", value_parser = Words::<Formats>::new())]
    plot: Option<Formats>,
    /// The trace file's format: csv (DIR/trace.csv) or parquet (DIR/trace.parquet, the same
    /// columns: direction a 64-bit integer, the others 64-bit floats).
    #[arg(long, value_name = "FORMAT", value_enum, default_value_t = TraceFormat::Csv)]
    trace_format: TraceFormat,
    #[command(flatten)]
    cap: TraceCap,
    #[command(flatten)]
    sets: Sets,
    #[command(flatten)]
    status: StatusArgs,
}

/// `--trace-format parquet` in a build without Parquet is refused before the run (exit code 2).
///
/// # Errors
/// The flag and the feature it needs ([`no_parquet`]).
fn check_available(format: TraceFormat) -> Result<(), InputError> {
    if format.is_available() {
        Ok(())
    } else {
        Err(no_parquet())
    }
}

/// The one format a build can lack, the flag that asked for it and the feature it needs.
fn no_parquet() -> InputError {
    InputError(anyhow::anyhow!(
        "--trace-format parquet: this smesc was built without Parquet output (the smesc-cli \
         feature `parquet`, on by default; build with `--features parquet`); use \
         --trace-format csv"
    ))
}

/// A run folder's error as the command reports it: a scenario that does not run, or a format
/// this build lacks, is bad input (exit code 2); the rest is the machine's (exit code 1).
fn folder_error(e: FolderError) -> anyhow::Error {
    match e {
        FolderError::Run(e) => InputError(e.into()).into(),
        FolderError::Unavailable { .. } => no_parquet().into(),
        e => e.into(),
    }
}

/// `--set KEY=VALUE`, shared by the commands that read a scenario.
#[derive(Debug, Clone, Default, clap::Args)]
pub(crate) struct Sets {
    /// Override a scenario key, e.g. --set controller.mu=0.2 or --set dt=5e-5 (repeatable).
    /// The value is checked exactly as if it were written in the file.
    #[arg(long = "set", value_name = "KEY=VALUE", allow_hyphen_values = true)]
    pub set: Vec<String>,
}

/// Reads a scenario and applies the `--set` overrides; the scenario's warnings (a table of a
/// method that is not run and would not pass its checks) go to standard error.
pub(crate) fn load(path: &Path, sets: &Sets) -> anyhow::Result<Scenario> {
    let scenario = read(path, sets)?;
    for w in &scenario.warnings {
        eprintln!("warning: {w}");
    }
    Ok(scenario)
}

fn read(path: &Path, sets: &Sets) -> anyhow::Result<Scenario> {
    let scenario = Scenario::from_file(path).map_err(|e| InputError(e.into()))?;
    if sets.set.is_empty() {
        return Ok(scenario);
    }
    let parsed = sets
        .set
        .iter()
        .map(|s| {
            smesc_sim::overrides::parse_assignment(s)
                .map_err(|m| InputError(anyhow::anyhow!("--set: {m}")))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(scenario
        .with_overrides(&parsed)
        .map_err(|e| InputError(e.into()))?)
}

pub(crate) fn run(args: &RunArgs) -> anyhow::Result<()> {
    check_available(args.trace_format)?;
    let scenario = load(&args.scenario, &args.sets)?;
    let out_dir = args
        .out
        .clone()
        .unwrap_or_else(|| default_out(&scenario, ""));
    // A folder that cannot be written is found before the run, not after it.
    ensure_dir(&out_dir)?;
    check_trace_size(
        &scenario,
        1,
        args.trace_format.bytes_per_value(),
        &out_dir,
        args.cap,
    )?;
    let status = Status::new(&args.status);
    let mut feed = RunStatus::new(&status, scenario.t_end_s, scenario.dt_s);
    let (output, written) = if let Some(formats) = args.plot {
        // The plots need the whole trace in memory.
        let output =
            smesc_sim::run_observed(&scenario, scenario.method, RunOptions::default(), |s| {
                feed.sample(s.t, s.y, s.x);
                true
            })
            .map_err(|e| InputError(e.into()))?;
        let s = &output.summary;
        feed.finish(s.t_end, s.y_final, &s.x_final);
        let mut written = write_run_as(&output, &out_dir, args.trace_format)?;
        written.extend(smesc_lab::plots::plot_run_output(
            &scenario, &output, &out_dir, formats,
        )?);
        (output, written)
    } else {
        let written = smesc_sim::folder::stream_run(
            &scenario,
            scenario.method,
            &out_dir,
            args.trace_format,
            |row| feed.sample(row.t, row.y, row.x),
        )
        .map_err(folder_error)?;
        let s = &written.output.summary;
        feed.finish(s.t_end, s.y_final, &s.x_final);
        if let Some(e) = written.trace_error {
            return Err(e.into());
        }
        (written.output, written.files)
    };
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&output.summary)?);
    } else {
        out!("{}", smesc_lab::text::SummaryText(&output.summary));
        print_wrote(&written);
    }
    if let Some(d) = &output.summary.discretization {
        eprintln!("warning: {}", d.message);
    }
    for w in &output.summary.warnings {
        eprintln!("warning: {w}");
    }
    if let Some(d) = &output.divergence {
        return Err(Diverged(format!(
            "{}: the run diverged: {d}; it stopped there (stop_reason = \"diverged\"), and \
             the summary and the trace so far are in {} (the bound is set by the scenario's \
             [divergence] table)",
            scenario.file,
            out_dir.display()
        ))
        .into());
    }
    if output.summary.mostly_non_finite() {
        return Err(Diverged(format!(
            "{}: the run ended without a result: its measurement was not finite at {} of {} \
             steps (summary: measurements_finite = {}); the summary and the trace are in {}",
            scenario.file,
            output.summary.non_finite_measurements,
            output.summary.steps,
            smesc_sim::numfmt::fmt_num(output.summary.measurements_finite.unwrap_or(0.0)),
            out_dir.display()
        ))
        .into());
    }
    Ok(())
}

/// Writes `trace.csv` and `summary.json` into `dir`. The summary is written first: it is small
/// and holds the answer, so a failure writing the trace does not lose it.
pub(crate) fn write_run(output: &RunOutput, dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    write_run_as(output, dir, TraceFormat::Csv)
}

/// [`write_run`] with the trace in `format`.
fn write_run_as(
    output: &RunOutput,
    dir: &Path,
    format: TraceFormat,
) -> anyhow::Result<Vec<PathBuf>> {
    ensure_dir(dir)?;
    smesc_sim::folder::write_run(output, dir, format).map_err(folder_error)
}
