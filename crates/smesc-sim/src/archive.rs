//! A history of runs on disk: an archive root holds one folder per run, each what
//! `smesc run --out DIR` or `smesc loop --out DIR` writes (`summary.json`, `trace.csv` or
//! `trace.parquet`, `scenario.toml`; a loop's `faults.csv` and `checkpoint.json`), named so that
//! the names sort by time: `YYYYMMDDTHHMMSSZ-<scenario>-<method>-<id>`.
//!
//! [`Archive::new_run`] makes a folder for a run that is starting; [`Archive::list`] reads what
//! the folders say, newest first. A folder that cannot be read as a run (no summary, a summary
//! that is not JSON or was cut short, no trace) is listed as [`Status::Damaged`] with the reason:
//! one bad folder never fails the listing. The work is bounded: at most
//! [`MAX_FOLDERS_SCANNED`] names are looked at, at most [`MAX_LIST_ENTRIES`] folders read per
//! call, and at most [`MAX_SUMMARY_BYTES`] of each summary.

use std::fs::{self, File};
use std::io::{self, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{SystemTime, UNIX_EPOCH};

use serde::Serialize;
use serde_json::Value;

use crate::methods::Method;
use crate::report::Trace;

pub use crate::folder::{SUMMARY_FILE, TRACE_FILE, TRACE_PARQUET_FILE};
/// The scenario a run ran, as edited, its overrides applied.
pub const SCENARIO_FILE: &str = "scenario.toml";
/// A loop's faults, one row per failed sample.
pub const FAULTS_FILE: &str = "faults.csv";
/// A loop's checkpoint, which `smesc loop --resume DIR` continues from.
pub const CHECKPOINT_FILE: &str = "checkpoint.json";
/// Present while a run made by [`Archive::new_run`] is being written; it holds the writer's
/// process id.
pub const RUNNING_FILE: &str = ".running";

/// At most this many run folders are read by one [`Archive::list`] call (the newest).
pub const MAX_LIST_ENTRIES: usize = 1000;
/// At most this many names of the root are looked at by one listing; past them the listing
/// says how many it left out.
pub const MAX_FOLDERS_SCANNED: usize = 100_000;
/// At most this many bytes of a `summary.json` are read; a larger one is damaged.
pub const MAX_SUMMARY_BYTES: u64 = 1 << 20;
/// The archive `smesc serve` keeps its runs in, and `smesc runs` lists, unless told otherwise.
pub const DEFAULT_SERVE_ARCHIVE: &str = "out/serve-archive";

/// An archive that cannot be opened, or a run folder that cannot be made or found.
#[derive(Debug, thiserror::Error)]
pub enum ArchiveError {
    /// The root is missing or not a folder.
    #[error("{}: not a folder of runs", .0.display())]
    NotAFolder(PathBuf),
    /// A file system operation failed.
    #[error("{}: {source}", .path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The system's reason.
        #[source]
        source: io::Error,
    },
    /// No run of that id in the archive (or an id that is not a plain folder name).
    #[error("no run {0:?} in the archive")]
    NoRun(String),
}

impl ArchiveError {
    fn io(path: &Path, source: io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    /// Whether the error is about what the caller named (a root that is not a folder, an
    /// unknown run) rather than the machine.
    #[must_use]
    pub fn is_input(&self) -> bool {
        !matches!(self, Self::Io { .. })
    }
}

/// Whether a run was simulated or ran on a real plant (`smesc loop`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    /// A simulation (`smesc run`, `smesc serve`).
    Sim,
    /// A live plant (`smesc loop`).
    Loop,
}

/// What state a run folder is in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// Its summary and its trace are there.
    Complete,
    /// Its writer is still at work.
    Running,
    /// It cannot be read as a run: [`RunEntry::reason`] says why.
    Damaged,
}

impl Status {
    /// The word: `complete`, `running`, `damaged`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Complete => "complete",
            Self::Running => "running",
            Self::Damaged => "damaged",
        }
    }
}

