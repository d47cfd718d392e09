//! One batch of 64 ch. 2.8 runs of 20 000 steps (`run_batch`, what `smesc sweep` runs), for
//! instruction counts: `valgrind --tool=callgrind target/release/examples/sweep_batch`.
use smesc_sim::{run_batch, Method, RunOptions, Scenario, Start};
fn main() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/thesis-fig-2.8.toml"
    );
    let text = std::fs::read_to_string(path).unwrap();
    let text = text
        .replace(
            "objective = \"-(x1^2 + (x2 - x1^2)^2)\"",
            "map = \"rosenbrock\"",
        )
        .replace("t_end = 20.0", "t_end = 2.0");
    let s = Scenario::from_toml(&text, path).unwrap();
    let starts: Vec<Start> = (0..64)
        .map(|i| Start {
            x0: vec![-2.0 + 0.06 * f64::from(i), 1.9 - 0.05 * f64::from(i)],
            noise_seed: None,
        })
        .collect();
    let out = run_batch(
        &s,
        Method::Monitoring,
        &starts,
        RunOptions { record: false },
    )
    .unwrap();
    let y: f64 = out.iter().map(|o| o.summary.y_final).sum();
    println!("{y}");
}
