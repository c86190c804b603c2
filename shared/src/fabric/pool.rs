//! The worker pool: `ridega-worker` processes that run island epochs for the coordinator over
//! a transport ([`crate::fabric::link`]: iceoryx2 on this host, or Zenoh), with crash
//! detection, respawn and reassignment. The epoch protocol, the checks of every message and
//! the recovery are written once, whatever the transport, in three parts: the transport's
//! [`Link`] (opened by its [`Transport`], which also says how a local worker reaches it), the
//! epoch ledger ([`crate::fabric::ledger`]: plan, deliver, accept, reassign; no I/O) and the
//! supervisor ([`crate::fabric::supervisor`]: spawn, reap, respawn, stalls, joins, losses).
//! The pool composes them and is the search's [`Executor`].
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
//! advanced by the epoch. Everything else is discarded, counted ([`Figures::invalid_messages`],
//! `invalid_messages` in `timing.json`) and reported on stderr; the run goes on. A message of
//! a real worker that fails these checks counts as that worker's failure: it is killed and
//! replaced, which counts toward `islands.max_restarts`. Messages from a worker already reaped
//! (samples left in the buffer) are dropped silently: their requests are sent again.
//!
//! # Stalls
//!
//! A worker that owes results and used no CPU time for a while, that produced none for far
//! longer than the epochs take, or that never said hello is killed and replaced like a crashed
//! worker (see [`crate::fabric::supervisor`]), and its islands are sent again, so the run ends
//! byte-identical.

use crate::fabric::error::FabricError;
use crate::fabric::ledger::{self, Answered, Delivery, Ledger, Refusal};
use crate::fabric::link::{Heard, Link, Opening, Origin, Spawn, Transport};
use crate::fabric::pool_error::PoolError;
use crate::fabric::supervisor::{Sender, Supervisor, WorkerCommand, RESULT_FACTOR, RESULT_FLOOR};
use crate::fabric::wire::{kind, Expect, IslandMsg};
use crate::search::islands::exec::Result as ExecResult;
use crate::search::islands::{Executor, Population};
use crate::search::population::GenerationStats;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tracing::{debug, error, info, trace, warn};

/// Discarded messages reported on stderr one by one; the rest are only counted.
const REPORTED_DISCARDS: u64 = 20;
/// Wake-up period for reaping children.
const TICK: Duration = Duration::from_millis(100);
/// How long a worker may stay unreachable before it is dropped (or the run fails).
const UNREACHABLE: Duration = Duration::from_secs(30);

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
    /// The transport (and, through it, who starts the workers).
    pub transport: Arc<dyn Transport>,
    /// Threads per worker process (its rayon pool); `None`: `RAYON_NUM_THREADS` when set,
    /// otherwise the cores shared out over the workers (at least 1 each), so that the workers
    /// of one run do not oversubscribe the machine.
    pub threads: Option<usize>,
}

/// What a pool counted, for `timing.json` and the benchmarks.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Figures {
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
    /// Threads of each worker process the pool starts (see [`Launch::threads`]).
    pub worker_threads: usize,
    /// Respawns performed.
    pub respawns: usize,
    /// Epoch requests delivered to workers (resends after a crash included).
    pub requests_sent: u64,
    /// Epoch results accepted (one per island and epoch).
    pub results_received: u64,
}

/// A message from a transport, with its sender as the transport says.
struct Incoming {
    origin: Origin,
    msg: IslandMsg,
}

impl Incoming {
    /// The sender's process id as the transport says, for the log.
    fn pid(&self) -> Option<u32> {
        match self.origin {
            Origin::Pid(p) => p,
            Origin::Slot(_) => None,
        }
    }
}

