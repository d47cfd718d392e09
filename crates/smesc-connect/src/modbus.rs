//! Modbus TCP devices, over `tokio-modbus` on a current-thread runtime the device owns: every
//! request is one `block_on` bounded by its deadline.
//!
//! Addresses are `hr:N` (holding register), `ir:N` (input register), `coil:N` and `di:N`
//! (discrete input), N the zero-based address of the request (the 4xxxx notation is not used).
//! A value over several registers starts at N; the bytes of a register are big-endian, the words
//! in the channel's `word_order`. Reads of adjacent addresses of one table go in one request.

use std::net::{SocketAddr, ToSocketAddrs};
use std::time::{Duration, Instant};

use smesc_loop::LoopError;
use tokio::runtime::Runtime;
use tokio_modbus::client::{tcp, Client, Context, Reader, Writer};
use tokio_modbus::{ExceptionCode, Slave};

use crate::device::{ChannelId, Device, DeviceFault, DeviceFaultKind};
use crate::spec::{Channel, ConnectorSpec, Encoding, WordOrder};

/// The most registers one read request may ask for (the protocol's limit).
const MAX_REGISTERS: u16 = 125;
/// The most coils or discrete inputs one read request may ask for.
const MAX_BITS: u16 = 2000;

/// The four tables of a Modbus server.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Table {
    Coil,
    Di,
    Hr,
    Ir,
}

impl Table {
    fn is_bits(self) -> bool {
        matches!(self, Table::Coil | Table::Di)
    }
    fn writable(self) -> bool {
        matches!(self, Table::Coil | Table::Hr)
    }
}

/// A resolved address.
#[derive(Clone, Debug)]
struct Resolved {
    table: Table,
    start: u16,
    /// Registers (or bits) it spans.
    count: u16,
    encoding: Encoding,
    word_order: WordOrder,
    /// As written in the scenario (`hr:0`).
    address: String,
}

/// The name of a Modbus exception code, as the protocol's specification gives it.
fn exception_name(code: u8) -> &'static str {
    match code {
        1 => "illegal function",
        2 => "illegal data address",
        3 => "illegal data value",
        4 => "server device failure",
        5 => "acknowledge",
        6 => "server device busy",
        8 => "memory parity error",
        10 => "gateway path unavailable",
        11 => "gateway target device failed to respond",
        _ => "unknown exception",
    }
}

fn exception_fault(e: ExceptionCode, doing: &str) -> DeviceFault {
    let code = u8::from(e);
    DeviceFault::new(
        DeviceFaultKind::Refused,
        format!("Modbus exception {code} ({}) {doing}", exception_name(code)),
    )
}

/// The registers of `value` (already in device units) encoded as `encoding`.
///
/// # Errors
/// A message for a value the type cannot hold (out of range, not an integer, not finite).
fn encode(value: f64, encoding: Encoding, order: WordOrder) -> Result<Vec<u16>, String> {
    let int_range = |lo: f64, hi: f64| -> Result<i64, String> {
        if !value.is_finite() || value.fract() != 0.0 {
            return Err(format!(
                "{value} is not an integer, as type \"{}\" needs",
                encoding.name()
            ));
        }
        if value < lo || value > hi {
            return Err(format!(
                "{value} is out of the range of type \"{}\" ({lo}..={hi})",
                encoding.name()
            ));
        }
        // In range and integral: exact.
        #[allow(clippy::cast_possible_truncation)]
        Ok(value as i64)
    };
    let mut words: Vec<u16> = match encoding {
        #[allow(clippy::cast_sign_loss, clippy::cast_possible_truncation)]
        Encoding::U16 => vec![int_range(0.0, 65_535.0)? as u16],
        #[allow(clippy::cast_possible_truncation)]
        Encoding::I16 => vec![int_range(-32_768.0, 32_767.0)? as i16 as u16],
        #[allow(clippy::cast_sign_loss, clippy::cast_possible_truncation)]
        Encoding::U32 => split(u64::from(int_range(0.0, 4_294_967_295.0)? as u32), 2),
        #[allow(clippy::cast_possible_truncation)]
        Encoding::I32 => split(
            u64::from(int_range(-2_147_483_648.0, 2_147_483_647.0)? as i32 as u32),
            2,
        ),
        Encoding::F32 => {
            if !value.is_finite() || value.abs() > f64::from(f32::MAX) {
                return Err(format!(
                    "{value} is out of the range of type \"f32\" (finite, |v| <= {})",
                    f32::MAX
                ));
            }
            #[allow(clippy::cast_possible_truncation)]
            split(u64::from((value as f32).to_bits()), 2)
        }
        Encoding::F64 => {
            if !value.is_finite() {
                return Err(format!(
                    "{value} cannot be written as type \"f64\" (finite values only)"
                ));
            }
            split(value.to_bits(), 4)
        }
        Encoding::Bool => {
            return Err("type \"bool\" is a coil's, not a register's".into());
        }
    };
    if order == WordOrder::Little {
        words.reverse();
    }
    Ok(words)
}

