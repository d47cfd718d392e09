//! A generated corpus of malformed scenarios and command lines: bad types, out-of-range values,
//! unknown keys in every table, huge values, bad paths and bad flags. Every input must be
//! refused as bad input (exit code 2) with a message that names the key or flag, stays short,
//! does not panic, and leaves no file outside the output folder.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{text, tmp};

/// The scenario every malformed one is made from: valid, short, with every table.
const BASE: &[(&str, &str, &str)] = &[
    ("", "name", "\"hostile\""),
    ("", "t_end", "0.5"),
    ("", "dt", "1e-3"),
    ("", "record_every", "10"),
    ("plant", "kind", "\"static\""),
    ("plant", "objective", "\"-(x1^2 + x2^2)\""),
    ("plant", "x0", "[-1.0, 1.0]"),
    ("plant", "optimum", "[0.0, 0.0]"),
    ("controller", "method", "\"monitoring\""),
    ("controller", "goal", "\"max\""),
    ("controller", "period", "1.0"),
    ("controller", "ramp", "3.0"),
    ("controller", "ramp_limit", "5.0"),
    ("controller", "lambda", "1.0"),
    ("controller", "mu", "0.1"),
    ("controller", "rho", "5.0"),
    ("controller", "initial_sign", "-1.0"),
    ("noise", "std", "0.0"),
    ("noise", "seed", "3"),
    ("metrics", "tolerance", "0.1"),
    ("metrics", "tail_fraction", "0.2"),
    ("metrics", "y_tolerance", "0.01"),
    ("divergence", "enabled", "true"),
    ("divergence", "factor", "1e9"),
];

const TABLES: &[&str] = &["", "plant", "controller", "noise", "metrics", "divergence"];

/// The base scenario with `key` (dotted) set to the TOML text `value` (`None`: removed), and
/// `extra` lines appended to the table `extra_table`.
fn scenario(key: &str, value: Option<&str>, extra: Option<(&str, &str)>) -> String {
    let mut out = String::new();
    for table in TABLES {
        if !table.is_empty() {
            out.push_str(&format!("\n[{table}]\n"));
        }
        for (t, k, v) in BASE {
            if t != table {
                continue;
            }
            let dotted = if t.is_empty() {
                k.to_string()
            } else {
                format!("{t}.{k}")
            };
            if dotted == key {
                if let Some(v) = value {
                    out.push_str(&format!("{k} = {v}\n"));
                }
            } else {
                out.push_str(&format!("{k} = {v}\n"));
            }
        }
        if let Some((t, line)) = extra {
            if t == *table {
                out.push_str(line);
                out.push('\n');
            }
        }
    }
    out
}

/// One malformed input: a command line run in a fresh folder holding `scenario.toml`.
struct Case {
    class: &'static str,
    /// The command line; `scenario.toml` is the file written from `toml`.
    args: Vec<String>,
    toml: String,
    /// The message must contain this (the key or the flag).
    needle: String,
}

fn words(s: &str) -> Vec<String> {
    s.split_whitespace().map(str::to_string).collect()
}

/// The commands a malformed scenario goes through: each must refuse it before running.
fn commands() -> Vec<Vec<String>> {
    vec![
        words("run scenario.toml --out outdir"),
        words("sweep scenario.toml --samples 2 --out outdir"),
    ]
}

fn file_cases(class: &'static str, toml: String, needle: &str, out: &mut Vec<Case>) {
    for cmd in commands() {
        out.push(Case {
            class,
            args: cmd,
            toml: toml.clone(),
            needle: needle.to_string(),
        });
    }
}

