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
//!
//! # Which messages are believed
//!
//! Any process of the same user can open the run's services (the prefix, run id and config
//! hash are on every worker's command line) and publish into them, so nothing a message says
//! about itself identifies its sender. The transport does: every received sample carries the
//! id of the publisher it came from (`Sample::origin`, the subscriber's connection), and the
//! service's publisher list names the node, hence the process id, that created it (see
//! [`crate::fabric::Received`]). A message counts only when that process id is the pid of a
//! worker child this pool spawned and has not reaped (an unreaped child's pid cannot be reused
//! by another process), and then only as that worker: its `worker` field must say the same.
//! An epoch result counts only for a request outstanding at that worker (this epoch, an island
//! sent to it and not yet answered) and only if it continues that request: the same
//! population size, generations, first-epoch flag, RNG seed and stream, generation counter
//! advanced by the epoch. Everything else is discarded, counted ([`Pool::invalid_messages`],
//! `invalid_messages` in `timing.json`) and reported on stderr; the run goes on. A message of
//! a real worker that fails these checks counts as that worker's failure: it is killed and
//! replaced, which counts toward `islands.max_restarts`. Messages from a worker already reaped
//! (samples left in the buffer) are dropped silently: their requests are sent again.
//!
//! # Stalls
//!
//! A worker that owes results and has used no CPU time for [`STALL_CPU`] (from
//! `/proc/<pid>/stat`) is frozen (SIGSTOP) or blocked; one that owes results and has produced
//! none for `max(RESULT_FLOOR, RESULT_FACTOR x the longest request-to-result time seen)` is
//! stuck in a loop; one that has not said hello [`HELLO_TIMEOUT`] after its start is stuck
//! starting. Each is killed (SIGKILL) and replaced like a crashed worker, and its islands are
//! sent again, so the run ends byte-identical. The CPU-time rule needs no knowledge of how long
//! an epoch takes (a busy worker always computes), so it can be short; the no-result rule is
//! the backstop and scales with the measured epochs. If the coordinator itself did not run for
//! `WATCH_GAP` (2 s) (the whole process group stopped and continued), the clocks start again.

use crate::fabric::convert::{from_msg, to_msg};
use crate::fabric::wire::{kind, Expect, IslandMsg};
use crate::fabric::{CoordinatorFabric, FabricError, Received};
use crate::search::ga::GenerationStats;
use crate::search::islands::exec::{ExecError, Result as ExecResult};
use crate::search::islands::{Executor, Population};
use std::collections::HashSet;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use tracing::{debug, error, info, trace, warn};

/// How long a worker may take to say hello before it is killed and replaced.
pub const HELLO_TIMEOUT: Duration = Duration::from_secs(30);
/// How long a worker that owes results may use no CPU time before it is killed and replaced.
/// A worker running an epoch computes all the time; one that does not is stopped or blocked.
pub const STALL_CPU: Duration = Duration::from_secs(10);
/// Least time a worker that owes results may go without producing one (a worker busy in an
/// endless loop uses CPU time, so [`STALL_CPU`] does not catch it).
pub const RESULT_FLOOR: Duration = Duration::from_secs(120);
/// The no-result bound is this many times the longest request-to-result time seen, if more
/// than [`RESULT_FLOOR`].
pub const RESULT_FACTOR: u32 = 10;
/// A pause of the watch this long means the coordinator itself was not running (SIGSTOP of
/// the whole process group, a starved machine): the stall clocks restart instead of blaming
/// the workers.
const WATCH_GAP: Duration = Duration::from_secs(2);
/// Discarded messages reported on stderr one by one; the rest are only counted.
const REPORTED_DISCARDS: u64 = 20;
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
    /// When each worker was (re)spawned.
    spawned_at: Vec<Instant>,
    /// Progress of each worker that owes results.
    progress: Vec<Option<Progress>>,
    /// Pids of workers that died and were reaped.
    former: HashSet<u32>,
    /// Longest request-to-result time seen.
    longest: Duration,
    /// When [`Pool::watch`] last ran.
    last_watch: Instant,
    /// Messages discarded: not from a worker of this run, invalid, or answering no request.
    pub invalid_messages: u64,
    /// Workers killed because they stalled or never said hello.
    pub stalls: usize,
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

