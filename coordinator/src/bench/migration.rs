//! `ridega bench migration`: what the island fabric costs. Two figures, measured in one run:
//! the round-trip latency of an island batch (the whole island state, migrants included) between
//! the coordinator and a real worker process, and, for the islands config on its workers, the
//! share of the workers' wall time not spent in epochs (IPC, migration, start-up, waiting).

use super::measure::{bench_id, bounded, percentile, MAX_GENERATIONS};
use crate::args::TableOrJson;
use crate::error::bad;
use crate::output::{emit, write_config};
use anyhow::{Context, Result};
use clap::Args;
use ridega::config::{IslandsConfig, ValidConfig};
use ridega::fabric::pool::{clean_run, worker_exe, Launch, Pool};
use ridega::objective::Objective;
use ridega::optimize::optimize_islands;
use ridega::search::islands::{Executor, Population};
use std::path::PathBuf;
use std::time::Instant;

/// `ridega bench migration`.
#[derive(Debug, Clone, Args)]
pub struct MigrationArgs {
    /// The island config (its workers are started).
    #[arg(
        long,
        default_value = "configs/paper-islands.toml",
        value_name = "FILE"
    )]
    pub islands_config: PathBuf,
    /// Round trips measured.
    #[arg(long, default_value_t = 1000, value_name = "N")]
    pub round_trips: usize,
    /// Generation cap of the timed island run.
    #[arg(long, default_value_t = 60, value_name = "N")]
    pub generations: usize,
    /// Output format.
    #[arg(long, value_enum, default_value_t = TableOrJson::Table)]
    pub format: TableOrJson,
}

impl MigrationArgs {
    /// The sizes, before any work.
    pub fn check(&self) -> Result<()> {
        bounded("--round-trips", self.round_trips as u64, 1, 10_000_000)?;
        bounded("--generations", self.generations as u64, 1, MAX_GENERATIONS)?;
        if self.round_trips < 10 {
            return Err(bad(format!(
                "--round-trips {}: at least 10",
                self.round_trips
            )));
        }
        Ok(())
    }
}

/// How the workers are started, for a run id.
struct Launcher {
    exe: PathBuf,
    config: PathBuf,
    hash: String,
}

impl Launcher {
    fn launch(&self, id: u64) -> Launch {
        Launch {
            exe: self.exe.clone(),
            prefix: ridega::fabric::run_prefix(id),
            run_id: id,
            config: self.config.clone(),
            config_hash: self.hash.clone(),
            label: "bench".into(),
            transport: ridega::fabric::pool::Transport::Iceoryx2,
        }
    }
}

