//! OPC UA devices over `opc.tcp`, with security None and an anonymous user: node ids in the
//! standard string form (`ns=2;s=X1`, `ns=2;i=1001`, `i=2258`), numbers of the node's own data
//! type, a setpoint's `EURange` as its limits, bad status codes named in the faults.
//!
//! The client is asynchronous; the device drives it from one worker thread of its own, and
//! every call blocks until its answer or its deadline.

use std::future::Future;
use std::str::FromStr;
use std::sync::Arc;
use std::time::{Duration, Instant};

use ::opcua::client::{ClientBuilder, IdentityToken, Session};
use ::opcua::types::{
    AttributeId, BrowsePath, DataValue, EndpointDescription, MessageSecurityMode, NodeId,
    NumericRange, QualifiedName, Range, ReadValueId, ReferenceTypeId, RelativePath,
    RelativePathElement, StatusCode, TimestampsToReturn, UserTokenPolicy, Variant, WriteValue,
};
use smesc_loop::LoopError;
use tokio::task::JoinHandle;

use crate::device::{ChannelId, Device, DeviceFault, DeviceFaultKind};
use crate::spec::{Channel, ConnectorSpec};

/// The numeric data types a node may have: the value read is converted to f64, a value
/// written is converted to this type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum NumType {
    Boolean,
    SByte,
    Byte,
    Int16,
    UInt16,
    Int32,
    UInt32,
    Int64,
    UInt64,
    Float,
    Double,
}

impl NumType {
    /// The type of a DataType attribute (a node id of namespace 0), if it is a number.
    fn of_data_type(id: &NodeId) -> Option<Self> {
        if id.namespace != 0 {
            return None;
        }
        Some(match id.as_u32()? {
            1 => NumType::Boolean,
            2 => NumType::SByte,
            3 => NumType::Byte,
            4 => NumType::Int16,
            5 => NumType::UInt16,
            6 => NumType::Int32,
            7 => NumType::UInt32,
            8 => NumType::Int64,
            9 => NumType::UInt64,
            10 => NumType::Float,
            11 => NumType::Double,
            _ => return None,
        })
    }

    /// The type of a value, if it is a number.
    fn of_variant(v: &Variant) -> Option<Self> {
        Some(match v {
            Variant::Boolean(_) => NumType::Boolean,
            Variant::SByte(_) => NumType::SByte,
            Variant::Byte(_) => NumType::Byte,
            Variant::Int16(_) => NumType::Int16,
            Variant::UInt16(_) => NumType::UInt16,
            Variant::Int32(_) => NumType::Int32,
            Variant::UInt32(_) => NumType::UInt32,
            Variant::Int64(_) => NumType::Int64,
            Variant::UInt64(_) => NumType::UInt64,
            Variant::Float(_) => NumType::Float,
            Variant::Double(_) => NumType::Double,
            _ => return None,
        })
    }

    fn name(self) -> &'static str {
        match self {
            NumType::Boolean => "Boolean",
            NumType::SByte => "SByte",
            NumType::Byte => "Byte",
            NumType::Int16 => "Int16",
            NumType::UInt16 => "UInt16",
            NumType::Int32 => "Int32",
            NumType::UInt32 => "UInt32",
            NumType::Int64 => "Int64",
            NumType::UInt64 => "UInt64",
            NumType::Float => "Float",
            NumType::Double => "Double",
        }
    }

    /// `v` as a value of this type: integers rounded to the nearest, Boolean true for any
    /// value other than 0; `None` when it does not fit (out of range, not finite).
    fn encode(self, v: f64) -> Option<Variant> {
        if !v.is_finite() {
            return None;
        }
        let r = v.round();
        let int = |lo: f64, hi: f64| (lo..=hi).contains(&r).then_some(r);
        Some(match self {
            NumType::Boolean => Variant::Boolean(v != 0.0),
            NumType::SByte => Variant::SByte(int(-128.0, 127.0)? as i8),
            NumType::Byte => Variant::Byte(int(0.0, 255.0)? as u8),
            NumType::Int16 => Variant::Int16(int(-32768.0, 32767.0)? as i16),
            NumType::UInt16 => Variant::UInt16(int(0.0, 65535.0)? as u16),
            NumType::Int32 => Variant::Int32(int(-2_147_483_648.0, 2_147_483_647.0)? as i32),
            NumType::UInt32 => Variant::UInt32(int(0.0, 4_294_967_295.0)? as u32),
            // The largest f64 below 2^63 and 2^64.
            NumType::Int64 => {
                Variant::Int64(int(-9.223_372_036_854_776e18, 9.223_372_036_854_775e18)? as i64)
            }
            NumType::UInt64 => Variant::UInt64(int(0.0, 1.844_674_407_370_955e19)? as u64),
            NumType::Float => {
                let f = v as f32;
                if !f.is_finite() {
                    return None;
                }
                Variant::Float(f)
            }
            NumType::Double => Variant::Double(v),
        })
    }
}

