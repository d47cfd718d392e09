//! The shards of a sweep: what `smesc sweep --shard I/N` writes beside its rows
//! ([`ShardManifest`]), and their rows gathered back into the whole sweep's, in its order
//! ([`merge_dirs`]), so the merged runs.csv and stats.json are those of the sweep on one machine,
//! byte for byte.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use smesc_sim::{Method, Scenario};

use crate::sweep::{Grid, GridNote, Plan, RunRow, Shard};
use crate::{Field, LabError, Message};

/// What a shard folder's `shard.json` says: which sweep, which shard of how many.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ShardManifest {
    /// A fingerprint of everything that decides the sweep's rows (the scenario as run, the
    /// methods, the box, the number of initial conditions, the seed and the grid): shards of
    /// one sweep have the same.
    pub sweep_id: String,
    /// The scenario's name.
    pub scenario: String,
    /// This shard, `0..shards`.
    pub shard: usize,
    /// The number of shards.
    pub shards: usize,
    /// Runs of the whole sweep.
    pub runs: usize,
    /// Runs of this shard (the rows of its runs.csv).
    pub shard_runs: usize,
    /// Inputs of the scenario (the x0 columns).
    pub n: usize,
    /// Initial conditions.
    pub samples: usize,
    /// The seed of the initial conditions.
    pub seed: u64,
    /// The methods, in the sweep's order.
    pub methods: Vec<Method>,
    /// The grid points' labels, in the sweep's order.
    pub grid: Vec<String>,
    /// The rows of methods that skip grid keys they do not read ([`Plan::grid_notes`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub grid_notes: Vec<GridNote>,
}

/// What a sweep draws and varies beyond its scenario and methods, as `smesc sweep` was asked.
#[derive(Clone, Copy, Debug)]
pub struct SweepDefinition<'a> {
    /// The box the initial conditions are drawn from, `(min, max)` per input.
    pub bounds: &'a [(f64, f64)],
    /// How many initial conditions are drawn.
    pub samples: usize,
    /// The seed they are drawn with.
    pub seed: u64,
    /// The grid over scenario keys.
    pub grid: &'a Grid,
}