/// One run folder as the listing reads it. The fields a damaged folder does not give are
/// `None`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunEntry {
    /// The folder's name, which [`Archive::get`] takes.
    pub id: String,
    /// The folder.
    pub path: PathBuf,
    /// When the run started, `YYYY-MM-DDTHH:MM:SSZ` (from the folder's name; else the time
    /// the folder was last changed).
    pub when: Option<String>,
    /// `sim` or `loop`.
    pub kind: Kind,
    /// The scenario's name.
    pub scenario: Option<String>,
    /// The plant: its kind for a simulation (`static`, `pv`, ...), the plant's own name or
    /// its endpoint for a loop.
    pub plant: Option<String>,
    /// The controller method.
    pub method: Option<String>,
    /// Why the run ended (`end`, `cancelled`, `diverged`, a loop's stop kinds).
    pub stop_reason: Option<String>,
    /// The best measurement (a loop's `best_y`; a simulation's `y_final`).
    pub best_y: Option<f64>,
    /// The objective at the end.
    pub y_final: Option<f64>,
    /// Steps simulated, or a loop's controller steps.
    pub steps: Option<u64>,
    /// A loop's samples asked of the plant.
    pub samples: Option<u64>,
    /// Simulated (or run) time, s.
    pub t_end: Option<f64>,
    /// `complete`, `running` or `damaged`.
    pub status: Status,
    /// Why the folder is damaged.
    pub reason: Option<String>,
    /// The trace's file name, when there is one.
    pub trace: Option<String>,
    /// Whether the folder holds the scenario it ran.
    pub has_scenario: bool,
    /// A loop's checkpoint, to resume from.
    pub checkpoint: Option<PathBuf>,
}

impl RunEntry {
    /// The summary's path (it may be missing).
    #[must_use]
    pub fn summary_path(&self) -> PathBuf {
        self.path.join(SUMMARY_FILE)
    }

    /// The trace's path, when there is a trace.
    #[must_use]
    pub fn trace_path(&self) -> Option<PathBuf> {
        self.trace.as_ref().map(|t| self.path.join(t))
    }

    /// The scenario's path, when there is one.
    #[must_use]
    pub fn scenario_path(&self) -> Option<PathBuf> {
        self.has_scenario.then(|| self.path.join(SCENARIO_FILE))
    }
}

/// One listing: the entries read, newest first, and what was left out.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Listing {
    /// The run folders read.
    pub entries: Vec<RunEntry>,
    /// Run folders there were beyond the cap (older than the last entry, or past the names
    /// scanned).
    pub left_off: usize,
}

/// A root folder of runs.
#[derive(Clone, Debug)]
pub struct Archive {
    root: PathBuf,
}

impl Archive {
    /// The archive at `root`, which must be a folder.
    ///
    /// # Errors
    /// [`ArchiveError::NotAFolder`] when `root` is missing or not a folder.
    pub fn open(root: impl Into<PathBuf>) -> Result<Self, ArchiveError> {
        let root = root.into();
        if !root.is_dir() {
            return Err(ArchiveError::NotAFolder(root));
        }
        Ok(Self { root })
    }

    /// The archive at `root`, made (with its parents) when missing.
    ///
    /// # Errors
    /// [`ArchiveError::NotAFolder`] when `root` names something that is not a folder,
    /// [`ArchiveError::Io`] when it cannot be made.
    pub fn create(root: impl Into<PathBuf>) -> Result<Self, ArchiveError> {
        let root = root.into();
        if root.exists() && !root.is_dir() {
            return Err(ArchiveError::NotAFolder(root));
        }
        fs::create_dir_all(&root).map_err(|e| ArchiveError::io(&root, e))?;
        Self::open(root)
    }

