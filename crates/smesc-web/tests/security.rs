//! Who may ask the server for what: requests naming another host (DNS rebinding) and
//! state-changing requests from another origin are refused, and with a token set, requests
//! without it are.

mod common;

use std::net::SocketAddr;
use std::time::Duration;

use common::*;
use smesc_web::ServeOptions;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

/// Sends `method path` with the header lines `headers` (each `name: value`) and a JSON body for
/// anything but GET and HEAD; the reply.
async fn raw(addr: SocketAddr, method: &str, path: &str, headers: &[String]) -> Reply {
    let body = if matches!(method, "GET" | "HEAD") {
        String::new()
    } else {
        "{}".to_string()
    };
    let mut head = format!("{method} {path} HTTP/1.1\r\nconnection: close\r\n");
    for h in headers {
        head.push_str(h);
        head.push_str("\r\n");
    }
    if !body.is_empty() {
        head.push_str(&format!("content-length: {}\r\n", body.len()));
    }
    head.push_str("\r\n");
    head.push_str(&body);
    let mut stream = TcpStream::connect(addr).await.unwrap();
    stream.write_all(head.as_bytes()).await.unwrap();
    let mut out = Vec::new();
    tokio::time::timeout(Duration::from_secs(20), stream.read_to_end(&mut out))
        .await
        .expect("a reply within 20 s")
        .unwrap();
    parse_reply(&out)
}

fn host(h: &str) -> String {
    format!("host: {h}")
}

fn origin(o: &str) -> String {
    format!("origin: {o}")
}

const JSON: &str = "content-type: application/json";

async fn loopback() -> SocketAddr {
    start_with(ServeOptions {
        port: 0,
        ..options(20_000_000, 2)
    })
    .await
}

#[tokio::test]
async fn a_request_naming_another_host_is_refused() {
    let addr = loopback().await;
    let port = addr.port();
    for h in [
        "evil.example".to_string(),
        format!("evil.example:{port}"),
        "localhost.evil.example".to_string(),
        "127.0.0.2".to_string(),
        format!("192.168.1.10:{port}"),
        format!("localhost:{}", port.wrapping_add(1).max(1)),
        String::new(),
    ] {
        let r = raw(addr, "GET", "/api/limits", &[host(&h)]).await;
        assert_eq!(r.status, 403, "Host {h:?}: {}", r.body);
        let why = r.json()["error"].as_str().unwrap().to_string();
        assert!(why.contains("--allow-host"), "Host {h:?}: {why}");
        // The page and the state-changing routes alike.
        let r = raw(addr, "GET", "/", &[host(&h)]).await;
        assert_eq!(r.status, 403, "Host {h:?}");
        let r = raw(addr, "POST", "/api/check", &[host(&h), JSON.into()]).await;
        assert_eq!(r.status, 403, "Host {h:?}");
    }
    // The loopback names, with or without the port.
    for h in [
        "127.0.0.1".to_string(),
        format!("127.0.0.1:{port}"),
        "localhost".to_string(),
        format!("LocalHost:{port}"),
        "localhost.".to_string(),
        "[::1]".to_string(),
        format!("[::1]:{port}"),
    ] {
        let r = raw(addr, "GET", "/api/limits", &[host(&h)]).await;
        assert_eq!(r.status, 200, "Host {h:?}: {}", r.body);
        assert_eq!(r.json()["max_concurrent_runs"], 2);
    }
}

