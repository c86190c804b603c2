//! `[[objective]]`: the engineer's own objective, a weighted sum of terms on any quantity
//! ([`crate::config::quantity`]), each minimised or maximised. The file form
//! ([`ObjectiveTable`]), its validated form ([`Goal`], resolved once against the scenario
//! names) and the checks: the values of each table, and the selection rules a `max` term rules
//! out.
//!
//! With `[[objective]]` tables the raw objective is J = sum_k weight_k s_k q_k (s_k = +1 for
//! `min`, -1 for `max`), which can be zero or negative. What the search does with such a J:
//!
//! * roulette selection on `ga.fitness = "inverse"` (f = 1/J) needs J > 0: refused when a term
//!   is `max` (on `[ga]` and on each island of `[[islands.island]]` that runs the GA with
//!   roulette); `ga.fitness = "window"` (f = J_worst - J) takes any sign;
//! * tournament selection, elitism, DE, CMA-ES, the pattern polish, migration and replacement
//!   compare values (or rank them) only, so they take any sign;
//! * the convergence test (`ga.tolerance` over `ga.window`) is relative to the magnitude of the
//!   population's mean `window` generations before, so it works for a negative J; while that
//!   mean is near 0 (terms of both senses cancelling) a relative change is large and the test
//!   does not fire: the generation cap or the evaluation budget stops the run.

use crate::config::error::{invalid, ConfigError};
use crate::config::quantity::Quantity;
use crate::search::ga::{FitnessTransform, Selection};
use crate::search::operators::{Algorithm, Operators};
use serde::{Deserialize, Serialize};

/// `[[objective]]`: one term of the objective. With one or more of these tables the objective
/// is their weighted sum instead of the scenario metrics' (each scenario's `weight` and
/// `metric` and `exposure.weight` then do not count; see docs/problem.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectiveTable {
    /// The quantity the term scores (required): `<scenario>.<metric>`, a bare metric (the
    /// largest over every scenario), a design quantity such as `natural_frequency_2` or
    /// `static_deflection_suspension` (`<scenario>.<quantity>` on that scenario's vehicle), or
    /// `exposure.a_w`, `exposure.a8`, `exposure.points`, `exposure.hours_to_action`,
    /// `exposure.hours_to_limit`.
    pub quantity: String,
    /// The term's weight (default 1; finite, above 0).
    #[serde(default = "default_weight")]
    pub weight: f64,
    /// `min` (default: the term adds weight x quantity) or `max` (it subtracts it).
    #[serde(default)]
    pub sense: Sense,
}

fn default_weight() -> f64 {
    1.0
}

/// Whether a term is minimised or maximised (`objective.sense`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Sense {
    /// Smaller is better (default).
    #[default]
    Min,
    /// Larger is better.
    Max,
}

impl Sense {
    /// The sign of the term in the minimised sum: +1 for `min`, -1 for `max`.
    pub fn sign(self) -> f64 {
        match self {
            Sense::Min => 1.0,
            Sense::Max => -1.0,
        }
    }

    /// The name the config writes.
    pub fn name(self) -> &'static str {
        match self {
            Sense::Min => "min",
            Sense::Max => "max",
        }
    }
}

/// A validated `[[objective]]` term: its quantity resolved against the scenarios.
#[derive(Debug, Clone, PartialEq)]
pub struct Goal {
    /// What the term reads of an evaluated design.
    pub quantity: Quantity,
    /// The quantity's name as the config wrote it (and as result files report it).
    pub name: String,
    /// Minimised or maximised.
    pub sense: Sense,
    /// The weight (finite, above 0).
    pub weight: f64,
}

/// The `[[objective]]` tables, validated and resolved against the config's scenario names
/// (empty without `[[objective]]`).
pub(crate) fn resolve(
    tables: &[ObjectiveTable],
    scenarios: &[String],
) -> Result<Vec<Goal>, ConfigError> {
    tables
        .iter()
        .enumerate()
        .map(|(k, t)| {
            let quantity = Quantity::parse(&t.quantity, scenarios).map_err(|source| {
                ConfigError::Quantity {
                    key: format!("objective[{k}].quantity"),
                    source,
                }
            })?;
            if !(t.weight.is_finite() && t.weight > 0.0) {
                return Err(invalid(
                    format!("objective[{k}].weight"),
                    t.weight,
                    "a finite weight above 0 (a term to maximise takes sense = \"max\")",
                ));
            }
            Ok(Goal {
                quantity,
                name: t.quantity.clone(),
                sense: t.sense,
                weight: t.weight,
            })
        })
        .collect()
}

