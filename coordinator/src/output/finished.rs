//! A finished run's folder read back: its `config.toml` (profile paths relative to the folder)
//! and its `result.json`, checked to belong together, and the best design as the run evaluated
//! it (its chromosome decoded with the folder's config, so the numbers are the run's bits).
//! Anything else is bad input naming the file and what is wrong with it.

use crate::args::load_config;
use crate::error::bad;
use anyhow::Result;
use ridega::config::ValidConfig;
use ridega::optimize::RunReport;
use ridega::physics::model::Params;
use std::path::Path;

/// A finished run: its config and the model parameters of its best design.
#[derive(Debug)]
pub struct FinishedRun {
    /// The folder's config.toml.
    pub cfg: ValidConfig,
    /// The best design's parameters, decoded from its chromosome.
    pub best: Params,
}

/// Reads the run folder `dir` that option `flag` names (a run's `--out`, or a study's
/// `runs/<k>`).
pub fn read_finished(flag: &str, dir: &Path) -> Result<FinishedRun> {
    let fail = |why: String| bad(format!("{flag} {}: {why}", dir.display()));
    if !dir.is_dir() {
        return Err(fail(if dir.exists() {
            "is not a folder (name a run's result folder)".into()
        } else {
            "no such folder".into()
        }));
    }
    let result = dir.join("result.json");
    if result.symlink_metadata().is_err() {
        return Err(fail(if dir.join("study.json").is_file() {
            "is a study folder; name one of its runs, e.g. runs/1 in it".into()
        } else {
            "no result.json: not a finished run's folder (the run has not finished, or the folder is not a run's)".into()
        }));
    }
    let report = read_report(&result)?;
    let cfg = load_config(flag, &dir.join("config.toml"), &[])?;
    if cfg.hash() != report.config_hash {
        return Err(bad(format!(
            "{}: hashes to {}, but {} is of config_hash {} (not this run's config)",
            dir.join("config.toml").display(),
            cfg.hash(),
            result.display(),
            report.config_hash
        )));
    }
    let enc = cfg.encoding()?;
    let chromosome = enc.from_bits(&report.best.chromosome).ok_or_else(|| {
        bad(format!(
            "{}: best.chromosome {:?} is not a chromosome of the config's {} bits",
            result.display(),
            report.best.chromosome,
            enc.bits()
        ))
    })?;
    let best = cfg.params_with(enc, &enc.decode(chromosome));
    Ok(FinishedRun { cfg, best })
}

/// A run's result.json.
fn read_report(path: &Path) -> Result<RunReport> {
    let text = ridega::files::read_regular_text(path, ridega::files::MAX_RESULT_BYTES)
        .map_err(|e| bad(format!("{}: cannot read: {e}", path.display())))?;
    serde_json::from_str(&text)
        .map_err(|e| bad(format!("{}: not a run's result ({e})", path.display())))
}
