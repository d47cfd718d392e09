//! A batch of runs in lockstep reports, for every run, what the single-run engine reports for
//! it alone, bit for bit (all but the wall-clock fields): on a seeded sweep of the five thesis
//! methods with the built-in map and measurement noise, with an expression map and the trace
//! recorded, with input bounds, and with runs that diverge and drop out of the batch.

use std::path::PathBuf;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use smesc_sim::overrides::parse_assignment;
use smesc_sim::{run_batch, run_method, Method, RunOptions, RunOutput, Scenario, Start};

mod common;

fn load(name: &str, replace: Option<(&str, &str)>, sets: &[&str]) -> Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(format!("{name}.toml"));
    let mut text = std::fs::read_to_string(&path).unwrap();
    if let Some((from, to)) = replace {
        assert!(text.contains(from), "{from}");
        text = text.replace(from, to);
    }
    let s = Scenario::from_toml(&text, &path.to_string_lossy()).unwrap_or_else(|e| panic!("{e}"));
    let sets: Vec<_> = sets.iter().map(|s| parse_assignment(s).unwrap()).collect();
    s.with_overrides(&sets).unwrap_or_else(|e| panic!("{e}"))
}

/// Seeded starts in `[-2, 2]^2`, each with its own noise seed.
fn starts(count: usize, seed: u64) -> Vec<Start> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|i| Start {
            x0: vec![rng.gen_range(-2.0..2.0), rng.gen_range(-2.0..2.0)],
            noise_seed: Some(100 + i as u64),
        })
        .collect()
}

/// The output with the wall-clock fields cleared, as text: `{:?}` of an `f64` is its shortest
/// round-trip form, so equal text means equal bits (NaN payloads aside).
fn fingerprint(out: &RunOutput) -> String {
    let mut s = out.summary.clone();
    s.wall_time_s = 0.0;
    s.steps_per_second = 0.0;
    format!("{s:?}\n{:?}", out.trace)
}

fn check(scenario: &Scenario, method: Method, starts: &[Start], options: RunOptions) -> usize {
    let batch = run_batch(scenario, method, starts, options).unwrap();
    assert_eq!(batch.len(), starts.len());
    let mut reached = 0;
    for (i, (start, got)) in starts.iter().zip(&batch).enumerate() {
        let alone = run_method(&start.scenario(scenario), method, options).unwrap();
        assert_eq!(
            fingerprint(got),
            fingerprint(&alone),
            "{} run {i} from {:?}",
            method.name(),
            start.x0
        );
        reached += usize::from(got.summary.reach_time.is_some());
    }
    reached
}

#[test]
fn a_seeded_sweep_of_the_thesis_methods_matches_the_single_runs_bit_for_bit() {
    let s = load(
        "compare-ch2.8",
        None,
        &["t_end=3.0", "noise.std=0.01", "noise.seed=3"],
    );
    let starts = starts(6, 7);
    let mut reached = 0;
    for m in Method::THESIS {
        reached += check(&s, m, &starts, RunOptions { record: false });
    }
    // Not a test of convergence, but the runs do converge: the comparison covers reach times.
    assert!(reached > 0);
}

#[test]
fn an_expression_map_with_the_trace_recorded_matches_too() {
    let s = load(
        "compare-ch2.8",
        Some((
            "map = \"rosenbrock\"",
            "objective = \"-(x1^2 + (x2 - x1^2)^2)\"",
        )),
        &["t_end=1.0"],
    );
    for m in Method::THESIS {
        check(&s, m, &starts(5, 11), RunOptions { record: true });
    }
}

#[test]
fn input_bounds_hold_in_a_batch_as_alone() {
    let s = load(
        "compare-ch2.8",
        None,
        &[
            "t_end=1.0",
            "controller.lower=[-1.8, -1.8]",
            "controller.upper=[1.8, 1.8]",
        ],
    );
    let inside: Vec<Start> = starts(5, 13)
        .into_iter()
        .map(|mut st| {
            st.x0.iter_mut().for_each(|v| *v = v.clamp(-1.7, 1.7));
            st
        })
        .collect();
    for m in Method::THESIS {
        check(&s, m, &inside, RunOptions { record: false });
    }
}

