//! `ridega`: the user's command line. Short glue over the `ridega` library: parse, start
//! logging, run the subcommand, turn the error chain into one message and an exit code
//! (`error::exit_code`: 0 ok, 1 failure, 2 bad input, 130 interrupted).
//!
//! Layout (imports go down this list only): `cli` (the clap definition and dispatch) ->
//! `commands` (one module per subcommand) -> `bench` (one module per benchmark) -> `text`,
//! `output` (every file written, atomically), `progress`, `args`, `error`, `logging`.
//!
//! This library target holds all of it, so that two binaries run the same [`main`]: `ridega`
//! (`src/main.rs`) and the test suite's `ridega-faulty` (`faulty/`), which arms the fault hooks
//! (`ridega::fault`) first.

mod args;
mod bench;
mod cli;
mod commands;
mod error;
mod logging;
mod output;
mod progress;
mod text;

use error::Exit;
use std::process::ExitCode;

/// The `ridega` command: parses the arguments, runs the subcommand, returns the exit code.
pub fn main() -> ExitCode {
    let cli = match cli::parse() {
        Ok(cli) => cli,
        Err(e) => return error::usage(&e),
    };
    logging::init(cli.verbose);
    // A run started by a study dies with the study (the study sets the variable to its pid).
    if let Ok(pid) = std::env::var(commands::study::DIE_WITH_PARENT) {
        ridega::fabric::lifetime::die_with_parent(pid.trim().parse().ok());
    }
    if let Err(e) = ridega::physics::simd::Isa::from_env() {
        eprintln!("ridega: error: {e}");
        return ExitCode::from(Exit::BadInput.code());
    }
    if let Err(e) = ridega::threads::from_env(ridega::threads::RAYON_ENV) {
        eprintln!("ridega: error: {e}");
        return ExitCode::from(Exit::BadInput.code());
    }
    match cli.command.run() {
        Ok(()) => ExitCode::from(Exit::Ok.code()),
        Err(e) => {
            let code = error::exit_code(&e);
            if code == Exit::Interrupted {
                eprintln!("ridega: {e:#}");
            } else {
                eprintln!("ridega: error: {e:#}");
            }
            tracing::debug!(exit = code.code(), "failed");
            ExitCode::from(code.code())
        }
    }
}