/// The selection rules a `max` term rules out (part of the search's checks): roulette on
/// `ga.fitness = "inverse"` (f = 1/J needs J > 0). `islands` lists each island's index, its
/// operators and whether an `[[islands.island]]` table sets them (one entry, island 0, without
/// `[islands]`).
pub(crate) fn check_selection(
    tables: &[ObjectiveTable],
    islands: impl IntoIterator<Item = (usize, Operators, bool)>,
) -> Result<(), ConfigError> {
    let Some(k) = tables.iter().position(|t| t.sense == Sense::Max) else {
        return Ok(());
    };
    for (i, o, own) in islands {
        let roulette = o.algorithm == Algorithm::Ga && o.ga.selection == Selection::Roulette;
        if roulette && o.ga.fitness == FitnessTransform::Inverse {
            let island = if own {
                format!(" (island {i})")
            } else {
                String::new()
            };
            return Err(invalid(
                format!("ga.selection{island}"),
                "\"roulette\"",
                format!(
                    "with ga.fitness = \"inverse\" needs J > 0, but objective[{k}] maximises \
                     {}; use ga.fitness = \"window\" or ga.selection = \"tournament\"",
                    tables[k].quantity
                ),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use crate::config::{Config, ConfigError, ValidConfig};

    const PAPER: &str = include_str!("../../../configs/paper.toml");

    /// The paper config with `extra` TOML appended and `sets` applied, validated.
    fn paper(extra: &str, sets: &[&str]) -> Result<ValidConfig, ConfigError> {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        Config::parse_with_sets(&format!("{PAPER}\n{extra}"), "paper.toml", &sets)?.validate()
    }

    const MAX_F2: &str = "[[objective]]\nquantity = \"natural_frequency_2\"\nsense = \"max\"\n";

    /// The search's verdict (its checks run when the encoding is asked for): `Ok` or the error.
    fn search(extra: &str, sets: &[&str]) -> Result<(), String> {
        let cfg = paper(extra, sets).map_err(|e| format!("validate: {e}"))?;
        cfg.encoding().map(|_| ()).map_err(|e| e.to_string())
    }

    /// With a `max` term, roulette on 1/J is refused on `[ga]` and on every island that runs
    /// the GA with roulette; the window transform, tournaments, DE and CMA-ES take it, and so
    /// does roulette on 1/J when every term is `min`.
    #[test]
    fn a_max_term_refuses_roulette_on_the_inverse_fitness_only() {
        let e = search(MAX_F2, &[]).expect_err("roulette on 1/J");
        assert_eq!(
            e,
            "ga.selection = \"roulette\": with ga.fitness = \"inverse\" needs J > 0, but \
             objective[0] maximises natural_frequency_2; use ga.fitness = \"window\" or \
             ga.selection = \"tournament\""
        );
        for ok in [
            &["ga.fitness=\"window\""][..],
            &["ga.selection=\"tournament\""],
            &["ga.algorithm=\"de\""],
            &["ga.algorithm=\"cmaes\""],
            &["ga.preset=\"reliable\""],
        ] {
            assert_eq!(search(MAX_F2, ok), Ok(()), "{ok:?}");
        }
        let min = "[[objective]]\nquantity = \"exposure.a8\"\n";
        assert_eq!(search(min, &[]), Ok(()));
        // Per island: an island that selects by roulette, or runs the GA under a DE [ga].
        let islands = |over: &str| {
            format!("{MAX_F2}[islands]\ncount = 3\n[[islands.island]]\nindex = 1\n{over}\n")
        };
        let e = search(
            &islands("selection = \"roulette\""),
            &["ga.selection=\"tournament\""],
        )
        .expect_err("island 1 roulette");
        assert!(
            e.starts_with("ga.selection (island 1) = \"roulette\""),
            "{e}"
        );
        let e = search(&islands("algorithm = \"ga\""), &["ga.algorithm=\"de\""])
            .expect_err("island 1 runs the GA with the default roulette");
        assert!(
            e.starts_with("ga.selection (island 1) = \"roulette\""),
            "{e}"
        );
        assert_eq!(
            search(&islands("algorithm = \"cmaes\""), &["ga.algorithm=\"de\""]),
            Ok(())
        );
        let e = search(&islands("algorithm = \"cmaes\""), &[]).expect_err("islands 0 and 2");
        assert!(e.starts_with("ga.selection = \"roulette\""), "{e}");
        // `simulate` needs no search: the config itself validates.
        assert!(paper(MAX_F2, &[]).is_ok());
    }

    /// Bad `[[objective]]` tables are refused by key and value, on one line.
    #[test]
    fn bad_objective_tables_are_refused_by_key() {
        let t = |body: &str| format!("[[objective]]\n{body}\n");
        for (body, want) in [
            (
                "quantity = \"bump-99.accel_ratio\"",
                "objective[0].quantity: unknown quantity `bump-99.accel_ratio`; valid: ",
            ),
            ("quantity = \"comfort\"", "unknown quantity `comfort`"),
            (
                "quantity = \"vdv\"\nweight = nan",
                "objective[0].weight = NaN: a finite weight above 0",
            ),
            (
                "quantity = \"vdv\"\nweight = inf",
                "objective[0].weight = inf",
            ),
            (
                "quantity = \"vdv\"\nweight = 0.0",
                "objective[0].weight = 0:",
            ),
            (
                "quantity = \"vdv\"\nweight = -1.0",
                "objective[0].weight = -1:",
            ),
            (
                "quantity = \"vdv\"\nsense = \"maximise\"",
                "unknown variant `maximise`",
            ),
            ("quantity = \"vdv\"\nscale = 1.0", "unknown field `scale`"),
            ("weight = 1.0", "missing field `quantity`"),
        ] {
            let e = paper(&t(body), &[]).expect_err(body);
            let text = format!("{e}");
            let chain = match std::error::Error::source(&e) {
                Some(s) => format!("{text}: {s}"),
                None => text,
            };
            assert!(chain.contains(want), "{body}: {chain}");
            assert!(!chain.contains('\n'), "{body}: one line: {chain}");
        }
        let e = paper(&t("quantity = \"bump-99.accel_ratio\""), &[]).expect_err("unknown");
        let valid = std::error::Error::source(&e).expect("source").to_string();
        assert!(valid.contains("bump-40.accel_ratio") && valid.contains("exposure.a8"));
        // A second table is named by its index.
        let two = format!("{}{}", t("quantity = \"vdv\""), t("quantity = \"x\""));
        assert!(paper(&two, &[])
            .expect_err("second")
            .to_string()
            .starts_with("objective[1].quantity"));
    }

    /// With `[[objective]]` the scenario weights do not count: all of them 0 is no error then
    /// (it is without).
    #[test]
    fn scenario_weights_do_not_count_with_objective_tables() {
        let zero = ["scenario.0.weight=0", "scenario.1.weight=0"];
        assert!(paper("", &zero).is_err());
        let cfg = paper("[[objective]]\nquantity = \"vdv\"\n", &zero).expect("valid");
        assert_eq!(cfg.goals().len(), 1);
        assert_eq!(cfg.goals()[0].weight, 1.0);
        assert_eq!(cfg.goals()[0].sense, super::Sense::Min);
    }

    /// Without `[[objective]]` the canonical form holds no `objective` key, so no existing
    /// config's hash moves; with one, the hash differs.
    #[test]
    fn an_objective_changes_the_hash_and_its_absence_does_not() {
        let plain = paper("", &[]).expect("paper");
        assert!(!plain.to_toml().expect("toml").contains("objective"));
        let with = paper(MAX_F2, &["ga.selection=\"tournament\""]).expect("valid");
        let tournament = paper("", &["ga.selection=\"tournament\""]).expect("valid");
        assert_ne!(with.hash(), tournament.hash());
        let back = ValidConfig::from_toml_str(&with.to_toml().expect("toml")).expect("reads");
        assert_eq!(back.goals(), with.goals());
    }
}
