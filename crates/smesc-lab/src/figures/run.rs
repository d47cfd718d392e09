//! The runs behind the figures (each scenario run once) and the drawing helpers they share.

use std::cell::OnceCell;
use std::collections::HashMap;
use std::path::PathBuf;
use std::rc::Rc;

use smesc_core::MonitoringConfig;
use smesc_plot::{
    plot_lines, plot_run_panel, Axes, Formats, Line, LineStyle, MapFn, PlotOptions, RunPanel,
};
use smesc_sim::{ControllerSpec, RunOptions, RunOutput, Scenario, ScenarioError, Summary};

use super::{names, FiguresOptions, QUICK_T_END};
use crate::plots::{map_fn, series, window};
use crate::{Field, LabError};

/// An open-loop trace: `(t, y, z columns)`.
pub(super) type OpenLoop = (Vec<f64>, Vec<f64>, Vec<Vec<f64>>);

/// One run of a shipped scenario.
pub(super) struct Run {
    pub scenario: Scenario,
    pub out: RunOutput,
    open: OnceCell<OpenLoop>,
}

impl Run {
    /// The summary.
    pub fn summary(&self) -> &Summary {
        &self.out.summary
    }

    /// The controller the run used.
    pub fn spec(&self) -> Result<ControllerSpec, LabError> {
        Ok(self.scenario.controller_spec(self.scenario.method)?)
    }

    /// The monitoring controller's parameters.
    pub fn monitoring(&self) -> Result<MonitoringConfig, LabError> {
        self.spec()?.monitoring().copied().ok_or_else(|| {
            LabError::Unmeasurable(format!(
                "{}: the figure shows a monitoring-function run",
                self.scenario.file
            ))
        })
    }

    /// The cyclic search period `Ts` (s) as the controller runs it (after any time scaling).
    pub fn period(&self) -> Result<f64, LabError> {
        self.spec()?.period_s().ok_or_else(|| {
            LabError::Unmeasurable(format!(
                "{}: the figure shows a cyclic search",
                self.scenario.file
            ))
        })
    }

    /// A number of the `[controller]` table as the scenario writes it (for its method).
    pub fn key(&self, name: &str) -> Option<f64> {
        let table = self.scenario.controller.merged(self.scenario.method);
        let v = table.get(name)?;
        v.as_float().or_else(|| v.as_integer().map(|i| i as f64))
    }

    /// A word of the scenario's text, `[table] key = "word"`.
    pub fn word(&self, table: &str, key: &str) -> Option<String> {
        let doc = self.scenario.document();
        Some(doc.get(table)?.get(key)?.as_str()?.to_string())
    }

    /// The rows `[t0, t1]` of the trace.
    pub fn window(&self, t0: f64, t1: f64) -> (usize, usize) {
        window(&self.out.trace, t0, t1)
    }

    /// All the recorded rows.
    pub fn all(&self) -> (usize, usize) {
        (0, self.out.trace.len())
    }

    /// The open loop of a dynamic plant run: the same plant with the input held at `v(0)`,
    /// sampled at the trace's rows, as `(t, y, z columns)`; run once.
    pub fn open_loop(&self) -> Result<&OpenLoop, LabError> {
        if let Some(o) = self.open.get() {
            return Ok(o);
        }
        let out = smesc_sim::run::run_open_loop(&self.scenario, RunOptions::default())?;
        let n = self.out.trace.len().min(out.trace.len());
        let tr = out.trace;
        let open = (
            tr.t[..n].to_vec(),
            tr.y[..n].to_vec(),
            tr.position.iter().map(|c| c[..n].to_vec()).collect(),
        );
        Ok(self.open.get_or_init(|| open))
    }

    /// The position `z` of a plant run.
    pub fn z(&self) -> Vec<&[f64]> {
        self.out.trace.position.iter().map(|c| &c[..]).collect()
    }

    /// `x(0) = (a, b)`.
    pub fn x0_label(&self) -> String {
        format!("x(0) = {}", tuple(&self.scenario.plant.x0))
    }

    /// `z0 = (a, b)`, from the trace's first row.
    pub fn z0_label(&self) -> String {
        let z0: Vec<f64> = self
            .z()
            .iter()
            .map(|c| c.first().copied().unwrap_or(f64::NAN))
            .collect();
        format!("z0 = {}", tuple(&z0))
    }

    /// `v(0)` as the scenario resolves it: `0` when every component is 0, else `(a, b)`.
    pub fn v0(&self) -> String {
        let v0 = &self.scenario.plant.x0;
        if v0.iter().all(|v| *v == 0.0) {
            "0".into()
        } else {
            tuple(v0)
        }
    }

    /// The time scaling factor `eta` of ch. 4 (1 when the scenario does not scale).
    pub fn eta(&self) -> f64 {
        self.key("eta").unwrap_or(1.0)
    }

    /// The period rule of the time scaling in the thesis' notation: `Ts eta` or `Ts / eta`.
    pub fn rule(&self) -> &'static str {
        match self.word("controller", "period_rule").as_deref() {
            Some("divide") => "Ts / eta",
            Some("multiply") => "Ts eta",
            _ => "Ts",
        }
    }

    /// Whether the plant starts at rest (`plant.initial = "rest"`).
    pub fn starts_at_rest(&self) -> bool {
        self.word("plant", "initial").as_deref() == Some("rest")
    }

    /// A chapter-4 run's setting in words: `eta = 0.01, Ts eta, v(0) = 0` or `from rest,
    /// eta = 0.001, Ts / eta`, with `rho` if asked.
    pub fn setting(&self, with_rho: bool) -> String {
        let mut parts = Vec::new();
        if self.starts_at_rest() {
            parts.push("from rest".to_string());
        }
        if self.eta() != 1.0 {
            parts.push(format!("eta = {}", self.eta()));
            parts.push(self.rule().to_string());
        }
        if !self.starts_at_rest() {
            parts.push(format!("v(0) = {}", self.v0()));
        }
        if let (true, Some(rho)) = (with_rho, self.key("rho")) {
            parts.push(format!("rho = {rho}"));
        }
        parts.join(", ")
    }
}