fn corpus() -> Vec<Case> {
    let mut cases = Vec::new();
    // Bad types: every key given a value of a type it never takes.
    let not_number = ["\"abc\"", "true", "[1, 2]", "{ a = 1 }", "1979-05-27"];
    let not_string = ["1.5", "true", "[1]", "{ a = 1 }"];
    let not_list = ["\"abc\"", "true", "{ a = 1 }", "[\"a\", \"b\"]"];
    let not_bool = ["1", "\"yes\"", "[true]"];
    for (t, k, v) in BASE {
        let key = if t.is_empty() {
            k.to_string()
        } else {
            format!("{t}.{k}")
        };
        let bad: &[&str] = if v.starts_with('"') {
            &not_string
        } else if v.starts_with('[') {
            &not_list
        } else if *v == "true" {
            &not_bool
        } else {
            &not_number
        };
        for b in bad {
            file_cases("bad type", scenario(&key, Some(b), None), &key, &mut cases);
        }
    }
    // Out-of-range values.
    let ranges: &[(&str, &[&str])] = &[
        ("t_end", &["0.0", "-1.0", "nan", "inf", "1e300"]),
        ("dt", &["0.0", "-1e-3", "nan", "2.0"]),
        ("record_every", &["0", "-5"]),
        ("plant.x0", &["[]", "[nan, 1.0]", "[1.0, inf]"]),
        ("plant.optimum", &["[0.0]", "[0.0, 0.0, 0.0]"]),
        ("plant.kind", &["\"nonsense\"", "\"\""]),
        (
            "plant.objective",
            &["\"x1 +\"", "\"x9\"", "\"\"", "\"foo(x1)\""],
        ),
        ("controller.method", &["\"nonsense\"", "\"\""]),
        ("controller.goal", &["\"sideways\""]),
        ("controller.period", &["0.0", "-1.0", "nan"]),
        ("controller.rho", &["-5.0", "nan", "inf"]),
        ("controller.mu", &["nan", "inf"]),
        ("controller.lambda", &["nan"]),
        ("controller.ramp", &["nan"]),
        ("noise.std", &["-1.0", "nan", "inf"]),
        ("noise.seed", &["-1"]),
        ("metrics.tolerance", &["0.0", "-1.0", "nan"]),
        ("metrics.tail_fraction", &["0.0", "1.5", "-0.1", "nan"]),
        ("metrics.y_tolerance", &["0.0", "-1.0"]),
        ("divergence.factor", &["1.0", "0.5", "-1.0", "nan"]),
    ];
    for (key, values) in ranges {
        for v in *values {
            file_cases(
                "out of range",
                scenario(key, Some(v), None),
                key,
                &mut cases,
            );
        }
    }
    // Missing required keys.
    for key in ["name", "t_end", "plant.x0"] {
        file_cases("missing key", scenario(key, None, None), key, &mut cases);
    }
    // Unknown keys in every table (and in the selected method's own table).
    for table in TABLES {
        for bogus in ["bogus", "mu_", "Rho", "t-end"] {
            let key = if table.is_empty() {
                bogus.to_string()
            } else {
                format!("{table}.{bogus}")
            };
            let toml = scenario("", None, Some((table, &format!("{bogus} = 1.0"))));
            file_cases("unknown key", toml, &key, &mut cases);
        }
    }
    for bogus in ["bogus", "rh0"] {
        let toml = format!(
            "{}\n[controller.monitoring]\n{bogus} = 1.0\n",
            scenario("", None, None)
        );
        file_cases("unknown key", toml, bogus, &mut cases);
    }
    // Huge values: half-megabyte keys and strings (under the file cap), a file over the cap,
    // a long expression and numbers out of any range.
    let mega = "k".repeat(1 << 19);
    let toml = scenario("", None, Some(("controller", &format!("{mega} = 1.0"))));
    file_cases("huge", toml, "controller.kkkk", &mut cases);
    let toml = scenario("plant.kind", Some(&format!("\"{mega}\"")), None);
    file_cases("huge", toml, "plant.kind", &mut cases);
    let long_expr = format!("\"{}x1\"", "x1 + ".repeat(100_000));
    file_cases(
        "huge",
        scenario("plant.objective", Some(&long_expr), None),
        "plant.objective",
        &mut cases,
    );
    let description = format!("description = \"{}\"", "d".repeat(1 << 20));
    let over_cap = scenario("", None, Some(("", &description)));
    file_cases(
        "huge",
        over_cap,
        "larger than the limit of 1048576 bytes",
        &mut cases,
    );
    // The TOML reader names the line it cannot read, as written.
    file_cases(
        "huge",
        scenario("noise.std", Some("1e400"), None),
        "std = 1e400",
        &mut cases,
    );
    for (key, v) in [
        ("dt", "1e-300"),
        ("t_end", "1e308"),
        ("controller.rho", "-1e308"),
        ("record_every", "99999999999999999999"),
    ] {
        file_cases("huge", scenario(key, Some(v), None), key, &mut cases);
    }
    // Not a scenario at all.
    file_cases("bad file", String::new(), "name", &mut cases);
    file_cases("bad file", "= = =".into(), "scenario.toml", &mut cases);
    file_cases("bad file", "[plant\n".into(), "scenario.toml", &mut cases);
    // Bad paths.
    for p in [
        "run no/such/file.toml",
        "run /dev/zero",
        "run .",
        "run scenario.toml --out scenario.toml",
        "run scenario.toml --out scenario.toml/sub",
        "run scenario.toml --out /proc/smesc-cannot-write",
        "sweep scenario.toml --out scenario.toml",
        "compare scenario.toml --out scenario.toml/x",
        "prm --out scenario.toml",
        "prm --compare-sim no/such/file.toml --out outdir",
        "compare no/such.toml",
        "sweep /dev/zero",
        "figures --quick --scenarios . --out scenario.toml",
        "loop scenario.toml --plant-cmd true --out scenario.toml",
    ] {
        let args = words(p);
        let needle = args
            .iter()
            .skip(1)
            .find(|a| a.contains('/') || a.as_str() == "." || a.ends_with(".toml"))
            .cloned()
            .unwrap_or_else(|| args[1].clone());
        let needle = if p.contains("--out") && !p.contains("compare-sim") {
            "--out".to_string()
        } else {
            needle
        };
        cases.push(Case {
            class: "bad path",
            args,
            toml: scenario("", None, None),
            needle,
        });
    }
    // Bad flags.
    let sweep = "sweep scenario.toml --out outdir";
    let flags: &[(&str, &str)] = &[
        ("--samples 0", "--samples"),
        ("--samples 1000000000000", "--samples"),
        ("--samples 18446744073709551615", "--samples"),
        ("--samples 18446744073709551616", "--samples"),
        ("--samples=-1", "--samples"),
        ("--samples abc", "--samples"),
        ("--samples 1e12", "--samples"),
        ("--box=3:-3", "--box"),
        ("--box=a:b", "--box"),
        ("--box=1:2:3", "--box"),
        ("--box=-inf:1", "--box"),
        ("--box=nan:1", "--box"),
        ("--box=1:2,3:4,5:6", "--box"),
        ("--box=", "--box"),
        ("--grid mu", "--grid"),
        ("--grid mu=", "--grid"),
        ("--grid mu=1,,2", "--grid"),
        ("--grid bogus=1", "controller.bogus"),
        ("--grid mu=abc", "controller.mu"),
        ("--grid rho=-1", "controller.rho"),
        ("--methods nonsense", "--methods"),
        ("--threads abc", "--threads"),
        ("--threads 100000", "--threads"),
        ("--threads 18446744073709551616", "--threads"),
        ("--threads=-1", "--threads"),
        ("--seed=-1", "--seed"),
        ("--t-end=-1", "t_end"),
        ("--t-end abc", "--t-end"),
        ("--bogus", "--bogus"),
        ("--set novalue", "--set"),
        ("--set =1", "--set"),
        ("--set controller.mu=abc", "controller.mu"),
        ("--set t_end=-1", "t_end"),
        ("--set plant.kind.x=1", "plant.kind"),
        ("--set controller.bogus=1", "controller.bogus"),
    ];
    for (f, needle) in flags {
        cases.push(Case {
            class: "bad flag",
            args: words(&format!("{sweep} {f}")),
            toml: scenario("", None, None),
            needle: needle.to_string(),
        });
    }
    // Three grids whose product is over the limit of grid points.
    let values: Vec<String> = (1..=50)
        .map(|i| format!("{}", f64::from(i) * 0.01))
        .collect();
    let mut args = words(sweep);
    for key in ["mu", "rho", "lambda"] {
        args.push("--grid".into());
        args.push(format!("{key}={}", values.join(",")));
    }
    cases.push(Case {
        class: "bad flag",
        args,
        toml: scenario("", None, None),
        needle: "--grid".into(),
    });
    let run = "run scenario.toml --out outdir";
    for (f, needle) in [
        ("--plot=jpg", "--plot"),
        ("--set dt=0", "dt"),
        ("--set record_every=0", "record_every"),
        ("--set divergence.factor=0.5", "divergence.factor"),
        ("--set divergence.bogus=1", "divergence.bogus"),
        ("--max-trace-bytes abc", "--max-trace-bytes"),
        ("--max-trace-bytes 1X", "--max-trace-bytes"),
        ("--max-trace-bytes 99999999999T", "--max-trace-bytes"),
        ("--max-trace-bytes 1k", "record_every"),
        ("--set record_every=1 --set t_end=1e6", "record_every"),
        ("--bogus", "--bogus"),
    ] {
        cases.push(Case {
            class: "bad flag",
            args: words(&format!("{run} {f}")),
            toml: scenario("", None, None),
            needle: needle.into(),
        });
    }
    let prm = "prm --out outdir";
    for (f, needle) in [
        ("--beta 1:2", "--beta"),
        ("--beta a:b:c", "--beta"),
        ("--beta 0:1:10", "beta"),
        ("--beta 1:10:1000000000000000", "--beta"),
        ("--mu-prime 1:10:1000000000000000", "--mu-prime"),
        ("--chi 1:10:-3", "--chi"),
        ("--chi 1:nan:3", "--chi"),
        (
            "--beta 1:10:100000 --mu-prime 1:10:100000 --chi 1:10:100000",
            "--beta",
        ),
        ("--spacing foo", "--spacing"),
        ("--reading foo", "--reading"),
        ("--max-failures=-1", "--max-failures"),
        ("--compare-sim scenario.toml --direction 0", "--direction 0"),
        ("--compare-sim scenario.toml --direction 9", "--direction 9"),
    ] {
        cases.push(Case {
            class: "bad flag",
            args: words(&format!("{prm} {f}")),
            toml: scenario("", None, None),
            needle: needle.into(),
        });
    }
    for (f, needle) in [
        ("compare scenario.toml --methods nonsense", "--methods"),
        ("compare scenario.toml --max-trace-bytes 1k", "record_every"),
        (
            "compare scenario.toml --set controller.rho=nan",
            "controller.rho",
        ),
        (
            "scaling scenario.toml --param bogus --values 1,2",
            "--param",
        ),
        ("loop scenario.toml --bogus", "--bogus"),
        ("nonsense", "nonsense"),
    ] {
        cases.push(Case {
            class: "bad flag",
            args: words(f),
            toml: scenario("", None, None),
            needle: needle.into(),
        });
    }
    cases
}

