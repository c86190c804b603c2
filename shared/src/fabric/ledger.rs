//! The epoch ledger of the worker pool ([`crate::fabric::pool`]): which island's request went
//! to which worker slot, which are answered, and whether an answer counts. It does no I/O,
//! reads no clock (every time is passed in) and knows no process: the pool moves the messages
//! and the supervisor ([`crate::fabric::supervisor`]) keeps the workers.
//!
//! # Placement
//!
//! Island i goes to slot i mod W while that worker is ready; otherwise to the ready worker
//! owing the fewest results (lowest slot on ties). A request carries the island's whole state
//! and a worker keeps none, so placement and replays never change a bit.
//!
//! # Which answers count
//!
//! A message counts only when it passes validation for this run ([`check`]: run id, config
//! hash, kind, indices, ranges) and says it comes from the slot the transport says sent it. An
//! epoch result counts only for a request outstanding at that slot (this epoch, an island sent
//! to it and not yet answered: a duplicate, a late answer of a lost worker, an answer of
//! another epoch or island is refused) and only if it continues that request ([`Mismatch`]).

use crate::fabric::convert::{from_msg, to_msg};
use crate::fabric::wire::{kind, Expect, IslandMsg, WireError};
use crate::search::islands::Population;
use crate::search::population::GenerationStats;
use std::time::{Duration, Instant};

/// An island after its epoch, with its per-generation statistics.
pub type Answered = (Population, Vec<GenerationStats>);

/// Why a message does not count.
#[derive(Debug, PartialEq, thiserror::Error)]
pub enum Refusal {
    /// It fails validation for this run.
    #[error("{source} (sent by worker {slot})")]
    Invalid {
        /// The slot the transport says sent it.
        slot: usize,
        /// What is wrong.
        #[source]
        source: WireError,
    },
    /// It names another worker than the one that sent it.
    #[error("message of worker {slot} saying it is worker {said} (sent by worker {slot})")]
    Impostor {
        /// The slot the transport says sent it.
        slot: usize,
        /// The worker it says it is.
        said: u32,
    },
    /// An epoch result answering no outstanding request (a duplicate, a late answer, another
    /// epoch or island).
    #[error(
        "an epoch result (epoch {epoch}, island {island}) from worker {slot}: no such request outstanding"
    )]
    NotOutstanding {
        /// Its epoch.
        epoch: u32,
        /// Its island.
        island: u32,
        /// Its sender.
        slot: usize,
    },
    /// An epoch result that does not continue its request.
    #[error("an epoch result (epoch {epoch}, island {island}) from worker {slot}: {why}")]
    Mismatch {
        /// The epoch.
        epoch: u32,
        /// Its island.
        island: u32,
        /// Its sender.
        slot: usize,
        /// How it differs.
        #[source]
        why: Mismatch,
    },
}

impl Refusal {
    /// Whether the refusal is the sender's fault (an invalid message, an answer that does
    /// not continue its request): such a worker is replaced. A duplicate or late answer is not.
    pub fn blames_sender(&self) -> bool {
        !matches!(self, Refusal::NotOutstanding { .. })
    }
}

/// How an epoch result fails to continue its request.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Mismatch {
    /// Another population size.
    #[error("population {got}, sent {sent}")]
    Population {
        /// In the result.
        got: u32,
        /// In the request.
        sent: u32,
    },
    /// Another number of generations or first-epoch flag.
    #[error("{got} generations (initial {got_initial}), asked {asked} (initial {asked_initial})")]
    Generations {
        /// In the result.
        got: u32,
        /// Its first-epoch flag.
        got_initial: u32,
        /// In the request.
        asked: u32,
        /// Its first-epoch flag.
        asked_initial: u32,
    },
    /// Another RNG seed or stream.
    #[error("another RNG seed or stream")]
    Rng,
    /// The generation counter not advanced by the epoch.
    #[error("generation {got}, expected {want}")]
    Generation {
        /// In the result.
        got: u64,
        /// The request's plus the epoch's generations.
        want: u64,
    },
    /// Fewer evaluations than the request had.
    #[error("{got} evaluations, fewer than the {sent} sent")]
    Evaluations {
        /// In the result.
        got: u64,
        /// In the request.
        sent: u64,
    },
}

