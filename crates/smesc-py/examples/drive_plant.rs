//! smesc-link's controller side driving a plant: what the Python tests
//! (`tests/test_plant_link.py`) run the package's plant helper against.
//!
//! ```sh
//! cargo run -p smesc-py --example drive_plant -- --scenario scenarios/thesis-fig-2.8.toml \
//!     --samples 2000 --plant-cmd "python3 plant.py"      # or --connect 127.0.0.1:PORT
//! ```
//!
//! It opens the link, starts the scenario's controller from the plant's own inputs (its
//! `hello`), takes `--samples` samples in lockstep (or in real time with `--realtime`), a
//! missing sample being a NaN measurement (the controller holds its input), and stops the plant
//! at the last input. It prints one JSON object: the plant's `hello`, every sample (its `seq`,
//! the inputs sent, `y` or the fault), the link's counts and how the stop went. Every `f64` is
//! printed shortest round-trip, so a reader gets the same doubles back.

use std::time::Duration;

use serde_json::{json, Value};
use smesc_core::Controller;
use smesc_link::{Endpoint, Link, LinkOptions, Pacer, Session, Status};
use smesc_sim::{with_controller, Scenario};

struct Args {
    scenario: String,
    samples: u64,
    endpoint: Endpoint,
    realtime: bool,
    reply_timeout_s: Option<f64>,
    stop_reason: String,
}

fn parse() -> Result<Args, String> {
    let mut it = std::env::args().skip(1);
    let (mut scenario, mut samples, mut endpoint) = (None, 1000, None);
    let (mut realtime, mut reply_timeout_s, mut stop_reason) = (false, None, "finished".into());
    while let Some(a) = it.next() {
        let mut value = |name: &str| it.next().ok_or(format!("{name} needs a value"));
        match a.as_str() {
            "--scenario" => scenario = Some(value("--scenario")?),
            "--samples" => {
                samples = value("--samples")?
                    .parse()
                    .map_err(|e| format!("--samples: {e}"))?;
            }
            "--plant-cmd" => {
                let line = value("--plant-cmd")?;
                endpoint = Some(Endpoint::command_line(&line).map_err(|e| e.to_string())?);
            }
            "--connect" => endpoint = Some(Endpoint::tcp(value("--connect")?)),
            "--realtime" => realtime = true,
            "--reply-timeout" => {
                reply_timeout_s = Some(
                    value("--reply-timeout")?
                        .parse()
                        .map_err(|e| format!("--reply-timeout: {e}"))?,
                );
            }
            "--stop-reason" => stop_reason = value("--stop-reason")?,
            other => return Err(format!("unknown argument {other}")),
        }
    }
    Ok(Args {
        scenario: scenario.ok_or("--scenario is required")?,
        samples,
        endpoint: endpoint.ok_or("give --plant-cmd CMD or --connect HOST:PORT")?,
        realtime,
        reply_timeout_s,
        stop_reason,
    })
}

fn main() {
    let args = match parse() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("drive_plant: {e}");
            std::process::exit(2);
        }
    };
    match drive(&args) {
        Ok(report) => println!("{report}"),
        Err(e) => {
            eprintln!("drive_plant: {e}");
            std::process::exit(1);
        }
    }
}

fn drive(args: &Args) -> Result<Value, String> {
    let scenario =
        Scenario::from_file(std::path::Path::new(&args.scenario)).map_err(|e| e.to_string())?;
    let dt = scenario.dt_s;
    let mut session = if args.realtime {
        Session::realtime(dt)
    } else {
        Session::lockstep(dt)
    };
    if let Some(t) = args.reply_timeout_s {
        session = session.with_reply_timeout_s(t);
    }
    let mut options = LinkOptions::new(args.endpoint.clone(), session);
    options.expect_inputs(scenario.inputs());
    let (mut link, handshake) = Link::open(&options).map_err(|e| e.to_string())?;
    let mut theta = handshake.initial_inputs();
    let mut u = vec![0.0; theta.len()];
    let mut controller = scenario
        .build_controller(scenario.method)
        .map_err(|e| e.to_string())?;
    let mut pacer =
        Pacer::for_session(session.pacing, session.sample_period_s).map_err(|e| e.to_string())?;
    let mut samples = Vec::new();
    for _ in 0..args.samples {
        let tick = pacer.tick();
        link.clamp(&mut theta);
        let seq = link.next_seq();
        let sent = theta.clone();
        let (y, record) = match link.sample_tick(&theta, &tick) {
            Ok(reply) => (
                reply.y,
                json!({
                    "seq": seq,
                    "inputs": sent,
                    "y": reply.y,
                    "status": match reply.status { Status::Degraded => "degraded", _ => "ok" },
                    "message": reply.message,
                    "timestamp": reply.timestamp,
                }),
            ),
            Err(fault) => (
                f64::NAN,
                json!({
                    "seq": seq,
                    "inputs": sent,
                    "y": null,
                    "fault": format!("{:?}", fault.kind()),
                    "fatal": fault.is_fatal(),
                    "message": fault.to_string(),
                }),
            ),
        };
        samples.push(record);
        if link.fatal().is_some() {
            break;
        }
        with_controller!(&mut controller, c => c.step(y, &mut theta, &mut u));
    }
    let late = pacer.finish().late;
    let stats = link.stats().clone();
    let faults: serde_json::Map<String, Value> = stats
        .faults
        .iter()
        .map(|(k, v)| (format!("{k:?}"), json!(v)))
        .collect();
    let stop = match link.stop(&theta, &args.stop_reason, Duration::from_secs(2)) {
        Ok(r) => json!({
            "ok": true,
            "stale_discarded": r.stale_discarded,
            "exit_code": r.exit.and_then(|e| e.code()),
        }),
        Err(f) => {
            json!({"ok": false, "fault": format!("{:?}", f.kind()), "message": f.to_string()})
        }
    };
    Ok(json!({
        "hello": serde_json::to_value(&handshake.plant).map_err(|e| e.to_string())?,
        "samples": samples,
        "x_final": theta,
        "stats": {
            "sent": stats.sent,
            "answered": stats.answered,
            "stale_discarded": stats.stale_discarded,
            "clamped": stats.clamped,
            "degraded": stats.degraded,
            "faults": faults,
            "late": late,
        },
        "stop": stop,
    }))
}
