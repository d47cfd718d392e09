//! What the page is told about a run's results: a stopped run keeps its summary and its trace
//! so far, the shipped scenarios are offered without a folder, a benchmark plant names its
//! quantities, and a run of NaN measurements says so.

mod common;

use std::time::Duration;

use common::*;
use serde_json::{json, Value};
use smesc_web::ServeOptions;
use tokio::io::AsyncReadExt;

#[tokio::test]
async fn a_stopped_run_keeps_its_summary_and_its_trace_so_far() {
    let pv = std::fs::read_to_string(scenarios_dir().join("bench-pv.toml")).unwrap();
    for toml in [ch2_8(), pv] {
        stop_and_keep(&toml).await;
    }
}

async fn stop_and_keep(toml: &str) {
    let addr = start(20_000_000, 1).await;
    let mut stream = send(
        addr,
        &request_bytes("POST", "/api/run", Some(&run_body(toml, &[], true))),
    )
    .await;
    let seen = read_until(&mut stream, "event: samples", Duration::from_secs(20)).await;
    let id = events(&seen[seen.find("\r\n\r\n").unwrap() + 4..].replace("\r\n", "\n"))
        .into_iter()
        .chain(events(&seen))
        .find(|(n, _)| n == "start")
        .map(|(_, d)| d["run"].as_u64().unwrap())
        .unwrap_or_else(|| panic!("no start event in {seen}"));
    tokio::time::sleep(Duration::from_millis(300)).await;
    let r = post(addr, &format!("/api/runs/{id}/stop"), json!({})).await;
    assert_eq!(r.status, 200, "{}", r.body);
    assert_eq!(r.json()["stopping"], true);
    let mut raw = seen.into_bytes();
    tokio::time::timeout(Duration::from_secs(10), stream.read_to_end(&mut raw))
        .await
        .expect("the stopped run's stream ends")
        .unwrap();
    let body = parse_reply(&raw).body;
    let ev = events(&body);
    let done = ev
        .iter()
        .find(|(n, _)| n == "done")
        .map(|(_, d)| &d["summary"])
        .unwrap_or_else(|| panic!("no done event: {body}"));
    assert_eq!(done["cancelled"], true);
    assert_eq!(done["stop_reason"], "cancelled");
    // Stopped before the residual's window: no residual, and no warning about it.
    assert_eq!(done["warnings"], json!([]), "{done}");
    let steps = done["steps"].as_u64().unwrap();
    assert!(steps > 0 && steps < 30_000, "{steps}");
    let (name, end) = ev.last().unwrap();
    assert_eq!(name, "end");
    assert_eq!(end["cancelled"], true);
    assert_eq!(end["timed_out"], Value::Null);
    let url = end["csv"][0]
        .as_str()
        .unwrap_or_else(|| panic!("no trace kept: {end}"));
    let csv = call(addr, "GET", url, None).await;
    assert_eq!(csv.status, 200);
    let rows = csv.body.lines().count() - 1;
    assert_eq!(rows as u64, done["trace_rows"].as_u64().unwrap());
    assert!(rows > 10, "{rows}");
    assert_eq!(runs_in_progress(addr).await, 0);
    // A run that is over cannot be stopped.
    let r = post(addr, &format!("/api/runs/{id}/stop"), json!({})).await;
    assert_eq!(r.status, 404, "{}", r.body);
}

#[tokio::test]
async fn without_a_folder_the_shipped_scenarios_are_offered() {
    let addr = start_with(ServeOptions {
        scenarios_dir: None,
        ..options(20_000_000, 1)
    })
    .await;
    let list = call(addr, "GET", "/api/scenarios", None).await.json();
    let files: Vec<&str> = list
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["file"].as_str().unwrap())
        .collect();
    for f in [
        "thesis-fig-2.8.toml",
        "thesis-fig-3.2.toml",
        "bench-pv.toml",
    ] {
        assert!(files.contains(&f), "{files:?}");
    }
    assert!(
        list.as_array()
            .unwrap()
            .iter()
            .all(|s| s["error"].is_null()),
        "{list}"
    );
    let text = call(addr, "GET", "/api/scenarios/thesis-fig-2.8.toml", None).await;
    assert_eq!(text.status, 200);
    assert!(text.body.contains("name = \"thesis-fig-2.8\""));
    let r = call(addr, "GET", "/api/scenarios/..%2FCargo.toml", None).await;
    assert_eq!(r.status, 404);
}

async fn quantities(addr: std::net::SocketAddr, file: &str) -> Value {
    let toml = std::fs::read_to_string(scenarios_dir().join(file)).unwrap();
    let r = post(addr, "/api/check", run_body(&toml, &[], false)).await;
    assert_eq!(r.status, 200, "{file}: {}", r.body);
    r.json()["quantities"].clone()
}

#[tokio::test]
async fn benchmark_plants_name_their_quantities_and_units() {
    let addr = start(20_000_000, 1).await;
    let q = |name: &str, unit: &str| json!({ "name": name, "unit": unit });
    let pv = quantities(addr, "bench-pv.toml").await;
    assert_eq!(pv["inputs"], json!([q("voltage", "V")]));
    assert_eq!(pv["output"], q("power", "W"));
    assert_eq!(pv["time"], q("t", "s"));
    let wind = quantities(addr, "bench-wind.toml").await;
    assert_eq!(
        wind["inputs"],
        json!([q("torque gain", "0.5 ρ π R^5/1000"), q("pitch", "10°")])
    );
    assert_eq!(wind["output"], q("shaft power", "W"));
    let abs = quantities(addr, "bench-abs.toml").await;
    assert_eq!(abs["inputs"], json!([q("slip set-point", "")]));
    let chemostat = quantities(addr, "bench-chemostat.toml").await;
    assert_eq!(chemostat["inputs"], json!([q("dilution rate", "1/h")]));
    assert_eq!(chemostat["time"], q("t", "h"));
    assert_eq!(chemostat["output"]["unit"], "g/l/h");
    let string = quantities(addr, "bench-pv-string-shading.toml").await;
    assert_eq!(string["inputs"][2], q("voltage of module 3", "V"));
    let map = quantities(addr, "thesis-fig-2.8.toml").await;
    assert_eq!(map["inputs"], json!([q("x1", ""), q("x2", "")]));
    assert_eq!(map["output"], q("y", ""));
}

#[tokio::test]
async fn a_run_of_nan_measurements_reports_it() {
    let addr = start(20_000_000, 1).await;
    let toml = ch2_8()
        .replace("map = \"rosenbrock\"", "objective = \"sqrt(x1) + x2\"")
        .replace("optimum = [0.0, 0.0]\n", "");
    let r = post(addr, "/api/run", run_body(&toml, &[], false)).await;
    assert_eq!(r.status, 200, "{}", r.body);
    let ev = events(&r.body);
    let s = &ev.iter().find(|(n, _)| n == "done").expect("done").1["summary"];
    assert_eq!(s["measurements_finite"], 0.0);
    assert_eq!(s["residual"]["y_ptp"], Value::Null);
    let warnings = s["warnings"].as_array().unwrap();
    assert!(
        warnings[0]
            .as_str()
            .unwrap()
            .contains("not finite at 200000 of 200000 steps"),
        "{warnings:?}"
    );
}