#[tokio::test]
async fn a_state_changing_request_from_another_origin_is_refused() {
    let addr = loopback().await;
    let port = addr.port();
    let own = format!("127.0.0.1:{port}");
    for o in [
        "http://evil.example".to_string(),
        format!("http://evil.example:{port}"),
        // Another origin of this machine is another origin all the same.
        format!("http://localhost:{port}"),
        format!("http://127.0.0.1:{}", port.wrapping_add(1).max(1)),
        "null".to_string(),
        format!("ftp://{own}"),
    ] {
        for path in ["/api/check", "/api/run", "/api/runs/1/stop", "/api/grid"] {
            let r = raw(addr, "POST", path, &[host(&own), origin(&o), JSON.into()]).await;
            assert_eq!(r.status, 403, "POST {path} from {o:?}: {}", r.body);
            let why = r.json()["error"].as_str().unwrap().to_string();
            assert!(why.contains("origin"), "{why}");
        }
        // Other methods are checked the same way, whatever the route.
        for method in ["PUT", "DELETE", "PATCH"] {
            let r = raw(
                addr,
                method,
                "/api/check",
                &[host(&own), origin(&o), JSON.into()],
            )
            .await;
            assert_eq!(r.status, 403, "{method} from {o:?}: {}", r.body);
        }
        // Reading is not refused: a foreign page cannot read the reply (no CORS headers).
        let r = raw(addr, "GET", "/api/limits", &[host(&own), origin(&o)]).await;
        assert_eq!(r.status, 200, "GET from {o:?}");
        assert!(
            !r.headers
                .to_ascii_lowercase()
                .contains("access-control-allow"),
            "{}",
            r.headers
        );
    }
    // Its own origin, and none at all (a client that is not a browser), pass on to the route.
    for hdrs in [
        vec![host(&own), origin(&format!("http://{own}")), JSON.into()],
        vec![
            host(&format!("localhost:{port}")),
            origin(&format!("http://localhost:{port}")),
            JSON.into(),
        ],
        vec![host(&own), JSON.into()],
    ] {
        let r = raw(addr, "POST", "/api/runs/7/stop", &hdrs).await;
        assert_eq!(r.status, 404, "{hdrs:?}: {}", r.body);
        assert!(r.body.contains("no run 7 in progress"), "{}", r.body);
    }
}

const TOKEN: &str = "s3cret-Token_0123456789~.";
const VIEW: &str = "view-only-token-0123456789";

async fn with_tokens(view: Option<&str>) -> SocketAddr {
    start_with(ServeOptions {
        token: Some(TOKEN.into()),
        view_token: view.map(str::to_string),
        ..options(20_000_000, 2)
    })
    .await
}

fn bearer(t: &str) -> String {
    format!("authorization: Bearer {t}")
}

fn header<'a>(r: &'a Reply, name: &str) -> Option<&'a str> {
    r.headers.lines().find_map(|l| {
        let (n, v) = l.split_once(':')?;
        n.trim().eq_ignore_ascii_case(name).then(|| v.trim())
    })
}

#[tokio::test]
async fn with_a_token_every_request_needs_it() {
    let addr = with_tokens(None).await;
    let port = addr.port();
    let own = format!("127.0.0.1:{port}");
    let cookie = |t: &str| format!("cookie: theme=dark; smesc_token_{port}={t}");

    let r = raw(addr, "GET", "/api/limits", &[host(&own)]).await;
    assert_eq!(r.status, 401, "{}", r.body);
    assert!(
        r.json()["error"].as_str().unwrap().contains("?token="),
        "{}",
        r.body
    );
    assert_eq!(
        header(&r, "www-authenticate"),
        Some("Bearer realm=\"smesc\"")
    );
    // One character off, the same length; shorter; another scheme; another port's cookie.
    let wrong = TOKEN.replace('3', "4");
    for hdr in [
        bearer(&wrong),
        bearer(&TOKEN[..TOKEN.len() - 1]),
        format!("authorization: Basic {TOKEN}"),
        format!("cookie: smesc_token_{}={TOKEN}", port.wrapping_add(1)),
        cookie(&wrong),
    ] {
        let r = raw(addr, "GET", "/api/limits", &[host(&own), hdr.clone()]).await;
        assert_eq!(r.status, 401, "{hdr}: {}", r.body);
    }
    let r = raw(addr, "GET", "/api/limits", &[host(&own), bearer(&wrong)]).await;
    assert!(r.body.contains("not this server's"), "{}", r.body);

    for hdr in [
        bearer(TOKEN),
        format!("authorization: bearer  {TOKEN}"),
        cookie(TOKEN),
    ] {
        let r = raw(addr, "GET", "/api/limits", &[host(&own), hdr.clone()]).await;
        assert_eq!(r.status, 200, "{hdr}: {}", r.body);
        let r = raw(
            addr,
            "POST",
            "/api/runs/7/stop",
            &[host(&own), hdr.clone(), JSON.into()],
        )
        .await;
        assert_eq!(r.status, 404, "{hdr}: {}", r.body);
        let r = raw(addr, "GET", "/", &[host(&own), hdr.clone()]).await;
        assert_eq!(r.status, 200, "{hdr}");
        assert!(r.body.contains("<html"), "{}", r.body);
    }
    let r = raw(addr, "POST", "/api/runs/7/stop", &[host(&own), JSON.into()]).await;
    assert_eq!(r.status, 401, "{}", r.body);
    // A token in the query of a request that changes something is not taken.
    let r = raw(
        addr,
        "POST",
        &format!("/api/runs/7/stop?token={TOKEN}"),
        &[host(&own), JSON.into()],
    )
    .await;
    assert_eq!(r.status, 401, "{}", r.body);
    // The right token does not make another host's request this server's.
    let r = raw(
        addr,
        "GET",
        "/api/limits",
        &[host("evil.example"), bearer(TOKEN)],
    )
    .await;
    assert_eq!(r.status, 403, "{}", r.body);
    // Nor another origin's.
    let r = raw(
        addr,
        "POST",
        "/api/runs/7/stop",
        &[
            host(&own),
            bearer(TOKEN),
            origin("http://evil.example"),
            JSON.into(),
        ],
    )
    .await;
    assert_eq!(r.status, 403, "{}", r.body);
}

