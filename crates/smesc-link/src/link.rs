//! [`Link`]: the handshake, one sample at a time with a deadline, and the stop.

use std::collections::{BTreeMap, VecDeque};
use std::process::ExitStatus;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::RecvTimeoutError;
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::error::{FaultKind, LinkError, LinkFault, SequenceFault};
use crate::pacer::Tick;
use crate::protocol::{
    self, Accept, ControllerHello, ControllerMessage, Pacing, PlantHello, PlantMessage,
    SampleRequest, Status, StopRequest, MAX_LINE_BYTES, SUPPORTED_VERSIONS,
};
use crate::transport::{Channel, Endpoint, Event, SendError, WRITE_QUEUE};

/// How long the link waits, after the plant's output ends, for the process to exit so that the
/// fault can say `Exited` with its status rather than `Disconnected`.
const EXIT_SETTLE: Duration = Duration::from_millis(250);
/// Sequence numbers of failed samples remembered, so that their late replies are recognised as
/// stale. A reply to an older failed sample is taken for a duplicate.
const UNANSWERED_MEMORY: usize = 4096;
/// Characters of an offending line quoted in a fault.
const EXCERPT_CHARS: usize = 200;
/// The longest a wait goes without looking at the interrupt flag.
const INTERRUPT_POLL: Duration = Duration::from_millis(20);
/// How long a wait goes on once the interrupt flag is seen, so that the answer of a plant that
/// is about to give it is not thrown away: with the poll, a wait ends within 80 ms of the flag.
const INTERRUPT_GRACE: Duration = Duration::from_millis(60);

/// The session smesc proposes in its `accept`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Session {
    /// Real time or lockstep.
    pub pacing: Pacing,
    /// The controller's sample period (its `dt`), in seconds: the wall-clock period in real
    /// time, the virtual time step in lockstep. Each sample carries `t = seq * sample_period_s`.
    pub sample_period_s: f64,
    /// How long smesc waits for each measurement, in seconds; told to the plant so that it
    /// knows when an answer is useless.
    pub reply_timeout_s: f64,
}

impl Session {
    /// Lockstep with this virtual time step; each measurement may take up to 1 s.
    #[must_use]
    pub fn lockstep(sample_period_s: f64) -> Session {
        Session {
            pacing: Pacing::Lockstep,
            sample_period_s,
            reply_timeout_s: 1.0,
        }
    }

    /// Real time at this period; each measurement must come within the period.
    #[must_use]
    pub fn realtime(sample_period_s: f64) -> Session {
        Session {
            pacing: Pacing::Realtime,
            sample_period_s,
            reply_timeout_s: sample_period_s,
        }
    }

    /// Sets the reply timeout, in seconds.
    #[must_use]
    pub fn with_reply_timeout_s(mut self, reply_timeout_s: f64) -> Session {
        self.reply_timeout_s = reply_timeout_s;
        self
    }

    /// The reply timeout as a `Duration` (zero if it is not a valid number of seconds; a session
    /// that [`Link::open`] accepted always has a valid one).
    #[must_use]
    pub fn reply_timeout(&self) -> Duration {
        Duration::try_from_secs_f64(self.reply_timeout_s).unwrap_or_default()
    }

    fn check(&self) -> Result<(), LinkError> {
        let positive = |parameter, v: f64| {
            if v.is_finite() && v > 0.0 && Duration::try_from_secs_f64(v).is_ok() {
                Ok(())
            } else {
                Err(LinkError::Options {
                    parameter,
                    value: v.to_string(),
                    allowed: "a positive finite number of seconds",
                })
            }
        };
        positive("sample_period_s", self.sample_period_s)?;
        positive("reply_timeout_s", self.reply_timeout_s)
    }
}

/// Everything [`Link::open`] needs.
#[derive(Debug, Clone)]
pub struct LinkOptions {
    endpoint: Endpoint,
    session: Session,
    handshake_timeout: Duration,
    exit_grace: Duration,
    expect_inputs: Option<usize>,
    max_line_bytes: usize,
    controller: String,
    stall_timeout: Duration,
    interrupt: Option<Arc<AtomicBool>>,
    bounds: Option<(Vec<f64>, Vec<f64>)>,
}

impl LinkOptions {
    /// Options for this plant and session, with the defaults below.
    #[must_use]
    pub fn new(endpoint: Endpoint, session: Session) -> LinkOptions {
        LinkOptions {
            endpoint,
            session,
            handshake_timeout: Duration::from_secs(5),
            exit_grace: Duration::from_millis(500),
            expect_inputs: None,
            max_line_bytes: MAX_LINE_BYTES,
            controller: concat!("smesc-link ", env!("CARGO_PKG_VERSION")).to_string(),
            stall_timeout: Duration::from_secs(1),
            interrupt: None,
            bounds: None,
        }
    }

    /// The caller's own bounds of each input (`-inf` / `inf` for none): a plant whose bounds on
    /// some input do not overlap them is refused before `accept`, with a `stop` (kind
    /// `refused`) that leaves its inputs where they are, and `open` returns
    /// [`LinkError::NoOverlap`].
    ///
    /// By default, none.
    pub fn bounds(&mut self, lower: Vec<f64>, upper: Vec<f64>) -> &mut LinkOptions {
        self.bounds = Some((lower, upper));
        self
    }

