//! Differential evolution (`ga.algorithm = "de"`) on the chromosome's grid.
//!
//! Storn & Price, "Differential evolution: a simple and efficient heuristic for global
//! optimization over continuous spaces", J. Global Optim. 11 (1997). The population's members
//! are chromosomes; DE works on their unit coordinates u in [0, 1]^n (each field's grid index
//! over its largest, [`crate::search::encoding::Encoding::unit`]) and puts every trial back on the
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

use crate::search::encoding::{Chromosome, Encoding};
use crate::search::params::{invalid, Common, GaError};
use crate::search::population::{Population, RngState};
use crate::search::score::{self, Constraints, Score};
use crate::search::stop::StopReason;
use crate::search::strategy::Strategy;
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

/// DE's own settings (`ga.de_variant`, `ga.de_f`, `ga.de_cr`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DeParams {
    /// The mutation strategy.
    pub variant: DeVariant,
    /// The differential weight F.
    pub f: f64,
    /// The crossover probability CR.
    pub cr: f64,
}

impl DeParams {
    /// Storn & Price's recommendation: `rand-1-bin`, F = 0.5, CR = 0.9.
    pub fn paper() -> DeParams {
        DeParams {
            variant: DeVariant::Rand1Bin,
            f: 0.5,
            cr: 0.9,
        }
    }

    /// F is a weight in (0, 2], CR a probability.
    pub fn check(&self) -> Result<(), GaError> {
        if !(self.f > 0.0 && self.f <= 2.0) {
            return Err(invalid("ga.de_f", self.f, "a weight in (0, 2]"));
        }
        if !(0.0..=1.0).contains(&self.cr) {
            return Err(invalid("ga.de_cr", self.cr, "a probability in [0, 1]"));
        }
        Ok(())
    }
}

impl Strategy for DeParams {
    fn name(&self) -> &'static str {
        "de"
    }

    fn check_fit(&self, common: &Common, _variables: usize) -> Result<(), GaError> {
        if common.population < 4 {
            return Err(invalid(
                "ga.population",
                common.population,
                "differential evolution needs at least 4 members (each trial draws 3 others)",
            ));
        }
        Ok(())
    }

    /// The trials, one per target; the members stay until [`Strategy::accept`].
    fn breed(&self, pop: &mut Population, enc: &Encoding, common: &Common) -> Vec<Chromosome> {
        let mut generator = pop.rng.rng();
        let best = pop.best_member(common.constraints);
        let trials = trials(pop, best, enc, self, &mut generator);
        pop.rng = RngState::of(&generator);
        pop.generation += 1;
        trials
    }

    /// The spread: stops when the members lie within `tol_x` grid steps of each other in
    /// every variable ([`spread`]; pagmo's `xtol` on the grid): its trials then land on a few
    /// grid points, nearly all of them cached.
    fn converged(&self, pop: &Population, enc: &Encoding, tol_x: f64) -> Option<StopReason> {
        spread(pop, enc)
            .iter()
            .all(|&s| s as f64 <= tol_x)
            .then_some(StopReason::Spread)
    }

    /// Each trial replaces its target unless it is worse (ties move: DE's `<=`).
    fn accept(&self, pop: &mut Population, designs: &[Chromosome], t: &[Score], mode: Constraints) {
        let mut scores: Vec<Score> = (0..pop.members.len()).map(|i| pop.score(i)).collect();
        for (i, (&c, &ts)) in designs.iter().zip(t).enumerate() {
            if !score::less(scores[i], ts, mode) {
                pop.members[i] = c;
                scores[i] = ts;
            }
        }
        pop.set_scores(&scores, mode);
    }
}

