//! What the benchmarks share: the size bounds, a throughput figure, percentiles, the transport
//! of the island benchmarks (`--transport`), and one island run on a real worker pool (for
//! `scale` and `stress`).

use crate::error::bad;
use crate::output::write_config;
use anyhow::{Context, Result};
use clap::ValueEnum;
use ridega::config::{Config, ValidConfig};
use ridega::fabric::link::Transport;
use ridega::fabric::pool::{clean_run, worker_exe, Launch, Pool};
use ridega::objective::Objective;
use ridega::optimize::optimize_islands;
use serde::Serialize;
use std::sync::Arc;
use std::time::Instant;

/// Every size that allocates or sets how long a benchmark runs is bounded, so a typo
/// (`--evals 1e9`) is bad input rather than an out-of-memory abort or an endless run.
pub fn bounded(flag: &str, v: u64, lo: u64, hi: u64) -> Result<()> {
    if v < lo || v > hi {
        return Err(bad(format!("{flag} {v}: between {lo} and {hi}")));
    }
    Ok(())
}

/// Most generations of the runs timed by `bench ga`, `migration` and `stress`.
pub const MAX_GENERATIONS: u64 = 100_000;

/// One throughput figure of `bench eval` (a row of its table, an entry of `figures`).
#[derive(Debug, Serialize)]
pub struct Figure {
    pub path: String,
    pub conditions: String,
    pub threads: usize,
    pub evals: usize,
    /// Best of this many interleaved rounds.
    pub rounds: usize,
    pub seconds: f64,
    pub evals_per_s: f64,
    pub us_per_eval: f64,
    /// Objective of the last design, to check that paths agree.
    pub j_last: f64,
}

/// The value at quantile `p` of sorted values (nearest rank), NaN for none.
pub fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let k = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[k.min(sorted.len() - 1)]
}

/// A run id for a benchmark's pool (unique per process, moment and tag).
pub fn bench_id(tag: u64) -> u64 {
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0);
    t ^ (u64::from(std::process::id()) << 32) ^ tag
}

/// A transport the island benchmarks measure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// iceoryx2 shared memory.
    Iceoryx2,
    /// Zenoh over TCP on the loopback interface.
    Zenoh,
}

impl Kind {
    /// Its name in the output (as `--transport` spells it).
    pub fn name(self) -> &'static str {
        match self {
            Kind::Iceoryx2 => "iceoryx2",
            Kind::Zenoh => "zenoh",
        }
    }

    /// How its messages travel, for the conditions of a figure.
    pub fn how(self) -> &'static str {
        match self {
            Kind::Iceoryx2 => "shared memory on this host, event-driven by a WaitSet",
            Kind::Zenoh => {
                "queries and replies on TCP over 127.0.0.1, each message sealed with the run's keyed hash"
            }
        }
    }
}

/// `--transport` of the island benchmarks (`migration`, `scale`, `all`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TransportArg {
    /// iceoryx2 shared memory.
    #[value(name = "iceoryx2")]
    Iceoryx2,
    /// Zenoh over TCP on 127.0.0.1 (a build with `--features zenoh`).
    #[value(name = "zenoh")]
    Zenoh,
    /// Both, side by side in one run, measured alternately.
    #[value(name = "both")]
    Both,
}

impl TransportArg {
    /// The transports measured, iceoryx2 first.
    pub fn kinds(self) -> Vec<Kind> {
        match self {
            TransportArg::Iceoryx2 => vec![Kind::Iceoryx2],
            TransportArg::Zenoh => vec![Kind::Zenoh],
            TransportArg::Both => vec![Kind::Iceoryx2, Kind::Zenoh],
        }
    }

    /// A transport this build has: Zenoh needs the `zenoh` feature (bad input otherwise).
    pub fn check(self) -> Result<()> {
        #[cfg(not(feature = "zenoh"))]
        if self != TransportArg::Iceoryx2 {
            let name = self
                .to_possible_value()
                .map(|v| v.get_name().to_string())
                .unwrap_or_default();
            return Err(bad(format!(
                "--transport {name}: this ridega was built without Zenoh; build it with \
                 `--features zenoh` (cargo build --release -p ridega-coordinator -p ridega-worker \
                 --features zenoh)"
            )));
        }
        Ok(())
    }
}

/// The pool transport of `kind` for a run of `cfg` on local workers. Zenoh gets a free port of
/// 127.0.0.1, a fresh secret and the run's files (`config.toml` and its road profiles), as
/// `ridega run` gives them, so every pool has its own.
pub fn transport(kind: Kind, cfg: &ValidConfig) -> Result<Arc<dyn Transport>> {
    match kind {
        Kind::Iceoryx2 => Ok(Arc::new(ridega::fabric::iceoryx::Iceoryx2)),
        #[cfg(feature = "zenoh")]
        Kind::Zenoh => zenoh(cfg),
        #[cfg(not(feature = "zenoh"))]
        Kind::Zenoh => {
            let _ = cfg;
            TransportArg::Zenoh.check()?;
            unreachable!("a build without Zenoh refuses --transport zenoh")
        }
    }
}

#[cfg(feature = "zenoh")]
fn zenoh(cfg: &ValidConfig) -> Result<Arc<dyn Transport>> {
    use ridega::fabric::auth::Secret;
    use ridega::fabric::link::Spawn;
    use ridega::fabric::zenoh::ZenohSetup;
    let listen =
        ridega::fabric::zenoh::free_local_endpoint().context("no free port on 127.0.0.1")?;
    let zenoh_config = cfg.islands().and_then(|i| i.zenoh_config.clone());
    let files = ridega::fabric::zenoh::offer_files(cfg.config())?;
    Ok(Arc::new(ZenohSetup {
        connect: listen.clone(),
        listen,
        zenoh_config,
        secret: Secret::generate()?,
        spawn: Spawn::Local,
        files,
        hint: None,
    }))
}

