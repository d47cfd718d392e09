//! End to end in a real browser: serve the page, drive headless Chromium through WebDriver
//! (chromedriver), run the thesis ch. 2.8 example from the page, and check from the page that it
//! converged and that the plots were drawn. Saves a screenshot to `target/e2e/smesc-serve.png`.
//!
//! Needs `chromium` and `chromedriver` (Debian: `apt-get install -y chromium chromium-driver`);
//! `SMESC_CHROMEDRIVER` and `SMESC_CHROMIUM` override their paths. Without them the test fails
//! under CI (`CI=true`, where `.ci/run` installs them); elsewhere it says loudly that it was
//! skipped, so `cargo test --workspace` works on a fresh machine. `SMESC_SKIP_BROWSER=1` skips
//! it everywhere.

mod browser;

use std::path::Path;
use std::time::{Duration, Instant};

use browser::{click, screenshot, workspace, TempDir};
use fantoccini::Locator;
use serde_json::{json, Value};
use smesc_web::{ServeOptions, Server};

const SCENARIO: &str = "thesis-fig-2.8.toml";
/// The optimum of eq. (2.39).
const OPTIMUM: [f64; 2] = [0.0, 0.0];

/// Polls `script` (a function body returning a value) until `ready` accepts its result.
async fn wait_until(
    client: &fantoccini::Client,
    what: &str,
    timeout: Duration,
    script: &str,
    ready: impl Fn(&Value) -> bool,
) -> Value {
    let deadline = Instant::now() + timeout;
    loop {
        let v = if script.contains("arguments[arguments.length - 1]") {
            client.execute_async(script, vec![]).await
        } else {
            client.execute(script, vec![]).await
        }
        .expect(what);
        if ready(&v) {
            return v;
        }
        if Instant::now() > deadline {
            let status = client
                .execute(
                    "return [document.getElementById('status').textContent, document.getElementById('toml-error').textContent]",
                    vec![],
                )
                .await
                .unwrap_or_default();
            panic!("timed out waiting for {what}: last value {v}; page status {status}");
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// Counts, in every canvas under `selector`, pixels within `tol` of the colour `rgb`.
const COUNT_INK: &str = r#"
const [selector, rgb, tol] = arguments;
let total = 0;
for (const canvas of document.querySelectorAll(selector)) {
  const ctx = canvas.getContext('2d');
  const { data } = ctx.getImageData(0, 0, canvas.width, canvas.height);
  for (let i = 0; i < data.length; i += 4) {
    if (data[i + 3] > 200 && Math.abs(data[i] - rgb[0]) <= tol && Math.abs(data[i + 1] - rgb[1]) <= tol
        && Math.abs(data[i + 2] - rgb[2]) <= tol) total++;
  }
}
return total;
"#;

async fn ink(client: &fantoccini::Client, selector: &str, rgb: [u8; 3]) -> u64 {
    client
        .execute(COUNT_INK, vec![json!(selector), json!(rgb), json!(40)])
        .await
        .unwrap()
        .as_u64()
        .unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_page_runs_the_thesis_ch2_8_example_in_chromium() {
    let Some(programs) = browser::programs("the browser test of `smesc serve`") else {
        return;
    };
    let started = Instant::now();
    let out = browser::e2e_dir();

    let server = Server::bind(ServeOptions {
        host: "127.0.0.1".parse().unwrap(),
        port: 0,
        scenarios_dir: Some(workspace().join("scenarios")),
        archive_dir: Some(out.join(format!("archive-{}", std::process::id()))),
        ..ServeOptions::default()
    })
    .await
    .unwrap();
    let url = server.url();
    tokio::spawn(server.run());

    let driver = browser::start_driver(&programs.chromedriver, &out.join("chromedriver.log"));
    let profile = TempDir::fresh(out.join(format!("chromium-profile-{}", std::process::id())));
    let client = browser::browser(&driver, &programs.chromium, &profile.0).await;

    let result = drive(&client, &url, &out).await;
    let _ = client.close().await;
    result.unwrap();
    eprintln!(
        "browser test passed in {:.1} s",
        started.elapsed().as_secs_f64()
    );
}

async fn drive(client: &fantoccini::Client, url: &str, out: &Path) -> Result<(), String> {
    client.goto(url).await.map_err(|e| e.to_string())?;
    wait_until(
        client,
        "the scenario list",
        Duration::from_secs(20),
        "return document.querySelectorAll('#scenario-select option').length",
        |v| v.as_u64().unwrap_or(0) > 1,
    )
    .await;
    client
        .find(Locator::Css(&format!(
            "#scenario-select option[value='{SCENARIO}']"
        )))
        .await
        .map_err(|e| format!("the page does not offer {SCENARIO}: {e}"))?
        .click()
        .await
        .map_err(|e| e.to_string())?;
    wait_until(
        client,
        "the scenario text",
        Duration::from_secs(10),
        "return document.getElementById('toml').value",
        |v| {
            v.as_str()
                .unwrap_or("")
                .contains("name = \"thesis-fig-2.8\"")
        },
    )
    .await;
    // The check runs after each edit; wait for its verdict.
    let verdict = wait_until(
        client,
        "the scenario check",
        Duration::from_secs(10),
        "return [document.getElementById('status').textContent, document.getElementById('toml-error').textContent]",
        |v| v[0].as_str().unwrap_or("").starts_with("ready:") || !v[1].as_str().unwrap_or("").is_empty(),
    )
    .await;
    if !verdict[1].as_str().unwrap_or("").is_empty() {
        return Err(format!(
            "the shipped scenario does not load: {}",
            verdict[1]
        ));
    }
    above_the_fold(client).await?;

    client
        .find(Locator::Id("run"))
        .await
        .map_err(|e| e.to_string())?
        .click()
        .await
        .map_err(|e| e.to_string())?;
    let state = wait_until(
        client,
        "the run to end",
        Duration::from_secs(120),
        "return document.body.dataset.run",
        |v| matches!(v.as_str(), Some("done" | "stopped" | "refused")),
    )
    .await;
    if state != "done" {
        let status = client
            .find(Locator::Id("status"))
            .await
            .map_err(|e| e.to_string())?
            .text()
            .await
            .map_err(|e| e.to_string())?;
        return Err(format!("the run did not finish: {state}: {status}"));
    }
    // Let the last frame paint before reading pixels and taking the screenshot.
    tokio::time::sleep(Duration::from_millis(400)).await;

    let final_x = client
        .find(Locator::Id("final-x-monitoring"))
        .await
        .map_err(|e| e.to_string())?
        .text()
        .await
        .map_err(|e| e.to_string())?;
    let x: Vec<f64> =
        serde_json::from_str(&final_x).map_err(|e| format!("final x {final_x:?}: {e}"))?;
    let dist = x
        .iter()
        .zip(OPTIMUM)
        .map(|(a, b)| (a - b) * (a - b))
        .sum::<f64>()
        .sqrt();
    eprintln!("final x shown on the page: {final_x} (distance to the optimum {dist:.4})");
    // Shown as `smesc run` prints results: 4 significant digits, not 17.
    for v in final_x.trim_matches(['[', ']']).split(", ") {
        let mantissa = v.split('e').next().unwrap_or(v);
        let digits = mantissa
            .chars()
            .filter(char::is_ascii_digit)
            .skip_while(|c| *c == '0')
            .count();
        if digits > 4 {
            return Err(format!(
                "final x {final_x}: {v} has {digits} significant digits"
            ));
        }
    }
    if x.len() != 2 || dist >= 0.1 {
        return Err(format!(
            "the run did not converge: final x {x:?} is {dist} from the optimum"
        ));
    }

    // The plots hold data and were drawn: each chart's first series colour is on its canvas.
    let points = client
        .execute(
            "const p = window.smesc.lastRun.panels[0]; return Object.fromEntries(Object.entries(p.charts).map(([k, c]) => [k, c.data[0].length]));",
            vec![],
        )
        .await
        .map_err(|e| e.to_string())?;
    eprintln!("points per plot: {points}");
    for chart in ["y", "x", "u", "s"] {
        let n = points[chart].as_u64().unwrap_or(0);
        if n < 1000 {
            return Err(format!("plot {chart} holds {n} points"));
        }
    }
    for (chart, rgb) in [
        ("y", [0x1f, 0x77, 0xb4]),
        ("x", [0x1f, 0x77, 0xb4]),
        ("u", [0x1f, 0x77, 0xb4]),
        ("s", [0x94, 0x67, 0xbd]),
    ] {
        let n = ink(client, &format!("#chart-monitoring-{chart} canvas"), rgb).await;
        if n < 100 {
            return Err(format!(
                "plot {chart}: only {n} pixels of its first series' colour"
            ));
        }
    }
    let trajectory = ink(client, "#traj canvas", [0xd6, 0x27, 0x28]).await;
    let level_sets = ink(client, "#traj canvas", [38, 70, 110]).await;
    eprintln!("trajectory pixels {trajectory}, darkest level-set pixels {level_sets}");
    if trajectory < 100 || level_sets < 100 {
        return Err(format!(
            "the trajectory plot: {trajectory} trajectory pixels, {level_sets} level-set pixels"
        ));
    }

    screenshot(client, &out.join("smesc-serve.png")).await?;
    // With the plots filled in, Run, Stop and the status line are still in view.
    above_the_fold(client).await?;

    // An error in the scenario shows next to its field, with the command line's message.
    let t_end = client
        .find(Locator::Id("f-t_end"))
        .await
        .map_err(|e| e.to_string())?;
    t_end.clear().await.map_err(|e| e.to_string())?;
    t_end.send_keys("-1").await.map_err(|e| e.to_string())?;
    let shown = wait_until(
        client,
        "the t_end error",
        Duration::from_secs(10),
        "return [document.getElementById('err-t_end').textContent, document.getElementById('toml').value]",
        |v| !v[0].as_str().unwrap_or("").is_empty(),
    )
    .await;
    let cli = smesc_sim::Scenario::from_toml(shown[1].as_str().unwrap(), SCENARIO)
        .err()
        .ok_or("the edited scenario should not load")?
        .to_string();
    if shown[0] != cli.as_str() || !cli.contains("key `t_end`") {
        return Err(format!(
            "next to t_end the page shows {}, the CLI says {cli:?}",
            shown[0]
        ));
    }
    screenshot(client, &out.join("smesc-serve-error.png")).await?;
    t_end.clear().await.map_err(|e| e.to_string())?;
    t_end.send_keys("20.0").await.map_err(|e| e.to_string())?;
    wait_until(
        client,
        "the error to clear",
        Duration::from_secs(10),
        "return document.getElementById('toml-error').textContent",
        |v| v.as_str() == Some(""),
    )
    .await;

    // Three methods side by side on the same plant.
    for m in ["periodic-switching", "salamah-ozguner"] {
        client
            .find(Locator::Id(&format!("m-{m}")))
            .await
            .map_err(|e| e.to_string())?
            .click()
            .await
            .map_err(|e| e.to_string())?;
    }
    client
        .find(Locator::Id("run"))
        .await
        .map_err(|e| e.to_string())?
        .click()
        .await
        .map_err(|e| e.to_string())?;
    wait_until(
        client,
        "the second run to start",
        Duration::from_secs(20),
        "return document.querySelectorAll('.panel').length",
        |v| v.as_u64() == Some(3),
    )
    .await;
    wait_until(
        client,
        "the three methods to finish",
        Duration::from_secs(120),
        "return document.body.dataset.run === 'done' ? [...document.querySelectorAll('.panel')].map(p => p.dataset.done) : null",
        |v| v.as_array().is_some_and(|a| a.len() == 3),
    )
    .await;
    for m in ["monitoring", "periodic-switching", "salamah-ozguner"] {
        let text = client
            .find(Locator::Id(&format!("final-x-{m}")))
            .await
            .map_err(|e| e.to_string())?
            .text()
            .await
            .map_err(|e| e.to_string())?;
        let x: Vec<f64> = serde_json::from_str(&text).map_err(|e| format!("{m}: {text:?}: {e}"))?;
        eprintln!("{m}: final x {x:?}");
    }
    tokio::time::sleep(Duration::from_millis(400)).await;
    screenshot(client, &out.join("smesc-serve-compare.png")).await?;

    // A benchmark plant paced to real time: its plots name its quantities, the progress gives
    // the total, and Stop keeps the partial summary and the trace so far.
    stop_a_paced_benchmark_run(client, out).await?;
    open(client, SCENARIO).await?;

    // An objective typed into its field replaces a built-in map (the scenario would otherwise
    // give both, which does not load).
    client
        .execute(
            "const t = document.getElementById('toml'); \
             t.value = t.value.replace(/^objective = .*$/m, 'map = \"rosenbrock\"'); \
             t.dispatchEvent(new Event('input'));",
            vec![],
        )
        .await
        .map_err(|e| e.to_string())?;
    let objective = client
        .find(Locator::Id("f-objective"))
        .await
        .map_err(|e| e.to_string())?;
    objective.clear().await.map_err(|e| e.to_string())?;
    objective
        .send_keys("-(x1^2 + x2^2)")
        .await
        .map_err(|e| e.to_string())?;
    let checked = wait_until(
        client,
        "the objective to replace the map",
        Duration::from_secs(10),
        "const done = arguments[arguments.length - 1]; const toml = document.getElementById('toml').value; \
         fetch('/api/check', {method: 'POST', headers: {'content-type': 'application/json'}, \
           body: JSON.stringify({toml, file: 'edited.toml'})}).then(r => r.json().then(b => done([r.status, toml, b.error || null])));",
        |v| v[1].as_str().is_some_and(|t| t.contains("objective = \"-(x1^2 + x2^2)\"")),
    )
    .await;
    let toml = checked[1].as_str().unwrap_or("");
    if checked[0] != 200 || toml.contains("map = ") {
        return Err(format!(
            "after typing an objective over a built-in map the scenario does not load: {} ({}):\n{toml}",
            checked[0], checked[2]
        ));
    }

    the_optimum_follows_the_objective(client).await?;
    a_run_of_nan_measurements_warns(client, out).await?;
    the_history_lists_the_runs_and_draws_two_side_by_side(client, out).await?;
    Ok(())
}

/// The History view lists the runs made above, newest first, and draws two ticked ones side
/// by side from their traces.
async fn the_history_lists_the_runs_and_draws_two_side_by_side(
    client: &fantoccini::Client,
    out: &Path,
) -> Result<(), String> {
    click(client, "tab-history").await?;
    wait_until(
        client,
        "the history table",
        Duration::from_secs(20),
        "return document.body.dataset.history || ''",
        |v| v == "listed",
    )
    .await;
    let rows = client
        .execute(
            "return [...document.querySelectorAll('#history-rows tr')].map((r) => \
             [r.dataset.status, r.children[3].textContent, r.children[4].textContent])",
            vec![],
        )
        .await
        .map_err(|e| e.to_string())?;
    let rows = rows.as_array().cloned().unwrap_or_default();
    eprintln!(
        "history: {} runs, the newest {:?}",
        rows.len(),
        rows.first()
    );
    // ch. 2.8, three methods side by side, the stopped PV run, the NaN run, at least.
    if rows.len() < 6 || rows.iter().any(|r| r[0] != "complete") {
        return Err(format!("the history lists {rows:?}"));
    }
    // Tick the two newest runs that ran to their end with a result.
    client
        .execute(
            "const boxes = [...document.querySelectorAll('#history-rows tr')]\
               .filter((r) => r.children[4].textContent === 'end' && r.children[5].textContent !== '—')\
               .slice(0, 2)\
               .map((r) => r.querySelector('input'));\
             for (const b of boxes) b.click();",
            vec![],
        )
        .await
        .map_err(|e| e.to_string())?;
    wait_until(
        client,
        "two runs drawn side by side",
        Duration::from_secs(20),
        "return document.querySelectorAll('#history-panels .history-panel[data-drawn=true]').length",
        |v| v.as_u64() == Some(2),
    )
    .await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    // The first series' colour in the plots of both panels.
    let blue = ink(client, "#history-panels canvas", [0x1f, 0x77, 0xb4]).await;
    screenshot(client, &out.join("history.png")).await?;
    if blue < 200 {
        return Err(format!(
            "the history plots hold {blue} pixels of their first series"
        ));
    }
    Ok(())
}

/// Run, Stop and the status line lie within the 1400 x 1000 window, unscrolled.
async fn above_the_fold(client: &fantoccini::Client) -> Result<(), String> {
    let boxes = client
        .execute(
            "window.scrollTo(0, 0); return [window.innerWidth, window.innerHeight, \
             ...['run', 'stop', 'status'].map(id => { const r = document.getElementById(id).getBoundingClientRect(); \
             return [id, r.left, r.top, r.right, r.bottom]; })];",
            vec![],
        )
        .await
        .map_err(|e| e.to_string())?;
    let (w, h) = (
        boxes[0].as_f64().unwrap_or(0.0),
        boxes[1].as_f64().unwrap_or(0.0),
    );
    if !(1300.0..=1400.0).contains(&w) || !(850.0..=1000.0).contains(&h) {
        return Err(format!("the window is {w} x {h}, not about 1400 x 1000"));
    }
    for b in boxes.as_array().unwrap()[2..].iter() {
        let [left, top, right, bottom] = [1, 2, 3, 4].map(|i| b[i].as_f64().unwrap_or(f64::NAN));
        if !(left >= 0.0 && top >= 0.0 && right <= w && bottom <= h && bottom > top) {
            return Err(format!(
                "#{} at ({left}, {top})-({right}, {bottom}) is outside the {w} x {h} window",
                b[0]
            ));
        }
    }
    Ok(())
}

/// Opens a shipped scenario from the list (again, if it is open) and waits for its check.
async fn open(client: &fantoccini::Client, file: &str) -> Result<(), String> {
    client
        .execute(
            "const s = document.getElementById('scenario-select'); s.value = arguments[0]; \
             document.getElementById('status').textContent = 'opening'; \
             s.dispatchEvent(new Event('change'));",
            vec![json!(file)],
        )
        .await
        .map_err(|e| e.to_string())?;
    wait_until(
        client,
        &format!("{file} to load"),
        Duration::from_secs(10),
        "return document.getElementById('status').textContent",
        |v| v.as_str().unwrap_or("").starts_with("ready:"),
    )
    .await;
    Ok(())
}

/// Clicks Run and waits for the run to end; the final state of the page's body.
async fn run_to_end(client: &fantoccini::Client) -> Result<String, String> {
    client
        .execute("window.smesc.lastRun = null;", vec![])
        .await
        .map_err(|e| e.to_string())?;
    click(client, "run").await?;
    let state = wait_until(
        client,
        "the run to end",
        Duration::from_secs(120),
        "const r = window.smesc.lastRun; return r && r.ended ? document.body.dataset.run : null",
        |v| v.is_string(),
    )
    .await;
    Ok(state.as_str().unwrap_or("").to_string())
}

async fn text_of(client: &fantoccini::Client, id: &str) -> Result<String, String> {
    client
        .find(Locator::Id(id))
        .await
        .map_err(|e| format!("#{id}: {e}"))?
        .text()
        .await
        .map_err(|e| format!("#{id}: {e}"))
}

async fn type_into(client: &fantoccini::Client, id: &str, text: &str) -> Result<(), String> {
    let field = client
        .find(Locator::Id(id))
        .await
        .map_err(|e| format!("#{id}: {e}"))?;
    field.clear().await.map_err(|e| e.to_string())?;
    field.send_keys(text).await.map_err(|e| e.to_string())
}

async fn stop_a_paced_benchmark_run(client: &fantoccini::Client, out: &Path) -> Result<(), String> {
    open(client, "bench-pv.toml").await?;
    click(client, "pace-realtime").await?;
    click(client, "run").await?;
    let progress = wait_until(
        client,
        "the paced run to show samples",
        Duration::from_secs(20),
        "const r = window.smesc.lastRun; return document.body.dataset.run === 'running' && r.panels.length > 0 \
         && r.panels[0].data.t.length > 0 && r.panels[0].data.t[r.panels[0].data.t.length - 1] > 0.5 \
         ? document.getElementById('steps-monitoring').textContent : null",
        |v| v.is_string(),
    )
    .await;
    let progress = progress.as_str().unwrap_or("");
    let shown = progress
        .strip_prefix("t = ")
        .and_then(|p| p.split_once(" / 30 s ("))
        .and_then(|(t, pct)| {
            Some((
                t.parse::<f64>().ok()?,
                pct.strip_suffix("%)")?.parse::<u32>().ok()?,
            ))
        });
    match shown {
        Some((t, pct)) if t > 0.0 && t < 30.0 && pct == (100.0 * t / 30.0).floor() as u32 => {}
        _ => {
            return Err(format!(
                "progress {progress:?}: expected `t = T / 30 s (P%)`"
            ))
        }
    }
    // The PV module's plots are in its quantities: voltage in V, power in W.
    let labels = client
        .execute(
            "const c = window.smesc.lastRun.panels[0].charts; \
             return [...document.querySelectorAll('#panel-monitoring .u-title, #panel-monitoring .u-label')].map(e => e.textContent) \
             .concat(Object.values(c).flatMap(u => u.axes.map(a => a.label || '')));",
            vec![],
        )
        .await
        .map_err(|e| e.to_string())?;
    let labels: Vec<&str> = labels
        .as_array()
        .map(|a| a.iter().filter_map(Value::as_str).collect())
        .unwrap_or_default();
    for want in [
        "y = power (W) and the reference r",
        "power (W)",
        "voltage (V)",
        "t (s)",
        "x1 voltage (V)",
    ] {
        if !labels.contains(&want) {
            return Err(format!("the PV plots have no label {want:?}: {labels:?}"));
        }
    }
    screenshot(client, &out.join("smesc-serve-pv.png")).await?;
    click(client, "stop").await?;
    wait_until(
        client,
        "the stopped run to end and free its slot on the server",
        Duration::from_secs(10),
        "const done = arguments[arguments.length - 1]; fetch('/api/limits').then(r => r.json()).then(l => done([document.body.dataset.run, l.runs_in_progress, window.smesc.lastRun.ended]));",
        |v| v[0] == "stopped" && v[1] == 0 && v[2] == true,
    )
    .await;
    // The partial summary and the trace so far stay, and the trace downloads.
    let status = text_of(client, "status").await?;
    let steps = text_of(client, "steps-monitoring").await?;
    let final_x = text_of(client, "final-x-monitoring").await?;
    let kept = client
        .execute_async(
            "const done = arguments[arguments.length - 1]; const a = document.getElementById('csv-monitoring'); \
             if (a.hidden || !a.href) { done([a.hidden, a.href, document.getElementById('csv-note-monitoring').textContent]); } else { fetch(a.href).then(r => r.text()).then(t => done(t.trim().split('\\n').length)); }",
            vec![],
        )
        .await
        .map_err(|e| e.to_string())?;
    eprintln!("stopped: {status:?}; {steps:?}; final x {final_x}; trace rows {kept}");
    if !status.contains("stopped: its summary and trace so far are kept")
        || !steps.contains("(stopped at t = ")
        || serde_json::from_str::<Vec<f64>>(&final_x)
            .map(|x| x.len())
            .ok()
            != Some(1)
        || kept.as_u64().unwrap_or(0) < 50
    {
        return Err(format!(
            "a stopped run kept {status:?}, {steps:?}, final x {final_x:?}, {kept} trace lines"
        ));
    }
    click(client, "pace-fast").await
}

/// An objective typed into its field takes the scenario's optimum and description with it;
/// an optimum typed into its own field comes back in the error metrics.
async fn the_optimum_follows_the_objective(client: &fantoccini::Client) -> Result<(), String> {
    open(client, SCENARIO).await?;
    let objective = "-((x1-1)^2+(x2+0.5)^2)";
    type_into(client, "f-objective", objective).await?;
    let edited = wait_until(
        client,
        "the objective to reach the TOML",
        Duration::from_secs(10),
        "return [document.getElementById('toml').value, document.getElementById('f-optimum').value, \
         document.getElementById('scenario-description').textContent]",
        |v| v[0].as_str().is_some_and(|t| t.contains("objective = \"-((x1-1)^2+(x2+0.5)^2)\"")),
    )
    .await;
    let toml = edited[0].as_str().unwrap_or("");
    if toml.contains("optimum =") || toml.contains("description =") || edited[1] != "" {
        return Err(format!(
            "the old optimum or description stayed:\n{toml}\n{edited}"
        ));
    }
    if !edited[2]
        .as_str()
        .unwrap_or("")
        .starts_with("edited objective")
    {
        return Err(format!("the description still reads {}", edited[2]));
    }
    if run_to_end(client).await? != "done" {
        return Err(format!(
            "the edited run: {}",
            text_of(client, "status").await?
        ));
    }
    let x: Vec<f64> = serde_json::from_str(&text_of(client, "final-x-monitoring").await?)
        .map_err(|e| e.to_string())?;
    let error = text_of(client, "error-final-monitoring").await?;
    let reach = text_of(client, "reach-monitoring").await?;
    let marker = client
        .execute("return window.smesc.traj.info.optimum", vec![])
        .await
        .map_err(|e| e.to_string())?;
    eprintln!("edited objective, no optimum: final x {x:?}, error {error:?}, reach {reach:?}");
    let dist = ((x[0] - 1.0).powi(2) + (x[1] + 0.5).powi(2)).sqrt();
    if dist > 0.1 || error != "—" || reach != "— (no optimum given)" || !marker.is_null() {
        return Err(format!(
            "without an optimum: x {x:?} ({dist} from (1, -0.5)), error {error:?}, reach {reach:?}, marker {marker}"
        ));
    }
    type_into(client, "f-optimum", "1, -0.5").await?;
    wait_until(
        client,
        "the optimum to reach the TOML",
        Duration::from_secs(10),
        "return document.getElementById('toml').value",
        |v| {
            v.as_str()
                .is_some_and(|t| t.contains("optimum = [1, -0.5]"))
        },
    )
    .await;
    if run_to_end(client).await? != "done" {
        return Err(format!(
            "the run with an optimum: {}",
            text_of(client, "status").await?
        ));
    }
    let error: f64 = text_of(client, "error-final-monitoring")
        .await?
        .parse()
        .map_err(|e| format!("||x - x*||: {e}"))?;
    let reach = text_of(client, "reach-monitoring").await?;
    let marker = client
        .execute("return window.smesc.traj.info.optimum", vec![])
        .await
        .map_err(|e| e.to_string())?;
    eprintln!("with the optimum typed: error {error}, reach {reach:?}, marker {marker}");
    let marker_at: Option<Vec<f64>> = serde_json::from_value(marker.clone()).ok();
    if error >= 0.1 || !reach.ends_with(" s") || marker_at != Some(vec![1.0, -0.5]) {
        return Err(format!(
            "with x* = (1, -0.5): error {error}, reach {reach:?}, marker {marker}"
        ));
    }
    Ok(())
}

/// A run whose measurements are all NaN ends with a warning in its panel and the status line.
async fn a_run_of_nan_measurements_warns(
    client: &fantoccini::Client,
    out: &Path,
) -> Result<(), String> {
    open(client, SCENARIO).await?;
    type_into(client, "f-objective", "sqrt(x1) + x2").await?;
    wait_until(
        client,
        "the objective to reach the TOML",
        Duration::from_secs(10),
        "return document.getElementById('toml').value",
        |v| {
            v.as_str()
                .is_some_and(|t| t.contains("objective = \"sqrt(x1) + x2\""))
        },
    )
    .await;
    let state = run_to_end(client).await?;
    let status = text_of(client, "status").await?;
    let warning = text_of(client, "warn-monitoring").await?;
    let flagged = client
        .execute("return document.body.dataset.warn", vec![])
        .await
        .map_err(|e| e.to_string())?;
    eprintln!("NaN run: {state}: {status:?}; panel: {warning:?}");
    screenshot(client, &out.join("smesc-serve-nan.png")).await?;
    if !status.contains(
        "warning (monitoring): the measurement was not finite at 200000 of 200000 steps (100%)",
    ) || !warning.contains("warning: the measurement was not finite")
        || !warning.contains("the residual oscillation of y is undefined")
        || flagged != "true"
    {
        return Err(format!(
            "a NaN run reads {status:?} with the panel warning {warning:?}"
        ));
    }
    Ok(())
}
