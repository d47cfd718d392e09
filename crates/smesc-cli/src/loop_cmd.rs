//! `smesc loop`: a scenario's controller on a running plant.

use std::path::PathBuf;
use std::sync::Arc;

use clap::Args;
use smesc_loop::{
    endpoint, parse_sets, stop_on_signals, Loop, LoopError, LoopOptions, LoopStatus, StatusHook,
};

use crate::status::{Status, StatusArgs};

/// Drive a running plant with a scenario's controller.
///
/// The plant speaks the smesc protocol (docs/protocol.md): a child process on stdin/stdout
/// (--plant-cmd) or a server on TCP (--connect). The loop starts from the plant's current inputs,
/// keeps them within controller.lower/upper/max_rate and the plant's own bounds, and stops on
/// the [loop] table's criteria (t_end, samples, target, stall), after too many faults in a row,
/// when the plant is lost, or on Ctrl-C / SIGTERM; on every stop the plant is left at the
/// configured input (on_stop = last | best | initial). Every sample is appended to DIR/trace.csv
/// as it happens (the columns of `smesc run`), every fault to DIR/faults.csv, a checkpoint is
/// written periodically and at the stop, and DIR/summary.json at the stop. docs/loop.md has the
/// [loop] keys.
///
/// Every start, fresh or resumed, moves the plant from the inputs it reports at the rate
/// limits (a ramp). The summary's stop_reason is the stop's kind; loop.stop_status says whether
/// the plant acknowledged its stop.
///
/// Exit status: 0 when a criterion ended the run (end, samples, target, stall), 3 when the
/// plant failed (faults, plant-lost), 130 when interrupted (also during the handshake), 4 when
/// the handshake refused the plant (versions, inputs, bounds), 1 when the output could not be
/// written, 2 for bad input.
///
/// While it runs, a status on standard error (never on standard output): on a terminal one line
/// rewritten about once a second (samples, the run's time t, y, the best y, faults in all and in
/// a row, late ticks in real time, pacing, wall time), ended before the summary; elsewhere
/// nothing unless --status-every. --status json writes one JSON object per line instead (keys
/// samples, t, t_end, y, best_y, x, faults, faults_in_a_row, late, skipped, pacing, elapsed_s,
/// samples_per_s, stop; the last one has the stop kind in stop). A status that cannot be
/// written is dropped; the loop goes on.
///
/// Examples:
///   smesc loop scenarios/thesis-fig-2.8.toml --plant-cmd "python3 examples/plants/ch28_plant.py"
///   smesc loop scenario.toml --connect 127.0.0.1:7878 --set loop.pacing=realtime
///   smesc loop --resume out/thesis-fig-2.8-loop --plant-cmd "python3 plant.py"
#[derive(Debug, Args)]
pub(crate) struct LoopArgs {
    /// The scenario file (TOML); not with --resume, which reads the run's own copy.
    #[arg(required_unless_present = "resume", conflicts_with = "resume")]
    scenario: Option<PathBuf>,
    /// Start the plant as a child process from this command line (split into words as a shell
    /// would; no shell runs). Overrides [loop] plant_cmd / connect.
    #[arg(long, value_name = "COMMAND", conflicts_with = "connect")]
    plant_cmd: Option<String>,
    /// Connect to a plant listening on TCP at HOST:PORT. Overrides [loop] plant_cmd / connect.
    #[arg(long, value_name = "HOST:PORT")]
    connect: Option<String>,
    /// Continue the run in DIR from its checkpoint (rows written after it are moved to
    /// DIR/trace.after-step-K.csv).
    #[arg(long, value_name = "DIR")]
    resume: Option<PathBuf>,
    /// Output folder [default: [loop] out, or out/<scenario name>-loop].
    #[arg(long, value_name = "DIR", conflicts_with = "resume")]
    out: Option<PathBuf>,
    /// Start afresh in an output folder that holds a previous run, replacing its files.
    #[arg(long, conflicts_with = "resume")]
    overwrite: bool,
    /// Print the summary as JSON on stdout instead of the human summary.
    #[arg(long)]
    json: bool,
    /// Override a scenario key, e.g. --set loop.pacing=realtime or --set controller.upper=1
    /// (repeatable); checked as if written in the file. With --resume, changes the run's copy
    /// (e.g. --set loop.t_end=40 to run longer).
    #[arg(long = "set", value_name = "KEY=VALUE", allow_hyphen_values = true)]
    set: Vec<String>,
    #[command(flatten)]
    status: StatusArgs,
}

/// The loop's status to `status`; the stop's status ends the line.
fn status_hook(status: Arc<Status>) -> StatusHook {
    StatusHook::new(move |st: &LoopStatus| {
        if st.stop.is_some() {
            status.finish(&st.line(), || st.to_json());
        } else {
            status.show(&st.line(), || st.to_json());
        }
    })
}

fn input(e: LoopError) -> anyhow::Error {
    match e.exit_code() {
        2 => crate::InputError(e.into()).into(),
        1 => e.into(),
        // Its own status (130 interrupted, 4 refused by the plant): said here, as main would.
        code => {
            eprintln!("error: {}", crate::vocab::loop_text(&e));
            let _ = std::io::Write::flush(&mut std::io::stdout());
            std::process::exit(i32::from(code));
        }
    }
}

pub(crate) fn run(args: &LoopArgs) -> anyhow::Result<()> {
    let sets = parse_sets(&args.set).map_err(input)?;
    if let Some(out) = &args.out {
        crate::output::refuse_non_folder(out)?;
    }
    let endpoint = endpoint(args.plant_cmd.as_deref(), args.connect.as_deref()).map_err(input)?;
    let status = Arc::new(Status::new(&args.status));
    let options = LoopOptions {
        out: args.out.clone(),
        overwrite: args.overwrite,
        interrupt: Some(stop_on_signals()?),
        status: (!status.is_off()).then(|| status_hook(Arc::clone(&status))),
        status_every: status.every(),
        ..LoopOptions::default()
    };
    let lp = match (&args.resume, &args.scenario) {
        (Some(dir), _) => Loop::resume(dir, &sets, options),
        (None, Some(path)) => Loop::from_file(path, &sets, options),
        (None, None) => unreachable!("clap requires a scenario or --resume"),
    }
    .map_err(input)?;
    let report = if lp.spec().device.is_some() {
        run_device(lp, endpoint.is_some(), !args.json)
    } else {
        lp.run_announced(endpoint, !args.json)
    }
    .map_err(input)?;
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&report.summary)?);
    } else {
        out!("{report}");
    }
    let code = report.summary.exit_code();
    if code != 0 {
        let _ = std::io::Write::flush(&mut std::io::stdout());
        std::process::exit(i32::from(code));
    }
    Ok(())
}

/// The loop on the device of the scenario's `[loop.plant]` table (a native connector).
#[cfg(any(feature = "modbus", feature = "opcua", feature = "epics"))]
fn run_device(
    lp: Loop,
    endpoint_given: bool,
    announce: bool,
) -> Result<smesc_loop::LoopReport, LoopError> {
    smesc_connect::run_announced(lp, endpoint_given, announce)
}

#[cfg(not(any(feature = "modbus", feature = "opcua", feature = "epics")))]
fn run_device(_: Loop, _: bool, _: bool) -> Result<smesc_loop::LoopReport, LoopError> {
    Err(LoopError::option(
        smesc_loop::LoopField::Device,
        "this smesc is built without the native connectors (features modbus, opcua, epics)",
    ))
}
