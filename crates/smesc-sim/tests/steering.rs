//! `kind = "steering"`: its keys, each refused with the key named, and a run on it.

use smesc_sim::{run_method, Method, RunOptions, Scenario};

fn scenario(plant: &str) -> String {
    format!(
        "name = \"steer\"\nt_end = 1.0\ndt = 1e-3\n[plant]\nkind = \"steering\"\n{plant}\n\
         [controller]\nmethod = \"bounded-es\"\n"
    )
}

fn refused(plant: &str) -> String {
    Scenario::from_toml(&scenario(plant), "s.toml")
        .map(|_| ())
        .expect_err(plant)
        .to_string()
}

#[test]
fn the_steering_keys_are_checked_naming_the_key_and_the_range() {
    let e = refused("inputs = 129");
    assert!(
        e.contains("`plant.inputs`") && e.contains("1 to 128"),
        "{e}"
    );
    let e = refused("inputs = 0");
    assert!(
        e.contains("`plant.inputs`") && e.contains("1 to 128"),
        "{e}"
    );
    let e = refused("inputs = -5");
    assert!(e.contains("`plant.inputs`"), "{e}");
    let e = refused("inputs = 9223372036854775807");
    assert!(e.contains("`plant.inputs`"), "{e}");
    let e = refused("seed = 3");
    assert!(e.contains("`plant.inputs`") && e.contains("missing"), "{e}");
    let e = refused("inputs = 4\nseed = -1");
    assert!(e.contains("`plant.seed`") && e.contains(">= 0"), "{e}");
    for c in ["0.5", "0.0", "-2.0", "2e6", "nan", "inf"] {
        let e = refused(&format!("inputs = 4\ncondition = {c}"));
        assert!(
            e.contains("`plant.condition`") && e.contains("1 to 1e6"),
            "{c}: {e}"
        );
    }
    let e = refused("inputs = 1\ncondition = 10.0");
    assert!(e.contains("`plant.condition`"), "{e}");
    let e = refused("inputs = 4\nx0 = [0.0, 0.0]");
    assert!(e.contains("`plant.x0`") && e.contains('4'), "{e}");
    let e = refused("inputs = 2\nx0 = [0.0, nan]");
    assert!(e.contains("`plant.x0`") && e.contains("finite"), "{e}");
    let e = refused("inputs = 4\ndistance = \"orbits\"");
    assert!(
        e.contains("`plant.distance`") && e.contains("\"orbit\""),
        "{e}"
    );
    let e = refused("inputs = 4\nconditon = 10.0");
    assert!(
        e.contains("`plant.conditon`") && e.contains("did you mean `plant.condition`"),
        "{e}"
    );
    // the defaults: seed 1, condition 100, x0 = 0, distance to x*
    let s = Scenario::from_toml(&scenario("inputs = 3"), "s.toml").unwrap();
    assert_eq!(s.plant.x0, vec![0.0; 3]);
    assert_eq!(s.plant.optimum.as_ref().map(Vec::len), Some(3));
}

/// `benchmarks/steering-32.toml`'s problem (32 correctors, condition 100, x0 = 0, noise 0.001,
/// 20,000 evaluations at dt = 1e-3 in [-1, 1]^32) and its criterion, the orbit within
/// sqrt(0.1) ||b|| (the output within 10 % of the optimum's). Bounded ES with its defaults
/// (`oscillation_size` 0.1, gain 2) does not get there: its dither alone costs
/// a^2 sum s_k^2 / 2 = 0.0195 of output on average, more than the criterion's 0.0148, and it
/// ends 0.166 from the target orbit (0.127 after 40,000 evaluations, within at 80,000). Half
/// the dither and four times the gain, the same averaged gradient gain k a^2 = 0.02 at a
/// quarter of the dither's cost, reaches for good at evaluation 9,016 and ends 0.088 away.
#[test]
fn bounded_es_steers_32_correctors_within_ten_percent_of_the_output() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../benchmarks/steering-32.toml");
    let text = std::fs::read_to_string(path).unwrap();
    let scenario = &text[text.find("[scenario]").unwrap()..];
    let scenario = scenario
        .replace("[scenario]\n", "")
        .replace("[scenario.", "[");
    let s = Scenario::from_toml(&scenario, "steering-32.toml").unwrap();
    let b = s.plant.optimum.clone().unwrap();
    let tol = s.metrics.tolerance;
    let b2: f64 = b.iter().map(|v| v * v).sum();
    assert!(
        (tol - (0.1 * b2).sqrt()).abs() < 1e-6,
        "{tol} against {}",
        (0.1 * b2).sqrt()
    );
    assert_eq!(s.steps(), 20_000);
    let run = |sets: &[(&str, f64)]| {
        let sets: Vec<_> = sets
            .iter()
            .map(|(k, v)| ((*k).to_string(), toml::Value::Float(*v)))
            .collect();
        let s = s.with_overrides(&sets).unwrap();
        run_method(&s, Method::BoundedEs, RunOptions { record: false })
            .unwrap()
            .summary
    };
    let default = run(&[]);
    assert!(default.reach_time.is_none(), "{default:?}");
    let e = default.error_final.unwrap();
    assert!(e > tol && (e - 0.166).abs() < 0.02, "{e}");
    let half = run(&[
        ("controller.oscillation_size", 0.05),
        ("controller.gain", 8.0),
    ]);
    let steps = half.reach_time.map(|t| (t / s.dt_s).round());
    assert!(steps.is_some_and(|k| k < 12_000.0), "{steps:?} {half:?}");
    assert!(half.error_final.unwrap() < 0.1, "{half:?}");
    assert!(-half.y_final < 0.1 * b2, "{}", half.y_final);
}
