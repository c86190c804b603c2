//! A generation of a population under its operators, and whether its run stops (the rules are
//! [`crate::search::stop`]'s, with the algorithm's own convergence test: [`stop_after`]). A generation
//! breeds serially from the population's own RNG through its algorithm's
//! [`crate::search::strategy::Strategy`] ([`propose`]), evaluates the designs in parallel
//! ([`crate::search::problem`]) and hands the scores back ([`conclude`]); the single
//! population's run and the island epochs both take these steps.

use crate::search::encoding::{Chromosome, Encoding};
use crate::search::operators::Operators;
use crate::search::population::{GenerationStats, Population};
use crate::search::problem::{evaluate_cached, evaluate_together, Problem};
use crate::search::score::Score;
pub use crate::search::stop::{stop_reason, StopReason, StopRule};
use std::collections::HashMap;

/// Evaluates the members of a population still to be evaluated through `cache` (new designs
/// in parallel), records the scores and returns the generation's statistics.
pub fn evaluate<P: Problem>(
    pop: &mut Population,
    problem: &P,
    enc: &Encoding,
    ops: &Operators,
    cache: &mut HashMap<Chromosome, Score>,
) -> GenerationStats {
    let (j, e) = evaluate_cached(problem, enc, &pop.members, cache);
    pop.evaluations += e;
    pop.set_scores(&j, ops.common.constraints);
    pop.stats_by(pop.evaluations, ops.common.constraints)
}

/// One generation of the population's algorithm: breed serially from its own RNG, then
/// evaluate in parallel, then accept (DE keeps, member by member, the better of target and
/// trial).
pub fn step<P: Problem>(
    pop: &mut Population,
    problem: &P,
    enc: &Encoding,
    ops: &Operators,
    cache: &mut HashMap<Chromosome, Score>,
) -> GenerationStats {
    let candidates = propose(pop, enc, ops);
    let (s, e) = evaluate_cached(problem, enc, &candidates, cache);
    conclude(pop, ops, &candidates, &s, e)
}

/// The first half of [`step`]: breeds serially from the population's own RNG and returns the
/// designs the generation evaluates (the new members; DE's trials).
pub fn propose(pop: &mut Population, enc: &Encoding, ops: &Operators) -> Vec<Chromosome> {
    ops.strategy().breed(pop, enc, &ops.common)
}

/// The second half of [`step`]: takes the scores of the designs [`propose`] returned (`new` of
/// them evaluated afresh) and returns the generation's statistics.
pub fn conclude(
    pop: &mut Population,
    ops: &Operators,
    candidates: &[Chromosome],
    t: &[Score],
    new: u64,
) -> GenerationStats {
    pop.evaluations += new;
    let mode = ops.common.constraints;
    ops.strategy().accept(pop, candidates, t, mode);
    pop.stats_by(pop.evaluations, mode)
}

/// One generation of several populations at once (an island worker's, the in-process
/// archipelago's): each breeds serially from its own stream, in the order given; then the
/// union of their new designs is evaluated together in full batches, in parallel
/// ([`evaluate_together`]); then each takes its scores, in order. Since breeding reads only a
/// population's own state and a score is a pure function of the design, every population ends
/// exactly as [`step`] alone would leave it. A population still to be evaluated
/// ([`Population::initial`]) is evaluated instead of stepped. `ops[i]` and `caches[i]` are
/// `pops[i]`'s.
pub fn step_together<P: Problem>(
    problem: &P,
    enc: &Encoding,
    ops: &[Operators],
    pops: &mut [&mut Population],
    caches: &mut [&mut HashMap<Chromosome, Score>],
) -> Vec<GenerationStats> {
    assert!(ops.len() == pops.len() && caches.len() == pops.len());
    let candidates: Vec<(bool, Vec<Chromosome>)> = pops
        .iter_mut()
        .zip(ops)
        .map(|(p, o)| {
            if p.initial() {
                (true, p.members.clone())
            } else {
                (false, propose(p, enc, o))
            }
        })
        .collect();
    let lists: Vec<&[Chromosome]> = candidates.iter().map(|(_, c)| c.as_slice()).collect();
    let scored = evaluate_together(problem, enc, &lists, caches);
    pops.iter_mut()
        .zip(ops)
        .zip(candidates.iter().zip(scored))
        .map(|((p, o), ((initial, c), (s, e)))| {
            if *initial {
                p.evaluations += e;
                p.set_scores(&s, o.common.constraints);
                p.stats_by(p.evaluations, o.common.constraints)
            } else {
                conclude(p, o, c, &s, e)
            }
        })
        .collect()
}

