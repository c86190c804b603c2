//! The worker pool: `ridega-worker` processes that run island epochs for the coordinator over
//! the iceoryx2 fabric, with crash detection and respawn.
//!
//! Island i lives on worker i mod W. An epoch sends every island's state to its worker and
//! collects the results. Between messages the pool wakes every 100 ms to reap children: a worker
//! that exited (SIGKILL included) has its stale iceoryx2 resources removed, is respawned, and
//! once its hello arrives is sent again every island of the epoch it had not answered. Because
//! a request carries the island's whole state, the replayed epoch gives the same bits. A worker
//! that exits with code 2 before its hello could not load or verify the run's config: that is
//! not a crash, a respawn would fail the same way, so the run fails at once.

use ridega::fabric::{CoordinatorFabric, FabricError};
use ridega::ga::GenerationStats;
use ridega::islands::exec::{ExecError, Result as ExecResult};
use ridega::islands::{from_msg, to_msg, Executor, IslandState};
use ridega::wire::{kind, Expect, IslandMsg};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// How long a worker may take to say hello.
const HELLO_TIMEOUT: Duration = Duration::from_secs(60);
/// How long an epoch may make no progress at all before the run fails.
const STALL_TIMEOUT: Duration = Duration::from_secs(3600);
/// Wake-up period for reaping children.
const TICK: Duration = Duration::from_millis(100);
/// The exit code of a worker that cannot load or verify the run's config (before its hello).
pub const WORKER_CONFIG_ERROR: i32 = 2;

/// Everything a worker process is started with.
#[derive(Debug, Clone)]
pub struct Launch {
    /// The worker executable.
    pub exe: PathBuf,
    /// The run's iceoryx2 prefix.
    pub prefix: String,
    /// Run id.
    pub run_id: u64,
    /// Resolved config file.
    pub config: PathBuf,
    /// Its hash (16 hex digits).
    pub config_hash: String,
    /// Shown in `ps`.
    pub label: String,
}

/// The pool.
#[derive(Debug)]
pub struct Pool {
    fabric: CoordinatorFabric,
    launch: Launch,
    children: Vec<Option<Child>>,
    ready: Vec<bool>,
    restarts: Vec<usize>,
    max_restarts: usize,
    expect: Expect,
    /// Nanoseconds the workers reported evaluating, summed.
    pub eval_nanos: u64,
    /// Respawns performed.
    pub respawns: usize,
    /// Epoch requests delivered to workers (resends after a crash included).
    pub requests_sent: u64,
    /// Epoch results accepted (one per island and epoch).
    pub results_received: u64,
    fault_kill: Option<(u32, usize)>,
}

fn failed(msg: String) -> ExecError {
    ExecError::Failed(msg)
}

fn fab(e: FabricError) -> ExecError {
    match e {
        FabricError::Terminated => ExecError::Interrupted,
        other => failed(other.to_string()),
    }
}

/// The `ridega-worker` next to the running `ridega` (or `RIDEGA_WORKER`).
pub fn worker_exe() -> std::io::Result<PathBuf> {
    if let Some(p) = std::env::var_os("RIDEGA_WORKER") {
        return Ok(PathBuf::from(p));
    }
    Ok(std::env::current_exe()?.with_file_name("ridega-worker"))
}

impl Pool {
    /// Creates the fabric, starts `workers` processes and waits for every hello.
    pub fn start(
        launch: Launch,
        workers: usize,
        islands: usize,
        mask: u64,
        max_restarts: usize,
    ) -> ExecResult<Pool> {
        if !launch.exe.is_file() {
            return Err(failed(format!(
                "worker executable {} not found (build ridega-worker, or set RIDEGA_WORKER)",
                launch.exe.display()
            )));
        }
        let fabric = CoordinatorFabric::create(&launch.prefix, workers, islands).map_err(fab)?;
        let config_hash = u64::from_str_radix(&launch.config_hash, 16)
            .map_err(|e| failed(format!("config hash: {e}")))?;
        let fault_kill = std::env::var("RIDEGA_FAULT_KILL_WORKER")
            .ok()
            .and_then(|v| {
                let (e, w) = v.split_once(':')?;
                Some((e.parse().ok()?, w.parse().ok()?))
            });
        let mut pool = Pool {
            fabric,
            expect: Expect {
                run_id: launch.run_id,
                config_hash,
                islands: islands as u32,
                workers: workers as u32,
                mask,
            },
            launch,
            children: (0..workers).map(|_| None).collect(),
            ready: vec![false; workers],
            restarts: vec![0; workers],
            max_restarts,
            eval_nanos: 0,
            respawns: 0,
            requests_sent: 0,
            results_received: 0,
            fault_kill,
        };
        for k in 0..workers {
            pool.spawn(k)?;
        }
        let t0 = Instant::now();
        while pool.ready.iter().any(|r| !r) {
            if t0.elapsed() > HELLO_TIMEOUT {
                let missing: Vec<usize> = (0..workers).filter(|&k| !pool.ready[k]).collect();
                return Err(failed(format!(
                    "workers {missing:?} did not say hello within {HELLO_TIMEOUT:?}"
                )));
            }
            match pool.fabric.receive(TICK).map_err(fab)? {
                Some(m) => {
                    pool.accept(&m)?;
                }
                None => {
                    pool.reap()?;
                }
            }
        }
        Ok(pool)
    }

