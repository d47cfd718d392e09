//! `smesc runs`: the runs of an archive (the folder `smesc serve --archive` keeps), without the
//! server.

use std::fmt::Write as _;
use std::path::PathBuf;

use clap::Args;
use smesc_sim::archive::{Archive, Listing, RunEntry, MAX_LIST_ENTRIES};
use smesc_sim::numfmt::fmt_num;

use crate::InputError;

/// List the runs of an archive folder, newest first.
///
/// Each run folder is what `smesc serve` (one folder per method of a run), `smesc run --out`
/// or `smesc loop --out` writes, named YYYYMMDDTHHMMSSZ-<scenario>-<method>-<id>. A folder
/// that cannot be read as a run (no summary, a summary that is not JSON or cut short, a trace
/// cut short) is listed as damaged with the reason. At most 1000 runs are read (the newest);
/// the last line says how many more there are.
///
/// Example: smesc runs out/serve-archive --json
#[derive(Debug, Args)]
pub(crate) struct RunsArgs {
    /// The archive folder [default: out/serve-archive, where smesc serve keeps its runs].
    #[arg(value_name = "DIR")]
    dir: Option<PathBuf>,
    /// Print the listing as JSON (root, entries, left_off) instead of the table.
    #[arg(long)]
    json: bool,
    /// At most this many runs, the newest (1 to 1000).
    #[arg(long, value_name = "N", default_value_t = MAX_LIST_ENTRIES as u64,
          value_parser = clap::value_parser!(u64).range(1..=MAX_LIST_ENTRIES as u64))]
    limit: u64,
}

pub(crate) fn run(args: &RunsArgs) -> anyhow::Result<()> {
    let root = args
        .dir
        .clone()
        .unwrap_or_else(|| PathBuf::from(smesc_sim::archive::DEFAULT_SERVE_ARCHIVE));
    let archive = Archive::open(&root).map_err(|e| InputError(e.into()))?;
    let listing = archive.list_at_most(args.limit as usize)?;
    if args.json {
        let v = serde_json::json!({
            "root": root,
            "entries": listing.entries,
            "left_off": listing.left_off,
        });
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        out!("{}", table(&root, &listing));
    }
    Ok(())
}

fn cell(v: Option<&str>) -> String {
    v.unwrap_or("-").to_string()
}

fn row(e: &RunEntry) -> [String; 9] {
    let count = match (e.samples, e.steps) {
        (Some(n), _) => format!("{n} samples"),
        (None, Some(n)) => format!("{n} steps"),
        _ => "-".to_string(),
    };
    let status = match &e.reason {
        Some(r) => format!("{}: {r}", e.status.name()),
        None => e.status.name().to_string(),
    };
    let what = match (&e.scenario, &e.plant) {
        (Some(s), Some(p)) => format!("{s} ({p})"),
        (s, p) => cell(s.as_deref().or(p.as_deref())),
    };
    [
        cell(e.when.as_deref()),
        serde_json::to_value(e.kind)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default(),
        what,
        cell(e.method.as_deref()),
        cell(e.stop_reason.as_deref()),
        e.best_y.map_or("-".to_string(), fmt_num),
        count,
        e.id.clone(),
        status,
    ]
}

/// The listing as a text table, one run a line, with its folder's name.
fn table(root: &std::path::Path, listing: &Listing) -> String {
    let mut s = String::new();
    if listing.entries.is_empty() {
        let _ = writeln!(s, "{}: no runs", root.display());
        return s;
    }
    let head = [
        "when",
        "kind",
        "scenario (plant)",
        "method",
        "stop",
        "best y",
        "length",
        "folder",
        "status",
    ];
    let rows: Vec<[String; 9]> = listing.entries.iter().map(row).collect();
    let mut width = head.map(str::len);
    for r in &rows {
        for (w, c) in width.iter_mut().zip(r) {
            *w = (*w).max(c.chars().count());
        }
    }
    let line = |s: &mut String, cells: &[&str]| {
        let mut text = String::new();
        for (i, (c, w)) in cells.iter().zip(width).enumerate() {
            if i + 1 == cells.len() {
                text.push_str(c);
            } else {
                let _ = write!(text, "{c:<w$}  ");
            }
        }
        let _ = writeln!(s, "{}", text.trim_end());
    };
    line(&mut s, &head);
    for r in &rows {
        line(&mut s, &r.each_ref().map(String::as_str));
    }
    let _ = writeln!(
        s,
        "{} run{} in {}{}",
        rows.len(),
        if rows.len() == 1 { "" } else { "s" },
        root.display(),
        if listing.left_off > 0 {
            format!(", {} older left out (--limit)", listing.left_off)
        } else {
            String::new()
        }
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use smesc_sim::archive::{Kind, Status};

    fn entry() -> RunEntry {
        RunEntry {
            id: "20261224T003417Z-bowl-monitoring-0a1b2c".into(),
            path: "a/20261224T003417Z-bowl-monitoring-0a1b2c".into(),
            when: Some("2026-12-24T00:34:17Z".into()),
            kind: Kind::Sim,
            scenario: Some("bowl".into()),
            plant: Some("static".into()),
            method: Some("monitoring".into()),
            stop_reason: Some("end".into()),
            best_y: Some(-0.001107),
            y_final: Some(-0.001107),
            steps: Some(200_000),
            samples: None,
            t_end: Some(20.0),
            status: Status::Complete,
            reason: None,
            trace: Some("trace.csv".into()),
            has_scenario: true,
            checkpoint: None,
        }
    }

    #[test]
    fn the_table_has_a_line_per_run_and_says_what_is_damaged() {
        let mut bad = entry();
        bad.id = "20261224T003418Z-x-gradient-000001".into();
        bad.status = Status::Damaged;
        bad.reason = Some("no summary.json".into());
        bad.kind = Kind::Loop;
        (
            bad.scenario,
            bad.plant,
            bad.stop_reason,
            bad.best_y,
            bad.steps,
        ) = (Some("x".into()), None, None, None, None);
        let listing = Listing {
            entries: vec![entry(), bad],
            left_off: 3,
        };
        let text = table(std::path::Path::new("a"), &listing);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 4, "{text}");
        assert!(lines[0].starts_with("when  "), "{text}");
        assert_eq!(
            lines[1].split_whitespace().collect::<Vec<_>>(),
            [
                "2026-12-24T00:34:17Z",
                "sim",
                "bowl",
                "(static)",
                "monitoring",
                "end",
                "-0.001107",
                "200000",
                "steps",
                "20261224T003417Z-bowl-monitoring-0a1b2c",
                "complete"
            ]
        );
        assert!(
            lines[2].ends_with("damaged: no summary.json"),
            "{}",
            lines[2]
        );
        assert!(lines[2].contains(" loop "), "{}", lines[2]);
        assert_eq!(lines[3], "2 runs in a, 3 older left out (--limit)");
        let empty = table(std::path::Path::new("a"), &Listing::default());
        assert_eq!(empty, "a: no runs\n");
    }
}
