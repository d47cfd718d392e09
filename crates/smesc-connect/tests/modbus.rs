//! The Modbus TCP connector against a real server (pymodbus, `tests/servers/modbus_server.py`)
//! on 127.0.0.1 serving the thesis' ch. 2.8 map: lockstep equals `smesc run` bit for bit, the
//! loop reaches the optimum, bounds and rate limits hold on every write the server saw, and
//! every fault ends in held inputs and a safe stop. Every wait is bounded.

mod common;

use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use common::*;
use smesc_loop::LoopReport;
use smesc_sim::{Scenario, StopReason};

/// The ch. 2.8 scenario (scenarios/thesis-fig-2.8.toml) with `[loop]` keys `loop_keys`, over
/// the server on `port`: f64 setpoints hr:0 and hr:4 checked by ir:0 and ir:4, y at ir:16.
fn scenario(t_end: f64, port: u16, controller: &str, loop_keys: &str, plant: &str) -> String {
    let tables = ch28_tables(controller);
    format!(
        r#"
name = "thesis-fig-2.8-modbus"
t_end = {t_end}
dt = 1e-4
{tables}
[loop]
faults_in_a_row = 3
on_stop = "initial"
{loop_keys}

[loop.plant]
kind = "modbus"
port = {port}
timeout = 0.3
reconnect_backoff = 0.02
reconnect_max = 0.05
{plant}
"#
    )
}

const F64_INPUTS: &str = r#"
[[loop.plant.inputs]]
setpoint = "hr:0"
readback = "ir:0"
type = "f64"
settle_time = 0.5

[[loop.plant.inputs]]
setpoint = "hr:4"
readback = "ir:4"
type = "f64"
settle_time = 0.5

[loop.plant.output]
address = "ir:16"
type = "f64"
"#;

/// One write the server logged.
#[derive(Debug)]
struct Write {
    input: Option<String>,
    value: f64,
    answered: bool,
}

fn writes(server: &Server) -> Vec<Write> {
    server
        .log_text()
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter(|v| v.get("address").is_some())
        .map(|v| Write {
            input: v["input"].as_str().map(str::to_string),
            value: v["value"].as_f64().unwrap_or(f64::NAN),
            answered: v["answered"].as_bool().unwrap_or(false),
        })
        .collect()
}

/// The last values the server saw written to x1 and x2.
fn last_written(w: &[Write]) -> [f64; 2] {
    let last = |n: &str| {
        w.iter()
            .rev()
            .find(|w| w.input.as_deref() == Some(n))
            .map_or(f64::NAN, |w| w.value)
    };
    [last("x1"), last("x2")]
}

fn start(dir: &Path, args: &[&str]) -> Option<Server> {
    Server::launch(
        "modbus_server.py",
        &[&["--port", "0"], args].concat(),
        &dir.join("server.log"),
    )
}

/// A fault test's run: the server started with `args`, 1 s of the scenario with `plant`,
/// which [`check_fault_stop`] finds stopped by three faults of `kind` saying `message`.
fn fault_run(
    args: &[&str],
    plant: &str,
    kind: &str,
    message: &str,
) -> Option<(tempfile::TempDir, Server, LoopReport)> {
    let dir = tempfile::tempdir().unwrap();
    let server = start(dir.path(), args)?;
    let out = dir.path().join("run");
    let report = run_loop(&scenario(1.0, server.port, "", "", plant), &out).unwrap();
    check_fault_stop(&report, &out, kind, message, [-1.5, -1.5]);
    Some((dir, server, report))
}