/// A value read as a number: `Ok(f64)`, or the name of its type when it is not one.
fn to_f64(v: &Variant) -> Result<f64, String> {
    Ok(match v {
        Variant::Boolean(b) => f64::from(u8::from(*b)),
        Variant::SByte(x) => f64::from(*x),
        Variant::Byte(x) => f64::from(*x),
        Variant::Int16(x) => f64::from(*x),
        Variant::UInt16(x) => f64::from(*x),
        Variant::Int32(x) => f64::from(*x),
        Variant::UInt32(x) => f64::from(*x),
        Variant::Int64(x) => *x as f64,
        Variant::UInt64(x) => *x as f64,
        Variant::Float(x) => f64::from(*x),
        Variant::Double(x) => *x,
        Variant::Empty => return Err("no value (Empty)".into()),
        Variant::Array(_) => return Err("an array".into()),
        other => {
            return Err(match other.scalar_type_id() {
                Some(t) => format!("a {t:?}"),
                None => "no value".into(),
            })
        }
    })
}

/// A resolved node: its id, its address as written, its data type.
#[derive(Debug)]
struct Node {
    id: NodeId,
    address: String,
    ty: NumType,
}

/// One session: the session and the task that runs its event loop.
struct Live {
    session: Arc<Session>,
    event_loop: JoinHandle<StatusCode>,
}

/// An OPC UA server reached over `opc.tcp`.
pub(crate) struct OpcuaDevice {
    endpoint: String,
    rt: tokio::runtime::Runtime,
    live: Option<Live>,
    nodes: Vec<Node>,
    /// How long one request may take, as the client's own request timeout.
    timeout: Duration,
}

impl std::fmt::Debug for OpcuaDevice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OpcuaDevice")
            .field("endpoint", &self.endpoint)
            .field("nodes", &self.nodes)
            .finish_non_exhaustive()
    }
}

/// Whether a status code says the session or its connection is gone.
fn is_lost(s: StatusCode) -> bool {
    let name = s.sub_code().to_string();
    matches!(
        name.as_str(),
        "BadNotConnected"
            | "BadConnectionClosed"
            | "BadConnectionRejected"
            | "BadCommunicationError"
            | "BadSecureChannelClosed"
            | "BadSecureChannelIdInvalid"
            | "BadSessionClosed"
            | "BadSessionIdInvalid"
            | "BadSessionNotActivated"
            | "BadServerNotConnected"
            | "BadDisconnect"
            | "BadTcpInternalError"
            | "BadShutdown"
            | "BadServerHalted"
    )
}

/// A status code's name, without the flags (`BadNodeIdUnknown`).
fn code(s: StatusCode) -> String {
    s.sub_code().to_string()
}

impl OpcuaDevice {
    /// Opens a session with the server at `spec.endpoint` (security None, anonymous), within
    /// `timeout`.
    pub(crate) fn connect(spec: &ConnectorSpec, timeout: Duration) -> Result<Self, LoopError> {
        let endpoint = spec.endpoint.clone().unwrap_or_default();
        let fail = |message: String| LoopError::Device {
            endpoint: endpoint.clone(),
            message,
            refusal: false,
        };
        if !endpoint.starts_with("opc.tcp://") {
            return Err(fail(format!(
                "loop.plant.endpoint: must be an opc.tcp:// URL, e.g. \
                 \"opc.tcp://127.0.0.1:4840/\", got {endpoint:?}"
            )));
        }
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name("smesc-opcua")
            .enable_all()
            .build()
            .map_err(|e| fail(format!("cannot start the OPC UA client: {e}")))?;
        let mut dev = Self {
            endpoint: endpoint.clone(),
            rt,
            live: None,
            nodes: Vec::new(),
            timeout: Duration::from_secs_f64(spec.timeout_s),
        };
        dev.open(Instant::now() + timeout)
            .map_err(|e| fail(e.message))?;
        Ok(dev)
    }

