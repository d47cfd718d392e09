//! The wire format of protocol version 1 (`docs/protocol.md`): one JSON object per line.
//!
//! Both directions are here, each type serializable and deserializable, so that a Rust plant
//! (see `examples/ch28_plant.rs`) speaks the protocol with the same definitions as the link.
//!
//! Parsing is strict about what it knows and lenient about what it does not: a message whose
//! `type` is unknown, or whose known field has the wrong type, is an error; a field this version
//! does not define is ignored, so a later minor addition does not break an older peer.
//!
//! Numbers: `serde_json` prints an `f64` with `ryu`, the shortest decimal that parses back to the
//! same value, and this crate enables its `float_roundtrip` parser, which rounds correctly. A
//! value therefore crosses the link and back bit for bit, provided the peer does the same (Python's
//! `json` does: `repr(float)` is shortest round-trip and `float(str)` rounds correctly).

use serde::{de, Deserialize, Deserializer, Serialize, Serializer};

/// The protocol version this crate speaks natively.
pub const PROTOCOL_VERSION: u32 = 1;

/// Every protocol version this crate can speak, offered in the controller's `hello`.
pub const SUPPORTED_VERSIONS: &[u32] = &[1];

/// Longest line accepted, in bytes, not counting the terminating newline (64 KiB).
pub const MAX_LINE_BYTES: usize = 64 * 1024;

/// How smesc paces the samples, announced in [`Accept`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Pacing {
    /// One sample every `sample_period_s` of wall-clock time.
    Realtime,
    /// No pacing: each sample is sent as soon as the previous reply has been handled.
    Lockstep,
}

impl Pacing {
    /// The name used on the wire (`"realtime"`, `"lockstep"`).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Pacing::Realtime => "realtime",
            Pacing::Lockstep => "lockstep",
        }
    }
}

/// A message from smesc (the controller side) to the plant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum ControllerMessage {
    /// Opens the session: the versions smesc speaks. The plant answers with its own `hello`.
    Hello(ControllerHello),
    /// What smesc accepted from the plant's `hello`. The plant answers `ready`.
    Accept(Accept),
    /// Apply these inputs and measure. The plant answers `measurement` with the same `seq`.
    Sample(SampleRequest),
    /// Leave the inputs here and end the session. The plant answers `stopped`.
    Stop(StopRequest),
}

/// The controller's `hello`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerHello {
    /// The protocol versions smesc speaks; the plant picks one of them.
    pub versions: Vec<u32>,
    /// Name and version of the controller software, for the plant's log.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller: Option<String>,
}

/// The controller's `accept`: the session smesc is about to run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Accept {
    /// The version in use (the one the plant chose).
    pub protocol: u32,
    /// Name and version of the controller software.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller: Option<String>,
    /// The input names accepted, in the order of every `inputs` array to come.
    pub inputs: Vec<String>,
    /// The controller's sample period in seconds (its `dt`); in lockstep mode a virtual time.
    pub sample_period_s: f64,
    /// Whether samples follow the wall clock or each other as fast as the plant answers.
    pub pacing: Pacing,
    /// How long smesc waits for each measurement before counting it missing, in seconds.
    pub reply_timeout_s: f64,
}

/// The controller's `sample`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SampleRequest {
    /// Sequence number: 0 for the first sample, then one more for each sample sent.
    pub seq: u64,
    /// The sample's time on the controller's clock, `seq * sample_period_s`, in seconds.
    pub t: f64,
    /// The inputs to apply, one per input announced by the plant, in its order.
    pub inputs: Vec<f64>,
    /// The run's step of this sample, counted from the run's start across resumes (`seq` and
    /// `t` count from this session's start). Absent when the caller does not say.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub step: Option<u64>,
    /// The run's time of this sample, `step * sample_period_s`, in seconds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run_t: Option<f64>,
    /// A sample of the ramp that moves the plant from its inputs to where a resumed run goes
    /// on, at the rate limits; its measurement is not used by the controller.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub ramp: bool,
}

/// The controller's `stop`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StopRequest {
    /// The inputs to leave the plant at.
    pub inputs: Vec<f64>,
    /// Why the session ends, in words: the stop's kind, `": "`, and what happened.
    pub reason: String,
    /// The stop's kind, one word (`end`, `samples`, `target`, `stall`, `faults`, `plant-lost`,
    /// `interrupted`, `write-failed`, `refused`): the `stop_reason` of the loop's summary.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kind: Option<String>,
}

