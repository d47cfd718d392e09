//! The operator's console: live plants named on the server's command line (`--plant`,
//! `--plants FILE`), run by the loop engine of `smesc loop` (smesc-loop) with an operator's
//! [`LoopControl`], and streamed to the page.
//!
//! The page picks a plant by its name only: no request names a command or an address. One run
//! per plant at a time; it runs on a thread of its own, whatever the pages do, and its
//! samples are gathered (decimated) by a task that sends them, with the loop's status, to
//! every page that watches. The first page to start a run holds its control lease (a random
//! id); another page watches read-only until it takes control with an explicit request, which
//! ends the first page's lease.
//!
//! When the server keeps an archive, every run is a run folder of it (kind loop, made by
//! [`Archive::new_run`]), so the History lists it while it runs and once it has ended; a loop
//! run of the archive with a checkpoint can be resumed on a named plant
//! (`POST /api/plants/{name}/resume`), under the same lease rules as a start. Without an
//! archive, the runs go to folders of their own under the console's `out`.

use std::collections::hash_map::RandomState;
use std::collections::HashMap;
use std::convert::Infallible;
use std::hash::{BuildHasher, Hasher};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use axum::body::Bytes;
use axum::extract::{Path as UrlPath, State};
use axum::http::StatusCode;
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use futures_util::stream;
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};
use smesc_loop::{
    ControlStatus, LiveSample, Loop, LoopControl, LoopError, LoopOptions, Mode, OnStop, PlantInfo,
};
use smesc_sim::archive::{Archive, RunDir, Status, CHECKPOINT_FILE, RUNNING_FILE};
use smesc_sim::overrides::parse_assignment;
use smesc_sim::{Method, Scenario, ScenarioError};
use tokio::sync::{broadcast, oneshot};

use crate::catalog::PlantEntry;
use crate::error::ApiError;
use crate::requests::decode;
use crate::work::Work;

/// Samples kept per run for a page that opens later; past it, every other one is dropped and
/// the stride doubles.
const HISTORY: usize = 4000;
/// How often the samples and the status go out.
const BATCH_EVERY: Duration = Duration::from_millis(50);
/// A comment after this long without an event.
const HEARTBEAT: Duration = Duration::from_millis(500);
/// Events a slow page may fall behind by before it skips some.
const CHANNEL: usize = 256;
/// How long a shutdown waits for the live plants' safe stops.
const SHUTDOWN_WAIT: Duration = Duration::from_secs(15);

/// The live plants and their runs.
pub(crate) struct Console {
    plants: Vec<PlantEntry>,
    out: PathBuf,
    /// The server's archive: each run is a run folder of it.
    archive: Option<PathBuf>,
    runs: Mutex<HashMap<String, Arc<LiveRun>>>,
    next_id: AtomicU64,
    /// Set once the server shuts down: no new run starts.
    closing: AtomicBool,
    /// The server's blocking threads (shared with the rest of the server), which check a
    /// start's scenario and read a run to resume.
    work: Work,
}

impl std::fmt::Debug for Console {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Console")
            .field("plants", &self.plants)
            .field("out", &self.out)
            .field("archive", &self.archive)
            .finish_non_exhaustive()
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// A random id, for a lease.
fn random_id() -> String {
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    let word = |salt: u128| {
        let mut h = RandomState::new().build_hasher();
        h.write_u128(nanos ^ salt);
        h.finish()
    };
    format!("{:016x}{:016x}", word(1), word(2))
}

impl Console {
    pub(crate) fn new(
        plants: Vec<PlantEntry>,
        out: PathBuf,
        archive: Option<PathBuf>,
        work: Work,
    ) -> Self {
        Self {
            plants,
            out,
            archive,
            work,
            runs: Mutex::default(),
            next_id: AtomicU64::new(1),
            closing: AtomicBool::new(false),
        }
    }

    fn entry(&self, name: &str) -> Result<&PlantEntry, ApiError> {
        self.plants.iter().find(|p| p.name == name).ok_or_else(|| {
            ApiError::new(
                StatusCode::NOT_FOUND,
                format!("no plant named {name:?} on this server"),
                None,
            )
        })
    }

    /// Refuses a new run of plant `name` while the server shuts down or the plant has a live
    /// run.
    fn check_free(&self, name: &str) -> Result<(), ApiError> {
        if self.closing.load(Ordering::SeqCst) {
            return Err(ApiError::busy("the server is shutting down"));
        }
        if let Some(r) = lock(&self.runs).get(name) {
            if !r.done.load(Ordering::SeqCst) {
                return Err(ApiError::new(
                    StatusCode::CONFLICT,
                    format!("plant {name} has a live run ({}); stop it first", r.id),
                    None,
                ));
            }
        }
        Ok(())
    }

