//! `[[constraint]]`: a bound on any quantity of a design (a scenario's metric, the design's own
//! sag, frequencies and damping ratios, the exposure), as the file writes it and validated
//! against the config's scenarios into a [`QuantityConstraint`].
//!
//! Rules beyond the types: a table gives `max`, `min` or both, each finite, `min <= max`; the
//! optional `scale` is positive and finite; a bound of 0 needs a `scale` (the relative violation
//! is divided by it); and a bare metric (the largest over every scenario) takes only a `max`:
//! a `min` on the largest would hold when one scenario meets it, so a lower bound names each
//! scenario (`<scenario>.<metric>`).

use crate::config::error::{invalid, ConfigError};
use crate::config::quantity::{Quantity, METRICS};
use crate::config::range::finite;
use serde::{Deserialize, Serialize};

/// `[[constraint]]`: a bound on one quantity that every design must meet (see the guide's
/// page `docs/problem.md` for the names). A design outside the bounds is infeasible, and its
/// relative violation, (value - max) / scale or (min - value) / scale, adds to the penalty's
/// sum (times `constraints.rho`) and to what Deb's rules compare (`ga.constraints =
/// "feasibility"`). Give `max`, `min` or both.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConstraintTable {
    /// The quantity bounded (required): `<scenario>.<metric>` (`"class-e-100.wk_rms"`), a bare
    /// metric (the largest over every scenario; `max` only), a design quantity
    /// (`static_deflection_suspension`, `static_deflection_seat`, `natural_frequency_1` to
    /// `_3`, `damping_ratio_1` to `_3`, on `[vehicle]`, or `<scenario>.<quantity>` on that
    /// scenario's vehicle) or `exposure.a_w`, `exposure.a8`, `exposure.points`,
    /// `exposure.hours_to_action`, `exposure.hours_to_limit`.
    pub quantity: String,
    /// Lowest allowed value, in the quantity's unit (finite; at most `max`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min: Option<f64>,
    /// Highest allowed value, in the quantity's unit (finite).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max: Option<f64>,
    /// What a violation is divided by, in the quantity's unit (above 0, finite; default the
    /// violated bound's magnitude, so required when a bound is 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale: Option<f64>,
}

/// A validated `[[constraint]]`: its quantity resolved, its bounds checked.
#[derive(Debug, Clone, PartialEq)]
pub struct QuantityConstraint {
    /// The quantity's name as the config gives it (what results list it by).
    pub name: String,
    /// The quantity, resolved against the config's scenarios.
    pub quantity: Quantity,
    /// Lowest allowed value.
    pub min: Option<f64>,
    /// Highest allowed value.
    pub max: Option<f64>,
    /// The explicit scale, if given.
    pub scale: Option<f64>,
}

impl QuantityConstraint {
    /// What a violation of `bound` is divided by: the explicit scale, else |bound|.
    pub fn scale_of(&self, bound: f64) -> f64 {
        self.scale.unwrap_or(bound.abs())
    }
}

/// Every `[[constraint]]` table, validated, in config order, against the config's scenario
/// names (part of [`crate::config::Config::validate`], after the scenarios are checked).
pub(crate) fn validate_all(
    tables: &[ConstraintTable],
    scenarios: &[String],
) -> Result<Vec<QuantityConstraint>, ConfigError> {
    tables
        .iter()
        .enumerate()
        .map(|(i, t)| t.validate(i, scenarios))
        .collect()
}

impl ConstraintTable {
    /// The validated form of table `i`, against the config's scenario names.
    fn validate(&self, i: usize, scenarios: &[String]) -> Result<QuantityConstraint, ConfigError> {
        let key = |k: &str| format!("constraint[{i}].{k}");
        let quantity =
            Quantity::parse(&self.quantity, scenarios).map_err(|source| ConfigError::Quantity {
                key: key("quantity"),
                source,
            })?;
        for (k, v) in [("min", self.min), ("max", self.max), ("scale", self.scale)] {
            if let Some(v) = v {
                finite(&key(k), v)?;
            }
        }
        self.check_bounds(i, quantity, scenarios)?;
        Ok(QuantityConstraint {
            name: self.quantity.clone(),
            quantity,
            min: self.min,
            max: self.max,
            scale: self.scale,
        })
    }

