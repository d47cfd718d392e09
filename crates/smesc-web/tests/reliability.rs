//! What one client cannot do to the others: hold connections open without sending, send a body
//! too large or too slowly, keep the async runtime busy with a costly check, or keep a run
//! slot after it left. Loopback only; every wait is bounded.

mod common;

use std::time::{Duration, Instant};

use common::*;
use serde_json::json;
use smesc_web::ServeOptions;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

/// The ch. 4 LTI plant of Fig. 4.1 with 10 000 RK4 sub-steps per step and a `record_every`
/// larger than the run: the live observer never sees a recorded step after the first, and a
/// step costs 10 000 plant evaluations. 6e6 steps: hours of CPU if nothing stops it.
const HEAVY_LTI: &str = r#"
name = "heavy-lti"
t_end = 600.0
dt = 1e-4
record_every = 1000000000

[plant]
kind = "lti"
a = [[0.0, 1.0], [-4.0, -2.0]]
b = [[1.0, 0.0], [0.0, 1.0]]
c = [[1.0, 0.0], [0.0, 1.0]]
z0 = [-2.0, 2.0]
initial = "zero"
integrator = "rk4"
substeps = 10000
objective = "5 - (z1^2 + z2^2 - 2*0.1*z1*z2)"
optimum = [0.0, 0.0]

[controller]
method = "monitoring"
period = 1.0
ramp = 5.0
ramp_limit = 10.0
lambda = 20.0
mu = 0.1
rho = 5.0
eta = 1.0
"#;

/// Starts the heavy run on a connection of its own, returns once its `start` event is in and
/// the run holds its slot.
async fn start_heavy_run(addr: std::net::SocketAddr, request: Vec<u8>) -> TcpStream {
    let mut stream = send(addr, &request).await;
    read_until(&mut stream, "event: start", Duration::from_secs(20)).await;
    // The first (and only) recorded step has gone by; from here on the observer is silent.
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert_eq!(runs_in_progress(addr).await, 1);
    stream
}

