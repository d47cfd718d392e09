//! `smesc serve`: the local web GUI.

use std::net::IpAddr;
use std::path::PathBuf;

use clap::Args;
use smesc_web::{seconds, ServeOptions, WebError};

/// Serve the web GUI: pick or edit a scenario, run one or several methods, watch the plots live.
///
/// Listens on 127.0.0.1 (this machine only) unless --host widens it deliberately. The page lists
/// the shipped scenarios (built into smesc, so it works from any folder), or those of
/// --scenarios DIR; runs are capped in steps and in number at once, and a run whose
/// page goes away is cancelled. Connections are capped, and clients that send slowly or do not
/// read their replies are disconnected after the read and write timeouts.
///
/// Security: a request must name this server in its Host header (a loopback name, the --host
/// address, or an --allow-host name), and one that changes anything (run, stop, check) must be
/// JSON and come from the server's own page or from no page at all (no Origin). Off loopback
/// every request needs the access token: a random one is drawn and printed in the address to
/// open (http://HOST:PORT/?token=...), or --token (or SMESC_TOKEN) gives it. Clients send it as
/// `Authorization: Bearer TOKEN`; a browser that opened the printed address keeps it in a
/// cookie. A missing or wrong token is answered 401.
///
/// With --plant or --plants, the page is also the operator's console of those live plants: the
/// scenario in the editor runs on a plant by the loop of `smesc loop`, which the page pauses,
/// resumes, sends to its best input or stops (docs/console.md). Ctrl-C or SIGTERM then stops
/// every live plant safely before the server exits with status 130.
///
/// Example: smesc serve --port 8740, then open http://127.0.0.1:8740/
///
/// On a network: smesc serve --host 0.0.0.0 --allow-host lab-pc.example, then open the printed
/// address with lab-pc.example in place of 127.0.0.1
#[derive(Debug, Args)]
pub(crate) struct ServeArgs {
    /// Port to listen on; 0 picks a free one.
    #[arg(long, default_value_t = smesc_web::DEFAULT_PORT)]
    port: u16,
    /// Address to listen on. Anything but 127.0.0.1 or ::1 exposes the simulator to the network,
    /// and then every request needs the access token.
    #[arg(long, default_value_t = smesc_web::DEFAULT_HOST)]
    host: IpAddr,
    /// A host name (or address) that requests may name in their Host header, as clients reach
    /// the server by it: NAME (on this server's port) or NAME:PORT (a reverse proxy's). May be
    /// given many times. The loopback names are allowed when listening on loopback or on
    /// 0.0.0.0 or ::, and the --host address always.
    #[arg(long = "allow-host", value_name = "NAME")]
    allow_host: Vec<String>,
    /// The access token every request must carry (at least 16 letters, digits or - . _ ~);
    /// also read from SMESC_TOKEN. Enforced on loopback too when given. [default: off
    /// loopback a random one, printed]
    #[arg(long, value_name = "TOKEN")]
    token: Option<String>,
    /// A read-only token: it lets a client see the page, the scenarios and the traces, never
    /// run, stop or check anything. Giving one turns the access token on (drawn if not given).
    #[arg(long, value_name = "TOKEN")]
    view_token: Option<String>,
    /// Folder of scenario files (*.toml) offered in the page [default: the shipped scenarios,
    /// built into smesc].
    #[arg(long, value_name = "DIR")]
    scenarios: Option<PathBuf>,
    /// Folder every run is kept in (one folder per method: scenario.toml, summary.json,
    /// trace.csv), made when missing; the page's History lists it, and so does `smesc runs`.
    #[arg(long, value_name = "DIR", default_value = smesc_web::DEFAULT_ARCHIVE_DIR)]
    archive: PathBuf,
    /// Cap on the steps of one run (summed over the methods it runs side by side).
    #[arg(long, default_value_t = smesc_web::DEFAULT_MAX_STEPS)]
    max_steps: u64,
    /// Cap on the runs simulated at the same time.
    #[arg(long, default_value_t = smesc_web::DEFAULT_MAX_CONCURRENT_RUNS)]
    max_concurrent_runs: usize,
    /// Cap on the open connections; at the cap a new one closes the oldest idle one.
    #[arg(long, default_value_t = smesc_web::DEFAULT_MAX_CONNECTIONS)]
    max_connections: usize,
    /// Seconds a client has to send a request's headers, and then its body.
    #[arg(long, value_name = "SECONDS", default_value_t = smesc_web::DEFAULT_READ_TIMEOUT.as_secs_f64())]
    read_timeout: f64,
    /// Seconds a client may leave a reply unread before it is disconnected.
    #[arg(long, value_name = "SECONDS", default_value_t = smesc_web::DEFAULT_WRITE_TIMEOUT.as_secs_f64())]
    write_timeout: f64,
    /// Largest request body, in bytes.
    #[arg(long, value_name = "BYTES", default_value_t = smesc_web::DEFAULT_MAX_BODY_BYTES)]
    max_body_bytes: usize,
    /// Seconds one step of a run may take (measured when the scenario is checked): a run is
    /// stopped between steps, so this bounds how long a run goes on after its page left.
    #[arg(long, value_name = "SECONDS", default_value_t = smesc_web::DEFAULT_MAX_STEP_TIME.as_secs_f64())]
    max_step_time: f64,
    /// Seconds one run may take (wall time); past them it is cancelled.
    #[arg(long, value_name = "SECONDS", default_value_t = smesc_web::DEFAULT_MAX_RUN_TIME.as_secs_f64())]
    max_run_time: f64,
    /// Seconds a request may take to check a scenario or draw its level sets, waiting included.
    #[arg(long, value_name = "SECONDS", default_value_t = smesc_web::DEFAULT_WORK_TIMEOUT.as_secs_f64())]
    work_timeout: f64,
    /// A live plant the operator's console may run, by name: NAME=tcp:HOST:PORT or
    /// NAME=cmd:'COMMAND' (repeatable). The page picks among them by name only; no request
    /// names a command or an address.
    #[arg(long = "plant", value_name = "NAME=tcp:HOST:PORT|NAME=cmd:COMMAND")]
    plant: Vec<String>,
    /// A TOML file of live plants: a [plants] table of NAME = "tcp:HOST:PORT" | "cmd:COMMAND".
    #[arg(long, value_name = "FILE")]
    plants: Option<PathBuf>,
    /// Folder of the console's runs (one folder each: trace, faults, summary) when they cannot
    /// be kept in the archive; each is a run folder of --archive otherwise.
    #[arg(long, value_name = "DIR", default_value = "out/console")]
    plants_out: PathBuf,
}

