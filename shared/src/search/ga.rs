//! The seed's binary genetic algorithm: its settings ([`GaParams`]), its
//! operators (selection, crossover, mutation, the fitness transform) and its generation, as a
//! [`Strategy`].
//!
//! A generation keeps the `elitism` best members, then fills the population with the children
//! of pairs of parents: each parent drawn by roulette (on the transformed fitness) or by
//! tournament, the pair crossed with probability `crossover_rate`, each child mutated bit by
//! bit. Every random number is drawn serially from the population's own stream, in that order.

use crate::search::encoding::{Chromosome, Encoding};
use crate::search::params::{invalid, Common, GaError};
use crate::search::population::{Population, RngState};
use crate::search::score::{self, Constraints, Score};
use crate::search::strategy::Strategy;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Parent selection (`ga.selection`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Selection {
    /// Fitness-proportionate (the seed's).
    #[default]
    Roulette,
    /// Best of `ga.tournament_size` drawn uniformly with replacement.
    Tournament,
}

/// Crossover operator (`ga.crossover`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Crossover {
    /// The seed's: swap the last `crossover_bits` bits of the two mates.
    #[default]
    Tail,
    /// Swap everything after one uniformly drawn cut.
    OnePoint,
    /// Swap the segment between two uniformly drawn cuts.
    TwoPoint,
    /// Swap each bit with probability 1/2.
    Uniform,
}

/// How the minimised objective J becomes the fitness roulette selection is proportional to
/// (`ga.fitness`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum FitnessTransform {
    /// f = 1 / J (J > 0): a design twice as good is drawn twice as often. Default.
    #[default]
    Inverse,
    /// f = J_worst - J + 1e-9 (J_worst - J_best) in the current population (scale-free
    /// windowing; the worst design is almost never drawn).
    Window,
}

/// The GA's own settings (`ga.selection` .. `ga.mutation_rate`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GaParams {
    /// Parent selection.
    pub selection: Selection,
    /// Tournament size (with `tournament`).
    pub tournament_size: usize,
    /// Fitness transform (with `roulette`).
    pub fitness: FitnessTransform,
    /// Crossover operator.
    pub crossover: Crossover,
    /// Probability that a pair of mates is crossed.
    pub crossover_rate: f64,
    /// Bits swapped by the `tail` crossover.
    pub crossover_bits: u32,
    /// Per-bit flip probability.
    pub mutation_rate: f64,
}

impl GaParams {
    /// The seed's: roulette on 1/J, tail crossover of the last 10 bits at rate 0.25, mutation
    /// 0.01 per bit.
    pub fn paper() -> GaParams {
        GaParams {
            selection: Selection::Roulette,
            tournament_size: 2,
            fitness: FitnessTransform::Inverse,
            crossover: Crossover::Tail,
            crossover_rate: 0.25,
            crossover_bits: 10,
            mutation_rate: 0.01,
        }
    }

    /// The rates are probabilities and the tail crossover swaps 1 to `bits` bits.
    pub fn check_rates(&self, bits: u32) -> Result<(), GaError> {
        for (k, v) in [
            ("ga.crossover_rate", self.crossover_rate),
            ("ga.mutation_rate", self.mutation_rate),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(invalid(k, v, "a probability in [0, 1]"));
            }
        }
        if self.crossover == Crossover::Tail
            && (self.crossover_bits == 0 || self.crossover_bits > bits)
        {
            return Err(invalid(
                "ga.crossover_bits",
                self.crossover_bits,
                &format!("between 1 and the chromosome's {bits} bits"),
            ));
        }
        Ok(())
    }

    /// A tournament draws 1 to `population` members.
    pub fn check_tournament(&self, population: usize) -> Result<(), GaError> {
        if self.selection == Selection::Tournament
            && (self.tournament_size < 1 || self.tournament_size > population)
        {
            return Err(invalid(
                "ga.tournament_size",
                self.tournament_size,
                "between 1 and ga.population",
            ));
        }
        Ok(())
    }
}