/// `bits` as `n` 16-bit words, the most significant first.
fn split(bits: u64, n: usize) -> Vec<u16> {
    (0..n)
        .rev()
        .map(|i| ((bits >> (16 * i)) & 0xFFFF) as u16)
        .collect()
}

/// The value of the registers `words` (in the channel's word order) read as `encoding`.
fn decode(words: &[u16], encoding: Encoding, order: WordOrder) -> f64 {
    let mut bits: u64 = 0;
    let mut push = |w: u16| bits = (bits << 16) | u64::from(w);
    match order {
        WordOrder::Big => words.iter().copied().for_each(&mut push),
        WordOrder::Little => words.iter().rev().copied().for_each(&mut push),
    }
    #[allow(clippy::cast_possible_truncation)]
    match encoding {
        Encoding::U16 => f64::from(bits as u16),
        Encoding::I16 => f64::from(bits as u16 as i16),
        Encoding::U32 => f64::from(bits as u32),
        Encoding::I32 => f64::from(bits as u32 as i32),
        Encoding::F32 => f64::from(f32::from_bits(bits as u32)),
        Encoding::F64 => f64::from_bits(bits),
        Encoding::Bool => f64::from(u8::from(bits != 0)),
    }
}

fn registers_of(encoding: Encoding) -> u16 {
    match encoding {
        Encoding::Bool | Encoding::U16 | Encoding::I16 => 1,
        Encoding::U32 | Encoding::I32 | Encoding::F32 => 2,
        Encoding::F64 => 4,
    }
}

/// Parses `hr:N`, `ir:N`, `coil:N`, `di:N` into its table and address.
fn parse_address(a: &str) -> Result<(Table, u16), String> {
    let allowed = "an address hr:N (holding register), ir:N (input register), coil:N or di:N \
                   (discrete input), N in 0..=65535 and zero-based (the 4xxxx notation is not \
                   used)";
    let Some((t, n)) = a.split_once(':') else {
        return Err(format!("must be {allowed}, got {a:?}"));
    };
    let table = match t.trim().to_ascii_lowercase().as_str() {
        "hr" => Table::Hr,
        "ir" => Table::Ir,
        "coil" => Table::Coil,
        "di" => Table::Di,
        _ => return Err(format!("must be {allowed}, got {a:?}")),
    };
    let n: u16 = n
        .trim()
        .parse()
        .map_err(|_| format!("must be {allowed}, got {a:?}"))?;
    Ok((table, n))
}

/// A Modbus TCP device.
pub(crate) struct ModbusDevice {
    rt: Runtime,
    host: String,
    addr: SocketAddr,
    unit: u8,
    /// The open connection; `None` after a timeout (a late answer must not be taken for the
    /// next request's) or a lost connection, until the next request opens it again.
    ctx: Option<Context>,
    channels: Vec<Resolved>,
    timeout: Duration,
}

