//! The OPC UA connector against a real server (asyncua, `tests/servers/opcua_server.py`) on
//! 127.0.0.1: the ch. 2.8 plant's setpoints X1, X2 (Double, with an EURange), their readbacks
//! and the map Y. Every wait is bounded; loopback only.

#![cfg(feature = "opcua")]

mod common;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use common::*;
use smesc_sim::StopReason;

/// The ch. 2.8 scenario (scenarios/thesis-fig-2.8.toml's [plant] and [controller]) with a
/// `[loop]` table of `lp` and the OPC UA plant at `port`, with `plant` more keys of
/// `[loop.plant]` and `top` more top-level keys.
fn scenario(port: u16, top: &str, lp: &str, plant: &str) -> String {
    let tables = ch28_tables("");
    format!(
        r#"name = "opcua-ch28"
t_end = 20.0
dt = 1e-4
{top}
{tables}
[loop]
{lp}

[loop.plant]
kind = "opcua"
endpoint = "opc.tcp://127.0.0.1:{port}/smesc/"
timeout = 0.5
{plant}

[[loop.plant.inputs]]
setpoint = "ns=2;s=X1"
readback = "ns=2;s=X1_RB"
settle_time = 0.5

[[loop.plant.inputs]]
setpoint = "ns=2;s=X2"
readback = "ns=2;s=X2_RB"
settle_time = 0.5

[loop.plant.output]
address = "ns=2;s=Y"
"#
    )
}

fn server(args: &[&str], dir: &Path) -> Option<Server> {
    Server::launch("opcua_server.py", args, &dir.join("server.log"))
}

/// The setpoint writes the server logged: (node, value).
fn writes(log: &str) -> Vec<(String, f64)> {
    log.lines()
        .filter_map(|l| {
            let mut w = l.strip_prefix("WRITE ")?.split(' ');
            Some((w.next()?.to_string(), w.next()?.parse().ok()?))
        })
        .collect()
}

/// The loop reaches the optimum over OPC UA: the ch. 2.8 controller sampled at dt = 10 ms
/// (`smesc run` of the same scenario ends at ||x(8 s)|| = 0.050), 800 samples in lockstep;
/// asserted within the thesis' reach band 0.1 and |y - y*| < 0.01.
#[test]
fn the_loop_reaches_the_optimum_over_opcua() {
    let dir = tempfile::tempdir().unwrap();
    let Some(srv) = server(&[], dir.path()) else {
        return;
    };
    let out = dir.path().join("out");
    let text = scenario(srv.port, "", "t_end = 8.0", "").replace("dt = 1e-4", "dt = 1e-2");
    let started = Instant::now();
    let report = run_loop(&text, &out).unwrap();
    let elapsed = started.elapsed();
    assert_stopped(&report, StopReason::End);
    let (r, d) = (&report.summary.run, &report.summary.details);
    assert_eq!(d.faults_total, 0, "{:?}", d.faults);
    let err = r.error_final.unwrap();
    assert!(err < 0.1, "||x - x*|| = {err}");
    assert!(r.y_final.abs() < 0.01, "y = {}", r.y_final);
    assert!(d.stop_delivered);
    eprintln!(
        "{} samples in {:.2} s: {:.0} samples/s over OPC UA in lockstep",
        d.samples,
        elapsed.as_secs_f64(),
        d.samples as f64 / elapsed.as_secs_f64()
    );
}

