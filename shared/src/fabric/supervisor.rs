//! The workers of a pool ([`crate::fabric::pool`]), one per slot: children the pool started
//! (spawn, reap, respawn, the stall checks, with CPU time read from `/proc`) and workers that
//! joined over the network (join, loss). It knows who is ready and who sent a message; what
//! each worker owes is the ledger's ([`crate::fabric::ledger`]).
//!
//! # Stalls
//!
//! A worker that owes results and has used no CPU time for [`STALL_CPU`] (from
//! `/proc/<pid>/stat`) is frozen (SIGSTOP) or blocked; one that owes results and has produced
//! none for `max(RESULT_FLOOR, RESULT_FACTOR x the longest request-to-result time seen)` is
//! stuck in a loop; one that has not said hello [`HELLO_TIMEOUT`] after its start is stuck
//! starting. Each is killed (SIGKILL) and replaced like a crashed worker. The CPU-time rule
//! needs no knowledge of how long an epoch takes (a busy worker always computes), so it can be
//! short; the no-result rule is the backstop and scales with the measured epochs. If the
//! coordinator itself did not run for `WATCH_GAP` (2 s) (the whole process group stopped and
//! continued), the clocks start again.

use crate::fabric::link::{Link, Origin, Spawn, WorkerArgs};
use crate::fabric::pool_error::PoolError;
use crate::fabric::wire::{kind, IslandMsg};
use std::collections::HashSet;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use tracing::{debug, error, info, warn};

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
/// The exit code of a worker that cannot load or verify the run's config (before its hello).
pub const WORKER_CONFIG_ERROR: i32 = 2;

/// How the pool starts a local worker.
#[derive(Debug, Clone, Default)]
pub struct WorkerCommand {
    /// The worker executable.
    pub exe: PathBuf,
    /// The transport's arguments and environment.
    pub transport: WorkerArgs,
    /// Shown in `ps`.
    pub label: String,
    /// Threads of each worker process (its rayon pool).
    pub threads: usize,
    /// The run's config file (for the message when a worker cannot load it).
    pub config: PathBuf,
}

/// What the supervisor knows of a worker that owes results.
#[derive(Debug, Clone, Copy)]
struct Progress {
    /// Its CPU time (clock ticks) when last seen to change.
    cpu: Option<u64>,
    /// When the CPU time last changed (or the worker began owing).
    cpu_at: Instant,
    /// When it began owing or last produced a result.
    since: Instant,
}

/// One worker slot.
#[derive(Debug)]
struct Slot {
    /// The child process, when the pool started the worker and has not reaped it.
    child: Option<Child>,
    /// It said hello (or joined) and takes requests.
    ready: bool,
    /// The transport's peer bound to the slot, if any (Zenoh).
    peer: Option<u64>,
    restarts: usize,
    /// When the worker was (re)spawned.
    spawned_at: Instant,
    progress: Option<Progress>,
}

impl Slot {
    fn new(now: Instant) -> Slot {
        Slot {
            child: None,
            ready: false,
            peer: None,
            restarts: 0,
            spawned_at: now,
            progress: None,
        }
    }
}

/// Who sent a message, by the transport.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sender {
    /// Worker k of this pool.
    Worker(usize),
    /// A worker of this pool that has died since.
    Former,
    /// Any other process (its pid, if known).
    Stranger(Option<u32>),
}

/// A join the supervisor does not bind: not a worker the pool started (local workers).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("a join from {host} pid {pid} (slot {asked:?}): not a worker this pool started")]
pub struct StrangeJoin {
    /// Its host.
    pub host: String,
    /// Its process id.
    pub pid: u32,
    /// The slot it asked for.
    pub asked: Option<usize>,
}

