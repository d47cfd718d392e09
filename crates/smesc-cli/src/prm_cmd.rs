//! `smesc prm`: the parabolic recurrence method of thesis ch. 2.7 — the sector condition on a
//! grid, plots of the point map, and the map's prediction against a simulation.

use std::path::{Path, PathBuf};

use clap::{Args, ValueEnum};
use smesc_analysis::prm::grid::{self, GridReport};
use smesc_analysis::{Axis, Comparison, Reading, SectorGrid, SectorPoint, Spacing};
use smesc_lab::prm::{self, SimOptions, SimReport};

use crate::output::{ensure_dir, fmt_num, print_wrote, write_json};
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
    #[arg(long, value_name = "MIN:MAX:N", default_value = "0.1:10:100")]
    beta: String,
    /// mu' = mu / c^2 values, MIN:MAX:N[:log|:lin].
    #[arg(
        long = "mu-prime",
        value_name = "MIN:MAX:N",
        default_value = "0.001:1:100"
    )]
    mu_prime: String,
    /// chi values, MIN:MAX:N[:log|:lin]; each is also tested with the opposite sign unless
    /// --positive-chi-only.
    #[arg(long, value_name = "MIN:MAX:N", default_value = "1e-6:10:75")]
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
        println!("{}", serde_json::to_string_pretty(&analysis.report)?);
    } else {
        print_grid_report(&analysis.report);
        print_wrote(&written);
    }
    Ok(())
}

fn describe_axis(name: &str, a: &Axis) -> String {
    let sp = match a.spacing {
        Spacing::Log => "log",
        Spacing::Linear => "linear",
    };
    format!(
        "{name} {}..{} ({} {sp})",
        fmt_num(a.min),
        fmt_num(a.max),
        a.n
    )
}

fn fmt_range(r: (f64, f64)) -> String {
    format!("[{}, {}]", fmt_num(r.0), fmt_num(r.1))
}

fn fmt_point(p: &SectorPoint) -> String {
    format!(
        "beta = {}, mu' = {} (m = mu'/beta^2 = {}), chi = {}: F(chi) = {}, ratio {}",
        fmt_num(p.beta),
        fmt_num(p.mu_prime),
        fmt_num(p.m),
        fmt_num(p.chi),
        fmt_num(p.f_chi),
        p.ratio
    )
}

fn print_grid_report(r: &GridReport) {
    let s = &r.sector;
    let g = &s.grid;
    let reading = match r.reading {
        Reading::Corrected => "corrected reading of eq. 2.33 (beta x1')",
        Reading::AsPrinted => "eq. 2.33 as printed (beta x1'^2)",
    };
    println!("sector condition |F(chi)| < |chi| (eq. 2.37), {reading}");
    println!(
        "  grid: {}, {}, {}{}: {} points",
        describe_axis("beta", &g.beta),
        describe_axis("mu'", &g.mu_prime),
        describe_axis("chi", &g.chi),
        if g.both_signs { " and -chi" } else { "" },
        g.points()
    );
    let verdict = if s.holds { "HOLDS" } else { "DOES NOT HOLD" };
    println!(
        "  {verdict}: at {} of {} points where F is defined, and for {} of {} (beta, mu') pairs at every chi",
        s.holding, s.checked, s.pairs_holding, s.pairs
    );
    match &s.max_ratio {
        Some(p) => println!("  largest |F(chi)|/|chi| = {} at {}", p.ratio, fmt_point(p)),
        None => println!("  no point was checked"),
    }
    let within = |reg: &grid::Region| {
        println!(
            "    within beta {}, mu' {}, m {}, |chi| {}",
            fmt_range(reg.beta),
            fmt_range(reg.mu_prime),
            fmt_range(reg.m),
            fmt_range(reg.abs_chi)
        );
    };
    if s.failing == 0 {
        println!("  fails: nowhere on the grid");
    } else {
        println!("  fails at {} points", s.failing);
        r.failing_region.iter().for_each(within);
        for p in s.failures.iter().take(5) {
            println!("    e.g. {}", fmt_point(p));
        }
    }
    if s.undefined > 0 {
        println!(
            "  F undefined (eq. 2.33 has no real root) at {} points",
            s.undefined
        );
        r.undefined_region.iter().for_each(within);
    }
    if let (Some(a), Some(rel)) = (r.fixed_point_residual, r.fixed_point_relative_residual) {
        println!(
            "  fixed point x* = -mu'/(2 beta) (eq. 2.34): largest |f(x*) - x*| = {a:.3e} ({rel:.3e} of |x*|)"
        );
    }
    if let Some(e) = &r.example_fixed_point {
        println!(
            "  at beta = {}, mu' = {}: eq. 2.34 gives {}, the printed map's own fixed point is {}",
            e.beta,
            e.mu_prime,
            fmt_num(e.eq_2_34),
            e.fixed_point.map_or("none in [-1, 0]".into(), fmt_num)
        );
    }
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
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_comparison(name, &cmp);
        print_wrote(&written);
    }
    Ok(())
}

fn print_comparison(scenario: &str, c: &Comparison) {
    let e = &c.estimated;
    let p = &c.prediction;
    let m = &c.measured;
    let d = c.direction;
    println!(
        "{scenario}: parabolic recurrence against the run, direction x{d}, last {} sub-intervals ({} to {} s)",
        c.intervals.len(),
        fmt_num(c.intervals.first().map_or(f64::NAN, |i| i.t_start)),
        fmt_num(c.intervals.last().map_or(f64::NAN, |i| i.t_end)),
    );
    println!(
        "  from the run: rho = {} (mean |u{d}|), |e| = {} (at the switchings), r_dot = {}, c^2 = {} and x{d}* = {} (parabola fit), lambda = {}, mu = {}",
        fmt_num(e.rho),
        fmt_num(e.e_abs),
        fmt_num(e.r_dot),
        fmt_num(e.c2),
        fmt_num(e.x_opt),
        fmt_num(e.lambda),
        fmt_num(e.mu)
    );
    println!(
        "  map: b = lambda |e| + r_dot = {}, beta = b / (rho c^2) = {}, mu' = mu / c^2 = {}, m = mu'/beta^2 = {}",
        fmt_num(p.b),
        fmt_num(p.beta),
        fmt_num(p.mu_prime),
        fmt_num(p.m)
    );
    println!(
        "  limit-cycle turning points about x{d}*: measured {} / +{}, predicted +-{} (eq. 2.34): ratio {}",
        fmt_num(m.turning_points[0]),
        fmt_num(m.turning_points[1]),
        fmt_num(p.amplitude_x),
        fmt_num(c.amplitude_ratio)
    );
    match m.contraction_per_cycle {
        Some(k) => println!(
            "  contraction per cycle: measured {} (fit over {} pairs of successive turning points), predicted ((1-m)/(1+m))^2 = {}",
            fmt_num(k),
            m.contraction_pairs,
            fmt_num(p.contraction_per_cycle)
        ),
        None => println!(
            "  contraction per cycle: not measurable (no transient large enough), predicted {}",
            fmt_num(p.contraction_per_cycle)
        ),
    }
    if let Some(t) = m.period_s {
        println!(
            "  limit-cycle period: measured {} s, predicted 2 mu' / (beta rho) = {} s",
            fmt_num(t),
            fmt_num(p.period_s)
        );
    }
}