    /// A flag (set by a signal handler, a stop button) that ends any wait of the link within
    /// 80 ms of being set (an answer that comes within 60 ms of it is still taken): the handshake fails with [`LinkFault::Interrupted`], a sample returns
    /// it (the sample was sent), and the wait for `stopped` ends unless the flag was already
    /// set when the stop began (the stop that follows an interrupt still waits its timeout).
    ///
    /// By default, none.
    pub fn interrupt(&mut self, flag: Arc<AtomicBool>) -> &mut LinkOptions {
        self.interrupt = Some(flag);
        self
    }

    /// How long the queue of messages to the plant may stay full before the plant is taken to
    /// have stopped reading ([`LinkFault::Stalled`], fatal). Until then a sample that cannot be
    /// queued by its deadline is [`LinkFault::Busy`]: missing, but the link goes on, so a plant
    /// (or a machine) that falls behind for a moment does not end a real-time run.
    ///
    /// By default, 1 s.
    pub fn stall_timeout(&mut self, timeout: Duration) -> &mut LinkOptions {
        self.stall_timeout = timeout;
        self
    }

    /// How long the whole handshake (the plant's start-up included) may take.
    ///
    /// By default, 5 s.
    pub fn handshake_timeout(&mut self, timeout: Duration) -> &mut LinkOptions {
        self.handshake_timeout = timeout;
        self
    }

    /// How long a child process may take to exit by itself once its input is closed (after a
    /// stop, or when the link is dropped) before it is killed.
    ///
    /// By default, 500 ms.
    pub fn exit_grace(&mut self, grace: Duration) -> &mut LinkOptions {
        self.exit_grace = grace;
        self
    }

    /// The number of inputs the caller needs. A plant with another number is refused (with a
    /// `stop` that leaves its inputs where they are) and `open` returns
    /// [`LinkError::InputCount`].
    ///
    /// By default, any number is accepted.
    pub fn expect_inputs(&mut self, n: usize) -> &mut LinkOptions {
        self.expect_inputs = Some(n);
        self
    }

    /// The longest line accepted from the plant, in bytes without the newline (at least 1024).
    ///
    /// By default, 65536 ([`MAX_LINE_BYTES`], the protocol's limit).
    pub fn max_line_bytes(&mut self, bytes: usize) -> &mut LinkOptions {
        self.max_line_bytes = bytes;
        self
    }

    /// The controller's name and version sent in `hello` and `accept`.
    ///
    /// By default, `smesc-link` and this crate's version.
    pub fn controller_name(&mut self, name: impl Into<String>) -> &mut LinkOptions {
        self.controller = name.into();
        self
    }

    /// The plant's endpoint.
    #[must_use]
    pub fn endpoint(&self) -> &Endpoint {
        &self.endpoint
    }

    /// The session proposed.
    #[must_use]
    pub fn session(&self) -> &Session {
        &self.session
    }

    fn check(&self) -> Result<(), LinkError> {
        self.session.check()?;
        if self.handshake_timeout.is_zero() {
            return Err(LinkError::Options {
                parameter: "handshake_timeout",
                value: "0 s".into(),
                allowed: "greater than zero",
            });
        }
        if self.stall_timeout.is_zero() {
            return Err(LinkError::Options {
                parameter: "stall_timeout",
                value: "0 s".into(),
                allowed: "greater than zero",
            });
        }
        if self.max_line_bytes < 1024 {
            return Err(LinkError::Options {
                parameter: "max_line_bytes",
                value: self.max_line_bytes.to_string(),
                allowed: "at least 1024",
            });
        }
        if self.expect_inputs == Some(0) {
            return Err(LinkError::Options {
                parameter: "expect_inputs",
                value: "0".into(),
                allowed: "at least 1",
            });
        }
        Ok(())
    }
}

/// What the handshake established.
#[derive(Debug, Clone, PartialEq)]
pub struct Handshake {
    /// The protocol version in use.
    pub protocol: u32,
    /// The plant's hello as it sent it: name, inputs (names, current values, bounds, units) and
    /// measurement.
    pub plant: PlantHello,
    /// The session smesc accepted and the plant is ready for.
    pub session: Session,
    /// Where the plant is: its command line or `tcp://HOST:PORT`.
    pub endpoint: String,
}

impl Handshake {
    /// The plant's inputs now: the loop starts from these, not from a scenario's `x0`.
    #[must_use]
    pub fn initial_inputs(&self) -> Vec<f64> {
        self.plant.inputs.iter().map(|i| i.value).collect()
    }

    /// The input names, in order.
    #[must_use]
    pub fn input_names(&self) -> Vec<&str> {
        self.plant.inputs.iter().map(|i| i.name.as_str()).collect()
    }

    /// Clamps `inputs` into the plant's bounds, as [`Link::sample`] does before sending;
    /// returns whether any changed.
    pub fn clamp(&self, inputs: &mut [f64]) -> bool {
        clamp_into(&bounds_of(&self.plant), inputs)
    }
}

/// A measurement that arrived in time, for the sample in flight.
#[derive(Debug, Clone, PartialEq)]
pub struct Reply {
    /// The sample's sequence number.
    pub seq: u64,
    /// The measurement, finite.
    pub y: f64,
    /// `Ok` or `Degraded` (an `error` status is a [`LinkFault::SampleError`]).
    pub status: Status,
    /// The plant's words on the status, if any.
    pub message: Option<String>,
    /// The plant's timestamp, if it sent one.
    pub timestamp: Option<f64>,
    /// From handing the sample to the writer to reading the reply.
    pub round_trip: Duration,
    /// Whether the inputs were clamped into the plant's bounds before being sent.
    pub clamped: bool,
}

