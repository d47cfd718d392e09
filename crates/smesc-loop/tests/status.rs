//! The loop's status while it runs: what it reports and how often, on the in-process plant.

mod common;

use std::sync::{Arc, Mutex};
use std::time::Duration;

use common::{ch28, options, timeout_fault, MapPlant};
use smesc_loop::{Loop, LoopOptions, LoopStatus, StatusHook};

fn run_with_status(
    sets: &[&str],
    every: Duration,
    faults: &[u64],
) -> (smesc_loop::LoopReport, Vec<LoopStatus>) {
    let s = ch28(sets);
    let dir = tempfile::tempdir().unwrap();
    let seen = Arc::new(Mutex::new(Vec::new()));
    let hook = StatusHook::new({
        let seen = Arc::clone(&seen);
        move |st: &LoopStatus| seen.lock().unwrap().push(st.clone())
    });
    let opts = LoopOptions {
        status: Some(hook),
        status_every: every,
        ..options(dir.path())
    };
    let (mut plant, _) = MapPlant::new(&s);
    plant.faults = faults.iter().map(|&k| (k, timeout_fault())).collect();
    let lp = Loop::new(s.clone(), opts).unwrap();
    let report = lp.run(plant, MapPlant::info(&s, &[-1.5, -1.5])).unwrap();
    let seen = seen.lock().unwrap().clone();
    (report, seen)
}

/// A period of zero reports every sample, in order, then the stop: the counts are the
/// summary's, the faults are counted as they happen.
#[test]
fn every_sample_then_the_stop_with_the_summarys_counts() {
    let (report, seen) = run_with_status(&["loop.t_end=0.05"], Duration::ZERO, &[100, 101, 102]);
    let d = &report.summary.details;
    // 500 steps and the final measurement; one status per step and one at the stop.
    assert_eq!(d.samples, 501);
    assert_eq!(seen.len(), 501, "{:?}", seen.last());
    for (i, st) in seen[..500].iter().enumerate() {
        assert_eq!(st.samples, i as u64 + 1);
        assert!((st.t - i as f64 * 1e-4).abs() < 1e-12, "{}", st.t);
        assert_eq!(st.stop, None);
        assert_eq!(st.pacing, "lockstep");
        assert!((st.t_end - 0.05).abs() < 1e-12);
    }
    assert_eq!(seen[99].faults, 0);
    assert_eq!((seen[100].faults, seen[100].faults_in_a_row), (1, 1));
    assert_eq!(seen[100].y, None);
    assert_eq!((seen[102].faults, seen[102].faults_in_a_row), (3, 3));
    assert_eq!((seen[103].faults, seen[103].faults_in_a_row), (3, 0));
    assert!(seen[103].y.is_some());
    let last = seen.last().unwrap();
    assert_eq!(last.stop, Some("end"));
    assert_eq!(last.samples, d.samples);
    assert_eq!(last.faults, d.faults_total);
    assert_eq!(last.best_y, d.best_y);
    assert_eq!(last.y, report.summary.run.y_final.into());
    assert_eq!(last.x, report.summary.run.x_final);
    // The best measurement never gets worse (the ch. 2.8 map is maximized).
    for w in seen.windows(2) {
        assert!(w[1].best_y.unwrap() >= w[0].best_y.unwrap());
        assert!(w[1].elapsed_s >= w[0].elapsed_s);
    }
}

/// A period longer than the run: the first sample's status and the stop's, nothing between.
#[test]
fn a_long_period_gives_the_first_sample_and_the_stop() {
    let (report, seen) = run_with_status(
        &["loop.t_end=0.05", "loop.samples=300"],
        Duration::from_secs(3600),
        &[],
    );
    assert_eq!(seen.len(), 2, "{seen:?}");
    assert_eq!(seen[0].samples, 1);
    assert_eq!(seen[1].stop, Some("samples"));
    assert_eq!(seen[1].samples, report.summary.details.samples);
}
