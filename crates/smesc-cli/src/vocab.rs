//! The command line's vocabulary: the grammars of the flags whose values have a syntax of
//! their own (`--box MIN:MAX,...`, `--grid KEY=V1,V2,...`, `--shard I/N`), parsed here into the
//! typed values the libraries take, and the flag of each field a library error names (a
//! library says `bounds`, the user reads `--box`).

use std::error::Error;

use smesc_lab::sweep::{grid_key, Bounds, Grid, Shard};
use smesc_lab::{Field, LabError};
use smesc_loop::{LoopError, LoopField};
use smesc_sim::overrides::parse_value;

use crate::InputError;

fn bad(flag: &str, message: String) -> anyhow::Error {
    InputError(anyhow::anyhow!("{flag}: {message}")).into()
}

/// `--box`: `MIN:MAX` for every one of `n` inputs, or `MIN:MAX,MIN:MAX,...` one per input.
pub(crate) fn parse_box(text: &str, n: usize) -> anyhow::Result<Bounds> {
    let bad = |m: String| bad("--box", format!("`{text}`: {m}"));
    let parts: Vec<(f64, f64)> = text
        .split(',')
        .map(|p| {
            let (lo, hi) = p
                .split_once(':')
                .ok_or_else(|| bad(format!("`{p}` is not MIN:MAX")))?;
            let num = |v: &str| {
                v.trim()
                    .parse::<f64>()
                    .map_err(|_| bad(format!("`{v}` is not a number")))
            };
            let (lo, hi) = (num(lo)?, num(hi)?);
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(bad(format!("needs finite MIN <= MAX, got {lo}:{hi}")));
            }
            Ok((lo, hi))
        })
        .collect::<anyhow::Result<_>>()?;
    let ranges = match parts.len() {
        1 => vec![parts[0]; n],
        k if k == n => parts,
        k => {
            return Err(bad(format!(
                "gives {k} ranges; give one for all inputs or one per input ({n})"
            )))
        }
    };
    Ok(Bounds::new(ranges)?)
}

/// `--grid KEY=V1,V2,...`, one axis per flag (a key without a dot is under `controller.`).
pub(crate) fn parse_grid(flags: &[String]) -> anyhow::Result<Grid> {
    flags
        .iter()
        .map(|g| {
            let (key, values) = g
                .split_once('=')
                .ok_or_else(|| bad("--grid", format!("`{g}` is not KEY=V1,V2,...")))?;
            let values: Vec<_> = values.split(',').map(|v| parse_value(v.trim())).collect();
            if values.iter().any(|v| v.as_str() == Some("")) {
                return Err(bad("--grid", format!("`{g}` has an empty value")));
            }
            Ok((grid_key(key), values))
        })
        .collect()
}

/// `--shard I/N` with `0 <= I < N`.
pub(crate) fn parse_shard(text: &str) -> anyhow::Result<Shard> {
    let bad = |m: String| bad("--shard", format!("`{text}`: {m}"));
    let (i, n) = text
        .split_once('/')
        .ok_or_else(|| bad("is not I/N (shard I of N, I from 0 to N-1)".into()))?;
    let num = |v: &str| {
        v.trim()
            .parse::<usize>()
            .map_err(|_| bad(format!("`{v}` is not a whole number")))
    };
    let (index, count) = (num(i)?, num(n)?);
    if count == 0 || index >= count {
        return Err(bad(format!(
            "needs N >= 1 and I from 0 to N-1, got I = {index}, N = {count}"
        )));
    }
    Ok(Shard::new(index, count)?)
}

/// The flag (or argument, or command) that gives a study's field.
pub(crate) fn lab_flag(field: Field) -> &'static str {
    match field {
        Field::Bounds => "--box",
        Field::Grid => "--grid",
        Field::Shard => "--shard",
        Field::Samples => "--samples",
        Field::Methods => "--methods",
        Field::Method => "--method",
        Field::Probe => "--probe",
        Field::GradBound => "--grad-bound",
        Field::Noise => "--noise",
        Field::SettlingTime => "--settling-time",
        Field::Resolution => "--resolution",
        Field::Basin => "--basin",
        // `smesc tune` keeps the scenario's dt (or chooses it with --free-dt).
        Field::Dt => "dt",
        Field::Tuning => "smesc tune",
        Field::Scenario => "--compare-sim",
        Field::Direction => "--direction",
        Field::Intervals => "--intervals",
        Field::Param => "--param",
        Field::Saturation => "--saturation",
        Field::Values => "--values",
        Field::Scenarios => "--scenarios",
        Field::Out => "--out",
        Field::Dir => "--dir",
        Field::Page => "--write-docs",
        Field::ShardDirs => "SHARD_DIR",
    }
}

/// The flag that gives a loop's option.
pub(crate) fn loop_flag(field: LoopField) -> &'static str {
    match field {
        LoopField::Sets => "--set",
        LoopField::PlantCmd => "--plant-cmd",
        LoopField::Endpoint => "--plant-cmd/--connect",
        LoopField::Device => "[loop.plant]",
    }
}

