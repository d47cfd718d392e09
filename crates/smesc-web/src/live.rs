//! A live run: each method simulates on a blocking thread of its own and streams decimated
//! samples to the page as Server-Sent Events. The stream holds a guard that raises the run's
//! cancel flag when it is dropped (the page went away: closed, reloaded, or a reply left unread
//! past the write timeout); *Stop* raises the same flag through `POST /api/runs/{id}/stop`
//! with the stream still open, which then carries the summaries so far and the `end` event,
//! and the trace so far is kept; the simulator checks the flag every step, so the run
//! stops within a step whatever its `record_every`. A heartbeat comment goes out when nothing
//! else does, so that a client that closed its connection is noticed by the next write.

use std::convert::Infallible;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime};

use axum::body::Bytes;
use axum::http::StatusCode;
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use futures_util::stream;
use serde::Serialize;
use smesc_sim::{run_cancellable, EndState, Method, RunOptions, Sample, Scenario, Summary, Trace};
use tokio::sync::mpsc;

use crate::error::ApiError;
use crate::history::Record;
use crate::requests::{decode, ScenarioInfo, ScenarioRequest};
use crate::state::{AppState, TRACE_RUN_VALUES};

/// At most about this many points per plot and method.
const MAX_POINTS: u64 = 3000;
/// Samples go out in batches at most this often.
const BATCH_EVERY: Duration = Duration::from_millis(50);
/// A comment goes out after this long without an event: a closed connection then fails a
/// write, and the run is cancelled, within about two heartbeats.
const HEARTBEAT: Duration = Duration::from_millis(25);
/// Events waiting for a slow page; a full channel holds the simulation back.
const CHANNEL: usize = 64;

/// Decimated samples of one method since the last batch.
#[derive(Serialize)]
struct Batch {
    /// Index of the method in the run's list.
    m: usize,
    t: Vec<f64>,
    y: Vec<f64>,
    r: Vec<f64>,
    e: Vec<f64>,
    x: Vec<Vec<f64>>,
    u: Vec<Vec<f64>>,
    s: Vec<f64>,
    d: Vec<u32>,
}

impl Batch {
    fn new(m: usize, n: usize) -> Self {
        Self {
            m,
            t: Vec::new(),
            y: Vec::new(),
            r: Vec::new(),
            e: Vec::new(),
            x: vec![Vec::new(); n],
            u: vec![Vec::new(); n],
            s: Vec::new(),
            d: Vec::new(),
        }
    }

    fn push(&mut self, s: &Sample<'_>) {
        self.t.push(s.t);
        self.y.push(s.y);
        self.r.push(s.reference);
        self.e.push(s.e);
        for (col, v) in self.x.iter_mut().zip(s.x) {
            col.push(*v);
        }
        for (col, v) in self.u.iter_mut().zip(s.u) {
            col.push(*v);
        }
        self.s.push(s.signal);
        self.d.push(s.direction);
    }

    /// The end state as the last point, as the trace CSV writes it: no reference, error, rate
    /// or signal (NaN, sent as `null`), direction 0.
    fn push_end(&mut self, end: &EndState) {
        self.t.push(end.t);
        self.y.push(end.y);
        self.r.push(f64::NAN);
        self.e.push(f64::NAN);
        for (col, v) in self.x.iter_mut().zip(&end.x) {
            col.push(*v);
        }
        for col in &mut self.u {
            col.push(f64::NAN);
        }
        self.s.push(f64::NAN);
        self.d.push(0);
    }

    fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// The batch as an event, leaving an empty one behind.
    fn take(&mut self) -> Event {
        let n = self.x.len();
        let full = std::mem::replace(self, Self::new(self.m, n));
        event("samples", &full)
    }
}

fn event(name: &str, data: &impl Serialize) -> Event {
    // serde_json writes NaN and infinities as null, which the plots show as gaps.
    Event::default()
        .event(name)
        .json_data(data)
        .unwrap_or_else(|e| Event::default().event("error").data(e.to_string()))
}

#[derive(Serialize)]
struct Start<'a> {
    run: u64,
    scenario: ScenarioInfo,
    /// Every `stride`-th recorded row is sent.
    stride: u64,
    realtime: bool,
    speed: Option<f64>,
    /// Whether the full trace is kept for the CSV download.
    recorded: bool,
    note: Option<&'a str>,
}

#[derive(Serialize)]
struct Done<'a> {
    m: usize,
    method: &'a str,
    summary: &'a Summary,
}