impl Strategy for GaParams {
    fn name(&self) -> &'static str {
        "ga"
    }

    fn check_fit(&self, common: &Common, _variables: usize) -> Result<(), GaError> {
        if common.constraints == Constraints::Feasibility && self.selection == Selection::Roulette {
            return Err(invalid(
                "ga.constraints",
                "\"feasibility\"",
                "Deb's rules rank designs and roulette weighs them by J: set \
                 ga.selection = \"tournament\" (or ga.algorithm = \"de\" or \"cmaes\")",
            ));
        }
        Ok(())
    }

    /// Breeds the next generation serially from the island's RNG (not yet evaluated); the new
    /// members are the designs to evaluate.
    fn breed(&self, pop: &mut Population, enc: &Encoding, common: &Common) -> Vec<Chromosome> {
        let ops = self;
        let n = pop.members.len();
        let bits = enc.bits();
        let mode = common.constraints;
        let mut next = Vec::with_capacity(n);
        if common.elitism > 0 {
            let order = if mode.tracks_violation() {
                pop.ranked(mode)
            } else {
                let mut order: Vec<usize> = (0..n).collect();
                order.sort_by(|&a, &b| {
                    pop.objectives[a]
                        .total_cmp(&pop.objectives[b])
                        .then(a.cmp(&b))
                });
                order
            };
            next.extend(order.iter().take(common.elitism).map(|&i| pop.members[i]));
        }
        let cum = match ops.selection {
            Selection::Roulette => cumulative(&fitness(&pop.objectives, ops.fitness)),
            Selection::Tournament => Vec::new(),
        };
        let mut generator = pop.rng.rng();
        let rng = &mut generator;
        let objectives = &pop.objectives;
        let this = &*pop;
        let pick = |rng: &mut ChaCha8Rng| match ops.selection {
            Selection::Roulette => roulette(&cum, rng),
            Selection::Tournament if mode.tracks_violation() => {
                tournament_by(n, ops.tournament_size, |i| this.score(i), mode, rng)
            }
            Selection::Tournament => tournament(objectives, ops.tournament_size, rng),
        };
        while next.len() < n {
            let a = pop.members[pick(rng)];
            let b = pop.members[pick(rng)];
            let (c, d) = crossover(a, b, ops, bits, rng);
            next.push(mutate(c, ops.mutation_rate, bits, rng));
            if next.len() < n {
                next.push(mutate(d, ops.mutation_rate, bits, rng));
            }
        }
        pop.members = next;
        pop.rng = RngState::of(&generator);
        pop.generation += 1;
        pop.members.clone()
    }
}

/// Fitness values of a population of objectives (larger is better, all >= 0).
pub fn fitness(j: &[f64], t: FitnessTransform) -> Vec<f64> {
    match t {
        FitnessTransform::Inverse => j
            .iter()
            .map(|&v| {
                if v > 0.0 && v.is_finite() {
                    1.0 / v
                } else if v <= 0.0 {
                    f64::MAX / (j.len() as f64 + 1.0)
                } else {
                    0.0
                }
            })
            .collect(),
        FitnessTransform::Window => {
            let finite = j.iter().copied().filter(|v| v.is_finite());
            let worst = finite.clone().fold(f64::NEG_INFINITY, f64::max);
            let best = finite.fold(f64::INFINITY, f64::min);
            let eps = 1e-9 * (worst - best).max(f64::MIN_POSITIVE);
            j.iter()
                .map(|&v| if v.is_finite() { worst - v + eps } else { 0.0 })
                .collect()
        }
    }
}

/// Roulette wheel: index i drawn with probability `fit[i] / sum(fit)`. Falls back to a uniform
/// draw when every fitness is zero.
pub fn roulette<R: Rng>(cumulative: &[f64], rng: &mut R) -> usize {
    let total = cumulative.last().copied().unwrap_or(0.0);
    let n = cumulative.len();
    if total <= 0.0 || !total.is_finite() {
        return rng.random_range(0..n);
    }
    let r = rng.random::<f64>() * total;
    cumulative.partition_point(|&c| c <= r).min(n - 1)
}

