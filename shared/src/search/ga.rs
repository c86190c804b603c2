//! The seed's binary genetic algorithm (DESIGN section 5): the chromosome encoding, the
//! operators, and the generation loop.
//!
//! Determinism is the point of the shape here, after argmin's population solvers: every random
//! number of a generation is drawn serially from the island's own stream (`ChaCha8Rng` seeded
//! with the run's seed, stream = island index), and only then is the new population evaluated,
//! in parallel, as a pure function of each chromosome. Results are gathered back in population
//! order and every reduction (mean, best, ties broken by index) is serial, so a run's outcome is
//! the same bits for any thread count. A chromosome is at most 64 bits, held in a `u64` (bit 0 is
//! the *last* bit of the string, so "the last k bits" are the low k bits).

pub use crate::search::de::DeVariant;
pub use crate::search::score::{Constraints, Score};
use crate::search::single::{SingleState, Step};
use crate::search::{cmaes, de, score};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// A chromosome: the bit string in the low bits of a `u64`.
pub type Chromosome = u64;

/// GA configuration problems.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum GaError {
    /// An operator parameter out of range.
    #[error("{key} = {value}: {reason}")]
    Invalid {
        /// Config key.
        key: String,
        /// The value.
        value: String,
        /// Requirement.
        reason: String,
    },
}

fn invalid(key: &str, value: impl std::fmt::Display, reason: &str) -> GaError {
    GaError::Invalid {
        key: key.to_string(),
        value: value.to_string(),
        reason: reason.to_string(),
    }
}

/// One field of the chromosome: a design variable on a uniform grid over [lo, hi].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Field {
    /// Variable name.
    pub name: String,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
    /// Requested resolution.
    pub precision: f64,
    /// Bits: ceil(log2((hi - lo) / precision + 1)).
    pub bits: u32,
}

impl Field {
    /// A field from its bounds and resolution (validated by the caller: lo < hi, precision > 0).
    pub fn new(name: &str, lo: f64, hi: f64, precision: f64) -> Field {
        let levels = (hi - lo) / precision + 1.0;
        // Guard the ceil against rounding: 30001 levels need 15 bits, 2^15 = 32768 levels.
        let mut bits = levels.log2().ceil().max(1.0) as u32;
        while bits > 1 && 2f64.powi(bits as i32 - 1) >= levels {
            bits -= 1;
        }
        while 2f64.powi(bits as i32) < levels {
            bits += 1;
        }
        Field {
            name: name.to_string(),
            lo,
            hi,
            precision,
            bits,
        }
    }

    /// x = lo + (hi - lo) k / (2^bits - 1).
    pub fn decode(&self, k: u64) -> f64 {
        let max = ((1u128 << self.bits) - 1) as f64;
        self.lo + (self.hi - self.lo) * (k as f64) / max
    }

    /// The nearest grid index of x (clamped into the bounds).
    pub fn encode(&self, x: f64) -> u64 {
        let max = ((1u128 << self.bits) - 1) as f64;
        let k = ((x - self.lo) / (self.hi - self.lo) * max).round();
        k.clamp(0.0, max) as u64
    }
}

/// The chromosome layout: fields in order, the first field in the most significant bits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Encoding {
    fields: Vec<Field>,
    bits: u32,
}

impl Encoding {
    /// A layout from fields; at most 64 bits in all.
    pub fn new(fields: Vec<Field>) -> Result<Encoding, GaError> {
        if fields.is_empty() {
            return Err(invalid(
                "ga.variables",
                "[]",
                "at least one design variable",
            ));
        }
        let bits: u32 = fields.iter().map(|f| f.bits).sum();
        if bits > 64 {
            let names: Vec<String> = fields.iter().map(|f| format!("\"{}\"", f.name)).collect();
            let each: Vec<String> = fields
                .iter()
                .map(|f| format!("{} {}", f.name, f.bits))
                .collect();
            return Err(invalid(
                "ga.variables",
                format!("[{}]", names.join(", ")),
                &format!(
                    "the chromosome needs {bits} bits ({}), at most 64: coarsen a \
                     bounds.<var>.precision or drop a variable",
                    each.join(" + ")
                ),
            ));
        }
        Ok(Encoding { fields, bits })
    }

    /// Total bits.
    pub fn bits(&self) -> u32 {
        self.bits
    }

    /// The fields.
    pub fn fields(&self) -> &[Field] {
        &self.fields
    }

    /// Mask of the valid bits.
    pub fn mask(&self) -> u64 {
        if self.bits == 64 {
            u64::MAX
        } else {
            (1u64 << self.bits) - 1
        }
    }

