//! The EPICS connector against real servers on 127.0.0.1: a caproto soft IOC over Channel
//! Access (`servers/epics_ca_server.py`) and a p4p server over PV Access
//! (`servers/epics_pva_server.py`), both serving the thesis' ch. 2.8 map, reached through the
//! connector's Python gateway. Every wait is bounded; loopback only.

mod common;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use common::*;
use smesc_loop::LoopReport;
use smesc_sim::StopReason;

/// The ch. 2.8 scenario (`scenarios/thesis-fig-2.8.toml`'s plant and controller) as a loop
/// over the EPICS device at `port`, `extra` lines added to `[loop]`, `plant` lines to
/// `[loop.plant]`, `input` lines to each input.
fn scenario(
    protocol: &str,
    port: u16,
    head: &str,
    extra: &str,
    plant: &str,
    input: &str,
) -> String {
    let python = python_path();
    let tables = ch28_tables("");
    format!(
        r#"name = "epics-ch28"
{head}
{tables}
[loop]
connect_timeout = 30.0
{extra}

[loop.plant]
kind = "epics"
protocol = "{protocol}"
port = {port}
python = {python:?}
{plant}

[[loop.plant.inputs]]
setpoint = "X1"
readback = "X1_RB"
{input}

[[loop.plant.inputs]]
setpoint = "X2"
readback = "X2_RB"
{input}

[loop.plant.output]
address = "Y"
"#
    )
}

fn python_path() -> String {
    python().map_or_else(String::new, |p| p.display().to_string())
}

/// The server of `protocol` started with `args`; `None` where there is no test Python.
fn server(protocol: &str, args: &[&str], dir: &Path) -> Option<Server> {
    let script = if protocol == "pva" {
        "epics_pva_server.py"
    } else {
        "epics_ca_server.py"
    };
    Server::launch(script, args, &dir.join(format!("{protocol}-server.log")))
}

/// Every put the server logged: (PV, value, time).
fn puts(log: &str) -> Vec<(String, f64, f64)> {
    log.lines()
        .filter_map(|l| {
            let mut w = l.split_whitespace();
            (w.next()? == "put").then_some(())?;
            Some((
                w.next()?.to_string(),
                w.next()?.parse().ok()?,
                w.next()?.parse().ok()?,
            ))
        })
        .collect()
}

/// The server of `protocol` started with `args` in a new folder, and the [`scenario`] over it
/// of `head`, `extra`, `plant` and `input` lines.
fn setup(
    protocol: &str,
    args: &[&str],
    head: &str,
    extra: &str,
    plant: &str,
    input: &str,
) -> Option<(tempfile::TempDir, Server, String)> {
    let dir = tempfile::tempdir().unwrap();
    let srv = server(protocol, args, dir.path())?;
    let text = scenario(protocol, srv.port, head, extra, plant, input);
    Some((dir, srv, text))
}

/// The head of a fault test's scenario: 20 s at dt = 1 ms, every sample recorded.
const FAULT_HEAD: &str = "t_end = 20.0\ndt = 1e-3\nrecord_every = 1";

/// The short fault budget of the fault tests: three faults in a row.
const FAST_FAULTS: &str = "faults_in_a_row = 3\nrecord_every = 1";

/// A fault test's run: the server of `protocol` started with `args`, [`FAULT_HEAD`] and
/// [`FAST_FAULTS`] with `plant` and `input` lines; the report and the wall clock of the run.
struct FaultRun {
    _dir: tempfile::TempDir,
    srv: Server,
    out: PathBuf,
    report: LoopReport,
    elapsed: Duration,
}

fn fault_run(protocol: &str, args: &[&str], plant: &str, input: &str) -> Option<FaultRun> {
    let (dir, srv, text) = setup(protocol, args, FAULT_HEAD, FAST_FAULTS, plant, input)?;
    let out = dir.path().join("out");
    let start = Instant::now();
    let report = run_loop(&text, &out).unwrap();
    Some(FaultRun {
        _dir: dir,
        srv,
        out,
        report,
        elapsed: start.elapsed(),
    })
}

