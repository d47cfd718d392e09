//! Who may ask the server for what, checked on every request before any route sees it:
//!
//! 1. **Host**: the `Host` header must name this server (a loopback name when it listens on
//!    loopback or on every address, its own address, or a name of `allowed_hosts`), so that a
//!    page whose name was rebound to this machine's address is not answered (403).
//! 2. **Origin**: a request that may change something (any method but GET and HEAD) must come
//!    from the server's own origin, or carry no `Origin` at all (a client that is not a
//!    browser); one from another origin is refused (403). It must also be JSON, which a browser
//!    does not send to another origin without asking first (415).
//! 3. **Token**: when the server has one, every request must carry it, as
//!    `Authorization: Bearer TOKEN` or in the cookie that opening any page with `?token=TOKEN`
//!    sets (the reply redirects to the same address without it); else 401. The read-only token
//!    lets a client read (GET and HEAD) and nothing else (403).
//!
//! Every reply also tells the browser not to show it inside another site's frame.

use std::net::{IpAddr, Ipv4Addr, Ipv6Addr, SocketAddr};
use std::sync::Arc;

use axum::extract::{Request, State};
use axum::http::{header, HeaderMap, HeaderName, HeaderValue, Method, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

use crate::authority::{Authority, HostName};
use crate::error::{ApiError, WebError};
use crate::options::ServeOptions;

/// What a request may do once it has passed the checks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Role {
    Full,
    View,
}

/// The checks of one server: its port, the hosts it answers to, its tokens.
#[derive(Debug)]
pub(crate) struct Guard {
    port: u16,
    /// Each allowed host; a port of `None` stands for the server's own.
    allowed: Vec<Authority>,
    token: Option<String>,
    view_token: Option<String>,
    /// The cookie's name, of this port: browsers keep one set of cookies for all the ports of
    /// a host, so that two servers of one machine would otherwise overwrite each other's.
    cookie: String,
}

/// The access token the options ask for, drawn from the system's random source when one is
/// needed and none was given; and whether it was drawn.
pub(crate) fn access_token(opts: &ServeOptions) -> Result<(Option<String>, bool), WebError> {
    match &opts.token {
        Some(t) => Ok((Some(t.clone()), false)),
        None if opts.requires_token() => Ok((Some(random_token()?), true)),
        None => Ok((None, false)),
    }
}