#[test]
fn runs_that_diverge_drop_out_and_still_report_what_they_would_alone() {
    // The map is NaN outside the disk of radius 2.5: runs that start or wander outside hold
    // their input from then on (a diverged run), the others go on.
    let s = load(
        "compare-ch2.8",
        Some((
            "map = \"rosenbrock\"",
            "objective = \"-(x1^2 + (x2 - x1^2)^2) + 0 * sqrt(6.25 - x1^2 - x2^2)\"",
        )),
        &["t_end=1.0"],
    );
    let mut st = starts(4, 17);
    st.push(Start {
        x0: vec![2.4, 2.4],
        noise_seed: None,
    });
    st.push(Start {
        x0: vec![-2.4, 1.9],
        noise_seed: None,
    });
    for m in Method::THESIS {
        check(&s, m, &st, RunOptions { record: false });
        let out = run_batch(&s, m, &st, RunOptions { record: false }).unwrap();
        // The two starts outside the disk measure NaN at every step.
        for o in &out[4..] {
            assert_eq!(o.summary.non_finite_measurements, o.summary.steps);
        }
    }
}

#[test]
fn a_bad_start_is_refused_with_the_key() {
    let s = load("compare-ch2.8", None, &[]);
    let bad = [Start {
        x0: vec![0.0],
        noise_seed: None,
    }];
    let e = run_batch(&s, Method::Monitoring, &bad, RunOptions { record: false }).unwrap_err();
    assert!(e.to_string().contains("plant.x0"), "{e}");
    let nan = [Start {
        x0: vec![0.0, f64::NAN],
        noise_seed: None,
    }];
    assert!(run_batch(&s, Method::Monitoring, &nan, RunOptions { record: false }).is_err());
    assert!(
        run_batch(&s, Method::Monitoring, &[], RunOptions { record: false })
            .unwrap()
            .is_empty()
    );
}

/// The built-in map, and the same as an expression (`load`'s replacement).
const MAPS: [Option<(&str, &str)>; 2] = [
    None,
    Some((
        "map = \"rosenbrock\"",
        "objective = \"-(x1^2 + (x2 - x1^2)^2)\"",
    )),
];

/// Eleven starts near ch. 3.4's (-1.5, 1.5), from which both switching laws keep every band.
fn near_ch3_4() -> Vec<Start> {
    (0..11)
        .map(|i| Start {
            x0: vec![-1.5 + 0.1 * f64::from(i), 1.5 - 0.05 * f64::from(i)],
            noise_seed: None,
        })
        .collect()
}

/// The sweep's fast path for the periodic switching function, the thesis' law (ch. 3.4) and
/// Salamah and Özgüner's (Fig. 3.3), in lanes: every run as alone, with the built-in map and
/// with an expression, eleven runs from starts near ch. 3.4's (-1.5, 1.5), which keep every
/// band and stay in lanes (`lanes.rs`'s tests show it), and eleven from seeded starts in
/// `[-2, 2]^2` (a group whose runs skip a band goes back to the general batch).
#[test]
fn the_lanes_of_a_noise_free_switching_sweep_match_the_single_runs_bit_for_bit() {
    for replace in MAPS {
        let s = load("compare-ch2.8", replace, &["t_end=3.0"]);
        let near = near_ch3_4();
        for m in [Method::PeriodicSwitching, Method::SalamahOzguner] {
            for st in [&near, &starts(11, 23)] {
                check(&s, m, st, RunOptions { record: false });
            }
        }
    }
}

/// The sweep's fast path (the monitoring function in lanes, with and without the norm observer,
/// no trace kept): every run as alone, with the built-in map and with an expression, eleven runs (a whole group of eight
/// lanes and a short one), from starts that converge and starts that leave the divergence bound
/// (whose group goes back to the general batch).
#[test]
fn the_lanes_of_a_noise_free_monitoring_sweep_match_the_single_runs_bit_for_bit() {
    for replace in MAPS {
        let s = load("compare-ch2.8", replace, &["t_end=3.0"]);
        let starts = starts(11, 23);
        // The ch. 2 law, and the same with the norm observer in its gain (its own lanes).
        for m in [Method::Monitoring, Method::MonitoringObserver] {
            let reached = check(&s, m, &starts, RunOptions { record: false });
            assert!(reached > 0, "{m:?}: the comparison covers reach times");
        }
    }
    // A divergence bound so tight that some runs leave it: their group is run by the general
    // batch, the other group by the lanes; both as alone.
    let s = load(
        "compare-ch2.8",
        None,
        &["t_end=1.0", "divergence.factor=1.1"],
    );
    let mut st = starts(8, 5);
    st.extend(starts(3, 6));
    for m in [Method::Monitoring, Method::MonitoringObserver] {
        check(&s, m, &st, RunOptions { record: false });
    }
}

