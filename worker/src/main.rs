//! `ridega-worker`: hosts islands of the genetic algorithm for a coordinator, in one of two
//! ways:
//!
//! * started by `ridega run` (one process per `islands.workers`) over iceoryx2: it opens the
//!   run's services, says hello with the hash of the config it loaded, then serves epoch
//!   requests until it is told to shut down, the coordinator disappears, or it receives
//!   SIGINT/SIGTERM;
//! * `ridega-worker --connect ENDPOINT --secret-file FILE` (build feature `zenoh`), on any host:
//!   it joins the run of the coordinator listening at ENDPOINT by proving it knows the run's
//!   secret (from FILE, mode 0600, or the environment variable `RIDEGA_SECRET`), receives the
//!   run's config, and serves the same way.
//!
//! The protocol's worker end lives in the library, next to the coordinator's end
//! (`ridega::fabric::serve` over the transports' endpoints, and `ridega::fabric::pool`); this binary only parses its arguments.
//!
//! Exit codes: 0 after a shutdown, 2 when the config cannot be loaded, does not hash as the
//! coordinator expects or the arguments are bad (a `--parent-pid` that is not the parent's),
//! the secret is missing or refused, or no coordinator answers (all before the hello; the
//! coordinator does not respawn such a worker), 1 for any later failure.
//!
//! Logging: silent by default (the coordinator's stderr contract holds). The environment
//! variable `RIDEGA_LOG` takes a tracing filter (`info`, `ridega::fabric=debug`, ...) and
//! `-v`/`-vv`/`-vvv` set the default level to info/debug/trace; events go to stderr. The
//! coordinator passes its own `-v` on when `RIDEGA_LOG` is not set (the environment is
//! inherited anyway).

use clap::{ArgAction, Parser};
use ridega::fabric::error::report;
use ridega::fabric::iceoryx::{serve_local, Assignment};
use ridega::fabric::serve::ServeError;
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
    /// Join the run of the coordinator at this Zenoh endpoint (e.g. tcp/10.0.0.1:7447), from
    /// any host; needs the secret (--secret-file or RIDEGA_SECRET).
    #[arg(long, value_name = "ENDPOINT")]
    connect: Option<String>,
    /// The run's secret file (32 hex digits, mode 0600): `<out>/secret` of the coordinator, or
    /// its islands.secret_file. Without it the secret is read from RIDEGA_SECRET.
    #[arg(long, value_name = "FILE", requires = "connect")]
    secret_file: Option<PathBuf>,
    /// A Zenoh JSON5 configuration file (TLS, access control, the network).
    #[arg(long, value_name = "FILE", requires = "connect")]
    zenoh_config: Option<PathBuf>,
    /// Seconds to keep trying to join before giving up (exit code 2).
    #[arg(
        long,
        value_name = "SECONDS",
        default_value_t = 60.0,
        requires = "connect"
    )]
    join_timeout: f64,
    /// The run's iceoryx2 prefix.
    #[arg(long, required_unless_present = "connect", conflicts_with = "connect")]
    prefix: Option<String>,
    /// This worker's index (set by the coordinator that starts it).
    #[arg(
        long,
        required_unless_present = "connect",
        allow_negative_numbers = true
    )]
    worker: Option<usize>,
    /// Number of workers of the run.
    #[arg(long, required_unless_present = "connect", conflicts_with = "connect")]
    workers: Option<usize>,
    /// The run id (hex).
    #[arg(long, required_unless_present = "connect", conflicts_with = "connect")]
    run_id: Option<String>,
    /// The resolved config of the run.
    #[arg(long, required_unless_present = "connect", conflicts_with = "connect")]
    config: Option<PathBuf>,
    /// The hash the config must have.
    #[arg(long, required_unless_present = "connect", conflicts_with = "connect")]
    config_hash: Option<String>,
    /// Which run this is, for `ps` (informational).
    #[arg(long, default_value = "")]
    label: String,
    /// The coordinator's process id: the worker dies with that process.
    #[arg(long, allow_negative_numbers = true)]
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

/// Ends a command line that clap refused, as `ridega` does: help and the version as clap prints
/// them, every other error as one line naming the flag and the value, then the `--help` hint,
/// exit code 2.
fn usage(e: &clap::Error) -> ExitCode {
    use clap::error::ErrorKind;
    if matches!(
        e.kind(),
        ErrorKind::DisplayHelp
            | ErrorKind::DisplayVersion
            | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
    ) {
        let _ = e.print();
        return ExitCode::from(u8::try_from(e.exit_code()).unwrap_or(2));
    }
    eprintln!(
        "ridega-worker: error: {}\nFor more information, try '--help'.",
        ridega::usage::one_line(&e.render().to_string())
    );
    ExitCode::from(2)
}