/// Lockstep over the connector writes the trace `smesc run` writes for the same scenario, bit
/// for bit: every value is a double that crosses CA (DBR_DOUBLE) or PVA (an NTScalar double)
/// and the gateway's JSON unchanged, and the server computes the map with smesc's operations.
fn lockstep_is_smesc_run(protocol: &str) {
    let Some((dir, srv, text)) = setup(
        protocol,
        &[],
        "t_end = 0.3\ndt = 1e-3\nrecord_every = 1",
        "",
        "",
        "",
    ) else {
        return;
    };
    let out = dir.path().join("out");
    let start = Instant::now();
    let report = run_loop(&text, &out).unwrap();
    let wall = start.elapsed();
    let r = &report.summary.run;
    assert_eq!(r.stop_reason, StopReason::End);
    assert_eq!(r.steps, 300);
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    assert_eq!(trace, sim_trace(&text));
    let d = &report.summary.details;
    assert_eq!((d.answered, d.faults_total), (301, 0));
    assert!(d.stop_delivered, "{d:?}");
    eprintln!(
        "{protocol}: {} samples in lockstep in {:.3} s: {:.0} samples/s",
        d.samples,
        wall.as_secs_f64(),
        d.samples as f64 / wall.as_secs_f64()
    );
    // Two puts a sample, each logged with the value the controller sent.
    let p = puts(&srv.log_text());
    assert_eq!(p.len(), 2 * 301 + 2, "{}", srv.log_text());
}

#[test]
fn ca_lockstep_is_smesc_run_bit_for_bit() {
    lockstep_is_smesc_run("ca");
}

#[test]
fn pva_lockstep_is_smesc_run_bit_for_bit() {
    lockstep_is_smesc_run("pva");
}

/// The ch. 2.8 controller sampled at dt = 5e-3 s (1400 samples; `smesc run` of the same
/// scenario ends at ||x(7 s)|| = 0.025, y = -6.3e-4) reaches the optimum over Channel Access,
/// through readbacks that lag their setpoints (time constant 0.5 ms, agreeing within 1e-3):
/// ||x - x*|| < 0.1 (the thesis' reach band) and |y - y*| < 0.01 at the end.
#[test]
fn ca_loop_reaches_the_optimum_through_lagging_readbacks() {
    reaches_the_optimum("ca");
}

/// The same over PV Access, against the p4p server.
#[test]
fn pva_loop_reaches_the_optimum_through_lagging_readbacks() {
    reaches_the_optimum("pva");
}

fn reaches_the_optimum(protocol: &str) {
    let Some((dir, _srv, text)) = setup(
        protocol,
        &["--lag", "0.0005"],
        "t_end = 7.0\ndt = 5e-3\nrecord_every = 10",
        "record_every = 10",
        "poll = 0.0005",
        "tolerance = 1e-3\nsettle_time = 0.5",
    ) else {
        return;
    };
    let out = dir.path().join("out");
    let report = run_loop(&text, &out).unwrap();
    let r = &report.summary.run;
    assert_eq!(r.stop_reason, StopReason::End);
    let err = r.error_final.unwrap();
    assert!(err < 0.1, "||x - x*|| = {err}");
    assert!(r.y_final.abs() < 0.01, "y = {}", r.y_final);
    let d = &report.summary.details;
    assert_eq!(d.faults_total, 0, "{}", faults_csv(&out));
    assert!(d.stop_delivered);
}

