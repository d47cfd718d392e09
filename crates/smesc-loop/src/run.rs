//! [`Loop`]: a scenario's controller on a running plant, through the simulator's one engine.

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::{mpsc, Arc};
use std::time::Duration;

use smesc_core::Controller;
use smesc_link::{Endpoint, LinkError, Pacer, Stderr};
use smesc_sim::engine::{simulate, Outcome, Setup, StopReason};
use smesc_sim::observe::{tail_start, Faults, Metrics};
use smesc_sim::{with_controller, EndState, InputLimits, Scenario, Summary};

use crate::checkpoint::{write_atomic, Checkpoint, LoopState, CHECKPOINT_FILE};
use crate::control::{Controlled, LoopControl};
use crate::error::LoopError;
use crate::journal::Journal;
use crate::observe::{Criteria, Header, LoopObserver};
use crate::plant::{Connection, LinkConnection, PlantInfo, RealPlant};
use crate::spec::{LoopSpec, OnStop};
use crate::status::{StatusFeed, StatusHook};
use crate::summary::{BoundsReport, LoopDetails, LoopSummary};

/// The copy of the scenario (with any overrides) that a resumed run reads.
pub const SCENARIO_FILE: &str = "scenario.toml";
/// The summary's file name.
pub const SUMMARY_FILE: &str = "summary.json";

/// Options of a loop that do not belong in the scenario.
#[derive(Clone, Debug)]
pub struct LoopOptions {
    /// The output folder, overriding `[loop] out` (a resumed run keeps its own folder).
    ///
    /// By default, `[loop] out`, or `out/<scenario name>-loop`.
    pub out: Option<PathBuf>,
    /// Start afresh in a folder that holds a checkpoint, replacing its files.
    ///
    /// By default, such a folder is refused ([`LoopError::Occupied`]).
    pub overwrite: bool,
    /// A flag that, once set (by a Ctrl-C or SIGTERM handler, a GUI's stop button), stops the
    /// loop after the sample in flight, safely.
    ///
    /// By default, none.
    pub interrupt: Option<Arc<AtomicBool>>,
    /// The controller's name and version sent to the plant in the handshake.
    ///
    /// By default, `smesc` and this crate's version.
    pub controller_name: String,
    /// Where the run's status goes while it runs ([`crate::LoopStatus`]): after the first
    /// sample, then at most once per `status_every` of wall time, and once more at the stop.
    ///
    /// By default, nowhere.
    pub status: Option<StatusHook>,
    /// The period of the status.
    ///
    /// By default, 1 s.
    pub status_every: Duration,
    /// An operator's handle: pause, resume, go to the best input, stop to a chosen input, and
    /// a status to read while the loop runs ([`LoopControl`]).
    ///
    /// By default, none.
    pub control: Option<Arc<LoopControl>>,
}

impl Default for LoopOptions {
    fn default() -> Self {
        Self {
            out: None,
            overwrite: false,
            interrupt: None,
            controller_name: concat!("smesc ", env!("CARGO_PKG_VERSION")).to_string(),
            status: None,
            status_every: Duration::from_secs(1),
            control: None,
        }
    }
}

/// A finished loop: its summary and the files it wrote.
#[derive(Clone, Debug)]
pub struct LoopReport {
    /// The summary (also in `summary.json`).
    pub summary: LoopSummary,
    /// The output folder.
    pub dir: PathBuf,
    /// The files written: trace, fault log, checkpoint, summary, scenario copy, and any rows
    /// moved aside on resume.
    pub files: Vec<PathBuf>,
}

/// A loop ready to run: the scenario and its `[loop]` table checked, the output folder chosen
/// (fresh, or a run to resume). Nothing has been written and no plant contacted yet.
#[derive(Clone, Debug)]
pub struct Loop {
    scenario: Scenario,
    spec: LoopSpec,
    dir: PathBuf,
    checkpoint: Option<Checkpoint>,
    options: LoopOptions,
}

