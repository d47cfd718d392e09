//! The benchmark suite on its short horizon (`smesc bench-suite --horizon short`): every
//! problem of `benchmarks/` reads, every method runs or says why it cannot, and the results
//! the theory predicts for these problems hold.

use std::path::Path;

use smesc_lab::benchmarks::{
    documented_table, markdown, read_dir, run_suite, table_begin, Horizon,
};
use smesc_sim::Method;

#[test]
fn the_suite_runs_every_method_on_every_problem_on_the_short_horizon() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../benchmarks");
    let problems = read_dir(&dir).expect("the problem files read");
    let names: Vec<&str> = problems.iter().map(|p| p.keys.name.as_str()).collect();
    for want in [
        "brunton-kutz",
        "brunton-kutz-moving",
        "juliasim-quartic",
        "oxictl",
        "xopt-drifting-quadratic",
        "thesis-ch2.8",
        "pv-kc200gt",
    ] {
        assert!(names.contains(&want), "{want} missing from {names:?}");
    }
    let entries = run_suite(&problems, &Method::ALL, Horizon::Short);
    assert_eq!(entries.len(), problems.len() * Method::ALL.len());
    let cell = |p: &str, m: Method| {
        entries
            .iter()
            .find(|e| e.problem == p && e.method == m)
            .unwrap()
    };
    // The dither baselines' default frequencies for 10 inputs (1000 rad/s and up) lie far above
    // the Nyquist frequency of Xopt's step (pi / 0.359 s = 8.75 rad/s): the problem says so.
    for m in [Method::Gradient, Method::Newton] {
        let e = cell("xopt-drifting-quadratic", m);
        assert_eq!(e.runs, 0);
        let error = e.error.as_deref().unwrap();
        assert!(
            error.contains("controller.frequencies") && error.contains("Nyquist"),
            "{error}"
        );
    }
    // Every start of the quartic lies left of the barrier at -0.75: with the documented
    // (local) tunings every single method stays in the local basin, about 2 from the global
    // minimum; the hybrid, whose search passes the barrier, ends at the global one.
    for m in Method::ALL {
        let e = cell("juliasim-quartic", m);
        if m == Method::Hybrid {
            assert_eq!((e.successes, e.runs), (2, 2), "{m}");
            assert!(e.error_median < 0.1, "{m}: {}", e.error_median);
            continue;
        }
        assert_eq!(e.successes, 0, "{m}");
        assert!(e.error_median > 1.5, "{m}: {}", e.error_median);
    }
    // A moving optimum has a tracking loss, a fixed one none.
    assert!(cell("brunton-kutz-moving", Method::Newton)
        .tracking_loss
        .is_some_and(f64::is_finite));
    assert!(cell("brunton-kutz", Method::Newton).tracking_loss.is_none());
    // Two starts per problem with a box, one without.
    assert_eq!(cell("oxictl", Method::Monitoring).runs, 2);
    assert_eq!(cell("pv-kc200gt", Method::Monitoring).runs, 1);
}

