//! The deserializer behind [`crate::spec::typed`]: a TOML value read into a serde type, with
//! errors kept as data.
//!
//! `toml`'s own deserializer turns every error into text at once, so an unknown key or word
//! could only be recovered by reading its message. Here serde's error constructors
//! (`unknown_field`, `missing_field`, `unknown_variant`) keep what they are told, the field or
//! word and the list of those expected, and only the rest becomes text. Otherwise the reading
//! is `toml::Value`'s own: the same visits for each kind of value, the same errors for a list
//! or table with entries left over, and the same message text.

use std::fmt;

use serde::de::{self, DeserializeSeed, IntoDeserializer, Visitor};

/// Why a value could not be read.
#[derive(Debug)]
pub(crate) enum ReadError {
    /// A key the type does not know, and the keys it does.
    UnknownField {
        field: String,
        expected: &'static [&'static str],
    },
    /// A key the type needs and the table does not give.
    MissingField(&'static str),
    /// A word the type does not take, and the words it does.
    UnknownVariant {
        word: String,
        expected: &'static [&'static str],
    },
    /// Anything else (a wrong type, a value out of a type's range), in serde's words.
    Other(String),
}

/// serde's way of listing the expected words: `` `a` ``, `` `a` or `b` ``, `` one of `a`, `b`,
/// `c` ``.
pub(crate) struct OneOf(pub &'static [&'static str]);

impl fmt::Display for OneOf {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            [] => Ok(()),
            [a] => write!(f, "`{a}`"),
            [a, b] => write!(f, "`{a}` or `{b}`"),
            many => {
                f.write_str("one of ")?;
                for (i, w) in many.iter().enumerate() {
                    if i > 0 {
                        f.write_str(", ")?;
                    }
                    write!(f, "`{w}`")?;
                }
                Ok(())
            }
        }
    }
}

/// serde's message for an unknown field or word (`what` is `field` or `variant`).
pub(crate) fn unknown_message(what: &str, word: &str, expected: &'static [&'static str]) -> String {
    if expected.is_empty() {
        format!("unknown {what} `{word}`, there are no {what}s")
    } else {
        format!("unknown {what} `{word}`, expected {}", OneOf(expected))
    }
}

impl fmt::Display for ReadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::UnknownField { field, expected } => {
                f.write_str(&unknown_message("field", field, expected))
            }
            Self::MissingField(field) => write!(f, "missing field `{field}`"),
            Self::UnknownVariant { word, expected } => {
                f.write_str(&unknown_message("variant", word, expected))
            }
            Self::Other(message) => f.write_str(message),
        }
    }
}

impl std::error::Error for ReadError {}

impl de::Error for ReadError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        Self::Other(msg.to_string())
    }

    fn unknown_field(field: &str, expected: &'static [&'static str]) -> Self {
        Self::UnknownField {
            field: field.to_string(),
            expected,
        }
    }

    fn missing_field(field: &'static str) -> Self {
        Self::MissingField(field)
    }

    fn unknown_variant(variant: &str, expected: &'static [&'static str]) -> Self {
        Self::UnknownVariant {
            word: variant.to_string(),
            expected,
        }
    }
}

/// A TOML value to be read into a serde type.
pub(crate) struct Reader(pub toml::Value);

