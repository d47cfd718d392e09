//! What the operator's console costs a sample: the same run on the same plant, by the loop alone
//! (`smesc loop`'s) and through `smesc serve`'s console with a page reading its event stream,
//! alternately. The plant is the ch. 2.8 example plant in Rust (smesc-link's `ch28_plant`
//! example), served on 127.0.0.1 by a thread of this process, so that its answers cost little
//! and vary little.
//!
//! - lockstep (`dt = 1 ms`, 10000 samples, as fast as the plant answers), five rounds of each:
//!   the wall time per sample, of the fastest round and the median; the console's added latency
//!   is the difference.
//! - real time at `dt = 1 ms` for 10 s: the mean round trip and the late samples of each, and
//!   the page's messages per second.
//!
//! `cargo bench -p smesc-web --bench console`

#[path = "../tests/common/mod.rs"]
mod common;
#[allow(dead_code)]
#[path = "../../smesc-link/examples/ch28_plant.rs"]
mod plant;

use std::io::BufReader;
use std::net::{SocketAddr, TcpListener};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use serde_json::{json, Value};
use smesc_web::{PlantEntry, ServeOptions};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

/// Serves the example plant, one session after another, on a free port of 127.0.0.1.
fn serve_plant() -> u16 {
    let listener = TcpListener::bind("127.0.0.1:0").expect("a port for the plant");
    let port = listener.local_addr().unwrap().port();
    std::thread::spawn(move || {
        for stream in listener.incoming().flatten() {
            let _ = stream.set_nodelay(true);
            if let Ok(read) = stream.try_clone() {
                let _ = plant::serve(BufReader::new(read), stream);
            }
        }
    });
    port
}

/// One run's figures.
struct Figures {
    samples: u64,
    wall_s: f64,
    mean_round_trip_s: f64,
    late: u64,
    messages: usize,
}

impl Figures {
    fn per_sample_us(&self) -> f64 {
        self.wall_s / self.samples as f64 * 1e6
    }
}

fn alone(sets: &[&str], port: u16, out: &Path) -> Figures {
    let scenario = smesc_sim::Scenario::from_toml(&common::ch2_8(), "ch2.8.toml").unwrap();
    let parsed: Vec<_> = sets
        .iter()
        .map(|s| smesc_sim::overrides::parse_assignment(s).unwrap())
        .collect();
    let scenario = scenario.with_overrides(&parsed).unwrap();
    let options = smesc_loop::LoopOptions {
        out: Some(out.to_path_buf()),
        ..smesc_loop::LoopOptions::default()
    };
    let endpoint = smesc_link::Endpoint::tcp(format!("127.0.0.1:{port}"));
    let t0 = Instant::now();
    let report = smesc_loop::Loop::new(scenario, options)
        .unwrap()
        .run_link(Some(endpoint))
        .unwrap();
    let wall_s = t0.elapsed().as_secs_f64();
    let d = &report.summary.details;
    Figures {
        samples: d.samples,
        wall_s,
        mean_round_trip_s: d.mean_round_trip_s,
        late: d.late,
        messages: 0,
    }
}

