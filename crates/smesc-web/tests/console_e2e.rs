//! The operator's console in a real browser: `smesc serve` with the example plant as a live
//! plant (with a log of what it was sent: `tests/plants/logged_plant.py`), driven in headless
//! Chromium through WebDriver: start the ch. 2.8 controller on it at 1 ms real-time pacing, see
//! its inputs change, pause (they hold, in the plant's own log too), see a second browser
//! read-only until it takes the control (and the first takes it back), resume (they move),
//! stop to the best input (the plant is left there), open the run in the History and resume it
//! from there (it goes on from its checkpoint), then start a run and kill the plant under it
//! (the page shows the fault and the safe stop). Screenshots go to `target/e2e/console-*.png`.
//!
//! Needs `chromium` and `chromedriver`, as `tests/e2e.rs` does (the same variables:
//! `SMESC_CHROMEDRIVER`, `SMESC_CHROMIUM`, `SMESC_SKIP_BROWSER=1`, `CI`).

mod browser;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use browser::{browser, click, screenshot, workspace, Programs, TempDir};
use fantoccini::{Client, Locator};
use serde_json::{json, Value};
use smesc_web::{PlantEntry, ServeOptions, Server};

/// Polls `script` until `ready` accepts its result.
async fn wait_until(
    client: &Client,
    what: &str,
    timeout: Duration,
    script: &str,
    ready: impl Fn(&Value) -> bool,
) -> Result<Value, String> {
    let deadline = Instant::now() + timeout;
    loop {
        let v = client
            .execute(script, vec![])
            .await
            .map_err(|e| format!("{what}: {e}"))?;
        if ready(&v) {
            return Ok(v);
        }
        if Instant::now() > deadline {
            let strip = client
                .execute(
                    "return document.getElementById('c-status').textContent",
                    vec![],
                )
                .await
                .unwrap_or_default();
            return Err(format!(
                "timed out waiting for {what}: last {v}; strip {strip}"
            ));
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// Clicks the button, then the confirmation bar's Confirm.
async fn confirmed(client: &Client, id: &str) -> Result<(), String> {
    click(client, id).await?;
    wait_until(
        client,
        "the confirmation",
        Duration::from_secs(5),
        "return !document.getElementById('c-confirm').hidden",
        |v| v == true,
    )
    .await?;
    click(client, "c-yes").await
}

const STATUS: &str = "return window.smescConsole.status";

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_console_drives_a_live_plant_in_chromium() {
    let Some(programs) = browser::programs("the console's browser test") else {
        return;
    };
    let abs = browser::e2e_dir();
    // The page shows the plant's command line and the run's folder: from the workspace, as an
    // operator who started the server there would see them (this file has one test, so the
    // process's folder is its own).
    let root = workspace().canonicalize().unwrap();
    std::env::set_current_dir(&root).unwrap();
    let out = abs
        .strip_prefix(&root)
        .map_or_else(|_| abs.clone(), Path::to_path_buf);
    // A page on a loaded two-core machine can miss one of the waits below (a resume that
    // takes longer than its deadline to move the inputs): the whole drive is tried once more
    // on a fresh server, plant and browser before the test fails, and the first failure is
    // printed.
    let mut result = attempt(&out, &abs, &programs, 1).await;
    if let Err(e) = &result {
        eprintln!("the console's browser test failed once, trying again: {e}");
        result = attempt(&out, &abs, &programs, 2).await;
    }
    result.unwrap();
}

/// One drive of the console, its files under `out` (relative to the workspace, as the page
/// shows them) and the browsers' profiles under `abs` (the same folder, canonical).
async fn attempt(out: &Path, abs: &Path, programs: &Programs, attempt: u32) -> Result<(), String> {
    let runs = out.join(format!("console-{attempt}"));
    let _ = std::fs::remove_dir_all(&runs);
    std::fs::create_dir_all(&runs).map_err(|e| format!("{}: {e}", runs.display()))?;
    let log = runs.join("plant.jsonl");
    let plant = format!(
        "cmd:python3 crates/smesc-web/tests/plants/logged_plant.py --log {}",
        log.display()
    );
    let server = Server::bind(ServeOptions {
        host: "127.0.0.1".parse().unwrap(),
        port: 0,
        scenarios_dir: Some(PathBuf::from("scenarios")),
        plants: vec![PlantEntry::new("ch28", &plant).unwrap()],
        plants_out: runs.clone(),
        archive_dir: Some(runs.join("archive")),
        ..ServeOptions::default()
    })
    .await
    .unwrap();
    let url = server.url();
    tokio::spawn(server.run());

    let driver = browser::start_driver(
        &programs.chromedriver,
        &abs.join("chromedriver-console.log"),
    );
    let profile = |k| {
        TempDir::fresh(abs.join(format!(
            "console-profile-{k}-{}-{attempt}",
            std::process::id()
        )))
    };
    let (p1, p2) = (profile(1), profile(2));
    let first = browser(&driver, &programs.chromium, &p1.0).await;
    let result = drive(&first, &url, out, &driver, &programs.chromium, &p2.0, &log).await;
    let _ = first.close().await;
    let _ = std::fs::remove_dir_all(&runs);
    result
}

/// The plant's log: its complete lines (the last one may be half written).
fn plant_log(path: &Path) -> Vec<Value> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let complete = text.rfind('\n').map_or("", |end| &text[..end]);
    complete
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .map(|a| a.iter().filter_map(Value::as_f64).collect())
        .unwrap_or_default()
}

async fn drive(
    client: &Client,
    url: &str,
    out: &Path,
    driver: &browser::Driver,
    chromium: &Path,
    profile2: &Path,
    log: &Path,
) -> Result<(), String> {
    client.goto(url).await.map_err(|e| e.to_string())?;
    wait_until(
        client,
        "the console",
        Duration::from_secs(20),
        "return [!document.getElementById('console').hidden, document.querySelectorAll('#scenario-select option').length]",
        |v| v[0] == true && v[1].as_u64().unwrap_or(0) > 1,
    )
    .await?;
    client
        .find(Locator::Css(
            "#scenario-select option[value='thesis-fig-2.8.toml']",
        ))
        .await
        .map_err(|e| e.to_string())?
        .click()
        .await
        .map_err(|e| e.to_string())?;
    wait_until(
        client,
        "the scenario text",
        Duration::from_secs(10),
        "return document.getElementById('toml').value",
        |v| v.as_str().unwrap_or("").contains("thesis-fig-2.8"),
    )
    .await?;
    client
        .execute(
            "document.getElementById('c-options').open = true; document.getElementById('c-sets').value = 'dt = 0.001\\nloop.pacing = \"realtime\"\\nloop.t_end = 600\\nloop.reply_timeout = 0.2\\nloop.faults_in_a_row = 100000'; return true",
            vec![],
        )
        .await
        .map_err(|e| e.to_string())?;

    // Start: the inputs change.
    confirmed(client, "c-start").await?;
    let a = wait_until(
        client,
        "200 samples",
        Duration::from_secs(30),
        STATUS,
        |s| s["samples"].as_u64() > Some(200),
    )
    .await?;
    let b = wait_until(
        client,
        "200 more samples",
        Duration::from_secs(30),
        STATUS,
        |s| s["samples"].as_u64() > a["samples"].as_u64().map(|n| n + 200),
    )
    .await?;
    if a["x"] == b["x"] || b["mode"] != "running" {
        return Err(format!("the inputs did not move: {a} then {b}"));
    }
    // How often the page is updated while a run goes (said, not checked: it is the machine's).
    const RATE: &str = "const c = window.smescConsole; return [performance.now(), c.statusEvents, c.redraws, c.status.samples]";
    let r0 = client
        .execute(RATE, vec![])
        .await
        .map_err(|e| e.to_string())?;
    tokio::time::sleep(Duration::from_secs(2)).await;
    let r1 = client
        .execute(RATE, vec![])
        .await
        .map_err(|e| e.to_string())?;
    let d = |i: usize| r1[i].as_f64().unwrap_or(0.0) - r0[i].as_f64().unwrap_or(0.0);
    let s = d(0) / 1e3;
    eprintln!(
        "the page, running: {:.1} status messages, {:.1} plot redraws and {:.0} samples a second",
        d(1) / s,
        d(2) / s,
        d(3) / s
    );
    tokio::time::sleep(Duration::from_millis(300)).await;
    screenshot(client, &out.join("console-running.png")).await?;

    // Pause: the inputs hold.
    confirmed(client, "c-pause").await?;
    let p = wait_until(client, "paused", Duration::from_secs(10), STATUS, |s| {
        s["mode"] == "paused" && s["paused_samples"].as_u64() > Some(50)
    })
    .await?;
    tokio::time::sleep(Duration::from_millis(500)).await;
    let q = client
        .execute(STATUS, vec![])
        .await
        .map_err(|e| e.to_string())?;
    if p["x"] != q["x"] || q["samples"].as_u64() <= p["samples"].as_u64() {
        return Err(format!(
            "paused: the inputs moved or sampling stopped: {p} then {q}"
        ));
    }
    let strip = client
        .execute(
            "return document.getElementById('c-status').textContent",
            vec![],
        )
        .await
        .map_err(|e| e.to_string())?;
    if !strip.as_str().unwrap_or("").starts_with("paused:") {
        return Err(format!("the strip while paused: {strip}"));
    }
    // The plant's own log: every sample it was sent while paused carries the held inputs.
    let (from, to) = (
        p["samples"].as_u64().unwrap_or(0) + 2,
        q["samples"].as_u64().unwrap_or(0).saturating_sub(2),
    );
    let held: Vec<Vec<f64>> = plant_log(log)
        .iter()
        .filter(|e| e["seq"].as_u64().is_some_and(|k| (from..=to).contains(&k)))
        .map(|e| floats(&e["inputs"]))
        .collect();
    if held.len() < 100 || held.iter().any(|x| *x != floats(&q["x"])) {
        return Err(format!(
            "the plant's log while paused (samples {from} to {to}): {} samples, held at {}: {:?}",
            held.len(),
            q["x"],
            held.iter().find(|x| **x != floats(&q["x"]))
        ));
    }
    screenshot(client, &out.join("console-paused.png")).await?;

    // A second browser sees the run, read-only.
    let second = browser(driver, chromium, profile2).await;
    let seen = async {
        second.goto(url).await.map_err(|e| e.to_string())?;
        let v = wait_until(
            &second,
            "the second page's view",
            Duration::from_secs(20),
            "const c = window.smescConsole; return [document.getElementById('console').dataset.control, document.getElementById('c-pause').disabled, document.getElementById('c-resume').disabled, !document.getElementById('c-take').hidden, c.data ? c.data.t.length : 0]",
            |v| v[0] == "read-only" && v[4].as_u64() > Some(100),
        )
        .await?;
        if v[1] != true || v[2] != true || v[3] != true {
            return Err(format!("the second page is not read-only: {v}"));
        }
        tokio::time::sleep(Duration::from_millis(300)).await;
        screenshot(&second, &out.join("console-read-only.png")).await?;
        // It takes the control by an explicit action: now the first page is the read-only
        // one, until it takes the control back.
        const CONTROL: &str = "return document.getElementById('console').dataset.control";
        confirmed(&second, "c-take").await?;
        wait_until(&second, "the second page in control", Duration::from_secs(10), CONTROL, |v| {
            v == "control"
        })
        .await?;
        wait_until(client, "the first page read-only", Duration::from_secs(10), CONTROL, |v| {
            v == "read-only"
        })
        .await?;
        confirmed(client, "c-take").await?;
        wait_until(client, "the first page in control again", Duration::from_secs(10), CONTROL, |v| {
            v == "control"
        })
        .await?;
        wait_until(&second, "the second page read-only again", Duration::from_secs(10), CONTROL, |v| {
            v == "read-only"
        })
        .await
        .map(|_| ())
    }
    .await;
    if let Err(e) = seen {
        let _ = second.close().await;
        return Err(e);
    }

    // Resume: the inputs move again (not necessarily within the first 200 samples: the
    // controller may hold an input for a while of its own accord).
    confirmed(client, "c-resume").await?;
    let r = wait_until(
        client,
        "running again",
        Duration::from_secs(10),
        STATUS,
        |s| {
            s["mode"] == "running" && s["samples"].as_u64() > q["samples"].as_u64().map(|n| n + 200)
        },
    )
    .await?;
    let moved = wait_until(
        client,
        "the inputs moving after the resume",
        Duration::from_secs(15),
        STATUS,
        |s| s["mode"] == "running" && s["x"] != q["x"],
    )
    .await;
    if moved.is_err() {
        return Err(format!("the resume did not move the inputs: {r}"));
    }

    // Stop to the best input.
    client
        .execute(
            "document.getElementById('c-stop-to').value = 'best'; return true",
            vec![],
        )
        .await
        .map_err(|e| e.to_string())?;
    confirmed(client, "c-stop").await?;
    let end = wait_until(client, "the stop", Duration::from_secs(15), STATUS, |s| {
        s["stopped"] == true
    })
    .await?;
    if end["stop_reason"] != "cancelled" || end["stop_inputs"] != end["best_x"] {
        return Err(format!("the stop to best: {end}"));
    }
    // The plant was left at the best input: the last thing it was sent.
    let left = plant_log(log).last().map(|e| floats(&e["stop"]));
    if left != Some(floats(&end["best_x"])) {
        return Err(format!(
            "the plant was left at {left:?}, the best input is {}",
            end["best_x"]
        ));
    }
    let strip = client
        .execute(
            "return document.getElementById('c-status').textContent",
            vec![],
        )
        .await
        .map_err(|e| e.to_string())?;
    if !strip
        .as_str()
        .unwrap_or("")
        .starts_with("stopped (cancelled)")
    {
        return Err(format!("the strip after the stop: {strip}"));
    }
    // The plots were drawn: the first input's colour is on the inputs' canvas.
    let ink = client
        .execute(
            "let t = 0; for (const c of document.querySelectorAll('#c-chart-x canvas')) { const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data; for (let i = 0; i < d.length; i += 4) if (d[i+3] > 200 && Math.abs(d[i]-0x1f) < 40 && Math.abs(d[i+1]-0x77) < 40 && Math.abs(d[i+2]-0xb4) < 40) t++; } return t",
            vec![],
        )
        .await
        .map_err(|e| e.to_string())?;
    if ink.as_u64().unwrap_or(0) < 50 {
        return Err(format!("the inputs' plot: {ink} pixels of x1's colour"));
    }
    screenshot(client, &out.join("console-stopped.png")).await?;
    // The second page sees the stop too.
    let other = wait_until(
        &second,
        "the stop in the second page",
        Duration::from_secs(10),
        "return document.getElementById('c-status').textContent",
        |v| v.as_str().unwrap_or("").starts_with("stopped (cancelled)"),
    )
    .await;
    let _ = second.close().await;
    other?;

    // The stopped run is in the History, as a live plant's; *resume* continues it on the plant
    // from its checkpoint, and this page holds the control.
    let before = client
        .execute(STATUS, vec![])
        .await
        .map_err(|e| e.to_string())?;
    click(client, "tab-history").await?;
    wait_until(
        client,
        "the run's resume button in the History",
        Duration::from_secs(10),
        "return document.querySelectorAll('#history-rows button.resume').length",
        |v| v.as_u64() == Some(1),
    )
    .await?;
    // It opens: its plots drawn from its trace, one row a sample.
    client
        .find(Locator::Css("#history-rows td.files > button:not(.resume)"))
        .await
        .map_err(|e| e.to_string())?
        .click()
        .await
        .map_err(|e| e.to_string())?;
    let opened = wait_until(
        client,
        "the run's plots in the History",
        Duration::from_secs(10),
        "const p = document.querySelector('#history-panels .history-panel'); return p ? [p.dataset.drawn || null, Number(p.dataset.rows || 0), p.querySelectorAll('canvas').length] : null",
        |v| v[0] == "true",
    )
    .await?;
    let samples = before["samples"].as_u64().unwrap_or(0);
    if opened[1].as_u64().map_or(true, |rows| rows + 1 < samples) || opened[2].as_u64() < Some(2) {
        return Err(format!(
            "the History's view of a run of {samples} samples: {opened}"
        ));
    }
    client
        .execute(
            "document.getElementById('history-rows').scrollIntoView(); return true",
            vec![],
        )
        .await
        .map_err(|e| e.to_string())?;
    tokio::time::sleep(Duration::from_millis(300)).await;
    screenshot(client, &out.join("console-history.png")).await?;
    client
        .execute("window.scrollTo(0, 0); return true", vec![])
        .await
        .map_err(|e| e.to_string())?;
    client
        .find(Locator::Css("#history-rows button.resume"))
        .await
        .map_err(|e| e.to_string())?
        .click()
        .await
        .map_err(|e| e.to_string())?;
    wait_until(
        client,
        "the resume's confirmation",
        Duration::from_secs(5),
        "return !document.getElementById('c-confirm').hidden",
        |v| v == true,
    )
    .await?;
    click(client, "c-yes").await?;
    let resumed = wait_until(
        client,
        "the resumed run going on",
        Duration::from_secs(30),
        "const c = window.smescConsole; return [c.run && c.run.resumed_at, c.status && c.status.samples, c.status && c.status.mode, document.getElementById('console').dataset.control]",
        |v| v[0].as_u64().is_some() && v[1].as_u64() > Some(100) && v[2] == "running" && v[3] == "control",
    )
    .await?;
    let at = resumed[0].as_u64().unwrap_or(0);
    if at + 1 < before["samples"].as_u64().unwrap_or(0) {
        return Err(format!("resumed at step {at}, the run had {before}"));
    }
    screenshot(client, &out.join("console-resumed.png")).await?;
    confirmed(client, "c-stop").await?;
    wait_until(
        client,
        "the resumed run's stop",
        Duration::from_secs(20),
        "return document.getElementById('c-status').textContent",
        |v| v.as_str().unwrap_or("").starts_with("stopped (cancelled)"),
    )
    .await?;

    // A plant killed under a run: the page says it was lost, and how the loop stopped.
    let resumed_pid = plant_log(log).first().map(|e| e["pid"].clone());
    let last_run = client
        .execute("return window.smescConsole.run.run", vec![])
        .await
        .map_err(|e| e.to_string())?;
    confirmed(client, "c-start").await?;
    wait_until(
        client,
        "200 samples of a new run",
        Duration::from_secs(30),
        "const c = window.smescConsole; return [c.run && c.run.run, c.status && c.status.samples, c.status && c.status.mode]",
        |v| v[0] != last_run && !v[0].is_null() && v[1].as_u64() > Some(200) && v[2] == "running",
    )
    .await?;
    let pid = plant_log(log)
        .first()
        .and_then(|e| e["pid"].as_u64())
        .filter(|p| Some(json!(p)) != resumed_pid)
        .ok_or_else(|| format!("no new plant's pid in {}", log.display()))?;
    let killed = Command::new("kill")
        .args(["-KILL", &pid.to_string()])
        .status()
        .map_err(|e| format!("kill {pid}: {e}"))?;
    if !killed.success() {
        return Err(format!("kill {pid}: {killed}"));
    }
    let strip = wait_until(
        client,
        "the lost plant on the page",
        Duration::from_secs(20),
        "return document.getElementById('c-status').textContent",
        |v| v.as_str().unwrap_or("").starts_with("stopped (plant-lost)"),
    )
    .await?;
    let st = client
        .execute(
            "return [window.smescConsole.status, document.getElementById('console').dataset.control]",
            vec![],
        )
        .await
        .map_err(|e| e.to_string())?;
    let text = strip.as_str().unwrap_or("");
    if !text.contains("the plant was left at")
        || !text.starts_with("stopped (plant-lost): exited: the plant process exited (signal: 9")
        || st[0]["stop_status"] != "not-sent"
        || st[1] != "none"
    {
        return Err(format!("the lost plant: strip {strip}; {st}"));
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    screenshot(client, &out.join("console-plant-lost.png")).await
}