/// Drops the client's connection; how long until the run's slot is free again.
async fn time_to_free_slot(addr: std::net::SocketAddr, stream: TcpStream) -> Duration {
    drop(stream);
    let gone = Instant::now();
    loop {
        if runs_in_progress(addr).await == 0 {
            return gone.elapsed();
        }
        assert!(
            gone.elapsed() < Duration::from_secs(10),
            "the run went on for 10 s after its client left"
        );
        tokio::time::sleep(Duration::from_millis(2)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_run_that_records_nothing_is_cancelled_within_100_ms_of_its_client_leaving() {
    let addr = start(20_000_000, 1).await;
    let body = json!({ "toml": HEAVY_LTI, "file": "heavy.toml" });

    // As a browser asks: the connection stays open, and closing it is seen at once.
    let stream = start_heavy_run(addr, keep_alive_request("POST", "/api/run", &body)).await;
    let took = time_to_free_slot(addr, stream).await;
    eprintln!("keep-alive client: slot free {took:?} after it left");
    assert!(
        took < Duration::from_millis(100),
        "the slot was freed {took:?} after the client left"
    );

    // `connection: close`: the server reads nothing more, and learns of the close from the
    // heartbeat it writes every 25 ms (the first write draws a reset, the second fails).
    let stream = start_heavy_run(addr, request_bytes("POST", "/api/run", Some(&body))).await;
    let took = time_to_free_slot(addr, stream).await;
    eprintln!("connection: close client: slot free {took:?} after it left");
    assert!(
        took < Duration::from_millis(100),
        "the slot was freed {took:?} after the client left"
    );

    // The slot is free for the next run.
    let r = post(addr, "/api/run", run_body(&ch2_8(), &[], false)).await;
    assert_eq!(r.status, 200, "{}", r.body);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_thousand_half_open_connections_do_not_keep_a_client_out() {
    let addr = start(20_000_000, 2).await;
    let mut slow = Vec::new();
    for i in 0..1000 {
        let mut s = TcpStream::connect(addr)
            .await
            .unwrap_or_else(|e| panic!("connection {i}: {e}"));
        // Headers begun and never finished, as a slow-loris client sends them.
        let _ = s
            .write_all(b"GET /api/limits HTTP/1.1\r\nhost: localhost\r\n")
            .await;
        slow.push(s);
    }
    let asked = Instant::now();
    let r = tokio::time::timeout(
        Duration::from_secs(1),
        call(addr, "GET", "/api/limits", None),
    )
    .await
    .expect("/api/limits answers within 1 s of 1000 half-open connections");
    eprintln!(
        "/api/limits answered in {:?} with 1000 half-open connections",
        asked.elapsed()
    );
    assert_eq!(r.status, 200);
    // The server kept at most its cap of them; the oldest were closed.
    let mut closed = 0;
    for s in &mut slow {
        let mut buf = [0u8; 64];
        if let Ok(Ok(0) | Err(_)) =
            tokio::time::timeout(Duration::from_millis(1), s.read(&mut buf)).await
        {
            closed += 1;
        }
    }
    let cap = smesc_web::DEFAULT_MAX_CONNECTIONS;
    assert!(
        closed >= 1000 - cap,
        "only {closed} of 1000 half-open connections were closed; the cap is {cap}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn slow_headers_and_bodies_are_timed_out() {
    let addr = start_with(ServeOptions {
        read_timeout: Duration::from_millis(300),
        ..options(20_000_000, 2)
    })
    .await;
    // Headers never finished: the connection is closed after the read timeout, counted from
    // the connection's accept (so the clock starts before connecting).
    let sent = Instant::now();
    let mut s = send(addr, b"GET /api/limits HTTP/1.1\r\nhost: localhost\r\n").await;
    let mut buf = Vec::new();
    let _ = tokio::time::timeout(Duration::from_secs(5), s.read_to_end(&mut buf))
        .await
        .expect("the server closes a connection whose headers do not come");
    let took = sent.elapsed();
    assert!(
        (Duration::from_millis(300)..Duration::from_secs(3)).contains(&took),
        "closed after {took:?}"
    );

    // A body announced at 100 bytes of which 10 come: 408 after the read timeout.
    let sent = Instant::now();
    let mut s = send(
        addr,
        b"POST /api/check HTTP/1.1\r\nhost: localhost\r\ncontent-type: application/json\r\ncontent-length: 100\r\n\r\n{\"toml\": \"",
    )
    .await;
    let mut raw = Vec::new();
    tokio::time::timeout(Duration::from_secs(5), s.read_to_end(&mut raw))
        .await
        .expect("the slow body is answered")
        .unwrap();
    let took = sent.elapsed();
    let r = parse_reply(&raw);
    assert_eq!(r.status, 408, "{}", r.body);
    assert!(r.json()["error"].as_str().unwrap().contains("read timeout"));
    assert!(
        took >= Duration::from_millis(300),
        "answered after {took:?}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_oversized_body_is_refused() {
    let addr = start(20_000_000, 2).await;
    let cap = smesc_web::DEFAULT_MAX_BODY_BYTES;
    // A length over the cap announced: refused from the headers alone, before any of the body
    // is read (none is sent, so that the early reply cannot be lost to a reset of the rest).
    let head = format!(
        "POST /api/check HTTP/1.1\r\nhost: localhost\r\nconnection: close\r\ncontent-type: application/json\r\ncontent-length: {}\r\n\r\n",
        cap + 1
    );
    let mut s = send(addr, head.as_bytes()).await;
    let mut raw = Vec::new();
    tokio::time::timeout(Duration::from_secs(10), s.read_to_end(&mut raw))
        .await
        .expect("refused without waiting for the body")
        .unwrap();
    let r = parse_reply(&raw);
    assert_eq!(r.status, 413, "{}", r.body);
    let msg = r.json()["error"].as_str().unwrap().to_string();
    assert!(msg.contains(&format!("cap of {cap} bytes")), "{msg}");

    // The same without a length announced (chunked): refused once the cap is passed.
    let mut s = TcpStream::connect(addr).await.unwrap();
    s.write_all(
        b"POST /api/check HTTP/1.1\r\nhost: localhost\r\nconnection: close\r\ncontent-type: application/json\r\ntransfer-encoding: chunked\r\n\r\n",
    )
    .await
    .unwrap();
    let chunk = vec![b' '; 64 * 1024];
    let mut sent = 0;
    while sent <= cap {
        let head = format!("{:x}\r\n", chunk.len());
        if s.write_all(head.as_bytes()).await.is_err()
            || s.write_all(&chunk).await.is_err()
            || s.write_all(b"\r\n").await.is_err()
        {
            break;
        }
        sent += chunk.len();
    }
    let mut raw = Vec::new();
    let _ = tokio::time::timeout(Duration::from_secs(10), s.read_to_end(&mut raw)).await;
    let r = parse_reply(&raw);
    assert_eq!(r.status, 413, "{}", r.body);

    // Not JSON at all: refused before anything is read.
    let r = call_with_type(addr, "text/plain").await;
    assert_eq!(r.status, 415, "{}", r.body);
}

async fn call_with_type(addr: std::net::SocketAddr, content_type: &str) -> Reply {
    let body = run_body(&ch2_8(), &[], false).to_string();
    let req = format!(
        "POST /api/check HTTP/1.1\r\nhost: localhost\r\nconnection: close\r\ncontent-type: {content_type}\r\ncontent-length: {}\r\n\r\n{body}",
        body.len()
    );
    let mut s = send(addr, req.as_bytes()).await;
    let mut raw = Vec::new();
    tokio::time::timeout(Duration::from_secs(10), s.read_to_end(&mut raw))
        .await
        .unwrap()
        .unwrap();
    parse_reply(&raw)
}

/// A scenario that costs the checker about a second: an LTI plant whose `a` has 1500 rows (a
/// 2.25e6-entry matrix, refused only once read), as an adversarial review sent it.
fn costly_lti(rows: usize) -> String {
    let row = format!("[{}]", vec!["0.5"; rows].join(","));
    let a = vec![row; rows].join(",");
    HEAVY_LTI.replace("a = [[0.0, 1.0], [-4.0, -2.0]]", &format!("a = [{a}]"))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn costly_checks_do_not_hold_up_other_requests() {
    let toml = costly_lti(1500);
    let addr = start_with(ServeOptions {
        max_body_bytes: 64 << 20,
        work_timeout: Duration::from_secs(60),
        ..options(20_000_000, 2)
    })
    .await;
    let body = json!({ "toml": toml, "file": "big.toml" });
    let t0 = Instant::now();
    let checks: Vec<_> = (0..2)
        .map(|_| {
            let body = body.clone();
            tokio::spawn(async move { post(addr, "/api/check", body).await })
        })
        .collect();
    // While both are checked, the limits answer promptly, again and again.
    let mut worst = Duration::ZERO;
    let mut asked = 0;
    while !checks.iter().all(|c| c.is_finished()) && t0.elapsed() < Duration::from_secs(30) {
        let t = Instant::now();
        let r = tokio::time::timeout(
            Duration::from_secs(1),
            call(addr, "GET", "/api/limits", None),
        )
        .await
        .expect("/api/limits answers within 1 s during costly checks");
        assert_eq!(r.status, 200);
        worst = worst.max(t.elapsed());
        asked += 1;
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let checked = t0.elapsed();
    for c in checks {
        let r = c.await.unwrap();
        assert_eq!(r.status, 422, "{}", r.body);
        assert_eq!(r.json()["key"], "plant.a", "{}", r.body);
    }
    eprintln!(
        "two checks of a 1500 x 1500 `a` took {checked:?}; /api/limits answered {asked} times, \
         at worst in {worst:?}"
    );
    assert!(
        asked >= 3,
        "the checks were too quick to test anything ({checked:?})"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn work_past_its_budget_is_answered_and_the_server_stays_up() {
    let addr = start_with(ServeOptions {
        max_body_bytes: 64 << 20,
        work_timeout: Duration::from_millis(200),
        ..options(20_000_000, 2)
    })
    .await;
    let body = json!({ "toml": costly_lti(1500), "file": "big.toml" });
    let t = Instant::now();
    let r = post(addr, "/api/check", body).await;
    let took = t.elapsed();
    assert_eq!(r.status, 422, "{}", r.body);
    let msg = r.json()["error"].as_str().unwrap().to_string();
    assert!(
        msg.contains("checking the scenario took longer than this server's budget of 0.2 s"),
        "{msg}"
    );
    assert!(took < Duration::from_secs(2), "answered after {took:?}");
    let r = call(addr, "GET", "/api/limits", None).await;
    assert_eq!(r.status, 200);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn at_the_connection_cap_with_every_connection_served_a_new_one_gets_503() {
    let addr = start_with(ServeOptions {
        max_connections: 1,
        ..options(20_000_000, 1)
    })
    .await;
    // A paced run is being served on the only connection.
    let mut run = send(
        addr,
        &keep_alive_request("POST", "/api/run", &run_body(&ch2_8(), &[], true)),
    )
    .await;
    read_until(&mut run, "event: start", Duration::from_secs(20)).await;
    let r = call(addr, "GET", "/api/limits", None).await;
    assert_eq!(r.status, 503, "{}", r.body);
    assert!(r.json()["error"].as_str().unwrap().contains("busy"));
    drop(run);
    // Once it is gone, the next client gets in.
    let t = Instant::now();
    loop {
        let r = call(addr, "GET", "/api/limits", None).await;
        if r.status == 200 {
            break;
        }
        assert!(t.elapsed() < Duration::from_secs(5), "still refused");
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
}

/// A static scenario on the objective `expr`.
fn objective_scenario(expr: &str) -> String {
    ch2_8().replace("map = \"rosenbrock\"", &format!("objective = \"{expr}\""))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn huge_expressions_get_a_clear_422_and_the_server_stays_up() {
    let addr = start(20_000_000, 2).await;
    let sum = vec!["x1"; 30_000].join(" + ");
    let nested = format!("{}x1{}", "sin(".repeat(40_000), ")".repeat(40_000));
    let tower = vec!["x1"; 40_000].join("^");
    // The same shapes kept under the 16 KiB length cap, so that the other caps are reached:
    // 5 999 tokens (cap 4 096), depth 1 000 in 3 001 tokens (cap 64), a chain of 99 `^` (cap 8).
    let short_sum = vec!["x1"; 3_000].join("+");
    let short_nested = format!("{}x1{}", "sin(".repeat(1_000), ")".repeat(1_000));
    let short_tower = vec!["x1"; 100].join("^");
    let cases: [(&str, &str, &str); 6] = [
        ("30 000-term sum", &sum, "max_len"),
        ("sin( nested 40 000 deep", &nested, "max_len"),
        ("x1^x1^... 40 000 long", &tower, "max_len"),
        ("3 000-term sum", &short_sum, "max_tokens"),
        ("sin( nested 1 000 deep", &short_nested, "max_depth"),
        ("x1^x1^... 100 long", &short_tower, "max_pow_chain"),
    ];
    for (what, expr, limit) in cases {
        let body = json!({ "toml": objective_scenario(expr), "file": "huge.toml" });
        assert!(
            body.to_string().len() < smesc_web::DEFAULT_MAX_BODY_BYTES,
            "{what}: the body must pass the size cap to reach the parser"
        );
        for path in ["/api/check", "/api/run"] {
            let t = Instant::now();
            let r = call(addr, "POST", path, Some(body.clone())).await;
            let took = t.elapsed();
            assert_eq!(r.status, 422, "{what} on {path}: {}", r.body);
            let v = r.json();
            let msg = v["error"].as_str().unwrap();
            eprintln!("{what} on {path}: 422 in {took:?}: {msg}");
            assert_eq!(v["key"], "plant.objective", "{what}: {msg}");
            assert!(msg.contains(limit), "{what}: {msg}");
            // The message quotes the expression shortened, not in full.
            assert!(msg.len() < 600, "{what}: a {} byte message", msg.len());
            // Refused before any of the work the expression would cost.
            assert!(
                took < Duration::from_secs(2),
                "{what}: answered after {took:?}"
            );
        }
    }
    // Still serving.
    let r = post(addr, "/api/check", run_body(&ch2_8(), &[], false)).await;
    assert_eq!(r.status, 200, "{}", r.body);
}

/// An LTI plant of `states` states (`A = -I`, two inputs on the first two states, the objective
/// on them) with `substeps` RK4 sub-steps per step: a step costs about
/// `4 * substeps * states^2` multiply-adds.
fn wide_lti(states: usize, substeps: u32) -> String {
    let rows = |n: usize, m: usize, v: f64| -> String {
        let row = |i: usize| {
            let r: Vec<String> = (0..m)
                .map(|j| {
                    if i == j {
                        format!("{v:?}")
                    } else {
                        "0.0".into()
                    }
                })
                .collect();
            format!("[{}]", r.join(", "))
        };
        format!("[{}]", (0..n).map(row).collect::<Vec<_>>().join(", "))
    };
    format!(
        r#"
name = "wide-lti"
t_end = 1.0
dt = 1e-4

[plant]
kind = "lti"
a = {a}
b = {b}
c = {c}
x0 = [{x0}]
initial = "zero"
integrator = "rk4"
substeps = {substeps}
objective = "5 - (z1^2 + z2^2)"
optimum = [0.0, 0.0]

[controller]
method = "monitoring"
period = 1.0
ramp = 5.0
ramp_limit = 10.0
lambda = 20.0
mu = 0.1
rho = 5.0
"#,
        a = rows(states, states, -1.0),
        b = rows(states, 2, 1.0),
        c = rows(2, states, 1.0),
        x0 = vec!["0.0"; states].join(", "),
    )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_scenario_whose_step_outlasts_the_step_cap_is_refused_naming_substeps() {
    let addr = start_with(ServeOptions {
        max_step_time: Duration::from_millis(2),
        ..options(20_000_000, 2)
    })
    .await;
    // 40 states, 10 000 sub-steps: 6.4e7 multiply-adds a step, well over 2 ms in any build.
    let slow = json!({ "toml": wide_lti(40, 10_000), "file": "wide.toml" });
    for path in ["/api/check", "/api/run"] {
        let r = call(addr, "POST", path, Some(slow.clone())).await;
        assert_eq!(r.status, 422, "{path}: {}", r.body);
        let v = r.json();
        let msg = v["error"].as_str().unwrap();
        eprintln!("{path}: {msg}");
        assert_eq!(v["key"], "plant.substeps", "{msg}");
        assert!(msg.contains("more than its cap of 2 ms per step"), "{msg}");
    }
    // One sub-step a step (6 400 multiply-adds) is far under the cap, and runs.
    let quick = json!({ "toml": wide_lti(40, 1), "file": "wide.toml" });
    let r = post(addr, "/api/check", quick).await;
    assert_eq!(r.status, 200, "{}", r.body);
    let r = call(addr, "GET", "/api/limits", None).await;
    assert_eq!(r.json()["max_step_time_s"], 0.002);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_run_past_its_time_budget_is_cancelled_and_says_why() {
    let budget = Duration::from_millis(300);
    let addr = start_with(ServeOptions {
        max_run_time: budget,
        ..options(20_000_000, 1)
    })
    .await;
    // 6e6 steps of 10 000 sub-steps: hours, were it not stopped.
    let body = json!({ "toml": HEAVY_LTI, "file": "heavy.toml" });
    let t = Instant::now();
    let mut stream = send(addr, &request_bytes("POST", "/api/run", Some(&body))).await;
    let seen = read_until(&mut stream, "event: end", Duration::from_secs(10)).await;
    let took = t.elapsed();
    eprintln!("a run with a budget of {budget:?} ended after {took:?}");
    assert!(
        (budget..budget + Duration::from_millis(200)).contains(&took),
        "ended after {took:?}"
    );
    let mut raw = seen.into_bytes();
    let _ = tokio::time::timeout(Duration::from_secs(5), stream.read_to_end(&mut raw)).await;
    let r = parse_reply(&raw);
    let evs = events(&r.body);
    let (_, done) = evs.iter().find(|(n, _)| n == "done").expect("a done event");
    assert_eq!(done["summary"]["stop_reason"], "cancelled");
    let (_, end) = evs.iter().find(|(n, _)| n == "end").expect("an end event");
    assert_eq!(end["cancelled"], true);
    let why = end["timed_out"].as_str().expect("the end says why");
    assert!(why.contains("budget of 0.3 s per run"), "{why}");
    assert_eq!(runs_in_progress(addr).await, 0);
}
