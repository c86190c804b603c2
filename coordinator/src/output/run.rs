//! The files of a run's result folder: generations.csv, epochs.csv and migrations.csv (island
//! runs), best.toml (the config with the best design, [`super::best`]), the seed's figures of the
//! best design ([`super::figures`], unless the run skips them), timing.json and result.json
//! (written last, so its presence marks a finished run), next to config.toml
//! ([`super::write_config`]) and, while an island run is under way, the checkpoint.

use super::best::{best_config, BEST_TOML};
use super::csv::CsvText;
use super::figures::write_run_figures;
use super::write_atomic;
use anyhow::{Context, Result};
use ridega::config::ValidConfig;
use ridega::objective::Objective;
use ridega::optimize::Finished;
use std::path::Path;

/// The checkpoint file in a result folder.
pub const CHECKPOINT: &str = "checkpoint.bin";

/// generations.csv: one row per generation.
fn generations_csv(f: &Finished) -> Result<Vec<u8>> {
    let mut header: Vec<String> = [
        "generation",
        "evaluations",
        "best",
        "mean",
        "worst",
        "std",
        "mean_hamming_to_best",
        "best_so_far",
    ]
    .iter()
    .map(|h| h.to_string())
    .collect();
    for field in f.encoding.fields() {
        header.push(format!("best_so_far_{}", field.name));
    }
    let mut c = CsvText::new(&header)?;
    for h in &f.history {
        let mut row = vec![
            h.generation.to_string(),
            h.evaluations.to_string(),
            h.best.to_string(),
            h.mean.to_string(),
            h.worst.to_string(),
            h.std.to_string(),
            h.hamming_to_best.to_string(),
            h.best_so_far_objective.to_string(),
        ];
        for v in f.encoding.decode(h.best_so_far) {
            row.push(v.to_string());
        }
        c.record(&row)?;
    }
    c.into_bytes()
}

/// epochs.csv: per epoch and island, the best and mean objective and the population digest.
fn epochs_csv(state: &ridega::search::islands::RunState) -> Result<Vec<u8>> {
    let mut c = CsvText::new(["epoch", "island", "generation", "best", "mean", "digest"])?;
    for r in &state.epochs {
        c.record([
            r.epoch.to_string(),
            r.island.to_string(),
            r.generation.to_string(),
            r.best.to_string(),
            r.mean.to_string(),
            r.digest.to_string(),
        ])?;
    }
    c.into_bytes()
}

/// migrations.csv: every migrant, with whether it replaced an individual.
fn migrations_csv(
    state: &ridega::search::islands::RunState,
    enc: &ridega::search::encoding::Encoding,
) -> Result<Vec<u8>> {
    let mut c = CsvText::new(["epoch", "from", "to", "chromosome", "objective", "accepted"])?;
    for r in &state.migrations {
        c.record([
            r.epoch.to_string(),
            r.from.to_string(),
            r.to.to_string(),
            enc.to_bits(r.chromosome).to_string(),
            r.objective.to_string(),
            r.accepted.to_string(),
        ])?;
    }
    c.into_bytes()
}

/// The thread seconds inside the objective (this process's `own`, plus the workers' when
/// `timing` has `worker_kernel_seconds`) and their share of the wall time of the threads that
/// ran the search: this process's threads, or the workers' (`workers` x `worker_threads`).
fn kernel_share(timing: &serde_json::Value, own: f64, wall: f64) -> (f64, f64) {
    let num = |k: &str| timing.get(k).and_then(serde_json::Value::as_f64);
    let workers = num("workers").unwrap_or(0.0);
    let (kernel, threads) = match (num("worker_kernel_seconds"), num("worker_threads")) {
        (Some(k), Some(t)) if workers > 0.0 => (own + k, workers * t),
        _ => (own, num("threads").unwrap_or(1.0)),
    };
    (kernel, kernel / (wall * threads).max(1e-12))
}

/// Writes the result files (five, plus epochs.csv and migrations.csv for island runs, plus the
/// figures of the best design when `figures` gives the run's objective); result.json last, so
/// its presence marks a finished run.
pub fn write_results(
    dir: &Path,
    cfg: &ValidConfig,
    f: &Finished,
    wall: f64,
    extra_timing: serde_json::Value,
    figures: Option<&Objective>,
) -> Result<()> {
    // No design of the search had a finite evaluation: nothing to report, and no NaN written.
    for b in std::iter::once(&f.report.best).chain(&f.report.search_best) {
        if let Some(why) = &b.failure {
            return Err(crate::error::bad(format!(
                "no design the search evaluated has a finite objective (every one is infeasible): \
                 {why}"
            )));
        }
    }
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    super::write_config(dir, cfg)?;
    write_atomic(&dir.join("generations.csv"), &generations_csv(f)?)?;
    let mut timing = serde_json::json!({
        "wall_seconds": wall,
        "evaluations": f.report.evaluations,
        "evaluations_per_second": f.report.evaluations as f64 / wall.max(1e-9),
        "generations": f.report.generations,
        "threads": rayon::current_num_threads(),
        // How the evaluations were run (the values do not depend on it, the time does).
        "batch_lanes": ridega::physics::batch::LANES,
        "isa": ridega::physics::batch::Isa::best().name(),
        // The binary that ran it (result.json is the same bytes from any build of the source).
        "build": ridega::build::identity(),
    });
    if let (Some(t), serde_json::Value::Object(extra)) = (timing.as_object_mut(), extra_timing) {
        t.extend(extra);
    }
    let (kernel, share) = kernel_share(&timing, f.kernel_seconds, wall);
    if let Some(t) = timing.as_object_mut() {
        t.insert("kernel_seconds".into(), kernel.into());
        t.insert("kernel_share".into(), share.into());
    }
    if let Some(state) = &f.islands {
        write_atomic(&dir.join("epochs.csv"), &epochs_csv(state)?)?;
        write_atomic(
            &dir.join("migrations.csv"),
            &migrations_csv(state, &f.encoding)?,
        )?;
    }
    let best = best_config(cfg, &f.report.best.design).to_toml()?;
    write_atomic(&dir.join(BEST_TOML), best.as_bytes())?;
    if let Some(obj) = figures {
        write_run_figures(dir, cfg, obj, &f.report.best.params)?;
    }
    write_atomic(
        &dir.join("timing.json"),
        format!("{}\n", serde_json::to_string_pretty(&timing)?).as_bytes(),
    )?;
    let result = format!("{}\n", serde_json::to_string_pretty(&f.report)?);
    write_atomic(&dir.join("result.json"), result.as_bytes())?;
    Ok(())
}