/// 32 hexadecimal digits (128 bits) from the operating system's random source.
fn random_token() -> Result<String, WebError> {
    let mut bytes = [0u8; 16];
    getrandom::getrandom(&mut bytes).map_err(|e| WebError::Random(e.to_string()))?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

impl Guard {
    pub(crate) fn new(opts: &ServeOptions, addr: SocketAddr, token: Option<String>) -> Self {
        let mut allowed = Vec::new();
        let ip = |ip: IpAddr| Authority {
            host: HostName::Ip(ip),
            port: None,
        };
        if opts.host.is_loopback() || opts.host.is_unspecified() {
            allowed.push(ip(IpAddr::V4(Ipv4Addr::LOCALHOST)));
            allowed.push(ip(IpAddr::V6(Ipv6Addr::LOCALHOST)));
            allowed.push(Authority {
                host: HostName::Name("localhost".into()),
                port: None,
            });
        }
        if !opts.host.is_unspecified() {
            allowed.push(ip(opts.host));
        }
        // Checked by `ServeOptions::check`.
        allowed.extend(
            opts.allowed_hosts
                .iter()
                .filter_map(|h| Authority::parse(h)),
        );
        Self {
            port: addr.port(),
            allowed,
            token,
            view_token: opts.view_token.clone(),
            cookie: format!("smesc_token_{}", addr.port()),
        }
    }

    /// Whether `host` names this server. A `Host` without a port names it on any port (the
    /// connection came to this one); an allowed host given with a port of its own (a proxy's)
    /// is named on that one.
    fn names_me(&self, host: &Authority) -> bool {
        self.allowed.iter().any(|a| {
            a.host == host.host
                && (host.port.is_none() || host.port == Some(a.port.unwrap_or(self.port)))
        })
    }

    /// The request's role by the tokens it carries, or why it is refused; a token in the query
    /// of a GET is the caller's to turn into a cookie.
    fn role(&self, headers: &HeaderMap, query_token: Option<&str>) -> Result<Role, Response> {
        let Some(token) = &self.token else {
            return Ok(Role::Full);
        };
        let bearer = headers
            .get_all(header::AUTHORIZATION)
            .iter()
            .filter_map(|v| v.to_str().ok())
            .filter_map(|v| {
                let (scheme, value) = v.trim().split_once(' ')?;
                scheme.eq_ignore_ascii_case("bearer").then(|| value.trim())
            });
        let cookies = headers
            .get_all(header::COOKIE)
            .iter()
            .filter_map(|v| v.to_str().ok())
            .flat_map(|v| v.split(';'))
            .filter_map(|c| {
                let (name, value) = c.trim().split_once('=')?;
                (name == self.cookie).then_some(value)
            });
        let given: Vec<&str> = bearer.chain(cookies).chain(query_token).collect();
        let mut role = None;
        for g in &given {
            if same(g.as_bytes(), token.as_bytes()) {
                role = Some(Role::Full);
            } else if role.is_none()
                && self
                    .view_token
                    .as_ref()
                    .is_some_and(|v| same(g.as_bytes(), v.as_bytes()))
            {
                role = Some(Role::View);
            }
        }
        role.ok_or_else(|| {
            let why = if given.is_empty() {
                "this server needs its access token: open the address with `?token=` that \
                 `smesc serve` printed, or send `Authorization: Bearer TOKEN`"
            } else {
                "the token given is not this server's"
            };
            let mut r = ApiError::new(StatusCode::UNAUTHORIZED, why, None).into_response();
            r.headers_mut().insert(
                header::WWW_AUTHENTICATE,
                HeaderValue::from_static("Bearer realm=\"smesc\""),
            );
            r
        })
    }

    /// The reply to a GET that carried a valid token in its query: the cookie, and a redirect
    /// to the same address without the token (so that it leaves the address bar and the
    /// history).
    fn sign_in(&self, path: &str, rest: &str, token: &str) -> Response {
        // `//host/...` would send the browser to another host.
        let path = format!("/{}", path.trim_start_matches('/'));
        let location = if rest.is_empty() {
            path.to_string()
        } else {
            format!("{path}?{rest}")
        };
        let cookie = format!("{}={token}; Path=/; HttpOnly; SameSite=Strict", self.cookie);
        let mut r = StatusCode::SEE_OTHER.into_response();
        let h = r.headers_mut();
        // The path is the request's, and the token's characters need no escaping.
        if let (Ok(location), Ok(cookie)) = (
            HeaderValue::from_str(&location),
            HeaderValue::from_str(&cookie),
        ) {
            h.insert(header::LOCATION, location);
            h.insert(header::SET_COOKIE, cookie);
        }
        h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
        h.insert(
            header::REFERRER_POLICY,
            HeaderValue::from_static("no-referrer"),
        );
        r
    }
}

/// Whether `a` and `b` are the same bytes, in a time that depends on their lengths only: every
/// byte is compared, with no early exit.
fn same(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    let diff = a.iter().zip(b).fold(0u8, |d, (x, y)| d | (x ^ y));
    std::hint::black_box(diff) == 0
}

fn forbidden(why: String) -> Response {
    ApiError::new(StatusCode::FORBIDDEN, why, None).into_response()
}

/// The one value of header `name`; `Err` when it is there more than once or is not text.
fn single<'a>(headers: &'a HeaderMap, name: &HeaderName) -> Result<Option<&'a str>, ()> {
    let mut all = headers.get_all(name).iter();
    match (all.next(), all.next()) {
        (None, _) => Ok(None),
        (Some(v), None) => v.to_str().map(Some).map_err(|_| ()),
        (Some(_), Some(_)) => Err(()),
    }
}

