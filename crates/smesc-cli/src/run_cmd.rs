//! `smesc run`.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;
use smesc_sim::report::{EndState, TraceLayout, TraceRow};
use smesc_sim::{CsvSink, RunOptions, RunOutput, Scenario, TraceSink};

use smesc_plot::Formats;

use crate::output::{
    check_trace_size, default_out, ensure_dir, print_wrote, write_json, write_with, TraceCap,
};
use crate::status::{RunStatus, Status, StatusArgs};
use crate::words::Words;
use crate::{Diverged, InputError};
#[cfg(feature = "parquet")]
use smesc_sim::parquet::ParquetSink;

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

/// The format of a run's trace file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum TraceFormat {
    /// `trace.csv`.
    Csv,
    /// `trace.parquet`.
    Parquet,
}

impl TraceFormat {
    /// The trace's file name.
    pub(crate) fn file_name(self) -> &'static str {
        match self {
            Self::Csv => "trace.csv",
            Self::Parquet => "trace.parquet",
        }
    }

    /// About how many bytes one value of a trace takes in this format.
    pub(crate) fn bytes_per_value(self) -> u64 {
        use smesc_sim::scenario::TraceEstimate;
        match self {
            Self::Csv => TraceEstimate::CSV_BYTES_PER_VALUE,
            Self::Parquet => TraceEstimate::PARQUET_BYTES_PER_VALUE,
        }
    }

    /// A sink writing this format into `file`.
    fn sink(self, file: File) -> Box<dyn TraceSink> {
        match self {
            Self::Csv => Box::new(CsvSink::new(BufWriter::with_capacity(1 << 16, file))),
            #[cfg(feature = "parquet")]
            Self::Parquet => Box::new(ParquetSink::new(file)),
            #[cfg(not(feature = "parquet"))]
            Self::Parquet => Box::new(smesc_sim::report::FailedSink::new(std::io::Error::other(
                PARQUET_MISSING,
            ))),
        }
    }

    /// Whether this smesc writes the format: a build without the `parquet` feature refuses
    /// `--trace-format parquet` before the run (exit code 2).
    ///
    /// # Errors
    /// The format asked for and the feature it needs.
    pub(crate) fn check_available(self) -> Result<(), InputError> {
        match self {
            Self::Parquet if !cfg!(feature = "parquet") => Err(InputError(anyhow::anyhow!(
                "--trace-format parquet: {PARQUET_MISSING}"
            ))),
            _ => Ok(()),
        }
    }
}

/// Why a build without Parquet writes no Parquet trace.
#[cfg_attr(feature = "parquet", allow(dead_code))]
const PARQUET_MISSING: &str = "this smesc was built without Parquet output (the smesc-cli \
     feature `parquet`, on by default; build with `--features parquet`); use --trace-format csv";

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
    args.trace_format.check_available()?;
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
        stream_run(&scenario, &out_dir, args.trace_format, &mut feed)?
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

/// Runs the scenario with its trace streaming into `dir` in `format` as it is recorded, then
/// writes `summary.json`; the summary is written even when the trace could not be, and the
/// error then says so.
fn stream_run(
    scenario: &Scenario,
    dir: &Path,
    format: TraceFormat,
    feed: &mut RunStatus<'_>,
) -> anyhow::Result<(RunOutput, Vec<PathBuf>)> {
    ensure_dir(dir)?;
    let trace_path = dir.join(format.file_name());
    // A trace that cannot be created (a folder in its place) does not stop the run: its
    // summary is still written, and the error then says the trace was not.
    let mut sink = Watched {
        sink: match File::create(&trace_path) {
            Ok(file) => format.sink(file),
            Err(e) => Box::new(smesc_sim::report::FailedSink::new(e)),
        },
        feed,
    };
    let streamed = smesc_sim::run_streamed(scenario, scenario.method, &mut sink)
        .map_err(|e| InputError(e.into()))?;
    let s = &streamed.output.summary;
    sink.feed.finish(s.t_end, s.y_final, &s.x_final);
    let summary = write_json(&dir.join("summary.json"), &streamed.output.summary)?;
    if let Some(e) = streamed.trace_error {
        return Err(anyhow::Error::new(e)
            .context(format!("cannot write {}", trace_path.display()))
            .context("the summary was written; the trace was not"));
    }
    Ok((streamed.output, vec![trace_path, summary]))
}

/// A trace sink that also feeds the run's status with every row.
struct Watched<'f, 's> {
    sink: Box<dyn TraceSink>,
    feed: &'f mut RunStatus<'s>,
}

impl TraceSink for Watched<'_, '_> {
    fn begin(&mut self, layout: &TraceLayout) -> std::io::Result<()> {
        self.sink.begin(layout)
    }

    fn row(&mut self, row: &TraceRow<'_>) -> std::io::Result<()> {
        self.feed.sample(row.t, row.y, row.x);
        self.sink.row(row)
    }

    fn finish(&mut self, end: &EndState) -> std::io::Result<()> {
        self.sink.finish(end)
    }
}

/// Writes `trace.csv` and `summary.json` into `dir`. The summary is written first: it is small
/// and holds the answer, so a failure writing the trace does not lose it.
pub(crate) fn write_run(output: &RunOutput, dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    write_run_as(output, dir, TraceFormat::Csv)
}

/// [`write_run`] with the trace in `format`.
pub(crate) fn write_run_as(
    output: &RunOutput,
    dir: &Path,
    format: TraceFormat,
) -> anyhow::Result<Vec<PathBuf>> {
    ensure_dir(dir)?;
    let summary = write_json(&dir.join("summary.json"), &output.summary)?;
    let path = dir.join(format.file_name());
    let trace = match format {
        TraceFormat::Csv => write_with(&path, |w| Ok(output.trace.write_csv(w)?)),
        #[cfg(feature = "parquet")]
        TraceFormat::Parquet => File::create(&path)
            .and_then(|f| output.trace.write_to(&mut ParquetSink::new(f)))
            .with_context(|| format!("cannot write {}", path.display()))
            .map(|()| path.clone()),
        #[cfg(not(feature = "parquet"))]
        TraceFormat::Parquet => Err(TraceFormat::Parquet
            .check_available()
            .err()
            .map_or_else(|| anyhow::anyhow!(PARQUET_MISSING), anyhow::Error::from)),
    }
    .context("the summary was written; the trace was not")?;
    Ok(vec![trace, summary])
}
