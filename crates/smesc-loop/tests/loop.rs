//! `smesc-loop` against plants: the shipped Python example plant over stdio and TCP (lockstep
//! and real time), the misbehaving test plant of `smesc-link`, and an in-process plant for the
//! checkpoint and restore tests. Every wait is bounded; loopback only.

mod common;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use common::*;
use smesc_link::FaultKind;
use smesc_loop::{Checkpoint, Loop, LoopError, LoopOptions, PlantFault};
use smesc_sim::StopReason;

/// The ch. 2.8 controller on the shipped Python plant over
/// stdin/stdout, in lockstep, writes the trace `smesc run` writes for the same scenario, bit for
/// bit (every value is the shortest decimal of the same double), and ends at the same point near
/// the optimum (||x(8 s)|| = 0.0277; 0.1 is the thesis' reach band).
#[test]
fn lockstep_over_stdio_is_smesc_run_bit_for_bit() {
    let s = ch28(&["t_end=8.0", "record_every=10", "loop.record_every=10"]);
    let dir = tempfile::tempdir().unwrap();
    let report = Loop::new(s.clone(), options(dir.path()))
        .unwrap()
        .run_link(endpoint(&python_plant()))
        .unwrap();
    let trace = read(dir.path(), "trace.csv");
    assert_eq!(trace, sim_trace(&s));
    let r = &report.summary.run;
    let sim = smesc_sim::run(&s, smesc_sim::RunOptions { record: false })
        .unwrap()
        .summary;
    assert_eq!(r.stop_reason, StopReason::End);
    assert_eq!((r.steps, r.x_final.clone()), (80_000, sim.x_final.clone()));
    assert_eq!(r.y_final.to_bits(), sim.y_final.to_bits());
    assert_eq!(r.reach_time, sim.reach_time);
    assert_eq!(
        (r.switches, r.residual.clone()),
        (sim.switches, sim.residual.clone())
    );
    let err = r.error_final.unwrap();
    assert!(err < 0.1, "||x - x*|| = {err}");
    // The loop's summary in words gives the final input as `smesc run`'s does, same numbers.
    let words = report.summary.to_string();
    assert!(
        words.contains(&format!("  {}\n", sim.x_final_text())),
        "{words}"
    );
    let d = &report.summary.details;
    // 80 000 samples and the final measurement at x(8 s), all answered.
    assert_eq!((d.samples, d.answered, d.faults_total), (80_001, 80_001, 0));
    assert!(d.final_measured && d.stop_delivered);
    assert_eq!(d.stop_inputs, r.x_final);
}

/// The same over TCP on 127.0.0.1 (the plant as a one-session server), every sample recorded.
#[test]
fn lockstep_over_tcp_is_smesc_run_bit_for_bit() {
    let s = ch28(&["t_end=1.5", "record_every=1"]);
    let plant = TcpPlant::start(&python_plant());
    let dir = tempfile::tempdir().unwrap();
    let report = Loop::new(s.clone(), options(dir.path()))
        .unwrap()
        .run_link(Some(smesc_link::Endpoint::tcp(plant.addr())))
        .unwrap();
    assert_eq!(read(dir.path(), "trace.csv"), sim_trace(&s));
    assert_eq!(
        report.summary.details.endpoint,
        format!("tcp://{}", plant.addr())
    );
    assert_eq!(report.summary.details.answered, 15_001);
}