impl std::fmt::Debug for ModbusDevice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ModbusDevice")
            .field("addr", &self.addr)
            .field("unit", &self.unit)
            .finish_non_exhaustive()
    }
}

/// Whether an I/O error means the connection is gone.
fn io_fault(e: &std::io::Error, doing: &str, who: &str) -> DeviceFault {
    DeviceFault::new(
        DeviceFaultKind::Disconnected,
        format!("the connection to {who} is lost {doing}: {e}"),
    )
}

impl ModbusDevice {
    /// Opens a connection to the server of `spec` (`host`, `port`, `unit`) within `timeout`.
    pub(crate) fn connect(spec: &ConnectorSpec, timeout: Duration) -> Result<Self, LoopError> {
        let endpoint = format!("modbus://{}:{}/{}", spec.host, spec.port, spec.unit);
        let fail = |message: String| LoopError::Device {
            endpoint: endpoint.clone(),
            message,
            refusal: false,
        };
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_io()
            .enable_time()
            .build()
            .map_err(|e| fail(format!("cannot start the Modbus client's runtime: {e}")))?;
        let addr = (spec.host.as_str(), spec.port)
            .to_socket_addrs()
            .map_err(|e| {
                fail(format!(
                    "loop.plant.host: cannot resolve {:?}: {e}",
                    spec.host
                ))
            })?
            .next()
            .ok_or_else(|| fail(format!("loop.plant.host: {:?} has no address", spec.host)))?;
        let mut device = Self {
            rt,
            host: spec.host.clone(),
            addr,
            unit: spec.unit,
            ctx: None,
            channels: Vec::new(),
            timeout: Duration::from_secs_f64(spec.timeout_s),
        };
        device
            .open(Instant::now() + timeout)
            .map_err(|e| fail(e.message))?;
        Ok(device)
    }

    fn who(&self) -> String {
        format!("modbus://{}:{}/{}", self.host, self.addr.port(), self.unit)
    }

    /// Opens the connection by `deadline`.
    fn open(&mut self, deadline: Instant) -> Result<(), DeviceFault> {
        self.ctx = None;
        let (addr, unit) = (self.addr, self.unit);
        let r = self.rt.block_on(async move {
            tokio::time::timeout_at(tokio::time::Instant::from_std(deadline), async move {
                let stream = tokio::net::TcpStream::connect(addr).await?;
                // One small request, one small answer: no waiting to fill a segment.
                stream.set_nodelay(true)?;
                Ok::<_, std::io::Error>(tcp::attach_slave(stream, Slave(unit)))
            })
            .await
        });
        match r {
            Ok(Ok(ctx)) => {
                self.ctx = Some(ctx);
                Ok(())
            }
            Ok(Err(e)) => Err(DeviceFault::new(
                DeviceFaultKind::Disconnected,
                format!("cannot reach the Modbus server {}: {e}", self.who()),
            )),
            Err(_) => Err(DeviceFault::new(
                DeviceFaultKind::Timeout,
                format!(
                    "the Modbus server {} did not accept the connection in time",
                    self.who()
                ),
            )),
        }
    }