/// Runs `bench migration`.
pub fn migration(a: &MigrationArgs) -> Result<()> {
    a.check()?;
    let base = ValidConfig::load(
        &a.islands_config,
        &[
            format!("ga.max_generations={}", a.generations),
            "ga.window=0".into(),
        ],
    )?;
    let isl = base
        .islands
        .clone()
        .context("the islands config has no [islands]")?;
    if isl.workers == 0 {
        return Err(bad(format!(
            "{}: islands.workers = 0 has no IPC to measure",
            a.islands_config.display()
        )));
    }
    let dir = tempfile::Builder::new()
        .prefix("ridega-bench-migration-")
        .tempdir()
        .context("cannot create a temporary folder")?;
    write_config(dir.path(), &base)?;
    let launcher = Launcher {
        exe: worker_exe()?,
        config: dir.path().join("config.toml"),
        hash: base.hash().to_string(),
    };
    let lat = round_trips(a.round_trips, &base, &isl, &launcher)?;
    let mut sorted = lat.clone();
    sorted.sort_by(f64::total_cmp);
    let mean = lat.iter().sum::<f64>() / lat.len() as f64;
    let run = island_run(&base, &isl, &launcher)?;
    let capacity = run.wall * isl.workers as f64;
    let outside = 1.0 - run.busy / capacity;
    let conditions = format!(
        "{}: {} islands of {} on {} workers, {} generations, interval {}, {} migrants, {} threads",
        a.islands_config.display(),
        isl.count,
        base.ga.population,
        isl.workers,
        run.generations,
        isl.interval,
        isl.migrants,
        rayon::current_num_threads()
    );
    let doc = serde_json::json!({
        "version": ridega::VERSION,
        "round_trip_us": {"p50": percentile(&sorted, 0.5), "p99": percentile(&sorted, 0.99), "mean": mean, "min": sorted[0], "max": sorted[sorted.len() - 1], "n": lat.len(),
                           "conditions": format!("one island of {} (its whole state and migrants) to 1 worker process and back, 0 generations, event-driven (WaitSet)", base.ga.population)},
        "run": {"wall_seconds": run.wall, "worker_start_seconds": run.started, "worker_epoch_seconds": run.busy, "outside_evaluation_share": outside,
                "evaluations": run.evaluations, "conditions": conditions},
    });
    match a.format {
        TableOrJson::Json => emit(&format!("{}\n", serde_json::to_string_pretty(&doc)?)),
        TableOrJson::Table => emit(&format!(
            "round trip of an island batch (population {}), {} trips: p50 {:.1} us, p99 {:.1} us, mean {:.1} us, min {:.1} us, max {:.1} us\n{conditions}\n  wall {:.2} s (worker start {:.3} s), worker time in epochs {:.2} s of {:.2} s capacity: {:.1}% of the workers' wall time outside evaluation\n",
            base.ga.population,
            lat.len(),
            percentile(&sorted, 0.5),
            percentile(&sorted, 0.99),
            mean,
            sorted[0],
            sorted[sorted.len() - 1],
            run.wall,
            run.started,
            run.busy,
            capacity,
            100.0 * outside
        )),
    }
}

/// 1. Round trips of one island (population and migrants) to one worker and back, in us.
fn round_trips(
    n: usize,
    base: &ValidConfig,
    isl: &IslandsConfig,
    launcher: &Launcher,
) -> Result<Vec<f64>> {
    let enc = base.encoding()?;
    let id = bench_id(1);
    let mut lat = Vec::with_capacity(n);
    let mut pool = Pool::start(launcher.launch(id), 1, isl.count, enc.mask(), 0)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut island: Population = Population::new(enc, &base.island_operators(0), base.seed, 0);
    // The first request evaluates the initial population; the rest carry an evaluated island.
    island = pool
        .run_epoch(0, vec![island], 0)
        .map_err(|e| anyhow::anyhow!("{e}"))?
        .remove(0)
        .0;
    for k in 0..n {
        let t0 = Instant::now();
        let back = pool
            .run_epoch(k as u32 + 1, vec![island], 0)
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        lat.push(t0.elapsed().as_secs_f64() * 1e6);
        island = back.into_iter().next().context("no island came back")?.0;
    }
    pool.shutdown();
    drop(pool);
    clean_run(&ridega::fabric::run_prefix(id));
    Ok(lat)
}

/// What the timed island run gives.
struct Timing {
    wall: f64,
    started: f64,
    busy: f64,
    generations: usize,
    evaluations: u64,
}

/// 2. The islands config on its workers: wall time against the time the workers spent in epochs.
fn island_run(base: &ValidConfig, isl: &IslandsConfig, launcher: &Launcher) -> Result<Timing> {
    let enc = base.encoding()?;
    let id = bench_id(2);
    let objective = Objective::new(base)?;
    let mut state = base.initial_state()?;
    let t0 = Instant::now();
    let mut pool = Pool::start(launcher.launch(id), isl.workers, isl.count, enc.mask(), 0)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let started = t0.elapsed().as_secs_f64();
    let finished = optimize_islands(base, &objective, &mut state, &mut pool, |_| {})?
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    pool.shutdown();
    let wall = t0.elapsed().as_secs_f64();
    let busy = pool.eval_nanos as f64 * 1e-9;
    drop(pool);
    clean_run(&ridega::fabric::run_prefix(id));
    Ok(Timing {
        wall,
        started,
        busy,
        generations: finished.report.generations,
        evaluations: finished.report.evaluations,
    })
}