/// FNV-1a (64 bits) of the sweep's definition, as 16 hex digits: the same on every machine
/// for the same scenario text, methods, box, samples, seed and grid.
#[must_use]
pub fn sweep_id(scenario: &Scenario, methods: &[Method], definition: &SweepDefinition) -> String {
    let SweepDefinition {
        bounds,
        samples,
        seed,
        grid,
    } = *definition;
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: &[u8]| {
        for &b in bytes.iter().chain(&[0xff]) {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    };
    eat(scenario.source_text().as_bytes());
    for m in methods {
        eat(m.name().as_bytes());
    }
    for (lo, hi) in bounds {
        eat(&lo.to_bits().to_le_bytes());
        eat(&hi.to_bits().to_le_bytes());
    }
    eat(&(samples as u64).to_le_bytes());
    eat(&seed.to_le_bytes());
    for (key, values) in grid {
        eat(key.as_bytes());
        for v in values {
            eat(v.to_string().as_bytes());
        }
    }
    format!("{h:016x}")
}

impl ShardManifest {
    /// The manifest of `shard` of `plan` (a sweep of `scenario` as `definition` says), which ran
    /// `shard_runs` runs.
    #[must_use]
    pub fn new(
        plan: &Plan,
        scenario: &Scenario,
        definition: &SweepDefinition,
        shard: Shard,
        shard_runs: usize,
    ) -> Self {
        Self {
            sweep_id: sweep_id(scenario, &plan.methods, definition),
            scenario: scenario.name.clone(),
            shard: shard.index,
            shards: shard.count,
            runs: plan.runs(),
            shard_runs,
            n: scenario.inputs(),
            samples: definition.samples,
            seed: definition.seed,
            methods: plan.methods.clone(),
            grid: plan.points.iter().map(|(label, _)| label.clone()).collect(),
            grid_notes: plan.grid_notes(),
        }
    }
}

/// Reads the shard folders `dirs` (each the output of `smesc sweep --shard I/N`: runs.csv and
/// shard.json) and puts their rows back in the order the whole sweep runs them. Every shard
/// `0..N` of one sweep must be there exactly once.
pub fn merge_dirs(dirs: &[PathBuf]) -> Result<(ShardManifest, Vec<RunRow>), LabError> {
    if dirs.is_empty() {
        return Err(LabError::option(
            Field::ShardDirs,
            "give at least one shard folder",
        ));
    }
    let shards = dirs
        .iter()
        .map(|d| read_shard(d))
        .collect::<Result<Vec<_>, _>>()?;
    // The message names the shard folders at fault; the list of all of them would only
    // bury it.
    merge(shards).map_err(|message| LabError::option(Field::ShardDirs, message))
}

/// One shard folder, read.
struct ShardRows {
    dir: PathBuf,
    manifest: ShardManifest,
    rows: Vec<RunRow>,
}

fn read_shard(dir: &Path) -> Result<ShardRows, LabError> {
    let file = |path: &Path, message: String| LabError::File {
        file: path.display().to_string(),
        message,
    };
    let path = dir.join("shard.json");
    let text = std::fs::read_to_string(&path).map_err(|e| {
        file(
            &path,
            format!(
                "cannot read it: {e} (is {} the folder of one shard of a sweep?)",
                dir.display()
            ),
        )
    })?;
    let manifest: ShardManifest = serde_json::from_str(&text)
        .map_err(|e| file(&path, format!("not a shard manifest: {e}")))?;
    let path = dir.join("runs.csv");
    let text =
        std::fs::read_to_string(&path).map_err(|e| file(&path, format!("cannot read it: {e}")))?;
    let rows = parse_rows_csv(&text, manifest.n).map_err(|m| file(&path, m))?;
    if rows.len() != manifest.shard_runs {
        return Err(file(
            &path,
            format!(
                "{} rows, but its shard.json says {}",
                rows.len(),
                manifest.shard_runs
            ),
        ));
    }
    Ok(ShardRows {
        dir: dir.to_path_buf(),
        manifest,
        rows,
    })
}

/// Puts the shards' rows back in job order: job `k` is row `k / N` of shard `k % N`.
fn merge(mut shards: Vec<ShardRows>) -> Result<(ShardManifest, Vec<RunRow>), Message> {
    let first = shards[0].manifest.clone();
    let n = first.shards;
    for s in &shards {
        let m = &s.manifest;
        if m.sweep_id != first.sweep_id || m.shards != n || m.runs != first.runs {
            return Err(Message::from(format!(
                "{} is a shard of another sweep than {} (sweep {} of {} shards vs sweep {} of \
                 {}): merge only the shards of one sweep, with the same scenario, ",
                s.dir.display(),
                shards[0].dir.display(),
                m.sweep_id,
                m.shards,
                first.sweep_id,
                n
            ))
            .field(Field::Methods)
            .text(", ")
            .field(Field::Bounds)
            .text(", ")
            .field(Field::Samples)
            .text(", seed and ")
            .field(Field::Grid));
        }
    }
    shards.sort_by_key(|s| s.manifest.shard);
    for w in shards.windows(2) {
        if w[0].manifest.shard == w[1].manifest.shard {
            return Err(format!(
                "shard {}/{n} is given twice ({} and {})",
                w[0].manifest.shard,
                w[0].dir.display(),
                w[1].dir.display()
            )
            .into());
        }
    }
    let missing: Vec<String> = (0..n)
        .filter(|i| !shards.iter().any(|s| s.manifest.shard == *i))
        .map(|i| format!("{i}/{n}"))
        .collect();
    if !missing.is_empty() {
        return Err(Message::from(format!(
            "shard(s) {} of the sweep are missing; run each with the others' settings and ",
            missing.join(", ")
        ))
        .field(Field::Shard)
        .text(" I/N"));
    }
    for s in &shards {
        let expected = (first.runs + n - 1 - s.manifest.shard) / n;
        if s.rows.len() != expected {
            return Err(format!(
                "{}: shard {}/{n} of a sweep of {} runs has {} rows, expected {expected}",
                s.dir.display(),
                s.manifest.shard,
                first.runs,
                s.rows.len()
            )
            .into());
        }
    }
    let mut iters: Vec<_> = shards.into_iter().map(|s| s.rows.into_iter()).collect();
    let rows = (0..first.runs)
        .map(|k| iters[k % n].next().expect("row counts were checked"))
        .collect();
    Ok((first, rows))
}

/// Reads what [`crate::sweep::write_rows_csv`] wrote for `n` inputs: `method, "grid", sample, x0_1..x0_n,
/// success, error_final, reach_time, first_reach_time, y_final`, empty for a missing value, as
/// RFC 4180 CSV (a label may hold commas and quotes).
fn parse_rows_csv(text: &str, n: usize) -> Result<Vec<RunRow>, String> {
    let mut records = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(text.as_bytes())
        .into_records();
    let header = match records.next() {
        None => return Err("empty file".into()),
        Some(h) => h.map_err(|e| format!("line 1: {e}"))?,
    };
    if header.len() < 3 || header.iter().take(3).ne(["method", "grid", "sample"]) {
        let line = text.lines().next().unwrap_or_default();
        return Err(format!("not a sweep's runs.csv (header `{line}`)"));
    }
    let fields = n + 8;
    records
        .map(|record| {
            let record = record.map_err(|e| {
                let line = e.position().map_or(0, csv::Position::line);
                format!("line {line}: {e}")
            })?;
            let line = record.position().map_or(0, csv::Position::line);
            let bad = |m: String| format!("line {line}: {m}");
            if record.len() != fields {
                return Err(bad(format!(
                    "expected {fields} fields, found {}",
                    record.len()
                )));
            }
            let num = |v: &str| {
                v.parse::<f64>()
                    .map_err(|_| bad(format!("`{v}` is not a number")))
            };
            let opt = |v: &str| {
                if v.is_empty() {
                    Ok(None)
                } else {
                    num(v).map(Some)
                }
            };
            let x0 = (3..3 + n)
                .map(|i| num(&record[i]))
                .collect::<Result<_, _>>()?;
            let f = |i: usize| &record[3 + n + i];
            Ok(RunRow {
                method: Method::parse(&record[0]).map_err(bad)?,
                grid: record[1].to_string(),
                sample: record[2]
                    .parse()
                    .map_err(|_| bad(format!("`{}` is not a sample index", &record[2])))?,
                x0,
                success: match f(0) {
                    "true" => true,
                    "false" => false,
                    v => return Err(bad(format!("`{v}` is not true or false"))),
                },
                error_final: opt(f(1))?,
                reach_time: opt(f(2))?,
                first_reach_time: opt(f(3))?,
                y_final: num(f(4))?,
            })
        })
        .collect()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::sweep::write_rows_csv;

    #[test]
    fn rows_read_back_exactly() {
        let rows = vec![
            RunRow {
                method: Method::Monitoring,
                grid: "controller.mu=0.1, controller.rho=5".into(),
                sample: 3,
                x0: vec![-1.234_567_890_123_456_7, 2.0e-300],
                success: true,
                error_final: Some(1e-17),
                reach_time: None,
                first_reach_time: Some(0.1 + 0.2),
                y_final: f64::NAN,
            },
            RunRow {
                method: Method::Gradient,
                grid: String::new(),
                sample: 0,
                x0: vec![f64::MAX, -0.0],
                success: false,
                error_final: Some(f64::INFINITY),
                reach_time: Some(3.0),
                first_reach_time: None,
                y_final: -1.5,
            },
        ];
        let mut csv = Vec::new();
        write_rows_csv(&rows, 2, &mut csv).unwrap();
        let text = String::from_utf8(csv).unwrap();
        let back = parse_rows_csv(&text, 2).unwrap();
        // Written again, the same bytes: every value came back to the bit.
        let mut again = Vec::new();
        write_rows_csv(&back, 2, &mut again).unwrap();
        assert_eq!(String::from_utf8(again).unwrap(), text);
        assert_eq!(back[0].x0[0].to_bits(), rows[0].x0[0].to_bits());
        assert_eq!(back[1].x0[1].to_bits(), (-0.0f64).to_bits());
        assert!(back[0].y_final.is_nan());
        assert_eq!(back[0].grid, rows[0].grid);
    }

    /// Fields read by an RFC 4180 reader, as a spreadsheet or pandas would.
    pub(crate) fn rfc4180(text: &str) -> Vec<Vec<String>> {
        csv::ReaderBuilder::new()
            .has_headers(false)
            .from_reader(text.as_bytes())
            .records()
            .map(|r| r.unwrap().iter().map(String::from).collect())
            .collect()
    }

    #[test]
    fn labels_with_commas_and_quotes_round_trip_and_read_as_csv() {
        let row = |method: Method, grid: &str, sample| RunRow {
            method,
            grid: grid.into(),
            sample,
            x0: vec![0.5],
            success: true,
            error_final: Some(0.25),
            reach_time: None,
            first_reach_time: Some(1.0),
            y_final: -2.0,
        };
        let rows = vec![
            row(
                Method::PeriodicSwitching,
                "plant.label=\"a, b\", controller.mu=0.1",
                0,
            ),
            row(Method::Monitoring, "x=\"", 1),
            row(Method::Monitoring, "", 2),
        ];
        let mut out = Vec::new();
        write_rows_csv(&rows, 1, &mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        let back = parse_rows_csv(&text, 1).unwrap();
        assert_eq!(back.len(), 3);
        for (b, r) in back.iter().zip(&rows) {
            assert_eq!(
                (&b.method, &b.grid, b.sample),
                (&r.method, &r.grid, r.sample)
            );
        }
        let cells = rfc4180(&text);
        assert_eq!(cells[1][0], rows[0].method.name());
        assert_eq!(cells[1][1], rows[0].grid);
        assert_eq!(cells[2][1], "x=\"");
        assert_eq!(cells[3][1], "");
        assert_eq!(cells[1][2..], ["0", "0.5", "true", "0.25", "", "1", "-2"]);
        // An ordinary row is as it always was: the grid in quotes, nothing else.
        assert!(
            text.ends_with("\nmonitoring,\"\",2,0.5,true,0.25,,1,-2\n"),
            "{text}"
        );
    }

    #[test]
    fn a_runs_csv_with_a_bad_field_names_its_line() {
        let text =
            "method,grid,sample,x0_1,success,error_final,reach_time,first_reach_time,y_final\n\
                    monitoring,\"\",0,0.5,maybe,,,,1\n";
        let e = parse_rows_csv(text, 1).unwrap_err();
        assert!(e.starts_with("line 2: ") && e.contains("`maybe`"), "{e}");
        let short =
            "method,grid,sample,x0_1,success,error_final,reach_time,first_reach_time,y_final\n\
                     monitoring,\"\",0,0.5\n";
        let e = parse_rows_csv(short, 1).unwrap_err();
        assert!(e.starts_with("line 2: expected 9 fields"), "{e}");
        let unknown =
            "method,grid,sample,x0_1,success,error_final,reach_time,first_reach_time,y_final\n\
                       nope,\"\",0,0.5,true,,,,1\n";
        let e = parse_rows_csv(unknown, 1).unwrap_err();
        assert!(e.starts_with("line 2: unknown method \"nope\""), "{e}");
    }

    #[test]
    fn the_sweep_id_reads_the_grid_as_the_keys_and_values_it_sets() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scenarios/compare-ch2.8.toml"
        );
        let s = Scenario::from_file(Path::new(path)).unwrap();
        let bounds = [(-3.0, 3.0); 2];
        let id = |grid: &Grid, samples| {
            let definition = SweepDefinition {
                bounds: &bounds,
                samples,
                seed: 1,
                grid,
            };
            sweep_id(&s, &[Method::Monitoring], &definition)
        };
        let value = smesc_sim::overrides::parse_value;
        let short: Grid = vec![(
            crate::sweep::grid_key("mu"),
            vec![value("0.1"), value("0.2")],
        )];
        let long: Grid = vec![(
            crate::sweep::grid_key("controller.mu"),
            vec![value("0.10"), value("0.2")],
        )];
        assert_eq!(id(&short, 5), id(&long, 5));
        assert_eq!(id(&short, 5).len(), 16);
        assert_ne!(id(&short, 5), id(&short, 6));
        let other: Grid = vec![("controller.mu".into(), vec![value("0.1"), value("0.3")])];
        assert_ne!(id(&short, 5), id(&other, 5));
    }
}
