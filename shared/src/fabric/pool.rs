//! The worker pool: `ridega-worker` processes that run island epochs for the coordinator over
//! a transport ([`crate::fabric::link`]: iceoryx2 on this host, or Zenoh), with crash
//! detection, respawn and reassignment. The epoch protocol, the checks of every message and
//! the recovery are this module's, whatever the transport.
//!
//! # Placement
//!
//! Island i goes to slot i mod W while that worker is ready; otherwise to the ready worker
//! owing the fewest results. A worker keeps no state, so placement never changes a bit.
//! Workers the pool started (`islands.spawn = "local"`) are respawned when they die; workers
//! that joined over the network (`"external"`) cannot be, so what they owed goes to the live
//! ones, and a worker that joins late (or comes back after a link cut) is given work at once.
//! An external run fails only when no worker has been ready for [`Spawn::External`]'s
//! `join_timeout`.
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
//! [`crate::fabric::iceoryx::Received`]). A message counts only when that process id is the pid of a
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
use crate::fabric::error::FabricError;
use crate::fabric::iceoryx::{CoordinatorFabric, Iceoryx2Link};
use crate::fabric::link::{Heard, Link, Origin};
use crate::fabric::wire::{kind, Expect, IslandMsg};
use crate::search::islands::exec::{ExecError, Result as ExecResult};
use crate::search::islands::{Executor, Population};
use crate::search::population::GenerationStats;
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
    /// The transport, and who starts the workers.
    pub transport: Transport,
    /// Threads per worker process (its rayon pool); `None`: `RAYON_NUM_THREADS` when set,
    /// otherwise the cores shared out over the workers (at least 1 each), so that the workers
    /// of one run do not oversubscribe the machine.
    pub threads: Option<usize>,
}

/// Who starts the workers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Spawn {
    /// The pool starts them on this host and respawns them.
    Local,
    /// They join from anywhere; the run waits up to `join_timeout` for all of them (then
    /// starts with those that joined), and fails when none has joined or none is left for
    /// that long.
    External {
        /// The bound.
        join_timeout: Duration,
    },
}

/// The transport of a pool.
#[derive(Debug, Clone)]
pub enum Transport {
    /// iceoryx2 shared memory (workers on this host, started by the pool).
    Iceoryx2,
    /// Zenoh (feature `zenoh`).
    #[cfg(feature = "zenoh")]
    Zenoh(ZenohSetup),
}

/// A Zenoh pool's settings.
#[cfg(feature = "zenoh")]
#[derive(Debug, Clone)]
pub struct ZenohSetup {
    /// The coordinator's endpoint (`islands.listen`).
    pub listen: String,
    /// The endpoint local workers connect to (the listen endpoint, 0.0.0.0 as 127.0.0.1).
    pub connect: String,
    /// `islands.zenoh_config`.
    pub zenoh_config: Option<PathBuf>,
    /// The run's secret.
    pub secret: crate::fabric::auth::Secret,
    /// Local or external workers.
    pub spawn: Spawn,
    /// `config.toml` and the files it names, offered to joining workers.
    pub files: Vec<(String, Vec<u8>)>,
    /// Printed on stderr once the coordinator listens (how to start external workers).
    pub hint: Option<String>,
}

/// A message from a transport, with its sender as the transport says.
struct Incoming {
    origin: Origin,
    msg: IslandMsg,
}

