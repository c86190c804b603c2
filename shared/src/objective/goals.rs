//! What a design's performance makes of the objective: the raw value J, the exposure weight w,
//! the `[[objective]]` terms, and how the constraint penalty composes with them.
//!
//! Without `[[objective]]` (the seed's objective):
//!
//! ```text
//! J     = sum_s weight_s * metric_s
//! w     = max(1, P / P_action)        (1 with exposure.weight = false)
//! value = J * w * (1 + pen)
//! ```
//!
//! With `[[objective]]` terms (quantity q_k, weight_k, s_k = +1 for `min`, -1 for `max`):
//!
//! ```text
//! J     = sum_k weight_k * s_k * q_k  (in config order)
//! w     = 1                           (the exposure is a term or a constraint instead)
//! value = J * (1 + pen)   for J >= 0
//!         J * (1 - pen)   for J <  0
//! ```
//!
//! that is value = J + |J| pen in both cases: a penalty never makes a design better, whatever
//! the sign of J, and for J >= 0 the value is the seed's composition. The penalty is relative
//! to |J|, so it fades where J is near 0; Deb's rules (`ga.constraints = "feasibility"`) do not
//! depend on J's scale.

use crate::config::goal::{Goal, Sense};
use crate::objective::quantities::Reader;
use crate::objective::{metric_value, Objective, ScenarioResult};
use crate::physics::exposure::{self, Exposure};
use crate::physics::model::Params;
use serde::{Deserialize, Serialize};

/// One `[[objective]]` term of an evaluated design, as `result.json` reports it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Term {
    /// The quantity's name.
    pub quantity: String,
    /// `min` or `max`.
    pub sense: Sense,
    /// The term's weight.
    pub weight: f64,
    /// The quantity's value for the design (in its unit; not weighted).
    pub value: f64,
}

/// The design-dependent part of the objective before the penalty.
#[derive(Debug, Clone, PartialEq)]
pub struct Goals {
    /// J: the weighted sum of the scenario metrics, or of the `[[objective]]` terms.
    pub raw: f64,
    /// w: the exposure weight of the seed's objective (1 with `[[objective]]`).
    pub exposure_weight: f64,
    /// The `[[objective]]` terms (empty: the seed's objective).
    pub terms: Vec<Term>,
}

impl Goals {
    /// The value the search minimises, given the penalty rho * sum of relative violations
    /// (see the module documentation).
    pub fn value(&self, penalty: f64) -> f64 {
        if self.terms.is_empty() {
            self.raw * self.exposure_weight * (1.0 + penalty)
        } else if self.raw >= 0.0 {
            self.raw * (1.0 + penalty)
        } else {
            self.raw * (1.0 - penalty)
        }
    }

    /// The `[[objective]]` terms of a design whose quantities `reader` reads.
    pub fn of_terms(goals: &[Goal], reader: &Reader<'_>) -> Goals {
        let terms: Vec<Term> = goals
            .iter()
            .map(|g| Term {
                quantity: g.name.clone(),
                sense: g.sense,
                weight: g.weight,
                value: reader.value(&g.quantity),
            })
            .collect();
        Goals {
            raw: terms
                .iter()
                .map(|t| t.weight * t.sense.sign() * t.value)
                .sum(),
            exposure_weight: 1.0,
            terms,
        }
    }
}

impl Objective {
    /// The raw objective, exposure weight and terms of design `p` from its scenario results
    /// and exposure: the seed's weighted sum of scenario metrics, or the config's
    /// `[[objective]]` terms when it has any.
    pub(crate) fn goals(
        &self,
        p: &Params,
        scenarios: &[ScenarioResult],
        exposure: &Exposure,
    ) -> Goals {
        let goals = self.config().goals();
        if !goals.is_empty() {
            return Goals::of_terms(goals, &self.reader(p, scenarios, exposure));
        }
        let raw: f64 = self
            .scenarios()
            .iter()
            .zip(scenarios)
            .map(|(s, r)| s.weight * metric_value(&r.metrics, s.metric))
            .sum();
        let exposure_weight = if self.config().exposure().weight {
            exposure::weight(exposure)
        } else {
            1.0
        };
        Goals {
            raw,
            exposure_weight,
            terms: Vec::new(),
        }
    }
}
