//! The ch. 4.5 region of convergence from rest with the gain rule of `docs/tuning.md`
//! (`smesc_lab::ch4::RegionRule`: `mu` from the plant's lag, `lambda` from the switching
//! interval): `cargo run --release -p smesc-lab --example ch4_region [-- OUT_DIR]` (default
//! `out/ch4-region`).
//!
//! Runs both thesis scenarios (eq. 4.23 and eq. 4.24) with the monitoring function and the norm
//! observer of arXiv 2405.15879 (`scenarios/paper-2405.15879-s2.toml`, scenario 1 through
//! overrides of `plant.a` and `plant.b`) at every `eta` from 1e-3 to 1e-2 and from the three
//! initial states, for `60 / eta` s each; writes `region.csv` (one row per run) and
//! `region.png` / `region.svg` (the largest `||z - z*||` over the last fifth of each run against
//! `eta`), and prints the table.

use std::io::Write;
use std::path::PathBuf;

use smesc_lab::ch4::{plot_region, region, RegionPoint, RegionRule};
use smesc_sim::overrides::parse_value;
use smesc_sim::Scenario;

/// The time-scaling factors of the study.
const ETAS: [f64; 7] = [1e-3, 1.5e-3, 2e-3, 3e-3, 5e-3, 7e-3, 1e-2];
/// `t_end = HORIZON / eta`.
const HORIZON: f64 = 240.0;
/// The thesis' unscaled monitoring gain.
const RHO0: f64 = 5.0;
/// `|grad h(3, -1.5)|`.
const GRAD: f64 = 7.26;
/// The largest `|y - r|`: the reference's saturation, 10, less the lowest `y` at rest, -7.15.
const E_MAX: f64 = 17.15;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args()
        .nth(1)
        .map_or_else(|| PathBuf::from("out/ch4-region"), PathBuf::from);
    std::fs::create_dir_all(&out)?;
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios");
    let s2 = Scenario::from_file(std::path::Path::new(&format!(
        "{root}/paper-2405.15879-s2.toml"
    )))?;
    let s1 = s2.with_overrides(&[
        ("plant.a".into(), parse_value("[[0.0,1.0],[-4.0,-2.0]]")),
        ("plant.b".into(), parse_value("[[1.0,0.0],[0.0,1.0]]")),
    ])?;
    let z0s = [vec![3.0, -1.5], vec![-3.0, 1.5], vec![2.0, 2.0]];
    // L = |grad h(z0)| times the largest column norm of the DC gain; tau the slowest time
    // constant: poles -1 +- 1.73i (scenario 1), -2.25 and -17.75 (scenario 2).
    let rule = |slope: f64, tau: f64| RegionRule {
        rho0: RHO0,
        slope,
        tau,
        e_max: E_MAX,
    };
    let p1 = region(&s1, &ETAS, &z0s, &rule(GRAD * 1.118, 1.0), HORIZON)?;
    let p2 = region(&s2, &ETAS, &z0s, &rule(GRAD * 11.18, 1.0 / 2.25), HORIZON)?;

    let mut csv = std::fs::File::create(out.join("region.csv"))?;
    writeln!(
        csv,
        "scenario,eta,z0_1,z0_2,mu,error_final,y_final,first_reach_time,reach_time,lambda,tail_max"
    )?;
    println!(
        "{:<10} {:>7} {:>12} {:>7} {:>10} {:>10} {:>8} {:>12}",
        "scenario", "eta", "z0", "mu", "|z - z*|", "tail max", "y_end", "reach (s)"
    );
    let cell = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
    for (name, points) in [("1", &p1), ("2", &p2)] {
        for p in points.iter() {
            let RegionPoint {
                eta,
                z0,
                mu,
                y_final,
                ..
            } = p;
            writeln!(
                csv,
                "{name},{eta},{},{},{mu},{},{y_final},{},{},{},{}",
                z0[0],
                z0[1],
                cell(p.error_final),
                cell(p.first_reach_time),
                cell(p.reach_time),
                p.lambda,
                cell(p.tail_max)
            )?;
            println!(
                "{:<10} {:>7.1e} {:>12} {:>7.3} {:>10.4} {:>10.4} {:>8.3} {:>12}",
                name,
                eta,
                format!("({}, {})", z0[0], z0[1]),
                mu,
                p.error_final.unwrap_or(f64::NAN),
                p.tail_max.unwrap_or(f64::NAN),
                y_final,
                p.reach_time.map_or("-".into(), |t| format!("{t:.0}"))
            );
        }
    }
    let written = plot_region(
        &[("scenario 1", &p1), ("scenario 2", &p2)],
        0.1,
        &out,
        "region",
    )?;
    for f in written {
        println!("wrote {}", f.display());
    }
    println!("wrote {}", out.join("region.csv").display());
    Ok(())
}
