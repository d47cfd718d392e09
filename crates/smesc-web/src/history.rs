//! The archive of runs behind the History view: every run the server simulates is written as a
//! run folder of [`smesc_sim::archive`] (one per method: the scenario as edited, the summary,
//! the trace), and these routes list the folders and hand out their files.
//!
//! - `GET /api/history`: `{ root, entries, left_off }`, the newest runs first (at most
//!   [`MAX_LIST_ENTRIES`]); a damaged folder is an entry with `status = "damaged"` and its
//!   `reason`.
//! - `GET /api/history/{id}`: one entry.
//! - `GET /api/history/{id}/summary.json`, `.../trace.csv` (as a download), `.../scenario.toml`.
//!
//! Without an archive (`ServeOptions::archive_dir` is `None`) the listing is empty, with
//! `root = null`, and nothing is written.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::SystemTime;

use axum::body::{Body, Bytes};
use axum::extract::{Path as UrlPath, State};
use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Json, Router};
use serde::Serialize;
use smesc_sim::archive::{
    Archive, RunDir, RunEntry, MAX_LIST_ENTRIES, MAX_SUMMARY_BYTES, SCENARIO_FILE, SUMMARY_FILE,
    TRACE_FILE,
};
use smesc_sim::{Method, Scenario, Summary, Trace};

use crate::error::ApiError;
use crate::state::AppState;

/// A scenario file is at most this large (the scenario reader's cap).
const MAX_SCENARIO_BYTES: u64 = 1 << 20;
/// A trace goes out in chunks of this many bytes.
const CHUNK: usize = 1 << 16;

/// The History routes, merged into the router in one block.
pub(crate) fn routes() -> Router<Arc<AppState>> {
    Router::new()
        .route("/api/history", get(list))
        .route("/api/history/{id}", get(entry))
        .route("/api/history/{id}/{file}", get(file))
}

/// The folder of one method of a live run, while it is written.
pub(crate) struct Record(Option<RunDir>);

impl Record {
    /// A run folder for `method` of `scenario`, with the scenario as edited; nothing when the
    /// server keeps no archive, and a warning on stderr (the run goes on) when it cannot be
    /// made.
    pub(crate) fn start(
        root: Option<&Path>,
        when: SystemTime,
        scenario: &Scenario,
        method: Method,
    ) -> Self {
        let Some(root) = root else { return Self(None) };
        let dir = match Archive::open(root)
            .and_then(|a| a.new_run(when, &scenario.name, method.name()))
        {
            Ok(d) => d,
            Err(e) => {
                warn(&e);
                return Self(None);
            }
        };
        if let Err(e) = dir.write_scenario(scenario.source_text()) {
            warn(&e);
            dir.discard();
            return Self(None);
        }
        Self(Some(dir))
    }

    /// The run's id in the archive.
    pub(crate) fn id(&self) -> Option<String> {
        self.0.as_ref().map(|d| d.id().to_string())
    }

    /// Writes the summary, then the trace when there is one, and closes the folder.
    pub(crate) fn finish(self, summary: &Summary, trace: Option<&Trace>) {
        let Some(dir) = self.0 else { return };
        let written = dir
            .write_summary(summary)
            .and_then(|_| trace.map_or(Ok(()), |t| dir.write_trace(t).map(|_| ())));
        if let Err(e) = written {
            warn(&e);
        }
        dir.finish();
    }

    /// The method did not run: its folder goes.
    pub(crate) fn discard(self) {
        if let Some(dir) = self.0 {
            dir.discard();
        }
    }
}

fn warn(e: &dyn std::fmt::Display) {
    eprintln!("smesc serve: warning: the run is not archived: {e}");
}

fn archive(state: &AppState) -> Result<Option<Archive>, ApiError> {
    state
        .opts
        .archive_dir
        .as_ref()
        .map(|root| Archive::open(root).map_err(|e| ApiError::internal(e.to_string())))
        .transpose()
}

/// A run of the listing, with the console's plant it ran on (`null` for a run the console did
/// not make).
#[derive(Serialize)]
struct Listed {
    #[serde(flatten)]
    entry: RunEntry,
    console_plant: Option<String>,
}

impl From<RunEntry> for Listed {
    fn from(entry: RunEntry) -> Self {
        Self {
            console_plant: crate::plants::console_plant(&entry.path),
            entry,
        }
    }
}

#[derive(Serialize)]
struct History {
    root: Option<PathBuf>,
    entries: Vec<Listed>,
    left_off: usize,
    max_entries: usize,
}

