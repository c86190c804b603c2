//! The island model as pure logic: island states, one epoch of one island,
//! migration along a topology, the run's global statistics, and the checkpoint. No IPC here:
//! [`Executor`] is the seam where the in-process reference path and the worker processes plug in.
//!
//! The determinism contract follows from the shape. An island's epoch is a pure function of its
//! state (members, objectives, RNG state, counters), whoever runs it. An epoch completes for all
//! islands before any migrant moves; emigrants are chosen from the post-epoch populations;
//! immigrants are applied in destination order, then source order, then emigrant order; ties
//! break by index; the random choices of migration draw from streams derived from (seed, epoch,
//! island). The chromosome cache lives for one epoch of one island, so evaluation counts do not
//! depend on placement or on a restart from a checkpoint.

use crate::error::BadInput;
use crate::search::encoding::{Chromosome, Encoding};
use crate::search::operators::Operators;
use crate::search::population::{self, GenerationStats};
use crate::search::problem::Problem;
use crate::search::run::{self, StopReason, StopRule};
use crate::search::score::{self, Constraints, Score};
pub use crate::search::topology::{Emigrants, Replacement, Topology, TopologyName};
use rand::Rng;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// Largest island population the island model takes (what one wire message carries).
pub const MAX_POPULATION: usize = 1024;
/// Largest number of generations in one epoch (what one wire message carries).
pub const MAX_EPOCH_GENERATIONS: usize = 256;

/// The island model's plan for a run: what [`drive`] needs besides the state.
#[derive(Debug, Clone, PartialEq)]
pub struct Archipelago {
    /// The run's seed (island streams and migration streams derive from it).
    pub seed: u64,
    /// Every island's operators, island by island (one entry = the seed's single population).
    pub operators: Vec<Operators>,
    /// The stopping rule over the run's global statistics.
    pub stop: StopRule,
    /// Generations per epoch.
    pub interval: usize,
    /// Emigrants per island per epoch.
    pub migrants: usize,
    /// Who sends to whom.
    pub topology: Topology,
    /// How emigrants are chosen.
    pub emigrants: Emigrants,
    /// What an immigrant replaces.
    pub replacement: Replacement,
}

impl Archipelago {
    /// The run's constraint rule (one for every island: `ga.constraints`).
    pub fn constraints(&self) -> Constraints {
        self.operators
            .first()
            .map(|o| o.common.constraints)
            .unwrap_or_default()
    }
}

/// Base of the RNG streams of emigrant selection (stream = base + epoch * N + island).
const EMIGRANT_STREAMS: u64 = 1 << 48;
/// Base of the RNG streams of random replacement.
const REPLACEMENT_STREAMS: u64 = 1 << 49;

/// An island between epochs is the one population state of every algorithm.
pub use crate::search::population::{Population, RngState};

/// Runs `generations` generations of one island (after evaluating its initial population if
/// needed). Returns the statistics of every generation produced (the initial one included).
pub fn run_epoch<P: Problem>(
    problem: &P,
    enc: &Encoding,
    ops: &Operators,
    state: &mut Population,
    generations: usize,
) -> Vec<GenerationStats> {
    let mut cache = HashMap::new();
    let mut stats = Vec::with_capacity(generations + 1);
    if state.initial() {
        stats.push(run::evaluate(state, problem, enc, ops, &mut cache));
    }
    for _ in 0..generations {
        stats.push(run::step(state, problem, enc, ops, &mut cache));
    }
    stats
}

/// [`run_epoch`] for several islands at once (a worker's share of an epoch, the in-process
/// archipelago): generation by generation, every island breeds serially from its own stream and
/// the union of their new designs is evaluated together in full batches
/// ([`run::step_together`]). Each island has its own cache for the epoch and ends exactly as
/// [`run_epoch`] alone would leave it, with the same statistics. `ops[i]` is `states[i]`'s.
pub fn run_epochs<P: Problem>(
    problem: &P,
    enc: &Encoding,
    ops: &[Operators],
    states: &mut [Population],
    generations: usize,
) -> Vec<Vec<GenerationStats>> {
    assert_eq!(ops.len(), states.len(), "one set of operators per island");
    let n = states.len();
    let mut caches: Vec<HashMap<Chromosome, Score>> = (0..n).map(|_| HashMap::new()).collect();
    let mut stats: Vec<Vec<GenerationStats>> = (0..n)
        .map(|_| Vec::with_capacity(generations + 1))
        .collect();
    // The islands still to be evaluated first (together), then every island steps together.
    let first: Vec<usize> = (0..n).filter(|&i| states[i].initial()).collect();
    if !first.is_empty() {
        let mut pops: Vec<&mut Population> = Vec::with_capacity(first.len());
        let mut cs: Vec<&mut HashMap<Chromosome, Score>> = Vec::with_capacity(first.len());
        for ((i, p), c) in states.iter_mut().enumerate().zip(caches.iter_mut()) {
            if first.contains(&i) {
                pops.push(p);
                cs.push(c);
            }
        }
        let o: Vec<Operators> = first.iter().map(|&i| ops[i]).collect();
        for (&i, st) in first
            .iter()
            .zip(run::step_together(problem, enc, &o, &mut pops, &mut cs))
        {
            stats[i].push(st);
        }
    }
    for _ in 0..generations {
        let mut pops: Vec<&mut Population> = states.iter_mut().collect();
        let mut cs: Vec<&mut HashMap<Chromosome, Score>> = caches.iter_mut().collect();
        for (v, st) in stats
            .iter_mut()
            .zip(run::step_together(problem, enc, ops, &mut pops, &mut cs))
        {
            v.push(st);
        }
    }
    stats
}

