//! `smesc prm`: the parabolic recurrence method of thesis ch. 2.7 — the sector condition on a
//! grid, plots of the point map, and the map's prediction against a simulation.

use std::path::{Path, PathBuf};

use clap::{Args, ValueEnum};
use smesc_analysis::{Axis, Reading, SectorGrid, Spacing};
use smesc_lab::prm::{self, SimOptions, SimReport};

use crate::output::{ensure_dir, print_wrote, write_json};
use crate::words::Words;
use crate::InputError;

/// The parabolic recurrence method (thesis ch. 2.7): check the sector condition, or compare the
/// map's prediction with a simulation.
///
/// Near a directional maximum y~ = c^2 x~^2, and the sign switchings of the monitoring-function
/// controller map a turning point P1 to P1' (eq. 2.32) and P1' to P2 (eq. 2.33). The map's fixed
/// point is x* = -mu'/(2 beta) (eq. 2.34), and it is globally attractive if |F(chi)| < |chi| for
/// all chi != 0 (eq. 2.37), F(chi) = f(chi + x*) - x*. The thesis checked this by plots only.
///
/// Without --compare-sim: checks eq. 2.37 on the grid of (beta, mu', chi) given by --beta,
/// --mu-prime and --chi (each MIN:MAX:N, optionally :log or :lin), prints where it holds, the
/// largest ratio |F(chi)|/|chi| and where it fails, and writes DIR/prm.json with plots of F
/// (DIR/prm_F) and of the ratio (DIR/prm_ratio). An axis may have at most 10^6 points and the
/// grid at most 10^8 (both signs of chi counted); a larger one is refused before any work.
///
/// Eq. 2.33 as printed has `beta x1'^2` in its last bracket; with that reading eq. 2.34 is not a
/// fixed point. The default, --reading corrected, uses `beta x1'` (what the derivation of the
/// leftward leg gives); --reading as-printed keeps the printed term for comparison.
///
/// With --compare-sim SCENARIO (a monitoring-function scenario): runs it at full resolution,
/// takes the last sub-intervals of one search direction, measures the turning points of x_i
/// about the directional optimum and their contraction per cycle, estimates c, |e|, r_dot and
/// rho from the run, and compares with the map's prediction, beta = b / (rho c^2),
/// b = lambda |e| + r_dot, mu' = mu / c^2.
///
/// Examples: smesc prm --beta 0.1:10:50 --mu-prime 0.001:1:50 --chi 1e-6:10:60;
/// smesc prm --compare-sim scenarios/thesis-fig-2.8.toml
#[derive(Debug, Args)]
pub(crate) struct PrmArgs {
    /// beta = b / (rho c^2) values, MIN:MAX:N[:log|:lin].
    #[arg(
        long,
        value_name = "MIN:MAX:N",
        default_value = "0.1:10:100",
        allow_hyphen_values = true
    )]
    beta: String,
    /// mu' = mu / c^2 values, MIN:MAX:N[:log|:lin].
    #[arg(
        long = "mu-prime",
        value_name = "MIN:MAX:N",
        default_value = "0.001:1:100",
        allow_hyphen_values = true
    )]
    mu_prime: String,
    /// chi values, MIN:MAX:N[:log|:lin]; each is also tested with the opposite sign unless
    /// --positive-chi-only.
    #[arg(
        long,
        value_name = "MIN:MAX:N",
        default_value = "1e-6:10:75",
        allow_hyphen_values = true
    )]
    chi: String,
    /// Spacing of the axes that do not give their own: log or linear.
    #[arg(long, value_name = "log|linear", default_value = "log", value_parser = Words::<SpacingArg>::new())]
    spacing: SpacingArg,
    /// Test only the chi values given, not also their negatives.
    #[arg(long)]
    positive_chi_only: bool,
    /// Which eq. 2.33: corrected (beta x1') or as-printed (beta x1'^2).
    #[arg(long, value_name = "corrected|as-printed", default_value = "corrected", value_parser = Words::<ReadingArg>::new())]
    reading: ReadingArg,
    /// List at most this many failing points.
    #[arg(long, value_name = "N", default_value_t = 20)]
    max_failures: usize,
    /// Compare the map's prediction with a run of this monitoring-function scenario instead of
    /// checking the grid.
    #[arg(long, value_name = "SCENARIO")]
    compare_sim: Option<PathBuf>,
    /// With --compare-sim: the search direction to analyse (1-based).
    #[arg(long, value_name = "I", default_value_t = 1)]
    direction: usize,
    /// With --compare-sim: how many of the last complete sub-intervals of that direction.
    #[arg(long, value_name = "K", default_value_t = 3)]
    intervals: usize,
    /// Output folder for prm.json (or prm_sim.json) and the plots.
    #[arg(long, value_name = "DIR", default_value = "out/prm")]
    out: PathBuf,
    /// Print the report as JSON on stdout instead of the human summary.
    #[arg(long)]
    json: bool,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum SpacingArg {
    Log,
    #[value(alias = "lin")]
    Linear,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum ReadingArg {
    Corrected,
    AsPrinted,
}

fn input(msg: String) -> anyhow::Error {
    InputError(anyhow::anyhow!(msg)).into()
}

/// The grid the flags describe, refused (exit 2) if malformed or over the size caps of
/// `smesc_analysis::MAX_AXIS_POINTS` and `MAX_GRID_POINTS`, before anything is evaluated.
fn sector_grid(args: &PrmArgs) -> anyhow::Result<SectorGrid> {
    let spacing = match args.spacing {
        SpacingArg::Log => Spacing::Log,
        SpacingArg::Linear => Spacing::Linear,
    };
    let axis = |name: &str, text: &str| {
        Axis::parse_spec(text, spacing).map_err(|why| {
            input(format!(
                "--{name} {text}: {why} (expected MIN:MAX:N[:log|:lin])"
            ))
        })
    };
    let beta = axis("beta", &args.beta)?;
    let mu_prime = axis("mu-prime", &args.mu_prime)?;
    let chi = axis("chi", &args.chi)?;
    if beta.min <= 0.0 || mu_prime.min <= 0.0 {
        return Err(input("beta and mu' must be > 0 on the whole grid".into()));
    }
    let grid = SectorGrid {
        beta,
        mu_prime,
        chi,
        both_signs: !args.positive_chi_only,
        reading: match args.reading {
            ReadingArg::Corrected => Reading::Corrected,
            ReadingArg::AsPrinted => Reading::AsPrinted,
        },
        max_failures: args.max_failures,
    };
    grid.validate().map_err(|e| {
        let (b, m, c) = (&args.beta, &args.mu_prime, &args.chi);
        input(format!("--beta {b} --mu-prime {m} --chi {c}: {e}"))
    })?;
    Ok(grid)
}

pub(crate) fn run(args: &PrmArgs) -> anyhow::Result<()> {
    if let Some(path) = &args.compare_sim {
        return compare_sim(args, path);
    }
    let grid = sector_grid(args)?;
    ensure_dir(&args.out)?;
    let analysis = prm::sector(&grid)?;
    let mut written = vec![write_json(&args.out.join("prm.json"), &analysis.report)?];
    written.extend(prm::plot_map(&analysis.curves, &args.out)?);
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&analysis.report)?);
    } else {
        out!("{}", prm::GridText(&analysis.report));
        print_wrote(&written);
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// The map against a simulation.

fn compare_sim(args: &PrmArgs, path: &Path) -> anyhow::Result<()> {
    let scenario = crate::run_cmd::load(path, &crate::run_cmd::Sets::default())?;
    let opts = SimOptions {
        direction: args.direction,
        intervals: args.intervals,
    };
    ensure_dir(&args.out)?;
    let cmp = prm::compare_sim(&scenario, opts)?;
    let name = &scenario.name;
    let report = SimReport {
        scenario: name,
        comparison: &cmp,
    };
    let mut written = vec![write_json(&args.out.join("prm_sim.json"), &report)?];
    written.extend(prm::plot_turning_points(name, &cmp, &args.out)?);
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        out!(
            "{}",
            prm::ComparisonText {
                scenario: name,
                comparison: &cmp
            }
        );
        print_wrote(&written);
    }
    Ok(())
}
