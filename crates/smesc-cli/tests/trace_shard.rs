//! `smesc run --trace-format`, and sweeps split into shards on many machines and gathered
//! again with `smesc merge`.

mod common;
use common::*;

#[cfg(feature = "parquet")]
use std::fs::File;
use std::path::Path;

#[cfg(feature = "parquet")]
use arrow_array::{Array, Float64Array, Int64Array};
#[cfg(feature = "parquet")]
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Every column of a Parquet trace, as (name, values); `direction` as floats too.
#[cfg(feature = "parquet")]
fn parquet_columns(path: &Path) -> Vec<(String, Vec<f64>)> {
    let reader = ParquetRecordBatchReaderBuilder::try_new(File::open(path).unwrap())
        .unwrap()
        .build()
        .unwrap();
    let mut cols: Vec<(String, Vec<f64>)> = Vec::new();
    for batch in reader {
        let batch = batch.unwrap();
        if cols.is_empty() {
            cols = batch
                .schema()
                .fields()
                .iter()
                .map(|f| (f.name().clone(), Vec::new()))
                .collect();
        }
        for (i, (name, values)) in cols.iter_mut().enumerate() {
            let col = batch.column(i);
            assert_eq!(col.null_count(), 0, "{name}");
            if name == "direction" {
                let ints = col.as_any().downcast_ref::<Int64Array>().expect("int64");
                values.extend(ints.values().iter().map(|&v| v as f64));
            } else {
                let f = col
                    .as_any()
                    .downcast_ref::<Float64Array>()
                    .expect("float64");
                values.extend(f.values().iter());
            }
        }
    }
    cols
}

