//! The scenario file as written: serde types for its tables and the closed sets of words its
//! keys take, and the one reader that turns a TOML table into them with every error naming its
//! dotted key.
//!
//! The file is parsed once into a TOML table; each table is then read into its typed form by
//! [`typed`], which tracks the path of the value that failed (`plant.schedule[2].t`), so type
//! errors, unknown keys and unknown words all name the key. Checking ranges and building the
//! models is the business of the layers above ([`crate::scenario`], [`crate::methods`],
//! [`crate::plants`]).

use serde::de::{self, DeserializeOwned, Visitor};
use serde::Deserialize;

use crate::error::{Checked, KeyError};
use crate::reader::{unknown_message, OneOf, ReadError, Reader};

/// The top level of a scenario file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ScenarioKeys {
    pub name: String,
    pub description: Option<String>,
    pub t_end: f64,
    pub dt: Option<f64>,
    pub record_every: Option<i64>,
    /// Read by [`crate::plants`] once its `kind` is known.
    pub plant: toml::Table,
    /// Read by [`crate::methods`], once per method, after the per-method tables are merged in.
    pub controller: toml::Table,
    pub noise: Option<NoiseKeys>,
    pub metrics: Option<MetricsKeys>,
    pub divergence: Option<DivergenceKeys>,
    /// `[loop]`: the settings of a real-plant loop (`smesc loop`), read by `smesc-loop`; a
    /// simulation keeps it without reading it.
    #[serde(rename = "loop")]
    pub loop_table: Option<toml::Table>,
}

/// `[noise]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct NoiseKeys {
    pub std: f64,
    pub seed: Option<i64>,
}

/// `[metrics]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct MetricsKeys {
    pub tolerance: Option<f64>,
    pub tail_fraction: Option<f64>,
    pub y_tolerance: Option<f64>,
}

/// `[divergence]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct DivergenceKeys {
    pub enabled: Option<bool>,
    pub factor: Option<f64>,
}

/// One number for every input, or one per input.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum OneOrMany {
    /// The same value for every input.
    One(f64),
    /// One value per input.
    Many(Vec<f64>),
}

