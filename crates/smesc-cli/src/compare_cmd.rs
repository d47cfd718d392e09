//! `smesc compare`: every method on the same plant from the same initial condition.

use std::path::PathBuf;

use clap::Args;
use smesc_lab::compare::{compare, write_csv, Row};
use smesc_sim::Method;

use crate::output::{
    check_trace_size, default_out, ensure_dir, fmt_num, write_json, write_with, TraceCap,
};
use crate::run_cmd::{load, write_run, Sets};

/// Run several methods on one scenario's plant and tabulate how each did.
///
/// Each method takes its own keys from the scenario's [controller] table and its defaults for
/// the rest (the thesis values for the sliding-mode methods; for `gradient` and `newton`, tuned
/// defaults that work on the thesis' Rosenbrock-type map). Writes DIR/compare.csv,
/// DIR/compare.json and DIR/<method>/{trace.csv,summary.json}. Traces that would take more
/// than --max-trace-bytes together, or more than the free space where DIR is, are refused
/// before the first run (exit code 2).
///
/// Example: smesc compare scenarios/thesis-fig-2.8.toml --methods monitoring,gradient,newton
#[derive(Debug, Args)]
pub(crate) struct CompareArgs {
    /// The scenario file (TOML).
    scenario: PathBuf,
    /// Comma-separated methods [default: the thesis' five: monitoring, periodic-switching,
    /// salamah-ozguner, gradient, newton].
    #[arg(long, value_delimiter = ',')]
    methods: Vec<Method>,
    /// Output folder [default: out/<scenario name>-compare].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Print the table as JSON (an array of rows) on stdout instead of the text table.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    cap: TraceCap,
    #[command(flatten)]
    sets: Sets,
}

/// The methods asked for, each once, or the thesis' five.
pub(crate) fn methods_or_thesis(methods: &[Method]) -> Vec<Method> {
    if methods.is_empty() {
        return Method::THESIS.to_vec();
    }
    let mut out = Vec::new();
    for m in methods {
        if !out.contains(m) {
            out.push(*m);
        }
    }
    out
}

pub(crate) fn run(args: &CompareArgs) -> anyhow::Result<()> {
    let scenario = load(&args.scenario, &args.sets)?;
    let methods = methods_or_thesis(&args.methods);
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| default_out(&scenario, "-compare"));
    ensure_dir(&out)?;
    check_trace_size(
        &scenario,
        methods.len(),
        smesc_sim::TraceFormat::Csv.bytes_per_value(),
        &out,
        args.cap,
    )?;
    let rows = compare(&scenario, &methods, |m, output, rows| {
        write_run(output, &out.join(m.name()))?;
        // Keep what exists so far on disk, whatever happens to the next method.
        write_json(&out.join("compare.json"), &rows)?;
        write_with(&out.join("compare.csv"), |w| Ok(write_csv(rows, w)?))?;
        anyhow::Ok(())
    })?;
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(());
    }
    outln!(
        "{}: {} methods, n = {}, x0 = {:?}, {} s",
        scenario.name,
        rows.len(),
        scenario.inputs(),
        scenario.plant.x0,
        scenario.t_end_s
    );
    print_table(&rows, scenario.metrics.tolerance);
    outln!(
        "  wrote {}/compare.csv, compare.json, <method>/trace.csv",
        out.display()
    );
    for r in &rows {
        for w in &r.warnings {
            eprintln!("warning: {}: {w}", r.method);
        }
    }
    Ok(())
}

fn opt(v: Option<f64>) -> String {
    v.map_or_else(|| "-".to_string(), fmt_num)
}

fn print_table(rows: &[Row], tolerance: f64) {
    outln!(
        "  {:<19} {:>10} {:>10} {:>11} {:>11} {:>11} {:>11} {:>10}",
        "method",
        "reach [s]",
        "first [s]",
        "err final",
        "resid y",
        "resid x",
        "effort",
        "steps/s"
    );
    for r in rows {
        outln!(
            "  {:<19} {:>10} {:>10} {:>11} {:>11} {:>11} {:>11} {:>10.3e}",
            r.method,
            opt(r.reach_time),
            opt(r.first_reach_time),
            opt(r.error_final),
            fmt_num(r.residual_y),
            fmt_num(r.residual_x),
            fmt_num(r.control_effort),
            r.steps_per_second
        );
    }
    outln!(
        "  reach: ||x - x*|| < {tolerance} from then on; first: first time below it; resid: peak-to-peak over the tail; effort: integral of sum |u_i|"
    );
}
