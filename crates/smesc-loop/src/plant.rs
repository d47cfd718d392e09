//! The running plant behind the engine: a [`Connection`] (the smesc link, or anything else that
//! can apply inputs and measure) made into one more [`smesc_plants::Plant`] by [`RealPlant`],
//! which paces the samples and turns every failed measurement into a NaN (the controllers hold
//! their input for it) plus a report to the loop's observer.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::Sender;
use std::sync::Arc;
use std::time::{Duration, Instant};

use smesc_link::{
    Endpoint, FaultKind, Link, LinkFault, LinkOptions, Pacer, Session, Stamp, Status,
};
use smesc_plants::Plant;

use crate::control::LoopControl;
use crate::error::LoopError;
use crate::spec::LoopSpec;

/// What the plant said about itself when the session opened.
#[derive(Clone, Debug, PartialEq)]
pub struct PlantInfo {
    /// The plant's name, if it gave one.
    pub name: Option<String>,
    /// Where it is: a command line, `tcp://HOST:PORT`, or whatever a custom connection says.
    pub endpoint: String,
    /// The input names, in order.
    pub inputs: Vec<String>,
    /// The inputs now: a fresh loop starts from these.
    pub values: Vec<f64>,
    /// The plant's lower bound of each input (`-inf` for none).
    pub lower: Vec<f64>,
    /// The plant's upper bound of each input (`+inf` for none).
    pub upper: Vec<f64>,
    /// The unit of each input, where the plant names one (for display only).
    pub units: Vec<Option<String>>,
}

impl PlantInfo {
    /// A plant of these inputs and current values, without bounds.
    #[must_use]
    pub fn new(endpoint: impl Into<String>, inputs: Vec<String>, values: Vec<f64>) -> Self {
        let n = values.len();
        Self {
            name: None,
            endpoint: endpoint.into(),
            inputs,
            values,
            lower: vec![f64::NEG_INFINITY; n],
            upper: vec![f64::INFINITY; n],
            units: vec![None; n],
        }
    }
}

/// One measurement that arrived in time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reading {
    /// The measurement, finite.
    pub y: f64,
    /// The plant said it is of lower quality (still used).
    pub degraded: bool,
    /// The inputs had to be clamped into the plant's own bounds before they were sent (never,
    /// when the controller keeps them within the bounds it was given).
    pub clamped: bool,
    /// From sending the inputs to reading the answer.
    pub round_trip: Duration,
}

/// Why a sample has no measurement.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PlantFault {
    /// The kind, as the link classifies faults.
    pub kind: FaultKind,
    /// Whether the plant is gone for good (it exited, hung up, stopped reading, reported an
    /// error or left): the loop stops at once.
    pub fatal: bool,
    /// What happened, in words.
    pub message: String,
}

impl From<LinkFault> for PlantFault {
    fn from(f: LinkFault) -> Self {
        Self {
            kind: f.kind(),
            fatal: f.is_fatal(),
            message: f.to_string(),
        }
    }
}

/// A running plant, one sample at a time: what the loop needs of a link. [`LinkConnection`]
/// is the smesc protocol's; another transport (a control system's client, a simulator in the
/// same process) implements this to get the loop's bounds, faults, safe stops, trace and
/// checkpoints.
pub trait Connection: Send {
    /// Applies `inputs` and waits until `deadline` for the measurement.
    ///
    /// # Errors
    /// A [`PlantFault`] when there is no usable measurement: no answer in time, a non-finite
    /// value, a malformed answer, or the plant gone ([`PlantFault::fatal`]).
    fn sample(&mut self, inputs: &[f64], deadline: Instant) -> Result<Reading, PlantFault>;

    /// Leaves the plant at `inputs` and ends the session; `reason` is for the plant's log.
    /// Called once, at the end.
    ///
    /// # Errors
    /// A [`PlantFault`] if the plant could not be told (it is gone) or did not acknowledge.
    fn stop(&mut self, inputs: &[f64], reason: &str) -> Result<(), PlantFault>;

