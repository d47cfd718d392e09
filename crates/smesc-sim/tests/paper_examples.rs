//! The dynamic-map examples of the thesis authors' follow-up papers, on the thesis' ch. 4.5
//! scenario 2 plant (eq. 4.28) from rest (v(0) = -B^-1 A x(0): the open loop stays at
//! y = -7.15). The papers' own example matrices are not in the stored copies this project reads
//! (only their front matter is); both describe a two-input (or SISO), one-output LTI plant of
//! relative degree above one behind a quadratic map, as this one is (`docs/methods.md`).
//!
//! The runs are millions of RK4 steps: `cargo test --release -p smesc-sim --test paper_examples
//! -- --ignored`.

use std::path::PathBuf;

use smesc_sim::{run_method, Method, RunOptions, Scenario, Summary};

fn load(name: &str, sets: &[&str]) -> Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(format!("{name}.toml"));
    let s = Scenario::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
    let sets: Vec<_> = sets
        .iter()
        .map(|t| smesc_sim::overrides::parse_assignment(t).unwrap())
        .collect();
    s.with_overrides(&sets).unwrap_or_else(|e| panic!("{e}"))
}

fn summary(s: &Scenario, m: Method) -> Summary {
    run_method(s, m, RunOptions { record: false })
        .unwrap_or_else(|e| panic!("{m}: {e}"))
        .summary
}

/// arXiv 2405.15879: the monitoring function with a norm observer, time-scaled, reaches the
/// maximum of a dynamic map from any initial condition. On scenario 2 from rest with the
/// thesis' gains (rho_0 = 5), eta = 1e-3, Ts / eta, the observer (pole 2, weight 1, both times
/// eta) measured: ||z(60000 s)|| = 0.0099, y = 4.9999, first within 0.1 at 44,001 s and for good
/// from 54,006 s. Without the observer the same gains stall (y = 4.358, ||z|| = 0.84 at
/// 30,000 s), as `docs/plants.md` found: direction 2's DC gain (0.25 dh/dz1) is too weak for
/// rho = 5 to follow the ramp. The observer's loop settles at `rho = rho_0 lambda_o /
/// (lambda_o - c_o) = 10` while the search moves, which is enough here; the thesis-only recipe
/// needed rho = 20 by hand (`thesis-ch4-s2-recipe.toml`). At eta = 1e-2 and 3e-3 it does not
/// converge (y = -11.4 and -18.9 at 30,000 s): the quasi-static condition of ch. 4 fails there.
#[test]
#[ignore = "long: 6e6 RK4 steps; run with --release -- --ignored"]
fn paper_2405_15879_monitoring_observer_on_ch4_scenario_2_from_rest() {
    let s = load("paper-2405.15879-s2", &["t_end=60000.0"]);
    let r = summary(&s, Method::MonitoringObserver);
    let err = r.error_final.unwrap();
    assert!(
        err < 0.1 && r.y_final > 4.99,
        "||z|| = {err}, y = {}",
        r.y_final
    );
    assert!(r.reach_time.is_some(), "never within 0.1 for good");
    let plain = summary(&load("paper-2405.15879-s2", &[]), Method::Monitoring);
    assert!(
        plain.error_final.unwrap() > 0.5,
        "the ch. 2 controller with rho = 5 was measured to stall: {:?}",
        plain.error_final
    );
}

/// arXiv 2407.20805: periodic switching with cyclic search and time scaling, whose residual
/// the paper bounds by O(sqrt(eta) + eps). This is `periodic-switching` with `eta` (the thesis'
/// ch. 3 law and ch. 4 scaling; the method has no code of its own). Where it differs from the
/// paper: on scenario 2 from rest with the thesis' ch. 3.4 gains it does not converge for
/// eta = 1e-1 to 1e-3 (y at 10,000 s: -2973, -263, -233, -72, -5.9; the reference saturated at
/// y* = 5 does not help: -76, -44, -5.9 for 1e-2, 3e-3, 1e-3, and at 1e-3 over 40,000 s y falls
/// to -164). The reason measured here: the switching function slides on bands eps = 0.02 wide,
/// so the plant's lag in y, about rho eta |dh/dz| |G| tau (tau = 0.44 s, the plant's slowest
/// time constant, |G| up to 5, |dh/dz| about 6 at z(0)), must stay below eps: eta below about
/// 0.02 / (9.3 * 6 * 5 * 0.44) = 1.6e-4, an order of magnitude below where the monitoring
/// function works. At eta = 1e-4 it climbs: y(200,000 s) = 2.85 from -7.15, still below y* = 5
/// because the time-scaled ramp, 5e-5 per second, needs 243,000 s to get there.
#[test]
#[ignore = "long: 2e7 RK4 steps; run with --release -- --ignored"]
fn paper_2407_20805_periodic_switching_with_time_scaling_on_ch4_scenario_2_from_rest() {
    let s = load(
        "paper-2407.20805-s2",
        &[
            "controller.ramp_limit=5.0",
            "controller.eta=1e-3",
            "t_end=40000.0",
        ],
    );
    let r = summary(&s, Method::PeriodicSwitching);
    assert!(
        r.y_final < -7.15,
        "measured to lose the output at eta = 1e-3 (y = -164 at 40,000 s), got {}",
        r.y_final
    );
    let s = load(
        "paper-2407.20805-s2",
        &[
            "controller.ramp_limit=5.0",
            "controller.eta=1e-4",
            "t_end=200000.0",
        ],
    );
    let r = summary(&s, Method::PeriodicSwitching);
    assert!(
        r.y_final > 0.0,
        "below the quasi-static bound it climbs from the open loop's -7.15: y = {}",
        r.y_final
    );
}