#[derive(Serialize)]
struct Failed<'a> {
    m: usize,
    method: &'a str,
    error: String,
    key: Option<String>,
}

#[derive(Serialize)]
struct End {
    run: u64,
    /// Per method, the trace CSV's URL, when it was kept.
    csv: Vec<Option<String>>,
    cancelled: bool,
    /// Per method, its run folder's id in the server's archive (`/api/history/{id}`), when
    /// it was archived.
    archive: Vec<Option<String>>,
    /// Set when the run was cancelled for going past the server's `max_run_time`.
    timed_out: Option<String>,
}

/// Raises the run's cancel flag when the event stream is dropped.
struct CancelOnDrop(Arc<AtomicBool>);

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

/// `POST /api/run`: checks the request on a worker, takes a run slot, and streams the run.
pub(crate) async fn run(state: Arc<AppState>, body: Bytes) -> Response {
    let max_steps = state.opts.max_steps;
    let max_step_time = state.opts.max_step_time;
    let checked = state
        .work
        .run("checking the scenario", move |_| {
            decode::<ScenarioRequest>(&body)?.validate(max_steps, max_step_time)
        })
        .await;
    let checked = match checked {
        Ok(c) => c,
        Err(e) => return e.into_response(),
    };
    let Ok(permit) = Arc::clone(&state.runs).try_acquire_owned() else {
        let cap = state.opts.max_concurrent_runs;
        return ApiError::new(
            StatusCode::TOO_MANY_REQUESTS,
            format!(
                "the server is busy: it already simulates {cap} run{} at once, its cap; try again when one finishes",
                if cap == 1 { "" } else { "s" }
            ),
            None,
        )
        .into_response();
    };
    let id = state.next_run_id();
    let info = ScenarioInfo::of(&checked);
    let scenario = Arc::new(checked.scenario);
    let methods = checked.methods;
    let speed = checked.speed;
    let rows = scenario.steps() / scenario.record_every as u64 + 2;
    let stride = rows.div_ceil(MAX_POINTS).max(1);
    let values = rows as usize * (6 + 2 * scenario.inputs()) * methods.len();
    let recorded = values <= TRACE_RUN_VALUES;
    let start = Start {
        run: id,
        scenario: info,
        stride,
        realtime: speed.is_some(),
        speed,
        recorded,
        note: (!recorded).then_some(
            "the full trace would be too large to keep, so this run offers no CSV download; raise record_every to get one",
        ),
    };
    let (tx, rx) = mpsc::channel::<Event>(CHANNEL);
    // Queued before the stream starts, so the page has it first.
    let _ = tx.try_send(event("start", &start));
    let cancel = Arc::new(AtomicBool::new(false));
    let guard = CancelOnDrop(Arc::clone(&cancel));
    state.track_run(id, Arc::clone(&cancel));
    let max_run_time = state.opts.max_run_time;
    let archive = state.opts.archive_dir.clone();
    let when = SystemTime::now();
    tokio::spawn(async move {
        // Past its time budget the run is cancelled as if its page had gone.
        let out_of_time = Arc::new(AtomicBool::new(false));
        let budget = {
            let cancel = Arc::clone(&cancel);
            let out_of_time = Arc::clone(&out_of_time);
            tokio::spawn(async move {
                tokio::time::sleep(max_run_time).await;
                out_of_time.store(true, Ordering::Relaxed);
                cancel.store(true, Ordering::Relaxed);
            })
        };
        let mut tasks = Vec::new();
        for (m, &method) in methods.iter().enumerate() {
            let job = Job {
                scenario: Arc::clone(&scenario),
                m,
                method,
                speed,
                stride,
                record: recorded,
                cancel: Arc::clone(&cancel),
                tx: tx.clone(),
                archive: archive.clone(),
                when,
            };
            tasks.push(tokio::task::spawn_blocking(move || job.simulate()));
        }
        let mut traces = Vec::new();
        let mut cancelled = false;
        let mut archived = vec![None; methods.len()];
        for (m, task) in tasks.into_iter().enumerate() {
            match task.await {
                Ok(Some((method, trace, was_cancelled, id))) => {
                    cancelled |= was_cancelled;
                    archived[m] = id;
                    if let Some(t) = trace {
                        traces.push((method, t));
                    }
                }
                Ok(None) => {}
                Err(_) => cancelled = true,
            }
        }
        budget.abort();
        state.untrack_run(id);
        drop(permit);
        let timed_out = (cancelled && out_of_time.load(Ordering::Relaxed)).then(|| {
            format!(
                "the run was stopped after this server's budget of {} s per run; shorten \
                 t_end or pace it faster (or raise the budget with `smesc serve --max-run-time`)",
                max_run_time.as_secs_f64()
            )
        });
        if tx.is_closed() {
            return;
        }
        let csv = methods
            .iter()
            .map(|m| {
                traces
                    .iter()
                    .any(|(tm, _)| tm == m)
                    .then(|| format!("/api/runs/{id}/{}.csv", m.name()))
            })
            .collect();
        if !traces.is_empty() {
            state.store_traces(id, scenario.name.clone(), traces);
        }
        let _ = tx
            .send(event(
                "end",
                &End {
                    run: id,
                    csv,
                    cancelled,
                    archive: archived,
                    timed_out,
                },
            ))
            .await;
    });
    let events = stream::unfold((rx, guard), |(mut rx, guard)| async move {
        rx.recv()
            .await
            .map(|e| (Ok::<_, Infallible>(e), (rx, guard)))
    });
    Sse::new(events)
        .keep_alive(KeepAlive::new().interval(HEARTBEAT))
        .into_response()
}

