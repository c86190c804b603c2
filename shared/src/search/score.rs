//! What an evaluation gives the search, and how two evaluated designs compare
//! (`ga.constraints`).
//!
//! A design's [`Score`] is its objective value (what `result.json` calls `objective.value`: the
//! penalised J, lower is better) and its total relative constraint violation
//! `sum_i max(0, g_i / limit_i - 1)` over every constraint of the config (0 when feasible). Under `penalty` (the seed's rule, the
//! default) designs compare by the value alone, so the penalty term decides. Under
//! `feasibility` they compare by Deb's rules (K. Deb, "An efficient constraint handling method
//! for genetic algorithms", CMAME 186, 2000): a feasible design beats an infeasible one, two
//! infeasible designs compare by their violation, two feasible ones by their value (which for a
//! feasible design is the unpenalised J). A NaN value or violation ranks below everything. Every
//! selection, elitism, replacement, migration and best-ever choice goes through [`less`] or
//! [`cmp`], so one switch changes the rule everywhere, and under `penalty` each comparison is
//! bit for bit the one the seed's GA made before the switch existed.

use serde::{Deserialize, Serialize};
use std::cmp::Ordering;

/// An evaluated design: objective value and total relative constraint violation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Score {
    /// The objective value (lower is better).
    pub value: f64,
    /// Total relative constraint violation (0 = feasible).
    pub violation: f64,
}

impl Score {
    /// A score with no violation (problems without constraints).
    pub fn of(value: f64) -> Score {
        Score {
            value,
            violation: 0.0,
        }
    }
}

/// How constraint violations rank designs (`ga.constraints`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Constraints {
    /// By the penalised objective value alone (the seed's; default).
    #[default]
    Penalty,
    /// Deb's feasibility rules.
    Feasibility,
}

impl Constraints {
    /// Whether the population has to carry each member's violation.
    pub fn tracks_violation(self) -> bool {
        self == Constraints::Feasibility
    }
}

/// The violation a comparison uses: NaN anywhere ranks as the worst possible violation.
fn effective(s: Score) -> f64 {
    if s.value.is_nan() || s.violation.is_nan() {
        f64::INFINITY
    } else {
        s.violation
    }
}

/// Whether `a` is strictly better than `b` (NaN values worst).
pub fn less(a: Score, b: Score, mode: Constraints) -> bool {
    let by_value = a.value < b.value || (b.value.is_nan() && !a.value.is_nan());
    match mode {
        Constraints::Penalty => by_value,
        Constraints::Feasibility => {
            let (va, vb) = (effective(a), effective(b));
            if va != vb {
                va < vb
            } else {
                by_value
            }
        }
    }
}

/// A total order for sorting (best first); under `penalty` the value's `total_cmp`.
pub fn cmp(a: Score, b: Score, mode: Constraints) -> Ordering {
    match mode {
        Constraints::Penalty => a.value.total_cmp(&b.value),
        Constraints::Feasibility => effective(a)
            .total_cmp(&effective(b))
            .then(a.value.total_cmp(&b.value)),
    }
}

/// The index of the best of `n` scores (the first on ties).
pub fn best_index(n: usize, score: impl Fn(usize) -> Score, mode: Constraints) -> usize {
    let mut b = 0;
    for i in 1..n {
        if less(score(i), score(b), mode) {
            b = i;
        }
    }
    b
}

/// The index of the worst of `n` scores (the first on ties).
pub fn worst_index(n: usize, score: impl Fn(usize) -> Score, mode: Constraints) -> usize {
    let mut w = 0;
    for i in 1..n {
        if less(score(w), score(i), mode) {
            w = i;
        }
    }
    w
}

/// Serde of a [`Score`] as the pair (value, violation): how a checkpoint holds one.
pub mod serde_score {
    use super::Score;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    /// Writes the pair.
    pub fn serialize<S: Serializer>(s: &Score, ser: S) -> Result<S::Ok, S::Error> {
        (s.value, s.violation).serialize(ser)
    }

    /// Reads the pair.
    pub fn deserialize<'de, D: Deserializer<'de>>(de: D) -> Result<Score, D::Error> {
        let (value, violation) = <(f64, f64)>::deserialize(de)?;
        Ok(Score { value, violation })
    }
}

/// Serde of a chromosome cache as its entries sorted by chromosome, (chromosome, value,
/// violation) each: the same cache gives the same bytes whatever the map's order. Reading
/// refuses entries that are not strictly ascending (a repeated chromosome).
pub mod serde_cache {
    use super::Score;
    use serde::de::Error as _;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};
    use std::collections::HashMap;

    /// Writes the sorted entries.
    pub fn serialize<S: Serializer>(c: &HashMap<u64, Score>, ser: S) -> Result<S::Ok, S::Error> {
        let mut v: Vec<(u64, f64, f64)> =
            c.iter().map(|(&k, s)| (k, s.value, s.violation)).collect();
        v.sort_unstable_by_key(|e| e.0);
        v.serialize(ser)
    }

    /// Reads the entries back into a map.
    pub fn deserialize<'de, D: Deserializer<'de>>(de: D) -> Result<HashMap<u64, Score>, D::Error> {
        let v = Vec::<(u64, f64, f64)>::deserialize(de)?;
        if v.windows(2).any(|w| w[0].0 >= w[1].0) {
            return Err(D::Error::custom(
                "cache entries are not in ascending chromosome order",
            ));
        }
        Ok(v.into_iter()
            .map(|(k, value, violation)| (k, Score { value, violation }))
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(value: f64, violation: f64) -> Score {
        Score { value, violation }
    }

    #[test]
    fn debs_rules_rank_feasible_first_then_by_violation_then_by_value() {
        let f = Constraints::Feasibility;
        // Feasible beats infeasible whatever the values.
        assert!(less(s(10.0, 0.0), s(1.0, 0.01), f));
        // Two infeasible: the smaller violation wins.
        assert!(less(s(10.0, 0.01), s(1.0, 0.02), f));
        // Two feasible: the value.
        assert!(less(s(1.0, 0.0), s(2.0, 0.0), f));
        assert!(!less(s(1.0, 0.0), s(1.0, 0.0), f));
        // NaN is worst.
        assert!(less(s(5.0, 3.0), s(f64::NAN, 0.0), f));
        assert!(!less(s(f64::NAN, 0.0), s(5.0, 3.0), f));
        // Penalty mode sees the value only.
        assert!(less(s(1.0, 0.5), s(10.0, 0.0), Constraints::Penalty));
        let mut v = [s(3.0, 0.0), s(1.0, 0.2), s(2.0, 0.0), s(0.5, 0.1)];
        v.sort_by(|a, b| cmp(*a, *b, f));
        assert_eq!(v, [s(2.0, 0.0), s(3.0, 0.0), s(0.5, 0.1), s(1.0, 0.2)]);
        assert_eq!(
            best_index(
                4,
                |i| [s(3.0, 0.0), s(1.0, 0.2), s(2.0, 0.0), s(2.0, 0.0)][i],
                f
            ),
            2
        );
        assert_eq!(
            worst_index(3, |i| [s(3.0, 0.0), s(1.0, 0.2), s(1.0, 0.2)][i], f),
            1
        );
    }

    #[test]
    fn penalty_comparisons_are_the_seeds() {
        let p = Constraints::Penalty;
        let j = [2.0, 1.0, f64::NAN, 1.0, 4.0];
        // The seed's best_index: lowest, NaN worst, first on ties.
        assert_eq!(best_index(j.len(), |i| Score::of(j[i]), p), 1);
        assert_eq!(worst_index(j.len(), |i| Score::of(j[i]), p), 2);
    }
}