impl<'de> de::Deserializer<'de> for Reader {
    type Error = ReadError;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, ReadError> {
        match self.0 {
            toml::Value::Boolean(v) => visitor.visit_bool(v),
            toml::Value::Integer(n) => visitor.visit_i64(n),
            toml::Value::Float(x) => visitor.visit_f64(x),
            toml::Value::String(s) => visitor.visit_string(s),
            toml::Value::Datetime(d) => visitor.visit_string(d.to_string()),
            toml::Value::Array(items) => {
                let len = items.len();
                let mut seq = Seq(items.into_iter());
                let value = visitor.visit_seq(&mut seq)?;
                if seq.0.len() == 0 {
                    Ok(value)
                } else {
                    Err(de::Error::invalid_length(len, &"fewer elements in array"))
                }
            }
            toml::Value::Table(table) => {
                let len = table.len();
                let mut map = Map {
                    entries: table.into_iter(),
                    value: None,
                };
                let value = visitor.visit_map(&mut map)?;
                if map.entries.len() == 0 {
                    Ok(value)
                } else {
                    Err(de::Error::invalid_length(len, &"fewer elements in map"))
                }
            }
        }
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _name: &'static str,
        _variants: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, ReadError> {
        use de::Error;
        match self.0 {
            toml::Value::String(word) => visitor.visit_enum(word.into_deserializer()),
            toml::Value::Table(table) => {
                let mut entries = table.into_iter();
                match (entries.next(), entries.next()) {
                    (Some(entry), None) => visitor.visit_enum(Variant(entry)),
                    (None, _) => Err(ReadError::custom(
                        "wanted exactly 1 element, found 0 elements",
                    )),
                    (Some(_), Some(_)) => Err(ReadError::custom(
                        "wanted exactly 1 element, more than 1 element",
                    )),
                }
            }
            _ => Err(ReadError::invalid_type(
                de::Unexpected::UnitVariant,
                &"string only",
            )),
        }
    }

    /// TOML has no null: a value that is there is `Some`, and a key left out is `None`.
    fn deserialize_option<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, ReadError> {
        visitor.visit_some(self)
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        visitor: V,
    ) -> Result<V::Value, ReadError> {
        visitor.visit_newtype_struct(self)
    }

    serde::forward_to_deserialize_any! {
        bool u8 u16 u32 u64 i8 i16 i32 i64 f32 f64 char str string unit seq
        bytes byte_buf map unit_struct tuple_struct struct
        tuple ignored_any identifier
    }
}

/// The elements of a TOML array.
struct Seq(std::vec::IntoIter<toml::Value>);

impl<'de> de::SeqAccess<'de> for Seq {
    type Error = ReadError;

    fn next_element_seed<T: DeserializeSeed<'de>>(
        &mut self,
        seed: T,
    ) -> Result<Option<T::Value>, ReadError> {
        self.0
            .next()
            .map(|v| seed.deserialize(Reader(v)))
            .transpose()
    }

    fn size_hint(&self) -> Option<usize> {
        Some(self.0.len())
    }
}

/// The entries of a TOML table.
struct Map {
    entries: <toml::Table as IntoIterator>::IntoIter,
    value: Option<toml::Value>,
}

impl<'de> de::MapAccess<'de> for Map {
    type Error = ReadError;

    fn next_key_seed<K: DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, ReadError> {
        let Some((key, value)) = self.entries.next() else {
            return Ok(None);
        };
        self.value = Some(value);
        seed.deserialize(Reader(toml::Value::String(key))).map(Some)
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, ReadError> {
        match self.value.take() {
            Some(value) => seed.deserialize(Reader(value)),
            None => Err(de::Error::custom("value is missing")),
        }
    }

    fn size_hint(&self) -> Option<usize> {
        Some(self.entries.len())
    }
}

/// A table of one entry read as an enum: the key names the variant, the value holds its data.
struct Variant((String, toml::Value));

impl<'de> de::EnumAccess<'de> for Variant {
    type Error = ReadError;
    type Variant = Reader;

    fn variant_seed<V: DeserializeSeed<'de>>(
        self,
        seed: V,
    ) -> Result<(V::Value, Reader), ReadError> {
        let (key, value) = self.0;
        let variant = seed.deserialize(key.into_deserializer())?;
        Ok((variant, Reader(value)))
    }
}

impl<'de> de::VariantAccess<'de> for Reader {
    type Error = ReadError;

    fn unit_variant(self) -> Result<(), ReadError> {
        use de::Error;
        match self.0 {
            toml::Value::Array(a) if a.is_empty() => Ok(()),
            toml::Value::Array(_) => Err(ReadError::custom("expected empty array")),
            toml::Value::Table(t) if t.is_empty() => Ok(()),
            toml::Value::Table(_) => Err(ReadError::custom("expected empty table")),
            other => Err(ReadError::custom(format!(
                "expected table, found {}",
                other.type_str()
            ))),
        }
    }

