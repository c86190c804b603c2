//! `ridega run` on the island model: the epoch loop over an executor (in-process for
//! `islands.workers = 0`, the worker pool otherwise), a checkpoint after every epoch, clean
//! interruption (SIGINT/SIGTERM) and `--resume`.

use super::checkpoints::{self, Checkpoints};
use super::Ending;
use crate::error::{bad, interrupted};
use crate::output::run::{write_results, CHECKPOINT};
use crate::output::{emit, write_config, OutDir};
use crate::progress::Progress;
use crate::text::run_summary;
use anyhow::Result;
use ridega::config::{IslandsConfig, ValidConfig};
use ridega::fabric::link::Transport;
use ridega::fabric::pool::{clean_run, worker_exe, Launch, Pool};
use ridega::objective::Objective;
use ridega::optimize::{optimize_islands, DesignProblem, Finished};
use ridega::search::checkpoint;
use ridega::search::encoding::Encoding;
use ridega::search::islands::exec::{ExecError, Result as ExecResult};
use ridega::search::islands::{Executor, InProcess, Population, RunState};
use ridega::search::operators::check_state;
use ridega::search::population::GenerationStats;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// An executor with SIGINT/SIGTERM checked before and after every epoch, so that a stop is
/// seen at the next epoch boundary on either executor (the pool alone notices it only when it
/// waits, which it may not need to when the workers' answers are already in).
struct Stoppable<'a, E>(&'a mut E);

impl<E: Executor> Executor for Stoppable<'_, E> {
    fn run_epoch(
        &mut self,
        epoch: u32,
        islands: Vec<Population>,
        generations: usize,
    ) -> ExecResult<Vec<(Population, Vec<GenerationStats>)>> {
        if ridega::fabric::signal::termination_requested() {
            return Err(ExecError::Interrupted);
        }
        let r = self.0.run_epoch(epoch, islands, generations)?;
        if ridega::fabric::signal::termination_requested() {
            return Err(ExecError::Interrupted);
        }
        Ok(r)
    }
}

/// Unique per process and moment; never part of any result.
fn run_id() -> u64 {
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0);
    let mut h = ridega::hash::Fnv1a::default();
    h.eat(&std::process::id().to_le_bytes());
    h.eat(&t.to_le_bytes());
    h.finish()
}

/// Starts a new island run.
pub fn start(
    config: &Path,
    dir: &Path,
    cfg: &ValidConfig,
    end: Ending,
    out: &mut OutDir,
) -> Result<()> {
    // The workers load this file (with the profiles copied next to it) and check its hash; it
    // is also one of the results.
    write_config(dir, cfg)?;
    let state = cfg.initial_state()?;
    drive(config, dir, cfg, state, end, Some(out))
}

/// Resumes an interrupted island run (`cfg` is the folder's `config.toml`, at `cfg_path`).
pub fn resume(dir: &Path, cfg_path: &Path, cfg: &ValidConfig, end: Ending) -> Result<()> {
    let ck = dir.join(CHECKPOINT);
    let bytes = checkpoints::read(dir)?;
    let enc = cfg.encoding()?;
    let expect = checkpoint::Expect {
        config_hash: cfg.hash().to_string(),
        populations: (0..cfg.islands().map_or(0, |i| i.count))
            .map(|i| cfg.island_operators(i).common.population)
            .collect(),
        mask: enc.mask(),
    };
    let state = checkpoint::decode(&bytes, &expect)
        .map_err(|e| bad(format!("--resume {}: {}: {e}", dir.display(), ck.display())))?;
    for isl in &state.islands {
        check_state(isl, enc.fields().len()).map_err(|e| {
            bad(format!(
                "--resume {}: {}: malformed: {e}",
                dir.display(),
                ck.display()
            ))
        })?;
    }
    tracing::info!(dir = %dir.display(), epoch = state.epoch, "resuming");
    drive(cfg_path, dir, cfg, state, end, None)
}

/// Starts writing the checkpoint of `s`.
fn write_checkpoint(ck: &mut Checkpoints<'_>, s: &RunState, progress: &Progress) {
    ck.write(
        checkpoint::encode(s).map_err(|e| e.to_string()),
        format!("epoch {}", s.epoch),
        s.stop.is_some(),
        progress,
    );
}