/// Real time at 1 ms (the ch. 2.8 controller sampled at dt = 1e-3 s, which `smesc run` takes
/// to ||x(7 s)|| = 0.060). On a loaded machine some samples come late or time out: each is
/// counted and logged, never absorbed, and the run still ends near the optimum. The trace has
/// one row per sample taken and equals the simulation's up to the first missed sample.
#[test]
fn realtime_at_1_ms_counts_late_samples_and_reaches_the_optimum() {
    let s = ch28(&[
        "dt=1e-3",
        "t_end=7.0",
        "record_every=1",
        "loop.pacing=\"realtime\"",
        // The answer may take the whole period; a sample is missing only after 20 in a row.
        "loop.faults_in_a_row=20",
    ]);
    let dir = tempfile::tempdir().unwrap();
    let started = Instant::now();
    let report = Loop::new(s.clone(), options(dir.path()))
        .unwrap()
        .run_link(endpoint(&python_plant()))
        .unwrap();
    let wall = started.elapsed();
    let (r, d) = (&report.summary.run, &report.summary.details);
    assert_eq!(r.stop_reason, StopReason::End, "{}", d.stop_detail);
    // 7000 ticks of 1 ms, plus the final one: at least 7 s of wall time.
    assert!(wall >= Duration::from_secs(7), "{wall:?}");
    assert_eq!(d.pacing, "realtime");
    assert_eq!(d.samples, 7_000 + u64::from(d.final_measured));
    assert_eq!(d.answered + d.faults_total, d.samples);
    // Every late tick is a row of the fault log.
    let log = read(dir.path(), "faults.csv");
    let late_rows = log.lines().filter(|l| l.contains(",late,")).count() as u64;
    assert!(
        late_rows <= d.late && d.late <= late_rows + 1,
        "{late_rows} rows, {} late",
        d.late
    );
    let fault_rows = log.lines().count() as u64 - 1 - late_rows;
    assert_eq!(fault_rows, d.faults_total);
    // Generous: the machine is shared.
    assert!(d.answered >= 6_000, "{d:?}");
    let err = r.error_final.unwrap();
    assert!(err < 0.1, "||x - x*|| = {err}");
    // Up to the first missed sample, the trajectory is the simulation's.
    let sim = sim_trace(&s);
    let (got, want) = (rows(&read(dir.path(), "trace.csv")), rows(&sim));
    assert_eq!(got.len(), 7_000);
    let first_missing = got.iter().position(|r| r[1] == "NaN").unwrap_or(got.len());
    assert_eq!(got[..first_missing], want[..first_missing]);
    eprintln!(
        "real time at 1 ms: {} answered of {}, {} late (max overrun {:.2} ms), {} skipped, \
         faults {:?}, ||x - x*|| = {err:.4}, first missed sample {first_missing}",
        d.answered,
        d.samples,
        d.late,
        d.max_overrun_s * 1e3,
        d.skipped,
        d.faults
    );
}

/// The scenario for the fault tests: lockstep, a short reply timeout, three faults in a row
/// allowed, every sample recorded, the plant left at its initial inputs.
fn fault_scenario(extra: &[&str]) -> smesc_sim::Scenario {
    let mut sets = vec![
        "t_end=0.02",
        "record_every=1",
        "loop.reply_timeout=0.2",
        "loop.faults_in_a_row=3",
        "loop.on_stop=\"initial\"",
    ];
    sets.extend_from_slice(extra);
    ch28(&sets)
}

/// Runs the faulty plant in `mode` (misbehaving at sample 50), with its stop recorded; returns
/// the report, the trace, the fault log and the stop message the plant received (if any).
type Faulty = (
    smesc_loop::LoopReport,
    String,
    String,
    Option<serde_json::Value>,
    tempfile::TempDir,
);

fn run_faulty(mode: &str, extra: &str, sets: &[&str]) -> Faulty {
    let dir = tempfile::tempdir().unwrap();
    let record = dir.path().join("stop-received.json");
    let cmd = faulty(
        mode,
        &format!("--after 50 --record {} {extra}", record.display()),
    );
    let s = fault_scenario(sets);
    let report = Loop::new(s, options(dir.path()))
        .unwrap()
        .run_link(endpoint(&cmd))
        .unwrap();
    let stop = std::fs::read_to_string(&record)
        .ok()
        .map(|t| serde_json::from_str(&t).unwrap());
    (
        report,
        read(dir.path(), "trace.csv"),
        read(dir.path(), "faults.csv"),
        stop,
        dir,
    )
}

/// Checks a run that went on after one fault at sample 50: the fault counted and logged at
/// its time, the input held for it (the controller saw NaN), the run complete.
fn one_fault_then_on(mode: &str, extra: &str, kind: FaultKind) -> smesc_loop::LoopReport {
    let (report, trace, log, stop, _dir) = run_faulty(mode, extra, &[]);
    let (r, d) = (&report.summary.run, &report.summary.details);
    assert_eq!(r.stop_reason, StopReason::End, "{mode}: {}", d.stop_detail);
    assert_eq!(d.faults_total, 1, "{mode}: {:?}", d.faults);
    assert_eq!(
        d.faults.get(kind.name()),
        Some(&1),
        "{mode}: {:?}",
        d.faults
    );
    assert_eq!(r.non_finite_measurements, 1);
    // The complete trace: 200 samples, then the end state.
    let rows = rows(&trace);
    assert_eq!(rows.len(), 200);
    assert_eq!(r.trace_rows, 201);
    assert_eq!(rows[50][1], "NaN", "{mode}: y at sample 50");
    // Held: sample 51 applies the input of sample 50.
    assert_eq!(rows[50][4..6], rows[51][4..6], "{mode}");
    let lines: Vec<&str> = log.lines().collect();
    assert_eq!(lines.len(), 2, "{mode}: {log}");
    assert!(
        lines[1].starts_with(&format!("0.005,50,{},false,", kind.name())),
        "{mode}: {log}"
    );
    let stop = stop.expect("the plant received the stop");
    assert_eq!(
        stop["inputs"],
        serde_json::json!([-1.5, -1.5]),
        "on_stop = initial"
    );
    report
}