    /// Decoded variable values, in field order.
    pub fn decode(&self, c: Chromosome) -> Vec<f64> {
        let mut shift = self.bits;
        self.fields
            .iter()
            .map(|f| {
                shift -= f.bits;
                let k = (c >> shift) & ((1u64 << f.bits) - 1);
                f.decode(k)
            })
            .collect()
    }

    /// The chromosome of the nearest grid point of `x` (one value per field).
    pub fn encode(&self, x: &[f64]) -> Chromosome {
        let mut c = 0u64;
        for (f, &v) in self.fields.iter().zip(x) {
            c = (c << f.bits) | f.encode(v);
        }
        c
    }

    /// The grid index of every field of a chromosome, in field order.
    pub fn indices(&self, c: Chromosome) -> Vec<u64> {
        let mut shift = self.bits;
        self.fields
            .iter()
            .map(|f| {
                shift -= f.bits;
                (c >> shift) & ((1u64 << f.bits) - 1)
            })
            .collect()
    }

    /// The chromosome of grid indices (one per field, each clamped into its field).
    pub fn from_indices(&self, k: &[u64]) -> Chromosome {
        let mut c = 0u64;
        for (f, &v) in self.fields.iter().zip(k) {
            c = (c << f.bits) | v.min((1u64 << f.bits) - 1);
        }
        c
    }

    /// Unit coordinates of a chromosome: each field's index over its largest, in [0, 1].
    pub fn unit(&self, c: Chromosome) -> Vec<f64> {
        self.fields
            .iter()
            .zip(self.indices(c))
            .map(|(f, k)| k as f64 / ((1u64 << f.bits) - 1) as f64)
            .collect()
    }

    /// The chromosome of the grid point nearest to unit coordinates `u` (clamped into the box):
    /// how the real-coded algorithms put a design on the chromosome's grid.
    pub fn from_unit(&self, u: &[f64]) -> Chromosome {
        let k: Vec<u64> = self
            .fields
            .iter()
            .zip(u)
            .map(|(f, &v)| {
                let max = ((1u64 << f.bits) - 1) as f64;
                let v = if v.is_nan() { 0.5 } else { v };
                (v.clamp(0.0, 1.0) * max).round() as u64
            })
            .collect();
        self.from_indices(&k)
    }

    /// The bit string, first bit first.
    pub fn to_bits(&self, c: Chromosome) -> String {
        (0..self.bits)
            .rev()
            .map(|i| if (c >> i) & 1 == 1 { '1' } else { '0' })
            .collect()
    }

    /// Parses a bit string of the right length.
    pub fn from_bits(&self, s: &str) -> Option<Chromosome> {
        if s.len() != self.bits as usize {
            return None;
        }
        let mut c = 0u64;
        for ch in s.chars() {
            c = (c << 1)
                | match ch {
                    '0' => 0,
                    '1' => 1,
                    _ => return None,
                };
        }
        Some(c)
    }
}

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

/// The algorithm that breeds a population (`ga.algorithm`, per island
/// `[[islands.island]] algorithm`). All three work on the chromosome's grid, so a migrant from
/// any island is a member of any other.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Algorithm {
    /// The seed's binary GA (default).
    #[default]
    Ga,
    /// Differential evolution on the grid's unit coordinates ([`crate::search::de`]).
    De,
    /// CMA-ES on the grid's unit coordinates ([`crate::search::cmaes`]).
    Cmaes,
}

impl Algorithm {
    /// The config spelling.
    pub fn name(self) -> &'static str {
        match self {
            Algorithm::Ga => "ga",
            Algorithm::De => "de",
            Algorithm::Cmaes => "cmaes",
        }
    }
}

/// Operator settings of one population.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Operators {
    /// Population size.
    pub population: usize,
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
    /// The best `elitism` individuals are copied unchanged into the next generation.
    pub elitism: usize,
    /// The algorithm that breeds the population.
    pub algorithm: Algorithm,
    /// How designs compare (penalty or Deb's feasibility rules).
    pub constraints: Constraints,
    /// DE's mutation strategy.
    pub de_variant: DeVariant,
    /// DE's differential weight F.
    pub de_f: f64,
    /// DE's crossover probability CR.
    pub de_cr: f64,
    /// CMA-ES's initial step size, in unit coordinates of the box.
    pub cmaes_sigma: f64,
}

impl Operators {
    /// The seed's settings: population 100, roulette on 1/J, tail crossover of the last 10
    /// bits at rate 0.25, mutation 0.01 per bit, no elitism.
    pub fn paper() -> Operators {
        Operators {
            population: 100,
            selection: Selection::Roulette,
            tournament_size: 2,
            fitness: FitnessTransform::Inverse,
            crossover: Crossover::Tail,
            crossover_rate: 0.25,
            crossover_bits: 10,
            mutation_rate: 0.01,
            elitism: 0,
            algorithm: Algorithm::Ga,
            constraints: Constraints::Penalty,
            de_variant: DeVariant::Rand1Bin,
            de_f: 0.5,
            de_cr: 0.9,
            cmaes_sigma: 0.3,
        }
    }