/// The workers of a pool.
#[derive(Debug)]
pub struct Supervisor {
    slots: Vec<Slot>,
    spawn: Spawn,
    command: WorkerCommand,
    max_restarts: usize,
    /// Pids of workers that died and were reaped.
    former: HashSet<u32>,
    /// When [`Supervisor::watch`] last ran.
    last_watch: Instant,
    /// When a worker was last ready (external workers).
    last_ready: Instant,
    /// Fault injection: kill worker `.1` in epoch `.0`.
    fault_kill: Option<(u32, usize)>,
    /// Workers killed because they stalled or never said hello.
    pub stalls: usize,
    /// Workers lost on the network (not respawned, their islands sent elsewhere).
    pub lost: usize,
    /// Workers that joined over the network.
    pub joined: usize,
    /// Respawns performed.
    pub respawns: usize,
}

impl Supervisor {
    /// A supervisor of `slots` local slots (none for external workers, whose slots are made
    /// as they join); `fault_kill` is the test hook `RIDEGA_FAULT_KILL_WORKER` (epoch, slot).
    pub fn new(
        spawn: Spawn,
        command: WorkerCommand,
        max_restarts: usize,
        slots: usize,
        fault_kill: Option<(u32, usize)>,
    ) -> Supervisor {
        let now = Instant::now();
        Supervisor {
            slots: (0..slots).map(|_| Slot::new(now)).collect(),
            spawn,
            command,
            max_restarts,
            former: HashSet::new(),
            last_watch: now,
            last_ready: now,
            fault_kill,
            stalls: 0,
            lost: 0,
            joined: 0,
            respawns: 0,
        }
    }

    /// Threads of each worker process the supervisor starts.
    pub fn threads(&self) -> usize {
        self.command.threads
    }

    /// Who starts the workers.
    pub fn spawn_kind(&self) -> Spawn {
        self.spawn
    }

    /// Number of slots.
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// Whether there is no slot.
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// Whether the worker of slot `k` takes requests.
    pub fn is_ready(&self, k: usize) -> bool {
        self.slots.get(k).is_some_and(|s| s.ready)
    }

    /// Which slots take requests.
    pub fn readiness(&self) -> Vec<bool> {
        self.slots.iter().map(|s| s.ready).collect()
    }

    /// Whether slot `k` has a child process of the pool.
    pub fn has_child(&self, k: usize) -> bool {
        self.slots[k].child.is_some()
    }

    /// Starts the worker of every slot.
    pub fn spawn_all(&mut self) -> Result<(), PoolError> {
        (0..self.slots.len()).try_for_each(|k| self.start(k))
    }

    /// Starts the worker of slot `k`.
    fn start(&mut self, k: usize) -> Result<(), PoolError> {
        let c = &self.command;
        let slot = &mut self.slots[k];
        let child = Command::new(&c.exe)
            .args(&c.transport.args)
            .envs(c.transport.env.iter().map(|(k, v)| (k, v)))
            .env("RAYON_NUM_THREADS", c.threads.to_string())
            .arg("--worker")
            .arg(k.to_string())
            .arg("--label")
            .arg(&c.label)
            .arg("--parent-pid")
            .arg(std::process::id().to_string())
            .args(verbosity())
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            // fault injection of the stall tests hits the first start only
            .envs((slot.restarts > 0).then_some(("RIDEGA_FAULT_WORKER_NO_HELLO", "")))
            .spawn()
            .map_err(|source| PoolError::Start {
                exe: c.exe.clone(),
                source,
            })?;
        info!(
            worker = k,
            pid = child.id(),
            restart = slot.restarts,
            "worker spawned"
        );
        *slot = Slot {
            child: Some(child),
            restarts: slot.restarts,
            ..Slot::new(Instant::now())
        };
        Ok(())
    }

    /// Who sent a message from `origin`: by process id (iceoryx2, an unreaped child of the
    /// pool) or by the authenticated peer's slot (Zenoh).
    pub fn sender(&self, origin: Origin) -> Sender {
        let pid = match origin {
            Origin::Slot(k) if self.slots.get(k).is_some_and(|s| s.peer.is_some()) => {
                return Sender::Worker(k)
            }
            Origin::Slot(_) => return Sender::Former,
            Origin::Pid(None) => return Sender::Stranger(None),
            Origin::Pid(Some(pid)) => pid,
        };
        match self
            .slots
            .iter()
            .position(|s| s.child.as_ref().is_some_and(|c| c.id() == pid))
        {
            Some(k) => Sender::Worker(k),
            None if self.former.contains(&pid) => Sender::Former,
            None => Sender::Stranger(Some(pid)),
        }
    }