/// The pool: a transport's link, the ledger of each epoch and the supervisor of the workers.
#[derive(Debug)]
pub struct Pool {
    link: Box<dyn Link>,
    crew: Supervisor,
    expect: Expect,
    /// Longest request-to-result time seen.
    longest: Duration,
    figures: Figures,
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
    /// Opens the transport, starts `workers` processes (or, for external workers, waits up
    /// to `join_timeout` for `workers` of them to join, and then starts with those that did
    /// when there is at least one) and waits for every hello.
    pub fn start(
        launch: Launch,
        workers: usize,
        islands: usize,
        mask: u64,
        max_restarts: usize,
    ) -> Result<Pool, PoolError> {
        let opened = launch
            .transport
            .open(&Opening {
                prefix: &launch.prefix,
                run_id: launch.run_id,
                config: &launch.config,
                config_hash: &launch.config_hash,
                workers,
                islands,
            })
            .map_err(PoolError::Open)?;
        if opened.spawn == Spawn::Local && !launch.exe.is_file() {
            return Err(PoolError::NoWorkerExe(launch.exe));
        }
        let config_hash =
            u64::from_str_radix(&launch.config_hash, 16).map_err(PoolError::ConfigHash)?;
        let fault_kill = crate::fault::hook("KILL_WORKER").and_then(|v| {
            let (e, w) = v.split_once(':')?;
            Some((e.parse().ok()?, w.parse().ok()?))
        });
        let slots = if opened.spawn == Spawn::Local {
            workers
        } else {
            0
        };
        let command = WorkerCommand {
            exe: launch.exe,
            transport: opened.worker,
            label: launch.label,
            threads: worker_threads(launch.threads, workers),
            config: launch.config,
        };
        let crew = Supervisor::new(opened.spawn, command, max_restarts, slots, fault_kill);
        let expect = Expect {
            run_id: launch.run_id,
            config_hash,
            islands: islands as u32,
            workers: opened.max_slots as u32,
            mask,
        };
        Pool::begin(opened.link, crew, expect, workers)
    }

    /// Composes a pool of `link` and `crew`, starts the local workers and waits for
    /// `workers` of them (see [`Pool::start`]).
    fn begin(
        link: Box<dyn Link>,
        mut crew: Supervisor,
        expect: Expect,
        workers: usize,
    ) -> Result<Pool, PoolError> {
        crew.spawn_all()?;
        let mut pool = Pool {
            figures: Figures {
                worker_threads: crew.threads(),
                ..Figures::default()
            },
            link,
            crew,
            expect,
            longest: Duration::ZERO,
        };
        pool.await_workers(workers)?;
        Ok(pool)
    }

    /// Waits until `workers` workers are ready (local: every one), or, for external workers,
    /// until the join timeout with at least one.
    fn await_workers(&mut self, workers: usize) -> Result<(), PoolError> {
        let spawn = self.crew.spawn_kind();
        let t0 = Instant::now();
        let mut last_reap = Instant::now();
        let mut told = false;
        loop {
            let ready = self.crew.readiness();
            let have = ready.iter().filter(|r| **r).count();
            if have >= workers && (spawn != Spawn::Local || ready.iter().all(|r| *r)) {
                return Ok(());
            }
            if let Spawn::External { join_timeout } = spawn {
                if !told {
                    told = true;
                    info!(workers, "waiting for external workers to join");
                }
                if t0.elapsed() > join_timeout {
                    return started_short(have, workers, join_timeout);
                }
            }
            let heard = self.link.receive(TICK)?;
            if heard.is_none() || last_reap.elapsed() >= TICK {
                last_reap = Instant::now();
                self.tend(&vec![false; self.crew.len()])?;
            }
            if let Some(m) = heard.and_then(|h| self.hear(h)) {
                if let Some((k, m)) = self.accept(&m)? {
                    self.discard(
                        None,
                        format!(
                        "an epoch result (epoch {}, island {}) from worker {k} before any request",
                        m.epoch, m.island
                    ),
                    );
                }
            }
        }
    }

    /// What the pool counted so far.
    pub fn figures(&self) -> Figures {
        Figures {
            stalls: self.crew.stalls,
            lost: self.crew.lost,
            joined: self.crew.joined,
            respawns: self.crew.respawns,
            ..self.figures
        }
    }