impl Loop {
    /// A fresh run of `scenario`'s controller.
    ///
    /// # Errors
    /// [`LoopError::Scenario`] for a bad `[loop]`, controller or bound key;
    /// [`LoopError::Occupied`] when the output folder holds a checkpoint and
    /// [`LoopOptions::overwrite`] is not set.
    pub fn new(scenario: Scenario, options: LoopOptions) -> Result<Self, LoopError> {
        let spec = LoopSpec::from_scenario(&scenario)?;
        scenario.build_controller(scenario.method)?;
        scenario.input_limits(scenario.method)?;
        let dir = options
            .out
            .clone()
            .or_else(|| spec.out.clone())
            .unwrap_or_else(|| Path::new("out").join(format!("{}-loop", scenario.folder_name())));
        if !options.overwrite && dir.join(CHECKPOINT_FILE).exists() {
            let step = Checkpoint::read(&dir).map_or(0, |c| c.next_step);
            return Err(LoopError::Occupied { dir, step });
        }
        Ok(Self {
            scenario,
            spec,
            dir,
            checkpoint: None,
            options,
        })
    }

    /// The run in folder `dir`, to continue from its checkpoint, with its scenario copy
    /// changed by `sets` (e.g. `loop.t_end = 40` to run longer; a change of the controller's
    /// parameters is refused by its snapshot).
    ///
    /// # Errors
    /// [`LoopError::Checkpoint`] when the checkpoint is missing, damaged, or does not belong to
    /// the scenario (name, method, inputs, `dt`); [`LoopError::Scenario`] for a bad key.
    pub fn resume(
        dir: &Path,
        sets: &[(String, toml::Value)],
        options: LoopOptions,
    ) -> Result<Self, LoopError> {
        let checkpoint = Checkpoint::read(dir)?;
        let mut scenario = Scenario::from_file(&dir.join(SCENARIO_FILE))?;
        if !sets.is_empty() {
            scenario = scenario.with_overrides(sets)?;
        }
        let path = dir.join(CHECKPOINT_FILE);
        let differs = |what: &str, ours: String, theirs: String| {
            LoopError::checkpoint(
                &path,
                format!("the checkpoint is of a run with {what} {theirs}, the scenario has {ours}"),
            )
        };
        if checkpoint.scenario != scenario.name {
            return Err(differs("name", scenario.name, checkpoint.scenario));
        }
        if checkpoint.method != scenario.method {
            return Err(differs(
                "method",
                scenario.method.name().into(),
                checkpoint.method.name().into(),
            ));
        }
        if checkpoint.n != scenario.inputs() {
            return Err(differs(
                "inputs",
                scenario.inputs().to_string(),
                checkpoint.n.to_string(),
            ));
        }
        if checkpoint.dt.to_bits() != scenario.dt_s.to_bits() {
            return Err(differs(
                "dt",
                scenario.dt_s.to_string(),
                checkpoint.dt.to_string(),
            ));
        }
        let spec = LoopSpec::from_scenario(&scenario)?;
        // Known before any plant is contacted: refuse here, not after its handshake.
        let planned = spec.samples.map_or(spec.steps(scenario.dt_s), |m| {
            m.min(spec.steps(scenario.dt_s))
        });
        if checkpoint.next_step >= planned {
            return Err(LoopError::Complete {
                path,
                step: checkpoint.next_step,
                planned,
            });
        }
        Ok(Self {
            scenario,
            spec,
            dir: dir.to_path_buf(),
            checkpoint: Some(checkpoint),
            options,
        })
    }

    /// The scenario.
    #[must_use]
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The checked `[loop]` table.
    #[must_use]
    pub fn spec(&self) -> &LoopSpec {
        &self.spec
    }

    /// The interrupt flag of the loop's options ([`LoopOptions::interrupt`]), for a
    /// connection that waits on its own (a native connector's settle times).
    #[must_use]
    pub fn interrupt(&self) -> Option<Arc<AtomicBool>> {
        self.options.interrupt.clone()
    }

    /// The output folder.
    #[must_use]
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The step a resumed run continues at (`None` for a fresh run).
    #[must_use]
    pub fn resumes_at(&self) -> Option<u64> {
        self.checkpoint.as_ref().map(|c| c.next_step)
    }