#[test]
fn a_bad_problem_file_names_the_key() {
    let dir = std::env::temp_dir().join(format!("smesc-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("bad.toml");
    std::fs::write(
        &file,
        "[problem]\nname = \"x\"\nsource = \"s\"\noptimum = [1.0, 2.0]\ny_optimum = 0.0\nshort_t_end = 1.0\n\n[scenario]\nname = \"x\"\nt_end = 1.0\n[scenario.plant]\nkind = \"static\"\nobjective = \"-x1^2\"\nx0 = [0.0]\n[scenario.controller]\nmethod = \"monitoring\"\n",
    )
    .unwrap();
    let err = smesc_lab::benchmarks::read_problem(&file)
        .unwrap_err()
        .to_string();
    assert!(err.contains("optimum"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// docs/benchmarks.md's leaderboard is the one the suite prints on the full horizon with every
/// method (about 6 s on two cores): regenerate it with `smesc bench-suite --write-docs
/// docs/benchmarks.md` when a change moves a number.
#[test]
fn the_documented_table_is_the_full_horizon_leaderboard() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let doc = std::fs::read_to_string(root.join("docs/benchmarks.md")).unwrap();
    let (begin, table) = documented_table(&doc).expect("the page marks its table");
    assert_eq!(begin, table_begin(Horizon::Full));
    let problems = read_dir(&root.join("benchmarks")).unwrap();
    let now = markdown(&run_suite(&problems, &Method::ALL, Horizon::Full));
    assert!(
        table == now,
        "docs/benchmarks.md's table is stale; run `smesc bench-suite --write-docs docs/benchmarks.md`. The suite prints:\n{now}"
    );
}

/// The hybrid with the settings of one `smesc tune --method hybrid` call (each file's
/// `[scenario.controller.hybrid]` table, its command in the comment above it) on the full
/// horizon, against the best single method of the suite's table on the same problem.
#[test]
fn the_tuned_hybrid_tables_reach_first_on_the_moving_map_and_the_32_correctors() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../benchmarks");
    let read = |name: &str| {
        smesc_lab::benchmarks::read_problem(&dir.join(format!("{name}.toml")))
            .expect("the problem file reads")
    };
    let row = |name: &str, methods: &[Method]| {
        let entries = run_suite(&[read(name)], methods, Horizon::Full);
        move |m: Method| entries.iter().find(|e| e.method == m).cloned().unwrap()
    };
    // The moving Brunton-Kutz optimum, u*(t) = 5 - sin t: 6/6 in a median of 180 steps
    // (measured), where Newton and bounded ES need 19,989 and 19,993 and the untuned hybrid
    // reached from no start.
    for name in ["brunton-kutz-moving", "brunton-kutz-moving-lead"] {
        let cell = row(name, &[Method::Hybrid, Method::Newton, Method::BoundedEs]);
        let h = cell(Method::Hybrid);
        assert_eq!((h.successes, h.runs), (6, 6), "{name}");
        let steps = h.steps_median.unwrap();
        assert!(steps <= 200.0, "{name}: {steps}");
        for other in [Method::Newton, Method::BoundedEs] {
            let o = cell(other);
            assert!(o.successes <= h.successes, "{name}: {other}");
            assert!(steps * 50.0 < o.steps_median.unwrap(), "{name}: {other}");
        }
        let loss = h.tracking_loss.unwrap();
        assert!(loss < 0.005, "{name}: {loss}");
    }
    // 32 correctors: within 10 % of the output after 2,754 evaluations (measured), before the
    // unit-vector laws' 3,217; the untuned hybrid took 19,736.
    let cell = row(
        "steering-32",
        &[
            Method::Hybrid,
            Method::GradientUnitVector,
            Method::NewtonUnitVector,
        ],
    );
    let h = cell(Method::Hybrid);
    assert_eq!((h.successes, h.runs), (1, 1));
    let steps = h.steps_median.unwrap();
    assert!(steps <= 2_900.0, "{steps}");
    for other in [Method::GradientUnitVector, Method::NewtonUnitVector] {
        let best = cell(other).steps_median.unwrap();
        assert!(steps < best, "{other}: {best}");
    }
}

/// At Xopt's step (dt = 0.359 s, ten inputs) the hybrid runs with its defaults and with the
/// tuned table; the tuned one ends nearer the drifting optimum than its defaults (final error
/// 2.08, tracking loss 2.19 measured, against 5.94 and 36.5), but not as near as bounded ES
/// with Xopt's own gains (1.23, 0.96): no start ends within the tolerance for either.
#[test]
fn the_tuned_hybrid_runs_at_xopt_s_step_and_follows_the_drift_less_closely_than_bounded_es() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../benchmarks");
    for name in ["xopt-drifting-quadratic", "xopt-drifting-quadratic-lead"] {
        let p = smesc_lab::benchmarks::read_problem(&dir.join(format!("{name}.toml"))).unwrap();
        let entries = run_suite(&[p], &[Method::Hybrid, Method::BoundedEs], Horizon::Full);
        let h = entries.iter().find(|e| e.method == Method::Hybrid).unwrap();
        let b = entries
            .iter()
            .find(|e| e.method == Method::BoundedEs)
            .unwrap();
        assert!(h.error.is_none(), "{name}: {:?}", h.error);
        assert_eq!((h.successes, h.runs), (0, 4), "{name}");
        let (err, loss) = (h.error_median, h.tracking_loss.unwrap());
        assert!((1.9..2.3).contains(&err), "{name}: {err}");
        assert!((2.0..2.4).contains(&loss), "{name}: {loss}");
        assert!(
            b.error_median < err && b.tracking_loss.unwrap() < loss,
            "{name}"
        );
    }
}

/// The full-horizon rows of `methods` on the named problems of `benchmarks/`.
fn full_rows(names: &[&str], methods: &[Method]) -> Vec<smesc_lab::benchmarks::Entry> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../benchmarks");
    let problems: Vec<_> = read_dir(&dir)
        .unwrap()
        .into_iter()
        .filter(|p| names.contains(&p.keys.name.as_str()))
        .collect();
    assert_eq!(problems.len(), names.len(), "{names:?}");
    run_suite(&problems, methods, Horizon::Full)
}

/// `docs/methods.md`, "The periodic-switching laws on a moving optimum": with the documented
/// tunings (`smesc tune`'s band and gain for the map at rest, the drive through the bands
/// `D = sqrt(rho eps (rho^2 - v^2) / v) = 7.1` for `|du*/dt| <= v = 1`) both laws follow
/// `u*(t) = 5 - sin t` from all six starts, with or without the lead file, at a tracking loss
/// within twice Newton's, the best dither method's (0.003 measured against 0.007).
#[test]
fn the_periodic_switching_laws_follow_the_moving_brunton_kutz_optimum_from_every_start() {
    let switching = [Method::PeriodicSwitching, Method::SalamahOzguner];
    let rows = full_rows(
        &["brunton-kutz-moving", "brunton-kutz-moving-lead"],
        &[
            Method::PeriodicSwitching,
            Method::SalamahOzguner,
            Method::Newton,
        ],
    );
    for problem in ["brunton-kutz-moving", "brunton-kutz-moving-lead"] {
        let cell = |m: Method| {
            rows.iter()
                .find(|e| e.problem == problem && e.method == m)
                .unwrap()
        };
        let newton = cell(Method::Newton).tracking_loss.unwrap();
        for m in switching {
            let e = cell(m);
            assert_eq!((e.successes, e.runs), (6, 6), "{problem} {m}");
            let loss = e.tracking_loss.unwrap();
            assert!(loss < 0.006, "{problem} {m}: loss {loss}");
            assert!(
                loss <= 2.0 * newton,
                "{problem} {m}: {loss} against {newton}"
            );
            // the distance from u*(t) at the end stays under the bound lag + half swing,
            // lambda v / (2 (rho^2 - v^2)) + rho eps / (2 D) = 0.12 at v = 1
            assert!(e.error_median < 0.1, "{problem} {m}: {}", e.error_median);
        }
    }
}

/// The same tunings on the static one-input maps (`smesc tune` on each, the drive `p + lambda`
/// and `p` of the map at rest): every start reaches.
#[test]
fn the_periodic_switching_laws_reach_the_static_one_input_optima_from_every_start() {
    let rows = full_rows(
        &["brunton-kutz", "oxictl"],
        &[Method::PeriodicSwitching, Method::SalamahOzguner],
    );
    assert_eq!(rows.len(), 4);
    for e in &rows {
        assert_eq!(
            (e.successes, e.runs, e.diverged),
            (6, 6, 0),
            "{} {}",
            e.problem,
            e.method
        );
        assert!(
            e.error_median < 0.1,
            "{} {}: {}",
            e.problem,
            e.method,
            e.error_median
        );
    }
}

/// Why the lead file gives Salamah-Özgüner no lead: its only drive through the bands is the
/// ramp, which the lead cancels at a stalled output (`r' -> 0`), so with the same gains and
/// `ramp_lead = 2` the input stops short of the moving optimum from every start.
#[test]
fn the_lead_stops_the_salamah_ozguner_law_on_the_moving_brunton_kutz_map() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let text =
        std::fs::read_to_string(root.join("benchmarks/brunton-kutz-moving-lead.toml")).unwrap();
    let table = "[scenario.controller.salamah-ozguner]\n";
    assert!(text.contains(table));
    let dir = std::env::temp_dir().join(format!("smesc-bench-so-lead-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("so-lead.toml");
    std::fs::write(
        &file,
        text.replace(table, &format!("{table}ramp_lead = 2.0\n")),
    )
    .unwrap();
    let problem = smesc_lab::benchmarks::read_problem(&file).unwrap();
    std::fs::remove_dir_all(&dir).ok();
    let rows = run_suite(&[problem], &[Method::SalamahOzguner], Horizon::Full);
    let e = &rows[0];
    assert_eq!((e.successes, e.runs), (0, 6));
    let loss = e.tracking_loss.unwrap();
    assert!(loss > 0.05, "{loss}");
    assert!(e.error_median > 0.2, "{}", e.error_median);
}

/// The drifting bowl (`benchmarks/drifting-bowl.toml`, two inputs, the optimum moving at up to
/// 0.354): the sliding-mode laws with the file's tunings, against the best dither method.
/// Measured tracking losses: Newton unit vector 0.00252 (the best), monitoring with the lead
/// 0.00403 (1.6 times), Salamah-Özgüner 0.00504 (2.0), periodic switching 0.00549 (2.2), the
/// monitoring-observer 0.00770 (3.1). The monitoring function and the tuned hybrid reach from
/// every start (6/6; the hybrid in a median of 232 steps); the others end some starts just
/// outside 0.1 (periodic switching 4/6, the observer 4/6, Salamah-Özgüner 2/6; median final
/// errors 0.093, 0.097, 0.112): the one-input bound of `docs/methods.md` with these gains is
/// 0.093 in two inputs, and each input is held while the other's sub-interval runs
/// (`docs/benchmarks.md`). This holds what the goal does and does not reach.
#[test]
fn the_sliding_mode_laws_on_the_drifting_bowl_against_the_best_dither_loss() {
    let sliding = [
        Method::Monitoring,
        Method::MonitoringObserver,
        Method::PeriodicSwitching,
        Method::SalamahOzguner,
    ];
    let dither = [
        Method::Newton,
        Method::GradientUnitVector,
        Method::NewtonUnitVector,
        Method::BoundedEs,
    ];
    let all: Vec<Method> = sliding
        .iter()
        .chain(&dither)
        .copied()
        .chain([Method::Hybrid])
        .collect();
    let rows = full_rows(&["drifting-bowl"], &all);
    let cell = |m: Method| rows.iter().find(|e| e.method == m).unwrap();
    let best = dither
        .iter()
        .map(|&m| {
            let e = cell(m);
            assert_eq!((e.successes, e.runs), (6, 6), "{m}");
            e.tracking_loss.unwrap()
        })
        .fold(f64::INFINITY, f64::min);
    assert!(best < 0.003, "{best}");
    for m in sliding {
        let e = cell(m);
        let loss = e.tracking_loss.unwrap();
        let within = if m == Method::Monitoring { 1.8 } else { 3.5 };
        assert!(loss <= within * best, "{m}: {loss} against {best}");
        assert!(e.error_median < 0.12, "{m}: {}", e.error_median);
    }
    for m in [Method::Monitoring, Method::Hybrid] {
        let e = cell(m);
        assert_eq!((e.successes, e.runs), (6, 6), "{m}");
    }
    assert!(cell(Method::Hybrid).steps_median.unwrap() < 400.0);
    // Short of the goal: not every start of the switching laws and the observer ends within 0.1.
    let reached: usize = [
        Method::MonitoringObserver,
        Method::PeriodicSwitching,
        Method::SalamahOzguner,
    ]
    .iter()
    .map(|&m| cell(m).successes)
    .sum();
    assert!(reached < 18, "{reached}");
}