async fn list(State(state): State<Arc<AppState>>) -> Result<Json<History>, ApiError> {
    let root = state.opts.archive_dir.clone();
    let Some(archive) = archive(&state)? else {
        return Ok(Json(History {
            root,
            entries: Vec::new(),
            left_off: 0,
            max_entries: MAX_LIST_ENTRIES,
        }));
    };
    // The console's plant of each run is a file of its folder: read with the listing, off the
    // server's threads.
    let (entries, left_off) = state
        .work
        .run("listing the archive", move |_| {
            let listing = archive
                .list_at_most(MAX_LIST_ENTRIES)
                .map_err(|e| ApiError::internal(e.to_string()))?;
            let entries: Vec<Listed> = listing.entries.into_iter().map(Listed::from).collect();
            Ok((entries, listing.left_off))
        })
        .await?;
    Ok(Json(History {
        root,
        entries,
        left_off,
        max_entries: MAX_LIST_ENTRIES,
    }))
}

fn no_run(id: &str) -> ApiError {
    ApiError::new(
        StatusCode::NOT_FOUND,
        format!("no run {id:?} in the archive"),
        None,
    )
}

async fn find(state: &AppState, id: String) -> Result<RunEntry, ApiError> {
    find_then(state, id, |e| e).await
}

/// Finds run `id` and makes `f` of it, both off the server's threads.
async fn find_then<T: Send + 'static>(
    state: &AppState,
    id: String,
    f: impl FnOnce(RunEntry) -> T + Send + 'static,
) -> Result<T, ApiError> {
    let archive = archive(state)?.ok_or_else(|| no_run(&id))?;
    state
        .work
        .run("reading the archive", move |_| {
            archive.get(&id).map(f).map_err(|_| no_run(&id))
        })
        .await
}

async fn entry(
    State(state): State<Arc<AppState>>,
    UrlPath(id): UrlPath<String>,
) -> Result<Json<Listed>, ApiError> {
    Ok(Json(find_then(&state, id, Listed::from).await?))
}

async fn file(
    State(state): State<Arc<AppState>>,
    UrlPath((id, file)): UrlPath<(String, String)>,
) -> Result<Response, ApiError> {
    let e = find(&state, id.clone()).await?;
    let message = format!("run {id:?} has no {file}");
    let missing = move || ApiError::new(StatusCode::NOT_FOUND, message.clone(), None);
    let (path, cap, ty) = match file.as_str() {
        SUMMARY_FILE => (
            e.summary_path(),
            MAX_SUMMARY_BYTES,
            "application/json; charset=utf-8",
        ),
        SCENARIO_FILE => (
            e.scenario_path().ok_or_else(&missing)?,
            MAX_SCENARIO_BYTES,
            "application/toml; charset=utf-8",
        ),
        TRACE_FILE => {
            let path = e
                .trace_path()
                .filter(|p| p.ends_with(TRACE_FILE))
                .ok_or_else(&missing)?;
            return trace(&e.id, &path).map_err(|_| missing());
        }
        _ => return Err(missing()),
    };
    let text = state
        .work
        .run("reading the archive", move |_| {
            let f = std::fs::File::open(&path).map_err(|_| missing())?;
            let mut bytes = Vec::new();
            f.take(cap + 1)
                .read_to_end(&mut bytes)
                .map_err(|e| ApiError::internal(e.to_string()))?;
            if bytes.len() as u64 > cap {
                return Err(ApiError::unprocessable(
                    format!("{}: larger than {cap} bytes, not served", path.display()),
                    None,
                ));
            }
            Ok(bytes)
        })
        .await?;
    Ok(([(header::CONTENT_TYPE, HeaderValue::from_static(ty))], text).into_response())
}

/// The trace file, streamed in chunks read on a blocking thread (a trace may be large).
fn trace(id: &str, path: &Path) -> std::io::Result<Response> {
    let mut f = std::fs::File::open(path)?;
    let (tx, rx) = tokio::sync::mpsc::channel::<std::io::Result<Bytes>>(4);
    tokio::task::spawn_blocking(move || loop {
        let mut buf = vec![0u8; CHUNK];
        match f.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => {
                buf.truncate(n);
                if tx.blocking_send(Ok(Bytes::from(buf))).is_err() {
                    break;
                }
            }
            Err(e) => {
                let _ = tx.blocking_send(Err(e));
                break;
            }
        }
    });
    let chunks =
        futures_util::stream::unfold(rx, |mut rx| async move { rx.recv().await.map(|c| (c, rx)) });
    Ok((
        crate::download::csv_download(&format!("{id}.csv")),
        Body::from_stream(chunks),
    )
        .into_response())
}
