//! One run of a dither problem (see `smesc_bench::dither`), by smesc or by oxictl, for
//! instruction counts: `valgrind --tool=callgrind target/release/examples/dither_steps
//! ch2.8-gradient-smesc`.
use smesc_bench::dither::{self as p, STEPS};

#[path = "../benches/oxictl_runs.rs"]
mod oxictl_runs;

fn main() {
    let which = std::env::args().nth(1).unwrap_or_default();
    let steps = std::env::args()
        .nth(2)
        .map_or(STEPS, |s| s.parse().expect("a step count"));
    let r = match which.as_str() {
        "ch2.8-gradient-smesc" => {
            p::run(&p::gradient_ch2_8_esc(), p::rosenbrock, [-1.5, -1.5], steps)
        }
        "ch2.8-gradient-oxictl" => oxictl_runs::gradient_ch2_8(steps),
        "quartic-gradient-smesc" => p::run(
            &p::gradient_quartic_esc(),
            |x: &[f64; 1]| p::quartic(x[0]),
            [-2.0],
            steps,
        ),
        "quartic-gradient-oxictl" => oxictl_runs::gradient_quartic(steps),
        "quartic-newton-smesc" => p::run(
            &p::newton_quartic_esc(),
            |x: &[f64; 1]| p::quartic(x[0]),
            [-2.0],
            steps,
        ),
        "quartic-newton-oxictl" => oxictl_runs::newton_quartic(steps),
        "bowl3-gradient-smesc" => {
            p::run(&p::gradient_bowl3_esc(), p::bowl3, [1.0, -1.0, 0.5], steps)
        }
        "bowl3-gradient-oxictl" => oxictl_runs::gradient_bowl3(steps),
        other => panic!("unknown problem {other:?}"),
    };
    println!("{r}");
}