/// Every file under `dir`, relative to it.
fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let p = e.path();
            out.push(p.strip_prefix(dir).unwrap_or(&p).to_path_buf());
            if p.is_dir() {
                stack.push(p);
            }
        }
    }
    out
}

/// Runs one case in a fresh folder `root/work`; `Err` says what went wrong.
fn check(i: usize, case: &Case, root: &Path) -> Result<(), String> {
    let root = root.join(format!("case-{i}"));
    let work = root.join("work");
    std::fs::create_dir_all(&work).map_err(|e| e.to_string())?;
    std::fs::write(work.join("scenario.toml"), &case.toml).map_err(|e| e.to_string())?;
    let o = Command::new(env!("CARGO_BIN_EXE_smesc"))
        .args(&case.args)
        .current_dir(&work)
        .output()
        .map_err(|e| e.to_string())?;
    let err = text(&o.stderr);
    let shown = common_prefix(&err);
    let problem = if o.status.code() != Some(2) {
        Some(format!("exit code {:?}", o.status.code()))
    } else if !err.contains(&case.needle) {
        Some(format!("the message does not name `{}`", case.needle))
    } else if err.contains("panicked") {
        Some("panicked".into())
    } else if err.len() > 16 * 1024 {
        Some(format!("a message of {} bytes", err.len()))
    } else {
        // Nothing outside the work folder, and in it only the scenario and the output folders.
        let outside: Vec<PathBuf> = files_under(&root)
            .into_iter()
            .filter(|p| !p.starts_with("work"))
            .collect();
        let stray: Vec<PathBuf> = files_under(&work)
            .into_iter()
            .filter(|p| {
                !(p == Path::new("scenario.toml")
                    || p.starts_with("outdir")
                    || p.starts_with("out"))
            })
            .collect();
        (!outside.is_empty() || !stray.is_empty())
            .then(|| format!("files written outside the output folder: {outside:?} {stray:?}"))
    };
    let _ = std::fs::remove_dir_all(&root);
    match problem {
        None => Ok(()),
        Some(p) => Err(format!(
            "[{}] smesc {}: {p}; stderr: {shown}",
            case.class,
            common_prefix(&case.args.join(" "))
        )),
    }
}

fn common_prefix(s: &str) -> String {
    smesc_sim::error::clip(s, 400)
}

#[test]
fn every_malformed_input_is_refused_as_bad_input() {
    let cases = corpus();
    assert!(cases.len() >= 300, "only {} inputs", cases.len());
    let root = tmp("hostile");
    let next = std::sync::atomic::AtomicUsize::new(0);
    let failures = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..2 {
            s.spawn(|| loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(case) = cases.get(i) else { break };
                if let Err(e) = check(i, case, &root) {
                    failures.lock().unwrap().push(e);
                }
            });
        }
    });
    let _ = std::fs::remove_dir_all(&root);
    let failures = failures.into_inner().unwrap();
    let tried = cases.len();
    let handled = tried - failures.len();
    eprintln!(
        "hostile corpus: {tried} inputs tried, {handled} handled (exit 2, named, nothing stray)"
    );
    assert!(
        failures.is_empty(),
        "{} of {tried} inputs were not handled:\n{}",
        failures.len(),
        failures.join("\n")
    );
}
