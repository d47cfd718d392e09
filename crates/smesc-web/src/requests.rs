//! What the page sends and gets back, and the checks a request passes before anything runs.
//! Everything here is plain computation, called on the worker threads of [`crate::work`].

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use axum::http::StatusCode;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use smesc_sim::{run_cancellable, Method, Quantities, RunOptions, Scenario};

use crate::error::ApiError;

/// Largest level-set grid, per side.
const GRID_MAX: usize = 240;
/// Times one step of a method is timed at most, the shortest counting.
const STEP_PROBES: usize = 3;
/// The name a scenario is given in messages when it is not a shipped file.
const DEFAULT_FILE: &str = "scenario.toml";

/// Reads a JSON request body: 400 when it is not JSON, 422 when it is but does not fit.
pub(crate) fn decode<T: DeserializeOwned>(body: &[u8]) -> Result<T, ApiError> {
    serde_json::from_slice(body).map_err(|e| {
        let status = if e.is_data() {
            StatusCode::UNPROCESSABLE_ENTITY
        } else {
            StatusCode::BAD_REQUEST
        };
        ApiError::new(status, format!("the request body: {e}"), None)
    })
}

/// What the page sends to check or run a scenario.
#[derive(Debug, Deserialize)]
pub(crate) struct ScenarioRequest {
    /// The scenario, as TOML text.
    pub(crate) toml: String,
    /// The file name used in messages (the shipped file it came from, or `scenario.toml`).
    pub(crate) file: Option<String>,
    /// The methods to run side by side; empty runs the scenario's own.
    #[serde(default)]
    pub(crate) methods: Vec<String>,
    /// Pace the run to wall-clock time.
    #[serde(default)]
    pub(crate) realtime: bool,
    /// Simulated seconds per wall-clock second when paced (default 1).
    pub(crate) speed: Option<f64>,
}

/// A scenario that passed every check a run makes before it starts.
pub(crate) struct Checked {
    pub(crate) scenario: Scenario,
    pub(crate) methods: Vec<Method>,
    pub(crate) speed: Option<f64>,
}

fn file_name(file: Option<&str>) -> String {
    match file.map(str::trim) {
        Some(f) if !f.is_empty() => f.to_string(),
        _ => DEFAULT_FILE.to_string(),
    }
}

impl ScenarioRequest {
    /// The checks of `smesc run` and this server's: the scenario loads, every method asked for
    /// builds from its keys, the steps fit under `max_steps`, one step of each method takes at
    /// most `max_step_time`, the pace is sane.
    pub(crate) fn validate(
        &self,
        max_steps: u64,
        max_step_time: Duration,
    ) -> Result<Checked, ApiError> {
        let file = file_name(self.file.as_deref());
        let scenario = Scenario::from_toml(&self.toml, &file)?;
        let mut methods = Vec::new();
        for name in &self.methods {
            let m = Method::parse(name).map_err(|m| {
                ApiError::unprocessable(format!("{file}: methods: {m}"), Some("methods"))
            })?;
            if !methods.contains(&m) {
                methods.push(m);
            }
        }
        if methods.is_empty() {
            methods.push(scenario.method);
        }
        for &m in &methods {
            // A method other than the scenario's own may find its keys wrong (or missing).
            scenario.build_controller(m)?;
        }
        let steps = scenario.steps();
        let total = steps.saturating_mul(methods.len() as u64);
        if total > max_steps {
            let what = if methods.len() == 1 {
                format!("t_end / dt = {steps} steps")
            } else {
                format!(
                    "t_end / dt = {steps} steps for each of {} methods",
                    methods.len()
                )
            };
            return Err(ApiError::unprocessable(
                format!(
                    "{file}: key `t_end`: {what} exceeds this server's cap of {max_steps} steps per run; shorten t_end, lengthen dt or run fewer methods"
                ),
                Some("t_end"),
            ));
        }
        for &m in &methods {
            step_time_fits(&scenario, m, max_step_time)?;
        }
        let speed = if self.realtime {
            let s = self.speed.unwrap_or(1.0);
            if !(s.is_finite() && (0.01..=1000.0).contains(&s)) {
                return Err(ApiError::unprocessable(
                    format!(
                        "speed: must be between 0.01 and 1000 simulated seconds per second, got {s}"
                    ),
                    Some("speed"),
                ));
            }
            Some(s)
        } else {
            None
        };
        Ok(Checked {
            scenario,
            methods,
            speed,
        })
    }
}