    /// Peak resident memory (VmHWM, KiB) of each live worker process, from /proc.
    pub fn worker_peak_kib(&self) -> Vec<Option<u64>> {
        self.crew.worker_peak_kib()
    }

    /// Tells every worker to stop, waits a little, then kills and reaps what is left.
    pub fn shutdown(&mut self) {
        let ids = (self.expect.run_id, self.expect.config_hash);
        self.crew.shutdown(self.link.as_mut(), ids);
    }

    /// The no-result bound of a worker that owes results (see [`crate::fabric::supervisor`]).
    fn result_bound(&self) -> Duration {
        RESULT_FLOOR.max(self.longest * RESULT_FACTOR)
    }

    /// Kills the workers that stalled, reaps the dead and respawns them.
    fn tend(&mut self, owes: &[bool]) -> Result<(), PoolError> {
        let bound = self.result_bound();
        self.crew.watch(self.link.as_mut(), owes, bound);
        self.crew.reap(self.link.as_mut())?;
        Ok(())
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
                if let Err(e) = self.crew.join(self.link.as_mut(), peer, pid, &host, slot) {
                    self.discard(None, e.to_string());
                }
                None
            }
            Heard::Lost { slot, why } => {
                self.crew.lost_peer(self.link.as_mut(), slot, &why);
                None
            }
        }
    }

    /// Handles a hello or error of one of our workers; returns the sending worker and the
    /// message if it is a valid epoch result. Discards everything else (see the module doc).
    fn accept(&mut self, r: &Incoming) -> Result<Option<(usize, IslandMsg)>, PoolError> {
        let m = &r.msg;
        let k = match self.crew.sender(r.origin) {
            Sender::Worker(k) => k,
            Sender::Former => {
                trace!(
                    sender_pid = r.pid(),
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
        if let Err(e) = ledger::check(m, k, &self.expect) {
            self.discard(r.pid(), e.to_string());
            self.crew
                .kill(self.link.as_mut(), k, "sent an invalid message");
            return Ok(None);
        }
        match m.kind {
            kind::HELLO => {
                self.crew.hello(k, r.pid());
                Ok(None)
            }
            kind::ERROR => {
                error!(worker = k, error = %m.text(), "worker reported an error");
                Err(PoolError::Reported {
                    slot: m.worker,
                    text: m.text(),
                })
            }
            _ => Ok(Some((k, *m))),
        }
    }

    /// Counts a discarded message and reports it (the first few one by one); `sender_pid` is
    /// the sender by the transport, for the log.
    fn discard(&mut self, sender_pid: Option<u32>, what: String) {
        let n = &mut self.figures.invalid_messages;
        *n += 1;
        warn!(sender_pid, discarded = *n, "discarded {what}");
        if *n <= REPORTED_DISCARDS {
            eprintln!("ridega: discarded {what}");
        }
        if *n == REPORTED_DISCARDS {
            eprintln!("ridega: further discarded messages are only counted (timing.json)");
        }
    }

    /// Hands out every request neither delivered nor answered to a ready worker. A worker
    /// that was just respawned may not be reachable for a moment: the rest of the pass waits
    /// for the next wake-up, for a bounded time.
    fn deliver(&mut self, ledger: &mut Ledger) -> Result<(), PoolError> {
        let deadline = self.result_bound();
        for d in ledger.plan(&self.crew.readiness()) {
            match self.link.send(d.slot, ledger.request(&d), deadline) {
                Ok(()) => {
                    ledger.delivered(&d, Instant::now());
                    self.figures.requests_sent += 1;
                }
                Err(FabricError::Terminated) => return Err(FabricError::Terminated.into()),
                Err(e) => match self.unreachable(ledger, &d, e)? {
                    true => continue,
                    false => break,
                },
            }
        }
        Ok(())
    }

    /// A delivery failed with `e`: drops a worker on the network unreachable for
    /// [`UNREACHABLE`] (true: go on with the pass) and fails the run for a local one;
    /// otherwise the pass ends (false).
    fn unreachable(
        &mut self,
        ledger: &mut Ledger,
        d: &Delivery,
        e: FabricError,
    ) -> Result<bool, PoolError> {
        let k = d.slot;
        let since = ledger.unreachable(k, Instant::now());
        debug!(worker = k, error = %e, "worker not reachable yet; retrying");
        if since <= UNREACHABLE {
            return Ok(false);
        }
        error!(worker = k, error = %e, "worker unreachable for 30 s");
        if self.crew.has_child(k) {
            return Err(PoolError::Unreachable { slot: k, source: e });
        }
        self.crew
            .lose(self.link.as_mut(), k, &format!("unreachable for 30 s: {e}"));
        Ok(true)
    }

    /// Takes what a worker sent during an epoch: a valid epoch result goes to the ledger;
    /// anything else, or a worker gone since, sends what the gone owed out again.
    fn take(&mut self, ledger: &mut Ledger, r: Option<Incoming>) -> Result<(), PoolError> {
        let taken = match r {
            Some(r) => self.accept(&r)?.map(|(k, m)| (k, m, r.pid())),
            None => None,
        };
        let Some((k, m, pid)) = taken else {
            // A worker dead, lost or killed since: what it owed goes out again.
            let crew = &self.crew;
            ledger.release(|k| crew.is_ready(k));
            return Ok(());
        };
        let now = Instant::now();
        match ledger.accept(k, &m, now) {
            Ok(took) => {
                let f = &mut self.figures;
                f.results_received += 1;
                f.eval_nanos += m.eval_nanos;
                f.kernel_nanos += m.kernel_nanos;
                self.longest = self.longest.max(took);
                self.crew.answered(k, now);
            }
            Err(refusal) => self.refuse(pid, k, &refusal),
        }
        Ok(())
    }

    /// Discards an epoch result the ledger refused; replaces its sender when the result was
    /// its fault.
    fn refuse(&mut self, pid: Option<u32>, k: usize, refusal: &Refusal) {
        self.discard(pid, refusal.to_string());
        if refusal.blames_sender() {
            self.crew.kill(
                self.link.as_mut(),
                k,
                "answered a request with a result that does not continue it",
            );
        }
    }

    /// Runs one epoch (see [`Executor::run_epoch`]).
    fn epoch(
        &mut self,
        epoch: u32,
        islands: &[Population],
        generations: usize,
    ) -> Result<Vec<Answered>, PoolError> {
        let ids = (self.expect.run_id, self.expect.config_hash);
        let mut ledger = Ledger::new(epoch, islands, ids, generations, Instant::now());
        let mut first = true;
        let mut last_reap = Instant::now();
        while !ledger.done() {
            self.deliver(&mut ledger)?;
            self.crew.check_left()?;
            if first {
                first = false;
                self.crew.inject_fault(epoch);
            }
            let heard = self.link.receive(TICK)?;
            // Reap on every quiet wake-up, and at least every tick while messages keep coming.
            if heard.is_none() || last_reap.elapsed() >= TICK {
                last_reap = Instant::now();
                self.tend(&ledger.owes(self.crew.len()))?;
            }
            let r = heard.and_then(|h| self.hear(h));
            self.take(&mut ledger, r)?;
        }
        Ok(ledger.into_results())
    }
}

/// The end of the wait for external workers at the join timeout: the run starts with those
/// that joined, or fails when none did.
fn started_short(have: usize, workers: usize, join_timeout: Duration) -> Result<(), PoolError> {
    if have == 0 {
        error!(workers, "no external worker joined in time");
        return Err(PoolError::NoneJoined {
            workers,
            join_timeout,
        });
    }
    // Placement never changes a bit: the run starts with the workers it has, and those that
    // join later are given work at once.
    warn!(have, workers, "starting with the workers that joined");
    eprintln!(
        "ridega: {have} of islands.workers = {workers} workers joined within {join_timeout:.0?} \
         (islands.join_timeout); starting with them, the others are given work when they join"
    );
    Ok(())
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
        Ok(self.epoch(epoch, &islands, generations)?)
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

#[cfg(test)]
mod tests;