/// Declares a closed set of words a key takes, as an enum read by serde with the spellings of
/// the scenario file, and its `name()`.
macro_rules! words {
    ($(#[$meta:meta])* $name:ident { $($(#[$vmeta:meta])* $variant:ident = $word:literal),+ $(,)? }) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq, Hash)]
        pub enum $name {
            $($(#[$vmeta])* #[doc = concat!("`", $word, "`")] #[serde(rename = $word)] $variant),+
        }

        impl $name {
            /// Every value, in the order the documentation lists them.
            #[allow(dead_code)]
            pub const ALL: &'static [Self] = &[$(Self::$variant),+];

            /// The word as written in a scenario file.
            #[must_use]
            pub fn name(self) -> &'static str {
                match self {
                    $(Self::$variant => $word),+
                }
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.name())
            }
        }
    };
}
pub(crate) use words;

words! {
    /// `controller.goal`.
    GoalKey { Max = "max", Min = "min" }
}

words! {
    /// `controller.period_rule`: how the search period follows `eta`.
    PeriodRuleKey { Divide = "divide", Multiply = "multiply", Keep = "keep" }
}

words! {
    /// `controller.sign_memory` (monitoring).
    SignMemoryKey { Shared = "shared", PerDirection = "per-direction" }
}

impl From<GoalKey> for smesc_core::Goal {
    fn from(g: GoalKey) -> Self {
        match g {
            GoalKey::Max => Self::Max,
            GoalKey::Min => Self::Min,
        }
    }
}

impl From<PeriodRuleKey> for smesc_core::PeriodRule {
    fn from(r: PeriodRuleKey) -> Self {
        match r {
            PeriodRuleKey::Divide => Self::Divide,
            PeriodRuleKey::Multiply => Self::Multiply,
            PeriodRuleKey::Keep => Self::Keep,
        }
    }
}

impl From<SignMemoryKey> for smesc_core::SignMemory {
    fn from(s: SignMemoryKey) -> Self {
        match s {
            SignMemoryKey::Shared => Self::Shared,
            SignMemoryKey::PerDirection => Self::PerDirection,
        }
    }
}

/// Reads `table` into `T`; an error names the dotted key under `prefix` (e.g. `plant`) that
/// failed, with 1-based list indices (`plant.schedule[2].t`).
///
/// # Errors
/// A [`KeyError`] naming the key: unknown (for a struct that denies unknown fields), missing,
/// of the wrong type, or an unknown word.
pub fn typed<T: DeserializeOwned>(table: toml::Table, prefix: &str) -> Checked<T> {
    read(table, prefix).map_err(Refusal::into_key_error)
}

/// What [`read`] refused, before it is put in words: the dotted key and why.
pub(crate) struct Refusal {
    /// The dotted key, the unknown or missing key itself included.
    pub key: String,
    error: ReadError,
}

impl Refusal {
    /// The unknown key, when that is what was refused.
    pub(crate) fn unknown_key(&self) -> Option<&str> {
        match &self.error {
            ReadError::UnknownField { field, .. } => Some(field),
            _ => None,
        }
    }

    /// The error as [`typed`] reports it.
    pub(crate) fn into_key_error(self) -> KeyError {
        let key = self.key;
        match self.error {
            ReadError::MissingField(_) => KeyError::new(key, "missing"),
            ReadError::UnknownField { field, expected } => {
                let table = &key[..key.len() - field.len()];
                let message = unknown("field", &field, expected, |near| format!("`{table}{near}`"));
                KeyError::new(key, message)
            }
            ReadError::UnknownVariant { word, expected } => {
                let message = unknown("variant", &word, expected, |near| format!("`{near}`"));
                // serde quotes words with backticks; the scenario file writes them in quotes.
                KeyError::new(key, message.replace('`', "\""))
            }
            ReadError::Other(message) => {
                let line = message.lines().next().unwrap_or_default().trim();
                KeyError::new(key, line)
            }
        }
    }
}

/// [`typed`], with what it refused kept as data.
pub(crate) fn read<T: DeserializeOwned>(table: toml::Table, prefix: &str) -> Result<T, Refusal> {
    serde_path_to_error::deserialize(Reader(toml::Value::Table(table))).map_err(|e| {
        let mut key = prefix.to_string();
        let push = |key: &mut String, name: &str| {
            if !key.is_empty() {
                key.push('.');
            }
            key.push_str(name);
        };
        for segment in e.path().iter() {
            match segment {
                serde_path_to_error::Segment::Map { key: k } => push(&mut key, k),
                serde_path_to_error::Segment::Seq { index } => {
                    key.push_str(&format!("[{}]", index + 1));
                }
                _ => {}
            }
        }
        let error = e.into_inner();
        match &error {
            ReadError::MissingField(field) => push(&mut key, field),
            // Name the unknown key itself, not only the table it is in.
            ReadError::UnknownField { field, .. }
                if key != *field && !key.ends_with(&format!(".{field}")) =>
            {
                push(&mut key, field);
            }
            _ => {}
        }
        Refusal { key, error }
    })
}

/// serde's message for an unknown field or word (`what`), with the nearest expected one, as
/// `quote` writes it, put before the list: `unknown field `x`; did you mean `a`? Expected one of
/// ...`. Without a near word, serde's message as it is.
fn unknown(
    what: &str,
    word: &str,
    expected: &'static [&'static str],
    quote: impl Fn(&str) -> String,
) -> String {
    match nearest(word, expected.iter().copied()) {
        Some(near) => format!(
            "unknown {what} `{word}`; did you mean {}? Expected {}",
            quote(near),
            OneOf(expected)
        ),
        None => unknown_message(what, word, expected),
    }
}

/// The word of `candidates` nearest to `word`, when it is near enough to be what was meant (a
/// letter missing, doubled, swapped or changed, another case, a word cut short); `None`
/// otherwise, or for a word too long to be a misspelling of any.
#[must_use]
pub fn nearest<'a>(word: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    /// Past this many bytes a word is not compared: the cost grows with the square of its length.
    const MAX_WORD: usize = 64;
    /// Jaro-Winkler similarity from which a candidate counts as meant.
    const NEAR: f64 = 0.8;
    if word.is_empty() || word.len() > MAX_WORD {
        return None;
    }
    let word = word.to_lowercase();
    let mut best: Option<(f64, &str)> = None;
    for c in candidates {
        let score = strsim::jaro_winkler(&word, c);
        if score >= NEAR && best.map_or(true, |(b, _)| score > b) {
            best = Some((score, c));
        }
    }
    best.map(|(_, c)| c)
}

