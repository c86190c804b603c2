//! The messages coordinator and workers exchange over shared memory: plain `repr(C)` structs of
//! numbers and fixed arrays, defined once here so that both binaries agree on the layout and the
//! type name (iceoryx2 refuses to connect ports whose type names differ).
//!
//! One message type serves every kind (hello, epoch request, epoch result, shutdown, error): an
//! island's whole state travels with every request and comes back with every result, so a worker
//! keeps no state between epochs and any worker can run any epoch. That is what makes crash
//! recovery a resend and determinism independent of placement. Every received message is checked
//! by [`IslandMsg::validate`] before use.
#![allow(unsafe_code)] // the ZeroCopySend derive emits an `unsafe impl` (a layout promise)

use iceoryx2::prelude::ZeroCopySend;

pub use crate::search::islands::{MAX_EPOCH_GENERATIONS, MAX_POPULATION};
/// Bytes of error text a worker can report.
pub const MAX_TEXT: usize = 512;
/// Longest algorithm state an island carries (CMA-ES on its largest number of variables).
pub const MAX_STRATEGY: usize = 2
    + 3 * crate::search::cmaes::MAX_VARIABLES
    + crate::search::cmaes::MAX_VARIABLES * crate::search::cmaes::MAX_VARIABLES;

/// Message kinds.
pub mod kind {
    /// Worker -> coordinator: ready, with its config hash.
    pub const HELLO: u32 = 1;
    /// Coordinator -> worker: run `generations` generations of this island.
    pub const EPOCH_REQUEST: u32 = 2;
    /// Worker -> coordinator: the island after the epoch.
    pub const EPOCH_RESULT: u32 = 3;
    /// Coordinator -> worker: exit.
    pub const SHUTDOWN: u32 = 4;
    /// Worker -> coordinator: a request could not be served (text says why).
    pub const ERROR: u32 = 5;
}

/// Statistics of one generation of one island.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("ridega::fabric::wire::GenStat")]
#[repr(C)]
pub struct GenStat {
    /// Generation index.
    pub generation: u64,
    /// Island evaluations so far.
    pub evaluations: u64,
    /// Best objective.
    pub best: f64,
    /// Mean objective.
    pub mean: f64,
    /// Worst objective.
    pub worst: f64,
    /// Standard deviation of the objective.
    pub std: f64,
    /// Mean Hamming distance to the island's best (bits).
    pub hamming_to_best: f64,
    /// Best-ever chromosome of the island.
    pub best_so_far: u64,
    /// Its objective.
    pub best_so_far_objective: f64,
}

impl GenStat {
    const ZERO: GenStat = GenStat {
        generation: 0,
        evaluations: 0,
        best: 0.0,
        mean: 0.0,
        worst: 0.0,
        std: 0.0,
        hamming_to_best: 0.0,
        best_so_far: 0,
        best_so_far_objective: 0.0,
    };
}

