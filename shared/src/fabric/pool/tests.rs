//! The pool over an in-memory transport: workers that join over the "network" and answer
//! with the real epoch, and a script that loses, duplicates, forges or reorders messages.

use super::*;
use crate::error::BadInput;
use crate::fabric::convert::{from_msg, to_msg};
use crate::fabric::supervisor::{Supervisor, WorkerCommand};
use crate::search::encoding::{Encoding, Field};
use crate::search::islands::exec::ExecError;
use crate::search::islands::{run_epoch, InProcess};
use crate::search::operators::Operators;
use crate::search::problem::Problem;
use std::cell::RefCell;
use std::collections::VecDeque;
use std::rc::Rc;

const RUN: (u64, u64) = (0x5eed, 0xc0ffee);
const ISLANDS: usize = 6;
const GENERATIONS: usize = 3;

struct Bowl;

impl Problem for Bowl {
    fn objective(&self, x: &[f64]) -> f64 {
        (x[0] - 0.3).powi(2) + 0.1 * x[1]
    }
}

fn encoding() -> Encoding {
    Encoding::new(vec![
        Field::new("a", 0.0, 1.0, 1e-3),
        Field::new("b", 0.0, 1.0, 1e-3),
    ])
    .expect("fits")
}

fn operators() -> Operators {
    let mut ops = Operators::paper();
    ops.common.population = 8;
    ops
}

fn islands() -> Vec<Population> {
    (0..ISLANDS)
        .map(|i| operators().initial(&encoding(), 42, i))
        .collect()
}

/// What a worker answers to `req` from `slot`: the real epoch of its island.
fn answer(req: &IslandMsg, slot: usize) -> IslandMsg {
    let (mut s, _) = from_msg(req);
    let stats = run_epoch(
        &Bowl,
        &encoding(),
        &operators(),
        &mut s,
        req.generations as usize,
    );
    let mut m = to_msg(
        &s,
        kind::EPOCH_RESULT,
        RUN,
        slot,
        req.epoch,
        req.generations as usize,
        &stats,
    );
    m.initial = req.initial;
    m
}

/// The wire of the in-memory transport, shared by the test and the link.
#[derive(Default)]
struct Wire {
    /// What the pool hears next.
    inbox: VecDeque<Heard>,
    /// Every message the pool sent, with its slot.
    sent: Vec<(usize, IslandMsg)>,
}

impl Wire {
    /// A message from the peer bound to `slot`.
    fn say(&mut self, slot: usize, msg: IslandMsg) {
        self.inbox.push_back(Heard::Message {
            origin: Origin::Slot(slot),
            msg: Box::new(msg),
        });
    }

    fn join(&mut self, peer: u64) {
        self.inbox.push_back(Heard::Joined {
            peer,
            pid: 1000 + peer as u32,
            host: "elsewhere".into(),
            slot: None,
        });
    }

    fn requests(&self) -> impl Iterator<Item = &(usize, IslandMsg)> {
        self.sent
            .iter()
            .filter(|(_, m)| m.kind == kind::EPOCH_REQUEST)
    }
}

/// What the workers do with a request: the wire, the slot, the request.
type Script = Box<dyn FnMut(&mut Wire, usize, &IslandMsg)>;

/// A transport in memory.
struct Memory {
    wire: Rc<RefCell<Wire>>,
    script: Script,
}

impl std::fmt::Debug for Memory {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Memory")
    }
}

impl Link for Memory {
    fn name(&self) -> &'static str {
        "memory"
    }

    fn send(&mut self, slot: usize, msg: &IslandMsg, _: Duration) -> Result<(), FabricError> {
        let mut wire = self.wire.borrow_mut();
        wire.sent.push((slot, *msg));
        if msg.kind == kind::SHUTDOWN {
            wire.say(slot, *msg);
        } else {
            (self.script)(&mut wire, slot, msg);
        }
        Ok(())
    }

    fn receive(&mut self, _: Duration) -> Result<Option<Heard>, FabricError> {
        let heard = self.wire.borrow_mut().inbox.pop_front();
        if heard.is_none() {
            std::thread::sleep(Duration::from_millis(1));
        }
        Ok(heard)
    }
}

/// Every worker answers its request at once.
fn honest() -> Script {
    Box::new(|w, slot, req| w.say(slot, answer(req, slot)))
}

