//! `ridega-worker`: hosts islands of the genetic algorithm for a coordinator. Started by
//! `ridega run` (one process per `islands.workers`), never by hand: it opens the run's iceoryx2
//! services, says hello with the hash of the config it loaded, then serves epoch requests until
//! it is told to shut down, the coordinator disappears, or it receives SIGINT/SIGTERM.
//!
//! A worker keeps no state between requests: each request carries an island's whole state, the
//! reply carries it back after the epoch. So any worker can serve any epoch, a respawned worker
//! needs nothing but the request again, and the results cannot depend on placement.
//!
//! Only the coordinator that started it gives orders: a request or shutdown whose sender (by
//! the transport's process id, see `ridega::fabric::Received`) is not its parent is ignored
//! with a line on stderr.
//!
//! Exit codes: 0 after a shutdown, 2 when the config cannot be loaded, does not hash as the
//! coordinator expects or the arguments are bad (all before the hello; the coordinator does not
//! respawn such a worker), 1 for any later failure.

use anyhow::{bail, Context, Result};
use clap::Parser;
use ridega::config::Config;
use ridega::fabric::convert::{from_msg, to_msg};
use ridega::fabric::wire::{kind, Expect, IslandMsg};
use ridega::fabric::{FabricError, WorkerFabric};
use ridega::objective::Objective;
use ridega::optimize::DesignProblem;
use ridega::search::ga::Encoding;
use ridega::search::islands::run_epoch;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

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

fn hash64(h: &str) -> Result<u64> {
    u64::from_str_radix(h, 16).with_context(|| format!("--config-hash {h}: not a hex hash"))
}

/// What a worker needs before it says hello: the run's config, verified against its hash.
struct Loaded {
    cfg: Config,
    enc: Encoding,
    objective: Objective,
    ids: (u64, u64),
    expect: Expect,
}

/// Loads and verifies the config; every failure here is exit code 2 (not worth a respawn).
fn load(cli: &Cli) -> Result<Loaded> {
    let cfg = Config::load(&cli.config, &[])?;
    let hash = cfg.hash()?;
    if hash != cli.config_hash {
        bail!(
            "config {} hashes to {hash}, the coordinator expects {}",
            cli.config.display(),
            cli.config_hash
        );
    }
    let enc = cfg.encoding()?;
    let islands = cfg.islands.as_ref().map(|i| i.count).unwrap_or(1);
    let objective = Objective::new(&cfg)?;
    let run_id =
        u64::from_str_radix(&cli.run_id, 16).with_context(|| format!("--run-id {}", cli.run_id))?;
    let ids = (run_id, hash64(&cli.config_hash)?);
    let expect = Expect {
        run_id,
        config_hash: ids.1,
        islands: islands as u32,
        workers: cli.workers as u32,
        mask: enc.mask(),
    };
    Ok(Loaded {
        cfg,
        enc,
        objective,
        ids,
        expect,
    })
}

fn serve(cli: &Cli, l: &Loaded) -> Result<()> {
    let (cfg, enc, ids, expect) = (&l.cfg, &l.enc, l.ids, &l.expect);
    let problem = DesignProblem {
        objective: &l.objective,
        encoding: enc,
    };
    let fabric = WorkerFabric::open(&cli.prefix, cli.worker)?;
    if std::env::var("RIDEGA_FAULT_WORKER_NO_HELLO").ok() == Some(cli.worker.to_string()) {
        // Fault injection for the stall tests: alive, but never says hello.
        while !ridega::fabric::lifetime::parent_gone(cli.parent_pid) {
            std::thread::sleep(Duration::from_millis(200));
        }
        return Ok(());
    }
    let mut hello = IslandMsg::new(kind::HELLO);
    hello.run_id = ids.0;
    hello.config_hash = ids.1;
    hello.worker = cli.worker as u32;
    fabric.send(&hello)?;
    let fault_exit: Option<u8> = std::env::var("RIDEGA_FAULT_WORKER_EXIT")
        .ok()
        .and_then(|v| v.parse().ok());
    // Only the coordinator that started us may give orders: a message counts only when the
    // transport says it comes from our parent process (see `Received::sender_pid`).
    let coordinator = cli
        .parent_pid
        .unwrap_or_else(std::os::unix::process::parent_id);
    let mut ignored = 0u64;
    loop {
        let msg = match fabric.receive(Duration::from_millis(500)) {
            Ok(Some(r)) if r.sender_pid == Some(coordinator) => r.msg,
            Ok(Some(r)) => {
                ignored += 1;
                if ignored <= 20 {
                    let who = r
                        .sender_pid
                        .map_or("an unknown process".to_string(), |p| format!("process {p}"));
                    eprintln!(
                        "ridega-worker {}: ignored a message (kind {}) from {who}, not the coordinator (pid {coordinator})",
                        cli.worker, r.msg.kind
                    );
                }
                continue;
            }
            Ok(None) => {
                // The coordinator is our parent; if it is gone we are orphaned: stop.
                if ridega::fabric::lifetime::parent_gone(cli.parent_pid) {
                    return Ok(());
                }
                continue;
            }
            Err(FabricError::Terminated) => return Ok(()),
            Err(e) => return Err(e.into()),
        };
        if let Err(e) = msg.validate(expect, &[kind::EPOCH_REQUEST, kind::SHUTDOWN]) {
            let mut m = IslandMsg::new(kind::ERROR);
            m.run_id = ids.0;
            m.config_hash = ids.1;
            m.worker = cli.worker as u32;
            m.set_text(&e.to_string());
            fabric.send(&m)?;
            continue;
        }
        if msg.kind == kind::SHUTDOWN {
            return Ok(());
        }
        if let Some(code) = fault_exit {
            // Fault injection for the crash-recovery tests: die on the first request.
            std::process::exit(i32::from(code));
        }
        let (mut state, _) = from_msg(&msg);
        let ops = cfg.island_operators(state.index);
        let t0 = Instant::now();
        let stats = run_epoch(&problem, enc, &ops, &mut state, msg.generations as usize);
        let mut reply = to_msg(
            &state,
            kind::EPOCH_RESULT,
            ids,
            cli.worker,
            msg.epoch,
            msg.generations as usize,
            &stats,
        );
        reply.initial = msg.initial;
        reply.eval_nanos = t0.elapsed().as_nanos() as u64;
        fabric.send(&reply)?;
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Dies with the coordinator in every case (a subreaper adopting it included).
    ridega::fabric::lifetime::die_with_parent(cli.parent_pid);
    let loaded = match load(&cli) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("ridega-worker {}: error: {e:#}", cli.worker);
            return ExitCode::from(2);
        }
    };
    match serve(&cli, &loaded) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ridega-worker {}: error: {e:#}", cli.worker);
            ExitCode::from(1)
        }
    }
}
