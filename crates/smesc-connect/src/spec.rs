//! The scenario's `[loop.plant]` table: which device, its inputs' setpoint and readback
//! addresses with their encodings, and the measurement. Read once into typed values; every
//! error names the dotted key (`loop.plant.inputs[1].tolerance`) and the allowed range.

use serde::Deserialize;
use smesc_sim::spec::typed;
use smesc_sim::KeyError;

/// The error of a `[loop.plant]` key.
pub type SpecError = KeyError;

/// The protocol of the device.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    /// Modbus TCP: holding registers and coils to write, holding or input registers to read.
    Modbus,
    /// OPC UA over `opc.tcp`: node ids.
    Opcua,
    /// EPICS: PV names, over Channel Access or PV Access.
    Epics,
}

impl Kind {
    /// The kind's word in the scenario.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Kind::Modbus => "modbus",
            Kind::Opcua => "opcua",
            Kind::Epics => "epics",
        }
    }
}

/// How a value is stored at an address. For Modbus: the register layout (one 16-bit register
/// for `u16`/`i16`, two for the 32-bit types, four for `f64`; `bool` for a coil or discrete
/// input). For OPC UA and EPICS: the value's type on the server (the device converts).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Encoding {
    /// A coil or discrete input (0 or 1).
    Bool,
    /// An unsigned 16-bit register.
    U16,
    /// A signed 16-bit register.
    I16,
    /// An unsigned 32-bit value over two registers.
    U32,
    /// A signed 32-bit value over two registers.
    I32,
    /// An IEEE 754 single over two registers.
    F32,
    /// An IEEE 754 double over four registers.
    F64,
}

impl Encoding {
    /// The encoding's word in the scenario.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Encoding::Bool => "bool",
            Encoding::U16 => "u16",
            Encoding::I16 => "i16",
            Encoding::U32 => "u32",
            Encoding::I32 => "i32",
            Encoding::F32 => "f32",
            Encoding::F64 => "f64",
        }
    }

    /// Whether the type holds integers only (a value written is rounded to the nearest).
    #[must_use]
    pub fn is_integer(self) -> bool {
        !matches!(self, Encoding::F32 | Encoding::F64)
    }
}

/// The order of the 16-bit words of a value over several Modbus registers (the bytes within a
/// register are always big-endian, as Modbus says).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WordOrder {
    /// The most significant word first (at the lowest address). The default.
    #[default]
    Big,
    /// The least significant word first.
    Little,
}

/// One address and how its value maps to engineering units: `engineering = raw * scale +
/// offset`.
#[derive(Clone, Debug, PartialEq)]
pub struct Channel {
    /// The address, in the protocol's syntax (`hr:40`, `ns=2;s=X1`, `SIM:X1`).
    pub address: String,
    /// How the value is stored; `None`: the protocol's default (a Modbus `u16`; an OPC UA
    /// node's or EPICS PV's own type).
    pub encoding: Option<Encoding>,
    /// The word order of a value over several Modbus registers.
    pub word_order: WordOrder,
    /// Engineering units per device unit.
    pub scale: f64,
    /// Engineering units at device value 0.
    pub offset: f64,
}

impl Channel {
    /// The engineering value of the device value `raw`.
    #[must_use]
    pub fn to_engineering(&self, raw: f64) -> f64 {
        if self.scale == 1.0 && self.offset == 0.0 {
            raw
        } else {
            raw * self.scale + self.offset
        }
    }

    /// The device value of the engineering value `eng`, rounded to the nearest integer for an
    /// integer encoding.
    #[must_use]
    pub fn to_device(&self, eng: f64) -> f64 {
        let raw = if self.scale == 1.0 && self.offset == 0.0 {
            eng
        } else {
            (eng - self.offset) / self.scale
        };
        match self.encoding {
            Some(e) if e.is_integer() => raw.round(),
            _ => raw,
        }
    }
}

/// One input of the plant.
#[derive(Clone, Debug, PartialEq)]
pub struct InputSpec {
    /// The input's name (default `x1`, `x2`, ...).
    pub name: String,
    /// Where the setpoint is written.
    pub setpoint: Channel,
    /// Where the value actually reached is read back, if the device has it.
    pub readback: Option<Channel>,
    /// How far the readback may be from the setpoint (engineering units) for the setpoint to
    /// count as applied.
    pub tolerance: f64,
    /// How long the readback may take to agree (s).
    pub settle_time_s: f64,
    /// The input's lower bound from the scenario (engineering units), used where the device
    /// has none.
    pub lower: Option<f64>,
    /// The input's upper bound from the scenario.
    pub upper: Option<f64>,
}

