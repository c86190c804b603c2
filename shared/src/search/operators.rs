//! The settings of one population: what every algorithm shares ([`Common`]), which algorithm
//! breeds it ([`Algorithm`]) and each algorithm's own parameters, and the one place that picks
//! the running algorithm's [`Strategy`] ([`Operators::strategy`]).
//!
//! Every algorithm's parameters are kept and checked whatever algorithm runs: they come from one
//! `[ga]` table whose island overrides may switch the algorithm, and a value no run could use is
//! a mistake even while another algorithm runs.

use crate::error::BadInput;
use crate::search::cmaes::{self, CmaesParams};
use crate::search::de::DeParams;
use crate::search::encoding::Encoding;
use crate::search::ga::GaParams;
use crate::search::params::{Common, GaError};
use crate::search::population::Population;
use crate::search::strategy::Strategy;
use serde::{Deserialize, Serialize};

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
    /// What every algorithm has: population size, elitism, constraint rule.
    pub common: Common,
    /// The algorithm that breeds the population.
    pub algorithm: Algorithm,
    /// The GA's settings.
    pub ga: GaParams,
    /// Differential evolution's settings.
    pub de: DeParams,
    /// CMA-ES's settings.
    pub cmaes: CmaesParams,
}

impl Operators {
    /// The seed's settings: population 100, roulette on 1/J, tail crossover of the last 10
    /// bits at rate 0.25, mutation 0.01 per bit, no elitism (and every other algorithm's
    /// defaults).
    pub fn paper() -> Operators {
        Operators {
            common: Common::paper(),
            algorithm: Algorithm::Ga,
            ga: GaParams::paper(),
            de: DeParams::paper(),
            cmaes: CmaesParams::paper(),
        }
    }

    /// The running algorithm.
    pub fn strategy(&self) -> &dyn Strategy {
        match self.algorithm {
            Algorithm::Ga => &self.ga,
            Algorithm::De => &self.de,
            Algorithm::Cmaes => &self.cmaes,
        }
    }

    /// The population before its first generation (stream `index` of the run's seed).
    pub fn initial(&self, enc: &Encoding, seed: u64, index: usize) -> Population {
        self.strategy().initialise(enc, &self.common, seed, index)
    }

    /// Checks the settings against a chromosome of `bits` bits in `variables` fields: each
    /// setting's range, then whether the running algorithm fits the population and chromosome.
    pub fn validate(&self, bits: u32, variables: usize) -> Result<(), GaError> {
        self.common.check_size()?;
        self.ga.check_rates(bits)?;
        self.common.check_elitism()?;
        self.ga.check_tournament(self.common.population)?;
        self.de.check()?;
        self.cmaes.check()?;
        self.strategy().check_fit(&self.common, variables)
    }
}

/// An algorithm state that fits no algorithm of the run's variables.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "island {island}: a CMA-ES state of {len} numbers, the run's {variables} variables need {need}"
)]
pub struct StateError {
    /// The island.
    pub island: usize,
    /// The state's length.
    pub len: usize,
    /// The run's variables.
    pub variables: usize,
    /// The length CMA-ES's state has for them.
    pub need: usize,
}

impl BadInput for StateError {
    fn is_bad_input(&self) -> bool {
        true
    }
}

/// Checks that a population's algorithm state fits a chromosome of `variables` fields whatever
/// its algorithm (a state from a checkpoint or a message is well formed for *some* number of
/// variables; this is the check against the run's): none (the GA, DE, CMA-ES before its first
/// generation) or CMA-ES's for `variables`.
pub fn check_state(pop: &Population, variables: usize) -> Result<(), StateError> {
    let len = pop.strategy.len();
    if len == 0 || cmaes::variables(len) == Some(variables) {
        Ok(())
    } else {
        Err(StateError {
            island: pop.index,
            len,
            variables,
            need: cmaes::state_len(variables),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::search::encoding::tests::paper_encoding;

    #[test]
    fn a_cmaes_state_must_fit_the_runs_variables() {
        let e = paper_encoding();
        let ops = Operators {
            algorithm: Algorithm::Cmaes,
            ..Operators::paper()
        };
        let mut p = ops.initial(&e, 1, 3);
        assert_eq!(check_state(&p, 4), Ok(()));
        p.strategy = cmaes::init(&[0.5; 4], 0.3);
        assert_eq!(check_state(&p, 4), Ok(()));
        p.strategy = cmaes::init(&[0.5; 3], 0.3);
        let err = check_state(&p, 4)
            .expect_err("3 variables' state")
            .to_string();
        assert!(
            err.contains("island 3") && err.contains("20 numbers") && err.contains("need 30"),
            "{err}"
        );
    }

    /// Each setting out of range is refused by its own key, in the order the config's keys are
    /// checked; the running algorithm's fit is checked last.
    #[test]
    fn each_algorithms_settings_are_checked_whatever_runs() {
        let key = |o: Operators| match o.validate(51, 4) {
            Err(GaError::Invalid { key, .. }) => key,
            Ok(()) => String::new(),
        };
        let p = Operators::paper();
        assert_eq!(key(p), "");
        let mut o = p;
        o.de.f = 0.0;
        assert_eq!(key(o), "ga.de_f");
        o.common.elitism = 100;
        assert_eq!(key(o), "ga.elitism");
        let mut o = p;
        o.cmaes.sigma = 2.0;
        o.algorithm = Algorithm::De;
        assert_eq!(key(o), "ga.cmaes_sigma");
        o.cmaes.sigma = 0.3;
        o.common.population = 3;
        assert_eq!(key(o), "ga.population");
        o.algorithm = Algorithm::Cmaes;
        assert_eq!(key(o), "ga.population");
        o.common.population = 8;
        assert_eq!(key(o), "");
    }
}
