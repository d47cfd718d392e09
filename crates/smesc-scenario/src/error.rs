//! Errors of the scenario layer: a [`KeyError`] names one key of the file and what was wrong
//! with it; a [`ScenarioError`] adds the file.

/// What is wrong with one key of a scenario: the dotted key (`controller.mu`,
/// `plant.schedule[2].t`) and the problem in words, with the allowed range.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct KeyError {
    /// The dotted key.
    pub key: String,
    /// What was expected, and what was given.
    pub message: String,
}

/// A key is quoted in a message with at most this many bytes (a longer one is cut, saying how
/// long it was), so a hostile file cannot make a message much larger than the limits here.
pub const MAX_KEY_QUOTE: usize = 160;
/// A message about one key, or one line of the TOML reader's message, keeps at most this many
/// bytes.
pub const MAX_MESSAGE_LINE: usize = 800;
/// The TOML reader's message keeps at most this many lines.
pub const MAX_MESSAGE_LINES: usize = 8;

/// `text` cut to at most `max` bytes (at a character boundary), saying how long it was.
#[must_use]
pub fn clip(text: &str, max: usize) -> String {
    if text.len() <= max {
        return text.to_string();
    }
    let mut end = max;
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    format!("{}... ({} bytes in all)", &text[..end], text.len())
}

/// An error and its causes on one line, `outer: inner: reason`, each message once.
///
/// The libraries' errors say their cause in their own message (`cannot listen on ADDR:
/// Address already in use`), so that `to_string()` is the whole story for the web page and
/// Python, and most of them also return that cause as their `source()`. Printing every
/// `source()` after it would say each cause twice; a cause whose message the last one printed
/// already ends with is left out instead.
#[must_use]
pub fn chain_text(err: &(dyn std::error::Error + 'static)) -> String {
    chain_text_with(err, |e| e.to_string())
}

/// [`chain_text`] with each error's message given by `describe` (the command line names the
/// libraries' fields by their flags so).
#[must_use]
pub fn chain_text_with(
    err: &(dyn std::error::Error + 'static),
    describe: impl Fn(&(dyn std::error::Error + 'static)) -> String,
) -> String {
    let mut text = String::new();
    let mut last = String::new();
    let mut cause = Some(err);
    while let Some(e) = cause {
        cause = e.source();
        let message = describe(e);
        if message.is_empty() || (!text.is_empty() && last.ends_with(&message)) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&message);
        last = message;
    }
    text
}

/// A multi-line message with each line clipped and at most a few lines kept.
pub(crate) fn clip_lines(text: &str) -> String {
    let lines: Vec<String> = text
        .lines()
        .take(MAX_MESSAGE_LINES)
        .map(|l| clip(l, MAX_MESSAGE_LINE))
        .collect();
    lines.join("\n")
}

impl KeyError {
    /// A problem with `key`. Both are clipped ([`MAX_KEY_QUOTE`], [`MAX_MESSAGE_LINE`]): a key
    /// of a megabyte gives a message of a few hundred bytes.
    pub fn new(key: impl Into<String>, message: impl Into<String>) -> Self {
        let (key, message) = (key.into(), message.into());
        Self {
            key: clip(&key, MAX_KEY_QUOTE),
            message: clip_lines(&message),
        }
    }

    /// The same problem, reported against the scenario `file`.
    #[must_use]
    pub fn in_file(self, file: &str) -> ScenarioError {
        ScenarioError::Invalid {
            file: file.to_string(),
            key: clip(&self.key, MAX_KEY_QUOTE),
            message: clip_lines(&self.message),
        }
    }
}

impl std::fmt::Display for KeyError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "key `{}`: {}", self.key, self.message)
    }
}

impl std::error::Error for KeyError {}

/// A problem with a scenario, naming the file and, where there is one, the key.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{file}: cannot read the scenario: {source}")]
    Io {
        /// The scenario file.
        file: String,
        /// The reason.
        source: std::io::Error,
    },
    /// The file is larger than [`MAX_SCENARIO_BYTES`](crate::scenario::MAX_SCENARIO_BYTES) (or
    /// never ends, like `/dev/zero`): it is refused without reading the rest.
    #[error("{file}: the scenario file is larger than the limit of {limit} bytes")]
    TooLarge {
        /// The scenario file.
        file: String,
        /// The limit (bytes).
        limit: u64,
    },
    /// The path is not a regular file (a folder, a FIFO, a device): it is refused without
    /// opening it, since opening a FIFO waits for a writer.
    #[error("{file}: is {what}; a scenario must be a regular file (of at most {limit} bytes)")]
    NotAFile {
        /// The scenario file.
        file: String,
        /// What it is instead.
        what: &'static str,
        /// The size limit (bytes), as for [`ScenarioError::TooLarge`].
        limit: u64,
    },
    /// The file is not valid TOML.
    #[error("{file}: {message}")]
    Parse {
        /// The scenario file.
        file: String,
        /// What the TOML reader said, with the line.
        message: String,
    },
    /// A key is unknown, of the wrong type, missing, or has a value outside its allowed range.
    #[error("{file}: key `{key}`: {message}")]
    Invalid {
        /// The scenario file.
        file: String,
        /// The dotted key, e.g. `controller.mu`.
        key: String,
        /// What was expected.
        message: String,
    },
}

impl ScenarioError {
    /// The dotted key the error is about, if it is about one.
    #[must_use]
    pub fn key(&self) -> Option<&str> {
        match self {
            Self::Invalid { key, .. } => Some(key),
            _ => None,
        }
    }
}

/// A checked value, or the key it came from and what is wrong with it.
pub type Checked<T> = Result<T, KeyError>;