    /// Answers discarded because they came after their sample had failed (0 if the
    /// connection does not count them).
    fn stale_discarded(&self) -> u64 {
        0
    }

    /// [`Connection::sample`] of the run's step `stamp.step` (a ramp sample when
    /// `stamp.ramp`), for a connection that passes the run's clock on to the plant.
    ///
    /// # Errors
    /// As [`Connection::sample`].
    fn sample_stamped(
        &mut self,
        inputs: &[f64],
        deadline: Instant,
        stamp: Stamp,
    ) -> Result<Reading, PlantFault> {
        let _ = stamp;
        self.sample(inputs, deadline)
    }

    /// [`Connection::stop`] with the stop's kind (one word: `end`, `interrupted`, ...), and
    /// how far it got ([`StopOutcome`]). By default, a stop that returned `Ok` was delivered
    /// and acknowledged, one that failed neither.
    fn stop_kind(&mut self, inputs: &[f64], kind: &str, reason: &str) -> StopOutcome {
        let _ = kind;
        match self.stop(inputs, reason) {
            Ok(()) => StopOutcome {
                sent: true,
                delivered: true,
                error: None,
            },
            Err(f) => StopOutcome {
                sent: false,
                delivered: false,
                error: Some(f.message),
            },
        }
    }

    /// Stray lines skipped while a measurement was awaited (0 if the connection does not
    /// count them).
    fn stray_lines(&self) -> u64 {
        0
    }
}

/// How far a stop got: `sent` when it was handed to the transport, `delivered` when it was
/// written to the plant without error, acknowledged when the plant answered it (`error` is then
/// `None`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct StopOutcome {
    /// The stop was handed to the transport (not when the plant was already gone).
    pub sent: bool,
    /// The stop was written to the plant without error.
    pub delivered: bool,
    /// Why it was not acknowledged (`None` when it was).
    pub error: Option<String>,
}

/// The smesc protocol over a child process or TCP ([`smesc_link::Link`]).
#[derive(Debug)]
pub struct LinkConnection {
    link: Option<Link>,
    stop_timeout: Duration,
    stale_at_stop: u64,
    stray_at_stop: u64,
}

impl LinkConnection {
    /// Starts or reaches the plant at `endpoint` and runs the handshake for a loop of `n`
    /// inputs sampled every `dt_s`, with the pacing and timeouts of `spec`; `interrupt` ends
    /// the handshake's wait ([`LoopError::Interrupted`]); a plant whose bounds do not overlap
    /// `bounds` (lower, upper) is refused before `accept`.
    ///
    /// # Errors
    /// [`LoopError::Link`]: the plant could not be started or reached, refused the session,
    /// or has another number of inputs.
    pub fn open(
        endpoint: Endpoint,
        spec: &LoopSpec,
        n: usize,
        dt_s: f64,
        controller_name: &str,
        interrupt: Option<Arc<AtomicBool>>,
        bounds: Option<(Vec<f64>, Vec<f64>)>,
    ) -> Result<(Self, PlantInfo), LoopError> {
        let session = Session {
            pacing: spec.pacing,
            sample_period_s: dt_s,
            reply_timeout_s: spec.reply_timeout_s,
        };
        let mut options = LinkOptions::new(endpoint, session);
        options
            .expect_inputs(n)
            .controller_name(controller_name)
            .handshake_timeout(Duration::from_secs_f64(spec.handshake_timeout_s));
        if let Some(flag) = interrupt {
            options.interrupt(flag);
        }
        if let Some((lower, upper)) = bounds {
            options.bounds(lower, upper);
        }
        let (link, hello) = Link::open(&options).map_err(|e| {
            if e.is_interrupted() {
                LoopError::Interrupted
            } else {
                LoopError::Link(e)
            }
        })?;
        let inputs = &hello.plant.inputs;
        let info = PlantInfo {
            name: hello.plant.name.clone(),
            endpoint: hello.endpoint.clone(),
            inputs: inputs.iter().map(|i| i.name.clone()).collect(),
            values: hello.initial_inputs(),
            lower: inputs
                .iter()
                .map(|i| i.min.unwrap_or(f64::NEG_INFINITY))
                .collect(),
            upper: inputs
                .iter()
                .map(|i| i.max.unwrap_or(f64::INFINITY))
                .collect(),
            units: inputs.iter().map(|i| i.unit.clone()).collect(),
        };
        Ok((
            Self {
                link: Some(link),
                stop_timeout: Duration::from_secs_f64(spec.stop_timeout_s),
                stale_at_stop: 0,
                stray_at_stop: 0,
            },
            info,
        ))
    }