    fn spawn(&mut self, k: usize) -> ExecResult<()> {
        let l = &self.launch;
        let child = Command::new(&l.exe)
            .arg("--prefix")
            .arg(&l.prefix)
            .arg("--worker")
            .arg(k.to_string())
            .arg("--workers")
            .arg(self.children.len().to_string())
            .arg("--run-id")
            .arg(format!("{:016x}", l.run_id))
            .arg("--config")
            .arg(&l.config)
            .arg("--config-hash")
            .arg(&l.config_hash)
            .arg("--label")
            .arg(&l.label)
            .arg("--parent-pid")
            .arg(std::process::id().to_string())
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|e| failed(format!("cannot start {}: {e}", l.exe.display())))?;
        self.children[k] = Some(child);
        self.ready[k] = false;
        Ok(())
    }

    /// Handles a hello or error; returns the message if it is an epoch result.
    fn accept(&mut self, m: &IslandMsg) -> ExecResult<Option<IslandMsg>> {
        m.validate(
            &self.expect,
            &[kind::HELLO, kind::EPOCH_RESULT, kind::ERROR],
        )
        .map_err(|e| failed(e.to_string()))?;
        match m.kind {
            kind::HELLO => {
                self.ready[m.worker as usize] = true;
                Ok(None)
            }
            kind::ERROR => Err(failed(format!(
                "worker {} reported: {}",
                m.worker,
                m.text()
            ))),
            _ => Ok(Some(*m)),
        }
    }

    /// Reaps dead workers and respawns them; returns the workers respawned.
    fn reap(&mut self) -> ExecResult<Vec<usize>> {
        let mut respawned = Vec::new();
        for k in 0..self.children.len() {
            let status = match self.children[k].as_mut() {
                Some(c) => c
                    .try_wait()
                    .map_err(|e| failed(format!("worker {k}: {e}")))?,
                None => None,
            };
            let Some(status) = status else { continue };
            self.children[k] = None;
            if status.code() == Some(WORKER_CONFIG_ERROR) && !self.ready[k] {
                // The worker could not load the run's config.toml or it hashed otherwise: a
                // respawn would fail the same way.
                return Err(ExecError::Config(format!(
                    "worker {k} could not load the run's config {} ({status}; its message is above)",
                    self.launch.config.display()
                )));
            }
            self.restarts[k] += 1;
            if self.restarts[k] > self.max_restarts {
                return Err(failed(format!(
                    "worker {k} died {} times (islands.max_restarts = {}); last: {status}",
                    self.restarts[k], self.max_restarts
                )));
            }
            eprintln!("ridega: worker {k} died ({status}); removing its stale resources and respawning it");
            self.fabric.cleanup_dead_nodes();
            self.spawn(k)?;
            self.respawns += 1;
            respawned.push(k);
        }
        Ok(respawned)
    }

    /// Peak resident memory (VmHWM, KiB) of each live worker process, from /proc.
    pub fn worker_peak_kib(&self) -> Vec<Option<u64>> {
        self.children
            .iter()
            .map(|c| {
                c.as_ref()
                    .and_then(|c| peak_kib(&format!("/proc/{}/status", c.id())))
            })
            .collect()
    }

    /// Tells every worker to stop, waits a little, then kills and reaps what is left.
    pub fn shutdown(&mut self) {
        for k in 0..self.children.len() {
            if self.children[k].is_some() {
                let mut m = IslandMsg::new(kind::SHUTDOWN);
                m.run_id = self.expect.run_id;
                m.config_hash = self.expect.config_hash;
                m.worker = k as u32;
                let _ = self.fabric.send(k, &m);
            }
        }
        let t0 = Instant::now();
        for c in self.children.iter_mut() {
            if let Some(child) = c.as_mut() {
                loop {
                    match child.try_wait() {
                        Ok(Some(_)) | Err(_) => break,
                        Ok(None) if t0.elapsed() > Duration::from_secs(5) => {
                            let _ = child.kill();
                            let _ = child.wait();
                            break;
                        }
                        Ok(None) => std::thread::sleep(Duration::from_millis(10)),
                    }
                }
            }
            *c = None;
        }
        self.fabric.cleanup_dead_nodes();
    }

    fn owner(&self, island: usize) -> usize {
        island % self.children.len()
    }
}