/// A pool error as an error of the benchmark, named by its transport when that is Zenoh (an
/// iceoryx2 error reads as before).
pub fn pool_error(kind: Kind, e: impl std::fmt::Display) -> anyhow::Error {
    match kind {
        Kind::Iceoryx2 => anyhow::anyhow!("{e}"),
        Kind::Zenoh => anyhow::anyhow!("zenoh: {e}"),
    }
}

/// The median of values (the mean of the middle two for an even count), NaN for none.
pub fn median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// The order in which `rounds` alternated measurements of `m` transports are taken: ABBA
/// (forward, backward, forward, ...), so that a drift of the machine (a warming CPU, another
/// job) hits every transport alike.
pub fn alternated(m: usize, rounds: usize) -> Vec<usize> {
    (0..rounds)
        .flat_map(|r| {
            let mut o: Vec<usize> = (0..m).collect();
            if r % 2 == 1 {
                o.reverse();
            }
            o
        })
        .collect()
}

/// One island run on a pool for the scale and stress benchmarks.
#[derive(Debug)]
pub struct PoolRun {
    pub wall: f64,
    /// Seconds until every worker had said hello (included in `wall`).
    pub started: f64,
    /// Seconds from then to the search's end (the epochs, migration included; no start, no
    /// shutdown).
    pub searching: f64,
    pub evaluations: u64,
    pub requests_sent: u64,
    pub results_received: u64,
    pub epochs: u32,
    pub islands: usize,
    pub worker_peak_kib: Vec<Option<u64>>,
    pub shm_left: usize,
    /// Thread seconds the workers spent inside the objective.
    pub worker_kernel_seconds: f64,
    /// Threads of each worker.
    pub worker_threads: usize,
}

/// Runs `base` with `sets` on its workers (the config written to a temporary folder for the
/// workers to load); counts the messages, the peak memory and what is left in /dev/shm.
pub fn pool_run(base: &ValidConfig, sets: &[String], tag: u64) -> Result<PoolRun> {
    pool_run_on(Kind::Iceoryx2, base, sets, tag)
}

/// [`pool_run`] over the transport `kind`.
pub fn pool_run_on(kind: Kind, base: &ValidConfig, sets: &[String], tag: u64) -> Result<PoolRun> {
    pool_run_with(kind, base, sets, tag, None)
}

/// [`pool_run_on`] with `threads` per worker (`None`: the pool's default, see
/// [`Launch::threads`]).
pub fn pool_run_with(
    kind: Kind,
    base: &ValidConfig,
    sets: &[String],
    tag: u64,
    threads: Option<usize>,
) -> Result<PoolRun> {
    let mut all = vec![
        format!("ga.max_generations={}", base.ga().max_generations),
        "ga.window=0".to_string(),
    ];
    all.extend_from_slice(sets);
    let text = base.to_toml()?;
    let cfg = Config::parse_with_sets(&text, "bench config", &all)?.validate()?;
    let enc = cfg.encoding()?;
    let isl = cfg.islands().cloned().context("no [islands]")?;
    let dir = tempfile::Builder::new()
        .prefix("ridega-bench-")
        .tempdir()
        .context("cannot create a temporary folder")?;
    write_config(dir.path(), &cfg)?;
    let id = bench_id(tag);
    let prefix = ridega::fabric::iceoryx::run_prefix(id);
    let objective = Objective::new(&cfg)?;
    let mut state = cfg.initial_state()?;
    let transport = transport(kind, &cfg)?;
    let t0 = Instant::now();
    let launch = Launch {
        threads,
        exe: worker_exe()?,
        prefix: prefix.clone(),
        run_id: id,
        config: dir.path().join("config.toml"),
        config_hash: cfg.hash().to_string(),
        label: "bench".into(),
        transport,
    };
    let mut pool = Pool::start(launch, isl.workers, isl.count, enc.mask(), 0)
        .map_err(|e| pool_error(kind, e))?;
    let started = t0.elapsed().as_secs_f64();
    let finished = optimize_islands(&cfg, &objective, &mut state, &mut pool, |_| {})?
        .map_err(|e| pool_error(kind, e))?;
    let searching = t0.elapsed().as_secs_f64() - started;
    let worker_peak_kib = pool.worker_peak_kib();
    pool.shutdown();
    let wall = t0.elapsed().as_secs_f64();
    let counted = pool.figures();
    let (requests_sent, results_received) = (counted.requests_sent, counted.results_received);
    let (worker_kernel_seconds, worker_threads) =
        (counted.kernel_nanos as f64 * 1e-9, counted.worker_threads);
    drop(pool);
    // Every process of the run has exited: remove its files (iceoryx2 keeps a management file
    // per prefix by design), then count what is left.
    clean_run(&prefix);
    let shm_left = ridega::fabric::leftovers::shm_files(&prefix).len();
    Ok(PoolRun {
        wall,
        started,
        searching,
        evaluations: finished.report.evaluations,
        requests_sent,
        results_received,
        epochs: state.epoch,
        islands: isl.count,
        worker_peak_kib,
        shm_left,
        worker_kernel_seconds,
        worker_threads,
    })
}