    /// The root folder.
    #[must_use]
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Makes the folder of a run of `method` on `scenario` starting `when`, named
    /// `YYYYMMDDTHHMMSSZ-<scenario>-<method>-<id>` (the scenario's name made safe for a file
    /// name). The folder appears whole: it is made under a hidden name, given its
    /// [`RUNNING_FILE`], then renamed, so a listing never sees it half made; until
    /// [`RunDir::finish`] (or the [`RunDir`] is dropped) it is listed as running.
    ///
    /// # Errors
    /// [`ArchiveError::Io`] when the folder cannot be made.
    pub fn new_run(
        &self,
        when: SystemTime,
        scenario: &str,
        method: &str,
    ) -> Result<RunDir, ArchiveError> {
        let stamp = stamp(when);
        for _ in 0..16 {
            let id = format!(
                "{stamp}-{}-{}-{}",
                name_part(scenario),
                name_part(method),
                short_id()
            );
            let path = self.root.join(&id);
            if path.exists() {
                continue;
            }
            let temp = self.root.join(format!(".new-{id}"));
            fs::create_dir(&temp).map_err(|e| ArchiveError::io(&temp, e))?;
            let made = fs::write(temp.join(RUNNING_FILE), format!("{}\n", std::process::id()))
                .and_then(|()| {
                    if path.exists() {
                        Err(io::Error::new(io::ErrorKind::AlreadyExists, "taken"))
                    } else {
                        fs::rename(&temp, &path)
                    }
                });
            match made {
                Ok(()) => {
                    return Ok(RunDir {
                        id,
                        path,
                        done: false,
                    })
                }
                Err(e) => {
                    let _ = fs::remove_dir_all(&temp);
                    if e.kind() != io::ErrorKind::AlreadyExists {
                        return Err(ArchiveError::io(&path, e));
                    }
                }
            }
        }
        Err(ArchiveError::io(
            &self.root,
            io::Error::new(io::ErrorKind::AlreadyExists, "no free run folder name"),
        ))
    }

    /// The newest [`MAX_LIST_ENTRIES`] runs, newest first.
    ///
    /// # Errors
    /// [`ArchiveError::Io`] when the root itself cannot be read; a folder in it that cannot is
    /// a damaged entry.
    pub fn list(&self) -> Result<Vec<RunEntry>, ArchiveError> {
        Ok(self.list_at_most(MAX_LIST_ENTRIES)?.entries)
    }

    /// The newest `limit` runs (at most [`MAX_LIST_ENTRIES`]), newest first, and how many were
    /// left out.
    ///
    /// # Errors
    /// As [`Archive::list`].
    pub fn list_at_most(&self, limit: usize) -> Result<Listing, ArchiveError> {
        let limit = limit.min(MAX_LIST_ENTRIES);
        let read = fs::read_dir(&self.root).map_err(|e| ArchiveError::io(&self.root, e))?;
        let mut names = Vec::new();
        let mut left_off = 0;
        for (i, item) in read.enumerate() {
            if i >= MAX_FOLDERS_SCANNED {
                left_off += 1;
                continue;
            }
            let Ok(item) = item else { continue };
            let Ok(name) = item.file_name().into_string() else {
                continue;
            };
            if name.starts_with('.') || !item.file_type().is_ok_and(|t| t.is_dir()) {
                continue;
            }
            names.push(name);
        }
        names.sort_unstable_by(|a, b| b.cmp(a));
        left_off += names.len().saturating_sub(limit);
        names.truncate(limit);
        let entries = names.into_iter().map(|n| self.read_entry(n)).collect();
        Ok(Listing { entries, left_off })
    }

    /// The run of folder `id`.
    ///
    /// # Errors
    /// [`ArchiveError::NoRun`] when `id` is not the name of a run folder of the root (a path,
    /// a hidden name, a file).
    pub fn get(&self, id: &str) -> Result<RunEntry, ArchiveError> {
        let plain = !id.is_empty()
            && !id.starts_with('.')
            && !id.contains(['/', '\\', '\0'])
            && id.len() <= 255;
        if !plain || !self.root.join(id).is_dir() {
            return Err(ArchiveError::NoRun(id.to_string()));
        }
        Ok(self.read_entry(id.to_string()))
    }

    fn read_entry(&self, id: String) -> RunEntry {
        let path = self.root.join(&id);
        let has = |f: &str| path.join(f).is_file();
        let trace = [TRACE_FILE, TRACE_PARQUET_FILE]
            .into_iter()
            .find(|f| has(f))
            .map(str::to_string);
        let checkpoint = has(CHECKPOINT_FILE).then(|| path.join(CHECKPOINT_FILE));
        let from_name = NameParts::of(&id);
        let when = from_name
            .as_ref()
            .map(|p| p.when.clone())
            .or_else(|| modified(&path));
        let mut entry = RunEntry {
            kind: if checkpoint.is_some() || has(FAULTS_FILE) {
                Kind::Loop
            } else {
                Kind::Sim
            },
            scenario: from_name.as_ref().map(|p| p.scenario.clone()),
            method: from_name.and_then(|p| p.method),
            when,
            plant: None,
            stop_reason: None,
            best_y: None,
            y_final: None,
            steps: None,
            samples: None,
            t_end: None,
            status: Status::Complete,
            reason: None,
            has_scenario: has(SCENARIO_FILE),
            trace,
            checkpoint,
            path,
            id,
        };
        let running = writer_alive(&entry.path.join(RUNNING_FILE));
        let summary = read_summary(&entry.summary_path());
        if let Ok(s) = &summary {
            entry.fill(s);
        }
        let damage = match (running, summary) {
            (Some(Ok(())), _) => {
                entry.status = Status::Running;
                None
            }
            (Some(Err(gone)), Err(_)) => Some(gone),
            (_, Err(why)) => Some(why),
            (_, Ok(_)) => entry
                .trace_path()
                .map_or_else(
                    || Err(format!("no {TRACE_FILE} or {TRACE_PARQUET_FILE}")),
                    |t| check_trace(&t),
                )
                .err(),
        };
        if let Some(reason) = damage {
            entry.status = Status::Damaged;
            entry.reason = Some(reason);
        }
        entry
    }
}

