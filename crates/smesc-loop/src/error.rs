//! What can stop a loop from starting (a run that has started always ends with a summary and a
//! `stop_reason`, never with one of these, except when its output folder cannot be written).

use std::path::PathBuf;

use smesc_link::LinkError;
use smesc_sim::ScenarioError;

/// An option a loop is given beside its scenario, as an error names it ([`LoopError::Option`]):
/// the option's name in the loop's words, never a flag of a command line (the `smesc` command
/// maps each to its flag).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum LoopField {
    /// The `KEY=VALUE` overrides of the scenario ([`crate::parse_sets`]).
    Sets,
    /// The plant's command line ([`crate::endpoint`]).
    PlantCmd,
    /// Where the plant is, its command or its address, given beside a scenario whose
    /// `[loop.plant]` table already names a device.
    Endpoint,
    /// The scenario's `[loop.plant]` table (a native connector).
    Device,
}

impl LoopField {
    /// The option's name: `sets`, `plant_cmd`, `endpoint`, `loop.plant`.
    #[must_use]
    pub const fn key(self) -> &'static str {
        match self {
            Self::Sets => "sets",
            Self::PlantCmd => "plant_cmd",
            Self::Endpoint => "endpoint",
            Self::Device => "loop.plant",
        }
    }
}

impl std::fmt::Display for LoopField {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.key())
    }
}

/// Why a loop could not start, or could not write its output.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LoopError {
    /// The scenario is invalid: a `[loop]` key, a controller key, the bounds.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The scenario file the caller named cannot be read or is invalid, or an override of it
    /// is refused ([`crate::Loop::from_file`]).
    #[error(transparent)]
    ScenarioFile(ScenarioError),
    /// An option the loop was given beside its scenario is malformed: `field` names it.
    #[error("{field}: {message}")]
    Option {
        /// The option.
        field: LoopField,
        /// What is wrong with it.
        message: String,
    },
    /// Neither the caller nor the scenario's `[loop]` table says where the plant is.
    #[error(
        "no plant to drive: give the plant's command or its address (the endpoint), or \
         `plant_cmd` or `connect` in the scenario's [loop] table"
    )]
    NoPlant,
    /// The link to the plant could not be opened (start-up, connection or handshake).
    #[error("{0}")]
    Link(#[from] LinkError),
    /// A device of `[loop.plant]` (a native connector) could not be reached or set up, or
    /// does not fit the scenario (`refusal`: its inputs or bounds).
    #[error("{endpoint}: {message}")]
    Device {
        /// Where the device is (`modbus://127.0.0.1:502/1`).
        endpoint: String,
        /// What went wrong.
        message: String,
        /// The device was reached but does not fit the scenario: exit status 4, as a plant
        /// the handshake refuses.
        refusal: bool,
    },
    /// The output folder already holds a run that could be resumed.
    #[error(
        "{} holds a run (checkpoint at step {step}): continue it by resuming {}, or choose \
         another output folder, or start over by overwriting it (`overwrite`)",
        dir.display(),
        dir.display()
    )]
    Occupied {
        /// The folder.
        dir: PathBuf,
        /// The step its checkpoint was taken at.
        step: u64,
    },
    /// The run of a checkpoint is complete: resuming it would add nothing unless an override
    /// extends it (`loop.t_end`, `loop.samples`).
    #[error(
        "{}: the run is complete ({step} of {planned} samples); to go on, extend it with an \
         override of loop.t_end or loop.samples",
        path.display()
    )]
    Complete {
        /// The checkpoint file.
        path: PathBuf,
        /// The step it was taken at.
        step: u64,
        /// The samples the run plans.
        planned: u64,
    },
    /// A checkpoint that cannot be resumed from: missing, damaged, or of another run.
    #[error("{}: {reason}", path.display())]
    Checkpoint {
        /// The checkpoint file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A signal (the interrupt flag) ended the wait for the plant's handshake: nothing was
    /// sent to its inputs.
    #[error("interrupted before the plant answered the handshake; nothing was sent to its inputs")]
    Interrupted,
    /// The Ctrl-C / SIGTERM handler could not be installed ([`crate::stop_on_signals`]).
    #[error("cannot install the Ctrl-C / SIGTERM handler")]
    Signals(#[source] ctrlc::Error),
    /// A file of the output folder could not be written or read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The operating system's reason.
        source: std::io::Error,
    },
}

impl LoopError {
    /// Whether the error is about what the user gave (a scenario, a flag, a checkpoint folder,
    /// a plant that refused the session) rather than the machine.
    #[must_use]
    pub fn is_input(&self) -> bool {
        match self {
            Self::Scenario(e) => !matches!(e, ScenarioError::Io { .. }),
            Self::NoPlant | Self::Occupied { .. } => true,
            Self::ScenarioFile(_) | Self::Option { .. } => true,
            Self::Checkpoint { .. } | Self::Complete { .. } => true,
            Self::Link(e) => !matches!(e, LinkError::Io { .. }),
            Self::Device { .. } => true,
            Self::Io { .. } | Self::Signals(_) | Self::Interrupted => false,
        }
    }

    /// Whether the plant and the scenario cannot work together, as the handshake found (a
    /// protocol version, an invalid hello, the number of inputs, bounds that do not overlap):
    /// not the user's bad input, not the machine's failure.
    #[must_use]
    pub fn is_refusal(&self) -> bool {
        match self {
            Self::Link(e) => e.is_refusal(),
            Self::Device { refusal, .. } => *refusal,
            _ => false,
        }
    }

    /// The exit status of a command that failed so: 130 interrupted, 4 refused by the
    /// handshake ([`LoopError::is_refusal`]), 2 for bad input, 1 otherwise.
    #[must_use]
    pub fn exit_code(&self) -> u8 {
        match self {
            Self::Interrupted => 130,
            e if e.is_refusal() => 4,
            e if e.is_input() => 2,
            _ => 1,
        }
    }

    /// A malformed option, naming it.
    pub fn option(field: LoopField, message: impl Into<String>) -> Self {
        Self::Option {
            field,
            message: message.into(),
        }
    }

    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }

    pub(crate) fn checkpoint(path: impl Into<PathBuf>, reason: impl Into<String>) -> Self {
        Self::Checkpoint {
            path: path.into(),
            reason: reason.into(),
        }
    }
}