    /// The child process's id, if the plant is one (`None` over TCP or after the stop).
    #[must_use]
    pub fn child_id(&self) -> Option<u32> {
        self.link.as_ref().and_then(Link::child_id)
    }
}

impl Connection for LinkConnection {
    fn sample(&mut self, inputs: &[f64], deadline: Instant) -> Result<Reading, PlantFault> {
        self.stamped(inputs, deadline, None)
    }

    fn sample_stamped(
        &mut self,
        inputs: &[f64],
        deadline: Instant,
        stamp: Stamp,
    ) -> Result<Reading, PlantFault> {
        self.stamped(inputs, deadline, Some(stamp))
    }

    fn stop(&mut self, inputs: &[f64], reason: &str) -> Result<(), PlantFault> {
        let kind = reason.split(':').next().unwrap_or_default().to_string();
        match self.stop_kind(inputs, &kind, reason).error {
            None => Ok(()),
            Some(message) => Err(PlantFault {
                kind: FaultKind::Timeout,
                fatal: true,
                message,
            }),
        }
    }

    fn stop_kind(&mut self, inputs: &[f64], kind: &str, reason: &str) -> StopOutcome {
        let Some(link) = self.link.take() else {
            return StopOutcome {
                sent: false,
                delivered: false,
                error: Some("the session had been stopped before".into()),
            };
        };
        self.stale_at_stop = link.stats().stale_discarded;
        self.stray_at_stop = link.stats().stray_lines;
        let (got, report) = link.stop_with(inputs, reason, Some(kind), self.stop_timeout);
        match report {
            Ok(report) => {
                self.stale_at_stop += report.stale_discarded;
                StopOutcome {
                    sent: true,
                    delivered: true,
                    error: None,
                }
            }
            Err(f) => StopOutcome {
                sent: got.sent,
                delivered: got.delivered,
                error: Some(f.to_string()),
            },
        }
    }

    fn stale_discarded(&self) -> u64 {
        self.link
            .as_ref()
            .map_or(self.stale_at_stop, |l| l.stats().stale_discarded)
    }

    fn stray_lines(&self) -> u64 {
        self.link
            .as_ref()
            .map_or(self.stray_at_stop, |l| l.stats().stray_lines)
    }
}

impl LinkConnection {
    fn stamped(
        &mut self,
        inputs: &[f64],
        deadline: Instant,
        stamp: Option<Stamp>,
    ) -> Result<Reading, PlantFault> {
        let Some(link) = &mut self.link else {
            return Err(PlantFault {
                kind: FaultKind::Disconnected,
                fatal: true,
                message: "the session has been stopped".into(),
            });
        };
        let reply = link.sample_stamped(inputs, deadline, stamp)?;
        Ok(Reading {
            y: reply.y,
            degraded: reply.status == Status::Degraded,
            clamped: reply.clamped,
            round_trip: reply.round_trip,
        })
    }
}

/// Whether a sample that failed so was sent to the plant (which may then have applied it).
fn sent(f: &PlantFault) -> bool {
    !matches!(
        f.kind,
        FaultKind::Busy | FaultKind::InvalidInputs | FaultKind::Stalled
    ) && !f.message.starts_with("the session has been stopped")
}

/// What happened to one sample, for the loop's observer.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct SampleEvent {
    /// The measurement, or why there is none.
    pub outcome: Result<Reading, PlantFault>,
    /// In real time: how far the previous sample's work overran its period (the tick of this
    /// sample came late), and the grid points skipped because of it.
    pub late: Option<(Duration, u64)>,
}