/// A message from the plant to smesc.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum PlantMessage {
    /// The answer to the controller's `hello`: who the plant is and where its inputs are now.
    Hello(PlantHello),
    /// The answer to `accept`: the plant is ready for samples.
    Ready {},
    /// The answer to `sample`.
    Measurement(Measurement),
    /// The answer to `stop`: the inputs are applied and the plant leaves the session.
    Stopped {},
    /// The plant cannot go on. It may still answer a `stop`.
    Error {
        /// What went wrong, in words.
        message: String,
    },
    /// The plant leaves the session now and sends nothing more.
    Bye {
        /// Why, in words.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        reason: Option<String>,
    },
}

/// The plant's `hello`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlantHello {
    /// The protocol version the plant chose from the controller's `versions`.
    pub protocol: u32,
    /// A short name of the plant.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// A longer description.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// The inputs, in the order of every `inputs` array of the session; at least one.
    pub inputs: Vec<InputSpec>,
    /// What `y` is.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub measurement: Option<MeasurementSpec>,
}

/// One input of the plant, in its `hello`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InputSpec {
    /// The input's name, unique within the plant.
    pub name: String,
    /// Its value now: the loop starts from here.
    pub value: f64,
    /// The smallest value the plant accepts; smesc never sends less.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min: Option<f64>,
    /// The largest value the plant accepts; smesc never sends more.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max: Option<f64>,
    /// The unit, for display.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
}

/// The measurement's name, unit and description, in the plant's `hello`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MeasurementSpec {
    /// The measurement's name.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// Its unit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
    /// A longer description.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
}

/// The plant's `measurement`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Measurement {
    /// The `seq` of the sample this answers.
    pub seq: u64,
    /// The measured objective. On the wire a JSON number, or `null` / `"NaN"` / `"Infinity"` /
    /// `"-Infinity"` for a value that is not finite (read here as NaN or an infinity).
    #[serde(serialize_with = "write_y", deserialize_with = "read_y")]
    pub y: f64,
    /// The plant's own time of the measurement, in seconds on its clock (any origin).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timestamp: Option<f64>,
    /// How the plant judges this measurement; `ok` when absent.
    #[serde(default, skip_serializing_if = "Status::is_ok")]
    pub status: Status,
    /// Words on the status.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
}

impl Measurement {
    /// A plain `ok` measurement.
    #[must_use]
    pub fn ok(seq: u64, y: f64) -> Self {
        Measurement {
            seq,
            y,
            timestamp: None,
            status: Status::Ok,
            message: None,
        }
    }
}

/// The plant's judgement of one measurement.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// A good measurement.
    #[default]
    Ok,
    /// A usable measurement of reduced quality (a sensor out of calibration, a saturated stage).
    Degraded,
    /// No usable measurement for this sample: `y` is ignored and the input held.
    Error,
}

impl Status {
    fn is_ok(&self) -> bool {
        *self == Status::Ok
    }
}

/// The spellings of non-finite values that `y` may carry as strings.
pub const NON_FINITE_SPELLINGS: [&str; 3] = ["NaN", "Infinity", "-Infinity"];

fn write_y<S: Serializer>(y: &f64, s: S) -> Result<S::Ok, S::Error> {
    if y.is_finite() {
        s.serialize_f64(*y)
    } else if y.is_nan() {
        s.serialize_unit()
    } else if *y > 0.0 {
        s.serialize_str("Infinity")
    } else {
        s.serialize_str("-Infinity")
    }
}

fn read_y<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    struct Y;
    impl<'de> de::Visitor<'de> for Y {
        type Value = f64;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("a number, null, \"NaN\", \"Infinity\" or \"-Infinity\"")
        }
        fn visit_f64<E: de::Error>(self, v: f64) -> Result<f64, E> {
            Ok(v)
        }
        fn visit_i64<E: de::Error>(self, v: i64) -> Result<f64, E> {
            Ok(v as f64)
        }
        fn visit_u64<E: de::Error>(self, v: u64) -> Result<f64, E> {
            Ok(v as f64)
        }
        fn visit_unit<E: de::Error>(self) -> Result<f64, E> {
            Ok(f64::NAN)
        }
        fn visit_none<E: de::Error>(self) -> Result<f64, E> {
            Ok(f64::NAN)
        }
        fn visit_some<D2: Deserializer<'de>>(self, d: D2) -> Result<f64, D2::Error> {
            d.deserialize_any(Y)
        }
        fn visit_str<E: de::Error>(self, v: &str) -> Result<f64, E> {
            match v {
                "NaN" => Ok(f64::NAN),
                "Infinity" => Ok(f64::INFINITY),
                "-Infinity" => Ok(f64::NEG_INFINITY),
                _ => Err(E::invalid_value(de::Unexpected::Str(v), &self)),
            }
        }
    }
    d.deserialize_any(Y)
}