/// The run's clock of one sample ([`Link::sample_stamped`]): its step, counted from the run's
/// start across sessions (the sample carries `step` and `run_t = step * sample_period_s`), and
/// whether it is a ramp sample (`ramp: true`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stamp {
    /// The run's step.
    pub step: u64,
    /// A sample of the ramp in to where a resumed run goes on.
    pub ramp: bool,
}

/// How far a `stop` got before its answer ([`Link::stop_with`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Delivery {
    /// Handed to the link's writer (not sent when the plant was already gone).
    pub sent: bool,
    /// Written to the plant's pipe or socket without error.
    pub delivered: bool,
}

/// How the stop went.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StopReport {
    /// Late measurements discarded while waiting for `stopped`.
    pub stale_discarded: u64,
    /// The child's exit status if it exited by itself within the grace; `None` for TCP or a
    /// child that had to be killed.
    pub exit: Option<ExitStatus>,
}

/// What a link has counted.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LinkStats {
    /// Samples sent.
    pub sent: u64,
    /// Samples answered in time with a finite measurement.
    pub answered: u64,
    /// Replies to samples that had already failed (timed out, or faulted otherwise), discarded.
    pub stale_discarded: u64,
    /// Samples whose inputs were clamped into the plant's bounds.
    pub clamped: u64,
    /// Answers with status `degraded`.
    pub degraded: u64,
    /// Stray lines read while a measurement was awaited (not a message of the protocol, over
    /// the line limit, or a message out of place), skipped: the wait went on for the answer.
    pub stray_lines: u64,
    /// Faults returned by `sample`, by kind.
    pub faults: BTreeMap<FaultKind, u64>,
    /// The longest round trip of an answered sample.
    pub max_round_trip: Duration,
    /// The sum of the answered samples' round trips.
    pub total_round_trip: Duration,
}

impl LinkStats {
    /// Faults of this kind so far.
    #[must_use]
    pub fn fault_count(&self, kind: FaultKind) -> u64 {
        self.faults.get(&kind).copied().unwrap_or(0)
    }

    /// The mean round trip of the answered samples.
    #[must_use]
    pub fn mean_round_trip(&self) -> Duration {
        if self.answered == 0 {
            return Duration::ZERO;
        }
        let nanos = self.total_round_trip.as_nanos() / u128::from(self.answered);
        Duration::from_nanos(u64::try_from(nanos).unwrap_or(u64::MAX))
    }
}

/// An open session with a plant.
///
/// Dropping a link without [`Link::stop`] closes the plant's input (a plant that follows the
/// protocol leaves its inputs as they are and exits), waits up to the exit grace, then kills and
/// reaps a child process, or shuts the socket.
pub struct Link {
    channel: Channel,
    n: usize,
    bounds: Vec<(f64, f64)>,
    session: Session,
    next_seq: u64,
    unanswered: VecDeque<u64>,
    stats: LinkStats,
    fatal: Option<LinkFault>,
    exit_grace: Duration,
    max_line: usize,
    closed: bool,
    stall_timeout: Duration,
    /// Since when the writer's queue has been found full (reset by every message queued).
    full_since: Option<Instant>,
    interrupt: Option<Arc<AtomicBool>>,
    /// Whether a set interrupt flag ends the waits (not during a stop begun after it was set).
    interruptible: bool,
    /// Whether the `stop` message was handed to the writer.
    stop_queued: bool,
    /// When the waits end, once the interrupt flag has been seen.
    interrupt_cut: Option<Instant>,
    /// Whether the handshake completed.
    opened: bool,
}

impl std::fmt::Debug for Link {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Link")
            .field("inputs", &self.n)
            .field("session", &self.session)
            .field("next_seq", &self.next_seq)
            .field("fatal", &self.fatal)
            .finish_non_exhaustive()
    }
}

const STAGE_HELLO: &str = "waiting for the plant's hello";
const STAGE_READY: &str = "waiting for the plant's ready";