#[tokio::test]
async fn the_page_opened_with_its_token_sets_a_cookie_and_drops_the_token_from_the_address() {
    let addr = with_tokens(None).await;
    let port = addr.port();
    let own = format!("localhost:{port}");
    for (path, clean) in [
        (format!("/?token={TOKEN}"), "/".to_string()),
        (
            format!("/?scenario=thesis-fig-2.8.toml&token={TOKEN}&run=1"),
            "/?scenario=thesis-fig-2.8.toml&run=1".to_string(),
        ),
        (
            format!("/api/limits?token={TOKEN}"),
            "/api/limits".to_string(),
        ),
        // Not to another host.
        (
            format!("//evil.example/x?token={TOKEN}"),
            "/evil.example/x".to_string(),
        ),
    ] {
        let r = raw(addr, "GET", &path, &[host(&own)]).await;
        assert_eq!(r.status, 303, "{path}: {}", r.headers);
        assert_eq!(header(&r, "location"), Some(clean.as_str()), "{path}");
        let set = header(&r, "set-cookie").expect("a cookie");
        let mut parts: Vec<&str> = set.split(';').map(str::trim).collect();
        assert_eq!(parts.remove(0), format!("smesc_token_{port}={TOKEN}"));
        parts.sort_unstable();
        assert_eq!(parts, ["HttpOnly", "Path=/", "SameSite=Strict"]);
        assert_eq!(header(&r, "cache-control"), Some("no-store"));
        assert_eq!(header(&r, "referrer-policy"), Some("no-referrer"));
    }
    let r = raw(addr, "GET", "/?token=not-the-token-0123456", &[host(&own)]).await;
    assert_eq!(r.status, 401, "{}", r.body);
    assert_eq!(header(&r, "set-cookie"), None);
}

#[tokio::test]
async fn a_view_token_reads_and_changes_nothing() {
    let addr = with_tokens(Some(VIEW)).await;
    let port = addr.port();
    let own = format!("127.0.0.1:{port}");
    let view_cookie = format!("cookie: smesc_token_{port}={VIEW}");
    for hdr in [bearer(VIEW), view_cookie.clone()] {
        for path in ["/", "/api/limits", "/api/scenarios", "/api/methods"] {
            let r = raw(addr, "GET", path, &[host(&own), hdr.clone()]).await;
            assert_eq!(r.status, 200, "GET {path} with {hdr}: {}", r.body);
        }
        let r = raw(
            addr,
            "GET",
            "/api/runs/1/monitoring.csv",
            &[host(&own), hdr.clone()],
        )
        .await;
        assert_eq!(r.status, 404, "{}", r.body);
        for path in ["/api/check", "/api/run", "/api/grid", "/api/runs/7/stop"] {
            let r = raw(addr, "POST", path, &[host(&own), hdr.clone(), JSON.into()]).await;
            assert_eq!(r.status, 403, "POST {path} with {hdr}: {}", r.body);
            assert!(r.body.contains("read-only"), "{}", r.body);
        }
    }
    // The view token signs a page in as a viewer.
    let r = raw(addr, "GET", &format!("/?token={VIEW}"), &[host(&own)]).await;
    assert_eq!(r.status, 303);
    assert!(header(&r, "set-cookie")
        .unwrap()
        .starts_with(&format!("smesc_token_{port}={VIEW};")));
    // The access token still does everything, also beside a view token.
    let r = raw(
        addr,
        "POST",
        "/api/runs/7/stop",
        &[host(&own), bearer(VIEW), bearer(TOKEN), JSON.into()],
    )
    .await;
    assert_eq!(r.status, 404, "{}", r.body);
    let r = raw(
        addr,
        "POST",
        "/api/check",
        &[
            host(&own),
            bearer(TOKEN),
            origin(&format!("http://{own}")),
            JSON.into(),
        ],
    )
    .await;
    assert_eq!(r.status, 422, "{}", r.body);
}