    /// Opens a new session (ending the old one), by `deadline`.
    fn open(&mut self, deadline: Instant) -> Result<(), DeviceFault> {
        self.drop_session();
        let mut client = ClientBuilder::new()
            .application_name("smesc")
            .application_uri("urn:smesc:client")
            .product_uri("urn:smesc")
            .create_sample_keypair(false)
            .pki_dir(std::env::temp_dir().join("smesc-opcua-pki"))
            .trust_server_certs(true)
            .session_retry_limit(0)
            // The device's own deadline ends a request first; the client's is a backstop.
            .request_timeout(self.timeout + Duration::from_secs(1))
            .keep_alive_interval(Duration::from_secs(5))
            .session_name("smesc loop")
            .client()
            .map_err(|e| {
                DeviceFault::new(
                    DeviceFaultKind::Disconnected,
                    format!("cannot make the OPC UA client: {}", e.join("; ")),
                )
            })?;
        let description: EndpointDescription = (
            self.endpoint.as_str(),
            "http://opcfoundation.org/UA/SecurityPolicy#None",
            MessageSecurityMode::None,
            UserTokenPolicy::anonymous(),
        )
            .into();
        let (session, event_loop) = client
            .connect_to_endpoint_directly(description, IdentityToken::Anonymous)
            .map_err(|e| {
                DeviceFault::new(
                    DeviceFaultKind::Disconnected,
                    format!(
                        "OPC UA {} connecting to {}",
                        code(e.status()),
                        self.endpoint
                    ),
                )
            })?;
        let endpoint = self.endpoint.clone();
        let wait = remaining(deadline);
        let s = session.clone();
        let r = self.rt.block_on(async move {
            let mut handle = tokio::spawn(event_loop.run());
            tokio::select! {
                connected = s.wait_for_connection() => {
                    if connected {
                        // A lost connection ends the event loop: the device opens a new
                        // session itself, with the connection's backoff.
                        s.disable_reconnects();
                        Ok(handle)
                    } else {
                        handle.abort();
                        Err(DeviceFault::new(DeviceFaultKind::Disconnected, format!("OPC UA session to {endpoint} closed while connecting")))
                    }
                }
                end = &mut handle => {
                    let status = end.unwrap_or(StatusCode::BadUnexpectedError);
                    Err(DeviceFault::new(DeviceFaultKind::Disconnected, format!("OPC UA {} connecting to {endpoint}", code(status))))
                }
                () = tokio::time::sleep(wait) => {
                    handle.abort();
                    Err(DeviceFault::new(DeviceFaultKind::Timeout, format!("no OPC UA session with {endpoint} within {:.3} s", wait.as_secs_f64())))
                }
            }
        });
        let event_loop = r?;
        self.live = Some(Live {
            session,
            event_loop,
        });
        Ok(())
    }

    fn drop_session(&mut self) {
        if let Some(live) = self.live.take() {
            live.event_loop.abort();
        }
    }

    /// Runs one request of the session by `deadline`: the request's error, a timeout, or a
    /// session lost (its event loop ended) become faults saying `what` (`reading ns=2;s=Y`).
    fn call<T, F, Fut>(&mut self, what: &str, deadline: Instant, f: F) -> Result<T, DeviceFault>
    where
        F: FnOnce(Arc<Session>) -> Fut,
        Fut: Future<Output = Result<T, ::opcua::types::Error>>,
    {
        let Some(live) = &self.live else {
            return Err(DeviceFault::new(
                DeviceFaultKind::Disconnected,
                format!("no OPC UA session with {} {what}", self.endpoint),
            ));
        };
        let lost = |live: &Live| live.event_loop.is_finished();
        if lost(live) {
            return Err(DeviceFault::new(
                DeviceFaultKind::Disconnected,
                format!("OPC UA session with {} lost {what}", self.endpoint),
            ));
        }
        let wait = remaining(deadline);
        let fut = f(live.session.clone());
        let r = self
            .rt
            .block_on(async move { tokio::time::timeout(wait, fut).await });
        match r {
            Ok(Ok(v)) => Ok(v),
            Ok(Err(e)) => {
                let status = e.status();
                let kind = if lost(live) || is_lost(status) {
                    DeviceFaultKind::Disconnected
                } else if matches!(code(status).as_str(), "BadTimeout" | "BadRequestTimeout") {
                    DeviceFaultKind::Timeout
                } else {
                    DeviceFaultKind::Refused
                };
                Err(DeviceFault::new(
                    kind,
                    format!("OPC UA {} {what}", code(status)),
                ))
            }
            Err(_) if lost(live) => Err(DeviceFault::new(
                DeviceFaultKind::Disconnected,
                format!("OPC UA session with {} lost {what}", self.endpoint),
            )),
            Err(_) => Err(DeviceFault::new(
                DeviceFaultKind::Timeout,
                format!("no OPC UA answer within {:.3} s {what}", wait.as_secs_f64()),
            )),
        }
    }