#[test]
fn a_nan_measurement_holds_the_input_and_the_run_goes_on() {
    one_fault_then_on("null", "", FaultKind::NonFinite);
}

#[test]
fn a_garbage_line_is_a_malformed_sample_and_the_run_goes_on() {
    one_fault_then_on("garbage", "", FaultKind::Malformed);
}

/// A slow answer (0.3 s, over the 0.2 s reply timeout, but before the next sample's deadline)
/// is a timeout; when it arrives it is discarded as stale, never taken for the next sample.
#[test]
fn a_slow_answer_is_a_timeout_and_its_late_reply_is_discarded() {
    let report = one_fault_then_on("slow", "--delay 0.3", FaultKind::Timeout);
    assert_eq!(report.summary.details.stale_discarded, 1);
}

/// A plant that goes silent: three timeouts in a row, then the safe stop, which the plant
/// (still reading) acknowledges; the plant is left at its initial inputs.
#[test]
fn a_silent_plant_is_stopped_safely_after_three_timeouts() {
    let started = Instant::now();
    let (report, trace, log, stop, _dir) = run_faulty("silent", "", &[]);
    let (r, d) = (&report.summary.run, &report.summary.details);
    assert_eq!(r.stop_reason, StopReason::Faults);
    assert!(
        d.stop_detail.starts_with("3 samples in a row failed"),
        "{}",
        d.stop_detail
    );
    assert_eq!(d.faults.get("timeout"), Some(&3));
    // Samples 0..=52, the last three unanswered; no final measurement after faults.
    assert_eq!((r.steps, d.samples, d.answered), (53, 53, 50));
    assert!(!d.final_measured && r.y_final.is_nan());
    assert_eq!(rows(&trace).len(), 53);
    assert_eq!(log.lines().count(), 1 + 3);
    assert!(d.stop_delivered, "{:?}", d.stop_error);
    assert_eq!(stop.unwrap()["inputs"], serde_json::json!([-1.5, -1.5]));
    // Three timeouts of 0.2 s and the rest: bounded.
    assert!(started.elapsed() < Duration::from_secs(10));
}

/// A plant process that crashes (exit 3): the plant is lost at once, the stop cannot be
/// delivered (and says why), and the trace and summary are complete up to the crash.
#[test]
fn a_crashing_plant_ends_the_run_with_a_complete_record() {
    let (report, trace, log, stop, _dir) = run_faulty("crash", "", &[]);
    let (r, d) = (&report.summary.run, &report.summary.details);
    assert_eq!(r.stop_reason, StopReason::PlantLost);
    assert_eq!(d.faults.get("exited"), Some(&1), "{:?}", d.faults);
    assert!(d.stop_detail.contains("exited"), "{}", d.stop_detail);
    assert_eq!(r.steps, 51);
    assert_eq!(rows(&trace).len(), 51);
    assert!(
        log.lines()
            .nth(1)
            .unwrap()
            .starts_with("0.005,50,exited,true,"),
        "{log}"
    );
    assert!(!d.stop_delivered && d.stop_error.is_some());
    assert!(stop.is_none(), "a dead plant records nothing");
    // The checkpoint at the stop lets the run be resumed with a new plant.
    let c = Checkpoint::read(&report.dir).unwrap();
    assert_eq!(
        (c.next_step, c.stop_reason.as_deref()),
        (51, Some("plant-lost"))
    );
}

/// A connection dropped by a TCP plant (it closes the socket, keeps running): plant lost.
#[test]
fn a_dropped_connection_ends_the_run() {
    let plant = TcpPlant::start(&faulty("close", "--after 50"));
    let dir = tempfile::tempdir().unwrap();
    let report = Loop::new(fault_scenario(&[]), options(dir.path()))
        .unwrap()
        .run_link(Some(smesc_link::Endpoint::tcp(plant.addr())))
        .unwrap();
    let (r, d) = (&report.summary.run, &report.summary.details);
    assert_eq!(r.stop_reason, StopReason::PlantLost);
    assert_eq!(d.faults.get("disconnected"), Some(&1), "{:?}", d.faults);
    assert_eq!(rows(&read(dir.path(), "trace.csv")).len(), 51);
}