#[tokio::test]
async fn a_run_goes_through_with_its_token_and_origin() {
    let addr = with_tokens(Some(VIEW)).await;
    let own = format!("127.0.0.1:{}", addr.port());
    let body = run_body(&ch2_8().replace("t_end = 20.0", "t_end = 2.0"), &[], false).to_string();
    let head = format!(
        "POST /api/run HTTP/1.1\r\nhost: {own}\r\norigin: http://{own}\r\n{}\r\nconnection: close\r\n{JSON}\r\ncontent-length: {}\r\n\r\n{body}",
        bearer(TOKEN),
        body.len()
    );
    let mut stream = send(addr, head.as_bytes()).await;
    let mut out = Vec::new();
    tokio::time::timeout(Duration::from_secs(60), stream.read_to_end(&mut out))
        .await
        .expect("the run ends within 60 s")
        .unwrap();
    let r = parse_reply(&out);
    assert_eq!(r.status, 200, "{}", r.body);
    let ev = events(&r.body);
    let end = &ev.iter().find(|(n, _)| n == "end").expect("an end event").1;
    let run = ev[0].1["run"].as_u64().expect("the run's id");
    assert_eq!(end["cancelled"], false, "{end}");
    // A viewer downloads its trace.
    let r = raw(
        addr,
        "GET",
        &format!("/api/runs/{run}/monitoring.csv"),
        &[host(&own), bearer(VIEW)],
    )
    .await;
    assert_eq!(r.status, 200, "{}", r.body);
    assert!(
        r.body.starts_with("t,"),
        "{}",
        &r.body[..r.body.len().min(200)]
    );
}

#[tokio::test]
async fn state_changing_requests_must_be_json() {
    let addr = loopback().await;
    let own = format!("127.0.0.1:{}", addr.port());
    // What a form of another site can send without asking first.
    for ct in [
        Some("text/plain"),
        Some("application/x-www-form-urlencoded"),
        Some("multipart/form-data; boundary=x"),
        None,
    ] {
        let mut hdrs = vec![host(&own)];
        hdrs.extend(ct.map(|c| format!("content-type: {c}")));
        for (method, path) in [
            ("POST", "/api/runs/7/stop"),
            ("POST", "/api/run"),
            ("PUT", "/api/check"),
            ("DELETE", "/api/runs/7/stop"),
        ] {
            let r = raw(addr, method, path, &hdrs).await;
            assert_eq!(r.status, 415, "{method} {path} as {ct:?}: {}", r.body);
            assert!(r.body.contains("application/json"), "{}", r.body);
        }
    }
    let r = raw(
        addr,
        "POST",
        "/api/runs/7/stop",
        &[
            host(&own),
            "content-type: Application/JSON; charset=utf-8".into(),
        ],
    )
    .await;
    assert_eq!(r.status, 404, "{}", r.body);
}

#[tokio::test]
async fn no_reply_is_shown_in_another_sites_frame() {
    let addr = with_tokens(None).await;
    let own = format!("127.0.0.1:{}", addr.port());
    for (hdrs, status) in [
        (vec![host(&own), bearer(TOKEN)], 200),
        (vec![host(&own)], 401),
        (vec![host("evil.example"), bearer(TOKEN)], 403),
    ] {
        for path in ["/", "/api/limits", "/no-such-page"] {
            let r = raw(addr, "GET", path, &hdrs).await;
            if path != "/no-such-page" {
                assert_eq!(r.status, status, "{path} {hdrs:?}");
            } else {
                assert_ne!(r.status, 200);
            }
            assert_eq!(
                header(&r, "x-frame-options"),
                Some("DENY"),
                "{path} {hdrs:?}"
            );
            assert_eq!(
                header(&r, "content-security-policy"),
                Some("frame-ancestors 'none'")
            );
            assert_eq!(header(&r, "x-content-type-options"), Some("nosniff"));
        }
    }
    // A page that is not there is refused for another host as any other.
    let r = raw(
        addr,
        "GET",
        "/no-such-page",
        &[host("evil.example"), bearer(TOKEN)],
    )
    .await;
    assert_eq!(r.status, 403);
}