/// The plants of `--plants FILE` and `--plant` (in that order); a name given twice is refused.
fn plants(args: &ServeArgs) -> anyhow::Result<Vec<smesc_web::PlantEntry>> {
    let bad = |flag: &str, m: String| crate::InputError(anyhow::anyhow!("{flag}: {m}"));
    let mut all = match &args.plants {
        Some(file) => smesc_web::read_plants_file(file).map_err(|m| bad("--plants", m))?,
        None => Vec::new(),
    };
    for text in &args.plant {
        all.push(smesc_web::PlantEntry::parse(text).map_err(|m| bad("--plant", m))?);
    }
    for (i, p) in all.iter().enumerate() {
        if all[..i].iter().any(|q| q.name == p.name) {
            return Err(bad("--plant", format!("plant {} is named twice", p.name)).into());
        }
    }
    Ok(all)
}

/// The environment variable that gives the access token when `--token` does not.
const TOKEN_ENV: &str = "SMESC_TOKEN";

pub(crate) fn run(args: &ServeArgs) -> anyhow::Result<()> {
    let from_env = args.token.is_none();
    let token = match &args.token {
        Some(t) => Some(t.clone()),
        None => match std::env::var(TOKEN_ENV) {
            Ok(t) => Some(t),
            Err(std::env::VarError::NotPresent) => None,
            Err(std::env::VarError::NotUnicode(_)) => {
                return Err(crate::InputError(anyhow::anyhow!(
                    "{TOKEN_ENV}: must be at least {} letters, digits or - . _ ~, got text that is not UTF-8",
                    smesc_web::MIN_TOKEN_LEN
                ))
                .into())
            }
        },
    };
    let plants = plants(args)?;
    let options = || -> Result<ServeOptions, WebError> {
        Ok(ServeOptions {
            host: args.host,
            allowed_hosts: args.allow_host.clone(),
            token: token.clone(),
            view_token: args.view_token.clone(),
            port: args.port,
            scenarios_dir: args.scenarios.clone(),
            archive_dir: Some(args.archive.clone()),
            max_steps: args.max_steps,
            max_concurrent_runs: args.max_concurrent_runs,
            max_connections: args.max_connections,
            read_timeout: seconds("read_timeout", args.read_timeout)?,
            write_timeout: seconds("write_timeout", args.write_timeout)?,
            max_body_bytes: args.max_body_bytes,
            work_timeout: seconds("work_timeout", args.work_timeout)?,
            max_step_time: seconds("max_step_time", args.max_step_time)?,
            max_run_time: seconds("max_run_time", args.max_run_time)?,
            plants: plants.clone(),
            plants_out: args.plants_out.clone(),
        })
    };
    let serve = options().and_then(smesc_web::serve_command);
    serve.map_err(|e| match flag_message(&e) {
        // A token from the environment is named by its variable.
        Some(message) if from_env && e.option() == Some("token") => crate::InputError(
            anyhow::anyhow!("{TOKEN_ENV}{}", message.trim_start_matches("--token")),
        )
        .into(),
        Some(message) => crate::InputError(anyhow::anyhow!(message)).into(),
        None => e.into(),
    })
}

