//! The worker's end of the protocol (the coordinator's end is [`crate::fabric::pool`]): load and
//! verify the run's config, say hello, then serve epoch requests until told to shut down, the
//! coordinator disappears, or SIGINT/SIGTERM arrives.
//!
//! A worker keeps no state between requests: each request carries an island's whole state, the
//! reply carries it back after the epoch. So any worker can serve any epoch, a respawned worker
//! needs nothing but the request again, and the results cannot depend on placement.
//!
//! Only the coordinator that started it gives orders: a request or shutdown whose sender (by
//! the transport's process id, see [`crate::fabric::Received`]) is not its parent is ignored
//! with a line on stderr.

use crate::config::ValidConfig;
use crate::fabric::convert::{from_msg, to_msg};
use crate::fabric::wire::{kind, Expect, IslandMsg};
use crate::fabric::{FabricError, WorkerFabric};
use crate::objective::Objective;
use crate::optimize::DesignProblem;
use crate::search::encoding::Encoding;
use crate::search::islands::run_epochs;
use crate::search::operators::check_state;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use tracing::{debug, info, warn};

/// What a worker is told on its command line.
#[derive(Debug, Clone)]
pub struct Assignment {
    /// The run's iceoryx2 prefix.
    pub prefix: String,
    /// This worker's index.
    pub worker: usize,
    /// Number of workers of the run.
    pub workers: usize,
    /// The run id (hex).
    pub run_id: String,
    /// The resolved config of the run.
    pub config: PathBuf,
    /// The hash the config must have (hex).
    pub config_hash: String,
    /// The coordinator's process id (the worker dies with it); the parent when `None`.
    pub parent_pid: Option<u32>,
}

/// Why a worker stopped.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// Before the hello: the config cannot be loaded or verified, or an argument is bad. Exit
    /// code 2: the coordinator does not respawn such a worker (it would fail the same way).
    #[error("{0}")]
    Load(String),
    /// After the hello: the transport failed. Exit code 1.
    #[error("{0}")]
    Serve(#[from] FabricError),
}

impl ServeError {
    /// The worker's exit code for this error.
    pub fn exit_code(&self) -> u8 {
        match self {
            ServeError::Load(_) => 2,
            ServeError::Serve(_) => 1,
        }
    }
}

/// What a worker needs before it says hello: the run's config, verified against its hash.
#[derive(Debug)]
pub struct Loaded {
    cfg: ValidConfig,
    enc: Encoding,
    objective: Objective,
    ids: (u64, u64),
    expect: Expect,
}

fn hex(flag: &str, h: &str) -> Result<u64, ServeError> {
    u64::from_str_radix(h, 16)
        .map_err(|e| ServeError::Load(format!("{flag} {h}: not a hex id ({e})")))
}

/// Loads and verifies the config; every failure here is [`ServeError::Load`].
pub fn load(a: &Assignment) -> Result<Loaded, ServeError> {
    let load = |e: crate::config::ConfigError| ServeError::Load(e.to_string());
    let cfg = ValidConfig::load(&a.config, &[]).map_err(load)?;
    let hash = cfg.hash();
    if hash != a.config_hash {
        return Err(ServeError::Load(format!(
            "config {} hashes to {hash}, the coordinator expects {}",
            a.config.display(),
            a.config_hash
        )));
    }
    let run_id = hex("--run-id", &a.run_id)?;
    hex("--config-hash", &a.config_hash)?;
    info!(
        worker = a.worker,
        config = %a.config.display(),
        config_hash = %hash,
        "config loaded and verified"
    );
    Loaded::new(cfg, run_id, a.workers)
}

impl Loaded {
    /// What a worker of run `run_id` (of at most `workers` workers) needs to serve: the
    /// encoding, the objective prepared once (roads sampled, matrices built), the message
    /// checks.
    pub fn new(cfg: ValidConfig, run_id: u64, workers: usize) -> Result<Loaded, ServeError> {
        let load = |e: crate::config::ConfigError| ServeError::Load(e.to_string());
        let enc = cfg.encoding().map_err(load)?.clone();
        let islands = cfg.islands.as_ref().map(|i| i.count).unwrap_or(1);
        let objective = Objective::new(&cfg).map_err(|e| ServeError::Load(e.to_string()))?;
        let config_hash = hex("config hash", cfg.hash())?;
        let expect = Expect {
            run_id,
            config_hash,
            islands: islands as u32,
            workers: workers as u32,
            mask: enc.mask(),
        };
        Ok(Loaded {
            cfg,
            enc,
            objective,
            ids: (run_id, config_hash),
            expect,
        })
    }

