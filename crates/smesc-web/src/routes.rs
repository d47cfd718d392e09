//! The HTTP endpoints: the page and its assets, the shipped scenarios, checking a scenario, the
//! level-set grid, live runs and their trace downloads; and the layer that reads every request
//! body within the size cap and the read timeout before a handler sees it.

use std::sync::Arc;
use std::time::Duration;

use axum::body::{Body, Bytes};
use axum::extract::{DefaultBodyLimit, Path as UrlPath, Request, State};
use axum::http::{header, HeaderValue, Method as HttpMethod, StatusCode};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use futures_util::StreamExt;
use serde::Serialize;
use smesc_sim::{Method, Scenario};

use crate::download::csv_download;
use crate::error::ApiError;
use crate::requests::{decode, Grid, GridRequest, ScenarioInfo, ScenarioRequest};
use crate::shipped::Source;
use crate::state::AppState;
use crate::{assets, history, live, net};

pub(crate) fn router(state: Arc<AppState>) -> Router {
    let body = BodyLimits {
        max_bytes: state.opts.max_body_bytes,
        timeout: state.opts.read_timeout,
    };
    Router::new()
        .route("/", get(assets::index))
        .route("/assets/{name}", get(assets::asset))
        .route("/api/limits", get(limits))
        .route("/api/methods", get(methods))
        .route("/api/scenarios", get(list_scenarios))
        .route("/api/scenarios/{file}", get(scenario_file))
        .route("/api/check", post(check))
        .route("/api/grid", post(grid))
        .route("/api/run", post(run))
        .route("/api/runs/{id}/stop", post(stop_run))
        .route("/api/runs/{id}/{file}", get(trace_csv))
        // The archive of past runs (History).
        .merge(history::routes())
        // The operator's console of live plants (`--plant`): its routes are its own.
        .merge(crate::plants::routes(Arc::clone(&state.console)))
        .layer(middleware::from_fn_with_state(body, read_body))
        // The body arrives read and within `max_bytes`; the extractors need no cap of their own.
        .layer(DefaultBodyLimit::disable())
        .with_state(state)
}

#[derive(Clone, Copy)]
struct BodyLimits {
    max_bytes: usize,
    timeout: Duration,
}

/// Reads the whole body (a POST's must be JSON) within the size cap and the read timeout,
/// then marks the connection as being served until the reply has gone out.
async fn read_body(State(limits): State<BodyLimits>, req: Request, next: Next) -> Response {
    let (parts, body) = req.into_parts();
    let too_large = || {
        ApiError::new(
            StatusCode::PAYLOAD_TOO_LARGE,
            format!(
                "the request body is larger than this server's cap of {} bytes",
                limits.max_bytes
            ),
            None,
        )
        .into_response()
    };
    if parts.method == HttpMethod::POST {
        let json = parts
            .headers
            .get(header::CONTENT_TYPE)
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.split(';').next())
            .is_some_and(|v| v.trim().eq_ignore_ascii_case("application/json"));
        if !json {
            return ApiError::new(
                StatusCode::UNSUPPORTED_MEDIA_TYPE,
                "the request body must be JSON, sent with `content-type: application/json`",
                None,
            )
            .into_response();
        }
    }
    let declared = parts
        .headers
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok());
    if declared.is_some_and(|n| n > limits.max_bytes as u64) {
        return too_large();
    }
    let read = async {
        let mut data = Vec::with_capacity(declared.unwrap_or(0) as usize);
        let mut chunks = body.into_data_stream();
        while let Some(chunk) = chunks.next().await {
            let chunk = chunk.map_err(|e| Some(e.to_string()))?;
            if data.len() + chunk.len() > limits.max_bytes {
                return Err(None::<String>);
            }
            data.extend_from_slice(&chunk);
        }
        Ok(data)
    };
    let data = match tokio::time::timeout(limits.timeout, read).await {
        Ok(Ok(data)) => data,
        Ok(Err(None)) => return too_large(),
        Ok(Err(Some(e))) => {
            return ApiError::new(
                StatusCode::BAD_REQUEST,
                format!("cannot read the request body: {e}"),
                None,
            )
            .into_response()
        }
        Err(_) => {
            return ApiError::new(
                StatusCode::REQUEST_TIMEOUT,
                format!(
                    "the request body did not arrive within this server's read timeout of {} s",
                    limits.timeout.as_secs_f64()
                ),
                None,
            )
            .into_response()
        }
    };
    let busy = parts
        .extensions
        .get::<net::ConnHandle>()
        .map(net::ConnHandle::serving);
    let reply = next.run(Request::from_parts(parts, Body::from(data))).await;
    match busy {
        Some(serving) => reply.map(|body| serving.hold_until_sent(body)),
        None => reply,
    }
}

#[derive(Serialize)]
struct Limits {
    max_steps: u64,
    max_concurrent_runs: usize,
    runs_in_progress: usize,
    max_connections: usize,
    max_body_bytes: usize,
    read_timeout_s: f64,
    write_timeout_s: f64,
    work_timeout_s: f64,
    max_step_time_s: f64,
    max_run_time_s: f64,
    workers: usize,
}

async fn limits(State(state): State<Arc<AppState>>) -> Json<Limits> {
    let o = &state.opts;
    Json(Limits {
        max_steps: o.max_steps,
        max_concurrent_runs: o.max_concurrent_runs,
        runs_in_progress: state.runs_in_progress(),
        max_connections: o.max_connections,
        max_body_bytes: o.max_body_bytes,
        read_timeout_s: o.read_timeout.as_secs_f64(),
        write_timeout_s: o.write_timeout.as_secs_f64(),
        work_timeout_s: o.work_timeout.as_secs_f64(),
        max_step_time_s: o.max_step_time.as_secs_f64(),
        max_run_time_s: o.max_run_time.as_secs_f64(),
        workers: state.work.workers(),
    })
}

