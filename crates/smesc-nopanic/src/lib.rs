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
//! nothing. The wrappers cover every method of the core's registry (`for_each_method!`, one
//! module per method, at two inputs), the dither baselines also for `N = 1` and `N = 3` (where
//! their loops differ), and each dither controller of capacity `N = 8` run with fewer inputs
//! (the loops over a runtime `n`); each of `step`, `step_limited`, `save_state` and
//! `restore_state`, plus `Limits::new`. A method added to the core's registry gets its wrappers
//! here without an edit.
#![no_std]

#[cfg(feature = "check")]
use no_panic::no_panic;
use smesc_core::{
    ConfigError, Controller, GradientEsc, GradientUnitVectorEsc, Limits, NewtonEsc,
    NewtonUnitVectorEsc, StateError, Step,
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
    GradientEsc<1>,
    gradient1_step,
    gradient1_step_limited,
    gradient1_save,
    gradient1_restore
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
    NewtonEsc<3>,
    newton3_step,
    newton3_step_limited,
    newton3_save,
    newton3_restore
);

/// The wrappers of every method of the core's registry, at two inputs: a module per method
/// (`monitoring::step`, ...), with `build`, the registry's controller from its defaults.
macro_rules! methods {
    (() $($(#[$doc:meta])* $variant:ident $snake:ident $name:literal (kind $code:literal): $ty:ty = $build:expr;)*) => {
        $(
            $(#[$doc])*
            pub mod $snake {
                #[cfg(feature = "check")]
                use no_panic::no_panic;
                use smesc_core::{ConfigError, Controller, Limits, StateError, Step};

                /// The method's two-input controller, built from its defaults.
                pub fn build() -> Result<$ty, ConfigError> {
                    $build
                }

                wrappers!($ty, step, step_limited, save, restore);
            }
        )*

        /// The name of every method, in the registry's order.
        pub const METHODS: &[&str] = &[$($name),*];
    };
}
smesc_core::for_each_method!(methods!());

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
