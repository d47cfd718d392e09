//! The simulation figures of the thesis, regenerated from the shipped scenarios, with an index
//! page (`smesc figures`).
//!
//! Each figure is a `Spec` beside the function that draws it (chapter 2 in `ch2`, chapter 3 in
//! `ch3`, chapter 4 in `ch4`): its number, the thesis' caption, the scenarios, and two templates,
//! what the files show and how they compare with the thesis, whose numbers are filled from the
//! [`Facts`] the drawing measured (see [`text`]). Chapter 4's figures draw the LTI plants of the
//! ch. 4.5 scenarios with their open loops (the input held at `v(0)`) for contrast.

mod ch2;
mod ch3;
mod ch4;
mod measure;
mod run;
pub mod text;

use std::fmt::Write as _;
use std::path::PathBuf;

use smesc_plot::Formats;

pub use text::Facts;

use crate::{Field, LabError};
use run::Ctx;

/// `t_end` of every run under [`FiguresOptions::quick`] (s).
pub const QUICK_T_END: f64 = 4.0;

/// What to draw, from where, into where.
#[derive(Clone, Debug, PartialEq)]
pub struct FiguresOptions {
    /// Output folder for the images and `index.md` (created if needed).
    pub out: PathBuf,
    /// The folder holding the shipped scenarios.
    pub scenarios: PathBuf,
    /// Cut every run to [`QUICK_T_END`] (a quick look or a test; the index says so).
    pub quick: bool,
    /// Image formats.
    pub formats: Formats,
}

/// One thesis figure: what the thesis shows, and how to draw and describe ours.
struct Spec {
    /// Figure number, e.g. `2.8`.
    id: &'static str,
    /// What the thesis figure shows (after its caption): the thesis' own words and numbers.
    caption: &'static str,
    /// The scenario files behind it (under the scenarios folder).
    scenarios: &'static [&'static str],
    /// What the regenerated files show (a template filled from the drawing's facts).
    shows: &'static str,
    /// How they compare with the thesis figure (a template filled from the drawing's facts).
    compare: &'static str,
    /// Draws the figure.
    draw: fn(&mut Ctx) -> Result<Drawn, LabError>,
}

/// What a figure's drawing returns.
struct Drawn {
    /// The file names written.
    files: Vec<String>,
    /// What the runs measured, in one sentence per run.
    measured: String,
    /// The values its templates are filled from.
    facts: Facts,
}

/// A drawn figure, as the index presents it.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// Figure number, e.g. `2.8`.
    pub id: &'static str,
    /// The thesis' caption.
    pub caption: &'static str,
    /// The scenario files behind it.
    pub scenarios: &'static [&'static str],
    /// The file names written (PNG and/or SVG).
    pub files: Vec<String>,
    /// What the files show.
    pub shows: String,
    /// How they compare with the thesis.
    pub compare: String,
    /// What the runs measured.
    pub measured: String,
    /// The values `shows` and `compare` were filled from.
    pub facts: Facts,
}

/// Every figure, in the thesis' order.
const SPECS: [&Spec; 16] = [
    &ch2::FIG_2_6,
    &ch2::FIG_2_7,
    &ch2::FIG_2_8,
    &ch2::FIG_2_9,
    &ch2::FIG_2_10,
    &ch2::FIG_2_11,
    &ch2::FIG_2_12,
    &ch3::FIG_3_2,
    &ch3::FIG_3_3,
    &ch3::FIG_3_4,
    &ch4::FIG_4_1,
    &ch4::FIG_4_2,
    &ch4::FIG_4_3,
    &ch4::FIG_4_4,
    &ch4::FIG_4_5,
    &ch4::FIG_4_6,
];

/// The templates of every figure, `(id, shows, compare)`, for checks of their text.
#[must_use]
pub fn templates() -> Vec<(&'static str, &'static str, &'static str)> {
    SPECS.iter().map(|s| (s.id, s.shows, s.compare)).collect()
}

/// Runs the shipped scenarios and writes one image per figure panel into `opts.out`, named
/// after the figure number (`fig-2.6a.png`, `fig-2.7.png`, `fig-2.8b-detail.png`, ...), and
/// `index.md`. `drawn` is called with each figure as soon as its files are written. Returns
/// the figures and the index's path.
pub fn generate(
    opts: &FiguresOptions,
    mut drawn: impl FnMut(&Figure),
) -> Result<(Vec<Figure>, PathBuf), LabError> {
    if !opts.scenarios.is_dir() {
        return Err(LabError::option_value(
            Field::Scenarios,
            opts.scenarios.display().to_string(),
            "not a folder (run from the repository root, or name the folder of the shipped scenarios)",
        ));
    }
    let out = &opts.out;
    // An output folder that cannot be made (a file in its place, a read-only place) is a bad
    // `--out`, found before any figure is drawn.
    std::fs::create_dir_all(out).map_err(|e| {
        LabError::option_value(
            Field::Out,
            out.display().to_string(),
            format!("cannot create the output folder: {e}"),
        )
    })?;
    let mut ctx = Ctx::new(opts);
    let mut figures = Vec::new();
    for spec in SPECS {
        let figure = draw(spec, &mut ctx).map_err(|e| LabError::Figure {
            id: spec.id.into(),
            source: Box::new(e),
        })?;
        drawn(&figure);
        figures.push(figure);
    }
    let path = out.join("index.md");
    std::fs::write(&path, index_markdown(&figures, opts.quick))
        .map_err(LabError::io(format!("cannot write {}", path.display())))?;
    Ok((figures, path))
}

