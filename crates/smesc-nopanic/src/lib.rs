//! Proof that the controller steps of `smesc-core` cannot panic.
//!
//! Every function here is a thin wrapper around one entry point of a controller, marked
//! `#[cfg_attr(feature = "check", no_panic)]`: the attribute makes the function's unwinding path call a symbol that does not
//! exist, so an optimized build that links a wrapper fails unless the compiler has removed
//! every panic (bounds checks, unwraps, overflow checks, slicing) from the code it inlines.
//! `smesc-core` keeps `libm` as its only dependency; the check lives here.
//!
//! The check runs when the binary `smesc-nopanic-check`, which calls every wrapper, is linked
//! with the feature `check` in an optimized build with fat LTO (`check.sh` beside this crate's
//! `Cargo.toml`):
//!
//! ```sh
//! CARGO_PROFILE_RELEASE_LTO=fat CARGO_PROFILE_RELEASE_CODEGEN_UNITS=1 \
//!     cargo build --release -p smesc-nopanic --features check
//! ```
//!
//! LTO is needed because `libm`'s `sin` and `exp`, which the dither baselines call, are not
//! `#[inline]`: without their bodies the compiler must assume they may unwind. Without the
//! feature the wrappers are plain functions, so `cargo test --workspace` builds as usual; a
//! debug build, `cargo check` or `cargo clippy` does not link an optimized binary and proves
//! nothing. The wrappers cover every controller (the dither baselines for `N = 1, 2, 3`, which
//! is where their loops differ, and each dither controller of capacity `N = 8` run with fewer
//! inputs, which proves the loops over a runtime `n`) and each of `step`, `step_limited`, `save_state` and
//! `restore_state`, plus `Limits::new`; a controller added to the core gets its wrappers here.
#![no_std]

#[cfg(feature = "check")]
use no_panic::no_panic;
use smesc_core::{
    BoundedEsc, ConfigError, Controller, GradientEsc, GradientUnitVectorEsc, Limits, MonitoringEsc,
    MonitoringObserverEsc, NewtonEsc, NewtonUnitVectorEsc, StateError, Step, SwitchingEsc,
};

/// Wrappers for one concrete controller type.
macro_rules! wrappers {
    ($ty:ty, $step:ident, $limited:ident, $save:ident, $restore:ident) => {
        #[doc = concat!("`", stringify!($ty), "::step`, proven panic-free.")]
        #[cfg_attr(feature = "check", no_panic)]
        pub fn $step(c: &mut $ty, y: f64, theta: &mut [f64], u: &mut [f64]) -> Step {
            c.step(y, theta, u)
        }

        #[doc = concat!("`", stringify!($ty), "::step_limited`, proven panic-free.")]
        #[cfg_attr(feature = "check", no_panic)]
        pub fn $limited(
            c: &mut $ty,
            y: f64,
            theta: &mut [f64],
            u: &mut [f64],
            limits: &Limits<'_>,
        ) -> Step {
            c.step_limited(y, theta, u, limits)
        }

        #[doc = concat!("`", stringify!($ty), "::save_state`, proven panic-free.")]
        #[cfg_attr(feature = "check", no_panic)]
        pub fn $save(c: &$ty, out: &mut [u64]) -> Result<usize, StateError> {
            c.save_state(out)
        }

        #[doc = concat!("`", stringify!($ty), "::restore_state`, proven panic-free.")]
        #[cfg_attr(feature = "check", no_panic)]
        pub fn $restore(c: &mut $ty, words: &[u64]) -> Result<(), StateError> {
            c.restore_state(words)
        }
    };
}

wrappers!(
    MonitoringObserverEsc,
    observer_step,
    observer_step_limited,
    observer_save,
    observer_restore
);
wrappers!(
    BoundedEsc,
    bounded_step,
    bounded_step_limited,
    bounded_save,
    bounded_restore
);
wrappers!(
    GradientUnitVectorEsc<2>,
    gradient_uv2_step,
    gradient_uv2_step_limited,
    gradient_uv2_save,
    gradient_uv2_restore
);
wrappers!(
    NewtonUnitVectorEsc<2>,
    newton_uv2_step,
    newton_uv2_step_limited,
    newton_uv2_save,
    newton_uv2_restore
);
wrappers!(
    MonitoringEsc,
    monitoring_step,
    monitoring_step_limited,
    monitoring_save,
    monitoring_restore
);
wrappers!(
    SwitchingEsc,
    switching_step,
    switching_step_limited,
    switching_save,
    switching_restore
);
wrappers!(
    GradientEsc<1>,
    gradient1_step,
    gradient1_step_limited,
    gradient1_save,
    gradient1_restore
);
wrappers!(
    GradientEsc<2>,
    gradient2_step,
    gradient2_step_limited,
    gradient2_save,
    gradient2_restore
);
wrappers!(
    GradientEsc<3>,
    gradient3_step,
    gradient3_step_limited,
    gradient3_save,
    gradient3_restore
);
wrappers!(
    NewtonEsc<1>,
    newton1_step,
    newton1_step_limited,
    newton1_save,
    newton1_restore
);
wrappers!(
    NewtonEsc<2>,
    newton2_step,
    newton2_step_limited,
    newton2_save,
    newton2_restore
);
wrappers!(
    NewtonEsc<3>,
    newton3_step,
    newton3_step_limited,
    newton3_save,
    newton3_restore
);

// Capacity 8 run with fewer inputs (`with_inputs`): the loops over the runtime `n`.
wrappers!(
    GradientEsc<8>,
    gradient_cap8_step,
    gradient_cap8_step_limited,
    gradient_cap8_save,
    gradient_cap8_restore
);
wrappers!(
    NewtonEsc<8>,
    newton_cap8_step,
    newton_cap8_step_limited,
    newton_cap8_save,
    newton_cap8_restore
);
wrappers!(
    GradientUnitVectorEsc<8>,
    gradient_uv_cap8_step,
    gradient_uv_cap8_step_limited,
    gradient_uv_cap8_save,
    gradient_uv_cap8_restore
);
wrappers!(
    NewtonUnitVectorEsc<8>,
    newton_uv_cap8_step,
    newton_uv_cap8_step_limited,
    newton_uv_cap8_save,
    newton_uv_cap8_restore
);

/// `Limits::new`, proven panic-free.
#[cfg_attr(feature = "check", no_panic)]
pub fn limits_new<'a>(
    lower: &'a [f64],
    upper: &'a [f64],
    max_rate: Option<&'a [f64]>,
) -> Result<Limits<'a>, ConfigError> {
    Limits::new(lower, upper, max_rate)
}
