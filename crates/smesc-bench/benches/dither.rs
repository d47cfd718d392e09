//! The dither baselines' step against oxictl 0.1.1 (a Rust gradient/Newton ESC crate), side by
//! side in one criterion run so that the ratios are measured under the same machine load. Each
//! benchmark is one run of `STEPS` steps from the problem's start (the problems are listed in
//! `smesc_bench::dither`); throughput is in steps per second, so the time of one step is the
//! reciprocal.
//!
//! Run: `cargo bench -p smesc-bench --bench dither`.

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use smesc_bench::dither::{self as p, STEPS};

mod oxictl_runs;

fn dither(c: &mut Criterion) {
    let mut g = c.benchmark_group("dither_step");
    g.throughput(Throughput::Elements(STEPS));

    let esc = p::gradient_ch2_8_esc();
    g.bench_function("ch2.8/gradient/smesc", |b| {
        b.iter(|| p::run(black_box(&esc), p::rosenbrock, [-1.5, -1.5], STEPS))
    });
    g.bench_function("ch2.8/gradient/oxictl", |b| {
        b.iter(|| oxictl_runs::gradient_ch2_8(black_box(STEPS)))
    });

    let esc = p::gradient_quartic_esc();
    g.bench_function("quartic/gradient/smesc", |b| {
        b.iter(|| {
            p::run(
                black_box(&esc),
                |x: &[f64; 1]| p::quartic(x[0]),
                [-2.0],
                STEPS,
            )
        })
    });
    g.bench_function("quartic/gradient/oxictl", |b| {
        b.iter(|| oxictl_runs::gradient_quartic(black_box(STEPS)))
    });

    let esc = p::newton_quartic_esc();
    g.bench_function("quartic/newton/smesc", |b| {
        b.iter(|| {
            p::run(
                black_box(&esc),
                |x: &[f64; 1]| p::quartic(x[0]),
                [-2.0],
                STEPS,
            )
        })
    });
    g.bench_function("quartic/newton/oxictl", |b| {
        b.iter(|| oxictl_runs::newton_quartic(black_box(STEPS)))
    });

    let esc = p::gradient_bowl3_esc();
    g.bench_function("bowl3/gradient/smesc", |b| {
        b.iter(|| p::run(black_box(&esc), p::bowl3, [1.0, -1.0, 0.5], STEPS))
    });
    g.bench_function("bowl3/gradient/oxictl", |b| {
        b.iter(|| oxictl_runs::gradient_bowl3(black_box(STEPS)))
    });
    g.finish();
}

criterion_group!(benches, dither);
criterion_main!(benches);
