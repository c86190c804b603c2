//! The constraints of an evaluated design: the shorthand `[constraints]` (the seed's two
//! maxima, eq. 7-8) and every `[[constraint]]`, their total relative violation (what the
//! penalty multiplies by rho and Deb's rules compare), whether the design is feasible, and the
//! listing `result.json` and `simulate` give of each constraint.
//!
//! The violations sum in order: the shorthand's tyre deflection, its suspension travel (each
//! `max(0, g / limit - 1)`, the seed's float operations), then each `[[constraint]]` in config
//! order (`max(0, (g - max) / scale)` and `max(0, (min - g) / scale)`), so a config without
//! `[[constraint]]` sums exactly what it always did.

use crate::config::constraint::QuantityConstraint;
use crate::config::Constraints;
use crate::objective::quantities::Reader;
use crate::objective::ScenarioResult;
use serde::{Deserialize, Serialize};

/// A constraint's relative margin below which it binds: within 1% of its bound.
pub const BINDS_BELOW: f64 = 0.01;

/// One constraint of an evaluated design, as results list it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConstraintStatus {
    /// The quantity's name (the shorthand's: `max_tyre_deflection`, `max_suspension_travel`).
    pub quantity: String,
    /// Its value for the design.
    pub value: f64,
    /// The lower bound, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min: Option<f64>,
    /// The upper bound, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max: Option<f64>,
    /// Distance to the nearest bound, in the quantity's unit; negative when violated.
    pub margin: f64,
    /// `margin` over that bound's scale.
    pub relative_margin: f64,
    /// Whether the value is within the bounds.
    pub satisfied: bool,
    /// Whether the constraint decides the design: violated, or a relative margin below 1%.
    pub binds: bool,
}

impl ConstraintStatus {
    /// The status of `value` against `min` and `max`, each with the scale its violation is
    /// divided by.
    fn of(
        quantity: String,
        value: f64,
        min: Option<(f64, f64)>,
        max: Option<(f64, f64)>,
    ) -> ConstraintStatus {
        let margins = [
            min.map(|(b, s)| (value - b, s)),
            max.map(|(b, s)| (b - value, s)),
        ];
        let (margin, scale) = margins
            .into_iter()
            .flatten()
            .reduce(|a, b| if b.0 < a.0 { b } else { a })
            .unwrap_or((f64::INFINITY, 1.0));
        let relative_margin = margin / scale;
        let satisfied = min.is_none_or(|(b, _)| value >= b) && max.is_none_or(|(b, _)| value <= b);
        ConstraintStatus {
            quantity,
            value,
            min: min.map(|m| m.0),
            max: max.map(|m| m.0),
            margin,
            relative_margin,
            satisfied,
            binds: !satisfied || relative_margin.is_nan() || relative_margin < BINDS_BELOW,
        }
    }
}

/// What the constraints make of one design.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    /// The total relative violation (before the rule that a violation is never below
    /// `f64::MIN_POSITIVE`).
    pub violation: f64,
    /// Whether every constraint holds.
    pub feasible: bool,
    /// Every constraint's status: the shorthand's first, then each `[[constraint]]`.
    pub listing: Vec<ConstraintStatus>,
    /// The first `[[constraint]]` whose quantity is NaN, as a reason naming it.
    pub failure: Option<String>,
}