impl Link {
    /// Starts or reaches the plant and runs the handshake: smesc's `hello`, the plant's `hello`,
    /// smesc's `accept`, the plant's `ready`, all within the handshake timeout.
    ///
    /// # Errors
    /// A [`LinkError`] naming what failed; the plant process, if any, has been reaped.
    pub fn open(options: &LinkOptions) -> Result<(Link, Handshake), LinkError> {
        options.check()?;
        let channel = Channel::open(
            &options.endpoint,
            options.max_line_bytes,
            options.interrupt.as_ref(),
        )?;
        // From here on an early return drops `link`, which closes the pipe and reaps the child.
        let mut link = Link {
            channel,
            n: 0,
            bounds: Vec::new(),
            session: options.session,
            next_seq: 0,
            unanswered: VecDeque::new(),
            stats: LinkStats::default(),
            fatal: None,
            exit_grace: options.exit_grace,
            max_line: options.max_line_bytes,
            closed: false,
            stall_timeout: options.stall_timeout,
            full_since: None,
            interrupt: options.interrupt.clone(),
            interruptible: true,
            stop_queued: false,
            interrupt_cut: None,
            opened: false,
        };
        let start = Instant::now();
        let deadline = deadline_after(start, options.handshake_timeout);
        let failed = |stage, fault| LinkError::Handshake { stage, fault };

        let hello = ControllerMessage::Hello(ControllerHello {
            versions: SUPPORTED_VERSIONS.to_vec(),
            controller: Some(options.controller.clone()),
        });
        link.send_message(&hello, deadline)
            .map_err(|f| failed(STAGE_HELLO, f))?;
        let plant = match link.expect(deadline, start, STAGE_HELLO)? {
            PlantMessage::Hello(h) => h,
            other => return Err(failed(STAGE_HELLO, unexpected(&other, "its hello", None))),
        };
        if !SUPPORTED_VERSIONS.contains(&plant.protocol) {
            // The plant may not understand a stop in a version it does not speak: closing its
            // input is the one signal every version shares.
            return Err(LinkError::Version {
                offered: SUPPORTED_VERSIONS.to_vec(),
                plant: plant.protocol,
            });
        }
        let bounds = check_hello(&plant)?;
        if let Some(expected) = options.expect_inputs.filter(|&n| n != plant.inputs.len()) {
            let names = plant
                .inputs
                .iter()
                .map(|i| i.name.as_str())
                .collect::<Vec<_>>()
                .join(", ");
            let reason = format!(
                "refused: the plant has {} inputs, smesc expects {expected}",
                plant.inputs.len()
            );
            let here: Vec<f64> = plant.inputs.iter().map(|i| i.value).collect();
            let refuse_by = deadline.min(deadline_after(Instant::now(), Duration::from_secs(1)));
            let _ = link.stop_exchange(&here, &reason, Some("refused"), refuse_by);
            return Err(LinkError::InputCount {
                expected,
                plant: plant.inputs.len(),
                names,
            });
        }
        if let Some((lower, upper)) = &options.bounds {
            let apart = bounds.iter().enumerate().find(|(i, (plo, phi))| {
                let (lo, hi) = (
                    lower.get(*i).copied().unwrap_or(f64::NEG_INFINITY),
                    upper.get(*i).copied().unwrap_or(f64::INFINITY),
                );
                lo.max(*plo) > hi.min(*phi)
            });
            if let Some((i, &(plant_lower, plant_upper))) = apart {
                let e = LinkError::NoOverlap {
                    index: i + 1,
                    name: plant.inputs[i].name.clone(),
                    plant_lower,
                    plant_upper,
                    lower: lower[i],
                    upper: upper[i],
                };
                let here: Vec<f64> = plant.inputs.iter().map(|i| i.value).collect();
                let refuse_by =
                    deadline.min(deadline_after(Instant::now(), Duration::from_secs(1)));
                link.n = plant.inputs.len();
                let _ =
                    link.stop_exchange(&here, &format!("refused: {e}"), Some("refused"), refuse_by);
                return Err(e);
            }
        }
        link.n = plant.inputs.len();
        link.bounds = bounds;

        let accept = ControllerMessage::Accept(Accept {
            protocol: plant.protocol,
            controller: Some(options.controller.clone()),
            inputs: plant.inputs.iter().map(|i| i.name.clone()).collect(),
            sample_period_s: options.session.sample_period_s,
            pacing: options.session.pacing,
            reply_timeout_s: options.session.reply_timeout_s,
        });
        link.send_message(&accept, deadline)
            .map_err(|f| failed(STAGE_READY, f))?;
        match link.expect(deadline, start, STAGE_READY)? {
            PlantMessage::Ready {} => {}
            other => return Err(failed(STAGE_READY, unexpected(&other, "ready", None))),
        }
        link.opened = true;
        let handshake = Handshake {
            protocol: plant.protocol,
            plant,
            session: options.session,
            endpoint: options.endpoint.describe(),
        };
        Ok((link, handshake))
    }

    /// The number of inputs.
    #[must_use]
    pub fn inputs(&self) -> usize {
        self.n
    }

    /// The session in force.
    #[must_use]
    pub fn session(&self) -> &Session {
        &self.session
    }

    /// The sequence number the next sample will carry (0 before the first).
    #[must_use]
    pub fn next_seq(&self) -> u64 {
        self.next_seq
    }

    /// What the link has counted.
    #[must_use]
    pub fn stats(&self) -> &LinkStats {
        &self.stats
    }

    /// The fatal fault that ended the link, if one did.
    #[must_use]
    pub fn fatal(&self) -> Option<&LinkFault> {
        self.fatal.as_ref()
    }

    /// The child process's id (`None` over TCP).
    #[must_use]
    pub fn child_id(&self) -> Option<u32> {
        self.channel.child_id()
    }

    /// Clamps `inputs` into the plant's bounds, as [`Link::sample`] does before sending; returns
    /// whether any changed. A controller that keeps its own copy of the inputs calls this first,
    /// so that its copy is what the plant receives.
    pub fn clamp(&self, inputs: &mut [f64]) -> bool {
        clamp_into(&self.bounds, inputs)
    }

    /// Sends the next sample and waits up to `timeout` for its measurement.
    ///
    /// # Errors
    /// A [`LinkFault`]; see [`Link::sample_until`].
    pub fn sample(&mut self, inputs: &[f64], timeout: Duration) -> Result<Reply, LinkFault> {
        let deadline = deadline_after(Instant::now(), timeout);
        self.sample_until(inputs, deadline)
    }