    /// One line on what is about to run: `NAME: METHOD on PLANT (ENDPOINT), PACING`, and
    /// `, resuming at step K` for a resumed run.
    #[must_use]
    pub fn describe(&self, info: &PlantInfo) -> String {
        format!(
            "{}: {} on {} ({}), {}{}",
            self.scenario.name,
            self.scenario.method,
            info.name.as_deref().unwrap_or("the plant"),
            info.endpoint,
            self.spec.pacing.name(),
            self.resumes_at()
                .map(|k| format!(", resuming at step {k}"))
                .unwrap_or_default(),
        )
    }

    /// Opens the smesc link to the plant at `endpoint`, or where `[loop]` says, and runs the
    /// handshake.
    ///
    /// # Errors
    /// [`LoopError::NoPlant`] when neither says where the plant is; [`LoopError::Link`] when
    /// it cannot be started, reached, or refuses the session.
    pub fn connect(
        &self,
        endpoint: Option<Endpoint>,
    ) -> Result<(LinkConnection, PlantInfo), LoopError> {
        let mut endpoint = endpoint
            .or_else(|| self.spec.plant.clone())
            .ok_or(LoopError::NoPlant)?;
        if let Some(log) = &self.spec.plant_log {
            fs::create_dir_all(&self.dir).map_err(|e| LoopError::io(&self.dir, e))?;
            endpoint = endpoint.with_stderr(Stderr::Log(self.dir.join(log)));
        }
        if matches!(endpoint, Endpoint::Tcp { .. }) {
            endpoint =
                endpoint.with_connect_timeout(Duration::from_secs_f64(self.spec.connect_timeout_s));
        }
        let where_ = endpoint.describe();
        let bounds = self
            .scenario
            .input_limits(self.scenario.method)?
            .map(|l| (l.lower, l.upper));
        LinkConnection::open(
            endpoint,
            &self.spec,
            self.scenario.inputs(),
            self.scenario.dt_s,
            &self.options.controller_name,
            self.options.interrupt.clone(),
            bounds,
        )
        .map_err(|e| self.refused(e, &where_))
    }

    /// Writes the summary of a run the handshake refused (`stop_reason = "refused"`, no
    /// samples) when the error is a refusal and the folder holds no summary yet (a resumed
    /// run's is kept); returns the error.
    fn refused(&self, e: LoopError, endpoint: &str) -> LoopError {
        if !e.is_refusal() || self.dir.join(SUMMARY_FILE).exists() {
            return e;
        }
        let s = &self.scenario;
        let summary = serde_json::json!({
            "name": s.name,
            "method": s.method.name(),
            "n": s.inputs(),
            "steps": 0,
            "stop_reason": "refused",
            "cancelled": true,
            "plant": "link",
            "loop": {
                "endpoint": endpoint,
                "pacing": self.spec.pacing.name(),
                "samples": 0,
                "stop_detail": e.to_string(),
                "refused": true,
            },
        });
        let text = serde_json::to_string_pretty(&summary).unwrap_or_default();
        // The refusal is reported whether or not its summary could be written.
        if fs::create_dir_all(&self.dir).is_ok() {
            let _ = write_atomic(&self.dir, SUMMARY_FILE, format!("{text}\n").as_bytes());
        }
        e
    }

    /// Connects over the smesc link ([`Loop::connect`]) and runs.
    ///
    /// # Errors
    /// As [`Loop::connect`] and [`Loop::run`].
    pub fn run_link(self, endpoint: Option<Endpoint>) -> Result<LoopReport, LoopError> {
        let (connection, info) = self.connect(endpoint)?;
        self.run(connection, info)
    }

    /// Runs the controller on the plant behind `connection`, which described itself as
    /// `info`, until a stop criterion, a fault limit, a lost plant or the interrupt flag ends
    /// the run; leaves the plant at the configured input and writes the summary.
    ///
    /// # Errors
    /// Only what prevents the run from starting (the plant's inputs or bounds do not fit the
    /// scenario, the checkpoint does not fit the controller, the output folder cannot be
    /// written) or its files from being written at the end. Faults of the plant are not
    /// errors: they end the run with a `stop_reason`.
    pub fn run<C: Connection>(
        self,
        connection: C,
        info: PlantInfo,
    ) -> Result<LoopReport, LoopError> {
        let controller = self.scenario.build_controller(self.scenario.method)?;
        let endpoint = info.endpoint.clone();
        with_controller!(controller, c => self.drive(c, connection, info))
            .map_err(|e| self.refused(e, &endpoint))
    }

