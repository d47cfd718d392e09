//! The byte pipes under a link: a child process's stdin/stdout or a TCP socket, each served by a
//! reader thread (lines, bounded in length, delivered over a bounded channel so the link can wait
//! with a deadline) and a writer thread (so a plant that stops reading cannot block the loop).

use std::io::{self, BufRead, BufReader, Read, Write};
use std::net::{Shutdown, TcpStream, ToSocketAddrs};
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::thread;
use std::time::{Duration, Instant};

use crate::error::{LinkError, LinkFault};

/// Lines the reader may hold before it stops reading (bounds memory at this times the line limit).
const READ_QUEUE: usize = 64;
/// Messages the writer may hold before the link calls the plant stalled.
pub(crate) const WRITE_QUEUE: usize = 16;

/// Where the plant is.
#[derive(Debug, Clone, PartialEq)]
pub enum Endpoint {
    /// A child process speaking the protocol on its stdin and stdout.
    Command {
        /// The program and its arguments (no shell is involved).
        argv: Vec<String>,
        /// What becomes of the plant's stderr.
        stderr: Stderr,
    },
    /// A plant listening on TCP.
    Tcp {
        /// `HOST:PORT`; every address it resolves to is tried in turn.
        addr: String,
        /// How long each connection attempt may take.
        connect_timeout: Duration,
    },
}

/// What becomes of a child plant's stderr (its log; stdout is the protocol).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum Stderr {
    /// Passed through to smesc's own stderr. The default.
    #[default]
    Inherit,
    /// Discarded.
    Discard,
    /// Appended to this file (created if missing).
    Log(PathBuf),
}

impl Endpoint {
    /// A child process from a command line split into words as a POSIX shell would (quotes and
    /// backslashes; no variables, globs or pipes): `python3 "my plant.py" --fast`.
    ///
    /// # Errors
    /// [`LinkError::CommandLine`] for unbalanced quotes or an empty command.
    pub fn command_line(line: &str) -> Result<Endpoint, LinkError> {
        let bad = |reason: &str| LinkError::CommandLine {
            command: line.to_string(),
            reason: reason.to_string(),
        };
        let argv = shlex::split(line).ok_or_else(|| bad("unbalanced quotes or a trailing \\"))?;
        if argv.is_empty() {
            return Err(bad("the command is empty"));
        }
        Ok(Endpoint::Command {
            argv,
            stderr: Stderr::Inherit,
        })
    }

    /// A TCP plant at `HOST:PORT`, with a connect timeout of 5 s.
    pub fn tcp(addr: impl Into<String>) -> Endpoint {
        Endpoint::Tcp {
            addr: addr.into(),
            connect_timeout: Duration::from_secs(5),
        }
    }

    /// Sets where a child's stderr goes (no effect on TCP).
    #[must_use]
    pub fn with_stderr(mut self, to: Stderr) -> Endpoint {
        if let Endpoint::Command { stderr, .. } = &mut self {
            *stderr = to;
        }
        self
    }

    /// Sets the connect timeout (no effect on a child process).
    #[must_use]
    pub fn with_connect_timeout(mut self, timeout: Duration) -> Endpoint {
        if let Endpoint::Tcp {
            connect_timeout, ..
        } = &mut self
        {
            *connect_timeout = timeout;
        }
        self
    }

    /// A short description for messages: the command line or `tcp://HOST:PORT`.
    #[must_use]
    pub fn describe(&self) -> String {
        match self {
            Endpoint::Command { argv, .. } => {
                shlex::try_join(argv.iter().map(String::as_str)).unwrap_or_else(|_| argv.join(" "))
            }
            Endpoint::Tcp { addr, .. } => format!("tcp://{addr}"),
        }
    }
}

/// What the reader thread delivers.
#[derive(Debug)]
pub(crate) enum Event {
    /// One line, without its newline (and without a `\r` before it).
    Line(Vec<u8>),
    /// A line passed the limit after this many bytes; the rest of it is being discarded.
    TooLong(usize),
    /// End of the stream. A partial last line (no newline) is dropped.
    Eof,
    /// A read error; the stream is over.
    Error(String),
}