    /// Runs one request `f` on the connection (opened first if there is none) by `deadline`.
    fn call<T, F>(&mut self, deadline: Instant, doing: &str, f: F) -> Result<T, DeviceFault>
    where
        F: for<'a> FnOnce(
            &'a mut Context,
        ) -> std::pin::Pin<
            Box<dyn std::future::Future<Output = tokio_modbus::Result<T>> + 'a>,
        >,
    {
        if self.ctx.is_none() {
            self.open(deadline)?;
        }
        let who = self.who();
        let Some(ctx) = self.ctx.as_mut() else {
            return Err(DeviceFault::new(
                DeviceFaultKind::Disconnected,
                format!("no connection to {who}"),
            ));
        };
        let r = self.rt.block_on(async {
            tokio::time::timeout_at(tokio::time::Instant::from_std(deadline), f(ctx)).await
        });
        match r {
            Ok(Ok(Ok(v))) => Ok(v),
            Ok(Ok(Err(code))) => Err(exception_fault(code, doing)),
            Ok(Err(tokio_modbus::Error::Transport(e))) => {
                self.ctx = None;
                Err(io_fault(&e, doing, &who))
            }
            Ok(Err(tokio_modbus::Error::Protocol(e))) => {
                // An answer that does not match the request: the stream cannot be trusted.
                self.ctx = None;
                Err(DeviceFault::new(
                    DeviceFaultKind::Disconnected,
                    format!("a Modbus answer from {who} {doing} does not match it: {e}"),
                ))
            }
            Err(_) => {
                // Its answer may still come: the next request goes over a new connection.
                self.ctx = None;
                Err(DeviceFault::new(
                    DeviceFaultKind::Timeout,
                    format!("no Modbus answer from {who} {doing} in time"),
                ))
            }
        }
    }

    /// Reads `count` registers or bits of `table` from `start`, as 16-bit words (bits 0/1).
    fn read_run(
        &mut self,
        table: Table,
        start: u16,
        count: u16,
        deadline: Instant,
        doing: &str,
    ) -> Result<Vec<u16>, DeviceFault> {
        let bits = |v: Vec<bool>| v.into_iter().map(u16::from).collect::<Vec<u16>>();
        let words: Vec<u16> = match table {
            Table::Hr => self.call(deadline, doing, move |c| {
                Box::pin(c.read_holding_registers(start, count))
            })?,
            Table::Ir => self.call(deadline, doing, move |c| {
                Box::pin(c.read_input_registers(start, count))
            })?,
            Table::Coil => bits(self.call(deadline, doing, move |c| {
                Box::pin(c.read_coils(start, count))
            })?),
            Table::Di => bits(self.call(deadline, doing, move |c| {
                Box::pin(c.read_discrete_inputs(start, count))
            })?),
        };
        if words.len() < usize::from(count) {
            return Err(DeviceFault::new(
                DeviceFaultKind::Type,
                format!(
                    "the Modbus answer {doing} has {} values, not {count}",
                    words.len()
                ),
            ));
        }
        Ok(words)
    }
}

impl Device for ModbusDevice {
    fn describe(&self) -> String {
        self.who()
    }

    fn resolve(&mut self, channel: &Channel, key: &str) -> Result<ChannelId, DeviceFault> {
        let (table, start) = parse_address(&channel.address)
            .map_err(|m| DeviceFault::new(DeviceFaultKind::Address, format!("{key}: {m}")))?;
        let encoding = channel.encoding.unwrap_or(if table.is_bits() {
            Encoding::Bool
        } else {
            Encoding::U16
        });
        if table.is_bits() != (encoding == Encoding::Bool) {
            let what = if table.is_bits() {
                format!(
                    "{} is a single bit: its type is \"bool\", not \"{}\"",
                    channel.address,
                    encoding.name()
                )
            } else {
                format!(
                    "{} is a 16-bit register: type \"bool\" is for coil:N and di:N; a \
                     register is u16, i16, u32, i32, f32 or f64",
                    channel.address
                )
            };
            return Err(DeviceFault::new(
                DeviceFaultKind::Type,
                format!("{key}: {what}"),
            ));
        }
        if key.ends_with(".setpoint") && !table.writable() {
            return Err(DeviceFault::new(
                DeviceFaultKind::Address,
                format!(
                    "{key}: {} cannot be written (an {} is read-only); a setpoint is an hr:N \
                     or coil:N",
                    channel.address,
                    if table == Table::Ir {
                        "input register"
                    } else {
                        "discrete input"
                    }
                ),
            ));
        }
        let count = if table.is_bits() {
            1
        } else {
            registers_of(encoding)
        };
        if u32::from(start) + u32::from(count) > 65_536 {
            return Err(DeviceFault::new(
                DeviceFaultKind::Address,
                format!(
                    "{key}: {} of type \"{}\" spans {count} registers, past the last address \
                     65535",
                    channel.address,
                    encoding.name()
                ),
            ));
        }
        // Does the device have it? One read now names the key; later faults name the address.
        let doing = format!("reading {} ({key})", channel.address);
        let deadline = Instant::now() + self.timeout;
        self.read_run(table, start, count, deadline, &doing)
            .map_err(|e| {
                let kind = match e.kind {
                    DeviceFaultKind::Refused => DeviceFaultKind::Address,
                    k => k,
                };
                DeviceFault::new(kind, e.message)
            })?;
        self.channels.push(Resolved {
            table,
            start,
            count,
            encoding,
            word_order: channel.word_order,
            address: channel.address.clone(),
        });
        Ok(self.channels.len() - 1)
    }

