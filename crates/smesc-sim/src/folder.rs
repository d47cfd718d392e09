//! A run's folder: `summary.json` and the trace (`trace.csv` or `trace.parquet`), written so
//! that neither loses the other. The summary is small and holds the answer, so a trace that
//! cannot be written (a full disk, a folder in its place) never costs the summary.
//!
//! [`stream_run`] runs a scenario with its trace going to the file as it is recorded, so memory
//! does not grow with the run's length; [`write_run`] writes a run that kept its trace. `smesc
//! run`, `smesc compare` and the Python package's `smesc.run(out=...)` write their folders
//! through these; [`crate::archive`], above this module, names and lists such folders.

use std::fs::{self, File};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::ScenarioError;
use crate::methods::Method;
use crate::report::{CsvSink, EndState, FailedSink, RunOutput, TraceLayout, TraceRow, TraceSink};
use crate::scenario::{Scenario, TraceEstimate};

/// The summary of a run.
pub const SUMMARY_FILE: &str = "summary.json";
/// The trace of a run, as CSV.
pub const TRACE_FILE: &str = "trace.csv";
/// The trace of a run, as Parquet (`smesc run --trace-format parquet`).
pub const TRACE_PARQUET_FILE: &str = "trace.parquet";

/// The format of a run's trace file.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum TraceFormat {
    /// `trace.csv`.
    #[default]
    Csv,
    /// `trace.parquet`.
    Parquet,
}

impl TraceFormat {
    /// Every format.
    pub const ALL: [Self; 2] = [Self::Csv, Self::Parquet];

    /// The format's name, as `--trace-format` and the Python API take it.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Csv => "csv",
            Self::Parquet => "parquet",
        }
    }

    /// The format of a name ([`TraceFormat::name`]).
    ///
    /// # Errors
    /// The name given and the names there are.
    pub fn parse(name: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|f| f.name() == name)
            .ok_or_else(|| {
                format!("unknown trace format {name:?}; expected \"csv\" or \"parquet\"")
            })
    }

    /// The trace's file name in a run's folder.
    #[must_use]
    pub const fn file_name(self) -> &'static str {
        match self {
            Self::Csv => TRACE_FILE,
            Self::Parquet => TRACE_PARQUET_FILE,
        }
    }

    /// About how many bytes one value of a trace takes in this format, for the size estimate
    /// made before a run ([`crate::budget`]).
    #[must_use]
    pub const fn bytes_per_value(self) -> u64 {
        match self {
            Self::Csv => TraceEstimate::CSV_BYTES_PER_VALUE,
            Self::Parquet => TraceEstimate::PARQUET_BYTES_PER_VALUE,
        }
    }

    /// Whether this build writes the format: Parquet needs the feature `parquet`.
    #[must_use]
    pub const fn is_available(self) -> bool {
        match self {
            Self::Csv => true,
            Self::Parquet => cfg!(feature = "parquet"),
        }
    }

    /// A sink writing this format into `file`; without the format's feature, one that fails at
    /// the trace's start with [`FolderError::Unavailable`]'s reason.
    fn sink(self, file: File) -> Box<dyn TraceSink> {
        match self {
            Self::Csv => Box::new(CsvSink::new(BufWriter::with_capacity(1 << 16, file))),
            #[cfg(feature = "parquet")]
            Self::Parquet => Box::new(crate::parquet::ParquetSink::new(file)),
            #[cfg(not(feature = "parquet"))]
            Self::Parquet => Box::new(FailedSink::new(io::Error::other(NO_PARQUET))),
        }
    }
}

/// Why a build without the feature `parquet` writes no Parquet trace.
const NO_PARQUET: &str = "this build writes no Parquet traces (the feature `parquet` is off)";

