//! `smesc figures`: the simulation figures of the thesis (`smesc_lab::figures`).

use std::path::PathBuf;

use clap::Args;
use smesc_lab::figures::{generate, FiguresOptions};
use smesc_plot::Formats;

use crate::words::Words;

/// Regenerate the simulation figures of the thesis (Figs 2.6-2.12, 3.2-3.4, 4.1-4.6).
///
/// Runs the shipped scenarios and writes one image per figure panel into DIR, named after the
/// figure number (fig-2.6a.png, fig-2.7.png, fig-2.8a.png, ...; zoomed details as
/// fig-2.8b-detail.png), and DIR/index.md: for each figure, what it shows, how it compares with
/// the thesis figure, the scenario behind it, and what the run measured; every number in that
/// text comes from the runs. Chapter 4's figures (dynamic plants) show the runs as the thesis
/// prints them, with their open loops and, where it helps, the run from rest or the working
/// recipe for contrast.
///
/// Example: smesc figures --out docs/figures
#[derive(Debug, Args)]
pub(crate) struct FiguresArgs {
    /// Output folder for the images and index.md.
    #[arg(long, value_name = "DIR", default_value = "out/figures")]
    out: PathBuf,
    /// The folder holding the shipped scenarios.
    #[arg(long, value_name = "DIR", default_value = "scenarios")]
    scenarios: PathBuf,
    /// Shorter runs (t_end at most 4 s) for a quick look or a test; the index says so.
    #[arg(long)]
    quick: bool,
    /// Image format: png, svg or both.
    #[arg(long, value_name = "png|svg|both", default_value = "png", value_parser = Words::<Formats>::new())]
    format: Formats,
}

pub(crate) fn run(args: &FiguresArgs) -> anyhow::Result<()> {
    let opts = FiguresOptions {
        out: args.out.clone(),
        scenarios: args.scenarios.clone(),
        quick: args.quick,
        formats: args.format,
    };
    let (_, index) = generate(&opts, |f| outln!("Fig. {}: {}", f.id, f.files.join(", ")))?;
    outln!("wrote {}", index.display());
    Ok(())
}