    fn write(&mut self, id: ChannelId, value: f64, deadline: Instant) -> Result<(), DeviceFault> {
        let ch = self.channels[id].clone();
        let doing = format!("writing {}", ch.address);
        match ch.table {
            Table::Coil => {
                let on = if value == 1.0 {
                    true
                } else if value == 0.0 {
                    false
                } else {
                    return Err(DeviceFault::new(
                        DeviceFaultKind::Type,
                        format!(
                            "{value} cannot be written to {}: a coil is 0 or 1",
                            ch.address
                        ),
                    ));
                };
                self.call(deadline, &doing, move |c| {
                    Box::pin(c.write_single_coil(ch.start, on))
                })
            }
            Table::Hr => {
                let words = encode(value, ch.encoding, ch.word_order).map_err(|m| {
                    DeviceFault::new(
                        DeviceFaultKind::Type,
                        format!("{m}: it cannot be written to {}", ch.address),
                    )
                })?;
                if words.len() == 1 {
                    let w = words[0];
                    self.call(deadline, &doing, move |c| {
                        Box::pin(c.write_single_register(ch.start, w))
                    })
                } else {
                    self.call(deadline, &doing, move |c| {
                        Box::pin(async move { c.write_multiple_registers(ch.start, &words).await })
                    })
                }
            }
            Table::Ir | Table::Di => Err(DeviceFault::new(
                DeviceFaultKind::Address,
                format!("{} is read-only", ch.address),
            )),
        }
    }

    fn read(
        &mut self,
        ids: &[ChannelId],
        out: &mut [f64],
        deadline: Instant,
    ) -> Result<(), DeviceFault> {
        // Runs of adjacent (or overlapping) addresses of one table, one request each.
        let mut order: Vec<usize> = (0..ids.len()).collect();
        order.sort_by_key(|&k| {
            let c = &self.channels[ids[k]];
            (c.table, c.start)
        });
        let mut k = 0;
        while k < order.len() {
            let first = &self.channels[ids[order[k]]];
            let (table, start) = (first.table, first.start);
            let limit = if table.is_bits() {
                MAX_BITS
            } else {
                MAX_REGISTERS
            };
            let mut end = u32::from(start) + u32::from(first.count);
            let mut j = k + 1;
            while j < order.len() {
                let c = &self.channels[ids[order[j]]];
                let c_end = end.max(u32::from(c.start) + u32::from(c.count));
                if c.table != table
                    || u32::from(c.start) > end
                    || c_end - u32::from(start) > u32::from(limit)
                {
                    break;
                }
                end = c_end;
                j += 1;
            }
            #[allow(clippy::cast_possible_truncation)]
            let count = (end - u32::from(start)) as u16;
            let names: Vec<&str> = order[k..j]
                .iter()
                .map(|&m| self.channels[ids[m]].address.as_str())
                .collect();
            let doing = format!("reading {}", names.join(", "));
            let words = self.read_run(table, start, count, deadline, &doing)?;
            for &m in &order[k..j] {
                let c = &self.channels[ids[m]];
                let at = usize::from(c.start - start);
                out[m] = decode(
                    &words[at..at + usize::from(c.count)],
                    c.encoding,
                    c.word_order,
                );
            }
            k = j;
        }
        Ok(())
    }

