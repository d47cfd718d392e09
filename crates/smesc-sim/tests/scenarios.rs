//! The shipped scenarios, run through the simulator, against what the thesis reports.
//!
//! Each thesis test names the figure it reproduces. Numbers in comments are what this
//! implementation measured (Euler, dt = 1e-4 s unless said otherwise); the assertions hold the
//! theory's promise with a margin, plus a tighter band around the measurement so that a change
//! in behaviour shows.

use std::path::PathBuf;

use smesc_sim::{run, RunOptions, Scenario, Summary};

fn scenario_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(format!("{name}.toml"))
}

fn load(name: &str) -> Scenario {
    Scenario::from_file(&scenario_path(name)).unwrap_or_else(|e| panic!("{e}"))
}

fn load_with(name: &str, from: &str, to: &str) -> Scenario {
    let path = scenario_path(name);
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains(from), "{name} has no `{from}`");
    Scenario::from_toml(&text.replace(from, to), &path.display().to_string()).unwrap()
}

fn summary(s: &Scenario) -> Summary {
    run(s, RunOptions { record: false }).unwrap().summary
}

/// Figs 2.6-2.11 (ch. 2.8): the monitoring-function ESC reaches x* = (0, 0), y* = 0 from each of
/// the three initial conditions. Measured ||x(20)|| = 0.0329, 0.0322, 0.0322 (an independent
/// simulation of the same equations: about 0.03).
#[test]
fn thesis_figs_2_6_to_2_11_monitoring_from_three_initial_conditions() {
    for name in ["thesis-fig-2.8", "thesis-fig-2.6-ic2", "thesis-fig-2.6-ic3"] {
        let s = summary(&load(name));
        let err = s.error_final.unwrap();
        let ey = s.y_error_final.unwrap();
        assert!(
            err < 0.1 && ey < 0.01,
            "{name}: ||x - x*|| = {err}, |y - y*| = {ey}"
        );
        assert!(
            (0.02..0.045).contains(&err),
            "{name}: {err} moved from the measured 0.032"
        );
        assert!(
            s.first_reach_time.unwrap() < 8.0,
            "{name}: {:?}",
            s.first_reach_time
        );
        assert!(s.switches > 0);
        assert!(s.discretization.is_none());
    }
}

/// Fig 2.8(b) and `docs/algorithms.md`: with the reference saturated, each restart of the
/// monitoring function at a direction change begins a transient of about mu * rho / (lambda *
/// |e|) in x, so ||x - x*|| leaves the 0.1 band briefly in every sub-interval: the thesis'
/// O(mu^2) residual is not what the saturated run shows. Measured from (-1.5, -1.5): first below 0.1 at 5.4 s,
/// below it for good only from 19.5 s; y peak-to-peak over the last 4 s 0.0133, x 0.163.
#[test]
fn thesis_fig_2_8_residual_oscillation_is_linear_in_mu_with_saturation() {
    let s = summary(&load("thesis-fig-2.8"));
    assert!(s.residual.y_ptp < 0.02, "{:?}", s.residual);
    assert!(
        s.residual.x_ptp.iter().all(|p| *p < 0.2),
        "{:?}",
        s.residual
    );
    assert!(
        s.residual.x_ptp.iter().any(|p| *p > 0.1),
        "{:?}",
        s.residual
    );
    assert!(s.reach_time.unwrap() > 15.0);
}

/// Figs 3.2-3.4 (ch. 3.4): periodic-switching ESC from (-1.5, 1.5). Measured ||x(20)|| = 0.0141
/// (the independent simulation: 0.014), oscillation O(eps).
#[test]
fn thesis_figs_3_2_to_3_4_periodic_switching() {
    let s = summary(&load("thesis-fig-3.2"));
    let err = s.error_final.unwrap();
    assert!(err < 0.1 && s.y_error_final.unwrap() < 0.01, "{err}");
    assert!(
        (0.005..0.025).contains(&err),
        "{err} moved from the measured 0.014"
    );
    assert!(s.residual.y_ptp < 0.02, "{:?}", s.residual);
    assert!(s.discretization.is_none());
}