/// How result `m` fails to continue request `req`, if it does.
pub fn mismatch(m: &IslandMsg, req: &IslandMsg) -> Option<Mismatch> {
    let want = req.generation + u64::from(req.generations);
    if m.population != req.population {
        Some(Mismatch::Population {
            got: m.population,
            sent: req.population,
        })
    } else if m.generations != req.generations || m.initial != req.initial {
        Some(Mismatch::Generations {
            got: m.generations,
            got_initial: m.initial,
            asked: req.generations,
            asked_initial: req.initial,
        })
    } else if m.rng_seed != req.rng_seed || m.rng_stream != req.rng_stream {
        Some(Mismatch::Rng)
    } else if m.generation != want {
        Some(Mismatch::Generation {
            got: m.generation,
            want,
        })
    } else if m.evaluations < req.evaluations {
        Some(Mismatch::Evaluations {
            got: m.evaluations,
            sent: req.evaluations,
        })
    } else {
        None
    }
}

/// Checks a message the transport says `slot` sent: valid for this run (a hello, an epoch
/// result or an error) and naming that slot as its worker.
pub fn check(m: &IslandMsg, slot: usize, expect: &Expect) -> Result<(), Refusal> {
    m.validate(expect, &[kind::HELLO, kind::EPOCH_RESULT, kind::ERROR])
        .map_err(|source| Refusal::Invalid { slot, source })?;
    if m.worker as usize == slot {
        Ok(())
    } else {
        Err(Refusal::Impostor {
            slot,
            said: m.worker,
        })
    }
}

/// The slot island `island` goes to now, given which slots are `ready` and how many results
/// each owes: its home slot (island mod slots) when that worker is ready, otherwise the ready
/// worker owing the fewest (lowest slot on ties); `None` when no worker is ready.
pub fn place(island: usize, ready: &[bool], owing: &[usize]) -> Option<usize> {
    let n = ready.len();
    if n == 0 {
        return None;
    }
    let home = island % n;
    if ready[home] {
        return Some(home);
    }
    (0..n).filter(|&k| ready[k]).min_by_key(|&k| (owing[k], k))
}

/// One island of the epoch: its request and where it stands.
#[derive(Debug)]
struct Island {
    request: IslandMsg,
    /// The slot the request was delivered to and has not answered; cleared when that worker
    /// is gone, so the request goes out again.
    owner: Option<usize>,
    /// When it was last delivered.
    sent_at: Instant,
    result: Option<Answered>,
}

/// A request to deliver: island `index` (its position in the epoch) to `slot`, which gets
/// `batch` requests in this pass.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Delivery {
    /// The island's position in the epoch.
    pub index: usize,
    /// The worker slot.
    pub slot: usize,
    /// How many requests the slot gets in this pass (so a worker steps its batch together).
    pub batch: u32,
}

/// The ledger of one epoch.
#[derive(Debug)]
pub struct Ledger {
    epoch: u32,
    islands: Vec<Island>,
    /// Since when each slot could not be reached, if it cannot.
    unreachable_since: Vec<Option<Instant>>,
}

impl Ledger {
    /// The epoch `epoch` of `islands` (sorted by index), `generations` each, for the run
    /// `ids` (run id, config hash); `now` is when it starts.
    pub fn new(
        epoch: u32,
        islands: &[Population],
        ids: (u64, u64),
        generations: usize,
        now: Instant,
    ) -> Ledger {
        let islands = islands
            .iter()
            .map(|s| Island {
                request: to_msg(s, kind::EPOCH_REQUEST, ids, 0, epoch, generations, &[]),
                owner: None,
                sent_at: now,
                result: None,
            })
            .collect();
        Ledger {
            epoch,
            islands,
            unreachable_since: Vec::new(),
        }
    }

    /// Whether every island is answered.
    pub fn done(&self) -> bool {
        self.islands.iter().all(|s| s.result.is_some())
    }

    /// How many results each of `slots` slots owes.
    pub fn owing(&self, slots: usize) -> Vec<usize> {
        let mut owing = vec![0; slots];
        for k in self.islands.iter().filter_map(|s| s.owner) {
            if k < slots {
                owing[k] += 1;
            }
        }
        owing
    }

    /// Whether each of `slots` slots owes a result.
    pub fn owes(&self, slots: usize) -> Vec<bool> {
        self.owing(slots).iter().map(|&n| n > 0).collect()
    }

