//! The `[loop]` table of a scenario: how `smesc loop` paces the plant, when it stops, what it
//! leaves the plant at, where it writes. Every key is optional; an unknown key is an error that
//! names it (`loop.timeout`), as everywhere in a scenario.

use std::path::PathBuf;

use serde::Deserialize;
use smesc_link::{Endpoint, Pacing};
use smesc_sim::scenario::MAX_STEPS;
use smesc_sim::spec::typed;
use smesc_sim::{KeyError, Scenario, ScenarioError};

/// The input the plant is left at when the loop stops, whatever the reason.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OnStop {
    /// The input the plant was last sampled at (the default): on a normal end with the final
    /// measurement, the controller's final input; after a signal or a fault, the input of the
    /// sample in flight, not the controller's next one (never sent).
    #[default]
    Last,
    /// The input at which the best `y` was measured (the highest when maximizing, the lowest
    /// when minimizing); the last one if no measurement succeeded.
    Best,
    /// The plant's inputs when the loop started (from its handshake).
    Initial,
}

impl OnStop {
    /// The word of the scenario file.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Last => "last",
            Self::Best => "best",
            Self::Initial => "initial",
        }
    }
}

/// Stall detection: the best `y` has not improved by more than `tolerance` over `window_s`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stall {
    /// The window (s of the run's time `k dt`).
    pub window_s: f64,
    /// The improvement of the best `y` that counts as progress (in the units of `y`).
    pub tolerance: f64,
}

/// The checked `[loop]` table.
#[derive(Clone, Debug, PartialEq)]
pub struct LoopSpec {
    /// Real time (the controller's `dt` is a wall-clock period) or lockstep (each sample waits
    /// for the plant's answer). Default: lockstep.
    pub pacing: Pacing,
    /// How long a measurement may take (s). Default: `dt` in real time (the answer must come
    /// within the period), 1 s in lockstep.
    pub reply_timeout_s: f64,
    /// How long the plant may take to start and answer the handshake (s). Default 5.
    pub handshake_timeout_s: f64,
    /// How long the plant may take to acknowledge the stop (s). Default 1.
    pub stop_timeout_s: f64,
    /// How long a TCP connection to the plant may take to open (s). Default 5.
    pub connect_timeout_s: f64,
    /// Samples in a row that may fail (timeout, non-finite, malformed, out of order) before
    /// the loop stops safely. Default 10.
    pub faults_in_a_row: u64,
    /// The input the plant is left at on every stop. Default: the last.
    pub on_stop: OnStop,
    /// The run's length in its own time `k dt` (s). Default: the scenario's `t_end`.
    pub t_end_s: f64,
    /// At most this many samples (counted from the start of the run, across resumes).
    pub samples: Option<u64>,
    /// Stop at the first measurement at or beyond this `y` (at or above when maximizing, at or
    /// below when minimizing).
    pub target: Option<f64>,
    /// Stop when the best `y` stalls.
    pub stall: Option<Stall>,
    /// A checkpoint every so long of the run's time (s), and on every stop. Default: 1 s, or
    /// every sample if `dt` is longer.
    pub checkpoint_every_s: f64,
    /// The output folder. Default: `out/<scenario name>-loop`.
    pub out: Option<PathBuf>,
    /// Every k-th sample goes into the trace. Default 1: every sample.
    pub record_every: u64,
    /// Measure once more at the final input when the run ends by a criterion (not by a fault
    /// or a signal), so that `y_final` and the trace's last row are the plant's output there,
    /// as `smesc run` reports them. Default true.
    pub final_measurement: bool,
    /// Where the plant is, if the scenario says (`plant_cmd` or `connect`).
    pub plant: Option<Endpoint>,
    /// A child plant's stderr is appended to this file (relative to the output folder);
    /// default: passed through to smesc's stderr.
    pub plant_log: Option<PathBuf>,
    /// `[loop.plant]`: a device reached by a native connector (Modbus TCP, OPC UA, EPICS),
    /// read by `smesc-connect` (`docs/connectors.md`); only checked here to be a table that is
    /// not given together with `plant_cmd` or `connect`.
    pub device: Option<toml::Table>,
}

/// `[loop]` as written.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct LoopKeys {
    pacing: Option<Pacing>,
    reply_timeout: Option<f64>,
    handshake_timeout: Option<f64>,
    stop_timeout: Option<f64>,
    connect_timeout: Option<f64>,
    faults_in_a_row: Option<i64>,
    on_stop: Option<OnStop>,
    t_end: Option<f64>,
    samples: Option<i64>,
    target: Option<f64>,
    stall_window: Option<f64>,
    stall_tolerance: Option<f64>,
    checkpoint_every: Option<f64>,
    out: Option<PathBuf>,
    record_every: Option<i64>,
    final_measurement: Option<bool>,
    plant_cmd: Option<String>,
    connect: Option<String>,
    plant_log: Option<PathBuf>,
    plant: Option<toml::Table>,
}