/// Bounds and rate limits hold on every put the IOC saw: the controller's box [-1.6, 0.2]
/// narrowed by the IOC's control limits [-1.502, 0.1] (DRVL/DRVH of an ao record) to
/// [-1.502, 0.1], which the search reaches, and no setpoint moved by more than
/// max_rate * dt = 2.0 * 5e-3 between two puts.
#[test]
fn ca_bounds_and_rate_limits_hold_on_every_put() {
    let Some((dir, srv, text)) = setup(
        "ca",
        &["--lower", "-1.502", "--upper", "0.1"],
        "t_end = 1.5\ndt = 5e-3\nrecord_every = 10",
        "record_every = 10",
        "",
        "",
    ) else {
        return;
    };
    let text = text.replace(
        "initial_sign = -1.0",
        "initial_sign = -1.0\nlower = -1.6\nupper = 0.2\nmax_rate = 2.0",
    );
    let out = dir.path().join("out");
    let report = run_loop(&text, &out).unwrap();
    let d = &report.summary.details;
    assert_eq!(d.faults_total, 0, "{}", faults_csv(&out));
    let p = puts(&srv.log_text());
    assert!(p.len() > 600, "{} puts", p.len());
    let mut at_bound = 0;
    for pv in ["X1", "X2"] {
        let v: Vec<f64> = p.iter().filter(|q| q.0 == pv).map(|q| q.1).collect();
        let (lo, hi) = v
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        assert!(lo >= -1.502 && hi <= 0.1, "{pv} in [{lo}, {hi}]");
        let step = v
            .windows(2)
            .map(|w| (w[1] - w[0]).abs())
            .fold(0.0, f64::max);
        assert!(
            step <= 2.0 * 5e-3 * (1.0 + 1e-9),
            "{pv} moved {step} in one sample"
        );
        at_bound += v.iter().filter(|&&x| x == -1.502).count();
    }
    // The IOC's lower limit was reached: the bound that held is the IOC's, not the controller's.
    assert!(at_bound > 0);
}

/// A run of `text` in a thread, with the loop's result.
fn run_in_thread(
    text: String,
    out: PathBuf,
) -> std::thread::JoinHandle<Result<LoopReport, smesc_loop::LoopError>> {
    std::thread::spawn(move || run_loop(&text, &out))
}

/// The IOC killed mid-run: the channels do not reconnect, every sample times out and holds
/// the input, three in a row stop the run (`faults`); the stop cannot reach the IOC and the
/// summary says so.
#[test]
fn ca_ioc_killed_mid_run_ends_in_faults_and_an_undelivered_stop() {
    let Some((dir, mut srv, text)) = setup("ca", &[], FAULT_HEAD, FAST_FAULTS, "timeout = 0.2", "")
    else {
        return;
    };
    let out = dir.path().join("out");
    let run = run_in_thread(text, out.clone());
    let end = Instant::now() + Duration::from_secs(15);
    while puts(&srv.log_text()).len() < 200 && Instant::now() < end {
        std::thread::sleep(Duration::from_millis(20));
    }
    srv.kill();
    let report = run.join().unwrap().unwrap();
    assert_stopped(&report, StopReason::Faults);
    let d = &report.summary.details;
    // Mostly timeouts (the channels are gone); a put in flight when the IOC dies may instead
    // come back refused by the client (`device`).
    assert!(d.faults.values().sum::<u64>() >= 3, "{:?}", d.faults);
    assert!(
        d.faults.get("timeout").copied().unwrap_or(0) >= 2,
        "{:?}",
        d.faults
    );
    assert!(
        d.faults.keys().all(|k| k == "timeout" || k == "device"),
        "{:?}",
        d.faults
    );
    assert!(!d.stop_delivered, "{d:?}");
    let f = faults_csv(&out);
    assert!(f.contains("timeout") && f.contains("X1"), "{f}");
}

/// A put refused by the IOC (its putter raises: the put callback fails) is a `device` fault
/// naming the PV; the held samples stop the run, and the safe stop's puts, once the IOC takes
/// puts again, are in its log at the stop's input.
#[test]
fn ca_refused_put_is_a_device_fault_and_the_safe_stop_is_written() {
    let Some(run) = refused_puts("ca", "CA put of", "to X1 refused") else {
        return;
    };
    let FaultRun { srv, report, .. } = &run;
    let d = &report.summary.details;
    assert_eq!(d.answered, 10);
    let p = puts(&srv.log_text());
    assert_eq!((p[23].1, p[24].1), (d.stop_inputs[0], d.stop_inputs[1]));
    // The held input: the three refused samples ask for the last input that was applied.
    assert_eq!(p[20].1, p[21].1);
}

