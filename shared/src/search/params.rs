//! What every algorithm's settings share: the settings common to all of them ([`Common`]:
//! population size, elitism, constraint rule) and the error of a setting out of range
//! ([`GaError`], named by its config key). Each algorithm's own settings are its own struct, in
//! its own module, checked there.

use crate::error::BadInput;
use crate::search::score::Constraints;
use serde::{Deserialize, Serialize};

/// A search setting out of range (an operator parameter, the chromosome's layout).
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

impl BadInput for GaError {
    fn is_bad_input(&self) -> bool {
        true
    }
}

/// The error of `key = value`, which must satisfy `reason`.
pub(crate) fn invalid(key: &str, value: impl std::fmt::Display, reason: &str) -> GaError {
    GaError::Invalid {
        key: key.to_string(),
        value: value.to_string(),
        reason: reason.to_string(),
    }
}

/// The settings of a population that every algorithm has.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Common {
    /// Population size.
    pub population: usize,
    /// The best `elitism` individuals are copied unchanged into the next generation (the GA).
    pub elitism: usize,
    /// How designs compare (penalty or Deb's feasibility rules).
    pub constraints: Constraints,
}

impl Common {
    /// The seed's: a population of 100, no elitism, the penalty rule.
    pub fn paper() -> Common {
        Common {
            population: 100,
            elitism: 0,
            constraints: Constraints::Penalty,
        }
    }

    /// The population size is in 2..=1000000.
    pub fn check_size(&self) -> Result<(), GaError> {
        if self.population < 2 {
            return Err(invalid("ga.population", self.population, "at least 2"));
        }
        if self.population > 1_000_000 {
            return Err(invalid("ga.population", self.population, "at most 1000000"));
        }
        Ok(())
    }

    /// Elitism keeps fewer members than the population has.
    pub fn check_elitism(&self) -> Result<(), GaError> {
        if self.elitism >= self.population {
            return Err(invalid(
                "ga.elitism",
                self.elitism,
                "must be below ga.population",
            ));
        }
        Ok(())
    }
}
