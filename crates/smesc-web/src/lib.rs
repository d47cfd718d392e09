#![warn(missing_docs)]
#![doc = include_str!("../README.md")]

// The layers, each using only those above it: the errors and the options; who may ask for
// what; blocking work within a budget; the shared state; the request types and their checks;
// the page's assets and the live runs; the connections (transport only); the routes; and the
// server put together here.
mod authority;
mod catalog;
mod download;
mod error;
mod options;

mod guard;
mod shipped;

mod work;

mod state;

mod requests;

mod assets;
mod live;

mod net;

mod history;
mod plants;
mod routes;

use std::io::Write;
use std::net::SocketAddr;
use std::sync::Arc;

pub use catalog::{read_plants_file, PlantEntry};
pub use error::WebError;
pub use options::{
    seconds, ServeOptions, DEFAULT_ARCHIVE_DIR, DEFAULT_HOST, DEFAULT_MAX_BODY_BYTES,
    DEFAULT_MAX_CONCURRENT_RUNS, DEFAULT_MAX_CONNECTIONS, DEFAULT_MAX_RUN_TIME, DEFAULT_MAX_STEPS,
    DEFAULT_MAX_STEP_TIME, DEFAULT_PORT, DEFAULT_READ_TIMEOUT, DEFAULT_SCENARIOS_DIR,
    DEFAULT_WORK_TIMEOUT, DEFAULT_WRITE_TIMEOUT, MIN_TOKEN_LEN,
};
pub use shipped::shipped_scenarios;

/// A bound, not yet running server: [`Server::bind`] then [`Server::run`]. Tests use it to learn
/// the port picked for port `0` before the server runs.
#[derive(Debug)]
pub struct Server {
    listener: tokio::net::TcpListener,
    addr: SocketAddr,
    app: axum::Router,
    net: net::NetOptions,
    token: Option<String>,
    token_drawn: bool,
    console: Arc<plants::Console>,
}

impl Server {
    /// Checks the options and binds the listening socket.
    pub async fn bind(opts: ServeOptions) -> Result<Self, WebError> {
        opts.check()?;
        if let Some(dir) = opts.scenarios_dir.as_ref().filter(|d| !d.is_dir()) {
            eprintln!(
                "smesc serve: warning: scenario folder {} not found; the page lists no scenarios",
                dir.display()
            );
        }
        if let Some(dir) = &opts.archive_dir {
            smesc_sim::Archive::create(dir).map_err(|e| WebError::BadArchive {
                dir: dir.clone(),
                reason: match e {
                    smesc_sim::ArchiveError::Io { source, .. } => {
                        format!("cannot be made: {source}")
                    }
                    _ => "not a folder".to_string(),
                },
            })?;
        }
        let want = SocketAddr::new(opts.host, opts.port);
        let bind_error = |source| WebError::Bind { addr: want, source };
        let listener = tokio::net::TcpListener::bind(want)
            .await
            .map_err(bind_error)?;
        let addr = listener.local_addr().map_err(bind_error)?;
        let net = net::NetOptions {
            max_connections: opts.max_connections,
            read_timeout: opts.read_timeout,
            write_timeout: opts.write_timeout,
        };
        let (token, token_drawn) = guard::access_token(&opts)?;
        let guard = Arc::new(guard::Guard::new(&opts, addr, token.clone()));
        let state = Arc::new(state::AppState::new(opts));
        let console = Arc::clone(&state.console);
        // Outermost, so that no route, and no body, is read for a request it refuses.
        let app =
            routes::router(state).layer(axum::middleware::from_fn_with_state(guard, guard::check));
        Ok(Self {
            listener,
            addr,
            app,
            net,
            token,
            token_drawn,
            console,
        })
    }

    /// The access token every request must carry, if the server has one: the one given in
    /// [`ServeOptions::token`], or one drawn at random when the options need one and gave none.
    #[must_use]
    pub fn token(&self) -> Option<&str> {
        self.token.as_deref()
    }

    /// The address that lets a browser in: [`Server::url`] with `?token=TOKEN` when the server
    /// has a token (opening it sets the token's cookie), a loopback address when it listens on
    /// every address.
    #[must_use]
    pub fn open_url(&self) -> String {
        let ip = match self.addr.ip() {
            std::net::IpAddr::V4(ip) if ip.is_unspecified() => {
                std::net::IpAddr::V4(std::net::Ipv4Addr::LOCALHOST)
            }
            std::net::IpAddr::V6(ip) if ip.is_unspecified() => {
                std::net::IpAddr::V6(std::net::Ipv6Addr::LOCALHOST)
            }
            ip => ip,
        };
        let base = format!("http://{}/", SocketAddr::new(ip, self.addr.port()));
        match &self.token {
            Some(t) => format!("{base}?token={t}"),
            None => base,
        }
    }

