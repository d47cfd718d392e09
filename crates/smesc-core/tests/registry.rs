//! The registry of methods (`for_each_method!`): every line builds a two-input controller from
//! its defaults, its snapshots carry the code the line gives, and a snapshot restored into
//! another kind of controller is refused with both methods named.

use smesc_core::{Controller, StateError};

/// Each method of the registry: its name, snapshot code, a snapshot of its default controller
/// after a few steps, and a restore of foreign words into a fresh one.
type Restore = Box<dyn Fn(&[u64]) -> Result<(), StateError>>;

macro_rules! entries {
    (() $($(#[$doc:meta])* $variant:ident $snake:ident $name:literal (kind $code:literal): $ty:ty = $build:expr;)*) => {
        vec![$({
            let mut c: $ty = $build.expect(concat!($name, " builds from its defaults"));
            assert_eq!(c.inputs(), 2, "{}", $name);
            let (mut theta, mut u) = ([0.5, -0.5], [0.0; 2]);
            for _ in 0..100 {
                let y = -(theta[0] * theta[0] + theta[1] * theta[1]);
                c.step(y, &mut theta, &mut u);
            }
            let mut words = vec![0u64; c.state_len()];
            let len = c.save_state(&mut words).expect("a buffer of state_len words");
            words.truncate(len);
            let restore: Restore = Box::new(|w: &[u64]| {
                let mut fresh: $ty = $build.expect("builds");
                fresh.restore_state(w)
            });
            ($name, $code as u64, words, restore)
        },)*]
    };
}

#[test]
fn every_method_of_the_registry_builds_and_tags_its_snapshots_with_its_code() {
    let all = smesc_core::for_each_method!(entries!());
    assert!(
        all.len() >= 9,
        "the thesis' five methods and four successors at least"
    );
    let mut names: Vec<_> = all.iter().map(|e| e.0).collect();
    names.sort_unstable();
    names.dedup();
    assert_eq!(names.len(), all.len(), "method names are unique");
    for (name, code, words, restore) in &all {
        assert_eq!(words[0] & 0xff, *code, "{name}'s snapshot carries its code");
        assert_eq!(restore(words), Ok(()), "{name} restores its own snapshot");
    }
    // A snapshot of one kind offered to another names both, by the first method of each code.
    let first = |code: u64| all.iter().find(|e| e.1 == code).map(|e| e.0).unwrap();
    for (_, code, words, _) in &all {
        for (_, other, _, restore) in &all {
            if other == code {
                continue;
            }
            assert_eq!(
                restore(words),
                Err(StateError::WrongController {
                    expected: first(*other),
                    found: first(*code),
                })
            );
        }
    }
}