/// Readbacks that never agree: each sample is a `readback` fault after settle_time, the run
/// stops, and the safe stop's puts are in the IOC's log (its readback does not agree either,
/// which the summary says).
#[test]
fn ca_readback_that_never_agrees_is_a_readback_fault() {
    let Some(run) = fault_run("ca", &["--stuck"], "", "settle_time = 0.05") else {
        return;
    };
    let FaultRun {
        srv, out, report, ..
    } = &run;
    assert_faults_stop(report, "readback", 3);
    let d = &report.summary.details;
    assert_eq!(d.answered, 0);
    let f = faults_csv(out);
    assert!(f.contains("readback of x1 (X1_RB) is -1"), "{f}");
    let p = puts(&srv.log_text());
    // Three samples and the stop, two puts each, all at the initial input.
    assert_eq!(p.len(), 8, "{}", srv.log_text());
    assert_eq!((p[6].1, p[7].1), (d.stop_inputs[0], d.stop_inputs[1]));
    assert!(p.iter().all(|q| q.1 == -1.5));
}

/// A measurement PV of the wrong type (a string): refused before the first sample, naming the
/// key, the PV and its type; nothing is written.
#[test]
fn ca_string_pv_is_refused_before_any_put() {
    let Some((dir, srv, text)) = setup(
        "ca",
        &["--y-string"],
        "t_end = 1.0\ndt = 1e-3",
        FAST_FAULTS,
        "",
        "",
    ) else {
        return;
    };
    let e = run_loop(&text, &dir.path().join("out")).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("loop.plant.output.address") && msg.contains("PV Y is of type STRING"),
        "{msg}"
    );
    assert!(puts(&srv.log_text()).is_empty());
}

/// A PV that does not exist: refused before the first sample, naming the key and the PV.
#[test]
fn ca_missing_pv_is_refused_naming_it() {
    let Some((dir, _srv, text)) =
        setup("ca", &[], "t_end = 1.0\ndt = 1e-3", "", "timeout = 0.3", "")
    else {
        return;
    };
    let text = text.replace("readback = \"X2_RB\"", "readback = \"X2_READBACK\"");
    let e = run_loop(&text, &dir.path().join("out")).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("loop.plant.inputs[2].readback")
            && msg.contains("CA channel X2_READBACK did not connect within"),
        "{msg}"
    );
}

/// An IOC that stops answering (its puts never complete after the 20th): each sample times
/// out and holds; the stop's put is logged by the IOC but never completes, and the summary
/// says it was not delivered.
#[test]
fn ca_ioc_that_stops_answering_times_out() {
    let Some(run) = fault_run("ca", &["--hang-after", "20"], "timeout = 0.2", "") else {
        return;
    };
    let FaultRun {
        srv,
        report,
        elapsed,
        ..
    } = &run;
    assert!(*elapsed < Duration::from_secs(10));
    assert_faults_stop(report, "timeout", 3);
    let d = &report.summary.details;
    assert!(!d.stop_delivered);
    let p = puts(&srv.log_text());
    // Ten samples, three that hung on X1, the stop's X1.
    assert_eq!(p.len(), 24, "{}", srv.log_text());
    assert_eq!(p[23].1, d.stop_inputs[0]);
}

/// Over PV Access, the measurement retyped to a string mid-run: `device` faults of type, held
/// samples, the run stops, and the safe stop's puts are in the server's log.
#[test]
fn pva_measurement_retyped_mid_run_is_a_type_fault() {
    let Some(run) = fault_run("pva", &["--y-string-after", "20"], "timeout = 0.5", "") else {
        return;
    };
    let FaultRun {
        srv, out, report, ..
    } = &run;
    assert_faults_stop(report, "device", 3);
    let d = &report.summary.details;
    let f = faults_csv(out);
    assert!(f.contains("Y holds str"), "{f}");
    assert!(d.stop_delivered, "{d:?}");
    let p = puts(&srv.log_text());
    let n = p.len();
    assert_eq!(
        (p[n - 2].1, p[n - 1].1),
        (d.stop_inputs[0], d.stop_inputs[1])
    );
}

