//! What the browser tests share: finding Chromium and chromedriver (or skipping loudly when
//! they are missing outside CI), the driver process, a session with headless Chromium, and the
//! screenshots and clicks of a page.
#![allow(dead_code)]

use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use fantoccini::{Client, ClientBuilder, Locator};
use serde_json::json;

pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// `target/e2e`, made and canonical (Chromium writes its DevTools port file under the
/// canonical profile path).
pub fn e2e_dir() -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace().join("target"));
    let out = target.join("e2e");
    std::fs::create_dir_all(&out).unwrap();
    out.canonicalize().unwrap()
}

fn find_program(var: &str, candidates: &[&str]) -> Option<PathBuf> {
    if let Some(p) = std::env::var_os(var) {
        let p = PathBuf::from(p);
        return p.is_file().then_some(p);
    }
    let path = std::env::var_os("PATH").unwrap_or_default();
    for name in candidates {
        let p = Path::new(name);
        if p.is_absolute() && p.is_file() {
            return Some(p.to_path_buf());
        }
        for dir in std::env::split_paths(&path) {
            if dir.join(name).is_file() {
                return Some(dir.join(name));
            }
        }
    }
    None
}

/// chromedriver and Chromium: `SMESC_CHROMEDRIVER` and `SMESC_CHROMIUM`, else the Debian
/// paths, else `PATH`.
pub struct Programs {
    pub chromedriver: PathBuf,
    pub chromium: PathBuf,
}

/// The programs the browser test `what` needs, or `None` (said loudly on stderr) when they are
/// missing outside CI or `SMESC_SKIP_BROWSER=1`; missing under CI (`CI=true`, where `.ci/run`
/// installs them) the test fails.
pub fn programs(what: &str) -> Option<Programs> {
    let skip = std::env::var("SMESC_SKIP_BROWSER").is_ok_and(|v| v == "1")
        || !std::env::var("CI").is_ok_and(|v| v == "true");
    let chromedriver = find_program(
        "SMESC_CHROMEDRIVER",
        &["/usr/bin/chromedriver", "chromedriver"],
    );
    let chromium = find_program(
        "SMESC_CHROMIUM",
        &["/usr/bin/chromium", "chromium", "chromium-browser"],
    );
    match (chromedriver, chromium) {
        (Some(chromedriver), Some(chromium)) => Some(Programs {
            chromedriver,
            chromium,
        }),
        _ if skip => {
            eprintln!(
                "SKIPPED: {what} needs chromium and chromedriver (apt-get install -y chromium \
                 chromium-driver); CI installs them and runs it"
            );
            None
        }
        (d, c) => panic!(
            "{what} needs chromium and chromedriver (found chromedriver: {d:?}, chromium: \
             {c:?}); install them with `apt-get install -y chromium chromium-driver`, point \
             SMESC_CHROMEDRIVER / SMESC_CHROMIUM at them, or set SMESC_SKIP_BROWSER=1 to skip it"
        ),
    }
}

/// The chromedriver process, ended when the test ends however it ends.
pub struct Driver {
    child: Child,
    pub port: u16,
}

impl Drop for Driver {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A folder (a fresh Chromium profile), removed when the test ends however it ends.
pub struct TempDir(pub PathBuf);

impl TempDir {
    pub fn fresh(path: PathBuf) -> Self {
        let _ = std::fs::remove_dir_all(&path);
        Self(path)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Starts chromedriver on a free loopback port, logging to `log`, and waits (at most 20 s)
/// until it listens.
pub fn start_driver(chromedriver: &Path, log: &Path) -> Driver {
    let port = free_port();
    let child = Command::new(chromedriver)
        .arg(format!("--port={port}"))
        .arg(format!("--log-path={}", log.display()))
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {}: {e}", chromedriver.display()));
    let driver = Driver { child, port };
    let addr = SocketAddr::from(([127, 0, 0, 1], port));
    let deadline = Instant::now() + Duration::from_secs(20);
    while TcpStream::connect_timeout(&addr, Duration::from_millis(200)).is_err() {
        assert!(
            Instant::now() < deadline,
            "chromedriver did not listen on port {port} within 20 s (log: {})",
            log.display()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    driver
}

/// A WebDriver session of headless Chromium (1400 x 1000) with the profile folder `profile`.
pub async fn browser(driver: &Driver, chromium: &Path, profile: &Path) -> Client {
    let mut caps = serde_json::Map::new();
    caps.insert(
        "goog:chromeOptions".into(),
        json!({
            "binary": chromium,
            "args": [
                "--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                format!("--user-data-dir={}", profile.display()),
                "--disable-background-networking", "--disable-component-update", "--disable-sync",
                "--no-first-run", "--window-size=1400,1000",
            ],
        }),
    );
    ClientBuilder::new(hyper_util::client::legacy::connect::HttpConnector::new())
        .capabilities(caps)
        .connect(&format!("http://127.0.0.1:{}", driver.port))
        .await
        .expect("a WebDriver session with headless chromium")
}

pub async fn screenshot(client: &Client, path: &Path) -> Result<(), String> {
    let png = client.screenshot().await.map_err(|e| e.to_string())?;
    std::fs::write(path, png).map_err(|e| e.to_string())?;
    eprintln!("screenshot: {}", path.display());
    Ok(())
}

pub async fn click(client: &Client, id: &str) -> Result<(), String> {
    client
        .find(Locator::Id(id))
        .await
        .map_err(|e| format!("#{id}: {e}"))?
        .click()
        .await
        .map_err(|e| format!("#{id}: {e}"))
}
