//! `smesc run` on a scenario whose objective uses the time `t`: the shipped
//! `scenarios/moving-bowl.toml`, whose maximum moves on `x*(t) = (sin 0.5t, 0.5 cos 0.5t)`.

mod common;
use common::*;

fn optimum(t: f64) -> [f64; 2] {
    [(0.5 * t).sin(), 0.5 * (0.5 * t).cos()]
}

fn distance(x: &[f64], t: f64) -> f64 {
    let o = optimum(t);
    ((x[0] - o[0]).powi(2) + (x[1] - o[1]).powi(2)).sqrt()
}

#[test]
fn bounded_es_follows_a_maximum_that_moves_with_t() {
    let out = tmp("moving-bowl");
    let o = smesc(&[
        "run",
        "scenarios/moving-bowl.toml",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(s["method"], "bounded-es");
    assert_eq!(s["stop_reason"], "end");
    let t_end = s["t_end"].as_f64().unwrap();
    assert_eq!(t_end, 40.0);
    let x: Vec<f64> = s["x_final"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    // The optimum has moved: x*(40) = (0.913, 0.208) from x*(0) = (0, 0.5).
    assert!(distance(&optimum(0.0), t_end) > 0.9);
    let d_end = distance(&x, t_end);
    let d_start = distance(&x, 0.0);
    eprintln!("||x(t_end) - x*(t_end)|| = {d_end}, from x*(0): {d_start}");
    assert!(d_end < TRACKING_END, "final distance {d_end}");
    assert!(
        d_start > 4.0 * d_end,
        "the input is where the optimum went, not where it was: {d_start}"
    );
    // y at the end is the map at x(t_end) and t_end: -(distance^2)
    let y = s["y_final"].as_f64().unwrap();
    assert!((y + d_end * d_end).abs() < 1e-12, "y_final {y}");

    // Over the last half of the run the input stays near the optimum of each row's time.
    let csv = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (ct, cx1, cx2) = (col("t"), col("x1"), col("x2"));
    let mut worst = 0.0f64;
    let mut rows = 0;
    for line in lines {
        let v: Vec<f64> = line.split(',').map(|f| f.parse().unwrap()).collect();
        if v[ct] >= t_end / 2.0 {
            worst = worst.max(distance(&[v[cx1], v[cx2]], v[ct]));
            rows += 1;
        }
    }
    eprintln!("largest distance over t >= 20 s: {worst} ({rows} rows)");
    assert!(rows > 1000);
    assert!(
        worst < TRACKING_TAIL,
        "largest distance over the last half {worst}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

/// The bounds on the distance from the optimum of the moment: measured (printed with
/// `cargo test -p smesc-cli --test time -- --nocapture`) 0.141 at t_end = 40 s (0.823 from
/// where the optimum was at t = 0) and at most 0.169 over t >= 20 s, the dither of amplitude
/// a = 0.1 included; the margin is for another platform's `sin`.
const TRACKING_END: f64 = 0.2;
const TRACKING_TAIL: f64 = 0.25;