/// A line that is not a valid message of this protocol version.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{reason}")]
pub struct DecodeError {
    /// What is wrong, as `serde_json` or the UTF-8 check says it (with the column).
    pub reason: String,
}

/// Encodes a message as one line, with its terminating newline.
///
/// # Errors
/// Only if `serde_json` fails, which for these types it does not: every map key is a string.
pub fn encode<T: Serialize>(message: &T) -> Result<String, DecodeError> {
    let mut line = serde_json::to_string(message).map_err(|e| DecodeError {
        reason: e.to_string(),
    })?;
    line.push('\n');
    Ok(line)
}

/// Decodes one line (without its newline) sent by a plant.
///
/// # Errors
/// A [`DecodeError`] for anything but one JSON object of a known plant message `type`.
pub fn decode_plant(line: &str) -> Result<PlantMessage, DecodeError> {
    serde_json::from_str(line).map_err(|e| DecodeError {
        reason: e.to_string(),
    })
}

/// Decodes one line (without its newline) sent by smesc; for plants written in Rust.
///
/// # Errors
/// A [`DecodeError`] for anything but one JSON object of a known controller message `type`.
pub fn decode_controller(line: &str) -> Result<ControllerMessage, DecodeError> {
    serde_json::from_str(line).map_err(|e| DecodeError {
        reason: e.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn measurement(line: &str) -> Result<Measurement, DecodeError> {
        match decode_plant(line)? {
            PlantMessage::Measurement(m) => Ok(m),
            other => panic!("not a measurement: {other:?}"),
        }
    }

    #[test]
    fn unknown_type_is_an_error_naming_it() {
        let e = decode_plant(r#"{"type":"measurment","seq":1,"y":2}"#).unwrap_err();
        assert!(e.reason.contains("measurment"), "{e}");
        // A controller message type is not a plant message type.
        assert!(decode_plant(r#"{"type":"sample","seq":1,"t":0,"inputs":[1]}"#).is_err());
        assert!(decode_plant(r#"{"seq":1,"y":2}"#).is_err());
        assert!(decode_plant(r#"[1,2]"#).is_err());
        assert!(decode_plant(r#"{"type":"measurement","seq":1,"y":2} x"#).is_err());
    }

    #[test]
    fn extra_fields_are_ignored() {
        let m =
            measurement(r#"{"type":"measurement","seq":7,"y":-2.5,"future":{"a":[1,2]}}"#).unwrap();
        assert_eq!(m, Measurement::ok(7, -2.5));
        let r = decode_plant(r#"{"type":"ready","note":"warm"}"#).unwrap();
        assert_eq!(r, PlantMessage::Ready {});
        let s = decode_plant(r#"{"type":"stopped"}"#).unwrap();
        assert_eq!(s, PlantMessage::Stopped {});
    }

    #[test]
    fn wrong_field_types_are_errors() {
        // seq must be a non-negative integer, y a number or one of the non-finite spellings.
        for line in [
            r#"{"type":"measurement","seq":-1,"y":0}"#,
            r#"{"type":"measurement","seq":1.5,"y":0}"#,
            r#"{"type":"measurement","seq":"1","y":0}"#,
            r#"{"type":"measurement","seq":1,"y":"nan"}"#,
            r#"{"type":"measurement","seq":1,"y":[0]}"#,
            r#"{"type":"measurement","seq":1}"#,
            r#"{"type":"measurement","seq":1,"y":0,"status":"fine"}"#,
        ] {
            assert!(measurement(line).is_err(), "{line} was accepted");
        }
    }

    #[test]
    fn non_finite_spellings() {
        let y = |text: &str| {
            measurement(&format!(r#"{{"type":"measurement","seq":1,"y":{text}}}"#))
                .unwrap()
                .y
        };
        assert!(y("null").is_nan());
        assert!(y("\"NaN\"").is_nan());
        assert_eq!(y("\"Infinity\""), f64::INFINITY);
        assert_eq!(y("\"-Infinity\""), f64::NEG_INFINITY);
        assert_eq!(y("3"), 3.0);
        assert_eq!(y("-3"), -3.0);
        // Python's json.dumps(float("nan")) writes a bare NaN token, which is not JSON.
        assert!(measurement(r#"{"type":"measurement","seq":1,"y":NaN}"#).is_err());
        // And they are written back the same way.
        for (y, text) in [
            (f64::NAN, "null"),
            (f64::INFINITY, "\"Infinity\""),
            (f64::NEG_INFINITY, "\"-Infinity\""),
        ] {
            let line = encode(&PlantMessage::Measurement(Measurement::ok(1, y))).unwrap();
            assert_eq!(
                line,
                format!("{{\"type\":\"measurement\",\"seq\":1,\"y\":{text}}}\n")
            );
        }
    }

    #[test]
    fn encoded_messages_are_one_line() {
        let stop = ControllerMessage::Stop(StopRequest {
            inputs: vec![0.5, -0.0],
            reason: "line one\nline two \u{2028}".into(),
            kind: None,
        });
        let line = encode(&stop).unwrap();
        assert_eq!(line.matches('\n').count(), 1);
        assert!(line.ends_with('\n'));
        assert_eq!(decode_controller(line.trim_end()).unwrap(), stop);
    }

    #[test]
    fn documented_example_lines_parse() {
        // The exchange printed in docs/protocol.md.
        let hello = decode_plant(
            r#"{"type":"hello","protocol":1,"name":"ch2.8 map","inputs":[{"name":"x1","value":-1.5,"min":-5,"max":5,"unit":"V"},{"name":"x2","value":-1.5}],"measurement":{"name":"y","description":"-(x1^2 + (x2 - x1^2)^2)"}}"#,
        )
        .unwrap();
        let PlantMessage::Hello(h) = hello else {
            panic!("not a hello")
        };
        assert_eq!(h.inputs.len(), 2);
        assert_eq!(h.inputs[0].min, Some(-5.0));
        assert_eq!(h.inputs[1].unit, None);
        let m = measurement(
            r#"{"type":"measurement","seq":1,"y":-14.0625,"timestamp":1718000000.25,"status":"degraded","message":"sensor warming up"}"#,
        )
        .unwrap();
        assert_eq!(m.status, Status::Degraded);
        assert_eq!(m.timestamp, Some(1718000000.25));
        assert_eq!(
            decode_controller(r#"{"type":"hello","versions":[1],"controller":"smesc 0.1.0"}"#)
                .unwrap(),
            ControllerMessage::Hello(ControllerHello {
                versions: vec![1],
                controller: Some("smesc 0.1.0".into())
            })
        );
    }

    proptest! {
        // ryu prints the shortest decimal that reads back as the same double, and the
        // float_roundtrip parser reads it back correctly rounded: every finite f64 survives.
        #[test]
        fn every_finite_f64_round_trips_bit_for_bit(bits in any::<u64>()) {
            let y = f64::from_bits(bits);
            prop_assume!(y.is_finite());
            let line = encode(&PlantMessage::Measurement(Measurement::ok(3, y))).unwrap();
            let back = measurement(line.trim_end()).unwrap();
            prop_assert_eq!(back.y.to_bits(), y.to_bits(), "{}", line);
            let sample = ControllerMessage::Sample(SampleRequest { seq: 3, t: y, inputs: vec![y, -y], step: None, run_t: None, ramp: false });
            let line = encode(&sample).unwrap();
            let ControllerMessage::Sample(s) = decode_controller(line.trim_end()).unwrap() else {
                panic!("not a sample")
            };
            prop_assert_eq!(s.inputs[0].to_bits(), y.to_bits());
            prop_assert_eq!(s.inputs[1].to_bits(), (-y).to_bits());
            prop_assert_eq!(s.t.to_bits(), y.to_bits());
        }
    }

    #[test]
    fn hard_cases_round_trip() {
        // Subnormals, the extremes, and decimals whose nearest doubles need 17 digits.
        for y in [
            f64::MIN_POSITIVE,
            5e-324,
            f64::MAX,
            f64::MIN,
            -0.0,
            0.1 + 0.2,
            1.0 / 3.0,
            // The largest subnormal, 2.2250738585072011e-308 written out (a parser trap).
            f64::from_bits(0x000f_ffff_ffff_ffff),
            9007199254740993.0,
            // serde_json's default (not `float_roundtrip`) parser reads this one back 1 ulp off.
            f64::from_bits(4093446115322311805),
        ] {
            let line = encode(&PlantMessage::Measurement(Measurement::ok(0, y))).unwrap();
            assert_eq!(
                measurement(line.trim_end()).unwrap().y.to_bits(),
                y.to_bits(),
                "{line}"
            );
        }
    }
}
