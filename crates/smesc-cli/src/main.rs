//! `smesc`: run sliding-mode extremum seeking scenarios from the command line (the tool itself
//! is the library, `smesc_cli::main_with_args`).

use std::process::ExitCode;

fn main() -> ExitCode {
    let code = smesc_cli::main_with_args(std::env::args_os().collect());
    ExitCode::from(u8::try_from(code).unwrap_or(1))
}