    /// Sends the next sample on a [`Pacer`](crate::Pacer) tick and waits for its measurement
    /// until the earlier of the tick's deadline (real time; none in lockstep) and the session's
    /// reply timeout from now.
    ///
    /// # Errors
    /// A [`LinkFault`]; see [`Link::sample_until`].
    pub fn sample_tick(&mut self, inputs: &[f64], tick: &Tick) -> Result<Reply, LinkFault> {
        let by_timeout = deadline_after(Instant::now(), self.session.reply_timeout());
        let deadline = tick.deadline.map_or(by_timeout, |d| d.min(by_timeout));
        self.sample_until(inputs, deadline)
    }

    /// Sends the next sample (`seq` = [`Link::next_seq`], the inputs clamped into the plant's
    /// bounds) and waits until `deadline` for its measurement. In real time the deadline is
    /// typically the next tick's ([`crate::Tick::deadline`]).
    ///
    /// Replies to earlier samples that failed are discarded on the way and counted in
    /// [`LinkStats::stale_discarded`]; they are never taken for this sample's answer.
    ///
    /// # Errors
    /// A [`LinkFault`]: [`LinkFault::is_fatal`] says whether the link can go on. After a fatal
    /// fault every call returns it again.
    pub fn sample_until(&mut self, inputs: &[f64], deadline: Instant) -> Result<Reply, LinkFault> {
        self.sample_stamped(inputs, deadline, None)
    }

    /// [`Link::sample_until`], the sample carrying the run's step and time (and whether it is
    /// a ramp sample), for a run that spans sessions: the plant's log can then line up with
    /// the run's trace whatever `seq` this session has reached.
    ///
    /// # Errors
    /// A [`LinkFault`]; see [`Link::sample_until`].
    pub fn sample_stamped(
        &mut self,
        inputs: &[f64],
        deadline: Instant,
        stamp: Option<Stamp>,
    ) -> Result<Reply, LinkFault> {
        if let Some(fatal) = &self.fatal {
            return Err(fatal.clone());
        }
        let mut values = inputs.to_vec();
        if let Err(f) = self.check_inputs(&values) {
            return Err(self.count(f));
        }
        let clamped = self.clamp(&mut values);
        let seq = self.next_seq;
        let message = ControllerMessage::Sample(SampleRequest {
            seq,
            t: seq as f64 * self.session.sample_period_s,
            inputs: values,
            step: stamp.map(|s| s.step),
            run_t: stamp.map(|s| s.step as f64 * self.session.sample_period_s),
            ramp: stamp.is_some_and(|s| s.ramp),
        });
        // The sequence number is used only once the sample is on its way.
        self.send_message(&message, deadline)
            .map_err(|f| self.count(f))?;
        self.next_seq += 1;
        let sent = Instant::now();
        self.stats.sent += 1;
        if clamped {
            self.stats.clamped += 1;
        }
        let outcome = self.await_measurement(seq, sent, deadline);
        match outcome {
            Ok(mut reply) => {
                reply.clamped = clamped;
                self.stats.answered += 1;
                self.stats.max_round_trip = self.stats.max_round_trip.max(reply.round_trip);
                self.stats.total_round_trip += reply.round_trip;
                if reply.status == Status::Degraded {
                    self.stats.degraded += 1;
                }
                Ok(reply)
            }
            Err(fault) => {
                // Its answer may still come: it will be recognised as stale.
                self.unanswered.push_back(seq);
                if self.unanswered.len() > UNANSWERED_MEMORY {
                    self.unanswered.pop_front();
                }
                Err(self.count(fault))
            }
        }
    }

    fn await_measurement(
        &mut self,
        seq: u64,
        sent: Instant,
        deadline: Instant,
    ) -> Result<Reply, LinkFault> {
        // A stray line (not a message, too long, out of place) does not end the wait: the
        // answer may follow it. If none does, the sample's fault is the last stray line.
        let mut stray = None;
        loop {
            let message = match self.next_message(deadline, Some(seq), sent) {
                Ok(PlantMessage::Measurement(m)) => Ok(m),
                Ok(other) => Err(unexpected(&other, "a measurement", Some(seq))),
                Err(f @ (LinkFault::Malformed { .. } | LinkFault::LineTooLong { .. })) => Err(f),
                Err(LinkFault::Timeout { .. }) if stray.is_some() => {
                    return Err(stray.unwrap_or(LinkFault::Timeout {
                        seq: Some(seq),
                        waited: sent.elapsed(),
                    }))
                }
                Err(f) => return Err(f),
            };
            let m = match message {
                Ok(m) => m,
                Err(f) => {
                    self.stats.stray_lines += 1;
                    stray = Some(f);
                    continue;
                }
            };
            if m.seq == seq {
                let round_trip = sent.elapsed();
                if m.status == Status::Error {
                    return Err(LinkFault::SampleError {
                        seq,
                        message: m.message.unwrap_or_default(),
                    });
                }
                if !m.y.is_finite() {
                    return Err(LinkFault::NonFinite { seq, y: m.y });
                }
                return Ok(Reply {
                    seq,
                    y: m.y,
                    status: m.status,
                    message: m.message,
                    timestamp: m.timestamp,
                    round_trip,
                    clamped: false,
                });
            }
            if let Some(i) = self.unanswered.iter().position(|&s| s == m.seq) {
                self.unanswered.remove(i);
                self.stats.stale_discarded += 1;
                continue;
            }
            let kind = if m.seq > seq {
                SequenceFault::Ahead
            } else {
                SequenceFault::Duplicate
            };
            return Err(LinkFault::Sequence {
                expected: seq,
                got: m.seq,
                kind,
            });
        }
    }