/// The one wire type.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("ridega::fabric::wire::IslandMsg")]
#[repr(C)]
pub struct IslandMsg {
    /// Identifies the run; messages of another run are rejected.
    pub run_id: u64,
    /// Hash of the resolved config (first 8 bytes of `Config::hash`).
    pub config_hash: u64,
    /// One of [`kind`].
    pub kind: u32,
    /// Sending or addressed worker.
    pub worker: u32,
    /// Island index.
    pub island: u32,
    /// Epoch index.
    pub epoch: u32,
    /// Generations to run (request) or run (result).
    pub generations: u32,
    /// Valid entries of `members` / `objectives`.
    pub population: u32,
    /// 1 when the population has not been evaluated yet (the first epoch).
    pub initial: u32,
    /// Valid entries of `stats`.
    pub n_stats: u32,
    /// Generations bred so far.
    pub generation: u64,
    /// Island evaluations so far.
    pub evaluations: u64,
    /// Best-ever chromosome.
    pub best_chromosome: u64,
    /// Its objective.
    pub best_objective: f64,
    /// ChaCha8 seed of the island's RNG.
    pub rng_seed: [u8; 32],
    /// Its stream.
    pub rng_stream: u64,
    /// Its word position, low and high 64 bits.
    pub rng_word_pos: [u64; 2],
    /// Wall nanoseconds the worker spent evaluating (diagnostics; never in result files).
    pub eval_nanos: u64,
    /// Thread nanoseconds the worker spent inside the objective for this island (diagnostics
    /// for `kernel_share` in timing.json; never in result files).
    pub kernel_nanos: u64,
    /// Valid bytes of `text`.
    pub text_len: u32,
    /// In a request: how many requests of this epoch the coordinator sent this worker in the
    /// same pass, this one included (0 = not said). A worker that holds fewer waits a moment
    /// for the rest, so that it steps them together; a hint for speed only, never a bit.
    pub batch: u32,
    /// The best-ever design's constraint violation (`ga.constraints = "feasibility"`).
    pub best_violation: f64,
    /// Valid entries of `violations`: 0 (not kept) or `population`.
    pub n_violations: u32,
    /// Valid entries of `strategy`: 0 or a CMA-ES state's length.
    pub n_strategy: u32,
    /// Chromosomes.
    pub members: [u64; MAX_POPULATION],
    /// Their objectives.
    pub objectives: [f64; MAX_POPULATION],
    /// Their constraint violations (when kept).
    pub violations: [f64; MAX_POPULATION],
    /// The island algorithm's own state (CMA-ES's distribution).
    pub strategy: [f64; MAX_STRATEGY],
    /// Per-generation statistics of the epoch (the initial population first, when `initial`).
    pub stats: [GenStat; MAX_EPOCH_GENERATIONS],
    /// Error text (UTF-8).
    pub text: [u8; MAX_TEXT],
}

/// A message that fails validation.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("invalid {what} message from worker {worker}: {reason}")]
pub struct WireError {
    /// Which kind was expected.
    pub what: &'static str,
    /// Sender as stated in the message.
    pub worker: u32,
    /// What was wrong.
    pub reason: String,
}

/// What a receiver expects of a message.
#[derive(Debug, Clone, Copy)]
pub struct Expect {
    /// The run.
    pub run_id: u64,
    /// The config hash.
    pub config_hash: u64,
    /// Number of islands in the run (island indices below it).
    pub islands: u32,
    /// Number of workers (worker indices below it).
    pub workers: u32,
    /// Valid bits of a chromosome.
    pub mask: u64,
}

impl IslandMsg {
    /// An all-zero message of a kind.
    pub fn new(kind: u32) -> IslandMsg {
        IslandMsg {
            run_id: 0,
            config_hash: 0,
            kind,
            worker: 0,
            island: 0,
            epoch: 0,
            generations: 0,
            population: 0,
            initial: 0,
            n_stats: 0,
            generation: 0,
            evaluations: 0,
            best_chromosome: 0,
            best_objective: 0.0,
            rng_seed: [0; 32],
            rng_stream: 0,
            rng_word_pos: [0; 2],
            eval_nanos: 0,
            kernel_nanos: 0,
            text_len: 0,
            batch: 0,
            best_violation: 0.0,
            n_violations: 0,
            n_strategy: 0,
            members: [0; MAX_POPULATION],
            objectives: [0.0; MAX_POPULATION],
            violations: [0.0; MAX_POPULATION],
            strategy: [0.0; MAX_STRATEGY],
            stats: [GenStat::ZERO; MAX_EPOCH_GENERATIONS],
            text: [0; MAX_TEXT],
        }
    }

    /// Sets the error text (truncated at a character boundary to fit).
    pub fn set_text(&mut self, s: &str) {
        let mut end = s.len().min(MAX_TEXT);
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        self.text[..end].copy_from_slice(&s.as_bytes()[..end]);
        self.text_len = end as u32;
    }

