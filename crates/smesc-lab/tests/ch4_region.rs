//! The ch. 4.5 region of convergence with the gain rule of `smesc_lab::ch4::RegionRule`
//! (`docs/tuning.md`, "Chapter 4"): monitoring with the norm observer of arXiv 2405.15879 and
//! time scaling, from rest, on both scenarios of the thesis (eqs 4.23, 4.24), where the thesis'
//! gains do not converge from rest on scenario 1 (`docs/methods.md`: y = -3.77 at eta = 1e-3
//! after 60,000 s).

use std::path::Path;

use smesc_lab::ch4::{region, region_mu, RegionRule};
use smesc_sim::{run, RunOptions, Scenario};

/// The three initial states of the study, the plant at rest at each.
const STARTS: [[f64; 2]; 3] = [[3.0, -1.5], [-3.0, 1.5], [2.0, 2.0]];

/// The rule for scenario 1: `L = |grad h(3, -1.5)| |G column| = 7.26 * 1.118`, `tau = 1 s`
/// (poles -1 +- 1.73i), `|e|_max = 10 + 7.15` (the reference's saturation less the lowest `y`).
const RULE_1: RegionRule = RegionRule {
    rho0: 5.0,
    slope: 7.26 * 1.118,
    tau: 1.0,
    e_max: 17.15,
};

/// The rule for scenario 2: `|G column| = 11.18`, `tau = 1 / 2.25 s` (poles -2.25, -17.75).
const RULE_2: RegionRule = RegionRule {
    slope: 7.26 * 11.18,
    tau: 1.0 / 2.25,
    ..RULE_1
};

fn starts() -> Vec<Vec<f64>> {
    STARTS.iter().map(|z| z.to_vec()).collect()
}

fn scenario_2() -> Scenario {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper-2405.15879-s2.toml");
    Scenario::from_file(&path).unwrap()
}

/// Scenario 1 of the thesis (eq. 4.23) from rest: `scenarios/paper-2405.15879-s2.toml` with
/// its plant's `A` and `B`, and `sets` over that.
fn scenario_1(sets: &[(&str, toml::Value)]) -> Scenario {
    let parse = smesc_sim::overrides::parse_value;
    let mut all = vec![
        ("plant.a".to_string(), parse("[[0.0,1.0],[-4.0,-2.0]]")),
        ("plant.b".to_string(), parse("[[1.0,0.0],[0.0,1.0]]")),
    ];
    all.extend(sets.iter().map(|(k, v)| ((*k).to_string(), v.clone())));
    scenario_2().with_overrides(&all).unwrap()
}

#[test]
fn the_rule_is_the_quasi_static_and_the_switching_interval_conditions() {
    // mu = 1.25 eta rho_0 L tau: one lag of the scaled gain moves y by mu / 1.25.
    let mu = region_mu(5e-3, 5.0, 8.117, 1.0);
    assert!((mu - 1.25 * 5e-3 * 5.0 * 8.117).abs() < 1e-15);
    assert!((RULE_1.mu(5e-3) - 1.25 * 5e-3 * 5.0 * 7.26 * 1.118).abs() < 1e-15);
    // lambda = 1.25 rho_0 L / |e|_max, so mu / (eta lambda |e|_max) = tau: 2.958 for scenario 1;
    // scenario 2's 29.6 is above the thesis' 20, which it keeps.
    let lambda = RULE_1.lambda();
    assert!((lambda - 1.25 * 5.0 * 7.26 * 1.118 / 17.15).abs() < 1e-12);
    let interval = RULE_1.mu(2e-3) / (2e-3 * lambda * RULE_1.e_max);
    assert!((interval - RULE_1.tau).abs() < 1e-12);
    assert_eq!(RULE_2.lambda(), RegionRule::LAMBDA_MAX);
}

/// Scenario 1 from rest with the rule at eta = 2e-3, `t_end = 60 / eta`: every start ends in
/// the same limit cycle around z* (global convergence), which stays within 0.1 over the last
/// fifth of the run; the band rule with the settling time and the thesis' `lambda = 20` ran away
/// from (2, 2) at every eta.
#[test]
fn scenario_1_from_rest_stays_within_0_1_from_every_start_at_eta_2e_3_with_the_rule() {
    let s1 = scenario_1(&[]);
    let points = region(&s1, &[2e-3], &starts(), &RULE_1, 60.0).unwrap();
    for p in &points {
        eprintln!("{p:?}");
        // Measured: largest ||z|| over the last fifth 0.0424 from all three, final 0.032.
        assert!(p.tail_max.unwrap() < 0.1, "{p:?}");
        assert!(p.y_final > 4.99, "{p:?}");
    }
    let tails: Vec<f64> = points.iter().map(|p| p.tail_max.unwrap()).collect();
    let spread = tails.iter().copied().fold(f64::MIN, f64::max)
        - tails.iter().copied().fold(f64::MAX, f64::min);
    assert!(spread < 0.005, "{tails:?}");
}

