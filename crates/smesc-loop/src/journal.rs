//! The files a loop writes as it goes: `trace.csv` (the simulator's columns, one row per
//! recorded sample) and `faults.csv` (every failed sample and every late tick, with its time).
//! Each row is handed to the operating system as soon as it is complete (one `write` per row,
//! no buffer in the process), so a `kill -9` of smesc loses at most the row being formatted.
//!
//! On resume the files are cut back to where the checkpoint says they were; rows written after
//! the checkpoint (the samples between the last checkpoint and a crash) are moved, not dropped,
//! into `trace.after-step-K.csv` and `faults.after-step-K.csv` beside them, so that
//! `trace.csv` stays one trajectory and nothing that reached the plant is lost.

use std::fs::{self, File, OpenOptions};
use std::io::{self, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use smesc_sim::csvline::CsvLine;
use smesc_sim::{EndState, Signal, TraceCsv, TraceRow};

use crate::checkpoint::FileMark;
use crate::error::LoopError;

/// The trace's file name.
pub const TRACE_FILE: &str = "trace.csv";
/// The fault log's file name.
pub const FAULTS_FILE: &str = "faults.csv";
/// The fault log's header.
pub const FAULTS_HEADER: &str = "t,step,kind,fatal,message\n";

/// One append-only CSV file and how far it has been written.
struct Appender {
    path: PathBuf,
    file: File,
    mark: FileMark,
}

impl Appender {
    fn create(path: PathBuf, header: &str) -> Result<Self, LoopError> {
        let mut file = File::create(&path).map_err(|e| LoopError::io(&path, e))?;
        file.write_all(header.as_bytes())
            .map_err(|e| LoopError::io(&path, e))?;
        Ok(Self {
            path,
            file,
            mark: FileMark {
                bytes: header.len() as u64,
                rows: 0,
                end_row_bytes: 0,
            },
        })
    }

    /// Opens the file for appending after `mark`: a longer file's tail past the mark is moved
    /// to `aside` (with the header first), unless it is exactly the end-state row of a stopped
    /// run, which is dropped. Returns the rows moved aside.
    fn resume(
        path: PathBuf,
        mark: FileMark,
        header: &str,
        aside: &Path,
    ) -> Result<(Self, u64), LoopError> {
        let io = |e| LoopError::io(&path, e);
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .open(&path)
            .map_err(io)?;
        let len = file.metadata().map_err(io)?.len();
        if len < mark.bytes {
            return Err(LoopError::checkpoint(
                &path,
                format!(
                    "the file has {len} bytes, the checkpoint counted {}: it was cut or \
                     replaced, and the run cannot continue the same record",
                    mark.bytes
                ),
            ));
        }
        let mut moved = 0;
        let tail_len = len - mark.bytes;
        if tail_len > 0 && tail_len != mark.end_row_bytes {
            let mut tail = Vec::with_capacity(usize::try_from(tail_len).unwrap_or(0));
            file.seek(SeekFrom::Start(mark.bytes)).map_err(io)?;
            file.read_to_end(&mut tail).map_err(io)?;
            // A row cut short by the crash is kept as it is: it is what was written.
            moved = tail.iter().filter(|&&b| b == b'\n').count() as u64;
            let mut out = header.as_bytes().to_vec();
            out.extend_from_slice(&tail);
            fs::write(aside, out).map_err(|e| LoopError::io(aside, e))?;
        }
        file.set_len(mark.bytes).map_err(io)?;
        file.seek(SeekFrom::End(0)).map_err(io)?;
        Ok((
            Self {
                path,
                file,
                mark: FileMark {
                    end_row_bytes: 0,
                    ..mark
                },
            },
            moved,
        ))
    }

    fn append(&mut self, line: &str) -> io::Result<()> {
        self.file.write_all(line.as_bytes())?;
        self.mark.bytes += line.len() as u64;
        self.mark.rows += 1;
        Ok(())
    }
}

/// `trace.csv` and `faults.csv` of one run.
pub(crate) struct Journal {
    trace: Appender,
    faults: Appender,
    csv: TraceCsv,
    /// Rows moved aside on resume: `(trace, faults)`.
    pub(crate) moved_aside: (u64, u64),
    pub(crate) aside_files: Vec<PathBuf>,
}

impl Journal {
    /// Creates both files in `dir`, with their headers, for a trace of `n` inputs.
    pub(crate) fn create(dir: &Path, n: usize, signal: Signal) -> Result<Self, LoopError> {
        Ok(Self {
            trace: Appender::create(
                dir.join(TRACE_FILE),
                &TraceCsv::header(n, signal, false, None),
            )?,
            faults: Appender::create(dir.join(FAULTS_FILE), FAULTS_HEADER)?,
            csv: TraceCsv::new(n, false, 0),
            moved_aside: (0, 0),
            aside_files: Vec::new(),
        })
    }

    /// Reopens both files at a checkpoint taken at `step`.
    pub(crate) fn resume(
        dir: &Path,
        n: usize,
        signal: Signal,
        step: u64,
        trace: FileMark,
        faults: FileMark,
    ) -> Result<Self, LoopError> {
        let header = TraceCsv::header(n, signal, false, None);
        let trace_aside = dir.join(format!("trace.after-step-{step}.csv"));
        let faults_aside = dir.join(format!("faults.after-step-{step}.csv"));
        let (trace, t_moved) =
            Appender::resume(dir.join(TRACE_FILE), trace, &header, &trace_aside)?;
        let (faults, f_moved) =
            Appender::resume(dir.join(FAULTS_FILE), faults, FAULTS_HEADER, &faults_aside)?;
        let mut aside_files = Vec::new();
        if t_moved > 0 {
            aside_files.push(trace_aside);
        }
        if f_moved > 0 {
            aside_files.push(faults_aside);
        }
        Ok(Self {
            trace,
            faults,
            csv: TraceCsv::new(n, false, 0),
            moved_aside: (t_moved, f_moved),
            aside_files,
        })
    }

    /// Appends one sample's row.
    pub(crate) fn row(&mut self, row: &TraceRow<'_>) -> io::Result<()> {
        let line = self.csv.row(row);
        self.trace.append(line)
    }

    /// Appends the end state's row; returns its length in bytes.
    pub(crate) fn end_row(&mut self, end: &EndState) -> io::Result<u64> {
        let line = self.csv.end_row(end);
        self.trace.file.write_all(line.as_bytes())?;
        Ok(line.len() as u64)
    }

    /// Appends one event of the fault log.
    pub(crate) fn fault(
        &mut self,
        t: f64,
        step: u64,
        kind: &str,
        fatal: bool,
        message: &str,
    ) -> io::Result<()> {
        // The kind and the message are text, quoted where RFC 4180 needs it.
        let mut line = CsvLine::new();
        line.number(&t.to_string())
            .number(&step.to_string())
            .text(kind)
            .number(if fatal { "true" } else { "false" })
            .text(message);
        self.faults.append(line.end_str())
    }

    /// Where the two files stand (without any end row).
    pub(crate) fn marks(&self) -> (FileMark, FileMark) {
        (self.trace.mark, self.faults.mark)
    }

    /// The paths of the trace and the fault log.
    pub(crate) fn paths(&self) -> [PathBuf; 2] {
        [self.trace.path.clone(), self.faults.path.clone()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fault_messages_read_back_whole_through_a_csv_reader() {
        let dir = tempfile::tempdir().unwrap();
        let mut j = Journal::create(dir.path(), 1, Signal::Phi).unwrap();
        let messages = [
            "no answer",
            "the line: \"a,b\"",
            "two\nlines, \"quoted\"",
            "",
        ];
        for (k, m) in messages.iter().enumerate() {
            j.fault(0.5 * k as f64, k as u64, "bad-line", k == 3, m)
                .unwrap();
        }
        let (_, faults) = j.marks();
        drop(j);
        let text = fs::read_to_string(dir.path().join(FAULTS_FILE)).unwrap();
        // The marks count the bytes and rows written.
        assert_eq!(faults.bytes, text.len() as u64);
        assert_eq!(faults.rows, 4);
        assert!(text.starts_with("t,step,kind,fatal,message\n0,0,bad-line,false,no answer\n"));
        assert!(text.ends_with("\n1.5,3,bad-line,true,\n"), "{text}");
        let mut r = csv::Reader::from_reader(text.as_bytes());
        let rows: Vec<csv::StringRecord> = r.records().map(Result::unwrap).collect();
        assert_eq!(rows.len(), 4);
        for (row, m) in rows.iter().zip(messages) {
            assert_eq!(&row[4], m);
            assert_eq!(&row[2], "bad-line");
        }
        assert_eq!(&rows[1][0], "0.5");
    }

    #[test]
    fn a_resume_cuts_back_and_keeps_the_tail_aside() {
        let dir = tempfile::tempdir().unwrap();
        let mut j = Journal::create(dir.path(), 1, Signal::Phi).unwrap();
        let row = |j: &mut Journal, t: f64| {
            j.row(&TraceRow {
                t,
                y: -t,
                y_true: None,
                reference: 0.0,
                e: 0.0,
                x: &[t],
                u: &[1.0],
                signal: 0.5,
                direction: 1,
                position: &[],
            })
            .unwrap();
        };
        row(&mut j, 0.0);
        j.fault(0.0, 0, "timeout", false, "no answer, at all")
            .unwrap();
        let (trace, faults) = j.marks();
        row(&mut j, 0.1);
        row(&mut j, 0.2);
        drop(j);
        let j = Journal::resume(dir.path(), 1, Signal::Phi, 1, trace, faults).unwrap();
        assert_eq!(j.moved_aside, (2, 0));
        let kept = fs::read_to_string(dir.path().join(TRACE_FILE)).unwrap();
        assert_eq!(kept.lines().count(), 2, "{kept}");
        let aside = fs::read_to_string(dir.path().join("trace.after-step-1.csv")).unwrap();
        let lines: Vec<&str> = aside.lines().collect();
        assert_eq!(lines.len(), 3);
        assert!(lines[0].starts_with("t,y,r,e,x1,u1,phi,direction"));
        assert!(lines[1].starts_with("0.1,-0.1,"), "{aside}");
        let log = fs::read_to_string(dir.path().join(FAULTS_FILE)).unwrap();
        assert_eq!(
            log,
            format!("{FAULTS_HEADER}0,0,timeout,false,\"no answer, at all\"\n")
        );
    }

    #[test]
    fn an_end_row_alone_is_dropped_and_a_short_file_refused() {
        let dir = tempfile::tempdir().unwrap();
        let mut j = Journal::create(dir.path(), 1, Signal::Phi).unwrap();
        let (trace, faults) = j.marks();
        let end = EndState {
            t: 1.0,
            y: 2.0,
            x: vec![3.0],
            position: vec![],
        };
        let end_bytes = j.end_row(&end).unwrap();
        drop(j);
        let mark = FileMark {
            end_row_bytes: end_bytes,
            ..trace
        };
        let j = Journal::resume(dir.path(), 1, Signal::Phi, 0, mark, faults).unwrap();
        assert_eq!(j.moved_aside, (0, 0));
        assert!(j.aside_files.is_empty());
        drop(j);
        let long = FileMark {
            bytes: trace.bytes + 100,
            ..trace
        };
        let e = Journal::resume(dir.path(), 1, Signal::Phi, 0, long, faults)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("cut or replaced"), "{e}");
    }
}