/// What the pool knows of a worker that owes results.
#[derive(Debug, Clone, Copy)]
struct Progress {
    /// Its CPU time (clock ticks) when last seen to change.
    cpu: Option<u64>,
    /// When the CPU time last changed (or the worker began owing).
    cpu_at: Instant,
    /// When it began owing or last produced a result.
    since: Instant,
}

/// Who sent a message, by the transport.
enum Sender {
    /// Worker k of this pool.
    Worker(usize),
    /// A worker of this pool that has died since.
    Former,
    /// Any other process (its pid, if known).
    Stranger(Option<u32>),
}

/// Why a result that passed validation does not continue its request, if it does not.
fn mismatch(m: &IslandMsg, req: &IslandMsg) -> Option<String> {
    let want_generation = req.generation + u64::from(req.generations);
    if m.population != req.population {
        Some(format!(
            "population {}, sent {}",
            m.population, req.population
        ))
    } else if m.generations != req.generations || m.initial != req.initial {
        Some(format!(
            "{} generations (initial {}), asked {} (initial {})",
            m.generations, m.initial, req.generations, req.initial
        ))
    } else if m.rng_seed != req.rng_seed || m.rng_stream != req.rng_stream {
        Some("another RNG seed or stream".to_string())
    } else if m.generation != want_generation {
        Some(format!(
            "generation {}, expected {want_generation}",
            m.generation
        ))
    } else if m.evaluations < req.evaluations {
        Some(format!(
            "{} evaluations, fewer than the {} sent",
            m.evaluations, req.evaluations
        ))
    } else {
        None
    }
}