impl RunEntry {
    /// The listing's fields from a summary (a simulation's, or a loop's with its `loop`
    /// object).
    fn fill(&mut self, s: &Value) {
        let text = |v: &Value| v.as_str().map(str::to_string);
        let lp = s.get("loop").filter(|l| l.is_object());
        if lp.is_some() {
            self.kind = Kind::Loop;
        }
        self.scenario = s.get("name").and_then(text).or(self.scenario.take());
        self.method = s.get("method").and_then(text).or(self.method.take());
        self.stop_reason = s.get("stop_reason").and_then(text);
        self.y_final = s.get("y_final").and_then(Value::as_f64);
        self.steps = s.get("steps").and_then(Value::as_u64);
        self.t_end = s.get("t_end").and_then(Value::as_f64);
        match lp {
            Some(l) => {
                self.plant = l
                    .get("plant_name")
                    .and_then(text)
                    .or_else(|| l.get("endpoint").and_then(text));
                self.best_y = l.get("best_y").and_then(Value::as_f64);
                self.samples = l.get("samples").and_then(Value::as_u64);
            }
            None => {
                self.plant = s.get("plant").and_then(text);
                self.best_y = self.y_final;
            }
        }
    }
}

/// The summary as JSON, or why it cannot be read.
fn read_summary(path: &Path) -> Result<Value, String> {
    let file = match File::open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == io::ErrorKind::NotFound => {
            return Err(format!("no {SUMMARY_FILE}"));
        }
        Err(e) => return Err(format!("{SUMMARY_FILE}: cannot be read: {e}")),
    };
    if !file.metadata().is_ok_and(|m| m.is_file()) {
        return Err(format!("{SUMMARY_FILE}: not a file"));
    }
    let mut bytes = Vec::new();
    file.take(MAX_SUMMARY_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| format!("{SUMMARY_FILE}: cannot be read: {e}"))?;
    if bytes.len() as u64 > MAX_SUMMARY_BYTES {
        return Err(format!(
            "{SUMMARY_FILE}: larger than {MAX_SUMMARY_BYTES} bytes, not read"
        ));
    }
    let value: Value = serde_json::from_slice(&bytes)
        .map_err(|e| format!("{SUMMARY_FILE}: not valid JSON (cut short?): {e}"))?;
    if !value.is_object() {
        return Err(format!("{SUMMARY_FILE}: not a JSON object"));
    }
    for key in ["name", "method", "steps", "stop_reason"] {
        if value.get(key).is_none() {
            return Err(format!("{SUMMARY_FILE}: no `{key}`: not a run's summary"));
        }
    }
    Ok(value)
}

/// Whether a trace looks whole, from its ends only (a trace may be gigabytes): a CSV ends with
/// a line break, a Parquet file with its magic bytes.
fn check_trace(path: &Path) -> Result<(), String> {
    let name = path
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let mut file = File::open(path).map_err(|e| format!("{name}: cannot be read: {e}"))?;
    let len = file
        .metadata()
        .map_err(|e| format!("{name}: cannot be read: {e}"))?
        .len();
    let parquet = name.ends_with(".parquet");
    let tail = if parquet { 4 } else { 1 };
    if len < tail {
        return Err(format!("{name}: empty"));
    }
    let mut end = vec![0u8; tail as usize];
    file.seek(SeekFrom::End(-(tail as i64)))
        .and_then(|_| file.read_exact(&mut end))
        .map_err(|e| format!("{name}: cannot be read: {e}"))?;
    if parquet && end != b"PAR1" {
        return Err(format!("{name}: cut short (no Parquet footer)"));
    }
    if !parquet && end != b"\n" {
        return Err(format!("{name}: cut short (its last line is not whole)"));
    }
    Ok(())
}

