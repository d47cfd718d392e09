//! The cost of the controller step, each controller on the thesis' ch. 2.8 map: one whole run
//! of `STEPS` steps from x0 = (-1.5, -1.5), so the figure is the hot loop of a simulation.
//!
//! The `_limited` runs go through `step_limited` with a box and rate limits (which the
//! sliding-mode runs press against), to show what the limits cost; plain `step` has no trace
//! of them.
//!
//! Run: `cargo bench -p smesc-core --bench step`. Throughput is in steps (elements) per second.
//! To compare a change against the code before it, run `-- --save-baseline before` on the old
//! code and `-- --baseline before` on the new one, in the same session.
//!
//! Instruction counts, which do not depend on the machine's load: with `STEP_COUNT=<row>:<runs>`
//! the binary skips criterion and runs the row's whole run `runs` times (a row's name without
//! `step/`, e.g. `newton_limited:3`). Under `valgrind --tool=cachegrind`, the counts of 3 runs
//! less those of 1 are the cost of `2 * STEPS` steps, without the start-up of the process.

use criterion::{criterion_group, Criterion, Throughput};
use smesc_core::{
    Controller, GradientConfig, GradientEsc, Limits, MonitoringConfig, MonitoringEsc, NewtonConfig,
    NewtonEsc, SwitchingConfig, SwitchingEsc,
};
use std::hint::black_box;

const STEPS: u64 = 20_000;

#[inline(always)]
fn h(x: &[f64; 2]) -> f64 {
    let a = x[1] - x[0] * x[0];
    -(x[0] * x[0] + a * a)
}

fn run<C: Controller + Clone>(fresh: &C) -> f64 {
    let mut c = fresh.clone();
    let (mut x, mut u) = ([-1.5, -1.5], [0.0; 2]);
    for _ in 0..STEPS {
        let s = c.step(h(&x), &mut x, &mut u);
        black_box(&s);
    }
    x[0] + x[1]
}

/// The same run through `step_limited`, with a box the run presses against and a rate limit.
fn run_limited<C: Controller + Clone>(fresh: &C, limits: &Limits<'_>) -> f64 {
    let mut c = fresh.clone();
    let (mut x, mut u) = ([-1.5, -1.5], [0.0; 2]);
    for _ in 0..STEPS {
        let s = c.step_limited(h(&x), &mut x, &mut u, limits);
        black_box(&s);
    }
    x[0] + x[1]
}

/// The controllers and limits of the rows, built as in the criterion runs.
struct Rows {
    m: MonitoringEsc,
    s: SwitchingEsc,
    gr: GradientEsc<2>,
    nw: NewtonEsc<2>,
}

fn rows() -> Rows {
    Rows {
        m: MonitoringEsc::new(MonitoringConfig::thesis_ch2_8(2)).unwrap(),
        s: SwitchingEsc::new(SwitchingConfig::thesis_ch3_4(2)).unwrap(),
        gr: GradientEsc::<2>::new(GradientConfig::default()).unwrap(),
        nw: NewtonEsc::<2>::new(NewtonConfig::default()).unwrap(),
    }
}

/// `STEP_COUNT=<row>:<runs>`: the row's run `runs` times, outside criterion.
fn count(spec: &str) {
    let (row, runs) = spec.split_once(':').unwrap_or((spec, "1"));
    let runs: u32 = runs.parse().expect("STEP_COUNT: runs must be a number");
    let r = rows();
    let limits = Limits::new(&[-1.6, -1.6], &[1.0, 1.0], Some(&[100.0, 100.0])).unwrap();
    let mut sum = 0.0;
    for _ in 0..runs {
        sum += match row {
            "monitoring" => run(black_box(&r.m)),
            "switching" => run(black_box(&r.s)),
            "gradient" => run(black_box(&r.gr)),
            "newton" => run(black_box(&r.nw)),
            "monitoring_limited" => run_limited(black_box(&r.m), &limits),
            "switching_limited" => run_limited(black_box(&r.s), &limits),
            "gradient_limited" => run_limited(black_box(&r.gr), &limits),
            "newton_limited" => run_limited(black_box(&r.nw), &limits),
            _ => panic!("STEP_COUNT: no row {row}"),
        };
    }
    black_box(sum);
}

fn steps(c: &mut Criterion) {
    let mut g = c.benchmark_group("step");
    g.throughput(Throughput::Elements(STEPS));
    let Rows { m, s, gr, nw } = rows();
    g.bench_function("monitoring", |b| b.iter(|| run(black_box(&m))));
    g.bench_function("switching", |b| b.iter(|| run(black_box(&s))));
    g.bench_function("gradient", |b| b.iter(|| run(black_box(&gr))));
    g.bench_function("newton", |b| b.iter(|| run(black_box(&nw))));
    let limits = Limits::new(&[-1.6, -1.6], &[1.0, 1.0], Some(&[100.0, 100.0])).unwrap();
    g.bench_function("monitoring_limited", |b| {
        b.iter(|| run_limited(black_box(&m), &limits))
    });
    g.bench_function("switching_limited", |b| {
        b.iter(|| run_limited(black_box(&s), &limits))
    });
    g.bench_function("gradient_limited", |b| {
        b.iter(|| run_limited(black_box(&gr), &limits))
    });
    g.bench_function("newton_limited", |b| {
        b.iter(|| run_limited(black_box(&nw), &limits))
    });
    g.finish();
}

criterion_group!(benches, steps);

fn main() {
    if let Ok(spec) = std::env::var("STEP_COUNT") {
        count(&spec);
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
