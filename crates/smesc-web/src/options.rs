//! What `smesc serve` is told: the address, the scenario folder, the caps and timeouts that
//! keep one client from taking the server from the others, and who may ask it for what (the
//! host names it answers to, its tokens).

use std::net::{IpAddr, Ipv4Addr};
use std::path::PathBuf;
use std::time::Duration;

use crate::error::WebError;

/// The address `smesc serve` listens on unless told otherwise: this machine only.
pub const DEFAULT_HOST: IpAddr = IpAddr::V4(Ipv4Addr::LOCALHOST);
/// The repository's folder of scenario files, whose `*.toml` files are built into the binary
/// and offered in the page when [`ServeOptions::scenarios_dir`] is `None`.
pub const DEFAULT_SCENARIOS_DIR: &str = "scenarios";
/// The archive `smesc serve` keeps every run in, unless told otherwise (the command line's
/// default; a [`ServeOptions`] of its own keeps none unless given one).
pub const DEFAULT_ARCHIVE_DIR: &str = smesc_sim::archive::DEFAULT_SERVE_ARCHIVE;
/// The port `smesc serve` listens on unless told otherwise.
pub const DEFAULT_PORT: u16 = 8740;
/// Default cap on the simulated steps of one run (all its methods together).
pub const DEFAULT_MAX_STEPS: u64 = 20_000_000;
/// Default cap on the runs simulated at the same time.
pub const DEFAULT_MAX_CONCURRENT_RUNS: usize = 2;
/// Default cap on the connections open at the same time.
pub const DEFAULT_MAX_CONNECTIONS: usize = 256;
/// Default time a client has to send a request's headers, and then its body.
pub const DEFAULT_READ_TIMEOUT: Duration = Duration::from_secs(10);
/// Default time a client may leave the server's reply unread before it is disconnected.
pub const DEFAULT_WRITE_TIMEOUT: Duration = Duration::from_secs(10);
/// Default largest request body (bytes); a 200-state LTI plant written out in full fits.
pub const DEFAULT_MAX_BODY_BYTES: usize = 2 << 20;
/// Default cap on the time one step of a run may take: a run notices that it is cancelled (its
/// page went away) between steps, so this plus the time to notice the page is gone (a few ms)
/// bounds how long a cancelled run goes on.
pub const DEFAULT_MAX_STEP_TIME: Duration = Duration::from_millis(50);
/// Default wall-time budget of one run, past which it is cancelled.
pub const DEFAULT_MAX_RUN_TIME: Duration = Duration::from_secs(600);
/// Default time budget of the work one request asks for (checking a scenario, the level-set
/// grid, a trace download), waiting for a worker included.
pub const DEFAULT_WORK_TIMEOUT: Duration = Duration::from_secs(5);

/// How and what to serve.
#[derive(Clone, Debug)]
pub struct ServeOptions {
    /// Address to listen on; `127.0.0.1` unless the user widens it deliberately.
    pub host: IpAddr,
    /// Port; `0` picks a free one (the real one is printed).
    pub port: u16,
    /// Folder of the scenarios (`*.toml`) offered in the page's list; `None` (the default)
    /// offers the shipped ones, built into the binary ([`crate::shipped_scenarios`]).
    pub scenarios_dir: Option<PathBuf>,
    /// Folder every run is archived in (one run folder per method: the scenario as edited, its
    /// summary and its trace), made when missing, and listed by the History view; `None` (the
    /// default) keeps no archive.
    pub archive_dir: Option<PathBuf>,
    /// Cap on the steps one run may simulate, summed over the methods it runs side by side.
    pub max_steps: u64,
    /// Cap on the runs simulated at the same time; a run asked for beyond it is refused.
    pub max_concurrent_runs: usize,
    /// Cap on the open connections. At the cap, a new connection closes the oldest one that
    /// is not being served (still sending its request, or idle between requests); when every
    /// one is being served, the new one is answered 503 and closed.
    pub max_connections: usize,
    /// Time a client has to send a request's headers (from connecting, or from the previous
    /// reply), and then again to send its body; a connection idle that long is closed.
    pub read_timeout: Duration,
    /// Time a client may leave the reply unread (the server cannot write) before the
    /// connection is closed; a run streamed to it is then cancelled.
    pub write_timeout: Duration,
    /// Largest request body in bytes; a larger one is refused (HTTP 413).
    pub max_body_bytes: usize,
    /// Cap on the wall time of one step of a run (all the plant's sub-steps), measured on one
    /// step of every method when the scenario is checked; a scenario over it is refused (422).
    pub max_step_time: Duration,
    /// Wall-time budget of one run (all its methods, paced or not): past it the run is
    /// cancelled, and its `end` event says why.
    pub max_run_time: Duration,
    /// Time budget of the work one request asks for (checking a scenario, the level-set grid,
    /// a trace download), waiting for a free worker included: past it the request is answered
    /// 503 (no worker was free) or 422 (the work itself took longer).
    pub work_timeout: Duration,
    /// Host names (or addresses) that requests may name in their `Host` header besides the
    /// server's own: the loopback names when it listens on loopback or on every address, and
    /// [`ServeOptions::host`] itself. Each is `NAME` or `NAME:PORT` (a reverse proxy's port).
    pub allowed_hosts: Vec<String>,
    /// The access token: when set, every request must carry it (`Authorization: Bearer`, or
    /// the cookie the page gets from `/?token=`). When `None` and the server listens off
    /// loopback (or a [`ServeOptions::view_token`] is set), [`crate::Server::bind`] draws one.
    pub token: Option<String>,
    /// A read-only token: it lets a client read (GET), never change anything.
    pub view_token: Option<String>,
    /// The live plants the console may run, by name (`--plant`, `--plants FILE`); none by
    /// default, and the page then has no console.
    pub plants: Vec<crate::catalog::PlantEntry>,
    /// Where the console's runs write their folders (`NAME-SECONDS-ID`) when the server keeps
    /// no archive (`archive_dir` is `None`), default `out/console`; with an archive, each run
    /// is a run folder of the archive.
    pub plants_out: PathBuf,
}