/// Lockstep over OPC UA is `smesc run` bit for bit: Double nodes carry the f64 values
/// unchanged and the server computes the map with the same IEEE operations, so every trace
/// column equals the simulation's (at the scenario's dt = 1e-4, 400 samples).
#[test]
fn lockstep_over_opcua_is_smesc_run_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let Some(srv) = server(&[], dir.path()) else {
        return;
    };
    let out = dir.path().join("out");
    // The server starts at x0 = (-1.5, -1.5), where the loop starts (from the device's
    // current setpoints) and the simulation too.
    let text =
        scenario(srv.port, "record_every = 1", "", "").replace("t_end = 20.0", "t_end = 0.04");
    let report = run_loop(&text, &out).unwrap();
    let sim = sim(&text);
    let sim_text = csv(&sim);
    let loop_text = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    assert_eq!(loop_text, sim_text);
    let (header, rows) = trace(&out);
    assert!(header.iter().any(|h| h == "y"), "{header:?}");
    assert_eq!(rows.len(), 401);
    let r = &report.summary.run;
    assert_eq!(r.y_final.to_bits(), sim.summary.y_final.to_bits());
    assert_eq!(r.x_final, sim.summary.x_final);
}

/// Bounds and rate limits hold on every write the server saw: controller.lower/upper of
/// [-1.6, 1.2] and max_rate 20/s at dt = 5 ms (0.1 per sample), from the server's (-1.5, -1.5)
/// on; the summary's bounds are the scenario's, inside the server's EURange [-2, 2].
#[test]
fn bounds_and_rate_limits_hold_on_every_write() {
    let dir = tempfile::tempdir().unwrap();
    let Some(srv) = server(&[], dir.path()) else {
        return;
    };
    let out = dir.path().join("out");
    let text = scenario(srv.port, "", "t_end = 1.0", "")
        .replace("dt = 1e-4", "dt = 5e-3")
        .replace(
            "initial_sign = -1.0",
            "initial_sign = -1.0\nlower = [-1.6, -1.6]\nupper = [1.2, 1.2]\nmax_rate = [20.0, 20.0]",
        );
    let report = run_loop(&text, &out).unwrap();
    let d = &report.summary.details;
    assert_eq!(d.faults_total, 0, "{:?}", d.faults);
    let w = writes(&srv.log_text());
    assert!(w.len() > 300, "{} writes", w.len());
    let b = d.bounds.as_ref().unwrap();
    assert_eq!(
        (b.lower.clone(), b.upper.clone()),
        (vec![Some(-1.6); 2], vec![Some(1.2); 2])
    );
    let (mut last1, mut last2) = (-1.5_f64, -1.5_f64);
    for (node, v) in &w {
        assert!((-1.6..=1.2).contains(v), "{node} = {v} outside [-1.6, 1.2]");
        let last = if node == "X1" { &mut last1 } else { &mut last2 };
        assert!(
            (v - *last).abs() <= 0.1 + 1e-12,
            "{node}: {last} -> {v}, over 20/s * 5 ms"
        );
        *last = *v;
    }
}

/// A tighter EURange on the server ([-1.55, 1]) bounds the inputs: the device's limits and
/// the scenario's, the tighter of the two, are the loop's bounds, and every write keeps to them.
#[test]
fn the_eurange_of_a_setpoint_bounds_its_writes() {
    let dir = tempfile::tempdir().unwrap();
    let Some(srv) = server(&["--low", "-1.55", "--high", "1"], dir.path()) else {
        return;
    };
    let out = dir.path().join("out");
    let text = scenario(srv.port, "", "samples = 200", "")
        .replace("dt = 1e-4", "dt = 5e-3")
        .replace(
            "initial_sign = -1.0",
            "initial_sign = -1.0\nupper = [0.8, 3.0]",
        );
    let report = run_loop(&text, &out).unwrap();
    let d = &report.summary.details;
    assert_eq!(d.faults_total, 0, "{:?}", d.faults);
    let b = d.bounds.as_ref().unwrap();
    assert_eq!(b.lower, vec![Some(-1.55); 2]);
    assert_eq!(b.upper, vec![Some(0.8), Some(1.0)]);
    let w = writes(&srv.log_text());
    assert!(w.len() >= 400);
    for (node, v) in &w {
        let hi = if node == "X1" { 0.8 } else { 1.0 };
        assert!((-1.55..=hi).contains(v), "{node} = {v}");
    }
}