/// Fig 3.3 (dashed): the Salamah–Özgüner law (sigma = e) stops searching once its reference
/// saturates, far from the optimum, as the thesis says. Measured: x(20) = (-1.10, 1.14),
/// ||x|| = 1.585, y = -1.22, and x no longer moves.
#[test]
fn thesis_fig_3_3_salamah_ozguner_stalls_after_saturation() {
    let s = summary(&load("thesis-fig-3.3-salamah-ozguner"));
    let err = s.error_final.unwrap();
    assert!(err > 1.0, "{err}");
    assert!(s.y_final < -1.0, "{}", s.y_final);
    assert!(
        s.residual.x_ptp.iter().all(|p| *p < 0.05),
        "stalled: {:?}",
        s.residual
    );
    assert!(s.reach_time.is_none());
}

/// The sampled periodic switching law can jump over a whole band when rho |dh/dx_i| dt > eps.
/// From (-1.5, -1.5): rho |dh/dx1| dt = 9.3 * 25.5 * 1e-4 = 0.0237 > 0.02, the run diverges and
/// the simulator says so; at dt = 5e-5 it converges (as in an independent simulation).
#[test]
fn discretization_band_skip_is_detected_and_a_finer_step_converges() {
    let coarse = summary(&load("discretization-ch3.4"));
    let d = coarse.discretization.as_ref().expect("band skips reported");
    assert!(d.band_skips > 1000, "{d:?}");
    assert!(d.first_t < 0.01, "{d:?}");
    assert!(d.rho_grad_dt > 0.02, "{d:?}");
    assert!(d.max_jump >= 0.02);
    assert!(d.suggested_dt < 1e-4);
    assert!(d.message.contains("dt <="), "{}", d.message);
    assert!(coarse.error_final.unwrap() > 1.0, "diverges at dt = 1e-4");

    let fine = summary(&load_with("discretization-ch3.4", "dt = 1e-4", "dt = 5e-5"));
    assert!(fine.discretization.is_none(), "{:?}", fine.discretization);
    assert!(
        fine.error_final.unwrap() < 0.1,
        "{}",
        fine.error_final.unwrap()
    );
}

/// Minimization: goal = "min" on a shifted bowl with its minimum at (1, -2).
#[test]
fn minimization_of_a_shifted_bowl() {
    let s = summary(&load("min-shifted-bowl"));
    assert!(s.error_final.unwrap() < 0.1, "{:?}", s.x_final);
    assert!(s.y_error_final.unwrap() < 0.01);
    assert!(s.y_final >= 3.0);
}

/// n = 4 on a coupled quadratic (built-in map): the cyclic search over four directions.
#[test]
fn four_inputs_on_a_coupled_quadratic() {
    let s = summary(&load("quadratic-4d"));
    assert!(s.error_final.unwrap() < 0.1, "{:?}", s.x_final);
    assert!(s.y_error_final.unwrap() < 0.01);
}

/// The same map from an expression and as the built-in gives the same run, step for step.
#[test]
fn expression_and_builtin_maps_agree() {
    let expr = run(&load("thesis-fig-2.8"), RunOptions::default()).unwrap();
    let builtin = run(
        &load_with(
            "thesis-fig-2.8",
            "objective = \"-(x1^2 + (x2 - x1^2)^2)\"",
            "map = \"rosenbrock\"",
        ),
        RunOptions::default(),
    )
    .unwrap();
    assert_eq!(expr.summary.x_final, builtin.summary.x_final);
    assert_eq!(expr.trace.y, builtin.trace.y);
}

#[test]
fn periodic_switching_with_three_inputs() {
    let text = r#"
        name = "ps-3d"
        t_end = 30.0
        [plant]
        kind = "static"
        objective = "-( (x1-0.5)^2 + (x2+0.5)^2 + (x3-1)^2 + 0.3*(x1-0.5)*(x2+0.5) )"
        x0 = [-1.0, 1.0, -1.0]
        optimum = [0.5, -0.5, 1.0]
        [controller]
        method = "periodic-switching"
        period = 0.75
        ramp = 1.0
        lambda = 5.0
        epsilon = 0.02
        rho = 9.3
    "#;
    let s = summary(&Scenario::from_toml(text, "inline").unwrap());
    assert!(s.error_final.unwrap() < 0.1, "{:?}", s.x_final);
    assert!(s.discretization.is_none());
}