    fn drive<K: Controller, C: Connection>(
        &self,
        controller: K,
        connection: C,
        info: PlantInfo,
    ) -> Result<LoopReport, LoopError> {
        let control = self.options.control.clone();
        let mut controller = Controlled::new(controller, control.as_deref());
        let s = &self.scenario;
        let (n, dt, method) = (s.inputs(), s.dt_s, s.method);
        if info.values.len() != n {
            return Err(LoopError::Link(LinkError::InputCount {
                expected: n,
                plant: info.values.len(),
                names: info.inputs.join(", "),
            }));
        }
        let limits = effective_limits(s.input_limits(method)?, &info)?;
        let dir = &self.dir;
        fs::create_dir_all(dir).map_err(|e| LoopError::io(dir, e))?;

        let spec = &self.spec;
        let planned = spec
            .samples
            .map_or(spec.steps(dt), |m| m.min(spec.steps(dt)));
        // The residual is measured over the final part of `t_end`, as in a simulation, whatever
        // stops the run (a sample count given for one session and raised on resume must not
        // move it).
        let mut metrics = Metrics::new(
            n,
            s.metrics.tolerance,
            tail_start(spec.steps(dt), s.metrics.tail_fraction),
        );
        let epsilon = s.controller_spec(method)?.epsilon().unwrap_or(f64::NAN);
        let mut faults = Faults::new(epsilon, dt, None);
        let ckpt_path = dir.join(CHECKPOINT_FILE);
        let (theta, first_step, state, journal) = match &self.checkpoint {
            None => {
                let state = LoopState {
                    initial: info.values.clone(),
                    sessions: 1,
                    ..LoopState::default()
                };
                let journal = Journal::create(dir, n, method.signal())?;
                (info.values.clone(), 0, state, journal)
            }
            Some(c) => {
                if c.next_step >= planned {
                    return Err(LoopError::checkpoint(&ckpt_path, "the run is complete"));
                }
                controller.restore_state(&c.controller).map_err(|e| {
                    LoopError::checkpoint(&ckpt_path, format!("the controller's snapshot: {e}"))
                })?;
                metrics
                    .restore_state(&c.metrics)
                    .map_err(|e| LoopError::checkpoint(&ckpt_path, format!("metrics: {e}")))?;
                faults
                    .restore_state(&c.faults)
                    .map_err(|e| LoopError::checkpoint(&ckpt_path, format!("faults: {e}")))?;
                if c.theta.len() != n || c.theta.iter().any(|v| !v.is_finite()) {
                    return Err(LoopError::checkpoint(
                        &ckpt_path,
                        "its input is not n finite values",
                    ));
                }
                let mut state = c.state.clone();
                state.sessions += 1;
                let journal =
                    Journal::resume(dir, n, method.signal(), c.next_step, c.trace, c.fault_log)?;
                (c.theta.clone(), c.next_step, state, journal)
            }
        };
        write_atomic(dir, SCENARIO_FILE, s.source_text().as_bytes())?;

        let pacer = Pacer::for_session(spec.pacing, dt)?;
        let (tx, rx) = mpsc::channel();
        let optimum = match (&s.plant.model, &s.plant.optimum) {
            // A static map's optimum as the scenario gives it; y* from its model of the map.
            (None, Some(x)) => Some((x.clone(), s.plant.map.eval(x) + 0.0)),
            _ => None,
        };
        let mut plant = RealPlant::new(
            connection,
            n,
            pacer,
            Duration::from_secs_f64(spec.reply_timeout_s),
            tx,
        )
        .with_optimum(optimum)
        .with_interrupt(self.options.interrupt.clone())
        .with_control(control.clone())
        .with_final_measurement(spec.final_measurement)
        .starting_at(
            info.values.clone(),
            first_step,
            max_steps(limits.as_ref(), n, dt),
        );
        let header = Header {
            scenario: s.name.clone(),
            method,
            n,
            dt,
        };
        let before = state.clone();
        let criteria = Criteria {
            sense: Criteria::sense_of(s.controller_spec(method)?.goal()),
            // A sample count at or beyond t_end is reached as the end.
            samples: spec.samples.filter(|&m| m < spec.steps(dt)),
            target: spec.target,
            stall: spec.stall_steps(dt).zip(spec.stall.map(|st| st.tolerance)),
            faults_in_a_row: spec.faults_in_a_row,
            interrupt: self.options.interrupt.clone(),
            control: control.clone(),
        };
        let mut observer = LoopObserver::new(
            header,
            dir.clone(),
            rx,
            journal,
            metrics,
            faults,
            state,
            criteria,
            spec.record_every,
            spec.checkpoint_steps(dt),
        );
        observer.status = self.options.status.clone().map(|hook| {
            let t_end = spec.steps(dt) as f64 * dt;
            StatusFeed::new(hook, self.options.status_every, t_end, spec.pacing.name())
        });
        let setup = Setup {
            x0: &theta,
            steps: spec.steps(dt),
            dt_s: dt,
            noise: None,
            change_times: &[],
            first_step,
            limits: limits.as_ref().map(InputLimits::limits),
        };
        if let Some(c) = &control {
            c.begin(spec.pacing.name(), dt);
        }
        let out = simulate(&mut controller, &mut plant, &setup, &mut observer);

        let final_measured = out.y.is_finite();
        if let Some(event) = plant.final_event.take() {
            observer.account(&event, out.t_end, out.steps);
        }
        // The pacer is the authority on late ticks (it also judges the last one).
        let pacing = plant.finish_pacing();
        {
            let st = &mut observer.state;
            st.late = before.late + pacing.late;
            st.skipped = before.skipped + pacing.skipped;
            st.total_overrun_s = before.total_overrun_s + pacing.total_overrun.as_secs_f64();
            st.max_overrun_s = before.max_overrun_s.max(pacing.max_overrun.as_secs_f64());
        }
        observer.add_wall_time(Duration::from_secs_f64(out.wall_time_s));

        // Safety first: leave the plant where the scenario says, then write.
        let detail = observer
            .stop_detail
            .take()
            .unwrap_or_else(|| match out.stop {
                StopReason::End => format!("t_end = {} s reached", out.t_end),
                other => other.name().to_string(),
            });
        // An operator's stop names its own input.
        let on_stop = control
            .as_ref()
            .and_then(|c| c.stop_requested())
            .filter(|_| out.stop == StopReason::Cancelled)
            .unwrap_or(spec.on_stop);
        let mut stop_inputs = match on_stop {
            // The input the plant was last sampled at, not the controller's next one.
            OnStop::Last => plant.last_sent.clone(),
            OnStop::Best => observer
                .state
                .best
                .as_ref()
                .map_or_else(|| out.x.clone(), |b| b.x.clone()),
            OnStop::Initial => observer.state.initial.clone(),
        };
        if let Some(l) = &limits {
            for (v, (lo, hi)) in stop_inputs.iter_mut().zip(l.lower.iter().zip(&l.upper)) {
                *v = v.clamp(*lo, *hi);
            }
        }
        let stop_words = format!("{}: {detail}", out.stop.name());
        let stopped = plant
            .connection()
            .stop_kind(&stop_inputs, out.stop.name(), &stop_words);
        if let Some(feed) = &mut observer.status {
            feed.stopped(&observer.state, out.t_end, out.y, &out.x, out.stop.name());
        }
        observer.state.stale_discarded =
            before.stale_discarded + plant.connection().stale_discarded();
        observer.state.stray_lines = before.stray_lines + plant.connection().stray_lines();
        observer.state.ramp_samples = before.ramp_samples + plant.ramp_samples;

        let end = EndState {
            t: out.t_end,
            y: out.y,
            x: out.x.clone(),
            position: Vec::new(),
        };
        let mut end_row_bytes = 0;
        let mut write_problem = None;
        match observer.journal.end_row(&end) {
            Ok(b) => end_row_bytes = b,
            Err(e) => write_problem = Some(LoopError::io(dir.join(crate::journal::TRACE_FILE), e)),
        }
        let mut words = vec![0; controller.state_len()];
        controller.save_state(&mut words).map_err(|e| {
            LoopError::checkpoint(&ckpt_path, format!("the controller's snapshot failed: {e}"))
        })?;
        let checkpoint =
            observer.checkpoint(out.steps, &out.x, words, Some(out.stop), end_row_bytes);
        checkpoint.write(dir)?;

        let summary = self.summary(
            &out,
            &observer,
            &info,
            limits.as_ref(),
            LoopEnd {
                detail,
                on_stop,
                stop_inputs,
                stop_sent: stopped.sent,
                stop_delivered: stopped.delivered,
                stop_error: stopped.error,
                final_measured,
                resumed_at: self.checkpoint.as_ref().map(|c| c.next_step),
                trace_rows: observer.journal.marks().0.rows + u64::from(end_row_bytes > 0),
            },
        );
        let text = serde_json::to_string_pretty(&summary)
            .map_err(|e| LoopError::io(dir.join(SUMMARY_FILE), std::io::Error::other(e)))?;
        let summary_path = write_atomic(dir, SUMMARY_FILE, format!("{text}\n").as_bytes());
        if let Some(c) = &control {
            let d = &summary.details;
            c.finish(
                summary.run.stop_reason.name(),
                &d.stop_detail,
                &d.stop_inputs,
                &d.stop_status,
            );
        }
        let summary_path = summary_path?;
        if let Some(e) = write_problem {
            return Err(e);
        }
        let mut files: Vec<PathBuf> = observer.journal.paths().into();
        files.extend([ckpt_path, summary_path, dir.join(SCENARIO_FILE)]);
        files.extend(observer.journal.aside_files.iter().cloned());
        Ok(LoopReport {
            summary,
            dir: dir.clone(),
            files,
        })
    }

