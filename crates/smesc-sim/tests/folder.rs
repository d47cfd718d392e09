//! A run's folder: a streamed trace holds the same bytes as a kept one, the summary is written
//! whatever happens to the trace, and a folder that cannot be made loses nothing already there.

use std::fs;

use smesc_sim::folder::{stream_run, write_run, Written, SUMMARY_FILE, TRACE_FILE};
use smesc_sim::overrides::parse_assignment;
use smesc_sim::{FolderError, RunOptions, Scenario, TraceFormat};

/// The thesis' ch. 2.8 run, cut to 500 steps recorded every 7th.
fn scenario() -> Scenario {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/thesis-fig-2.8.toml"
    );
    let sets = ["t_end=0.05", "record_every=7"].map(|s| parse_assignment(s).unwrap());
    let s = Scenario::from_file(std::path::Path::new(path)).unwrap();
    s.with_overrides(&sets).unwrap()
}

fn streamed(dir: &std::path::Path, format: TraceFormat) -> (Written, usize) {
    let s = scenario();
    let mut rows = 0;
    let written = stream_run(&s, s.method, dir, format, |_| rows += 1).unwrap();
    (written, rows)
}

#[test]
fn a_streamed_trace_is_the_kept_trace_byte_for_byte_and_its_rows_are_shown() {
    let root = tempfile::tempdir().unwrap();
    let (a, b) = (root.path().join("a/b"), root.path().join("kept"));
    let (written, rows) = streamed(&a, TraceFormat::Csv);
    assert!(written.trace_error.is_none());
    assert_eq!(written.files, [a.join(TRACE_FILE), a.join(SUMMARY_FILE)]);
    // 500 steps recorded every 7th, from step 0: 72 samples, and the end state is not a row
    // that the watcher sees.
    assert_eq!(rows, 72);
    assert_eq!(written.output.summary.trace_rows, 73);

    let s = scenario();
    let kept = smesc_sim::run(&s, RunOptions::default()).unwrap();
    let files = write_run(&kept, &b, TraceFormat::Csv).unwrap();
    assert_eq!(files, [b.join(TRACE_FILE), b.join(SUMMARY_FILE)]);
    let (ta, tb) = (
        fs::read_to_string(a.join(TRACE_FILE)).unwrap(),
        fs::read_to_string(b.join(TRACE_FILE)).unwrap(),
    );
    assert_eq!(ta.lines().count(), 74, "a header and 73 rows");
    assert_eq!(ta, tb);
    let summary: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(a.join(SUMMARY_FILE)).unwrap()).unwrap();
    assert_eq!(summary["steps"], 500);
    assert_eq!(summary["method"], "monitoring");
    assert!(fs::read_to_string(a.join(SUMMARY_FILE))
        .unwrap()
        .ends_with("}\n"));
}

#[test]
fn a_trace_that_cannot_be_written_leaves_the_summary_written() {
    let root = tempfile::tempdir().unwrap();
    let dir = root.path().join("run");
    fs::create_dir_all(dir.join(TRACE_FILE)).unwrap();
    let (written, rows) = streamed(&dir, TraceFormat::Csv);
    assert_eq!(rows, 0, "a trace that was never created shows no rows");
    assert_eq!(written.files, [dir.join(SUMMARY_FILE)]);
    let Some(e @ FolderError::Trace { .. }) = &written.trace_error else {
        panic!("{:?}", written.trace_error);
    };
    let text = e.to_string();
    assert!(
        text.starts_with("the summary was written; the trace was not: cannot write "),
        "{text}"
    );
    assert!(text.contains(TRACE_FILE), "{text}");
    assert_eq!(written.output.summary.steps, 500);
    assert_eq!(written.output.summary.trace_rows, 0);
    assert!(dir.join(SUMMARY_FILE).is_file());

    let kept = smesc_sim::run(&scenario(), RunOptions::default()).unwrap();
    let e = write_run(&kept, &dir, TraceFormat::Csv).unwrap_err();
    assert!(matches!(e, FolderError::Trace { .. }), "{e}");
    let summary: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.join(SUMMARY_FILE)).unwrap()).unwrap();
    assert_eq!(summary["trace_rows"], 73);
}

#[test]
fn a_folder_that_cannot_be_made_is_an_error_before_the_run() {
    let root = tempfile::tempdir().unwrap();
    let file = root.path().join("a-file");
    fs::write(&file, "kept").unwrap();
    let s = scenario();
    let e = stream_run(&s, s.method, &file.join("run"), TraceFormat::Csv, |_| {}).unwrap_err();
    assert!(matches!(e, FolderError::Folder { .. }), "{e}");
    assert!(
        e.to_string().starts_with("cannot create the folder "),
        "{e}"
    );
    assert_eq!(fs::read_to_string(&file).unwrap(), "kept");
}

#[test]
fn parquet_is_written_or_refused_before_anything_is() {
    let root = tempfile::tempdir().unwrap();
    let dir = root.path().join("pq");
    let s = scenario();
    let result = stream_run(&s, s.method, &dir, TraceFormat::Parquet, |_| {});
    if TraceFormat::Parquet.is_available() {
        let written = result.unwrap();
        assert!(written.trace_error.is_none());
        assert!(fs::metadata(dir.join("trace.parquet")).unwrap().len() > 0);
    } else {
        let e = result.unwrap_err();
        assert!(matches!(e, FolderError::Unavailable { .. }), "{e}");
        assert!(!dir.exists());
    }
}
