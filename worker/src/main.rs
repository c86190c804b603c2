//! `ridega-worker`: hosts islands of the genetic algorithm for a coordinator. Started by
//! `ridega run` (one process per `islands.workers`), never by hand: it opens the run's iceoryx2
//! services, says hello with the hash of the config it loaded, then serves epoch requests until
//! it is told to shut down, the coordinator disappears, or it receives SIGINT/SIGTERM.
//!
//! The protocol's worker end lives in the library, next to the coordinator's end
//! (`ridega::fabric::serve` and `ridega::fabric::pool`); this binary only parses its arguments.
//!
//! Exit codes: 0 after a shutdown, 2 when the config cannot be loaded, does not hash as the
//! coordinator expects or the arguments are bad (all before the hello; the coordinator does not
//! respawn such a worker), 1 for any later failure.
//!
//! Logging: silent by default (the coordinator's stderr contract holds). The environment
//! variable `RIDEGA_LOG` takes a tracing filter (`info`, `ridega::fabric=debug`, ...) and
//! `-v`/`-vv`/`-vvv` set the default level to info/debug/trace; events go to stderr. The
//! coordinator passes its own `-v` on when `RIDEGA_LOG` is not set (the environment is
//! inherited anyway).

use clap::{ArgAction, Parser};
use ridega::fabric::serve::{load, serve, Assignment};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use tracing::{info, warn};
use tracing_subscriber::filter::{EnvFilter, LevelFilter};

/// Island worker process of ridega (started by `ridega run` when `islands.workers` >= 1).
#[derive(Debug, Parser)]
#[command(
    name = "ridega-worker",
    version,
    long_version = ridega::build::long_version(),
    about
)]
struct Cli {
    /// The run's iceoryx2 prefix.
    #[arg(long)]
    prefix: String,
    /// This worker's index.
    #[arg(long)]
    worker: usize,
    /// Number of workers of the run.
    #[arg(long)]
    workers: usize,
    /// The run id (hex).
    #[arg(long)]
    run_id: String,
    /// The resolved config of the run.
    #[arg(long)]
    config: PathBuf,
    /// The hash the config must have.
    #[arg(long)]
    config_hash: String,
    /// Which run this is, for `ps` (informational).
    #[arg(long, default_value = "")]
    label: String,
    /// The coordinator's process id: the worker dies with that process.
    #[arg(long)]
    parent_pid: Option<u32>,
    /// Log to stderr: -v info, -vv debug, -vvv trace (`RIDEGA_LOG` takes a filter).
    #[arg(short, long, action = ArgAction::Count)]
    verbose: u8,
}

/// The environment variable with the log filter.
const LOG_ENV: &str = "RIDEGA_LOG";

/// Logs to stderr as `RIDEGA_LOG` says (off when unset), at the `-v` level when given.
fn init_logging(verbose: u8) {
    let env = std::env::var(LOG_ENV).unwrap_or_default();
    let mut filter = EnvFilter::builder()
        .with_default_directive(LevelFilter::OFF.into())
        .parse_lossy(&env);
    let level = match verbose {
        0 => None,
        1 => Some(LevelFilter::INFO),
        2 => Some(LevelFilter::DEBUG),
        _ => Some(LevelFilter::TRACE),
    };
    if let Some(level) = level {
        filter = filter.add_directive(level.into());
    }
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .init();
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    init_logging(cli.verbose);
    // Dies with the coordinator in every case (a subreaper adopting it included).
    ridega::fabric::lifetime::die_with_parent(cli.parent_pid);
    info!(
        worker = cli.worker,
        workers = cli.workers,
        pid = std::process::id(),
        parent_pid = cli.parent_pid,
        prefix = %cli.prefix,
        build = %ridega::build::identity(),
        "worker started"
    );
    let a = Assignment {
        prefix: cli.prefix,
        worker: cli.worker,
        workers: cli.workers,
        run_id: cli.run_id,
        config: cli.config,
        config_hash: cli.config_hash,
        parent_pid: cli.parent_pid,
    };
    match load(&a).and_then(|l| serve(&a, &l)) {
        Ok(()) => {
            info!(worker = a.worker, code = 0, "worker exits");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("ridega-worker {}: error: {e}", a.worker);
            warn!(worker = a.worker, code = e.exit_code(), error = %e, "worker exits");
            ExitCode::from(e.exit_code())
        }
    }
}
