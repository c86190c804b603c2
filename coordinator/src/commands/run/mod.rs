//! `ridega run`: one seeded optimisation of the config's design, written to a result folder;
//! on the island model ([`islands`]) with a checkpoint after every epoch and `--resume`.

mod islands;

use crate::error::bad;
use crate::output::run::write_results;
use crate::output::{emit, OutDir};
use crate::progress::Progress;
use crate::text::run_summary;
use anyhow::{Context, Result};
use clap::{ArgGroup, Args};
use ridega::optimize::optimize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// `ridega run`.
#[derive(Debug, Args)]
#[command(group(
    ArgGroup::new("input")
        .required(true)
        .multiple(false)
        .args(["config", "resume"])
))]
pub struct RunArgs {
    /// The TOML config file (or --resume).
    #[arg(short = 'c', long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Override a config key, e.g. `--set ga.population=50` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Continue an interrupted island run from the checkpoint in its result folder (or --config).
    #[arg(long, value_name = "DIR", conflicts_with_all = ["config", "set", "seed", "out", "force"])]
    pub resume: Option<PathBuf>,
    /// Seed of the run (overrides the config's `seed`).
    #[arg(short = 's', long, value_name = "N")]
    pub seed: Option<u64>,
    /// Result folder (default: a new folder under results/).
    #[arg(short = 'o', long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Write into an existing non-empty folder.
    #[arg(long)]
    pub force: bool,
    /// No progress bar and no summary.
    #[arg(short = 'q', long)]
    pub quiet: bool,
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

/// Runs `run`.
pub fn run(a: &RunArgs) -> Result<()> {
    if let Some(dir) = &a.resume {
        return islands::resume(dir, a.quiet);
    }
    let config = a.config.clone().context("--config is required")?;
    let mut sets = a.set.clone();
    if let Some(s) = a.seed {
        sets.push(format!("seed={s}"));
    }
    let cfg = crate::args::load_config("--config", &config, &sets)?;
    cfg.encoding()?;
    let dir = a
        .out
        .clone()
        .unwrap_or_else(|| default_out(&config, cfg.seed));
    check_out(&dir, a.force)?;
    // Created and probed before any work; removed again if the run fails before its results.
    let mut out = OutDir::prepare("--out", &dir)?;
    tracing::info!(config = %config.display(), seed = cfg.seed, out = %dir.display(), "run");
    if cfg.islands.is_some() {
        return islands::start(&config, &dir, &cfg, a.quiet, &mut out);
    }
    let progress = Progress::generations(cfg.ga.max_generations, a.quiet);
    let t0 = Instant::now();
    let finished = optimize(&cfg, |h| {
        progress.set(
            h.generation,
            format!("best {:.4e}", h.best_so_far_objective),
        );
    })?;
    let wall = t0.elapsed().as_secs_f64();
    progress.finish();
    write_results(&dir, &cfg, &finished, wall, serde_json::json!({}))?;
    out.keep();
    if !a.quiet {
        emit(&run_summary(&config, &dir, &cfg, &finished, wall)?)?;
    }
    Ok(())
}