/// The sliding-mode laws with the reference held near the output (`ramp_lead`), and the
/// monitoring function with per-direction sign memory, in lanes: every run as alone, with the
/// built-in map and with an expression, for 5 s (past the optimum, where the lead acts), eleven
/// runs from starts near ch. 3.4's, which keep every band.
#[test]
fn the_lanes_of_a_sweep_with_a_lead_or_per_direction_signs_match_the_single_runs_bit_for_bit() {
    let near = near_ch3_4();
    for replace in MAPS {
        let s = load(
            "compare-ch2.8",
            replace,
            &["t_end=5.0", "controller.ramp_lead=0.05"],
        );
        for m in [
            Method::Monitoring,
            Method::MonitoringObserver,
            Method::PeriodicSwitching,
            Method::SalamahOzguner,
        ] {
            check(&s, m, &near, RunOptions { record: false });
            // The lead acts: the run differs from the one under the bare ramp.
            let bare = load("compare-ch2.8", replace, &["t_end=5.0"]);
            let one = |s: &Scenario| {
                let run = run_method(&near[0].scenario(s), m, RunOptions { record: false });
                run.unwrap().summary.x_final
            };
            assert_ne!(one(&s), one(&bare), "{m:?}: the lead never pulled");
        }
        let per = load(
            "compare-ch2.8",
            replace,
            &["t_end=5.0", "controller.sign_memory=\"per-direction\""],
        );
        check(
            &per,
            Method::Monitoring,
            &near,
            RunOptions { record: false },
        );
    }
}

/// The dither baselines, gradient (Fig. 1.5) and Newton (Fig. 1.6), their unit-vector laws
/// (arXiv 2508.08485) and bounded ES in lanes, which move every input at every step: every run
/// as alone, with the built-in map and with an expression, without noise and with each run's
/// own, eleven runs (a whole group and a short one) from seeded starts in `[-2, 2]^2`.
#[test]
fn the_lanes_of_a_sweep_of_the_laws_that_move_every_input_match_the_single_runs_bit_for_bit() {
    let noisy: &[&str] = &["t_end=3.0", "noise.std=0.01", "noise.seed=3"];
    let dither = [
        Method::Gradient,
        Method::Newton,
        Method::GradientUnitVector,
        Method::NewtonUnitVector,
        Method::BoundedEs,
    ];
    for replace in MAPS {
        for sets in [&["t_end=3.0"][..], noisy] {
            let s = load("compare-ch2.8", replace, sets);
            for m in dither {
                check(&s, m, &starts(11, 43), RunOptions { record: false });
            }
        }
    }
}

/// The ch. 2.8 map with its maximum moved to `(0.3 sin(2 t), 0.2 t / 3)`.
const MOVING: &str =
    "objective = \"-((x1 - 0.3*sin(2*t))^2 + (x2 - 0.2*t/3 - (x1 - 0.3*sin(2*t))^2)^2)\"";

fn moving(x: &[f64], t: f64) -> f64 {
    let a = x[0] - 0.3 * (2.0 * t).sin();
    // exmex reads `0.2*t/3` as `0.2*(t/3)`: `/` binds tighter than `*`
    let b = x[1] - 0.2 * (t / 3.0) - a * a;
    -(a * a + b * b)
}