/// At most a day for any timeout: a longer one is a typo, and a hung plant would hold the loop.
const MAX_TIMEOUT_S: f64 = 86_400.0;

impl LoopSpec {
    /// Reads and checks the scenario's `[loop]` table (defaults for everything when there is
    /// none).
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] naming the file and the key (`loop.reply_timeout`).
    pub fn from_scenario(scenario: &Scenario) -> Result<Self, ScenarioError> {
        Self::read(scenario).map_err(|e| e.in_file(&scenario.file))
    }

    fn read(scenario: &Scenario) -> Result<Self, KeyError> {
        let keys: LoopKeys = match scenario.loop_table() {
            Some(t) => typed(t.clone(), "loop")?,
            None => LoopKeys::default(),
        };
        let dt = scenario.dt_s;
        let pacing = keys.pacing.unwrap_or(Pacing::Lockstep);
        let seconds = |key: &str, v: Option<f64>, default: f64| -> Result<f64, KeyError> {
            match v {
                None => Ok(default),
                Some(v) if v.is_finite() && v > 0.0 && v <= MAX_TIMEOUT_S => Ok(v),
                Some(v) => Err(KeyError::new(
                    format!("loop.{key}"),
                    format!("must be a time in (0, {MAX_TIMEOUT_S}] s, got {v}"),
                )),
            }
        };
        let count = |key: &str, v: Option<i64>| -> Result<Option<u64>, KeyError> {
            v.map(|v| {
                u64::try_from(v).ok().filter(|&v| v >= 1).ok_or_else(|| {
                    KeyError::new(
                        format!("loop.{key}"),
                        format!("must be an integer >= 1, got {v}"),
                    )
                })
            })
            .transpose()
        };
        let reply_timeout_s = seconds(
            "reply_timeout",
            keys.reply_timeout,
            match pacing {
                Pacing::Realtime => dt,
                Pacing::Lockstep => 1.0,
            },
        )?;
        let t_end_s = match keys.t_end {
            None => scenario.t_end_s,
            Some(t) if t.is_finite() && t >= dt && t / dt <= MAX_STEPS => t,
            Some(t) => {
                return Err(KeyError::new(
                    "loop.t_end",
                    format!(
                        "must be a time of at least dt = {dt} s and at most {MAX_STEPS:.0e} \
                         steps, got {t}"
                    ),
                ))
            }
        };
        let stall = match (keys.stall_window, keys.stall_tolerance) {
            (None, None) => None,
            (None, Some(_)) => {
                return Err(KeyError::new(
                    "loop.stall_tolerance",
                    "needs `stall_window` (s) too: the time over which the best y must improve",
                ))
            }
            (Some(w), tol) => {
                if !(w.is_finite() && w >= dt) {
                    return Err(KeyError::new(
                        "loop.stall_window",
                        format!("must be a time of at least dt = {dt} s, got {w}"),
                    ));
                }
                let tolerance = tol.unwrap_or(0.0);
                if !(tolerance.is_finite() && tolerance >= 0.0) {
                    return Err(KeyError::new(
                        "loop.stall_tolerance",
                        format!("must be a finite number >= 0, got {tolerance}"),
                    ));
                }
                Some(Stall {
                    window_s: w,
                    tolerance,
                })
            }
        };
        if let Some(t) = keys.target.filter(|t| !t.is_finite()) {
            return Err(KeyError::new(
                "loop.target",
                format!("must be a finite value of y, got {t}"),
            ));
        }
        let checkpoint_every_s = match keys.checkpoint_every {
            None => 1f64.max(dt),
            Some(c) if c.is_finite() && c > 0.0 => c,
            Some(c) => {
                return Err(KeyError::new(
                    "loop.checkpoint_every",
                    format!("must be a time > 0 s, got {c}"),
                ))
            }
        };
        let plant =
            match (keys.plant_cmd, keys.connect) {
                (Some(_), Some(_)) => return Err(KeyError::new(
                    "loop.connect",
                    "give either `plant_cmd` (a command to start) or `connect` (HOST:PORT), not \
                     both",
                )),
                (Some(cmd), None) => Some(
                    Endpoint::command_line(&cmd)
                        .map_err(|e| KeyError::new("loop.plant_cmd", e.to_string()))?,
                ),
                (None, Some(addr)) if addr.trim().is_empty() => {
                    return Err(KeyError::new("loop.connect", "must be HOST:PORT, got \"\""))
                }
                (None, Some(addr)) => Some(Endpoint::tcp(addr.trim())),
                (None, None) => None,
            };
        if keys.plant.is_some() && plant.is_some() {
            return Err(KeyError::new(
                "loop.plant",
                "says where the plant is, as `plant_cmd` or `connect` does: give one of them",
            ));
        }
        Ok(Self {
            pacing,
            reply_timeout_s,
            handshake_timeout_s: seconds("handshake_timeout", keys.handshake_timeout, 5.0)?,
            stop_timeout_s: seconds("stop_timeout", keys.stop_timeout, 1.0)?,
            connect_timeout_s: seconds("connect_timeout", keys.connect_timeout, 5.0)?,
            faults_in_a_row: count("faults_in_a_row", keys.faults_in_a_row)?.unwrap_or(10),
            on_stop: keys.on_stop.unwrap_or_default(),
            t_end_s,
            samples: count("samples", keys.samples)?,
            target: keys.target,
            stall,
            checkpoint_every_s,
            out: keys.out,
            record_every: count("record_every", keys.record_every)?.unwrap_or(1),
            final_measurement: keys.final_measurement.unwrap_or(true),
            plant,
            plant_log: keys.plant_log,
            device: keys.plant,
        })
    }

    /// Steps the run's time allows: `round(t_end / dt)`.
    #[must_use]
    pub fn steps(&self, dt_s: f64) -> u64 {
        (self.t_end_s / dt_s).round() as u64
    }

    /// Steps between checkpoints (at least 1).
    #[must_use]
    pub fn checkpoint_steps(&self, dt_s: f64) -> u64 {
        ((self.checkpoint_every_s / dt_s).round() as u64).max(1)
    }

    /// Steps of the stall window (at least 1).
    #[must_use]
    pub fn stall_steps(&self, dt_s: f64) -> Option<u64> {
        self.stall
            .map(|s| ((s.window_s / dt_s).round() as u64).max(1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = r#"
name = "loop-test"
t_end = 2.0
dt = 1e-3
[plant]
kind = "static"
objective = "-(x1^2 + x2^2)"
x0 = [1.0, 1.0]
[controller]
method = "monitoring"
"#;

    fn spec(table: &str) -> Result<LoopSpec, ScenarioError> {
        let s = Scenario::from_toml(&format!("{BASE}\n[loop]\n{table}"), "t.toml")?;
        LoopSpec::from_scenario(&s)
    }

    fn key_of(table: &str) -> String {
        spec(table).unwrap_err().key().unwrap_or("").to_string()
    }

    #[test]
    fn defaults_follow_the_pacing() {
        let s = spec("").unwrap();
        assert_eq!(s.pacing, Pacing::Lockstep);
        assert_eq!(s.reply_timeout_s, 1.0);
        assert_eq!(s.t_end_s, 2.0);
        assert_eq!((s.faults_in_a_row, s.record_every), (10, 1));
        assert_eq!(s.on_stop, OnStop::Last);
        assert_eq!(s.checkpoint_steps(1e-3), 1000);
        let r = spec("pacing = \"realtime\"").unwrap();
        assert_eq!(r.reply_timeout_s, 1e-3);
        assert_eq!(r.steps(1e-3), 2000);
    }

    #[test]
    fn a_bad_key_is_named() {
        assert_eq!(key_of("reply_timout = 1.0"), "loop.reply_timout");
        assert_eq!(key_of("pacing = \"fast\""), "loop.pacing");
        assert_eq!(key_of("on_stop = \"first\""), "loop.on_stop");
        assert_eq!(key_of("reply_timeout = 0.0"), "loop.reply_timeout");
        assert_eq!(key_of("faults_in_a_row = 0"), "loop.faults_in_a_row");
        assert_eq!(key_of("samples = -5"), "loop.samples");
        assert_eq!(key_of("t_end = 1e-4"), "loop.t_end");
        assert_eq!(key_of("stall_tolerance = 0.1"), "loop.stall_tolerance");
        assert_eq!(key_of("stall_window = 0.0"), "loop.stall_window");
        assert_eq!(key_of("target = nan"), "loop.target");
        assert_eq!(key_of("checkpoint_every = -1.0"), "loop.checkpoint_every");
        assert_eq!(
            key_of("plant_cmd = \"python3 p.py\"\nconnect = \"127.0.0.1:1\""),
            "loop.connect"
        );
        assert_eq!(key_of("plant_cmd = \"python3 'open\""), "loop.plant_cmd");
        let e = spec("reply_timeout = 1e9").unwrap_err().to_string();
        assert!(e.contains("t.toml") && e.contains("86400"), "{e}");
    }

    #[test]
    fn a_simulation_ignores_the_table_but_keeps_it() {
        // `smesc run` reads the same file: the table is accepted, typos and all; only the loop
        // checks it.
        let s = Scenario::from_toml(&format!("{BASE}\n[loop]\nreply_timout = 1.0"), "t.toml");
        assert!(s.is_ok());
    }

    #[test]
    fn stall_and_the_plant() {
        let s = spec("stall_window = 0.5\nplant_cmd = \"python3 'my plant.py'\"").unwrap();
        assert_eq!(
            s.stall,
            Some(Stall {
                window_s: 0.5,
                tolerance: 0.0
            })
        );
        assert_eq!(s.stall_steps(1e-3), Some(500));
        let Some(Endpoint::Command { argv, .. }) = s.plant else {
            panic!("a command")
        };
        assert_eq!(argv, ["python3", "my plant.py"]);
    }
}