/// Times one step of `method` (a run cancelled before it starts takes exactly one step) and
/// refuses the scenario if it took longer than `max`: a run notices cancellation between steps
/// only, however many sub-steps its plant takes in one. A step over `max` is timed again, up to
/// [`STEP_PROBES`] times, so that a thread put off by the machine's other work is not taken
/// for a costly step.
fn step_time_fits(scenario: &Scenario, method: Method, max: Duration) -> Result<(), ApiError> {
    let mut took = f64::INFINITY;
    for _ in 0..STEP_PROBES {
        let one = run_cancellable(
            scenario,
            method,
            RunOptions { record: false },
            &AtomicBool::new(true),
            |_| true,
        )?;
        took = took.min(one.summary.wall_time_s);
        if took <= max.as_secs_f64() {
            return Ok(());
        }
    }
    let key = (scenario.plant.kind_name() == "lti").then_some("plant.substeps");
    let lower = match key {
        Some(_) => "lower plant.substeps or the size of the plant",
        None => "make the plant or the objective cheaper to evaluate",
    };
    Err(ApiError::unprocessable(
        format!(
            "{}: one step of {} took {:.0} ms on this server, more than its cap of {:.0} ms per \
             step (a run is stopped between steps, so a step must be short for a run to stop \
             soon after its page goes away); {lower}",
            scenario.file,
            method.name(),
            took * 1e3,
            max.as_secs_f64() * 1e3,
        ),
        key,
    ))
}

/// What a check (and a run's `start` event) tells about a scenario.
#[derive(Serialize)]
pub(crate) struct ScenarioInfo {
    name: String,
    file: String,
    n: usize,
    method: Method,
    methods: Vec<Method>,
    signals: Vec<String>,
    t_end: f64,
    dt: f64,
    steps: u64,
    record_every: usize,
    x0: Vec<f64>,
    optimum: Option<Vec<f64>>,
    map: String,
    noise_std: Option<f64>,
    /// The reach tolerance on `||x - x*||` (`[metrics] tolerance`).
    tolerance: f64,
    /// What the inputs, the output and the time are, with their units, for the plots' axes.
    quantities: Quantities,
}

impl ScenarioInfo {
    pub(crate) fn of(c: &Checked) -> Self {
        let s = &c.scenario;
        Self {
            name: s.name.clone(),
            file: s.file.clone(),
            n: s.inputs(),
            method: s.method,
            methods: c.methods.clone(),
            signals: c
                .methods
                .iter()
                .map(|m| m.signal().name().to_string())
                .collect(),
            t_end: s.t_end_s,
            dt: s.dt_s,
            steps: s.steps(),
            record_every: s.record_every,
            x0: s.plant.x0.clone(),
            optimum: s.plant.optimum.clone(),
            map: s.plant.map.describe(),
            noise_std: s.noise.map(|n| n.std),
            tolerance: s.metrics.tolerance,
            quantities: s.plant.quantities.clone(),
        }
    }
}

/// What the page sends for the level sets of an n = 2 map.
#[derive(Deserialize)]
pub(crate) struct GridRequest {
    toml: String,
    file: Option<String>,
    /// `[x1_min, x1_max, x2_min, x2_max]`.
    bounds: [f64; 4],
    nx: Option<usize>,
    ny: Option<usize>,
}

/// The map on a grid.
#[derive(Serialize)]
pub(crate) struct Grid {
    bounds: [f64; 4],
    nx: usize,
    ny: usize,
    /// `h` at the cell centres, row by row from `x2_min` up, `null` where not finite.
    values: Vec<f64>,
}

impl GridRequest {
    /// Evaluates the scenario's map at the cell centres; gives up (with no answer, the request
    /// having been answered already) when `abandoned` is set.
    pub(crate) fn evaluate(&self, abandoned: &AtomicBool) -> Result<Grid, ApiError> {
        let file = file_name(self.file.as_deref());
        let scenario = Scenario::from_toml(&self.toml, &file)?;
        if scenario.inputs() != 2 {
            return Err(ApiError::unprocessable(
                "the level sets are drawn for n = 2 only",
                None,
            ));
        }
        let [a, b, c, d] = self.bounds;
        if !(self.bounds.iter().all(|v| v.is_finite()) && a < b && c < d) {
            return Err(ApiError::unprocessable(
                "bounds must be finite with x1_min < x1_max and x2_min < x2_max",
                None,
            ));
        }
        let nx = self.nx.unwrap_or(120).clamp(4, GRID_MAX);
        let ny = self.ny.unwrap_or(120).clamp(4, GRID_MAX);
        let map = &scenario.plant.map;
        let mut values = Vec::with_capacity(nx * ny);
        for j in 0..ny {
            if abandoned.load(Ordering::Relaxed) {
                return Err(ApiError::busy("the grid was abandoned"));
            }
            let x2 = c + (d - c) * (j as f64 + 0.5) / ny as f64;
            for i in 0..nx {
                let x1 = a + (b - a) * (i as f64 + 0.5) / nx as f64;
                values.push(map.eval(&[x1, x2]));
            }
        }
        Ok(Grid {
            bounds: self.bounds,
            nx,
            ny,
            values,
        })
    }
}
