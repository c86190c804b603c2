//! A single-population run (no `[islands]`) as a state between two steps: what its checkpoint
//! holds and what [`crate::search::ga::run`] drives. A step is one generation of the search
//! (the initial population's evaluation first), or, once the search has stopped, one poll of
//! the polish. The state holds everything a step reads: the population (members, scores, RNG
//! state, counters, best ever, the CMA-ES distribution), the chromosome cache of the whole
//! search (it decides which designs count as new evaluations), the per-generation statistics
//! (the convergence window reads them), the stop reason and the polish under way. So a run
//! stopped between two steps and continued from the state ends with the same bits as a run
//! that was never stopped.

use crate::search::ga::{self, Chromosome, Encoding, GenerationStats, Operators, Population};
use crate::search::ga::{Problem, StopReason, StopRule};
use crate::search::polish::{self, Pattern};
use crate::search::score::{Constraints, Score};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// The whole state of a single-population run between two steps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SingleState {
    /// Hash of the resolved config it belongs to.
    pub config_hash: String,
    /// The population (index 0).
    pub population: Population,
    /// The score of every design the search evaluated.
    #[serde(with = "crate::search::score::serde_cache")]
    pub cache: HashMap<Chromosome, Score>,
    /// Per-generation statistics, generation 0 first (empty before the first step).
    pub history: Vec<GenerationStats>,
    /// Set when the search has stopped.
    pub stop: Option<StopReason>,
    /// The polish, once it has started.
    pub polish: Option<Pattern>,
}

/// What a step did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    /// A generation was evaluated (its statistics are last in the history).
    Generation,
    /// A poll of the polish ran.
    Poll,
    /// Nothing is left to do.
    Done,
}

impl SingleState {
    /// The state before the first step: the initial population of the run's seed.
    pub fn new(enc: &Encoding, ops: &Operators, seed: u64, config_hash: String) -> SingleState {
        SingleState {
            config_hash,
            population: Population::new(enc, ops, seed, 0),
            cache: HashMap::new(),
            history: Vec::new(),
            stop: None,
            polish: None,
        }
    }

    /// Takes one step. `polish` is the constraint rule of the polish and its budget as a
    /// function of the search's evaluations (`None`: no polish).
    pub fn step<P: Problem>(
        &mut self,
        problem: &P,
        enc: &Encoding,
        ops: &Operators,
        rule: &StopRule,
        polish: Option<(Constraints, &dyn Fn(u64) -> u64)>,
    ) -> Step {
        if self.stop.is_none() {
            let pop = &mut self.population;
            let stats = if self.history.is_empty() {
                pop.evaluate(problem, enc, ops, &mut self.cache)
            } else {
                pop.step(problem, enc, ops, &mut self.cache)
            };
            self.history.push(stats);
            self.stop = ga::stop_reason(&self.history, rule);
            return Step::Generation;
        }
        let Some((mode, budget)) = polish else {
            return Step::Done;
        };
        let used = self.population.evaluations;
        let p = match &mut self.polish {
            Some(p) if p.done.is_some() => return Step::Done,
            Some(p) => p,
            None => {
                let start = self.population.best.0;
                let score = self.population.best_score();
                self.polish.insert(Pattern::new(enc, start, score))
            }
        };
        p.step(problem, enc, mode, budget(used));
        Step::Poll
    }

    /// Whether nothing is left to do (with the polish, when `polish` is true).
    pub fn finished(&self, polish: bool) -> bool {
        self.stop.is_some() && (!polish || self.polish.as_ref().is_some_and(|p| p.done.is_some()))
    }

    /// The search's outcome (once it has stopped).
    pub fn outcome(&self) -> ga::RunOutcome {
        let pop = &self.population;
        let lookups = pop.members.len() as u64 * self.history.len() as u64;
        ga::RunOutcome {
            best: pop.best,
            best_violation: pop.best_violation,
            history: self.history.clone(),
            evaluations: pop.evaluations,
            cache_hits: lookups - pop.evaluations,
            stop: self.stop.unwrap_or(StopReason::MaxGenerations),
        }
    }

    /// The polish's outcome, when it has ended.
    pub fn polished(&self) -> Option<polish::Polished> {
        self.polish
            .as_ref()
            .filter(|p| p.done.is_some())
            .map(Pattern::result)
    }
}
