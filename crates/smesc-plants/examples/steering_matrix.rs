//! Prints a steering problem as JSON: `inputs`, `seed`, `condition`, the response matrix `r`
//! (rows), the target orbit `b`, the optimum `x_star` and the singular values, every number
//! written so that it reads back to the same bits. Other tools (the Xopt comparison,
//! `crates/smesc-core/tests/xopt/steering_compare.py`) read it to pose the same problem.
//!
//! Usage: `cargo run -p smesc-plants --example steering_matrix -- INPUTS [SEED] [CONDITION]`
//! (defaults: seed 1, condition 100, as `kind = "steering"`).

use smesc_plants::steering::Steering;

fn list(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
    format!("[{}]", items.join(", "))
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: steering_matrix INPUTS [SEED] [CONDITION]";
    let inputs: usize = match args.first().map(|a| a.parse()) {
        Some(Ok(n)) => n,
        _ => {
            eprintln!("{usage}");
            std::process::exit(2);
        }
    };
    let seed: u64 = args
        .get(1)
        .map_or(Ok(1), |a| a.parse())
        .unwrap_or_else(|_| {
            eprintln!("{usage}: SEED is an integer >= 0");
            std::process::exit(2);
        });
    let condition: f64 = args
        .get(2)
        .map_or(Ok(100.0), |a| a.parse())
        .unwrap_or_else(|_| {
            eprintln!("{usage}: CONDITION is a number");
            std::process::exit(2);
        });
    let s = Steering::new(inputs, seed, condition).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(2);
    });
    let rows: Vec<String> = s.response().chunks(inputs).map(list).collect();
    println!(
        "{{\"inputs\": {inputs}, \"seed\": {seed}, \"condition\": {condition:?}, \"r\": [{}], \"b\": {}, \"x_star\": {}, \"singular_values\": {}}}",
        rows.join(", "),
        list(s.target()),
        list(s.optimum()),
        list(s.singular_values())
    );
}