/// What the worker pool reports for timing.json.
struct PoolFigures {
    prefix: String,
    transport: &'static str,
    lost: usize,
    joined: usize,
    eval_nanos: u64,
    kernel_nanos: u64,
    worker_threads: usize,
    invalid_messages: u64,
    respawns: usize,
    stalls: usize,
}

fn drive(
    config: &Path,
    dir: &Path,
    cfg: &ValidConfig,
    mut state: RunState,
    end: Ending,
    out: Option<&mut OutDir>,
) -> Result<()> {
    let isl = cfg.islands().cloned().unwrap_or_default();
    let enc = cfg.encoding()?;
    let objective = Objective::new(cfg)?;
    let progress = Progress::generations(cfg.ga().max_generations, end.quiet);
    let sigterm_at: Option<u32> =
        ridega::fault::hook("SIGTERM_AT_EPOCH").and_then(|v| v.parse().ok());
    let resuming = out.is_none();
    let resumed = out.is_none().then(|| format!("epoch {}", state.epoch));
    let mut ck = Checkpoints::new(dir, "epoch", resumed, out);
    let mut after = |s: &RunState| {
        write_checkpoint(&mut ck, s, &progress);
        if let Some(h) = s.history.last() {
            progress.set(
                h.generation,
                format!("ep {} best {:.4e}", s.epoch, h.best_so_far_objective),
            );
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
    let _ = ridega::fabric::signal::termination_requested();
    let (outcome, pool) = if isl.workers == 0 {
        let mut ex = InProcess {
            problem: &DesignProblem {
                objective: &objective,
                encoding: enc,
            },
            encoding: enc,
            operators: (0..isl.count).map(|i| cfg.island_operators(i)).collect(),
        };
        let mut ex = Stoppable(&mut ex);
        let outcome = optimize_islands(cfg, &objective, &mut state, &mut ex, &mut after)?;
        (outcome, None)
    } else {
        let on = Workers {
            cfg,
            dir,
            isl: &isl,
            enc,
            quiet: end.quiet,
            resuming,
            progress: &progress,
        };
        on.run(&objective, &mut state, &mut after)?
    };
    // The last checkpoint's write is finished before anything is reported or removed.
    ck.settle(&progress);
    progress.finish();
    let wall = t0.elapsed().as_secs_f64();
    let finished = match outcome {
        Ok(f) => f,
        Err(ExecError::Interrupted) => {
            if ck.failed {
                // One more try, so that the stop keeps the last completed epoch if it can.
                write_checkpoint(&mut ck, &state, &progress);
                ck.settle(&progress);
            }
            let label = format!("epoch {}", state.epoch);
            return Err(interrupted(ck.interrupted_message(&label)));
        }
        Err(ExecError::Failed(m)) => match &ck.written {
            Some(k) => anyhow::bail!(
                "island run failed: {m}; the checkpoint of {k} stays: `ridega run --resume {}` continues",
                dir.display()
            ),
            None => anyhow::bail!("island run failed: {m}"),
        },
        Err(ExecError::Config(m)) => return Err(bad(format!("island run failed: {m}"))),
    };
    let extra = timing_extra(&isl, pool.as_ref());
    write_results(
        dir,
        cfg,
        &finished,
        wall,
        extra,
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

/// The island run's entries of timing.json.
fn timing_extra(isl: &IslandsConfig, pool: Option<&PoolFigures>) -> serde_json::Value {
    let mut extra = serde_json::json!({ "islands": isl.count, "workers": isl.workers });
    if let (Some(p), Some(o)) = (pool, extra.as_object_mut()) {
        o.insert("ipc_prefix".into(), p.prefix.clone().into());
        o.insert(
            "worker_evaluation_seconds".into(),
            (p.eval_nanos as f64 * 1e-9).into(),
        );
        o.insert(
            "worker_kernel_seconds".into(),
            (p.kernel_nanos as f64 * 1e-9).into(),
        );
        o.insert("worker_threads".into(), p.worker_threads.into());
        o.insert("invalid_messages".into(), p.invalid_messages.into());
        o.insert("worker_respawns".into(), p.respawns.into());
        o.insert("worker_stalls".into(), p.stalls.into());
        o.insert("transport".into(), p.transport.into());
        o.insert("workers_lost".into(), p.lost.into());
        o.insert("workers_joined".into(), p.joined.into());
    }
    extra
}

/// An island run on the worker pool: the run's id claimed, what dead runs left removed, the
/// workers started, the epochs run, the workers shut down and the run's shared memory removed.
struct Workers<'a> {
    cfg: &'a ValidConfig,
    dir: &'a Path,
    isl: &'a IslandsConfig,
    enc: &'a Encoding,
    quiet: bool,
    /// `run --resume`: a secret left in the folder by a killed coordinator is used again
    /// (Zenoh only).
    #[cfg_attr(not(feature = "zenoh"), allow(dead_code))]
    resuming: bool,
    progress: &'a Progress,
}

impl Workers<'_> {
    fn run(
        &self,
        objective: &Objective,
        state: &mut RunState,
        after: impl FnMut(&RunState),
    ) -> Result<(
        std::result::Result<Finished, ExecError>,
        Option<PoolFigures>,
    )> {
        let id = match std::env::var("RIDEGA_RUN_ID") {
            // A fixed run id (hex) names the run's shared-memory prefix, e.g. for tests that
            // check that nothing of theirs is left in /dev/shm.
            Ok(v) => u64::from_str_radix(v.trim(), 16)
                .map_err(|_| bad(format!("RIDEGA_RUN_ID={v}: not a hexadecimal 64-bit id")))?,
            Err(_) => run_id(),
        };
        // What dead runs left behind (a SIGKILLed coordinator, a killed process group) goes
        // first; a live run's files are never touched.
        let cleaned = ridega::fabric::claim::clean_dead_runs();
        // And the scratch folders of workers killed while they loaded (a live one's is locked;
        // each removal is logged at info).
        ridega::fabric::scratch::clean_dead();
        if !cleaned.is_empty() {
            let files: usize = cleaned.iter().map(|c| c.files.len()).sum();
            tracing::info!(files, runs = cleaned.len(), "removed what dead runs left");
            if !self.quiet {
                self.progress.eprintln(&format!(
                    "ridega: removed {files} files left by {} dead run(s)",
                    cleaned.len()
                ));
            }
        }
        // The run's claim on its id, held until its shared memory is removed.
        let claim = ridega::fabric::claim::RunClaim::acquire(id).map_err(|e| match e {
            ridega::fabric::claim::ClaimError::InUse(_) => bad(format!(
                "RIDEGA_RUN_ID: {e}; choose another id or unset RIDEGA_RUN_ID"
            )),
            other => anyhow::Error::new(other),
        })?;
        let prefix = ridega::fabric::iceoryx::run_prefix(id);
        let (transport, _secret_file) = self.transport(id)?;
        let transport_name = transport.name();
        let launch = Launch {
            threads: None,
            transport,
            exe: worker_exe()?,
            prefix: prefix.clone(),
            run_id: id,
            config: std::fs::canonicalize(self.dir.join("config.toml"))?,
            config_hash: self.cfg.hash().to_string(),
            label: self.dir.display().to_string(),
        };
        tracing::info!(workers = self.isl.workers, islands = self.isl.count, %prefix, "starting the worker pool");
        let isl = self.isl;
        let result = match Pool::start(
            launch,
            isl.workers,
            isl.count,
            self.enc.mask(),
            isl.max_restarts,
        ) {
            Ok(mut pool) => {
                let r =
                    optimize_islands(self.cfg, objective, state, &mut Stoppable(&mut pool), after);
                pool.shutdown();
                let counted = pool.figures();
                let figures = PoolFigures {
                    prefix: prefix.clone(),
                    transport: transport_name,
                    lost: counted.lost,
                    joined: counted.joined,
                    eval_nanos: counted.eval_nanos,
                    kernel_nanos: counted.kernel_nanos,
                    worker_threads: counted.worker_threads,
                    invalid_messages: counted.invalid_messages,
                    respawns: counted.respawns,
                    stalls: counted.stalls,
                };
                r.map(|outcome| (outcome, Some(figures)))
            }
            Err(e) => Ok((Err(e.into()), None)),
        };
        clean_run(&prefix);
        tracing::debug!(%prefix, "removed the run's shared memory");
        drop(claim);
        Ok(result?)
    }
}

/// A secret file the run wrote (`<out>/secret`), removed when the run ends however it ends.
struct OwnSecret(Option<PathBuf>);

impl Drop for OwnSecret {
    fn drop(&mut self) {
        if let Some(p) = self.0.take() {
            let _ = std::fs::remove_file(p);
        }
    }
}

impl Workers<'_> {
    /// The pool's transport: iceoryx2, or Zenoh with the run's secret (and, for external
    /// workers, `<out>/secret` written and the command to start them printed).
    fn transport(&self, run_id: u64) -> Result<(Arc<dyn Transport>, OwnSecret)> {
        match self.isl.transport {
            ridega::config::TransportKind::Iceoryx2 => {
                Ok((Arc::new(ridega::fabric::iceoryx::Iceoryx2), OwnSecret(None)))
            }
            #[cfg(feature = "zenoh")]
            ridega::config::TransportKind::Zenoh => self.zenoh(run_id),
            #[cfg(not(feature = "zenoh"))]
            ridega::config::TransportKind::Zenoh => {
                let _ = run_id;
                Err(bad(
                    "islands.transport = \"zenoh\": this ridega was built without Zenoh"
                        .to_string(),
                ))
            }
        }
    }

    /// On `run --resume`, the secret `<out>/secret` that a killed coordinator left (a run
    /// that ends removes it), so that the workers started with it, before or after the kill,
    /// join the resumed run. A file that is not a secret of mode 0600 (a symbolic link, a
    /// readable one) is not used: a new secret replaces it.
    #[cfg(feature = "zenoh")]
    fn kept_secret(&self, p: &Path) -> Option<ridega::fabric::auth::Secret> {
        if !self.resuming {
            return None;
        }
        let meta = std::fs::symlink_metadata(p).ok()?;
        let kept = if meta.is_file() {
            ridega::fabric::auth::Secret::read_file(p).map_err(|e| e.to_string())
        } else {
            Err(format!("{}: not a regular file", p.display()))
        };
        match kept {
            Ok(s) => {
                tracing::info!(path = %p.display(), "the interrupted run's secret is used again");
                Some(s)
            }
            Err(e) => {
                self.progress.eprintln(&format!(
                    "ridega: warning: the interrupted run's secret is not used ({e}); a new one replaces it"
                ));
                None
            }
        }
    }

    #[cfg(feature = "zenoh")]
    fn zenoh(&self, run_id: u64) -> Result<(Arc<dyn Transport>, OwnSecret)> {
        use ridega::config::SpawnKind;
        use ridega::fabric::auth::Secret;
        use ridega::fabric::link::Spawn;
        use ridega::fabric::zenoh::ZenohSetup;
        let isl = self.isl;
        let listen = match &isl.listen {
            Some(l) => l.clone(),
            // Local workers: a free port of the loopback interface.
            None => ridega::fabric::zenoh::free_local_endpoint()?,
        };
        let connect = listen
            .replace("/0.0.0.0:", "/127.0.0.1:")
            .replace("/[::]:", "/[::1]:");
        let (secret, own) = match &isl.secret_file {
            Some(f) => (
                Secret::read_file(f).map_err(|e| bad(format!("islands.secret_file: {e}")))?,
                OwnSecret(None),
            ),
            None if isl.spawn == SpawnKind::External => {
                let p = self.dir.join("secret");
                let s = match self.kept_secret(&p) {
                    Some(s) => s,
                    None => {
                        let s = Secret::generate()?;
                        s.write_file(&p)
                            .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", p.display()))?;
                        s
                    }
                };
                (s, OwnSecret(Some(p)))
            }
            None => (Secret::generate()?, OwnSecret(None)),
        };
        let files = ridega::fabric::zenoh::offer_files(self.cfg.config())?;
        let mut hint = None;
        let spawn = match isl.spawn {
            SpawnKind::Local => Spawn::Local,
            SpawnKind::External => {
                let secret_path = own
                    .0
                    .clone()
                    .or_else(|| isl.secret_file.clone())
                    .unwrap_or_default();
                hint = Some(format!(
                    "ridega: run {run_id:016x} waits up to {:.0} s for {} worker(s) at {listen}; on each worker host run\n  \
                     ridega-worker --connect {listen} --secret-file {}\n  \
                     (with this host's address for 0.0.0.0, and the secret file copied with mode 0600 or on a shared file system)",
                    isl.join_timeout,
                    isl.workers,
                    secret_path.display()
                ));
                Spawn::External {
                    join_timeout: std::time::Duration::from_secs_f64(isl.join_timeout),
                }
            }
        };
        tracing::info!(%listen, %connect, ?spawn, "zenoh transport");
        Ok((
            Arc::new(ZenohSetup {
                listen,
                connect,
                zenoh_config: isl.zenoh_config.clone(),
                secret,
                spawn,
                files,
                hint,
            }),
            own,
        ))
    }
}
