//! The console's runs in the server's archive, against the example plant on 127.0.0.1: a run
//! is a loop run folder of the archive, listed by the History as running while it goes and
//! complete with its stop reason once stopped, its trace served; a run stopped by the
//! operator resumes from the History on its plant, at its checkpoint's step, writing on in the
//! same folder.

mod common;

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use common::{call, ch2_8, options, post};
use serde_json::{json, Value};
use smesc_web::{PlantEntry, ServeOptions};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn cmd_plant(name: &str) -> PlantEntry {
    let cmd = format!(
        "cmd:python3 {}",
        repo().join("examples/plants/ch28_plant.py").display()
    );
    PlantEntry::new(name, &cmd).unwrap()
}

fn tempdir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("console-history-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

async fn status(addr: SocketAddr, plant: &str) -> Value {
    let r = call(addr, "GET", &format!("/api/plants/{plant}/run"), None).await;
    assert_eq!(r.status, 200, "{}", r.body);
    r.json()["status"].clone()
}

/// Polls `f` until it gives a value, for at most 30 s.
async fn wait_for<F, Fut>(what: &str, f: F) -> Value
where
    F: Fn() -> Fut,
    Fut: std::future::Future<Output = (bool, Value)>,
{
    let start = Instant::now();
    loop {
        let (ok, v) = f().await;
        if ok {
            return v;
        }
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "timed out: {what}: {v}"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// The History's entry of run `id`, from the listing.
async fn listed(addr: SocketAddr, id: &str) -> Value {
    let r = call(addr, "GET", "/api/history", None).await;
    assert_eq!(r.status, 200, "{}", r.body);
    r.json()["entries"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["id"] == id)
        .cloned()
        .unwrap_or(Value::Null)
}

async fn stop(addr: SocketAddr, plant: &str, lease: &str) {
    let body = json!({ "lease": lease, "action": "stop", "to": "last" });
    let r = post(addr, &format!("/api/plants/{plant}/control"), body).await;
    assert_eq!(r.status, 200, "{}", r.body);
}

async fn trace_text(addr: SocketAddr, id: &str) -> String {
    let r = call(addr, "GET", &format!("/api/history/{id}/trace.csv"), None).await;
    assert_eq!(r.status, 200, "{}", r.body);
    assert!(r.headers.to_ascii_lowercase().contains("text/csv"));
    r.body
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_console_run_is_in_the_history_and_resumes_from_it() {
    let root = tempdir("archive");
    let plain = tempdir("plain");
    let addr = common::start_with(ServeOptions {
        plants: vec![cmd_plant("ch28"), cmd_plant("other")],
        plants_out: plain.clone(),
        archive_dir: Some(root.clone()),
        ..options(20_000_000, 2)
    })
    .await;

    let r = post(
        addr,
        "/api/plants/ch28/start",
        json!({ "toml": ch2_8(), "file": "ch2.8.toml", "sets": ["loop.t_end=10000"] }),
    )
    .await;
    assert_eq!(r.status, 200, "{}", r.body);
    let started = r.json();
    let lease = started["lease"].as_str().unwrap().to_string();
    let id = started["archive_id"].as_str().unwrap().to_string();
    assert_eq!(Path::new(started["dir"].as_str().unwrap()), root.join(&id));
    assert!(started["resumed_at"].is_null());

    // Listed while it runs: a loop run, running.
    let running = wait_for("listed as a running loop run", || async {
        let e = listed(addr, &id).await;
        (e["kind"] == "loop" && e["status"] == "running", e)
    })
    .await;
    assert_eq!(running["scenario"], "thesis-fig-2.8");
    assert_eq!(running["method"], "monitoring");

    wait_for("300 samples", || async {
        let st = status(addr, "ch28").await;
        (st["samples"].as_u64() > Some(300), st)
    })
    .await;
    // A run cannot be resumed while it runs, nor on a plant that has a live run.
    let r = post(addr, "/api/plants/other/resume", json!({ "run": id })).await;
    assert_eq!(r.status, 409, "{}", r.body);
    let r = post(addr, "/api/plants/ch28/resume", json!({ "run": id })).await;
    assert_eq!(r.status, 409, "{}", r.body);

    stop(addr, "ch28", &lease).await;
    let first = wait_for("listed as complete", || async {
        let e = listed(addr, &id).await;
        (e["status"] == "complete", e)
    })
    .await;
    assert_eq!(first["kind"], "loop");
    assert_eq!(first["stop_reason"], "cancelled");
    assert_eq!(first["plant"], "ch2.8 map");
    // and the console's plant it ran on, by its name on this server.
    assert_eq!(first["console_plant"], "ch28", "{first}");
    assert!(first["checkpoint"].is_string(), "{first}");
    let steps1 = first["steps"].as_u64().unwrap();
    let samples1 = first["samples"].as_u64().unwrap();
    assert!(samples1 > 300, "{first}");
    let trace1 = trace_text(addr, &id).await;
    let rows1 = trace1.lines().count() - 1;
    assert!(trace1.starts_with("t,"), "{}", &trace1[..40]);
    assert!(rows1 > 10, "{rows1} rows");
    // The plot's data: the trace as the History opens it.
    assert_eq!(
        call(
            addr,
            "GET",
            &format!("/api/history/{id}/summary.json"),
            None
        )
        .await
        .json()["loop"]["samples"],
        samples1
    );
    // Nothing went to the console's own folder.
    assert_eq!(std::fs::read_dir(&plain).unwrap().count(), 0);
    let checkpoint: Value = serde_json::from_str(
        &std::fs::read_to_string(root.join(&id).join("checkpoint.json")).unwrap(),
    )
    .unwrap();
    let at = checkpoint["next_step"].as_u64().unwrap();
    assert!(at > 300, "{checkpoint}");

    // Bad requests: an unknown run, a run of another plant, a request with other keys.
    let r = post(addr, "/api/plants/ch28/resume", json!({ "run": "nope" })).await;
    assert_eq!(r.status, 404, "{}", r.body);
    assert_eq!(r.json()["key"], "run");
    let r = post(addr, "/api/plants/other/resume", json!({ "run": id })).await;
    assert_eq!(r.status, 409, "{}", r.body);
    assert!(r.body.contains("ran on plant ch28"), "{}", r.body);
    let r = post(
        addr,
        "/api/plants/ch28/resume",
        json!({ "run": id, "toml": "x" }),
    )
    .await;
    assert_eq!(r.status, 422, "{}", r.body);

    // Resumed from the History: the same folder, at the checkpoint's step, with a new lease.
    let r = post(addr, "/api/plants/ch28/resume", json!({ "run": id })).await;
    assert_eq!(r.status, 200, "{}", r.body);
    let resumed = r.json();
    assert_eq!(resumed["archive_id"], id);
    assert_eq!(resumed["resumed_at"], at);
    assert_ne!(resumed["lease"], lease.as_str());
    let lease2 = resumed["lease"].as_str().unwrap().to_string();
    // The first lease does not control the resumed run.
    let r = post(
        addr,
        "/api/plants/ch28/control",
        json!({ "lease": lease, "action": "pause" }),
    )
    .await;
    assert_eq!(r.status, 403, "{}", r.body);
    let again = listed(addr, &id).await;
    assert_eq!(again["status"], "running", "{again}");
    wait_for("300 more samples", || async {
        let st = status(addr, "ch28").await;
        (st["samples"].as_u64() > Some(300), st)
    })
    .await;
    stop(addr, "ch28", &lease2).await;
    let second = wait_for("complete again", || async {
        let e = listed(addr, &id).await;
        (
            e["status"] == "complete" && e["steps"].as_u64() > Some(steps1),
            e,
        )
    })
    .await;
    assert_eq!(second["stop_reason"], "cancelled");
    assert!(second["samples"].as_u64() > Some(samples1), "{second}");
    let summary = call(
        addr,
        "GET",
        &format!("/api/history/{id}/summary.json"),
        None,
    )
    .await
    .json();
    assert_eq!(summary["loop"]["resumed_at_step"], at);
    assert_eq!(summary["loop"]["sessions"], 2);
    // The trace keeps the rows written before the checkpoint's step (the stop's own row, at
    // that step, is moved aside), then goes on.
    let trace2 = trace_text(addr, &id).await;
    assert!(trace2.lines().count() - 1 > rows1);
    let dt = 1e-4;
    let before: Vec<&str> = trace1
        .lines()
        .take_while(|l| {
            l.starts_with('t')
                || l.split(',').next().unwrap().parse::<f64>().unwrap() < (at as f64 - 0.5) * dt
        })
        .collect();
    assert!(
        before.len() >= rows1,
        "{} of {rows1} rows before step {at}",
        before.len() - 1
    );
    let kept = before
        .iter()
        .zip(trace2.lines())
        .take_while(|(a, b)| *a == b)
        .count();
    assert_eq!(kept, before.len(), "row {kept} changed");
    let next: f64 = trace2
        .lines()
        .nth(kept)
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        (next - at as f64 * dt).abs() < dt / 2.0,
        "the resumed run starts at t = {next}"
    );
    assert_eq!(std::fs::read_dir(&plain).unwrap().count(), 0);
}