/// The stop leaves the plant at the best input measured (`on_stop = "best"`): for the ch. 2.8
/// map climbing from (-1.5, -1.5), the last input of the first 50 samples' climb.
#[test]
fn the_plant_is_left_at_the_best_input_measured() {
    let (report, trace, _, stop, _dir) = run_faulty("silent", "", &["loop.on_stop=\"best\""]);
    let d = &report.summary.details;
    let best = d.best_x.clone().unwrap();
    let y = col(&trace, "y");
    let best_y = y
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(f64::MIN, f64::max);
    assert_eq!(d.best_y, Some(best_y));
    assert_eq!(stop.unwrap()["inputs"], serde_json::json!(best));
    assert_eq!(d.stop_inputs, best);
}

/// A signal handler's flag stops the run at the sample in flight: the stop is acknowledged, no
/// final measurement is taken, the reason is `interrupted`.
#[test]
fn the_interrupt_flag_stops_the_run_safely() {
    let s = ch28(&["t_end=100.0", "loop.record_every=100"]);
    let dir = tempfile::tempdir().unwrap();
    let flag = Arc::new(AtomicBool::new(false));
    let options = LoopOptions {
        interrupt: Some(Arc::clone(&flag)),
        ..options(dir.path())
    };
    let setter = std::thread::spawn({
        let flag = Arc::clone(&flag);
        move || {
            // After the handshake, even on a loaded machine (a flag set during it ends it).
            std::thread::sleep(Duration::from_millis(2000));
            flag.store(true, Ordering::SeqCst);
        }
    });
    let report = Loop::new(s, options)
        .unwrap()
        .run_link(endpoint(&python_plant()))
        .unwrap();
    setter.join().unwrap();
    let (r, d) = (&report.summary.run, &report.summary.details);
    assert_eq!(r.stop_reason, StopReason::Interrupted);
    assert!(r.steps > 0 && r.steps < 1_000_000, "{}", r.steps);
    assert!(!d.final_measured);
    assert!(d.stop_delivered && d.stop_acknowledged);
    // The plant is left at the last input it was sampled at, not at the controller's next one
    // (`x_final`, never sent): tests/safety.rs checks it against what the plant received.
    assert_ne!(d.stop_inputs, r.x_final);
}

/// Stop criteria: a target y (the first measurement at or above -0.5 stops the run) and stall
/// detection (a plant whose y never changes).
#[test]
fn a_target_and_a_stall_stop_the_run() {
    let s = ch28(&["t_end=20.0", "loop.target=-0.5", "loop.record_every=1000"]);
    let dir = tempfile::tempdir().unwrap();
    let (report, _) = run_in_process(&s, dir.path(), &[-1.5, -1.5]);
    let (r, d) = (&report.summary.run, &report.summary.details);
    assert_eq!(r.stop_reason, StopReason::Target);
    assert!(d.best_y.unwrap() >= -0.5, "{:?}", d.best_y);
    // The step before it was still below: the first one reached.
    assert!(r.steps < 200_000);

    // A constant map: nothing ever improves; the window is 0.05 s = 500 samples.
    let flat = with(
        &s,
        &[
            "plant.objective=\"1 + 0*x1 + 0*x2\"",
            "loop.target=2.0",
            "loop.stall_window=0.05",
        ],
    );
    let dir = tempfile::tempdir().unwrap();
    let (report, _) = run_in_process(&flat, dir.path(), &[-1.5, -1.5]);
    assert_eq!(report.summary.run.stop_reason, StopReason::Stall);
    assert_eq!(report.summary.run.steps, 500);
}

