//! The HTTP API without a browser: errors name the key as the command line does, the caps hold,
//! a run streams and its trace downloads, and a run whose client went away is cancelled.

mod common;

use std::time::{Duration, Instant};

use common::*;
use serde_json::{json, Value};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

#[tokio::test]
async fn a_bad_scenario_gives_the_command_line_message_and_its_key() {
    let addr = start(20_000_000, 2).await;
    let bad = ch2_8().replace("mu = 0.1", "mu = -0.1");
    let cli_message = smesc_sim::Scenario::from_toml(&bad, "ch2.8.toml")
        .unwrap_err()
        .to_string();
    for path in ["/api/check", "/api/run"] {
        let r = call(addr, "POST", path, Some(run_body(&bad, &[], false))).await;
        assert_eq!(r.status, 422, "{path}: {}", r.body);
        let v = r.json();
        assert_eq!(v["error"], cli_message.as_str(), "{path}");
        assert_eq!(v["key"], "controller.mu", "{path}");
        assert!(cli_message.contains("key `controller.mu`"), "{cli_message}");
    }

    // A key the file format does not know: the TOML reader's message, with the line.
    let typo = ch2_8().replace("t_end = 20.0", "t_edn = 20.0");
    let r = post(addr, "/api/check", run_body(&typo, &[], false)).await;
    assert_eq!(r.status, 422);
    let v = r.json();
    assert_eq!(
        v["error"],
        smesc_sim::Scenario::from_toml(&typo, "ch2.8.toml")
            .unwrap_err()
            .to_string()
            .as_str()
    );

    let r = post(addr, "/api/check", run_body(&ch2_8(), &["simplex"], false)).await;
    assert_eq!(r.status, 422);
    assert_eq!(r.json()["key"], "methods");

    let r = post(addr, "/api/check", run_body(&ch2_8(), &[], false)).await;
    assert_eq!(r.status, 200, "{}", r.body);
    let v = r.json();
    assert_eq!(v["n"], 2);
    assert_eq!(v["steps"], 200_000);
}

#[tokio::test]
async fn an_objective_of_the_time_is_checked_as_the_command_line_reads_it() {
    let addr = start(20_000_000, 2).await;
    let rosenbrock = "map = \"rosenbrock\"";
    assert!(ch2_8().contains(rosenbrock));
    let moving = ch2_8().replace(rosenbrock, "objective = \"-((x1 - sin(t))^2 + x2^2)\"");
    let r = post(addr, "/api/check", run_body(&moving, &[], false)).await;
    assert_eq!(r.status, 200, "{}", r.body);
    assert_eq!(r.json()["n"], 2);
    let bad = ch2_8().replace(rosenbrock, "objective = \"-((x1 - sin(T))^2 + x2^2)\"");
    let r = post(addr, "/api/check", run_body(&bad, &[], false)).await;
    assert_eq!(r.status, 422, "{}", r.body);
    let v = r.json();
    assert_eq!(v["key"], "plant.objective");
    let msg = v["error"].as_str().unwrap();
    assert!(msg.contains("unknown identifier `T`"), "{msg}");
    assert!(msg.contains("allowed variables are x1, x2 and t"), "{msg}");
}

#[tokio::test]
async fn runs_over_the_step_cap_are_refused() {
    let addr = start(300_000, 2).await;
    // 2e5 steps fit; twice that (two methods) do not.
    let r = post(
        addr,
        "/api/check",
        run_body(&ch2_8(), &["monitoring"], false),
    )
    .await;
    assert_eq!(r.status, 200, "{}", r.body);
    let r = call(
        addr,
        "POST",
        "/api/run",
        Some(run_body(
            &ch2_8(),
            &["monitoring", "periodic-switching"],
            false,
        )),
    )
    .await;
    assert_eq!(r.status, 422, "{}", r.body);
    let v = r.json();
    assert_eq!(v["key"], "t_end");
    let msg = v["error"].as_str().unwrap();
    assert!(msg.contains("cap of 300000 steps"), "{msg}");
    assert!(msg.starts_with("ch2.8.toml: key `t_end`:"), "{msg}");
}