    /// Where this pass sends each request neither delivered nor answered, in island order,
    /// up to the first that has no ready slot.
    pub fn plan(&self, ready: &[bool]) -> Vec<Delivery> {
        let mut owing = self.owing(ready.len());
        let mut per_slot = vec![0u32; ready.len()];
        let mut plan = Vec::new();
        for (index, s) in self.islands.iter().enumerate() {
            if s.owner.is_some() || s.result.is_some() {
                continue;
            }
            let Some(slot) = place(s.request.island as usize, ready, &owing) else {
                break;
            };
            owing[slot] += 1;
            per_slot[slot] += 1;
            plan.push(Delivery {
                index,
                slot,
                batch: 0,
            });
        }
        for d in &mut plan {
            d.batch = per_slot[d.slot];
        }
        plan
    }

    /// The request of a delivery, addressed to its slot.
    pub fn request(&mut self, d: &Delivery) -> &IslandMsg {
        let r = &mut self.islands[d.index].request;
        r.worker = d.slot as u32;
        r.batch = d.batch;
        r
    }

    /// The delivery went out at `now`.
    pub fn delivered(&mut self, d: &Delivery, now: Instant) {
        let s = &mut self.islands[d.index];
        s.owner = Some(d.slot);
        s.sent_at = now;
        if let Some(u) = self.unreachable_since.get_mut(d.slot) {
            *u = None;
        }
    }

    /// The slot could not be reached at `now`: how long it has not been.
    pub fn unreachable(&mut self, slot: usize, now: Instant) -> Duration {
        if self.unreachable_since.len() <= slot {
            self.unreachable_since.resize(slot + 1, None);
        }
        now - *self.unreachable_since[slot].get_or_insert(now)
    }

    /// What slots no longer ready owed goes out again.
    pub fn release(&mut self, ready: impl Fn(usize) -> bool) {
        for s in &mut self.islands {
            if s.owner.is_some_and(|k| !ready(k)) {
                s.owner = None;
            }
        }
    }

    /// Takes epoch result `m` from `slot` (checked with [`check`]) at `now`; returns how long
    /// its request took. A result that does not continue its request is refused and its
    /// request goes out again; one that answers no outstanding request is refused.
    pub fn accept(
        &mut self,
        slot: usize,
        m: &IslandMsg,
        now: Instant,
    ) -> Result<Duration, Refusal> {
        let epoch = self.epoch;
        let outstanding = self.islands.iter().position(|s| {
            s.request.island == m.island
                && m.epoch == epoch
                && s.owner == Some(slot)
                && s.result.is_none()
        });
        let Some(i) = outstanding else {
            return Err(Refusal::NotOutstanding {
                epoch: m.epoch,
                island: m.island,
                slot,
            });
        };
        let s = &mut self.islands[i];
        s.owner = None;
        if let Some(why) = mismatch(m, &s.request) {
            return Err(Refusal::Mismatch {
                epoch,
                island: m.island,
                slot,
                why,
            });
        }
        s.result = Some(from_msg(m));
        Ok(now - s.sent_at)
    }