    /// A message of this worker (`worker` = the slot the coordinator addressed).
    fn message(&self, kind: u32, worker: u32) -> IslandMsg {
        let mut m = IslandMsg::new(kind);
        m.run_id = self.ids.0;
        m.config_hash = self.ids.1;
        m.worker = worker;
        m
    }

    /// The answer to a request, whatever the transport: an ERROR naming what is wrong with an
    /// invalid message, a SHUTDOWN echoed, or the island after its epoch (the whole of a
    /// worker's work: it keeps nothing between requests).
    pub fn answer(&self, msg: &IslandMsg) -> IslandMsg {
        self.answer_all(std::slice::from_ref(msg))
            .pop()
            .unwrap_or_else(|| self.message(kind::ERROR, msg.worker))
    }

    /// The answers to several requests, one each, in order. The valid epoch requests with the
    /// same epoch and generation count are stepped together ([`run_epochs`]: every island
    /// breeds from its own stream, then the union of their new designs is evaluated in full
    /// batches), so each island's result is the one [`Self::answer`] alone gives, bit for bit.
    pub fn answer_all(&self, msgs: &[IslandMsg]) -> Vec<IslandMsg> {
        let mut replies: Vec<Option<IslandMsg>> = vec![None; msgs.len()];
        // (request index, island state) of the requests to run, grouped by (epoch, generations).
        let mut groups: Vec<((u32, u32), Group)> = Vec::new();
        for (i, msg) in msgs.iter().enumerate() {
            if msg.kind != kind::EPOCH_REQUEST
                || msg
                    .validate(&self.expect, &[kind::EPOCH_REQUEST, kind::SHUTDOWN])
                    .is_err()
            {
                replies[i] = Some(self.check(msg));
                continue;
            }
            let (state, _) = from_msg(msg);
            if let Err(e) = check_state(&state, self.enc.fields().len()) {
                warn!(worker = msg.worker, error = %e, "rejected a request; answering with an error");
                let mut m = self.message(kind::ERROR, msg.worker);
                m.set_text(&e.to_string());
                replies[i] = Some(m);
                continue;
            }
            let key = (msg.epoch, msg.generations);
            match groups.iter_mut().find(|(k, _)| *k == key) {
                Some((_, g)) => g.push((i, state)),
                None => groups.push((key, vec![(i, state)])),
            }
        }
        let problem = DesignProblem {
            objective: &self.objective,
            encoding: &self.enc,
        };
        for ((epoch, generations), group) in groups {
            let (index, mut states): (Vec<usize>, Vec<_>) = group.into_iter().unzip();
            let ops: Vec<_> = states
                .iter()
                .map(|s| self.cfg.island_operators(s.index))
                .collect();
            let t0 = Instant::now();
            let k0 = self.objective.kernel_nanos();
            let stats = run_epochs(&problem, &self.enc, &ops, &mut states, generations as usize);
            let wall = t0.elapsed().as_nanos() as u64;
            let kernel = self.objective.kernel_nanos() - k0;
            // The batch's times shared out over its islands (the first takes the remainder),
            // so that the pool's sums are the worker's.
            let n = states.len() as u64;
            for (j, ((&i, state), st)) in index.iter().zip(&states).zip(&stats).enumerate() {
                let msg = &msgs[i];
                let mut reply = to_msg(
                    state,
                    kind::EPOCH_RESULT,
                    self.ids,
                    msg.worker as usize,
                    epoch,
                    generations as usize,
                    st,
                );
                reply.initial = msg.initial;
                let first = u64::from(j == 0);
                reply.eval_nanos = wall / n + first * (wall % n);
                reply.kernel_nanos = kernel / n + first * (kernel % n);
                replies[i] = Some(reply);
            }
            debug!(
                epoch,
                islands = n,
                generations,
                elapsed = ?t0.elapsed(),
                "epoch served"
            );
        }
        replies
            .into_iter()
            .map(|r| r.unwrap_or_else(|| IslandMsg::new(kind::ERROR)))
            .collect()
    }