    fn run_of(&self, name: &str) -> Result<Arc<LiveRun>, ApiError> {
        self.entry(name)?;
        lock(&self.runs).get(name).cloned().ok_or_else(|| {
            ApiError::new(
                StatusCode::NOT_FOUND,
                format!("plant {name} has no run; start one"),
                None,
            )
        })
    }

    /// Asks every live plant to stop safely (the interrupt flag, as a signal does) and waits
    /// for their stops, at most [`SHUTDOWN_WAIT`]; returns how many were stopped.
    pub(crate) async fn shutdown(&self) -> usize {
        self.closing.store(true, Ordering::SeqCst);
        let live: Vec<Arc<LiveRun>> = lock(&self.runs)
            .values()
            .filter(|r| !r.done.load(Ordering::SeqCst))
            .cloned()
            .collect();
        for r in &live {
            r.interrupt.store(true, Ordering::SeqCst);
        }
        let start = Instant::now();
        while live.iter().any(|r| !r.done.load(Ordering::SeqCst)) && start.elapsed() < SHUTDOWN_WAIT
        {
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        live.len()
    }
}

/// One run of a plant.
struct LiveRun {
    id: u64,
    plant: String,
    scenario: String,
    method: Method,
    dir: PathBuf,
    /// The run's id in the archive, when it is a run folder of it.
    archive_id: Option<String>,
    /// The step a resumed run continued at.
    resumed_at: Option<u64>,
    control: Arc<LoopControl>,
    interrupt: Arc<AtomicBool>,
    /// The control lease and how many times it was taken.
    lease: Mutex<(String, u64)>,
    hello: Mutex<Value>,
    feed: Mutex<Feed>,
    /// `{summary}` or `{error}` once the loop has ended.
    outcome: Mutex<Option<Value>>,
    done: AtomicBool,
    started: Instant,
    /// Server-sent messages written to pages (all of them).
    messages: AtomicU64,
}

/// The samples kept for pages that open later, and the channel to those watching.
struct Feed {
    t: Vec<f64>,
    y: Vec<Option<f64>>,
    best: Vec<Option<f64>>,
    x: Vec<Vec<f64>>,
    fault: Vec<u8>,
    /// 1 for a sample taken with the inputs held or on the way to the best input.
    held: Vec<u8>,
    stride: u64,
    /// Samples seen (kept or not).
    seen: u64,
    tx: broadcast::Sender<(&'static str, Arc<String>)>,
}

/// Samples as the page plots them, one column each.
#[derive(Serialize)]
struct Columns<'a> {
    t: &'a [f64],
    y: &'a [Option<f64>],
    best: &'a [Option<f64>],
    x: &'a [Vec<f64>],
    fault: &'a [u8],
    held: &'a [u8],
}

impl Feed {
    fn new(n: usize) -> Self {
        Self {
            t: Vec::new(),
            y: Vec::new(),
            best: Vec::new(),
            x: vec![Vec::new(); n],
            fault: Vec::new(),
            held: Vec::new(),
            stride: 1,
            seen: 0,
            tx: broadcast::channel(CHANNEL).0,
        }
    }

    fn columns(&self) -> Columns<'_> {
        Columns {
            t: &self.t,
            y: &self.y,
            best: &self.best,
            x: &self.x,
            fault: &self.fault,
            held: &self.held,
        }
    }