#[derive(Serialize)]
struct MethodInfo {
    name: &'static str,
    /// The controller's own signal in traces (`phi`, `sigma`, ...).
    signal: &'static str,
}

async fn methods() -> Json<Vec<MethodInfo>> {
    Json(
        Method::ALL
            .iter()
            .map(|m| MethodInfo {
                name: m.name(),
                signal: m.signal().name(),
            })
            .collect(),
    )
}

#[derive(Serialize)]
struct ListedScenario {
    file: String,
    name: String,
    description: Option<String>,
    method: Option<String>,
    n: Option<usize>,
    /// Set when the shipped file does not load (it can still be opened and fixed).
    error: Option<String>,
}

async fn list_scenarios(
    State(state): State<Arc<AppState>>,
) -> Result<Json<Vec<ListedScenario>>, ApiError> {
    let source = Source::of(state.opts.scenarios_dir.clone());
    let list = state
        .work
        .run("listing the shipped scenarios", move |_| {
            Ok(source
                .files()
                .into_iter()
                .map(|file| {
                    let stem = file.trim_end_matches(".toml").to_string();
                    let text = source.read(&file).and_then(Result::ok).unwrap_or_default();
                    match Scenario::from_toml(&text, &file) {
                        Ok(s) => ListedScenario {
                            file,
                            n: Some(s.inputs()),
                            method: Some(s.method.name().to_string()),
                            name: s.name,
                            description: s.description,
                            error: None,
                        },
                        Err(e) => ListedScenario {
                            file,
                            name: stem,
                            description: None,
                            method: None,
                            n: None,
                            error: Some(e.to_string()),
                        },
                    }
                })
                .collect())
        })
        .await?;
    Ok(Json(list))
}

async fn scenario_file(
    State(state): State<Arc<AppState>>,
    UrlPath(file): UrlPath<String>,
) -> Result<Response, ApiError> {
    let source = Source::of(state.opts.scenarios_dir.clone());
    let text = state
        .work
        .run("reading the scenario", move |_| {
            // Only names that the listing offers: no paths, nothing outside the folder.
            source
                .read(&file)
                .ok_or_else(|| {
                    ApiError::new(
                        StatusCode::NOT_FOUND,
                        format!("no shipped scenario named {file:?}"),
                        None,
                    )
                })?
                .map_err(|e| ApiError::internal(format!("{file}: cannot read the scenario: {e}")))
        })
        .await?;
    Ok((
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/toml; charset=utf-8"),
        )],
        text,
    )
        .into_response())
}

async fn check(
    State(state): State<Arc<AppState>>,
    body: Bytes,
) -> Result<Json<ScenarioInfo>, ApiError> {
    let max_steps = state.opts.max_steps;
    let max_step_time = state.opts.max_step_time;
    let info = state
        .work
        .run("checking the scenario", move |_| {
            let checked = decode::<ScenarioRequest>(&body)?.validate(max_steps, max_step_time)?;
            Ok(ScenarioInfo::of(&checked))
        })
        .await?;
    Ok(Json(info))
}

async fn grid(State(state): State<Arc<AppState>>, body: Bytes) -> Result<Json<Grid>, ApiError> {
    let grid = state
        .work
        .run("evaluating the level-set grid", move |abandoned| {
            decode::<GridRequest>(&body)?.evaluate(abandoned)
        })
        .await?;
    Ok(Json(grid))
}

async fn run(State(state): State<Arc<AppState>>, body: Bytes) -> Response {
    live::run(state, body).await
}

#[derive(Serialize)]
struct Stopping {
    run: u64,
    stopping: bool,
}

/// `POST /api/runs/{id}/stop`: ends a run in progress as its page asked, between two steps;
/// its stream goes on to send each method's summary so far and the `end` event, and its trace
/// is kept for download.
async fn stop_run(
    State(state): State<Arc<AppState>>,
    UrlPath(id): UrlPath<u64>,
) -> Result<Json<Stopping>, ApiError> {
    if state.stop_run(id) {
        Ok(Json(Stopping {
            run: id,
            stopping: true,
        }))
    } else {
        Err(ApiError::new(
            StatusCode::NOT_FOUND,
            format!("no run {id} in progress"),
            None,
        ))
    }
}

async fn trace_csv(
    State(state): State<Arc<AppState>>,
    UrlPath((id, file)): UrlPath<(u64, String)>,
) -> Result<Response, ApiError> {
    let not_found = || {
        ApiError::new(
            StatusCode::NOT_FOUND,
            format!("no trace {file:?} for run {id} (traces of old runs are dropped as new ones finish)"),
            None,
        )
    };
    let method = file
        .strip_suffix(".csv")
        .and_then(|m| Method::parse(m).ok())
        .ok_or_else(not_found)?;
    let (scenario, trace) = state.trace(id, method).ok_or_else(not_found)?;
    let body = state
        .work
        .run("writing the trace", move |_| {
            let mut buf = Vec::with_capacity(trace.len() * 64);
            trace
                .write_csv(&mut buf)
                .map_err(|e| ApiError::internal(e.to_string()))?;
            Ok(buf)
        })
        .await?;
    Ok((
        csv_download(&format!("{scenario}-{}.csv", method.name())),
        body,
    )
        .into_response())
}
