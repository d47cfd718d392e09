//! The methods beyond the thesis as scenario methods: their keys, their errors, and how they do
//! on the thesis' ch. 2.8 map and on the quartic with a local minimum (`docs/methods.md` quotes
//! these numbers; they feed the tuning rule).

use std::path::PathBuf;

use smesc_sim::{run_method, ControllerSpec, Method, RunOptions, Scenario, Summary};

fn scenario_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(format!("{name}.toml"))
}

fn load_with(name: &str, from: &str, to: &str) -> Scenario {
    let path = scenario_path(name);
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains(from), "{name} has no `{from}`");
    Scenario::from_toml(&text.replace(from, to), &path.display().to_string())
        .unwrap_or_else(|e| panic!("{e}"))
}

fn summary(s: &Scenario, m: Method) -> Summary {
    run_method(s, m, RunOptions { record: false })
        .unwrap_or_else(|e| panic!("{m}: {e}"))
        .summary
}

const NEW: [Method; 4] = [
    Method::MonitoringObserver,
    Method::GradientUnitVector,
    Method::NewtonUnitVector,
    Method::BoundedEs,
];

#[test]
fn the_new_methods_are_registered_by_name() {
    for (m, name) in NEW.into_iter().zip([
        "monitoring-observer",
        "gradient-unit-vector",
        "newton-unit-vector",
        "bounded-es",
    ]) {
        assert_eq!(Method::parse(name), Ok(m));
        assert_eq!(m.name(), name);
        assert!(Method::ALL.contains(&m));
    }
    assert!(Method::MonitoringObserver.is_sliding_mode());
    assert!(!Method::BoundedEs.is_sliding_mode());
    assert_eq!(Method::BoundedEs.signal_name(), "phase");
    assert_eq!(Method::NewtonUnitVector.signal_name(), "grad_norm");
    // The first five keep their places, so tables and golden runs that list them are unchanged.
    assert_eq!(Method::ALL[4], Method::Newton);
}

#[test]
fn bad_keys_of_the_new_methods_name_the_key() {
    for (table, key, value) in [
        ("bounded-es", "decay", "2.0"),
        ("bounded-es", "oscillation_size", "-1.0"),
        ("bounded-es", "frequency_high", "1e9"),
        ("monitoring-observer", "observer_gain", "5.0"),
        ("newton-unit-vector", "gain", "-1.0"),
    ] {
        let text = std::fs::read_to_string(scenario_path("successors-ch2.8")).unwrap();
        let text = text.replace(
            &format!("[controller.{table}]"),
            &format!("[controller.{table}]\n{key} = {value}"),
        );
        let text = text.replace(
            "method = \"monitoring-observer\"",
            &format!("method = \"{table}\""),
        );
        let err = match Scenario::from_toml(&text, "successors-ch2.8.toml") {
            Err(e) => e.to_string(),
            Ok(s) => s
                .controller_spec(s.method)
                .err()
                .map(|e| e.to_string())
                .unwrap_or_default(),
        };
        assert!(
            err.contains(&format!("controller.{table}.{key}")) || err.contains(key),
            "{table}.{key} = {value}: {err}"
        );
    }
    let text = std::fs::read_to_string(scenario_path("successors-ch2.8")).unwrap();
    let text = text.replace(
        "[controller.bounded-es]",
        "[controller.bounded-es]\nrho = 2.0",
    );
    let err = Scenario::from_toml(&text, "x.toml")
        .unwrap_err()
        .to_string();
    assert!(err.contains("controller.bounded-es.rho"), "{err}");
}

#[test]
fn scenario_defaults_are_the_cores() {
    let s = load_with("successors-ch2.8", "t_end = 20.0", "t_end = 1.0");
    let Ok(ControllerSpec::BoundedEs(b)) = s.controller_spec(Method::BoundedEs) else {
        panic!("bounded-es spec")
    };
    // Xopt's ten steps per period of the fastest dither at the scenario's dt.
    assert_eq!(
        b.frequency_high_rad_s,
        2.0 * std::f64::consts::PI / (10.0 * 1e-4)
    );
    assert_eq!(b.oscillation_size, 0.02);
    let Ok(ControllerSpec::NewtonUnitVector(n)) = s.controller_spec(Method::NewtonUnitVector)
    else {
        panic!("newton-unit-vector spec")
    };
    assert_eq!(n.config.gradient_lowpass, Some(10.0));
    assert_eq!(n.config.gain, 0.5);
}