#[test]
fn noise_is_reproducible_from_its_seed() {
    let noisy = |seed: u64| {
        let s = load_with(
            "thesis-fig-2.8",
            "initial_sign = -1.0",
            &format!("initial_sign = -1.0\n[noise]\nstd = 0.01\nseed = {seed}"),
        );
        run(&s, RunOptions::default()).unwrap()
    };
    let (a, b, c) = (noisy(7), noisy(7), noisy(8));
    assert_eq!(a.trace.y, b.trace.y);
    assert_eq!(a.summary.x_final, b.summary.x_final);
    assert_ne!(a.trace.y, c.trace.y);
    // mu = 0.1 is ten times the noise: the run still converges.
    assert!(a.summary.error_final.unwrap() < 0.1);
    let yt = a.trace.y_true.as_ref().unwrap();
    let resid: f64 = a
        .trace
        .y
        .iter()
        .zip(yt)
        .map(|(m, t)| (m - t).powi(2))
        .sum::<f64>()
        / yt.len() as f64;
    assert!(
        (resid.sqrt() - 0.01).abs() < 0.001,
        "noise std {}",
        resid.sqrt()
    );
}

#[test]
fn trace_has_the_documented_columns() {
    let out = run(&load("thesis-fig-2.8"), RunOptions::default()).unwrap();
    let mut csv = Vec::new();
    out.trace.write_csv(&mut csv).unwrap();
    let text = String::from_utf8(csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), "t,y,r,e,x1,x2,u1,u2,phi,direction");
    // 200000 steps recorded every 10th, plus the end state as the last row.
    assert_eq!(out.trace.len(), 20_000);
    assert_eq!(out.trace.csv_rows(), 20_001);
    assert_eq!(out.summary.trace_rows, 20_001);
    assert_eq!(text.lines().count(), 20_002);
    let last: Vec<&str> = text.lines().last().unwrap().split(',').collect();
    assert_eq!(last[0].parse::<f64>().unwrap(), 20.0);
    assert_eq!((last[2], last[8], last[9]), ("NaN", "NaN", "0"));
    let first: Vec<f64> = lines
        .next()
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(&first[..2], &[0.0, -(2.25 + (-1.5f64 - 2.25).powi(2))]);
    assert_eq!(first[2], first[1], "r(0) = y(0), eq. 2.9");
}

mod errors {
    use super::*;

    fn error(text: &str) -> String {
        Scenario::from_toml(text, "bad.toml")
            .unwrap_err()
            .to_string()
    }

    const OK: &str = r#"
name = "x"
t_end = 1.0
[plant]
kind = "static"
objective = "-(x1^2 + x2^2)"
x0 = [1.0, 1.0]
[controller]
method = "monitoring"
mu = 0.1
"#;

    #[test]
    fn the_base_case_is_valid() {
        Scenario::from_toml(OK, "ok.toml").unwrap();
    }

    #[test]
    fn an_unknown_key_is_named() {
        let e = error(&OK.replace("mu = 0.1", "muu = 0.1"));
        assert!(e.starts_with("bad.toml:") && e.contains("muu"), "{e}");
        let e = error(&OK.replace("kind = \"static\"", "kind = \"static\"\nx00 = 1"));
        assert!(e.contains("x00"), "{e}");
        let e = error(&format!("{OK}\n[noise]\nstd = 0.1\nsed = 3"));
        assert!(e.contains("sed"), "{e}");
    }

