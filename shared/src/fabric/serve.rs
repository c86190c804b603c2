//! The worker's end of the protocol (the coordinator's end is [`crate::fabric::pool`]), over
//! any transport ([`crate::fabric::endpoint::Endpoint`]): with the run's config loaded and
//! verified ([`Loaded`]), say hello, then serve epoch requests ([`serve`]) until told to shut
//! down, the coordinator disappears, or SIGINT/SIGTERM arrives.
//!
//! A worker keeps no state between requests: each request carries an island's whole state, the
//! reply carries it back after the epoch. So any worker can serve any epoch, a respawned worker
//! needs nothing but the request again, and the results cannot depend on placement.
//!
//! Only the coordinator gives orders: a message the transport does not vouch for as the
//! coordinator's (over iceoryx2: sent by another process than the worker's parent; over Zenoh:
//! not sealed under the run's secret, or replayed) is ignored with a line on stderr.

use crate::config::{ConfigError, ValidConfig};
use crate::error::BadInput;
use crate::fabric::convert::{from_msg, to_msg};
use crate::fabric::endpoint::{Endpoint, Incoming, Refusal};
use crate::fabric::error::FabricError;
use crate::fabric::wire::{kind, Expect, IslandMsg};
use crate::objective::Objective;
use crate::optimize::DesignProblem;
use crate::search::encoding::Encoding;
use crate::search::islands::run_epochs;
use crate::search::operators::check_state;
use std::time::{Duration, Instant};
use tracing::{debug, info, warn};

/// Why a worker stopped.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// Before the hello: the run's config cannot be loaded or is not valid. Exit code 2.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Before the hello: the config does not verify, an argument or the secret is bad, or no
    /// coordinator takes the worker; what is wrong, and the error under it. Exit code 2: the
    /// coordinator does not respawn such a worker (it would fail the same way).
    #[error("{what}")]
    Load {
        /// What is wrong.
        what: String,
        /// The error under it.
        #[source]
        source: Option<Box<dyn std::error::Error + Send + Sync>>,
    },
    /// The transport failed (after the hello, or opening it). Exit code 1.
    #[error(transparent)]
    Serve(#[from] FabricError),
}

impl ServeError {
    /// A worker that cannot start: what is wrong.
    pub fn load(what: impl Into<String>) -> ServeError {
        ServeError::Load {
            what: what.into(),
            source: None,
        }
    }

    /// A worker that cannot start: what is wrong, and the error under it.
    pub fn load_from(
        what: impl Into<String>,
        source: impl Into<Box<dyn std::error::Error + Send + Sync>>,
    ) -> ServeError {
        ServeError::Load {
            what: what.into(),
            source: Some(source.into()),
        }
    }

    /// The worker's exit code for this error.
    pub fn exit_code(&self) -> u8 {
        if self.is_bad_input() {
            2
        } else {
            1
        }
    }
}