/// `(reach time, final error)` of every new method from the thesis' three initial conditions
/// (Fig. 2.6) on the ch. 2.8 map, dt = 1e-4, 20 s, with the tuning of `successors-ch2.8.toml`.
/// The reach time is the time from which the plant input (for the dither methods including its
/// dither) stays within 0.1 of x*. Measured, from (-1.5, -1.5), (-1.5, 1.5), (1.5, 1.5):
/// monitoring-observer 19.99, 19.99, 19.99 s (final error 0.091-0.094: the observer doubles the
/// gain, `rho = 10`, and the residual with it; the ch. 2 controller: 19.52 s, 0.033);
/// gradient-unit-vector 4.90, 4.92, 5.43 s; newton-unit-vector 5.82, 4.82, 4.81 s; bounded-es
/// 0.83, 2.11, 2.07 s (final error 0.020 = its dither amplitude). Each must end within the
/// tolerance of x*: the thesis' promise for the sliding-mode method, the averaging promise for
/// the others.
#[test]
fn successors_on_the_ch_2_8_map_from_the_three_initial_conditions() {
    for x0 in ["[-1.5, -1.5]", "[-1.5, 1.5]", "[1.5, 1.5]"] {
        let s = load_with(
            "successors-ch2.8",
            "x0 = [-1.5, -1.5]",
            &format!("x0 = {x0}"),
        );
        for m in NEW {
            let r = summary(&s, m);
            println!(
                "ch2.8 x0 = {x0} {m}: reach {:?} s, first {:?} s, final error {:.4}",
                r.reach_time,
                r.first_reach_time,
                r.error_final.unwrap()
            );
            assert!(
                r.error_final.unwrap() < 0.1 && r.reach_time.is_some(),
                "{m} from {x0}: final error {:?}",
                r.error_final
            );
        }
    }
}

/// The quartic with a local minimum, from u0 = -2 and -1.5 (a test of the local
/// extrema), with the gains of `successors-quartic.toml`. Measured u(30) (global minimum at 1,
/// local at -1): monitoring-observer -1.00 and -0.99, gradient-unit-vector -1.00, newton-unit-
/// vector -1.04, all stopped at the local minimum as the thesis' methods do; bounded-es 0.96
/// from both, in the global basin: its dither (amplitude 0.3 around the local minimum at -1)
/// reaches past -0.6, where the map falls below the local minimum's value again, so the
/// averaged cost (the map smoothed over the dither) has no local minimum left. Its residual is
/// that dither: u peak-to-peak 0.57 over the last 6 s.
#[test]
fn successors_on_the_quartic_with_a_local_minimum() {
    for x0 in ["[-2.0]", "[-1.5]"] {
        let s = load_with("successors-quartic", "x0 = [-2.0]", &format!("x0 = {x0}"));
        for m in NEW {
            let r = summary(&s, m);
            let u = r.x_final[0];
            println!(
                "quartic x0 = {x0} {m}: u(30) = {u:.4}, reach {:?}",
                r.reach_time
            );
            if m == Method::BoundedEs {
                assert!((u - 1.0).abs() < 0.3 + 0.05, "{m} from {x0}: u = {u}");
            } else {
                assert!((u + 1.0).abs() < 0.1, "{m} from {x0}: u = {u}");
            }
        }
    }
}