/// Lockstep over Modbus with f64 registers (four each, big word order) writes the trace
/// `smesc run` writes for the same scenario, bit for bit: the server computes the map with the
/// same IEEE operations from the exact doubles written. 500 samples (0.05 s at dt = 1e-4).
#[test]
fn lockstep_over_modbus_f64_registers_is_smesc_run_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let Some(server) = start(dir.path(), &[]) else {
        return;
    };
    let text = scenario(0.05, server.port, "", "", F64_INPUTS)
        .replace("dt = 1e-4", "dt = 1e-4\nrecord_every = 1");
    let out = dir.path().join("run");
    let report = run_loop(&text, &out).unwrap();
    let s = Scenario::from_toml(&text, "test.toml").unwrap();
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    let sim_text = sim_trace(&text);
    for (k, (a, b)) in trace.lines().zip(sim_text.lines()).enumerate() {
        assert_eq!(a, b, "row {k}");
    }
    assert_eq!(trace, sim_text);
    let sim = smesc_sim::run(&s, smesc_sim::RunOptions { record: false })
        .unwrap()
        .summary;
    assert_stopped(&report, StopReason::End);
    let (r, d) = (&report.summary.run, &report.summary.details);
    assert_eq!(r.x_final, sim.x_final);
    assert_eq!(r.y_final.to_bits(), sim.y_final.to_bits());
    assert_eq!(d.endpoint, format!("modbus://127.0.0.1:{}/1", server.port));
    assert_eq!((d.faults_total, d.answered), (0, 501));
    // Left at x0 (on_stop = "initial"), which the server saw last.
    assert!(d.stop_delivered, "{:?}", d.stop_error);
    assert_eq!(last_written(&writes(&server)), [-1.5, -1.5]);
}

/// Reaches the optimum: the ch. 2.8 controller from x0 = (-1.5, -1.5), sampled over Modbus at
/// dt = 5e-3 (50 times the thesis' step, 1400 samples) for 7 s, ends with ||x - x*|| < 0.1
/// (the thesis' reach band; 0.025 measured) and y > -0.01 (-6.3e-4), at the very input
/// `smesc run` of the same scenario ends at.
#[test]
fn the_loop_reaches_the_optimum_over_modbus() {
    let dir = tempfile::tempdir().unwrap();
    let Some(server) = start(dir.path(), &[]) else {
        return;
    };
    let text = scenario(7.0, server.port, "", "", F64_INPUTS)
        .replace("dt = 1e-4", "dt = 5e-3")
        .replace("on_stop = \"initial\"", "on_stop = \"last\"");
    let report = run_loop(&text, &dir.path().join("run")).unwrap();
    let r = &report.summary.run;
    let err = r.error_final.unwrap();
    assert_eq!(r.stop_reason, StopReason::End);
    assert!(err < 0.1, "||x - x*|| = {err}");
    assert!(err < 0.03, "||x - x*|| = {err}");
    assert!(r.y_final > -0.01, "y = {}", r.y_final);
    let s = Scenario::from_toml(&text, "test.toml").unwrap();
    let sim = smesc_sim::run(&s, smesc_sim::RunOptions { record: false })
        .unwrap()
        .summary;
    assert_eq!(r.x_final, sim.x_final);
}

/// Bounds and the rate limit hold on every write the server logged: the controller's
/// lower/upper and max_rate (per second, so max_rate * dt per sample), with a first-order lag
/// of 1 ms on the readbacks (which the readback check waits out).
#[test]
fn bounds_and_rate_limits_hold_on_every_write_the_server_saw() {
    let dir = tempfile::tempdir().unwrap();
    let Some(server) = start(dir.path(), &["--lag", "0.001"]) else {
        return;
    };
    let controller = "lower = [-1.502, -1.52]\nupper = [-1.2, 1.0]\nmax_rate = [2.0, 5.0]";
    let plant = F64_INPUTS.replace(
        "type = \"f64\"\nsettle",
        "type = \"f64\"\ntolerance = 1e-6\nsettle",
    );
    let text = scenario(0.05, server.port, controller, "", &plant);
    let report = run_loop(&text, &dir.path().join("run")).unwrap();
    let d = &report.summary.details;
    assert_stopped(&report, StopReason::End);
    assert_eq!(d.faults_total, 0, "{:?}", d.faults);
    let w = writes(&server);
    let (lo, hi, rate) = ([-1.502, -1.52], [-1.2, 1.0], [2.0, 5.0]);
    let mut n = 0;
    for (i, name) in ["x1", "x2"].iter().enumerate() {
        let v: Vec<f64> = w
            .iter()
            .filter(|w| w.input.as_deref() == Some(name))
            .map(|w| w.value)
            .collect();
        // Every sample and the stop.
        assert_eq!(v.len(), 501 + 1, "{name}");
        for (k, x) in v.iter().enumerate() {
            assert!(lo[i] <= *x && *x <= hi[i], "{name} write {k}: {x}");
        }
        // The stop goes to x0 in one write (not ramped): the samples' writes only.
        for k in 1..v.len() - 1 {
            let step = (v[k] - v[k - 1]).abs();
            assert!(
                step <= rate[i] * 1e-4 * (1.0 + 1e-9),
                "{name} write {k}: step {step}"
            );
        }
        n += v.len();
    }
    assert_eq!(n, 2 * 502);
    // Both are active: x1 moves at its rate limit down to its lower bound, and sits there.
    let x1: Vec<f64> = w
        .iter()
        .filter(|w| w.input.as_deref() == Some("x1"))
        .map(|w| w.value)
        .collect();
    assert!((x1[2] - x1[1]).abs() > 1.9e-4, "{:?}", &x1[..4]);
    assert!(x1.iter().filter(|&&x| x == -1.502).count() > 10);
}

