//! Logging (tracing) to standard error, silent by default so that the stdout/stderr contracts
//! hold: `-v` logs the `ridega` targets at info, `-vv` at debug, `-vvv` at trace; `RIDEGA_LOG`
//! (an env-filter directive list, e.g. `ridega=debug,ridega::fabric=trace`) overrides both.
//! The filter is handed to the worker processes through `RIDEGA_LOG`, so they log the same.

use std::io::IsTerminal;
use tracing_subscriber::EnvFilter;

/// The environment variable of the log filter.
pub const RIDEGA_LOG: &str = "RIDEGA_LOG";

/// The filter `-v` gives, `None` for no `-v`.
fn verbose_filter(verbose: u8) -> Option<&'static str> {
    match verbose {
        0 => None,
        1 => Some("ridega=info,ridega_worker=info"),
        2 => Some("ridega=debug,ridega_worker=debug"),
        _ => Some("ridega=trace,ridega_worker=trace"),
    }
}

/// Installs the subscriber; call once, first thing, before any thread is started.
pub fn init(verbose: u8) {
    let from_env = std::env::var(RIDEGA_LOG)
        .ok()
        .filter(|v| !v.trim().is_empty());
    let directives = match (&from_env, verbose_filter(verbose)) {
        (Some(v), _) => v.clone(),
        (None, Some(v)) => {
            // The workers (and a study's runs) read the same filter. Single-threaded here.
            std::env::set_var(RIDEGA_LOG, v);
            v.to_string()
        }
        (None, None) => return,
    };
    let filter = EnvFilter::try_new(&directives).unwrap_or_else(|e| {
        eprintln!("ridega: warning: {RIDEGA_LOG}={directives}: {e}; logging off");
        EnvFilter::new("off")
    });
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_target(true)
        .try_init();
}
