//! The polish (`ga.polish = "pattern"`): a deterministic pattern search on the chromosome's grid
//! from the search's best design, run once at the end of a run.
//!
//! A compass search (Kolda, Lewis & Torczon, "Optimization by direct search", SIAM Review 45,
//! 2003) whose mesh is the grid itself: at level k every variable is polled at +2^k and -2^k
//! grid quanta (clamped into its field, so a variable can step onto its bound), the poll points
//! are evaluated together (in parallel, as one batch), and the best of them under the run's
//! constraint rule replaces the centre when it is strictly better; the level is polled again
//! from the new centre until no poll point improves, then k drops by one. k starts at the
//! largest field's bits - 1 and the search ends after level 0: the result is a grid point no
//! 1-quantum move of one variable improves (or the budget ran out). Poll points are generated in
//! field order, + before -, and ties go to the first, so the polish is a pure function of its
//! start. Evaluations are counted exactly like the search's (a design evaluated once per
//! polish; the start is not evaluated again) and stop at the budget: the poll list is cut before
//! the first new design the budget cannot pay for.

use crate::search::encoding::{Chromosome, Encoding};
use crate::search::problem::{evaluate_cached, Problem};
use crate::search::score::{self, Constraints, Score};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// Whether and how a run polishes its best design (`ga.polish`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Polish {
    /// No polish (default).
    #[default]
    None,
    /// The pattern search of this module.
    Pattern,
}

/// The outcome of a polish.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Polished {
    /// The polished design.
    pub best: Chromosome,
    /// Its score.
    pub score: Score,
    /// New model evaluations the polish ran.
    pub evaluations: u64,
    /// Moves to a better centre.
    pub moves: u32,
    /// Whether it ended at level 0 with no improving poll (false: the budget ran out).
    pub converged: bool,
}

/// A polish under way: the state between two polls, what a single-population run's checkpoint
/// holds. [`Pattern::step`] runs one poll (one level's poll points around the centre, evaluated
/// together); [`pattern`] is [`Pattern::new`] and steps until it is done.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pattern {
    /// The centre: the best design so far.
    pub centre: Chromosome,
    /// Its score.
    #[serde(with = "crate::search::score::serde_score")]
    pub best: Score,
    /// New model evaluations run so far.
    pub evaluations: u64,
    /// Moves to a better centre so far.
    pub moves: u32,
    /// The level polled next (steps of 2^level grid quanta).
    pub level: u32,
    /// Set when the polish has ended: whether it converged.
    pub done: Option<bool>,
    /// Every design evaluated by this polish, and the start.
    #[serde(with = "crate::search::score::serde_cache")]
    pub cache: HashMap<Chromosome, Score>,
}

impl Pattern {
    /// A polish of `start` (whose score is `start_score`), not yet polled.
    pub fn new(enc: &Encoding, start: Chromosome, start_score: Score) -> Pattern {
        let mut cache: HashMap<Chromosome, Score> = HashMap::new();
        cache.insert(start, start_score);
        let top = enc.fields().iter().map(|f| f.bits).max().unwrap_or(1);
        Pattern {
            centre: start,
            best: start_score,
            evaluations: 0,
            moves: 0,
            level: top.saturating_sub(1),
            done: None,
            cache,
        }
    }

    /// The outcome so far (final once [`Pattern::done`] is set).
    pub fn result(&self) -> Polished {
        Polished {
            best: self.centre,
            score: self.best,
            evaluations: self.evaluations,
            moves: self.moves,
            converged: self.done.unwrap_or(false),
        }
    }

    /// One poll with at most `budget` new evaluations in all (the polish's whole budget);
    /// returns whether the polish has ended.
    pub fn step<P: Problem>(
        &mut self,
        problem: &P,
        enc: &Encoding,
        mode: Constraints,
        budget: u64,
    ) -> bool {
        if self.done.is_some() {
            return true;
        }
        let k = self.level;
        let idx = enc.indices(self.centre);
        let mut polls: Vec<Chromosome> = Vec::with_capacity(2 * idx.len());
        for (v, f) in enc.fields().iter().enumerate() {
            if f.bits <= k {
                continue;
            }
            let max = (1u64 << f.bits) - 1;
            let step = 1u64 << k;
            for next in [
                idx[v].saturating_add(step).min(max),
                idx[v].saturating_sub(step),
            ] {
                if next != idx[v] {
                    let mut m = idx.clone();
                    m[v] = next;
                    let c = enc.from_indices(&m);
                    if !polls.contains(&c) {
                        polls.push(c);
                    }
                }
            }
        }
        // Cut the poll list before the first new design the budget cannot pay for.
        let mut new = 0u64;
        let mut keep = polls.len();
        for (i, c) in polls.iter().enumerate() {
            if !self.cache.contains_key(c) {
                if self.evaluations + new >= budget {
                    keep = i;
                    break;
                }
                new += 1;
            }
        }
        let cut = keep < polls.len();
        polls.truncate(keep);
        if polls.is_empty() {
            self.done = Some(!cut);
            return true;
        }
        let (s, e) = evaluate_cached(problem, enc, &polls, &mut self.cache);
        self.evaluations += e;
        let b = score::best_index(s.len(), |i| s[i], mode);
        if score::less(s[b], self.best, mode) {
            self.centre = polls[b];
            self.best = s[b];
            self.moves += 1;
        } else if cut {
            self.done = Some(false);
        } else if k == 0 {
            self.done = Some(true);
        } else {
            self.level = k - 1;
        }
        self.done.is_some()
    }
}