/// The pool.
#[derive(Debug)]
pub struct Pool {
    link: Box<dyn Link>,
    spawn: Spawn,
    launch: Launch,
    children: Vec<Option<Child>>,
    ready: Vec<bool>,
    /// The Zenoh peer bound to each slot, if any.
    peer: Vec<Option<u64>>,
    /// When the pool last had a ready worker (external workers).
    last_ready: Instant,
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
    /// Workers lost on the network (external workers: not respawned, their islands sent
    /// elsewhere).
    pub lost: usize,
    /// Workers that joined over the network.
    pub joined: usize,
    /// Nanoseconds the workers reported evaluating, summed.
    pub eval_nanos: u64,
    /// Thread nanoseconds the workers reported inside the objective, summed.
    pub kernel_nanos: u64,
    /// Threads of each worker process this pool starts (see [`Launch::threads`]).
    pub worker_threads: usize,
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

fn link_for(launch: &Launch, workers: usize, islands: usize) -> ExecResult<(Box<dyn Link>, Spawn)> {
    match &launch.transport {
        Transport::Iceoryx2 => {
            let fabric =
                CoordinatorFabric::create(&launch.prefix, workers, islands).map_err(fab)?;
            Ok((Box::new(Iceoryx2Link(fabric)), Spawn::Local))
        }
        #[cfg(feature = "zenoh")]
        Transport::Zenoh(z) => {
            let link = crate::fabric::zenoh::ZenohLink::open(
                &z.listen,
                z.zenoh_config.as_deref(),
                z.secret.clone(),
                crate::fabric::zenoh::RunOffer {
                    run_id: launch.run_id,
                    config_hash: launch.config_hash.clone(),
                    files: z.files.clone(),
                },
            )
            .map_err(|e| match e {
                e @ FabricError::Config { .. } => ExecError::Config(Box::new(e)),
                other => fab(other),
            })?;
            if let Some(h) = &z.hint {
                eprintln!("{h}");
            }
            Ok((Box::new(link), z.spawn))
        }
    }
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
    ExecError::Failed(msg.into())
}

fn fab(e: FabricError) -> ExecError {
    match e {
        FabricError::Terminated => ExecError::Interrupted,
        other => ExecError::Failed(Box::new(other)),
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

/// The `ridega-worker` next to the running `ridega` (or `RIDEGA_WORKER`); next to the test-only
/// `ridega-faulty`, its `ridega-worker-faulty` ([`crate::fault::worker_binary`]).
pub fn worker_exe() -> std::io::Result<PathBuf> {
    if let Some(p) = std::env::var_os("RIDEGA_WORKER") {
        return Ok(PathBuf::from(p));
    }
    Ok(std::env::current_exe()?.with_file_name(crate::fault::worker_binary()))
}

impl Pool {
    /// Creates the transport, starts `workers` processes (or, for external workers, waits up
    /// to `join_timeout` for `workers` of them to join, and then starts with those that did
    /// when there is at least one) and waits for every hello.
    pub fn start(
        launch: Launch,
        workers: usize,
        islands: usize,
        mask: u64,
        max_restarts: usize,
    ) -> ExecResult<Pool> {
        let (link, spawn) = link_for(&launch, workers, islands)?;
        if spawn == Spawn::Local && !launch.exe.is_file() {
            return Err(failed(format!(
                "worker executable {} not found (build ridega-worker, or set RIDEGA_WORKER)",
                launch.exe.display()
            )));
        }
        let config_hash = u64::from_str_radix(&launch.config_hash, 16)
            .map_err(|e| failed(format!("config hash: {e}")))?;
        let fault_kill = crate::fault::hook("KILL_WORKER").and_then(|v| {
            let (e, w) = v.split_once(':')?;
            Some((e.parse().ok()?, w.parse().ok()?))
        });
        #[cfg(feature = "zenoh")]
        let cap = match launch.transport {
            Transport::Iceoryx2 => workers,
            Transport::Zenoh(_) => crate::fabric::zenoh::MAX_SLOTS,
        };
        #[cfg(not(feature = "zenoh"))]
        let cap = workers;
        let slots = if spawn == Spawn::Local { workers } else { 0 };
        let threads = worker_threads(launch.threads, workers);
        let mut pool = Pool {
            link,
            spawn,
            expect: Expect {
                run_id: launch.run_id,
                config_hash,
                islands: islands as u32,
                workers: cap as u32,
                mask,
            },
            launch,
            children: (0..slots).map(|_| None).collect(),
            ready: vec![false; slots],
            peer: vec![None; slots],
            last_ready: Instant::now(),
            restarts: vec![0; slots],
            max_restarts,
            spawned_at: vec![Instant::now(); slots],
            progress: vec![None; slots],
            former: HashSet::new(),
            longest: Duration::ZERO,
            last_watch: Instant::now(),
            invalid_messages: 0,
            stalls: 0,
            lost: 0,
            joined: 0,
            eval_nanos: 0,
            kernel_nanos: 0,
            worker_threads: threads,
            respawns: 0,
            requests_sent: 0,
            results_received: 0,
            fault_kill,
        };
        for k in 0..slots {
            pool.spawn(k)?;
        }
        let t0 = Instant::now();
        let mut last_reap = Instant::now();
        let mut told = false;
        while pool.ready.iter().filter(|r| **r).count() < workers
            || (spawn == Spawn::Local && pool.ready.iter().any(|r| !r))
        {
            if let Spawn::External { join_timeout } = spawn {
                if !told {
                    told = true;
                    info!(workers, "waiting for external workers to join");
                }
                if t0.elapsed() > join_timeout {
                    let have = pool.ready.iter().filter(|r| **r).count();
                    if have > 0 {
                        // Placement never changes a bit: the run starts with the workers it
                        // has, and those that join later are given work at once.
                        warn!(have, workers, "starting with the workers that joined");
                        eprintln!(
                            "ridega: {have} of islands.workers = {workers} workers joined within \
                             {join_timeout:.0?} (islands.join_timeout); starting with them, the \
                             others are given work when they join"
                        );
                        break;
                    }
                    error!(workers, "no external worker joined in time");
                    return Err(ExecError::Config(
                        format!(
                            "0 of islands.workers = {workers} workers joined within \
                             {join_timeout:.0?} (islands.join_timeout); start them with \
                             `ridega-worker --connect ENDPOINT --secret-file FILE` (see the line \
                             above)"
                        )
                        .into(),
                    ));
                }
            }
            let heard = pool.link.receive(TICK).map_err(fab)?;
            if heard.is_none() || last_reap.elapsed() >= TICK {
                last_reap = Instant::now();
                let n = pool.children.len();
                pool.watch(&vec![false; n]);
                pool.reap()?;
            }
            if let Some(m) = heard.and_then(|h| pool.hear(h)) {
                if let Some((k, m)) = pool.accept(&m)? {
                    pool.discard(
                        None,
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

    /// Deals with what the transport heard that is not a message (joins, losses, refusals);
    /// returns messages.
    fn hear(&mut self, h: Heard) -> Option<Incoming> {
        match h {
            Heard::Message { origin, msg } => Some(Incoming { origin, msg: *msg }),
            Heard::Refused { who, why } => {
                self.discard(None, format!("a message from {who}: {why}"));
                None
            }
            Heard::Joined {
                peer,
                pid,
                host,
                slot,
            } => {
                self.joined(peer, pid, &host, slot);
                None
            }
            Heard::Lost { slot, why } => {
                if slot < self.children.len() && self.peer[slot].is_some() {
                    self.lose(slot, &why);
                }
                None
            }
        }
    }

    /// A worker joined over the network: bind it to its slot. A worker this pool started is
    /// known by its process id (on this host); any other gets the slot it had before (it
    /// came back) or a new one.
    fn joined(&mut self, peer: u64, pid: u32, host: &str, asked: Option<usize>) {
        let here = crate::fabric::link::host_name() == host;
        let child = self
            .children
            .iter()
            .position(|c| here && c.as_ref().is_some_and(|c| c.id() == pid));
        let k = match (child, self.spawn) {
            (Some(k), _) => k,
            (None, Spawn::Local) => {
                self.discard(
                    None,
                    format!("a join from {host} pid {pid} (slot {asked:?}): not a worker this pool started"),
                );
                return;
            }
            (None, Spawn::External { .. }) => {
                match self.peer.iter().position(|p| *p == Some(peer)) {
                    Some(k) => k,
                    None => {
                        self.children.push(None);
                        self.ready.push(false);
                        self.peer.push(None);
                        self.restarts.push(0);
                        self.spawned_at.push(Instant::now());
                        self.progress.push(None);
                        self.children.len() - 1
                    }
                }
            }
        };
        self.link.bind(peer, k);
        self.peer[k] = Some(peer);
        self.ready[k] = true;
        self.joined += 1;
        info!(worker = k, host, pid, "worker joined");
        if matches!(self.spawn, Spawn::External { .. }) {
            eprintln!("ridega: worker {k} joined ({host}, pid {pid})");
        }
    }

    /// The worker of slot `k` is gone on the network: what it owes goes elsewhere. A child of
    /// the pool is killed (and respawned at the next reap).
    fn lose(&mut self, k: usize, why: &str) {
        warn!(worker = k, reason = why, "worker lost");
        self.link.forget(k);
        self.peer[k] = None;
        if self.children[k].is_some() {
            self.kill_worker(k, why);
        } else {
            self.lost += 1;
            eprintln!("ridega: worker {k} lost: {why}; its islands go to the other workers");
            self.ready[k] = false;
            self.progress[k] = None;
        }
    }

    fn spawn(&mut self, k: usize) -> ExecResult<()> {
        let l = &self.launch;
        let mut cmd = Command::new(&l.exe);
        match &l.transport {
            Transport::Iceoryx2 => {
                cmd.arg("--prefix")
                    .arg(&l.prefix)
                    .arg("--workers")
                    .arg(self.children.len().to_string())
                    .arg("--run-id")
                    .arg(format!("{:016x}", l.run_id))
                    .arg("--config")
                    .arg(&l.config)
                    .arg("--config-hash")
                    .arg(&l.config_hash);
            }
            #[cfg(feature = "zenoh")]
            Transport::Zenoh(z) => {
                // The secret goes in the environment, never on the command line.
                cmd.arg("--connect")
                    .arg(&z.connect)
                    .env(crate::fabric::auth::SECRET_ENV, z.secret.to_hex());
                if let Some(f) = &z.zenoh_config {
                    cmd.arg("--zenoh-config").arg(f);
                }
            }
        }
        let child = cmd
            .env("RAYON_NUM_THREADS", self.worker_threads.to_string())
            .arg("--worker")
            .arg(k.to_string())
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
            transport = self.link.name(),
            "worker spawned"
        );
        self.children[k] = Some(child);
        self.ready[k] = false;
        self.peer[k] = None;
        self.spawned_at[k] = Instant::now();
        self.progress[k] = None;
        Ok(())
    }

    /// Who sent `r`, as the transport says: by process id (iceoryx2) or by the authenticated
    /// peer's slot (Zenoh).
    fn sender(&self, r: &Incoming) -> Sender {
        let pid = match r.origin {
            Origin::Slot(k) if k < self.children.len() && self.peer[k].is_some() => {
                return Sender::Worker(k)
            }
            Origin::Slot(_) => return Sender::Former,
            Origin::Pid(None) => return Sender::Stranger(None),
            Origin::Pid(Some(pid)) => pid,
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
        } else if self.peer[k].is_some() {
            // A worker on another host cannot be killed from here: it is dropped.
            self.lose(k, why);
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
            let pid = self.children[k].as_ref().map(Child::id);
            if pid.is_none() && self.peer[k].is_none() {
                continue;
            }
            if !self.ready[k] {
                if pid.is_none() {
                    continue;
                }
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
            // A worker on another host has no CPU time to read: only the no-result bound.
            let cpu = pid.and_then(cpu_ticks);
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
            if pid.is_some() && idle > STALL_CPU {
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
    fn accept(&mut self, r: &Incoming) -> ExecResult<Option<(usize, IslandMsg)>> {
        let sender_pid = match r.origin {
            Origin::Pid(p) => p,
            Origin::Slot(_) => None,
        };
        let m = &r.msg;
        let k = match self.sender(r) {
            Sender::Worker(k) => k,
            Sender::Former => {
                trace!(
                    sender_pid = sender_pid,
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
            self.discard(sender_pid, format!("{e} (sent by worker {k})"));
            self.kill_worker(k, "sent an invalid message");
            return Ok(None);
        }
        match m.kind {
            kind::HELLO => {
                debug!(
                    worker = k,
                    pid = sender_pid,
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
                return Err(ExecError::Config(
                    format!(
                        "worker {k} could not load the run's config {} ({status}; its message is \
                         above)",
                        self.launch.config.display()
                    )
                    .into(),
                ));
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
            self.link.forget(k);
            let cleaned = self.link.cleanup_dead();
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
        let mut asked = 0;
        for k in 0..self.children.len() {
            if self.children[k].is_some() || self.peer[k].is_some() {
                let mut m = IslandMsg::new(kind::SHUTDOWN);
                m.run_id = self.expect.run_id;
                m.config_hash = self.expect.config_hash;
                m.worker = k as u32;
                if self.link.send(k, &m, Duration::from_secs(2)).is_ok() && self.peer[k].is_some() {
                    asked += 1;
                }
                self.peer[k] = None;
                self.ready[k] = false;
            }
        }
        // Workers on the network answer their shutdown: wait for the answers (a second at
        // most), so they stop now rather than when they miss the coordinator.
        let t0 = Instant::now();
        while asked > 0 && t0.elapsed() < Duration::from_secs(1) {
            match self.link.receive(Duration::from_millis(50)) {
                Ok(Some(Heard::Message { msg, .. })) if msg.kind == kind::SHUTDOWN => asked -= 1,
                Ok(_) => {}
                Err(_) => break,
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
        let cleaned = self.link.cleanup_dead();
        debug!(cleaned_nodes = cleaned, "workers shut down");
    }

    /// The slot island `i` goes to now: its home slot (i mod slots) when that worker is
    /// ready, otherwise the ready worker owing the fewest results (lowest slot on ties); `None`
    /// when no worker is ready.
    fn place(&self, i: usize, owing: &[usize]) -> Option<usize> {
        let n = self.children.len();
        if n == 0 {
            return None;
        }
        let home = i % n;
        if self.ready[home] {
            return Some(home);
        }
        (0..n)
            .filter(|&k| self.ready[k])
            .min_by_key(|&k| (owing[k], k))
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
        let mut requests: Vec<IslandMsg> = islands
            .iter()
            .map(|s| to_msg(s, kind::EPOCH_REQUEST, ids, 0, epoch, generations, &[]))
            .collect();
        let index_of = |island: usize| islands.iter().position(|s| s.index == island);
        let mut results: Vec<Option<(Population, Vec<GenerationStats>)>> =
            (0..n).map(|_| None).collect();
        // The slot each request was delivered to (and not yet answered); cleared when that
        // worker dies or is lost, so the request goes out again.
        let mut owner: Vec<Option<usize>> = vec![None; n];
        let mut sent_at: Vec<Instant> = vec![Instant::now(); n];
        let mut unreachable_since: Vec<Option<Instant>> = vec![None; self.children.len()];
        let mut first = true;
        let mut last_reap = Instant::now();
        while results.iter().any(Option::is_none) {
            unreachable_since.resize(self.children.len(), None);
            // Hand out every unsent request to a ready worker. A worker that was just
            // respawned may not be reachable for a moment: retry on the next wake-up, for a
            // bounded time.
            let mut owing = vec![0usize; self.children.len()];
            for k in owner.iter().flatten() {
                owing[*k] += 1;
            }
            let deadline = RESULT_FLOOR.max(self.longest * RESULT_FACTOR);
            // Where this pass sends each unsent request, and so how many each worker gets
            // (each request says so, so that a worker steps its batch together).
            let mut planned: Vec<Option<usize>> = vec![None; n];
            let mut per_slot = vec![0u32; self.children.len()];
            {
                let mut owing = owing.clone();
                for i in 0..n {
                    if owner[i].is_some() || results[i].is_some() {
                        continue;
                    }
                    let Some(k) = self.place(requests[i].island as usize, &owing) else {
                        break;
                    };
                    planned[i] = Some(k);
                    owing[k] += 1;
                    per_slot[k] += 1;
                }
            }
            for i in 0..n {
                if owner[i].is_some() || results[i].is_some() {
                    continue;
                }
                let Some(k) = planned[i] else {
                    break;
                };
                requests[i].worker = k as u32;
                requests[i].batch = per_slot[k];
                match self.link.send(k, &requests[i], deadline) {
                    Ok(()) => {
                        owner[i] = Some(k);
                        owing[k] += 1;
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
                            if self.children[k].is_none() {
                                self.lose(k, &format!("unreachable for 30 s: {e}"));
                                continue;
                            }
                            return Err(failed(format!("worker {k} unreachable for 30 s: {e}")));
                        }
                        break;
                    }
                }
            }
            if self.ready.iter().any(|r| *r) {
                self.last_ready = Instant::now();
            } else if let Spawn::External { join_timeout } = self.spawn {
                if self.last_ready.elapsed() > join_timeout {
                    error!(?join_timeout, "no worker left");
                    return Err(failed(format!(
                        "no worker has been ready for {join_timeout:.0?} (islands.join_timeout): \
                         every worker was lost and none joined; start workers with \
                         `ridega-worker --connect ENDPOINT --secret-file FILE`"
                    )));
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
            let heard = self.link.receive(TICK).map_err(fab)?;
            // Reap on every quiet wake-up, and at least every tick while messages keep coming.
            if heard.is_none() || last_reap.elapsed() >= TICK {
                last_reap = Instant::now();
                let mut owes = vec![false; self.children.len()];
                for k in owner.iter().flatten() {
                    owes[*k] = true;
                }
                self.watch(&owes);
                self.reap()?;
            }
            let Some(r) = heard.and_then(|h| self.hear(h)) else {
                // A worker dead, lost or killed since: what it owed goes out again.
                for o in owner.iter_mut() {
                    if o.is_some_and(|k| !self.ready[k]) {
                        *o = None;
                    }
                }
                continue;
            };
            let sender_pid = match r.origin {
                Origin::Pid(p) => p,
                Origin::Slot(_) => None,
            };
            let Some((k, m)) = self.accept(&r)? else {
                for o in owner.iter_mut() {
                    if o.is_some_and(|k| !self.ready[k]) {
                        *o = None;
                    }
                }
                continue;
            };
            let outstanding = index_of(m.island as usize)
                .filter(|&i| m.epoch == epoch && owner[i] == Some(k) && results[i].is_none());
            let Some(i) = outstanding else {
                self.discard(sender_pid, format!(
                    "an epoch result (epoch {}, island {}) from worker {k}: no such request outstanding",
                    m.epoch, m.island
                ));
                continue;
            };
            if let Some(why) = mismatch(&m, &requests[i]) {
                self.discard(
                    sender_pid,
                    format!(
                        "an epoch result (epoch {epoch}, island {}) from worker {k}: {why}",
                        m.island
                    ),
                );
                self.kill_worker(
                    k,
                    "answered a request with a result that does not continue it",
                );
                owner[i] = None;
                continue;
            }
            self.results_received += 1;
            self.eval_nanos += m.eval_nanos;
            self.kernel_nanos += m.kernel_nanos;
            self.longest = self.longest.max(sent_at[i].elapsed());
            if let Some(p) = self.progress[k].as_mut() {
                p.since = Instant::now();
            }
            owner[i] = None;
            results[i] = Some(from_msg(&m));
        }
        Ok(results.into_iter().flatten().collect())
    }
}

/// Threads per worker process: `asked`, else `RAYON_NUM_THREADS` when it is a positive number
/// within [`crate::threads::max_threads`] (the binaries refuse any other at start), else this
/// machine's cores over `workers` (at least 1).
pub fn worker_threads(asked: Option<usize>, workers: usize) -> usize {
    asked
        .or_else(|| {
            crate::threads::from_env(crate::threads::RAYON_ENV)
                .ok()
                .flatten()
        })
        .unwrap_or_else(|| (crate::threads::cores() / workers.max(1)).max(1))
        .max(1)
}

/// Removes what a run left in /dev/shm (after every process of the run has exited).
pub fn clean_run(prefix: &str) -> usize {
    let n = crate::fabric::leftovers::remove_shm_files(prefix);
    debug!(prefix, files = n, "removed the run's files from /dev/shm");
    n
}

/// VmHWM (peak resident set, KiB) from a /proc status file.
pub fn peak_kib(status: &str) -> Option<u64> {
    let text = std::fs::read_to_string(status).ok()?;
    let line = text.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}