/// A lagging readback (tau = 20 ms) is waited for: no fault, and the largest readback latency
/// is of the lag's order (a step of 5 * 5 ms = 0.025 agrees within 1e-4 after
/// 0.02 * ln(250) = 0.11 s), within settle_time.
#[test]
fn a_lagging_readback_is_waited_for() {
    let dir = tempfile::tempdir().unwrap();
    let Some(srv) = server(&["--tau", "0.02"], dir.path()) else {
        return;
    };
    let out = dir.path().join("out");
    let text = scenario(srv.port, "", "samples = 12", "")
        .replace("dt = 1e-4", "dt = 5e-3")
        .replace("settle_time = 0.5", "settle_time = 0.5\ntolerance = 1e-4");
    let probed = run_probed(&text, &out);
    let (d, latency) = (&probed.report.summary.details, probed.latency);
    assert_eq!(d.faults_total, 0, "{:?}", d.faults);
    let ms = latency.as_secs_f64() * 1e3;
    assert!(
        (80.0..500.0).contains(&ms),
        "largest readback latency {ms} ms"
    );
    drop(srv);
}

/// The safe stop of a faulted run: `stop_reason` faults, each faulted sample held (NaN in the
/// trace, its kind in faults.csv), the stop's write in the server's log (`on_stop =
/// "initial"`: where the device was at the start, (-1.5, -1.5)).
fn assert_safe_stop(dir: &Path, srv: &Server, report: &smesc_loop::LoopReport, kind: &str) {
    assert_faults_stop(report, kind, 3);
    let log = faults_csv(dir);
    assert_eq!(
        log.lines()
            .skip(1)
            .filter(|l| l.contains(&format!(",{kind},")))
            .count(),
        3,
        "{log}"
    );
    let (_, rows) = trace(dir);
    assert!(
        rows.iter().rev().take(3).all(|row| row[1].is_nan()),
        "held samples are NaN"
    );
    let w = writes(&srv.log_text());
    let tail: Vec<_> = w.iter().rev().take(2).collect();
    assert!(
        tail.iter().all(|(_, v)| *v == -1.5),
        "the stop's write of the initial (-1.5, -1.5): {tail:?}"
    );
}

const FAULTY: &str = "faults_in_a_row = 3\non_stop = \"initial\"\nsamples = 60";

/// A fault test's run: the server started with `args`, the scenario with [`FAULTY`] edited by
/// `edit`; the report and the wall clock of the run.
fn faulty_run(
    args: &[&str],
    edit: impl Fn(String) -> String,
) -> Option<(
    tempfile::TempDir,
    Server,
    PathBuf,
    smesc_loop::LoopReport,
    Duration,
)> {
    let dir = tempfile::tempdir().unwrap();
    let srv = server(args, dir.path())?;
    let out = dir.path().join("out");
    let text = edit(scenario(srv.port, "", FAULTY, ""));
    let started = Instant::now();
    let report = run_loop(&text, &out).unwrap();
    Some((dir, srv, out, report, started.elapsed()))
}

/// The server's arguments of `count` writes answered `status`, from the 41st on.
fn bad_writes<'a>(count: &'a str, status: &'a str) -> [&'a str; 6] {
    [
        "--bad-write-after",
        "40",
        "--bad-count",
        count,
        "--bad-status",
        status,
    ]
}

/// A bad status answered to writes for a while (BadUserAccessDenied, 3 writes from the 41st
/// on): three refused samples in a row, named by the code, then the safe stop, delivered.
#[test]
fn a_bad_status_holds_the_input_then_stops_safely() {
    let args = bad_writes("3", "BadUserAccessDenied");
    let Some((_dir, srv, out, report, _)) = faulty_run(&args, |t| t) else {
        return;
    };
    assert_safe_stop(&out, &srv, &report, "device");
    let log = faults_csv(&out);
    assert!(
        log.contains("OPC UA BadUserAccessDenied writing ns=2;s=X1"),
        "{log}"
    );
    assert!(report.summary.details.stop_delivered);
}

