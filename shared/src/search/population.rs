//! A population: the plain data every algorithm evolves (members, scores, its RNG's exact
//! state, the best ever, counters, the algorithm's own state as numbers), how its members
//! compare under the constraint rule, and its statistics. No algorithm here: breeding is a
//! `strategy::Strategy`'s.
//!
//! Determinism: every random number of a generation is drawn serially from the population's own
//! stream (`ChaCha8Rng` seeded with the run's seed, stream = island index); every reduction
//! (mean, best, ties broken by index) is serial, so a population's statistics are the same bits
//! for any thread count.

use crate::search::encoding::{Chromosome, Encoding};
use crate::search::params::Common;
use crate::search::score::{self, Constraints, Score};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Statistics of one generation (generation 0 is the initial population).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GenerationStats {
    /// Generation index.
    pub generation: usize,
    /// Model evaluations run so far (cache hits excluded).
    pub evaluations: u64,
    /// Best objective in the population.
    pub best: f64,
    /// Mean objective of the population.
    pub mean: f64,
    /// Worst objective of the population.
    pub worst: f64,
    /// Standard deviation of the objective (population).
    pub std: f64,
    /// Mean Hamming distance to the population's best chromosome (bits).
    pub hamming_to_best: f64,
    /// Best-ever chromosome so far.
    pub best_so_far: Chromosome,
    /// Best-ever objective so far.
    pub best_so_far_objective: f64,
}

/// Mean, variance and largest value of the finite values of `j` (serial sums, in order); the
/// mean and variance are 0 and the largest is +inf when none is finite.
pub fn finite_moments(j: &[f64]) -> (f64, f64, f64) {
    let finite = || j.iter().copied().filter(|v| v.is_finite());
    let n = finite().count();
    if n == 0 {
        return (0.0, 0.0, f64::INFINITY);
    }
    let n = n as f64;
    let mean = finite().sum::<f64>() / n;
    let var = finite().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    let worst = finite().fold(f64::NEG_INFINITY, f64::max);
    (mean, var, worst)
}

/// The RNG of island `island` of a run seeded with `seed`.
pub fn island_rng(seed: u64, island: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(island);
    r
}

/// The index of the best (lowest; NaN worst; first on ties) objective.
pub fn best_index(j: &[f64]) -> usize {
    let mut b = 0;
    for (i, &v) in j.iter().enumerate() {
        let cur = j[b];
        if (v < cur) || (cur.is_nan() && !v.is_nan()) {
            b = i;
        }
    }
    b
}

/// The exact state of a ChaCha8 generator: how a population's RNG is written to a checkpoint
/// and carried on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct RngState {
    /// Seed.
    pub seed: [u8; 32],
    /// Stream.
    pub stream: u64,
    /// Word position.
    pub word_pos: u128,
}

impl RngState {
    /// Captures a generator.
    pub fn of(r: &ChaCha8Rng) -> RngState {
        RngState {
            seed: r.get_seed(),
            stream: r.get_stream(),
            word_pos: r.get_word_pos(),
        }
    }

    /// Rebuilds the generator.
    pub fn rng(&self) -> ChaCha8Rng {
        let mut r = ChaCha8Rng::from_seed(self.seed);
        r.set_stream(self.stream);
        r.set_word_pos(self.word_pos);
        r
    }
}

/// One population of any algorithm, the one state of the seed's single population and of every
/// island alike: what a checkpoint holds and a request to a worker carries (its fields and
/// their order are the checkpoint's and the wire's byte format). A generation
/// (`run::step`) breeds it serially from its own RNG through its algorithm's
/// `strategy::Strategy`, then evaluates the designs in parallel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Population {
    /// Island index (0 for the single population).
    pub index: usize,
    /// Chromosomes.
    pub members: Vec<Chromosome>,
    /// Their objectives (empty before the first evaluation).
    pub objectives: Vec<f64>,
    /// The population's RNG (stream `index` of the run's seed), as its exact state: plain data
    /// that a checkpoint and a wire message carry and validate; a generation rebuilds the
    /// generator from it and stores it back.
    pub rng: RngState,
    /// Best ever (chromosome, objective).
    pub best: (Chromosome, f64),
    /// Generations bred.
    pub generation: u64,
    /// Model evaluations run for this population (cache hits excluded).
    pub evaluations: u64,
    /// Each member's total relative constraint violation, kept under
    /// `ga.constraints = "feasibility"` only (empty otherwise: every comparison is by value).
    pub violations: Vec<f64>,
    /// The best-ever design's violation (0 under `penalty`; infinite before the first
    /// evaluation under `feasibility`, so any design beats "none yet").
    pub best_violation: f64,
    /// The algorithm's own state besides the members, written and read by its strategy only
    /// (CMA-ES's distribution, see `cmaes::state_len`; empty for the GA and
    /// DE).
    pub strategy: Vec<f64>,
}