    /// The answered islands, in the order of the epoch.
    pub fn into_results(self) -> Vec<Answered> {
        self.islands.into_iter().filter_map(|s| s.result).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::search::encoding::{Encoding, Field};
    use crate::search::operators::Operators;

    const IDS: (u64, u64) = (3, 4);

    fn epoch(n: usize) -> (Ledger, Expect) {
        let e = Encoding::new(vec![Field::new("a", 0.0, 1.0, 1e-3)]).expect("fits");
        let mut ops = Operators::paper();
        ops.common.population = 4;
        let islands: Vec<Population> = (0..n).map(|i| ops.initial(&e, 9, i)).collect();
        let expect = Expect {
            run_id: IDS.0,
            config_hash: IDS.1,
            islands: n as u32,
            workers: 4,
            mask: e.mask(),
        };
        (Ledger::new(2, &islands, IDS, 5, Instant::now()), expect)
    }

    /// The result a worker of `slot` would send for delivery `d` (objectives evaluated).
    fn result(l: &mut Ledger, d: &Delivery) -> IslandMsg {
        let mut m = *l.request(d);
        m.kind = kind::EPOCH_RESULT;
        m.generation += u64::from(m.generations);
        m.objectives[..m.population as usize].fill(1.0);
        m.best_objective = 1.0;
        m.n_stats = m.generations + m.initial;
        m
    }

    #[test]
    fn islands_go_home_then_to_the_least_owing_ready_worker() {
        assert_eq!(place(5, &[true, true, true], &[9, 9, 9]), Some(2));
        assert_eq!(place(5, &[true, true, false], &[2, 1, 0]), Some(1));
        assert_eq!(place(5, &[true, true, false], &[1, 1, 0]), Some(0));
        assert_eq!(place(5, &[false, false], &[0, 0]), None);
        assert_eq!(place(5, &[], &[]), None);
        let (l, _) = epoch(5);
        let plan = l.plan(&[true, false]);
        assert!(plan.iter().all(|d| d.slot == 0 && d.batch == 5));
        assert_eq!(l.plan(&[false, false]), []);
    }

    #[test]
    fn an_answer_counts_once_and_only_for_its_request() {
        let (mut l, expect) = epoch(3);
        let t0 = Instant::now();
        let plan = l.plan(&[true, true]);
        for d in &plan {
            l.delivered(d, t0);
        }
        let m = result(&mut l, &plan[1]);
        assert_eq!(check(&m, 1, &expect), Ok(()));
        assert!(matches!(
            l.accept(0, &m, t0),
            Err(Refusal::NotOutstanding { slot: 0, .. })
        ));
        assert_eq!(
            l.accept(1, &m, t0 + Duration::from_secs(3)),
            Ok(Duration::from_secs(3))
        );
        let again = l.accept(1, &m, t0).expect_err("a duplicate");
        assert!(!again.blames_sender());
        let mut late = result(&mut l, &plan[0]);
        late.epoch = 1;
        assert!(matches!(
            l.accept(0, &late, t0),
            Err(Refusal::NotOutstanding { epoch: 1, .. })
        ));
        assert!(!l.done());
    }

    #[test]
    fn a_result_that_does_not_continue_its_request_is_refused_and_sent_again() {
        let (mut l, _) = epoch(2);
        let t0 = Instant::now();
        let plan = l.plan(&[true]);
        for d in &plan {
            l.delivered(d, t0);
        }
        let mut m = result(&mut l, &plan[0]);
        m.evaluations = 0;
        m.generation -= 1;
        let e = l.accept(0, &m, t0).expect_err("stale generation");
        assert!(e.blames_sender());
        assert_eq!(
            e.to_string(),
            "an epoch result (epoch 2, island 0) from worker 0: generation 4, expected 5"
        );
        // Its request goes out again, alone.
        assert_eq!(
            l.plan(&[true]),
            [Delivery {
                index: 0,
                slot: 0,
                batch: 1
            }]
        );
    }

    #[test]
    fn the_islands_of_a_worker_gone_go_out_again() {
        let (mut l, _) = epoch(4);
        let t0 = Instant::now();
        for d in &l.plan(&[true, true]) {
            l.delivered(d, t0);
        }
        assert_eq!(l.owing(2), [2, 2]);
        l.release(|k| k == 0);
        assert_eq!(l.owes(2), [true, false]);
        let again: Vec<(usize, usize)> = l
            .plan(&[true, false])
            .iter()
            .map(|d| (d.index, d.slot))
            .collect();
        assert_eq!(again, [(1, 0), (3, 0)]);
        for (i, d) in l.plan(&[true, false]).iter().enumerate() {
            l.delivered(d, t0);
            let m = result(&mut l, d);
            assert!(l.accept(0, &m, t0).is_ok(), "{i}");
        }
        assert_eq!(l.owing(2), [2, 0]);
        assert_eq!(l.unreachable(3, t0), Duration::ZERO);
        assert_eq!(
            l.unreachable(3, t0 + Duration::from_secs(2)),
            Duration::from_secs(2)
        );
    }

    #[test]
    fn a_message_must_be_of_this_run_and_name_its_sender() {
        let (mut l, expect) = epoch(2);
        let d = l.plan(&[true])[0];
        let good = result(&mut l, &d);
        let mut forged = good;
        forged.run_id ^= 1;
        assert!(matches!(
            check(&forged, 0, &expect),
            Err(Refusal::Invalid { slot: 0, .. })
        ));
        let mut forged = good;
        forged.config_hash ^= 1;
        assert!(check(&forged, 0, &expect).is_err());
        let e = check(&good, 1, &expect).expect_err("says worker 0");
        assert_eq!(
            e.to_string(),
            "message of worker 1 saying it is worker 0 (sent by worker 1)"
        );
        assert!(e.blames_sender());
    }
}
