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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    const PAPER: &str = include_str!("../../../configs/paper.toml");

    /// The paper's objective with `extra` TOML appended and `sets` applied.
    fn paper(extra: &str, sets: &[&str]) -> Objective {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let cfg = Config::parse_with_sets(&format!("{PAPER}\n{extra}"), "paper.toml", &sets)
            .expect("parses")
            .validate()
            .expect("validates");
        Objective::new(&cfg).expect("objective")
    }

    /// Designs of the paper's box: the initial one, the seed's optimum, a soft corner.
    fn designs(o: &Objective) -> Vec<Params> {
        let p = o.config().params();
        let mut v = vec![p];
        for (ksp, csp, kse, cse) in [(34e3, 2100.0, 3e3, 1000.0), (10e3, 1800.0, 3e3, 3e3)] {
            v.push(Params {
                ksp,
                csp,
                kse,
                cse,
                ..p
            });
        }
        v
    }

    /// J of a `min` and a `max` term is the weighted difference of the two quantities, the
    /// exposure weight is 1, and each term reports its quantity's value.
    #[test]
    fn raw_j_adds_min_terms_and_subtracts_max_terms() {
        let o = paper(
            "[[objective]]\nquantity = \"bump-27.accel_ratio\"\nweight = 2.0\n\
             [[objective]]\nquantity = \"natural_frequency_2\"\nweight = 0.5\nsense = \"max\"\n",
            &[],
        );
        for p in designs(&o) {
            let e = o.evaluate(&p);
            let a = e.scenarios[0].metrics.accel_ratio;
            let f2 = o.model(&p).natural_frequencies()[1];
            assert_eq!(e.objective.raw, 2.0 * a - 0.5 * f2);
            assert!(e.objective.raw < 0.0, "f2 {f2} Hz outweighs 2 x {a}");
            assert_eq!(e.objective.exposure_weight, 1.0);
            let got: Vec<(&str, Sense, f64, f64)> = e
                .objectives
                .iter()
                .map(|t| (t.quantity.as_str(), t.sense, t.weight, t.value))
                .collect();
            assert_eq!(
                got,
                [
                    ("bump-27.accel_ratio", Sense::Min, 2.0, a),
                    ("natural_frequency_2", Sense::Max, 0.5, f2)
                ]
            );
        }
    }

    /// A penalty makes a design worse whatever the sign of J: value = J + |J| pen, and for
    /// J >= 0 the seed's J (1 + pen).
    #[test]
    fn a_penalty_makes_positive_and_negative_j_worse() {
        let term = Term {
            quantity: "vdv".into(),
            sense: Sense::Min,
            weight: 1.0,
            value: 0.0,
        };
        for raw in [2.5, 0.1, -0.1, -2.5] {
            let g = Goals {
                raw,
                exposure_weight: 1.0,
                terms: vec![term.clone()],
            };
            assert_eq!(g.value(0.0), raw);
            for pen in [0.01, 0.5, 1.0, 3.0] {
                assert!(g.value(pen) > g.value(0.0), "J {raw} pen {pen}");
                assert!(g.value(2.0 * pen) > g.value(pen), "J {raw} pen {pen}");
                assert!((g.value(pen) - (raw + raw.abs() * pen)).abs() < 1e-15);
            }
        }
        // On the model: the maximised frequency with a tyre limit every design breaks.
        let o = paper(
            "[[objective]]\nquantity = \"natural_frequency_2\"\nsense = \"max\"\n",
            &["constraints.max_tyre_deflection=0.005"],
        );
        for p in designs(&o) {
            let e = o.evaluate(&p);
            assert!(!e.feasible && e.objective.penalty > 0.0);
            assert!(e.objective.raw < 0.0);
            assert!(e.objective.value > e.objective.raw, "{:?}", e.objective);
            assert_eq!(
                e.objective.value,
                e.objective.raw * (1.0 - e.objective.penalty)
            );
        }
    }

    /// An `[[objective]]` list restating the paper's sum (each bump's accel_ratio, weight 1)
    /// scores every design bit for bit as the paper's objective does with the exposure weight
    /// off (the terms add the same numbers in the same order), feasible or not.
    #[test]
    fn restating_the_paper_sum_gives_the_same_bits() {
        let restated = "[[objective]]\nquantity = \"bump-27.accel_ratio\"\n\
                        [[objective]]\nquantity = \"bump-40.accel_ratio\"\n";
        for limit in ["0.051", "0.01"] {
            let tyre = format!("constraints.max_tyre_deflection={limit}");
            let sets = ["exposure.weight=false", tyre.as_str()];
            let (seed, own) = (paper("", &sets), paper(restated, &sets));
            for p in designs(&seed) {
                let (a, b) = (seed.evaluate(&p), own.evaluate(&p));
                assert_eq!(a.objective.raw.to_bits(), b.objective.raw.to_bits());
                assert_eq!(a.objective.value.to_bits(), b.objective.value.to_bits());
                assert_eq!(a.objective.penalty, b.objective.penalty);
                assert_eq!((a.feasible, a.violation), (b.feasible, b.violation));
                assert!(a.objectives.is_empty() && b.objectives.len() == 2);
            }
        }
    }

    /// Without `[[objective]]` the value is the seed's composition J w (1 + pen) of the
    /// weighted scenario sum, bit for bit, with the exposure weight on.
    #[test]
    fn without_objective_tables_the_value_is_the_seeds() {
        for sets in [
            &[][..],
            &["constraints.max_tyre_deflection=0.01"],
            &[
                "exposure.standard=\"directive\"",
                "exposure.hours=24",
                "scenario.1.weight=0.5",
                "scenario.1.metric=\"wk_rms\"",
            ],
        ] {
            let o = paper("", sets);
            for p in designs(&o) {
                let e = o.evaluate(&p);
                let m = (&e.scenarios[0].metrics, &e.scenarios[1].metrics);
                let w1 = o.scenarios()[1].weight;
                let raw = 1.0 * m.0.accel_ratio + w1 * metric_value(m.1, o.scenarios()[1].metric);
                let w = exposure::weight(&e.exposure);
                let value = raw * w * (1.0 + e.objective.penalty);
                assert_eq!(e.objective.raw.to_bits(), raw.to_bits(), "{sets:?}");
                assert_eq!(e.objective.exposure_weight, w, "{sets:?}");
                assert_eq!(e.objective.value.to_bits(), value.to_bits(), "{sets:?}");
                assert!(e.objectives.is_empty());
            }
        }
    }
}
