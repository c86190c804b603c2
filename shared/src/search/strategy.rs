//! The seam between a population and its algorithm: a [`Strategy`] breeds a [`Population`]
//! (initialise, propose a generation's designs, accept their evaluations), takes part in
//! migration (which members leave first, which one an immigrant replaces, how it is placed) and
//! owns its state in the population. The GA (`ga::GaParams`), differential
//! evolution (`de::DeParams`) and CMA-ES
//! (`cmaes::CmaesParams`) implement it; each is its own parameter struct, checked
//! where it is built, and `operators::Operators::strategy` is the one place
//! that picks the running one.
//!
//! # Why the population holds no `Box<dyn Strategy>`
//!
//! A population is what a checkpoint holds and a worker message carries, bincode-encoded: its
//! fields are a byte format that files written before must still resume from. A strategy is
//! therefore split in two: its *parameters* (the settings, from the config, hashed into the
//! run's identity and never written into a checkpoint) are the implementing struct, and its
//! *state* (CMA-ES's distribution; nothing for the GA and DE) is plain numbers in
//! [`Population::strategy`], which the population's serde writes. Serialising a strategy is
//! keeping its state there; restoring is decoding the population and checking the state
//! ([`Strategy::state_fits`]). A `Box<dyn Strategy>` in the population would need a tagged,
//! self-describing encoding (a new byte format) and an allocation per island per message; an
//! enum there would change the bincode layout as well. Determinism needs nothing more: a
//! strategy draws every random number from the population's own stream, serially.
//!
//! # Adding an algorithm
//!
//! A new algorithm (say a multi-objective NSGA-II) is one more module with its parameter struct
//! implementing [`Strategy`]: `breed` (selection by non-domination rank and crowding distance,
//! the GA's variation operators reused), `accept` (the elitist merge of parents and offspring),
//! `ranked` (emigrants by rank, then crowding), `state_fits` (its state in
//! [`Population::strategy`], if it keeps any) and, if it has a convergence test of its own,
//! `converged` (as CMA-ES's step size and DE's spread, in grid steps of `ga.tol_x`). Wiring it in is one variant of
//! `operators::Algorithm`, one field of
//! `operators::Operators` and one arm of its `strategy()`; the GA, DE and
//! CMA-ES modules are not touched. (Several objectives per design would also widen
//! [`Score`]; the population and the migration already compare designs only through the
//! strategy and the constraint rule.)

use crate::search::encoding::{Chromosome, Encoding};
use crate::search::params::{Common, GaError};
use crate::search::population::Population;
use crate::search::score::{self, Constraints, Score};
use crate::search::stop::StopReason;

/// An algorithm that breeds a population, by its parameters (see the module doc).
pub trait Strategy {
    /// The config spelling (`ga.algorithm`).
    fn name(&self) -> &'static str;

    /// Whether these parameters fit a population of `common` on a chromosome of `variables`
    /// fields (the checks that need both; each setting's own range is checked by its struct).
    fn check_fit(&self, common: &Common, variables: usize) -> Result<(), GaError>;

    /// The first population, not yet evaluated: `common.population` uniformly random members
    /// from stream `index` of the run's seed unless the algorithm starts otherwise.
    fn initialise(&self, enc: &Encoding, common: &Common, seed: u64, index: usize) -> Population {
        Population::new(enc, common, seed, index)
    }

    /// Breeds one generation serially from the population's own RNG (which it stores back,
    /// counting the generation) and returns the designs the generation evaluates.
    fn breed(&self, pop: &mut Population, enc: &Encoding, common: &Common) -> Vec<Chromosome>;

    /// Takes the scores of the designs [`Strategy::breed`] returned, in order. By default they
    /// are the new members.
    fn accept(
        &self,
        pop: &mut Population,
        designs: &[Chromosome],
        scores: &[Score],
        mode: Constraints,
    ) {
        let _ = designs;
        pop.set_scores(scores, mode);
    }

    /// The members best first (ties by index): the first are the emigrants of the `best` policy.
    fn ranked(&self, pop: &Population, mode: Constraints) -> Vec<usize> {
        pop.ranked(mode)
    }

    /// The member an immigrant replaces under the `worst` and `worst-if-better` policies.
    fn worst(&self, pop: &Population, mode: Constraints) -> usize {
        score::worst_index(pop.objectives.len(), |i| pop.score(i), mode)
    }

    /// Places an immigrant in member `slot` and offers it as the best ever.
    fn place(&self, pop: &mut Population, slot: usize, c: Chromosome, s: Score, mode: Constraints) {
        pop.put(slot, c, s, mode);
        pop.offer_best(c, s, mode);
    }

    /// This algorithm's own convergence test after a generation (`ga.tol_x`): whether the
    /// search has shrunk to at most `tol_x` grid steps of every variable, and by which measure
    /// (CMA-ES: its step size; DE: its members' spread). `None`: not yet, or no such test (the
    /// GA, whose mutation keeps its population spread).
    fn converged(&self, pop: &Population, enc: &Encoding, tol_x: f64) -> Option<StopReason> {
        let _ = (pop, enc, tol_x);
        None
    }

    /// Whether a restored population's state ([`Population::strategy`]) is one this algorithm
    /// writes for a chromosome of `variables` fields.
    fn state_fits(&self, pop: &Population, variables: usize) -> bool {
        let _ = variables;
        pop.strategy.is_empty()
    }
}