/// `(a, b, ...)` with each number as written.
pub(super) fn tuple(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{x}")).collect();
    format!("({})", parts.join(", "))
}

/// A list of numbers as a scenario writes them: `0.05` when they are all equal, else
/// `(100, 130)`.
pub(super) fn same_or_tuple(v: &[f64]) -> String {
    match v {
        [first, rest @ ..] if rest.iter().all(|x| x == first) => format!("{first}"),
        _ => tuple(v),
    }
}

/// The figures' shared state: where to draw and the runs so far.
pub(super) struct Ctx {
    pub dir: PathBuf,
    scenarios: PathBuf,
    quick: bool,
    formats: Formats,
    runs: HashMap<&'static str, Rc<Run>>,
}

impl Ctx {
    pub fn new(opts: &FiguresOptions) -> Self {
        Self {
            dir: opts.out.clone(),
            scenarios: opts.scenarios.clone(),
            quick: opts.quick,
            formats: opts.formats,
            runs: HashMap::new(),
        }
    }

    /// The run of a shipped scenario (run once, then kept).
    pub fn run(&mut self, file: &'static str) -> Result<Rc<Run>, LabError> {
        if let Some(r) = self.runs.get(file) {
            return Ok(r.clone());
        }
        let path = self.scenarios.join(file);
        let mut scenario = Scenario::from_file(&path).map_err(|e| match e {
            ScenarioError::Io { .. } => LabError::option_value(
                Field::Scenarios,
                self.scenarios.display().to_string(),
                e.to_string(),
            ),
            e => e.into(),
        })?;
        if self.quick && scenario.t_end_s > QUICK_T_END {
            scenario =
                scenario.with_overrides(&[("t_end".into(), toml::Value::Float(QUICK_T_END))])?;
        }
        let out = smesc_sim::run(&scenario, RunOptions { record: true })?;
        let run = Rc::new(Run {
            scenario,
            out,
            open: OnceCell::new(),
        });
        self.runs.insert(file, run.clone());
        Ok(run)
    }

    /// A full-resolution run (every step recorded) of `run`'s scenario over `[0, t_end]`.
    pub fn fine(&self, run: &Run, t_end: f64) -> Result<RunOutput, LabError> {
        let s = run.scenario.with_overrides(&[
            ("t_end".into(), toml::Value::Float(t_end)),
            ("record_every".into(), toml::Value::Integer(1)),
        ])?;
        Ok(smesc_sim::run(&s, RunOptions { record: true })?)
    }

    pub fn opts(&self, title: String) -> PlotOptions {
        PlotOptions {
            formats: self.formats,
            ..PlotOptions::titled(title)
        }
    }

    /// Draws `lines` into `stem`.
    pub fn lines(
        &self,
        stem: &str,
        title: String,
        axes: &Axes,
        lines: &[Line],
    ) -> Result<Vec<String>, LabError> {
        let written = plot_lines(lines, axes, &self.opts(title), &self.dir, stem)
            .map_err(LabError::plot(format!("cannot draw {stem}")))?;
        Ok(names(&written))
    }

    /// Draws one of the run figures of `smesc run --plot` over rows `range` of `run` into
    /// `stem`.
    pub fn panel(
        &self,
        run: &Run,
        range: (usize, usize),
        title: String,
        panel: RunPanel,
        stem: &str,
    ) -> Result<Vec<String>, LabError> {
        let s = series(
            &run.out.trace,
            range,
            run.scenario.plant.optimum.as_deref(),
            run.summary().y_optimum,
        );
        let map = map_fn(&run.scenario);
        let map: &MapFn = &map;
        let written = plot_run_panel(&s, Some(map), panel, &self.opts(title), &self.dir, stem)
            .map_err(LabError::plot(format!("cannot draw {stem}")))?;
        Ok(names(&written))
    }

    /// The search-direction indicators (1 while direction i is active, named `{sym}i`) over
    /// `[0, t1]`.
    pub fn directions(
        &self,
        r: &Run,
        t1: f64,
        sym: &str,
        stem: &str,
        title: String,
    ) -> Result<Vec<String>, LabError> {
        let tr = &r.out.trace;
        let (a, b) = r.window(0.0, t1);
        let t = &tr.t[a..b];
        let ind: Vec<Vec<f64>> = (1..=tr.x.len() as u32)
            .map(|i| {
                let active = |&d: &u32| if d == i { 1.0 } else { 0.0 };
                tr.direction[a..b].iter().map(active).collect()
            })
            .collect();
        let lines: Vec<Line> = ind
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let l = Line::new(format!("{sym}{}", i + 1), t, v);
                if i % 2 == 1 {
                    l.style(LineStyle::Dashed)
                } else {
                    l
                }
            })
            .collect();
        let axes = Axes {
            y_range: Some((-0.1, 1.3)),
            ..Axes::new("time (s)", format!("{sym}_i (1 = direction i active)"))
        };
        self.lines(stem, title, &axes, &lines)
    }
}