/// Running sums of fitness (serial, so the same bits on every machine).
pub fn cumulative(fit: &[f64]) -> Vec<f64> {
    let mut acc = 0.0;
    fit.iter()
        .map(|&f| {
            acc += f;
            acc
        })
        .collect()
}

/// Tournament: the best (lowest J, lowest index on ties) of `k` uniform draws.
pub fn tournament<R: Rng>(j: &[f64], k: usize, rng: &mut R) -> usize {
    let mut best = rng.random_range(0..j.len());
    for _ in 1..k {
        let c = rng.random_range(0..j.len());
        if j[c] < j[best] || (j[c] == j[best] && c < best) {
            best = c;
        }
    }
    best
}

/// Tournament under a constraint rule: the best of `k` uniform draws by [`score::less`]
/// (lowest index on ties). Under `penalty` it is [`tournament`] draw for draw.
pub fn tournament_by<R: Rng>(
    n: usize,
    k: usize,
    s: impl Fn(usize) -> Score,
    mode: Constraints,
    rng: &mut R,
) -> usize {
    let mut best = rng.random_range(0..n);
    for _ in 1..k {
        let c = rng.random_range(0..n);
        let (sc, sb) = (s(c), s(best));
        if score::less(sc, sb, mode)
            || (!score::less(sb, sc, mode) && sc.value == sb.value && c < best)
        {
            best = c;
        }
    }
    best
}

/// Crosses two mates with probability `ops.crossover_rate`; returns the children.
pub fn crossover<R: Rng>(
    a: Chromosome,
    b: Chromosome,
    ops: &GaParams,
    bits: u32,
    rng: &mut R,
) -> (Chromosome, Chromosome) {
    if rng.random::<f64>() >= ops.crossover_rate {
        return (a, b);
    }
    let low_mask = |k: u32| if k >= 64 { u64::MAX } else { (1u64 << k) - 1 };
    let mask = match ops.crossover {
        Crossover::Tail => low_mask(ops.crossover_bits),
        Crossover::OnePoint => {
            // Cut after position p of the string (1..bits-1): swap the last bits - p bits.
            let p = rng.random_range(1..bits.max(2));
            low_mask(bits - p)
        }
        Crossover::TwoPoint => {
            let x = rng.random_range(0..=bits);
            let y = rng.random_range(0..=bits);
            let (lo, hi) = if x <= y { (x, y) } else { (y, x) };
            low_mask(hi) & !low_mask(lo)
        }
        Crossover::Uniform => {
            let mut m = 0u64;
            for i in 0..bits {
                if rng.random::<bool>() {
                    m |= 1 << i;
                }
            }
            m
        }
    };
    ((a & !mask) | (b & mask), (b & !mask) | (a & mask))
}

