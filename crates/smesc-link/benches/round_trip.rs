//! The cost of one lockstep sample through the link, against its baseline in one run: the same
//! messages encoded and decoded in-process, with the plant's arithmetic, and no transport.
//!
//! `cargo bench -p smesc-link`. The plant is this binary run again as the Rust example plant
//! (`examples/ch28_plant.rs`), over stdio and over TCP on 127.0.0.1; the Python example plant
//! over stdio is measured too.

use std::hint::black_box;
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use criterion::{criterion_group, Criterion};
use smesc_link::protocol::{
    decode_controller, decode_plant, encode, ControllerMessage, Measurement, PlantMessage,
    SampleRequest,
};
use smesc_link::{Endpoint, Link, LinkOptions, Session, Stderr};

#[allow(dead_code)]
#[path = "../examples/ch28_plant.rs"]
mod plant;

/// Set in the environment of this binary when it runs as the plant.
const PLANT_ENV: &str = "SMESC_LINK_BENCH_PLANT";

fn ch28(x: &[f64]) -> f64 {
    let d = x[1] - x[0] * x[0];
    -(x[0] * x[0] + d * d)
}

fn plant_command() -> Command {
    let mut c = Command::new(std::env::current_exe().unwrap());
    c.env(PLANT_ENV, "1");
    c
}

fn open(endpoint: Endpoint) -> Link {
    let endpoint = match endpoint {
        Endpoint::Command { argv, .. } => Endpoint::Command {
            argv,
            stderr: Stderr::Inherit,
        },
        tcp => tcp,
    };
    Link::open(&LinkOptions::new(endpoint, Session::lockstep(1e-3)))
        .unwrap()
        .0
}

fn bench_link(c: &mut Criterion, name: &str, mut link: Link) {
    let mut x = [0.3, -0.7];
    c.bench_function(name, |b| {
        b.iter(|| {
            x[0] += 1e-9;
            let r = link.sample(black_box(&x), Duration::from_secs(5)).unwrap();
            assert_eq!(r.y, ch28(&x));
        })
    });
    link.stop(&x, "bench done", Duration::from_secs(5)).unwrap();
}

fn round_trips(c: &mut Criterion) {
    // Baseline: both sides' encoding and decoding of one sample and its answer.
    let mut seq = 0u64;
    let x = [0.3, -0.7];
    c.bench_function("in_process_codec", |b| {
        b.iter(|| {
            seq += 1;
            let line = encode(&ControllerMessage::Sample(SampleRequest {
                seq,
                t: seq as f64 * 1e-3,
                inputs: black_box(&x).to_vec(),
                step: None,
                run_t: None,
                ramp: false,
            }))
            .unwrap();
            let ControllerMessage::Sample(s) = decode_controller(line.trim_end()).unwrap() else {
                unreachable!()
            };
            let answer = encode(&PlantMessage::Measurement(Measurement::ok(
                s.seq,
                ch28(&s.inputs),
            )))
            .unwrap();
            let PlantMessage::Measurement(m) = decode_plant(answer.trim_end()).unwrap() else {
                unreachable!()
            };
            black_box(m.y)
        })
    });

    let exe = std::env::current_exe().unwrap().display().to_string();
    let rust_stdio = Endpoint::Command {
        argv: vec![exe],
        stderr: Stderr::Inherit,
    };
    // The link spawns `argv` with the inherited environment: mark it as the plant.
    std::env::set_var(PLANT_ENV, "1");
    bench_link(c, "rust_plant_stdio", open(rust_stdio));

    let mut server: Child = plant_command()
        .args(["--tcp", "0"])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut port = String::new();
    BufReader::new(server.stdout.take().unwrap())
        .read_line(&mut port)
        .unwrap();
    let tcp = Endpoint::tcp(format!("127.0.0.1:{}", port.trim()));
    bench_link(c, "rust_plant_tcp", open(tcp));
    let _ = server.wait();

    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/plants/ch28_plant.py"
    );
    bench_link(
        c,
        "python_plant_stdio",
        open(Endpoint::Command {
            argv: vec!["python3".into(), script.into()],
            stderr: Stderr::Inherit,
        }),
    );
}

criterion_group!(benches, round_trips);

fn main() {
    if std::env::var_os(PLANT_ENV).is_some() {
        if let Err(e) = plant::main() {
            eprintln!("plant: {e}");
            std::process::exit(1);
        }
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