    /// The worker of slot `k` said hello: it takes requests.
    pub fn hello(&mut self, k: usize, pid: Option<u32>) {
        debug!(
            worker = k,
            pid,
            after = ?self.slots[k].spawned_at.elapsed(),
            "worker said hello"
        );
        self.slots[k].ready = true;
    }

    /// The worker of slot `k` produced a result at `now`.
    pub fn answered(&mut self, k: usize, now: Instant) {
        if let Some(p) = self.slots[k].progress.as_mut() {
            p.since = now;
        }
    }

    /// A worker joined over the network: binds it to its slot and returns the slot. A worker
    /// this pool started is known by its process id (on this host); any other gets the slot
    /// it had before (it came back) or a new one.
    pub fn join(
        &mut self,
        link: &mut dyn Link,
        peer: u64,
        pid: u32,
        host: &str,
        asked: Option<usize>,
    ) -> Result<usize, StrangeJoin> {
        let here = crate::fabric::link::host_name() == host;
        let child = self
            .slots
            .iter()
            .position(|s| here && s.child.as_ref().is_some_and(|c| c.id() == pid));
        let k = match (child, self.spawn) {
            (Some(k), _) => k,
            (None, Spawn::Local) => {
                return Err(StrangeJoin {
                    host: host.to_string(),
                    pid,
                    asked,
                })
            }
            (None, Spawn::External { .. }) => self
                .slots
                .iter()
                .position(|s| s.peer == Some(peer))
                .unwrap_or_else(|| {
                    self.slots.push(Slot::new(Instant::now()));
                    self.slots.len() - 1
                }),
        };
        link.bind(peer, k);
        self.slots[k].peer = Some(peer);
        self.slots[k].ready = true;
        self.joined += 1;
        info!(worker = k, host, pid, "worker joined");
        if matches!(self.spawn, Spawn::External { .. }) {
            eprintln!("ridega: worker {k} joined ({host}, pid {pid})");
        }
        Ok(k)
    }

    /// The transport lost the peer of slot `k`: drops it if it is bound there.
    pub fn lost_peer(&mut self, link: &mut dyn Link, k: usize, why: &str) {
        if self.slots.get(k).is_some_and(|s| s.peer.is_some()) {
            self.lose(link, k, why);
        }
    }

    /// The worker of slot `k` is gone on the network: what it owes goes elsewhere. A child of
    /// the pool is killed (and respawned at the next reap).
    pub fn lose(&mut self, link: &mut dyn Link, k: usize, why: &str) {
        warn!(worker = k, reason = why, "worker lost");
        link.forget(k);
        self.slots[k].peer = None;
        if self.slots[k].child.is_some() {
            self.kill(link, k, why);
        } else {
            self.lost += 1;
            eprintln!("ridega: worker {k} lost: {why}; its islands go to the other workers");
            self.slots[k].ready = false;
            self.slots[k].progress = None;
        }
    }

    /// Kills worker `k` (it is replaced at the next reap, which counts the restart); a worker
    /// on another host cannot be killed from here, so it is dropped.
    pub fn kill(&mut self, link: &mut dyn Link, k: usize, why: &str) {
        if let Some(c) = self.slots[k].child.as_mut() {
            eprintln!(
                "ridega: worker {k} (pid {}) {why}; killing and replacing it",
                c.id()
            );
            warn!(worker = k, pid = c.id(), reason = why, "killing worker");
            let _ = c.kill();
        } else if self.slots[k].peer.is_some() {
            self.lose(link, k, why);
        }
        self.slots[k].progress = None;
    }

