//! `ridega run` on the island model: the epoch loop over an executor (in-process for
//! `islands.workers = 0`, the worker pool otherwise), a checkpoint after every epoch, clean
//! interruption (SIGINT/SIGTERM) and `--resume`.

use crate::cmd::BadInput;
use crate::output::{emit, write_atomic, OutDir};
use crate::run::{summary, write_results};
use anyhow::Result;
use ridega::config::ValidConfig;
use ridega::fabric::pool::{clean_run, worker_exe, Launch, Pool};
use ridega::objective::Objective;
use ridega::optimize::{optimize_islands, DesignProblem};
use ridega::search::checkpoint;
use ridega::search::ga::GenerationStats;
use ridega::search::islands::exec::{ExecError, Result as ExecResult};
use ridega::search::islands::{Executor, InProcess, Population, RunState};
use std::io::IsTerminal;
use std::path::Path;
use std::time::Instant;

/// The checkpoint file in a result folder.
pub const CHECKPOINT: &str = "checkpoint.bin";

/// A run stopped by SIGINT/SIGTERM (exit code 130); the folder holds a checkpoint (the last
/// one that could be written).
#[derive(Debug)]
pub struct Interrupted {
    /// Epochs completed.
    pub epoch: u32,
    /// The result folder.
    pub dir: String,
    /// The epoch of the checkpoint in the folder, if any.
    pub checkpoint: Option<u32>,
}

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (e, d) = (self.epoch, &self.dir);
        match self.checkpoint {
            Some(k) if k == e => write!(
                f,
                "interrupted after epoch {e}: checkpoint written; continue with `ridega run --resume {d}`"
            ),
            Some(k) => write!(
                f,
                "interrupted after epoch {e}: its checkpoint could not be written; `ridega run --resume {d}` continues from epoch {k}"
            ),
            None => write!(
                f,
                "interrupted after epoch {e}: no checkpoint could be written, nothing to resume"
            ),
        }
    }
}

impl std::error::Error for Interrupted {}

/// The in-process executor, with SIGINT/SIGTERM checked between epochs.
struct Local<'a> {
    inner: InProcess<'a, DesignProblem<'a>>,
}

impl Executor for Local<'_> {
    fn run_epoch(
        &mut self,
        epoch: u32,
        islands: Vec<Population>,
        generations: usize,
    ) -> ExecResult<Vec<(Population, Vec<GenerationStats>)>> {
        if ridega::fabric::termination_requested() {
            return Err(ExecError::Interrupted);
        }
        let r = self.inner.run_epoch(epoch, islands, generations)?;
        if ridega::fabric::termination_requested() {
            return Err(ExecError::Interrupted);
        }
        Ok(r)
    }
}

fn run_id() -> u64 {
    // Unique per process and moment; never part of any result.
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0);
    let mut h = ridega::Fnv1a::default();
    h.eat(&std::process::id().to_le_bytes());
    h.eat(&t.to_le_bytes());
    h.finish()
}

/// Starts a new island run.
pub fn start(
    config: &Path,
    dir: &Path,
    cfg: &ValidConfig,
    quiet: bool,
    out: &mut OutDir,
) -> Result<()> {
    // The workers load this file (with the profiles copied next to it) and check its hash; it
    // is also one of the results.
    crate::output::write_config(dir, cfg)?;
    let state = cfg.initial_state()?;
    drive(config, dir, cfg, state, quiet, Some(out))
}

/// Resumes an interrupted island run.
pub fn resume(dir: &Path, quiet: bool) -> Result<()> {
    let bad = |m: String| anyhow::Error::new(BadInput(m));
    let cfg_path = dir.join("config.toml");
    if !cfg_path.is_file() {
        return Err(bad(format!(
            "--resume {}: no config.toml in the folder",
            dir.display()
        )));
    }
    let cfg = ValidConfig::load(&cfg_path, &[])?;
    if cfg.islands.is_none() {
        return Err(bad(format!(
            "--resume {}: not an island run (its config has no [islands])",
            dir.display()
        )));
    }
    let ck = dir.join(CHECKPOINT);
    let bytes = std::fs::read(&ck).map_err(|e| {
        bad(format!(
            "--resume {}: cannot read {CHECKPOINT}: {e}",
            dir.display()
        ))
    })?;
    let enc = cfg.encoding()?;
    let expect = checkpoint::Expect {
        config_hash: cfg.hash().to_string(),
        populations: (0..cfg.islands.as_ref().map_or(0, |i| i.count))
            .map(|i| cfg.island_operators(i).population)
            .collect(),
        mask: enc.mask(),
    };
    let state = checkpoint::decode(&bytes, &expect)
        .map_err(|e| bad(format!("--resume {}: {}: {e}", dir.display(), ck.display())))?;
    drive(&cfg_path, dir, &cfg, state, quiet, None)
}

