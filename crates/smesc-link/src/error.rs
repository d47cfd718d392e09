//! What can go wrong: [`LinkError`] while opening a link, [`LinkFault`] once it runs.

use std::fmt;
use std::process::ExitStatus;
use std::time::Duration;

/// A failure to open a link: the transport or the handshake. Nothing has been sent to the
/// plant's inputs when this is returned, and the child process (if any) has been reaped.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LinkError {
    /// The plant command line could not be split into words.
    #[error("plant command `{command}`: {reason}")]
    CommandLine {
        /// The command line as given.
        command: String,
        /// Why it could not be split.
        reason: String,
    },
    /// The plant process could not be started.
    #[error("could not start the plant `{program}`: {source}")]
    Spawn {
        /// The program (first word of the command line).
        program: String,
        /// The operating system's reason.
        source: std::io::Error,
    },
    /// No TCP connection to the plant.
    #[error("could not connect to the plant at {addr}: {reason}")]
    Connect {
        /// `HOST:PORT` as given.
        addr: String,
        /// Why: refused, timed out after the connect timeout, no such host.
        reason: String,
    },
    /// A link option out of range.
    #[error("link option `{parameter}` = {value}: must be {allowed}")]
    Options {
        /// The option's name.
        parameter: &'static str,
        /// The value given.
        value: String,
        /// The allowed range.
        allowed: &'static str,
    },
    /// The handshake failed: timeout, malformed message, the plant exited or hung up.
    #[error("handshake with the plant failed while {stage}: {fault}")]
    Handshake {
        /// What the link was waiting for.
        stage: &'static str,
        /// What happened.
        fault: LinkFault,
    },
    /// The plant chose a protocol version smesc does not speak.
    #[error(
        "the plant speaks protocol version {plant}; smesc speaks {}",
        join(offered)
    )]
    Version {
        /// The versions smesc offered.
        offered: Vec<u32>,
        /// The version in the plant's hello.
        plant: u32,
    },
    /// The plant's hello breaks a rule of the protocol (no inputs, a bound below its minimum...).
    #[error("the plant's hello is invalid: {reason}")]
    InvalidHello {
        /// Which rule, with the numbers.
        reason: String,
    },
    /// The plant has another number of inputs than the scenario expects. The plant was sent a
    /// `stop` that leaves its inputs where they were.
    #[error("the plant has {plant} inputs ({names}); the scenario expects {expected}")]
    InputCount {
        /// Inputs the caller expected.
        expected: usize,
        /// Inputs the plant announced.
        plant: usize,
        /// Their names, comma-separated.
        names: String,
    },
    /// The plant's bounds on an input and the caller's ([`crate::LinkOptions::bounds`]) do not
    /// overlap. The plant was sent a `stop` (kind `refused`) that leaves its inputs where they
    /// were, before any `accept`.
    #[error(
        "input {index} (`{name}`): the plant accepts [{plant_lower}, {plant_upper}], the \
         scenario's controller.lower/upper allow [{lower}, {upper}]: the two do not overlap"
    )]
    NoOverlap {
        /// 1-based input.
        index: usize,
        /// The plant's name for it.
        name: String,
        /// The plant's range.
        plant_lower: f64,
        /// The plant's range.
        plant_upper: f64,
        /// The caller's range.
        lower: f64,
        /// The caller's range.
        upper: f64,
    },
    /// An operating-system resource (a thread) could not be had.
    #[error("{context}: {source}")]
    Io {
        /// What was being done.
        context: &'static str,
        /// The operating system's reason.
        source: std::io::Error,
    },
}

impl LinkError {
    /// Whether the plant and smesc cannot work together, as the handshake found: no shared
    /// protocol version (the plant's `error` to `hello`, or a version not offered), an invalid
    /// hello, another number of inputs, bounds that do not overlap.
    #[must_use]
    pub fn is_refusal(&self) -> bool {
        match self {
            LinkError::Version { .. }
            | LinkError::InvalidHello { .. }
            | LinkError::InputCount { .. }
            | LinkError::NoOverlap { .. } => true,
            LinkError::Handshake { stage, fault } => {
                stage.contains("hello") && matches!(fault, LinkFault::PlantError { .. })
            }
            _ => false,
        }
    }

    /// Whether the handshake ended because the caller's interrupt flag was set.
    #[must_use]
    pub fn is_interrupted(&self) -> bool {
        matches!(
            self,
            LinkError::Handshake {
                fault: LinkFault::Interrupted { .. },
                ..
            }
        )
    }
}