impl Default for ServeOptions {
    fn default() -> Self {
        Self {
            host: DEFAULT_HOST,
            port: DEFAULT_PORT,
            scenarios_dir: None,
            archive_dir: None,
            max_steps: DEFAULT_MAX_STEPS,
            max_concurrent_runs: DEFAULT_MAX_CONCURRENT_RUNS,
            max_connections: DEFAULT_MAX_CONNECTIONS,
            read_timeout: DEFAULT_READ_TIMEOUT,
            write_timeout: DEFAULT_WRITE_TIMEOUT,
            max_body_bytes: DEFAULT_MAX_BODY_BYTES,
            max_step_time: DEFAULT_MAX_STEP_TIME,
            max_run_time: DEFAULT_MAX_RUN_TIME,
            work_timeout: DEFAULT_WORK_TIMEOUT,
            allowed_hosts: Vec::new(),
            token: None,
            view_token: None,
            plants: Vec::new(),
            plants_out: PathBuf::from("out/console"),
        }
    }
}

/// The fewest characters a token given in [`ServeOptions`] may have.
pub const MIN_TOKEN_LEN: usize = 16;

/// Refuses a token too short to guess at, or with characters that a URL or a cookie would
/// have to escape. The error never repeats the token.
fn check_token(option: &'static str, token: &str) -> Result<(), WebError> {
    let chars = token.chars().count();
    let fits = |c: char| c.is_ascii_alphanumeric() || "-._~".contains(c);
    if chars < MIN_TOKEN_LEN || !token.chars().all(fits) {
        return Err(WebError::bad_option(
            option,
            format!(
                "must be at least {MIN_TOKEN_LEN} characters, each a letter, a digit or one of - . _ ~; got {chars} characters{}",
                if token.chars().all(fits) { "" } else { " with others among them" }
            ),
        ));
    }
    Ok(())
}

impl ServeOptions {
    /// Checks every field's range; the error names the field.
    pub fn check(&self) -> Result<(), WebError> {
        let at_least_one = |option, v: u64| {
            if v >= 1 {
                Ok(())
            } else {
                Err(WebError::bad_option(
                    option,
                    format!("must be at least 1, got {v}"),
                ))
            }
        };
        at_least_one("max_steps", self.max_steps)?;
        at_least_one("max_concurrent_runs", self.max_concurrent_runs as u64)?;
        at_least_one("max_connections", self.max_connections as u64)?;
        if self.max_body_bytes < 1024 {
            return Err(WebError::bad_option(
                "max_body_bytes",
                format!(
                    "must be at least 1024 bytes (a scenario fits), got {}",
                    self.max_body_bytes
                ),
            ));
        }
        for (option, d) in [
            ("read_timeout", self.read_timeout),
            ("write_timeout", self.write_timeout),
            ("work_timeout", self.work_timeout),
            ("max_step_time", self.max_step_time),
            ("max_run_time", self.max_run_time),
        ] {
            if d < Duration::from_millis(1) {
                return Err(WebError::bad_option(
                    option,
                    format!("must be at least 1 ms, got {d:?}"),
                ));
            }
        }
        for name in &self.allowed_hosts {
            if crate::authority::Authority::parse(name).is_none() {
                return Err(WebError::bad_option(
                    "allowed_hosts",
                    format!(
                        "must be a host name or an address, optionally with :PORT \
                         (`lab.example`, `192.168.1.5`, `[fe80::1]:8443`), got {name:?}"
                    ),
                ));
            }
        }
        if let Some(token) = &self.token {
            check_token("token", token)?;
        }
        if let Some(view) = &self.view_token {
            check_token("view_token", view)?;
            if self.token.as_ref() == Some(view) {
                return Err(WebError::SameTokens);
            }
        }
        Ok(())
    }