/// The members' extent along every variable, in grid steps (largest grid index less the
/// smallest), field order.
pub fn spread(pop: &Population, enc: &Encoding) -> Vec<u64> {
    let mut lo = vec![u64::MAX; enc.fields().len()];
    let mut hi = vec![0u64; enc.fields().len()];
    for &c in &pop.members {
        for (j, k) in enc.indices(c).into_iter().enumerate() {
            lo[j] = lo[j].min(k);
            hi[j] = hi[j].max(k);
        }
    }
    hi.iter()
        .zip(&lo)
        .map(|(h, l)| h.saturating_sub(*l))
        .collect()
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
    ops: &DeParams,
    rng: &mut ChaCha8Rng,
) -> Vec<Chromosome> {
    let n = pop.members.len();
    let u: Vec<Vec<f64>> = pop.members.iter().map(|&c| enc.unit(c)).collect();
    let d = enc.fields().len();
    let f = ops.f;
    (0..n)
        .map(|i| {
            let v: Vec<f64> = match ops.variant {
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
                    let take = rng.random::<f64>() < ops.cr || j == j_rand;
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
pub(crate) mod tests {
    use super::*;
    use crate::search::encoding::Field;
    use crate::search::params::Common;
    use crate::search::population::island_rng;

    /// Four variables on [-1, 1] at a resolution of 1e-3.
    pub(crate) fn four_variables() -> Encoding {
        Encoding::new(
            (0..4)
                .map(|i| Field::new(&format!("x{i}"), -1.0, 1.0, 1e-3))
                .collect(),
        )
        .expect("fits")
    }

    /// The spread stop fires when every variable's members span at most `tol_x` grid steps.
    #[test]
    fn a_collapsed_population_stops_by_its_spread() {
        let (e, ops, mut pop) = eight_members();
        assert_eq!(ops.converged(&pop, &e, 1.0), None, "a random population");
        // Every member on grid point (700, 300, 1200, 5), one a step off in the third.
        pop.members = vec![e.from_indices(&[700, 300, 1200, 5]); 8];
        assert_eq!(spread(&pop, &e), vec![0, 0, 0, 0]);
        assert_eq!(ops.converged(&pop, &e, 0.5), Some(StopReason::Spread));
        pop.members[3] = e.from_indices(&[700, 300, 1201, 5]);
        assert_eq!(spread(&pop, &e), vec![0, 0, 1, 0]);
        assert_eq!(ops.converged(&pop, &e, 1.0), Some(StopReason::Spread));
        assert_eq!(ops.converged(&pop, &e, 0.5), None);
        pop.members[5] = e.from_indices(&[698, 300, 1200, 5]);
        assert_eq!(ops.converged(&pop, &e, 1.0), None);
        assert_eq!(ops.converged(&pop, &e, 2.0), Some(StopReason::Spread));
    }

    /// DE's defaults on [`four_variables`] and a random first population of 8 (seed 5).
    fn eight_members() -> (Encoding, DeParams, Population) {
        let e = four_variables();
        let ops = DeParams::paper();
        let common = Common {
            population: 8,
            ..Common::paper()
        };
        let pop = ops.initialise(&e, &common, 5, 0);
        (e, ops, pop)
    }

    #[test]
    fn trials_are_on_the_grid_and_deterministic() {
        let (e, ops, mut pop) = eight_members();
        pop.objectives = (0..8).map(|i| i as f64).collect();
        let mut a = island_rng(5, 0);
        let mut b = island_rng(5, 0);
        let ta = trials(&pop, 0, &e, &ops, &mut a);
        let tb = trials(&pop, 0, &e, &ops, &mut b);
        assert_eq!(ta, tb);
        assert!(ta.iter().all(|&c| c & !e.mask() == 0));
        // With CR = 0 each trial differs from its target in exactly one coordinate at most.
        let ops0 = DeParams { cr: 0.0, ..ops };
        for (i, t) in trials(&pop, 0, &e, &ops0, &mut a).iter().enumerate() {
            let (x, y) = (e.indices(*t), e.indices(pop.members[i]));
            assert!(x.iter().zip(&y).filter(|(p, q)| p != q).count() <= 1);
        }
    }
}