#[test]
fn an_expression_of_the_time_in_a_sweep_matches_the_single_runs_at_every_step() {
    let rosenbrock = "map = \"rosenbrock\"";
    // The lanes (monitoring, no noise, no trace) and the general batch (every thesis method,
    // noise, the trace kept) evaluate the map at the step's time, as a single run does.
    let s = load("compare-ch2.8", Some((rosenbrock, MOVING)), &["t_end=2.0"]);
    // (the file's fixed optimum is not where the moving one goes: no reach times here)
    check(
        &s,
        Method::Monitoring,
        &starts(11, 29),
        RunOptions { record: false },
    );
    let noisy = load(
        "compare-ch2.8",
        Some((rosenbrock, MOVING)),
        &["t_end=1.0", "noise.std=0.01", "noise.seed=3"],
    );
    for m in Method::THESIS {
        check(&noisy, m, &starts(5, 31), RunOptions { record: true });
    }
    // And the time is what it is evaluated at: the trace's noise-free output at each recorded
    // step is the map at that row's input and time (at t = 0.5 the map at t = 0 differs by
    // about 0.1 near the path).
    let out = run_batch(
        &noisy,
        Method::Monitoring,
        &starts(3, 37),
        RunOptions { record: true },
    )
    .unwrap();
    for o in &out {
        let tr = &o.trace;
        let y_true = tr.y_true.as_ref().unwrap();
        let mut moved = 0.0f64;
        for k in 0..tr.t.len() {
            let x = [tr.x[0][k], tr.x[1][k]];
            assert_eq!(
                y_true[k].to_bits(),
                moving(&x, tr.t[k]).to_bits(),
                "t = {}",
                tr.t[k]
            );
            moved = moved.max((moving(&x, tr.t[k]) - moving(&x, 0.0)).abs());
        }
        assert!(moved > 0.05, "the map moved by {moved}");
    }
}

#[test]
fn a_map_of_the_time_that_is_nan_for_a_while_keeps_its_runs_in_the_batch() {
    // NaN for 0.2 < t < 0.3 (the square root of a negative number), the bowl before and after:
    // a run measuring NaN holds its input, but the map comes back, so the run is not over as it
    // would be on a static map.
    let s = load(
        "compare-ch2.8",
        Some((
            "map = \"rosenbrock\"",
            "objective = \"-(x1^2 + x2^2) + 0*sqrt((t - 0.3)*(t - 0.2))\"",
        )),
        &["t_end=1.0"],
    );
    let nan_steps = (0..s.steps())
        .map(|k| k as f64 * s.dt_s)
        .filter(|t| (t - 0.3) * (t - 0.2) < 0.0)
        .count() as u64;
    assert!((1999..=2001).contains(&nan_steps), "{nan_steps}");
    for m in Method::THESIS {
        check(&s, m, &starts(4, 41), RunOptions { record: false });
        let out = run_batch(&s, m, &starts(4, 41), RunOptions { record: false }).unwrap();
        for o in &out {
            assert_eq!(o.summary.non_finite_measurements, nan_steps, "{}", m.name());
            assert!(o.summary.y_final.is_finite());
        }
    }
}

/// [`common::bowl`] of `n` inputs for 0.3 s, with measurement noise, as an expression map
/// (groups of sixteen lanes).
fn noisy_bowl(method: &str, n: usize) -> Scenario {
    let text = common::bowl(method, n, 0.3, "[noise]\nstd = 0.01\nseed = 3\n");
    Scenario::from_toml(&text, "bowl.toml").unwrap_or_else(|e| panic!("{e}"))
}

/// Seeded starts in `[-0.5, 0.5]^n`, each with its own noise seed.
fn starts_of(n: usize, count: usize, seed: u64) -> Vec<Start> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|i| Start {
            x0: (0..n).map(|_| rng.gen_range(-0.5..0.5)).collect(),
            noise_seed: Some(200 + i as u64),
        })
        .collect()
}

/// The dither laws' sweeps in every capacity of the lanes (2, 8, 32 and 128 inputs for the
/// gradient laws, 2, 8 and 16 for the Newton laws; 17 Newton inputs take the general batch):
/// every run as alone, seventeen noisy runs (a whole group and a short one) at one input and at
/// each capacity's edges beyond two (two inputs are the other lanes tests' case).
#[test]
fn the_lanes_of_a_dither_sweep_of_many_inputs_match_the_single_runs_bit_for_bit() {
    let options = RunOptions { record: false };
    for n in [1, 3, 9, 32, 33, 128] {
        for m in [Method::Gradient, Method::GradientUnitVector] {
            check(&noisy_bowl(m.name(), n), m, &starts_of(n, 17, 47), options);
        }
    }
    for n in [1, 3, 9, 16, 17] {
        for m in [Method::Newton, Method::NewtonUnitVector] {
            check(&noisy_bowl(m.name(), n), m, &starts_of(n, 17, 53), options);
        }
    }
}