    fn newtype_variant_seed<T: DeserializeSeed<'de>>(self, seed: T) -> Result<T::Value, ReadError> {
        seed.deserialize(self)
    }

    fn tuple_variant<V: Visitor<'de>>(
        self,
        _len: usize,
        visitor: V,
    ) -> Result<V::Value, ReadError> {
        de::Deserializer::deserialize_seq(self, visitor)
    }

    fn struct_variant<V: Visitor<'de>>(
        self,
        _fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, ReadError> {
        de::Deserializer::deserialize_map(self, visitor)
    }
}

#[cfg(test)]
mod tests {
    use serde::de::DeserializeOwned;
    use serde::Deserialize;

    use super::Reader;
    use crate::spec::{GoalKey, OneOrMany};

    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Probe {
        a: f64,
        list: Option<Vec<f64>>,
        goal: Option<GoalKey>,
        many: Option<OneOrMany>,
        pair: Option<(f64, f64)>,
        small: Option<u8>,
        word: Option<String>,
        inner: Option<Inner>,
        table: Option<toml::Table>,
    }

    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Inner {
        k: i64,
    }

    /// `T` read from `text` by this reader and by `toml`'s own: the same value, or errors of
    /// the same first line.
    fn same_as_toml<T: DeserializeOwned + std::fmt::Debug>(text: &str) -> Result<String, String> {
        let value = toml::Value::Table(text.parse().unwrap());
        let ours = T::deserialize(Reader(value.clone()))
            .map(|v| format!("{v:?}"))
            .map_err(|e| e.to_string());
        let theirs = T::deserialize(value)
            .map(|v| format!("{v:?}"))
            .map_err(|e| e.to_string().lines().next().unwrap_or_default().to_string());
        assert_eq!(ours, theirs, "{text}");
        ours
    }

    #[test]
    fn values_and_errors_are_those_of_the_toml_reader() {
        let cases = [
            "a = 1.5",
            "a = 2",
            "a = 1.0\nlist = [1, 2.5]\ngoal = \"min\"\nmany = 3\npair = [1, 2]\nsmall = 7",
            "a = 1.0\nmany = [1.0, 2.0]\nword = \"w\"\ninner = { k = 3 }\ntable = { x = 1, y = [true] }",
            "a = 1.0\nword = 1979-05-27T07:32:00Z",
            "a = \"one\"",
            "b = 1.0",
            "a = 1.0\nb = 1.0",
            "a = 1.0\ngoal = \"mx\"",
            "a = 1.0\ngoal = \"sideways\"",
            "a = 1.0\ngoal = 1",
            "a = 1.0\ngoal = { max = [] }",
            "a = 1.0\ngoal = { max = 1 }",
            "a = 1.0\ngoal = {}",
            "a = 1.0\nmany = \"x\"",
            "a = 1.0\npair = [1.0]",
            "a = 1.0\npair = [1.0, 2.0, 3.0]",
            "a = 1.0\nsmall = 300",
            "a = 1.0\nsmall = -1",
            "a = 1.0\nlist = [1.0, \"x\"]",
            "a = 1.0\ninner = { k = 1, j = 2 }",
            "a = 1.0\ninner = {}",
            "a = 1.0\ninner = 3",
        ];
        let mut errors = 0;
        for text in cases {
            errors += usize::from(same_as_toml::<Probe>(text).is_err());
        }
        // The first five documents are read, and the word written as a table of one empty
        // entry (`goal = { max = [] }`), as `toml` reads it; every other one is refused.
        assert_eq!(errors, cases.len() - 6);
        assert!(same_as_toml::<Probe>("a = 1.0\ngoal = { max = [] }").is_ok());
    }

    #[test]
    fn every_shipped_scenario_reads_as_the_toml_reader_reads_it() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios");
        let mut read = 0;
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                let text = std::fs::read_to_string(&path).unwrap();
                assert!(
                    same_as_toml::<crate::spec::ScenarioKeys>(&text).is_ok(),
                    "{path:?}"
                );
                read += 1;
            }
        }
        assert!(read >= 10, "only {read} scenarios in {dir}");
    }
}
