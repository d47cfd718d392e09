//! What the HTTP tests share: a server on a free loopback port, a plain HTTP/1.1 client, and
//! the SSE events of a reply.
#![allow(dead_code)]

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use serde_json::{json, Value};
use smesc_web::{ServeOptions, Server};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

/// The thesis ch. 2.8 example (`scenarios/thesis-fig-2.8.toml`) on the built-in map of
/// eq. (2.39) instead of its expression, so that it runs whatever maps the expression parser
/// knows.
pub fn ch2_8() -> String {
    std::fs::read_to_string(scenarios_dir().join("thesis-fig-2.8.toml"))
        .expect("the shipped ch. 2.8 scenario")
        .replace(
            "objective = \"-(x1^2 + (x2 - x1^2)^2)\"",
            "map = \"rosenbrock\"",
        )
}

pub fn scenarios_dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios"))
}

pub fn options(max_steps: u64, max_concurrent_runs: usize) -> ServeOptions {
    ServeOptions {
        host: "127.0.0.1".parse().unwrap(),
        port: 0,
        scenarios_dir: Some(scenarios_dir()),
        max_steps,
        max_concurrent_runs,
        ..ServeOptions::default()
    }
}

pub async fn start_with(opts: ServeOptions) -> SocketAddr {
    let server = Server::bind(opts).await.expect("bind");
    let addr = server.local_addr();
    tokio::spawn(server.run());
    addr
}

pub async fn start(max_steps: u64, max_concurrent_runs: usize) -> SocketAddr {
    start_with(options(max_steps, max_concurrent_runs)).await
}

pub struct Reply {
    pub status: u16,
    pub headers: String,
    pub body: String,
}

impl Reply {
    pub fn json(&self) -> Value {
        serde_json::from_str(&self.body).unwrap_or_else(|e| panic!("{e}: {}", self.body))
    }
}

pub fn request_bytes(method: &str, path: &str, body: Option<&Value>) -> Vec<u8> {
    let body = body.map(Value::to_string).unwrap_or_default();
    format!(
        "{method} {path} HTTP/1.1\r\nhost: localhost\r\nconnection: close\r\ncontent-type: application/json\r\ncontent-length: {}\r\n\r\n{body}",
        body.len()
    )
    .into_bytes()
}

pub fn parse_reply(raw: &[u8]) -> Reply {
    let text = String::from_utf8_lossy(raw).to_string();
    let (head, body) = text.split_once("\r\n\r\n").expect("a reply with headers");
    let status = head.split(' ').nth(1).unwrap().parse().unwrap();
    let body = if head
        .to_ascii_lowercase()
        .contains("transfer-encoding: chunked")
    {
        dechunk(body)
    } else {
        body.to_string()
    };
    Reply {
        status,
        headers: head.to_string(),
        body,
    }
}

pub fn dechunk(mut s: &str) -> String {
    let mut out = String::new();
    while let Some((size, rest)) = s.split_once("\r\n") {
        let n = usize::from_str_radix(size.trim(), 16).unwrap_or(0);
        if n == 0 {
            break;
        }
        out.push_str(&rest[..n]);
        s = &rest[n + 2..];
    }
    out
}

/// `POST path` with a JSON body.
pub async fn post(addr: SocketAddr, path: &str, body: Value) -> Reply {
    call(addr, "POST", path, Some(body)).await
}

pub async fn call(addr: SocketAddr, method: &str, path: &str, body: Option<Value>) -> Reply {
    let mut stream = TcpStream::connect(addr).await.unwrap();
    stream
        .write_all(&request_bytes(method, path, body.as_ref()))
        .await
        .unwrap();
    let mut raw = Vec::new();
    tokio::time::timeout(Duration::from_secs(60), stream.read_to_end(&mut raw))
        .await
        .expect("reply within 60 s")
        .unwrap();
    parse_reply(&raw)
}

pub fn run_body(toml: &str, methods: &[&str], realtime: bool) -> Value {
    json!({ "toml": toml, "file": "ch2.8.toml", "methods": methods, "realtime": realtime })
}

/// The SSE events of a stream body, as (name, data).
pub fn events(body: &str) -> Vec<(String, Value)> {
    body.split("\n\n")
        .filter_map(|block| {
            let mut name = None;
            let mut data = None;
            for line in block.lines() {
                if let Some(n) = line.strip_prefix("event:") {
                    name = Some(n.trim().to_string());
                } else if let Some(d) = line.strip_prefix("data:") {
                    data = Some(serde_json::from_str(d.trim()).unwrap());
                }
            }
            Some((name?, data?))
        })
        .collect()
}

/// A request as a browser sends it: the connection stays open after the reply.
pub fn keep_alive_request(method: &str, path: &str, body: &Value) -> Vec<u8> {
    let body = body.to_string();
    format!(
        "{method} {path} HTTP/1.1\r\nhost: localhost\r\ncontent-type: application/json\r\ncontent-length: {}\r\n\r\n{body}",
        body.len()
    )
    .into_bytes()
}

/// Reads from `stream` until what was read contains `needle`; what was read.
pub async fn read_until(stream: &mut TcpStream, needle: &str, within: Duration) -> String {
    let mut seen = Vec::new();
    let mut buf = [0u8; 4096];
    let deadline = tokio::time::Instant::now() + within;
    while !String::from_utf8_lossy(&seen).contains(needle) {
        let n = tokio::time::timeout_at(deadline, stream.read(&mut buf))
            .await
            .unwrap_or_else(|_| {
                panic!(
                    "no {needle:?} within {within:?}: {}",
                    String::from_utf8_lossy(&seen)
                )
            })
            .unwrap();
        assert!(n > 0, "closed early: {}", String::from_utf8_lossy(&seen));
        seen.extend_from_slice(&buf[..n]);
    }
    String::from_utf8_lossy(&seen).to_string()
}

/// `runs_in_progress` of `/api/limits`.
pub async fn runs_in_progress(addr: SocketAddr) -> u64 {
    call(addr, "GET", "/api/limits", None).await.json()["runs_in_progress"]
        .as_u64()
        .unwrap()
}

/// Writes `bytes` and returns the stream (for requests whose reply is read later).
pub async fn send(addr: SocketAddr, bytes: &[u8]) -> TcpStream {
    let mut stream = TcpStream::connect(addr).await.unwrap();
    stream.write_all(bytes).await.unwrap();
    stream
}