/// One row of epochs.csv.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochRow {
    /// Epoch.
    pub epoch: u32,
    /// Island.
    pub island: usize,
    /// Generations bred after the epoch.
    pub generation: u64,
    /// Best objective in the population.
    pub best: f64,
    /// Mean objective.
    pub mean: f64,
    /// Population digest after the epoch (before migration).
    pub digest: String,
}

/// One row of migrations.csv.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MigrationRow {
    /// Epoch after which it moved.
    pub epoch: u32,
    /// Source island.
    pub from: usize,
    /// Destination island.
    pub to: usize,
    /// The migrant.
    pub chromosome: Chromosome,
    /// Its objective.
    pub objective: f64,
    /// Whether it replaced an individual (false when `worst-if-better` kept the worst).
    pub accepted: bool,
}

/// The whole state of an island run between epochs: what a checkpoint holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunState {
    /// Hash of the resolved config it belongs to.
    pub config_hash: String,
    /// Next epoch to run.
    pub epoch: u32,
    /// Islands.
    pub islands: Vec<Population>,
    /// Global statistics per generation.
    pub history: Vec<GenerationStats>,
    /// epochs.csv rows.
    pub epochs: Vec<EpochRow>,
    /// migrations.csv rows.
    pub migrations: Vec<MigrationRow>,
    /// Set when the run has stopped.
    pub stop: Option<StopReason>,
}

/// A run state bincode cannot write or read.
#[derive(Debug, thiserror::Error)]
pub enum CodecError {
    /// Encoding failed.
    #[error("cannot encode the checkpoint: {0}")]
    Encode(#[from] bincode::error::EncodeError),
    /// The bytes are no run state.
    #[error("not a ridega checkpoint: {0}")]
    Decode(#[from] bincode::error::DecodeError),
}

impl BadInput for CodecError {
    /// Bytes that are no run state are bad input; a state that cannot be written is not.
    fn is_bad_input(&self) -> bool {
        matches!(self, CodecError::Decode(_))
    }
}

/// Runs one epoch of a set of islands: in-process, or on worker processes.
pub trait Executor {
    /// Runs `generations` generations of every island in `islands` (sorted by index) and
    /// returns them with their per-generation statistics, in the same order.
    fn run_epoch(
        &mut self,
        epoch: u32,
        islands: Vec<Population>,
        generations: usize,
    ) -> exec::Result<Vec<(Population, Vec<GenerationStats>)>>;
}

/// Error type of executors, kept free of any IPC crate.
pub mod exec {
    use crate::error::BadInput;

    /// What an executor's failure carries: the error of the layer that failed (a transport's,
    /// a worker pool's), boxed, so that the search layer names no IPC crate.
    pub type Cause = Box<dyn std::error::Error + Send + Sync + 'static>;

    /// An executor failure, as the error of what failed.
    #[derive(Debug, thiserror::Error)]
    pub enum ExecError {
        /// SIGINT/SIGTERM: stop at the last completed epoch.
        #[error("interrupted")]
        Interrupted,
        /// A worker could not load the run's config (it exited with code 2 before its hello),
        /// or the transport's settings are unusable: bad input, not a crash, so it is not
        /// respawned.
        #[error(transparent)]
        Config(Cause),
        /// Anything else.
        #[error(transparent)]
        Failed(Cause),
    }

    impl PartialEq for ExecError {
        /// The same kind of failure with the same message.
        fn eq(&self, other: &ExecError) -> bool {
            match (self, other) {
                (ExecError::Interrupted, ExecError::Interrupted) => true,
                (ExecError::Config(a), ExecError::Config(b))
                | (ExecError::Failed(a), ExecError::Failed(b)) => a.to_string() == b.to_string(),
                _ => false,
            }
        }
    }

    impl BadInput for ExecError {
        fn is_bad_input(&self) -> bool {
            matches!(self, ExecError::Config(_))
        }
    }

    /// Executor result.
    pub type Result<T> = std::result::Result<T, ExecError>;
}

/// The reference path: every island in this process, stepped together generation by
/// generation ([`run_epochs`]): each breeds from its own stream, then the union of their new
/// designs is evaluated in full batches in parallel.
#[derive(Debug)]
pub struct InProcess<'a, P: Problem> {
    /// The problem.
    pub problem: &'a P,
    /// The layout.
    pub encoding: &'a Encoding,
    /// Operators per island.
    pub operators: Vec<Operators>,
}

impl<P: Problem> Executor for InProcess<'_, P> {
    fn run_epoch(
        &mut self,
        _epoch: u32,
        islands: Vec<Population>,
        generations: usize,
    ) -> exec::Result<Vec<(Population, Vec<GenerationStats>)>> {
        let mut islands = islands;
        let ops: Vec<Operators> = islands.iter().map(|s| self.operators[s.index]).collect();
        let stats = run_epochs(self.problem, self.encoding, &ops, &mut islands, generations);
        Ok(islands.into_iter().zip(stats).collect())
    }
}

