#![warn(missing_docs)]
#![doc = include_str!("../README.md")]

// The layers, each using only those above it: the errors and the options; blocking work within
// a budget; the shared state; the request types and their checks; the page's assets and the
// live runs; the connections (transport only); the routes; and the server put together here.
mod error;
mod options;
mod shipped;

mod work;

mod state;

mod requests;

mod assets;
mod live;

mod net;

mod plants;
mod routes;

use std::io::Write;
use std::net::SocketAddr;
use std::sync::Arc;

pub use error::WebError;
pub use options::{
    flag, seconds, ServeOptions, DEFAULT_HOST, DEFAULT_MAX_BODY_BYTES, DEFAULT_MAX_CONCURRENT_RUNS,
    DEFAULT_MAX_CONNECTIONS, DEFAULT_MAX_RUN_TIME, DEFAULT_MAX_STEPS, DEFAULT_MAX_STEP_TIME,
    DEFAULT_PORT, DEFAULT_READ_TIMEOUT, DEFAULT_SCENARIOS_DIR, DEFAULT_WORK_TIMEOUT,
    DEFAULT_WRITE_TIMEOUT,
};
pub use plants::{read_plants_file, PlantEntry};
pub use shipped::shipped_scenarios;

/// A bound, not yet running server: [`Server::bind`] then [`Server::run`]. Tests use it to learn
/// the port picked for port `0` before the server runs.
#[derive(Debug)]
pub struct Server {
    listener: tokio::net::TcpListener,
    addr: SocketAddr,
    app: axum::Router,
    net: net::NetOptions,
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
        let state = Arc::new(state::AppState::new(opts));
        let console = Arc::clone(&state.console);
        let app = routes::router(state);
        Ok(Self {
            listener,
            addr,
            app,
            net,
            console,
        })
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
/// ends.
pub async fn serve(opts: ServeOptions) -> Result<(), WebError> {
    let live_plants = !opts.plants.is_empty();
    let server = Server::bind(opts).await?;
    // Not `println!`: a closed standard output must not stop the server.
    let _ = writeln!(
        std::io::stdout(),
        "smesc serve: listening on {}",
        server.url()
    );
    if !live_plants {
        return server.run().await;
    }
    // With live plants, Ctrl-C and SIGTERM stop each one safely before the server exits
    // (with status 130, as `smesc loop` does); a second signal exits at once.
    let flag =
        smesc_loop::stop_on_signals().map_err(|e| WebError::Runtime(std::io::Error::other(e)))?;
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
/// is not one ([`WebError::NoScenarioDir`]; without one the built-in scenarios are offered), warns on stderr when the host exposes the simulator
/// to other machines, then [`serve_blocking`].
pub fn serve_command(opts: ServeOptions) -> Result<(), WebError> {
    opts.check()?;
    if let Some(dir) = opts.scenarios_dir.as_ref().filter(|d| !d.is_dir()) {
        return Err(WebError::NoScenarioDir(dir.clone()));
    }
    if !opts.host.is_loopback() {
        eprintln!(
            "warning: listening on {}: the simulator is reachable from other machines",
            opts.host
        );
    }
    serve_blocking(opts)
}
