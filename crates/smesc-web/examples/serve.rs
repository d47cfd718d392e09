//! Runs the page without the `smesc` command line:
//! `cargo run -p smesc-web --example serve -- [--port P] [--host H] [--scenarios DIR]`.

use std::path::PathBuf;

use anyhow::Context;
use smesc_web::ServeOptions;

fn main() -> anyhow::Result<()> {
    let mut opts = ServeOptions {
        ..ServeOptions::default()
    };
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        let mut value = || args.next().with_context(|| format!("{flag} needs a value"));
        match flag.as_str() {
            "--port" => opts.port = value()?.parse().context("--port")?,
            "--host" => opts.host = value()?.parse().context("--host")?,
            "--scenarios" => opts.scenarios_dir = Some(PathBuf::from(value()?)),
            "--max-steps" => opts.max_steps = value()?.parse().context("--max-steps")?,
            other => anyhow::bail!(
                "unknown argument {other:?}; expected --port, --host, --scenarios or --max-steps"
            ),
        }
    }
    smesc_web::serve_blocking(opts)?;
    Ok(())
}
