//! The canary's firmware loops run: each controller, built by `build_all`, climbs the thesis'
//! ch. 2.8 map from x0 = (-1.5, -1.5) through its fixed-size step function.

use smesc_nostd_canary::{
    build_all, firmware_checkpoint, firmware_resume, firmware_step, firmware_step_gradient,
    firmware_step_limited, firmware_step_newton, firmware_step_switching, Controller, Fault,
    Limits, Step, CHECKPOINT_WORDS,
};

fn h(x: &[f64; 2]) -> f64 {
    -(x[0] * x[0] + (x[1] - x[0] * x[0]).powi(2))
}

/// Runs `steps` samples and returns `y` at the end.
fn run(steps: usize, mut step: impl FnMut(f64, &mut [f64; 2], &mut [f64; 2]) -> Step) -> f64 {
    let (mut x, mut u) = ([-1.5, -1.5], [0.0; 2]);
    let y0 = h(&x);
    for _ in 0..steps {
        let s = step(h(&x), &mut x, &mut u);
        assert!(s.fault.is_none(), "{s:?}");
    }
    assert!(h(&x) > y0, "no progress from y(0) = {y0}: {x:?}");
    h(&x)
}

#[test]
fn every_firmware_step_climbs_the_ch_2_8_map() {
    let (mut m, mut s, mut g, mut n) = build_all().unwrap();
    // y(0) = -(2.25 + 14.0625) = -16.31; each ends within 0.01 of the maximum y* = 0.
    assert!(run(100_000, |y, x, u| firmware_step(&mut m, y, x, u)) > -0.01);
    // The periodic-switching law here runs at half the thesis' rates (`eta = 0.5`, `Ts / eta`),
    // which also keeps `rho |dh/dx| dt` inside a band from (-1.5, -1.5).
    assert!(run(200_000, |y, x, u| firmware_step_switching(&mut s, y, x, u)) > -0.01);
    assert!(run(100_000, |y, x, u| firmware_step_gradient(&mut g, y, x, u)) > -0.01);
    assert!(run(30_000, |y, x, u| firmware_step_newton(&mut n, y, x, u)) > -0.01);
}

#[test]
fn every_controller_checkpoints_into_the_firmware_buffer() {
    let (mut m, mut s, mut g, mut n) = build_all().unwrap();
    let controllers: [&mut dyn Controller; 4] = [&mut m, &mut s, &mut g, &mut n];
    for c in controllers {
        let mut words = [0; CHECKPOINT_WORDS];
        let len = firmware_checkpoint(c, &mut words).unwrap();
        assert_eq!(len, c.state_len());
        assert!(len <= CHECKPOINT_WORDS);
        firmware_resume(c, &words, len).unwrap();
        assert!(firmware_resume(c, &words, len - 1).is_err());
    }
}

#[test]
fn every_controller_keeps_the_firmware_limits() {
    const LOWER: [f64; 2] = [-1.6, -1.6];
    const UPPER: [f64; 2] = [0.5, 0.5];
    const RATE: [f64; 2] = [100.0, 100.0];
    let limits = Limits::new(&LOWER, &UPPER, Some(&RATE)).unwrap();
    let (mut m, mut s, mut g, mut n) = build_all().unwrap();
    let controllers: [&mut dyn Controller; 4] = [&mut m, &mut s, &mut g, &mut n];
    for c in controllers {
        let (mut x, mut u) = ([-1.5, -1.5], [0.0; 2]);
        // 15 s: the cap x2 <= 0.5 lies across the valley x2 = x1^2 the unlimited runs follow,
        // so the sliding-mode runs take longer (within 0.1 of x* by 10 s).
        for _ in 0..150_000 {
            firmware_step_limited(c, h(&x), &mut x, &mut u, &limits);
            assert!(limits.contains(&x), "{x:?}");
        }
        // The optimum (0, 0) lies inside the box.
        assert!(h(&x) > -0.01, "{x:?}");
    }
}

/// Each method of the core's registry, through its generated firmware module: its defaults
/// build, its step moves the inputs on the ch. 2.8 map with every step taken, and its checkpoint fits
/// the firmware buffer and resumes.
macro_rules! every_method {
    (() $($(#[$doc:meta])* $variant:ident $snake:ident $name:literal (kind $code:literal): $ty:ty = $build:expr;)*) => {{
        let mut names = Vec::new();
        $({
            let mut c = smesc_nostd_canary::$snake::build().expect($name);
            let (mut x, mut u) = ([-1.5, -1.5], [0.0; 2]);
            for _ in 0..2_000 {
                let s = smesc_nostd_canary::$snake::step(&mut c, h(&x), &mut x, &mut u);
                // A discretization warning (a skipped band at the thesis' rates) is allowed.
                let refused = matches!(
                    s.fault,
                    Some(Fault::NonFiniteMeasurement | Fault::WrongLength { .. } | Fault::LimitsUnsupported)
                );
                assert!(!refused, "{}: {s:?}", $name);
            }
            assert_ne!(x, [-1.5, -1.5], "{} moved nothing", $name);
            let mut words = [0; CHECKPOINT_WORDS];
            let len = firmware_checkpoint(&c, &mut words).expect($name);
            firmware_resume(&mut c, &words, len).expect($name);
            names.push($name);
        })*
        names
    }};
}

#[test]
fn every_method_of_the_registry_has_a_firmware_step() {
    let names = smesc_core::for_each_method!(every_method!());
    assert!(
        names.contains(&"monitoring") && names.contains(&"bounded-es"),
        "{names:?}"
    );
}
