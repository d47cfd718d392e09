//! `smesc scaling`: how the residual oscillation around the optimum scales with a parameter
//! (`smesc_lab::scaling`).

use std::path::{Path, PathBuf};

use clap::Args;
use smesc_lab::scaling::{self, Saturation, ScalingOptions};

use smesc_sim::scenario::folder_safe;

use crate::output::{ensure_dir, print_wrote, write_json, write_with};
use crate::words::Words;

/// Measure the residual oscillation for several values of one parameter and fit a power law.
///
/// Runs the scenario once per value of --param, takes the residual peak-to-peak of y and of
/// each x_i over the tail of the run (the summary's residual, the last metrics.tail_fraction of
/// the run, 0.2 by default), fits ptp = C value^k on a log-log scale, and prints the exponent k
/// with r^2. Writes DIR/scaling.csv, DIR/scaling.json and the log-log plots DIR/scaling_y and
/// DIR/scaling_x (measured points, fitted line, and the slope the thesis claims).
///
/// The thesis claims O(mu^2) for the monitoring function (Theorem 1) and O(epsilon) for periodic
/// switching (ch. 3.4). --saturation off removes controller.ramp_limit (the reference then
/// keeps rising, so |e| grows); --saturation both runs with and without it.
///
/// Examples: smesc scaling scenarios/thesis-fig-2.8.toml --param mu --values 0.025,0.05,0.1,0.2;
/// smesc scaling scenarios/thesis-fig-3.2.toml --param epsilon --values 0.005,0.01,0.02,0.04
#[derive(Debug, Args)]
pub(crate) struct ScalingArgs {
    /// The scenario file (TOML).
    scenario: PathBuf,
    /// The parameter: mu, epsilon (or eps), or any dotted scenario key (controller.rho, dt).
    #[arg(long, value_name = "NAME")]
    param: String,
    /// Comma-separated values of the parameter (at least two, all > 0).
    #[arg(
        long,
        value_name = "V1,V2,...",
        value_delimiter = ',',
        num_args = 1..,
        allow_negative_numbers = true
    )]
    values: Vec<f64>,
    /// The reference's saturation: as-written (the scenario's), off (controller.ramp_limit
    /// removed), or both.
    #[arg(long, value_name = "as-written|off|both", default_value = "as-written", value_parser = Words::<Saturation>::new())]
    saturation: Saturation,
    /// Shorthand for --saturation off.
    #[arg(long, conflicts_with = "saturation")]
    no_saturation: bool,
    /// Override the scenario's t_end (s).
    #[arg(long, value_name = "SECONDS")]
    t_end: Option<f64>,
    /// Override metrics.tail_fraction, the final fraction of the run the residual is taken over.
    #[arg(long, value_name = "F")]
    tail_fraction: Option<f64>,
    #[command(flatten)]
    sets: crate::run_cmd::Sets,
    /// Output folder [default: out/scaling-<scenario name>-<param>].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Print the report as JSON on stdout instead of the table.
    #[arg(long)]
    json: bool,
}

pub(crate) fn run(args: &ScalingArgs) -> anyhow::Result<()> {
    let base = crate::run_cmd::load(&args.scenario, &args.sets)?;
    let opts = ScalingOptions {
        param: args.param.clone(),
        values: args.values.clone(),
        saturation: if args.no_saturation {
            Saturation::Off
        } else {
            args.saturation
        },
        t_end: args.t_end,
        tail_fraction: args.tail_fraction,
    };
    let dir = args.out.clone().unwrap_or_else(|| {
        let (name, param) = (base.folder_name(), folder_safe(&args.param));
        Path::new("out").join(format!("scaling-{name}-{param}"))
    });
    ensure_dir(&dir)?;
    let report = scaling::study(&base, &opts)?;
    let n = base.inputs();
    let mut written = vec![
        write_with(&dir.join("scaling.csv"), |w| {
            Ok(scaling::write_csv(&report, n, w)?)
        })?,
        write_json(&dir.join("scaling.json"), &report)?,
    ];
    written.extend(scaling::plot(&report, &dir)?);
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        out!("{}", scaling::ReportText { report: &report, n });
        print_wrote(&written);
    }
    Ok(())
}
