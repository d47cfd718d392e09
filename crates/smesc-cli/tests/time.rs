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

/// The columns `names` of every row of the trace `path`, in that order.
fn trace_columns<const K: usize>(path: &std::path::Path, names: [&str; K]) -> Vec<[f64; K]> {
    let csv = std::fs::read_to_string(path).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let cols = names.map(|name| header.iter().position(|h| *h == name).unwrap());
    lines
        .map(|line| {
            let v: Vec<f64> = line.split(',').map(|f| f.parse().unwrap()).collect();
            cols.map(|c| v[c])
        })
        .collect()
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
    let mut worst = 0.0f64;
    let mut rows = 0;
    for [t, x1, x2] in trace_columns(&out.join("trace.csv"), ["t", "x1", "x2"]) {
        if t >= t_end / 2.0 {
            worst = worst.max(distance(&[x1, x2], t));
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

/// The largest distance of the input from `u*(t) = 5 - sin t` over the last fifth of a 20 s run
/// of a periodic-switching law on Brunton & Kutz's moving map, written with `t`, and the last
/// time the input was 0.1 or more from it.
fn switching_on_the_moving_map(law: &str, dt: f64, gains: &str, x0: f64) -> (f64, f64) {
    let out = tmp(&format!("bk-{law}-{dt}-{x0}"));
    std::fs::create_dir_all(&out).unwrap();
    let file = out.join("scenario.toml");
    let scenario = format!(
        "name = \"bk-moving\"\nt_end = 20.0\ndt = {dt:?}\nrecord_every = 1\n\
         [plant]\nkind = \"static\"\nobjective = \"25 - (5 - x1 - sin(t))^2\"\nx0 = [{x0:?}]\n\
         [controller]\nmethod = \"{law}\"\nperiod = 0.625\n{gains}"
    );
    std::fs::write(&file, scenario).unwrap();
    let o = smesc(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        out.join("run").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let (mut peak, mut last_outside) = (0.0f64, 0.0f64);
    for [t, x] in trace_columns(&out.join("run/trace.csv"), ["t", "x1"]) {
        let d = (x - (5.0 - t.sin())).abs();
        if t >= 16.0 {
            peak = peak.max(d);
        }
        if d >= 0.1 {
            last_outside = t;
        }
    }
    let _ = std::fs::remove_dir_all(&out);
    (peak, last_outside)
}

/// docs/methods.md, "The periodic-switching laws on a moving optimum": for `J = 25 - (u - u*)^2`
/// with `|du*/dt| <= v = 1`, band `eps = 0.1`, `rho = eps / (1.25 L dt)` (the discretization
/// condition, `L = 10`), the ramp `p = rho L / 12` and the drive through the bands
/// `D = sqrt(rho eps (rho^2 - v^2) / v)` (the thesis' law with the reference lead: `lambda = D`;
/// Salamah-Özgüner without it: `p = D`), the distance from `u*(t)` is bounded by
/// `D v / (2 (rho^2 - v^2)) + rho eps / (2 D)`: 0.1127 at the suite's `dt = 1e-3` (the gains of
/// benchmarks/brunton-kutz-moving-lead.toml), 0.1005 at `dt = 8e-4`, the sample time at which
/// the bound first promises a tube of 0.1.
///
/// Measured over the last fifth, which holds a moment of `v = 1` (t = 6 pi), from `u = 0`, 3 and
/// 10, the sampled laws' peak distance is 1.13 to 1.20 times the bound: 0.1284 to 0.1292
/// (thesis' law) and 0.1274 to 0.1280 (Salamah-Özgüner) at `dt = 1e-3`, 0.1187 to 0.1208 and
/// 0.1173 to 0.1187 at `dt = 8e-4`. So the tube of 0.1 is not held at `dt = 8e-4`, where the
/// continuous-time bound says it would be: the bound leaves out the sampling. (At `dt = 5e-4`
/// the peak moves between 0.048 and 0.118 with `D` from 10 to 25, docs/methods.md.)
#[test]
fn the_periodic_switching_laws_on_the_moving_brunton_kutz_optimum_exceed_the_bound_by_under_a_quarter(
) {
    let (eps, lipschitz, v) = (0.1, 10.0, 1.0);
    for dt in [1e-3, 8e-4] {
        let rho: f64 = eps / (1.25 * lipschitz * dt);
        let ramp = rho * lipschitz / 12.0;
        let drive = (rho * eps * (rho * rho - v * v) / v).sqrt();
        let bound = drive * v / (2.0 * (rho * rho - v * v)) + rho * eps / (2.0 * drive);
        let laws = [
            (
                "periodic-switching",
                format!(
                    "epsilon = {eps:?}\nrho = {rho:?}\nramp = {ramp:?}\nlambda = {drive:?}\n\
                     ramp_lead = 2.0\n"
                ),
            ),
            (
                "salamah-ozguner",
                format!("epsilon = {eps:?}\nrho = {rho:?}\nramp = {drive:?}\n"),
            ),
        ];
        for (law, gains) in &laws {
            for x0 in [0.0, 3.0, 10.0] {
                let (peak, last_outside) = switching_on_the_moving_map(law, dt, gains, x0);
                eprintln!(
                    "{law} dt = {dt}, u0 = {x0}: peak {peak:.4} over t >= 16 s, bound \
                     {bound:.4} (x {:.3}), last >= 0.1 away at t = {last_outside:.3} s",
                    peak / bound
                );
                assert!(
                    peak >= bound && peak <= 1.25 * bound,
                    "{law} dt = {dt}, u0 = {x0}: peak {peak} against the bound {bound}"
                );
                assert!(
                    peak > 0.1,
                    "{law} dt = {dt}: the 0.1 tube is held, peak {peak}"
                );
                assert!(last_outside > 16.0, "{law} dt = {dt}: {last_outside}");
            }
        }
    }
}
