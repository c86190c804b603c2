//! A single-population run (no `[islands]`) as a state between two steps: what its checkpoint
//! holds and what [`run()`] drives. A step is one generation of the search
//! (the initial population's evaluation first), or, once the search has stopped, one poll of
//! the polish. The state holds everything a step reads: the population (members, scores, RNG
//! state, counters, best ever, the CMA-ES distribution), the chromosome cache of the whole
//! search (it decides which designs count as new evaluations), the per-generation statistics
//! (the convergence window reads them), the stop reason and the polish under way. So a run
//! stopped between two steps and continued from the state ends with the same bits as a run
//! that was never stopped.

use crate::search::encoding::{Chromosome, Encoding};
use crate::search::operators::Operators;
use crate::search::polish::{self, Pattern};
use crate::search::population::{GenerationStats, Population};
use crate::search::problem::Problem;
use crate::search::run::{self, StopReason, StopRule};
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
            population: ops.initial(enc, seed, 0),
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
                run::evaluate(pop, problem, enc, ops, &mut self.cache)
            } else {
                run::step(pop, problem, enc, ops, &mut self.cache)
            };
            self.history.push(stats);
            self.stop = run::stop_after(&self.history, rule, &self.population, enc, ops);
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
    pub fn outcome(&self) -> RunOutcome {
        let pop = &self.population;
        let lookups = pop.members.len() as u64 * self.history.len() as u64;
        RunOutcome {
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

/// The outcome of a single-population run.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    /// Best-ever chromosome and its objective.
    pub best: (Chromosome, f64),
    /// The best-ever design's violation (0 under `penalty`).
    pub best_violation: f64,
    /// Per-generation statistics, generation 0 first.
    pub history: Vec<GenerationStats>,
    /// Model evaluations run.
    pub evaluations: u64,
    /// Evaluations answered from the cache.
    pub cache_hits: u64,
    /// Why it stopped.
    pub stop: StopReason,
}

/// Runs the search on one population: initial population, then breed serially / evaluate in
/// parallel until the stop rule fires. `progress` is called after every generation. The steps
/// are [`SingleState::step`]'s, the ones a resumable `ridega run` takes.
pub fn run<P: Problem>(
    problem: &P,
    enc: &Encoding,
    ops: &Operators,
    rule: &StopRule,
    seed: u64,
    mut progress: impl FnMut(&GenerationStats),
) -> RunOutcome {
    let mut s = SingleState::new(enc, ops, seed, String::new());
    while s.step(problem, enc, ops, rule, None) == Step::Generation {
        if let Some(h) = s.history.last() {
            progress(h);
        }
    }
    s.outcome()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::search::de::tests::four_variables;
    use crate::search::de::DeVariant;
    use crate::search::encoding::tests::paper_encoding;
    use crate::search::encoding::Field;
    use crate::search::ga::{Crossover, GaParams, Selection};
    use crate::search::operators::Algorithm;

    struct Sphere;
    impl Problem for Sphere {
        fn objective(&self, x: &[f64]) -> f64 {
            // Minimum 1.0 at (0.3, -0.7, 0.55).
            1.0 + (x[0] - 0.3).powi(2) + (x[1] + 0.7).powi(2) + (x[2] - 0.55).powi(2)
        }
    }

    #[test]
    fn ga_finds_the_optimum_of_a_known_problem() {
        let enc = Encoding::new(vec![
            Field::new("a", -1.0, 1.0, 1e-3),
            Field::new("b", -1.0, 1.0, 1e-3),
            Field::new("c", -1.0, 1.0, 1e-3),
        ])
        .expect("fits");
        let mut ops = Operators::paper();
        ops.common.elitism = 2;
        ops.ga = GaParams {
            selection: Selection::Tournament,
            tournament_size: 3,
            crossover: Crossover::Uniform,
            crossover_rate: 0.9,
            ..GaParams::paper()
        };
        let rule = StopRule {
            tolerance: 0.0,
            window: 0,
            max_generations: 150,
            max_evaluations: 0,
            tol_x: 0.0,
            stagnation: 0,
        };
        let out = run(&Sphere, &enc, &ops, &rule, 42, |_| {});
        let x = enc.decode(out.best.0);
        assert!(out.best.1 < 1.0 + 1e-3, "best {} at {x:?}", out.best.1);
        assert!(
            (x[0] - 0.3).abs() < 0.03 && (x[1] + 0.7).abs() < 0.03 && (x[2] - 0.55).abs() < 0.03,
            "{x:?}"
        );
        // And the seed's operators make steady progress on it too.
        let paper = run(&Sphere, &enc, &Operators::paper(), &rule, 42, |_| {});
        assert!(paper.best.1 < 1.02, "{}", paper.best.1);
        assert!(paper.history.last().map(|h| h.mean).unwrap_or(f64::NAN) < paper.history[0].mean);
    }

    #[test]
    fn run_is_deterministic_for_a_seed_and_differs_between_seeds() {
        let enc = paper_encoding();
        struct P;
        impl Problem for P {
            fn objective(&self, x: &[f64]) -> f64 {
                (x[0] / 40000.0 - 0.4).powi(2)
                    + (x[1] / 2500.0 - 0.9).powi(2)
                    + x[2] / 6500.0
                    + x[3] / 3000.0
            }
        }
        let rule = StopRule {
            tolerance: 1e-4,
            window: 10,
            max_generations: 40,
            max_evaluations: 0,
            tol_x: 0.0,
            stagnation: 0,
        };
        let a = run(&P, &enc, &Operators::paper(), &rule, 9, |_| {});
        let b = run(&P, &enc, &Operators::paper(), &rule, 9, |_| {});
        let c = run(&P, &enc, &Operators::paper(), &rule, 10, |_| {});
        assert_eq!(a.history, b.history);
        assert_ne!(a.history, c.history);
        // Identical thread-count independence: the same run inside a 1-thread pool.
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .expect("pool");
        let d = pool.install(|| run(&P, &enc, &Operators::paper(), &rule, 9, |_| {}));
        assert_eq!(a.history, d.history);
    }

    #[test]
    fn stop_rules_fire() {
        let enc = paper_encoding();
        struct Flat;
        impl Problem for Flat {
            fn objective(&self, _: &[f64]) -> f64 {
                1.0
            }
        }
        let conv = StopRule {
            tolerance: 1e-6,
            window: 5,
            max_generations: 100,
            max_evaluations: 0,
            tol_x: 0.0,
            stagnation: 0,
        };
        let out = run(&Flat, &enc, &Operators::paper(), &conv, 1, |_| {});
        assert_eq!(out.stop, StopReason::Converged);
        assert_eq!(out.history.len(), 6);
        let cap = StopRule {
            tolerance: 0.0,
            window: 5,
            max_generations: 7,
            max_evaluations: 0,
            tol_x: 0.0,
            stagnation: 0,
        };
        let out = run(&Flat, &enc, &Operators::paper(), &cap, 1, |_| {});
        assert_eq!(out.stop, StopReason::MaxGenerations);
        assert_eq!(out.history.last().map(|h| h.generation), Some(7));
        let budget = StopRule {
            tolerance: 0.0,
            window: 0,
            max_generations: 1000,
            max_evaluations: 450,
            tol_x: 0.0,
            stagnation: 0,
        };
        let out = run(&Flat, &enc, &Operators::paper(), &budget, 1, |_| {});
        assert_eq!(out.stop, StopReason::EvaluationBudget);
        assert!(out.evaluations >= 450);
    }

    /// CMA-ES and DE with their own stops end long before the cap of 1000 generations, at a
    /// best as good as running all 1000; with stagnation alone, by stagnation.
    #[test]
    fn own_stops_end_early_at_the_same_best() {
        let enc = four_variables();
        let cap = StopRule::generations(1000);
        let own = StopRule {
            tol_x: 1.0,
            stagnation: 100,
            ..cap
        };
        for (algorithm, reason) in [
            (Algorithm::Cmaes, StopReason::StepSize),
            (Algorithm::De, StopReason::Spread),
        ] {
            let mut ops = Operators {
                algorithm,
                ..Operators::paper()
            };
            ops.common.population = 20;
            let full = run(&Shifted, &enc, &ops, &cap, 5, |_| {});
            let early = run(&Shifted, &enc, &ops, &own, 5, |_| {});
            assert_eq!(full.stop, StopReason::MaxGenerations);
            assert_eq!(early.stop, reason, "{algorithm:?}");
            assert!(
                early.history.len() < 300,
                "{algorithm:?}: {}",
                early.history.len()
            );
            assert!(early.best.1 <= full.best.1, "{algorithm:?}");
            // The generations it ran are the uninterrupted run's first ones.
            assert_eq!(early.history[..], full.history[..early.history.len()]);
            let stagnating = StopRule {
                stagnation: 30,
                ..cap
            };
            let s = run(&Shifted, &enc, &ops, &stagnating, 5, |_| {});
            assert_eq!(s.stop, StopReason::Stagnation, "{algorithm:?}");
            let h = &s.history;
            assert_eq!(h[h.len() - 31].best_so_far, h[h.len() - 1].best_so_far);
            assert_ne!(h[h.len() - 32].best_so_far, h[h.len() - 1].best_so_far);
        }
    }

    struct Shifted;
    impl Problem for Shifted {
        fn objective(&self, x: &[f64]) -> f64 {
            1.0 + x
                .iter()
                .enumerate()
                .map(|(i, v)| (v - 0.1 * i as f64).powi(2))
                .sum::<f64>()
        }
    }

    #[test]
    fn both_variants_find_a_known_optimum_on_the_grid_and_stay_in_the_box() {
        let e = four_variables();
        let rule = StopRule {
            tolerance: 0.0,
            window: 0,
            max_generations: 150,
            max_evaluations: 0,
            tol_x: 0.0,
            stagnation: 0,
        };
        for variant in [DeVariant::Rand1Bin, DeVariant::CurrentToBest1Bin] {
            let mut ops = Operators {
                algorithm: Algorithm::De,
                ..Operators::paper()
            };
            ops.common.population = 20;
            ops.de.variant = variant;
            let out = run(&Shifted, &e, &ops, &rule, 3, |_| {});
            assert!(out.best.1 < 1.0 + 1e-5, "{variant:?}: {}", out.best.1);
            // A DE generation never makes the population worse (one-to-one selection).
            for w in out.history.windows(2) {
                assert!(w[1].best <= w[0].best, "{variant:?}");
                assert!(w[1].mean <= w[0].mean + 1e-12, "{variant:?}");
            }
        }
    }
}
