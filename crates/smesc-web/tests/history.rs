//! The archive behind the History view, against the real server on 127.0.0.1: a run made
//! through the API is archived (one folder per method), listed, and its summary, trace and
//! scenario read back; a damaged folder in the archive is listed as damaged with its reason.

mod common;

use std::path::{Path, PathBuf};
use std::time::Duration;

use common::*;
use serde_json::{json, Value};
use smesc_web::{ServeOptions, Server};
use tokio::io::AsyncReadExt;

/// A fresh archive folder of its own under the test's scratch folder.
fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("history-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Equal to the last digit or two: the numbers went through JSON twice.
fn close(v: &Value, want: f64) -> bool {
    v.as_f64()
        .is_some_and(|v| (v - want).abs() <= 1e-12 * want.abs().max(1e-300))
}

fn short_ch2_8() -> String {
    ch2_8().replace("t_end = 20.0", "t_end = 0.5")
}

async fn start_archiving(root: &Path) -> std::net::SocketAddr {
    start_with(ServeOptions {
        archive_dir: Some(root.to_path_buf()),
        ..options(20_000_000, 2)
    })
    .await
}

#[tokio::test]
async fn a_run_is_archived_listed_and_its_files_read_back() {
    let root = scratch("run");
    let addr = start_archiving(&root).await;
    assert!(root.is_dir(), "the archive is made when the server starts");
    let toml = short_ch2_8();
    let r = post(
        addr,
        "/api/run",
        run_body(&toml, &["monitoring", "periodic-switching"], false),
    )
    .await;
    assert_eq!(r.status, 200, "{}", r.body);
    let ev = events(&r.body);
    let done: Vec<&Value> = ev
        .iter()
        .filter(|(n, _)| n == "done")
        .map(|(_, d)| d)
        .collect();
    assert_eq!(done.len(), 2, "{}", r.body);
    let end = &ev.last().unwrap().1;
    let ids: Vec<String> = end["archive"]
        .as_array()
        .unwrap_or_else(|| panic!("no archive ids: {end}"))
        .iter()
        .map(|v| v.as_str().expect("archived").to_string())
        .collect();
    assert_eq!(ids.len(), 2);
    for (id, method) in ids.iter().zip(["monitoring", "periodic-switching"]) {
        // YYYYMMDDTHHMMSSZ-<scenario>-<method>-<id>
        assert_eq!(&id[8..9], "T", "{id}");
        assert!(
            id[16..].starts_with(&format!("-thesis-fig-2.8-{method}-")),
            "{id}"
        );
    }

    let list = call(addr, "GET", "/api/history", None).await;
    assert_eq!(list.status, 200, "{}", list.body);
    let list = list.json();
    assert_eq!(list["left_off"], 0);
    assert_eq!(list["max_entries"], 1000);
    assert_eq!(
        PathBuf::from(list["root"].as_str().unwrap()),
        root,
        "{list}"
    );
    let entries = list["entries"].as_array().unwrap();
    assert_eq!(entries.len(), 2, "{list}");
    for (m, id) in ids.iter().enumerate() {
        let e = entries
            .iter()
            .find(|e| e["id"] == id.as_str())
            .unwrap_or_else(|| panic!("{id} not listed: {list}"));
        let summary = &done.iter().find(|d| d["m"] == m).unwrap()["summary"];
        assert_eq!(e["status"], "complete", "{e}");
        assert_eq!(e["kind"], "sim");
        assert_eq!(e["scenario"], "thesis-fig-2.8");
        assert_eq!(e["plant"], "static");
        assert_eq!(e["method"], summary["method"]);
        assert_eq!(e["stop_reason"], "end");
        assert_eq!(e["steps"], 5000);
        let y_final = summary["y_final"].as_f64().unwrap();
        assert!(close(&e["y_final"], y_final), "{e}");
        assert!(close(&e["best_y"], y_final), "{e}");
        assert_eq!(e["trace"], "trace.csv");
        assert_eq!(e["has_scenario"], true);
        assert_eq!(e["checkpoint"], Value::Null);

        let one = call(addr, "GET", &format!("/api/history/{id}"), None).await;
        assert_eq!(one.json(), *e);
        let s = call(
            addr,
            "GET",
            &format!("/api/history/{id}/summary.json"),
            None,
        )
        .await;
        assert_eq!(s.status, 200);
        assert_eq!(s.json(), *summary);
        let sc = call(
            addr,
            "GET",
            &format!("/api/history/{id}/scenario.toml"),
            None,
        )
        .await;
        assert_eq!(sc.status, 200);
        assert_eq!(sc.body, toml);

        let csv = call(addr, "GET", &format!("/api/history/{id}/trace.csv"), None).await;
        assert_eq!(csv.status, 200, "{}", csv.body);
        let head = csv.headers.to_ascii_lowercase();
        assert!(head.contains("content-type: text/csv"), "{head}");
        assert!(
            csv.headers
                .contains(&format!("attachment; filename=\"{id}.csv\"")),
            "{head}"
        );
        let mut lines = csv.body.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(&header[..4], ["t", "y", "r", "e"], "{header:?}");
        let rows: Vec<Vec<f64>> = lines
            .map(|l| {
                l.split(',')
                    .map(|v| v.parse::<f64>().unwrap_or(f64::NAN))
                    .collect()
            })
            .collect();
        assert_eq!(rows.len() as u64, summary["trace_rows"].as_u64().unwrap());
        assert!(rows.iter().all(|r| r.len() == header.len()));
        // The last row is the end state: t_end and x_final.
        let last = rows.last().unwrap();
        assert!((last[0] - 0.5).abs() < 1e-9, "{last:?}");
        let x1 = header.iter().position(|h| *h == "x1").unwrap();
        assert!(close(
            &json!(last[x1]),
            summary["x_final"][0].as_f64().unwrap()
        ));
    }

    for bad in [
        "/api/history/nothing",
        "/api/history/..%2F..%2FCargo.toml",
        "/api/history/.running",
    ] {
        let r = call(addr, "GET", bad, None).await;
        assert_eq!(r.status, 404, "{bad}: {}", r.body);
    }
    let r = call(
        addr,
        "GET",
        &format!("/api/history/{}/faults.csv", ids[0]),
        None,
    )
    .await;
    assert_eq!(r.status, 404, "{}", r.body);
    assert_eq!(
        r.json()["error"],
        format!("run {:?} has no faults.csv", ids[0]).as_str()
    );
}

#[tokio::test]
async fn a_damaged_folder_is_listed_as_damaged() {
    let root = scratch("damaged");
    let addr = start_archiving(&root).await;
    let r = post(addr, "/api/run", run_body(&short_ch2_8(), &[], false)).await;
    assert_eq!(r.status, 200, "{}", r.body);
    let good = events(&r.body).last().unwrap().1["archive"][0]
        .as_str()
        .unwrap()
        .to_string();
    // A summary cut short, and a folder with no summary at all.
    let cut = root.join("29990101T000000Z-cut-monitoring-000001");
    std::fs::create_dir(&cut).unwrap();
    std::fs::write(cut.join("summary.json"), "{\"name\": \"cut\", \"steps\": 1").unwrap();
    std::fs::write(cut.join("trace.csv"), "t,y\n0,1\n").unwrap();
    let empty = root.join("29990101T000001Z-empty-gradient-000002");
    std::fs::create_dir(&empty).unwrap();
    std::fs::write(root.join("README.txt"), "not a run").unwrap();

    let list = call(addr, "GET", "/api/history", None).await.json();
    let entries = list["entries"].as_array().unwrap();
    assert_eq!(entries.len(), 3, "{list}");
    // Newest first.
    assert_eq!(entries[0]["id"], "29990101T000001Z-empty-gradient-000002");
    assert_eq!(entries[0]["status"], "damaged");
    assert_eq!(entries[0]["reason"], "no summary.json");
    assert_eq!(entries[0]["scenario"], "empty");
    assert_eq!(entries[0]["method"], "gradient");
    assert_eq!(entries[0]["when"], "2999-01-01T00:00:01Z");
    assert_eq!(entries[1]["status"], "damaged");
    let reason = entries[1]["reason"].as_str().unwrap();
    assert!(
        reason.starts_with("summary.json: not valid JSON (cut short?)"),
        "{reason}"
    );
    assert_eq!(entries[2]["id"], good.as_str());
    assert_eq!(entries[2]["status"], "complete");
    // A damaged folder's files that are there still download; the others are 404.
    let r = call(
        addr,
        "GET",
        "/api/history/29990101T000001Z-empty-gradient-000002/trace.csv",
        None,
    )
    .await;
    assert_eq!(r.status, 404);
}

#[tokio::test]
async fn a_stopped_run_is_archived_with_its_trace_so_far() {
    let root = scratch("stopped");
    let addr = start_archiving(&root).await;
    let mut stream = send(
        addr,
        &request_bytes("POST", "/api/run", Some(&run_body(&ch2_8(), &[], true))),
    )
    .await;
    let seen = read_until(&mut stream, "event: samples", Duration::from_secs(20)).await;
    let body = seen[seen.find("\r\n\r\n").unwrap() + 4..].replace("\r\n", "\n");
    let id = events(&body)
        .into_iter()
        .chain(events(&seen))
        .find(|(n, _)| n == "start")
        .map(|(_, d)| d["run"].as_u64().unwrap())
        .unwrap_or_else(|| panic!("no start event in {seen}"));
    // While it runs, its folder is listed as running.
    let list = call(addr, "GET", "/api/history", None).await.json();
    assert_eq!(list["entries"][0]["status"], "running", "{list}");
    assert_eq!(list["entries"][0]["stop_reason"], Value::Null);
    tokio::time::sleep(Duration::from_millis(200)).await;
    let r = post(addr, &format!("/api/runs/{id}/stop"), json!({})).await;
    assert_eq!(r.status, 200, "{}", r.body);
    let mut raw = seen.into_bytes();
    tokio::time::timeout(Duration::from_secs(10), stream.read_to_end(&mut raw))
        .await
        .expect("the stopped run's stream ends")
        .unwrap();
    let ev = events(&parse_reply(&raw).body);
    let summary = &ev.iter().find(|(n, _)| n == "done").unwrap().1["summary"];
    let archived = ev.last().unwrap().1["archive"][0]
        .as_str()
        .unwrap()
        .to_string();
    let e = call(addr, "GET", &format!("/api/history/{archived}"), None)
        .await
        .json();
    assert_eq!(e["status"], "complete", "{e}");
    assert_eq!(e["stop_reason"], "cancelled");
    assert_eq!(e["steps"], summary["steps"]);
    let steps = e["steps"].as_u64().unwrap();
    assert!(steps > 0 && steps < 200_000, "{steps}");
    let csv = call(
        addr,
        "GET",
        &format!("/api/history/{archived}/trace.csv"),
        None,
    )
    .await;
    assert_eq!(
        csv.body.lines().count() as u64 - 1,
        summary["trace_rows"].as_u64().unwrap()
    );
}

#[tokio::test]
async fn without_an_archive_nothing_is_kept_and_a_bad_one_is_refused() {
    let addr = start(20_000_000, 1).await;
    let list = call(addr, "GET", "/api/history", None).await.json();
    assert_eq!(list["root"], Value::Null);
    assert_eq!(list["entries"], json!([]));
    let r = post(addr, "/api/run", run_body(&short_ch2_8(), &[], false)).await;
    assert_eq!(events(&r.body).last().unwrap().1["archive"], json!([null]));

    let file = scratch("a-file");
    std::fs::write(&file, "x").unwrap();
    let e = Server::bind(ServeOptions {
        archive_dir: Some(file.clone()),
        ..options(20_000_000, 1)
    })
    .await
    .expect_err("a file is not an archive");
    assert!(e.is_input());
    assert_eq!(e.option(), Some("archive_dir"));
    assert_eq!(
        e.to_string(),
        format!("archive_dir {}: not a folder", file.display())
    );
}

#[tokio::test]
async fn a_run_whose_page_went_away_is_archived_too() {
    let root = scratch("gone");
    let addr = start_archiving(&root).await;
    let mut stream = send(
        addr,
        &request_bytes("POST", "/api/run", Some(&run_body(&ch2_8(), &[], true))),
    )
    .await;
    read_until(&mut stream, "event: samples", Duration::from_secs(20)).await;
    drop(stream);
    // The run notices within a step, then writes its folder.
    let deadline = tokio::time::Instant::now() + Duration::from_secs(20);
    let e = loop {
        let list = call(addr, "GET", "/api/history", None).await.json();
        let e = list["entries"][0].clone();
        if e["status"] == "complete" {
            break e;
        }
        assert!(
            tokio::time::Instant::now() < deadline,
            "not archived within 20 s: {list}"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    };
    assert_eq!(e["stop_reason"], "cancelled", "{e}");
    let steps = e["steps"].as_u64().unwrap();
    assert!(steps > 0 && steps < 200_000, "{steps}");
    let csv = call(
        addr,
        "GET",
        &format!("/api/history/{}/trace.csv", e["id"].as_str().unwrap()),
        None,
    )
    .await;
    assert_eq!(csv.status, 200);
    assert!(csv.body.lines().count() > 2, "{}", csv.body);
}
