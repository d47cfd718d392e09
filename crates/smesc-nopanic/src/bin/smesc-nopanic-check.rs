//! Links every `#[no_panic]` wrapper of `smesc-nopanic` into one optimized binary, which is
//! where the check happens: `cargo build --release -p smesc-nopanic` fails to link if any of
//! them can panic. Running it steps each controller a little on the ch. 2.8 map, through
//! `black_box` so nothing is folded away, and prints one line per controller.

use std::hint::black_box;

use smesc_core::{
    GradientConfig, GradientEsc, GradientUnitVectorEsc, NewtonConfig, NewtonEsc,
    NewtonUnitVectorEsc,
};
use smesc_nopanic as np;

fn h(x: &[f64]) -> f64 {
    -(x[0] * x[0] + (x[1] - x[0] * x[0]).powi(2))
}

/// Steps a controller through its wrappers: plain and limited steps, a snapshot and a restore.
macro_rules! exercise {
    ($name:expr, $c:expr, $n:expr, $step:path, $limited:path, $save:path, $restore:path) => {{
        let mut c = $c;
        let mut theta = [-1.5; 3];
        let mut u = [0.0; 3];
        let (lower, upper) = ([-1.6; $n], [1.0; $n]);
        let rate = [50.0; $n];
        let limits = np::limits_new(&lower, &upper, Some(&rate)).expect("valid limits");
        let mut words = [0u64; 64];
        for k in 0..1_000 {
            let y = h(black_box(&theta[..]));
            let th = &mut theta[..$n];
            let s = if k % 2 == 0 {
                $step(&mut c, y, th, &mut u[..$n])
            } else {
                $limited(&mut c, y, th, &mut u[..$n], &limits)
            };
            black_box(s);
        }
        let len = $save(&c, black_box(&mut words)).expect("buffer large enough");
        $restore(&mut c, black_box(&words[..len])).expect("own snapshot");
        println!(
            "{}: theta = {:?}, snapshot of {len} words",
            $name,
            &theta[..$n]
        );
    }};
}

/// Every method of the core's registry, at two inputs, through its module of wrappers.
macro_rules! every_method {
    (() $($(#[$doc:meta])* $variant:ident $snake:ident $name:literal (kind $code:literal): $ty:ty = $build:expr;)*) => {
        $(exercise!(
            $name,
            np::$snake::build().unwrap(),
            2,
            np::$snake::step,
            np::$snake::step_limited,
            np::$snake::save,
            np::$snake::restore
        );)*
    };
}

fn main() {
    smesc_core::for_each_method!(every_method!());
    exercise!(
        "gradient, capacity 8, n = 3",
        GradientEsc::<8>::with_inputs(GradientConfig::for_inputs(3), 3).unwrap(),
        3,
        np::gradient_cap8_step,
        np::gradient_cap8_step_limited,
        np::gradient_cap8_save,
        np::gradient_cap8_restore
    );
    exercise!(
        "Newton, capacity 8, n = 3",
        NewtonEsc::<8>::with_inputs(NewtonConfig::for_inputs(3), 3).unwrap(),
        3,
        np::newton_cap8_step,
        np::newton_cap8_step_limited,
        np::newton_cap8_save,
        np::newton_cap8_restore
    );
    exercise!(
        "gradient unit vector, capacity 8, n = 3",
        GradientUnitVectorEsc::<8>::with_inputs(
            GradientConfig {
                gain: 0.5,
                ..GradientConfig::for_inputs(3)
            },
            3
        )
        .unwrap(),
        3,
        np::gradient_uv_cap8_step,
        np::gradient_uv_cap8_step_limited,
        np::gradient_uv_cap8_save,
        np::gradient_uv_cap8_restore
    );
    exercise!(
        "Newton unit vector, capacity 8, n = 3",
        NewtonUnitVectorEsc::<8>::with_inputs(
            NewtonConfig {
                gain: 0.5,
                gradient_lowpass: Some(10.0),
                ..NewtonConfig::for_inputs(3)
            },
            3
        )
        .unwrap(),
        3,
        np::newton_uv_cap8_step,
        np::newton_uv_cap8_step_limited,
        np::newton_uv_cap8_save,
        np::newton_uv_cap8_restore
    );
    exercise!(
        "gradient, N = 1",
        GradientEsc::<1>::new(GradientConfig::default()).unwrap(),
        1,
        np::gradient1_step,
        np::gradient1_step_limited,
        np::gradient1_save,
        np::gradient1_restore
    );
    exercise!(
        "gradient, N = 3",
        GradientEsc::<3>::new(GradientConfig::default()).unwrap(),
        3,
        np::gradient3_step,
        np::gradient3_step_limited,
        np::gradient3_save,
        np::gradient3_restore
    );
    exercise!(
        "Newton, N = 1",
        NewtonEsc::<1>::new(NewtonConfig::default()).unwrap(),
        1,
        np::newton1_step,
        np::newton1_step_limited,
        np::newton1_save,
        np::newton1_restore
    );
    exercise!(
        "Newton, N = 3",
        NewtonEsc::<3>::new(NewtonConfig::default()).unwrap(),
        3,
        np::newton3_step,
        np::newton3_step_limited,
        np::newton3_save,
        np::newton3_restore
    );
}