    #[test]
    fn out_of_range_values_name_the_key_and_the_range() {
        for (from, to, key, words) in [
            ("mu = 0.1", "mu = -0.1", "controller.mu", "> 0"),
            (
                "mu = 0.1",
                "mu = 0.1\nlambda = 0",
                "controller.lambda",
                "> 0",
            ),
            (
                "mu = 0.1",
                "mu = 0.1\nperiod = nan",
                "controller.period",
                "finite",
            ),
            (
                "mu = 0.1",
                "mu = 0.1\nrho = 1\n[controller.modulation]\nlh = 1\ngamma = 1",
                "controller.rho",
                "not both",
            ),
            (
                "mu = 0.1",
                "mu = 0.1\n[controller.modulation]\nlh = 1",
                "controller.modulation.gamma",
                "missing",
            ),
            ("t_end = 1.0", "t_end = -1.0", "t_end", "> 0"),
            ("t_end = 1.0", "t_end = 1.0\ndt = 0", "dt", "> 0"),
            (
                "t_end = 1.0",
                "t_end = 1.0\nrecord_every = 0",
                "record_every",
                ">= 1",
            ),
            (
                "method = \"monitoring\"",
                "method = \"sliding\"",
                "controller.method",
                "periodic-switching",
            ),
            (
                "mu = 0.1",
                "mu = 0.1\ngoal = \"maximum\"",
                "controller.goal",
                "\"min\"",
            ),
            (
                "x0 = [1.0, 1.0]",
                "x0 = [1.0, 1.0]\noptimum = [0.0]",
                "plant.optimum",
                "one per input",
            ),
            ("x0 = [1.0, 1.0]", "x0 = []", "plant.x0", "at least one"),
            (
                "kind = \"static\"",
                "kind = \"dynamic\"",
                "plant.kind",
                "\"static\"",
            ),
            (
                "objective = \"-(x1^2 + x2^2)\"",
                "objective = \"-(x1^2 + x3^2)\"",
                "plant.objective",
                "x3",
            ),
            (
                "objective = \"-(x1^2 + x2^2)\"",
                "objective = \"-(x1^2 + \"",
                "plant.objective",
                "",
            ),
            (
                "objective = \"-(x1^2 + x2^2)\"",
                "map = \"banana\"",
                "plant.map",
                "rosenbrock",
            ),
        ] {
            let e = error(&OK.replace(from, to));
            assert!(e.starts_with("bad.toml: key `"), "{to}: {e}");
            assert!(
                e.contains(&format!("`{key}`")),
                "{to}: expected key {key}: {e}"
            );
            assert!(e.contains(words), "{to}: expected `{words}`: {e}");
        }
    }

    #[test]
    fn per_method_tables_override_the_shared_keys() {
        use smesc_sim::{ControllerSpec, Method};
        let text =
            format!("{OK}rho = 5.0\n[controller.periodic-switching]\nrho = 9.3\nepsilon = 0.05\n");
        let s = Scenario::from_toml(&text, "ok.toml").unwrap();
        let Ok(ControllerSpec::Switching(ps)) = s.controller_spec(Method::PeriodicSwitching) else {
            panic!("a switching controller")
        };
        assert_eq!(
            ps.modulation,
            smesc_core::SwitchingModulation::Constant(9.3)
        );
        assert_eq!(ps.epsilon, 0.05);
        let Ok(ControllerSpec::Monitoring(mon)) = s.controller_spec(Method::Monitoring) else {
            panic!("a monitoring controller")
        };
        assert_eq!(
            mon.modulation,
            smesc_core::MonitoringModulation::Constant(5.0)
        );
        assert_eq!(mon.mu, 0.1);

        // A bad value in the table of a method the file does not run warns; running that
        // method names the key under its table.
        let s = Scenario::from_toml(
            &format!("{OK}[controller.periodic-switching]\nrho = -1\n"),
            "ok.toml",
        )
        .unwrap();
        assert_eq!(s.warnings.len(), 1, "{:?}", s.warnings);
        assert!(
            s.warnings[0].contains("`controller.periodic-switching.rho`"),
            "{:?}",
            s.warnings
        );
        let e = s
            .controller_spec(Method::PeriodicSwitching)
            .unwrap_err()
            .to_string();
        assert!(e.contains("`controller.periodic-switching.rho`"), "{e}");
        // ... but a bad value of the method that runs is an error.
        let e = error(&format!("{OK}[controller.monitoring]\nmu = -1\n"));
        assert!(e.contains("`controller.monitoring.mu`"), "{e}");
        // The shared key keeps its own name.
        let e = error(&format!(
            "{OK}period = -1\n[controller.periodic-switching]\nrho = 9.3\n"
        ));
        assert!(e.contains("`controller.period`"), "{e}");
        let e = error(&format!("{OK}[controller.gradient]\nmethod = \"newton\"\n"));
        assert!(e.contains("controller.gradient.method"), "{e}");
        let e = error(&format!("{OK}[controller.gradient]\ngainn = 1\n"));
        assert!(e.contains("gainn"), "{e}");
        // A per-method table holds keys of its method only.
        let e = error(&format!("{OK}[controller.gradient]\nmu = 0.2\n"));
        assert!(
            e.contains("`controller.gradient.mu`") && e.contains("not a key of the gradient"),
            "{e}"
        );
        // Types are checked for every method, run or not.
        let e = error(&format!("{OK}[controller.newton]\ngain = \"fast\"\n"));
        assert!(e.contains("`controller.newton.gain`"), "{e}");
        let e = error(&OK.replace("method = \"monitoring\"", ""));
        assert!(
            e.contains("`controller.method`") && e.contains("missing"),
            "{e}"
        );
    }