/// The plant's end: the process to reap or the socket to shut.
pub(crate) enum Peer {
    Child(Child),
    Tcp(TcpStream),
}

/// An open byte pipe to the plant, with its two threads.
pub(crate) struct Channel {
    pub(crate) events: Receiver<Event>,
    out: Option<SyncSender<String>>,
    write_error: Arc<Mutex<Option<String>>>,
    pub(crate) peer: Peer,
    /// Lines handed to the writer.
    queued: u64,
    /// Lines the writer has written and flushed without error.
    written: Arc<AtomicU64>,
}

/// Why a line could not be handed to the writer.
pub(crate) enum SendError {
    /// The writer's queue is full (the plant has not read what was sent before); the line back.
    Full(String),
    /// The writer has ended; its last error, if any.
    Closed(Option<String>),
}

impl Channel {
    /// Starts or reaches the plant. A set `interrupt` flag ends the wait for a TCP connection
    /// within [`POLL`]: the attempt goes on in a thread of its own until its timeout, and a
    /// connection it makes after that is closed at once.
    pub(crate) fn open(
        endpoint: &Endpoint,
        max_line: usize,
        interrupt: Option<&Arc<AtomicBool>>,
    ) -> Result<Channel, LinkError> {
        match endpoint {
            Endpoint::Command { argv, stderr } => spawn(argv, stderr, max_line),
            Endpoint::Tcp {
                addr,
                connect_timeout,
            } => {
                let Some(flag) = interrupt else {
                    return connect(addr, *connect_timeout, max_line);
                };
                let (done, result) = mpsc::channel();
                let (addr, timeout) = (addr.clone(), *connect_timeout);
                thread::Builder::new()
                    .name("smesc-link-connect".into())
                    .spawn(move || {
                        let _ = done.send(connect(&addr, timeout, max_line));
                    })
                    .map_err(|source| LinkError::Io {
                        context: "starting the connection's thread",
                        source,
                    })?;
                loop {
                    match result.recv_timeout(POLL) {
                        Ok(channel) => return channel,
                        Err(mpsc::RecvTimeoutError::Disconnected) => {
                            return Err(LinkError::Io {
                                context: "connecting",
                                source: io::Error::other("the connection's thread ended"),
                            })
                        }
                        Err(mpsc::RecvTimeoutError::Timeout) if flag.load(Ordering::SeqCst) => {
                            return Err(LinkError::Handshake {
                                stage: "connecting",
                                fault: LinkFault::Interrupted { seq: None },
                            })
                        }
                        Err(mpsc::RecvTimeoutError::Timeout) => {}
                    }
                }
            }
        }
    }

    /// Hands a line to the writer thread without blocking.
    pub(crate) fn send(&mut self, line: String) -> Result<(), SendError> {
        let Some(out) = &self.out else {
            return Err(SendError::Closed(None));
        };
        match out.try_send(line) {
            Ok(()) => {
                self.queued += 1;
                Ok(())
            }
            Err(TrySendError::Full(line)) => Err(SendError::Full(line)),
            Err(TrySendError::Disconnected(_)) => Err(SendError::Closed(
                self.write_error.lock().ok().and_then(|e| e.clone()),
            )),
        }
    }

    /// Whether every line handed to the writer has been written without error, waiting up to
    /// `wait` for the writer to catch up.
    pub(crate) fn flush_within(&self, wait: Duration) -> bool {
        let deadline = Instant::now() + wait;
        loop {
            if self.written.load(Ordering::SeqCst) >= self.queued {
                return true;
            }
            let failed = self.write_error.lock().map_or(true, |e| e.is_some());
            if failed || Instant::now() >= deadline {
                return false;
            }
            thread::sleep(Duration::from_millis(1));
        }
    }

    pub(crate) fn child_id(&self) -> Option<u32> {
        match &self.peer {
            Peer::Child(c) => Some(c.id()),
            Peer::Tcp(_) => None,
        }
    }