fn join(v: &[u32]) -> String {
    v.iter().map(u32::to_string).collect::<Vec<_>>().join(", ")
}

/// How a reply's sequence number was wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SequenceFault {
    /// A number greater than the sample in flight: the plant answered a sample not yet sent.
    Ahead,
    /// A number already answered (or never sent): the plant answered twice.
    Duplicate,
}

impl fmt::Display for SequenceFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            SequenceFault::Ahead => "ahead of the sample in flight",
            SequenceFault::Duplicate => "a sample already answered",
        })
    }
}

/// What went wrong with one sample (or the link as a whole, when [`LinkFault::is_fatal`]).
///
/// Faults that are not fatal leave the link usable: the caller holds the input for this sample
/// (as the controllers do for a non-finite measurement) and sends the next one. A reply that
/// arrives after its sample has failed is discarded when it shows up and counted in
/// [`crate::LinkStats::stale_discarded`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LinkFault {
    /// No answer within the deadline.
    #[error("no answer{} within {waited:?}", at(seq))]
    Timeout {
        /// The sample waited for (`None` during the handshake or stop).
        seq: Option<u64>,
        /// How long the link waited.
        waited: Duration,
    },
    /// The measurement is NaN or infinite (sent as `null` or one of the documented strings).
    #[error("sample {seq}: the measurement is not finite (y = {y})")]
    NonFinite {
        /// The sample.
        seq: u64,
        /// The value as read: NaN or an infinity.
        y: f64,
    },
    /// A line that is not a valid message, or a valid message out of place.
    #[error("malformed message{}: {reason}; the line: {excerpt:?}", at(seq))]
    Malformed {
        /// The sample in flight, if any.
        seq: Option<u64>,
        /// What is wrong.
        reason: String,
        /// The start of the line (at most 200 characters).
        excerpt: String,
    },
    /// A line longer than the limit; it was discarded up to its newline without being stored.
    #[error(
        "a line of at least {length} bytes{}, over the limit of {limit}",
        at(seq)
    )]
    LineTooLong {
        /// The sample in flight, if any.
        seq: Option<u64>,
        /// Bytes seen when the limit was passed.
        length: usize,
        /// The limit in bytes.
        limit: usize,
    },
    /// A reply with the wrong sequence number.
    #[error("sample {expected}: the reply carries seq {got}, {kind}")]
    Sequence {
        /// The sample in flight.
        expected: u64,
        /// The number in the reply.
        got: u64,
        /// Ahead or duplicate.
        kind: SequenceFault,
    },
    /// The plant answered with `status: "error"`: no usable measurement for this sample.
    #[error("sample {seq}: the plant reports an error: {message}")]
    SampleError {
        /// The sample.
        seq: u64,
        /// The plant's words (empty if it gave none).
        message: String,
    },
    /// The plant sent an `error` message: it cannot go on (it may still answer a stop).
    #[error("the plant reports an error: {message}")]
    PlantError {
        /// The plant's words.
        message: String,
    },
    /// The plant sent `bye`: it left the session.
    #[error("the plant left the session{}", reason.as_ref().map(|r| format!(": {r}")).unwrap_or_default())]
    Bye {
        /// The plant's words.
        reason: Option<String>,
    },
    /// The plant process exited.
    #[error("the plant process exited ({status})")]
    Exited {
        /// Its exit status (code or signal).
        status: ExitStatus,
    },
    /// The connection closed or broke (end of the plant's output, a reset), the process (if
    /// any) still running.
    #[error("the connection to the plant closed: {detail}")]
    Disconnected {
        /// What was seen.
        detail: String,
    },
    /// The plant has stopped reading: the messages queued to it have not drained for the
    /// link's stall timeout (its pipe or socket buffer is full and so is the link's queue).
    #[error("the plant has stopped reading its input ({queued} messages waiting)")]
    Stalled {
        /// Messages queued when the link gave up.
        queued: usize,
    },
    /// The plant has not yet read the samples sent before (the link's queue is full), so this
    /// sample could not be sent by its deadline: it is missing, and no sequence number was
    /// used. If the queue stays full for the stall timeout, the fault becomes
    /// [`LinkFault::Stalled`].
    #[error("the plant is behind: {queued} messages wait to be read, this sample was not sent")]
    Busy {
        /// Messages queued.
        queued: usize,
    },
    /// The inputs given to `sample` or `stop` cannot be sent (wrong length, not finite). Nothing
    /// was sent and no sequence number was used.
    #[error("inputs not sent: {reason}")]
    InvalidInputs {
        /// What is wrong with them.
        reason: String,
    },
    /// The caller's interrupt flag was set while the link waited
    /// ([`crate::LinkOptions::interrupt`]): the wait ended early. Not fatal.
    #[error("interrupted while waiting{}", at(seq))]
    Interrupted {
        /// The sample in flight, if any (it was sent: the plant may have applied it).
        seq: Option<u64>,
    },
}

