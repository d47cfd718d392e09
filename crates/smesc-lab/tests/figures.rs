//! `figures::generate` under `quick`: every caption number comes from the runs that drew it.

use std::path::Path;

use smesc_lab::figures::{generate, templates, FiguresOptions, QUICK_T_END};
use smesc_lab::numfmt::fmt_num;
use smesc_plot::Formats;
use smesc_sim::{RunOptions, Scenario};

fn scenarios() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios")
}

/// The summary of a shipped scenario cut to the quick `t_end`, run apart from the figures.
fn quick_summary(file: &str) -> smesc_sim::Summary {
    let s = Scenario::from_file(&scenarios().join(file)).unwrap();
    let s = s
        .with_overrides(&[("t_end".into(), toml::Value::Float(QUICK_T_END))])
        .unwrap();
    smesc_sim::run(&s, RunOptions::default()).unwrap().summary
}

/// The numbers of a text (digit runs, with a decimal part or exponent), skipping those that
/// are part of a word (`x1`, `σ2`).
fn numbers(s: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut current = String::new();
    let mut in_word = false;
    for c in s.chars().chain([' ']) {
        let numeric = c.is_ascii_digit() || (!current.is_empty() && matches!(c, '.' | 'e' | '-'));
        if numeric && !in_word {
            current.push(c);
            continue;
        }
        if !current.is_empty() {
            out.push(current.trim_end_matches(['.', 'e', '-']).to_string());
            current.clear();
        }
        in_word = c.is_alphanumeric() || c == '_';
    }
    out
}

/// Every number in what the index says a figure shows and how it compares with the
/// thesis is either in one of the facts the drawing measured, or a reference (an equation or
/// figure number) or a thesis' number the template cites; and the facts follow the runs.
#[test]
fn quick_captions_take_their_numbers_from_the_runs() {
    let out = std::env::temp_dir().join(format!("smesc-lab-figures-{}", std::process::id()));
    let opts = FiguresOptions {
        out: out.clone(),
        scenarios: scenarios(),
        quick: true,
        formats: Formats::Svg,
    };
    let mut seen = Vec::new();
    let (figures, index) = generate(&opts, |f| seen.push(f.id)).expect("the figures are drawn");
    assert_eq!(seen.len(), 16, "one callback per figure");
    let page = std::fs::read_to_string(&index).unwrap();
    let templates = templates();
    for (f, (id, shows, compare)) in figures.iter().zip(&templates) {
        assert_eq!(f.id, *id);
        let fact_numbers: Vec<String> = f
            .facts
            .names()
            .flat_map(|n| numbers(f.facts.get(n).unwrap()))
            .collect();
        for (rendered, template) in [(&f.shows, shows), (&f.compare, compare)] {
            let cited = numbers(template);
            for n in numbers(rendered) {
                assert!(
                    fact_numbers.contains(&n) || cited.contains(&n),
                    "Fig. {id}: {n} in \"{rendered}\" is neither measured nor in its template"
                );
            }
            assert!(
                page.contains(rendered.as_str()),
                "Fig. {id}: the index shows the text"
            );
        }
        for file in &f.files {
            assert!(out.join(file).exists(), "Fig. {id}: {file}");
        }
    }
    // The facts are the runs' own: the same scenarios run here give the same numbers.
    let fig = |id: &str| figures.iter().find(|f| f.id == id).unwrap();
    let s1 = quick_summary("thesis-ch4-s1.toml");
    let f42 = fig("4.2");
    assert_eq!(f42.facts.get("p_y"), Some(fmt_num(s1.y_final).as_str()));
    let open = s1.open_loop_y_final.unwrap();
    assert!(f42.compare.contains(&format!(
        "its open loop reaches y = {} by itself",
        fmt_num(open)
    )));
    let eta01 = quick_summary("thesis-ch4-s2-eta0.1-rest.toml");
    let f46 = fig("4.6");
    let rest = format!("the closed loop ends at y = {}", fmt_num(eta01.y_final));
    assert!(f46.compare.contains(&rest), "{}", f46.compare);
    let switching = quick_summary("thesis-fig-3.2.toml");
    let x_ptp = switching
        .residual
        .x_ptp
        .iter()
        .copied()
        .fold(f64::NAN, f64::max);
    assert!(fig("3.2")
        .compare
        .contains(&format!("largest peak-to-peak {}", fmt_num(x_ptp))));
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn numbers_are_read_out_of_prose() {
    assert_eq!(
        numbers("ends at y = -7.088, ||z|| = 3.345e-2 (x1, z2) after 30000 s."),
        ["7.088", "3.345e-2", "30000"]
    );
}