/// A [`Connection`] as a [`Plant`] of the engine: `output` applies the input on the next tick
/// and returns the measurement, or NaN when the sample failed.
pub(crate) struct RealPlant<C> {
    connection: C,
    n: usize,
    pacer: Pacer,
    reply_timeout: Duration,
    events: Sender<SampleEvent>,
    optimum: Option<(Vec<f64>, f64)>,
    /// Whether the last sample measured something (the final measurement is skipped after a
    /// fault).
    last_ok: bool,
    fatal: bool,
    interrupt: Option<Arc<AtomicBool>>,
    /// An operator's handle, whose stop ends the ramp and skips the final measurement.
    control: Option<Arc<LoopControl>>,
    final_measurement: bool,
    /// The end-of-run measurement, when one was taken.
    pub(crate) final_event: Option<SampleEvent>,
    /// The run's step of the next sample.
    step: u64,
    /// The inputs last sent to the plant (at first, where its hello said it is).
    pub(crate) last_sent: Vec<f64>,
    /// Before the first sample: the largest move per sample of each input (`inf` for none),
    /// with which the plant is ramped from `last_sent` to the run's first input.
    ramp: Option<Vec<f64>>,
    /// Samples sent on the ramp.
    pub(crate) ramp_samples: u64,
}

impl<C: Connection> RealPlant<C> {
    pub(crate) fn new(
        connection: C,
        n: usize,
        pacer: Pacer,
        reply_timeout: Duration,
        events: Sender<SampleEvent>,
    ) -> Self {
        Self {
            connection,
            n,
            pacer,
            reply_timeout,
            events,
            optimum: None,
            last_ok: true,
            fatal: false,
            interrupt: None,
            control: None,
            final_measurement: true,
            final_event: None,
            step: 0,
            last_sent: Vec::new(),
            ramp: None,
            ramp_samples: 0,
        }
    }

    /// Where the plant is (its hello), the run's first step, and the largest move per sample
    /// of each input: the first sample ramps from there at that rate.
    pub(crate) fn starting_at(mut self, here: Vec<f64>, step: u64, max_step: Vec<f64>) -> Self {
        self.last_sent = here;
        self.step = step;
        self.ramp = Some(max_step);
        self
    }

    fn interrupted(&self) -> bool {
        self.interrupt
            .as_ref()
            .is_some_and(|f| f.load(Ordering::SeqCst))
            || self
                .control
                .as_ref()
                .is_some_and(|c| c.stop_requested().is_some())
    }

    /// Sends the ramp's samples from `last_sent` towards `theta`, each input moving by at most
    /// its largest step, until `theta` is within one step. `Err` when the ramp cannot go on (a
    /// signal, a lost plant): the fault for the first sample, which is then not sent.
    fn ramp_to(&mut self, theta: &[f64]) -> Result<(), PlantFault> {
        let Some(max_step) = self.ramp.take() else {
            return Ok(());
        };
        if self.last_sent.len() != self.n || max_step.len() != self.n {
            return Ok(());
        }
        loop {
            let far = (0..self.n).any(|i| (theta[i] - self.last_sent[i]).abs() > max_step[i]);
            if !far {
                return Ok(());
            }
            if self.interrupted() {
                return Err(PlantFault {
                    kind: FaultKind::Interrupted,
                    fatal: false,
                    message: "a signal came during the ramp to the run's input".into(),
                });
            }
            let next: Vec<f64> = (0..self.n)
                .map(|i| {
                    let d = theta[i] - self.last_sent[i];
                    self.last_sent[i] + d.clamp(-max_step[i], max_step[i])
                })
                .collect();
            self.pacer.tick();
            let deadline = Instant::now() + self.reply_timeout;
            let stamp = Stamp {
                step: self.step,
                ramp: true,
            };
            let outcome = self.connection.sample_stamped(&next, deadline, stamp);
            self.ramp_samples += 1;
            match outcome {
                Err(f) if f.fatal => {
                    self.fatal = true;
                    return Err(f);
                }
                Err(f) if !sent(&f) => {}
                _ => self.last_sent = next,
            }
        }
    }

