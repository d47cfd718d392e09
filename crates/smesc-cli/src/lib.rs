//! `smesc`: run sliding-mode extremum seeking scenarios from the command line. The whole tool
//! is this library's [`main_with_args`]: the `smesc` binary calls it with its arguments, and the
//! Python package's `smesc` command (`smesc-py`) calls it from the extension module.

/// `print!` and `println!` to standard output through [`output::write_stdout`]: never panic.
macro_rules! out { ($($arg:tt)*) => { $crate::output::write_stdout(format_args!($($arg)*)) }; }
macro_rules! outln {
    () => { out!("\n") };
    ($($arg:tt)*) => { out!("{}\n", format_args!($($arg)*)) };
}

mod bench_suite_cmd;
mod compare_cmd;
mod figures_cmd;
mod loop_cmd;
mod merge_cmd;
mod output;
mod prm_cmd;
mod run_cmd;
mod runs_cmd;
mod scaling_cmd;
mod serve_cmd;
mod status;
mod sweep_cmd;
mod tune_cmd;
mod vocab;
mod words;

use std::ffi::OsString;

use clap::{Parser, Subcommand};

/// Sliding-mode extremum seeking control: simulate, compare and tune.
///
/// A scenario file (TOML) names a plant (an objective map y = h(x) to maximize or minimize,
/// without the controller ever seeing it) and a controller. `smesc run` simulates it and writes
/// the trace and a summary. The scenarios of the thesis examples ship in `scenarios/`.
#[derive(Debug, Parser)]
#[command(name = "smesc", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    Run(run_cmd::RunArgs),
    Figures(figures_cmd::FiguresArgs),
    Prm(prm_cmd::PrmArgs),
    Scaling(scaling_cmd::ScalingArgs),
    Compare(compare_cmd::CompareArgs),
    Sweep(sweep_cmd::SweepArgs),
    Serve(serve_cmd::ServeArgs),
    Loop(loop_cmd::LoopArgs),
    Merge(merge_cmd::MergeArgs),
    Tune(tune_cmd::TuneArgs),
    BenchSuite(bench_suite_cmd::BenchSuiteArgs),
    Runs(runs_cmd::RunsArgs),
}

/// An error in what the user gave us (a scenario, a flag): exit code 2.
#[derive(Debug)]
pub(crate) struct InputError(pub anyhow::Error);

impl std::fmt::Display for InputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&vocab::chain_text(self.0.as_ref()))
    }
}

impl std::error::Error for InputError {}

/// A run that diverged (`stop_reason = "diverged"`): its summary and trace were written, and
/// the command exits with code 3.
#[derive(Debug)]
pub(crate) struct Diverged(pub String);

impl std::fmt::Display for Diverged {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Diverged {}

/// The exit codes: 0 success, 1 a failure of the machine (a file that cannot be written, a
/// thread that cannot start), 2 bad input (a scenario key, a flag, an output folder that cannot
/// be made), 3 a run that diverged.
const EXIT_FAILURE: u8 = 1;
const EXIT_INPUT: u8 = 2;
const EXIT_DIVERGED: u8 = 3;

/// An error message is cut to this many bytes: the parts that quote a scenario are bounded
/// already, this bounds the rest.
const MAX_ERROR_BYTES: usize = 8192;

/// Whether `err` is about what the user gave (exit code 2) rather than the machine (1).
fn is_input_error(err: &anyhow::Error) -> bool {
    err.chain().any(|e| {
        e.is::<InputError>()
            || e.downcast_ref::<smesc_lab::LabError>()
                .is_some_and(smesc_lab::LabError::is_input)
            || e.downcast_ref::<smesc_sim::ScenarioError>()
                .is_some_and(|s| !matches!(s, smesc_sim::ScenarioError::Io { .. }))
    })
}

/// Runs the tool on `args` (the program's name first, as `std::env::args_os` gives them) and
/// returns its exit code: what the `smesc` binary exits with. `--help`, `--version` and flag
/// errors are printed here (clap's text) rather than exiting, so the caller gets their code too.
/// Standard output is flushed before it returns.
///
/// A few outcomes still end the process at once with their own code, as the binary does:
/// `smesc loop` stopped by a signal (130), refused by the plant (4) or ended by its plant (3).
pub fn main_with_args(args: Vec<OsString>) -> i32 {
    let code = match Cli::try_parse_from(args) {
        Ok(cli) => execute(cli),
        Err(err) => {
            let _ = err.print();
            err.exit_code()
        }
    };
    let _ = std::io::Write::flush(&mut std::io::stdout());
    code
}

fn execute(cli: Cli) -> i32 {
    let result = match cli.command {
        Command::Run(args) => run_cmd::run(&args),
        Command::Figures(args) => figures_cmd::run(&args),
        Command::Prm(args) => prm_cmd::run(&args),
        Command::Scaling(args) => scaling_cmd::run(&args),
        Command::Compare(args) => compare_cmd::run(&args),
        Command::Sweep(args) => sweep_cmd::run(&args),
        Command::Serve(args) => serve_cmd::run(&args),
        Command::Loop(args) => loop_cmd::run(&args),
        Command::Merge(args) => merge_cmd::run(&args),
        Command::Tune(args) => tune_cmd::run(&args),
        Command::BenchSuite(args) => bench_suite_cmd::run(&args),
        Command::Runs(args) => runs_cmd::run(&args),
    };
    match result {
        Ok(()) => 0,
        Err(err) => {
            eprintln!(
                "error: {}",
                smesc_sim::error::clip(&vocab::chain_text(err.as_ref()), MAX_ERROR_BYTES)
            );
            if err.chain().any(|e| e.is::<Diverged>()) {
                i32::from(EXIT_DIVERGED)
            } else if is_input_error(&err) {
                i32::from(EXIT_INPUT)
            } else {
                i32::from(EXIT_FAILURE)
            }
        }
    }
}