/// `did you mean X? ` for the word of `candidates` nearest to `word` ([`nearest`]), `X` as
/// `quote` writes it; empty when none is near.
pub(crate) fn did_you_mean<'a>(
    word: &str,
    candidates: impl IntoIterator<Item = &'a str>,
    quote: impl Fn(&str) -> String,
) -> String {
    nearest(word, candidates).map_or_else(String::new, |near| {
        format!("did you mean {}? ", quote(near))
    })
}

/// The keys a `#[derive(Deserialize)]` struct reads, in declaration order: asked of serde
/// itself, so a key list is never kept by hand beside the struct.
pub(crate) fn field_names<T: DeserializeOwned>() -> &'static [&'static str] {
    let mut grab = FieldGrab(None);
    let _ = T::deserialize(&mut grab);
    grab.0.unwrap_or(&[])
}

struct FieldGrab(Option<&'static [&'static str]>);

#[derive(Debug)]
struct Grabbed;

impl std::fmt::Display for Grabbed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("field names taken")
    }
}

impl std::error::Error for Grabbed {}

impl de::Error for Grabbed {
    fn custom<M: std::fmt::Display>(_: M) -> Self {
        Self
    }
}

impl<'de> de::Deserializer<'de> for &mut FieldGrab {
    type Error = Grabbed;

    fn deserialize_any<V: Visitor<'de>>(self, _: V) -> Result<V::Value, Grabbed> {
        Err(Grabbed)
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _: &'static str,
        fields: &'static [&'static str],
        _: V,
    ) -> Result<V::Value, Grabbed> {
        self.0 = Some(fields);
        Err(Grabbed)
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf
        option unit unit_struct newtype_struct seq tuple tuple_struct map enum identifier
        ignored_any
    }
}

// The words and tables a specification is written back in (`ControllerSpec::to_keys`).

pub(crate) fn float(v: f64) -> toml::Value {
    toml::Value::Float(v)
}

pub(crate) fn floats(v: &[f64]) -> toml::Value {
    toml::Value::Array(v.iter().copied().map(float).collect())
}

pub(crate) fn goal_word(g: smesc_core::Goal) -> &'static str {
    match g {
        smesc_core::Goal::Max => "max",
        smesc_core::Goal::Min => "min",
    }
}

pub(crate) fn sign_memory_word(s: smesc_core::SignMemory) -> &'static str {
    SignMemoryKey::ALL
        .iter()
        .find(|k| smesc_core::SignMemory::from(**k) == s)
        .map_or("shared", |k| k.name())
}

pub(crate) fn modulation_table(pairs: [(&str, f64); 2]) -> toml::Value {
    toml::Value::Table(
        pairs
            .iter()
            .map(|(k, v)| ((*k).into(), float(*v)))
            .collect(),
    )
}

/// The reference's keys of a sliding-mode method: `period`, `ramp`, and `ramp_start` and
/// `ramp_limit` when set.
pub(crate) fn reference(
    t: &mut toml::Table,
    period_s: f64,
    ramp: f64,
    ramp_start: Option<f64>,
    ramp_limit: Option<f64>,
) {
    t.insert("period".into(), float(period_s));
    t.insert("ramp".into(), float(ramp));
    if let Some(s) = ramp_start {
        t.insert("ramp_start".into(), float(s));
    }
    if let Some(l) = ramp_limit {
        t.insert("ramp_limit".into(), float(l));
    }
}

pub(crate) fn monitoring_gain(t: &mut toml::Table, m: smesc_core::MonitoringModulation) {
    match m {
        smesc_core::MonitoringModulation::Constant(rho) => {
            t.insert("rho".into(), float(rho));
        }
        smesc_core::MonitoringModulation::Bounded { lh, gamma } => {
            t.insert(
                "modulation".into(),
                modulation_table([("lh", lh), ("gamma", gamma)]),
            );
        }
    }
}

