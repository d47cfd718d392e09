//! Five whole ch. 2.8 runs (200 000 steps each) of the simulator, for instruction counts:
//! `one_run builtin|expr [SCENARIO]`, the map built in or as an expression, and another
//! shipped scenario's name on the same map (`thesis-fig-3.2`, the periodic switching function).
use smesc_sim::{run, RunOptions, Scenario};
fn main() {
    let which = std::env::args().nth(1).unwrap_or_default();
    let name = std::env::args().nth(2);
    let path = format!(
        "{}/../../scenarios/{}.toml",
        env!("CARGO_MANIFEST_DIR"),
        name.as_deref().unwrap_or("thesis-fig-2.8")
    );
    let path = path.as_str();
    let text = std::fs::read_to_string(path).unwrap();
    let line = if which == "builtin" {
        "map = \"rosenbrock\""
    } else {
        "objective = \"-(x1^2 + (x2 - x1^2)^2)\""
    };
    let text = text.replace("objective = \"-(x1^2 + (x2 - x1^2)^2)\"", line);
    let s = Scenario::from_toml(&text, path).unwrap();
    let mut acc = 0.0;
    for _ in 0..5 {
        acc += run(&s, RunOptions { record: true })
            .unwrap()
            .summary
            .y_final;
    }
    println!("{acc}");
}