/// CPU time (user + system, clock ticks) of a process, from `/proc/<pid>/stat`.
fn cpu_ticks(pid: u32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // fields after the command name (which may contain spaces) in parentheses: state is the
    // first, utime and stime the 12th and 13th
    let rest = &stat[stat.rfind(')')? + 1..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    Some(f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?)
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

/// The worker's `-v` flag for this process's log level, so `ridega -v run` logs its workers
/// too; none when `RIDEGA_LOG` is set (the worker inherits it) or logging is off.
fn verbosity() -> Option<&'static str> {
    use tracing::level_filters::LevelFilter;
    if std::env::var_os("RIDEGA_LOG").is_some() {
        return None;
    }
    match LevelFilter::current() {
        LevelFilter::TRACE => Some("-vvv"),
        LevelFilter::DEBUG => Some("-vv"),
        LevelFilter::INFO => Some("-v"),
        _ => None,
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
        let fault_kill = crate::fault::hook("KILL_WORKER").and_then(|v| {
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
            spawned_at: vec![Instant::now(); workers],
            progress: vec![None; workers],
            former: HashSet::new(),
            longest: Duration::ZERO,
            last_watch: Instant::now(),
            invalid_messages: 0,
            stalls: 0,
            eval_nanos: 0,
            respawns: 0,
            requests_sent: 0,
            results_received: 0,
            fault_kill,
        };
        for k in 0..workers {
            pool.spawn(k)?;
        }
        let mut last_reap = Instant::now();
        while pool.ready.iter().any(|r| !r) {
            let message = pool.fabric.receive(TICK).map_err(fab)?;
            if message.is_none() || last_reap.elapsed() >= TICK {
                last_reap = Instant::now();
                pool.watch(&vec![false; workers]);
                pool.reap()?;
            }
            if let Some(r) = message {
                if let Some((k, m)) = pool.accept(&r)? {
                    pool.discard(
                        r.sender_pid,
                        format!(
                        "an epoch result (epoch {}, island {}) from worker {k} before any request",
                        m.epoch, m.island
                    ),
                    );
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
            .args(verbosity())
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            // fault injection of the stall tests hits the first start only
            .envs((self.restarts[k] > 0).then_some(("RIDEGA_FAULT_WORKER_NO_HELLO", "")))
            .spawn()
            .map_err(|e| failed(format!("cannot start {}: {e}", l.exe.display())))?;
        info!(
            worker = k,
            pid = child.id(),
            restart = self.restarts[k],
            "worker spawned"
        );
        self.children[k] = Some(child);
        self.ready[k] = false;
        self.spawned_at[k] = Instant::now();
        self.progress[k] = None;
        Ok(())
    }

    /// Who sent `r`, by the transport's process id.
    fn sender(&self, r: &Received) -> Sender {
        let Some(pid) = r.sender_pid else {
            return Sender::Stranger(None);
        };
        match self
            .children
            .iter()
            .position(|c| c.as_ref().is_some_and(|c| c.id() == pid))
        {
            Some(k) => Sender::Worker(k),
            None if self.former.contains(&pid) => Sender::Former,
            None => Sender::Stranger(Some(pid)),
        }
    }

    /// Counts a discarded message and reports it (the first few one by one); `sender_pid` is
    /// the sender by the transport, for the log.
    fn discard(&mut self, sender_pid: Option<u32>, what: String) {
        self.invalid_messages += 1;
        warn!(
            sender_pid,
            discarded = self.invalid_messages,
            "discarded {what}"
        );
        if self.invalid_messages <= REPORTED_DISCARDS {
            eprintln!("ridega: discarded {what}");
        }
        if self.invalid_messages == REPORTED_DISCARDS {
            eprintln!("ridega: further discarded messages are only counted (timing.json)");
        }
    }

    /// Kills worker `k` (it is replaced at the next reap, which counts the restart).
    fn kill_worker(&mut self, k: usize, why: &str) {
        if let Some(c) = self.children[k].as_mut() {
            eprintln!(
                "ridega: worker {k} (pid {}) {why}; killing and replacing it",
                c.id()
            );
            warn!(worker = k, pid = c.id(), reason = why, "killing worker");
            let _ = c.kill();
        }
        self.progress[k] = None;
    }

    /// Kills workers that stalled: not said hello in time, or owing results (`owing[k]`) and
    /// using no CPU time, or producing no result for too long (see the module doc).
    fn watch(&mut self, owing: &[bool]) {
        let now = Instant::now();
        if now - self.last_watch > WATCH_GAP {
            // The coordinator itself did not run for a while (stopped, or starved): what the
            // workers did meanwhile is unknown, so every clock starts again.
            info!(
                gap = ?(now - self.last_watch),
                "the coordinator did not run for a while; stall clocks restart"
            );
            for k in 0..self.children.len() {
                self.spawned_at[k] = now;
                self.progress[k] = None;
            }
        }
        self.last_watch = now;
        let bound = RESULT_FLOOR.max(self.longest * RESULT_FACTOR);
        for k in 0..self.children.len() {
            let Some(pid) = self.children[k].as_ref().map(Child::id) else {
                continue;
            };
            if !self.ready[k] {
                if self.spawned_at[k].elapsed() > HELLO_TIMEOUT {
                    self.stalls += 1;
                    self.spawned_at[k] = now; // once per spawn
                    self.kill_worker(k, &format!("did not say hello within {HELLO_TIMEOUT:?}"));
                }
                continue;
            }
            if !owing.get(k).copied().unwrap_or(false) {
                self.progress[k] = None;
                continue;
            }
            let cpu = cpu_ticks(pid);
            let p = self.progress[k].get_or_insert(Progress {
                cpu,
                cpu_at: now,
                since: now,
            });
            if cpu.is_some() && cpu != p.cpu {
                p.cpu = cpu;
                p.cpu_at = now;
            }
            let (idle, silent) = (now - p.cpu_at, now - p.since);
            if idle > STALL_CPU {
                self.stalls += 1;
                self.kill_worker(
                    k,
                    &format!(
                        "owes results but used no CPU time for {idle:.0?} (stopped or blocked)"
                    ),
                );
            } else if silent > bound {
                self.stalls += 1;
                self.kill_worker(
                    k,
                    &format!("owes results but produced none for {silent:.0?}"),
                );
            }
        }
    }

    /// Handles a hello or error of one of our workers; returns the sending worker and the
    /// message if it is a valid epoch result. Discards everything else (see the module doc).
    fn accept(&mut self, r: &Received) -> ExecResult<Option<(usize, IslandMsg)>> {
        let m = &r.msg;
        let k = match self.sender(r) {
            Sender::Worker(k) => k,
            Sender::Former => {
                trace!(
                    sender_pid = r.sender_pid,
                    kind = m.kind,
                    "dropped a message of a reaped worker (its requests are sent again)"
                );
                return Ok(None);
            }
            Sender::Stranger(pid) => {
                let who = pid.map_or("an unknown process".to_string(), |p| format!("process {p}"));
                self.discard(
                    pid,
                    format!(
                    "a message (kind {}, saying worker {}) from {who}, not a worker of this run",
                    m.kind, m.worker
                ),
                );
                return Ok(None);
            }
        };
        let checked = m
            .validate(
                &self.expect,
                &[kind::HELLO, kind::EPOCH_RESULT, kind::ERROR],
            )
            .map_err(|e| e.to_string())
            .and_then(|()| {
                if m.worker as usize == k {
                    Ok(())
                } else {
                    Err(format!(
                        "message of worker {k} saying it is worker {}",
                        m.worker
                    ))
                }
            });
        if let Err(e) = checked {
            self.discard(r.sender_pid, format!("{e} (sent by worker {k})"));
            self.kill_worker(k, "sent an invalid message");
            return Ok(None);
        }
        match m.kind {
            kind::HELLO => {
                debug!(
                    worker = k,
                    pid = r.sender_pid,
                    after = ?self.spawned_at[k].elapsed(),
                    "worker said hello"
                );
                self.ready[k] = true;
                Ok(None)
            }
            kind::ERROR => {
                error!(worker = k, error = %m.text(), "worker reported an error");
                Err(failed(format!(
                    "worker {} reported: {}",
                    m.worker,
                    m.text()
                )))
            }
            _ => Ok(Some((k, *m))),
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
            if let Some(c) = self.children[k].take() {
                info!(worker = k, pid = c.id(), %status, hello = self.ready[k], "worker exited");
                self.former.insert(c.id());
            }
            if status.code() == Some(WORKER_CONFIG_ERROR) && !self.ready[k] {
                // The worker could not load the run's config.toml or it hashed otherwise: a
                // respawn would fail the same way.
                error!(worker = k, %status, "worker could not load the run's config; not respawned");
                return Err(ExecError::Config(format!(
                    "worker {k} could not load the run's config {} ({status}; its message is above)",
                    self.launch.config.display()
                )));
            }
            self.restarts[k] += 1;
            if self.restarts[k] > self.max_restarts {
                error!(
                    worker = k,
                    restarts = self.restarts[k],
                    max_restarts = self.max_restarts,
                    %status,
                    "worker keeps dying; the run fails"
                );
                return Err(failed(format!(
                    "worker {k} died {} times (islands.max_restarts = {}); last: {status}",
                    self.restarts[k], self.max_restarts
                )));
            }
            eprintln!("ridega: worker {k} died ({status}); removing its stale resources and respawning it");
            let cleaned = self.fabric.cleanup_dead_nodes();
            warn!(
                worker = k,
                %status,
                restart = self.restarts[k],
                cleaned_nodes = cleaned,
                "respawning worker"
            );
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
        debug!(
            workers = self.children.iter().flatten().count(),
            "shutting down the workers"
        );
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
                            warn!(
                                pid = child.id(),
                                "worker did not exit within 5 s of the shutdown; killing it"
                            );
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
        let cleaned = self.fabric.cleanup_dead_nodes();
        debug!(cleaned_nodes = cleaned, "workers shut down");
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
        islands: Vec<Population>,
        generations: usize,
    ) -> ExecResult<Vec<(Population, Vec<GenerationStats>)>> {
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
        let mut results: Vec<Option<(Population, Vec<GenerationStats>)>> =
            (0..n).map(|_| None).collect();
        // Requests a live, ready worker has received; cleared when its worker dies.
        let mut sent = vec![false; n];
        let mut sent_at: Vec<Instant> = vec![Instant::now(); n];
        let mut unreachable_since: Vec<Option<Instant>> = vec![None; self.children.len()];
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
                            sent_at[i] = Instant::now();
                            self.requests_sent += 1;
                            unreachable_since[k] = None;
                        }
                        Err(FabricError::Terminated) => return Err(ExecError::Interrupted),
                        Err(e) => {
                            let since = *unreachable_since[k].get_or_insert_with(Instant::now);
                            debug!(worker = k, error = %e, "worker not reachable yet; retrying");
                            if since.elapsed() > Duration::from_secs(30) {
                                error!(worker = k, error = %e, "worker unreachable for 30 s");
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
                            warn!(
                                worker = w,
                                pid = c.id(),
                                epoch,
                                "fault injection: killing worker"
                            );
                            let _ = c.kill();
                        }
                        self.fault_kill = None;
                    }
                }
            }
            let message = self.fabric.receive(TICK).map_err(fab)?;
            // Reap on every quiet wake-up, and at least every tick while messages keep coming.
            if message.is_none() || last_reap.elapsed() >= TICK {
                last_reap = Instant::now();
                let mut owing = vec![false; self.children.len()];
                for i in 0..n {
                    if sent[i] && results[i].is_none() {
                        owing[requests[i].worker as usize] = true;
                    }
                }
                self.watch(&owing);
                for k in self.reap()? {
                    for i in 0..n {
                        if requests[i].worker as usize == k {
                            sent[i] = false;
                        }
                    }
                    unreachable_since[k] = None;
                }
            }
            let Some(r) = message else { continue };
            let Some((k, m)) = self.accept(&r)? else {
                continue;
            };
            let outstanding = index_of(m.island as usize).filter(|&i| {
                m.epoch == epoch
                    && sent[i]
                    && results[i].is_none()
                    && requests[i].worker as usize == k
            });
            let Some(i) = outstanding else {
                self.discard(r.sender_pid, format!(
                    "an epoch result (epoch {}, island {}) from worker {k}: no such request outstanding",
                    m.epoch, m.island
                ));
                continue;
            };
            if let Some(why) = mismatch(&m, &requests[i]) {
                self.discard(
                    r.sender_pid,
                    format!(
                        "an epoch result (epoch {epoch}, island {}) from worker {k}: {why}",
                        m.island
                    ),
                );
                self.kill_worker(
                    k,
                    "answered a request with a result that does not continue it",
                );
                continue;
            }
            self.results_received += 1;
            self.eval_nanos += m.eval_nanos;
            self.longest = self.longest.max(sent_at[i].elapsed());
            if let Some(p) = self.progress[k].as_mut() {
                p.since = Instant::now();
            }
            results[i] = Some(from_msg(&m));
        }
        Ok(results.into_iter().flatten().collect())
    }
}

/// Removes what a run left in /dev/shm (after every process of the run has exited).
pub fn clean_run(prefix: &str) -> usize {
    let n = crate::fabric::remove_shm_files(prefix);
    debug!(prefix, files = n, "removed the run's files from /dev/shm");
    n
}

/// VmHWM (peak resident set, KiB) from a /proc status file.
pub fn peak_kib(status: &str) -> Option<u64> {
    let text = std::fs::read_to_string(status).ok()?;
    let line = text.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}
