//! The connections: accepting them under a cap, HTTP/1 on each with the read and write
//! timeouts, and the eviction that keeps slow or idle clients from crowding out the others.
//!
//! At the cap, a new connection closes the oldest one that is not being served: one still
//! sending its request (headers or body) or idle between requests. A connection is being served
//! from the moment its request has been read in full until its reply has gone out (a live run
//! streams for as long as it runs); when every open connection is, the new one gets a 503 and
//! is closed.

use std::collections::BTreeMap;
use std::io::ErrorKind;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use axum::body::Body;
use axum::extract::Request;
use axum::Router;
use futures_util::StreamExt;
use hyper::body::Incoming;
use hyper_util::rt::{TokioIo, TokioTimer};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::Notify;
use tokio_io_timeout::TimeoutStream;
use tower::ServiceExt;

use crate::error::WebError;

#[derive(Clone, Copy, Debug)]
pub(crate) struct NetOptions {
    pub(crate) max_connections: usize,
    pub(crate) read_timeout: Duration,
    pub(crate) write_timeout: Duration,
}

/// One open connection, as the table of open connections and its requests see it.
#[derive(Default)]
struct Conn {
    /// Requests read in full whose replies have not gone out yet.
    serving: AtomicUsize,
    /// Told when the connection is evicted.
    close: Notify,
}

/// The open connections, oldest first.
struct Table {
    max: usize,
    open: Mutex<(u64, BTreeMap<u64, Arc<Conn>>)>,
}

/// A connection's place in the table, given up when the connection ends.
struct Slot {
    id: u64,
    conn: Arc<Conn>,
    table: Arc<Table>,
}

impl Drop for Slot {
    fn drop(&mut self) {
        let mut open = self.table.open.lock().unwrap_or_else(|p| p.into_inner());
        open.1.remove(&self.id);
    }
}

impl Table {
    /// A slot for a new connection, closing the oldest one not being served if the table is
    /// full; `None` when every open connection is being served.
    fn admit(self: &Arc<Self>) -> Option<Slot> {
        let mut guard = self.open.lock().unwrap_or_else(|p| p.into_inner());
        let (next, open) = &mut *guard;
        if open.len() >= self.max {
            let idle = open
                .iter()
                .find(|(_, c)| c.serving.load(Ordering::Acquire) == 0)
                .map(|(id, _)| *id)?;
            if let Some(old) = open.remove(&idle) {
                old.close.notify_one();
            }
        }
        let id = *next;
        *next += 1;
        let conn = Arc::new(Conn::default());
        open.insert(id, Arc::clone(&conn));
        Some(Slot {
            id,
            conn,
            table: Arc::clone(self),
        })
    }
}

/// Handed to every request in its extensions, so that the body layer can mark the connection
/// as being served once the request is read.
#[derive(Clone)]
pub(crate) struct ConnHandle(Arc<Conn>);

impl ConnHandle {
    /// Marks the connection as being served until the guard is dropped.
    pub(crate) fn serving(&self) -> Serving {
        self.0.serving.fetch_add(1, Ordering::AcqRel);
        Serving(Arc::clone(&self.0))
    }
}

/// The connection is being served while this lives.
pub(crate) struct Serving(Arc<Conn>);

impl Drop for Serving {
    fn drop(&mut self) {
        self.0.serving.fetch_sub(1, Ordering::AcqRel);
    }
}

impl Serving {
    /// The reply's body, holding the mark until it has been sent (or dropped).
    pub(crate) fn hold_until_sent(self, body: Body) -> Body {
        Body::from_stream(body.into_data_stream().map(move |chunk| {
            let _held = &self;
            chunk
        }))
    }
}

/// The reply to a connection beyond the cap when no other can be closed.
fn full_reply() -> Vec<u8> {
    let body = r#"{"error":"the server is busy: every connection it takes is being served; try again","key":null}"#;
    format!(
        "HTTP/1.1 503 Service Unavailable\r\ncontent-type: application/json\r\nconnection: close\r\ncontent-length: {}\r\n\r\n{body}",
        body.len()
    )
    .into_bytes()
}

/// Accepts connections until the listening socket fails.
pub(crate) async fn serve(
    listener: TcpListener,
    app: Router,
    opts: NetOptions,
) -> Result<(), WebError> {
    let table = Arc::new(Table {
        max: opts.max_connections,
        open: Mutex::new((0, BTreeMap::new())),
    });
    loop {
        let stream = match listener.accept().await {
            Ok((stream, _)) => stream,
            // The client gave up before it was accepted.
            Err(e) if is_connection_error(&e) => continue,
            // Out of file descriptors or memory: wait for connections to close.
            Err(e) if is_resource_error(&e) => {
                tokio::time::sleep(Duration::from_millis(50)).await;
                continue;
            }
            Err(e) => return Err(WebError::Serve(e)),
        };
        let _ = stream.set_nodelay(true);
        match table.admit() {
            Some(slot) => {
                tokio::spawn(connection(stream, app.clone(), slot, opts));
            }
            None => {
                tokio::spawn(refuse(stream));
            }
        }
    }
}

/// Answers 503 and closes, reading what the client sent meanwhile (for at most 100 ms) so that
/// the close is not a reset that could lose the answer.
async fn refuse(mut stream: TcpStream) {
    let _ = tokio::time::timeout(Duration::from_millis(100), async {
        stream.write_all(&full_reply()).await?;
        stream.shutdown().await?;
        let mut sink = [0u8; 1024];
        while stream.read(&mut sink).await? > 0 {}
        Ok::<_, std::io::Error>(())
    })
    .await;
}

fn is_connection_error(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        ErrorKind::ConnectionRefused | ErrorKind::ConnectionAborted | ErrorKind::ConnectionReset
    )
}

fn is_resource_error(e: &std::io::Error) -> bool {
    // ENOMEM, ENFILE, EMFILE and ENOBUFS (Linux numbers) have no stable ErrorKind of their own.
    e.kind() == ErrorKind::OutOfMemory
        || e.raw_os_error()
            .is_some_and(|code| [12, 23, 24, 105].contains(&code))
}

/// HTTP/1 on one connection until it ends or is evicted.
async fn connection(stream: TcpStream, app: Router, slot: Slot, opts: NetOptions) {
    // Reads get no timeout here: the header timeout is hyper's, the body's is the body layer's,
    // and a client reading a live run sends nothing for as long as the run lasts.
    let mut io = TimeoutStream::new(stream);
    io.set_write_timeout(Some(opts.write_timeout));
    let io = TokioIo::new(Box::pin(io));
    let handle = ConnHandle(Arc::clone(&slot.conn));
    let service = hyper::service::service_fn(move |mut req: Request<Incoming>| {
        req.extensions_mut().insert(handle.clone());
        let app = app.clone();
        // The router never fails (its error type is `Infallible`).
        async move { app.oneshot(req.map(Body::new)).await }
    });
    let conn = hyper::server::conn::http1::Builder::new()
        .timer(TokioTimer::new())
        .header_read_timeout(opts.read_timeout)
        .serve_connection(io, service);
    tokio::select! {
        _ = conn => {}
        () = slot.conn.close.notified() => {}
    }
    drop(slot);
}