/// A bad status for one write only: the sample is held, the run goes on to its end.
#[test]
fn one_bad_status_is_one_held_sample() {
    let args = bad_writes("1", "BadTypeMismatch");
    let Some((_dir, _srv, out, report, _)) = faulty_run(&args, |t| t) else {
        return;
    };
    assert_stopped(&report, StopReason::Samples);
    assert_eq!(report.summary.details.faults_total, 1);
    assert!(faults_csv(&out).contains("OPC UA BadTypeMismatch writing ns=2;s=X1"));
    let (_, rows) = trace(&out);
    // Writes 41 is sample 20's X1 (two writes a sample): that sample is NaN.
    assert!(rows[20][1].is_nan() && !rows[19][1].is_nan() && !rows[21][1].is_nan());
}

/// A readback that never agrees: readback faults after settle_time each, then the safe stop,
/// whose write the server saw (its readback fails too, as the stop's status says).
#[test]
fn a_readback_that_never_agrees_stops_safely() {
    let settle = |t: String| t.replace("settle_time = 0.5", "settle_time = 0.1");
    let Some((_dir, srv, out, report, _)) = faulty_run(&["--stuck-after", "40"], settle) else {
        return;
    };
    assert_safe_stop(&out, &srv, &report, "readback");
    let log = faults_csv(&out);
    assert!(log.contains("readback of x1 (ns=2;s=X1_RB)"), "{log}");
}

/// The measurement node turns to a String mid-run: type faults naming the node, then the safe
/// stop (the setpoints are still written).
#[test]
fn a_node_of_the_wrong_type_stops_safely() {
    let Some((_dir, srv, out, report, _)) = faulty_run(&["--string-after", "30"], |t| t) else {
        return;
    };
    assert_safe_stop(&out, &srv, &report, "device");
    let log = faults_csv(&out);
    assert!(log.contains("OPC UA node ns=2;s=Y holds a String"), "{log}");
}

/// An address of the wrong type, a node the server lacks and a malformed node id are refused
/// before the first sample, each naming its key and the code.
#[test]
fn addresses_are_checked_before_the_first_sample() {
    let dir = tempfile::tempdir().unwrap();
    let Some(srv) = server(&[], dir.path()) else {
        return;
    };
    let out = dir.path().join("out");
    let base = scenario(srv.port, "", "samples = 5", "");
    let cases = [
        (
            "address = \"ns=2;s=NAME\"",
            "loop.plant.output.address: OPC UA node ns=2;s=NAME is not a number",
        ),
        (
            "address = \"ns=2;s=NOPE\"",
            "OPC UA BadNodeIdUnknown resolving ns=2;s=NOPE (loop.plant.output.address)",
        ),
        (
            "address = \"ns=2;x=Y\"",
            "loop.plant.output.address: \"ns=2;x=Y\" is not an OPC UA node id",
        ),
    ];
    for (line, want) in cases {
        let text = base.replace("address = \"ns=2;s=Y\"", line);
        let e = run_loop(&text, &out).unwrap_err().to_string();
        assert!(e.contains(want), "{line}: {e}");
    }
    assert!(writes(&srv.log_text()).is_empty(), "nothing written");
}

/// A server that stops answering after 100 requests: timeouts (0.5 s each), then the safe
/// stop, whose write the server logged though it answers no more; the summary says the
/// stop's readback was not confirmed.
#[test]
fn a_server_that_stops_answering_is_stopped_safely() {
    let timeout = |t: String| t.replace("timeout = 0.5", "timeout = 0.3");
    let Some((_dir, srv, _out, report, elapsed)) = faulty_run(&["--hang-after", "100"], timeout)
    else {
        return;
    };
    assert!(elapsed < Duration::from_secs(15));
    assert_faults_stop(&report, "timeout", 3);
    let d = &report.summary.details;
    // The stop's first write reached the server, which logged it and answered no more.
    let w = writes(&srv.log_text());
    assert_eq!(w.last().unwrap(), &("X1".to_string(), -1.5));
    assert!(!d.stop_delivered);
    assert!(
        d.stop_error
            .as_deref()
            .unwrap_or("")
            .contains("no OPC UA answer"),
        "{:?}",
        d.stop_error
    );
}

