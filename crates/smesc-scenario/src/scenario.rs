//! A checked scenario: what a run needs, read from the file's typed tables ([`crate::spec`]),
//! with every key checked against its range before anything runs.
//!
//! Every table refuses unknown keys, so a typo is an error that names it rather than a silent
//! fall-back to a default. Keys that belong to another method than the one selected are
//! accepted: `smesc compare` runs every method from one file.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::error::{Checked, KeyError, ScenarioError};
use crate::methods::{AnyController, ControllerSpec, ControllerTable, InputLimits, Method};
use crate::plants::{self, PlantSpec};
use crate::spec::{typed, DivergenceKeys, MetricsKeys, NoiseKeys, ScenarioKeys};

/// Measurement noise: additive, Gaussian, from a seeded generator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NoiseSpec {
    /// Standard deviation.
    pub std: f64,
    /// Seed of the generator.
    pub seed: u64,
}

/// What the run's metrics are measured against.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MetricsSpec {
    /// `||x - x*||` below this counts as reached (default 0.1).
    pub tolerance: f64,
    /// The residual oscillation is measured over this final fraction of the run (default 0.2).
    pub tail_fraction: f64,
    /// Plants with a known optimum: `|y - y*| < y_tolerance` counts as at the optimum for the
    /// tracking metrics (re-acquisition after a schedule change); without it, the position
    /// test `||p - p*|| < tolerance` is used.
    pub y_tolerance: Option<f64>,
}

impl Default for MetricsSpec {
    fn default() -> Self {
        Self {
            tolerance: 0.1,
            tail_fraction: 0.2,
            y_tolerance: None,
        }
    }
}

/// A checked scenario.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// Scenario name.
    pub name: String,
    /// Free text.
    pub description: Option<String>,
    /// Where it was read from, for messages (`<scenario>` when built from a string).
    pub file: String,
    /// Simulated time (s).
    pub t_end_s: f64,
    /// Fixed step (s), default 1e-4 as in the thesis.
    pub dt_s: f64,
    /// Every k-th sample goes into the trace. Without the key: 10, raised as far as needed for
    /// the trace to stay within [`MAX_AUTO_TRACE_ROWS`] rows (see
    /// [`Scenario::record_every_auto`]).
    pub record_every: usize,
    /// Whether `record_every` was chosen here (the scenario does not give the key) rather than
    /// written in the scenario.
    pub record_every_auto: bool,
    /// The plant.
    pub plant: PlantSpec,
    /// The `[controller]` table.
    pub controller: ControllerTable,
    /// The selected method.
    pub method: Method,
    /// Optional measurement noise.
    pub noise: Option<NoiseSpec>,
    /// Metric settings.
    pub metrics: MetricsSpec,
    /// When the run counts as diverged.
    pub divergence: DivergenceSpec,
    /// Problems found in the keys of methods the file gives a table of their own but does not
    /// select: they do not stop a run of the selected method, and running such a method
    /// reports them as errors.
    pub warnings: Vec<String>,
    /// The `[loop]` table as written, for a real-plant loop (`smesc-loop` checks it); a
    /// simulation ignores it.
    loop_table: Option<toml::Table>,
    /// The TOML text this scenario was read from.
    source: String,
    /// The keys as read from that text, before any was checked: what a variant of this
    /// scenario changes ([`Scenario::with_overrides`]).
    document: toml::Table,
    /// The plant as read from `document`, which a variant that leaves `[plant]` as it is takes
    /// instead of reading it again (`plant` is a copy a caller may change).
    pub(crate) plant_read: Arc<PlantSpec>,
}

/// Default fixed step (s): the thesis' sampling period.
pub const DEFAULT_DT_S: f64 = 1e-4;
/// Default decimation of the trace.
pub const DEFAULT_RECORD_EVERY: usize = 10;
/// A scenario that does not give `record_every` records a trace of at most this many rows
/// (the CSV's rows after its header, the end state included): a long run's trace never
/// outweighs its answer.
pub const MAX_AUTO_TRACE_ROWS: u64 = 100_000;

/// The decimation of a run of `steps` steps whose scenario does not give `record_every`:
/// [`DEFAULT_RECORD_EVERY`], or the smallest decimation that keeps the trace's samples and its
/// end-state row within [`MAX_AUTO_TRACE_ROWS`].
#[must_use]
pub fn auto_record_every(steps: u64) -> usize {
    // Samples are recorded at steps 0, k, 2k, ...: ceil(steps / k) of them, plus the end row.
    let k = steps.div_ceil(MAX_AUTO_TRACE_ROWS - 1).max(1);
    usize::try_from(k)
        .unwrap_or(usize::MAX)
        .max(DEFAULT_RECORD_EVERY)
}
/// At most this many steps in one run (about 10 minutes of a single core).
pub const MAX_STEPS: f64 = 2e10;
/// A scenario file may have at most this many bytes (1 MiB); a larger one (or one that never
/// ends, like `/dev/zero`) is refused after reading this much.
pub const MAX_SCENARIO_BYTES: u64 = 1 << 20;
/// Default of `divergence.factor`: a run has diverged when an input leaves
/// `factor * max(1, max_i |x0_i|)` or the output leaves `factor * max(1, |y(0)|)`.
pub const DEFAULT_DIVERGENCE_FACTOR: f64 = 1e9;

