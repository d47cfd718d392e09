//! The operator's console against the real server and the example plant on 127.0.0.1: a run
//! starts by the plant's name, its samples arrive over SSE, pause holds the plant's inputs,
//! resume moves on, stop to best leaves the plant at the best input, a killed plant shows the
//! fault and a safe stop, a second page is read-only until it takes control, and the server's
//! shutdown stops every live plant safely.

mod common;

use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::{call, ch2_8, options, post};
use serde_json::{json, Value};
use smesc_web::{PlantEntry, ServeOptions, Server};
use tokio::io::AsyncWriteExt;
use tokio::net::TcpStream;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn example_plant() -> String {
    format!(
        "python3 {}",
        repo().join("examples/plants/ch28_plant.py").display()
    )
}

fn console_options(plants: Vec<PlantEntry>, out: &Path) -> ServeOptions {
    ServeOptions {
        plants,
        plants_out: out.to_path_buf(),
        ..options(20_000_000, 2)
    }
}

async fn start_console(plants: Vec<PlantEntry>, out: &Path) -> SocketAddr {
    common::start_with(console_options(plants, out)).await
}

fn cmd_plant(name: &str) -> PlantEntry {
    PlantEntry::new(name, &format!("cmd:{}", example_plant())).unwrap()
}

/// The start request: ch. 2.8 with `sets`.
fn start_body(sets: &[&str]) -> Value {
    json!({ "toml": ch2_8(), "file": "ch2.8.toml", "sets": sets })
}

async fn status(addr: SocketAddr, plant: &str) -> Value {
    let r = call(addr, "GET", &format!("/api/plants/{plant}/run"), None).await;
    assert_eq!(r.status, 200, "{}", r.body);
    r.json()["status"].clone()
}