/// Flips each of the `bits` bits with probability `rate`.
pub fn mutate<R: Rng>(c: Chromosome, rate: f64, bits: u32, rng: &mut R) -> Chromosome {
    let mut out = c;
    if rate <= 0.0 {
        return out;
    }
    for i in 0..bits {
        if rng.random::<f64>() < rate {
            out ^= 1 << i;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::search::encoding::tests::paper_encoding;
    use crate::search::population::island_rng;

    #[test]
    fn tail_crossover_swaps_exactly_the_last_bits() {
        let ops = GaParams {
            crossover_rate: 1.0,
            ..GaParams::paper()
        };
        let mut rng = island_rng(1, 0);
        let e = paper_encoding();
        for _ in 0..200 {
            let a = rng.random::<u64>() & e.mask();
            let b = rng.random::<u64>() & e.mask();
            let (c, d) = crossover(a, b, &ops, 51, &mut rng);
            let low = (1u64 << 10) - 1;
            assert_eq!(c & low, b & low);
            assert_eq!(d & low, a & low);
            assert_eq!(c & !low, a & !low);
            assert_eq!(d & !low, b & !low);
        }
        // At rate 0 the mates pass unchanged.
        let ops0 = GaParams {
            crossover_rate: 0.0,
            ..GaParams::paper()
        };
        assert_eq!(crossover(5, 10, &ops0, 51, &mut rng), (5, 10));
    }

    #[test]
    fn crossover_rate_is_honoured() {
        let ops = GaParams::paper();
        let mut rng = island_rng(2, 0);
        let n = 20_000;
        let crossed = (0..n)
            .filter(|_| {
                let (c, _) = crossover(0, (1 << 51) - 1, &ops, 51, &mut rng);
                c != 0
            })
            .count();
        let p = crossed as f64 / n as f64;
        // 0.25 +- 4 standard deviations.
        let sd = (0.25 * 0.75 / n as f64).sqrt();
        assert!((p - 0.25).abs() < 4.0 * sd, "{p}");
    }

    #[test]
    fn other_crossovers_keep_genes_in_place() {
        let mut rng = island_rng(4, 0);
        for kind in [Crossover::OnePoint, Crossover::TwoPoint, Crossover::Uniform] {
            let ops = GaParams {
                crossover: kind,
                crossover_rate: 1.0,
                ..GaParams::paper()
            };
            for _ in 0..200 {
                let a = rng.random::<u64>() & ((1 << 51) - 1);
                let b = rng.random::<u64>() & ((1 << 51) - 1);
                let (c, d) = crossover(a, b, &ops, 51, &mut rng);
                // Each bit position keeps its pair of values: c ^ d == a ^ b, and c & d == a & b.
                assert_eq!(c ^ d, a ^ b, "{kind:?}");
                assert_eq!(c & d, a & b, "{kind:?}");
                assert_eq!((c | d) >> 51, 0);
            }
        }
    }

    #[test]
    fn mutation_flips_each_bit_with_the_configured_probability() {
        let mut rng = island_rng(5, 0);
        let trials = 20_000;
        let mut counts = [0u32; 51];
        for _ in 0..trials {
            let m = mutate(0, 0.01, 51, &mut rng);
            for (i, c) in counts.iter_mut().enumerate() {
                *c += ((m >> i) & 1) as u32;
            }
            assert_eq!(m >> 51, 0);
        }
        let total: u32 = counts.iter().sum();
        let p = total as f64 / (trials as f64 * 51.0);
        let sd = (0.01 * 0.99 / (trials as f64 * 51.0)).sqrt();
        assert!((p - 0.01).abs() < 4.0 * sd, "overall rate {p}");
        // Per bit: 200 expected flips, sd ~14; no bit is special.
        for c in counts {
            assert!((140..=260).contains(&c), "{counts:?}");
        }
    }

    #[test]
    fn roulette_frequencies_follow_fitness_shares() {
        let fit = [1.0, 2.0, 3.0, 4.0, 10.0];
        let cum = cumulative(&fit);
        let total: f64 = fit.iter().sum();
        let mut rng = island_rng(6, 0);
        let n = 50_000;
        let mut counts = [0usize; 5];
        for _ in 0..n {
            counts[roulette(&cum, &mut rng)] += 1;
        }
        let chi2: f64 = counts
            .iter()
            .zip(fit)
            .map(|(&o, f)| {
                let e = n as f64 * f / total;
                (o as f64 - e).powi(2) / e
            })
            .sum();
        // 4 degrees of freedom: P(chi2 > 18.47) = 0.001.
        assert!(chi2 < 18.47, "chi2 {chi2}, counts {counts:?}");
    }

    #[test]
    fn fitness_transforms_order_designs() {
        let j = [2.0, 1.0, 4.0];
        let f = fitness(&j, FitnessTransform::Inverse);
        assert_eq!(f, vec![0.5, 1.0, 0.25]);
        let w = fitness(&j, FitnessTransform::Window);
        assert!(w[1] > w[0] && w[0] > w[2] && w[2] > 0.0);
        assert_eq!(fitness(&[f64::NAN, 1.0], FitnessTransform::Inverse)[0], 0.0);
    }

    #[test]
    fn tournament_prefers_the_better() {
        let j = [5.0, 1.0, 3.0];
        let mut rng = island_rng(7, 0);
        let wins = (0..3000)
            .filter(|_| tournament(&j, 3, &mut rng) == 1)
            .count();
        // P(best among 3 draws with replacement) = 1 - (2/3)^3 = 0.704.
        assert!((1900..2350).contains(&wins), "{wins}");
    }
}