    /// The child's exit status if it exits within `wait` (polled every millisecond); `None` for
    /// TCP or a child still running.
    pub(crate) fn exit_within(&mut self, wait: Duration) -> Option<ExitStatus> {
        let Peer::Child(child) = &mut self.peer else {
            return None;
        };
        wait_exit(child, wait)
    }

    /// Ends the plant's input (EOF on its stdin, or the socket's write half shut), so a plant
    /// that follows the protocol leaves.
    pub(crate) fn close_output(&mut self) {
        // The writer thread owns the child's stdin: it drops it when its queue closes.
        self.out = None;
        if let Peer::Tcp(s) = &self.peer {
            let _ = s.shutdown(Shutdown::Write);
        }
    }

    /// Closes everything and, for a child, waits up to `grace` for it to exit by itself, then
    /// kills it. The child is reaped either way (unless the kernel does not let it die within a
    /// second of SIGKILL, which the link then gives up waiting for). Returns the exit status if
    /// the child exited by itself.
    pub(crate) fn shut(&mut self, grace: Duration) -> Option<ExitStatus> {
        self.close_output();
        match &mut self.peer {
            Peer::Tcp(s) => {
                let _ = s.shutdown(Shutdown::Both);
                None
            }
            Peer::Child(child) => {
                if let Some(status) = wait_exit(child, grace) {
                    return Some(status);
                }
                let _ = child.kill();
                wait_exit(child, Duration::from_secs(1));
                None
            }
        }
    }
}

fn wait_exit(child: &mut Child, wait: Duration) -> Option<ExitStatus> {
    let deadline = Instant::now() + wait;
    loop {
        match child.try_wait() {
            Ok(Some(status)) => return Some(status),
            Ok(None) => {}
            Err(_) => return None,
        }
        let now = Instant::now();
        if now >= deadline {
            return None;
        }
        thread::sleep((deadline - now).min(Duration::from_millis(1)));
    }
}

fn spawn(argv: &[String], stderr: &Stderr, max_line: usize) -> Result<Channel, LinkError> {
    let program = argv.first().cloned().unwrap_or_default();
    let spawn_error = |source| LinkError::Spawn {
        program: program.clone(),
        source,
    };
    let err = match stderr {
        Stderr::Inherit => Stdio::inherit(),
        Stderr::Discard => Stdio::null(),
        Stderr::Log(path) => std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map(Stdio::from)
            .map_err(|e| {
                spawn_error(io::Error::new(
                    e.kind(),
                    format!("the stderr log {}: {e}", path.display()),
                ))
            })?,
    };
    let mut command = Command::new(&program);
    command
        .args(&argv[1..])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(err);
    // The plant gets a process group of its own, so that a Ctrl-C at the terminal (which
    // signals the whole foreground group) reaches smesc alone: smesc then stops the plant with a
    // `stop` at the input it is to be left at, instead of the plant dying of the same signal
    // before it can be told.
    #[cfg(unix)]
    std::os::unix::process::CommandExt::process_group(&mut command, 0);
    let mut child = command.spawn().map_err(spawn_error)?;
    let (Some(stdin), Some(stdout)) = (child.stdin.take(), child.stdout.take()) else {
        let _ = child.kill();
        let _ = child.wait();
        return Err(spawn_error(io::Error::other("no pipes to the child")));
    };
    match start_threads(stdout, stdin, max_line) {
        Ok((events, out, write_error, written)) => Ok(Channel {
            events,
            out: Some(out),
            write_error,
            peer: Peer::Child(child),
            queued: 0,
            written,
        }),
        Err(e) => {
            let _ = child.kill();
            let _ = child.wait();
            Err(e)
        }
    }
}

/// The longest the wait for a TCP connection goes without looking at the interrupt flag.
const POLL: Duration = Duration::from_millis(20);