/// What a fault test expects: the fault kind, counted faults_in_a_row times, the trace's held
/// rows, the stop.
fn check_fault_stop(report: &LoopReport, out: &Path, kind: &str, message: &str, stop: [f64; 2]) {
    assert_faults_stop(report, kind, 3);
    let d = &report.summary.details;
    let log = std::fs::read_to_string(out.join("faults.csv")).unwrap();
    let lines: Vec<&str> = log.lines().skip(1).collect();
    assert_eq!(lines.len(), 3, "{log}\n{}", d.stop_detail);
    for l in &lines {
        assert!(l.contains(&format!(",{kind},")), "{l}");
        assert!(l.contains(message), "{l}");
    }
    // The failed samples' rows have no measurement; their inputs are held.
    let (_, rows) = trace(out);
    // (The end state's row, last, is unmeasured too: no final measurement after faults.)
    let failed: Vec<&Vec<f64>> = rows[..rows.len() - 1]
        .iter()
        .filter(|r| r[1].is_nan())
        .collect();
    assert_eq!(failed.len(), 3);
    assert_eq!(failed[0][4..6], failed[2][4..6]);
    assert_eq!(d.stop_inputs, stop.to_vec());
}

/// An exception answer (code 4, server device failure) to the reads of the input registers,
/// three times: each sample holds its input and counts a `device` fault naming the code and
/// the addresses; then the safe stop, which the server answers and logs.
#[test]
fn an_exception_answer_holds_the_input_and_three_stop_the_loop_safely() {
    let args = [
        "--fault",
        "exception",
        "--code",
        "4",
        "--after",
        "200",
        "--count",
        "3",
    ];
    let Some((_dir, server, report)) = fault_run(
        &args,
        F64_INPUTS,
        "device",
        "Modbus exception 4 (server device failure) reading ir:0, ir:4",
    ) else {
        return;
    };
    let d = &report.summary.details;
    assert!(d.stop_delivered, "{:?}", d.stop_error);
    let w = writes(&server);
    assert_eq!(last_written(&w), [-1.5, -1.5]);
    assert!(w.iter().all(|w| w.answered));
}

/// A readback that never agrees (x1's stays where it was): a `readback` fault per sample after
/// its settle time (20 ms), then the safe stop, whose write the server logs; its readback does
/// not agree either, and the summary says so (delivered, not acknowledged).
#[test]
fn a_readback_that_never_agrees_stops_the_loop_safely() {
    let plant = F64_INPUTS.replace("settle_time = 0.5", "settle_time = 0.02");
    let args = ["--fault", "stuck", "--after", "200"];
    let Some((_dir, server, report)) =
        fault_run(&args, &plant, "readback", "readback of x1 (ir:0)")
    else {
        return;
    };
    // Written (delivered), but not confirmed by its readback (not acknowledged).
    let d = &report.summary.details;
    assert!(d.stop_delivered && !d.stop_acknowledged);
    assert!(
        d.stop_error
            .as_deref()
            .unwrap_or("")
            .contains("readback of x1"),
        "{:?}",
        d.stop_error
    );
    assert_eq!(last_written(&writes(&server)), [-1.5, -1.5]);
}