/// A loop's error in the command line's words.
pub(crate) fn loop_text(e: &LoopError) -> String {
    match e {
        LoopError::Option { field, message } => format!("{}: {message}", loop_flag(*field)),
        LoopError::NoPlant => "no plant to drive: give --plant-cmd \"COMMAND\" or --connect \
                               HOST:PORT, or `plant_cmd` or `connect` in the scenario's [loop] \
                               table"
            .to_string(),
        LoopError::Occupied { dir, step } => format!(
            "{} holds a run (checkpoint at step {step}): continue it with --resume {}, or \
             choose another output folder, or start over with --overwrite",
            dir.display(),
            dir.display()
        ),
        LoopError::Complete {
            path,
            step,
            planned,
        } => format!(
            "{}: the run is complete ({step} of {planned} samples); to go on, extend it with \
             --set loop.t_end=... or --set loop.samples=...",
            path.display()
        ),
        other => other.to_string(),
    }
}

/// One error of a chain in the command line's words.
fn describe(e: &(dyn Error + 'static)) -> String {
    if let Some(lab) = e.downcast_ref::<LabError>() {
        return lab.render(&|f| lab_flag(f).to_string());
    }
    if let Some(lp) = e.downcast_ref::<LoopError>() {
        return loop_text(lp);
    }
    if let Some(web) = e.downcast_ref::<smesc_web::WebError>() {
        return crate::serve_cmd::flag_message(web).unwrap_or_else(|| web.to_string());
    }
    e.to_string()
}

/// An error and its causes on one line, each once (as [`smesc_sim::error::chain_text`]), with
/// the fields of the libraries' errors named by their flags.
pub(crate) fn chain_text(err: &(dyn Error + 'static)) -> String {
    smesc_sim::error::chain_text_with(err, describe)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn text(r: anyhow::Result<impl std::fmt::Debug>) -> String {
        chain_text(r.unwrap_err().as_ref())
    }

    #[test]
    fn the_grammars_parse_what_they_did_and_refuse_naming_the_flag() {
        assert_eq!(parse_box("-3:3", 2).unwrap().ranges(), &[(-3.0, 3.0); 2]);
        assert_eq!(
            parse_box("-3:3,0:1", 2).unwrap().ranges(),
            &[(-3.0, 3.0), (0.0, 1.0)]
        );
        assert_eq!(
            text(parse_box("3:-3", 2)),
            "--box: `3:-3`: needs finite MIN <= MAX, got 3:-3"
        );
        assert_eq!(
            text(parse_box("-3:3,0:1,0:2", 2)),
            "--box: `-3:3,0:1,0:2`: gives 3 ranges; give one for all inputs or one per input (2)"
        );
        assert_eq!(
            text(parse_box("a:1", 1)),
            "--box: `a:1`: `a` is not a number"
        );
        let g = parse_grid(&["mu=0.05,0.1".into(), "controller.rho=5".into()]).unwrap();
        assert_eq!(g[0].0, "controller.mu");
        assert_eq!(g[0].1, vec![parse_value("0.05"), parse_value("0.1")]);
        assert_eq!(g[1].0, "controller.rho");
        assert_eq!(
            text(parse_grid(&["mu".into()])),
            "--grid: `mu` is not KEY=V1,V2,..."
        );
        assert_eq!(
            text(parse_grid(&["mu=1,".into()])),
            "--grid: `mu=1,` has an empty value"
        );
        assert_eq!(parse_shard("2/5").unwrap(), Shard::new(2, 5).unwrap());
        for bad in ["5/5", "1/0", "1", "a/2", "-1/2"] {
            let e = text(parse_shard(bad));
            assert!(e.starts_with(&format!("--shard: `{bad}`: ")), "{bad}: {e}");
        }
    }

    #[test]
    fn library_errors_are_printed_with_the_flags() {
        let e = LabError::option_value(Field::Param, "nu", "expected mu");
        assert_eq!(e.to_string(), "param nu: expected mu");
        assert_eq!(chain_text(&e), "--param nu: expected mu");
        let wrapped = anyhow::Error::from(LabError::option(Field::Samples, "must be in 1..=9"))
            .context("sweep");
        assert_eq!(
            chain_text(wrapped.as_ref()),
            "sweep: --samples: must be in 1..=9"
        );
        let e = LoopError::option(LoopField::Sets, "`x` is not KEY=VALUE");
        assert_eq!(chain_text(&e), "--set: `x` is not KEY=VALUE");
        assert!(chain_text(&LoopError::NoPlant).contains("--plant-cmd \"COMMAND\""));
        let e = LoopError::option(LoopField::Endpoint, "give one or the other");
        assert_eq!(e.to_string(), "endpoint: give one or the other");
        assert_eq!(
            chain_text(&e),
            "--plant-cmd/--connect: give one or the other"
        );
        let occupied = LoopError::Occupied {
            dir: "out/run".into(),
            step: 40,
        };
        assert!(!occupied.to_string().contains("--"), "{occupied}");
        assert_eq!(
            chain_text(&occupied),
            "out/run holds a run (checkpoint at step 40): continue it with --resume out/run, or \
             choose another output folder, or start over with --overwrite"
        );
        let complete = LoopError::Complete {
            path: "out/run/checkpoint.json".into(),
            step: 100,
            planned: 100,
        };
        assert!(!complete.to_string().contains("--"), "{complete}");
        assert!(
            chain_text(&complete).ends_with("--set loop.t_end=... or --set loop.samples=..."),
            "{}",
            chain_text(&complete)
        );
        // Every field has a flag of its own.
        let flags: std::collections::HashSet<_> = Field::ALL.iter().map(|&f| lab_flag(f)).collect();
        assert_eq!(flags.len(), Field::ALL.len());
    }
}
