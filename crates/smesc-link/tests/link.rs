//! The link against real plants on this machine: the example plants (Python and Rust, over stdio
//! and TCP on 127.0.0.1) and the misbehaving plant `tests/plants/faulty.py`.
//!
//! Every wait is bounded; each test finishes in seconds. The Rust example plant is the one
//! `cargo test -p smesc-link` builds beside this test binary.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use smesc_link::{
    Endpoint, FaultKind, Link, LinkError, LinkFault, LinkOptions, Pacer, Pacing, SequenceFault,
    Session, Status, Stderr,
};

const SECOND: Duration = Duration::from_secs(1);

/// The ch. 2.8 map as the plants compute it (products, the same IEEE operations).
fn ch28(x: &[f64]) -> f64 {
    let d = x[1] - x[0] * x[0];
    -(x[0] * x[0] + d * d)
}

fn manifest() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn python_plant() -> Vec<String> {
    let script = manifest().join("../../examples/plants/ch28_plant.py");
    vec!["python3".into(), script.display().to_string()]
}

fn rust_plant() -> Vec<String> {
    // target/<profile>/deps/link-<hash> -> target/<profile>/examples/ch28_plant
    let exe = std::env::current_exe().unwrap();
    let path: PathBuf = exe
        .parent()
        .and_then(Path::parent)
        .unwrap()
        .join("examples")
        .join(format!("ch28_plant{}", std::env::consts::EXE_SUFFIX));
    assert!(
        path.exists(),
        "{} is missing: `cargo test -p smesc-link` builds the examples before the tests",
        path.display()
    );
    vec![path.display().to_string()]
}

fn faulty(mode: &str, extra: &[&str]) -> Vec<String> {
    let mut argv = vec![
        "python3".to_string(),
        manifest()
            .join("tests/plants/faulty.py")
            .display()
            .to_string(),
        mode.to_string(),
    ];
    argv.extend(extra.iter().map(|s| s.to_string()));
    argv
}

fn stdio(argv: Vec<String>) -> Endpoint {
    Endpoint::Command {
        argv,
        stderr: Stderr::Inherit,
    }
}

/// A plant started with `--tcp 0`, listening on the port it printed; killed and reaped on drop.
struct TcpPlant {
    child: Child,
    endpoint: Endpoint,
}

impl TcpPlant {
    fn start(mut argv: Vec<String>) -> TcpPlant {
        argv.extend(["--tcp".into(), "0".into()]);
        let mut child = Command::new(&argv[0])
            .args(&argv[1..])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let mut port = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut port)
            .unwrap();
        let port: u16 = port
            .trim()
            .parse()
            .unwrap_or_else(|_| panic!("port {port:?}"));
        TcpPlant {
            child,
            endpoint: Endpoint::tcp(format!("127.0.0.1:{port}")),
        }
    }
}