/// One reading of the measurement.
#[derive(Clone, Debug, PartialEq)]
pub struct ReadingSpec {
    /// Its name in the expression (default `r1`, `r2`, ...).
    pub name: String,
    /// The address and encoding.
    pub channel: Channel,
}

/// The measurement: one reading, or several combined by an expression.
#[derive(Clone, Debug, PartialEq)]
pub struct OutputSpec {
    /// The readings, in order.
    pub readings: Vec<ReadingSpec>,
    /// The expression over the readings' names; `None` for one reading, which is then `y`.
    pub expr: Option<String>,
    /// How long to wait after the setpoints are applied before reading (s).
    pub settle_s: f64,
    /// How many readings are averaged.
    pub average: u32,
    /// The time between two of the averaged readings (s).
    pub average_interval_s: f64,
}

/// The checked `[loop.plant]` table.
#[derive(Clone, Debug, PartialEq)]
pub struct ConnectorSpec {
    /// The protocol.
    pub kind: Kind,
    /// Modbus: the server's host (default `127.0.0.1`).
    pub host: String,
    /// Modbus: the server's TCP port (default 502).
    pub port: u16,
    /// Modbus: the unit (slave) id (default 1).
    pub unit: u8,
    /// OPC UA: the endpoint URL (`opc.tcp://127.0.0.1:4840/`).
    pub endpoint: Option<String>,
    /// EPICS: `ca` (Channel Access, the default) or `pva` (PV Access).
    pub protocol: String,
    /// EPICS: the Python interpreter that runs the gateway (default `python3`).
    pub python: String,
    /// How long one request may take (s). Default 1.
    pub timeout_s: f64,
    /// How long to wait between two readback checks (s). Default 0.002.
    pub poll_s: f64,
    /// The first wait before reconnecting after the connection was lost (s), doubled on
    /// every failed attempt up to [`ConnectorSpec::reconnect_max_s`]. Default 0.1.
    pub reconnect_backoff_s: f64,
    /// The longest wait between two reconnection attempts (s). Default 2.
    pub reconnect_max_s: f64,
    /// The inputs, in the controller's order.
    pub inputs: Vec<InputSpec>,
    /// The measurement.
    pub output: OutputSpec,
}