/// The rules for passing local extrema, measured on the quartic from u0 = -2 and -1.5.
///
/// - Monitoring function (arXiv 2405.15879's rule as `docs/methods.md` states it): around a
///   directional extremum the input oscillates with an amplitude that grows with `mu rho /
///   lambda`; once it exceeds the local basin (from -1 past -0.6) the output follows the ramp
///   past the local minimum. With `rho = 2` (`x_n` raising it to 4), `mu = 0.1` stops at -1;
///   `mu = 0.5` reaches the global minimum (u(30) = 1.00 and 0.96). The same holds without the
///   observer: the ch. 2 controller with `mu = 0.5, rho = 2`, or `mu = 0.1, rho = 5`, ends at
///   1.00 from both starts.
/// - Bounded ES: a decaying dither anneals. `a = 0.3` shrinking by `decay = 0.99999` per step
///   (to `0.3 e^-3 = 0.015` at 30 s) crosses the barrier while the dither is wide and then
///   settles: u(30) = 0.99, within 0.1 of the global minimum for good from 11.4 s.
#[test]
fn rules_for_passing_the_local_minimum_of_the_quartic() {
    for x0 in ["[-2.0]", "[-1.5]"] {
        let s = load_with("successors-quartic", "x0 = [-2.0]", &format!("x0 = {x0}"));
        let s = with(&s, &["controller.monitoring-observer.mu=0.5"]);
        let r = summary(&s, Method::MonitoringObserver);
        assert!(
            (r.x_final[0] - 1.0).abs() < 0.1,
            "monitoring-observer mu = 0.5 from {x0}: {:?}",
            r.x_final
        );
        let s = load_with("successors-quartic", "x0 = [-2.0]", &format!("x0 = {x0}"));
        let s = with(&s, &["controller.bounded-es.decay=0.99999"]);
        let r = summary(&s, Method::BoundedEs);
        assert!(
            (r.x_final[0] - 1.0).abs() < 0.05 && r.reach_time.is_some_and(|t| t < 20.0),
            "bounded-es with decay from {x0}: {:?}, reach {:?}",
            r.x_final,
            r.reach_time
        );
    }
}

fn with(s: &Scenario, sets: &[&str]) -> Scenario {
    let sets: Vec<_> = sets
        .iter()
        .map(|t| smesc_sim::overrides::parse_assignment(t).unwrap())
        .collect();
    s.with_overrides(&sets).unwrap_or_else(|e| panic!("{e}"))
}

/// The hybrid from its shipped scenarios: the core's P1 and P3 rows (crates/smesc-core/tests/
/// hybrid.rs, docs/methods.md "Hybrid"), the same steps through the simulator. `reach_time` is
/// the time after which the input stays within 0.1 of the optimum.
#[test]
fn the_hybrid_scenarios_reach_the_core_rows() {
    for (name, from, starts, want_steps) in [
        (
            "hybrid-ch2.8",
            "x0 = [-1.5, -1.5]",
            &["[-1.5, -1.5]", "[-1.5, 1.5]", "[1.5, 1.5]"][..],
            &[1_213.0, 650.0, 445.0][..],
        ),
        (
            "hybrid-quartic",
            "x0 = [-2.0]",
            &["[-1.5]", "[0.0]", "[-2.0]"][..],
            &[691.0, 526.0, 1_020.0][..],
        ),
    ] {
        for (x0, want) in starts.iter().zip(want_steps) {
            let s = load_with(name, from, &format!("x0 = {x0}"));
            let r = summary(&s, Method::Hybrid);
            let reach = r
                .reach_time
                .unwrap_or_else(|| panic!("{name} from {x0}: {r:?}"));
            let steps = (reach / s.dt_s).round();
            assert!(
                (steps - want).abs() <= 0.1 * want,
                "{name} from {x0}: {steps} steps, core row {want}"
            );
            assert!(r.error_final.unwrap() < 0.1, "{name} from {x0}");
        }
    }
}

#[test]
fn the_hybrid_s_keys_are_checked_and_written_back() {
    let refused = |from: &str, to: &str| {
        let path = scenario_path("hybrid-ch2.8");
        let text = std::fs::read_to_string(&path).unwrap().replace(from, to);
        Scenario::from_toml(&text, "hybrid-ch2.8.toml")
            .unwrap_err()
            .to_string()
    };
    let e = refused("settle_switches = 2", "settle_switches = 0");
    assert!(
        e.contains("hybrid-ch2.8.toml")
            && e.contains("controller.hybrid.settle_switches")
            && e.contains("at least 1"),
        "{e}"
    );
    let e = refused("settle_range = 0.7", "settle_range = -0.7");
    assert!(e.contains("controller.hybrid.settle_range"), "{e}");
    let e = refused("settle_sweeps = 1", "settle_sweeps = 1\neta = 0.5");
    assert!(e.contains("controller.hybrid.eta"), "{e}");
    // The shipped file writes out the method's defaults: the spec is the core's ch. 2.8 one.
    let s = load_with("hybrid-ch2.8", "settle_sweeps = 1", "settle_sweeps = 1");
    let Ok(ControllerSpec::Hybrid(h)) = s.controller_spec(Method::Hybrid) else {
        panic!("a hybrid spec");
    };
    assert_eq!(h, smesc_core::HybridConfig::ch2_8(2));
}