/// Over PV Access, a put refused by the server (its handler ends the put with an error) is a
/// `device` fault naming the PV.
#[test]
fn pva_refused_put_is_a_device_fault() {
    refused_puts("pva", "PVA put of", "X1 is locked");
}

/// Puts 21 to 23 refused by the server of `protocol`: three `device` faults, whose lines in
/// faults.csv hold `what` and `pv`, stop the run; the safe stop is delivered, and the server
/// logged 25 puts (ten samples, three refused, the stop's two).
fn refused_puts(protocol: &str, what: &str, pv: &str) -> Option<FaultRun> {
    let args = ["--refuse-after", "20", "--refuse-count", "3"];
    let run = fault_run(protocol, &args, "timeout = 0.5", "")?;
    assert_faults_stop(&run.report, "device", 3);
    let d = &run.report.summary.details;
    let f = faults_csv(&run.out);
    assert!(f.contains(what) && f.contains(pv), "{f}");
    assert!(d.stop_delivered, "{d:?}");
    assert_eq!(puts(&run.srv.log_text()).len(), 25);
    Some(run)
}

/// The gateway's interpreter without the protocol's package (the test venv's Python without
/// its site-packages, `-S`): an error at connect naming the package and the interpreter; an
/// interpreter that does not exist is named too.
#[cfg(unix)]
#[test]
fn a_python_without_the_package_is_named() {
    use std::os::unix::fs::PermissionsExt;
    let Some(venv) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let bare = dir.path().join("bare-python");
    std::fs::write(
        &bare,
        format!(
            "#!/bin/sh\nexec {:?} -S \"$@\"\n",
            venv.display().to_string()
        ),
    )
    .unwrap();
    std::fs::set_permissions(&bare, std::fs::Permissions::from_mode(0o755)).unwrap();
    for (protocol, package) in [("ca", "caproto"), ("pva", "p4p")] {
        let text = scenario(protocol, 5999, "t_end = 1.0\ndt = 1e-3", "", "", "").replace(
            &format!("python = {:?}", python_path()),
            &format!("python = {:?}", bare.display().to_string()),
        );
        let msg = run_loop(&text, &dir.path().join("out"))
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains(&format!(
                "needs the Python package {package} in loop.plant.python"
            )) && msg.contains("bare-python"),
            "{msg}"
        );
    }
    let text = scenario("ca", 5999, "t_end = 1.0\ndt = 1e-3", "", "", "").replace(
        &format!("python = {:?}", python_path()),
        "python = \"/nonexistent/python3\"",
    );
    let msg = run_loop(&text, &dir.path().join("out"))
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains(
            "cannot start the EPICS gateway with loop.plant.python = \"/nonexistent/python3\""
        ),
        "{msg}"
    );
}

/// The gateway process of the server at `port` (a child of this process, its command line
/// naming `--server 127.0.0.1:<port>`).
#[cfg(target_os = "linux")]
fn gateway_pid(port: u16) -> Option<u32> {
    let me = std::process::id().to_string();
    let server = format!("127.0.0.1:{port}");
    for entry in std::fs::read_dir("/proc").ok()?.flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(cmd) = std::fs::read(entry.path().join("cmdline")) else {
            continue;
        };
        let args: Vec<String> = cmd
            .split(|&b| b == 0)
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .collect();
        let stat = std::fs::read_to_string(entry.path().join("stat")).unwrap_or_default();
        let ppid = stat
            .rsplit(')')
            .next()
            .and_then(|r| r.split_whitespace().nth(1))
            .unwrap_or("");
        if ppid == me
            && args
                .iter()
                .any(|a| a.contains("The EPICS gateway of smesc"))
            && args.contains(&server)
        {
            return Some(pid);
        }
    }
    None
}