/// A channel's keys as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ReadingKeys {
    name: Option<String>,
    address: String,
    #[serde(rename = "type")]
    encoding: Option<Encoding>,
    word_order: Option<WordOrder>,
    scale: Option<f64>,
    offset: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct InputKeys {
    name: Option<String>,
    setpoint: String,
    readback: Option<String>,
    #[serde(rename = "type")]
    encoding: Option<Encoding>,
    readback_type: Option<Encoding>,
    word_order: Option<WordOrder>,
    scale: Option<f64>,
    offset: Option<f64>,
    tolerance: Option<f64>,
    settle_time: Option<f64>,
    lower: Option<f64>,
    upper: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct OutputKeys {
    address: Option<String>,
    #[serde(rename = "type")]
    encoding: Option<Encoding>,
    word_order: Option<WordOrder>,
    scale: Option<f64>,
    offset: Option<f64>,
    readings: Option<Vec<ReadingKeys>>,
    expr: Option<String>,
    settle: Option<f64>,
    average: Option<i64>,
    average_interval: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlantKeys {
    kind: Kind,
    host: Option<String>,
    port: Option<i64>,
    unit: Option<i64>,
    endpoint: Option<String>,
    protocol: Option<String>,
    python: Option<String>,
    timeout: Option<f64>,
    poll: Option<f64>,
    reconnect_backoff: Option<f64>,
    reconnect_max: Option<f64>,
    inputs: Vec<InputKeys>,
    output: OutputKeys,
}

/// The longest time any of the table's keys may say (s): a day.
const MAX_TIME_S: f64 = 86_400.0;
/// The most readings averaged per sample.
const MAX_AVERAGE: i64 = 10_000;
/// The most readings in one measurement.
const MAX_READINGS: usize = 64;
/// The most inputs a connector drives.
pub const MAX_INPUTS: usize = 1024;

fn time(key: String, v: Option<f64>, default: f64, zero_ok: bool) -> Result<f64, SpecError> {
    match v {
        None => Ok(default),
        Some(v) if v.is_finite() && (v > 0.0 || (zero_ok && v == 0.0)) && v <= MAX_TIME_S => Ok(v),
        Some(v) => Err(KeyError::new(
            key,
            format!(
                "must be a time in {}0, {MAX_TIME_S}] s, got {v}",
                if zero_ok { "[" } else { "(" }
            ),
        )),
    }
}

fn scale(key: String, v: Option<f64>) -> Result<f64, SpecError> {
    match v {
        None => Ok(1.0),
        Some(v) if v.is_finite() && v != 0.0 => Ok(v),
        Some(v) => Err(KeyError::new(
            key,
            format!("must be a finite number other than 0, got {v}"),
        )),
    }
}

fn finite(key: String, v: Option<f64>) -> Result<Option<f64>, SpecError> {
    match v {
        Some(v) if !v.is_finite() => Err(KeyError::new(
            key,
            format!("must be a finite number, got {v}"),
        )),
        v => Ok(v),
    }
}

fn address(key: String, a: String) -> Result<String, SpecError> {
    let a = a.trim().to_string();
    if a.is_empty() || a.len() > 512 {
        return Err(KeyError::new(
            key,
            format!(
                "must be an address of 1 to 512 characters, got {} characters",
                a.len()
            ),
        ));
    }
    Ok(a)
}

/// The key of an error the reader found, with its list indices zero-based as every other
/// `[loop.plant]` message says them (`inputs[0]` is the first input); the reader counts from 1.
fn zero_based(mut e: SpecError) -> SpecError {
    let mut key = String::with_capacity(e.key.len());
    let mut rest = e.key.as_str();
    while let Some(open) = rest.find('[') {
        key.push_str(&rest[..=open]);
        rest = &rest[open + 1..];
        let close = rest.find(']').unwrap_or(rest.len());
        match rest[..close].parse::<usize>() {
            Ok(n) if n > 0 => key.push_str(&(n - 1).to_string()),
            _ => key.push_str(&rest[..close]),
        }
        rest = &rest[close..];
    }
    key.push_str(rest);
    e.key = key;
    e
}

impl ConnectorSpec {
    /// Reads the `[loop.plant]` table of a loop of `n` inputs (the scenario's `plant.x0`).
    ///
    /// # Errors
    /// A [`SpecError`] naming the key (`loop.plant.inputs[0].setpoint`): unknown, missing, of
    /// the wrong type, out of range, or `inputs` not of `n` entries.
    pub fn from_table(table: &toml::Table, n: usize) -> Result<Self, SpecError> {
        let keys: PlantKeys = typed(table.clone(), "loop.plant").map_err(zero_based)?;
        let p = "loop.plant";
        let port = match keys.port {
            None => 502,
            Some(v) => u16::try_from(v).ok().filter(|&v| v > 0).ok_or_else(|| {
                KeyError::new(
                    format!("{p}.port"),
                    format!("must be a TCP port in 1..=65535, got {v}"),
                )
            })?,
        };
        let unit = match keys.unit {
            None => 1,
            Some(v) => u8::try_from(v).map_err(|_| {
                KeyError::new(
                    format!("{p}.unit"),
                    format!("must be a Modbus unit id in 0..=255, got {v}"),
                )
            })?,
        };
        if keys.kind == Kind::Opcua && keys.endpoint.is_none() {
            return Err(KeyError::new(
                format!("{p}.endpoint"),
                "is needed for kind = \"opcua\": the server's URL, e.g. \"opc.tcp://127.0.0.1:4840/\"",
            ));
        }
        let protocol = keys.protocol.unwrap_or_else(|| "ca".into());
        if !matches!(protocol.as_str(), "ca" | "pva") {
            return Err(KeyError::new(
                format!("{p}.protocol"),
                format!("must be \"ca\" (Channel Access) or \"pva\" (PV Access), got {protocol:?}"),
            ));
        }
        if keys.inputs.len() != n {
            return Err(KeyError::new(
                format!("{p}.inputs"),
                format!(
                    "must list one entry per input of the scenario ({n}, as plant.x0 has), got {}",
                    keys.inputs.len()
                ),
            ));
        }
        let mut inputs = Vec::with_capacity(n.min(MAX_INPUTS));
        for (i, k) in keys.inputs.into_iter().enumerate() {
            let q = format!("{p}.inputs[{i}]");
            let word_order = k.word_order.unwrap_or_default();
            let scale_ = scale(format!("{q}.scale"), k.scale)?;
            let offset = finite(format!("{q}.offset"), k.offset)?.unwrap_or(0.0);
            let setpoint = Channel {
                address: address(format!("{q}.setpoint"), k.setpoint)?,
                encoding: k.encoding,
                word_order,
                scale: scale_,
                offset,
            };
            let readback = k
                .readback
                .map(|a| -> Result<Channel, SpecError> {
                    Ok(Channel {
                        address: address(format!("{q}.readback"), a)?,
                        encoding: k.readback_type.or(k.encoding),
                        word_order,
                        scale: scale_,
                        offset,
                    })
                })
                .transpose()?;
            // One count of an integer register, or a relative 1e-9 of a float.
            let default_tolerance = match setpoint.encoding {
                Some(e) if e.is_integer() => 0.5 * scale_.abs(),
                _ => 1e-9,
            };
            let tolerance = match k.tolerance {
                None => default_tolerance,
                Some(t) if t.is_finite() && t >= 0.0 => t,
                Some(t) => {
                    return Err(KeyError::new(
                        format!("{q}.tolerance"),
                        format!("must be a finite number >= 0 (engineering units), got {t}"),
                    ))
                }
            };
            let lower = finite(format!("{q}.lower"), k.lower)?;
            let upper = finite(format!("{q}.upper"), k.upper)?;
            if let (Some(l), Some(u)) = (lower, upper) {
                if l > u {
                    return Err(KeyError::new(
                        format!("{q}.lower"),
                        format!("must be at most upper = {u}, got {l}"),
                    ));
                }
            }
            inputs.push(InputSpec {
                name: k.name.unwrap_or_else(|| format!("x{}", i + 1)),
                setpoint,
                readback,
                tolerance,
                settle_time_s: time(format!("{q}.settle_time"), k.settle_time, 1.0, true)?,
                lower,
                upper,
            });
        }
        let output = read_output(keys.output)?;
        Ok(Self {
            kind: keys.kind,
            host: keys.host.unwrap_or_else(|| "127.0.0.1".into()),
            port,
            unit,
            endpoint: keys.endpoint,
            protocol,
            python: keys.python.unwrap_or_else(|| "python3".into()),
            timeout_s: time(format!("{p}.timeout"), keys.timeout, 1.0, false)?,
            poll_s: time(format!("{p}.poll"), keys.poll, 0.002, true)?,
            reconnect_backoff_s: time(
                format!("{p}.reconnect_backoff"),
                keys.reconnect_backoff,
                0.1,
                false,
            )?,
            reconnect_max_s: time(format!("{p}.reconnect_max"), keys.reconnect_max, 2.0, false)?,
            inputs,
            output,
        })
    }
}

fn read_output(k: OutputKeys) -> Result<OutputSpec, SpecError> {
    let q = "loop.plant.output";
    let readings = match (k.address, k.readings) {
        (Some(a), None) => vec![ReadingSpec {
            name: "r1".into(),
            channel: Channel {
                address: address(format!("{q}.address"), a)?,
                encoding: k.encoding,
                word_order: k.word_order.unwrap_or_default(),
                scale: scale(format!("{q}.scale"), k.scale)?,
                offset: finite(format!("{q}.offset"), k.offset)?.unwrap_or(0.0),
            },
        }],
        (None, Some(list)) => {
            if list.is_empty() || list.len() > MAX_READINGS {
                return Err(KeyError::new(
                    format!("{q}.readings"),
                    format!("must list 1 to {MAX_READINGS} readings, got {}", list.len()),
                ));
            }
            let mut out = Vec::with_capacity(list.len());
            for (i, r) in list.into_iter().enumerate() {
                let rq = format!("{q}.readings[{i}]");
                let name = r.name.unwrap_or_else(|| format!("r{}", i + 1));
                let ident = name.chars().enumerate().all(|(j, c)| {
                    c == '_' || c.is_ascii_alphabetic() || (j > 0 && c.is_ascii_digit())
                });
                if !ident || name.is_empty() {
                    return Err(KeyError::new(
                        format!("{rq}.name"),
                        format!(
                            "must be a name of letters, digits and _ (not starting with a \
                             digit), got {name:?}"
                        ),
                    ));
                }
                if out.iter().any(|o: &ReadingSpec| o.name == name) {
                    return Err(KeyError::new(
                        format!("{rq}.name"),
                        format!("{name:?} names two readings"),
                    ));
                }
                out.push(ReadingSpec {
                    name,
                    channel: Channel {
                        address: address(format!("{rq}.address"), r.address)?,
                        encoding: r.encoding,
                        word_order: r.word_order.unwrap_or_default(),
                        scale: scale(format!("{rq}.scale"), r.scale)?,
                        offset: finite(format!("{rq}.offset"), r.offset)?.unwrap_or(0.0),
                    },
                });
            }
            out
        }
        (Some(_), Some(_)) => return Err(KeyError::new(
            format!("{q}.address"),
            "give either `address` (one reading) or `readings` (several, with `expr`), not both",
        )),
        (None, None) => {
            return Err(KeyError::new(
                format!("{q}.address"),
                "is needed: the measurement's address (or `readings` and `expr`)",
            ))
        }
    };
    if readings.len() > 1 && k.expr.is_none() {
        return Err(KeyError::new(
            format!("{q}.expr"),
            "is needed to combine several readings into y, e.g. \"v * i\"",
        ));
    }
    let average = match k.average {
        None => 1,
        Some(v) if (1..=MAX_AVERAGE).contains(&v) => v as u32,
        Some(v) => {
            return Err(KeyError::new(
                format!("{q}.average"),
                format!("must be an integer in 1..={MAX_AVERAGE}, got {v}"),
            ))
        }
    };
    Ok(OutputSpec {
        readings,
        expr: k.expr,
        settle_s: time(format!("{q}.settle"), k.settle, 0.0, true)?,
        average,
        average_interval_s: time(
            format!("{q}.average_interval"),
            k.average_interval,
            0.0,
            true,
        )?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(src: &str) -> toml::Table {
        let t: toml::Table = toml::from_str(src).unwrap();
        t["loop"]["plant"].as_table().unwrap().clone()
    }

    const MODBUS: &str = r#"
[loop.plant]
kind = "modbus"
port = 5020
[[loop.plant.inputs]]
setpoint = "hr:0"
readback = "ir:0"
type = "f64"
[[loop.plant.inputs]]
name = "valve"
setpoint = "hr:4"
type = "i16"
scale = 0.01
[loop.plant.output]
readings = [{ name = "v", address = "ir:8", type = "f32" }, { name = "i", address = "ir:10", type = "f32" }]
expr = "v * i"
average = 4
"#;

    #[test]
    fn a_modbus_table_reads_into_its_defaults_and_encodings() {
        let s = ConnectorSpec::from_table(&table(MODBUS), 2).unwrap();
        assert_eq!(s.kind, Kind::Modbus);
        assert_eq!((s.host.as_str(), s.port, s.unit), ("127.0.0.1", 5020, 1));
        assert_eq!(s.inputs[0].name, "x1");
        assert_eq!(s.inputs[0].readback.as_ref().unwrap().address, "ir:0");
        assert_eq!(s.inputs[0].tolerance, 1e-9);
        assert_eq!(s.inputs[1].name, "valve");
        // One count of a register of 0.01 units.
        assert_eq!(s.inputs[1].tolerance, 0.005);
        assert_eq!(s.inputs[1].setpoint.to_device(0.123), 12.0);
        assert_eq!(s.inputs[1].setpoint.to_engineering(12.0), 0.12);
        assert_eq!(s.output.readings.len(), 2);
        assert_eq!(s.output.average, 4);
        assert_eq!(s.inputs[0].settle_time_s, 1.0);
    }

    #[test]
    fn errors_name_the_key_and_the_range() {
        let e = ConnectorSpec::from_table(&table(MODBUS), 3).unwrap_err();
        assert_eq!(e.key, "loop.plant.inputs");
        assert!(e.message.contains("(3, as plant.x0 has), got 2"), "{e:?}");
        let bad = MODBUS.replace("port = 5020", "port = 70000");
        let e = ConnectorSpec::from_table(&table(&bad), 2).unwrap_err();
        assert_eq!(e.key, "loop.plant.port");
        let bad = MODBUS.replace("average = 4", "average = 0");
        let e = ConnectorSpec::from_table(&table(&bad), 2).unwrap_err();
        assert_eq!(e.key, "loop.plant.output.average");
        let bad = MODBUS.replace("type = \"i16\"", "type = \"i17\"");
        let e = ConnectorSpec::from_table(&table(&bad), 2).unwrap_err();
        assert_eq!(e.key, "loop.plant.inputs[1].type");
        let bad = MODBUS.replace("expr = \"v * i\"", "");
        let e = ConnectorSpec::from_table(&table(&bad), 2).unwrap_err();
        assert_eq!(e.key, "loop.plant.output.expr");
        let bad = MODBUS.replace("scale = 0.01", "scale = 0.0");
        let e = ConnectorSpec::from_table(&table(&bad), 2).unwrap_err();
        assert_eq!(e.key, "loop.plant.inputs[1].scale");
        let bad = MODBUS.replace("kind = \"modbus\"", "kind = \"opcua\"");
        let e = ConnectorSpec::from_table(&table(&bad), 2).unwrap_err();
        assert_eq!(e.key, "loop.plant.endpoint");
        let bad = MODBUS.replace("port = 5020", "port = 5020\nspeed = 3");
        let e = ConnectorSpec::from_table(&table(&bad), 2).unwrap_err();
        assert_eq!(e.key, "loop.plant.speed");
    }
}