    /// The error text.
    pub fn text(&self) -> String {
        let n = (self.text_len as usize).min(MAX_TEXT);
        String::from_utf8_lossy(&self.text[..n]).into_owned()
    }

    /// Checks everything a receiver relies on: run, config, kind, indices, lengths, finiteness
    /// and chromosome range. `kinds` lists the kinds acceptable here.
    pub fn validate(&self, e: &Expect, kinds: &[u32]) -> Result<(), WireError> {
        self.check_envelope(e, kinds)?;
        if matches!(self.kind, kind::HELLO | kind::SHUTDOWN | kind::ERROR) {
            return Ok(());
        }
        self.check_population(e)?;
        self.check_violations_and_state()?;
        if self.kind == kind::EPOCH_RESULT {
            self.check_result()?;
        }
        Ok(())
    }

    /// The error naming this message's kind and worker.
    fn refused(&self, reason: String) -> WireError {
        WireError {
            what: match self.kind {
                kind::HELLO => "hello",
                kind::EPOCH_REQUEST => "epoch request",
                kind::EPOCH_RESULT => "epoch result",
                kind::SHUTDOWN => "shutdown",
                kind::ERROR => "error",
                _ => "unknown",
            },
            worker: self.worker,
            reason,
        }
    }

    /// What every kind must carry right: the kind, run, config, worker and text length.
    fn check_envelope(&self, e: &Expect, kinds: &[u32]) -> Result<(), WireError> {
        let err = |reason: String| self.refused(reason);
        if !kinds.contains(&self.kind) {
            return Err(err(format!("unexpected kind {}", self.kind)));
        }
        if self.run_id != e.run_id {
            return Err(err(format!(
                "run id {:#x}, expected {:#x}",
                self.run_id, e.run_id
            )));
        }
        if self.config_hash != e.config_hash {
            return Err(err(format!(
                "config hash {:016x}, expected {:016x}",
                self.config_hash, e.config_hash
            )));
        }
        if self.worker >= e.workers {
            return Err(err(format!("worker {} of {}", self.worker, e.workers)));
        }
        if self.text_len as usize > MAX_TEXT {
            return Err(err(format!("text length {}", self.text_len)));
        }
        Ok(())
    }

    /// An epoch's island, population, generations, members and objectives.
    fn check_population(&self, e: &Expect) -> Result<(), WireError> {
        let err = |reason: String| self.refused(reason);
        if self.island >= e.islands {
            return Err(err(format!("island {} of {}", self.island, e.islands)));
        }
        let n = self.population as usize;
        if !(2..=MAX_POPULATION).contains(&n) {
            return Err(err(format!("population {n} (2..={MAX_POPULATION})")));
        }
        if self.initial > 1 {
            return Err(err(format!("initial flag {} (0 or 1)", self.initial)));
        }
        if self.generations as usize > MAX_EPOCH_GENERATIONS {
            return Err(err(format!(
                "{} generations in one epoch",
                self.generations
            )));
        }
        if let Some((i, m)) = self.members[..n]
            .iter()
            .enumerate()
            .find(|(_, m)| **m & !e.mask != 0)
        {
            return Err(err(format!(
                "member {i} = {m:#x} has bits outside the chromosome"
            )));
        }
        if self.kind == kind::EPOCH_RESULT || self.initial == 0 {
            if let Some((i, v)) = self.objectives[..n]
                .iter()
                .enumerate()
                // +inf is a design whose evaluation is not a number (an infinite objective,
                // infeasible); NaN and -inf are never an objective.
                .find(|(_, v)| !(v.is_finite() || **v == f64::INFINITY))
            {
                return Err(err(format!(
                    "objective of member {i} is {v}, not finite or +inf"
                )));
            }
        }
        Ok(())
    }