impl BadInput for ServeError {
    fn is_bad_input(&self) -> bool {
        matches!(self, ServeError::Config(_) | ServeError::Load { .. })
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

pub(crate) fn hex(flag: &str, h: &str) -> Result<u64, ServeError> {
    u64::from_str_radix(h, 16)
        .map_err(|e| ServeError::load(format!("{flag} {h}: not a hex id ({e})")))
}

impl Loaded {
    /// What a worker of run `run_id` (of at most `workers` workers) needs to serve: the
    /// encoding, the objective prepared once (roads sampled, matrices built), the message
    /// checks.
    pub fn new(cfg: ValidConfig, run_id: u64, workers: usize) -> Result<Loaded, ServeError> {
        let enc = cfg.encoding()?.clone();
        let islands = cfg.islands().map(|i| i.count).unwrap_or(1);
        let objective = Objective::new(&cfg)?;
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

    /// This worker's hello (worker `worker`).
    pub fn hello(&self, worker: usize) -> IslandMsg {
        self.message(kind::HELLO, worker as u32)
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
const GATHER: Duration = Duration::from_millis(50);

/// Why the serve loop stops (each is a clean stop: exit code 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Stop {
    /// A valid shutdown from the coordinator.
    Shutdown,
    /// The coordinator is gone.
    CoordinatorGone,
    /// SIGINT or SIGTERM.
    Terminated,
}

/// What a worker serves: its transport, its config, and the count of messages it ignored.
struct Server<'a, E: Endpoint> {
    endpoint: &'a mut E,
    loaded: &'a Loaded,
    worker: Option<usize>,
    ignored: u64,
}

/// The requests to step together and a shutdown that arrived while they were gathered.
struct Gathered<T> {
    batch: Vec<(T, IslandMsg)>,
    shutdown: Option<(T, IslandMsg)>,
}

/// Serves the coordinator over `endpoint` until a shutdown, a lost coordinator or a signal
/// (all `Ok`); a failure of the transport is [`ServeError::Serve`]. `worker` is this worker's
/// index when the coordinator started it (`--worker K`). Every request is validated and
/// answered in turn ([`Loaded::answer_all`]), the requests of one epoch gathered into a batch
/// first; what the transport does not believe is ignored, counted and reported.
///
/// Fault hooks (armed only in the test-only binaries): `WORKER_NO_HELLO=K` keeps worker `K`
/// alive but silent until its coordinator is gone; `WORKER_EXIT=CODE` exits with `CODE` on
/// the first epoch request.
pub fn serve<E: Endpoint>(
    endpoint: &mut E,
    loaded: &Loaded,
    worker: Option<usize>,
) -> Result<(), ServeError> {
    let mut server = Server {
        endpoint,
        loaded,
        worker,
        ignored: 0,
    };
    if worker.is_some_and(|k| crate::fault::hook("WORKER_NO_HELLO") == Some(k.to_string())) {
        // Fault injection for the stall tests: alive, but never says hello.
        warn!(worker, "fault injection: never saying hello");
        while !server.endpoint.coordinator_gone() {
            std::thread::sleep(Duration::from_millis(200));
        }
        return Ok(());
    }
    server.endpoint.hello()?;
    let fault_exit: Option<u8> = crate::fault::hook("WORKER_EXIT").and_then(|v| v.parse().ok());
    let stop = server.run(fault_exit)?;
    match stop {
        Stop::Shutdown => info!(worker, "shutdown received"),
        Stop::CoordinatorGone => info!(worker, "the coordinator is gone; stopping"),
        Stop::Terminated => info!(worker, "termination requested; stopping"),
    }
    Ok(())
}

impl<E: Endpoint> Server<'_, E> {
    /// The loop: the next request, the rest of its batch, the answers; until a stop.
    fn run(&mut self, fault_exit: Option<u8>) -> Result<Stop, FabricError> {
        loop {
            let (ticket, msg) = match self.next(E::POLL) {
                Ok(Some(r)) => r,
                Ok(None) if self.endpoint.coordinator_gone() => return Ok(Stop::CoordinatorGone),
                Ok(None) => continue,
                Err(FabricError::Terminated) => return Ok(Stop::Terminated),
                Err(e) => return Err(e),
            };
            if self.is_shutdown(&msg) {
                self.shutdown(ticket, &msg)?;
                return Ok(Stop::Shutdown);
            }
            if let Some(code) = fault_exit.filter(|_| msg.kind == kind::EPOCH_REQUEST) {
                // Fault injection for the crash-recovery tests: die on the first request.
                warn!(
                    worker = self.worker,
                    code, "fault injection: exiting on the first request"
                );
                std::process::exit(i32::from(code));
            }
            let Gathered { batch, shutdown } = self.gather(ticket, msg)?;
            let msgs: Vec<IslandMsg> = batch.iter().map(|(_, m)| *m).collect();
            for ((ticket, _), reply) in batch.into_iter().zip(self.loaded.answer_all(&msgs)) {
                self.endpoint.answer(ticket, reply)?;
            }
            if let Some((ticket, msg)) = shutdown {
                if self.shutdown(ticket, &msg)? {
                    return Ok(Stop::Shutdown);
                }
            }
        }
    }

    /// The next request from the coordinator within `timeout`; anything else heard meanwhile
    /// is ignored (and the wait goes on for what is left of `timeout`).
    fn next(&mut self, timeout: Duration) -> Result<Option<(E::Ticket, IslandMsg)>, FabricError> {
        let t0 = Instant::now();
        loop {
            match self
                .endpoint
                .receive(timeout.saturating_sub(t0.elapsed()))?
            {
                Some(Incoming::Request { ticket, msg }) => return Ok(Some((ticket, *msg))),
                Some(Incoming::Refused(r)) => self.ignore(&r),
                None => return Ok(None),
            }
            if t0.elapsed() >= timeout {
                return Ok(None);
            }
        }
    }

    /// A refusal: logged, counted, and the first [`Endpoint::REPORTED`] reported on stderr.
    fn ignore(&mut self, r: &Refusal) {
        self.ignored += 1;
        warn!(
            worker = self.worker,
            ignored = self.ignored,
            report = %r.report,
            "ignored a message not from the coordinator"
        );
        if self.ignored <= E::REPORTED {
            eprintln!("{}", r.report);
        }
    }

    fn is_shutdown(&self, msg: &IslandMsg) -> bool {
        msg.kind == kind::SHUTDOWN && msg.validate(&self.loaded.expect, &[kind::SHUTDOWN]).is_ok()
    }

    /// Answers a shutdown when the transport answers shutdowns (an echo, or the error of an
    /// invalid one); says whether it is valid, i.e. whether the worker stops.
    fn shutdown(&mut self, ticket: E::Ticket, msg: &IslandMsg) -> Result<bool, FabricError> {
        if E::ANSWERS_SHUTDOWN {
            self.endpoint.answer(ticket, self.loaded.answer(msg))?;
        }
        Ok(self.is_shutdown(msg))
    }

    /// The requests to step together, starting from `first`: when `first` is an epoch request
    /// that says the coordinator sent this worker more requests of its epoch in the same pass
    /// (`batch`), the rest are waited for, up to [`GATHER`] after the last one arrived.
    /// Anything else from the coordinator that arrives meanwhile joins the batch (it is
    /// answered in turn), except a shutdown, which ends the gathering and is returned to act
    /// on after the batch is answered; what the transport does not believe is ignored.
    fn gather(
        &mut self,
        ticket: E::Ticket,
        first: IslandMsg,
    ) -> Result<Gathered<E::Ticket>, FabricError> {
        let (want, epoch) = (first.batch.max(1) as usize, first.epoch);
        let gathers = first.kind == kind::EPOCH_REQUEST;
        let mut batch = vec![(ticket, first)];
        let held = |b: &[(E::Ticket, IslandMsg)]| {
            b.iter()
                .filter(|(_, m)| m.kind == kind::EPOCH_REQUEST && m.epoch == epoch)
                .count()
        };
        let mut last = Instant::now();
        while gathers && held(&batch) < want {
            let left = GATHER.saturating_sub(last.elapsed());
            if left.is_zero() {
                debug!(held = held(&batch), want, "stepping a partial batch");
                break;
            }
            match self.next(left) {
                Ok(Some((ticket, msg))) if msg.kind == kind::SHUTDOWN => {
                    return Ok(Gathered {
                        batch,
                        shutdown: Some((ticket, msg)),
                    });
                }
                Ok(Some(request)) => {
                    batch.push(request);
                    last = Instant::now();
                }
                Ok(None) => {}
                Err(FabricError::Terminated) => break,
                Err(e) => return Err(e),
            }
        }
        Ok(Gathered {
            batch,
            shutdown: None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use std::collections::VecDeque;

    /// A worker of a 3-island smoke run and the islands' first requests, each saying the
    /// coordinator sent `batch` in the pass.
    fn three_islands(batch: u32) -> (Loaded, Vec<IslandMsg>) {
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
            r.batch = batch;
        }
        (loaded, requests)
    }

    /// An in-memory transport: what it hears, in order (a ticket is the message's place), and
    /// what the worker answered. Its coordinator is gone once everything was heard.
    /// `ANSWERS`: whether it answers shutdowns (as Zenoh) or not (as iceoryx2).
    #[derive(Default)]
    struct Script<const ANSWERS: bool> {
        heard: VecDeque<Incoming<usize>>,
        next_ticket: usize,
        hellos: usize,
        answers: Vec<(usize, IslandMsg)>,
    }

    impl<const ANSWERS: bool> Script<ANSWERS> {
        fn request(mut self, msg: IslandMsg) -> Self {
            let ticket = self.next_ticket;
            self.next_ticket += 1;
            self.heard.push_back(Incoming::Request {
                ticket,
                msg: Box::new(msg),
            });
            self
        }

        fn refusal(mut self, report: &str) -> Self {
            self.next_ticket += 1;
            self.heard.push_back(Incoming::Refused(Refusal {
                report: report.into(),
            }));
            self
        }

        fn kinds(&self) -> Vec<(usize, u32)> {
            self.answers.iter().map(|(t, m)| (*t, m.kind)).collect()
        }
    }

    impl<const ANSWERS: bool> Endpoint for Script<ANSWERS> {
        type Ticket = usize;
        const POLL: Duration = Duration::from_millis(5);
        const ANSWERS_SHUTDOWN: bool = ANSWERS;

        fn hello(&mut self) -> Result<(), FabricError> {
            self.hellos += 1;
            Ok(())
        }

        fn receive(&mut self, timeout: Duration) -> Result<Option<Incoming<usize>>, FabricError> {
            let next = self.heard.pop_front();
            if next.is_none() {
                std::thread::sleep(timeout);
            }
            Ok(next)
        }

        fn answer(&mut self, ticket: usize, reply: IslandMsg) -> Result<(), FabricError> {
            self.answers.push((ticket, reply));
            Ok(())
        }

        fn coordinator_gone(&mut self) -> bool {
            self.heard.is_empty()
        }
    }

    fn server<'a, E: Endpoint>(endpoint: &'a mut E, loaded: &'a Loaded) -> Server<'a, E> {
        Server {
            endpoint,
            loaded,
            worker: Some(0),
            ignored: 0,
        }
    }

    fn shutdown(loaded: &Loaded) -> IslandMsg {
        loaded.message(kind::SHUTDOWN, 0)
    }

    /// The requests of one epoch are gathered into one batch (what is not the coordinator's
    /// is ignored and counted meanwhile); a request of the next pass is not waited for.
    #[test]
    fn the_requests_of_a_pass_are_gathered_into_one_batch() {
        let (loaded, requests) = three_islands(3);
        let mut script = Script::<false>::default()
            .request(requests[1])
            .refusal("a forged one")
            .request(requests[2])
            .request(requests[0]);
        let mut s = server(&mut script, &loaded);
        let (ticket, first) = s
            .next(Duration::from_secs(1))
            .expect("heard")
            .expect("a request");
        let Gathered { batch, shutdown } = s.gather(ticket, first).expect("gathered");
        let tickets: Vec<usize> = batch.iter().map(|(t, _)| *t).collect();
        assert_eq!(tickets, [0, 2, 3]);
        assert!(shutdown.is_none());
        assert_eq!(s.ignored, 1);
        // one request of a pass of two: stepped alone once the gathering time is up
        let (loaded, requests) = three_islands(2);
        let mut script = Script::<false>::default().request(requests[0]);
        let mut s = server(&mut script, &loaded);
        let (ticket, first) = s
            .next(Duration::from_secs(1))
            .expect("heard")
            .expect("a request");
        let t0 = Instant::now();
        assert_eq!(s.gather(ticket, first).expect("gathered").batch.len(), 1);
        assert!(t0.elapsed() >= GATHER);
    }

    /// Every request is answered, in order, with the island after its epoch; refusals are
    /// ignored and counted, not answered; a coordinator gone ends the loop cleanly.
    #[test]
    fn requests_are_answered_in_order_and_refusals_ignored_until_the_coordinator_is_gone() {
        let (loaded, requests) = three_islands(3);
        let mut script = Script::<true>::default()
            .request(requests[0])
            .request(requests[1])
            .refusal("not the coordinator's")
            .request(requests[2])
            .refusal("a replay");
        let mut s = server(&mut script, &loaded);
        assert_eq!(s.run(None).expect("served"), Stop::CoordinatorGone);
        assert_eq!(s.ignored, 2);
        let result = kind::EPOCH_RESULT;
        assert_eq!(script.kinds(), [(0, result), (1, result), (3, result)]);
        let mut idle = Script::<true>::default();
        serve(&mut idle, &loaded, Some(0)).expect("a clean stop");
        assert_eq!((idle.hellos, idle.answers.len()), (1, 0));
    }

    /// A valid shutdown stops the worker, after the batch it arrived in, answered as the
    /// transport wants (Zenoh: an echo; iceoryx2: no answer); an invalid one is answered with
    /// an error and does not.
    #[test]
    fn a_valid_shutdown_stops_the_worker_after_its_batch() {
        let (loaded, requests) = three_islands(3);
        let stop = shutdown(&loaded);
        let mut forged = stop;
        forged.run_id ^= 1;
        let mut zenoh_like = Script::<true>::default()
            .request(forged)
            .request(requests[0])
            .request(requests[1])
            .request(stop)
            .request(requests[2]);
        let mut s = server(&mut zenoh_like, &loaded);
        assert_eq!(s.run(None).expect("served"), Stop::Shutdown);
        let (result, error) = (kind::EPOCH_RESULT, kind::ERROR);
        assert_eq!(
            zenoh_like.kinds(),
            [(0, error), (1, result), (2, result), (3, kind::SHUTDOWN)]
        );
        assert_eq!(zenoh_like.heard.len(), 1, "nothing read after the shutdown");
        let mut iceoryx_like = Script::<false>::default()
            .request(stop)
            .request(requests[0]);
        let mut s = server(&mut iceoryx_like, &loaded);
        assert_eq!(s.run(None).expect("served"), Stop::Shutdown);
        assert!(iceoryx_like.answers.is_empty());
    }

    /// A worker's requests answered together (islands stepped as one, their designs in shared
    /// batches) give every island the reply it gets answered alone, bit for bit, and an invalid
    /// request among them still gets its error, in its place.
    #[test]
    fn requests_answered_together_equal_requests_answered_alone() {
        let (loaded, mut requests) = three_islands(4);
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
