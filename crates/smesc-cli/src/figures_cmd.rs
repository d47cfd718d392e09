//! `smesc figures`: the simulation figures of the thesis (`smesc_lab::figures`).

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError};

use clap::Args;
use smesc_lab::figures::{generate, templates, FiguresOptions};
use smesc_plot::Formats;

use crate::status::{CountStatus, Status, StatusArgs};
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
/// While it runs, a status on standard error: on a terminal one line rewritten about once a
/// second, the figures done and the one being computed; elsewhere nothing unless
/// --status-every; --status json writes one JSON object per line instead (keys done, total,
/// current, elapsed_s).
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
    #[command(flatten)]
    status: StatusArgs,
}

pub(crate) fn run(args: &FiguresArgs) -> anyhow::Result<()> {
    let opts = FiguresOptions {
        out: args.out.clone(),
        scenarios: args.scenarios.clone(),
        quick: args.quick,
        formats: args.format,
    };
    let status = Status::new(&args.status);
    let ids: Vec<&str> = templates().into_iter().map(|(id, _, _)| id).collect();
    let count = CountStatus::new(&status, "figures", ids.len());
    let done = AtomicUsize::new(0);
    let (stop, stopped) = mpsc::channel::<()>();
    let drawn = std::thread::scope(|scope| {
        if !status.is_off() {
            // The figure in progress, once per period, however long it takes.
            let (done, ids, count, status) = (&done, &ids, &count, &status);
            scope.spawn(move || loop {
                let k = done.load(Ordering::SeqCst);
                let current = ids.get(k).map(|id| format!("Fig. {id}"));
                count.progress(k, current.as_deref());
                if !matches!(
                    stopped.recv_timeout(status.every()),
                    Err(RecvTimeoutError::Timeout)
                ) {
                    break;
                }
            });
        }
        let drawn = generate(&opts, |f| {
            status.suspend(|| outln!("Fig. {}: {}", f.id, f.files.join(", ")));
            let k = done.fetch_add(1, Ordering::SeqCst) + 1;
            if k < ids.len() {
                count.changed(k, Some(&format!("Fig. {}", ids[k])));
            }
        });
        drop(stop);
        drawn
    });
    let (_, index) = drawn?;
    count.finish();
    outln!("wrote {}", index.display());
    Ok(())
}
