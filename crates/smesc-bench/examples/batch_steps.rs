//! One batch of ch. 2.8 runs (as `benches/batch.rs` runs them), for instruction counts:
//! `valgrind --tool=callgrind target/release/examples/batch_steps builtin 64 20000` (`builtin`,
//! `expression`, or the one-run baselines `c` and `core`, then the runs, the steps and the
//! method's scenario name, `monitoring` by default, and a shipped scenario's name,
//! `thesis-fig-2.8` by default. The monitoring function (with or without the norm observer), the
//! periodic switching laws, the dither baselines with their unit-vector laws and bounded ES run
//! in lanes, the hybrid in the general lockstep batch.
//! With the default scenario the runs start on `x2 = 1.5` from `x1 = -2` to `2`; with another,
//! within 0.25 of its `x1` and on its `x2`. Last, a measurement noise std, each run seeded with
//! its index). `bowl-N` for the map runs a bowl of N inputs, an expression, instead of a
//! scenario.
use smesc_sim::{run_batch, Method, RunOptions, Scenario, Start};

fn main() {
    let mut args = std::env::args().skip(1);
    let map = args.next().unwrap_or_else(|| "builtin".into());
    let runs: usize = args.next().map_or(64, |s| s.parse().expect("a run count"));
    let steps: u64 = args
        .next()
        .map_or(20_000, |s| s.parse().expect("a step count"));
    let method = args.next().map_or(Method::Monitoring, |s| {
        Method::parse(&s).expect("a method's scenario name")
    });
    // The baselines of one run: the C loop, and the core controller with the map in Rust.
    if map == "c" || map == "core" {
        let run = if map == "c" {
            smesc_bench::c_reference_run
        } else {
            smesc_bench::core_run
        };
        let y: f64 = (0..runs).map(|_| run([-1.5, -1.5], steps)).sum();
        println!("{y}");
        return;
    }
    let name = args.next();
    // Many inputs: the bowl `-sum (x_i - c_i)^2`, `c_i = 0.2 sin(i)`, of `bowl-N`'s N inputs as
    // an expression, the runs from `x_i = -0.5` to `0.5` (the method's defaults).
    if let Some(n) = map.strip_prefix("bowl-") {
        let n: usize = n.parse().expect("bowl-N, N the number of inputs");
        let terms: Vec<String> = (1..=n)
            .map(|i| format!("(x{i} - ({}))^2", 0.2 * (i as f64).sin()))
            .collect();
        let text = format!(
            "name = \"bowl-{n}\"\nt_end = {}\n[plant]\nkind = \"static\"\n\
             objective = \"-({})\"\nx0 = {:?}\n[controller]\nmethod = \"{}\"\n",
            steps as f64 * 1e-4,
            terms.join(" + "),
            vec![0.0; n],
            method.name()
        );
        let s = Scenario::from_toml(&text, "bowl").expect("valid scenario");
        let starts: Vec<Start> = (0..runs)
            .map(|i| Start {
                x0: vec![-0.5 + i as f64 / runs as f64; n],
                noise_seed: None,
            })
            .collect();
        let out = run_batch(&s, method, &starts, RunOptions { record: false }).expect("valid runs");
        let y: f64 = out.iter().map(|o| o.summary.y_final).sum();
        println!("{y}");
        return;
    }
    let path = format!(
        "{}/../../scenarios/{}.toml",
        env!("CARGO_MANIFEST_DIR"),
        name.as_deref().unwrap_or("thesis-fig-2.8")
    );
    let path = path.as_str();
    let line = match map.as_str() {
        "builtin" => "map = \"rosenbrock\"",
        _ => "objective = \"-(x1^2 + (x2 - x1^2)^2)\"",
    };
    let text = std::fs::read_to_string(path)
        .expect("shipped scenario")
        .replace("objective = \"-(x1^2 + (x2 - x1^2)^2)\"", line)
        .replace("t_end = 20.0", &format!("t_end = {}", steps as f64 * 1e-4));
    let mut s = Scenario::from_toml(&text, path).expect("valid scenario");
    // Measurement noise of this std, each run with its own seed.
    let noise: Option<f64> = args.next().map(|v| v.parse().expect("a noise std"));
    if let Some(std) = noise {
        let set = smesc_sim::overrides::parse_assignment(&format!("noise.std={std}"))
            .expect("an assignment");
        s = s.with_overrides(&[set]).expect("a valid noise");
    }
    let starts: Vec<Start> = (0..runs)
        .map(|i| Start {
            x0: match name {
                None => vec![-2.0 + 4.0 * i as f64 / runs as f64, 1.5],
                Some(_) => {
                    let x = &s.plant.x0;
                    vec![x[0] - 0.25 + 0.5 * i as f64 / runs as f64, x[1]]
                }
            },
            noise_seed: noise.map(|_| i as u64),
        })
        .collect();
    let out = run_batch(&s, method, &starts, RunOptions { record: false }).expect("valid runs");
    let y: f64 = out.iter().map(|o| o.summary.y_final).sum();
    println!("{y}");
}