/// A trace's size before the run ([`Scenario::trace_estimate`]), so that a run whose trace
/// would fill the disk can be refused before it starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TraceEstimate {
    /// Rows after the header: the recorded samples and the end state.
    pub rows: u64,
    /// Values in a row.
    pub columns: usize,
}

impl TraceEstimate {
    /// Bytes a CSV value takes with its comma, allowed for: the shortest round-trip form of a
    /// float of a long run, `-0.0123456789012345` or `1234.567890123`, is 13 to 20 (the
    /// shipped scenarios' traces average 13).
    pub const CSV_BYTES_PER_VALUE: u64 = 16;
    /// Bytes a Parquet value takes: a 64-bit value, which Snappy hardly shrinks.
    pub const PARQUET_BYTES_PER_VALUE: u64 = 8;

    /// The values of the trace, `rows * columns`.
    #[must_use]
    pub fn values(&self) -> u64 {
        self.rows.saturating_mul(self.columns as u64)
    }

    /// About how many bytes the trace's file takes: [`Self::values`] at `bytes_per_value`.
    #[must_use]
    pub fn bytes(&self, bytes_per_value: u64) -> u64 {
        self.values().saturating_mul(bytes_per_value)
    }
}

/// When a run counts as diverged (the `[divergence]` table): it stops there, with
/// `stop_reason = "diverged"`, and keeps the trace so far.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DivergenceSpec {
    /// The test is made at all (`divergence.enabled`, default true).
    pub enabled: bool,
    /// The bound as a multiple of the initial scale (`divergence.factor`, > 1, default
    /// [`DEFAULT_DIVERGENCE_FACTOR`]; `inf` keeps only the test for non-finite values).
    pub factor: f64,
}

impl Default for DivergenceSpec {
    fn default() -> Self {
        Self {
            enabled: true,
            factor: DEFAULT_DIVERGENCE_FACTOR,
        }
    }
}

impl Scenario {
    /// Reads and checks a scenario file of at most [`MAX_SCENARIO_BYTES`]. Anything but a
    /// regular file (a folder, a FIFO, a device) is refused before it is opened: opening a
    /// FIFO waits for a writer, and a device may never end.
    pub fn from_file(path: &Path) -> Result<Self, ScenarioError> {
        use std::io::Read;
        let file = path.display().to_string();
        let io = |source| ScenarioError::Io {
            file: file.clone(),
            source,
        };
        let meta = std::fs::metadata(path).map_err(io)?;
        if !meta.is_file() {
            return Err(ScenarioError::NotAFile {
                file,
                what: file_type_name(&meta.file_type()),
                limit: MAX_SCENARIO_BYTES,
            });
        }
        let mut bytes = Vec::new();
        std::fs::File::open(path)
            .map_err(io)?
            .take(MAX_SCENARIO_BYTES + 1)
            .read_to_end(&mut bytes)
            .map_err(io)?;
        if bytes.len() as u64 > MAX_SCENARIO_BYTES {
            return Err(ScenarioError::TooLarge {
                file,
                limit: MAX_SCENARIO_BYTES,
            });
        }
        let text = String::from_utf8(bytes).map_err(|e| ScenarioError::Parse {
            file: file.clone(),
            message: format!(
                "not UTF-8 text (invalid byte at offset {})",
                e.utf8_error().valid_up_to()
            ),
        })?;
        Self::from_toml(&text, &file)
    }

    /// Parses and checks a scenario from TOML text; `file` names it in messages.
    pub fn from_toml(text: &str, file: &str) -> Result<Self, ScenarioError> {
        let table: toml::Table =
            text.parse()
                .map_err(|e: toml::de::Error| ScenarioError::Parse {
                    file: file.to_string(),
                    message: crate::error::clip_lines(e.to_string().trim_end()),
                })?;
        Self::from_table(table, text.to_string(), file, None).map_err(|e| e.in_file(file))
    }

    /// Checks a scenario given as its keys, already parsed (a table of a larger file, or a
    /// variant of another scenario); `file` names it in messages. Its text
    /// ([`Scenario::source_text`]) is the keys written out as TOML.
    pub fn from_document(document: toml::Table, file: &str) -> Result<Self, ScenarioError> {
        Self::checked(document, file, None)
    }