/// The gateway killed mid-run: the sample in flight is a `disconnected` fault, the next one
/// starts a new gateway after the backoff, and the run goes on to its end.
#[cfg(target_os = "linux")]
#[test]
fn ca_gateway_killed_mid_run_is_restarted() {
    let Some((dir, srv, text)) = setup(
        "ca",
        &[],
        FAULT_HEAD,
        "samples = 300\nrecord_every = 1",
        "",
        "",
    ) else {
        return;
    };
    let out = dir.path().join("out");
    let run = run_in_thread(text, out.clone());
    let end = Instant::now() + Duration::from_secs(60);
    while puts(&srv.log_text()).len() < 100 && Instant::now() < end {
        std::thread::sleep(Duration::from_millis(10));
    }
    let pid = gateway_pid(srv.port).expect("the gateway's process");
    let killed = std::process::Command::new("kill")
        .args(["-9", &pid.to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let report = run.join().unwrap().unwrap();
    assert_stopped(&report, StopReason::Samples);
    let d = &report.summary.details;
    assert!(
        d.faults.get("disconnected").copied().unwrap_or(0) >= 1,
        "{:?}",
        d.faults
    );
    assert!(d.faults_total < 10, "{:?}", d.faults);
    assert!(d.stop_delivered);
    assert!(
        faults_csv(&out).contains("the EPICS gateway"),
        "{}",
        faults_csv(&out)
    );
    // A new gateway wrote the samples after the fault.
    assert_eq!(gateway_pid(srv.port), None);
    assert!(puts(&srv.log_text()).len() > 2 * (300 - 10));
}

/// Samples per second over CA and PVA in lockstep and at real-time pacing (dt = 5 ms), beside
/// the stdio plant (`examples/plants/ch28_plant.py`) in lockstep, in one run, with the largest
/// readback latency. The numbers are printed; what is asserted is that every run completed,
/// every real-time sample was answered or counted as a fault, and the readback
/// latency stayed within the settle time.
#[test]
fn samples_per_second_and_readback_latency() {
    let dir = tempfile::tempdir().unwrap();
    for protocol in ["ca", "pva"] {
        let Some(srv) = server(protocol, &["--lag", "0.0005"], dir.path()) else {
            return;
        };
        let lockstep = scenario(
            protocol,
            srv.port,
            "t_end = 0.5\ndt = 5e-3\nrecord_every = 1",
            "",
            "poll = 0.0005",
            "tolerance = 1e-3\nsettle_time = 0.5",
        );
        let probed = run_probed(&lockstep, &dir.path().join("lockstep"));
        let (n, per_s, latency) = (
            probed.report.summary.details.samples,
            probed.rate(false),
            probed.latency,
        );
        assert_eq!(probed.report.summary.details.faults_total, 0);
        assert!(latency < Duration::from_millis(500));
        eprintln!(
            "{protocol} lockstep: {n} samples, {per_s:.0} samples/s, readback latency max {:.2} ms",
            latency.as_secs_f64() * 1e3
        );
        let realtime = lockstep.replace("[loop]\n", "[loop]\npacing = \"realtime\"\n");
        let probed = run_probed(&realtime, &dir.path().join("realtime"));
        let (n, per_s, latency) = (
            probed.report.summary.details.samples,
            probed.rate(false),
            probed.latency,
        );
        let d = &probed.report.summary.details;
        assert!(n > 0 && d.answered + d.faults_total == n, "{d:?}");
        eprintln!(
            "{protocol} real time at 200 Hz: {n} samples ({} late, {} skipped, {} faults), \
             {per_s:.0} samples/s, readback latency max {:.2} ms",
            d.late,
            d.skipped,
            d.faults_total,
            latency.as_secs_f64() * 1e3
        );
    }
    // The stdio plant of the same scenario, in lockstep.
    let text = scenario(
        "ca",
        1,
        "t_end = 0.5\ndt = 5e-3\nrecord_every = 1",
        "",
        "",
        "",
    );
    let (report, per_s) = run_stdio(&text, &python_path(), &dir.path().join("stdio"));
    let n = report.summary.details.samples;
    eprintln!("stdio plant lockstep: {n} samples, {per_s:.0} samples/s");
    assert_eq!(report.summary.details.faults_total, 0);
}