/// Polls the run's status until `f` holds, for at most 30 s.
async fn wait_status(
    addr: SocketAddr,
    plant: &str,
    what: &str,
    f: impl Fn(&Value) -> bool,
) -> Value {
    let start = Instant::now();
    loop {
        let st = status(addr, plant).await;
        if f(&st) {
            return st;
        }
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "timed out: {what}: {st}"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

async fn control(
    addr: SocketAddr,
    plant: &str,
    lease: &str,
    action: &str,
    to: Option<&str>,
) -> common::Reply {
    let mut body = json!({ "lease": lease, "action": action });
    if let Some(to) = to {
        body["to"] = json!(to);
    }
    post(addr, &format!("/api/plants/{plant}/control"), body).await
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// Opens the run's event stream and reads it for `within` or until `needle`; the events.
async fn read_events(
    addr: SocketAddr,
    plant: &str,
    needle: &str,
    within: Duration,
) -> Vec<(String, Value)> {
    let mut stream = TcpStream::connect(addr).await.unwrap();
    let req = format!(
        "GET /api/plants/{plant}/events HTTP/1.1\r\nhost: localhost\r\naccept: text/event-stream\r\n\r\n"
    );
    stream.write_all(req.as_bytes()).await.unwrap();
    let mut seen = Vec::new();
    let mut buf = [0u8; 16384];
    let deadline = tokio::time::Instant::now() + within;
    use tokio::io::AsyncReadExt;
    // Read past the needle to the end of its event (its data line may come in a later read).
    let whole = |seen: &[u8]| {
        let text = String::from_utf8_lossy(seen);
        text.find(needle)
            .is_some_and(|at| text[at..].contains("\n\n"))
    };
    while !whole(&seen) {
        match tokio::time::timeout_at(deadline, stream.read(&mut buf)).await {
            Ok(Ok(n)) if n > 0 => seen.extend_from_slice(&buf[..n]),
            _ => break,
        }
    }
    let text = String::from_utf8_lossy(&seen).to_string();
    let body = text.split_once("\r\n\r\n").map_or("", |(_, b)| b);
    // The chunk sizes are lines of their own between events: only `event:` and `data:` lines
    // are read.
    let mut out = Vec::new();
    let mut name = None;
    for line in body.lines() {
        if let Some(n) = line.strip_prefix("event:") {
            name = Some(n.trim().to_string());
        } else if let Some(d) = line.strip_prefix("data:") {
            if let (Some(n), Ok(v)) = (name.take(), serde_json::from_str(d.trim())) {
                out.push((n, v));
            }
        }
    }
    out
}

/// A TCP plant on 127.0.0.1 (the example's `--tcp 0`), its port read from its first line.
struct TcpPlant {
    child: Child,
    port: u16,
}

impl TcpPlant {
    fn start() -> Self {
        let mut child = Command::new("python3")
            .arg(repo().join("examples/plants/ch28_plant.py"))
            .args(["--tcp", "0"])
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        let port = line
            .trim()
            .parse()
            .unwrap_or_else(|_| panic!("port: {line:?}"));
        Self { child, port }
    }
}

impl Drop for TcpPlant {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The trace's x columns of the run in `dir`, by row (header skipped).
fn trace_inputs(dir: &str) -> Vec<(f64, Vec<f64>)> {
    let text = std::fs::read_to_string(Path::new(dir).join("trace.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let xs: Vec<usize> = (0..header.len())
        .filter(|&i| header[i].starts_with('x'))
        .collect();
    lines
        .filter(|l| l.ends_with('\n') || !l.is_empty())
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f.len() == header.len()).then(|| {
                (
                    f[0].parse().unwrap(),
                    xs.iter().map(|&i| f[i].parse().unwrap()).collect(),
                )
            })
        })
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_live_run_streams_pauses_resumes_and_stops_to_best() {
    let out = tempdir("stream");
    let addr = start_console(vec![cmd_plant("ch28")], &out).await;
    let list = call(addr, "GET", "/api/plants", None).await.json();
    assert_eq!(list[0]["name"], "ch28");
    assert!(list[0]["run"].is_null());

    let r = post(
        addr,
        "/api/plants/ch28/start",
        start_body(&["loop.t_end=10000"]),
    )
    .await;
    assert_eq!(r.status, 200, "{}", r.body);
    let started = r.json();
    let lease = started["lease"].as_str().unwrap().to_string();
    assert_eq!(started["hello"]["inputs"], json!(["x1", "x2"]));
    assert_eq!(started["hello"]["values"], json!([-1.5, -1.5]));
    assert_eq!(started["hello"]["name"], "ch2.8 map");
    let dir = started["dir"].as_str().unwrap().to_string();

    // Samples arrive over SSE, and the inputs move.
    let events = read_events(addr, "ch28", "\"status\"", Duration::from_secs(1)).await;
    let events2 = read_events(addr, "ch28", "event: zzz", Duration::from_millis(400)).await;
    assert_eq!(events[0].0, "run");
    let samples: usize = events2
        .iter()
        .filter(|(n, _)| n == "samples")
        .map(|(_, v)| v["t"].as_array().unwrap().len())
        .sum();
    assert!(samples > 10, "{samples} samples in 400 ms: {events2:?}");
    let statuses = events2.iter().filter(|(n, _)| n == "status").count();
    assert!(statuses >= 4, "{statuses} status events in 400 ms");

    // Pause: the plant's inputs stay exactly where they were.
    let st = wait_status(addr, "ch28", "500 samples", |s| {
        s["samples"].as_u64() > Some(500)
    })
    .await;
    assert_eq!(st["mode"], "running");
    let r = control(addr, "ch28", &lease, "pause", None).await;
    assert_eq!(r.status, 200, "{}", r.body);
    let p0 = wait_status(addr, "ch28", "paused", |s| {
        s["paused_samples"].as_u64() > Some(10)
    })
    .await;
    assert_eq!(p0["mode"], "paused");
    assert_eq!(p0["paused"], true);
    // 300 paused samples after p0: a poll that comes right after p0's (the loop may have
    // taken no sample in between) would prove nothing.
    let p0_paused = p0["paused_samples"].as_u64().unwrap();
    let p1 = wait_status(addr, "ch28", "300 more paused samples", |s| {
        s["paused_samples"].as_u64() > Some(p0_paused + 300)
    })
    .await;
    assert!(p1["samples"].as_u64() > p0["samples"].as_u64());
    assert_eq!(p0["x"], p1["x"], "the inputs moved while paused");
    // Every sample the plant was sent while paused, in the trace: the same inputs.
    let held = floats(&p1["x"]);
    let rows = trace_inputs(&dir);
    let at_held = rows.iter().filter(|(_, x)| *x == held).count();
    assert!(at_held >= 300, "{at_held} trace rows at the held input");

    // Resume: the inputs move on.
    let r = control(addr, "ch28", &lease, "resume", None).await;
    assert_eq!(r.status, 200, "{}", r.body);
    // The status's mode is the command, shown at once; the samples still in flight may be
    // paused ones. Count the samples the controller stepped: 300 after the resume.
    let stepped =
        |s: &Value| s["samples"].as_u64().unwrap() - s["paused_samples"].as_u64().unwrap();
    let n = stepped(&p1);
    let r1 = wait_status(addr, "ch28", "moving again", |s| {
        stepped(s) > n + 300 && s["mode"] == "running"
    })
    .await;
    assert_ne!(r1["x"], p1["x"], "{r1}");

    // Stop to best: the plant is left at the best input measured.
    let r = control(addr, "ch28", &lease, "stop", Some("best")).await;
    assert_eq!(r.status, 200, "{}", r.body);
    let end = wait_status(addr, "ch28", "stopped", |s| s["stopped"] == true).await;
    assert_eq!(end["stop_reason"], "cancelled");
    assert_eq!(end["stop_status"], "acknowledged");
    assert_eq!(end["stop_inputs"], end["best_x"]);
    let view = call(addr, "GET", "/api/plants/ch28/run", None).await.json();
    let summary = &view["outcome"]["summary"];
    assert_eq!(summary["stop_reason"], "cancelled");
    assert_eq!(summary["loop"]["on_stop"], "best");
    assert_eq!(summary["loop"]["stop_inputs"], summary["loop"]["best_x"]);
    assert!(summary["loop"]["paused_samples"].as_u64() > Some(300));
    // A page opened after the stop sees the whole run and how it ended.
    let events = read_events(addr, "ch28", "event: end", Duration::from_secs(5)).await;
    let names: Vec<&str> = events.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names.first(), Some(&"run"));
    assert_eq!(names.last(), Some(&"end"), "{names:?}");
    let history = &events[1].1;
    assert!(history["t"].as_array().unwrap().len() > 500);
    assert!(history["held"].as_array().unwrap().iter().any(|v| v == 1));
    // Control of a stopped run is refused.
    assert_eq!(
        control(addr, "ch28", &lease, "pause", None).await.status,
        409
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_second_page_is_read_only_until_it_takes_control() {
    let out = tempdir("lease");
    let addr = start_console(vec![cmd_plant("p")], &out).await;
    let started = post(
        addr,
        "/api/plants/p/start",
        start_body(&["loop.t_end=10000"]),
    )
    .await;
    assert_eq!(started.status, 200, "{}", started.body);
    let first = started.json()["lease"].as_str().unwrap().to_string();
    // A second start of the same plant is refused while it runs.
    let again = post(addr, "/api/plants/p/start", start_body(&[])).await;
    assert_eq!(again.status, 409, "{}", again.body);
    // The second page watches, but cannot control without the lease.
    let st = status(addr, "p").await;
    assert_eq!(st["lease_epoch"], 1);
    let r = control(addr, "p", "not-the-lease", "pause", None).await;
    assert_eq!(r.status, 403, "{}", r.body);
    assert_eq!(r.json()["key"], "lease");
    assert_eq!(status(addr, "p").await["paused_samples"], 0);
    // It takes control: its lease works, the first page's no longer does.
    let taken = post(addr, "/api/plants/p/lease", json!({})).await.json();
    let second = taken["lease"].as_str().unwrap().to_string();
    assert_ne!(second, first);
    assert_eq!(taken["lease_epoch"], 2);
    assert_eq!(control(addr, "p", &first, "pause", None).await.status, 403);
    assert_eq!(control(addr, "p", &second, "pause", None).await.status, 200);
    wait_status(addr, "p", "paused", |s| s["paused"] == true).await;
    let r = control(addr, "p", &second, "stop", Some("initial")).await;
    assert_eq!(r.status, 200);
    let end = wait_status(addr, "p", "stopped", |s| s["stopped"] == true).await;
    assert_eq!(end["stop_inputs"], json!([-1.5, -1.5]));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_killed_plant_shows_the_fault_and_a_safe_stop() {
    let out = tempdir("killed");
    let mut plant = TcpPlant::start();
    let entry = PlantEntry::new("tcp1", &format!("tcp:127.0.0.1:{}", plant.port)).unwrap();
    let addr = start_console(vec![entry], &out).await;
    let r = post(
        addr,
        "/api/plants/tcp1/start",
        start_body(&["loop.t_end=10000"]),
    )
    .await;
    assert_eq!(r.status, 200, "{}", r.body);
    wait_status(addr, "tcp1", "samples", |s| {
        s["samples"].as_u64() > Some(200)
    })
    .await;
    plant.child.kill().unwrap();
    let end = wait_status(addr, "tcp1", "stopped", |s| s["stopped"] == true).await;
    assert_eq!(end["stop_reason"], "plant-lost", "{end}");
    assert_eq!(end["stop_status"], "not-sent", "{end}");
    assert!(
        end["stop_detail"]
            .as_str()
            .unwrap()
            .contains("disconnected"),
        "{end}"
    );
    assert!(
        end["last_fault"]
            .as_str()
            .unwrap()
            .starts_with("disconnected"),
        "{end}"
    );
    assert!(end["stop_inputs"].as_array().is_some());
    let view = call(addr, "GET", "/api/plants/tcp1/run", None).await.json();
    assert_eq!(view["outcome"]["summary"]["stop_reason"], "plant-lost");
    assert_eq!(
        view["outcome"]["summary"]["loop"]["faults"]["disconnected"],
        1
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_server_shutdown_stops_every_live_plant_safely() {
    let out = tempdir("shutdown");
    let server = Server::bind(console_options(vec![cmd_plant("a"), cmd_plant("b")], &out))
        .await
        .unwrap();
    let addr = server.local_addr();
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    let served = tokio::spawn(server.run_until(async {
        let _ = rx.await;
    }));
    let mut dirs = Vec::new();
    for p in ["a", "b"] {
        let r = post(
            addr,
            &format!("/api/plants/{p}/start"),
            start_body(&["loop.t_end=10000"]),
        )
        .await;
        assert_eq!(r.status, 200, "{}", r.body);
        dirs.push(r.json()["dir"].as_str().unwrap().to_string());
        wait_status(addr, p, "samples", |s| s["samples"].as_u64() > Some(100)).await;
    }
    let _ = tx.send(());
    let stopped = tokio::time::timeout(Duration::from_secs(20), served)
        .await
        .expect("the shutdown within 20 s")
        .unwrap()
        .unwrap();
    assert_eq!(stopped, 2);
    for dir in dirs {
        let text = std::fs::read_to_string(Path::new(&dir).join("summary.json")).unwrap();
        let s: Value = serde_json::from_str(&text).unwrap();
        assert_eq!(s["stop_reason"], "interrupted", "{dir}");
        assert_eq!(s["loop"]["stop_status"], "acknowledged", "{dir}");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn requests_name_plants_only_and_may_only_tighten_the_limits() {
    let out = tempdir("refuse");
    // Without plants the console is empty.
    let plain = common::start(20_000_000, 2).await;
    assert_eq!(
        call(plain, "GET", "/api/plants", None).await.json(),
        json!([])
    );
    let addr = start_console(vec![cmd_plant("p")], &out).await;
    let r = post(addr, "/api/plants/nope/start", start_body(&[])).await;
    assert_eq!(r.status, 404, "{}", r.body);
    for key in [
        "loop.plant_cmd=\"sh -c true\"",
        "loop.connect=\"127.0.0.1:1\"",
        "loop.out=\"/tmp\"",
        "loop.plant_log=\"../x\"",
    ] {
        let r = post(addr, "/api/plants/p/start", start_body(&[key])).await;
        assert_eq!(r.status, 422, "{key}: {}", r.body);
        let k = key.split('=').next().unwrap();
        assert_eq!(r.json()["key"], k, "{}", r.body);
    }
    let toml = ch2_8().replace("[controller]", "[loop]\nplant_cmd = \"sh\"\n\n[controller]");
    let r = post(addr, "/api/plants/p/start", json!({ "toml": toml })).await;
    assert_eq!(r.status, 422, "{}", r.body);
    // Nor may it name a device of its own: a connector table, in the text or in a set.
    let device = ch2_8().replace(
        "[controller]",
        "[loop.plant]\nkind = \"modbus\"\nendpoint = \"127.0.0.1:1\"\n\n[controller]",
    );
    let r = post(addr, "/api/plants/p/start", json!({ "toml": device })).await;
    assert_eq!(r.status, 422, "{}", r.body);
    assert_eq!(r.json()["key"], "loop.plant", "{}", r.body);
    let r = post(
        addr,
        "/api/plants/p/start",
        start_body(&["loop.plant.endpoint=\"127.0.0.1:1\""]),
    )
    .await;
    assert_eq!(r.status, 422, "{}", r.body);
    assert_eq!(r.json()["key"], "loop.plant", "{}", r.body);
    // Bounds: tightening is taken, loosening refused with the allowed range.
    let with_box = ch2_8().replace(
        "[controller]",
        "[controller]\nlower = -2.0\nupper = 2.0\nmax_rate = 5.0",
    );
    let r = post(
        addr,
        "/api/plants/p/start",
        json!({ "toml": with_box, "upper": [3.0, null] }),
    )
    .await;
    assert_eq!(r.status, 422, "{}", r.body);
    let e = r.json();
    assert_eq!(e["key"], "controller.upper");
    assert!(
        e["error"]
            .as_str()
            .unwrap()
            .contains("must be at or below 2"),
        "{e}"
    );
    let r = post(
        addr,
        "/api/plants/p/start",
        json!({ "toml": with_box, "max_rate": [9.0, 1.0] }),
    )
    .await;
    assert_eq!(r.status, 422, "{}", r.body);
    let r = post(
        addr,
        "/api/plants/p/start",
        json!({ "toml": with_box, "lower": [-1.6, -1.6], "max_rate": [1.0, 1.0], "sets": ["loop.samples=50"], "on_stop": "initial" }),
    )
    .await;
    assert_eq!(r.status, 200, "{}", r.body);
    let end = wait_status(addr, "p", "stopped", |s| s["stopped"] == true).await;
    assert_eq!(end["stop_reason"], "samples");
    let view = call(addr, "GET", "/api/plants/p/run", None).await.json();
    let b = &view["outcome"]["summary"]["loop"]["bounds"];
    assert_eq!(b["lower"], json!([-1.6, -1.6]));
    assert_eq!(b["max_rate"], json!([1.0, 1.0]));
    assert_eq!(view["outcome"]["summary"]["loop"]["on_stop"], "initial");
}

fn tempdir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("console-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn plant_flags_and_files_are_checked() {
    assert_eq!(
        PlantEntry::parse("rig=tcp:127.0.0.1:7878").unwrap(),
        PlantEntry {
            name: "rig".into(),
            address: "tcp:127.0.0.1:7878".into()
        }
    );
    assert!(PlantEntry::parse("rig=cmd:python3 'plant.py'").is_ok());
    for bad in [
        "rig",
        "r ig=tcp:h:1",
        "rig=tcp:host",
        "rig=udp:h:1",
        "rig=cmd:",
        "rig=cmd:python3 'x",
    ] {
        assert!(PlantEntry::parse(bad).is_err(), "{bad}");
    }
    let e = PlantEntry::parse("rig=udp:h:1").unwrap_err();
    assert!(e.contains("neither tcp:HOST:PORT nor cmd:COMMAND"), "{e}");
    let d = tempdir("file");
    let f = d.join("plants.toml");
    std::fs::write(
        &f,
        "[plants]\nrig = \"tcp:127.0.0.1:7878\"\nsim = \"cmd:python3 plant.py\"\n",
    )
    .unwrap();
    let plants = smesc_web::read_plants_file(&f).unwrap();
    assert_eq!(plants.len(), 2);
    std::fs::write(&f, "[plants]\nrig = 3\n").unwrap();
    let e = smesc_web::read_plants_file(&f).unwrap_err();
    assert!(e.contains("key `plants.rig`"), "{e}");
    std::fs::write(&f, "[plant]\nrig = \"tcp:h:1\"\n").unwrap();
    let e = smesc_web::read_plants_file(&f).unwrap_err();
    assert!(e.contains("key `plant`: unknown key"), "{e}");
}