impl Verdict {
    /// The verdict on a design with scenario results `scenarios`; `reader` gives its
    /// quantities, and is only asked for when the config has a `[[constraint]]`.
    pub fn of<'a>(
        shorthand: &Constraints,
        tables: &[QuantityConstraint],
        scenarios: &[ScenarioResult],
        reader: impl FnOnce() -> Reader<'a>,
    ) -> Verdict {
        let mut v = Verdict {
            violation: 0.0,
            feasible: true,
            listing: Vec::with_capacity(2 + tables.len()),
            failure: None,
        };
        v.shorthand(shorthand, scenarios);
        if !tables.is_empty() {
            v.tables(tables, &reader());
        }
        v
    }

    /// The seed's two maxima over the scenarios, with today's float operations.
    fn shorthand(&mut self, c: &Constraints, scenarios: &[ScenarioResult]) {
        let worst = |f: fn(&ScenarioResult) -> f64| scenarios.iter().map(f).fold(0.0, f64::max);
        for (on, name, limit, g) in [
            (
                c.tyre_deflection,
                "max_tyre_deflection",
                c.max_tyre_deflection,
                worst(|r| r.metrics.max_tyre_deflection),
            ),
            (
                c.suspension_travel,
                "max_suspension_travel",
                c.max_suspension_travel,
                worst(|r| r.metrics.max_suspension_travel),
            ),
        ] {
            if on {
                self.violation += (g / limit - 1.0).max(0.0);
                self.feasible &= g <= limit;
                self.listing.push(ConstraintStatus::of(
                    name.into(),
                    g,
                    None,
                    Some((limit, limit)),
                ));
            }
        }
    }

    /// Every `[[constraint]]`, in config order.
    fn tables(&mut self, tables: &[QuantityConstraint], reader: &Reader<'_>) {
        for k in tables {
            let g = reader.value(&k.quantity);
            if g.is_nan() && self.failure.is_none() {
                self.failure = Some(format!("constraint `{}` is {g}", k.name));
            }
            let max = k.max.map(|b| (b, k.scale_of(b)));
            let min = k.min.map(|b| (b, k.scale_of(b)));
            if let Some((b, s)) = max {
                self.violation += ((g - b) / s).max(0.0);
                self.feasible &= g <= b;
            }
            if let Some((b, s)) = min {
                self.violation += ((b - g) / s).max(0.0);
                self.feasible &= g >= b;
            }
            self.listing
                .push(ConstraintStatus::of(k.name.clone(), g, min, max));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::objective::{Evaluation, Objective};
    use crate::physics::model::Params;
    use crate::search::score::{self, Score};

    fn paper(sets: &[&str]) -> Objective {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let cfg = Config::parse_with_sets(
            include_str!("../../../configs/paper.toml"),
            "paper.toml",
            &sets,
        )
        .expect("paper config parses")
        .validate()
        .expect("paper config validates");
        Objective::new(&cfg).expect("objective")
    }

    fn initial(o: &Objective) -> Evaluation {
        o.evaluate(&o.config().params())
    }

    /// A max, a min, both, and an explicit scale: the margin to the nearest bound, its relative
    /// form, and binding within 1% of a bound or beyond it.
    #[test]
    fn a_status_measures_the_margin_to_the_nearest_bound() {
        let s = |v, min, max| ConstraintStatus::of("q".into(), v, min, max);
        let c = s(0.9, None, Some((1.0, 1.0)));
        assert_eq!(
            (c.margin, c.relative_margin),
            (1.0 - 0.9, (1.0 - 0.9) / 1.0)
        );
        assert!(c.satisfied && !c.binds);
        let c = s(0.995, None, Some((1.0, 1.0)));
        assert!(c.satisfied && c.binds, "within 1%: {c:?}");
        let c = s(1.2, None, Some((1.0, 1.0)));
        assert!(!c.satisfied && c.binds && c.margin < 0.0);
        let c = s(1.4, Some((1.5, 1.5)), None);
        assert_eq!(c.margin, 1.4 - 1.5);
        assert!(!c.satisfied && c.binds);
        assert_eq!((c.min, c.max), (Some(1.5), None));
        // Both bounds: the nearer one counts, with its own scale.
        let c = s(1.9, Some((1.0, 0.5)), Some((2.0, 4.0)));
        assert_eq!(c.margin, 2.0 - 1.9);
        assert_eq!(c.relative_margin, (2.0 - 1.9) / 4.0);
        assert!(c.satisfied && !c.binds);
        let c = s(1.0, Some((1.0, 0.5)), Some((2.0, 4.0)));
        assert_eq!((c.margin, c.satisfied, c.binds), (0.0, true, true));
        // A scale of 100 makes a margin of 0.5 a relative margin of 0.5%: it binds.
        let c = s(99.5, None, Some((100.0, 100.0)));
        assert!(c.binds && c.relative_margin == 0.005);
        let c = s(f64::NAN, None, Some((1.0, 1.0)));
        assert!(!c.satisfied && c.binds);
    }

    /// The shorthand alone, with or without a `[[constraint]]` that holds: the same bits, and
    /// those of the seed's formula rho sum max(0, g / limit - 1).
    #[test]
    fn the_shorthand_keeps_its_bits() {
        let sets = [
            "constraints.max_tyre_deflection=0.03",
            "constraints.max_suspension_travel=0.01",
        ];
        let plain = initial(&paper(&sets));
        let table =
            "constraint=[{quantity=\"vdv\", max=1e6}, {quantity=\"natural_frequency_1\", min=0.1}]";
        let with = initial(&paper(&[sets[0], sets[1], table]));
        let worst = |f: fn(&crate::physics::metrics::Metrics) -> f64| {
            plain
                .scenarios
                .iter()
                .map(|r| f(&r.metrics))
                .fold(0.0, f64::max)
        };
        let mut violation = 0.0;
        violation += (worst(|m| m.max_tyre_deflection) / 0.03 - 1.0).max(0.0);
        violation += (worst(|m| m.max_suspension_travel) / 0.01 - 1.0).max(0.0);
        assert!(!plain.feasible && violation > 0.0);
        assert_eq!(plain.violation.to_bits(), violation.to_bits());
        assert_eq!(
            plain.objective.penalty.to_bits(),
            (10.0 * violation).to_bits()
        );
        assert_eq!(with.objective, plain.objective);
        assert_eq!(with.violation.to_bits(), plain.violation.to_bits());
        assert_eq!(with.feasible, plain.feasible);
        assert_eq!(with.constraints[..2], plain.constraints[..]);
        assert_eq!(plain.constraints.len(), 2);
        assert_eq!(plain.constraints[0].quantity, "max_tyre_deflection");
        assert_eq!(plain.constraints[1].max, Some(0.01));
        assert!(with.constraints[2..]
            .iter()
            .all(|c| c.satisfied && !c.binds));
    }

    /// A `[[constraint]]` on the bare metric in place of the shorthand's travel: the same
    /// feasibility and listing; the violation (g - max) / max is the shorthand's g / max - 1 to
    /// the bit for a power-of-two limit (both exact), and within 2 ulps otherwise.
    #[test]
    fn a_table_in_place_of_the_shorthand_gives_its_verdict() {
        for (limit, ulps) in [(0.0078125, 0), (0.01, 2), (0.125, 0)] {
            let short = format!("constraints.max_suspension_travel={limit}");
            let table = format!("constraint=[{{quantity=\"max_suspension_travel\", max={limit}}}]");
            let a = initial(&paper(&[&short]));
            let b = initial(&paper(&["constraints.suspension_travel=false", &table]));
            assert_eq!(a.feasible, b.feasible, "{limit}");
            assert_eq!(a.constraints, b.constraints, "{limit}");
            let d = (a.violation.to_bits() as i64 - b.violation.to_bits() as i64).abs();
            assert!(d <= ulps, "{limit}: {} vs {}", a.violation, b.violation);
            if limit < 0.0128 {
                assert!(!a.feasible && a.violation > 0.1, "{limit}: {}", a.violation);
            } else {
                assert!(a.feasible && a.violation == 0.0 && b.violation == 0.0);
            }
        }
    }

    /// A design-level constraint: the seed's initial design sags (250 + 80) g / 25000 =
    /// 0.1295 m, so `static_deflection_suspension <= 0.1` makes it infeasible with the relative
    /// violation (0.1295 - 0.1) / 0.1 and the penalty rho times it; a stiffer spring meets it.
    #[test]
    fn a_sag_limit_makes_the_initial_design_infeasible() {
        let o = paper(&["constraint=[{quantity=\"static_deflection_suspension\", max=0.1}]"]);
        let e = initial(&o);
        let sag = (250.0 + 80.0) * crate::physics::model::G / 25000.0;
        let want = (sag - 0.1) / 0.1;
        assert!((want - 0.2949).abs() < 1e-3, "{want}");
        assert!(!e.feasible);
        assert_eq!(e.violation.to_bits(), want.to_bits());
        assert_eq!(e.objective.penalty.to_bits(), (10.0 * want).to_bits());
        let c = &e.constraints[2];
        assert_eq!(
            (c.quantity.as_str(), c.value),
            ("static_deflection_suspension", sag)
        );
        assert_eq!(c.margin, 0.1 - sag);
        assert!(!c.satisfied && c.binds);
        assert!(e.constraints[..2].iter().all(|c| c.satisfied));
        let stiff = o.evaluate(&Params {
            ksp: 34e3,
            ..o.config().params()
        });
        assert!(
            stiff.feasible && stiff.violation == 0.0,
            "{:?}",
            stiff.constraints
        );
    }

    /// Deb's rules rank by a `[[constraint]]`: without a penalty (rho = 0) the soft infeasible
    /// design has the lower value, yet a feasible design beats it, and of two infeasible ones
    /// the lesser violation wins.
    #[test]
    fn debs_rules_rank_by_every_constraint() {
        let o = paper(&[
            "constraints.rho=0",
            "constraint=[{quantity=\"static_deflection_suspension\", max=0.1}]",
        ]);
        let at = |ksp: f64| {
            o.evaluate(&Params {
                ksp,
                ..o.config().params()
            })
        };
        let (soft, softer, stiff) = (at(25e3), at(20e3), at(34e3));
        let score = |e: &Evaluation| Score {
            value: e.objective.value,
            violation: e.violation,
        };
        assert!(!soft.feasible && !softer.feasible && stiff.feasible);
        assert!(softer.violation > soft.violation);
        assert!(
            soft.objective.value < stiff.objective.value,
            "softer rides better"
        );
        let (feas, pen) = (score::Constraints::Feasibility, score::Constraints::Penalty);
        assert!(score::less(score(&soft), score(&stiff), pen));
        assert!(score::less(score(&stiff), score(&soft), feas));
        assert!(score::less(score(&soft), score(&softer), feas));
    }

    /// A `[[constraint]]` whose quantity is NaN fails the design, naming the constraint.
    #[test]
    fn a_nan_quantity_is_a_failure() {
        let o = paper(&["constraint=[{quantity=\"bump-40.vdv\", max=1}]"]);
        let p = o.config().params();
        let mut e = initial(&o);
        e.scenarios[1].metrics.vdv = f64::NAN;
        let cfg = o.config();
        let v = Verdict::of(
            cfg.constraints(),
            cfg.quantity_constraints(),
            &e.scenarios,
            || o.reader(&p, &e.scenarios, &e.exposure),
        );
        assert_eq!(
            v.failure.as_deref(),
            Some("constraint `bump-40.vdv` is NaN")
        );
        assert!(!v.feasible && !v.listing[2].satisfied);
    }
}
