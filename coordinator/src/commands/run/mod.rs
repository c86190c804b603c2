//! `ridega run`: one seeded optimisation of the config's design, written to a result folder,
//! with a checkpoint while it runs, clean interruption (SIGINT/SIGTERM) and `--resume`: on one
//! population ([`single`]) or on the island model ([`islands`]).

mod checkpoints;
mod islands;
mod single;

use crate::error::bad;
use crate::output::{FolderLock, OutDir, LOCK};
use anyhow::{Context, Result};
use clap::{ArgGroup, Args};
use std::path::{Path, PathBuf};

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
    /// Continue an interrupted run from the checkpoint in its result folder (or --config).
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
    /// Write the seed's figures of the best design into the result folder (the default):
    /// fig6-seat-acceleration.svg and fig8-transmissibility.svg.
    #[arg(long, overrides_with = "no_figures")]
    pub figures: bool,
    /// Do not write the figures (with --resume too, to finish a run without them).
    #[arg(long, overrides_with = "figures")]
    pub no_figures: bool,
}

impl RunArgs {
    /// What the run prints and whether it writes its figures (yes unless `--no-figures`
    /// came last).
    fn ending(&self) -> Ending {
        Ending {
            quiet: self.quiet,
            figures: !self.no_figures,
        }
    }
}

/// What a run does besides its result files: the progress bar and summary (`quiet` hides
/// them) and the figures of its best design.
#[derive(Debug, Clone, Copy)]
struct Ending {
    quiet: bool,
    figures: bool,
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

/// The result folder `dir`, created, locked and probed before any work (removed again if the
/// run fails before its first checkpoint or its results), and checked again under the lock:
/// another run may have written it meanwhile.
fn claim(dir: &Path, force: bool) -> Result<OutDir> {
    check_out(dir, force)?;
    let out = OutDir::prepare("--out", dir)?;
    check_out(dir, force)?;
    Ok(out)
}

/// The first free `results/<stem>-seed<seed>-<k>` that this run claims: runs started together
/// without `--out` each take their own folder (a folder another run took first, between the
/// look and the lock, is passed over for the next `k`).
fn claim_default(config: &Path, seed: u64) -> Result<(PathBuf, OutDir)> {
    let mut tries = 0;
    loop {
        let dir = default_out(config, seed);
        match claim(&dir, false) {
            Ok(out) => return Ok((dir, out)),
            // Taken by another run meanwhile: the next free name.
            Err(_) if dir.exists() && tries < 1000 => tries += 1,
            Err(e) => return Err(e),
        }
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
            .any(|e| e.map_or(true, |e| e.file_name() != LOCK));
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
        let _held = FolderLock::hold("--resume", dir)?;
        return resume(dir, a.ending());
    }
    let config = a.config.clone().context("--config is required")?;
    let mut sets = a.set.clone();
    if let Some(s) = a.seed {
        sets.push(format!("seed={s}"));
    }
    let cfg = crate::args::load_config("--config", &config, &sets)?;
    cfg.encoding()?;
    let (dir, mut out) = match &a.out {
        Some(dir) => (dir.clone(), claim(dir, a.force)?),
        None => claim_default(&config, cfg.seed())?,
    };
    tracing::info!(config = %config.display(), seed = cfg.seed(), out = %dir.display(), "run");
    if cfg.islands().is_some() {
        islands::start(&config, &dir, &cfg, a.ending(), &mut out)
    } else {
        single::start(&config, &dir, &cfg, a.ending(), &mut out)
    }
}

/// Resumes the interrupted run in `dir` from its `config.toml` and `checkpoint.bin`.
fn resume(dir: &Path, end: Ending) -> Result<()> {
    let cfg_path = dir.join("config.toml");
    if cfg_path.symlink_metadata().is_err() {
        return Err(bad(format!(
            "--resume {}: no config.toml in the folder",
            dir.display()
        )));
    }
    // A config.toml that is not a regular file (a FIFO, a device) is named as such, unread.
    let cfg = crate::args::load_config("--resume", &cfg_path, &[])?;
    if cfg.islands().is_some() {
        islands::resume(dir, &cfg_path, &cfg, end)
    } else {
        single::resume(dir, &cfg_path, &cfg, end)
    }
}