/// A server that stops answering after 200 requests: each sample times out (0.3 s), the input
/// is held, three stop the loop; the stop's write reaches the server (logged, unanswered) and
/// the summary says it was not delivered. Bounded: well under 10 s.
#[test]
fn a_server_that_stops_answering_is_stopped_safely_after_three_timeouts() {
    let started = Instant::now();
    let args = ["--fault", "hang", "--after", "200"];
    let Some((_dir, server, report)) = fault_run(
        &args,
        F64_INPUTS,
        "timeout",
        "no Modbus answer from modbus://127.0.0.1",
    ) else {
        return;
    };
    let d = &report.summary.details;
    assert!(!d.stop_delivered);
    let w = writes(&server);
    let stop = w
        .iter()
        .rev()
        .find(|w| w.input.is_none() || !w.answered)
        .unwrap();
    assert!(!stop.answered);
    assert!(started.elapsed() < Duration::from_secs(10));
}

/// The server killed mid-run: the connection is lost, each sample after it is a
/// `disconnected` fault (reconnection refused), three stop the loop, and the summary says the
/// stop could not be delivered. The trace is complete up to the loss.
#[test]
fn a_killed_server_ends_in_a_stop_that_says_it_was_not_delivered() {
    let dir = tempfile::tempdir().unwrap();
    let Some(server) = start(dir.path(), &[]) else {
        return;
    };
    let text = scenario(5.0, server.port, "", "", F64_INPUTS);
    let server = Arc::new(Mutex::new(server));
    let killer = {
        let server = Arc::clone(&server);
        std::thread::spawn(move || {
            // Until 300 writes were logged (about 150 samples), at most 10 s.
            let end = Instant::now() + Duration::from_secs(10);
            while Instant::now() < end && writes(&server.lock().unwrap()).len() < 300 {
                std::thread::sleep(Duration::from_millis(10));
            }
            server.lock().unwrap().kill();
        })
    };
    let out = dir.path().join("run");
    let report = run_loop(&text, &out).unwrap();
    killer.join().unwrap();
    assert_faults_stop(&report, "disconnected", 3);
    let d = &report.summary.details;
    assert!(!d.stop_delivered);
    assert!(d.answered >= 140, "{}", d.answered);
    assert_eq!(d.samples, d.answered + 3);
    let log = std::fs::read_to_string(out.join("faults.csv")).unwrap();
    assert!(log.contains("modbus://127.0.0.1"), "{log}");
}

/// A setpoint at the end of its register's range: x1 an i16 of 1e-4 per count, the server
/// started at x1 = -3.2768 (count -32768). The controller's first step lowers x1 (its initial
/// sign is the wrong one, as at the thesis' x0), out of the type's range: a `device` fault
/// naming the input and the range, and nothing is written for it; with faults_in_a_row = 1
/// the loop stops at once, at the initial inputs, which the server sees written.
#[test]
fn a_value_out_of_its_types_range_is_a_fault_naming_the_input() {
    let dir = tempfile::tempdir().unwrap();
    let Some(server) = start(dir.path(), &["--x0", "-3.2768", "-1.5"]) else {
        return;
    };
    let plant = r#"
[[loop.plant.inputs]]
setpoint = "hr:12"
type = "i16"
scale = 1e-4

[[loop.plant.inputs]]
setpoint = "hr:4"
type = "f64"

[loop.plant.output]
address = "ir:16"
type = "f64"
"#;
    let out = dir.path().join("run");
    let text = scenario(1.0, server.port, "", "", plant)
        .replace("faults_in_a_row = 3", "faults_in_a_row = 1");
    let report = run_loop(&text, &out).unwrap();
    assert_faults_stop(&report, "device", 1);
    let d = &report.summary.details;
    let log = std::fs::read_to_string(out.join("faults.csv")).unwrap();
    let line = log.lines().nth(1).unwrap();
    assert!(line.contains(",device,"), "{line}");
    assert!(line.contains("input x1: -3277"), "{line}");
    assert!(line.contains("out of the range of type"), "{line}");
    assert!(line.contains("(-32768..=32767)"), "{line}");
    assert!(d.stop_delivered, "{:?}", d.stop_error);
    // Every x1 the server saw is a count in range; the last is the stop's, x1 = -3.2768.
    let w = writes(&server);
    let x1: Vec<f64> = w
        .iter()
        .filter(|w| w.input.as_deref() == Some("x1"))
        .map(|w| w.value)
        .collect();
    assert!(x1.iter().all(|&x| x >= -3.2768 - 1e-9), "{x1:?}");
    assert!((x1[x1.len() - 1] + 3.2768).abs() < 1e-9, "{x1:?}");
}