/// `lowpass`: its cut-off, or 0 for none (as a scenario file turns it off).
pub(crate) fn lowpass_key(w: Option<f64>) -> toml::Value {
    float(w.unwrap_or(0.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Entry {
        t: f64,
        wind_speed: Option<f64>,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Keys {
        modules: Option<i64>,
        goal: Option<GoalKey>,
        schedule: Option<Vec<Entry>>,
    }

    fn read(text: &str) -> Checked<Keys> {
        typed(toml::from_str(text).unwrap(), "plant")
    }

    #[test]
    fn errors_name_the_dotted_key_with_one_based_indices() {
        let e = read("modules = 'x'").unwrap_err();
        assert_eq!(e.key, "plant.modules");
        assert!(e.message.contains("expected i64"), "{e}");
        let e = read("[[schedule]]\nt = 1.0\n[[schedule]]\nt = 2.0\nirradiance = 3.0").unwrap_err();
        assert_eq!(e.key, "plant.schedule[2].irradiance");
        assert!(e.message.starts_with("unknown field `irradiance`"), "{e}");
        let refused = super::read::<Keys>(
            toml::from_str("[[schedule]]\nt = 1.0\nirradiance = 3.0").unwrap(),
            "plant",
        )
        .err()
        .unwrap();
        assert_eq!(refused.key, "plant.schedule[1].irradiance");
        assert_eq!(refused.unknown_key(), Some("irradiance"));
        assert_eq!(
            super::read::<Keys>(toml::from_str("modules = 'x'").unwrap(), "plant")
                .err()
                .unwrap()
                .unknown_key(),
            None
        );
        let e = read("[[schedule]]\nwind_speed = 3.0").unwrap_err();
        assert_eq!(
            (e.key.as_str(), e.message.as_str()),
            ("plant.schedule[1].t", "missing")
        );
        let e = read("goal = 'maximum'").unwrap_err();
        assert_eq!(e.key, "plant.goal");
        assert!(e.message.contains("\"min\""), "{e}");
    }

    #[test]
    fn a_misspelt_key_or_word_gets_the_nearest_one_first() {
        let e = read("moduls = 3").unwrap_err();
        assert_eq!(e.key, "plant.moduls");
        assert!(
            e.message
                .starts_with("unknown field `moduls`; did you mean `plant.modules`? Expected "),
            "{e}"
        );
        assert!(e.message.contains("`schedule`"), "the list stays: {e}");
        let e = read("[[schedule]]\nt = 1.0\nwind_sped = 3.0").unwrap_err();
        assert!(
            e.message
                .contains("did you mean `plant.schedule[1].wind_speed`?"),
            "{e}"
        );
        let e = read("goal = 'Maxx'").unwrap_err();
        assert!(
            e.message
                .starts_with("unknown variant \"Maxx\"; did you mean \"max\"? Expected "),
            "{e}"
        );
        // Nothing near: serde's message as it was.
        let e = read("qqqq = 1").unwrap_err();
        assert!(!e.message.contains("did you mean"), "{e}");
        assert!(e.message.contains("expected one of"), "{e}");
    }

    #[test]
    fn nearest_takes_typos_not_strangers() {
        let words = [
            "monitoring",
            "periodic-switching",
            "salamah-ozguner",
            "gradient",
        ];
        assert_eq!(nearest("monitorng", words), Some("monitoring"));
        assert_eq!(nearest("Monitoring", words), Some("monitoring"));
        assert_eq!(
            nearest("periodic_switching", words),
            Some("periodic-switching")
        );
        assert_eq!(nearest("salamah", words), Some("salamah-ozguner"));
        assert_eq!(nearest("gradeint", words), Some("gradient"));
        assert_eq!(nearest("newtonian", words), None);
        assert_eq!(nearest("", words), None);
        // A hostile word of a megabyte is not compared at all.
        assert_eq!(nearest(&"m".repeat(1 << 20), words), None);
        assert_eq!(
            did_you_mean("mu", ["mu", "rho"], |w| format!("<{w}>")),
            "did you mean <mu>? "
        );
        assert_eq!(did_you_mean("zz", ["mu", "rho"], |w| w.to_string()), "");
    }

    #[test]
    fn field_names_come_from_the_struct() {
        assert_eq!(field_names::<Keys>(), &["modules", "goal", "schedule"]);
        assert_eq!(GoalKey::ALL.len(), 2);
        assert_eq!(SignMemoryKey::PerDirection.name(), "per-direction");
    }
}