    /// An epoch's constraint violations and the algorithm's state (CMA-ES).
    fn check_violations_and_state(&self) -> Result<(), WireError> {
        let err = |reason: String| self.refused(reason);
        let n = self.population as usize;
        let nv = self.n_violations as usize;
        if nv != 0 && nv != n {
            return Err(err(format!(
                "{nv} violations for a population of {n} (0 or {n})"
            )));
        }
        if let Some((i, v)) = self.violations[..nv]
            .iter()
            .enumerate()
            .find(|(_, v)| v.is_nan() || **v < 0.0)
        {
            return Err(err(format!(
                "violation of member {i} is {v}, not a value >= 0"
            )));
        }
        if self.best_violation.is_nan() || self.best_violation < 0.0 {
            return Err(err(format!("best violation {}", self.best_violation)));
        }
        let ns = self.n_strategy as usize;
        if ns > MAX_STRATEGY {
            return Err(err(format!(
                "algorithm state of {ns} numbers (at most {MAX_STRATEGY})"
            )));
        }
        if ns > 0 {
            let ok = crate::search::cmaes::variables(ns)
                .is_some_and(|v| crate::search::cmaes::well_formed(&self.strategy[..ns], v));
            if !ok {
                return Err(err(format!("a malformed CMA-ES state of {ns} numbers")));
            }
        }
        Ok(())
    }

    /// A result's statistics rows and best objective.
    fn check_result(&self) -> Result<(), WireError> {
        let err = |reason: String| self.refused(reason);
        let want = self.generations as usize + usize::from(self.initial == 1);
        if self.n_stats as usize != want {
            return Err(err(format!(
                "{} statistics rows, expected {want}",
                self.n_stats
            )));
        }
        if !(self.best_objective.is_finite() || self.best_objective == f64::INFINITY) {
            return Err(err(format!("best objective {}", self.best_objective)));
        }
        Ok(())
    }
}

/// Why bytes from the network are not a message.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("undecodable message: {0}")]
pub struct DecodeError(pub String);

/// Fixed fields of the byte form, before the variable parts.
const HEAD: usize = 8 * 2 + 4 * 8 + 8 * 4 + 32 + 8 + 16 + 8 + 8 + 4 + 4 + 8 + 4 + 4;
/// Bytes of one [`GenStat`] in the byte form.
const STAT: usize = 9 * 8;

impl IslandMsg {
    /// The compact byte form sent over the network (Zenoh): the fixed fields, then only the
    /// valid entries of `members`, `objectives`, `stats` and `text`, little-endian. A result of
    /// 100 members and 10 generations is about 2.5 KB, against the 35 KB of the shared-memory
    /// struct. Hand-written rather than serde: the struct's fixed arrays are longer than serde
    /// supports, and the exact length of every part must be checked against the counts.
    pub fn to_bytes(&self) -> Vec<u8> {
        let n = (self.population as usize).min(MAX_POPULATION);
        let k = (self.n_stats as usize).min(MAX_EPOCH_GENERATIONS);
        let t = (self.text_len as usize).min(MAX_TEXT);
        let mut b = Vec::with_capacity(HEAD + 16 * n + STAT * k + t);
        for v in [self.run_id, self.config_hash] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        for v in [
            self.kind,
            self.worker,
            self.island,
            self.epoch,
            self.generations,
            n as u32,
            self.initial,
            k as u32,
        ] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        for v in [self.generation, self.evaluations, self.best_chromosome] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        b.extend_from_slice(&self.best_objective.to_le_bytes());
        b.extend_from_slice(&self.rng_seed);
        b.extend_from_slice(&self.rng_stream.to_le_bytes());
        for v in self.rng_word_pos {
            b.extend_from_slice(&v.to_le_bytes());
        }
        b.extend_from_slice(&self.eval_nanos.to_le_bytes());
        b.extend_from_slice(&self.kernel_nanos.to_le_bytes());
        b.extend_from_slice(&(t as u32).to_le_bytes());
        b.extend_from_slice(&self.batch.to_le_bytes());
        let nv = (self.n_violations as usize).min(MAX_POPULATION);
        let ns = (self.n_strategy as usize).min(MAX_STRATEGY);
        b.extend_from_slice(&self.best_violation.to_le_bytes());
        b.extend_from_slice(&(nv as u32).to_le_bytes());
        b.extend_from_slice(&(ns as u32).to_le_bytes());
        for m in &self.members[..n] {
            b.extend_from_slice(&m.to_le_bytes());
        }
        for o in &self.objectives[..n] {
            b.extend_from_slice(&o.to_le_bytes());
        }
        for o in self.violations[..nv].iter().chain(&self.strategy[..ns]) {
            b.extend_from_slice(&o.to_le_bytes());
        }
        for g in &self.stats[..k] {
            for v in [g.generation, g.evaluations] {
                b.extend_from_slice(&v.to_le_bytes());
            }
            for v in [g.best, g.mean, g.worst, g.std, g.hamming_to_best] {
                b.extend_from_slice(&v.to_le_bytes());
            }
            b.extend_from_slice(&g.best_so_far.to_le_bytes());
            b.extend_from_slice(&g.best_so_far_objective.to_le_bytes());
        }
        b.extend_from_slice(&self.text[..t]);
        b
    }