fn drive(
    config: &Path,
    dir: &Path,
    cfg: &ValidConfig,
    mut state: RunState,
    quiet: bool,
    mut out: Option<&mut OutDir>,
) -> Result<()> {
    let isl = cfg.islands.clone().unwrap_or_default();
    let enc = cfg.encoding()?;
    let objective = Objective::new(cfg)?;
    let problem = DesignProblem {
        objective: &objective,
        encoding: &enc,
    };
    let show = !quiet && std::io::stderr().is_terminal();
    let sigterm_at: Option<u32> =
        ridega::fault::hook("SIGTERM_AT_EPOCH").and_then(|v| v.parse().ok());
    let ck_path = dir.join(CHECKPOINT);
    // The epoch of the checkpoint in the folder (a resumed run starts with one), and whether
    // the latest write failed. A failed write is reported and tried again after the next epoch.
    let mut ck_epoch: Option<u32> = out.is_none().then_some(state.epoch);
    let mut ck_failed = false;
    let cap = cfg.ga.max_generations;
    let resume_hint = |k: Option<u32>| match k {
        Some(k) => format!(
            "until then `ridega run --resume {}` continues from epoch {k}",
            dir.display()
        ),
        None => format!(
            "until one is written, a stopped run cannot be continued with `ridega run --resume {}`",
            dir.display()
        ),
    };
    let mut write_ck = |s: &RunState, ck_epoch: &mut Option<u32>, ck_failed: &mut bool| {
        let written = checkpoint::encode(s)
            .map_err(anyhow::Error::msg)
            .and_then(|b| write_atomic(&ck_path, &b));
        match written {
            Ok(()) => {
                if *ck_failed {
                    eprintln!(
                        "ridega: checkpoint {} written after epoch {}",
                        ck_path.display(),
                        s.epoch
                    );
                }
                *ck_epoch = Some(s.epoch);
                *ck_failed = false;
                if let Some(o) = out.as_deref_mut() {
                    o.keep();
                }
            }
            Err(e) => {
                *ck_failed = true;
                let next = if s.stop.is_some() {
                    "the run has finished, its results are written next"
                } else {
                    "retrying after the next epoch"
                };
                eprintln!(
                    "{}ridega: warning: cannot write the checkpoint after epoch {}: {e:#}; {next}; {}",
                    if show { "\n" } else { "" },
                    s.epoch,
                    resume_hint(*ck_epoch)
                );
            }
        }
    };
    let mut after = |s: &RunState| {
        write_ck(s, &mut ck_epoch, &mut ck_failed);
        if show {
            if let Some(h) = s.history.last() {
                eprint!(
                    "\r{} epoch {} generation {}/{} best {:.6e} evaluations {}",
                    crate::output::bar(h.generation, cap),
                    s.epoch,
                    h.generation,
                    cap,
                    h.best_so_far_objective,
                    h.evaluations
                );
            }
        }
        if sigterm_at == Some(s.epoch) && s.stop.is_none() {
            // Fault injection for the stop-and-resume tests: a real SIGTERM to ourselves.
            let _ = std::process::Command::new("kill")
                .arg("-TERM")
                .arg(std::process::id().to_string())
                .status();
        }
    };
    let t0 = Instant::now();
    // Install the signal handling before the first epoch, so Ctrl-C stops at an epoch boundary.
    let _ = ridega::fabric::termination_requested();
    let mut prefix = None;
    // The run's claim on its id, held until its shared memory is removed.
    let mut claim = None;
    let mut eval_nanos = None;
    let mut pool_counts = None;
    let outcome = if isl.workers == 0 {
        let mut ex = Local {
            inner: InProcess {
                problem: &problem,
                encoding: &enc,
                operators: (0..isl.count).map(|i| cfg.island_operators(i)).collect(),
            },
        };
        optimize_islands(cfg, &objective, &mut state, &mut ex, &mut after)?
    } else {
        let id = match std::env::var("RIDEGA_RUN_ID") {
            // A fixed run id (hex) names the run's shared-memory prefix, e.g. for tests that check
            // that nothing of theirs is left in /dev/shm.
            Ok(v) => u64::from_str_radix(v.trim(), 16).map_err(|_| {
                anyhow::Error::new(BadInput(format!(
                    "RIDEGA_RUN_ID={v}: not a hexadecimal 64-bit id"
                )))
            })?,
            Err(_) => run_id(),
        };
        // What dead runs left behind (a SIGKILLed coordinator, a killed process group) goes
        // first; a live run's files are never touched.
        let cleaned = ridega::fabric::clean_dead_runs();
        if !quiet && !cleaned.is_empty() {
            let files: usize = cleaned.iter().map(|c| c.files.len()).sum();
            eprintln!(
                "ridega: removed {files} files left by {} dead run(s)",
                cleaned.len()
            );
        }
        claim = Some(ridega::fabric::RunClaim::acquire(id).map_err(|e| match e {
            ridega::fabric::ClaimError::InUse(_) => anyhow::Error::new(BadInput(format!(
                "RIDEGA_RUN_ID: {e}; choose another id or unset RIDEGA_RUN_ID"
            ))),
            other => anyhow::Error::new(other),
        })?);
        let p = ridega::fabric::run_prefix(id);
        prefix = Some(p.clone());
        let launch = Launch {
            exe: worker_exe()?,
            prefix: p,
            run_id: id,
            config: std::fs::canonicalize(dir.join("config.toml"))?,
            config_hash: cfg.hash().to_string(),
            label: dir.display().to_string(),
        };
        let result = match Pool::start(launch, isl.workers, isl.count, enc.mask(), isl.max_restarts)
        {
            Ok(mut pool) => {
                let r = optimize_islands(cfg, &objective, &mut state, &mut pool, &mut after);
                pool.shutdown();
                eval_nanos = Some(pool.eval_nanos);
                pool_counts = Some((pool.invalid_messages, pool.respawns, pool.stalls));
                r
            }
            Err(e) => Ok(Err(e)),
        };
        result?
    };
    if let Some(p) = &prefix {
        clean_run(p);
    }
    drop(claim);
    if show {
        eprintln!();
    }
    let wall = t0.elapsed().as_secs_f64();
    let finished = match outcome {
        Ok(f) => f,
        Err(ExecError::Interrupted) => {
            if ck_failed {
                // One more try, so that the stop keeps the last completed epoch if it can.
                write_ck(&state, &mut ck_epoch, &mut ck_failed);
            }
            return Err(anyhow::Error::new(Interrupted {
                epoch: state.epoch,
                dir: dir.display().to_string(),
                checkpoint: ck_epoch,
            }));
        }
        Err(ExecError::Failed(m)) => anyhow::bail!("island run failed: {m}"),
        Err(ExecError::Config(m)) => {
            return Err(anyhow::Error::new(BadInput(format!(
                "island run failed: {m}"
            ))))
        }
    };
    let mut extra = serde_json::json!({ "islands": isl.count, "workers": isl.workers });
    if let (Some(p), Some(o)) = (&prefix, extra.as_object_mut()) {
        o.insert("ipc_prefix".into(), p.clone().into());
    }
    if let (Some(ns), Some(o)) = (eval_nanos, extra.as_object_mut()) {
        let eval = ns as f64 * 1e-9;
        o.insert("worker_evaluation_seconds".into(), eval.into());
    }
    if let (Some((invalid, respawns, stalls)), Some(o)) = (pool_counts, extra.as_object_mut()) {
        o.insert("invalid_messages".into(), invalid.into());
        o.insert("worker_respawns".into(), respawns.into());
        o.insert("worker_stalls".into(), stalls.into());
    }
    write_results(dir, cfg, &finished, wall, extra).map_err(|e| match ck_epoch {
        Some(_) => e.context(format!(
            "the results are not written; the checkpoint stays: `ridega run --resume {}` writes them",
            dir.display()
        )),
        None => e,
    })?;
    if let Some(o) = out {
        o.keep();
    }
    let _ = std::fs::remove_file(&ck_path);
    if !quiet {
        emit(&summary(config, dir, cfg, &finished, wall)?)?;
    }
    Ok(())
}