impl Drop for Pool {
    fn drop(&mut self) {
        self.shutdown();
    }
}

impl Executor for Pool {
    fn run_epoch(
        &mut self,
        epoch: u32,
        islands: Vec<IslandState>,
        generations: usize,
    ) -> ExecResult<Vec<(IslandState, Vec<GenerationStats>)>> {
        let ids = (self.expect.run_id, self.expect.config_hash);
        let n = islands.len();
        let requests: Vec<IslandMsg> = islands
            .iter()
            .map(|s| {
                to_msg(
                    s,
                    kind::EPOCH_REQUEST,
                    ids,
                    self.owner(s.index),
                    epoch,
                    generations,
                    &[],
                )
            })
            .collect();
        let index_of = |island: usize| islands.iter().position(|s| s.index == island);
        let mut results: Vec<Option<(IslandState, Vec<GenerationStats>)>> =
            (0..n).map(|_| None).collect();
        // Requests a live, ready worker has received; cleared when its worker dies.
        let mut sent = vec![false; n];
        let mut unreachable_since: Vec<Option<Instant>> = vec![None; self.children.len()];
        let mut last_progress = Instant::now();
        let mut first = true;
        let mut last_reap = Instant::now();
        while results.iter().any(Option::is_none) {
            // Hand out what is owed to every ready worker. A worker that was just respawned may
            // not be reachable for a moment: retry on the next wake-up, for a bounded time.
            #[allow(clippy::needless_range_loop)]
            // k indexes three per-worker vectors and the fabric
            for k in 0..self.children.len() {
                if !self.ready[k] {
                    continue;
                }
                for i in 0..n {
                    if sent[i] || results[i].is_some() || requests[i].worker as usize != k {
                        continue;
                    }
                    match self.fabric.send(k, &requests[i]) {
                        Ok(()) => {
                            sent[i] = true;
                            self.requests_sent += 1;
                            unreachable_since[k] = None;
                        }
                        Err(FabricError::Terminated) => return Err(ExecError::Interrupted),
                        Err(e) => {
                            let since = *unreachable_since[k].get_or_insert_with(Instant::now);
                            if since.elapsed() > Duration::from_secs(30) {
                                return Err(failed(format!(
                                    "worker {k} unreachable for 30 s: {e}"
                                )));
                            }
                            break;
                        }
                    }
                }
            }
            if first {
                first = false;
                if let Some((e, w)) = self.fault_kill {
                    if e == epoch && w < self.children.len() {
                        // Fault injection for the crash-recovery tests: a real SIGKILL mid-epoch.
                        if let Some(c) = self.children[w].as_mut() {
                            let _ = c.kill();
                        }
                        self.fault_kill = None;
                    }
                }
            }
            if last_progress.elapsed() > STALL_TIMEOUT {
                return Err(failed(format!(
                    "epoch {epoch}: no result for {STALL_TIMEOUT:?}"
                )));
            }
            let message = self.fabric.receive(TICK).map_err(fab)?;
            // Reap on every quiet wake-up, and at least every tick while messages keep coming.
            if message.is_none() || last_reap.elapsed() >= TICK {
                last_reap = Instant::now();
                for k in self.reap()? {
                    for i in 0..n {
                        if requests[i].worker as usize == k {
                            sent[i] = false;
                        }
                    }
                    unreachable_since[k] = None;
                }
            }
            if let Some(m) = message {
                {
                    if let Some(m) = self.accept(&m)? {
                        if m.epoch != epoch {
                            continue; // a late answer to an earlier attempt: same content, already used
                        }
                        let Some(i) = index_of(m.island as usize) else {
                            return Err(failed(format!(
                                "worker {} answered for island {} not in this epoch",
                                m.worker, m.island
                            )));
                        };
                        if m.generations as usize != generations || m.initial != requests[i].initial
                        {
                            return Err(failed(format!(
                                "worker {} answered island {} with {} generations",
                                m.worker, m.island, m.generations
                            )));
                        }
                        if results[i].is_none() {
                            self.results_received += 1;
                            self.eval_nanos += m.eval_nanos;
                            results[i] = Some(from_msg(&m));
                            last_progress = Instant::now();
                        }
                    }
                }
            }
        }
        Ok(results.into_iter().flatten().collect())
    }
}

/// Removes what a run left in /dev/shm (after every process of the run has exited).
pub fn clean_run(prefix: &str) -> usize {
    ridega::fabric::remove_shm_files(prefix)
}

/// VmHWM (peak resident set, KiB) from a /proc status file.
pub fn peak_kib(status: &str) -> Option<u64> {
    let text = std::fs::read_to_string(status).ok()?;
    let line = text.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}