/// A pool of `joined` workers on the network (of `workers` wanted, waited for up to
/// `join_timeout`) over the in-memory transport running `script`.
fn open(
    workers: usize,
    joined: usize,
    script: Script,
    join_timeout: Duration,
) -> (Result<Pool, PoolError>, Rc<RefCell<Wire>>) {
    let wire = Rc::new(RefCell::new(Wire::default()));
    for peer in 0..joined {
        wire.borrow_mut().join(peer as u64);
    }
    let link = Memory {
        wire: wire.clone(),
        script,
    };
    let spawn = Spawn::External { join_timeout };
    let crew = Supervisor::new(spawn, WorkerCommand::default(), 0, 0, None);
    let expect = Expect {
        run_id: RUN.0,
        config_hash: RUN.1,
        islands: ISLANDS as u32,
        workers: 16,
        mask: encoding().mask(),
    };
    (Pool::begin(Box::new(link), crew, expect, workers), wire)
}

/// [`open`] with a join timeout of 100 ms, started.
fn pool(workers: usize, joined: usize, script: Script) -> (Pool, Rc<RefCell<Wire>>) {
    let (pool, wire) = open(workers, joined, script, Duration::from_millis(100));
    (pool.expect("starts"), wire)
}

/// The bytes of an epoch's islands.
fn bytes(done: &[Answered]) -> Vec<Vec<u8>> {
    done.iter()
        .map(|(s, st)| to_msg(s, kind::EPOCH_RESULT, RUN, 0, 0, GENERATIONS, st).to_bytes())
        .collect()
}

/// Two epochs on `ex`: their islands' bytes.
fn two_epochs(ex: &mut dyn Executor) -> Vec<Vec<Vec<u8>>> {
    let first = ex.run_epoch(0, islands(), GENERATIONS).expect("epoch 0");
    let next = first.iter().map(|(s, _)| s.clone()).collect();
    let second = ex.run_epoch(1, next, GENERATIONS).expect("epoch 1");
    vec![bytes(&first), bytes(&second)]
}

/// The two epochs in this process.
fn reference() -> Vec<Vec<Vec<u8>>> {
    let enc = encoding();
    let mut ex = InProcess {
        problem: &Bowl,
        encoding: &enc,
        operators: vec![operators(); ISLANDS],
    };
    two_epochs(&mut ex)
}

#[test]
fn any_number_of_workers_gives_the_bytes_of_the_process() {
    let want = reference();
    for workers in 1..=4 {
        let (mut pool, wire) = pool(workers, workers, honest());
        assert_eq!(two_epochs(&mut pool), want, "{workers} workers");
        let f = pool.figures();
        assert_eq!((f.joined, f.invalid_messages), (workers, 0));
        assert_eq!(f.results_received, 2 * ISLANDS as u64);
        // Island i lives on worker i mod W.
        let slots: Vec<usize> = wire.borrow().requests().map(|(k, _)| *k).collect();
        let home: Vec<usize> = (0..2 * ISLANDS).map(|i| (i % ISLANDS) % workers).collect();
        assert_eq!(slots, home);
    }
}

#[test]
fn answers_in_any_order_give_the_same_bytes() {
    // Each answer overtakes every earlier one: they arrive in reverse.
    let script: Script = Box::new(|w, slot, req| {
        w.inbox.push_front(Heard::Message {
            origin: Origin::Slot(slot),
            msg: Box::new(answer(req, slot)),
        })
    });
    let (mut pool, _) = pool(3, 3, script);
    assert_eq!(two_epochs(&mut pool), reference());
    assert_eq!(pool.figures().invalid_messages, 0);
}

#[test]
fn a_worker_lost_mid_epoch_has_its_islands_reassigned() {
    // Worker 1 takes its requests, then its link is cut; its answers, sent before the cut,
    // arrive late and count for nothing.
    let script: Script = Box::new(|w, slot, req| {
        let a = answer(req, slot);
        if slot == 1 && req.epoch == 0 {
            w.inbox.push_back(Heard::Lost {
                slot,
                why: "link cut".into(),
            });
            w.say(slot, a);
        } else {
            w.say(slot, a);
        }
    });
    let (mut pool, wire) = pool(3, 3, script);
    assert_eq!(two_epochs(&mut pool), reference());
    let f = pool.figures();
    assert_eq!(f.lost, 1);
    assert_eq!(f.results_received, 2 * ISLANDS as u64);
    assert!(
        f.requests_sent > 2 * ISLANDS as u64,
        "islands of worker 1 sent again"
    );
    let to_lost = wire
        .borrow()
        .requests()
        .filter(|(k, m)| *k == 1 && m.epoch == 1)
        .count();
    assert_eq!(to_lost, 0, "nothing goes to a lost worker");
}