/// The flag of `smesc serve` that sets the [`smesc_web::ServeOptions`] field `option`:
/// `max_steps` is `--max-steps`, `scenarios_dir` is `--scenarios`.
pub(crate) fn flag(option: &str) -> String {
    match option {
        "scenarios_dir" => "--scenarios".to_string(),
        "archive_dir" => "--archive".to_string(),
        "allowed_hosts" => "--allow-host".to_string(),
        _ => format!("--{}", option.replace('_', "-")),
    }
}

/// The message of an input error of the web server as `smesc serve` says it, naming the flag
/// rather than the field (`--max-steps: must be at least 1, got 0`); `None` for the machine's
/// errors.
pub(crate) fn flag_message(e: &WebError) -> Option<String> {
    match e {
        WebError::BadOption { option, message } => Some(format!("{}: {message}", flag(option))),
        WebError::SameTokens => {
            Some("--view-token: must differ from the access token (--token)".to_string())
        }
        WebError::NoScenarioDir(dir) => Some(format!(
            "--scenarios {}: not a folder of scenario files",
            dir.display()
        )),
        WebError::BadArchive { dir, reason } => Some(format!(
            "--archive {}: {reason}; give a folder the runs can be written in",
            dir.display()
        )),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_are_named_by_their_flags() {
        assert_eq!(flag("max_steps"), "--max-steps");
        assert_eq!(flag("max_concurrent_runs"), "--max-concurrent-runs");
        assert_eq!(flag("scenarios_dir"), "--scenarios");
        assert_eq!(flag("port"), "--port");
        assert_eq!(flag("allowed_hosts"), "--allow-host");
        assert_eq!(flag("view_token"), "--view-token");
        let e = smesc_web::seconds("work_timeout", -1.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "work_timeout: must be a number of seconds, at least 0.001, got -1"
        );
        assert_eq!(
            flag_message(&e).as_deref(),
            Some("--work-timeout: must be a number of seconds, at least 0.001, got -1")
        );
        assert_eq!(
            flag_message(&WebError::SameTokens).as_deref(),
            Some("--view-token: must differ from the access token (--token)")
        );
    }
}
