//! A host and an optional port, as a `Host` header, an origin or `allowed_hosts` names them.

use std::net::{IpAddr, Ipv4Addr, Ipv6Addr};

/// The host part of a `Host` header or of an origin: an address, or a name in lower case
/// without its final dot.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) enum HostName {
    Ip(IpAddr),
    Name(String),
}

/// A host and an optional port, as in a `Host` header (`localhost:8740`, `[::1]`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct Authority {
    pub(crate) host: HostName,
    pub(crate) port: Option<u16>,
}

impl Authority {
    /// Reads `host[:port]`; `None` for anything else (user info, paths, a bad port, characters
    /// no host name has).
    pub(crate) fn parse(s: &str) -> Option<Self> {
        let (host, port) = if let Some(rest) = s.strip_prefix('[') {
            let (ip, after) = rest.split_once(']')?;
            let ip: Ipv6Addr = ip.parse().ok()?;
            let port = match after {
                "" => None,
                p => Some(p.strip_prefix(':')?),
            };
            (HostName::Ip(IpAddr::V6(ip)), port)
        } else {
            let (name, port) = match s.rsplit_once(':') {
                Some((name, port)) => (name, Some(port)),
                None => (s, None),
            };
            let name = name.strip_suffix('.').unwrap_or(name).to_ascii_lowercase();
            let valid = !name.is_empty()
                && name.len() <= 253
                && name.split('.').all(|l| {
                    !l.is_empty()
                        && l.bytes()
                            .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_')
                });
            if !valid {
                return None;
            }
            let host = match name.parse::<Ipv4Addr>() {
                Ok(ip) => HostName::Ip(IpAddr::V4(ip)),
                Err(_) => HostName::Name(name),
            };
            (host, port)
        };
        let port = match port {
            None => None,
            Some(p) if !p.is_empty() && p.bytes().all(|b| b.is_ascii_digit()) => {
                Some(p.parse().ok()?)
            }
            Some(_) => return None,
        };
        Some(Self { host, port })
    }
}
