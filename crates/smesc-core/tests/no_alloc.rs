//! A step allocates nothing, for the thesis' controllers and the methods beyond it: this test
//! binary counts every allocation through a global allocator. The count is per thread, so the
//! test harness's own threads (which allocate for their bookkeeping, more so on a loaded
//! machine) cannot add to it.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use smesc_core::{
    BoundedEsConfig, BoundedEsc, Controller, Goal, GradientConfig, GradientEsc,
    GradientUnitVectorEsc, Limits, MonitoringConfig, MonitoringEsc, MonitoringModulation,
    MonitoringObserverConfig, MonitoringObserverEsc, NewtonConfig, NewtonEsc, NewtonUnitVectorEsc,
    SwitchingConfig, SwitchingEsc, SwitchingLaw,
};

struct Counting;

thread_local! {
    // Constant-initialized: reading it never allocates.
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    // `try_with`: a thread being torn down may still free or allocate.
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn h(x: &[f64]) -> f64 {
    let a = x[1] - x[0] * x[0];
    -(x[0] * x[0] + a * a)
}

fn steps_allocate(c: &mut dyn Controller, steps: usize) -> usize {
    let mut x = [-1.5, -1.5];
    let mut u = [0.0; 2];
    // Limits on the inputs, every other step.
    let (lower, upper, rate) = ([-1.6; 2], [1.0; 2], [50.0; 2]);
    let limits = Limits::new(&lower, &upper, Some(&rate)).unwrap();
    // A checkpoint buffer of the kind firmware keeps in static memory.
    let mut words = [0u64; 64];
    assert!(c.state_len() <= words.len());
    let before = allocations();
    for k in 0..steps {
        // Include the fault path: a NaN every 1000 steps.
        let y = if k % 1000 == 999 { f64::NAN } else { h(&x) };
        if k % 2 == 0 {
            std::hint::black_box(c.step(y, &mut x, &mut u));
        } else {
            std::hint::black_box(c.step_limited(y, &mut x, &mut u, &limits));
        }
        // And a checkpoint written and restored every 5000 steps, plus a refused restore.
        if k % 5000 == 0 {
            let len = c.save_state(&mut words).unwrap();
            c.restore_state(&words[..len]).unwrap();
            assert!(c.restore_state(&words[..len - 1]).is_err());
        }
    }
    allocations() - before
}

#[test]
fn no_controller_step_allocates() {
    let mut monitoring = MonitoringEsc::new(MonitoringConfig::thesis_ch2_8(2)).unwrap();
    let mut modulated = MonitoringEsc::new(MonitoringConfig {
        modulation: MonitoringModulation::Bounded {
            lh: 0.6,
            gamma: 0.1,
        },
        ..MonitoringConfig::thesis_ch2_8(2)
    })
    .unwrap();
    let mut switching = SwitchingEsc::new(SwitchingConfig::thesis_ch3_4(2)).unwrap();
    let mut so = SwitchingEsc::new(SwitchingConfig {
        law: SwitchingLaw::SalamahOzguner,
        ..SwitchingConfig::thesis_ch3_4(2)
    })
    .unwrap();
    // Sanity check that the counter counts at all.
    let before = allocations();
    drop(std::hint::black_box(vec![1u8; 16]));
    assert!(allocations() > before);

    assert_eq!(steps_allocate(&mut monitoring, 50_000), 0);
    assert_eq!(steps_allocate(&mut modulated, 50_000), 0);
    assert_eq!(steps_allocate(&mut switching, 50_000), 0);
    assert_eq!(steps_allocate(&mut so, 50_000), 0);
    let mut gradient = GradientEsc::new(GradientConfig::<2>::default()).unwrap();
    let mut newton = NewtonEsc::new(NewtonConfig::<2>::default()).unwrap();
    assert_eq!(steps_allocate(&mut gradient, 50_000), 0);
    assert_eq!(steps_allocate(&mut newton, 50_000), 0);
}

/// The methods beyond the thesis (`docs/methods.md`).
#[test]
fn the_new_controllers_step_save_and_restore_without_allocating() {
    let h = |x: &[f64; 2]| -(x[0] * x[0] + (x[1] - x[0] * x[0]).powi(2));
    let (lo, hi) = ([-2.0, -2.0], [2.0, 2.0]);
    let mut observer =
        MonitoringObserverEsc::new(MonitoringObserverConfig::thesis_ch2_8(2)).unwrap();
    let mut gradient =
        GradientUnitVectorEsc::new(GradientUnitVectorEsc::<2>::default_config()).unwrap();
    let mut newton = NewtonUnitVectorEsc::new(NewtonUnitVectorEsc::<2>::default_config()).unwrap();
    let mut bounded = BoundedEsc::new(BoundedEsConfig {
        goal: Goal::Max,
        ..BoundedEsConfig::at_dt(2, 1e-4)
    })
    .unwrap();
    let controllers: [&mut dyn Controller; 4] =
        [&mut observer, &mut gradient, &mut newton, &mut bounded];
    for c in controllers {
        let (mut th, mut u) = ([-1.5, -1.5], [0.0; 2]);
        let mut words = [0u64; 64];
        let before = allocations();
        let limits = Limits::new(&lo, &hi, None).unwrap();
        for k in 0..20_000 {
            if k % 2 == 0 {
                c.step(h(&th), &mut th, &mut u);
            } else {
                c.step_limited(h(&th), &mut th, &mut u, &limits);
            }
        }
        let len = c.save_state(&mut words).unwrap();
        c.restore_state(&words[..len]).unwrap();
        assert_eq!(allocations(), before);
    }
}

/// Every method of the registry, from its two-input defaults.
macro_rules! registry_allocations {
    (() $($(#[$doc:meta])* $variant:ident $snake:ident $name:literal (kind $code:literal): $ty:ty = $build:expr;)*) => {
        vec![$({
            let mut c: $ty = $build.unwrap();
            ($name, steps_allocate(&mut c, 20_000))
        },)*]
    };
}

#[test]
fn no_method_of_the_registry_allocates_in_its_steps_or_snapshots() {
    let counted = smesc_core::for_each_method!(registry_allocations!());
    assert!(counted.len() >= 9);
    for (name, allocated) in counted {
        assert_eq!(allocated, 0, "{name}");
    }
}