/// The token of a query string (`token=...`), and the query without it.
fn split_token(query: &str) -> (Option<&str>, String) {
    let mut token = None;
    let mut rest = Vec::new();
    for pair in query.split('&').filter(|p| !p.is_empty()) {
        match pair.strip_prefix("token=") {
            Some(t) => token = Some(t),
            None => rest.push(pair),
        }
    }
    (token, rest.join("&"))
}

/// The layer: the checks of the module's documentation, then the route.
pub(crate) async fn check(State(guard): State<Arc<Guard>>, req: Request, next: Next) -> Response {
    let mut reply = decide(&guard, req, next).await;
    let h = reply.headers_mut();
    for (name, value) in [
        (header::X_FRAME_OPTIONS, "DENY"),
        (header::CONTENT_SECURITY_POLICY, "frame-ancestors 'none'"),
        (header::X_CONTENT_TYPE_OPTIONS, "nosniff"),
    ] {
        h.entry(name).or_insert(HeaderValue::from_static(value));
    }
    reply
}

async fn decide(guard: &Guard, req: Request, next: Next) -> Response {
    let headers = req.headers();
    // 1. Host. An absolute request target names a host too, and must name this one as well.
    let host = match single(headers, &header::HOST) {
        Ok(Some(h)) => h.trim(),
        _ => "",
    };
    let target = req.uri().authority().map(|a| a.as_str());
    let named = Authority::parse(host)
        .filter(|h| guard.names_me(h))
        .filter(|_| {
            target
                .and_then(Authority::parse)
                .map_or(target.is_none(), |t| guard.names_me(&t))
        });
    let Some(host_named) = named else {
        return forbidden(format!(
            "the request names the host {host:?}, which is not this server's; a name it is \
             reached by is added with `smesc serve --allow-host NAME`"
        ));
    };
    let safe = matches!(*req.method(), Method::GET | Method::HEAD);
    // 2. Origin, for anything that may change something.
    if !safe {
        match single(headers, &header::ORIGIN) {
            Ok(None) => {}
            Ok(Some(o)) => {
                let own = o
                    .strip_prefix("http://")
                    .or_else(|| o.strip_prefix("https://"))
                    .and_then(Authority::parse);
                if own.as_ref() != Some(&host_named) {
                    return forbidden(format!(
                        "a request that changes something must come from this server's own \
                         page; its origin is {o:?}"
                    ));
                }
            }
            Err(()) => {
                return forbidden(
                    "a request that changes something has one origin, not several".into(),
                )
            }
        }
    }
    // 3. The tokens.
    let (query_token, rest) = match req.uri().query() {
        Some(q) if safe => split_token(q),
        _ => (None, String::new()),
    };
    let role = match guard.role(headers, query_token) {
        Ok(role) => role,
        Err(refused) => return refused,
    };
    if let (Some(t), Some(_)) = (query_token, &guard.token) {
        return guard.sign_in(req.uri().path(), &rest, t);
    }
    if !safe && role == Role::View {
        return forbidden(
            "the token given is read-only: it lets a client read, not run, stop or change \
             anything"
                .into(),
        );
    }
    // Only JSON changes anything: a browser sends no JSON to another origin without asking
    // first, and this server never says yes.
    if !safe {
        let json = single(headers, &header::CONTENT_TYPE)
            .ok()
            .flatten()
            .and_then(|v| v.split(';').next())
            .is_some_and(|v| v.trim().eq_ignore_ascii_case("application/json"));
        if !json {
            return ApiError::new(
                StatusCode::UNSUPPORTED_MEDIA_TYPE,
                "the request body must be JSON, sent with `content-type: application/json`",
                None,
            )
            .into_response();
        }
    }
    next.run(req).await
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn authorities_are_read_as_host_and_port() {
        let a = |s| Authority::parse(s);
        assert_eq!(
            a("LocalHost.:8740"),
            Some(Authority {
                host: HostName::Name("localhost".into()),
                port: Some(8740)
            })
        );
        assert_eq!(a("[::1]"), a("[0:0::1]"));
        assert_eq!(a("127.0.0.1:80").unwrap().port, Some(80));
        assert!(matches!(a("10.0.0.1").unwrap().host, HostName::Ip(_)));
        for bad in [
            "",
            ":8740",
            "a b",
            "user@host",
            "host/path",
            "host:",
            "host:x",
            "host:70000",
            "[::1",
            "[::1]x",
            "::1",
            "a..b",
            "évil",
        ] {
            assert_eq!(a(bad), None, "{bad:?}");
        }
    }

    #[test]
    fn tokens_compare_equal_only_byte_for_byte() {
        assert!(same(b"0123456789abcdef", b"0123456789abcdef"));
        assert!(!same(b"0123456789abcdef", b"0123456789abcdeF"));
        assert!(!same(b"0123456789abcdef", b"0123456789abcde"));
        assert!(!same(b"", b"x"));
    }

    #[test]
    fn a_token_is_drawn_off_loopback_and_when_a_view_token_is_given() {
        let loopback = ServeOptions::default();
        assert_eq!(access_token(&loopback).unwrap(), (None, false));
        for host in ["0.0.0.0", "::", "192.168.1.5"] {
            let (t, drawn) = access_token(&ServeOptions {
                host: host.parse().unwrap(),
                ..ServeOptions::default()
            })
            .unwrap();
            let t = t.expect("a token");
            assert!(drawn);
            assert_eq!(t.len(), 32);
            assert!(t.bytes().all(|b| b.is_ascii_hexdigit()), "{t}");
        }
        let (a, _) = access_token(&ServeOptions {
            host: "0.0.0.0".parse().unwrap(),
            ..ServeOptions::default()
        })
        .unwrap();
        let (b, _) = access_token(&ServeOptions {
            host: "0.0.0.0".parse().unwrap(),
            ..ServeOptions::default()
        })
        .unwrap();
        assert_ne!(a, b, "two servers, two tokens");
        let view = ServeOptions {
            view_token: Some("v".repeat(16)),
            ..ServeOptions::default()
        };
        assert!(access_token(&view).unwrap().1);
        let given = ServeOptions {
            host: "0.0.0.0".parse().unwrap(),
            token: Some("t".repeat(16)),
            ..ServeOptions::default()
        };
        assert_eq!(access_token(&given).unwrap(), (Some("t".repeat(16)), false));
    }

    #[test]
    fn the_hosts_answered_to_follow_the_address() {
        let addr: SocketAddr = "0.0.0.0:8740".parse().unwrap();
        let at = |host: &str, allowed: &[&str]| {
            Guard::new(
                &ServeOptions {
                    host: host.parse().unwrap(),
                    allowed_hosts: allowed.iter().map(|s| s.to_string()).collect(),
                    ..ServeOptions::default()
                },
                addr,
                None,
            )
        };
        let named = |g: &Guard, h: &str| g.names_me(&Authority::parse(h).unwrap());
        let lan = at("192.168.1.5", &["lab.example", "proxy.example:443"]);
        assert!(named(&lan, "192.168.1.5:8740"));
        assert!(named(&lan, "lab.example:8740"));
        assert!(named(&lan, "proxy.example"));
        assert!(named(&lan, "proxy.example:443"));
        assert!(!named(&lan, "proxy.example:8740"));
        assert!(!named(&lan, "lab.example:443"));
        assert!(!named(&lan, "localhost:8740"));
        assert!(!named(&lan, "evil.example:8740"));
        let any = at("0.0.0.0", &["lab.example"]);
        assert!(named(&any, "localhost:8740"));
        assert!(named(&any, "[::1]:8740"));
        assert!(named(&any, "lab.example"));
        assert!(!named(&any, "0.0.0.0:8740"));
        assert!(!named(&any, "192.168.1.5:8740"));
    }
}