    /// The bounds of table `i` (finite already): at least one, ordered, a usable scale, and no
    /// `min` on a bare metric.
    fn check_bounds(
        &self,
        i: usize,
        quantity: Quantity,
        scenarios: &[String],
    ) -> Result<(), ConfigError> {
        let key = |k: &str| format!("constraint[{i}].{k}");
        let (min, max) = (self.min, self.max);
        if min.is_none() && max.is_none() {
            return Err(invalid(
                key("quantity"),
                format!("{:?}", self.quantity),
                "a [[constraint]] needs a max, a min or both",
            ));
        }
        if let (Some(lo), Some(hi)) = (min, max) {
            if lo > hi {
                return Err(invalid(
                    key("min"),
                    lo,
                    format!("must not exceed constraint[{i}].max = {hi}"),
                ));
            }
        }
        match self.scale {
            Some(s) if s <= 0.0 => {
                return Err(invalid(
                    key("scale"),
                    s,
                    "must be above 0 (in the quantity's unit)",
                ))
            }
            Some(_) => {}
            None => {
                for (k, b) in [("min", min), ("max", max)] {
                    if b == Some(0.0) {
                        return Err(invalid(
                            key(k),
                            0,
                            format!(
                                "a bound of 0 needs constraint[{i}].scale (the relative \
                                 violation is divided by the bound's magnitude otherwise)"
                            ),
                        ));
                    }
                }
            }
        }
        if let (
            Some(lo),
            Quantity::Metric {
                scenario: None,
                metric,
            },
        ) = (min, quantity)
        {
            let first = scenarios
                .first()
                .map(String::as_str)
                .unwrap_or("<scenario>");
            return Err(invalid(
                key("min"),
                lo,
                format!(
                    "`{}` is the largest over every scenario, so a min would bound only the \
                     largest; bound each scenario's (`{first}.{}`) instead",
                    METRICS[metric], METRICS[metric]
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    fn validate(sets: &[&str]) -> Result<Vec<QuantityConstraint>, ConfigError> {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let cfg = Config::parse_with_sets(
            include_str!("../../../configs/paper.toml"),
            "paper.toml",
            &sets,
        )?;
        cfg.validate().map(|v| v.quantity_constraints().to_vec())
    }

    /// Valid tables resolve their quantity and keep their bounds; the default scale is the
    /// bound's magnitude.
    #[test]
    fn valid_tables_resolve_in_config_order() {
        let list = validate(
            &["constraint=[{quantity=\"natural_frequency_2\", min=1.5}, \
             {quantity=\"bump-40.max_suspension_travel\", min=0.01, max=0.1, scale=0.05}]"],
        )
        .expect("valid");
        assert_eq!(list.len(), 2);
        assert_eq!(list[0].name, "natural_frequency_2");
        assert_eq!((list[0].min, list[0].max), (Some(1.5), None));
        assert_eq!(list[0].scale_of(-1.5), 1.5);
        assert_eq!(list[1].scale_of(0.1), 0.05);
        assert_eq!(
            list[1].quantity,
            Quantity::Metric {
                scenario: Some(1),
                metric: 8
            }
        );
    }

    /// Every refused table names its key and value.
    #[test]
    fn bad_tables_name_the_key_and_the_value() {
        for (table, needles) in [
            (
                "{quantity=\"nope\", max=1}",
                &["constraint[0].quantity", "nope", "valid: "][..],
            ),
            (
                "{quantity=\"bump-99.vdv\", max=1}",
                &["constraint[0].quantity", "bump-99.vdv"],
            ),
            (
                "{quantity=\"vdv\"}",
                &["constraint[0].quantity", "needs a max, a min or both"],
            ),
            (
                "{quantity=\"vdv\", max=1, min=2}",
                &["constraint[0].min = 2", "max = 1"],
            ),
            (
                "{quantity=\"vdv\", max=nan}",
                &["constraint[0].max = NaN", "finite"],
            ),
            (
                "{quantity=\"vdv\", max=inf}",
                &["constraint[0].max = inf", "finite"],
            ),
            (
                "{quantity=\"vdv\", max=1, scale=-inf}",
                &["constraint[0].scale = -inf"],
            ),
            (
                "{quantity=\"vdv\", max=1, scale=0}",
                &["constraint[0].scale = 0", "above 0"],
            ),
            (
                "{quantity=\"exposure.a8\", max=0}",
                &["constraint[0].max = 0", "scale"],
            ),
            (
                "{quantity=\"vdv\", min=0.1}",
                &["constraint[0].min = 0.1", "bump-27.vdv"],
            ),
            ("{quantity=\"vdv\", maxx=1}", &["unknown field", "maxx"]),
        ] {
            let set = format!("constraint=[{table}]");
            let e = validate(&[&set]).expect_err(table).to_string();
            let e = match validate(&[&set]) {
                Err(ConfigError::Quantity { source, .. }) => format!("{e}: {source}"),
                _ => e,
            };
            for n in needles {
                assert!(e.contains(n), "{table}: {e} lacks {n}");
            }
            assert!(!e.contains('\n'), "{table}: one line: {e}");
        }
        assert!(validate(&["constraint=[{quantity=\"exposure.a8\", max=0, scale=1}]"]).is_ok());
    }
}