    /// Sends `stop` with the inputs to leave the plant at, waits up to `timeout` for `stopped`,
    /// then closes the plant's input and (for a child) waits up to the exit grace for it to
    /// exit, killing it if it does not. The plant is reaped whatever happens.
    ///
    /// # Errors
    /// A [`LinkFault`] if the stop could not be delivered or was not acknowledged (the link had
    /// failed fatally, the plant did not answer `stopped` in time, the inputs are invalid).
    pub fn stop(
        self,
        final_inputs: &[f64],
        reason: &str,
        timeout: Duration,
    ) -> Result<StopReport, LinkFault> {
        self.stop_with(final_inputs, reason, None, timeout).1
    }

    /// [`Link::stop`] with the stop's kind (one word, sent as `kind`), and how far the `stop`
    /// message got ([`Delivery`]): a stop can be delivered and not acknowledged (the plant
    /// read it and exited, or did not answer `stopped` in time).
    ///
    /// # Errors
    /// As [`Link::stop`].
    pub fn stop_with(
        mut self,
        final_inputs: &[f64],
        reason: &str,
        kind: Option<&str>,
        timeout: Duration,
    ) -> (Delivery, Result<StopReport, LinkFault>) {
        let deadline = deadline_after(Instant::now(), timeout);
        // The stop that follows an interrupt waits its timeout; a later signal ends it.
        self.interruptible = !self.interrupted();
        let mut values = final_inputs.to_vec();
        self.stop_queued = false;
        let acknowledged = match &self.fatal {
            Some(f) if !matches!(f, LinkFault::PlantError { .. }) => Err(f.clone()),
            _ => self.check_inputs(&values).and_then(|()| {
                self.clamp(&mut values);
                self.stop_exchange(&values, reason, kind, deadline)
            }),
        };
        self.closed = true;
        let delivered = acknowledged.is_ok()
            || (self.stop_queued && self.channel.flush_within(Duration::from_millis(100)));
        let delivered = Delivery {
            sent: self.stop_queued,
            delivered,
        };
        let exit = self.channel.shut(self.exit_grace);
        (
            delivered,
            acknowledged.map(|stale_discarded| StopReport {
                stale_discarded,
                exit,
            }),
        )
    }

    fn interrupted(&self) -> bool {
        self.interrupt
            .as_ref()
            .is_some_and(|f| f.load(Ordering::SeqCst))
    }

    /// Sends `stop` and waits for `stopped`, discarding measurements; returns how many.
    fn stop_exchange(
        &mut self,
        inputs: &[f64],
        reason: &str,
        kind: Option<&str>,
        deadline: Instant,
    ) -> Result<u64, LinkFault> {
        let stop = ControllerMessage::Stop(StopRequest {
            inputs: inputs.to_vec(),
            reason: reason.to_string(),
            kind: kind.map(str::to_string),
        });
        self.send_message(&stop, deadline)?;
        self.stop_queued = true;
        let start = Instant::now();
        let mut discarded = 0;
        loop {
            match self.next_message(deadline, None, start)? {
                PlantMessage::Stopped {} => return Ok(discarded),
                PlantMessage::Measurement(_) => {
                    discarded += 1;
                    self.stats.stale_discarded += 1;
                }
                other => return Err(unexpected(&other, "stopped", None)),
            }
        }
    }

    /// Waits for a handshake message; `error` and `bye` become the handshake's fault.
    fn expect(
        &mut self,
        deadline: Instant,
        start: Instant,
        stage: &'static str,
    ) -> Result<PlantMessage, LinkError> {
        self.next_message(deadline, None, start)
            .map_err(|fault| LinkError::Handshake { stage, fault })
    }

    fn check_inputs(&self, inputs: &[f64]) -> Result<(), LinkFault> {
        if inputs.len() != self.n {
            return Err(LinkFault::InvalidInputs {
                reason: format!(
                    "{} values given, the plant has {} inputs",
                    inputs.len(),
                    self.n
                ),
            });
        }
        if let Some(i) = inputs.iter().position(|v| !v.is_finite()) {
            return Err(LinkFault::InvalidInputs {
                reason: format!("input {} is {}", i + 1, inputs[i]),
            });
        }
        Ok(())
    }

    /// Records a fault: counted, and remembered if fatal.
    fn count(&mut self, fault: LinkFault) -> LinkFault {
        *self.stats.faults.entry(fault.kind()).or_insert(0) += 1;
        if fault.is_fatal() && self.fatal.is_none() {
            self.fatal = Some(fault.clone());
        }
        fault
    }