/// Scenario 2 from rest with the rule at eta = 1e-3, `t_end = 240 / eta`: every start reaches
/// the same limit cycle around z*, but it reaches 0.18, not within 0.1. Why (docs/tuning.md):
/// with `lambda` at the switching-interval bound, the cycle's reach in z is about
/// `eta |e|_max tau rho |G| / (2 |e_ss|)` whatever `mu` is, 0.085 here by that estimate, and
/// scenario 2's DC gain `|G| = 11.18` is ten times scenario 1's.
#[test]
fn scenario_2_from_rest_ends_in_a_cycle_of_0_18_around_z_star_at_eta_1e_3_with_the_rule() {
    let points = region(&scenario_2(), &[1e-3], &starts(), &RULE_2, 240.0).unwrap();
    for p in &points {
        eprintln!("{p:?}");
        // Measured: 0.1797, 0.1789, 0.1798; y = 4.999.
        let reach = p.tail_max.unwrap();
        assert!(reach > 0.1 && reach < 0.25, "{p:?}");
        assert!(p.y_final > 4.99, "{p:?}");
    }
}

/// Why the search runs away from rest at z0 = (2, 2) with the thesis' `lambda = 20`
/// (docs/tuning.md, "Chapter 4"). There the input theta_1 starts at its directional extremum
/// (dy/dtheta_1 = -0.14 through the DC gain), so the sliding condition fails and the monitoring
/// function switches every `mu / (eta lambda |e|)` s, about 0.85 s with lambda = 20, |e| = 12 (the
/// reference saturated at 10) and the band of the settling time (mu = 0.406 at eta = 2e-3):
/// shorter than the plant's settling time (4 s), so the measured y answers the direction before
/// the last switching, the sign estimate comes out inverted, and the search walks downhill. With
/// lambda = 5 the interval is four times as long and the same run converges.
#[test]
fn from_2_2_a_switching_interval_shorter_than_the_settling_time_runs_away() {
    let eta = 2e-3;
    let mu = region_mu(eta, 5.0, 7.26 * 1.118, 4.0);
    let run_with = |lambda: f64| {
        let s = scenario_1(&[
            ("controller.lambda", toml::Value::Float(lambda)),
            ("controller.eta", toml::Value::Float(eta)),
            ("controller.mu", toml::Value::Float(mu)),
            ("t_end", toml::Value::Float(60.0 / eta)),
            ("plant.z0", smesc_sim::overrides::parse_value("[2.0, 2.0]")),
        ]);
        run(&s, RunOptions { record: false }).unwrap().summary
    };
    let thesis = run_with(20.0);
    let slower = run_with(5.0);
    eprintln!("lambda = 20: {thesis:?}\nlambda = 5: {slower:?}");
    // Measured: y = -17.24, ||z - z*|| = 4.73 after 30,000 s.
    assert!(thesis.y_final < -10.0, "{thesis:?}");
    // Measured: ||z - z*|| = 0.073 and y = 4.995 at the end, first within 0.1 at 10,436 s (it
    // leaves the 0.1 ball until 29,911 s): as from (3, -1.5) and (-3, 1.5), 0.072 and 0.073.
    assert!(slower.error_final.unwrap() < 0.1, "{slower:?}");
    assert!(slower.y_final > 4.98);
}

/// The region figure draws one line per scenario and initial state, leaves out the runs without
/// a finite final error, and writes both formats.
#[test]
fn the_region_plot_is_written() {
    use smesc_lab::ch4::{plot_region, RegionPoint};
    let point = |eta: f64, z0: [f64; 2], err: Option<f64>| RegionPoint {
        eta,
        z0: z0.to_vec(),
        mu: RULE_1.mu(eta),
        lambda: RULE_1.lambda(),
        error_final: err,
        tail_max: None,
        y_final: 4.9,
        first_reach_time: None,
        reach_time: None,
    };
    let one = [
        point(1e-3, [3.0, -1.5], Some(0.058)),
        point(5e-3, [3.0, -1.5], Some(0.0095)),
        point(1e-2, [3.0, -1.5], Some(0.30)),
        point(1e-3, [2.0, 2.0], None),
        point(1e-2, [2.0, 2.0], Some(f64::NAN)),
    ];
    let dir = std::env::temp_dir().join(format!("smesc-lab-region-{}", std::process::id()));
    let written = plot_region(&[("scenario 1", &one)], 0.1, &dir, "region").unwrap();
    assert_eq!(written.len(), 2, "{written:?}");
    for f in &written {
        let bytes = std::fs::metadata(f).unwrap().len();
        assert!(bytes > 1000, "{}: {bytes} bytes", f.display());
    }
    let svg = std::fs::read_to_string(dir.join("region.svg")).unwrap();
    assert!(
        svg.contains("z0 = (3, -1.5)"),
        "the line of the start that has points"
    );
    assert!(svg.contains("tolerance 0.1"));
    assert!(
        !svg.contains("z0 = (2, 2)"),
        "a start without a finite error has no line"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