/// The server killed mid-run: disconnected faults, a new session tried with backoff each
/// sample, then the safe stop, which cannot be delivered (the summary says so).
#[test]
fn a_killed_server_ends_in_a_safe_stop_not_delivered() {
    let dir = tempfile::tempdir().unwrap();
    let Some(mut srv) = server(&[], dir.path()) else {
        return;
    };
    let out = dir.path().join("out");
    let text = scenario(srv.port, "", "faults_in_a_row = 3\nsamples = 100000", "").replace(
        "timeout = 0.5",
        "timeout = 0.3\nreconnect_backoff = 0.05\nreconnect_max = 0.1",
    );
    let started = Instant::now();
    let killer = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(1500));
        srv.kill();
        srv
    });
    let report = run_loop(&text, &out).unwrap();
    let _srv = killer.join().unwrap();
    assert!(started.elapsed() < Duration::from_secs(20));
    assert_stopped(&report, StopReason::Faults);
    let d = &report.summary.details;
    assert!(d.samples > 10, "samples before the kill");
    assert_eq!(d.faults_total, 3, "{:?}", d.faults);
    assert!(d.faults.contains_key("disconnected"), "{:?}", d.faults);
    assert!(!d.stop_delivered, "the stop cannot reach a killed server");
    let log = faults_csv(&out);
    assert!(log.contains("disconnected"), "{log}");
}

/// Samples per second over OPC UA and over the stdio plant (examples/plants/ch28_plant.py) in
/// the same run, in lockstep and at real-time pacing of dt = 10 ms (wall clock from before the
/// connection opens to the summary), and the largest readback latency; printed
/// (`--nocapture`).
#[test]
fn samples_per_second_over_opcua_and_stdio() {
    let dir = tempfile::tempdir().unwrap();
    let Some(srv) = server(&[], dir.path()) else {
        return;
    };
    let lockstep = scenario(srv.port, "", "samples = 300", "");
    let a = run_probed(&lockstep, &dir.path().join("a"));
    let (opcua_lockstep, lat) = (a.rate(true), a.latency);
    assert_eq!(a.report.summary.details.faults_total, 0);
    let realtime = scenario(srv.port, "", "pacing = \"realtime\"\nt_end = 1.0", "")
        .replace("dt = 1e-4", "dt = 1e-2");
    let b = run_probed(&realtime, &dir.path().join("b"));
    let (opcua_realtime, lat_rt) = (b.rate(true), b.latency);
    let d = &b.report.summary.details;
    assert_eq!(d.samples, 101, "{}", d.stop_detail);
    // The stdio plant: the same scenarios with the plant as a child process.
    let stdio = |text: &str, sub: &str| run_stdio(text, "python3", &dir.path().join(sub)).1;
    let stdio_lockstep = stdio(&lockstep, "c");
    let stdio_realtime = stdio(&realtime, "d");
    eprintln!(
        "samples/s: OPC UA lockstep {opcua_lockstep:.0}, real time (dt 10 ms) {opcua_realtime:.0}; \
         stdio lockstep {stdio_lockstep:.0}, real time {stdio_realtime:.0}; largest readback \
         latency {:.3} ms lockstep, {:.3} ms real time",
        lat.as_secs_f64() * 1e3,
        lat_rt.as_secs_f64() * 1e3
    );
    // Four requests a sample to a Python server against one line each way on a pipe.
    assert!(stdio_lockstep > opcua_lockstep);
    assert!(lat < Duration::from_millis(500));
}