    fn summary(
        &self,
        out: &Outcome,
        observer: &LoopObserver,
        info: &PlantInfo,
        limits: Option<&InputLimits>,
        end: LoopEnd,
    ) -> LoopSummary {
        let s = &self.scenario;
        let dt = s.dt_s;
        let st = &observer.state;
        let error_final = out.optimum.as_ref().map(|(opt, _)| {
            out.x
                .iter()
                .zip(opt)
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
                .sqrt()
        });
        let y_optimum = out.optimum.as_ref().map(|(_, y)| *y);
        // Without a final measurement, the reach time is judged on the last one.
        let y_judged = if out.y.is_finite() {
            out.y
        } else {
            st.last_y.unwrap_or(f64::NAN)
        };
        let m = observer
            .metrics
            .report(dt, out.t_end, error_final, y_judged);
        let warnings =
            smesc_sim::measurement_warnings(out.steps, observer.faults.non_finite(), &m.residual);
        let run = Summary {
            name: s.name.clone(),
            method: s.method,
            n: s.inputs(),
            steps: out.steps,
            t_end: out.t_end,
            dt,
            x_final: out.x.clone(),
            y_final: out.y,
            optimum: out.optimum.as_ref().map(|(opt, _)| opt.clone()),
            y_optimum,
            error_final,
            y_error_final: y_optimum
                .map(|ys| (out.y - ys).abs())
                .filter(|e| e.is_finite()),
            reach_time: m.reach_time,
            first_reach_time: m.first_reach_time,
            tolerance: s.metrics.tolerance,
            residual: m.residual,
            control_effort: m.control_effort,
            switches: m.switches,
            non_finite_measurements: observer.faults.non_finite(),
            measurements_finite: smesc_sim::finite_fraction(
                out.steps,
                observer.faults.non_finite(),
            ),
            warnings,
            discretization: observer.faults.discretization(out.steps),
            trace_rows: usize::try_from(end.trace_rows).unwrap_or(usize::MAX),
            record_every: usize::try_from(self.spec.record_every).unwrap_or(usize::MAX),
            record_every_auto: false,
            cancelled: out.stop != StopReason::End,
            stop_reason: out.stop,
            wall_time_s: st.wall_time_s,
            // This session's pace.
            steps_per_second: if out.wall_time_s > 0.0 {
                out.steps.saturating_sub(end.resumed_at.unwrap_or(0)) as f64 / out.wall_time_s
            } else {
                f64::INFINITY
            },
            plant: "link".into(),
            z_final: None,
            open_loop_y_final: None,
            tracking: None,
        };
        let finite = |v: &[f64]| -> Vec<Option<f64>> {
            v.iter().map(|x| x.is_finite().then_some(*x)).collect()
        };
        let details = LoopDetails {
            pacing: self.spec.pacing.name().into(),
            sample_period_s: dt,
            endpoint: info.endpoint.clone(),
            plant_name: info.name.clone(),
            inputs: info.inputs.clone(),
            initial_inputs: st.initial.clone(),
            samples: st.samples,
            answered: st.answered,
            faults: st.faults.clone(),
            faults_total: st.faults.values().sum(),
            longest_fault_run: st.longest_fault_run,
            degraded: st.degraded,
            clamped: st.clamped,
            stale_discarded: st.stale_discarded,
            late: st.late,
            skipped: st.skipped,
            max_overrun_s: st.max_overrun_s,
            total_overrun_s: st.total_overrun_s,
            mean_round_trip_s: if st.answered > 0 {
                st.total_round_trip_s / st.answered as f64
            } else {
                0.0
            },
            max_round_trip_s: st.max_round_trip_s,
            best_y: st.best.as_ref().map(|b| b.y),
            best_x: st.best.as_ref().map(|b| b.x.clone()),
            last_y: st.last_y,
            final_measured: end.final_measured,
            stop_detail: end.detail,
            on_stop: end.on_stop.name().into(),
            stop_inputs: end.stop_inputs,
            stop_sent: end.stop_sent,
            stop_delivered: end.stop_delivered,
            stop_acknowledged: end.stop_error.is_none(),
            stop_status: if end.stop_error.is_none() {
                "acknowledged"
            } else if end.stop_delivered {
                "delivered"
            } else if end.stop_sent {
                "sent"
            } else {
                "not-sent"
            }
            .into(),
            stop_error: end.stop_error,
            stray_lines: st.stray_lines,
            ramp_samples: st.ramp_samples,
            paused_samples: st.paused_samples,
            bounds: limits.map(|l| BoundsReport {
                lower: finite(&l.lower),
                upper: finite(&l.upper),
                max_rate: l.max_rate.as_deref().map(finite),
            }),
            sessions: st.sessions,
            resumed_at_step: end.resumed_at,
            rows_moved_aside: observer.journal.moved_aside.0,
            checkpoint_step: out.steps,
        };
        LoopSummary { run, details }
    }
}