/// Merges the islands' statistics of one generation into the run's (serial, island order).
pub fn merge_stats(per_island: &[(&GenerationStats, usize)]) -> GenerationStats {
    let total: f64 = per_island.iter().map(|(_, n)| *n as f64).sum();
    let mut best = f64::INFINITY;
    let mut worst = f64::NEG_INFINITY;
    let (mut sum, mut sum2, mut ham, mut evals) = (0.0, 0.0, 0.0, 0u64);
    let mut bsf = (0u64, f64::INFINITY);
    for (s, n) in per_island {
        let n = *n as f64;
        best = best.min(s.best);
        worst = worst.max(s.worst);
        sum += n * s.mean;
        sum2 += n * (s.std * s.std + s.mean * s.mean);
        ham += n * s.hamming_to_best;
        evals += s.evaluations;
        if s.best_so_far_objective < bsf.1 {
            bsf = (s.best_so_far, s.best_so_far_objective);
        }
    }
    let mean = sum / total;
    GenerationStats {
        generation: per_island.first().map(|(s, _)| s.generation).unwrap_or(0),
        evaluations: evals,
        best,
        mean,
        worst,
        std: (sum2 / total - mean * mean).max(0.0).sqrt(),
        hamming_to_best: ham / total,
        best_so_far: bsf.0,
        best_so_far_objective: bsf.1,
    }
}

/// Indices of the emigrants of an island (`best`: the first `k` of `ranked`, its strategy's
/// ranking of its members).
fn emigrants(
    s: &Population,
    k: usize,
    ranked: impl FnOnce() -> Vec<usize>,
    policy: Emigrants,
    seed: u64,
    epoch: u32,
    n_islands: usize,
) -> Vec<usize> {
    match policy {
        Emigrants::Best => {
            let mut order = ranked();
            order.truncate(k);
            order
        }
        Emigrants::Random => {
            let stream = EMIGRANT_STREAMS + u64::from(epoch) * n_islands as u64 + s.index as u64;
            let mut r = population::island_rng(seed, stream);
            let mut idx: Vec<usize> = (0..s.members.len()).collect();
            // Partial Fisher-Yates: the first k of a seeded shuffle.
            for i in 0..k.min(idx.len()) {
                let j = r.random_range(i..idx.len());
                idx.swap(i, j);
            }
            idx.truncate(k);
            idx
        }
    }
}