    /// Reads `attrs` of `ids` in one request.
    fn read_attrs(
        &mut self,
        ids: &[(NodeId, AttributeId)],
        what: &str,
        deadline: Instant,
    ) -> Result<Vec<DataValue>, DeviceFault> {
        let req: Vec<ReadValueId> = ids
            .iter()
            .map(|(id, a)| ReadValueId {
                node_id: id.clone(),
                attribute_id: *a as u32,
                index_range: NumericRange::None,
                data_encoding: QualifiedName::null(),
            })
            .collect();
        let n = req.len();
        let out = self.call(what, deadline, move |s| async move {
            s.read(&req, TimestampsToReturn::Neither, 0.0).await
        })?;
        if out.len() != n {
            return Err(DeviceFault::new(
                DeviceFaultKind::Refused,
                format!("OPC UA server answered {} values for {n} {what}", out.len()),
            ));
        }
        Ok(out)
    }
}

fn remaining(deadline: Instant) -> Duration {
    deadline.saturating_duration_since(Instant::now())
}

impl Device for OpcuaDevice {
    fn describe(&self) -> String {
        self.endpoint.clone()
    }

    fn resolve(&mut self, channel: &Channel, key: &str) -> Result<ChannelId, DeviceFault> {
        let address = channel.address.as_str();
        let id = NodeId::from_str(address).map_err(|_| {
            DeviceFault::new(
                DeviceFaultKind::Address,
                format!(
                    "{key}: {address:?} is not an OPC UA node id (ns=<index>;s=<name>, \
                     ns=<index>;i=<number>, i=<number>, also g= and b=)"
                ),
            )
        })?;
        let deadline = Instant::now() + self.timeout;
        let what = format!("resolving {address} ({key})");
        let v = self.read_attrs(
            &[
                (id.clone(), AttributeId::DataType),
                (id.clone(), AttributeId::Value),
            ],
            &what,
            deadline,
        )?;
        let status = v[0].status();
        if status.is_bad() {
            let kind = if code(status) == "BadNodeIdUnknown" {
                DeviceFaultKind::Address
            } else {
                DeviceFaultKind::Refused
            };
            return Err(DeviceFault::new(
                kind,
                format!("OPC UA {} {what}", code(status)),
            ));
        }
        let data_type = match &v[0].value {
            Some(Variant::NodeId(n)) => Some((**n).clone()),
            _ => None,
        };
        let ty = data_type
            .as_ref()
            .and_then(NumType::of_data_type)
            .or_else(|| v[1].value.as_ref().and_then(NumType::of_variant));
        let Some(ty) = ty else {
            let said = match (&data_type, &v[1].value) {
                (Some(d), Some(val)) => format!(
                    "its data type is {d} and its value {}",
                    to_f64(val).err().unwrap_or_else(|| "a number".into())
                ),
                (Some(d), None) => format!("its data type is {d}"),
                (None, _) => "it has no data type".into(),
            };
            return Err(DeviceFault::new(
                DeviceFaultKind::Type,
                format!(
                    "{key}: OPC UA node {address} is not a number ({said}); the connector reads \
                     Boolean, SByte, Byte, Int16..UInt64, Float and Double"
                ),
            ));
        };
        self.nodes.push(Node {
            id,
            address: address.to_string(),
            ty,
        });
        Ok(self.nodes.len() - 1)
    }

    fn write(&mut self, id: ChannelId, value: f64, deadline: Instant) -> Result<(), DeviceFault> {
        let node = &self.nodes[id];
        let Some(variant) = node.ty.encode(value) else {
            return Err(DeviceFault::new(
                DeviceFaultKind::Type,
                format!(
                    "OPC UA node {} is a {}: {value} does not fit it, writing",
                    node.address,
                    node.ty.name()
                ),
            ));
        };
        let what = format!("writing {} = {value}", node.address);
        let req = [WriteValue {
            node_id: node.id.clone(),
            attribute_id: AttributeId::Value as u32,
            index_range: NumericRange::None,
            value: DataValue::value_only(variant),
        }];
        let out = self.call(&what, deadline, move |s| async move { s.write(&req).await })?;
        match out.first() {
            Some(s) if s.is_good() => Ok(()),
            Some(&s) => Err(DeviceFault::new(
                DeviceFaultKind::Refused,
                format!("OPC UA {} {what}", code(s)),
            )),
            None => Err(DeviceFault::new(
                DeviceFaultKind::Refused,
                format!("OPC UA server answered no status {what}"),
            )),
        }
    }