    /// Keeps every `stride`-th sample of `samples`, returns those kept (to send).
    fn push(&mut self, samples: &[LiveSample]) -> Feed {
        let mut fresh = Feed::new(self.x.len());
        for s in samples {
            if self.seen % self.stride == 0 {
                for f in [&mut *self, &mut fresh] {
                    f.t.push(s.t);
                    f.y.push(s.y);
                    f.best.push(s.best_y);
                    for (col, v) in f.x.iter_mut().zip(&s.x) {
                        col.push(*v);
                    }
                    f.fault.push(u8::from(s.fault.is_some()));
                    f.held.push(u8::from(s.mode != Mode::Running));
                }
            }
            self.seen += 1;
            if self.t.len() > HISTORY {
                fn halve<T>(v: &mut Vec<T>) {
                    let mut i = 0;
                    v.retain(|_| {
                        i += 1;
                        i % 2 == 1
                    });
                }
                halve(&mut self.t);
                halve(&mut self.y);
                halve(&mut self.best);
                halve(&mut self.fault);
                halve(&mut self.held);
                self.x.iter_mut().for_each(halve);
                self.stride *= 2;
            }
        }
        fresh
    }
}

#[derive(Serialize)]
struct RunView<'a> {
    run: u64,
    plant: &'a str,
    scenario: &'a str,
    method: &'a str,
    /// Where the loop writes its trace, faults and summary.
    dir: String,
    /// The run's id in the archive (`GET /api/history/{id}`), when the server keeps one.
    archive_id: Option<&'a str>,
    /// The step a resumed run continued at; `null` for a fresh run.
    resumed_at: Option<u64>,
    hello: Value,
    status: StatusView,
    outcome: Option<Value>,
}

/// The loop's status, with what the console adds: the run's wall time, how many times the
/// control lease was taken (a page whose lease is older is read-only), and the messages sent.
#[derive(Serialize)]
struct StatusView {
    #[serde(flatten)]
    status: ControlStatus,
    wall_s: f64,
    lease_epoch: u64,
    messages: u64,
    dropped_samples: u64,
}

impl LiveRun {
    fn status(&self) -> StatusView {
        StatusView {
            status: self.control.status(),
            wall_s: self.started.elapsed().as_secs_f64(),
            lease_epoch: lock(&self.lease).1,
            messages: self.messages.load(Ordering::Relaxed),
            dropped_samples: self.control.dropped_samples(),
        }
    }

    fn view(&self) -> RunView<'_> {
        RunView {
            run: self.id,
            plant: &self.plant,
            scenario: &self.scenario,
            method: self.method.name(),
            dir: self.dir.display().to_string(),
            archive_id: self.archive_id.as_deref(),
            resumed_at: self.resumed_at,
            hello: lock(&self.hello).clone(),
            status: self.status(),
            outcome: lock(&self.outcome).clone(),
        }
    }

    fn check_lease(&self, lease: &str) -> Result<(), ApiError> {
        if lock(&self.lease).0 != lease {
            return Err(ApiError::new(
                StatusCode::FORBIDDEN,
                format!(
                    "another page holds the control of plant {}; take control first",
                    self.plant
                ),
                Some("lease"),
            ));
        }
        Ok(())
    }

    /// The pump: every [`BATCH_EVERY`], the new samples and the status to every page; the
    /// `end` event once the loop has stopped.
    async fn pump(self: Arc<Self>) {
        loop {
            tokio::time::sleep(BATCH_EVERY).await;
            // Read before draining: the samples drained after it include the last ones.
            let done = self.done.load(Ordering::SeqCst);
            let samples = self.control.drain_samples();
            let status = event_text(&self.status());
            let mut feed = lock(&self.feed);
            if !samples.is_empty() {
                let fresh = feed.push(&samples);
                let _ = feed
                    .tx
                    .send(("samples", Arc::new(event_text(&fresh.columns()))));
            }
            let _ = feed.tx.send(("status", Arc::new(status)));
            if done {
                let _ = feed.tx.send(("end", Arc::new(event_text(&self.view()))));
                return;
            }
        }
    }
}

fn event_text(data: &impl Serialize) -> String {
    serde_json::to_string(data).unwrap_or_else(|e| json!({ "error": e.to_string() }).to_string())
}

fn hello_json(info: &PlantInfo) -> Value {
    let finite =
        |v: &[f64]| -> Vec<Option<f64>> { v.iter().map(|x| x.is_finite().then_some(*x)).collect() };
    json!({
        "name": info.name,
        "endpoint": info.endpoint,
        "inputs": info.inputs,
        "values": info.values,
        "lower": finite(&info.lower),
        "upper": finite(&info.upper),
        "units": info.units,
    })
}

/// What the page sends to start a run.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct StartRequest {
    /// The scenario, as TOML text.
    toml: String,
    /// Its name in messages.
    #[serde(default)]
    file: Option<String>,
    /// A method other than the scenario's.
    #[serde(default)]
    method: Option<String>,
    /// `KEY=VALUE` overrides, as `--set` takes them.
    #[serde(default)]
    sets: Vec<String>,
    /// Per input, a lower bound at or above the scenario's (`null`: the scenario's).
    #[serde(default)]
    lower: Option<Vec<Option<f64>>>,
    /// Per input, an upper bound at or below the scenario's.
    #[serde(default)]
    upper: Option<Vec<Option<f64>>>,
    /// Per input, a rate limit at or below the scenario's.
    #[serde(default)]
    max_rate: Option<Vec<Option<f64>>>,
    /// `last`, `best` or `initial`: where a stop other than the operator's leaves the plant.
    #[serde(default)]
    on_stop: Option<String>,
}

