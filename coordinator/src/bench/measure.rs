//! What the benchmarks share: the size bounds, a throughput figure, percentiles, and one island
//! run on a real worker pool (for `scale` and `stress`).

use crate::error::bad;
use crate::output::write_config;
use anyhow::{Context, Result};
use ridega::config::{Config, ValidConfig};
use ridega::fabric::pool::{clean_run, worker_exe, Launch, Pool};
use ridega::objective::Objective;
use ridega::optimize::optimize_islands;
use serde::Serialize;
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

/// One island run on a pool for the scale and stress benchmarks.
#[derive(Debug)]
pub struct PoolRun {
    pub wall: f64,
    pub evaluations: u64,
    pub requests_sent: u64,
    pub results_received: u64,
    pub epochs: u32,
    pub islands: usize,
    pub worker_peak_kib: Vec<Option<u64>>,
    pub shm_left: usize,
}

/// Runs `base` with `sets` on its workers (the config written to a temporary folder for the
/// workers to load); counts the messages, the peak memory and what is left in /dev/shm.
pub fn pool_run(base: &ValidConfig, sets: &[String], tag: u64) -> Result<PoolRun> {
    let mut all = vec![
        format!("ga.max_generations={}", base.ga.max_generations),
        "ga.window=0".to_string(),
    ];
    all.extend_from_slice(sets);
    let text = base.to_toml()?;
    let cfg = Config::parse_with_sets(&text, "bench config", &all)?.validate()?;
    let enc = cfg.encoding()?;
    let isl = cfg.islands.clone().context("no [islands]")?;
    let dir = tempfile::Builder::new()
        .prefix("ridega-bench-")
        .tempdir()
        .context("cannot create a temporary folder")?;
    write_config(dir.path(), &cfg)?;
    let id = bench_id(tag);
    let prefix = ridega::fabric::run_prefix(id);
    let objective = Objective::new(&cfg)?;
    let mut state = cfg.initial_state()?;
    let t0 = Instant::now();
    let launch = Launch {
        exe: worker_exe()?,
        prefix: prefix.clone(),
        run_id: id,
        config: dir.path().join("config.toml"),
        config_hash: cfg.hash().to_string(),
        label: "bench".into(),
        transport: ridega::fabric::pool::Transport::Iceoryx2,
    };
    let mut pool = Pool::start(launch, isl.workers, isl.count, enc.mask(), 0)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let finished = optimize_islands(&cfg, &objective, &mut state, &mut pool, |_| {})?
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let worker_peak_kib = pool.worker_peak_kib();
    pool.shutdown();
    let wall = t0.elapsed().as_secs_f64();
    let (requests_sent, results_received) = (pool.requests_sent, pool.results_received);
    drop(pool);
    // Every process of the run has exited: remove its files (iceoryx2 keeps a management file
    // per prefix by design), then count what is left.
    clean_run(&prefix);
    let shm_left = ridega::fabric::shm_files(&prefix).len();
    Ok(PoolRun {
        wall,
        evaluations: finished.report.evaluations,
        requests_sent,
        results_received,
        epochs: state.epoch,
        islands: isl.count,
        worker_peak_kib,
        shm_left,
    })
}