impl Population {
    /// A fresh population of `common.population` uniformly random chromosomes drawn from
    /// stream `index` of the run's seed (not yet evaluated): every algorithm's first population
    /// (see `strategy::Strategy::initialise`).
    pub fn new(enc: &Encoding, common: &Common, seed: u64, index: usize) -> Population {
        let mut rng = island_rng(seed, index as u64);
        let mask = enc.mask();
        let members = (0..common.population)
            .map(|_| rng.random::<u64>() & mask)
            .collect();
        Population {
            index,
            members,
            objectives: Vec::new(),
            rng: RngState::of(&rng),
            best: (0, f64::INFINITY),
            generation: 0,
            evaluations: 0,
            violations: Vec::new(),
            best_violation: if common.constraints.tracks_violation() {
                f64::INFINITY
            } else {
                0.0
            },
            strategy: Vec::new(),
        }
    }

    /// Whether the population still has to be evaluated.
    pub fn initial(&self) -> bool {
        self.objectives.is_empty()
    }

    /// Member i's score (violation 0 when violations are not kept).
    pub fn score(&self, i: usize) -> Score {
        Score {
            value: self.objectives[i],
            violation: self.violations.get(i).copied().unwrap_or(0.0),
        }
    }

    /// The best-ever design's score.
    pub fn best_score(&self) -> Score {
        Score {
            value: self.best.1,
            violation: self.best_violation,
        }
    }

    /// The index of the best member under `mode` (first on ties).
    pub fn best_member(&self, mode: Constraints) -> usize {
        score::best_index(self.objectives.len(), |i| self.score(i), mode)
    }

    /// Members' indices best first under `mode` (ties by index).
    pub fn ranked(&self, mode: Constraints) -> Vec<usize> {
        let mut order: Vec<usize> = (0..self.objectives.len()).collect();
        order.sort_by(|&a, &b| score::cmp(self.score(a), self.score(b), mode).then(a.cmp(&b)));
        order
    }

    /// A 64-bit FNV-1a digest of the population (members and objective bits, and the
    /// violations and strategy state when it has them), as 16 hex digits.
    pub fn digest(&self) -> String {
        let mut h = crate::hash::Fnv1a::default();
        for (m, j) in self.members.iter().zip(&self.objectives) {
            h.eat(&m.to_le_bytes());
            h.eat(&j.to_bits().to_le_bytes());
        }
        for v in self.violations.iter().chain(&self.strategy) {
            h.eat(&v.to_bits().to_le_bytes());
        }
        format!("{:016x}", h.finish())
    }

    /// Records objectives (the seed's penalty rule) and updates the best-ever individual
    /// (first found wins ties).
    pub fn set_objectives(&mut self, j: Vec<f64>) {
        let b = best_index(&j);
        if j[b] < self.best.1 || self.best.1.is_nan() {
            self.best = (self.members[b], j[b]);
        }
        self.objectives = j;
    }

    /// Records the members' scores under a constraint rule and updates the best-ever
    /// individual (first found wins ties). Under `penalty` this is [`Self::set_objectives`].
    pub fn set_scores(&mut self, s: &[Score], mode: Constraints) {
        if !mode.tracks_violation() {
            self.set_objectives(s.iter().map(|x| x.value).collect());
            return;
        }
        self.objectives = s.iter().map(|x| x.value).collect();
        self.violations = s.iter().map(|x| x.violation).collect();
        let b = self.best_member(mode);
        if score::less(self.score(b), self.best_score(), mode) {
            self.best = (self.members[b], self.objectives[b]);
            self.best_violation = self.violations[b];
        }
    }

    /// Offers a design as the best ever (a migrant, a polished design).
    pub fn offer_best(&mut self, c: Chromosome, s: Score, mode: Constraints) {
        if score::less(s, self.best_score(), mode) {
            self.best = (c, s.value);
            if mode.tracks_violation() {
                self.best_violation = s.violation;
            }
        }
    }

    /// Sets member i (a migrant's arrival).
    pub fn put(&mut self, i: usize, c: Chromosome, s: Score, mode: Constraints) {
        self.members[i] = c;
        self.objectives[i] = s.value;
        if mode.tracks_violation() {
            self.violations[i] = s.violation;
        }
    }

    /// Statistics of the current (evaluated) population (the seed's penalty rule).
    pub fn stats(&self, evaluations: u64) -> GenerationStats {
        self.stats_by(evaluations, Constraints::Penalty)
    }

    /// Statistics of the current (evaluated) population; `best` is the best member's value
    /// under `mode`.
    pub fn stats_by(&self, evaluations: u64, mode: Constraints) -> GenerationStats {
        let j = &self.objectives;
        let n = j.len() as f64;
        let b = if mode.tracks_violation() {
            self.best_member(mode)
        } else {
            best_index(j)
        };
        // Mean, spread and worst of the members with a finite objective (a design whose
        // evaluation is not a number has J = inf and would make them inf or NaN); the same
        // bits as over all members when every J is finite.
        let (mean, var, worst) = finite_moments(j);
        let best_c = self.members[b];
        let ham = self
            .members
            .iter()
            .map(|c| (c ^ best_c).count_ones() as f64)
            .sum::<f64>()
            / n;
        GenerationStats {
            generation: self.generation as usize,
            evaluations,
            best: j[b],
            mean,
            worst,
            std: var.sqrt(),
            hamming_to_best: ham,
            best_so_far: self.best.0,
            best_so_far_objective: self.best.1,
        }
    }
}