    /// Queues a line for the writer thread. If the queue is full (the plant has not drained
    /// what was sent before), waits for room until `deadline`; then the plant is busy, or
    /// stalled once the queue has been full for the stall timeout.
    fn send_message(
        &mut self,
        message: &ControllerMessage,
        deadline: Instant,
    ) -> Result<(), LinkFault> {
        let mut line = protocol::encode(message).map_err(|e| LinkFault::InvalidInputs {
            reason: format!("could not encode the message: {e}"),
        })?;
        loop {
            match self.channel.send(line) {
                Ok(()) => {
                    self.full_since = None;
                    return Ok(());
                }
                Err(SendError::Full(back)) => {
                    let now = Instant::now();
                    let since = *self.full_since.get_or_insert(now);
                    if now.duration_since(since) >= self.stall_timeout {
                        return Err(LinkFault::Stalled {
                            queued: WRITE_QUEUE,
                        });
                    }
                    if now >= deadline {
                        return Err(LinkFault::Busy {
                            queued: WRITE_QUEUE,
                        });
                    }
                    line = back;
                    std::thread::sleep((deadline - now).min(Duration::from_millis(1)));
                }
                Err(SendError::Closed(error)) => {
                    return Err(self.ended(match error {
                        Some(e) => format!("writing to the plant failed: {e}"),
                        None => "the plant's input is closed".into(),
                    }))
                }
            }
        }
    }

    /// The fault for a pipe that has ended: `Exited` if the child is gone, else `Disconnected`.
    fn ended(&mut self, detail: String) -> LinkFault {
        match self.channel.exit_within(EXIT_SETTLE) {
            Some(status) => LinkFault::Exited { status },
            None => LinkFault::Disconnected { detail },
        }
    }

    /// The next message from the plant before `deadline`. Blank lines are skipped; `error`
    /// and `bye` are returned as faults; everything else is for the caller to judge.
    fn next_message(
        &mut self,
        deadline: Instant,
        seq: Option<u64>,
        since: Instant,
    ) -> Result<PlantMessage, LinkFault> {
        loop {
            let now = Instant::now();
            let mut left = deadline.saturating_duration_since(now);
            if self.interruptible && self.interrupted() {
                let cut = *self.interrupt_cut.get_or_insert(now + INTERRUPT_GRACE);
                if now >= cut {
                    return Err(LinkFault::Interrupted { seq });
                }
                left = left.min(cut - now);
                if left.is_zero() {
                    return Err(LinkFault::Interrupted { seq });
                }
            }
            let wait = if self.interrupt.is_some() {
                left.min(INTERRUPT_POLL)
            } else {
                left
            };
            let event = match self.channel.events.recv_timeout(wait) {
                Ok(event) => event,
                Err(RecvTimeoutError::Timeout) if wait < left => continue,
                Err(RecvTimeoutError::Timeout)
                    if self.interrupt_cut.is_some_and(|c| Instant::now() >= c)
                        && self.interruptible =>
                {
                    return Err(LinkFault::Interrupted { seq });
                }
                Err(RecvTimeoutError::Timeout) => {
                    // A process that has gone is the real cause, whatever its output did.
                    if let Some(status) = self.channel.exit_within(Duration::ZERO) {
                        return Err(LinkFault::Exited { status });
                    }
                    return Err(LinkFault::Timeout {
                        seq,
                        waited: since.elapsed(),
                    });
                }
                Err(RecvTimeoutError::Disconnected) => Event::Eof,
            };
            let bytes = match event {
                Event::Line(bytes) => bytes,
                Event::TooLong(length) => {
                    return Err(LinkFault::LineTooLong {
                        seq,
                        length,
                        limit: self.max_line,
                    })
                }
                Event::Eof => return Err(self.ended("end of the plant's output".into())),
                Event::Error(e) => return Err(self.ended(format!("reading failed: {e}"))),
            };
            let text = match String::from_utf8(bytes) {
                Ok(text) => text,
                Err(e) => {
                    return Err(LinkFault::Malformed {
                        seq,
                        reason: format!("not UTF-8 ({})", e.utf8_error()),
                        excerpt: excerpt(&String::from_utf8_lossy(e.as_bytes())),
                    })
                }
            };
            if text.trim().is_empty() {
                continue;
            }
            return match protocol::decode_plant(&text) {
                Ok(PlantMessage::Error { message }) => Err(LinkFault::PlantError { message }),
                Ok(PlantMessage::Bye { reason }) => Err(LinkFault::Bye { reason }),
                Ok(message) => Ok(message),
                Err(e) => Err(LinkFault::Malformed {
                    seq,
                    reason: e.reason,
                    excerpt: excerpt(&text),
                }),
            };
        }
    }
}

impl Drop for Link {
    fn drop(&mut self) {
        if !self.closed {
            self.closed = true;
            // A handshake a signal ended has applied nothing: the plant gets a short grace.
            let grace = if !self.opened && self.interrupt_cut.is_some() {
                self.exit_grace.min(Duration::from_millis(100))
            } else {
                self.exit_grace
            };
            self.channel.shut(grace);
        }
    }
}

fn deadline_after(now: Instant, wait: Duration) -> Instant {
    // A wait too long to represent is as good as forever; a year stands in for it.
    now.checked_add(wait)
        .or_else(|| now.checked_add(Duration::from_secs(365 * 24 * 3600)))
        .unwrap_or(now)
}

fn excerpt(text: &str) -> String {
    text.chars().take(EXCERPT_CHARS).collect()
}