/// Starts the run on the console's plant `m` and reads its event stream, as a page does, to
/// the end.
async fn console(addr: SocketAddr, sets: &[&str]) -> Figures {
    let mut page = TcpStream::connect(addr).await.unwrap();
    let t0 = Instant::now();
    let r = common::post(
        addr,
        "/api/plants/m/start",
        json!({ "toml": common::ch2_8(), "file": "ch2.8.toml", "sets": sets }),
    )
    .await;
    assert_eq!(r.status, 200, "{}", r.body);
    page.write_all(
        b"GET /api/plants/m/events HTTP/1.1\r\nhost: localhost\r\naccept: text/event-stream\r\n\r\n",
    )
    .await
    .unwrap();
    let mut seen = Vec::new();
    let mut buf = vec![0u8; 1 << 16];
    let mut scanned = 0usize;
    loop {
        let n = tokio::time::timeout(Duration::from_secs(120), page.read(&mut buf))
            .await
            .expect("the run's end within 120 s")
            .unwrap();
        assert!(n > 0, "the event stream closed before the run's end");
        seen.extend_from_slice(&buf[..n]);
        let text = String::from_utf8_lossy(&seen[scanned.saturating_sub(16)..]).into_owned();
        scanned = seen.len();
        if text.contains("event: end") {
            break;
        }
    }
    let messages = String::from_utf8_lossy(&seen).matches("\nevent: ").count();
    let wall_s = t0.elapsed().as_secs_f64();
    let view = common::call(addr, "GET", "/api/plants/m/run", None)
        .await
        .json();
    let d: &Value = &view["outcome"]["summary"]["loop"];
    Figures {
        samples: d["samples"].as_u64().unwrap(),
        wall_s,
        mean_round_trip_s: d["mean_round_trip_s"].as_f64().unwrap(),
        late: d["late"].as_u64().unwrap(),
        messages,
    }
}

/// Rounds of each kind of run, alternated.
const ROUNDS: usize = 5;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let port = serve_plant();
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("console-bench");
    let _ = std::fs::remove_dir_all(&out);
    std::fs::create_dir_all(&out).unwrap();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let entry = PlantEntry::new("m", &format!("tcp:127.0.0.1:{port}")).unwrap();
    let addr = rt.block_on(common::start_with(ServeOptions {
        plants: vec![entry],
        plants_out: out.join("console"),
        archive_dir: None,
        ..common::options(20_000_000, 2)
    }));

    let lockstep = ["dt=0.001", "loop.pacing=\"lockstep\"", "loop.t_end=10"];
    println!("lockstep, dt = 1 ms, 10 s of run time, the Rust example plant on 127.0.0.1:");
    let (mut a, mut c) = (Vec::new(), Vec::new());
    for round in 1..=ROUNDS {
        let fa = alone(&lockstep, port, &out.join(format!("alone-{round}")));
        let fc = rt.block_on(console(addr, &lockstep));
        println!(
            "  round {round}: loop alone {} samples, {:.2} us a sample; console {} samples, \
             {:.2} us a sample ({} page messages)",
            fa.samples,
            fa.per_sample_us(),
            fc.samples,
            fc.per_sample_us(),
            fc.messages
        );
        a.push(fa.per_sample_us());
        c.push(fc.per_sample_us());
    }
    // The fastest round is the one least disturbed by whatever else the machine runs.
    let least = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
    let (la, lc) = (least(&a), least(&c));
    let (ma, mc) = (median(a), median(c));
    println!(
        "  fastest: loop alone {la:.2} us, console {lc:.2} us a sample: ratio {:.3}, added {:.2} us",
        lc / la,
        lc - la
    );
    println!(
        "  median: loop alone {ma:.2} us, console {mc:.2} us a sample: ratio {:.3}, added {:.2} us",
        mc / ma,
        mc - ma
    );

    let realtime = ["dt=0.001", "loop.pacing=\"realtime\"", "loop.t_end=10"];
    println!("real time, dt = 1 ms, 10 s:");
    for round in 1..=2 {
        let fa = alone(&realtime, port, &out.join(format!("alone-rt-{round}")));
        let fc = rt.block_on(console(addr, &realtime));
        println!(
            "  round {round}: loop alone {} samples, mean round trip {:.1} us, {} late; console \
             {} samples, mean round trip {:.1} us, {} late; the page got {} messages in {:.1} s \
             ({:.1} a second)",
            fa.samples,
            fa.mean_round_trip_s * 1e6,
            fa.late,
            fc.samples,
            fc.mean_round_trip_s * 1e6,
            fc.late,
            fc.messages,
            fc.wall_s,
            fc.messages as f64 / fc.wall_s
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}