#[test]
fn a_worker_that_joins_late_is_given_work() {
    // One of two workers joins in time; the other joins while the first epoch runs.
    let script: Script = Box::new(|w, slot, req| {
        if req.epoch == 0 && req.island == 0 {
            w.join(7);
        }
        w.say(slot, answer(req, slot));
    });
    let (mut pool, wire) = pool(2, 1, script);
    assert_eq!(two_epochs(&mut pool), reference());
    assert_eq!(pool.figures().joined, 2);
    let late: Vec<u32> = wire
        .borrow()
        .requests()
        .filter(|(k, m)| *k == 1 && m.epoch == 1)
        .map(|(_, m)| m.island)
        .collect();
    assert_eq!(late, [1, 3, 5], "the late worker's home islands");
}

#[test]
fn a_duplicate_answer_is_refused_and_counted() {
    let script: Script = Box::new(|w, slot, req| {
        let a = answer(req, slot);
        w.say(slot, a);
        if req.island == 2 {
            w.say(slot, a);
        }
    });
    let (mut pool, _) = pool(3, 3, script);
    assert_eq!(two_epochs(&mut pool), reference());
    let f = pool.figures();
    // One duplicate per epoch; a duplicate is no fault of the worker: it stays.
    assert_eq!((f.invalid_messages, f.lost), (2, 0));
    assert_eq!(f.results_received, 2 * ISLANDS as u64);
}

/// How a forged answer differs from the true one.
type Forgery = fn(&mut IslandMsg);

/// One forged answer from worker 1 in the first epoch, before its true answer to island 1.
fn forged(forge: Forgery, from: Origin) -> Figures {
    let mut once = true;
    let script: Script = Box::new(move |w, slot, req| {
        let a = answer(req, slot);
        if once && slot == 1 {
            once = false;
            let mut f = a;
            forge(&mut f);
            w.inbox.push_back(Heard::Message {
                origin: from,
                msg: Box::new(f),
            });
        }
        w.say(slot, a);
    });
    let (mut pool, _) = pool(3, 3, script);
    assert_eq!(two_epochs(&mut pool), reference());
    pool.figures()
}

#[test]
fn forged_answers_are_refused_and_counted() {
    let cases: [(&str, Forgery, bool); 6] = [
        ("wrong run", |m| m.run_id ^= 1, true),
        ("wrong config digest", |m| m.config_hash ^= 1, true),
        ("another worker's name", |m| m.worker = 2, true),
        ("generation not advanced", |m| m.generation -= 1, true),
        ("wrong epoch", |m| m.epoch += 1, false),
        ("an island not sent to it", |m| m.island = 0, false),
    ];
    for (what, forge, blamed) in cases {
        let f = forged(forge, Origin::Slot(1));
        assert_eq!(f.invalid_messages, 1, "{what}: refused and counted");
        // A worker that sends what does not continue its request is dropped (it is on the
        // network: it cannot be killed); its islands go to the others.
        assert_eq!(f.lost, usize::from(blamed), "{what}");
        assert_eq!(f.results_received, 2 * ISLANDS as u64, "{what}");
    }
}

#[test]
fn an_answer_from_a_stranger_is_refused_and_counted() {
    let f = forged(|_| {}, Origin::Pid(Some(4242)));
    assert_eq!((f.invalid_messages, f.lost), (1, 0));
    let f = forged(|_| {}, Origin::Pid(None));
    assert_eq!((f.invalid_messages, f.lost), (1, 0));
}

#[test]
fn a_message_the_transport_refused_is_counted() {
    let (mut pool, w) = pool(2, 2, honest());
    w.borrow_mut().inbox.push_back(Heard::Refused {
        who: "a peer".into(),
        why: "bad seal".into(),
    });
    assert_eq!(two_epochs(&mut pool), reference());
    assert_eq!(pool.figures().invalid_messages, 1);
}

#[test]
fn no_worker_joined_is_bad_input_and_no_worker_left_fails() {
    let (started, _) = open(2, 0, honest(), Duration::from_millis(20));
    let e = started.expect_err("nobody joined");
    assert!(e.is_bad_input(), "{e}");
    assert!(
        matches!(ExecError::from(e), ExecError::Config(m) if m.to_string().starts_with("0 of islands.workers = 2 workers joined within"))
    );
    // The only worker is lost and nobody comes back.
    let script: Script = Box::new(|w, slot, _| {
        w.inbox.push_back(Heard::Lost {
            slot,
            why: "gone".into(),
        })
    });
    let (mut pool, _) = pool(1, 1, script);
    let e = pool
        .run_epoch(0, islands(), GENERATIONS)
        .expect_err("no worker left");
    assert!(
        matches!(e, ExecError::Failed(m) if m.to_string().starts_with("no worker has been ready for"))
    );
}
