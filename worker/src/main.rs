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

use clap::Parser;
use ridega::fabric::serve::{load, serve, Assignment};
use std::path::PathBuf;
use std::process::ExitCode;

/// Island worker process of ridega (started by `ridega run` when `islands.workers` >= 1).
#[derive(Debug, Parser)]
#[command(name = "ridega-worker", version, about)]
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
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Dies with the coordinator in every case (a subreaper adopting it included).
    ridega::fabric::lifetime::die_with_parent(cli.parent_pid);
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
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ridega-worker {}: error: {e}", a.worker);
            ExitCode::from(e.exit_code())
        }
    }
}