/// The worker's main (public: the test-only `ridega-worker-faulty` runs it too, see `faulty/`).
pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return usage(&e),
    };
    init_logging(cli.verbose);
    // A --parent-pid that is not this process's parent: a hand-run worker given a wrong pid, or
    // a coordinator gone before the worker started; either way there is no one to serve.
    if let Some(p) = cli.parent_pid {
        let parent = std::os::unix::process::parent_id();
        if p != parent {
            eprintln!(
                "ridega-worker: error: --parent-pid {p}: not this process's parent (pid {parent})"
            );
            return ExitCode::from(2);
        }
    }
    // Dies with the coordinator in every case (a subreaper adopting it included).
    ridega::fabric::lifetime::die_with_parent(cli.parent_pid);
    let who = cli
        .worker
        .map_or_else(|| "(joining)".to_string(), |w| w.to_string());
    if let Err(e) = ridega::physics::simd::Isa::from_env()
        .map(drop)
        .map_err(ridega::Error::from)
        .and_then(|()| {
            ridega::threads::from_env(ridega::threads::RAYON_ENV)
                .map(drop)
                .map_err(ridega::Error::from)
        })
    {
        eprintln!("ridega-worker {who}: error: {e}");
        return ExitCode::from(2);
    }
    info!(
        worker = cli.worker,
        workers = cli.workers,
        pid = std::process::id(),
        parent_pid = cli.parent_pid,
        prefix = ?cli.prefix,
        connect = ?cli.connect,
        build = %ridega::build::identity(),
        "worker started"
    );
    let result = match cli.connect.clone() {
        Some(endpoint) => remote(&cli, endpoint),
        None => local(cli),
    };
    match result {
        Ok(()) => {
            info!(code = 0, "worker exits");
            ExitCode::SUCCESS
        }
        Err(e) => {
            let e_all = report(&e);
            eprintln!("ridega-worker {who}: error: {e_all}");
            warn!(code = e.exit_code(), error = %e_all, "worker exits");
            ExitCode::from(e.exit_code())
        }
    }
}

/// A worker the coordinator started over iceoryx2 (clap made every argument present).
fn local(cli: Cli) -> Result<(), ServeError> {
    let missing = || ServeError::load("missing iceoryx2 arguments");
    let a = Assignment {
        prefix: cli.prefix.ok_or_else(missing)?,
        worker: cli.worker.ok_or_else(missing)?,
        workers: cli.workers.ok_or_else(missing)?,
        run_id: cli.run_id.ok_or_else(missing)?,
        config: cli.config.ok_or_else(missing)?,
        config_hash: cli.config_hash.ok_or_else(missing)?,
        parent_pid: cli.parent_pid,
    };
    serve_local(&a)
}

/// A worker that joins over Zenoh.
#[cfg(feature = "zenoh")]
fn remote(cli: &Cli, connect: String) -> Result<(), ServeError> {
    use ridega::fabric::auth::Secret;
    use ridega::fabric::zenoh::{serve_remote, Remote};
    let secret = match &cli.secret_file {
        Some(f) => Secret::read_file(f).map_err(|e| ServeError::load_from("--secret-file", e))?,
        None => Secret::from_env()
            .ok_or_else(|| {
                ServeError::load(format!(
                    "no secret: give --secret-file FILE or set {}",
                    ridega::fabric::auth::SECRET_ENV
                ))
            })?
            .map_err(|e| ServeError::load(e.to_string()))?,
    };
    if !(cli.join_timeout.is_finite() && cli.join_timeout > 0.0) {
        return Err(ServeError::load(format!(
            "--join-timeout {}: seconds, above 0",
            cli.join_timeout
        )));
    }
    ridega::fabric::zenoh::check_endpoint("--connect", &connect)
        .map_err(|e| ServeError::load(e.to_string()))?;
    serve_remote(&Remote {
        connect,
        secret,
        zenoh_config: cli.zenoh_config.clone(),
        slot: cli.worker,
        join_timeout: std::time::Duration::from_secs_f64(cli.join_timeout),
    })
}

/// Without the `zenoh` feature there is no network transport.
#[cfg(not(feature = "zenoh"))]
fn remote(_: &Cli, connect: String) -> Result<(), ServeError> {
    Err(ServeError::load(format!(
        "--connect {connect}: this ridega-worker was built without Zenoh; build it with \
         `cargo build --release -p ridega-worker --features zenoh`"
    )))
}
