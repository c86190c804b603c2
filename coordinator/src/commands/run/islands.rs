//! `ridega run` on the island model: the epoch loop over an executor (in-process for
//! `islands.workers = 0`, the worker pool otherwise), a checkpoint after every epoch, clean
//! interruption (SIGINT/SIGTERM) and `--resume`.

use crate::error::{bad, interrupted};
use crate::output::run::{write_results, CHECKPOINT};
use crate::output::{emit, write_atomic, write_config, OutDir};
use crate::progress::Progress;
use crate::text::run_summary;
use anyhow::Result;
use ridega::config::{IslandsConfig, ValidConfig};
use ridega::fabric::pool::{clean_run, worker_exe, Launch, Pool, Transport};
use ridega::objective::Objective;
use ridega::optimize::{optimize_islands, DesignProblem, Finished};
use ridega::search::checkpoint;
use ridega::search::ga::{Encoding, GenerationStats};
use ridega::search::islands::exec::{ExecError, Result as ExecResult};
use ridega::search::islands::{Executor, InProcess, Population, RunState};
use std::path::{Path, PathBuf};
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
        if ridega::fabric::termination_requested() {
            return Err(ExecError::Interrupted);
        }
        let r = self.0.run_epoch(epoch, islands, generations)?;
        if ridega::fabric::termination_requested() {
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
    write_config(dir, cfg)?;
    let state = cfg.initial_state()?;
    drive(config, dir, cfg, state, quiet, Some(out))
}

/// Resumes an interrupted island run.
pub fn resume(dir: &Path, quiet: bool) -> Result<()> {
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
    for isl in &state.islands {
        isl.check_strategy(enc.fields().len()).map_err(|e| {
            bad(format!(
                "--resume {}: {}: malformed: {e}",
                dir.display(),
                ck.display()
            ))
        })?;
    }
    tracing::info!(dir = %dir.display(), epoch = state.epoch, "resuming");
    drive(&cfg_path, dir, &cfg, state, quiet, None)
}

/// The checkpoint written after every epoch. The state is encoded at once (serially, after the
/// epoch's migration), and the bytes are written (temp file, fsync, rename) on a thread of
/// their own while the next epoch runs, so the workers do not wait for the disk; a write is
/// settled before the next one starts and before the run reports anything, so the folder
/// always holds the newest completed checkpoint the messages name. A failed write is reported
/// and tried again after the next epoch; the first written checkpoint (or the results) keeps
/// the result folder.
struct Checkpoints<'a> {
    path: PathBuf,
    dir: &'a Path,
    /// The epoch of the checkpoint in the folder (a resumed run starts with one).
    epoch: Option<u32>,
    /// Whether the latest write failed.
    failed: bool,
    out: Option<&'a mut OutDir>,
    /// The write in flight: its epoch, whether the run had stopped, its thread.
    pending: Option<(u32, bool, std::thread::JoinHandle<Result<()>>)>,
}

impl Drop for Checkpoints<'_> {
    /// A run that ends on an error still lets the write in flight finish (it is atomic either
    /// way: a temp file and a rename).
    fn drop(&mut self) {
        if let Some((_, _, writer)) = self.pending.take() {
            let _ = writer.join();
        }
    }
}

impl Checkpoints<'_> {
    /// What `--resume` can do while the latest checkpoint is missing.
    fn resume_hint(&self) -> String {
        match self.epoch {
            Some(k) => format!(
                "until then `ridega run --resume {}` continues from epoch {k}",
                self.dir.display()
            ),
            None => format!(
                "until one is written, a stopped run cannot be continued with `ridega run --resume {}`",
                self.dir.display()
            ),
        }
    }

    /// Starts writing the checkpoint of `s` (after settling the previous write).
    fn write(&mut self, s: &RunState, progress: &Progress) {
        self.settle(progress);
        let stopped = s.stop.is_some();
        match checkpoint::encode(s).map_err(anyhow::Error::msg) {
            Ok(bytes) => {
                let path = self.path.clone();
                let writer = std::thread::spawn(move || write_atomic(&path, &bytes));
                self.pending = Some((s.epoch, stopped, writer));
            }
            Err(e) => self.failure(s.epoch, stopped, e, progress),
        }
    }

    /// Waits for the write in flight, if any, and takes its outcome.
    fn settle(&mut self, progress: &Progress) {
        let Some((epoch, stopped, writer)) = self.pending.take() else {
            return;
        };
        let written = writer
            .join()
            .unwrap_or_else(|_| Err(anyhow::anyhow!("the checkpoint writer panicked")));
        match written {
            Ok(()) => {
                if self.failed {
                    progress.eprintln(&format!(
                        "ridega: checkpoint {} written after epoch {epoch}",
                        self.path.display(),
                    ));
                }
                tracing::debug!(epoch, path = %self.path.display(), "checkpoint written");
                self.epoch = Some(epoch);
                self.failed = false;
                self.keep();
            }
            Err(e) => self.failure(epoch, stopped, e, progress),
        }
    }

    fn failure(&mut self, epoch: u32, stopped: bool, e: anyhow::Error, progress: &Progress) {
        self.failed = true;
        let next = if stopped {
            "the run has finished, its results are written next"
        } else {
            "retrying after the next epoch"
        };
        progress.eprintln(&format!(
            "ridega: warning: cannot write the checkpoint after epoch {epoch}: {e:#}; {next}; {}",
            self.resume_hint()
        ));
    }

    /// The run has started: keep its folder.
    fn keep(&mut self) {
        if let Some(o) = self.out.as_deref_mut() {
            o.keep();
        }
    }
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