/// Moves `migrants` emigrants of every island along `edges` (sorted by (to, from)); designs
/// compare under `mode`. Each island's strategy (`ops[i]` is island i's) ranks its emigrants,
/// names its worst member and places its immigrants.
#[allow(clippy::too_many_arguments)] // the migration policy, spelled out
pub fn migrate(
    islands: &mut [Population],
    ops: &[Operators],
    edges: &[(usize, usize)],
    migrants: usize,
    emigrant_policy: Emigrants,
    replacement: Replacement,
    mode: Constraints,
    seed: u64,
    epoch: u32,
) -> Vec<MigrationRow> {
    let n = islands.len();
    // Emigrants are chosen from the post-epoch populations, before anything arrives.
    let outgoing: Vec<Vec<(Chromosome, Score)>> = islands
        .iter()
        .map(|s| {
            let strategy = ops[s.index].strategy();
            emigrants(
                s,
                migrants,
                || strategy.ranked(s, mode),
                emigrant_policy,
                seed,
                epoch,
                n,
            )
            .into_iter()
            .map(|i| (s.members[i], s.score(i)))
            .collect()
        })
        .collect();
    let mut log = Vec::new();
    #[allow(clippy::needless_range_loop)] // `to` also derives the stream and filters the edges
    for to in 0..n {
        let stream = REPLACEMENT_STREAMS + u64::from(epoch) * n as u64 + to as u64;
        let mut r = population::island_rng(seed, stream);
        let strategy = ops[to].strategy();
        for &(from, _) in edges.iter().filter(|(_, t)| *t == to) {
            for &(c, j) in &outgoing[from] {
                let dest = &mut islands[to];
                let worst = strategy.worst(dest, mode);
                let slot = match replacement {
                    Replacement::Worst => Some(worst),
                    Replacement::WorstIfBetter => {
                        score::less(j, dest.score(worst), mode).then_some(worst)
                    }
                    Replacement::Random => Some(r.random_range(0..dest.members.len())),
                };
                if let Some(i) = slot {
                    strategy.place(dest, i, c, j, mode);
                }
                log.push(MigrationRow {
                    epoch,
                    from,
                    to,
                    chromosome: c,
                    objective: j.value,
                    accepted: slot.is_some(),
                });
            }
        }
    }
    log
}

impl RunState {
    /// The state before the first epoch.
    pub fn new(plan: &Archipelago, enc: &Encoding, config_hash: String) -> RunState {
        let islands = plan
            .operators
            .iter()
            .enumerate()
            .map(|(i, ops)| ops.initial(enc, plan.seed, i))
            .collect();
        RunState {
            config_hash,
            epoch: 0,
            islands,
            history: Vec::new(),
            epochs: Vec::new(),
            migrations: Vec::new(),
            stop: None,
        }
    }

    /// The best-ever (island, chromosome, objective): lowest objective, then lowest island.
    pub fn best(&self) -> (usize, Chromosome, f64) {
        let (i, c, s) = self.best_by(Constraints::Penalty);
        (i, c, s.value)
    }

    /// The best-ever (island, chromosome, score) under a constraint rule (lowest island on
    /// ties).
    pub fn best_by(&self, mode: Constraints) -> (usize, Chromosome, Score) {
        let b = score::best_index(self.islands.len(), |i| self.islands[i].best_score(), mode);
        let s = &self.islands[b];
        (s.index, s.best.0, s.best_score())
    }

    /// Total evaluations.
    pub fn evaluations(&self) -> u64 {
        self.islands.iter().map(|s| s.evaluations).sum()
    }

    /// Serialises the state (bincode, exact for every float).
    pub fn to_bytes(&self) -> Result<Vec<u8>, CodecError> {
        Ok(bincode::serde::encode_to_vec(
            self,
            bincode::config::standard(),
        )?)
    }

    /// Reads a state written by [`RunState::to_bytes`].
    pub fn from_bytes(b: &[u8]) -> Result<RunState, CodecError> {
        Ok(bincode::serde::decode_from_slice(b, bincode::config::standard()).map(|(s, _)| s)?)
    }
}

/// The islands' own convergence test (`ga.tol_x`) at an epoch boundary: it holds when every
/// island's algorithm's test holds on its post-epoch population (an island of the GA, which has
/// none, keeps the run going), and gives the lowest island's reason.
fn islands_converged(
    plan: &Archipelago,
    islands: &[Population],
    enc: &Encoding,
) -> Option<StopReason> {
    let mut first = None;
    for s in islands {
        let r = plan.operators[s.index]
            .strategy()
            .converged(s, enc, plan.stop.tol_x)?;
        first.get_or_insert(r);
    }
    first
}