    /// The answer to a message that is not a valid epoch request: an ERROR naming what is
    /// wrong, or a SHUTDOWN or HELLO echoed (a HELLO is how the Zenoh coordinator probes a
    /// worker whose liveliness token appeared: only the holder of the run's secret can answer
    /// it, see `fabric::zenoh`).
    fn check(&self, msg: &IslandMsg) -> IslandMsg {
        if let Err(e) = msg.validate(
            &self.expect,
            &[kind::EPOCH_REQUEST, kind::SHUTDOWN, kind::HELLO],
        ) {
            warn!(worker = msg.worker, kind = msg.kind, error = %e, "rejected an invalid message; answering with an error");
            let mut m = self.message(
                kind::ERROR,
                msg.worker.min(self.expect.workers.saturating_sub(1)),
            );
            m.set_text(&e.to_string());
            return m;
        }
        self.message(msg.kind, msg.worker)
    }
}

/// Requests stepped together: each one's index among the messages and its island.
type Group = Vec<(usize, crate::search::islands::Population)>;

/// How long a worker that holds fewer requests than a request's `batch` says waits for the
/// rest before it starts on what it has (the coordinator sends them back to back).
pub(crate) const GATHER: Duration = Duration::from_millis(50);

/// Serves epoch requests until shutdown; `Ok` on a shutdown, a lost coordinator or a signal.
pub fn serve(a: &Assignment, l: &Loaded) -> Result<(), ServeError> {
    let ids = l.ids;
    let fabric = WorkerFabric::open(&a.prefix, a.worker)?;
    if crate::fault::hook("WORKER_NO_HELLO").as_deref() == Some(a.worker.to_string().as_str()) {
        // Fault injection for the stall tests: alive, but never says hello.
        warn!(worker = a.worker, "fault injection: never saying hello");
        while !crate::fabric::lifetime::parent_gone(a.parent_pid) {
            std::thread::sleep(Duration::from_millis(200));
        }
        return Ok(());
    }
    let mut hello = IslandMsg::new(kind::HELLO);
    hello.run_id = ids.0;
    hello.config_hash = ids.1;
    hello.worker = a.worker as u32;
    fabric.send(&hello)?;
    debug!(worker = a.worker, "said hello");
    let fault_exit: Option<u8> = crate::fault::hook("WORKER_EXIT").and_then(|v| v.parse().ok());
    // Only the coordinator that started us may give orders: a message counts only when the
    // transport says it comes from our parent process (see `Received::sender_pid`).
    let coordinator = a
        .parent_pid
        .unwrap_or_else(std::os::unix::process::parent_id);
    let mut ignored = 0u64;
    loop {
        let msg = match fabric.receive(Duration::from_millis(500)) {
            Ok(Some(r)) if r.sender_pid == Some(coordinator) => r.msg,
            Ok(Some(r)) => {
                ignore(a.worker, coordinator, &r, &mut ignored);
                continue;
            }
            Ok(None) => {
                // The coordinator is our parent; if it is gone we are orphaned: stop.
                if crate::fabric::lifetime::parent_gone(a.parent_pid) {
                    info!(worker = a.worker, "the coordinator is gone; stopping");
                    return Ok(());
                }
                continue;
            }
            Err(FabricError::Terminated) => {
                info!(worker = a.worker, "termination requested; stopping");
                return Ok(());
            }
            Err(e) => return Err(e.into()),
        };
        if msg.kind == kind::SHUTDOWN && msg.validate(&l.expect, &[kind::SHUTDOWN]).is_ok() {
            info!(worker = a.worker, "shutdown received");
            return Ok(());
        }
        if let Some(code) = fault_exit {
            // Fault injection for the crash-recovery tests: die on the first request.
            warn!(
                worker = a.worker,
                code, "fault injection: exiting on the first request"
            );
            std::process::exit(i32::from(code));
        }
        let (batch, shutdown) = gather(&fabric, msg, (a.worker, coordinator), &mut ignored)?;
        for mut reply in l.answer_all(&batch) {
            reply.worker = a.worker as u32;
            fabric.send(&reply)?;
        }
        if let Some(m) = shutdown {
            if m.validate(&l.expect, &[kind::SHUTDOWN]).is_ok() {
                info!(worker = a.worker, "shutdown received");
                return Ok(());
            }
        }
    }
}

