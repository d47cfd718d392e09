//! The same problems as `smesc_bench::dither`, run through oxictl 0.1.1's extremum seeking
//! controllers with the same amplitudes, frequencies, cut-offs, gains and `dt`. oxictl has a
//! one-input and a two-input gradient controller and a one-input Newton controller; the
//! three-input problem runs three one-input gradient controllers on the same `y`, which is
//! what its two-input controller does per channel. Its Newton controller only maximizes, so it
//! is given `-y` to minimize.

use oxictl::extremum::{GradientEsc, GradientEsc2D, NewtonEsc};
use smesc_bench::dither::{bowl3, quartic, rosenbrock};
use std::hint::black_box;

const DT: f64 = 1e-4;

pub fn gradient_ch2_8(steps: u64) -> f64 {
    let mut esc = GradientEsc2D::<f64>::new(
        [-1.5, -1.5],
        [0.05, 0.05],
        [100.0, 130.0],
        10.0,
        10.0,
        0.5,
        DT,
        false,
    )
    .expect("valid parameters");
    let mut x = esc.probing_input();
    for _ in 0..steps {
        x = esc.update(rosenbrock(&x)).expect("infallible");
        black_box(&x);
    }
    x[0] + x[1]
}

pub fn gradient_quartic(steps: u64) -> f64 {
    let mut esc = GradientEsc::<f64>::new(-2.0, 0.05, 100.0, 10.0, 10.0, 0.5, DT, true)
        .expect("valid parameters");
    let mut x = esc.probing_input();
    for _ in 0..steps {
        x = esc.update(quartic(x)).expect("infallible");
        black_box(&x);
    }
    x
}

pub fn newton_quartic(steps: u64) -> f64 {
    let mut esc = NewtonEsc::<f64>::new(-2.0, 0.05, 1000.0, 50.0, 10.0, 5.0, 0.01, DT)
        .expect("valid parameters");
    let mut x = esc.probing_input();
    for _ in 0..steps {
        x = esc.update(-quartic(x)).expect("infallible");
        black_box(&x);
    }
    x
}

pub fn gradient_bowl3(steps: u64) -> f64 {
    // The same frequencies as smesc's defaults for three inputs.
    let w = smesc_bench::dither::gradient_bowl3().frequency;
    let x0 = [1.0, -1.0, 0.5];
    let mut esc: [GradientEsc<f64>; 3] = core::array::from_fn(|i| {
        GradientEsc::<f64>::new(x0[i], 0.05, w[i], 10.0, 10.0, 0.2, DT, true)
            .expect("valid parameters")
    });
    let mut x: [f64; 3] = core::array::from_fn(|i| esc[i].probing_input());
    for _ in 0..steps {
        let y = bowl3(&x);
        for i in 0..3 {
            x[i] = esc[i].update(y).expect("infallible");
        }
        black_box(&x);
    }
    x.iter().sum()
}