/// Polishes `start` (whose score is `start_score`) with at most `budget` new evaluations.
pub fn pattern<P: Problem>(
    problem: &P,
    enc: &Encoding,
    start: Chromosome,
    start_score: Score,
    mode: Constraints,
    budget: u64,
) -> Polished {
    let mut p = Pattern::new(enc, start, start_score);
    while !p.step(problem, enc, mode, budget) {}
    p.result()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::search::encoding::Field;

    struct Bowl;
    impl Problem for Bowl {
        fn objective(&self, x: &[f64]) -> f64 {
            1.0 + (x[0] - 0.3).powi(2) + 3.0 * (x[1] + 0.7).powi(2)
        }
    }

    /// min x0 + x1 subject to x0 + 2 x1 >= 1 (violation = max(0, 1 - x0 - 2 x1)).
    struct Constrained;
    impl Problem for Constrained {
        fn objective(&self, x: &[f64]) -> f64 {
            10.0 + x[0] + x[1]
        }
        fn scores(&self, xs: &[Vec<f64>]) -> Vec<Score> {
            xs.iter()
                .map(|x| Score {
                    value: self.objective(x),
                    violation: (1.0 - x[0] - 2.0 * x[1]).max(0.0),
                })
                .collect()
        }
    }

    fn enc() -> Encoding {
        Encoding::new(vec![
            Field::new("a", -1.0, 1.0, 1e-3),
            Field::new("b", -1.0, 1.0, 1e-3),
        ])
        .expect("fits")
    }

    #[test]
    fn reaches_the_grid_optimum_from_a_corner_and_is_locally_optimal() {
        let e = enc();
        let start = e.encode(&[1.0, 1.0]);
        let s0 = Score::of(Bowl.objective(&e.decode(start)));
        let p = pattern(&Bowl, &e, start, s0, Constraints::Penalty, 10_000);
        assert!(p.converged);
        let x = e.decode(p.best);
        assert!(
            (x[0] - 0.3).abs() < 1e-3 && (x[1] + 0.7).abs() < 1e-3,
            "{x:?}"
        );
        // No one-quantum move improves.
        let k = e.indices(p.best);
        for v in 0..2 {
            for d in [-1i64, 1] {
                let mut m = k.clone();
                m[v] = (m[v] as i64 + d) as u64;
                assert!(Bowl.objective(&e.decode(e.from_indices(&m))) >= p.score.value);
            }
        }
        assert!(p.evaluations < 400, "{}", p.evaluations);
        // Deterministic.
        assert_eq!(
            p,
            pattern(&Bowl, &e, start, s0, Constraints::Penalty, 10_000)
        );
    }

    #[test]
    fn the_budget_is_never_exceeded() {
        let e = enc();
        let start = e.encode(&[1.0, 1.0]);
        let s0 = Score::of(Bowl.objective(&e.decode(start)));
        for budget in [0, 1, 3, 7, 20] {
            let p = pattern(&Bowl, &e, start, s0, Constraints::Penalty, budget);
            assert!(p.evaluations <= budget, "{budget}: {}", p.evaluations);
            assert!(!p.converged);
            assert!(p.score.value <= s0.value);
        }
    }

    #[test]
    fn feasibility_rules_walk_to_the_constraint() {
        let e = enc();
        let start = e.encode(&[1.0, 1.0]);
        let sc = |c| Constrained.scores(&[e.decode(c)])[0];
        let p = pattern(
            &Constrained,
            &e,
            start,
            sc(start),
            Constraints::Feasibility,
            10_000,
        );
        assert_eq!(p.score.violation, 0.0);
        // The constrained optimum is x0 = -1, x1 = 1 (value 10); on the grid within a few quanta.
        let x = e.decode(p.best);
        assert!(p.score.value < 10.0 + 0.01, "{x:?} {:?}", p.score);
        // Under the penalty rule with no penalty in the value the search ignores the constraint.
        let q = pattern(
            &Constrained,
            &e,
            start,
            sc(start),
            Constraints::Penalty,
            10_000,
        );
        assert!(q.score.violation > 0.0);
    }
}
