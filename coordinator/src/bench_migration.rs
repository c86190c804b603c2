//! `ridega bench migration`: what the island fabric costs. Two figures, measured in one run:
//! the round-trip latency of an island batch (the whole island state, migrants included) between
//! the coordinator and a real worker process, and, for the islands config on its workers, the
//! share of the workers' wall time not spent in epochs (IPC, migration, start-up, waiting).

use crate::bench::BenchArgs;
use crate::cmd::{BadInput, TableOrJson};
use crate::output::emit;
use anyhow::{Context, Result};
use ridega::config::{Config, ValidConfig};
use ridega::fabric::pool::{clean_run, worker_exe, Launch, Pool};
use ridega::objective::Objective;
use ridega::optimize::optimize_islands;
use ridega::search::islands::{Executor, Population};
use std::time::Instant;

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let k = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[k.min(sorted.len() - 1)]
}

fn bench_id(tag: u64) -> u64 {
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0);
    t ^ (u64::from(std::process::id()) << 32) ^ tag
}

/// Runs `bench migration`.
pub fn run(a: &BenchArgs) -> Result<()> {
    if a.round_trips < 10 {
        return Err(anyhow::Error::new(BadInput(format!(
            "--round-trips {}: at least 10",
            a.round_trips
        ))));
    }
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
        return Err(anyhow::Error::new(BadInput(format!(
            "{}: islands.workers = 0 has no IPC to measure",
            a.islands_config.display()
        ))));
    }
    let dir = std::env::temp_dir().join(format!("ridega-bench-migration-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let cfg_path = dir.join("config.toml");
    crate::output::write_config(&dir, &base)?;
    let enc = base.encoding()?;
    let exe = worker_exe()?;
    let hash = base.hash().to_string();
    let launch = |id: u64| Launch {
        exe: exe.clone(),
        prefix: ridega::fabric::run_prefix(id),
        run_id: id,
        config: cfg_path.clone(),
        config_hash: hash.clone(),
        label: "bench".into(),
    };

    // 1. Round trips of one island (population and migrants) to one worker and back.
    let id = bench_id(1);
    let mut lat = Vec::with_capacity(a.round_trips);
    {
        let mut pool = Pool::start(launch(id), 1, isl.count, enc.mask(), 0)
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let mut island: Population =
            Population::new(&enc, &base.island_operators(0), base.seed, 0);
        // The first request evaluates the initial population; the rest carry an evaluated island.
        island = pool
            .run_epoch(0, vec![island], 0)
            .map_err(|e| anyhow::anyhow!("{e}"))?
            .remove(0)
            .0;
        for k in 0..a.round_trips {
            let t0 = Instant::now();
            let back = pool
                .run_epoch(k as u32 + 1, vec![island], 0)
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            lat.push(t0.elapsed().as_secs_f64() * 1e6);
            island = back.into_iter().next().context("no island came back")?.0;
        }
        pool.shutdown();
    }
    clean_run(&ridega::fabric::run_prefix(id));
    let mut sorted = lat.clone();
    sorted.sort_by(f64::total_cmp);
    let mean = lat.iter().sum::<f64>() / lat.len() as f64;

    // 2. The islands config on its workers: wall time against the time the workers spent in epochs.
    let id = bench_id(2);
    let objective = Objective::new(&base)?;
    let mut state = base.initial_state()?;
    let t0 = Instant::now();
    let mut pool = Pool::start(launch(id), isl.workers, isl.count, enc.mask(), 0)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let started = t0.elapsed().as_secs_f64();
    let finished = optimize_islands(&base, &objective, &mut state, &mut pool, |_| {})?
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    pool.shutdown();
    let wall = t0.elapsed().as_secs_f64();
    let busy = pool.eval_nanos as f64 * 1e-9;
    drop(pool);
    clean_run(&ridega::fabric::run_prefix(id));
    let _ = std::fs::remove_dir_all(&dir);
    let capacity = wall * isl.workers as f64;
    let outside = 1.0 - busy / capacity;

    let conditions = format!(
        "{}: {} islands of {} on {} workers, {} generations, interval {}, {} migrants, {} threads",
        a.islands_config.display(),
        isl.count,
        base.ga.population,
        isl.workers,
        finished.report.generations,
        isl.interval,
        isl.migrants,
        rayon::current_num_threads()
    );
    let doc = serde_json::json!({
        "version": ridega::VERSION,
        "round_trip_us": {"p50": percentile(&sorted, 0.5), "p99": percentile(&sorted, 0.99), "mean": mean, "min": sorted[0], "max": sorted[sorted.len() - 1], "n": lat.len(),
                           "conditions": format!("one island of {} (its whole state and migrants) to 1 worker process and back, 0 generations, event-driven (WaitSet)", base.ga.population)},
        "run": {"wall_seconds": wall, "worker_start_seconds": started, "worker_epoch_seconds": busy, "outside_evaluation_share": outside,
                "evaluations": finished.report.evaluations, "conditions": conditions},
    });
    match a.format {
        TableOrJson::Json => emit(&format!("{}\n", serde_json::to_string_pretty(&doc)?))?,
        TableOrJson::Table => emit(&format!(
            "round trip of an island batch (population {}), {} trips: p50 {:.1} us, p99 {:.1} us, mean {:.1} us, min {:.1} us, max {:.1} us\n{conditions}\n  wall {:.2} s (worker start {:.3} s), worker time in epochs {:.2} s of {:.2} s capacity: {:.1}% of the workers' wall time outside evaluation\n",
            base.ga.population,
            lat.len(),
            percentile(&sorted, 0.5),
            percentile(&sorted, 0.99),
            mean,
            sorted[0],
            sorted[sorted.len() - 1],
            wall,
            started,
            busy,
            capacity,
            100.0 * outside
        ))?,
    }
    Ok(())
}

/// One island run on a pool for the scale and stress benchmarks.
struct PoolRun {
    wall: f64,
    evaluations: u64,
    requests_sent: u64,
    results_received: u64,
    epochs: u32,
    islands: usize,
    worker_peak_kib: Vec<Option<u64>>,
    shm_left: usize,
}

fn pool_run(base: &ValidConfig, sets: &[String], tag: u64) -> Result<PoolRun> {
    let mut all = vec![
        format!("ga.max_generations={}", base.ga.max_generations),
        "ga.window=0".to_string(),
    ];
    all.extend_from_slice(sets);
    let dir = std::env::temp_dir().join(format!("ridega-bench-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let text = base.to_toml()?;
    let cfg = Config::parse_with_sets(&text, "bench config", &all)?.validate()?;
    let enc = cfg.encoding()?;
    let isl = cfg.islands.clone().context("no [islands]")?;
    let cfg_path = dir.join("config.toml");
    crate::output::write_config(&dir, &cfg)?;
    let id = bench_id(tag);
    let prefix = ridega::fabric::run_prefix(id);
    let objective = Objective::new(&cfg)?;
    let mut state = cfg.initial_state()?;
    let t0 = Instant::now();
    let launch = Launch {
        exe: worker_exe()?,
        prefix: prefix.clone(),
        run_id: id,
        config: cfg_path,
        config_hash: cfg.hash().to_string(),
        label: "bench".into(),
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
    let _ = std::fs::remove_dir_all(&dir);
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

/// `bench scale`: islands 1, 2, 4, 8, 16, 32 on 1 and 2 workers at one evaluation budget.
pub fn scale(a: &BenchArgs) -> Result<()> {
    let base = ValidConfig::load(&a.islands_config, &[])?;
    let total_pop = base.ga.population.max(32);
    let mut rows = Vec::new();
    for islands in [1usize, 2, 4, 8, 16, 32] {
        let pop = (total_pop / islands).max(4);
        let mut per_w = Vec::new();
        for workers in [1usize, 2] {
            if workers > islands {
                continue;
            }
            let sets = vec![
                format!("islands.count={islands}"),
                format!("islands.workers={workers}"),
                format!("ga.population={pop}"),
                format!("ga.max_evaluations={}", a.budget),
                "ga.max_generations=100000".to_string(),
                format!("islands.migrants={}", (pop / 10).clamp(1, 2)),
            ];
            let r = pool_run(&base, &sets, (islands * 10 + workers) as u64)?;
            per_w.push((workers, r.evaluations as f64 / r.wall, r));
        }
        let one = per_w.iter().find(|(w, _, _)| *w == 1).map(|(_, e, _)| *e);
        for (workers, eps, r) in per_w {
            let eff = one.map(|o| eps / (o * workers as f64));
            rows.push(serde_json::json!({"islands": islands, "population_per_island": pop, "workers": workers,
                "evaluations": r.evaluations, "wall_seconds": r.wall, "evaluations_per_second": eps, "parallel_efficiency": eff}));
        }
    }
    let conditions = format!(
        "{}: budget {} evaluations per configuration, {} individuals in all, {} threads per process",
        a.islands_config.display(),
        a.budget,
        total_pop,
        rayon::current_num_threads()
    );
    match a.format {
        TableOrJson::Json => emit(&format!(
            "{}\n",
            serde_json::to_string_pretty(
                &serde_json::json!({"conditions": conditions, "rows": rows})
            )?
        ))?,
        TableOrJson::Table => {
            let mut s = format!(
                "{conditions}\nislands  pop  workers  evaluations  wall s  evals/s  efficiency\n"
            );
            for r in &rows {
                let int = |k: &str| r[k].as_u64().unwrap_or(0);
                s.push_str(&format!(
                    "{:>7}  {:>3}  {:>7}  {:>11}  {:>6.2}  {:>7.0}  {}\n",
                    int("islands"),
                    int("population_per_island"),
                    int("workers"),
                    int("evaluations"),
                    r["wall_seconds"].as_f64().unwrap_or(f64::NAN),
                    r["evaluations_per_second"].as_f64().unwrap_or(f64::NAN),
                    r["parallel_efficiency"]
                        .as_f64()
                        .map(|e| format!("{e:.2}"))
                        .unwrap_or_else(|| "-".into())
                ));
            }
            emit(&s)?;
        }
    }
    Ok(())
}

/// `bench stress`: many islands, many epochs; every request must be answered exactly once and
/// the run must leave nothing in /dev/shm.
pub fn stress(a: &BenchArgs) -> Result<()> {
    if a.islands < 2 || a.islands > 4096 {
        return Err(anyhow::Error::new(BadInput(format!(
            "--islands {}: between 2 and 4096",
            a.islands
        ))));
    }
    let base = ValidConfig::load(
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
    let coordinator_kib = ridega::fabric::pool::peak_kib("/proc/self/status");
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
            "{}\n  requests sent {} / results received {} / expected {} ; shm files left {} ; peak memory (VmHWM, whole process): coordinator {} KiB, workers {:?} KiB ; {:.2} s -> {}\n",
            doc["conditions"].as_str().unwrap_or(""),
            r.requests_sent,
            r.results_received,
            expected,
            r.shm_left,
            coordinator_kib.map(|k| k.to_string()).unwrap_or_else(|| "?".into()),
            r.worker_peak_kib,
            r.wall,
            if ok { "OK" } else { "FAILED" }
        ))?,
    }
    if !ok {
        anyhow::bail!("bench stress: {} requests sent, {} results received, {expected} expected, {} shm files left", r.requests_sent, r.results_received, r.shm_left);
    }
    Ok(())
}