/// `None` when there is no marker; `Some(Ok)` when its writer may still be at work;
/// `Some(Err)` when its process is known to be gone.
fn writer_alive(marker: &Path) -> Option<Result<(), String>> {
    let text = fs::read_to_string(marker).ok()?;
    let Ok(pid) = text.trim().parse::<u32>() else {
        return Some(Ok(()));
    };
    if pid == std::process::id() {
        return Some(Ok(()));
    }
    // Where the system lists its processes, a writer that is not listed is gone.
    let procs = Path::new("/proc");
    if procs.join("self").exists() && !procs.join(pid.to_string()).exists() {
        return Some(Err(format!(
            "not finished: its writer (process {pid}) is gone"
        )));
    }
    Some(Ok(()))
}

fn modified(path: &Path) -> Option<String> {
    let t = fs::metadata(path).and_then(|m| m.modified()).ok()?;
    Some(iso(t))
}

/// A folder being written by a run; made by [`Archive::new_run`].
#[derive(Debug)]
pub struct RunDir {
    id: String,
    path: PathBuf,
    done: bool,
}

impl RunDir {
    /// The folder's name, the run's id in the archive.
    #[must_use]
    pub fn id(&self) -> &str {
        &self.id
    }

    /// The folder.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes `scenario.toml` (whole or not at all).
    ///
    /// # Errors
    /// [`ArchiveError::Io`] when it cannot be written.
    pub fn write_scenario(&self, text: &str) -> Result<PathBuf, ArchiveError> {
        self.write_whole(SCENARIO_FILE, |w| w.write_all(text.as_bytes()))
    }

    /// Writes `summary.json` (whole or not at all), pretty-printed as `smesc run` writes it.
    ///
    /// # Errors
    /// [`ArchiveError::Io`] when it cannot be written.
    pub fn write_summary(&self, summary: &impl Serialize) -> Result<PathBuf, ArchiveError> {
        self.write_whole(SUMMARY_FILE, |w| crate::folder::summary_json(w, summary))
    }

    /// Writes `trace.csv` (whole or not at all).
    ///
    /// # Errors
    /// [`ArchiveError::Io`] when it cannot be written.
    pub fn write_trace(&self, trace: &Trace) -> Result<PathBuf, ArchiveError> {
        self.write_whole(TRACE_FILE, |w| trace.write_csv(w))
    }

    /// Writes `name` through a hidden file renamed into place when whole.
    fn write_whole(
        &self,
        name: &str,
        write: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>,
    ) -> Result<PathBuf, ArchiveError> {
        let path = self.path.join(name);
        let temp = self.path.join(format!(".{name}.part"));
        let result = File::create(&temp).and_then(|f| {
            let mut w = BufWriter::with_capacity(1 << 16, f);
            write(&mut w)?;
            w.into_inner()
                .map_err(io::IntoInnerError::into_error)?
                .sync_all()?;
            fs::rename(&temp, &path)
        });
        result.map_err(|e| {
            let _ = fs::remove_file(&temp);
            ArchiveError::io(&path, e)
        })?;
        Ok(path)
    }

    /// The run is written: it is listed as what its files say from now on.
    pub fn finish(mut self) {
        self.done = true;
        let _ = fs::remove_file(self.path.join(RUNNING_FILE));
    }

    /// The run did not happen (it could not start): its folder is removed.
    pub fn discard(mut self) {
        self.done = true;
        let _ = fs::remove_dir_all(&self.path);
    }
}

impl Drop for RunDir {
    fn drop(&mut self) {
        if !self.done {
            let _ = fs::remove_file(self.path.join(RUNNING_FILE));
        }
    }
}

/// What a folder's name says: `YYYYMMDDTHHMMSSZ-<scenario>-<method>-<id>`.
struct NameParts {
    when: String,
    scenario: String,
    method: Option<String>,
}