/// `[loop]` keys that say where the plant is or where files go: the server decides them
/// (`loop.plant` is a connector's table: a device's address, with all its keys).
const SERVER_KEYS: [&str; 5] = [
    "loop.plant_cmd",
    "loop.connect",
    "loop.out",
    "loop.plant_log",
    "loop.plant",
];

fn loop_error(e: LoopError) -> ApiError {
    match e {
        LoopError::Scenario(s) | LoopError::ScenarioFile(s) => ApiError::from(s),
        other => ApiError::unprocessable(other.to_string(), None),
    }
}

impl StartRequest {
    /// The scenario the run uses: the text, the method, the sets, the bounds tightened.
    fn scenario(self) -> Result<Scenario, ApiError> {
        let file = self.file.unwrap_or_else(|| "scenario.toml".into());
        let table: toml::Table = self.toml.parse().unwrap_or_default();
        let in_table = |key: &str| {
            let (t, k) = key.split_once('.').unwrap_or_default();
            table
                .get(t)
                .and_then(toml::Value::as_table)
                .is_some_and(|l| l.contains_key(k))
        };
        let mut sets = Vec::new();
        for text in &self.sets {
            let (key, value) = parse_assignment(text)
                .map_err(|m| ApiError::unprocessable(format!("sets: {m}"), Some("sets")))?;
            sets.push((key, value));
        }
        for key in SERVER_KEYS {
            let names = |k: &String| {
                k == key
                    || k.strip_prefix(key)
                        .is_some_and(|rest| rest.starts_with('.'))
            };
            if in_table(key) || sets.iter().any(|(k, _)| names(k)) {
                return Err(ApiError::unprocessable(
                    format!(
                        "{file}: key `{key}`: set by the server for a live plant; remove it \
                         (the plant is chosen by its name, the output folder by the server)"
                    ),
                    Some(key),
                ));
            }
        }
        if let Some(m) = &self.method {
            sets.push(("controller.method".into(), toml::Value::String(m.clone())));
        }
        if let Some(to) = &self.on_stop {
            sets.push(("loop.on_stop".into(), toml::Value::String(to.clone())));
        }
        let mut scenario = Scenario::from_toml(&self.toml, &file).map_err(ApiError::from)?;
        if !sets.is_empty() {
            scenario = scenario.with_overrides(&sets).map_err(ApiError::from)?;
        }
        let n = scenario.inputs();
        let limits = scenario
            .input_limits(scenario.method)
            .map_err(ApiError::from)?;
        let (lo, hi, rate) = match &limits {
            Some(l) => (
                l.lower.clone(),
                l.upper.clone(),
                l.max_rate.clone().unwrap_or_else(|| vec![f64::INFINITY; n]),
            ),
            None => (
                vec![f64::NEG_INFINITY; n],
                vec![f64::INFINITY; n],
                vec![f64::INFINITY; n],
            ),
        };
        let mut tightened = Vec::new();
        let tighten = |key: &str,
                       asked: &Option<Vec<Option<f64>>>,
                       ours: &[f64],
                       allowed: &dyn Fn(f64, f64) -> bool,
                       words: &str|
         -> Result<Option<toml::Value>, ApiError> {
            let Some(asked) = asked else {
                return Ok(None);
            };
            if asked.len() != n {
                return Err(ApiError::unprocessable(
                    format!("{key}: {} values for {n} inputs", asked.len()),
                    Some(key),
                ));
            }
            let mut out = Vec::with_capacity(n);
            for (i, (a, o)) in asked.iter().zip(ours).enumerate() {
                let v = a.unwrap_or(*o);
                if v.is_nan() || !allowed(v, *o) {
                    return Err(ApiError::unprocessable(
                        format!(
                            "{key}[{i}]: the operator may only tighten the scenario's limits: \
                             {words} {o}, got {v}"
                        ),
                        Some(key),
                    ));
                }
                out.push(toml::Value::Float(v));
            }
            Ok(Some(toml::Value::Array(out)))
        };
        if let Some(v) = tighten(
            "controller.lower",
            &self.lower,
            &lo,
            &|v, o| v >= o && v < f64::INFINITY,
            "must be at or above",
        )? {
            tightened.push(("controller.lower".to_string(), v));
        }
        if let Some(v) = tighten(
            "controller.upper",
            &self.upper,
            &hi,
            &|v, o| v <= o && v > f64::NEG_INFINITY,
            "must be at or below",
        )? {
            tightened.push(("controller.upper".to_string(), v));
        }
        if let Some(v) = tighten(
            "controller.max_rate",
            &self.max_rate,
            &rate,
            &|v, o| v <= o && v > 0.0,
            "must be > 0 and at or below",
        )? {
            tightened.push(("controller.max_rate".to_string(), v));
        }
        if !tightened.is_empty() {
            scenario = scenario
                .with_overrides(&tightened)
                .map_err(|e: ScenarioError| ApiError::from(e))?;
        }
        Ok(scenario)
    }
}

