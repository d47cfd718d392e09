//! Errors of the studies.

use smesc_analysis::PrmError;
use smesc_plot::PlotError;
use smesc_sim::ScenarioError;

use crate::field::{Field, Message};

/// Why a study could not run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LabError {
    /// A scenario (or an override of it) is invalid.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A study's own option is invalid: `field` names it (the request's field, e.g. `bounds`,
    /// never a flag of the command line: a command maps it to its flag,
    /// [`LabError::render`]).
    #[error("{}", self.render(&|f| f.key().to_string()))]
    Option {
        /// The field.
        field: Field,
        /// The value given, where naming it helps (`param nonsense`).
        value: Option<String>,
        /// What is wrong, with the allowed range.
        message: Message,
    },
    /// A file the study reads is not what it should be (a shard folder's manifest or rows).
    #[error("{file}: {message}")]
    File {
        /// The file (or files).
        file: String,
        /// What is wrong.
        message: String,
    },
    /// A parameter of the parabolic recurrence method was refused.
    #[error(transparent)]
    Prm(#[from] PrmError),
    /// The runs do not show what the study measures (no samples to plot, no oscillation to
    /// compare with a prediction): the inputs are valid, the result does not exist.
    #[error("{0}")]
    Unmeasurable(String),
    /// Drawing a plot failed.
    #[error("{what}: {source}")]
    Plot {
        /// What was being drawn.
        what: String,
        /// The reason.
        source: PlotError,
    },
    /// Writing a result failed.
    #[error("{what}: {source}")]
    Io {
        /// What was being written.
        what: String,
        /// The reason.
        source: std::io::Error,
    },
    /// A worker pool could not start.
    #[error("cannot start the worker threads: {0}")]
    Threads(String),
    /// One thesis figure could not be drawn.
    #[error("figure {id}: {source}")]
    Figure {
        /// The figure number, e.g. `2.8`.
        id: String,
        /// Why.
        source: Box<LabError>,
    },
}

impl LabError {
    /// An invalid option.
    pub fn option(field: Field, message: impl Into<Message>) -> Self {
        Self::Option {
            field,
            value: None,
            message: message.into(),
        }
    }

    /// An invalid option whose value is named after it (`param nonsense: ...`).
    pub fn option_value(
        field: Field,
        value: impl Into<String>,
        message: impl Into<Message>,
    ) -> Self {
        Self::Option {
            field,
            value: Some(value.into()),
            message: message.into(),
        }
    }

    /// The error's text with every field spelled by `name`: its key for [`Display`]
    /// (`bounds: ...`), a flag for a command line (`--box: ...`). Errors that name no field
    /// read as [`Display`] has them.
    ///
    /// [`Display`]: std::fmt::Display
    #[must_use]
    pub fn render(&self, name: &dyn Fn(Field) -> String) -> String {
        match self {
            Self::Option {
                field,
                value,
                message,
            } => {
                let value = value.as_ref().map(|v| format!(" {v}")).unwrap_or_default();
                format!("{}{value}: {}", name(*field), message.render(name))
            }
            Self::Figure { id, source } => format!("figure {id}: {}", source.render(name)),
            other => other.to_string(),
        }
    }

    /// A plot that could not be drawn, naming what it was.
    pub fn plot(what: impl Into<String>) -> impl FnOnce(PlotError) -> Self {
        let what = what.into();
        move |source| Self::Plot { what, source }
    }

    /// A file that could not be written, naming what it was.
    pub fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> Self {
        let what = what.into();
        move |source| Self::Io { what, source }
    }

    /// Whether the error is about the user's input (a scenario, an option), not the machine.
    #[must_use]
    pub fn is_input(&self) -> bool {
        match self {
            Self::Scenario(
                ScenarioError::Invalid { .. }
                | ScenarioError::Parse { .. }
                | ScenarioError::TooLarge { .. }
                | ScenarioError::NotAFile { .. },
            )
            | Self::Option { .. }
            | Self::File { .. }
            | Self::Prm(_) => true,
            Self::Figure { source, .. } => source.is_input(),
            _ => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn input_errors_are_told_from_the_machine_s() {
        assert!(LabError::option(Field::Param, "bad").is_input());
        let bad_key = ScenarioError::Invalid {
            file: "s.toml".into(),
            key: "controller.mu".into(),
            message: "must be > 0".into(),
        };
        let figure = LabError::Figure {
            id: "2.8".into(),
            source: Box::new(bad_key.into()),
        };
        assert!(figure.is_input());
        assert_eq!(
            figure.to_string(),
            "figure 2.8: s.toml: key `controller.mu`: must be > 0"
        );
        assert!(!LabError::Unmeasurable("no samples".into()).is_input());
        let nested = LabError::Figure {
            id: "2.8".into(),
            source: Box::new(LabError::option_value(
                Field::Param,
                "nu",
                Message::from("expected mu; see ").field(Field::Values),
            )),
        };
        assert_eq!(
            nested.to_string(),
            "figure 2.8: param nu: expected mu; see values"
        );
        assert_eq!(
            nested.render(&|f| format!("--{f}")),
            "figure 2.8: --param nu: expected mu; see --values"
        );
        let io = std::io::Error::other("disk full");
        assert!(!LabError::io("summary.json")(io).is_input());
        let unread = ScenarioError::Io {
            file: "s.toml".into(),
            source: std::io::Error::other("gone"),
        };
        assert!(!LabError::from(unread).is_input());
    }
}
