//! Sweep throughput: runs of the ch. 2.8 scenario (`scenarios/thesis-fig-2.8.toml`, the
//! monitoring function, dt = 1e-4) from seeded initial conditions, in lockstep batches
//! (`smesc_sim::run_batch`, what `smesc sweep` runs), against the hand-written C loop of one run,
//! in one criterion run so that the ratios are measured under the same machine load.
//! Throughput is in steps (elements) per second, summed over the runs.
//!
//! - `c_reference`: the C loop, one run (the baseline);
//! - `single_runs/builtin`: the runs one after the other through `smesc_sim::run_method`;
//! - `batch/builtin`, `batch/expression`: the same runs as one batch on one core, with the
//!   built-in Rosenbrock map and with the map as an expression;
//! - `batch_threads/1`, `batch_threads/2`: the runs split into batches as `smesc sweep` splits
//!   them, on a rayon pool of one and of two threads;
//! - `switching/builtin`, `switching/expression`: one batch of the periodic switching function
//!   (`scenarios/thesis-fig-3.2.toml`, ch. 3.4) from 64 starts within 0.25 of its `x0`, which
//!   keep every band and so run in lanes;
//! - `observer/builtin`: one batch of the monitoring function with the norm observer
//!   (`scenarios/successors-ch2.8.toml`) from the same seeded starts as `batch/builtin`;
//! - `gradient/builtin`, `newton/builtin`: one batch of each dither baseline with its defaults
//!   on the same scenario and from the same starts as `batch/builtin`, in lanes.
//!
//! Run: `cargo bench -p smesc-bench --bench batch`.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use smesc_bench::c_reference_run;
use smesc_sim::{run_batch, run_method, Method, RunOptions, Scenario, Start};
use std::hint::black_box;

/// Steps of each run (2 s of the scenario).
const STEPS: u64 = 20_000;
/// Runs of the sweep.
const RUNS: usize = 64;

fn scenario(map_line: &str) -> Scenario {
    shipped("thesis-fig-2.8", map_line)
}

fn shipped(name: &str, map_line: &str) -> Scenario {
    let path = format!("{}/../../scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    let path = path.as_str();
    let text = std::fs::read_to_string(path).expect("shipped scenario");
    let text = text
        .replace("objective = \"-(x1^2 + (x2 - x1^2)^2)\"", map_line)
        .replace("t_end = 20.0", &format!("t_end = {}", STEPS as f64 * 1e-4));
    let s = Scenario::from_toml(&text, path).expect("valid scenario");
    assert_eq!(s.steps(), STEPS);
    s
}

fn starts() -> Vec<Start> {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    (0..RUNS)
        .map(|_| Start {
            x0: vec![rng.gen_range(-2.0..2.0), rng.gen_range(-2.0..2.0)],
            noise_seed: None,
        })
        .collect()
}

const QUIET: RunOptions = RunOptions { record: false };

/// Starts within 0.25 of ch. 3.4's `x0 = (-1.5, 1.5)` in `x1`.
fn switching_starts() -> Vec<Start> {
    (0..RUNS)
        .map(|i| Start {
            x0: vec![-1.75 + 0.5 * i as f64 / RUNS as f64, 1.5],
            noise_seed: None,
        })
        .collect()
}

fn sum_y(s: &Scenario, starts: &[Start]) -> f64 {
    sum_y_of(s, Method::Monitoring, starts)
}

fn sum_y_of(s: &Scenario, method: Method, starts: &[Start]) -> f64 {
    run_batch(s, method, starts, QUIET)
        .expect("valid runs")
        .iter()
        .map(|o| o.summary.y_final)
        .sum()
}

fn sweep(c: &mut Criterion) {
    let builtin = scenario("map = \"rosenbrock\"");
    let expression = scenario("objective = \"-(x1^2 + (x2 - x1^2)^2)\"");
    let starts = starts();

    let mut g = c.benchmark_group("sweep");
    g.sample_size(10);
    g.throughput(Throughput::Elements(STEPS));
    g.bench_function("c_reference", |b| {
        b.iter(|| c_reference_run(black_box([-1.5, -1.5]), STEPS))
    });
    g.throughput(Throughput::Elements(STEPS * RUNS as u64));
    g.bench_function("single_runs/builtin", |b| {
        b.iter(|| {
            starts
                .iter()
                .map(|st| {
                    run_method(&st.scenario(&builtin), Method::Monitoring, QUIET)
                        .expect("valid run")
                        .summary
                        .y_final
                })
                .sum::<f64>()
        })
    });
    g.bench_function("batch/builtin", |b| {
        b.iter(|| sum_y(&builtin, black_box(&starts)))
    });
    g.bench_function("batch/expression", |b| {
        b.iter(|| sum_y(&expression, black_box(&starts)))
    });
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("a pool");
        // As `smesc sweep` splits its runs.
        let chunk = smesc_sim::batch_len(RUNS, threads);
        g.bench_function(format!("batch_threads/{threads}"), |b| {
            b.iter(|| {
                pool.install(|| {
                    starts
                        .par_chunks(chunk)
                        .map(|part| sum_y(&builtin, part))
                        .sum::<f64>()
                })
            })
        });
    }
    let switching = shipped("thesis-fig-3.2", "map = \"rosenbrock\"");
    let switching_expr = shipped("thesis-fig-3.2", "objective = \"-(x1^2 + (x2 - x1^2)^2)\"");
    let near = switching_starts();
    let ps = Method::PeriodicSwitching;
    g.bench_function("switching/builtin", |b| {
        b.iter(|| sum_y_of(&switching, ps, black_box(&near)))
    });
    g.bench_function("switching/expression", |b| {
        b.iter(|| sum_y_of(&switching_expr, ps, black_box(&near)))
    });
    let observer = shipped("successors-ch2.8", "map = \"rosenbrock\"");
    g.bench_function("observer/builtin", |b| {
        b.iter(|| sum_y_of(&observer, Method::MonitoringObserver, black_box(&starts)))
    });
    // The dither baselines with their defaults, in lanes.
    for (name, method) in [
        ("gradient/builtin", Method::Gradient),
        ("newton/builtin", Method::Newton),
    ] {
        g.bench_function(name, |b| {
            b.iter(|| sum_y_of(&builtin, method, black_box(&starts)))
        });
    }
    g.finish();
}

criterion_group!(benches, sweep);
criterion_main!(benches);