/// Drives epochs until the stop rule fires; `enc` is the chromosome's layout (the grid of the
/// islands' own convergence test). `after_epoch` sees the state after every completed epoch
/// (migration included): the place to write a checkpoint. An `Interrupted` executor leaves the
/// state at the last completed epoch.
///
/// The rules are checked at epoch boundaries on the run's statistics (the budget, the mean's
/// convergence, the stagnation of the run's best design so far, the cap), and the algorithms'
/// own tests on the post-epoch islands before migration, all of it in the checkpoint: so a
/// resumed run stops where the uninterrupted one does.
pub fn drive<E: Executor>(
    plan: &Archipelago,
    enc: &Encoding,
    state: &mut RunState,
    exec: &mut E,
    mut after_epoch: impl FnMut(&RunState),
) -> exec::Result<StopReason> {
    let isl = plan;
    let rule = plan.stop;
    let edges = isl.topology.edges(state.islands.len());
    let pops: Vec<usize> = state.islands.iter().map(|s| s.members.len()).collect();
    loop {
        if let Some(r) = state.stop {
            return Ok(r);
        }
        let generation = state.islands[0].generation as usize;
        let remaining = rule.max_generations.saturating_sub(generation);
        let gens = isl.interval.min(remaining);
        let done = exec.run_epoch(state.epoch, state.islands.clone(), gens)?;
        let mut per_island = Vec::with_capacity(done.len());
        for (s, st) in done {
            let i = s.index;
            state.islands[i] = s;
            per_island.push(st);
        }
        let rows = per_island.first().map(|v| v.len()).unwrap_or(0);
        for g in 0..rows {
            let parts: Vec<(&GenerationStats, usize)> = per_island
                .iter()
                .zip(&pops)
                .map(|(v, n)| (&v[g], *n))
                .collect();
            let mut merged = merge_stats(&parts);
            // The best so far over the whole run, not only this generation's islands.
            if let Some(prev) = state.history.last() {
                if prev.best_so_far_objective <= merged.best_so_far_objective {
                    merged.best_so_far = prev.best_so_far;
                    merged.best_so_far_objective = prev.best_so_far_objective;
                }
            }
            state.history.push(merged);
        }
        for s in &state.islands {
            let b = s.best_member(plan.constraints());
            state.epochs.push(EpochRow {
                epoch: state.epoch,
                island: s.index,
                generation: s.generation,
                best: s.objectives[b],
                mean: population::finite_moments(&s.objectives).0,
                digest: s.digest(),
            });
        }
        state.stop = crate::search::stop::stop_reason_with(&state.history, &rule, || {
            islands_converged(plan, &state.islands, enc)
        });
        if state.stop.is_none() && isl.migrants > 0 {
            let log = migrate(
                &mut state.islands,
                &plan.operators,
                &edges,
                isl.migrants,
                isl.emigrants,
                isl.replacement,
                plan.constraints(),
                plan.seed,
                state.epoch,
            );
            state.migrations.extend(log);
        }
        state.epoch += 1;
        after_epoch(state);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::search::operators::Algorithm;
    use crate::search::params::Common;

    struct Bowl;
    impl Problem for Bowl {
        fn objective(&self, x: &[f64]) -> f64 {
            1.0 + x.iter().map(|v| (v - 0.3).powi(2)).sum::<f64>()
        }
    }

    fn enc() -> Encoding {
        Encoding::new(vec![
            crate::search::encoding::Field::new("a", -1.0, 1.0, 1e-3),
            crate::search::encoding::Field::new("b", -1.0, 1.0, 1e-3),
        ])
        .expect("fits")
    }

    /// Four islands of 20, 30 generations, epochs of 5, 2 migrants, no convergence stop.
    fn plan(topology: TopologyName, emigrants: Emigrants, replacement: Replacement) -> Archipelago {
        Archipelago {
            seed: 1,
            operators: vec![
                Operators {
                    common: Common {
                        population: 20,
                        ..Common::paper()
                    },
                    ..Operators::paper()
                };
                4
            ],
            stop: StopRule {
                tolerance: 1e-3,
                window: 0,
                max_generations: 30,
                max_evaluations: 0,
                tol_x: 0.0,
                stagnation: 0,
            },
            interval: 5,
            migrants: 2,
            topology: Topology::Named(topology),
            emigrants,
            replacement,
        }
    }

    fn ring() -> Archipelago {
        plan(
            TopologyName::Ring,
            Emigrants::Best,
            Replacement::WorstIfBetter,
        )
    }

    fn run(plan: &Archipelago) -> RunState {
        let e = enc();
        let mut st = RunState::new(plan, &e, "test".into());
        let mut ex = InProcess {
            problem: &Bowl,
            encoding: &e,
            operators: plan.operators.clone(),
        };
        drive(plan, &e, &mut st, &mut ex, |_| {}).expect("runs");
        st
    }

    #[test]
    fn rng_state_round_trips_exactly() {
        let mut r = population::island_rng(5, 3);
        let _: u64 = r.random();
        let s = RngState::of(&r);
        let mut back = s.rng();
        assert_eq!(r.random::<u64>(), back.random::<u64>());
    }

    #[test]
    fn topologies_have_the_right_edges() {
        assert_eq!(
            Topology::Named(TopologyName::Ring).edges(3),
            vec![(2, 0), (0, 1), (1, 2)]
        );
        assert_eq!(Topology::Named(TopologyName::Full).edges(3).len(), 6);
        let star = Topology::Named(TopologyName::Star).edges(4);
        assert_eq!(star.len(), 6);
        assert!(star.iter().all(|&(a, b)| a == 0 || b == 0));
        assert_eq!(
            Topology::Edges(vec![[1, 0], [0, 1], [1, 0]]).edges(2),
            vec![(1, 0), (0, 1)]
        );
        assert!(Topology::Named(TopologyName::Ring).edges(1).is_empty());
    }

    #[test]
    fn island_run_is_deterministic_and_stops_at_max_generations() {
        let c = ring();
        let a = run(&c);
        let b = run(&c);
        assert_eq!(a, b);
        assert_eq!(a.stop, Some(StopReason::MaxGenerations));
        assert_eq!(a.history.len(), 31);
        assert_eq!(a.epoch, 6);
        assert!(a.islands.iter().all(|s| s.generation == 30));
        assert_eq!(a.epochs.len(), 6 * 4);
        // Ring, 2 migrants, after each of the first 5 epochs (none after the last).
        assert_eq!(a.migrations.len(), 5 * 4 * 2);
        assert!(a.best().2 < 1.01);
    }

    /// min Bowl subject to a + b >= 0.9 (violation max(0, 0.9 - a - b)): optimum at
    /// a = b = 0.45, value 1 + 2 * 0.15^2 = 1.045.
    struct Fenced;
    impl Problem for Fenced {
        fn objective(&self, x: &[f64]) -> f64 {
            Bowl.objective(x)
        }
        fn scores(&self, xs: &[Vec<f64>]) -> Vec<Score> {
            xs.iter()
                .map(|x| Score {
                    value: self.objective(x),
                    violation: (0.9 - x[0] - x[1]).max(0.0),
                })
                .collect()
        }
        // An odd batch, so that shared batches straddle the islands' designs.
        fn batch(&self) -> usize {
            5
        }
    }

    /// The ring with a GA, a DE, a CMA-ES and a GA island of 20 under Deb's rules.
    fn mixed() -> Archipelago {
        let mut c = ring();
        let mut base = Operators::paper();
        base.common = Common {
            population: 20,
            constraints: Constraints::Feasibility,
            ..Common::paper()
        };
        base.ga.selection = crate::search::ga::Selection::Tournament;
        c.operators = vec![
            base,
            Operators {
                algorithm: Algorithm::De,
                ..base
            },
            Operators {
                algorithm: Algorithm::Cmaes,
                ..base
            },
            base,
        ];
        c
    }

    /// The in-process executor of `c`'s islands on [`Fenced`].
    fn fenced<'a>(c: &Archipelago, e: &'a Encoding) -> InProcess<'a, Fenced> {
        InProcess {
            problem: &Fenced,
            encoding: e,
            operators: c.operators.clone(),
        }
    }

    #[test]
    fn a_heterogeneous_archipelago_under_debs_rules_finds_the_constrained_optimum_and_resumes_exactly(
    ) {
        let c = mixed();
        let e = enc();
        let mut ex = fenced(&c, &e);
        let mut whole = RunState::new(&c, &e, "t".into());
        let mut after_two = Vec::new();
        drive(&c, &e, &mut whole, &mut ex, |st| {
            if st.epoch == 2 {
                after_two = st.to_bytes().expect("encodes");
            }
        })
        .expect("runs");
        let (_, best, s) = whole.best_by(Constraints::Feasibility);
        assert_eq!(s.violation, 0.0, "the best is feasible");
        assert!(s.value < 1.045 + 1e-3, "{s:?} at {:?}", e.decode(best));
        // The CMA-ES island carries its state, the others none; every island its violations.
        assert!(!whole.islands[2].strategy.is_empty());
        assert!(whole.islands[0].strategy.is_empty() && whole.islands[1].strategy.is_empty());
        assert!(whole.islands.iter().all(|i| i.violations.len() == 20));
        // Resumed from the bytes after epoch 2 (a checkpoint), the run ends the same.
        let mut back = RunState::from_bytes(&after_two).expect("decodes");
        drive(&c, &e, &mut back, &mut ex, |_| {}).expect("resumes");
        assert_eq!(back, whole);
    }

    /// CMA-ES and DE islands with `tol_x` stop at the first epoch boundary where every island's
    /// own test holds (the lowest island's reason), and resumed from any epoch's bytes end the
    /// same; with a GA island among them the own tests never stop the run.
    #[test]
    fn islands_stop_when_every_islands_own_test_holds_and_resume_exactly() {
        let mut c = mixed();
        c.operators[0].algorithm = Algorithm::Cmaes;
        c.operators[3].algorithm = Algorithm::Cmaes;
        c.stop = StopRule {
            max_generations: 1000,
            tol_x: 1.0,
            ..c.stop
        };
        let e = enc();
        let mut ex = fenced(&c, &e);
        let mut whole = RunState::new(&c, &e, "t".into());
        let mut saved = Vec::new();
        let stop = drive(&c, &e, &mut whole, &mut ex, |st| {
            saved.push(st.to_bytes().expect("encodes"))
        })
        .expect("runs");
        assert_eq!(stop, StopReason::StepSize);
        let generation = whole.islands[0].generation as usize;
        assert!(
            generation < 300 && generation.is_multiple_of(c.interval),
            "{generation}"
        );
        for s in &whole.islands {
            let own = c.operators[s.index].strategy().converged(s, &e, 1.0);
            assert!(own.is_some(), "island {}", s.index);
        }
        for (k, bytes) in saved.iter().enumerate() {
            let mut back = RunState::from_bytes(bytes).expect("decodes");
            drive(&c, &e, &mut back, &mut ex, |_| {}).expect("resumes");
            assert_eq!(back, whole, "resumed after epoch {k}");
        }
        // A GA island has no own test: the run goes on to its cap.
        c.operators[3].algorithm = Algorithm::Ga;
        c.stop.max_generations = generation + 2 * c.interval;
        let mut st = RunState::new(&c, &e, "t".into());
        ex.operators = c.operators.clone();
        let stop = drive(&c, &e, &mut st, &mut ex, |_| {}).expect("runs");
        assert_eq!(stop, StopReason::MaxGenerations);
    }

    /// One island at a time (the executor before islands were stepped together), as the
    /// reference the joint step must reproduce.
    struct OneByOne<'a, P: Problem> {
        problem: &'a P,
        encoding: &'a Encoding,
        operators: Vec<Operators>,
    }

    impl<P: Problem> Executor for OneByOne<'_, P> {
        fn run_epoch(
            &mut self,
            _epoch: u32,
            islands: Vec<Population>,
            generations: usize,
        ) -> exec::Result<Vec<(Population, Vec<GenerationStats>)>> {
            Ok(islands
                .into_iter()
                .map(|mut s| {
                    let ops = self.operators[s.index];
                    let st = run_epoch(self.problem, self.encoding, &ops, &mut s, generations);
                    (s, st)
                })
                .collect())
        }
    }

    /// Islands stepped together (their new designs evaluated as one union, batches shared
    /// between islands) end bit for bit as islands stepped one at a time: every state, every
    /// statistic and every evaluation count, for a GA/DE/CMA-ES archipelago under Deb's rules
    /// and the seed's GA, on 1 and 3 threads, with islands that share designs after migration.
    #[test]
    fn islands_stepped_together_equal_islands_stepped_alone() {
        let e = enc();
        for c in [ring(), mixed()] {
            let mut alone = RunState::new(&c, &e, "t".into());
            let mut ex = OneByOne {
                problem: &Fenced,
                encoding: &e,
                operators: c.operators.clone(),
            };
            drive(&c, &e, &mut alone, &mut ex, |_| {}).expect("runs");
            for threads in [1, 3] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .expect("pool");
                let mut together = RunState::new(&c, &e, "t".into());
                let mut ex = InProcess {
                    problem: &Fenced,
                    encoding: &e,
                    operators: c.operators.clone(),
                };
                pool.install(|| drive(&c, &e, &mut together, &mut ex, |_| {}))
                    .expect("runs");
                assert_eq!(together, alone, "{threads} threads");
            }
        }
    }

    /// A worker's islands may arrive some evaluated and some not (a replayed first epoch next
    /// to a resumed one): each still ends as it would alone.
    #[test]
    fn run_epochs_takes_islands_in_different_phases() {
        let e = enc();
        let ops = Operators {
            common: Common {
                population: 20,
                ..Common::paper()
            },
            ..Operators::paper()
        };
        let fresh = ops.initial(&e, 9, 0);
        let mut evaluated = ops.initial(&e, 9, 1);
        run_epoch(&Bowl, &e, &ops, &mut evaluated, 3);
        let (mut a, mut b) = (fresh.clone(), evaluated.clone());
        let sa = run_epoch(&Bowl, &e, &ops, &mut a, 4);
        let sb = run_epoch(&Bowl, &e, &ops, &mut b, 4);
        let mut both = vec![fresh.clone(), evaluated.clone()];
        let st = run_epochs(&Bowl, &e, &[ops, ops], &mut both, 4);
        assert_eq!(both, vec![a, b]);
        assert_eq!(st, vec![sa, sb]);
        assert_eq!(st[0].len(), 5, "the initial evaluation and 4 generations");
        assert_eq!(st[1].len(), 4);
    }

    #[test]
    fn splitting_epochs_and_resuming_from_bytes_changes_nothing() {
        let c = plan(TopologyName::Full, Emigrants::Random, Replacement::Random);
        let whole = run(&c);
        let e = enc();
        let mut st = RunState::new(&c, &e, "test".into());
        let ops: Vec<Operators> = c.operators.clone();
        // Interrupt after epoch 2 by failing the executor, then resume from the serialised state.
        struct Stopper<'a> {
            inner: InProcess<'a, Bowl>,
            left: u32,
        }
        impl Executor for Stopper<'_> {
            fn run_epoch(
                &mut self,
                epoch: u32,
                islands: Vec<Population>,
                g: usize,
            ) -> exec::Result<Vec<(Population, Vec<GenerationStats>)>> {
                if self.left == 0 {
                    return Err(exec::ExecError::Interrupted);
                }
                self.left -= 1;
                self.inner.run_epoch(epoch, islands, g)
            }
        }
        let mut saved = Vec::new();
        let mut ex = Stopper {
            inner: InProcess {
                problem: &Bowl,
                encoding: &e,
                operators: ops.clone(),
            },
            left: 3,
        };
        let r = drive(&c, &e, &mut st, &mut ex, |s| {
            saved = s.to_bytes().expect("encodes")
        });
        assert_eq!(r, Err(exec::ExecError::Interrupted));
        let mut resumed = RunState::from_bytes(&saved).expect("checkpoint");
        assert_eq!(resumed.epoch, 3);
        let mut ex = InProcess {
            problem: &Bowl,
            encoding: &e,
            operators: ops,
        };
        drive(&c, &e, &mut resumed, &mut ex, |_| {}).expect("resumes");
        assert_eq!(resumed, whole);
    }

    #[test]
    fn worst_if_better_only_accepts_improvements_and_worst_always_replaces() {
        let e = enc();
        let ops = Operators {
            common: Common {
                population: 4,
                ..Common::paper()
            },
            ..Operators::paper()
        };
        let mut isl: Vec<Population> = (0..2).map(|i| ops.initial(&e, 1, i)).collect();
        isl[0].objectives = vec![1.0, 2.0, 3.0, 4.0];
        isl[1].objectives = vec![0.5, 5.0, 6.0, 7.0];
        let edges = vec![(1, 0), (0, 1)];
        let mut a = isl.clone();
        let log = migrate(
            &mut a,
            &[ops, ops],
            &edges,
            1,
            Emigrants::Best,
            Replacement::WorstIfBetter,
            Constraints::Penalty,
            1,
            0,
        );
        // Island 1's best (0.5) replaces island 0's worst (4.0); island 0's best (1.0) replaces 7.0.
        assert_eq!(a[0].objectives, vec![1.0, 2.0, 3.0, 0.5]);
        assert_eq!(a[1].objectives, vec![0.5, 5.0, 6.0, 1.0]);
        assert!(log.iter().all(|r| r.accepted));
        assert_eq!(a[0].best.1, 0.5);
        let mut b = isl.clone();
        b[1].objectives = vec![9.0, 9.5, 9.7, 9.9];
        let log = migrate(
            &mut b,
            &[ops, ops],
            &[(1, 0)],
            1,
            Emigrants::Best,
            Replacement::WorstIfBetter,
            Constraints::Penalty,
            1,
            0,
        );
        assert!(!log[0].accepted);
        assert_eq!(b[0].objectives, vec![1.0, 2.0, 3.0, 4.0]);
        let log = migrate(
            &mut b,
            &[ops, ops],
            &[(1, 0)],
            1,
            Emigrants::Best,
            Replacement::Worst,
            Constraints::Penalty,
            1,
            0,
        );
        assert!(log[0].accepted);
        assert_eq!(b[0].objectives, vec![1.0, 2.0, 3.0, 9.0]);
    }

    #[test]
    fn merged_stats_pool_the_islands() {
        let s = |best, mean, std, n_eval| GenerationStats {
            generation: 3,
            evaluations: n_eval,
            best,
            mean,
            worst: mean + 1.0,
            std,
            hamming_to_best: 2.0,
            best_so_far: 0,
            best_so_far_objective: best,
        };
        let a = s(1.0, 2.0, 0.0, 10);
        let b = s(0.5, 4.0, 0.0, 5);
        let m = merge_stats(&[(&a, 10), (&b, 30)]);
        assert_eq!(m.best, 0.5);
        assert_eq!(m.mean, 3.5);
        assert_eq!(m.evaluations, 15);
        // Two point masses at 2 (weight 1/4) and 4 (3/4): variance 0.75.
        assert!((m.std - 0.75_f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn digest_changes_with_the_population() {
        let e = enc();
        let ops = Operators {
            common: Common {
                population: 4,
                ..Common::paper()
            },
            ..Operators::paper()
        };
        let mut s = ops.initial(&e, 1, 0);
        s.objectives = vec![1.0; 4];
        let d = s.digest();
        s.objectives[2] = 1.5;
        assert_ne!(d, s.digest());
    }
}
