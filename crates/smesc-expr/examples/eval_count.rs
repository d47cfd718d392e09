//! A fixed number of evaluations, for counting instructions (which repeat exactly, where
//! wall-clock time on a shared machine does not): `eval_count rosenbrock|large scalar|batch
//! REPS` evaluates the map REPS times at one point, or REPS batches of 64 points.
//! `docs/performance.md` counts it with `valgrind --tool=callgrind` at two REPS and takes the
//! difference, which leaves out parsing and start-up.

use smesc_expr::Expr;
use std::hint::black_box;
const ROSENBROCK: &str = "-(x1^2 + (x2 - x1^2)^2)";
const LARGE: &str = "-((x1-1)^2 + 100*(x2 - x1^2)^2 + (x3 - 0.5)^4 \
                     + sin(x1*x2) * exp(-0.1*(x3^2 + x4^2)) + x4^2/(1 + x1^2))";
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let (src, n) = if a[1] == "large" {
        (LARGE, 4)
    } else {
        (ROSENBROCK, 2)
    };
    let reps: usize = a[3].parse().unwrap();
    let e = Expr::parse(src, n).unwrap();
    let mut acc = 0.0;
    if a[2] == "scalar" {
        let mut x = [0.7, -0.3, 0.2, 1.1];
        for i in 0..reps {
            x[0] = 0.7 + (i % 7) as f64 * 1e-3;
            acc += e.eval(black_box(&x[..n]));
        }
    } else {
        let cols: Vec<Vec<f64>> = (0..n)
            .map(|v| {
                (0..64)
                    .map(|p| ((p * 13 + v * 5) % 17) as f64 * 0.1 - 0.8)
                    .collect()
            })
            .collect();
        let refs: Vec<&[f64]> = cols.iter().map(|c| c.as_slice()).collect();
        let mut out = vec![0.0; 64];
        for _ in 0..reps {
            e.eval_batch(black_box(&refs), &mut out);
            acc += out[3];
        }
    }
    println!("{acc}");
}