    /// Newton's dither frequencies 1000/1300/1600 coincide (w1 + w3 = 2 w2): a scenario that
    /// runs another method still runs, with a warning; running Newton is an error that names
    /// the key.
    #[test]
    fn a_method_that_is_not_run_does_not_block_the_others() {
        let text = format!("{OK}[controller.newton]\nfrequencies = [1000.0, 1300.0]\n");
        Scenario::from_toml(&text, "ok.toml").unwrap();
        let text = format!(
            "{}\n[controller.newton]\nfrequencies = [1000.0, 1300.0, 1600.0]\n",
            OK.replace("x0 = [1.0, 1.0]", "x0 = [1.0, 1.0, 1.0]")
                .replace("x1^2 + x2^2", "x1^2 + x2^2 + x3^2")
        );
        let s = Scenario::from_toml(&text, "ok.toml").unwrap();
        assert!(
            s.warnings
                .iter()
                .any(|w| w.contains("controller.newton.frequencies")),
            "{:?}",
            s.warnings
        );
        run(&s, RunOptions { record: false }).unwrap();
        let e = smesc_sim::run_method(&s, smesc_sim::Method::Newton, RunOptions { record: false })
            .unwrap_err()
            .to_string();
        assert!(e.contains("`controller.newton.frequencies`"), "{e}");
    }

    /// Two equal gradient frequencies in a file that runs another method: it still runs, and
    /// its warnings name the key under the method's table (what `smesc` prints).
    #[test]
    fn equal_gradient_frequencies_in_a_method_not_run_warn() {
        let text = format!("{OK}[controller.gradient]\nfrequencies = [50.0, 50.0]\n");
        let s = Scenario::from_toml(&text, "g.toml").unwrap();
        assert_eq!(s.warnings.len(), 1, "{:?}", s.warnings);
        let w = &s.warnings[0];
        assert!(
            w.starts_with("g.toml: the gradient method would not run"),
            "{w}"
        );
        assert!(w.contains("`controller.gradient.frequencies`"), "{w}");
        run(&s, RunOptions { record: false }).unwrap();
        let e = smesc_sim::run_method(
            &s,
            smesc_sim::Method::Gradient,
            RunOptions { record: false },
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("controller.") && e.contains("frequencies"),
            "{e}"
        );
        // Distinct frequencies: no warning.
        let text = format!("{OK}[controller.gradient]\nfrequencies = [50.0, 70.0]\n");
        assert!(Scenario::from_toml(&text, "g.toml")
            .unwrap()
            .warnings
            .is_empty());
    }

    /// The discretization warning reads the band width of the method that ran: a per-method
    /// `epsilon` gives the band and the suggested step (the shared key once did).
    #[test]
    fn the_discretization_warning_uses_the_methods_own_epsilon() {
        let text = std::fs::read_to_string(scenario_path("discretization-ch3.4")).unwrap();
        let text = text.replace(
            "epsilon = 0.02",
            "epsilon = 0.5\n[controller.periodic-switching]\nepsilon = 0.02",
        );
        let s = Scenario::from_toml(&text, "d.toml").unwrap();
        let d = summary(&s).discretization.expect("band skips");
        assert_eq!(d.epsilon, 0.02);
        assert!(
            (d.suggested_dt - s.dt_s * 0.5 * 0.02 / d.rho_grad_dt).abs() < 1e-15,
            "{d:?}"
        );
    }

    #[test]
    fn type_errors_and_bad_toml_name_the_file() {
        let e = error(&OK.replace("mu = 0.1", "mu = \"small\""));
        assert!(e.starts_with("bad.toml:") && e.contains("mu"), "{e}");
        let e = error("name = ");
        assert!(e.starts_with("bad.toml:"), "{e}");
        let e = Scenario::from_file(std::path::Path::new("/nonexistent/s.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("/nonexistent/s.toml"), "{e}");
    }
}