    /// Checks the settings against a chromosome of `bits` bits in `variables` fields.
    pub fn validate(&self, bits: u32, variables: usize) -> Result<(), GaError> {
        if self.population < 2 {
            return Err(invalid("ga.population", self.population, "at least 2"));
        }
        if self.population > 1_000_000 {
            return Err(invalid("ga.population", self.population, "at most 1000000"));
        }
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
        if self.elitism >= self.population {
            return Err(invalid(
                "ga.elitism",
                self.elitism,
                "must be below ga.population",
            ));
        }
        if self.selection == Selection::Tournament
            && (self.tournament_size < 1 || self.tournament_size > self.population)
        {
            return Err(invalid(
                "ga.tournament_size",
                self.tournament_size,
                "between 1 and ga.population",
            ));
        }
        // Every algorithm's settings are checked whatever `algorithm` is: a value no run
        // could use is a mistake even while another algorithm runs.
        if !(self.de_f > 0.0 && self.de_f <= 2.0) {
            return Err(invalid("ga.de_f", self.de_f, "a weight in (0, 2]"));
        }
        if !(0.0..=1.0).contains(&self.de_cr) {
            return Err(invalid("ga.de_cr", self.de_cr, "a probability in [0, 1]"));
        }
        if !(self.cmaes_sigma > 0.0 && self.cmaes_sigma <= 1.0) {
            return Err(invalid(
                "ga.cmaes_sigma",
                self.cmaes_sigma,
                "a step size in (0, 1] (a share of each variable's range)",
            ));
        }
        match self.algorithm {
            Algorithm::Ga => {
                if self.constraints == Constraints::Feasibility
                    && self.selection == Selection::Roulette
                {
                    return Err(invalid(
                        "ga.constraints",
                        "\"feasibility\"",
                        "Deb's rules rank designs and roulette weighs them by J: set \
                         ga.selection = \"tournament\" (or ga.algorithm = \"de\" or \"cmaes\")",
                    ));
                }
            }
            Algorithm::De => {
                if self.population < 4 {
                    return Err(invalid(
                        "ga.population",
                        self.population,
                        "differential evolution needs at least 4 members (each trial draws 3 \
                         others)",
                    ));
                }
            }
            Algorithm::Cmaes => {
                if variables > cmaes::MAX_VARIABLES {
                    return Err(invalid(
                        "ga.algorithm",
                        "\"cmaes\"",
                        &format!(
                            "CMA-ES takes at most {} variables, ga.variables has {variables}",
                            cmaes::MAX_VARIABLES
                        ),
                    ));
                }
                let min = cmaes::min_population(variables);
                if self.population < min {
                    return Err(invalid(
                        "ga.population",
                        self.population,
                        &format!(
                            "CMA-ES on {variables} variables needs a population of at least \
                             {min} (4 + floor(3 ln n))"
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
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

/// Crosses two mates with probability `rate`; returns the children.
pub fn crossover<R: Rng>(
    a: Chromosome,
    b: Chromosome,
    ops: &Operators,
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

/// The RNG of island `island` of a run seeded with `seed`.
pub fn island_rng(seed: u64, island: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(island);
    r
}

/// What the GA minimises: a pure function of a chromosome's decoded values.
pub trait Problem: Sync {
    /// The objective (lower is better) of decoded variable values.
    fn objective(&self, x: &[f64]) -> f64;

    /// The objectives of several designs; element i must equal `objective(&xs[i])` bit for
    /// bit. A problem that can share work across designs (a batched kernel) overrides it; the
    /// default [`Problem::scores_parallel`] calls it (through [`Problem::scores`]) with chunks of
    /// up to [`Problem::batch`] designs.
    fn objectives(&self, xs: &[Vec<f64>]) -> Vec<f64> {
        xs.iter().map(|x| self.objective(x)).collect()
    }

    /// The scores (objective and total relative constraint violation) of several designs; a
    /// problem without constraints keeps the default (violation 0). Element i's value must equal
    /// `objectives(xs)[i]` bit for bit.
    fn scores(&self, xs: &[Vec<f64>]) -> Vec<Score> {
        self.objectives(xs).into_iter().map(Score::of).collect()
    }

    /// Designs handed to [`Problem::scores`] at a time by the default
    /// [`Problem::scores_parallel`] (1 by default). Since every value is
    /// a pure function of its design, the chunking decides speed only, never a bit.
    fn batch(&self) -> usize {
        1
    }

    /// The scores of many designs, evaluated on the current rayon pool; element i must equal
    /// `scores(&xs[i..=i])[0]` bit for bit. The default cuts them into [`Problem::batch`]-sized
    /// batches shared out evenly over the threads ([`plan_batches`]); a problem that knows its
    /// costs (the objective's scenarios and its kernel's tiers) plans its own. Speed only,
    /// never a bit.
    fn scores_parallel(&self, xs: &[Vec<f64>]) -> Vec<Score> {
        let plan = plan_batches(xs.len(), self.batch(), rayon::current_num_threads());
        let parts: Vec<Vec<Score>> = plan.into_par_iter().map(|r| self.scores(&xs[r])).collect();
        parts.into_iter().flatten().collect()
    }
}

/// Why a run stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopReason {
    /// The population mean changed by less than the tolerance over the window.
    Converged,
    /// `max_generations` reached.
    MaxGenerations,
    /// The evaluation budget is spent.
    EvaluationBudget,
}

/// Stopping rules.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StopRule {
    /// Relative change of the population's mean objective that counts as converged.
    pub tolerance: f64,
    /// Over how many generations the change is measured.
    pub window: usize,
    /// Generation cap.
    pub max_generations: usize,
    /// Evaluation budget (0 = none).
    pub max_evaluations: u64,
}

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

/// The batches (ranges of a list of `n` designs) that designs are evaluated in, on `threads`
/// threads with batches of up to `lanes` designs. A generation's new designs rarely fill whole
/// batches, and a list cut into full batches from the front leaves one thread with the short
/// remainder while another runs a full batch more; so the list is split into `threads` equal
/// shares, contiguous and in order, and each share is cut into full batches plus its own
/// remainder. Every thread then runs the same number of batches of about the same size (a short
/// batch runs a narrower, cheaper kernel: see `physics::batch::TIERS`). For one thread it is the
/// plain cut into full batches. The ranges are ascending and cover `0..n` exactly.
///
/// The plan decides the time only: a design's value is a pure function of the design, whichever
/// batch, lane and thread computes it (see [`Problem`]).
pub fn plan_batches(n: usize, lanes: usize, threads: usize) -> Vec<std::ops::Range<usize>> {
    let lanes = lanes.max(1);
    let threads = threads.max(1);
    let full = n / (lanes * threads);
    let rest = n - full * lanes * threads;
    let mut out = Vec::with_capacity(threads * (full + 1));
    let mut at = 0;
    for t in 0..threads {
        for _ in 0..full {
            out.push(at..at + lanes);
            at += lanes;
        }
        // The remainder shared out: the first `rest % threads` shares take one more.
        let share = rest / threads + usize::from(t < rest % threads);
        if share > 0 {
            out.push(at..at + share);
            at += share;
        }
    }
    debug_assert_eq!(at, n);
    out
}

/// Scores `designs` on the current rayon pool ([`Problem::scores_parallel`]); returns them in
/// order.
fn score_designs<P: Problem>(problem: &P, enc: &Encoding, designs: &[Chromosome]) -> Vec<Score> {
    let xs: Vec<Vec<f64>> = designs.iter().map(|&c| enc.decode(c)).collect();
    problem.scores_parallel(&xs)
}

/// Evaluates chromosomes through a cache: each distinct chromosome not yet known is evaluated
/// once, in parallel, and the results are stored serially. Returns the objectives in order and
/// the number of new evaluations.
pub fn evaluate_cached<P: Problem>(
    problem: &P,
    enc: &Encoding,
    members: &[Chromosome],
    cache: &mut HashMap<Chromosome, Score>,
) -> (Vec<Score>, u64) {
    evaluate_together(problem, enc, &[members], &mut [cache])
        .pop()
        .unwrap_or_default()
}

/// [`evaluate_cached`] for several populations at once, each through its own cache: the new
/// designs of all of them are evaluated together, in full batches in parallel, each distinct
/// design once. What each population gets back (its scores in member order, and its count of
/// new evaluations, the designs missing from *its* cache) is what [`evaluate_cached`] gives it
/// alone, bit for bit: a design's score is a pure function of the design, and a design that
/// two populations both miss counts once for each, as it would apart.
pub fn evaluate_together<P: Problem>(
    problem: &P,
    enc: &Encoding,
    lists: &[&[Chromosome]],
    caches: &mut [&mut HashMap<Chromosome, Score>],
) -> Vec<(Vec<Score>, u64)> {
    assert_eq!(lists.len(), caches.len(), "one cache per population");
    // The union of the designs missing from their population's cache, in first-seen order
    // (population order, then member order), and per population the union positions it needs.
    let mut union: Vec<Chromosome> = Vec::new();
    let mut position: HashMap<Chromosome, usize> = HashMap::new();
    let mut claimed: Vec<usize> = Vec::new();
    let mut wanted: Vec<Vec<usize>> = Vec::with_capacity(lists.len());
    for (l, (members, cache)) in lists.iter().zip(caches.iter()).enumerate() {
        let mut mine = Vec::new();
        for &c in members.iter() {
            if cache.contains_key(&c) {
                continue;
            }
            let k = *position.entry(c).or_insert_with(|| {
                union.push(c);
                claimed.push(usize::MAX);
                union.len() - 1
            });
            if claimed[k] != l {
                claimed[k] = l;
                mine.push(k);
            }
        }
        wanted.push(mine);
    }
    let values = score_designs(problem, enc, &union);
    lists
        .iter()
        .zip(caches.iter_mut())
        .zip(&wanted)
        .map(|((members, cache), mine)| {
            for &k in mine {
                cache.insert(union[k], values[k]);
            }
            let out = members
                .iter()
                .map(|c| cache.get(c).copied().unwrap_or(Score::of(f64::NAN)))
                .collect();
            (out, mine.len() as u64)
        })
        .collect()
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

/// One population evolving under the GA, the one state of the seed's single population and of
/// every island alike: what a checkpoint holds and a request to a worker carries. Its
/// generation step ([`Population::step`]: breed serially from its own RNG, then evaluate in
/// parallel) is the one that [`run`] and the island epoch
/// ([`crate::search::islands::run_epoch`]) both take.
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
    /// The algorithm's own state besides the members (CMA-ES's distribution, see
    /// [`cmaes::state_len`]; empty for the GA and DE).
    pub strategy: Vec<f64>,
}

impl Population {
    /// A fresh population of `ops.population` uniformly random chromosomes drawn from stream
    /// `index` of the run's seed (not yet evaluated).
    pub fn new(enc: &Encoding, ops: &Operators, seed: u64, index: usize) -> Population {
        let mut rng = island_rng(seed, index as u64);
        let mask = enc.mask();
        let members = (0..ops.population)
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
            best_violation: if ops.constraints.tracks_violation() {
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

    /// Checks that the algorithm state fits a chromosome of `variables` fields (a CMA-ES state
    /// from a checkpoint or a message is well formed for *some* number of variables; this is
    /// the check against the run's).
    pub fn check_strategy(&self, variables: usize) -> Result<(), String> {
        if self.strategy.is_empty() || cmaes::variables(self.strategy.len()) == Some(variables) {
            Ok(())
        } else {
            Err(format!(
                "island {}: a CMA-ES state of {} numbers, the run's {variables} variables need {}",
                self.index,
                self.strategy.len(),
                cmaes::state_len(variables)
            ))
        }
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

    /// Evaluates the members through `cache` (new designs in parallel), records the
    /// objectives and returns the generation's statistics.
    pub fn evaluate<P: Problem>(
        &mut self,
        problem: &P,
        enc: &Encoding,
        ops: &Operators,
        cache: &mut HashMap<Chromosome, Score>,
    ) -> GenerationStats {
        let (j, e) = evaluate_cached(problem, enc, &self.members, cache);
        self.evaluations += e;
        self.set_scores(&j, ops.constraints);
        self.stats_by(self.evaluations, ops.constraints)
    }

    /// One generation of the population's algorithm: breed serially from its own RNG, then
    /// evaluate in parallel (DE then keeps, member by member, the better of target and trial).
    pub fn step<P: Problem>(
        &mut self,
        problem: &P,
        enc: &Encoding,
        ops: &Operators,
        cache: &mut HashMap<Chromosome, Score>,
    ) -> GenerationStats {
        let candidates = self.propose(enc, ops);
        let (s, e) = evaluate_cached(problem, enc, &candidates, cache);
        self.conclude(ops, &candidates, &s, e)
    }

    /// The first half of [`Self::step`]: breeds serially from the population's own RNG and
    /// returns the designs the generation evaluates (the new members; DE's trials).
    pub fn propose(&mut self, enc: &Encoding, ops: &Operators) -> Vec<Chromosome> {
        match ops.algorithm {
            Algorithm::Ga => {
                self.breed(enc, ops);
                self.members.clone()
            }
            Algorithm::Cmaes => {
                self.breed_cmaes(enc, ops);
                self.members.clone()
            }
            Algorithm::De => {
                let mut generator = self.rng.rng();
                let best = self.best_member(ops.constraints);
                let trials = de::trials(self, best, enc, ops, &mut generator);
                self.rng = RngState::of(&generator);
                self.generation += 1;
                trials
            }
        }
    }

    /// The second half of [`Self::step`]: takes the scores of the designs [`Self::propose`]
    /// returned (`new` of them evaluated afresh) and returns the generation's statistics.
    pub fn conclude(
        &mut self,
        ops: &Operators,
        candidates: &[Chromosome],
        t: &[Score],
        new: u64,
    ) -> GenerationStats {
        self.evaluations += new;
        match ops.algorithm {
            Algorithm::Ga | Algorithm::Cmaes => self.set_scores(t, ops.constraints),
            Algorithm::De => {
                let mut scores: Vec<Score> =
                    (0..self.members.len()).map(|i| self.score(i)).collect();
                for (i, (&c, &ts)) in candidates.iter().zip(t).enumerate() {
                    // The trial replaces its target unless it is worse (ties move: DE's <=).
                    if !score::less(scores[i], ts, ops.constraints) {
                        self.members[i] = c;
                        scores[i] = ts;
                    }
                }
                self.set_scores(&scores, ops.constraints);
            }
        }
        self.stats_by(self.evaluations, ops.constraints)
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

    /// CMA-ES's generation: the distribution is updated from the evaluated members, ranked
    /// under the constraint rule (the first time it is set up from them: mean at the weighted
    /// recombination of the better half, `ops.cmaes_sigma`, C = I), then `ops.population` new
    /// members are sampled, serially from the island's RNG, and put on the grid.
    fn breed_cmaes(&mut self, enc: &Encoding, ops: &Operators) {
        let order = self.ranked(ops.constraints);
        let ranked: Vec<Vec<f64>> = order.iter().map(|&i| enc.unit(self.members[i])).collect();
        if self.strategy.is_empty() {
            let mu = (ranked.len() / 2).max(1);
            let w: Vec<f64> = (1..=mu)
                .map(|i| ((ranked.len() as f64 + 1.0) / 2.0).ln() - (i as f64).ln())
                .map(|w| w.max(0.0))
                .collect();
            let total: f64 = w.iter().sum();
            let n = enc.fields().len();
            let mut mean = vec![0.0; n];
            for (x, wi) in ranked.iter().zip(&w) {
                for (m, v) in mean.iter_mut().zip(x) {
                    *m += wi / total.max(f64::MIN_POSITIVE) * v;
                }
            }
            self.strategy = cmaes::init(&mean, ops.cmaes_sigma);
        } else {
            cmaes::update(&mut self.strategy, &ranked);
        }
        let mut generator = self.rng.rng();
        let xs = cmaes::sample(&self.strategy, ops.population, &mut generator);
        self.members = xs.iter().map(|u| enc.from_unit(u)).collect();
        self.rng = RngState::of(&generator);
        self.generation += 1;
    }

    /// Breeds the next generation serially from the island's RNG (not yet evaluated).
    pub fn breed(&mut self, enc: &Encoding, ops: &Operators) {
        let n = self.members.len();
        let bits = enc.bits();
        let mode = ops.constraints;
        let mut next = Vec::with_capacity(n);
        if ops.elitism > 0 {
            let order = if mode.tracks_violation() {
                self.ranked(mode)
            } else {
                let mut order: Vec<usize> = (0..n).collect();
                order.sort_by(|&a, &b| {
                    self.objectives[a]
                        .total_cmp(&self.objectives[b])
                        .then(a.cmp(&b))
                });
                order
            };
            next.extend(order.iter().take(ops.elitism).map(|&i| self.members[i]));
        }
        let cum = match ops.selection {
            Selection::Roulette => cumulative(&fitness(&self.objectives, ops.fitness)),
            Selection::Tournament => Vec::new(),
        };
        let mut generator = self.rng.rng();
        let rng = &mut generator;
        let objectives = &self.objectives;
        let this = &*self;
        let pick = |rng: &mut ChaCha8Rng| match ops.selection {
            Selection::Roulette => roulette(&cum, rng),
            Selection::Tournament if mode.tracks_violation() => {
                tournament_by(n, ops.tournament_size, |i| this.score(i), mode, rng)
            }
            Selection::Tournament => tournament(objectives, ops.tournament_size, rng),
        };
        while next.len() < n {
            let a = self.members[pick(rng)];
            let b = self.members[pick(rng)];
            let (c, d) = crossover(a, b, ops, bits, rng);
            next.push(mutate(c, ops.mutation_rate, bits, rng));
            if next.len() < n {
                next.push(mutate(d, ops.mutation_rate, bits, rng));
            }
        }
        self.members = next;
        self.rng = RngState::of(&generator);
        self.generation += 1;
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

/// One generation of several populations at once (an island worker's, the in-process
/// archipelago's): each breeds serially from its own stream, in the order given; then the
/// union of their new designs is evaluated together in full batches, in parallel
/// ([`evaluate_together`]); then each takes its scores, in order. Since breeding reads only a
/// population's own state and a score is a pure function of the design, every population ends
/// exactly as [`Population::step`] alone would leave it. A population still to be evaluated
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
                (false, p.propose(enc, o))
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
                p.set_scores(&s, o.constraints);
                p.stats_by(p.evaluations, o.constraints)
            } else {
                p.conclude(o, c, &s, e)
            }
        })
        .collect()
}

/// Whether the stop rule fires after the generation whose stats are last in `history`.
pub fn stop_reason(history: &[GenerationStats], rule: &StopRule) -> Option<StopReason> {
    let last = history.last()?;
    if rule.max_evaluations > 0 && last.evaluations >= rule.max_evaluations {
        return Some(StopReason::EvaluationBudget);
    }
    if rule.window > 0 && history.len() > rule.window {
        let then = history[history.len() - 1 - rule.window].mean;
        let change = (last.mean - then).abs() / then.abs().max(f64::MIN_POSITIVE);
        if change < rule.tolerance {
            return Some(StopReason::Converged);
        }
    }
    if last.generation >= rule.max_generations {
        return Some(StopReason::MaxGenerations);
    }
    None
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

/// Runs the GA on one population: initial population, then breed serially / evaluate in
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

    fn paper_encoding() -> Encoding {
        Encoding::new(vec![
            Field::new("ksp", 10000.0, 40000.0, 1.0),
            Field::new("csp", 1800.0, 2500.0, 0.1),
            Field::new("kse", 3000.0, 6500.0, 1.0),
            Field::new("cse", 1000.0, 3000.0, 1.0),
        ])
        .expect("51 bits fit")
    }

    #[test]
    fn paper_bounds_give_fifty_one_bits() {
        let e = paper_encoding();
        let bits: Vec<u32> = e.fields().iter().map(|f| f.bits).collect();
        assert_eq!(bits, vec![15, 13, 12, 11]);
        assert_eq!(e.bits(), 51);
        // Exact powers: 0..=7 in steps of 1 is 8 levels = 3 bits, not 4.
        assert_eq!(Field::new("x", 0.0, 7.0, 1.0).bits, 3);
        assert_eq!(Field::new("x", 0.0, 8.0, 1.0).bits, 4);
    }

    #[test]
    fn decode_spans_the_bounds_and_encode_inverts_it() {
        let e = paper_encoding();
        assert_eq!(e.decode(0), vec![10000.0, 1800.0, 3000.0, 1000.0]);
        assert_eq!(e.decode(e.mask()), vec![40000.0, 2500.0, 6500.0, 3000.0]);
        let mut rng = island_rng(3, 0);
        for _ in 0..1000 {
            let c = rng.random::<u64>() & e.mask();
            let x = e.decode(c);
            for (v, f) in x.iter().zip(e.fields()) {
                assert!(*v >= f.lo && *v <= f.hi);
            }
            assert_eq!(e.encode(&x), c);
            assert_eq!(e.from_bits(&e.to_bits(c)), Some(c));
        }
        // Resolution: one step of ksp is (40000 - 10000) / 32767 <= precision 1.
        let f = &e.fields()[0];
        assert!(f.decode(1) - f.decode(0) <= f.precision);
    }

    #[test]
    fn tail_crossover_swaps_exactly_the_last_bits() {
        let ops = Operators {
            crossover_rate: 1.0,
            ..Operators::paper()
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
        let ops0 = Operators {
            crossover_rate: 0.0,
            ..Operators::paper()
        };
        assert_eq!(crossover(5, 10, &ops0, 51, &mut rng), (5, 10));
    }

    #[test]
    fn crossover_rate_is_honoured() {
        let ops = Operators::paper();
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
            let ops = Operators {
                crossover: kind,
                crossover_rate: 1.0,
                ..Operators::paper()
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
        let ops = Operators {
            elitism: 2,
            selection: Selection::Tournament,
            tournament_size: 3,
            crossover: Crossover::Uniform,
            crossover_rate: 0.9,
            ..Operators::paper()
        };
        let rule = StopRule {
            tolerance: 0.0,
            window: 0,
            max_generations: 150,
            max_evaluations: 0,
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
        };
        let out = run(&Flat, &enc, &Operators::paper(), &conv, 1, |_| {});
        assert_eq!(out.stop, StopReason::Converged);
        assert_eq!(out.history.len(), 6);
        let cap = StopRule {
            tolerance: 0.0,
            window: 5,
            max_generations: 7,
            max_evaluations: 0,
        };
        let out = run(&Flat, &enc, &Operators::paper(), &cap, 1, |_| {});
        assert_eq!(out.stop, StopReason::MaxGenerations);
        assert_eq!(out.history.last().map(|h| h.generation), Some(7));
        let budget = StopRule {
            tolerance: 0.0,
            window: 0,
            max_generations: 1000,
            max_evaluations: 450,
        };
        let out = run(&Flat, &enc, &Operators::paper(), &budget, 1, |_| {});
        assert_eq!(out.stop, StopReason::EvaluationBudget);
        assert!(out.evaluations >= 450);
    }

    #[test]
    fn a_cmaes_state_must_fit_the_runs_variables() {
        let e = paper_encoding();
        let ops = Operators {
            algorithm: Algorithm::Cmaes,
            ..Operators::paper()
        };
        let mut p = Population::new(&e, &ops, 1, 3);
        assert_eq!(p.check_strategy(4), Ok(()));
        p.strategy = cmaes::init(&[0.5; 4], 0.3);
        assert_eq!(p.check_strategy(4), Ok(()));
        p.strategy = cmaes::init(&[0.5; 3], 0.3);
        let err = p.check_strategy(4).expect_err("3 variables' state");
        assert!(
            err.contains("island 3") && err.contains("20 numbers") && err.contains("need 30"),
            "{err}"
        );
    }

    /// The batch plan covers every design once, in order; one thread gets the plain cut into
    /// full batches; on more threads every thread gets the same number of batches, of sizes
    /// that differ by at most one design within a round.
    #[test]
    fn the_batch_plan_shares_the_designs_out_evenly() {
        for n in 0..200 {
            for threads in 1..=4 {
                let plan = plan_batches(n, 16, threads);
                let mut at = 0;
                for r in &plan {
                    assert_eq!(r.start, at, "n {n} threads {threads}");
                    assert!(r.end > r.start && r.end - r.start <= 16);
                    at = r.end;
                }
                assert_eq!(at, n);
                if threads == 1 {
                    let plain: Vec<_> = (0..n).step_by(16).map(|a| a..(a + 16).min(n)).collect();
                    assert_eq!(plan, plain);
                }
            }
        }
        // 52 new designs on 2 threads: a full batch and a batch of 10 each, not 16 + 16 against
        // 16 + 4.
        assert_eq!(plan_batches(52, 16, 2), vec![0..16, 16..26, 26..42, 42..52]);
        assert_eq!(plan_batches(7, 16, 2), vec![0..4, 4..7]);
    }

    /// Populations evaluated together get what each gets alone: the same scores and the same
    /// counts of new evaluations (a design both miss counts for both), while the problem sees
    /// each distinct design once.
    #[test]
    fn populations_evaluated_together_count_as_alone() {
        struct Count(std::sync::atomic::AtomicUsize);
        impl Problem for Count {
            fn objective(&self, x: &[f64]) -> f64 {
                self.0.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                x.iter().sum()
            }
        }
        let e = paper_encoding();
        let a: Vec<Chromosome> = vec![1, 2, 3, 2, 9];
        let b: Vec<Chromosome> = vec![3, 4, 1, 4];
        let mut ca: HashMap<Chromosome, Score> = HashMap::new();
        let mut cb: HashMap<Chromosome, Score> = HashMap::new();
        cb.insert(4, Score::of(7.0));
        let p = Count(Default::default());
        let got = evaluate_together(&p, &e, &[&a, &b], &mut [&mut ca, &mut cb]);
        assert_eq!(
            p.0.load(std::sync::atomic::Ordering::Relaxed),
            4,
            "1, 2, 3, 9 once"
        );
        let (mut ca2, mut cb2) = (HashMap::new(), HashMap::new());
        cb2.insert(4, Score::of(7.0));
        let q = Count(Default::default());
        let alone_a = evaluate_cached(&q, &e, &a, &mut ca2);
        let alone_b = evaluate_cached(&q, &e, &b, &mut cb2);
        assert_eq!(got, vec![alone_a, alone_b]);
        assert_eq!((got[0].1, got[1].1), (4, 2));
        assert_eq!(ca, ca2);
        assert_eq!(cb, cb2);
    }

    #[test]
    fn cache_evaluates_each_distinct_chromosome_once() {
        struct Count(std::sync::atomic::AtomicUsize);
        impl Problem for Count {
            fn objective(&self, x: &[f64]) -> f64 {
                self.0.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                x[0]
            }
        }
        let enc = paper_encoding();
        let p = Count(std::sync::atomic::AtomicUsize::new(0));
        let mut cache = HashMap::new();
        let (j, n) = evaluate_cached(&p, &enc, &[1, 2, 1, 3, 2], &mut cache);
        assert_eq!(n, 3);
        assert_eq!(j.len(), 5);
        assert_eq!(j[0], j[2]);
        let (_, n2) = evaluate_cached(&p, &enc, &[1, 4], &mut cache);
        assert_eq!(n2, 1);
        assert_eq!(p.0.load(std::sync::atomic::Ordering::SeqCst), 4);
    }
}