/// What kept a run's folder from being written.
#[derive(Debug, thiserror::Error)]
pub enum FolderError {
    /// The scenario did not run: nothing was written.
    #[error(transparent)]
    Run(#[from] ScenarioError),
    /// The folder could not be made: nothing was written.
    #[error("cannot create the folder {}: {source}", .path.display())]
    Folder {
        /// The folder.
        path: PathBuf,
        /// The system's reason.
        #[source]
        source: io::Error,
    },
    /// The summary could not be written.
    #[error("cannot write {}: {source}", .path.display())]
    Summary {
        /// The summary's file.
        path: PathBuf,
        /// The system's reason.
        #[source]
        source: io::Error,
    },
    /// The trace could not be written; the summary was.
    #[error("the summary was written; the trace was not: cannot write {}: {source}", .path.display())]
    Trace {
        /// The trace's file.
        path: PathBuf,
        /// The system's reason.
        #[source]
        source: io::Error,
    },
    /// The format asked for is not in this build ([`TraceFormat::is_available`]): nothing was
    /// written.
    #[error("{} traces: {NO_PARQUET}", .format.name())]
    Unavailable {
        /// The format.
        format: TraceFormat,
    },
}

/// A run written into its folder by [`stream_run`].
#[derive(Debug)]
pub struct Written {
    /// The run's summary, and a trace without samples (the rows went to the file).
    pub output: RunOutput,
    /// The files written, the trace first when it was written, then the summary.
    pub files: Vec<PathBuf>,
    /// Why the trace was not written, when it was not ([`FolderError::Trace`]): the run went
    /// on to its end, and its summary is whole and written.
    pub trace_error: Option<FolderError>,
}

/// Writes `summary` as pretty JSON with a closing newline, as every run's `summary.json` is.
///
/// # Errors
/// The writer's.
pub fn summary_json(w: &mut impl Write, summary: &impl Serialize) -> io::Result<()> {
    serde_json::to_writer_pretty(&mut *w, summary)?;
    w.write_all(b"\n")
}

/// Runs `method` of `scenario` with its trace streaming into `dir` in `format` as it is
/// recorded (`on_row` sees each row as it goes, e.g. for a status line), then writes
/// `summary.json`. `dir` and its parents are made. A trace that cannot be created or written
/// does not stop the run: its summary is still written, and [`Written::trace_error`] says why
/// the trace is not.
///
/// # Errors
/// The scenario's error when it cannot run, [`FolderError::Unavailable`] before anything is
/// written, and the folder's or the summary's I/O error.
pub fn stream_run(
    scenario: &Scenario,
    method: Method,
    dir: &Path,
    format: TraceFormat,
    on_row: impl FnMut(&TraceRow<'_>),
) -> Result<Written, FolderError> {
    if !format.is_available() {
        return Err(FolderError::Unavailable { format });
    }
    make(dir)?;
    let trace = dir.join(format.file_name());
    let mut sink = Watched {
        sink: match File::create(&trace) {
            Ok(file) => format.sink(file),
            Err(e) => Box::new(FailedSink::new(e)),
        },
        on_row,
    };
    let streamed = crate::run::run_streamed(scenario, method, &mut sink)?;
    let summary = write_summary(dir, &streamed.output.summary)?;
    let (files, trace_error) = match streamed.trace_error {
        None => (vec![trace, summary], None),
        Some(source) => (
            vec![summary],
            Some(FolderError::Trace {
                path: trace,
                source,
            }),
        ),
    };
    Ok(Written {
        output: streamed.output,
        files,
        trace_error,
    })
}

/// Writes the summary and then the trace of `output` (a run that kept its trace) into `dir`,
/// made with its parents, and gives the files, the trace first.
///
/// # Errors
/// [`FolderError::Unavailable`] before anything is written; the folder's or the summary's I/O
/// error; [`FolderError::Trace`] when only the summary could be written.
pub fn write_run(
    output: &RunOutput,
    dir: &Path,
    format: TraceFormat,
) -> Result<Vec<PathBuf>, FolderError> {
    if !format.is_available() {
        return Err(FolderError::Unavailable { format });
    }
    make(dir)?;
    let summary = write_summary(dir, &output.summary)?;
    let path = dir.join(format.file_name());
    File::create(&path)
        .and_then(|file| match format {
            TraceFormat::Csv => {
                let mut w = BufWriter::with_capacity(1 << 16, file);
                output.trace.write_csv(&mut w)?;
                w.flush()
            }
            TraceFormat::Parquet => output.trace.write_to(&mut *format.sink(file)),
        })
        .map_err(|source| FolderError::Trace {
            path: path.clone(),
            source,
        })?;
    Ok(vec![path, summary])
}

fn make(dir: &Path) -> Result<(), FolderError> {
    fs::create_dir_all(dir).map_err(|source| FolderError::Folder {
        path: dir.to_path_buf(),
        source,
    })
}

fn write_summary(dir: &Path, summary: &impl Serialize) -> Result<PathBuf, FolderError> {
    let path = dir.join(SUMMARY_FILE);
    File::create(&path)
        .and_then(|file| {
            let mut w = BufWriter::new(file);
            summary_json(&mut w, summary)?;
            w.flush()
        })
        .map_err(|source| FolderError::Summary {
            path: path.clone(),
            source,
        })?;
    Ok(path)
}

/// A trace sink that also shows every row to `on_row`.
struct Watched<F> {
    sink: Box<dyn TraceSink>,
    on_row: F,
}

impl<F: FnMut(&TraceRow<'_>)> TraceSink for Watched<F> {
    fn begin(&mut self, layout: &TraceLayout) -> io::Result<()> {
        self.sink.begin(layout)
    }

    fn row(&mut self, row: &TraceRow<'_>) -> io::Result<()> {
        (self.on_row)(row);
        self.sink.row(row)
    }

    fn finish(&mut self, end: &EndState) -> io::Result<()> {
        self.sink.finish(end)
    }
}