fn connect(addr: &str, timeout: Duration, max_line: usize) -> Result<Channel, LinkError> {
    let fail = |reason: String| LinkError::Connect {
        addr: addr.to_string(),
        reason,
    };
    if timeout.is_zero() {
        return Err(LinkError::Options {
            parameter: "connect_timeout",
            value: "0 s".into(),
            allowed: "greater than zero",
        });
    }
    let addrs: Vec<_> = addr
        .to_socket_addrs()
        .map_err(|e| fail(format!("not a reachable HOST:PORT ({e})")))?
        .collect();
    let mut last = String::from("the name resolves to no address");
    let mut stream = None;
    for a in &addrs {
        match TcpStream::connect_timeout(a, timeout) {
            Ok(s) => {
                stream = Some(s);
                break;
            }
            Err(e) => last = format!("{a}: {e}"),
        }
    }
    let stream = stream.ok_or_else(|| fail(last))?;
    // Small messages, one at a time: Nagle's algorithm would hold each for up to 40 ms.
    let _ = stream.set_nodelay(true);
    let clone = |s: &TcpStream| {
        s.try_clone().map_err(|source| LinkError::Io {
            context: "duplicating the socket",
            source,
        })
    };
    let (reader, writer) = (clone(&stream)?, clone(&stream)?);
    let (events, out, write_error, written) = start_threads(reader, writer, max_line)?;
    Ok(Channel {
        events,
        out: Some(out),
        write_error,
        peer: Peer::Tcp(stream),
        queued: 0,
        written,
    })
}

type Threads = (
    Receiver<Event>,
    SyncSender<String>,
    Arc<Mutex<Option<String>>>,
    Arc<AtomicU64>,
);

fn start_threads(
    reader: impl Read + Send + 'static,
    writer: impl Write + Send + 'static,
    max_line: usize,
) -> Result<Threads, LinkError> {
    let (event_tx, events) = mpsc::sync_channel(READ_QUEUE);
    let (out, out_rx) = mpsc::sync_channel::<String>(WRITE_QUEUE);
    let write_error = Arc::new(Mutex::new(None));
    let thread_error = |source| LinkError::Io {
        context: "starting a link thread",
        source,
    };
    // Neither thread is joined: each ends by itself when its pipe closes or the link is dropped
    // (the reader at EOF or when its channel is gone, the writer when its queue closes or a
    // write fails), and joining one blocked on a plant that misbehaves would hang.
    thread::Builder::new()
        .name("smesc-link-read".into())
        .spawn(move || read_lines(reader, max_line, &event_tx))
        .map_err(thread_error)?;
    let error_slot = Arc::clone(&write_error);
    let written = Arc::new(AtomicU64::new(0));
    let count = Arc::clone(&written);
    thread::Builder::new()
        .name("smesc-link-write".into())
        .spawn(move || write_lines(writer, &out_rx, &error_slot, &count))
        .map_err(thread_error)?;
    Ok((events, out, write_error, written))
}

fn write_lines(
    mut w: impl Write,
    queue: &Receiver<String>,
    error: &Mutex<Option<String>>,
    written: &AtomicU64,
) {
    while let Ok(line) = queue.recv() {
        if let Err(e) = w.write_all(line.as_bytes()).and_then(|()| w.flush()) {
            if let Ok(mut slot) = error.lock() {
                *slot = Some(e.to_string());
            }
            return;
        }
        written.fetch_add(1, Ordering::SeqCst);
    }
}

