//! `ridega bench stress`: many islands (64) for many epochs on 2 workers: every request must be
//! answered exactly once, peak memory is reported, and nothing may be left in /dev/shm; fails
//! loudly otherwise.

use super::measure::{bounded, pool_run, MAX_GENERATIONS};
use crate::args::load_config;
use crate::args::TableOrJson;
use crate::error::bad;
use crate::output::emit;
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

/// `ridega bench stress`.
#[derive(Debug, Clone, Args)]
pub struct StressArgs {
    /// The island config (its GA settings; islands, workers and sizes are set here).
    #[arg(
        long,
        default_value = "configs/paper-islands.toml",
        value_name = "FILE"
    )]
    pub islands_config: PathBuf,
    /// Islands.
    #[arg(long, default_value_t = 64, value_name = "N")]
    pub islands: usize,
    /// Generation cap (one generation per epoch).
    #[arg(long, default_value_t = 60, value_name = "N")]
    pub generations: usize,
    /// Output format.
    #[arg(long, value_enum, default_value_t = TableOrJson::Table)]
    pub format: TableOrJson,
}

impl StressArgs {
    /// The sizes, before any work.
    pub fn check(&self) -> Result<()> {
        bounded("--generations", self.generations as u64, 1, MAX_GENERATIONS)?;
        if self.islands < 2 || self.islands > 4096 {
            return Err(bad(format!(
                "--islands {}: between 2 and 4096",
                self.islands
            )));
        }
        Ok(())
    }
}

/// `bench stress`: many islands, many epochs; every request must be answered exactly once and
/// the run must leave nothing in /dev/shm.
pub fn stress(a: &StressArgs) -> Result<()> {
    a.check()?;
    let base = load_config(
        "--islands-config",
        &a.islands_config,
        &[format!("ga.max_generations={}", a.generations)],
    )?;
    let sets = vec![
        format!("islands.count={}", a.islands),
        "islands.workers=2".to_string(),
        "islands.interval=1".to_string(),
        "ga.population=10".to_string(),
        "islands.migrants=1".to_string(),
        "islands.topology=\"full\"".to_string(),
        "simulation.dt=1e-3".to_string(),
        "simulation.window=0.2".to_string(),
    ];
    let r = pool_run(&base, &sets, 99)?;
    let coordinator_kib = ridega::fabric::supervisor::peak_kib("/proc/self/status");
    let expected = u64::from(r.epochs) * r.islands as u64;
    let ok = r.requests_sent == expected && r.results_received == expected && r.shm_left == 0;
    let doc = serde_json::json!({
        "conditions": format!("{}: {} islands of 10 on 2 workers, full topology, 1 migrant, 1 generation per epoch, {} epochs", a.islands_config.display(), r.islands, r.epochs),
        "epochs": r.epochs, "requests_sent": r.requests_sent, "results_received": r.results_received, "expected": expected,
        "shm_files_left": r.shm_left, "coordinator_peak_kib": coordinator_kib, "worker_peak_kib": r.worker_peak_kib,
        "wall_seconds": r.wall, "ok": ok,
    });
    match a.format {
        TableOrJson::Json => emit(&format!("{}\n", serde_json::to_string_pretty(&doc)?))?,
        TableOrJson::Table => emit(&format!(
            "{}\n  requests sent {} / results received {} / expected {} ; shm files left {} ; peak memory (VmHWM, whole process): coordinator {} KiB, workers {} KiB ; {:.2} s -> {}\n",
            doc["conditions"].as_str().unwrap_or(""),
            r.requests_sent,
            r.results_received,
            expected,
            r.shm_left,
            coordinator_kib.map(|k| k.to_string()).unwrap_or_else(|| "?".into()),
            r.worker_peak_kib
                .iter()
                .map(|k| k.map_or_else(|| "?".to_string(), |k| k.to_string()))
                .collect::<Vec<_>>()
                .join(", "),
            r.wall,
            if ok { "OK" } else { "FAILED" }
        ))?,
    }
    if !ok {
        anyhow::bail!("bench stress: {} requests sent, {} results received, {expected} expected, {} shm files left", r.requests_sent, r.results_received, r.shm_left);
    }
    Ok(())
}