fn at(seq: &Option<u64>) -> String {
    seq.map(|s| format!(" for sample {s}")).unwrap_or_default()
}

/// The kind of a [`LinkFault`], for counting and matching without the details.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[non_exhaustive]
#[allow(missing_docs)]
pub enum FaultKind {
    Timeout,
    NonFinite,
    Malformed,
    LineTooLong,
    Sequence,
    SampleError,
    PlantError,
    Bye,
    Exited,
    Disconnected,
    Stalled,
    InvalidInputs,
    Busy,
    Interrupted,
    Readback,
    Device,
}

impl FaultKind {
    /// Every kind, in the order of the protocol's fault table.
    pub const ALL: [FaultKind; 16] = [
        FaultKind::Timeout,
        FaultKind::NonFinite,
        FaultKind::Malformed,
        FaultKind::LineTooLong,
        FaultKind::Sequence,
        FaultKind::SampleError,
        FaultKind::PlantError,
        FaultKind::Bye,
        FaultKind::Exited,
        FaultKind::Disconnected,
        FaultKind::Stalled,
        FaultKind::InvalidInputs,
        FaultKind::Busy,
        FaultKind::Interrupted,
        FaultKind::Readback,
        FaultKind::Device,
    ];

    /// The kind's name in reports and logs (`timeout`, `non-finite`, `line-too-long`, ...).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            FaultKind::Timeout => "timeout",
            FaultKind::NonFinite => "non-finite",
            FaultKind::Malformed => "malformed",
            FaultKind::LineTooLong => "line-too-long",
            FaultKind::Sequence => "sequence",
            FaultKind::SampleError => "sample-error",
            FaultKind::PlantError => "plant-error",
            FaultKind::Bye => "bye",
            FaultKind::Exited => "exited",
            FaultKind::Disconnected => "disconnected",
            FaultKind::Stalled => "stalled",
            FaultKind::InvalidInputs => "invalid-inputs",
            FaultKind::Busy => "busy",
            FaultKind::Interrupted => "interrupted",
            FaultKind::Readback => "readback",
            FaultKind::Device => "device",
        }
    }

    /// The kind of this name ([`FaultKind::name`]).
    #[must_use]
    pub fn parse(name: &str) -> Option<FaultKind> {
        FaultKind::ALL.into_iter().find(|k| k.name() == name)
    }
}

impl fmt::Display for FaultKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl LinkFault {
    /// The kind, without the details.
    #[must_use]
    pub fn kind(&self) -> FaultKind {
        match self {
            LinkFault::Timeout { .. } => FaultKind::Timeout,
            LinkFault::NonFinite { .. } => FaultKind::NonFinite,
            LinkFault::Malformed { .. } => FaultKind::Malformed,
            LinkFault::LineTooLong { .. } => FaultKind::LineTooLong,
            LinkFault::Sequence { .. } => FaultKind::Sequence,
            LinkFault::SampleError { .. } => FaultKind::SampleError,
            LinkFault::PlantError { .. } => FaultKind::PlantError,
            LinkFault::Bye { .. } => FaultKind::Bye,
            LinkFault::Exited { .. } => FaultKind::Exited,
            LinkFault::Disconnected { .. } => FaultKind::Disconnected,
            LinkFault::Stalled { .. } => FaultKind::Stalled,
            LinkFault::InvalidInputs { .. } => FaultKind::InvalidInputs,
            LinkFault::Busy { .. } => FaultKind::Busy,
            LinkFault::Interrupted { .. } => FaultKind::Interrupted,
        }
    }

    /// Whether the link is unusable from now on: the plant exited, hung up, stopped reading,
    /// reported an error or left. Every later `sample` returns the same fault; `stop` still
    /// tries to reach a plant that reported an error.
    #[must_use]
    pub fn is_fatal(&self) -> bool {
        matches!(
            self,
            LinkFault::PlantError { .. }
                | LinkFault::Bye { .. }
                | LinkFault::Exited { .. }
                | LinkFault::Disconnected { .. }
                | LinkFault::Stalled { .. }
        )
    }
}