/// How the run ended, for the summary.
struct LoopEnd {
    detail: String,
    on_stop: OnStop,
    stop_inputs: Vec<f64>,
    stop_sent: bool,
    stop_delivered: bool,
    stop_error: Option<String>,
    final_measured: bool,
    resumed_at: Option<u64>,
    trace_rows: u64,
}

/// The largest move per sample of each input (`max_rate * dt`; `inf` without a rate limit).
fn max_steps(limits: Option<&InputLimits>, n: usize, dt: f64) -> Vec<f64> {
    match limits.and_then(|l| l.max_rate.as_deref()) {
        Some(rate) => rate.iter().map(|r| r * dt).collect(),
        None => vec![f64::INFINITY; n],
    }
}

/// The scenario's bounds narrowed by the plant's own; `None` when there are none at all (the
/// controller then takes plain steps).
fn effective_limits(
    scenario: Option<InputLimits>,
    info: &PlantInfo,
) -> Result<Option<InputLimits>, LoopError> {
    let plant_bounded = info.lower.iter().chain(&info.upper).any(|v| v.is_finite());
    if scenario.is_none() && !plant_bounded {
        return Ok(None);
    }
    let n = info.values.len();
    let base = scenario.unwrap_or_else(|| InputLimits::open(n));
    base.intersect(&info.lower, &info.upper)
        .map(Some)
        .map_err(|i| {
            LoopError::Link(LinkError::NoOverlap {
                index: i + 1,
                name: info.inputs.get(i).cloned().unwrap_or_default(),
                plant_lower: info.lower[i],
                plant_upper: info.upper[i],
                lower: base.lower[i],
                upper: base.upper[i],
            })
        })
}