/// Addresses that cannot be what the scenario says are refused before the first sample, the
/// error naming the key: a coil read as f64, an input register as a setpoint, an address the
/// server does not have (exception 2), the 4xxxx notation.
#[test]
fn addresses_of_the_wrong_table_or_type_are_refused_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let Some(server) = start(dir.path(), &[]) else {
        return;
    };
    let refused = |from: &str, to: &str| {
        let text = scenario(0.01, server.port, "", "", &F64_INPUTS.replacen(from, to, 1));
        run_loop(&text, &dir.path().join("run"))
            .unwrap_err()
            .to_string()
    };
    let e = refused("address = \"ir:16\"", "address = \"coil:0\"");
    assert!(
        e.contains("loop.plant.output.address: coil:0 is a single bit"),
        "{e}"
    );
    let e = refused("setpoint = \"hr:0\"", "setpoint = \"ir:0\"");
    assert!(
        e.contains("loop.plant.inputs[1].setpoint: ir:0 cannot be written"),
        "{e}"
    );
    let e = refused("readback = \"ir:4\"", "readback = \"ir:30\"");
    assert!(
        e.contains("Modbus exception 2 (illegal data address) reading ir:30 (loop.plant.inputs[2].readback)"),
        "{e}"
    );
    let e = refused("setpoint = \"hr:0\"", "setpoint = \"40001\"");
    assert!(
        e.contains("loop.plant.inputs[1].setpoint: must be an address hr:N"),
        "{e}"
    );
    // No write reached the server.
    assert!(writes(&server).is_empty());
}

/// A server that is not there: the loop does not start, and says where it looked.
#[test]
fn an_unreachable_server_is_an_error_naming_it() {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let dir = tempfile::tempdir().unwrap();
    let e = run_loop(&scenario(0.01, port, "", "", F64_INPUTS), dir.path())
        .unwrap_err()
        .to_string();
    assert!(e.contains(&format!("modbus://127.0.0.1:{port}/1")), "{e}");
}

/// Samples per second in lockstep and at real-time pacing over Modbus (f64 registers, with
/// readbacks), and the largest readback latency, printed (`--nocapture`) for the docs; the
/// stdio plant's lockstep rate beside them. Asserts only that each run ends and agrees with
/// itself.
#[test]
fn throughput_and_readback_latency_are_measured() {
    let dir = tempfile::tempdir().unwrap();
    let Some(server) = start(dir.path(), &[]) else {
        return;
    };
    let lock = scenario(0.05, server.port, "", "", F64_INPUTS);
    let r1 = run_probed(&lock, &dir.path().join("lockstep"));
    let (lockstep, l1) = (r1.rate(false), r1.latency);
    let real = scenario(0.5, server.port, "", "pacing = \"realtime\"", F64_INPUTS)
        .replace("dt = 1e-4", "dt = 2e-3");
    let r2 = run_probed(&real, &dir.path().join("realtime"));
    let (realtime, l2) = (r2.rate(false), r2.latency);
    // The stdio plant, in lockstep, for comparison.
    let (_, stdio_rate) = run_stdio(&lock, "python3", &dir.path().join("stdio"));
    eprintln!(
        "modbus lockstep: {lockstep:.0} samples/s; realtime at 2 ms: {realtime:.0} samples/s \
         ({} late); stdio plant lockstep: {stdio_rate:.0} samples/s; readback latency max: \
         {:.3} ms (lockstep), {:.3} ms (realtime)",
        r2.report.summary.details.late,
        l1.as_secs_f64() * 1e3,
        l2.as_secs_f64() * 1e3
    );
    assert_eq!(r1.report.summary.details.faults_total, 0);
    assert!(lockstep > 0.0 && realtime > 0.0 && stdio_rate > 0.0);
}