    /// A known optimum (from the scenario), for the error metrics.
    pub(crate) fn with_optimum(mut self, optimum: Option<(Vec<f64>, f64)>) -> Self {
        self.optimum = optimum;
        self
    }

    /// The flag a signal handler sets: no final measurement after it.
    pub(crate) fn with_interrupt(mut self, flag: Option<Arc<AtomicBool>>) -> Self {
        self.interrupt = flag;
        self
    }

    /// An operator's handle: its stop is taken as a signal is.
    pub(crate) fn with_control(mut self, control: Option<Arc<LoopControl>>) -> Self {
        self.control = control;
        self
    }

    pub(crate) fn with_final_measurement(mut self, on: bool) -> Self {
        self.final_measurement = on;
        self
    }

    /// One paced sample.
    fn measure(&mut self, theta: &[f64]) -> SampleEvent {
        let ramped = self.ramp_to(&theta[..self.n]);
        let tick = self.pacer.tick();
        // Every sample gets its whole reply timeout from when it is sent, even one whose tick
        // came late because the previous sample's work overran: the lateness is the loop's and
        // is counted as such (`late`), not passed on to the plant as a timeout.
        let deadline = Instant::now() + self.reply_timeout;
        let outcome = if let Err(f) = ramped {
            Err(f)
        } else if self.fatal {
            // The plant is gone: do not try again (the loop stops after this step).
            Err(PlantFault {
                kind: FaultKind::Disconnected,
                fatal: true,
                message: "the plant is gone".into(),
            })
        } else {
            let stamp = Stamp {
                step: self.step,
                ramp: false,
            };
            let outcome = self
                .connection
                .sample_stamped(&theta[..self.n], deadline, stamp);
            if outcome.as_ref().map_or_else(sent, |_| true) {
                self.last_sent = theta[..self.n].to_vec();
            }
            outcome
        };
        self.step += 1;
        self.last_ok = outcome.is_ok();
        if outcome.as_ref().is_err_and(|f| f.fatal) {
            self.fatal = true;
        }
        SampleEvent {
            outcome,
            late: tick.overrun.map(|o| (o, tick.skipped)),
        }
    }

    /// Ends the pacing: the totals of late ticks, the last one judged.
    pub(crate) fn finish_pacing(&mut self) -> smesc_link::PacerStats {
        self.pacer.finish()
    }

    pub(crate) fn connection(&mut self) -> &mut C {
        &mut self.connection
    }
}

impl<C: Connection> Plant for RealPlant<C> {
    fn inputs(&self) -> usize {
        self.n
    }
    fn position_dim(&self) -> usize {
        self.n
    }
    fn position_is_input(&self) -> bool {
        true
    }
    fn initial_input(&self, _theta: &mut [f64]) {}

    fn output(&mut self, theta: &[f64], _t: f64) -> f64 {
        let event = self.measure(theta);
        let y = event.outcome.as_ref().map_or(f64::NAN, |r| r.y);
        // The observer holds the receiver for the whole run; if it is gone, nobody is left
        // to count, and the NaN still holds the input.
        let _ = self.events.send(event);
        y
    }

    fn final_output(&mut self, theta: &[f64], _t: f64) -> f64 {
        let interrupted = self.interrupted();
        if !self.final_measurement || !self.last_ok || self.fatal || interrupted {
            return f64::NAN;
        }
        let event = self.measure(theta);
        let y = event.outcome.as_ref().map_or(f64::NAN, |r| r.y);
        self.final_event = Some(event);
        y
    }

    fn advance(&mut self, _theta: &[f64], _t: f64, _dt: f64) {}

    fn position_into(&self, theta: &[f64], out: &mut [f64]) {
        out.copy_from_slice(&theta[..out.len()]);
    }

    fn optimum_into(&self, _t: f64, out: &mut [f64]) -> Option<f64> {
        let (x, y) = self.optimum.as_ref()?;
        out.copy_from_slice(x);
        Some(*y)
    }

    fn reset(&mut self) {}
}