    /// The variant of this scenario with the keys `document`, named `file` in messages.
    pub(crate) fn variant(&self, document: toml::Table, file: &str) -> Result<Self, ScenarioError> {
        Self::checked(document, file, Some(self))
    }

    /// [`Scenario::from_document`], taking the plant of `base` when `[plant]` is the same.
    fn checked(
        document: toml::Table,
        file: &str,
        base: Option<&Self>,
    ) -> Result<Self, ScenarioError> {
        let text = toml::to_string(&document).map_err(|e| ScenarioError::Parse {
            file: file.to_string(),
            message: crate::error::clip_lines(&e.to_string()),
        })?;
        Self::from_table(document, text, file, base).map_err(|e| e.in_file(file))
    }

    fn from_table(
        document: toml::Table,
        source: String,
        file: &str,
        base: Option<&Self>,
    ) -> Checked<Self> {
        let raw: ScenarioKeys = typed(document.clone(), "")?;
        if raw.name.trim().is_empty() {
            return Err(KeyError::new("name", "must not be empty"));
        }
        let t_end_s = raw.t_end;
        if !(t_end_s.is_finite() && t_end_s > 0.0) {
            return Err(KeyError::new(
                "t_end",
                format!("must be a finite time > 0 s, got {t_end_s}"),
            ));
        }
        let dt_s = raw.dt.unwrap_or(DEFAULT_DT_S);
        if !(dt_s.is_finite() && dt_s > 0.0 && dt_s <= t_end_s) {
            return Err(KeyError::new(
                "dt",
                format!("must be > 0 s and at most t_end = {t_end_s} s, got {dt_s}"),
            ));
        }
        if t_end_s / dt_s > MAX_STEPS {
            return Err(KeyError::new(
                "dt",
                format!(
                    "t_end / dt = {:.3e} steps exceeds the limit of {MAX_STEPS:.0e}",
                    t_end_s / dt_s
                ),
            ));
        }
        let record_every = match raw.record_every {
            None => auto_record_every((t_end_s / dt_s).round() as u64),
            Some(k) if k >= 1 => usize::try_from(k).unwrap_or(usize::MAX),
            Some(k) => {
                return Err(KeyError::new(
                    "record_every",
                    format!("must be an integer >= 1, got {k}"),
                ))
            }
        };
        let plant_read = match base {
            Some(b) if b.document.get("plant") == document.get("plant") => {
                Arc::clone(&b.plant_read)
            }
            _ => Arc::new(plants::read(raw.plant)?),
        };
        let plant = PlantSpec::clone(&plant_read);
        let controller = ControllerTable::read(raw.controller)?;
        controller.check_types()?;
        let noise = raw.noise.map(noise).transpose()?;
        let metrics = raw.metrics.map_or(Ok(MetricsSpec::default()), metrics)?;
        let divergence = raw
            .divergence
            .map_or(Ok(DivergenceSpec::default()), divergence)?;
        let mut scenario = Self {
            name: raw.name,
            description: raw.description,
            file: file.to_string(),
            t_end_s,
            dt_s,
            record_every,
            record_every_auto: raw.record_every.is_none(),
            plant,
            method: controller.method(),
            controller,
            noise,
            metrics,
            divergence,
            warnings: Vec::new(),
            loop_table: raw.loop_table,
            source,
            document,
            plant_read,
        };
        // Specify the selected method now, so that a bad controller key is reported before
        // anything runs; a method the file has a table for but does not select only warns.
        scenario.spec_checked(scenario.method)?;
        for m in Method::ALL {
            if m != scenario.method && scenario.controller.own_table(m).is_some() {
                if let Err(e) = scenario.spec_checked(m) {
                    scenario
                        .warnings
                        .push(format!("{file}: the {m} method would not run: {e}"));
                }
            }
        }
        Ok(scenario)
    }

    /// The TOML text the scenario was read from (for a variant, its keys written out).
    #[must_use]
    pub fn source_text(&self) -> &str {
        &self.source
    }

    /// The scenario's keys as read, a TOML table: the source of its variants, and of a scenario
    /// written from it with some keys changed.
    #[must_use]
    pub fn document(&self) -> &toml::Table {
        &self.document
    }

    /// The name as one folder name, for the default output folder `out/<name>`
    /// ([`folder_safe`]), so the folder stays inside `out/` whatever the name says.
    #[must_use]
    pub fn folder_name(&self) -> String {
        folder_safe(&self.name)
    }

    /// Number of inputs `n`.
    #[must_use]
    pub fn inputs(&self) -> usize {
        self.plant.x0.len()
    }

    /// Number of steps the run takes: `round(t_end / dt)`.
    #[must_use]
    pub fn steps(&self) -> u64 {
        (self.t_end_s / self.dt_s).round() as u64
    }