/// A build without the `parquet` feature refuses Parquet output before the run, naming the
/// feature (exit code 2), and leaves no file.
#[cfg(not(feature = "parquet"))]
#[test]
fn parquet_output_without_the_feature_exits_2_naming_it() {
    let dir = tmp("no-parquet");
    let o = smesc(&[
        "run",
        "scenarios/thesis-fig-2.8.toml",
        "--out",
        dir.to_str().unwrap(),
        "--trace-format",
        "parquet",
    ]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--trace-format parquet") && err.contains("feature `parquet`"),
        "{err}"
    );
    assert!(!dir.join("summary.json").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[cfg(feature = "parquet")]
#[test]
fn a_parquet_trace_holds_the_csv_columns_to_the_bit() {
    let dir = tmp("parquet");
    let (csv_dir, pq_dir) = (dir.join("csv"), dir.join("parquet"));
    for (d, format) in [(&csv_dir, "csv"), (&pq_dir, "parquet")] {
        let o = smesc(&[
            "run",
            "scenarios/thesis-fig-2.8.toml",
            "--set",
            "noise.std=0.01",
            "--trace-format",
            format,
            "--out",
            d.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", text(&o.stderr));
    }
    assert!(!pq_dir.join("trace.csv").exists());
    let csv = read(&csv_dir.join("trace.csv"));
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let cols = parquet_columns(&pq_dir.join("trace.parquet"));
    let names: Vec<&str> = cols.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, header);
    assert_eq!(
        header,
        [
            "t",
            "y",
            "y_true",
            "r",
            "e",
            "x1",
            "x2",
            "u1",
            "u2",
            "phi",
            "direction"
        ]
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    // 2e5 steps, every 10th, and the end state.
    assert_eq!(rows.len(), 20_001);
    for (j, (name, values)) in cols.iter().enumerate() {
        assert_eq!(values.len(), rows.len(), "{name}");
        for (k, row) in rows.iter().enumerate() {
            let (a, b) = (values[k], row[j]);
            assert!(
                a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
                "{name} row {k}"
            );
        }
    }
    let summary: serde_json::Value =
        serde_json::from_str(&read(&pq_dir.join("summary.json"))).unwrap();
    assert_eq!(summary["trace_rows"], 20_001);
    assert_eq!(summary["record_every"], 10);
    assert_eq!(summary["record_every_auto"], true);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_long_run_writes_a_bounded_trace_and_says_why() {
    let dir = tmp("long");
    let o = smesc(&[
        "run",
        "scenarios/thesis-fig-2.8.toml",
        "--set",
        "t_end=200.0",
        "--json",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    // 2e6 steps: 2e6 / 99,999 rounds up to every 21st step, 95,239 samples and the end state.
    assert_eq!(s["record_every"], 21);
    assert_eq!(s["record_every_auto"], true);
    assert_eq!(s["trace_rows"], 2_000_000_u64.div_ceil(21) + 1);
    let csv = read(&dir.join("trace.csv"));
    assert_eq!(
        csv.lines().count() as u64,
        s["trace_rows"].as_u64().unwrap() + 1
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_bad_trace_format_is_an_input_error() {
    assert_input_error(
        &[
            "run",
            "scenarios/thesis-fig-2.8.toml",
            "--trace-format",
            "xlsx",
        ],
        "--trace-format",
    );
}

const SWEEP: &[&str] = &[
    "sweep",
    "scenarios/thesis-fig-2.8.toml",
    "--samples",
    "7",
    "--box=-2:2",
    "--seed",
    "11",
    "--methods",
    "monitoring,gradient",
    "--grid",
    "mu=0.05,0.2",
    "--t-end",
    "2",
    "--json",
];

fn sweep(extra: &[&str], out: &Path) {
    let mut args = SWEEP.to_vec();
    args.extend_from_slice(extra);
    args.extend_from_slice(&["--out", out.to_str().unwrap()]);
    let o = smesc(&args);
    assert!(o.status.success(), "{args:?}: {}", text(&o.stderr));
}

#[test]
fn merged_shards_are_the_single_machine_sweep_row_for_row() {
    let dir = tmp("shards");
    let whole = dir.join("whole");
    sweep(&[], &whole);
    // 7 samples x (monitoring at 2 grid points + gradient, which has no mu, once) = 21 runs in
    // 3 shards: 7 rows each.
    let shard_dirs: Vec<_> = (0..3).map(|i| dir.join(format!("shard{i}"))).collect();
    for (i, d) in shard_dirs.iter().enumerate() {
        sweep(&["--shard", &format!("{i}/3"), "--threads", "1"], d);
        let rows = read(&d.join("runs.csv")).lines().count() - 1;
        assert_eq!(rows, 7);
        let m: serde_json::Value = serde_json::from_str(&read(&d.join("shard.json"))).unwrap();
        assert_eq!(
            (m["shard"].as_u64(), m["shards"].as_u64()),
            (Some(i as u64), Some(3))
        );
        assert_eq!(m["runs"], 21);
    }
    let merged = dir.join("merged");
    // Given in any order.
    let o = smesc(&[
        "merge",
        shard_dirs[2].to_str().unwrap(),
        shard_dirs[0].to_str().unwrap(),
        shard_dirs[1].to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let (a, b) = (
        read(&whole.join("runs.csv")),
        read(&merged.join("runs.csv")),
    );
    assert_eq!(a.lines().count(), 22);
    for (k, (ra, rb)) in a.lines().zip(b.lines()).enumerate() {
        assert_eq!(ra, rb, "row {k}");
    }
    assert_eq!(a, b);
    assert_eq!(
        read(&whole.join("stats.json")),
        read(&merged.join("stats.json"))
    );

    let d = |i: usize| shard_dirs[i].to_str().unwrap().to_string();
    // A shard missing, a shard twice, a shard of another sweep: each refused, naming it.
    // The hints name the command's flags, spelled from the library's fields.
    assert_input_error(
        &["merge", &d(0), &d(1)],
        "2/3 of the sweep are missing; run each with the others' settings and --shard I/N",
    );
    assert_input_error(&["merge", &d(0), &d(1), &d(1), &d(2)], "given twice");
    let other = dir.join("other");
    let mut args: Vec<&str> = SWEEP
        .iter()
        .map(|&a| if a == "11" { "12" } else { a })
        .collect();
    args.extend_from_slice(&["--shard", "1/3", "--out", other.to_str().unwrap()]);
    assert!(smesc(&args).status.success());
    assert_input_error(
        &["merge", &d(0), other.to_str().unwrap(), &d(2)],
        "the same scenario, --methods, --box, --samples, seed and --grid",
    );
    assert_input_error(&["merge", dir.to_str().unwrap()], "shard.json");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_bad_shard_is_an_input_error() {
    for bad in ["3/3", "1/0", "x/2", "2"] {
        let mut args = SWEEP.to_vec();
        args.extend_from_slice(&["--shard", bad]);
        assert_input_error(&args, "--shard");
    }
}