#[derive(Serialize)]
struct Listed {
    name: String,
    address: String,
    run: Option<Value>,
}

/// `GET /api/plants`: the plants the server may run, and each one's run if it has one.
async fn list(State(console): State<Arc<Console>>) -> Json<Vec<Listed>> {
    let runs = lock(&console.runs).clone();
    Json(
        console
            .plants
            .iter()
            .map(|p| Listed {
                name: p.name.clone(),
                address: p.address.clone(),
                run: runs.get(&p.name).map(|r| {
                    json!({
                        "run": r.id,
                        "scenario": r.scenario,
                        "method": r.method,
                        "stopped": r.done.load(Ordering::SeqCst),
                    })
                }),
            })
            .collect(),
    )
}

#[derive(Serialize)]
struct Started {
    run: u64,
    lease: String,
    #[serde(flatten)]
    view: Value,
}

/// The folder a console run writes to, and what becomes of it when the loop ends.
enum Folder {
    /// A run folder made in the archive for this run: finished when the loop ends, removed
    /// when the plant never answered.
    Made(RunDir),
    /// A run folder of the archive that a resumed run writes to again: its running marker
    /// goes when the loop ends.
    Reopened(PathBuf),
    /// A folder of its own under the console's `out` (the server keeps no archive).
    Plain,
}

impl Folder {
    fn id(&self) -> Option<String> {
        match self {
            Self::Made(d) => Some(d.id().to_string()),
            Self::Reopened(p) => p.file_name().map(|n| n.to_string_lossy().into_owned()),
            Self::Plain => None,
        }
    }

    /// The loop has ended: the folder is listed as what its files say.
    fn finish(self) {
        match self {
            Self::Made(d) => d.finish(),
            Self::Reopened(p) => {
                let _ = std::fs::remove_file(p.join(RUNNING_FILE));
            }
            Self::Plain => {}
        }
    }

    /// The loop never ran (the plant did not answer).
    fn abandon(self) {
        match self {
            Self::Made(d) => d.discard(),
            other => other.finish(),
        }
    }
}

/// The file in a console run's folder that names the plant it ran on.
const CONSOLE_FILE: &str = "console.json";

/// The console's plant a run of the archive ran on (its `console.json`), if the console ran it.
pub(crate) fn console_plant(dir: &Path) -> Option<String> {
    let text = std::fs::read_to_string(dir.join(CONSOLE_FILE)).ok()?;
    let v: Value = serde_json::from_str(&text).ok()?;
    v["plant"].as_str().map(str::to_string)
}

fn warn_unarchived(e: &dyn std::fmt::Display) {
    eprintln!("smesc serve: warning: the console run is not archived: {e}");
}

/// A run folder of the archive at `root` for a console run of `scenario` on plant `plant`;
/// `None`, with a warning, when it cannot be made (the run then goes to the console's `out`).
fn archive_folder(root: &Path, scenario: &Scenario, plant: &str) -> Option<RunDir> {
    let made = Archive::open(root)
        .and_then(|a| a.new_run(SystemTime::now(), &scenario.name, scenario.method.name()));
    match made {
        Ok(d) => {
            let marker = json!({ "plant": plant }).to_string();
            if let Err(e) = std::fs::write(d.path().join(CONSOLE_FILE), marker) {
                warn_unarchived(&e);
                d.discard();
                return None;
            }
            Some(d)
        }
        Err(e) => {
            warn_unarchived(&e);
            None
        }
    }
}