/// The server's seeded noise: the same seed gives the same measurements, bit for bit, and they
/// differ from the noiseless map by about sigma (0.01) at most a few times over.
#[test]
fn the_servers_noise_is_seeded() {
    let dir = tempfile::tempdir().unwrap();
    let mut traces = Vec::new();
    for k in 0..2 {
        let sub = dir.path().join(format!("s{k}"));
        std::fs::create_dir_all(&sub).unwrap();
        let Some(server) = start(&sub, &["--noise", "0.01", "--seed", "7"]) else {
            return;
        };
        let text = scenario(0.002, server.port, "", "", F64_INPUTS)
            .replace("dt = 1e-4", "dt = 1e-4\nrecord_every = 1");
        run_loop(&text, &sub.join("run")).unwrap();
        traces.push(trace(&sub.join("run")).1);
    }
    let y = |t: &Vec<Vec<f64>>| t.iter().map(|r| r[1].to_bits()).collect::<Vec<u64>>();
    assert_eq!(y(&traces[0]), y(&traces[1]));
    // The first sample is at x0, where the map is -16.3125.
    let d = (traces[0][0][1] + 16.3125).abs();
    assert!(d > 0.0 && d < 0.05, "{d}");
}

/// Lockstep over 16-bit registers (i16, 1e-4 per count, readbacks ir:12 and ir:13): every
/// input the loop applies is `smesc run`'s rounded to the nearest count, so within half a count
/// (5e-5) of it, and y within the map's change over that (|grad y| <= 26 near x0: 1.3e-3).
/// 300 samples (0.03 s at dt = 1e-4).
#[test]
fn lockstep_over_i16_registers_follows_smesc_run_within_a_count() {
    let dir = tempfile::tempdir().unwrap();
    let Some(server) = start(dir.path(), &[]) else {
        return;
    };
    let plant = F64_INPUTS
        .replace("\"hr:0\"", "\"hr:12\"")
        .replace("\"ir:0\"", "\"ir:12\"")
        .replace("\"hr:4\"", "\"hr:13\"")
        .replace("\"ir:4\"", "\"ir:13\"")
        .replace(
            "type = \"f64\"\nsettle_time = 0.5",
            "type = \"i16\"\nscale = 1e-4\nsettle_time = 0.5",
        );
    assert_eq!(plant.matches("type = \"i16\"").count(), 2, "{plant}");
    let text = scenario(0.03, server.port, "", "", &plant)
        .replace("dt = 1e-4", "dt = 1e-4\nrecord_every = 1");
    let out = dir.path().join("run");
    let report = run_loop(&text, &out).unwrap();
    assert_eq!(report.summary.details.faults_total, 0);
    let (_, sim_rows) = parse_trace(&sim_trace(&text));
    let (_, rows) = trace(&out);
    assert_eq!(rows.len(), sim_rows.len());
    for (k, (a, b)) in rows.iter().zip(&sim_rows).enumerate().take(rows.len() - 1) {
        for i in 4..6 {
            assert!(
                (a[i] - b[i]).abs() <= 5e-5 + 1e-12,
                "row {k}: {} vs {}",
                a[i],
                b[i]
            );
        }
        assert!(
            (a[1] - b[1]).abs() <= 1.3e-3,
            "row {k}: y {} vs {}",
            a[1],
            b[1]
        );
    }
}