    fn reconnect(&mut self, deadline: Instant) -> Result<(), DeviceFault> {
        self.open(deadline)
    }

    fn close(&mut self) {
        if let Some(mut ctx) = self.ctx.take() {
            let _ = self.rt.block_on(async move {
                tokio::time::timeout(Duration::from_millis(200), ctx.disconnect()).await
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_round_trip_through_their_registers_in_both_word_orders() {
        for order in [WordOrder::Big, WordOrder::Little] {
            for (v, e) in [
                (65_535.0, Encoding::U16),
                (-32_768.0, Encoding::I16),
                (4_000_000_000.0, Encoding::U32),
                (-2_000_000_000.0, Encoding::I32),
                (-1.5, Encoding::F32),
                (-0.123_456_789_012_345_67, Encoding::F64),
            ] {
                let w = encode(v, e, order).unwrap();
                assert_eq!(w.len(), usize::from(registers_of(e)));
                assert_eq!(decode(&w, e, order).to_bits(), v.to_bits(), "{v} {e:?}");
            }
        }
        // Big-endian words: the most significant first.
        assert_eq!(
            encode(1.0, Encoding::F64, WordOrder::Big).unwrap(),
            vec![0x3FF0, 0, 0, 0]
        );
        assert_eq!(
            encode(1.0, Encoding::F64, WordOrder::Little).unwrap(),
            vec![0, 0, 0, 0x3FF0]
        );
        assert_eq!(
            encode(-2.0, Encoding::I32, WordOrder::Big).unwrap(),
            vec![0xFFFF, 0xFFFE]
        );
    }

    #[test]
    fn values_a_type_cannot_hold_are_refused_with_its_range() {
        let e = encode(-1.0, Encoding::U16, WordOrder::Big).unwrap_err();
        assert!(
            e.contains("out of the range of type \"u16\" (0..=65535)"),
            "{e}"
        );
        let e = encode(40_000.0, Encoding::I16, WordOrder::Big).unwrap_err();
        assert!(e.contains("(-32768..=32767)"), "{e}");
        let e = encode(2.5, Encoding::I32, WordOrder::Big).unwrap_err();
        assert!(e.contains("not an integer"), "{e}");
        assert!(encode(1e39, Encoding::F32, WordOrder::Big).is_err());
        assert!(encode(f64::NAN, Encoding::F64, WordOrder::Big).is_err());
    }

    #[test]
    fn addresses_are_a_table_and_a_zero_based_number() {
        assert_eq!(parse_address("hr:0"), Ok((Table::Hr, 0)));
        assert_eq!(parse_address("IR:65535"), Ok((Table::Ir, 65_535)));
        assert_eq!(parse_address("coil:7"), Ok((Table::Coil, 7)));
        assert_eq!(parse_address("di:3"), Ok((Table::Di, 3)));
        for bad in ["40001", "hr:-1", "hr:65536", "xr:1", "hr:"] {
            let e = parse_address(bad).unwrap_err();
            assert!(e.contains("zero-based"), "{bad}: {e}");
        }
    }

    #[test]
    fn exception_codes_are_named() {
        let f = exception_fault(ExceptionCode::IllegalDataAddress, "writing hr:40");
        assert_eq!(f.kind, DeviceFaultKind::Refused);
        assert_eq!(
            f.message,
            "Modbus exception 2 (illegal data address) writing hr:40"
        );
        assert_eq!(
            exception_fault(ExceptionCode::ServerDeviceBusy, "reading ir:0").message,
            "Modbus exception 6 (server device busy) reading ir:0"
        );
    }
}