/// `POST /api/plants/{name}/start`: checks the scenario, opens the session with the plant
/// (its handshake), and runs the loop on a thread of its own; answers once the plant has
/// answered the handshake, with the control lease.
async fn start(
    State(console): State<Arc<Console>>,
    UrlPath(name): UrlPath<String>,
    body: Bytes,
) -> Result<Json<Started>, ApiError> {
    let entry = console.entry(&name)?.clone();
    console.check_free(&name)?;
    let id = console.next_id.fetch_add(1, Ordering::Relaxed);
    let stamp = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let plain = console.out.join(format!("{name}-{stamp}-{id}"));
    let control = Arc::new(LoopControl::new());
    let interrupt = Arc::new(AtomicBool::new(false));
    let mut options = LoopOptions {
        out: None,
        overwrite: false,
        interrupt: Some(Arc::clone(&interrupt)),
        control: Some(Arc::clone(&control)),
        ..LoopOptions::default()
    };
    let archive = console.archive.clone();
    let plant = name.clone();
    let (lp, folder) = console
        .work
        .run("checking the scenario", move |_| {
            let scenario = decode::<StartRequest>(&body)?.scenario()?;
            let made = archive
                .as_deref()
                .and_then(|root| archive_folder(root, &scenario, &plant));
            options.out = Some(made.as_ref().map_or(plain, |d| d.path().to_path_buf()));
            match Loop::new(scenario, options) {
                Ok(lp) => Ok((lp, made.map_or(Folder::Plain, Folder::Made))),
                Err(e) => {
                    if let Some(d) = made {
                        d.discard();
                    }
                    Err(loop_error(e))
                }
            }
        })
        .await?;
    launch(&console, &name, &entry, id, lp, folder, control, interrupt).await
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ResumeRequest {
    /// The id of a loop run of the archive, as `GET /api/history` lists it.
    run: String,
}

/// `POST /api/plants/{name}/resume`: continues a loop run of the archive from its checkpoint
/// on this plant (`Loop::resume`: the inputs ramp in at the rate limits from where the plant
/// is), writing on in the run's folder; answers as a start does, with the control lease.
async fn resume(
    State(console): State<Arc<Console>>,
    UrlPath(name): UrlPath<String>,
    body: Bytes,
) -> Result<Json<Started>, ApiError> {
    let entry = console.entry(&name)?.clone();
    console.check_free(&name)?;
    let req: ResumeRequest = decode(&body)?;
    let Some(root) = console.archive.clone() else {
        return Err(ApiError::new(
            StatusCode::NOT_FOUND,
            "this server keeps no archive: no run to resume",
            Some("run"),
        ));
    };
    let id = console.next_id.fetch_add(1, Ordering::Relaxed);
    let control = Arc::new(LoopControl::new());
    let interrupt = Arc::new(AtomicBool::new(false));
    let options = LoopOptions {
        interrupt: Some(Arc::clone(&interrupt)),
        control: Some(Arc::clone(&control)),
        ..LoopOptions::default()
    };
    let plant = name.clone();
    let (lp, folder) = console
        .work
        .run("reading the run to resume", move |_| {
            let run = req.run;
            let conflict = |m: String| ApiError::new(StatusCode::CONFLICT, m, Some("run"));
            let archive = Archive::open(&root).map_err(|e| ApiError::internal(e.to_string()))?;
            let e = archive.get(&run).map_err(|_| {
                ApiError::new(
                    StatusCode::NOT_FOUND,
                    format!("run: no run {run:?} in the archive"),
                    Some("run"),
                )
            })?;
            if e.status == Status::Running {
                return Err(conflict(format!("run {run}: it is still running")));
            }
            if e.checkpoint.is_none() {
                return Err(conflict(format!(
                    "run {run}: it has no {CHECKPOINT_FILE}; only a loop run can be resumed"
                )));
            }
            if let Some(other) = console_plant(&e.path).filter(|p| *p != plant) {
                return Err(conflict(format!(
                    "run {run}: it ran on plant {other}, not {plant}; resume it there"
                )));
            }
            let lp = Loop::resume(&e.path, &[], options).map_err(loop_error)?;
            std::fs::write(
                e.path.join(RUNNING_FILE),
                format!("{}\n", std::process::id()),
            )
            .map_err(|err| ApiError::internal(format!("{}: {err}", e.path.display())))?;
            Ok((lp, Folder::Reopened(e.path)))
        })
        .await?;
    launch(&console, &name, &entry, id, lp, folder, control, interrupt).await
}

/// Claims plant `name` for the loop `lp` (its folder `folder`), opens the session with the
/// plant, and runs the loop on a thread of its own; answers once the plant has answered the
/// handshake, with the control lease.
#[allow(clippy::too_many_arguments)]
async fn launch(
    console: &Console,
    name: &str,
    entry: &PlantEntry,
    id: u64,
    lp: Loop,
    folder: Folder,
    control: Arc<LoopControl>,
    interrupt: Arc<AtomicBool>,
) -> Result<Json<Started>, ApiError> {
    let endpoint = match entry.endpoint() {
        Ok(e) => e,
        Err(e) => {
            folder.abandon();
            return Err(ApiError::internal(e));
        }
    };
    let n = lp.scenario().inputs();
    let lease = random_id();
    let run = Arc::new(LiveRun {
        id,
        plant: name.to_string(),
        scenario: lp.scenario().name.clone(),
        method: lp.scenario().method,
        dir: lp.dir().to_path_buf(),
        archive_id: folder.id(),
        resumed_at: lp.resumes_at(),
        control,
        interrupt,
        lease: Mutex::new((lease.clone(), 1)),
        hello: Mutex::new(Value::Null),
        feed: Mutex::new(Feed::new(n)),
        outcome: Mutex::new(None),
        done: AtomicBool::new(false),
        started: Instant::now(),
        messages: AtomicU64::new(0),
    });
    {
        // Claimed before the handshake, so that two starts cannot both open the plant, nor
        // two plants write on in one folder.
        let mut runs = lock(&console.runs);
        let live = |r: &Arc<LiveRun>| !r.done.load(Ordering::SeqCst);
        let sharing = runs.values().find(|r| live(r) && r.dir == run.dir);
        let refusal = if let Some(r) = sharing {
            Some(format!(
                "plant {} is running on in that run's folder",
                r.plant
            ))
        } else if runs.get(name).is_some_and(live) {
            Some(format!("plant {name} has a live run; stop it first"))
        } else {
            None
        };
        if let Some(m) = refusal {
            // A folder another run writes in is not this run's to close.
            if sharing.is_none() {
                folder.abandon();
            }
            return Err(ApiError::new(StatusCode::CONFLICT, m, None));
        }
        runs.insert(name.to_string(), Arc::clone(&run));
    }
    let (tx, rx) = oneshot::channel::<Result<(), String>>();
    let looping = Arc::clone(&run);
    std::thread::spawn(move || {
        let run = looping;
        match lp.connect(Some(endpoint)) {
            Err(e) => {
                folder.abandon();
                *lock(&run.outcome) = Some(json!({ "error": e.to_string() }));
                run.done.store(true, Ordering::SeqCst);
                let _ = tx.send(Err(e.to_string()));
            }
            Ok((connection, info)) => {
                *lock(&run.hello) = hello_json(&info);
                let _ = tx.send(Ok(()));
                let outcome = match lp.run(connection, info) {
                    Ok(report) => json!({ "summary": report.summary }),
                    Err(e) => json!({ "error": e.to_string() }),
                };
                folder.finish();
                *lock(&run.outcome) = Some(outcome);
                run.done.store(true, Ordering::SeqCst);
            }
        }
    });
    // The pump runs whatever becomes of this request (a page that leaves during the
    // handshake leaves a run that others can watch); it ends with the loop.
    tokio::spawn(Arc::clone(&run).pump());
    match rx.await {
        Ok(Ok(())) => {}
        Ok(Err(e)) => {
            lock(&console.runs).remove(name);
            return Err(ApiError::new(
                StatusCode::BAD_GATEWAY,
                format!("plant {name}: {e}"),
                None,
            ));
        }
        Err(_) => return Err(ApiError::internal("the loop's thread ended")),
    }
    let view = serde_json::to_value(run.view()).unwrap_or(Value::Null);
    Ok(Json(Started {
        run: id,
        lease,
        view,
    }))
}

/// `GET /api/plants/{name}/run`: the plant's run: its hello, status and outcome.
async fn view(
    State(console): State<Arc<Console>>,
    UrlPath(name): UrlPath<String>,
) -> Result<Response, ApiError> {
    let run = console.run_of(&name)?;
    let view = run.view();
    Ok(Json(view).into_response())
}

/// `GET /api/plants/{name}/events`: a `text/event-stream` of the plant's run: `run` (as
/// `GET .../run`), `samples` (everything kept so far, then each new batch), `status`, and
/// `end` once the loop has stopped.
async fn events(
    State(console): State<Arc<Console>>,
    UrlPath(name): UrlPath<String>,
) -> Result<Response, ApiError> {
    let run = console.run_of(&name)?;
    let (first, rx) = {
        let feed = lock(&run.feed);
        let mut first = vec![
            ("run", event_text(&run.view())),
            ("samples", event_text(&feed.columns())),
            ("status", event_text(&run.status())),
        ];
        if run.done.load(Ordering::SeqCst) && lock(&run.outcome).is_some() {
            first.push(("end", event_text(&run.view())));
        }
        (first, feed.tx.subscribe())
    };
    let ended = first.iter().any(|(n, _)| *n == "end");
    let counter = Arc::clone(&run);
    let head = stream::iter(first.into_iter().map(|(n, d)| (n, Arc::new(d))));
    let tail = stream::unfold((rx, ended), |(mut rx, ended)| async move {
        if ended {
            return None;
        }
        loop {
            match rx.recv().await {
                Ok((n, d)) => return Some(((n, d), (rx, n == "end"))),
                Err(broadcast::error::RecvError::Lagged(_)) => continue,
                Err(broadcast::error::RecvError::Closed) => return None,
            }
        }
    });
    use futures_util::StreamExt;
    let events = head.chain(tail).map(move |(n, d)| {
        counter.messages.fetch_add(1, Ordering::Relaxed);
        Ok::<_, Infallible>(Event::default().event(n).data(d.as_str()))
    });
    Ok(Sse::new(events)
        .keep_alive(KeepAlive::new().interval(HEARTBEAT))
        .into_response())
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ControlRequest {
    lease: String,
    /// `pause`, `resume`, `go-to-best` or `stop`.
    action: String,
    /// For `stop`: `last` (default), `best` or `initial`.
    #[serde(default)]
    to: Option<String>,
}

/// `POST /api/plants/{name}/control`: pause, resume, go to the best input, or stop, for the
/// page that holds the lease.
async fn control(
    State(console): State<Arc<Console>>,
    UrlPath(name): UrlPath<String>,
    body: Bytes,
) -> Result<Response, ApiError> {
    let run = console.run_of(&name)?;
    let req: ControlRequest = decode(&body)?;
    run.check_lease(&req.lease)?;
    if run.done.load(Ordering::SeqCst) || run.control.status().stopped {
        return Err(ApiError::new(
            StatusCode::CONFLICT,
            format!("the run of plant {name} has stopped"),
            None,
        ));
    }
    let c = &run.control;
    match req.action.as_str() {
        "pause" => c.pause(),
        "resume" => c.resume(),
        "go-to-best" => c.go_to_best(),
        "stop" => {
            let to = match req.to.as_deref().unwrap_or("last") {
                "last" => OnStop::Last,
                "best" => OnStop::Best,
                "initial" => OnStop::Initial,
                other => {
                    return Err(ApiError::unprocessable(
                        format!("to: {other:?}: expected one of \"last\", \"best\", \"initial\""),
                        Some("to"),
                    ))
                }
            };
            c.stop(to);
        }
        other => {
            return Err(ApiError::unprocessable(
                format!(
                    "action: {other:?}: expected one of \"pause\", \"resume\", \"go-to-best\", \"stop\""
                ),
                Some("action"),
            ))
        }
    }
    Ok(Json(run.status()).into_response())
}

/// `POST /api/plants/{name}/lease`: takes the control of the run (the page that held it is
/// read-only from then on); answers the new lease.
async fn take_lease(
    State(console): State<Arc<Console>>,
    UrlPath(name): UrlPath<String>,
) -> Result<Response, ApiError> {
    let run = console.run_of(&name)?;
    let lease = random_id();
    let epoch = {
        let mut l = lock(&run.lease);
        l.0.clone_from(&lease);
        l.1 += 1;
        l.1
    };
    Ok(Json(json!({ "lease": lease, "lease_epoch": epoch })).into_response())
}

/// The console's routes, on its own state, merged into the server's router.
pub(crate) fn routes<S>(console: Arc<Console>) -> Router<S> {
    Router::new()
        .route("/api/plants", get(list))
        .route("/api/plants/{name}/start", post(start))
        .route("/api/plants/{name}/resume", post(resume))
        .route("/api/plants/{name}/run", get(view))
        .route("/api/plants/{name}/events", get(events))
        .route("/api/plants/{name}/control", post(control))
        .route("/api/plants/{name}/lease", post(take_lease))
        .with_state(console)
}