    /// Whether requests must carry a token: when the server listens off loopback, or a token
    /// was given.
    #[must_use]
    pub fn requires_token(&self) -> bool {
        !self.host.is_loopback() || self.token.is_some() || self.view_token.is_some()
    }
}

/// A duration given in seconds, for the [`ServeOptions`] field `option`.
///
/// # Errors
/// [`WebError::BadOption`] naming `option` when `s` is negative, not finite or too large for a
/// [`Duration`].
pub fn seconds(option: &'static str, s: f64) -> Result<Duration, WebError> {
    Duration::try_from_secs_f64(s).map_err(|_| {
        WebError::bad_option(
            option,
            format!("must be a number of seconds, at least 0.001, got {s}"),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seconds_take_any_finite_non_negative_number() {
        assert_eq!(
            seconds("read_timeout", 2.5).ok(),
            Some(Duration::from_millis(2500))
        );
        assert_eq!(seconds("read_timeout", 0.0).ok(), Some(Duration::ZERO));
        for bad in [-1.0, f64::NAN, f64::INFINITY, 1e30] {
            let e = seconds("work_timeout", bad).expect_err("refused");
            assert_eq!(e.option(), Some("work_timeout"));
            assert_eq!(
                e.to_string(),
                format!("work_timeout: must be a number of seconds, at least 0.001, got {bad}")
            );
        }
    }

    #[test]
    fn tokens_and_host_names_are_checked_without_repeating_the_token() {
        let d = ServeOptions::default();
        assert!(!d.requires_token());
        let refused = |o: ServeOptions| o.check().expect_err("refused").to_string();
        let short = refused(ServeOptions {
            token: Some("abc123".into()),
            ..d.clone()
        });
        assert_eq!(
            short,
            "token: must be at least 16 characters, each a letter, a digit or one of - . _ ~; got 6 characters"
        );
        let odd = refused(ServeOptions {
            view_token: Some("a secret; with=spaces".into()),
            ..d.clone()
        });
        assert!(odd.starts_with("view_token: must be at least 16"), "{odd}");
        assert!(
            odd.ends_with("got 21 characters with others among them"),
            "{odd}"
        );
        assert!(!odd.contains("secret"), "{odd}");
        let same = refused(ServeOptions {
            token: Some("t".repeat(20)),
            view_token: Some("t".repeat(20)),
            ..d.clone()
        });
        assert_eq!(
            same,
            "view_token: must differ from the access token (token)"
        );
        let host = refused(ServeOptions {
            allowed_hosts: vec!["lab.example".into(), "http://lab.example/".into()],
            ..d.clone()
        });
        assert!(
            host.starts_with("allowed_hosts: must be a host name or an address"),
            "{host}"
        );
        assert!(host.ends_with("got \"http://lab.example/\""), "{host}");
        let fine = ServeOptions {
            allowed_hosts: vec![
                "lab.example".into(),
                "[fe80::1]:8443".into(),
                "10.0.0.7".into(),
            ],
            token: Some("0123456789abcdef".into()),
            view_token: Some("A-b.c_d~0123456789".into()),
            ..d
        };
        assert!(fine.check().is_ok());
        assert!(fine.requires_token());
    }

    #[test]
    fn defaults_are_in_range_and_the_ranges_are_checked() {
        let d = ServeOptions::default();
        assert!(d.check().is_ok());
        assert!(d.host.is_loopback());
        let e = ServeOptions {
            max_steps: 0,
            ..d.clone()
        }
        .check()
        .expect_err("refused");
        assert_eq!(e.to_string(), "max_steps: must be at least 1, got 0");
        let e = ServeOptions {
            max_body_bytes: 1023,
            ..d.clone()
        }
        .check()
        .expect_err("refused");
        assert_eq!(
            e.to_string(),
            "max_body_bytes: must be at least 1024 bytes (a scenario fits), got 1023"
        );
        let e = ServeOptions {
            max_run_time: Duration::from_micros(999),
            ..d
        }
        .check()
        .expect_err("refused");
        assert_eq!(
            e.to_string(),
            "max_run_time: must be at least 1 ms, got 999µs"
        );
    }
}
