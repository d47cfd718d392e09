//! The time `t` in a scenario's objective: a static map and an LTI plant's output map are
//! evaluated at the time of each step, with and without measurement noise, and the errors that
//! list the variables name it.

use smesc_sim::{run, RunOptions, Scenario};

fn scenario(text: &str) -> Scenario {
    Scenario::from_toml(text, "time.toml").unwrap_or_else(|e| panic!("{e}"))
}

const STATIC: &str = r#"
name = "moving"
t_end = 2.0
dt = 1e-3
record_every = 7
[plant]
kind = "static"
objective = "-((x1 - sin(3*t))^2 + (x2 - 0.5*t)^2)"
x0 = [0.5, -0.5]
[controller]
method = "monitoring"
"#;

fn moving(x: &[f64], t: f64) -> f64 {
    let (a, b) = (x[0] - (3.0 * t).sin(), x[1] - 0.5 * t);
    -(a * a + b * b)
}

#[test]
fn a_static_map_is_evaluated_at_the_time_of_each_step() {
    for noise in ["", "[noise]\nstd = 0.01\nseed = 5\n"] {
        let s = scenario(&format!("{STATIC}{noise}"));
        assert!(s.plant.map.uses_time());
        let out = run(&s, RunOptions { record: true }).unwrap();
        let tr = &out.trace;
        let y_true = tr.y_true.as_ref().unwrap_or(&tr.y);
        let mut moved = 0.0f64;
        for k in 0..tr.t.len() {
            let x = [tr.x[0][k], tr.x[1][k]];
            let want = moving(&x, tr.t[k]);
            assert_eq!(y_true[k].to_bits(), want.to_bits(), "t = {}", tr.t[k]);
            moved = moved.max((want - moving(&x, 0.0)).abs());
        }
        assert!(moved > 1.0, "the map moved by {moved}");
        // the final output is the map at the final input and t_end
        let end = &out.summary;
        assert_eq!(end.y_final.to_bits(), moving(&end.x_final, 2.0).to_bits());
    }
}

#[test]
fn an_lti_plants_output_map_is_evaluated_at_the_time_of_each_step() {
    let s = scenario(
        r#"
name = "lti-moving"
t_end = 1.0
dt = 1e-3
record_every = 5
[plant]
kind = "lti"
a = [[0.0, 1.0], [-4.0, -2.0]]
b = [[1.0, 0.0], [0.0, 1.0]]
c = [[1.0, 0.0], [0.0, 1.0]]
z0 = [3.0, -1.5]
initial = "zero"
integrator = "rk4"
objective = "5 - ((z1 - cos(t))^2 + z2^2)"
[controller]
method = "monitoring"
eta = 1.0
"#,
    );
    assert!(s.plant.map.uses_time());
    let out = run(&s, RunOptions { record: true }).unwrap();
    let tr = &out.trace;
    assert_eq!(tr.position_name, "z");
    for k in 0..tr.t.len() {
        let (z1, z2, t) = (tr.position[0][k], tr.position[1][k], tr.t[k]);
        let a = z1 - t.cos();
        let want = 5.0 - (a * a + z2 * z2);
        assert_eq!(tr.y[k].to_bits(), want.to_bits(), "t = {t}");
    }
    // at t = 0 the map is 5 - ((3 - 1)^2 + 1.5^2)
    assert_eq!(tr.y[0], 5.0 - (4.0 + 2.25));
}

#[test]
fn the_errors_that_list_the_variables_name_t() {
    let err = |objective: &str, kind: &str| {
        let text = STATIC.replace(
            "objective = \"-((x1 - sin(3*t))^2 + (x2 - 0.5*t)^2)\"",
            &format!("objective = \"{objective}\""),
        );
        let text = if kind == "lti" {
            text.replace(
                "kind = \"static\"",
                "kind = \"lti\"\na = [[-1.0, 0.0], [0.0, -1.0]]\nb = [[1.0, 0.0], [0.0, 1.0]]\n\
                 c = [[1.0, 0.0], [0.0, 1.0]]",
            )
        } else {
            text
        };
        Scenario::from_toml(&text, "time.toml")
            .unwrap_err()
            .to_string()
    };
    let m = err("x1 + x3*t", "static");
    assert!(
        m.contains("`x3`") && m.contains("allowed variables are x1, x2 and t"),
        "{m}"
    );
    assert!(m.contains("so the map takes x1..x2 and t"), "{m}");
    let m = err("z1 + time", "lti");
    assert!(m.contains("`time`") && m.contains("z1, z2 and t"), "{m}");
    assert!(m.contains("z1..z2 and t"), "{m}");
}