    /// Reads [`IslandMsg::to_bytes`]'s form; refuses counts beyond the struct's arrays and any
    /// length that does not match them exactly. The message still needs
    /// [`IslandMsg::validate`].
    pub fn from_bytes(b: &[u8]) -> Result<IslandMsg, DecodeError> {
        if b.len() < HEAD {
            return Err(DecodeError(format!(
                "{} bytes, shorter than the {HEAD}-byte header",
                b.len()
            )));
        }
        let mut r = Reader(b);
        let mut m = IslandMsg::read_head(&mut r);
        let (n, k, t) = (
            m.population as usize,
            m.n_stats as usize,
            m.text_len as usize,
        );
        let (nv, ns) = (m.n_violations as usize, m.n_strategy as usize);
        if n > MAX_POPULATION
            || k > MAX_EPOCH_GENERATIONS
            || t > MAX_TEXT
            || nv > MAX_POPULATION
            || ns > MAX_STRATEGY
        {
            return Err(DecodeError(format!(
                "population {n}, {k} statistics rows, {t} text bytes, {nv} violations, {ns} \
                 state numbers: beyond the limits ({MAX_POPULATION}, {MAX_EPOCH_GENERATIONS}, \
                 {MAX_TEXT}, {MAX_POPULATION}, {MAX_STRATEGY})"
            )));
        }
        let want = 16 * n + 8 * (nv + ns) + STAT * k + t;
        if r.0.len() != want {
            return Err(DecodeError(format!(
                "{} bytes after the header, expected {want}",
                r.0.len()
            )));
        }
        m.read_body(&mut r);
        Ok(m)
    }

    /// The fixed fields of the byte form (the reader holds at least [`HEAD`] bytes).
    fn read_head(r: &mut Reader<'_>) -> IslandMsg {
        let mut m = IslandMsg::new(0);
        m.run_id = r.u64();
        m.config_hash = r.u64();
        m.kind = r.u32();
        m.worker = r.u32();
        m.island = r.u32();
        m.epoch = r.u32();
        m.generations = r.u32();
        m.population = r.u32();
        m.initial = r.u32();
        m.n_stats = r.u32();
        m.generation = r.u64();
        m.evaluations = r.u64();
        m.best_chromosome = r.u64();
        m.best_objective = r.f64();
        m.rng_seed = r.take();
        m.rng_stream = r.u64();
        m.rng_word_pos = [r.u64(), r.u64()];
        m.eval_nanos = r.u64();
        m.kernel_nanos = r.u64();
        m.text_len = r.u32();
        m.batch = r.u32();
        m.best_violation = r.f64();
        m.n_violations = r.u32();
        m.n_strategy = r.u32();
        m
    }

