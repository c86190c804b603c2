//! `ridega run`: one seeded optimisation of the config's design, written to a result folder.

use crate::cmd::{evaluation_table, BadInput};
use crate::csv_out::CsvText;
use crate::output::{emit, write_atomic};
use anyhow::{Context, Result};
use clap::Args;
use ridega::config::ValidConfig;
use ridega::objective::Evaluation;
use ridega::optimize::{optimize, Finished};
use std::fmt::Write as _;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// `ridega run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The TOML config file.
    #[arg(long, value_name = "FILE", required_unless_present = "resume")]
    pub config: Option<PathBuf>,
    /// Override a config key, e.g. `--set ga.population=50` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Continue an interrupted island run from the checkpoint in its result folder.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["config", "set", "seed", "out", "force"])]
    pub resume: Option<PathBuf>,
    /// Seed of the run (overrides the config's `seed`).
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
    /// Result folder (default: a new folder under results/).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Write into an existing non-empty folder.
    #[arg(long)]
    pub force: bool,
    /// No progress bar and no summary.
    #[arg(long)]
    pub quiet: bool,
}

fn bad(msg: String) -> anyhow::Error {
    anyhow::Error::new(BadInput(msg))
}

/// The first free `results/<stem>-seed<seed>-<k>`.
pub fn default_out(config: &Path, seed: u64) -> PathBuf {
    let stem = config
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "run".into());
    let mut k = 1;
    loop {
        let p = Path::new("results").join(format!("{stem}-seed{seed}-{k}"));
        if !p.exists() {
            return p;
        }
        k += 1;
    }
}

/// Refuses a folder that would mix results, before any work is done.
pub fn check_out(dir: &Path, force: bool) -> Result<()> {
    if dir.is_file() {
        return Err(bad(format!(
            "--out {}: is a file, not a folder",
            dir.display()
        )));
    }
    if dir.is_dir() && !force {
        let non_empty = std::fs::read_dir(dir)
            .with_context(|| format!("cannot read {}", dir.display()))?
            .next()
            .is_some();
        if non_empty {
            return Err(bad(format!(
                "--out {}: the folder is not empty (use --force to write into it)",
                dir.display()
            )));
        }
    }
    Ok(())
}

/// generations.csv: one row per generation.
pub fn generations_csv(f: &Finished) -> Result<Vec<u8>> {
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
pub fn epochs_csv(state: &ridega::search::islands::RunState) -> Result<Vec<u8>> {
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
pub fn migrations_csv(
    state: &ridega::search::islands::RunState,
    enc: &ridega::search::ga::Encoding,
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

/// Writes the result files (four, plus epochs.csv and migrations.csv for island runs); result.json last, so its presence marks a finished run.
pub fn write_results(
    dir: &Path,
    cfg: &ValidConfig,
    f: &Finished,
    wall: f64,
    extra_timing: serde_json::Value,
) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    crate::output::write_config(dir, cfg)?;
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
    });
    if let (Some(t), serde_json::Value::Object(extra)) = (timing.as_object_mut(), extra_timing) {
        t.extend(extra);
    }
    if let Some(state) = &f.islands {
        write_atomic(&dir.join("epochs.csv"), &epochs_csv(state)?)?;
        write_atomic(
            &dir.join("migrations.csv"),
            &migrations_csv(state, &f.encoding)?,
        )?;
    }
    write_atomic(
        &dir.join("timing.json"),
        format!("{}\n", serde_json::to_string_pretty(&timing)?).as_bytes(),
    )?;
    let result = format!("{}\n", serde_json::to_string_pretty(&f.report)?);
    write_atomic(&dir.join("result.json"), result.as_bytes())?;
    Ok(())
}

/// The summary printed at the end of a run.
pub fn summary(
    config: &Path,
    dir: &Path,
    cfg: &ValidConfig,
    finished: &Finished,
    wall: f64,
) -> Result<String> {
    let r = &finished.report;
    let b = &r.best;
    let mut s = format!(
        "ridega run: {} seed {} -> {}\nstopped: {} after {} generations, {} evaluations ({} from the cache), {:.2} s, {:.0} evaluations/s\nbest chromosome {} ({} bits)\n",
        config.display(),
        r.seed,
        dir.display(),
        serde_json::to_string(&r.stop_reason)?.trim_matches('"'),
        r.generations,
        r.evaluations,
        r.cache_hits,
        wall,
        r.evaluations as f64 / wall.max(1e-9),
        b.chromosome,
        r.bits
    );
    for (k, v) in &b.design {
        let _ = writeln!(s, "  {k:<6} {v:.4}");
    }
    if let Some(isl) = &r.islands {
        let _ = writeln!(s, "\nisland  best objective  evaluations");
        for i in isl {
            let _ = writeln!(
                s,
                "{:>6}  {:>14.9}  {:>11}",
                i.island, i.objective, i.evaluations
            );
        }
    }
    s.push('\n');
    let ev = Evaluation {
        design: b.params,
        scenarios: b.scenarios.clone(),
        objective: b.objective,
        exposure: b.exposure.clone(),
        feasible: b.feasible,
    };
    s.push_str(&evaluation_table(cfg, &ev)?);
    Ok(s)
}

/// Runs `run`.
pub fn run(a: &RunArgs) -> Result<()> {
    if let Some(dir) = &a.resume {
        return crate::island_run::resume(dir, a.quiet);
    }
    let config = a.config.clone().context("--config is required")?;
    let mut sets = a.set.clone();
    if let Some(s) = a.seed {
        sets.push(format!("seed={s}"));
    }
    let cfg = ValidConfig::load(&config, &sets)?;
    cfg.encoding()?;
    let dir = a
        .out
        .clone()
        .unwrap_or_else(|| default_out(&config, cfg.seed));
    check_out(&dir, a.force)?;
    // Created and probed before any work; removed again if the run fails before its results.
    let mut out = crate::output::OutDir::prepare("--out", &dir)?;
    if cfg.islands.is_some() {
        return crate::island_run::start(&config, &dir, &cfg, a.quiet, &mut out);
    }
    let show = !a.quiet && std::io::stderr().is_terminal();
    let cap = cfg.ga.max_generations;
    let t0 = Instant::now();
    let finished = optimize(&cfg, |h| {
        if show {
            eprint!(
                "\r{} generation {}/{} best {:.6e} mean {:.6e} evaluations {}",
                crate::output::bar(h.generation, cap),
                h.generation,
                cap,
                h.best_so_far_objective,
                h.mean,
                h.evaluations
            );
        }
    })?;
    let wall = t0.elapsed().as_secs_f64();
    if show {
        eprintln!();
    }
    write_results(&dir, &cfg, &finished, wall, serde_json::json!({}))?;
    out.keep();
    if !a.quiet {
        emit(&summary(&config, &dir, &cfg, &finished, wall)?)?;
    }
    Ok(())
}