    /// The address actually listened on.
    #[must_use]
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// The page's URL, `http://HOST:PORT/`.
    #[must_use]
    pub fn url(&self) -> String {
        format!("http://{}/", self.addr)
    }

    /// Serves until the process ends, or the listening socket fails.
    pub async fn run(self) -> Result<(), WebError> {
        net::serve(self.listener, self.app, self.net).await
    }

    /// Serves until `shutdown` completes, then stops every live plant safely (each run's
    /// interrupt flag, as a signal stops `smesc loop`) and waits for their stops (at most
    /// 15 s); returns how many plants were stopped.
    pub async fn run_until(
        self,
        shutdown: impl std::future::Future<Output = ()>,
    ) -> Result<usize, WebError> {
        let console = Arc::clone(&self.console);
        tokio::select! {
            served = net::serve(self.listener, self.app, self.net) => served.map(|()| 0),
            () = shutdown => Ok(console.shutdown().await),
        }
    }
}

/// Binds, prints `smesc serve: listening on http://HOST:PORT/`, and serves until the process
/// ends. A token drawn at random is printed on the next line, in the address that lets a
/// browser in (`smesc serve: open http://HOST:PORT/?token=TOKEN`); a token given is not.
pub async fn serve(opts: ServeOptions) -> Result<(), WebError> {
    let live_plants = !opts.plants.is_empty();
    let server = Server::bind(opts).await?;
    // Not `println!`: a closed standard output must not stop the server.
    let mut out = std::io::stdout();
    let _ = writeln!(out, "smesc serve: listening on {}", server.url());
    if server.token_drawn {
        let _ = writeln!(out, "smesc serve: open {}", server.open_url());
    } else if server.token.is_some() {
        let _ = writeln!(
            out,
            "smesc serve: requests need the token given (open {}?token=TOKEN)",
            server.url()
        );
    }
    let _ = out.flush();
    if !live_plants {
        return server.run().await;
    }
    // With live plants, Ctrl-C and SIGTERM stop each one safely before the server exits
    // (with status 130, as `smesc loop` does); a second signal exits at once.
    let flag =
        smesc_loop::stop_on_signals_as("smesc serve", "the sample in flight of each live plant")
            .map_err(|e| WebError::Runtime(std::io::Error::other(e)))?;
    let signalled = async move {
        while !flag.load(std::sync::atomic::Ordering::SeqCst) {
            tokio::time::sleep(std::time::Duration::from_millis(20)).await;
        }
    };
    let stopped = server.run_until(signalled).await?;
    let _ = writeln!(
        std::io::stderr(),
        "smesc serve: stopped {stopped} live plant{}; exiting",
        if stopped == 1 { "" } else { "s" }
    );
    std::process::exit(130);
}

/// [`serve`] on a runtime of its own, for callers that are not async. The options are checked
/// before the runtime starts.
pub fn serve_blocking(opts: ServeOptions) -> Result<(), WebError> {
    opts.check()?;
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(WebError::Runtime)?
        .block_on(serve(opts))
}

/// What `smesc serve` does with its options: checks them, refuses a scenario folder given that
/// is not one ([`WebError::NoScenarioDir`]; without one the built-in scenarios are offered),
/// warns on stderr when the host exposes the simulator to other machines (and when it listens
/// on every address with no [`ServeOptions::allowed_hosts`], which only loopback names reach),
/// then [`serve_blocking`].
pub fn serve_command(opts: ServeOptions) -> Result<(), WebError> {
    opts.check()?;
    if let Some(dir) = opts.scenarios_dir.as_ref().filter(|d| !d.is_dir()) {
        return Err(WebError::NoScenarioDir(dir.clone()));
    }
    if !opts.host.is_loopback() {
        eprintln!(
            "warning: listening on {}: the simulator is reachable from other machines; every request needs the access token",
            opts.host
        );
    }
    if opts.host.is_unspecified() && opts.allowed_hosts.is_empty() {
        eprintln!(
            "warning: listening on {}: only requests naming 127.0.0.1, localhost or [::1] are answered; give the names other machines use with --allow-host",
            opts.host
        );
    }
    serve_blocking(opts)
}