/// The message of a run stopped by SIGINT/SIGTERM: which checkpoint the folder holds.
fn interrupted_message(epoch: u32, dir: &Path, checkpoint: Option<u32>) -> String {
    let d = dir.display();
    match checkpoint {
        Some(k) if k == epoch => format!(
            "interrupted after epoch {epoch}: checkpoint written; continue with `ridega run --resume {d}`"
        ),
        Some(k) => format!(
            "interrupted after epoch {epoch}: its checkpoint could not be written; `ridega run --resume {d}` continues from epoch {k}"
        ),
        None => format!(
            "interrupted after epoch {epoch}: no checkpoint could be written, nothing to resume"
        ),
    }
}

fn drive(
    config: &Path,
    dir: &Path,
    cfg: &ValidConfig,
    mut state: RunState,
    quiet: bool,
    out: Option<&mut OutDir>,
) -> Result<()> {
    let isl = cfg.islands.clone().unwrap_or_default();
    let enc = cfg.encoding()?;
    let objective = Objective::new(cfg)?;
    let progress = Progress::generations(cfg.ga.max_generations, quiet);
    let sigterm_at: Option<u32> =
        ridega::fault::hook("SIGTERM_AT_EPOCH").and_then(|v| v.parse().ok());
    let mut ck = Checkpoints {
        path: dir.join(CHECKPOINT),
        dir,
        epoch: out.is_none().then_some(state.epoch),
        failed: false,
        out,
        pending: None,
    };
    let mut after = |s: &RunState| {
        ck.write(s, &progress);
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
    let _ = ridega::fabric::termination_requested();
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
            quiet,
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
                ck.write(&state, &progress);
                ck.settle(&progress);
            }
            return Err(interrupted(interrupted_message(state.epoch, dir, ck.epoch)));
        }
        Err(ExecError::Failed(m)) => match ck.epoch {
            Some(k) => anyhow::bail!(
                "island run failed: {m}; the checkpoint of epoch {k} stays: `ridega run --resume {}` continues",
                dir.display()
            ),
            None => anyhow::bail!("island run failed: {m}"),
        },
        Err(ExecError::Config(m)) => return Err(bad(format!("island run failed: {m}"))),
    };
    let extra = timing_extra(&isl, pool.as_ref());
    write_results(dir, cfg, &finished, wall, extra).map_err(|e| match ck.epoch {
        Some(_) => e.context(format!(
            "the results are not written; the checkpoint stays: `ridega run --resume {}` writes them",
            dir.display()
        )),
        None => e,
    })?;
    ck.keep();
    let _ = std::fs::remove_file(&ck.path);
    if !quiet {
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
        let cleaned = ridega::fabric::clean_dead_runs();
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
        let claim = ridega::fabric::RunClaim::acquire(id).map_err(|e| match e {
            ridega::fabric::ClaimError::InUse(_) => bad(format!(
                "RIDEGA_RUN_ID: {e}; choose another id or unset RIDEGA_RUN_ID"
            )),
            other => anyhow::Error::new(other),
        })?;
        let prefix = ridega::fabric::run_prefix(id);
        let (transport, _secret_file) = self.transport(id)?;
        let transport_name = match transport {
            Transport::Iceoryx2 => "iceoryx2",
            #[cfg(feature = "zenoh")]
            Transport::Zenoh(_) => "zenoh",
        };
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
                let figures = PoolFigures {
                    prefix: prefix.clone(),
                    transport: transport_name,
                    lost: pool.lost,
                    joined: pool.joined,
                    eval_nanos: pool.eval_nanos,
                    kernel_nanos: pool.kernel_nanos,
                    worker_threads: pool.worker_threads,
                    invalid_messages: pool.invalid_messages,
                    respawns: pool.respawns,
                    stalls: pool.stalls,
                };
                r.map(|outcome| (outcome, Some(figures)))
            }
            Err(e) => Ok((Err(e), None)),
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
    fn transport(&self, run_id: u64) -> Result<(Transport, OwnSecret)> {
        match self.isl.transport {
            ridega::config::TransportKind::Iceoryx2 => Ok((Transport::Iceoryx2, OwnSecret(None))),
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

    #[cfg(feature = "zenoh")]
    fn zenoh(&self, run_id: u64) -> Result<(Transport, OwnSecret)> {
        use ridega::config::SpawnKind;
        use ridega::fabric::auth::Secret;
        use ridega::fabric::pool::{Spawn, ZenohSetup};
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
            None => {
                let s = Secret::generate().map_err(anyhow::Error::msg)?;
                if isl.spawn == SpawnKind::External {
                    let p = self.dir.join("secret");
                    s.write_file(&p)
                        .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", p.display()))?;
                    (s, OwnSecret(Some(p)))
                } else {
                    (s, OwnSecret(None))
                }
            }
        };
        let files =
            ridega::fabric::zenoh::offer_files(self.cfg.config()).map_err(anyhow::Error::msg)?;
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
            Transport::Zenoh(ZenohSetup {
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
