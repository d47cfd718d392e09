//! The fields of the studies' requests, as an error names them.
//!
//! A study refuses a value by naming the request's field ([`Field::key`], e.g. `bounds`), never
//! a flag of the command line: the `smesc` command maps each field to its own flag when it
//! prints the error. A message that points to another field holds it as a [`Piece::Field`], so
//! it reads in the caller's words too ([`Message::render`]).

use std::fmt;

/// A field of a study's request (or of the options of a command built on it).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Field {
    /// The input box: per-input lower/upper ([`crate::sweep::Bounds`], `tune::Request::bounds`).
    Bounds,
    /// A sweep's grid over scenario keys ([`crate::sweep::Grid`]).
    Grid,
    /// One shard of a sweep ([`crate::sweep::Shard`]).
    Shard,
    /// A sweep's number of initial conditions.
    Samples,
    /// A sweep's methods.
    Methods,
    /// The method to tune.
    Method,
    /// The probe's points per input.
    Probe,
    /// A bound on `|dh/dx_i|`.
    GradBound,
    /// The measurement noise std.
    Noise,
    /// The plant's settling time.
    SettlingTime,
    /// The band wanted when the noise does not set it.
    Resolution,
    /// The width of the local basins to pass.
    Basin,
    /// The sampling period.
    Dt,
    /// The tuning as a whole: settings that fail one of the rule's conditions.
    Tuning,
    /// The scenario a study runs (the parabolic recurrence method's comparison).
    Scenario,
    /// The search direction compared (1-based).
    Direction,
    /// How many sub-intervals are compared.
    Intervals,
    /// The parameter of a scaling study.
    Param,
    /// The reference's saturation in a scaling study.
    Saturation,
    /// The values of a scaling study's parameter.
    Values,
    /// The folder of the shipped scenarios.
    Scenarios,
    /// An output folder.
    Out,
    /// A benchmark suite's folder.
    Dir,
    /// The Markdown page a leaderboard is written into.
    Page,
    /// The shard folders to merge.
    ShardDirs,
}

impl Field {
    /// Every field.
    pub const ALL: [Self; 25] = [
        Self::Bounds,
        Self::Grid,
        Self::Shard,
        Self::Samples,
        Self::Methods,
        Self::Method,
        Self::Probe,
        Self::GradBound,
        Self::Noise,
        Self::SettlingTime,
        Self::Resolution,
        Self::Basin,
        Self::Dt,
        Self::Tuning,
        Self::Scenario,
        Self::Direction,
        Self::Intervals,
        Self::Param,
        Self::Saturation,
        Self::Values,
        Self::Scenarios,
        Self::Out,
        Self::Dir,
        Self::Page,
        Self::ShardDirs,
    ];

    /// The field's name in the request (`bounds`, `grad_bound`, ...).
    #[must_use]
    pub const fn key(self) -> &'static str {
        match self {
            Self::Bounds => "bounds",
            Self::Grid => "grid",
            Self::Shard => "shard",
            Self::Samples => "samples",
            Self::Methods => "methods",
            Self::Method => "method",
            Self::Probe => "probe",
            Self::GradBound => "grad_bound",
            Self::Noise => "noise",
            Self::SettlingTime => "settling_time",
            Self::Resolution => "resolution",
            Self::Basin => "basin",
            Self::Dt => "dt",
            Self::Tuning => "tuning",
            Self::Scenario => "scenario",
            Self::Direction => "direction",
            Self::Intervals => "intervals",
            Self::Param => "param",
            Self::Saturation => "saturation",
            Self::Values => "values",
            Self::Scenarios => "scenarios",
            Self::Out => "out",
            Self::Dir => "dir",
            Self::Page => "page",
            Self::ShardDirs => "shard_dirs",
        }
    }
}

impl fmt::Display for Field {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.key())
    }
}

/// A piece of a [`Message`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Piece {
    /// Words.
    Text(String),
    /// A reference to a field, spelled by whoever renders the message.
    Field(Field),
}

/// What is wrong with a value, in words that may refer to other fields.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Message(pub Vec<Piece>);

impl Message {
    /// Words appended.
    #[must_use]
    pub fn text(mut self, text: impl Into<String>) -> Self {
        self.0.push(Piece::Text(text.into()));
        self
    }

    /// A reference to `field` appended.
    #[must_use]
    pub fn field(mut self, field: Field) -> Self {
        self.0.push(Piece::Field(field));
        self
    }

    /// The message with each field spelled by `name`.
    #[must_use]
    pub fn render(&self, name: &dyn Fn(Field) -> String) -> String {
        self.0
            .iter()
            .map(|p| match p {
                Piece::Text(t) => t.clone(),
                Piece::Field(f) => name(*f),
            })
            .collect()
    }
}

impl From<String> for Message {
    fn from(text: String) -> Self {
        Self(vec![Piece::Text(text)])
    }
}

impl From<&str> for Message {
    fn from(text: &str) -> Self {
        Self::from(text.to_string())
    }
}

impl fmt::Display for Message {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.render(&|field| field.key().to_string()))
    }
}

/// Written as its text, each field spelled by its key ([`Field::key`]).
impl serde::Serialize for Message {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_distinct_snake_case_names() {
        let keys: std::collections::HashSet<_> = Field::ALL.iter().map(|f| f.key()).collect();
        assert_eq!(keys.len(), Field::ALL.len());
        assert!(keys
            .iter()
            .all(|k| k.chars().all(|c| c.is_ascii_lowercase() || c == '_')));
    }

    #[test]
    fn a_message_spells_its_fields_as_the_renderer_says() {
        let m = Message::default()
            .text("give a tighter ")
            .field(Field::GradBound)
            .text(" L");
        assert_eq!(m.to_string(), "give a tighter grad_bound L");
        assert_eq!(
            m.render(&|f| format!("--{}", f.key().replace('_', "-"))),
            "give a tighter --grad-bound L"
        );
    }
}