fn draw(spec: &Spec, ctx: &mut Ctx) -> Result<Figure, LabError> {
    let d = (spec.draw)(ctx)?;
    let fill = |template| {
        text::fill(template, &d.facts)
            .map_err(|m| LabError::Unmeasurable(format!("the index text: {m}")))
    };
    Ok(Figure {
        id: spec.id,
        caption: spec.caption,
        scenarios: spec.scenarios,
        shows: fill(spec.shows)?,
        compare: fill(spec.compare)?,
        files: d.files,
        measured: d.measured,
        facts: d.facts,
    })
}

/// The index page.
fn index_markdown(figures: &[Figure], quick: bool) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Thesis simulation figures, regenerated\n");
    let _ = writeln!(
        s,
        "Written by `smesc figures{}`. Each figure of the thesis' simulation chapters is drawn \
         from the shipped scenarios (folder `scenarios/`); file names follow the figure \
         numbers, with `a`/`b` for the panels and `-detail`/`-start` for the zoomed insets, \
         which are separate images here. Units are arbitrary (a.u.) except time (s). Every \
         number under **Shows**, **Compared with the thesis** and **Measured** comes from the \
         runs that drew the figure or their scenarios; the thesis' own numbers are under \
         **Thesis** or said to be the thesis'.\n",
        if quick { " --quick" } else { "" }
    );
    if quick {
        let _ = writeln!(
            s,
            "**Quick run:** every scenario was cut to t_end = {QUICK_T_END} s, so the runs stop \
             before they converge and the measured numbers are not those of the thesis' \
             settings. Run without `--quick` for the real figures.\n"
        );
    }
    let scenario_list = |f: &Figure| {
        let names: Vec<String> = f
            .scenarios
            .iter()
            .map(|n| format!("`scenarios/{n}`"))
            .collect();
        names.join(", ")
    };
    let _ = writeln!(s, "| figure | status | files | scenario |");
    let _ = writeln!(s, "| --- | --- | --- | --- |");
    for f in figures {
        let files = pngs_or_all(&f.files).join(", ");
        let _ = writeln!(s, "| {} | drawn | {files} | {} |", f.id, scenario_list(f));
    }
    let _ = writeln!(s);
    for f in figures {
        let _ = writeln!(s, "## Fig. {}\n", f.id);
        let _ = writeln!(s, "**Thesis:** {}\n", f.caption);
        let _ = writeln!(s, "**Scenario:** {}\n", scenario_list(f));
        let _ = writeln!(s, "**Shows:** {}\n", f.shows);
        let _ = writeln!(s, "**Compared with the thesis:** {}\n", f.compare);
        let _ = writeln!(s, "**Measured:** {}.\n", f.measured);
        for file in pngs_or_all(&f.files) {
            let _ = writeln!(s, "![{file}]({file})\n");
        }
    }
    s
}

/// The PNG files if there are any (the index shows one image per panel), else all.
fn pngs_or_all(files: &[String]) -> Vec<String> {
    let png: Vec<String> = files
        .iter()
        .filter(|f| f.ends_with(".png"))
        .cloned()
        .collect();
    if png.is_empty() {
        files.to_vec()
    } else {
        png
    }
}

/// File names (not paths) of what was written.
fn names(paths: &[PathBuf]) -> Vec<String> {
    paths
        .iter()
        .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The captions once stated measured numbers typed into the source beside the live
    /// "Measured:" line. No template may hold a number of its own now, except references and
    /// the thesis' numbers in sentences that say so.
    #[test]
    fn no_template_types_a_number() {
        for (id, shows, compare) in templates() {
            for (part, t) in [("shows", shows), ("compare", compare)] {
                let typed = text::typed_numbers(t);
                assert!(
                    typed.is_empty(),
                    "Fig. {id} {part}: typed numbers {typed:?} in \"{t}\""
                );
                assert!(text::placeholders(t).is_ok(), "Fig. {id} {part}");
            }
        }
    }

    #[test]
    fn every_figure_has_its_own_number_and_scenarios() {
        let ids: Vec<&str> = SPECS.iter().map(|s| s.id).collect();
        let mut unique = ids.clone();
        unique.sort_unstable();
        unique.dedup();
        assert_eq!(ids.len(), unique.len());
        assert!(SPECS.iter().all(|s| !s.scenarios.is_empty()));
    }

    #[test]
    fn an_out_folder_that_cannot_be_made_is_a_bad_out() {
        let file =
            std::env::temp_dir().join(format!("smesc-lab-figures-out-file-{}", std::process::id()));
        std::fs::write(&file, "in the way").unwrap();
        let opts = FiguresOptions {
            out: file.clone(),
            scenarios: std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios"),
            quick: true,
            formats: Formats::Svg,
        };
        let e = generate(&opts, |_| {}).unwrap_err();
        let m = e.to_string();
        assert!(e.is_input(), "{m}");
        assert!(
            m.starts_with("out ") && m.contains("smesc-lab-figures-out-file"),
            "{m}"
        );
        // The reason once, not the error and its source twice.
        assert_eq!(m.matches("exists").count(), 1, "{m}");
        let _ = std::fs::remove_file(&file);
    }

    #[test]
    fn a_missing_scenarios_folder_is_an_input_error() {
        let opts = FiguresOptions {
            out: std::env::temp_dir().join("smesc-lab-figures-never-written"),
            scenarios: "no-such-folder".into(),
            quick: true,
            formats: Formats::Svg,
        };
        let e = generate(&opts, |_| {}).unwrap_err();
        assert!(
            e.is_input() && e.to_string().contains("no-such-folder"),
            "{e}"
        );
        assert!(
            !opts.out.exists(),
            "nothing is written before the input is checked"
        );
    }
}