fn message_type(m: &PlantMessage) -> &'static str {
    match m {
        PlantMessage::Hello(_) => "hello",
        PlantMessage::Ready {} => "ready",
        PlantMessage::Measurement(_) => "measurement",
        PlantMessage::Stopped {} => "stopped",
        PlantMessage::Error { .. } => "error",
        PlantMessage::Bye { .. } => "bye",
    }
}

fn unexpected(got: &PlantMessage, wanted: &str, seq: Option<u64>) -> LinkFault {
    LinkFault::Malformed {
        seq,
        reason: format!("a `{}` message where {wanted} was due", message_type(got)),
        excerpt: excerpt(&protocol::encode(got).unwrap_or_default()),
    }
}

fn bounds_of(plant: &PlantHello) -> Vec<(f64, f64)> {
    plant
        .inputs
        .iter()
        .map(|i| {
            (
                i.min.unwrap_or(f64::NEG_INFINITY),
                i.max.unwrap_or(f64::INFINITY),
            )
        })
        .collect()
}

fn clamp_into(bounds: &[(f64, f64)], inputs: &mut [f64]) -> bool {
    let mut changed = false;
    for (x, &(lo, hi)) in inputs.iter_mut().zip(bounds) {
        let c = x.clamp(lo, hi);
        if c != *x {
            *x = c;
            changed = true;
        }
    }
    changed
}

/// The rules of the plant's hello that serde cannot check; returns the bounds.
fn check_hello(plant: &PlantHello) -> Result<Vec<(f64, f64)>, LinkError> {
    let bad = |reason: String| Err(LinkError::InvalidHello { reason });
    if plant.inputs.is_empty() {
        return bad("it announces no inputs; at least one is needed".into());
    }
    for (k, input) in plant.inputs.iter().enumerate() {
        let which = format!("input {} (`{}`)", k + 1, input.name);
        if input.name.trim().is_empty() {
            return bad(format!("input {} has an empty name", k + 1));
        }
        if plant.inputs[..k].iter().any(|i| i.name == input.name) {
            return bad(format!("{which}: the name is used twice"));
        }
        if !input.value.is_finite() {
            return bad(format!("{which}: value {} is not finite", input.value));
        }
        for (key, v) in [("min", input.min), ("max", input.max)] {
            if v.is_some_and(|v| !v.is_finite()) {
                return bad(format!(
                    "{which}: `{key}` must be finite (leave it out for none)"
                ));
            }
        }
        let (lo, hi) = (
            input.min.unwrap_or(f64::NEG_INFINITY),
            input.max.unwrap_or(f64::INFINITY),
        );
        if lo > hi {
            return bad(format!("{which}: min {lo} is above max {hi}"));
        }
        if input.value < lo || input.value > hi {
            return bad(format!(
                "{which}: value {} is outside its bounds [{lo}, {hi}]",
                input.value
            ));
        }
    }
    Ok(bounds_of(plant))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::InputSpec;

    fn input(name: &str, value: f64, min: Option<f64>, max: Option<f64>) -> InputSpec {
        InputSpec {
            name: name.into(),
            value,
            min,
            max,
            unit: None,
        }
    }

    fn hello(inputs: Vec<InputSpec>) -> PlantHello {
        PlantHello {
            protocol: 1,
            name: None,
            description: None,
            inputs,
            measurement: None,
        }
    }

    #[test]
    fn hello_rules() {
        let ok = hello(vec![
            input("a", 0.5, Some(0.0), Some(1.0)),
            input("b", -3.0, None, None),
        ]);
        assert_eq!(
            check_hello(&ok).unwrap(),
            [(0.0, 1.0), (f64::NEG_INFINITY, f64::INFINITY)]
        );
        for (inputs, says) in [
            (vec![], "no inputs"),
            (vec![input(" ", 0.0, None, None)], "empty name"),
            (
                vec![input("a", 0.0, None, None), input("a", 1.0, None, None)],
                "used twice",
            ),
            (vec![input("a", 2.0, Some(1.0), Some(0.0))], "above max"),
            (
                vec![input("a", 2.0, Some(0.0), Some(1.0))],
                "outside its bounds",
            ),
        ] {
            let e = check_hello(&hello(inputs)).unwrap_err().to_string();
            assert!(e.contains(says), "{e}");
        }
    }

    #[test]
    fn clamping() {
        let b = [(0.0, 1.0), (f64::NEG_INFINITY, f64::INFINITY)];
        let mut x = [0.5, -1e300];
        assert!(!clamp_into(&b, &mut x));
        assert_eq!(x, [0.5, -1e300]);
        let mut x = [1.5, 2.0];
        assert!(clamp_into(&b, &mut x));
        assert_eq!(x, [1.0, 2.0]);
    }

    #[test]
    fn session_and_option_checks_name_the_parameter() {
        for (session, parameter) in [
            (Session::lockstep(0.0), "sample_period_s"),
            (Session::lockstep(f64::NAN), "sample_period_s"),
            (
                Session::realtime(1e-3).with_reply_timeout_s(-1.0),
                "reply_timeout_s",
            ),
        ] {
            let e = session.check().unwrap_err().to_string();
            assert!(e.contains(parameter), "{e}");
        }
        let mut o = LinkOptions::new(Endpoint::tcp("127.0.0.1:1"), Session::lockstep(1e-3));
        assert!(o.check().is_ok());
        o.max_line_bytes(100);
        assert!(o
            .check()
            .unwrap_err()
            .to_string()
            .contains("max_line_bytes"));
    }
}