impl Drop for TcpPlant {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn options(endpoint: Endpoint) -> LinkOptions {
    LinkOptions::new(endpoint, Session::lockstep(1e-3))
}

fn open(endpoint: Endpoint) -> (Link, smesc_link::Handshake) {
    Link::open(&options(endpoint)).unwrap_or_else(|e| panic!("{e}"))
}

/// Runs `f` and returns its result with the time it took.
fn timed<T>(f: impl FnOnce() -> T) -> (T, Duration) {
    let start = Instant::now();
    let out = f();
    (out, start.elapsed())
}

/// Answers samples 0..k (the faulty plant's good prefix) and checks them.
fn good_samples(link: &mut Link, k: u64) {
    for seq in 0..k {
        let x = [0.25 * seq as f64, -0.5];
        let r = link.sample(&x, 5 * SECOND).unwrap();
        assert_eq!((r.seq, r.y.to_bits()), (seq, ch28(&x).to_bits()));
    }
}

fn is_alive(pid: u32) -> bool {
    // A zombie still has a /proc entry, in state Z: alive here means not reaped.
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok()
}

// ---------------------------------------------------------------------------------------------
// Handshake and lockstep exchange

#[test]
fn handshake_reports_the_plant_and_the_session() {
    for argv in [python_plant(), rust_plant()] {
        let (link, hs) = open(stdio(argv));
        assert_eq!(hs.protocol, 1);
        assert_eq!(hs.input_names(), ["x1", "x2"]);
        // The loop starts from the plant's inputs: the thesis' ch. 2.8 initial condition.
        assert_eq!(hs.initial_inputs(), [-1.5, -1.5]);
        let m = hs.plant.measurement.as_ref().unwrap();
        assert_eq!(m.description.as_deref(), Some("-(x1^2 + (x2 - x1^2)^2)"));
        assert_eq!(hs.session.pacing, Pacing::Lockstep);
        assert_eq!((link.inputs(), link.next_seq()), (2, 0));
        let report = link.stop(&[-1.5, -1.5], "test over", SECOND).unwrap();
        assert!(report.exit.unwrap().success(), "{:?}", report.exit);
    }
}

/// Inputs for the exchange: seeded uniform draws plus values whose decimal forms are hard
/// (subnormals, 17-digit doubles, -0, large magnitudes that keep y finite).
fn exchange_inputs(count: usize) -> Vec<[f64; 2]> {
    let mut rng = ChaCha8Rng::seed_from_u64(28);
    let mut out = vec![
        [0.0, 0.0],
        [-0.0, 5e-324],
        [f64::MIN_POSITIVE, -f64::MIN_POSITIVE],
        [0.1 + 0.2, 1.0 / 3.0],
        [1e70, -1e70],
        [-1.5, -1.5],
        [f64::from_bits(4093446115322311805), 2.0f64.sqrt()],
    ];
    while out.len() < count {
        out.push([rng.gen_range(-3.0..3.0), rng.gen_range(-3.0..3.0)]);
    }
    out
}

fn exchange(endpoint: Endpoint, what: &str) {
    let (mut link, hs) = open(endpoint);
    assert_eq!(hs.initial_inputs(), [-1.5, -1.5], "{what}");
    let inputs = exchange_inputs(2000);
    for (k, x) in inputs.iter().enumerate() {
        let r = link
            .sample(x, 5 * SECOND)
            .unwrap_or_else(|e| panic!("{what}: {e}"));
        assert_eq!(r.seq, k as u64, "{what}");
        // Equal to the last bit: the inputs went out shortest round-trip, the plant computed
        // the same IEEE operations, and y came back shortest round-trip and was read exactly.
        assert_eq!(r.y.to_bits(), ch28(x).to_bits(), "{what}: x = {x:?}");
        assert_eq!(r.status, Status::Ok);
        assert!(!r.clamped);
    }
    let stats = link.stats().clone();
    assert_eq!(
        (stats.sent, stats.answered, stats.stale_discarded),
        (2000, 2000, 0)
    );
    assert!(stats.faults.is_empty(), "{what}: {:?}", stats.faults);
    link.stop(&[0.0, 0.0], "exchange done", 5 * SECOND)
        .unwrap_or_else(|e| panic!("{what}: {e}"));
}

#[test]
fn lockstep_exchange_python_stdio() {
    exchange(stdio(python_plant()), "python stdio");
}

#[test]
fn lockstep_exchange_python_tcp() {
    let plant = TcpPlant::start(python_plant());
    exchange(plant.endpoint.clone(), "python tcp");
}

#[test]
fn lockstep_exchange_rust_stdio() {
    exchange(stdio(rust_plant()), "rust stdio");
}

#[test]
fn lockstep_exchange_rust_tcp() {
    let plant = TcpPlant::start(rust_plant());
    exchange(plant.endpoint.clone(), "rust tcp");
}

#[test]
fn stop_leaves_the_plant_at_the_final_inputs() {
    let dir = std::env::temp_dir().join(format!("smesc-link-stop-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let record = dir.join("stop.json");
    let (mut link, _) = open(stdio(faulty("ok", &["--record", record.to_str().unwrap()])));
    good_samples(&mut link, 5);
    let last = [0.1 + 0.2, -1.0 / 3.0];
    let report = link.stop(&last, "finished", 5 * SECOND).unwrap();
    assert_eq!(report.stale_discarded, 0);
    assert_eq!(report.exit.and_then(|s| s.code()), Some(0));
    let got: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
    assert_eq!(got["type"], "stop");
    assert_eq!(got["reason"], "finished");
    let inputs: Vec<f64> = serde_json::from_value(got["inputs"].clone()).unwrap();
    assert_eq!(inputs[0].to_bits(), last[0].to_bits());
    assert_eq!(inputs[1].to_bits(), last[1].to_bits());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn inputs_are_clamped_into_the_plants_bounds() {
    let (mut link, hs) = open(stdio(faulty("bounded", &[])));
    assert_eq!(hs.plant.inputs[0].min, Some(-1.0));
    assert_eq!(hs.plant.inputs[0].unit.as_deref(), Some("V"));
    assert_eq!(hs.initial_inputs(), [0.0, 0.0]);
    // The bounded plant answers y = x1 as applied.
    let r = link.sample(&[5.0, -0.3], 5 * SECOND).unwrap();
    assert!(r.clamped);
    assert_eq!(r.y, 1.0);
    let r = link.sample(&[-0.75, 0.0], 5 * SECOND).unwrap();
    assert!(!r.clamped);
    assert_eq!(r.y, -0.75);
    let mut x = [-7.0, 0.5];
    assert!(link.clamp(&mut x));
    assert_eq!(x, [-1.0, 0.5]);
    assert_eq!(link.stats().clamped, 1);
    // Inputs of the wrong length or not finite are never sent and use no sequence number.
    for bad in [&[0.0][..], &[0.0, f64::NAN]] {
        let e = link.sample(bad, SECOND).unwrap_err();
        assert_eq!(e.kind(), FaultKind::InvalidInputs, "{e}");
        assert!(!e.is_fatal());
    }
    assert_eq!(link.next_seq(), 2);
    link.stop(&[0.0, 0.0], "done", 5 * SECOND).unwrap();
}

// ---------------------------------------------------------------------------------------------
// Faults during the run: each classified, within its deadline

/// Opens a faulty plant that misbehaves at sample 3 and answers samples 0..3 correctly.
fn faulty_link(mode: &str, extra: &[&str]) -> Link {
    let (mut link, _) = open(stdio(faulty(mode, extra)));
    good_samples(&mut link, 3);
    link
}

#[test]
fn silent_plant_times_out_at_the_deadline() {
    let mut link = faulty_link("silent", &[]);
    let timeout = Duration::from_millis(200);
    let (r, took) = timed(|| link.sample(&[0.0, 0.0], timeout));
    let e = r.unwrap_err();
    assert!(
        matches!(e, LinkFault::Timeout { seq: Some(3), waited } if waited >= timeout),
        "{e}"
    );
    assert!(took >= timeout && took < timeout + SECOND, "{took:?}");
    assert!(!e.is_fatal());
    // Not fatal: the next sample is sent, and times out too.
    let e = link.sample(&[0.0, 0.0], timeout).unwrap_err();
    assert!(matches!(e, LinkFault::Timeout { seq: Some(4), .. }), "{e}");
    assert_eq!(link.stats().fault_count(FaultKind::Timeout), 2);
}

#[test]
fn non_finite_measurements_are_faults_and_the_link_goes_on() {
    for (mode, check) in [
        ("null", f64::is_nan as fn(f64) -> bool),
        ("nan-string", f64::is_nan),
        ("infinity", |y: f64| y == f64::NEG_INFINITY),
    ] {
        let mut link = faulty_link(mode, &[]);
        let e = link.sample(&[0.0, 0.0], 5 * SECOND).unwrap_err();
        match e {
            LinkFault::NonFinite { seq: 3, y } => assert!(check(y), "{mode}: {y}"),
            other => panic!("{mode}: {other}"),
        }
        let r = link.sample(&[0.5, 0.5], 5 * SECOND).unwrap();
        assert_eq!((r.seq, r.y), (4, ch28(&[0.5, 0.5])), "{mode}");
    }
}

/// A line that is not JSON where the answer was due: a stray line, skipped; no answer follows
/// it, so at the deadline the sample's fault is that line (malformed), not a bare timeout.
#[test]
fn garbage_line_is_malformed() {
    let mut link = faulty_link("garbage", &[]);
    let timeout = Duration::from_millis(300);
    let (r, took) = timed(|| link.sample(&[0.0, 0.0], timeout));
    match r.unwrap_err() {
        LinkFault::Malformed {
            seq: Some(3),
            excerpt,
            ..
        } => assert_eq!(excerpt, "this is not JSON"),
        other => panic!("{other}"),
    }
    assert!(took >= timeout && took < timeout + SECOND, "{took:?}");
    assert_eq!(link.stats().stray_lines, 1);
    let r = link.sample(&[0.0, 1.0], 5 * SECOND).unwrap();
    assert_eq!((r.seq, r.y), (4, ch28(&[0.0, 1.0])));
}

/// A line over the limit, then the real answer: the long line is skipped as it arrives
/// (counted as a stray line) and the answer after it is the sample's, not discarded.
#[test]
fn oversized_line_is_refused_and_the_stream_stays_in_step() {
    let mut link = faulty_link("oversized", &[]);
    let r = link.sample(&[0.0, 0.0], 5 * SECOND).unwrap();
    assert_eq!((r.seq, r.y), (3, ch28(&[0.0, 0.0])));
    assert_eq!(link.stats().stray_lines, 1);
    let r = link.sample(&[1.0, 1.0], 5 * SECOND).unwrap();
    assert_eq!((r.seq, r.y), (4, ch28(&[1.0, 1.0])));
    assert_eq!(link.stats().stale_discarded, 0);
}

#[test]
fn crash_mid_run_is_exited_with_its_code() {
    let mut link = faulty_link("crash", &[]);
    // The deadline is long: the crash must be seen at once, not when it expires.
    let (r, took) = timed(|| link.sample(&[0.0, 0.0], 10 * SECOND));
    let e = r.unwrap_err();
    match &e {
        LinkFault::Exited { status } => assert_eq!(status.code(), Some(3), "{e}"),
        other => panic!("{other}"),
    }
    assert!(took < 2 * SECOND, "{took:?}");
    assert!(e.is_fatal());
    // Every later call returns the same fault without sending anything.
    assert_eq!(link.sample(&[0.0, 0.0], SECOND).unwrap_err(), e);
    assert_eq!(link.stats().sent, 4);
    assert_eq!(link.stop(&[0.0, 0.0], "crashed", SECOND).unwrap_err(), e);
}

#[test]
fn out_of_order_and_duplicate_sequence_numbers() {
    let mut link = faulty_link("ahead", &[]);
    let e = link.sample(&[0.0, 0.0], 5 * SECOND).unwrap_err();
    assert_eq!(
        e,
        LinkFault::Sequence {
            expected: 3,
            got: 4,
            kind: SequenceFault::Ahead
        }
    );
    assert!(!e.is_fatal());

    let mut link = faulty_link("duplicate", &[]);
    // Sample 3 is answered twice: the first answer is taken ...
    assert_eq!(link.sample(&[0.0, 0.0], 5 * SECOND).unwrap().seq, 3);
    // ... and the second is a duplicate when sample 4 waits.
    let e = link.sample(&[0.0, 0.0], 5 * SECOND).unwrap_err();
    assert_eq!(
        e,
        LinkFault::Sequence {
            expected: 4,
            got: 3,
            kind: SequenceFault::Duplicate
        }
    );
    // The real answer to 4 follows it; it is stale by the time sample 5 waits.
    let r = link.sample(&[0.5, 0.0], 5 * SECOND).unwrap();
    assert_eq!((r.seq, r.y), (5, ch28(&[0.5, 0.0])));
    assert_eq!(link.stats().stale_discarded, 1);
}

#[test]
fn closed_output_is_disconnected_over_stdio_and_tcp() {
    let mut link = faulty_link("close", &[]);
    let (r, took) = timed(|| link.sample(&[0.0, 0.0], 10 * SECOND));
    // The process is still running (it sleeps after closing its stdout).
    let e = r.unwrap_err();
    assert!(matches!(e, LinkFault::Disconnected { .. }), "{e}");
    assert!(e.is_fatal());
    assert!(took < 2 * SECOND, "{took:?}");
    let pid = link.child_id().unwrap();
    assert!(is_alive(pid));
    // Dropping the link kills the sleeping plant after the exit grace, and reaps it.
    let ((), took) = timed(|| drop(link));
    assert!(took < 3 * SECOND, "{took:?}");
    assert!(!is_alive(pid), "plant {pid} not reaped");

    let plant = TcpPlant::start(faulty("close", &[]));
    let (mut link, _) = open(plant.endpoint.clone());
    good_samples(&mut link, 3);
    let (r, took) = timed(|| link.sample(&[0.0, 0.0], 10 * SECOND));
    let e = r.unwrap_err();
    assert!(matches!(e, LinkFault::Disconnected { .. }), "{e}");
    assert!(took < 2 * SECOND, "{took:?}");
}

#[test]
fn plant_reported_error_bye_and_sample_error() {
    // An `error` message is fatal, but the plant may still answer a stop.
    let mut link = faulty_link("error", &[]);
    let e = link.sample(&[0.0, 0.0], 5 * SECOND).unwrap_err();
    assert_eq!(
        e,
        LinkFault::PlantError {
            message: "sensor failure".into()
        }
    );
    assert!(e.is_fatal());
    let report = link.stop(&[0.0, 0.0], "plant error", 5 * SECOND).unwrap();
    assert_eq!(report.exit.and_then(|s| s.code()), Some(0));

    let mut link = faulty_link("bye", &[]);
    let e = link.sample(&[0.0, 0.0], 5 * SECOND).unwrap_err();
    assert_eq!(
        e,
        LinkFault::Bye {
            reason: Some("operator shutdown".into())
        }
    );
    assert!(e.is_fatal());

    // A measurement with status "error" fails that sample only.
    let mut link = faulty_link("sample-error", &[]);
    let e = link.sample(&[0.0, 0.0], 5 * SECOND).unwrap_err();
    assert_eq!(
        e,
        LinkFault::SampleError {
            seq: 3,
            message: "sensor saturated".into()
        }
    );
    assert!(!e.is_fatal());
    assert_eq!(link.sample(&[0.0, 0.0], 5 * SECOND).unwrap().seq, 4);

    // A degraded measurement is an answer, marked so.
    let mut link = faulty_link("degraded", &[]);
    let r = link.sample(&[0.0, 0.0], 5 * SECOND).unwrap();
    assert_eq!(r.status, Status::Degraded);
    assert_eq!(r.message.as_deref(), Some("calibration overdue"));
    assert_eq!(link.stats().degraded, 1);
}

#[test]
fn a_plant_that_stops_reading_is_stalled_not_hung() {
    let (mut link, _) = open(stdio(faulty("deaf", &["--after", "0"])));
    // Unanswered samples pile up in the pipe until it is full (64 KiB on Linux), then in the
    // link's queue: the link must then say so instead of blocking in a write. For the stall
    // timeout (1 s) each sample that finds the queue full is missing (busy, not sent); then
    // the plant is stalled.
    let mut busy = 0;
    let (fault, took) = timed(|| {
        for _ in 0..100_000 {
            match link.sample(&[0.0, 0.0], Duration::from_millis(1)) {
                Err(LinkFault::Timeout { .. }) => {}
                Err(LinkFault::Busy { .. }) => busy += 1,
                Err(e) => return e,
                Ok(r) => panic!("a deaf plant answered {r:?}"),
            }
        }
        panic!("never stalled")
    });
    assert!(matches!(fault, LinkFault::Stalled { .. }), "{fault}");
    assert!(fault.is_fatal());
    assert!(took < 10 * SECOND, "{took:?}");
    // Busy samples for about the stall timeout, 1 ms each at most.
    assert!(busy > 0 && busy <= 1000, "{busy} busy samples");
    assert_eq!(link.stats().fault_count(FaultKind::Busy), busy);
    // At least a pipe's worth of samples (64 KiB, each line under 80 bytes) went out first.
    let sent = link.stats().sent;
    assert!(sent > 64 * 1024 / 80, "stalled after {sent} samples");
    eprintln!("deaf plant: stalled after {sent} samples, in {took:?}");
    let pid = link.child_id().unwrap();
    drop(link);
    assert!(!is_alive(pid));
}

// ---------------------------------------------------------------------------------------------
// Late replies

#[test]
fn a_late_reply_is_discarded_not_taken_for_the_next_sample() {
    // Sample 3 is answered after 0.6 s; the link waits 0.15 s for it.
    let mut link = faulty_link("slow", &["--delay", "0.6"]);
    let timeout = Duration::from_millis(150);
    let (r, took) = timed(|| link.sample(&[0.0, 0.0], timeout));
    assert!(
        matches!(r, Err(LinkFault::Timeout { seq: Some(3), .. })),
        "{r:?}"
    );
    assert!(took >= timeout && took < timeout + SECOND, "{took:?}");
    // Sample 4 has other inputs: the stale answer to 3 (y at (0, 0) = 0) arrives first and
    // must not be taken for it.
    let x = [1.0, 2.0];
    let r = link.sample(&x, 5 * SECOND).unwrap();
    assert_eq!(r.seq, 4);
    assert_eq!(r.y, ch28(&x));
    assert_ne!(r.y, ch28(&[0.0, 0.0]));
    assert_eq!(link.stats().stale_discarded, 1);
    assert_eq!(link.stats().answered, 4);
}

// ---------------------------------------------------------------------------------------------
// Handshake failures

#[test]
fn handshake_failures_are_named() {
    let e = Link::open(&options(stdio(faulty("version", &[])))).unwrap_err();
    assert!(
        matches!(&e, LinkError::Version { plant: 2, offered } if offered == &[1]),
        "{e}"
    );

    let e = Link::open(&options(stdio(faulty("refuse", &[])))).unwrap_err();
    assert!(
        matches!(&e, LinkError::Handshake { fault: LinkFault::PlantError { message }, .. }
            if message.contains("not supported")),
        "{e}"
    );

    let e = Link::open(&options(stdio(faulty("bad-hello", &[])))).unwrap_err();
    assert!(
        matches!(&e, LinkError::InvalidHello { reason } if reason.contains("min 1 is above max 0")),
        "{e}"
    );

    let mut o = options(stdio(faulty("mute", &[])));
    o.handshake_timeout(Duration::from_millis(400));
    let (r, took) = timed(|| Link::open(&o));
    let e = r.unwrap_err();
    assert!(
        matches!(
            &e,
            LinkError::Handshake {
                fault: LinkFault::Timeout { seq: None, .. },
                ..
            }
        ),
        "{e}"
    );
    assert!(took < Duration::from_millis(400) + 2 * SECOND, "{took:?}");

    let argv = ["python3", "-c", "import sys; sys.exit(5)"].map(String::from);
    let e = Link::open(&options(stdio(argv.to_vec()))).unwrap_err();
    assert!(
        matches!(&e, LinkError::Handshake { fault: LinkFault::Exited { status }, .. }
            if status.code() == Some(5)),
        "{e}"
    );

    let e = Link::open(&options(stdio(vec!["/nonexistent/plant".into()]))).unwrap_err();
    assert!(
        matches!(&e, LinkError::Spawn { program, .. } if program == "/nonexistent/plant"),
        "{e}"
    );
}

#[test]
fn a_plant_with_the_wrong_number_of_inputs_is_refused_with_a_stop() {
    let dir = std::env::temp_dir().join(format!("smesc-link-refuse-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let record = dir.join("stop.json");
    let mut o = options(stdio(faulty(
        "ok",
        &["--inputs", "3", "--record", record.to_str().unwrap()],
    )));
    o.expect_inputs(2);
    let e = Link::open(&o).unwrap_err();
    assert!(
        matches!(&e, LinkError::InputCount { expected: 2, plant: 3, names } if names == "x1, x2, x3"),
        "{e}"
    );
    // The refusal left the plant's inputs where they were.
    let got: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
    assert_eq!(got["inputs"], serde_json::json!([-1.5, -1.5, -1.5]));
    assert!(got["reason"].as_str().unwrap().contains("3 inputs"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn nothing_listening_is_a_connect_error() {
    // Bind a port, then free it: nothing listens there now.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let endpoint = Endpoint::tcp(format!("127.0.0.1:{port}"));
    let (r, took) = timed(|| Link::open(&options(endpoint)));
    let e = r.unwrap_err();
    assert!(matches!(&e, LinkError::Connect { .. }), "{e}");
    assert!(took < 5 * SECOND, "{took:?}");
    let e = Link::open(&options(Endpoint::tcp("no port here"))).unwrap_err();
    assert!(matches!(&e, LinkError::Connect { .. }), "{e}");
}

// ---------------------------------------------------------------------------------------------
// The child on drop

#[test]
fn dropping_a_link_reaps_the_child() {
    // A plant that follows the protocol exits when its input closes.
    let (link, _) = open(stdio(python_plant()));
    let pid = link.child_id().unwrap();
    assert!(is_alive(pid));
    drop(link);
    assert!(!is_alive(pid), "plant {pid} left behind");

    // One that ignores the end of its input and SIGTERM is killed after the grace.
    let mut o = options(stdio(faulty("stubborn", &[])));
    o.exit_grace(Duration::from_millis(200));
    let (mut link, _) = Link::open(&o).unwrap();
    good_samples(&mut link, 3);
    assert!(link
        .sample(&[0.0, 0.0], Duration::from_millis(100))
        .is_err());
    let pid = link.child_id().unwrap();
    let ((), took) = timed(|| drop(link));
    assert!(!is_alive(pid), "plant {pid} left behind");
    assert!(
        took >= Duration::from_millis(200) && took < 2 * SECOND,
        "{took:?}"
    );
}

// ---------------------------------------------------------------------------------------------
// Real-time pacing

#[test]
fn pacer_at_1_ms_counts_its_late_ticks() {
    let period = Duration::from_millis(1);
    let mut pacer = Pacer::realtime(period).unwrap();
    let first = pacer.tick();
    let mut previous = first;
    for _ in 1..2000 {
        let t = pacer.tick();
        // The grid: tick k is due at first + k * period, and never starts before it.
        assert_eq!(t.scheduled, first.scheduled + period * t.index as u32);
        assert!(Instant::now() >= t.scheduled);
        assert_eq!(t.index, previous.index + 1 + t.skipped);
        previous = t;
    }
    let stats = pacer.finish();
    assert_eq!(stats.ticks, 2000);
    assert_eq!(previous.index, 1999 + stats.skipped);
    assert!(first.scheduled.elapsed() >= period * 1999);
    eprintln!(
        "pacer at 1 ms, 2000 ticks: {} late (max overrun {:?}, total {:?}), {} grid points \
         skipped; wake-up delay mean {:?}, max {:?}",
        stats.late,
        stats.max_overrun,
        stats.total_overrun,
        stats.skipped,
        stats.mean_wake_delay(),
        stats.max_wake_delay
    );
    // A generous bound only: this is a shared machine, not a real-time kernel.
    assert!(stats.late < 1000, "{stats:?}");
}

#[test]
fn pacer_reports_an_overrun_by_how_much() {
    let period = Duration::from_millis(1);
    let mut pacer = Pacer::realtime(period).unwrap();
    pacer.tick();
    pacer.tick();
    // Work of 2.5 periods: the next tick is at least 1.5 periods late and skips a grid point.
    std::thread::sleep(period * 5 / 2);
    let t = pacer.tick();
    let overrun = t.overrun.expect("an overrun");
    assert!(overrun >= period * 3 / 2, "{overrun:?}");
    assert!(t.skipped >= 1 && t.index >= 3, "{t:?}");
    // The last tick's overrun is counted by finish().
    std::thread::sleep(period * 2);
    let stats = pacer.finish();
    assert!(stats.late >= 2, "{stats:?}");
    assert!(stats.max_overrun >= overrun);
}

#[test]
fn realtime_session_at_1_ms_with_the_rust_plant() {
    let session = Session::realtime(1e-3);
    let (mut link, hs) = Link::open(&LinkOptions::new(stdio(rust_plant()), session)).unwrap();
    assert_eq!(hs.session.pacing, Pacing::Realtime);
    let mut pacer = Pacer::for_session(session.pacing, session.sample_period_s).unwrap();
    let mut x = hs.initial_inputs();
    let (mut answered, mut timeouts) = (0u64, 0u64);
    for k in 0..2000u32 {
        let tick = pacer.tick();
        x[0] = -1.5 + 1e-4 * f64::from(k);
        match link.sample_tick(&x, &tick) {
            Ok(r) => {
                assert_eq!(r.y.to_bits(), ch28(&x).to_bits());
                answered += 1;
            }
            Err(LinkFault::Timeout { .. }) => timeouts += 1,
            Err(e) => panic!("{e}"),
        }
    }
    let pacing = pacer.finish();
    let stats = link.stats().clone();
    eprintln!(
        "real time at 1 ms, 2000 samples, Rust plant over stdio: {answered} answered, {timeouts} \
         timed out, {} stale replies discarded; {} late ticks (max overrun {:?}), {} grid \
         points skipped",
        stats.stale_discarded, pacing.late, pacing.max_overrun, pacing.skipped
    );
    assert_eq!(answered + timeouts, 2000);
    assert!(answered >= 1000, "{answered} answered");
    link.stop(&x, "done", SECOND).unwrap();
}

// ---------------------------------------------------------------------------------------------
// docs/protocol.md

fn protocol_doc() -> String {
    std::fs::read_to_string(manifest().join("../../docs/protocol.md")).unwrap()
}

#[test]
fn the_documented_exchange_parses_and_its_numbers_are_the_map() {
    use smesc_link::protocol::{decode_controller, decode_plant, ControllerMessage, PlantMessage};
    let doc = protocol_doc();
    let mut inputs_of = std::collections::HashMap::new();
    let (mut sent, mut received) = (0, 0);
    for line in doc.lines() {
        if let Some(json) = line.strip_prefix("> ") {
            sent += 1;
            if let ControllerMessage::Sample(s) = decode_controller(json).unwrap() {
                assert_eq!(s.t, s.seq as f64 * 0.001, "{line}");
                inputs_of.insert(s.seq, s.inputs);
            }
        } else if let Some(json) = line.strip_prefix("< ") {
            received += 1;
            if let PlantMessage::Measurement(m) = decode_plant(json).unwrap() {
                assert_eq!(m.y.to_bits(), ch28(&inputs_of[&m.seq]).to_bits(), "{line}");
            }
        }
    }
    assert_eq!((sent, received), (7, 7));
}

#[test]
fn the_documented_python_plant_is_the_shipped_one() {
    let doc = protocol_doc();
    let start = doc.find("```python\n").unwrap() + "```python\n".len();
    let block = &doc[start..start + doc[start..].find("```").unwrap()];
    let file =
        std::fs::read_to_string(manifest().join("../../examples/plants/ch28_plant.py")).unwrap();
    assert_eq!(block, file);
    assert!(file.lines().count() <= 36, "{} lines", file.lines().count());
}

/// A TCP plant whose accept queue is full: the connection waits (here up to its 30 s
/// timeout), and the interrupt flag, set 300 ms in, ends that wait within 100 ms.
#[test]
fn a_signal_ends_the_wait_for_a_tcp_connection() {
    use socket2::{Domain, Socket, Type};
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    let listener = Socket::new(Domain::IPV4, Type::STREAM, None).unwrap();
    let any: std::net::SocketAddr = "127.0.0.1:0".parse().unwrap();
    listener.bind(&any.into()).unwrap();
    listener.listen(0).unwrap();
    let addr = listener.local_addr().unwrap().as_socket().unwrap();
    // Connections never accepted fill the queue; the kernel then drops the next SYN.
    let fillers: Vec<_> = (0..4)
        .filter_map(|_| {
            std::net::TcpStream::connect_timeout(&addr, Duration::from_millis(200)).ok()
        })
        .collect();
    let endpoint = Endpoint::tcp(addr.to_string()).with_connect_timeout(30 * SECOND);
    let mut opts = options(endpoint);
    let flag = Arc::new(AtomicBool::new(false));
    opts.interrupt(Arc::clone(&flag));
    let setter = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(300));
        flag.store(true, Ordering::SeqCst);
    });
    let (opened, took) = timed(|| Link::open(&opts));
    setter.join().unwrap();
    let Err(err) = opened else {
        panic!("the connection cannot be made");
    };
    assert!(err.is_interrupted(), "{err}");
    assert!(err.to_string().contains("while connecting"), "{err}");
    assert!(
        took >= Duration::from_millis(300) && took < Duration::from_millis(400),
        "{took:?}"
    );
    drop(fillers);
}
