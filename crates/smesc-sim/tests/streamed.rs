//! A trace streamed while the run records it is the trace kept in memory, row for row and
//! byte for byte, and a long run's default trace stays within 100,000 rows.

use std::path::PathBuf;

use smesc_sim::overrides::parse_assignment;
use smesc_sim::scenario::{auto_record_every, MAX_AUTO_TRACE_ROWS};
use smesc_sim::{run_method, run_streamed, CsvSink, RunOptions, Scenario, Summary};

fn load(name: &str, sets: &[&str]) -> Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(format!("{name}.toml"));
    let s = Scenario::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
    let sets: Vec<_> = sets.iter().map(|s| parse_assignment(s).unwrap()).collect();
    s.with_overrides(&sets).unwrap_or_else(|e| panic!("{e}"))
}

/// The summary without its wall-clock fields.
fn comparable(s: &Summary) -> serde_json::Value {
    let mut v = serde_json::to_value(s).unwrap();
    let m = v.as_object_mut().unwrap();
    m.remove("wall_time_s");
    m.remove("steps_per_second");
    v
}

#[test]
fn a_streamed_trace_is_the_trace_kept_in_memory() {
    // A static map, a noisy run (the y_true column), a dynamic plant (the position columns).
    for (name, sets) in [
        ("thesis-fig-2.8", &[][..]),
        ("thesis-fig-2.8", &["noise.std=0.01", "noise.seed=3"][..]),
        ("bench-pv", &[][..]),
    ] {
        let s = load(name, sets);
        let kept = run_method(&s, s.method, RunOptions::default()).unwrap();
        let mut csv = Vec::new();
        kept.trace.write_csv(&mut csv).unwrap();

        let mut sink = CsvSink::new(Vec::new());
        let streamed = run_streamed(&s, s.method, &mut sink).unwrap();
        assert!(streamed.trace_error.is_none());
        let streamed_csv = sink.into_inner();
        assert_eq!(
            String::from_utf8(streamed_csv).unwrap(),
            String::from_utf8(csv).unwrap(),
            "{name} {sets:?}"
        );
        assert_eq!(
            comparable(&streamed.output.summary),
            comparable(&kept.summary),
            "{name} {sets:?}"
        );
        // Nothing was kept: the rows went to the sink.
        assert!(streamed.output.trace.is_empty());
    }
}

/// A sink that fails after a number of rows, as a full disk would.
struct Failing {
    rows_left: usize,
}

impl smesc_sim::TraceSink for Failing {
    fn begin(&mut self, _: &smesc_sim::TraceLayout) -> std::io::Result<()> {
        Ok(())
    }
    fn row(&mut self, _: &smesc_sim::TraceRow<'_>) -> std::io::Result<()> {
        if self.rows_left == 0 {
            return Err(std::io::Error::other("disk full"));
        }
        self.rows_left -= 1;
        Ok(())
    }
    fn finish(&mut self, _: &smesc_sim::EndState) -> std::io::Result<()> {
        Ok(())
    }
}

#[test]
fn a_failing_trace_does_not_cut_the_run_short() {
    let s = load("thesis-fig-2.8", &[]);
    let whole = run_method(&s, s.method, RunOptions { record: false }).unwrap();
    let streamed = run_streamed(&s, s.method, &mut Failing { rows_left: 100 }).unwrap();
    assert_eq!(streamed.trace_error.unwrap().to_string(), "disk full");
    let sm = &streamed.output.summary;
    assert_eq!(sm.steps, 200_000);
    assert_eq!(sm.x_final, whole.summary.x_final);
    assert_eq!(sm.trace_rows, 0);
}

#[test]
fn a_long_default_trace_stays_within_the_row_limit() {
    // 2e7 steps: every 201st is recorded, ceil(2e7 / 201) = 99,503 samples and the end state.
    assert_eq!(auto_record_every(20_000_000), 201);
    assert_eq!(20_000_000_u64.div_ceil(201) + 1, 99_504);
    // Up to 999,990 steps the default 10 holds (99,999 samples and the end state).
    assert_eq!(auto_record_every(999_990), 10);
    assert_eq!(auto_record_every(999_991), 11);
    assert_eq!(auto_record_every(0), 10);
    for steps in [1_000_000_u64, 3_000_000, 123_456_789, 20_000_000_000] {
        let k = auto_record_every(steps) as u64;
        let rows = steps.div_ceil(k) + 1;
        assert!(rows <= MAX_AUTO_TRACE_ROWS, "{steps}: {rows}");
        // And the smallest such decimation: one less records too many.
        assert!(steps.div_ceil(k - 1) + 1 > MAX_AUTO_TRACE_ROWS, "{steps}");
    }

    // A run of 3e6 steps without record_every: 3e6 / 99,999 -> every 31st step.
    let s = load("thesis-fig-2.8", &["t_end=300.0"]);
    assert!(s.record_every_auto);
    assert_eq!(s.record_every, 31);
    let mut sink = CsvSink::new(Vec::new());
    let out = run_streamed(&s, s.method, &mut sink).unwrap().output;
    let csv = sink.into_inner();
    let lines = csv.iter().filter(|&&b| b == b'\n').count();
    assert_eq!(out.summary.record_every, 31);
    assert!(out.summary.record_every_auto);
    assert_eq!(out.summary.trace_rows, 3_000_000_usize.div_ceil(31) + 1);
    assert_eq!(lines, out.summary.trace_rows + 1, "the header and the rows");

    // Given, record_every is kept whatever the length.
    let s = load("thesis-fig-2.8", &["t_end=300.0", "record_every=10"]);
    assert!(!s.record_every_auto);
    assert_eq!(s.record_every, 10);
    // The thesis scenario's own default is unchanged: 2e5 steps, every 10th.
    let s = load("thesis-fig-2.8", &[]);
    assert!(s.record_every_auto);
    assert_eq!(s.record_every, 10);
}