    /// The size of this scenario's trace, known before the run: its rows (every
    /// `record_every`-th step and the end state) and its columns (those of any method: each
    /// has one signal column).
    #[must_use]
    pub fn trace_estimate(&self) -> TraceEstimate {
        let n = self.inputs();
        let position = self.plant.model.as_ref().map_or(0, |m| {
            m.build(&self.plant.x0)
                .map_or(n, |p| smesc_plants::Plant::position_dim(&*p))
        });
        TraceEstimate {
            rows: self.steps().div_ceil(self.record_every as u64) + 1,
            columns: 6 + usize::from(self.noise.is_some()) + 2 * n + position,
        }
    }

    fn spec_checked(&self, method: Method) -> Checked<ControllerSpec> {
        let spec = self.controller.spec(method, self.inputs(), self.dt_s)?;
        self.controller.limits(method, self.inputs())?;
        Ok(spec)
    }

    /// The `[loop]` table as written (keys unchecked: `smesc-loop` reads it).
    #[must_use]
    pub fn loop_table(&self) -> Option<&toml::Table> {
        self.loop_table.as_ref()
    }

    /// The input bounds and rate limits of `method` (`controller.lower`, `upper`, `max_rate`);
    /// `None` when the scenario gives none.
    pub fn input_limits(&self, method: Method) -> Result<Option<InputLimits>, ScenarioError> {
        self.controller
            .limits(method, self.inputs())
            .map_err(|e| e.in_file(&self.file))
    }

    /// The configuration of `method`'s controller from this scenario's keys, with that
    /// method's defaults for the keys not given.
    pub fn controller_spec(&self, method: Method) -> Result<ControllerSpec, ScenarioError> {
        self.spec_checked(method).map_err(|e| e.in_file(&self.file))
    }

    /// Builds the controller of `method`.
    pub fn build_controller(&self, method: Method) -> Result<AnyController, ScenarioError> {
        self.spec_checked(method)
            .and_then(|s| s.build())
            .map_err(|e| e.in_file(&self.file))
    }
}

fn noise(n: NoiseKeys) -> Checked<NoiseSpec> {
    if !(n.std.is_finite() && n.std >= 0.0) {
        return Err(KeyError::new(
            "noise.std",
            format!("must be a finite number >= 0, got {}", n.std),
        ));
    }
    let seed = match n.seed {
        None => 0,
        Some(s) => u64::try_from(s).map_err(|_| {
            KeyError::new("noise.seed", format!("must be an integer >= 0, got {s}"))
        })?,
    };
    Ok(NoiseSpec { std: n.std, seed })
}

fn divergence(d: DivergenceKeys) -> Checked<DivergenceSpec> {
    let mut spec = DivergenceSpec::default();
    if let Some(on) = d.enabled {
        spec.enabled = on;
    }
    if let Some(f) = d.factor {
        if f.is_nan() || f <= 1.0 {
            return Err(KeyError::new(
                "divergence.factor",
                format!("must be a number > 1 (or inf for the non-finite test only), got {f}"),
            ));
        }
        spec.factor = f;
    }
    Ok(spec)
}

fn metrics(m: MetricsKeys) -> Checked<MetricsSpec> {
    let mut metrics = MetricsSpec::default();
    let positive = |key: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(KeyError::new(key, format!("must be > 0, got {v}")))
        }
    };
    if let Some(tol) = m.tolerance {
        metrics.tolerance = positive("metrics.tolerance", tol)?;
    }
    if let Some(f) = m.tail_fraction {
        if !(f > 0.0 && f <= 1.0) {
            return Err(KeyError::new(
                "metrics.tail_fraction",
                format!("must be in (0, 1], got {f}"),
            ));
        }
        metrics.tail_fraction = f;
    }
    if let Some(tol) = m.y_tolerance {
        metrics.y_tolerance = Some(positive("metrics.y_tolerance", tol)?);
    }
    Ok(metrics)
}

/// `text` as one folder name: path separators, `:` and control characters become `_`, and a
/// text of only dots (`.`, `..`) or blanks becomes underscores; anything else is kept as it is.
#[must_use]
pub fn folder_safe(text: &str) -> String {
    let safe: String = text
        .chars()
        .map(|c| {
            if matches!(c, '/' | '\\' | ':') || c.is_control() {
                '_'
            } else {
                c
            }
        })
        .collect();
    if safe.trim().chars().all(|c| c == '.') {
        "_".repeat(safe.len().max(1))
    } else {
        safe
    }
}

/// What a file that is not a regular file is, in words.
fn file_type_name(t: &std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if t.is_dir() {
        "a folder"
    } else {
        "not a regular file"
    }
}

/// Resolves `path` against the folder of a scenario file.
#[must_use]
pub fn relative_to(scenario_file: &Path, path: &Path) -> PathBuf {
    match scenario_file.parent() {
        Some(dir) if path.is_relative() => dir.join(path),
        _ => path.to_path_buf(),
    }
}