/// Splits a byte stream into lines of at most `max` bytes (without the newline), delivering
/// each as it completes. A longer line is reported once, as soon as it passes the limit, and its
/// remaining bytes are discarded as they arrive: memory stays bounded whatever the plant sends.
pub(crate) fn read_lines(r: impl Read, max: usize, tx: &SyncSender<Event>) {
    let mut reader = BufReader::with_capacity(16 * 1024, r);
    let mut line: Vec<u8> = Vec::new();
    // Whether the rest of the current line is being discarded.
    let mut discarding = false;
    loop {
        let buf = match reader.fill_buf() {
            Ok(buf) => buf,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
            Err(e) => {
                let _ = tx.send(Event::Error(e.to_string()));
                return;
            }
        };
        if buf.is_empty() {
            let _ = tx.send(Event::Eof);
            return;
        }
        let (chunk, complete) = match buf.iter().position(|&b| b == b'\n') {
            Some(i) => (&buf[..i], true),
            None => (buf, false),
        };
        let used = chunk.len() + usize::from(complete);
        let mut event = None;
        if discarding {
            discarding = !complete;
        } else if line.len() + chunk.len() > max + 1 {
            // One byte of slack: a `\r` before the newline does not count.
            event = Some(Event::TooLong(line.len() + chunk.len()));
            line.clear();
            discarding = !complete;
        } else {
            line.extend_from_slice(chunk);
            if complete {
                if line.last() == Some(&b'\r') {
                    line.pop();
                }
                event = Some(if line.len() > max {
                    let n = line.len();
                    line.clear();
                    Event::TooLong(n)
                } else {
                    Event::Line(std::mem::take(&mut line))
                });
            }
        }
        reader.consume(used);
        if let Some(event) = event {
            if tx.send(event).is_err() {
                return;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A reader that hands out its bytes in pieces of `step`, as a pipe might.
    struct Chunked {
        data: Vec<u8>,
        at: usize,
        step: usize,
    }

    impl Read for Chunked {
        fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
            let n = self.step.min(buf.len()).min(self.data.len() - self.at);
            buf[..n].copy_from_slice(&self.data[self.at..self.at + n]);
            self.at += n;
            Ok(n)
        }
    }

    fn events(data: &[u8], max: usize, step: usize) -> Vec<String> {
        let (tx, rx) = mpsc::sync_channel(1000);
        let r = Chunked {
            data: data.to_vec(),
            at: 0,
            step,
        };
        read_lines(r, max, &tx);
        drop(tx);
        rx.iter()
            .map(|e| match e {
                Event::Line(l) => format!("line {}", String::from_utf8_lossy(&l)),
                Event::TooLong(n) => format!("too long {n}"),
                Event::Eof => "eof".into(),
                Event::Error(e) => format!("error {e}"),
            })
            .collect()
    }

    #[test]
    fn lines_arrive_whole_whatever_the_chunking() {
        let data = b"{\"a\":1}\r\n\nsecond\nlast without newline";
        for step in [1, 2, 3, 7, 1000] {
            assert_eq!(
                events(data, 64, step),
                ["line {\"a\":1}", "line ", "line second", "eof"],
                "step {step}"
            );
        }
    }

    #[test]
    fn a_long_line_is_reported_once_and_skipped() {
        let max = 10;
        let mut data = b"short\n".to_vec();
        data.extend(vec![b'x'; 10_000]);
        data.extend(b"\nafter\n");
        // Exactly at the limit is accepted; one more is not.
        data.extend(b"0123456789\n0123456789a\nend\n");
        for step in [1, 5, 4096] {
            let got = events(&data, max, step);
            assert_eq!(got[0], "line short", "step {step}");
            // Reported as soon as it passes the limit: after at least max + 1 bytes, and no
            // later than one read beyond it.
            let n: usize = got[1].strip_prefix("too long ").unwrap().parse().unwrap();
            assert!(n > max && n <= max + step.max(max), "step {step}: {n}");
            assert_eq!(
                got[2..],
                [
                    "line after",
                    "line 0123456789",
                    &format!("too long {}", max + 1),
                    "line end",
                    "eof"
                ],
                "step {step}"
            );
        }
    }

    #[test]
    fn a_dropped_receiver_ends_the_reader() {
        let (tx, rx) = mpsc::sync_channel(1);
        drop(rx);
        // An endless stream of lines: the reader must return once nobody listens.
        let endless = io::repeat(b'\n');
        read_lines(endless, 10, &tx);
    }

    #[test]
    fn command_lines_split_like_a_shell() {
        let Endpoint::Command { argv, .. } =
            Endpoint::command_line(r#"python3 "my plant.py" --gain 'a b' c\ d"#).unwrap()
        else {
            panic!("not a command")
        };
        assert_eq!(argv, ["python3", "my plant.py", "--gain", "a b", "c d"]);
        for bad in ["", "   ", "python3 'unclosed"] {
            let e = Endpoint::command_line(bad).unwrap_err();
            assert!(matches!(e, LinkError::CommandLine { .. }), "{bad}: {e}");
        }
    }
}