/// A checkpoint restores the controller mid-run: a run stopped after 4321 samples and resumed
/// writes the trace and summary of the uninterrupted run, bit for bit (lockstep, in-process
/// plant). And a resume from an older checkpoint moves the rows written after it aside.
#[test]
fn a_resumed_run_is_the_uninterrupted_run_bit_for_bit() {
    let s = ch28(&["t_end=1.0", "record_every=1", "loop.checkpoint_every=0.1"]);
    let whole = tempfile::tempdir().unwrap();
    let (a, _) = run_in_process(&s, whole.path(), &[-1.5, -1.5]);
    let trace = read(whole.path(), "trace.csv");
    assert_eq!(trace, sim_trace(&s));

    let part = tempfile::tempdir().unwrap();
    let first = with(&s, &["loop.samples=4000"]);
    let (b, _) = run_in_process(&first, part.path(), &[-1.5, -1.5]);
    assert_eq!(b.summary.run.stop_reason, StopReason::Samples);
    let at_4000 = read(part.path(), "checkpoint.json");

    // Resume to 4321 samples, then go back to the checkpoint at 4000, as after a crash that
    // lost the later checkpoint: rows 4000..4321 were written after it.
    let resume = |sets: &[&str], seen_from: &[f64]| {
        let parsed: Vec<_> = sets
            .iter()
            .map(|t| smesc_sim::overrides::parse_assignment(t).unwrap())
            .collect();
        let lp = Loop::resume(part.path(), &parsed, LoopOptions::default()).unwrap();
        let (plant, seen) = MapPlant::new(&s);
        let report = lp.run(plant, MapPlant::info(&s, seen_from)).unwrap();
        let first_input = seen.lock().unwrap().inputs[0].clone();
        (report, first_input)
    };
    let (c, first_input) = resume(&["loop.samples=4321"], &[9.0, 9.0]);
    assert_eq!(c.summary.run.stop_reason, StopReason::Samples);
    // A resumed run starts from the checkpoint's input, not from the plant's.
    let x4000: Vec<f64> = col(&trace, "x1")
        .iter()
        .zip(col(&trace, "x2"))
        .map(|(a, b)| vec![*a, b])
        .nth(4000)
        .unwrap();
    assert_eq!(first_input, x4000);
    std::fs::write(part.path().join("checkpoint.json"), at_4000).unwrap();
    let (d, _) = resume(&["loop.samples=10000"], &[9.0, 9.0]);
    assert_eq!(d.summary.run.stop_reason, StopReason::End);
    assert_eq!(read(part.path(), "trace.csv"), trace);
    assert_eq!(d.summary.details.rows_moved_aside, 321 + 1);
    let aside = read(part.path(), "trace.after-step-4000.csv");
    // The rows moved aside are the same samples (the run is deterministic), then the end row
    // of the stop at 4321.
    let aside_rows = rows(&aside);
    assert_eq!(aside_rows[..], rows(&trace)[4000..4321]);
    // The session that reached 4321 is forgotten with its checkpoint: two sessions counted.
    assert_eq!(d.summary.details.sessions, 2);

    // The summary is the uninterrupted run's, but for the wall-clock fields.
    let (sa, sd) = (
        serde_json::to_value(&a.summary.run).unwrap(),
        serde_json::to_value(&d.summary.run).unwrap(),
    );
    for (k, v) in sa.as_object().unwrap() {
        if k != "wall_time_s" && k != "steps_per_second" {
            assert_eq!(&sd[k], v, "summary field {k}");
        }
    }
}

/// A failed sample in the in-process plant is a fault like any other (the contract of
/// `Connection`): counted by kind, input held.
#[test]
fn a_connection_fault_is_counted_by_kind() {
    let s = ch28(&["t_end=0.01", "record_every=1"]);
    let dir = tempfile::tempdir().unwrap();
    let (mut plant, _) = MapPlant::new(&s);
    plant.faults = vec![
        (10, timeout_fault()),
        (
            20,
            PlantFault {
                kind: FaultKind::Sequence,
                fatal: false,
                message: "out of order".into(),
            },
        ),
    ];
    let report = Loop::new(s.clone(), options(dir.path()))
        .unwrap()
        .run(plant, MapPlant::info(&s, &[-1.5, -1.5]))
        .unwrap();
    let d = &report.summary.details;
    assert_eq!(d.faults_total, 2);
    assert_eq!((d.faults["timeout"], d.faults["sequence"]), (1, 1));
    assert_eq!(report.summary.run.non_finite_measurements, 2);
}

/// A folder that holds a run is not overwritten by accident.
#[test]
fn an_occupied_folder_is_refused() {
    let s = ch28(&["t_end=0.01"]);
    let dir = tempfile::tempdir().unwrap();
    run_in_process(&s, dir.path(), &[-1.5, -1.5]);
    let options = LoopOptions {
        out: Some(dir.path().to_path_buf()),
        ..LoopOptions::default()
    };
    let e = Loop::new(s, options).unwrap_err();
    assert!(matches!(e, LoopError::Occupied { .. }), "{e}");
    assert!(e.to_string().contains("continue it by resuming"), "{e}");
    assert!(!e.to_string().contains("--"), "{e}");
    assert!(e.is_input());
}