/// Whether the stop rule fires after the generation whose stats are last in `history` for a
/// population under its operators: the rules of [`crate::search::stop::stop_reason_with`] with
/// the algorithm's own convergence test on the population.
pub fn stop_after(
    history: &[GenerationStats],
    rule: &StopRule,
    pop: &Population,
    enc: &Encoding,
    ops: &Operators,
) -> Option<StopReason> {
    crate::search::stop::stop_reason_with(history, rule, || {
        ops.strategy().converged(pop, enc, rule.tol_x)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::search::encoding::Field;
    use crate::search::operators::Algorithm;
    use crate::search::score::Constraints;

    /// min (x - 0.3)^2 + (y + 0.2)^2 + 1, with a violation under Deb's rules when x + y < 0.
    struct Bowl;
    impl Problem for Bowl {
        fn objective(&self, x: &[f64]) -> f64 {
            1.0 + (x[0] - 0.3).powi(2) + (x[1] + 0.2).powi(2)
        }
        fn scores(&self, xs: &[Vec<f64>]) -> Vec<Score> {
            xs.iter()
                .map(|x| Score {
                    value: self.objective(x),
                    violation: (-x[0] - x[1]).max(0.0),
                })
                .collect()
        }
    }

    /// Two variables on [-1, 1] at a resolution of 1e-3.
    fn plane() -> Encoding {
        Encoding::new(vec![
            Field::new("x", -1.0, 1.0, 1e-3),
            Field::new("y", -1.0, 1.0, 1e-3),
        ])
        .expect("fits")
    }

    fn operators(algorithm: Algorithm, constraints: Constraints) -> Operators {
        let mut o = Operators {
            algorithm,
            ..Operators::paper()
        };
        o.common.population = 12;
        o.common.constraints = constraints;
        o.ga.selection = crate::search::ga::Selection::Tournament;
        o
    }

    /// Every strategy's state lives in the population: a population written with bincode (as a
    /// checkpoint and a worker message write it) and read back breeds the same next
    /// generations, bit for bit, as the one that was never written.
    #[test]
    fn a_population_restored_from_its_bytes_breeds_the_same_generations() {
        let enc = plane();
        for (algorithm, mode) in [
            (Algorithm::Ga, Constraints::Penalty),
            (Algorithm::Ga, Constraints::Feasibility),
            (Algorithm::De, Constraints::Penalty),
            (Algorithm::De, Constraints::Feasibility),
            (Algorithm::Cmaes, Constraints::Penalty),
            (Algorithm::Cmaes, Constraints::Feasibility),
        ] {
            let ops = operators(algorithm, mode);
            assert_eq!(ops.validate(enc.bits(), 2), Ok(()));
            let mut pop = ops.initial(&enc, 7, 1);
            let mut cache = HashMap::new();
            evaluate(&mut pop, &Bowl, &enc, &ops, &mut cache);
            for _ in 0..3 {
                step(&mut pop, &Bowl, &enc, &ops, &mut cache);
            }
            assert!(ops.strategy().state_fits(&pop, 2), "{algorithm:?}");
            assert_eq!(pop.strategy.is_empty(), algorithm != Algorithm::Cmaes);
            let bytes =
                bincode::serde::encode_to_vec(&pop, bincode::config::standard()).expect("encodes");
            let (mut back, _): (Population, usize) =
                bincode::serde::decode_from_slice(&bytes, bincode::config::standard())
                    .expect("decodes");
            assert_eq!(back, pop);
            let mut cache_back = cache.clone();
            for _ in 0..3 {
                let a = step(&mut pop, &Bowl, &enc, &ops, &mut cache);
                let b = step(&mut back, &Bowl, &enc, &ops, &mut cache_back);
                assert_eq!(a, b, "{algorithm:?} {mode:?}");
            }
            assert_eq!(back, pop, "{algorithm:?} {mode:?}");
        }
    }

    /// A history of generations with these population means.
    fn history(means: &[f64]) -> Vec<GenerationStats> {
        means
            .iter()
            .enumerate()
            .map(|(g, &mean)| GenerationStats {
                generation: g,
                evaluations: 10 * (g as u64 + 1),
                best: mean,
                mean,
                worst: mean,
                std: 0.0,
                hamming_to_best: 0.0,
                best_so_far: 0,
                best_so_far_objective: mean,
            })
            .collect()
    }

    /// The convergence test is relative to the magnitude of the earlier mean, so it works for
    /// a negative objective (a `max` term) as for a positive one; a mean that stays at 0
    /// converges; a mean crossing 0 does not count as converged, however small the step.
    #[test]
    fn the_convergence_test_takes_means_of_either_sign() {
        let rule = StopRule {
            tolerance: 1e-3,
            window: 2,
            max_generations: 100,
            max_evaluations: 0,
            tol_x: 0.0,
            stagnation: 0,
        };
        let stop = |m: &[f64]| stop_reason(&history(m), &rule);
        for sign in [1.0, -1.0] {
            let m = |v: &[f64]| v.iter().map(|x| sign * x).collect::<Vec<f64>>();
            assert_eq!(
                stop(&m(&[2.0, 1.9999, 1.99995])),
                Some(StopReason::Converged)
            );
            assert_eq!(stop(&m(&[2.0, 1.99, 1.98])), None);
        }
        assert_eq!(stop(&[0.0, 0.0, 0.0]), Some(StopReason::Converged));
        assert_eq!(stop(&[1e-6, 0.0, -1e-6]), None);
    }

    /// Stepped together, populations of different algorithms end as each alone would.
    #[test]
    fn populations_of_every_algorithm_step_together_as_alone() {
        let enc = plane();
        let ops: Vec<Operators> = [Algorithm::Ga, Algorithm::De, Algorithm::Cmaes]
            .into_iter()
            .map(|a| operators(a, Constraints::Feasibility))
            .collect();
        let mut alone: Vec<Population> = ops
            .iter()
            .enumerate()
            .map(|(i, o)| o.initial(&enc, 3, i))
            .collect();
        let mut together = alone.clone();
        let mut alone_stats = Vec::new();
        for (p, o) in alone.iter_mut().zip(&ops) {
            let mut cache = HashMap::new();
            alone_stats.push(evaluate(p, &Bowl, &enc, o, &mut cache));
            for _ in 0..4 {
                alone_stats.push(step(p, &Bowl, &enc, o, &mut cache));
            }
        }
        let mut caches: Vec<HashMap<Chromosome, Score>> = vec![HashMap::new(); 3];
        let mut together_stats: Vec<Vec<GenerationStats>> = vec![Vec::new(); 3];
        for _ in 0..5 {
            let mut pops: Vec<&mut Population> = together.iter_mut().collect();
            let mut cs: Vec<&mut HashMap<Chromosome, Score>> = caches.iter_mut().collect();
            for (v, st) in together_stats
                .iter_mut()
                .zip(step_together(&Bowl, &enc, &ops, &mut pops, &mut cs))
            {
                v.push(st);
            }
        }
        assert_eq!(together, alone);
        assert_eq!(together_stats.concat(), alone_stats);
    }
}
