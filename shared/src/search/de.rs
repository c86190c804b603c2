//! Differential evolution (`ga.algorithm = "de"`) on the chromosome's grid.
//!
//! Storn & Price, "Differential evolution: a simple and efficient heuristic for global
//! optimization over continuous spaces", J. Global Optim. 11 (1997). The population's members
//! are chromosomes; DE works on their unit coordinates u in [0, 1]^n (each field's grid index
//! over its largest, [`crate::search::ga::Encoding::unit`]) and puts every trial back on the
//! nearest grid point, so a DE island's members are designs any other island can take.
//!
//! For target i, with r1, r2, r3 distinct members other than i (drawn uniformly, rejection on
//! repeats) and `best` the population's best under the constraint rule:
//!
//! ```text
//! rand/1/bin:            v = u_r1 + F (u_r2 - u_r3)
//! current-to-best/1/bin: v = u_i + F (u_best - u_i) + F (u_r1 - u_r2)
//! binomial crossover:    t_j = v_j if (rand_j < CR or j == j_rand) else u_i,j
//! bounds:                t_j < 0 -> u_i,j / 2,  t_j > 1 -> (1 + u_i,j) / 2
//! ```
//!
//! (the bounce-back to the midpoint between the target and the violated bound, as in JADE,
//! Zhang & Sanderson 2009). The trial replaces its target when it is not worse (DE's `<=`, under
//! the run's constraint rule: penalty or Deb's). Defaults F = 0.5, CR = 0.9 (Storn & Price's
//! recommendation), `rand-1-bin`. Every random number is drawn serially from the island's stream
//! in target order: r1, r2, r3 (r1, r2 for current-to-best), j_rand, then one uniform per
//! coordinate.

use crate::search::ga::{Chromosome, Encoding, Operators, Population};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// DE's mutation strategy (`ga.de_variant`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum DeVariant {
    /// `rand-1-bin`: v = u_r1 + F (u_r2 - u_r3) (default: the most explorative).
    #[default]
    #[serde(rename = "rand-1-bin")]
    Rand1Bin,
    /// `current-to-best-1-bin`: v = u_i + F (u_best - u_i) + F (u_r1 - u_r2) (faster, greedier).
    #[serde(rename = "current-to-best-1-bin")]
    CurrentToBest1Bin,
}

/// A member index uniformly drawn from 0..n, different from every index in `not`.
fn other(rng: &mut ChaCha8Rng, n: usize, not: &[usize]) -> usize {
    loop {
        let r = rng.random_range(0..n);
        if !not.contains(&r) {
            return r;
        }
    }
}

/// The trial chromosomes of one generation, target by target (the population has at least 4
/// members and is evaluated; `best` is its best member's index).
pub fn trials(
    pop: &Population,
    best: usize,
    enc: &Encoding,
    ops: &Operators,
    rng: &mut ChaCha8Rng,
) -> Vec<Chromosome> {
    let n = pop.members.len();
    let u: Vec<Vec<f64>> = pop.members.iter().map(|&c| enc.unit(c)).collect();
    let d = enc.fields().len();
    let f = ops.de_f;
    (0..n)
        .map(|i| {
            let v: Vec<f64> = match ops.de_variant {
                DeVariant::Rand1Bin => {
                    let r1 = other(rng, n, &[i]);
                    let r2 = other(rng, n, &[i, r1]);
                    let r3 = other(rng, n, &[i, r1, r2]);
                    (0..d)
                        .map(|j| u[r1][j] + f * (u[r2][j] - u[r3][j]))
                        .collect()
                }
                DeVariant::CurrentToBest1Bin => {
                    let r1 = other(rng, n, &[i]);
                    let r2 = other(rng, n, &[i, r1]);
                    (0..d)
                        .map(|j| u[i][j] + f * (u[best][j] - u[i][j]) + f * (u[r1][j] - u[r2][j]))
                        .collect()
                }
            };
            let j_rand = rng.random_range(0..d);
            let t: Vec<f64> = (0..d)
                .map(|j| {
                    let take = rng.random::<f64>() < ops.de_cr || j == j_rand;
                    let x = if take { v[j] } else { u[i][j] };
                    if x < 0.0 {
                        u[i][j] / 2.0
                    } else if x > 1.0 {
                        (1.0 + u[i][j]) / 2.0
                    } else {
                        x
                    }
                })
                .collect();
            enc.from_unit(&t)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::search::ga::{self, Algorithm, Field, Problem, StopRule};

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

    fn enc() -> Encoding {
        Encoding::new(
            (0..4)
                .map(|i| Field::new(&format!("x{i}"), -1.0, 1.0, 1e-3))
                .collect(),
        )
        .expect("fits")
    }

    #[test]
    fn both_variants_find_a_known_optimum_on_the_grid_and_stay_in_the_box() {
        let e = enc();
        let rule = StopRule {
            tolerance: 0.0,
            window: 0,
            max_generations: 150,
            max_evaluations: 0,
        };
        for variant in [DeVariant::Rand1Bin, DeVariant::CurrentToBest1Bin] {
            let ops = Operators {
                algorithm: Algorithm::De,
                population: 20,
                de_variant: variant,
                ..Operators::paper()
            };
            let out = ga::run(&Shifted, &e, &ops, &rule, 3, |_| {});
            assert!(out.best.1 < 1.0 + 1e-5, "{variant:?}: {}", out.best.1);
            // A DE generation never makes the population worse (one-to-one selection).
            for w in out.history.windows(2) {
                assert!(w[1].best <= w[0].best, "{variant:?}");
                assert!(w[1].mean <= w[0].mean + 1e-12, "{variant:?}");
            }
        }
    }

    #[test]
    fn trials_are_on_the_grid_and_deterministic() {
        let e = enc();
        let ops = Operators {
            algorithm: Algorithm::De,
            population: 8,
            ..Operators::paper()
        };
        let mut pop = Population::new(&e, &ops, 5, 0);
        pop.objectives = (0..8).map(|i| i as f64).collect();
        let mut a = ga::island_rng(5, 0);
        let mut b = ga::island_rng(5, 0);
        let ta = trials(&pop, 0, &e, &ops, &mut a);
        let tb = trials(&pop, 0, &e, &ops, &mut b);
        assert_eq!(ta, tb);
        assert!(ta.iter().all(|&c| c & !e.mask() == 0));
        // With CR = 0 each trial differs from its target in exactly one coordinate at most.
        let ops0 = Operators { de_cr: 0.0, ..ops };
        for (i, t) in trials(&pop, 0, &e, &ops0, &mut a).iter().enumerate() {
            let (x, y) = (e.indices(*t), e.indices(pop.members[i]));
            assert!(x.iter().zip(&y).filter(|(p, q)| p != q).count() <= 1);
        }
    }
}
