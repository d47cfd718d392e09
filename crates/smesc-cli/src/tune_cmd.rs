//! `smesc tune`: the sliding-mode gains from what is known before the first run.

use std::io::Write;
use std::path::PathBuf;

use clap::Args;
use smesc_lab::tune::{tune_scenario, tuned_scenario, Request, DEFAULT_RESOLUTION};
use smesc_sim::Method;

use crate::output::write_with;
use crate::run_cmd::{load, Sets};

/// Choose rho, the band (epsilon or mu), the ramp, lambda, the period and a free dt from the
/// theory's conditions, and say which condition gave each.
///
/// Given the input box, a bound on |dh/dx_i| (or a probe of the scenario's map that estimates
/// it), the noise std, the plant's settling time and the sampling period: the band sits above
/// the noise (8 sigma), rho keeps rho |dh/dx_i| tau below the band (tau = dt, or the settling
/// time of a plant with dynamics), the ramp keeps the sliding condition over most of the box,
/// the period lets each input cross half the box; for the switching laws rho (and, if need be,
/// the band) is lowered so that the limit cycle's distance from x* in n inputs,
/// sqrt(n) rho band / (ramp + lambda), stays within the scenario's [metrics] tolerance, as far
/// as the sliding condition and the noise band allow; with --basin, the ramp is slowed so the
/// monitoring function's oscillation stays wider than a local basin. The settings are checked
/// against every condition before they are printed (a tuning that fails one exits 2 with the
/// condition and its numbers); the file's other keys are listed as kept or removed (a
/// ramp_limit the probe contradicts, a modulation, a time scaling). With --method hybrid the
/// search is coarse (its band from the box and the bound, its cycle a sixth of the box), and
/// the rule adds bounded ES's oscillation_size and gain and the detector's settle_range.
/// docs/tuning.md.
///
/// Example: smesc tune scenarios/successors-ch2.8.toml --box=-1.5:1.5 --probe 5 --write tuned.toml
#[derive(Debug, Args)]
pub(crate) struct TuneArgs {
    /// The scenario file (TOML): its plant is probed, its dt and noise are the defaults.
    scenario: PathBuf,
    /// The method to tune: periodic-switching, salamah-ozguner, monitoring,
    /// monitoring-observer or hybrid [default: periodic-switching; monitoring with --basin].
    #[arg(long)]
    method: Option<Method>,
    /// The input box, MIN:MAX for every input or MIN:MAX,MIN:MAX,... one per input (e.g.
    /// --box -2:2) [default: the scenario's controller lower/upper].
    #[arg(long = "box", value_name = "MIN:MAX", allow_hyphen_values = true)]
    bounds: Option<String>,
    /// A bound L on |dh/dx_i| over the box; without it the map is probed.
    #[arg(long, value_name = "L")]
    grad_bound: Option<f64>,
    /// Probe the map on this many points per input (corners included), two more measurements
    /// per input at each for the central differences [default: 5 when no --grad-bound, up to
    /// five inputs; from six on, a Latin hypercube of 3125 points, fewer above 399 inputs: a
    /// probe takes at most 2,500,000 measurements].
    #[arg(long, value_name = "POINTS")]
    probe: Option<usize>,
    /// Standard deviation of the measurement noise [default: the scenario's noise.std, or 0].
    #[arg(long, value_name = "STD")]
    noise: Option<f64>,
    /// Settling time of the plant (s); 0 for a static map.
    #[arg(long, value_name = "SECONDS", default_value_t = 0.0)]
    settling_time: f64,
    /// The sampling period is free: the rule chooses dt (otherwise the scenario's dt is kept).
    #[arg(long)]
    free_dt: bool,
    /// The band (epsilon or mu) wanted when the noise does not set it.
    #[arg(long, value_name = "BAND", default_value_t = DEFAULT_RESOLUTION)]
    resolution: f64,
    /// Pass local basins up to this width (the successors' rule; monitoring only).
    #[arg(long, value_name = "WIDTH")]
    basin: Option<f64>,
    /// Print the tuning as JSON on stdout.
    #[arg(long)]
    json: bool,
    /// Write the scenario with the tuned gains to this file.
    #[arg(long, value_name = "FILE")]
    write: Option<PathBuf>,
    #[command(flatten)]
    sets: Sets,
}

pub(crate) fn run(args: &TuneArgs) -> anyhow::Result<()> {
    let scenario = load(&args.scenario, &args.sets)?;
    let request = Request {
        method: args.method,
        bounds: (args.bounds.as_deref())
            .map(|b| crate::vocab::parse_box(b, scenario.inputs()))
            .transpose()?,
        grad_bound: args.grad_bound,
        probe: args.probe,
        noise: args.noise,
        settling_time: args.settling_time,
        free_dt: args.free_dt,
        resolution: args.resolution,
        basin: args.basin,
    };
    let mut report = tune_scenario(&scenario, &request)?;
    if let Some(path) = &args.write {
        let text = tuned_scenario(&scenario, &report.tuning)?;
        report.wrote = Some(write_with(path, |w| Ok(w.write_all(text.as_bytes())?))?);
    }
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        out!(
            "{}",
            report.text(&|f| crate::vocab::lab_flag(f).to_string())
        );
    }
    Ok(())
}