/// One method of a run.
struct Job {
    scenario: Arc<Scenario>,
    m: usize,
    method: Method,
    speed: Option<f64>,
    stride: u64,
    record: bool,
    cancel: Arc<AtomicBool>,
    tx: mpsc::Sender<Event>,
    /// The archive's root, when the server keeps one.
    archive: Option<PathBuf>,
    /// When the run started: the run folders of its methods share it.
    when: SystemTime,
}

impl Job {
    /// Runs the method, streaming its samples, and archives it; `None` when it could not start
    /// (the page has been told why). With the trace kept: whether the run was cancelled, and
    /// its id in the archive.
    fn simulate(self) -> Option<(Method, Option<Trace>, bool, Option<String>)> {
        let Self {
            scenario,
            m,
            method,
            speed,
            stride,
            record,
            cancel,
            tx,
            archive,
            when,
        } = self;
        let folder = Record::start(archive.as_deref(), when, &scenario, method);
        let n = scenario.inputs();
        let mut batch = Batch::new(m, n);
        let started = Instant::now();
        let mut last_sent = started;
        let mut rows: u64 = 0;
        let mut gone = false;
        let options = RunOptions { record };
        let result = run_cancellable(&scenario, method, options, &cancel, |sample| {
            if rows % stride == 0 {
                batch.push(sample);
            }
            rows += 1;
            // Checking the clock costs little next to `record_every` steps, but not nothing.
            if speed.is_none() && rows % 16 != 0 {
                return true;
            }
            if tx.is_closed() {
                gone = true;
                return false;
            }
            if cancel.load(Ordering::Relaxed) {
                return false;
            }
            if let Some(speed) = speed {
                let due = Duration::from_secs_f64(sample.t / speed);
                let now = started.elapsed();
                if due > now + Duration::from_millis(2) {
                    std::thread::sleep((due - now).min(BATCH_EVERY));
                }
            }
            if last_sent.elapsed() >= BATCH_EVERY && !batch.is_empty() {
                last_sent = Instant::now();
                if tx.blocking_send(batch.take()).is_err() {
                    gone = true;
                    return false;
                }
            }
            true
        });
        match result {
            Ok(out) => {
                // The run's end state, after its last step: the trace's own when it was
                // recorded, else the same values from the summary.
                let s = &out.summary;
                let end = out.trace.end.clone().unwrap_or_else(|| EndState {
                    t: s.t_end,
                    y: s.y_final,
                    x: s.x_final.clone(),
                    position: s.z_final.clone().unwrap_or_default(),
                });
                batch.push_end(&end);
                let _ = tx.blocking_send(batch.take());
                let _ = tx.blocking_send(event(
                    "done",
                    &Done {
                        m,
                        method: method.name(),
                        summary: &out.summary,
                    },
                ));
                let cancelled = out.summary.cancelled || gone;
                // Every run is archived, one whose page went away too: its summary and its
                // trace so far.
                let id = folder.id();
                folder.finish(&out.summary, record.then_some(&out.trace));
                // A stopped run's trace so far is kept too: it is what the page asked to see.
                let trace = (record && !gone).then_some(out.trace);
                Some((method, trace, cancelled, id))
            }
            Err(e) => {
                folder.discard();
                let e = ApiError::from(e);
                let _ = tx.blocking_send(event(
                    "failed",
                    &Failed {
                        m,
                        method: method.name(),
                        error: e.error,
                        key: e.key,
                    },
                ));
                None
            }
        }
    }
}