    /// Fault injection for the crash-recovery tests: a real SIGKILL of the worker named by
    /// the hook, once, in its epoch.
    pub fn inject_fault(&mut self, epoch: u32) {
        let Some((e, w)) = self.fault_kill else {
            return;
        };
        if e != epoch || w >= self.slots.len() {
            return;
        }
        if let Some(c) = self.slots[w].child.as_mut() {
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

    /// Notes whether a worker is ready; fails when external workers have all been gone for
    /// longer than `join_timeout`.
    pub fn check_left(&mut self) -> Result<(), PoolError> {
        if self.slots.iter().any(|s| s.ready) {
            self.last_ready = Instant::now();
        } else if let Spawn::External { join_timeout } = self.spawn {
            if self.last_ready.elapsed() > join_timeout {
                error!(?join_timeout, "no worker left");
                return Err(PoolError::NoneLeft { join_timeout });
            }
        }
        Ok(())
    }

    /// Kills workers that stalled: not said hello in time, or owing results (`owes[k]`) and
    /// using no CPU time, or producing no result for longer than `bound` (see the module doc).
    pub fn watch(&mut self, link: &mut dyn Link, owes: &[bool], bound: Duration) {
        let now = Instant::now();
        if now - self.last_watch > WATCH_GAP {
            // The coordinator itself did not run for a while (stopped, or starved): what the
            // workers did meanwhile is unknown, so every clock starts again.
            info!(
                gap = ?(now - self.last_watch),
                "the coordinator did not run for a while; stall clocks restart"
            );
            for s in &mut self.slots {
                s.spawned_at = now;
                s.progress = None;
            }
        }
        self.last_watch = now;
        for k in 0..self.slots.len() {
            let owing = owes.get(k).copied().unwrap_or(false);
            if let Some(why) = self.stalled(k, owing, bound, now) {
                self.stalls += 1;
                self.kill(link, k, &why);
            }
        }
    }

    /// Why the worker of slot `k` counts as stalled at `now`, if it does.
    fn stalled(&mut self, k: usize, owing: bool, bound: Duration, now: Instant) -> Option<String> {
        let s = &mut self.slots[k];
        let pid = s.child.as_ref().map(Child::id);
        if pid.is_none() && s.peer.is_none() {
            return None;
        }
        if !s.ready {
            if pid.is_some() && s.spawned_at.elapsed() > HELLO_TIMEOUT {
                s.spawned_at = now; // once per spawn
                return Some(format!("did not say hello within {HELLO_TIMEOUT:?}"));
            }
            return None;
        }
        if !owing {
            s.progress = None;
            return None;
        }
        // A worker on another host has no CPU time to read: only the no-result bound.
        let cpu = pid.and_then(cpu_ticks);
        let p = s.progress.get_or_insert(Progress {
            cpu,
            cpu_at: now,
            since: now,
        });
        if cpu.is_some() && cpu != p.cpu {
            p.cpu = cpu;
            p.cpu_at = now;
        }
        let (idle, silent) = (now - p.cpu_at, now - p.since);
        if pid.is_some() && idle > STALL_CPU {
            Some(format!(
                "owes results but used no CPU time for {idle:.0?} (stopped or blocked)"
            ))
        } else if silent > bound {
            Some(format!("owes results but produced none for {silent:.0?}"))
        } else {
            None
        }
    }

    /// Reaps dead workers and respawns them; returns the slots respawned.
    pub fn reap(&mut self, link: &mut dyn Link) -> Result<Vec<usize>, PoolError> {
        let mut respawned = Vec::new();
        for k in 0..self.slots.len() {
            let status = match self.slots[k].child.as_mut() {
                Some(c) => c
                    .try_wait()
                    .map_err(|source| PoolError::Wait { slot: k, source })?,
                None => None,
            };
            let Some(status) = status else { continue };
            self.bury(k, status)?;
            eprintln!("ridega: worker {k} died ({status}); removing its stale resources and respawning it");
            link.forget(k);
            let cleaned = link.cleanup_dead();
            warn!(
                worker = k,
                %status,
                restart = self.slots[k].restarts,
                cleaned_nodes = cleaned,
                "respawning worker"
            );
            self.start(k)?;
            self.respawns += 1;
            respawned.push(k);
        }
        Ok(respawned)
    }

    /// Records the exit of the worker of slot `k`; fails when it is not to be respawned (it
    /// could not load the run's config, or it died too often).
    fn bury(&mut self, k: usize, status: std::process::ExitStatus) -> Result<(), PoolError> {
        let s = &mut self.slots[k];
        if let Some(c) = s.child.take() {
            info!(worker = k, pid = c.id(), %status, hello = s.ready, "worker exited");
            self.former.insert(c.id());
        }
        if status.code() == Some(WORKER_CONFIG_ERROR) && !s.ready {
            // The worker could not load the run's config.toml or it hashed otherwise: a
            // respawn would fail the same way.
            error!(worker = k, %status, "worker could not load the run's config; not respawned");
            return Err(PoolError::WorkerConfig {
                slot: k,
                config: self.command.config.clone(),
                status,
            });
        }
        s.restarts += 1;
        if s.restarts > self.max_restarts {
            error!(
                worker = k,
                restarts = s.restarts,
                max_restarts = self.max_restarts,
                %status,
                "worker keeps dying; the run fails"
            );
            return Err(PoolError::Died {
                slot: k,
                times: s.restarts,
                max: self.max_restarts,
                status,
            });
        }
        Ok(())
    }

    /// Peak resident memory (VmHWM, KiB) of each live worker process, from /proc.
    pub fn worker_peak_kib(&self) -> Vec<Option<u64>> {
        self.slots
            .iter()
            .map(|s| {
                s.child
                    .as_ref()
                    .and_then(|c| peak_kib(&format!("/proc/{}/status", c.id())))
            })
            .collect()
    }

    /// Tells every worker to stop (`ids`: run id and config hash), waits a little, then kills
    /// and reaps what is left.
    pub fn shutdown(&mut self, link: &mut dyn Link, ids: (u64, u64)) {
        debug!(
            workers = self.slots.iter().filter(|s| s.child.is_some()).count(),
            "shutting down the workers"
        );
        let asked = self.ask_to_stop(link, ids);
        // Workers on the network answer their shutdown: wait for the answers (a second at
        // most), so they stop now rather than when they miss the coordinator.
        let t0 = Instant::now();
        let mut waiting = asked;
        while waiting > 0 && t0.elapsed() < Duration::from_secs(1) {
            match link.receive(Duration::from_millis(50)) {
                Ok(Some(crate::fabric::link::Heard::Message { msg, .. }))
                    if msg.kind == kind::SHUTDOWN =>
                {
                    waiting -= 1
                }
                Ok(_) => {}
                Err(_) => break,
            }
        }
        let t0 = Instant::now();
        for s in &mut self.slots {
            if let Some(child) = s.child.as_mut() {
                end_child(child, t0);
            }
            s.child = None;
        }
        let cleaned = link.cleanup_dead();
        debug!(cleaned_nodes = cleaned, "workers shut down");
    }

    /// Sends a shutdown to every worker; returns how many on the network were asked.
    fn ask_to_stop(&mut self, link: &mut dyn Link, ids: (u64, u64)) -> usize {
        let mut asked = 0;
        for (k, s) in self.slots.iter_mut().enumerate() {
            if s.child.is_none() && s.peer.is_none() {
                continue;
            }
            let mut m = IslandMsg::new(kind::SHUTDOWN);
            m.run_id = ids.0;
            m.config_hash = ids.1;
            m.worker = k as u32;
            if link.send(k, &m, Duration::from_secs(2)).is_ok() && s.peer.is_some() {
                asked += 1;
            }
            s.peer = None;
            s.ready = false;
        }
        asked
    }
}

/// Waits for a child told to stop (5 s after `t0` at most), then kills and reaps it.
fn end_child(child: &mut Child, t0: Instant) {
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

/// CPU time (user + system, clock ticks) of a process, from `/proc/<pid>/stat`.
fn cpu_ticks(pid: u32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // fields after the command name (which may contain spaces) in parentheses: state is the
    // first, utime and stime the 12th and 13th
    let rest = &stat[stat.rfind(')')? + 1..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    Some(f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?)
}

/// VmHWM (peak resident set, KiB) from a /proc status file.
pub fn peak_kib(status: &str) -> Option<u64> {
    let text = std::fs::read_to_string(status).ok()?;
    let line = text.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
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
