//! The band-skip diagnostics tell measurement noise from discretization: on a 10-input
//! quadratic with noise std 0.01 at dt = 1e-3 the input's own motion moves the sliding variable
//! by far less than a band per step, so the skips are the noise's, and a smaller dt would not
//! help; on the thesis' ch. 3.4 example at dt = 1e-4 without noise they are the step's.

use std::path::Path;

use smesc_sim::{run, RunOptions, Scenario};

fn quadratic_10(noise: Option<f64>) -> Scenario {
    let mut text = String::from(
        "name = \"q10\"\nt_end = 5.0\ndt = 1e-3\n[plant]\nkind = \"static\"\nobjective = \"",
    );
    let terms: Vec<String> = (1..=10).map(|i| format!("(x{i} - 0.2)^2")).collect();
    text.push_str(&format!("-({})\"\n", terms.join(" + ")));
    text.push_str("x0 = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\n");
    text.push_str("optimum = [0.2, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2]\n");
    text.push_str("[controller]\nmethod = \"periodic-switching\"\nperiod = 1.0\n");
    if let Some(std) = noise {
        text.push_str(&format!("[noise]\nstd = {std}\nseed = 3\n"));
    }
    Scenario::from_toml(&text, "q10.toml").unwrap()
}

#[test]
fn noise_jumps_are_told_from_discretization_jumps() {
    let s = quadratic_10(Some(0.01));
    let d = run(&s, RunOptions { record: false })
        .unwrap()
        .summary
        .discretization
        .expect("the noise crosses bands of eps = 0.02");
    // |dh/dx_i| = 2 |x_i - 0.2| stays below 1 while the input wanders about the optimum, so
    // rho |dh/dx_i| dt < 9.3e-3, a half of eps: the input's motion cannot skip a band.
    // Measured: 0.0056.
    assert!(d.rho_grad_dt < 9.3 * 1e-3, "{d:?}");
    assert!(d.rho_grad_dt < d.epsilon);
    // A noise jump: two samples differ by up to 4 sqrt(2) * 0.01 = 0.057, above eps = 0.02.
    assert!(d.max_jump >= 0.02);
    assert!(d.message.contains("measurement noise"), "{}", d.message);
    assert!(
        d.message.contains("A smaller dt does not help"),
        "{}",
        d.message
    );
    assert!(
        d.message.contains("epsilon >= 8 sigma = 0.080"),
        "{}",
        d.message
    );
    // That band alone leaves this run 0.13-0.17 from the optimum (the tuner's test
    // `the_noise_advice_is_kept_by_the_runs_that_follow_it`): the message says what the band
    // costs and what keeps the error within the tolerance.
    for part in [
        "the limit cycle widens with the band",
        "lower the noise first",
        "The tuner",
    ] {
        assert!(d.message.contains(part), "{part}: {}", d.message);
    }
    assert!(!d.message.contains("Try dt"), "{}", d.message);
    assert!(d.suggested_dt.is_nan());

    // Without the noise the same run skips no band at all.
    let quiet = run(&quadratic_10(None), RunOptions { record: false }).unwrap();
    assert!(quiet.summary.discretization.is_none());
}

#[test]
fn discretization_jumps_still_suggest_a_smaller_dt() {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/discretization-ch3.4.toml");
    let s = Scenario::from_file(&path).unwrap();
    let d = run(&s, RunOptions { record: false })
        .unwrap()
        .summary
        .discretization
        .unwrap();
    // 9.3 * 25.5 * 1e-4 = 0.024 > eps = 0.02 (ch. 3.4 from (-1.5, -1.5)).
    assert!(d.rho_grad_dt > d.epsilon);
    assert!(d.message.contains("above eps"), "{}", d.message);
    assert!(d.message.contains("Try dt <="), "{}", d.message);
    assert!(!d.message.contains("measurement noise"), "{}", d.message);
}