    /// The variable parts, as many as the head's counts say (the reader holds exactly them).
    fn read_body(&mut self, r: &mut Reader<'_>) {
        let (n, k, t) = (
            self.population as usize,
            self.n_stats as usize,
            self.text_len as usize,
        );
        let (nv, ns) = (self.n_violations as usize, self.n_strategy as usize);
        for i in 0..n {
            self.members[i] = r.u64();
        }
        for i in 0..n {
            self.objectives[i] = r.f64();
        }
        for i in 0..nv {
            self.violations[i] = r.f64();
        }
        for i in 0..ns {
            self.strategy[i] = r.f64();
        }
        for g in self.stats[..k].iter_mut() {
            *g = GenStat {
                generation: r.u64(),
                evaluations: r.u64(),
                best: r.f64(),
                mean: r.f64(),
                worst: r.f64(),
                std: r.f64(),
                hamming_to_best: r.f64(),
                best_so_far: r.u64(),
                best_so_far_objective: r.f64(),
            };
        }
        self.text[..t].copy_from_slice(r.0);
    }
}

/// Little-endian fields read off the front of a byte slice (the caller checks the length).
struct Reader<'a>(&'a [u8]);

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut a = [0u8; N];
        a.copy_from_slice(&self.0[..N]);
        self.0 = &self.0[N..];
        a
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    fn f64(&mut self) -> f64 {
        f64::from_le_bytes(self.take())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn expect() -> Expect {
        Expect {
            run_id: 7,
            config_hash: 9,
            islands: 4,
            workers: 2,
            mask: (1 << 51) - 1,
        }
    }

    fn good_result() -> IslandMsg {
        let mut m = IslandMsg::new(kind::EPOCH_RESULT);
        m.run_id = 7;
        m.config_hash = 9;
        m.island = 3;
        m.worker = 1;
        m.population = 10;
        m.generations = 5;
        m.n_stats = 5;
        m.best_objective = 1.0;
        for i in 0..10 {
            m.members[i] = i as u64;
            m.objectives[i] = 1.0 + i as f64;
        }
        m
    }

    #[test]
    fn a_good_message_passes() {
        assert_eq!(
            good_result().validate(&expect(), &[kind::EPOCH_RESULT]),
            Ok(())
        );
    }

    #[test]
    fn every_bad_field_is_named() {
        type Mutation = Box<dyn Fn(&mut IslandMsg)>;
        let cases: Vec<(Mutation, &str)> = vec![
            (Box::new(|m| m.run_id = 8), "run id"),
            (Box::new(|m| m.config_hash = 1), "config hash"),
            (Box::new(|m| m.kind = 99), "unexpected kind"),
            (Box::new(|m| m.island = 4), "island 4 of 4"),
            (Box::new(|m| m.worker = 2), "worker 2 of 2"),
            (Box::new(|m| m.population = 0), "population 0"),
            (Box::new(|m| m.population = 5000), "population 5000"),
            (Box::new(|m| m.generations = 1000), "1000 generations"),
            (Box::new(|m| m.objectives[3] = f64::NAN), "member 3 is NaN"),
            (Box::new(|m| m.members[2] = 1 << 60), "member 2"),
            (Box::new(|m| m.n_stats = 2), "2 statistics rows"),
            (Box::new(|m| m.text_len = 100_000), "text length"),
            (Box::new(|m| m.initial = 2), "initial flag 2"),
        ];
        for (mutate, needle) in cases {
            let mut m = good_result();
            mutate(&mut m);
            let e = m
                .validate(&expect(), &[kind::EPOCH_RESULT])
                .expect_err(needle)
                .to_string();
            assert!(e.contains(needle), "{e} lacks {needle}");
        }
    }

    #[test]
    fn text_round_trips_and_truncates_on_a_char_boundary() {
        let mut m = IslandMsg::new(kind::ERROR);
        m.set_text("worker failed: é");
        assert_eq!(m.text(), "worker failed: é");
        m.set_text(&"é".repeat(400));
        assert!(m.text().chars().all(|c| c == 'é'));
        assert!(m.text_len as usize <= MAX_TEXT);
    }

    /// Property tests: messages from random bytes and good messages with random field values.
    /// `validate` never panics, and accepts exactly the messages [`well_formed`] (an independent
    /// statement of the rules) accepts; an accepted message converts without a panic.
    mod props {
        use super::*;
        use proptest::prelude::*;

        const KINDS: [u32; 5] = [
            kind::HELLO,
            kind::EPOCH_REQUEST,
            kind::EPOCH_RESULT,
            kind::SHUTDOWN,
            kind::ERROR,
        ];

        /// The rules, written out independently of `validate`.
        fn well_formed(m: &IslandMsg, e: &Expect, kinds: &[u32]) -> bool {
            if !kinds.contains(&m.kind)
                || m.run_id != e.run_id
                || m.config_hash != e.config_hash
                || m.worker >= e.workers
                || m.text_len as usize > MAX_TEXT
            {
                return false;
            }
            if [kind::HELLO, kind::SHUTDOWN, kind::ERROR].contains(&m.kind) {
                return true;
            }
            let n = m.population as usize;
            let island_ok = m.island < e.islands
                && (2..=MAX_POPULATION).contains(&n)
                && m.initial <= 1
                && m.generations as usize <= MAX_EPOCH_GENERATIONS
                && m.members[..n].iter().all(|c| c & !e.mask == 0);
            if !island_ok {
                return false;
            }
            let evaluated = m.kind == kind::EPOCH_RESULT || m.initial == 0;
            if evaluated
                && m.objectives[..n]
                    .iter()
                    .any(|v| v.is_nan() || *v == f64::NEG_INFINITY)
            {
                return false;
            }
            if m.kind == kind::EPOCH_RESULT {
                return m.n_stats == m.generations + m.initial
                    && (m.best_objective.is_finite() || m.best_objective == f64::INFINITY);
            }
            true
        }

        /// A message read field by field from bytes (cycled), as a receiver would see garbage.
        fn from_bytes(b: &[u8]) -> IslandMsg {
            let mut it = b.iter().copied().cycle();
            let mut u64_ = || u64::from_le_bytes(std::array::from_fn(|_| it.next().unwrap_or(0)));
            let mut m = IslandMsg::new(0);
            m.run_id = u64_();
            m.config_hash = u64_();
            let w = u64_();
            (m.kind, m.worker) = (w as u32, (w >> 32) as u32);
            let w = u64_();
            (m.island, m.epoch) = (w as u32, (w >> 32) as u32);
            let w = u64_();
            (m.generations, m.population) = (w as u32, (w >> 32) as u32);
            let w = u64_();
            (m.initial, m.n_stats) = (w as u32, (w >> 32) as u32);
            m.generation = u64_();
            m.evaluations = u64_();
            m.best_chromosome = u64_();
            m.best_objective = f64::from_bits(u64_());
            for c in m.rng_seed.chunks_mut(8) {
                c.copy_from_slice(&u64_().to_le_bytes());
            }
            m.rng_stream = u64_();
            m.rng_word_pos = [u64_(), u64_()];
            let w = u64_();
            (m.text_len, m.batch) = (w as u32, (w >> 32) as u32);
            for i in 0..MAX_POPULATION {
                m.members[i] = u64_();
                m.objectives[i] = f64::from_bits(u64_());
            }
            for i in 0..MAX_TEXT / 8 {
                m.text[8 * i..8 * i + 8].copy_from_slice(&u64_().to_le_bytes());
            }
            m
        }

        /// Small numbers near the limits, or anything.
        fn num() -> impl Strategy<Value = u32> {
            prop_oneof![0u32..8, 1020u32..1030, 250u32..260, any::<u32>()]
        }

        fn float() -> impl Strategy<Value = f64> {
            prop_oneof![
                Just(f64::NAN),
                Just(f64::INFINITY),
                Just(f64::NEG_INFINITY),
                Just(1e-9),
                any::<f64>(),
            ]
        }

        fn check(m: &IslandMsg, kinds: &[u32]) -> Result<(), TestCaseError> {
            let e = expect();
            let got = m.validate(&e, kinds);
            prop_assert_eq!(got.is_ok(), well_formed(m, &e, kinds), "{:?}", got);
            if got.is_ok() && [kind::EPOCH_REQUEST, kind::EPOCH_RESULT].contains(&m.kind) {
                let (s, stats) = crate::fabric::convert::from_msg(m);
                prop_assert_eq!(s.members.len(), m.population as usize);
                prop_assert!(stats.len() <= MAX_EPOCH_GENERATIONS);
            }
            let _ = m.text();
            Ok(())
        }

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(512))]

            #[test]
            fn random_bytes_never_panic_nor_pass_malformed(
                bytes in proptest::collection::vec(any::<u8>(), 1..256),
                ours in any::<bool>(),
                k in 0usize..6,
            ) {
                let mut m = from_bytes(&bytes);
                if ours {
                    // the right run and config, so the deeper checks are reached too
                    let e = expect();
                    m.run_id = e.run_id;
                    m.config_hash = e.config_hash;
                    m.kind = KINDS.get(k).copied().unwrap_or(m.kind);
                    m.worker %= 3;
                }
                check(&m, &KINDS)?;
                check(&m, &[kind::EPOCH_RESULT])?;
                check(&m, &[kind::HELLO, kind::SHUTDOWN])?;
            }

            #[test]
            fn random_field_values_never_panic_nor_pass_malformed(
                kind_i in 0usize..6,
                worker in num(),
                island in num(),
                population in num(),
                generations in num(),
                initial in 0u32..4,
                n_stats in num(),
                text_len in prop_oneof![0u32..600, any::<u32>()],
                best in float(),
                at in 0usize..MAX_POPULATION,
                member in prop_oneof![Just(1u64 << 51), Just(1u64 << 63), 0u64..(1 << 51)],
                objective in float(),
            ) {
                let mut m = good_result();
                m.kind = KINDS.get(kind_i).copied().unwrap_or(99);
                m.worker = worker;
                m.island = island;
                m.population = population;
                m.generations = generations;
                m.initial = initial;
                m.n_stats = n_stats;
                m.text_len = text_len;
                m.best_objective = best;
                m.members[at] = member;
                m.objectives[at] = objective;
                check(&m, &KINDS)?;
                check(&m, &[kind::EPOCH_RESULT])?;
                check(&m, &[kind::EPOCH_REQUEST, kind::SHUTDOWN])?;
            }
        }
    }

    #[test]
    fn the_byte_form_round_trips_and_refuses_bad_lengths() {
        let mut m = good_result();
        m.stats[2].best = 3.5;
        m.rng_word_pos = [5, 6];
        m.set_text("é!");
        let b = m.to_bytes();
        let back = IslandMsg::from_bytes(&b).expect("decodes");
        assert_eq!(back.to_bytes(), b);
        assert_eq!(back.members[..10], m.members[..10]);
        assert_eq!(back.stats[..5], m.stats[..5]);
        assert_eq!(back.text(), "é!");
        assert!(IslandMsg::from_bytes(&b[..b.len() - 1]).is_err());
        assert!(IslandMsg::from_bytes(&b[..10]).is_err());
        let mut longer = b.clone();
        longer.push(0);
        assert!(IslandMsg::from_bytes(&longer).is_err());
        let mut huge = b;
        huge[8 * 2 + 4 * 5..8 * 2 + 4 * 6].copy_from_slice(&u32::MAX.to_le_bytes());
        let e = IslandMsg::from_bytes(&huge).expect_err("refused");
        assert!(e.0.contains("beyond the limits"), "{e}");
    }
}