#[tokio::test]
async fn a_run_streams_its_samples_and_its_trace_downloads() {
    let addr = start(20_000_000, 2).await;
    let r = call(
        addr,
        "POST",
        "/api/run",
        Some(run_body(
            &ch2_8(),
            &["monitoring", "salamah-ozguner"],
            false,
        )),
    )
    .await;
    assert_eq!(r.status, 200, "{}", r.body);
    assert!(r.headers.contains("text/event-stream"), "{}", r.headers);
    let ev = events(&r.body);
    assert_eq!(ev.first().unwrap().0, "start");
    let start = &ev[0].1;
    assert_eq!(
        start["scenario"]["methods"],
        json!(["monitoring", "salamah-ozguner"])
    );
    for m in 0..2 {
        let points: usize = ev
            .iter()
            .filter(|(n, d)| n == "samples" && d["m"] == m)
            .map(|(_, d)| d["t"].as_array().unwrap().len())
            .sum();
        assert!(
            (1000..=3100).contains(&points),
            "method {m}: {points} points"
        );
    }
    let done: Vec<&Value> = ev
        .iter()
        .filter(|(n, _)| n == "done")
        .map(|(_, d)| d)
        .collect();
    assert_eq!(done.len(), 2);
    // Each method's last point is the run's end state, as the trace CSV's last row: at t_end,
    // the final x, no reference, error, rate or signal.
    for d in &done {
        let m = &d["m"];
        let last = ev
            .iter()
            .rev()
            .find(|(n, b)| n == "samples" && &b["m"] == m)
            .map(|(_, b)| b)
            .unwrap();
        let at = |col: &str| last[col].as_array().unwrap().last().unwrap().clone();
        assert_eq!(at("t"), d["summary"]["t_end"], "{}", d["method"]);
        assert_eq!(at("y"), d["summary"]["y_final"], "{}", d["method"]);
        let x: Vec<Value> = (0..2)
            .map(|i| last["x"][i].as_array().unwrap().last().unwrap().clone())
            .collect();
        assert_eq!(Value::from(x), d["summary"]["x_final"], "{}", d["method"]);
        for col in ["r", "e", "s"] {
            assert_eq!(at(col), Value::Null, "{col}");
        }
        assert_eq!(at("d"), 0);
    }
    let monitoring = done.iter().find(|d| d["method"] == "monitoring").unwrap();
    let err = monitoring["summary"]["error_final"].as_f64().unwrap();
    assert!(err < 0.1, "thesis ch. 2.8 converges: {err}");
    let (name, end) = ev.last().unwrap();
    assert_eq!(name, "end");
    assert_eq!(end["cancelled"], false);
    let url = end["csv"][0].as_str().unwrap();
    let csv = call(addr, "GET", url, None).await;
    assert_eq!(csv.status, 200);
    assert!(csv.headers.contains("attachment"), "{}", csv.headers);
    let mut lines = csv.body.lines();
    assert_eq!(lines.next(), Some("t,y,r,e,x1,x2,u1,u2,phi,direction"));
    assert_eq!(lines.count(), 20_001);
}

#[tokio::test]
async fn concurrent_runs_are_capped_and_a_run_whose_page_left_is_cancelled() {
    let addr = start(20_000_000, 1).await;
    // A paced run takes 20 s of wall time: hold it open until it has started.
    let mut first = TcpStream::connect(addr).await.unwrap();
    first
        .write_all(&request_bytes(
            "POST",
            "/api/run",
            Some(&run_body(&ch2_8(), &["monitoring"], true)),
        ))
        .await
        .unwrap();
    let mut seen = Vec::new();
    let mut buf = [0u8; 4096];
    while !String::from_utf8_lossy(&seen).contains("event: start") {
        let n = tokio::time::timeout(Duration::from_secs(10), first.read(&mut buf))
            .await
            .expect("the run starts")
            .unwrap();
        assert!(n > 0, "closed early: {}", String::from_utf8_lossy(&seen));
        seen.extend_from_slice(&buf[..n]);
    }
    let limits = call(addr, "GET", "/api/limits", None).await.json();
    assert_eq!(limits["runs_in_progress"], 1);

    let r = post(addr, "/api/run", run_body(&ch2_8(), &[], false)).await;
    assert_eq!(r.status, 429, "{}", r.body);
    let msg = r.json()["error"].as_str().unwrap().to_string();
    assert!(
        msg.contains("busy") && msg.contains("1 run at once"),
        "{msg}"
    );

    // The page goes away: the run stops well before its 20 s and frees its slot.
    drop(first);
    let gone = Instant::now();
    loop {
        let limits = call(addr, "GET", "/api/limits", None).await.json();
        if limits["runs_in_progress"] == 0 {
            break;
        }
        assert!(
            gone.elapsed() < Duration::from_secs(3),
            "the run went on after its client left"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let r = post(addr, "/api/run", run_body(&ch2_8(), &[], false)).await;
    assert_eq!(r.status, 200, "{}", r.body);
}

#[tokio::test]
async fn shipped_scenarios_are_listed_and_nothing_else_is_served() {
    let addr = start(20_000_000, 2).await;
    let list = call(addr, "GET", "/api/scenarios", None).await.json();
    let files: Vec<&str> = list
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["file"].as_str().unwrap())
        .collect();
    assert!(files.contains(&"thesis-fig-2.8.toml"), "{files:?}");
    let text = call(addr, "GET", "/api/scenarios/thesis-fig-2.8.toml", None).await;
    assert_eq!(text.status, 200);
    assert!(text.body.contains("name = \"thesis-fig-2.8\""));
    for path in [
        "/api/scenarios/..%2FCargo.toml",
        "/api/scenarios/%2Fetc%2Fpasswd",
        "/api/runs/999/monitoring.csv",
        "/assets/nothing.js",
    ] {
        let r = call(addr, "GET", path, None).await;
        assert_eq!(r.status, 404, "{path}");
    }
    let page = call(addr, "GET", "/", None).await;
    assert_eq!(page.status, 200);
    assert!(page.body.contains("/assets/uPlot.iife.min.js"));
    let js = call(addr, "GET", "/assets/uPlot.iife.min.js", None).await;
    assert!(js.body.contains("uPlot"));
}

#[tokio::test]
async fn the_level_set_grid_evaluates_the_map() {
    let addr = start(20_000_000, 2).await;
    let body = json!({ "toml": ch2_8(), "bounds": [-1.0, 1.0, -1.0, 1.0], "nx": 4, "ny": 4 });
    let r = post(addr, "/api/grid", body).await;
    assert_eq!(r.status, 200, "{}", r.body);
    let v = r.json();
    let values: Vec<f64> = v["values"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(values.len(), 16);
    // Cell (0, 0) is centred on (-0.75, -0.75).
    let (x1, x2) = (-0.75f64, -0.75f64);
    let expected = -(x1 * x1 + (x2 - x1 * x1).powi(2));
    assert!((values[0] - expected).abs() < 1e-12);
}