impl NameParts {
    fn of(name: &str) -> Option<Self> {
        let b = name.as_bytes();
        let digits =
            |r: std::ops::Range<usize>| b.get(r).is_some_and(|s| s.iter().all(u8::is_ascii_digit));
        if !(digits(0..8) && b.get(8) == Some(&b'T') && digits(9..15) && b.get(15) == Some(&b'Z')) {
            return None;
        }
        let when = format!(
            "{}-{}-{}T{}:{}:{}Z",
            &name[0..4],
            &name[4..6],
            &name[6..8],
            &name[9..11],
            &name[11..13],
            &name[13..15]
        );
        let rest = name[16..].strip_prefix('-').unwrap_or(&name[16..]);
        // The id is the last part; the method, a registry word, ends what is before it.
        let body = rest.rsplit_once('-').map_or(rest, |(b, _)| b);
        let method = Method::ALL
            .iter()
            .map(|m| m.name())
            .filter(|m| body.ends_with(&format!("-{m}")))
            .max_by_key(|m| m.len());
        let scenario = match method {
            Some(m) => &body[..body.len() - m.len() - 1],
            None => body,
        };
        Some(Self {
            when,
            scenario: scenario.to_string(),
            method: method.map(str::to_string),
        })
    }
}

/// A part of a folder name: letters, digits, `.` and `_` kept, anything else `_`, at most 64
/// characters; never empty.
fn name_part(text: &str) -> String {
    let safe: String = text
        .chars()
        .take(64)
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-') {
                c
            } else {
                '_'
            }
        })
        .collect();
    let safe = safe.trim_start_matches('.').to_string();
    if safe.is_empty() {
        "run".to_string()
    } else {
        safe
    }
}

/// Six hex digits, different for every call of a process and unlikely to repeat across
/// processes.
fn short_id() -> String {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    let mut z = nanos
        ^ (u64::from(std::process::id()) << 32)
        ^ COUNTER
            .fetch_add(1, Ordering::Relaxed)
            .wrapping_mul(0x9E37_79B9_7F4A_7C15);
    // splitmix64's finalizer.
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    format!("{:06x}", z & 0xFF_FFFF)
}

/// `(year, month, day, hour, minute, second)` in UTC.
fn civil(t: SystemTime) -> (i64, u32, u32, u64, u64, u64) {
    let secs = t.duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // Howard Hinnant's days-to-civil.
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d, rem / 3600, rem % 3600 / 60, rem % 60)
}

/// `YYYYMMDDTHHMMSSZ`.
fn stamp(t: SystemTime) -> String {
    let (y, mo, d, h, mi, s) = civil(t);
    format!("{y:04}{mo:02}{d:02}T{h:02}{mi:02}{s:02}Z")
}

/// `YYYY-MM-DDTHH:MM:SSZ`.
fn iso(t: SystemTime) -> String {
    let (y, mo, d, h, mi, s) = civil(t);
    format!("{y:04}-{mo:02}-{d:02}T{h:02}:{mi:02}:{s:02}Z")
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn stamps_are_utc_calendar_times() {
        let t = UNIX_EPOCH + Duration::from_secs(1_798_072_457);
        assert_eq!(stamp(t), "20261224T003417Z");
        assert_eq!(iso(t), "2026-12-24T00:34:17Z");
        assert_eq!(stamp(UNIX_EPOCH), "19700101T000000Z");
        // A leap day.
        assert_eq!(
            iso(UNIX_EPOCH + Duration::from_secs(951_782_400)),
            "2000-02-29T00:00:00Z"
        );
    }

    #[test]
    fn names_say_when_scenario_and_method() {
        let p = NameParts::of("20261224T003417Z-thesis-fig-2.8-periodic-switching-0a1b2c")
            .expect("a run's name");
        assert_eq!(p.when, "2026-12-24T00:34:17Z");
        assert_eq!(p.scenario, "thesis-fig-2.8");
        assert_eq!(p.method.as_deref(), Some("periodic-switching"));
        let p = NameParts::of("20261224T003417Z-a-monitoring-observer-ffffff").unwrap();
        assert_eq!(p.method.as_deref(), Some("monitoring-observer"));
        assert!(NameParts::of("my-run").is_none());
        assert_eq!(name_part("a/b c:ü"), "a_b_c__");
        assert_eq!(name_part("../.."), "_..");
        assert_eq!(name_part(""), "run");
    }
}
