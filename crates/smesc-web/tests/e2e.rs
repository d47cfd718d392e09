//! End to end in a real browser: serve the page, drive headless Chromium through WebDriver
//! (chromedriver), run the thesis ch. 2.8 example from the page, and check from the page that it
//! converged and that the plots were drawn. Saves a screenshot to `target/e2e/smesc-serve.png`.
//!
//! Needs `chromium` and `chromedriver` (Debian: `apt-get install -y chromium chromium-driver`);
//! `SMESC_CHROMEDRIVER` and `SMESC_CHROMIUM` override their paths. Without them the test fails
//! under CI (`CI=true`, where `.ci/run` installs them); elsewhere it says loudly that it was
//! skipped, so `cargo test --workspace` works on a fresh machine. `SMESC_SKIP_BROWSER=1` skips
//! it everywhere.

use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use fantoccini::{ClientBuilder, Locator};
use serde_json::{json, Value};
use smesc_web::{ServeOptions, Server};

const SCENARIO: &str = "thesis-fig-2.8.toml";
/// The optimum of eq. (2.39).
const OPTIMUM: [f64; 2] = [0.0, 0.0];

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace().join("target"))
}

fn find_program(var: &str, candidates: &[&str]) -> Option<PathBuf> {
    if let Some(p) = std::env::var_os(var) {
        let p = PathBuf::from(p);
        return p.is_file().then_some(p);
    }
    let path = std::env::var_os("PATH").unwrap_or_default();
    for name in candidates {
        let p = Path::new(name);
        if p.is_absolute() && p.is_file() {
            return Some(p.to_path_buf());
        }
        for dir in std::env::split_paths(&path) {
            if dir.join(name).is_file() {
                return Some(dir.join(name));
            }
        }
    }
    None
}

/// The chromedriver process, ended when the test ends however it ends.
struct Driver(Child);

impl Drop for Driver {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A fresh Chromium profile, removed when the test ends however it ends.
struct TempDir(PathBuf);

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn start_driver(chromedriver: &Path, log: &Path) -> (Driver, u16) {
    let port = free_port();
    let child = Command::new(chromedriver)
        .arg(format!("--port={port}"))
        .arg(format!("--log-path={}", log.display()))
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {}: {e}", chromedriver.display()));
    let driver = Driver(child);
    let addr = SocketAddr::from(([127, 0, 0, 1], port));
    let deadline = Instant::now() + Duration::from_secs(20);
    while TcpStream::connect_timeout(&addr, Duration::from_millis(200)).is_err() {
        assert!(
            Instant::now() < deadline,
            "chromedriver did not listen on port {port} within 20 s (log: {})",
            log.display()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    (driver, port)
}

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
    let skip = std::env::var("SMESC_SKIP_BROWSER").is_ok_and(|v| v == "1")
        || !std::env::var("CI").is_ok_and(|v| v == "true");
    let chromedriver = find_program(
        "SMESC_CHROMEDRIVER",
        &["/usr/bin/chromedriver", "chromedriver"],
    );
    let chromium = find_program(
        "SMESC_CHROMIUM",
        &["/usr/bin/chromium", "chromium", "chromium-browser"],
    );
    let (chromedriver, chromium) = match (chromedriver, chromium) {
        (Some(d), Some(c)) => (d, c),
        _ if skip => {
            eprintln!(
                "SKIPPED: the browser test of `smesc serve` needs chromium and chromedriver \
                 (apt-get install -y chromium chromium-driver); CI installs them and runs it"
            );
            return;
        }
        (d, c) => panic!(
            "the browser test needs chromium and chromedriver (found chromedriver: {d:?}, chromium: {c:?}); \
             install them with `apt-get install -y chromium chromium-driver`, point SMESC_CHROMEDRIVER / \
             SMESC_CHROMIUM at them, or set SMESC_SKIP_BROWSER=1 to skip this test"
        ),
    };
    let started = Instant::now();
    let out = target_dir().join("e2e");
    std::fs::create_dir_all(&out).unwrap();
    // Chromium writes its DevTools port file under the canonical profile path.
    let out = out.canonicalize().unwrap();

    let server = Server::bind(ServeOptions {
        host: "127.0.0.1".parse().unwrap(),
        port: 0,
        scenarios_dir: workspace().join("scenarios"),
        ..ServeOptions::default()
    })
    .await
    .unwrap();
    let url = server.url();
    tokio::spawn(server.run());

    let (_driver, port) = start_driver(&chromedriver, &out.join("chromedriver.log"));
    let profile = TempDir(out.join(format!("chromium-profile-{}", std::process::id())));
    let _ = std::fs::remove_dir_all(&profile.0);
    let mut caps = serde_json::Map::new();
    caps.insert(
        "goog:chromeOptions".into(),
        json!({
            "binary": chromium,
            "args": [
                "--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                format!("--user-data-dir={}", profile.0.display()),
                "--disable-background-networking", "--disable-component-update", "--disable-sync",
                "--no-first-run", "--window-size=1680,1400",
            ],
        }),
    );
    let client = ClientBuilder::new(hyper_util::client::legacy::connect::HttpConnector::new())
        .capabilities(caps)
        .connect(&format!("http://127.0.0.1:{port}"))
        .await
        .expect("a WebDriver session with headless chromium");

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

    // A run paced to real time, stopped from the page: the server cancels it.
    for id in ["pace-realtime", "run"] {
        click(client, id).await?;
    }
    wait_until(
        client,
        "the paced run to show samples",
        Duration::from_secs(20),
        "const r = window.smesc.lastRun; return document.body.dataset.run === 'running' && r.panels.length > 0 && r.panels[0].data.t.length > 0",
        |v| v.as_bool() == Some(true),
    )
    .await;
    click(client, "stop").await?;
    wait_until(
        client,
        "the stopped run to free its slot on the server",
        Duration::from_secs(10),
        "const done = arguments[arguments.length - 1]; fetch('/api/limits').then(r => r.json()).then(l => done([document.body.dataset.run, l.runs_in_progress]));",
        |v| v[0] == "stopped" && v[1] == 0,
    )
    .await;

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
    Ok(())
}

async fn screenshot(client: &fantoccini::Client, path: &Path) -> Result<(), String> {
    let png = client.screenshot().await.map_err(|e| e.to_string())?;
    std::fs::write(path, png).map_err(|e| e.to_string())?;
    eprintln!("screenshot: {}", path.display());
    Ok(())
}

async fn click(client: &fantoccini::Client, id: &str) -> Result<(), String> {
    client
        .find(Locator::Id(id))
        .await
        .map_err(|e| format!("#{id}: {e}"))?
        .click()
        .await
        .map_err(|e| format!("#{id}: {e}"))
}
