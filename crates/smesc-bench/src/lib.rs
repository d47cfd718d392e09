//! The C reference loop of the ch. 2.8 run, and the same run through `smesc-core` with the map
//! written in Rust, for the benchmarks in `benches/run.rs`.

pub mod dither;

use smesc_core::{Controller, MonitoringConfig, MonitoringEsc};

#[allow(unsafe_code)]
mod ffi {
    extern "C" {
        pub fn smesc_reference_run(x1: f64, x2: f64, steps: std::os::raw::c_long, dt: f64) -> f64;
    }
}

/// Runs the hand-written C loop; returns `||x(t_end)||`.
#[must_use]
pub fn c_reference_run(x0: [f64; 2], steps: u64) -> f64 {
    #[allow(unsafe_code)]
    // SAFETY: a pure function of its arguments, no pointers cross the boundary.
    unsafe {
        ffi::smesc_reference_run(x0[0], x0[1], steps as std::os::raw::c_long, 1e-4)
    }
}

/// The same run through the core controller, map written in Rust; returns `||x(t_end)||`.
#[must_use]
pub fn core_run(x0: [f64; 2], steps: u64) -> f64 {
    let mut esc = MonitoringEsc::new(MonitoringConfig::thesis_ch2_8(2)).expect("thesis values");
    let mut x = x0;
    let mut u = [0.0; 2];
    for _ in 0..steps {
        let a = x[1] - x[0] * x[0];
        let y = -(x[0] * x[0] + a * a);
        esc.step(y, &mut x, &mut u);
    }
    x[0].hypot(x[1])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The C loop is the same algorithm: both end at the same point of the ch. 2.8 run.
    #[test]
    fn c_reference_and_core_agree() {
        let c = c_reference_run([-1.5, -1.5], 200_000);
        let r = core_run([-1.5, -1.5], 200_000);
        assert!((c - r).abs() < 1e-9, "C {c} vs core {r}");
        assert!(c < 0.1);
    }
}
