//! `ridega run` of a single population (no `[islands]`: the GA, DE or CMA-ES, and the polish):
//! the run step by step (a generation, or a poll of the polish), a checkpoint after the first
//! step and then at the first step that ends `checkpoint.every` (1 s by default, or N
//! generations) or more after the last one started, clean
//! interruption (SIGINT/SIGTERM: stop after the step under way, write the checkpoint, exit 130)
//! and `--resume`, which ends with the same files as a run never stopped.

use super::checkpoints::{self, Checkpoints};
use super::Ending;
use crate::error::{bad, interrupted};
use crate::output::run::write_results;
use crate::output::{emit, write_config, OutDir};
use crate::progress::Progress;
use crate::text::run_summary;
use anyhow::Result;
use ridega::config::{CheckpointEvery, ValidConfig};
use ridega::objective::Objective;
use ridega::optimize::optimize_single;
use ridega::search::checkpoint;
use ridega::search::single::{SingleState, Step};
use std::path::Path;
use std::time::{Duration, Instant};

/// When the next checkpoint is due (`checkpoint.every`): a step is never cut short, the
/// checkpoint follows the first step that ends once the time or the steps have passed. A failed
/// write is tried again at the same pace.
#[derive(Debug)]
struct Pace {
    every: CheckpointEvery,
    last: Option<(Instant, u64)>,
}

impl Pace {
    /// Whether step `steps` (counted from 1 in this process) is due a checkpoint; the first
    /// step always is.
    fn due(&mut self, steps: u64) -> bool {
        let due = match (self.last, self.every) {
            (None, _) => true,
            (Some((t, _)), CheckpointEvery::Seconds(s)) => t.elapsed().as_secs_f64() >= s,
            (Some((_, n)), CheckpointEvery::Generations(g)) => steps - n >= g,
        };
        if due {
            self.last = Some((Instant::now(), steps));
        }
        due
    }
}

/// Starts a new single-population run.
pub fn start(
    config: &Path,
    dir: &Path,
    cfg: &ValidConfig,
    end: Ending,
    out: &mut OutDir,
) -> Result<()> {
    // `--resume` loads this file (with the profiles copied next to it) and checks its hash.
    write_config(dir, cfg)?;
    let state = cfg.initial_single()?;
    drive(config, dir, cfg, state, end, Some(out))
}

/// Resumes an interrupted single-population run (`cfg` is the folder's `config.toml`, at
/// `cfg_path`).
pub fn resume(dir: &Path, cfg_path: &Path, cfg: &ValidConfig, end: Ending) -> Result<()> {
    let bytes = checkpoints::read(dir)?;
    let ck = dir.join(crate::output::run::CHECKPOINT);
    let state = checkpoint::decode_single(&bytes, &cfg.expect_single()?)
        .map_err(|e| bad(format!("--resume {}: {}: {e}", dir.display(), ck.display())))?;
    tracing::info!(dir = %dir.display(), generation = state.population.generation, "resuming");
    drive(cfg_path, dir, cfg, state, end, None)
}

/// Where a run stands, for messages: "generation 41", "generation 62 and 40 polish
/// evaluations".
fn label(s: &SingleState) -> String {
    let g = s.population.generation;
    match &s.polish {
        Some(p) => format!("generation {g} and {} polish evaluations", p.evaluations),
        None => format!("generation {g}"),
    }
}

/// Starts writing the checkpoint of `s`.
fn write_checkpoint(ck: &mut Checkpoints<'_>, s: &SingleState, progress: &Progress) {
    ck.write(
        checkpoint::encode_single(s).map_err(|e| e.to_string()),
        label(s),
        s.stop.is_some(),
        progress,
    );
}

/// The fault hook of the stop-and-resume tests: `RIDEGA_FAULT_SIGNAL_AT_STEP=N:INT` (or
/// `N:TERM`) has the run send itself that signal after its N-th step.
fn signal_hook() -> Option<(u64, &'static str)> {
    let v = ridega::fault::hook("SIGNAL_AT_STEP")?;
    let (n, sig) = v.split_once(':')?;
    let sig = match sig {
        "INT" => "-INT",
        "TERM" => "-TERM",
        _ => return None,
    };
    Some((n.parse().ok()?, sig))
}

fn drive(
    config: &Path,
    dir: &Path,
    cfg: &ValidConfig,
    mut state: SingleState,
    end: Ending,
    out: Option<&mut OutDir>,
) -> Result<()> {
    let objective = Objective::new(cfg)?;
    let progress = Progress::generations(cfg.ga().max_generations, end.quiet);
    let hook = signal_hook();
    let resumed = out.is_none().then(|| label(&state));
    let mut ck = Checkpoints::new(dir, "step", resumed, out);
    let mut pace = Pace {
        every: cfg.checkpoint_every(),
        last: None,
    };
    let mut steps = 0u64;
    // Install the signal handling before the first step, so Ctrl-C stops at a step boundary.
    let _ = ridega::fabric::signal::termination_requested();
    let t0 = Instant::now();
    let finished = optimize_single(cfg, &objective, &mut state, |s, step, complete| {
        steps += 1;
        if let Some(h) = s.history.last() {
            let what = if step == Step::Poll { "polish" } else { "best" };
            let best = s
                .polish
                .as_ref()
                .map_or(h.best_so_far_objective, |p| p.best.value);
            progress.set(h.generation, format!("{what} {best:.4e}"));
        }
        if complete {
            return true;
        }
        if let Some((_, sig)) = hook.filter(|&(n, _)| n == steps) {
            // Fault injection: a real signal to ourselves, seen before the next step.
            let _ = std::process::Command::new("kill")
                .arg(sig)
                .arg(std::process::id().to_string())
                .status();
            let until = Instant::now() + Duration::from_secs(10);
            while !ridega::fabric::signal::termination_requested() && Instant::now() < until {
                std::thread::sleep(Duration::from_millis(1));
            }
        }
        if ridega::fabric::signal::termination_requested() {
            return false;
        }
        if pace.due(steps) {
            write_checkpoint(&mut ck, s, &progress);
        }
        true
    })?;
    // The last checkpoint's write is finished before anything is reported or removed.
    ck.settle(&progress);
    progress.finish();
    let wall = t0.elapsed().as_secs_f64();
    let Some(finished) = finished else {
        // Stopped by a signal after a step: the checkpoint of that step.
        write_checkpoint(&mut ck, &state, &progress);
        ck.settle(&progress);
        return Err(interrupted(ck.interrupted_message(&label(&state))));
    };
    write_results(
        dir,
        cfg,
        &finished,
        wall,
        serde_json::json!({}),
        end.figures.then_some(&objective),
    )
    .map_err(|e| ck.results_failed(e))?;
    ck.keep();
    let _ = std::fs::remove_file(&ck.path);
    if !end.quiet {
        emit(&run_summary(config, dir, cfg, &finished, wall)?)?;
    }
    Ok(())
}