/// A message not from the coordinator: logged, counted, and the first 20 reported on stderr.
fn ignore(worker: usize, coordinator: u32, r: &crate::fabric::Received, ignored: &mut u64) {
    *ignored += 1;
    warn!(
        worker,
        sender_pid = r.sender_pid,
        kind = r.msg.kind,
        coordinator,
        ignored = *ignored,
        "ignored a message not from the coordinator"
    );
    if *ignored <= 20 {
        let who = r
            .sender_pid
            .map_or("an unknown process".to_string(), |p| format!("process {p}"));
        eprintln!(
            "ridega-worker {worker}: ignored a message (kind {}) from {who}, not the coordinator (pid {coordinator})",
            r.msg.kind
        );
    }
}

/// The requests to step together, starting from `first`: when `first` says the coordinator
/// sent this worker more requests of its epoch in the same pass (`batch`), the rest are waited
/// for, up to [`GATHER`] after the last one arrived. Anything else from the coordinator that
/// arrives meanwhile joins the batch (it is answered in turn), except a shutdown, which is
/// returned to act on after the batch is answered; messages of other processes are ignored
/// and reported as in the main loop.
fn gather(
    fabric: &WorkerFabric,
    first: IslandMsg,
    (worker, coordinator): (usize, u32),
    ignored: &mut u64,
) -> Result<(Vec<IslandMsg>, Option<IslandMsg>), ServeError> {
    let want = first.batch.max(1) as usize;
    let epoch = first.epoch;
    let mut batch = vec![first];
    let mut last = Instant::now();
    let held = |b: &[IslandMsg]| {
        b.iter()
            .filter(|m| m.kind == kind::EPOCH_REQUEST && m.epoch == epoch)
            .count()
    };
    while held(&batch) < want {
        let left = GATHER.saturating_sub(last.elapsed());
        if left.is_zero() {
            debug!(held = held(&batch), want, "stepping a partial batch");
            break;
        }
        match fabric.receive(left) {
            Ok(Some(r)) if r.sender_pid == Some(coordinator) => {
                if r.msg.kind == kind::SHUTDOWN {
                    return Ok((batch, Some(r.msg)));
                }
                batch.push(r.msg);
                last = Instant::now();
            }
            Ok(Some(r)) => ignore(worker, coordinator, &r, ignored),
            Ok(None) => {}
            Err(FabricError::Terminated) => return Ok((batch, None)),
            Err(e) => return Err(e.into()),
        }
    }
    Ok((batch, None))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    /// A worker's requests answered together (islands stepped as one, their designs in shared
    /// batches) give every island the reply it gets answered alone, bit for bit, and an invalid
    /// request among them still gets its error, in its place.
    #[test]
    fn requests_answered_together_equal_requests_answered_alone() {
        let text = include_str!("../../../configs/smoke.toml");
        let sets: Vec<String> = [
            "islands.count=3",
            "islands.workers=1",
            "ga.population=12",
            "simulation.window=0.2",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        let cfg = Config::parse_with_sets(text, "smoke.toml", &sets)
            .expect("parses")
            .validate()
            .expect("valid");
        let state = cfg.initial_state().expect("state");
        let loaded = Loaded::new(cfg, 7, 1).expect("loads");
        let ids = loaded.ids;
        let mut requests: Vec<IslandMsg> = state
            .islands
            .iter()
            .map(|s| to_msg(s, kind::EPOCH_REQUEST, ids, 0, 0, 3, &[]))
            .collect();
        for r in &mut requests {
            r.batch = 4;
        }
        let mut bad = requests[1];
        bad.run_id ^= 1;
        requests.insert(2, bad);
        let together = loaded.answer_all(&requests);
        assert_eq!(together.len(), 4);
        assert_eq!(
            together[2].kind,
            kind::ERROR,
            "the bad request's error, in its place"
        );
        for (i, r) in requests.iter().enumerate().filter(|(i, _)| *i != 2) {
            let alone = loaded.answer(r);
            let t = &together[i];
            assert_eq!(t.kind, kind::EPOCH_RESULT);
            let strip = |m: &IslandMsg| {
                let mut m = *m;
                (m.eval_nanos, m.kernel_nanos) = (0, 0);
                m.to_bytes()
            };
            assert_eq!(strip(t), strip(&alone), "island {}", r.island);
        }
    }
}