    fn read(
        &mut self,
        ids: &[ChannelId],
        out: &mut [f64],
        deadline: Instant,
    ) -> Result<(), DeviceFault> {
        let req: Vec<(NodeId, AttributeId)> = ids
            .iter()
            .map(|&i| (self.nodes[i].id.clone(), AttributeId::Value))
            .collect();
        let what = match ids {
            [one] => format!("reading {}", self.nodes[*one].address),
            _ => format!(
                "reading {}",
                ids.iter()
                    .map(|&i| self.nodes[i].address.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        };
        let values = self.read_attrs(&req, &what, deadline)?;
        for (k, (dv, &i)) in values.iter().zip(ids).enumerate() {
            let node = &self.nodes[i];
            let status = dv.status();
            if status.is_bad() {
                return Err(DeviceFault::new(
                    DeviceFaultKind::Refused,
                    format!("OPC UA {} reading {}", code(status), node.address),
                ));
            }
            let v = dv.value.as_ref().unwrap_or(&Variant::Empty);
            out[k] = to_f64(v).map_err(|t| {
                DeviceFault::new(
                    DeviceFaultKind::Type,
                    format!(
                        "OPC UA node {} holds {t}, not a number, reading",
                        node.address
                    ),
                )
            })?;
        }
        Ok(())
    }

    fn limits(
        &mut self,
        id: ChannelId,
        deadline: Instant,
    ) -> Result<Option<(f64, f64)>, DeviceFault> {
        let node_id = self.nodes[id].id.clone();
        let address = self.nodes[id].address.clone();
        let what = format!("finding the EURange of {address}");
        let path = [BrowsePath {
            starting_node: node_id,
            relative_path: RelativePath {
                elements: Some(vec![RelativePathElement {
                    reference_type_id: ReferenceTypeId::HasProperty.into(),
                    is_inverse: false,
                    include_subtypes: true,
                    target_name: QualifiedName::new(0, "EURange"),
                }]),
            },
        }];
        let found = self.call(&what, deadline, move |s| async move {
            s.translate_browse_paths_to_node_ids(&path).await
        })?;
        let Some(target) = found
            .first()
            .filter(|r| r.status_code.is_good())
            .and_then(|r| r.targets.as_ref())
            .and_then(|t| t.first())
        else {
            // No EURange: the scenario's bounds hold alone.
            return Ok(None);
        };
        let range_id = target.target_id.node_id.clone();
        let what = format!("reading the EURange of {address}");
        let v = self.read_attrs(&[(range_id, AttributeId::Value)], &what, deadline)?;
        let status = v[0].status();
        if status.is_bad() {
            return Err(DeviceFault::new(
                DeviceFaultKind::Refused,
                format!("OPC UA {} {what}", code(status)),
            ));
        }
        match &v[0].value {
            Some(Variant::ExtensionObject(o)) => match o.inner_as::<Range>() {
                Some(r) if r.low.is_finite() && r.high.is_finite() => Ok(Some((r.low, r.high))),
                Some(r) => Err(DeviceFault::new(
                    DeviceFaultKind::Type,
                    format!(
                        "the EURange of {address} is [{}, {}], not finite",
                        r.low, r.high
                    ),
                )),
                None => Err(DeviceFault::new(
                    DeviceFaultKind::Type,
                    format!("the EURange of {address} is not a Range"),
                )),
            },
            _ => Err(DeviceFault::new(
                DeviceFaultKind::Type,
                format!("the EURange of {address} is not a Range"),
            )),
        }
    }

    fn reconnect(&mut self, deadline: Instant) -> Result<(), DeviceFault> {
        self.open(deadline)
    }

    fn close(&mut self) {
        if let Some(live) = self.live.take() {
            let session = live.session.clone();
            // A bounded goodbye: close the session on the server, then end the event loop.
            let _ = self.rt.block_on(async move {
                tokio::time::timeout(Duration::from_millis(500), session.disconnect()).await
            });
            live.event_loop.abort();
        }
    }
}

impl Drop for OpcuaDevice {
    fn drop(&mut self) {
        self.drop_session();
    }
}
