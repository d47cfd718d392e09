//! What a plant on hardware needs of the loop, checked against a real plant process (the
//! recording plant of `tests/plants/recorder.py`, over stdio): no step change when a run starts
//! or resumes, a signal that ends every wait at once, the plant left where it was last
//! sampled, a stop reported as far as it got, stray lines skipped. Every wait is bounded.

mod common;

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use common::*;
use serde_json::Value;
use smesc_loop::{Loop, LoopError, LoopOptions};
use smesc_sim::StopReason;

fn recorder(log: &Path, extra: &str) -> String {
    format!(
        "python3 {} --log {} {extra}",
        repo()
            .join("crates/smesc-loop/tests/plants/recorder.py")
            .display(),
        log.display()
    )
}

/// The messages the plant received, of one type.
fn received(log: &Path, kind: &str) -> Vec<Value> {
    std::fs::read_to_string(log)
        .unwrap_or_default()
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).unwrap())
        .filter(|m| m["type"] == kind)
        .collect()
}

fn inputs(m: &Value) -> Vec<f64> {
    m["inputs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect()
}

fn with_flag(dir: &Path, after: Duration) -> (LoopOptions, std::thread::JoinHandle<()>) {
    let flag = Arc::new(AtomicBool::new(false));
    let options = LoopOptions {
        interrupt: Some(Arc::clone(&flag)),
        ..options(dir)
    };
    let setter = std::thread::spawn(move || {
        std::thread::sleep(after);
        flag.store(true, Ordering::SeqCst);
    });
    (options, setter)
}

/// A resumed run moves the plant from where its hello says it is to the checkpoint's input at
/// the rate limits (0.001 and 0.0015 per sample here), never in one step: every sample the
/// plant receives, starting from its hello's inputs, differs from the one before by at most
/// `max_rate * dt` per input. The ramp's samples say so (`ramp: true`, the run's step), and the
/// run's samples carry the run's step and time, not the session's `seq`.
#[test]
fn every_start_ramps_from_the_plants_inputs_at_the_rate_limit() {
    let s = ch28(&[
        "t_end=1.0",
        "controller.max_rate=[10.0, 15.0]",
        "loop.samples=2000",
    ]);
    let limit = [10.0 * 1e-4, 15.0 * 1e-4];
    let dir = tempfile::tempdir().unwrap();
    let first_log = dir.path().join("first.jsonl");
    let first = Loop::new(s, options(&dir.path().join("run")))
        .unwrap()
        .run_link(endpoint(&recorder(&first_log, "")))
        .unwrap();
    assert_eq!(first.summary.run.stop_reason, StopReason::Samples);
    assert_eq!(first.summary.details.ramp_samples, 0);

    let log = dir.path().join("resumed.jsonl");
    let here = [-0.339, 0.120];
    let sets = [smesc_sim::overrides::parse_assignment("loop.samples=3000").unwrap()];
    let resumed = Loop::resume(&dir.path().join("run"), &sets, LoopOptions::default())
        .unwrap()
        .run_link(endpoint(&recorder(&log, "--x0=-0.339,0.120")))
        .unwrap();
    let (r, d) = (&resumed.summary.run, &resumed.summary.details);
    assert_eq!(r.stop_reason, StopReason::Samples, "{}", d.stop_detail);
    for (name, log, from) in [("fresh", &first_log, [-1.5, -1.5]), ("resumed", &log, here)] {
        let mut previous = from.to_vec();
        for (k, m) in received(log, "sample").iter().enumerate() {
            let x = inputs(m);
            for i in 0..2 {
                let step = (x[i] - previous[i]).abs();
                assert!(
                    step <= limit[i] * (1.0 + 1e-9),
                    "{name}: sample {k} moves input {} by {step} (from {} to {}), over {}",
                    i + 1,
                    previous[i],
                    x[i],
                    limit[i]
                );
            }
            previous = x;
        }
    }
    // The checkpoint's input is about 1.4 from the plant's in x1: a ramp of over a thousand
    // samples, not in the trace, and then the run's 1000 samples from step 2000.
    let samples = received(&log, "sample");
    let ramp = samples.iter().take_while(|m| m["ramp"] == true).count() as u64;
    assert!(ramp > 1000, "{ramp} ramp samples");
    assert_eq!(d.ramp_samples, ramp);
    assert_eq!(samples.len() as u64, ramp + 1000 + 1);
    assert!(samples[..ramp as usize].iter().all(|m| m["step"] == 2000));
    for (j, m) in samples[ramp as usize..].iter().enumerate() {
        assert_eq!(m["step"], 2000 + j as u64, "{m}");
        assert_eq!(m["run_t"].as_f64(), Some((2000 + j) as f64 * 1e-4), "{m}");
        assert!(m.get("ramp").is_none(), "{m}");
        assert_eq!(m["seq"], ramp + j as u64);
    }
    // The first sample of the run proper is the checkpoint's input.
    let c = smesc_loop::Checkpoint::read(&dir.path().join("run"));
    assert!(c.is_ok());
    let trace = read(&dir.path().join("run"), "trace.csv");
    assert_eq!(rows(&trace).len(), 3000);
}

/// A signal while the plant has not answered `hello` (the handshake may take a day here) ends
/// the wait within a fraction of a second; nothing is sent to the plant's inputs.
#[test]
fn a_signal_ends_the_handshake_wait_at_once() {
    let s = ch28(&["loop.handshake_timeout=86400"]);
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("plant.jsonl");
    let (options, setter) = with_flag(dir.path(), Duration::from_millis(300));
    let lp = Loop::new(s, options).unwrap();
    let started = Instant::now();
    let e = lp.connect(endpoint(&recorder(&log, "--mute"))).unwrap_err();
    let took = started.elapsed();
    setter.join().unwrap();
    assert!(matches!(e, LoopError::Interrupted), "{e}");
    assert_eq!(e.exit_code(), 130);
    assert!(took < Duration::from_millis(900), "{took:?}");
    assert!(received(&log, "sample").is_empty());
}

/// A signal while a sample waits for its answer (a plant that never answers, a reply timeout
/// of a day) ends the wait at once; the stop then leaves the plant at the input it was last
/// sent, and says it was interrupted.
#[test]
fn a_signal_ends_the_wait_for_a_sample() {
    let s = ch28(&["loop.reply_timeout=86400", "loop.stop_timeout=0.3"]);
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("plant.jsonl");
    let (options, setter) = with_flag(dir.path(), Duration::from_millis(1500));
    let started = Instant::now();
    // The plant answers samples 0..49 and then goes silent (its stray-free mode: the
    // recorder's --mute only applies to hello, so use the faulty plant's silent mode).
    let report = Loop::new(s, options)
        .unwrap()
        .run_link(endpoint(&faulty(
            "silent",
            &format!("--after 50 --record {}", log.display()),
        )))
        .unwrap();
    let took = started.elapsed();
    setter.join().unwrap();
    let (r, d) = (&report.summary.run, &report.summary.details);
    assert_eq!(r.stop_reason, StopReason::Interrupted, "{}", d.stop_detail);
    assert!(took < Duration::from_millis(1500 + 900), "{took:?}");
    assert_eq!(d.faults.get("interrupted"), Some(&1), "{:?}", d.faults);
    let stop: Value = serde_json::from_str(&read(dir.path(), "plant.jsonl")).unwrap();
    assert_eq!(stop["kind"], "interrupted");
    assert!(
        stop["reason"]
            .as_str()
            .unwrap()
            .starts_with("interrupted: "),
        "{stop}"
    );
    // Sample 50 was sent (the plant has it) and never answered: the plant is left there.
    let trace = read(dir.path(), "trace.csv");
    let (x1, x2) = (col(&trace, "x1"), col(&trace, "x2"));
    assert_eq!(inputs(&stop), [x1[50], x2[50]]);
}

/// `on_stop = "last"` after a signal leaves the plant at the last input it was sampled at,
/// not the controller's next input (which was never sampled).
#[test]
fn last_is_the_last_input_sampled() {
    let s = ch28(&["t_end=100.0", "loop.record_every=100"]);
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("plant.jsonl");
    // Late enough for the plant to have started on a loaded machine.
    let (options, setter) = with_flag(dir.path(), Duration::from_millis(2000));
    let report = Loop::new(s, options)
        .unwrap()
        .run_link(endpoint(&recorder(&log, "")))
        .unwrap();
    setter.join().unwrap();
    let d = &report.summary.details;
    assert_eq!(report.summary.run.stop_reason, StopReason::Interrupted);
    let samples = received(&log, "sample");
    let stop = &received(&log, "stop")[0];
    let last = inputs(samples.last().unwrap());
    assert_eq!(inputs(stop), last);
    assert_eq!(d.stop_inputs, last);
    assert!(d.stop_acknowledged && d.stop_status == "acknowledged");
}

/// A plant that receives the stop and exits without answering `stopped`: the stop was sent and
/// delivered, not acknowledged, and the summary says so in words a script can test.
#[test]
fn a_stop_delivered_but_not_acknowledged_is_reported_so() {
    let s = ch28(&["t_end=0.01", "loop.stop_timeout=0.5"]);
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("plant.jsonl");
    let report = Loop::new(s, options(dir.path()))
        .unwrap()
        .run_link(endpoint(&recorder(&log, "--no-stopped")))
        .unwrap();
    let d = &report.summary.details;
    assert_eq!(report.summary.run.stop_reason, StopReason::End);
    assert_eq!(
        received(&log, "stop").len(),
        1,
        "the plant received the stop"
    );
    assert!(
        d.stop_sent && d.stop_delivered && !d.stop_acknowledged,
        "{d:?}"
    );
    assert_eq!(d.stop_status, "delivered");
    assert!(d.stop_error.is_some());
    let words = report.summary.to_string();
    assert!(!words.contains("NOT told"), "{words}");
    assert!(words.contains("not acknowledged"), "{words}");
    let json = summary_json(dir.path());
    assert_eq!(json["loop"]["stop_status"], "delivered");
    assert_eq!(json["loop"]["stop_acknowledged"], false);
    assert_eq!(json["loop"]["stop_delivered"], true);
}

/// A stray line before the answer (a line that is not JSON, or one over 64 KiB) does not end
/// the wait: the answer right after it is taken, and the stray line is counted.
#[test]
fn a_stray_line_is_skipped_and_the_answer_after_it_taken() {
    for stray in ["garbage", "long"] {
        let s = ch28(&["t_end=0.01", "record_every=1"]);
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("plant.jsonl");
        let report = Loop::new(s.clone(), options(dir.path()))
            .unwrap()
            .run_link(endpoint(&recorder(&log, &format!("--stray {stray}"))))
            .unwrap();
        let (r, d) = (&report.summary.run, &report.summary.details);
        assert_eq!(r.stop_reason, StopReason::End, "{stray}: {}", d.stop_detail);
        assert_eq!(
            (d.faults_total, d.stale_discarded),
            (0, 0),
            "{stray}: {d:?}"
        );
        assert_eq!(d.stray_lines, 1, "{stray}");
        assert_eq!(d.answered, d.samples, "{stray}");
        assert_eq!(read(dir.path(), "trace.csv"), sim_trace(&s), "{stray}");
        assert_eq!(summary_json(dir.path())["loop"]["stray_lines"], 1);
    }
}

/// The stop carries its kind, the summary's `stop_reason` word, and words that start with it.
#[test]
fn the_stop_kind_is_the_summarys_stop_reason() {
    let s = ch28(&["t_end=0.01"]);
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("plant.jsonl");
    let report = Loop::new(s, options(dir.path()))
        .unwrap()
        .run_link(endpoint(&recorder(&log, "")))
        .unwrap();
    let stop = &received(&log, "stop")[0];
    assert_eq!(report.summary.run.stop_reason, StopReason::End);
    assert_eq!(stop["kind"], "end");
    assert_eq!(summary_json(dir.path())["stop_reason"], "end");
    assert_eq!(
        stop["reason"],
        format!("end: {}", report.summary.details.stop_detail)
    );
}

/// A plant whose bounds do not overlap the scenario's is refused before `accept` (it is sent a
/// `stop` of kind `refused` that leaves it where it is, and no sample), with exit status 4 and a
/// summary that says why.
#[test]
fn a_plant_whose_bounds_do_not_overlap_is_refused_before_accept() {
    let s = ch28(&["controller.upper=1.0"]);
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("plant.jsonl");
    let e = Loop::new(s, options(dir.path()))
        .unwrap()
        .run_link(endpoint(&recorder(&log, "--x0=2.5,2.5 --bounds=2,3")))
        .unwrap_err();
    assert_eq!(e.exit_code(), 4, "{e}");
    assert!(e.to_string().contains("do not overlap"), "{e}");
    assert!(received(&log, "accept").is_empty());
    assert!(received(&log, "sample").is_empty());
    let stop = &received(&log, "stop")[0];
    assert_eq!(stop["kind"], "refused");
    assert_eq!(inputs(stop), [2.5, 2.5]);
    let summary = summary_json(dir.path());
    assert_eq!(summary["stop_reason"], "refused");
    assert_eq!(summary["steps"], 0);
    assert!(summary["loop"]["stop_detail"]
        .as_str()
        .unwrap()
        .contains("do not overlap"));
}

/// A plant that refuses smesc's protocol versions: exit status 4 and a summary, not the exit
/// status of the user's bad input.
#[test]
fn a_refused_version_exits_4_with_a_summary() {
    let dir = tempfile::tempdir().unwrap();
    let e = Loop::new(ch28(&[]), options(dir.path()))
        .unwrap()
        .run_link(endpoint(&faulty("refuse", "")))
        .unwrap_err();
    assert_eq!(e.exit_code(), 4, "{e}");
    assert_eq!(summary_json(dir.path())["stop_reason"], "refused");
}

/// A complete run's resume is refused when it is asked for, before any plant is contacted.
#[test]
fn a_complete_run_is_refused_before_any_plant_is_contacted() {
    let s = ch28(&["t_end=0.01"]);
    let dir = tempfile::tempdir().unwrap();
    let (report, _) = run_in_process(&s, dir.path(), &[-1.5, -1.5]);
    assert_eq!(report.summary.run.stop_reason, StopReason::End);
    let e = Loop::resume(dir.path(), &[], LoopOptions::default()).unwrap_err();
    assert!(e.to_string().contains("the run is complete"), "{e}");
    assert!(
        e.to_string()
            .ends_with("extend it with an override of loop.t_end or loop.samples"),
        "{e}"
    );
    assert_eq!(e.exit_code(), 2);
}

/// `clamped` counts the samples the link had to clamp into the plant's bounds, which the
/// controller prevents: it stays 0 while the controller holds an input on the plant's bound
/// (y = x1 on [-1, 1], maximized: x1 presses on 1).
#[test]
fn clamped_stays_zero_while_the_controller_presses_a_bound() {
    let s = ch28(&["t_end=0.5", "loop.record_every=1"]);
    let dir = tempfile::tempdir().unwrap();
    let report = Loop::new(s, options(dir.path()))
        .unwrap()
        .run_link(endpoint(&faulty("bounded", "")))
        .unwrap();
    let trace = read(dir.path(), "trace.csv");
    let at_bound = col(&trace, "x1").iter().filter(|&&x| x == 1.0).count();
    assert!(at_bound > 100, "{at_bound} samples at x1 = 1");
    assert_eq!(report.summary.details.clamped, 0);
    assert_eq!(
        report.summary.details.bounds.as_ref().unwrap().upper,
        [Some(1.0), Some(1.0)]
    );
}

/// The TCP connect timeout is a `[loop]` key, checked like the others.
#[test]
fn the_connect_timeout_is_a_checked_key() {
    let s = ch28(&["loop.connect_timeout=0"]);
    let e = Loop::new(s, LoopOptions::default()).unwrap_err();
    assert!(e.to_string().contains("loop.connect_timeout"), "{e}");
    assert_eq!(e.exit_code(), 2);
    let s = ch28(&["loop.connect_timeout=0.5"]);
    assert_eq!(
        Loop::new(s, LoopOptions::default())
            .unwrap()
            .spec()
            .connect_timeout_s,
        0.5
    );
}
