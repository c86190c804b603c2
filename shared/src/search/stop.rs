//! Why a search stops, and the stop rules over its statistics. The rules read a run's
//! per-generation statistics (the evaluation budget, the convergence of the mean, the
//! stagnation of the best design, the generation cap); an algorithm's own convergence test
//! (CMA-ES's step size, DE's spread: `strategy::Strategy::converged`) reads its population, and
//! the caller passes its answer in ([`stop_reason_with`]). Every rule is a function of what a
//! checkpoint holds, so a resumed run stops where the uninterrupted one does.

use crate::search::encoding::Encoding;
use crate::search::population::GenerationStats;
use serde::{Deserialize, Serialize};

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
    /// CMA-ES's step size fell to at most `ga.tol_x` grid steps of every variable.
    StepSize,
    /// DE's members lie within `ga.tol_x` grid steps of each other in every variable.
    Spread,
    /// The best design has not improved for `ga.stagnation` generations.
    Stagnation,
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
    /// The algorithms' own convergence tests: the extent of the search, in grid steps of each
    /// variable, at or below which CMA-ES (its step size) and DE (its members' spread) stop
    /// (0 = off).
    pub tol_x: f64,
    /// Generations without a better best design after which the search stops (0 = off).
    pub stagnation: usize,
}

impl StopRule {
    /// No rule but a generation cap (the other rules off).
    pub fn generations(max_generations: usize) -> StopRule {
        StopRule {
            tolerance: 0.0,
            window: 0,
            max_generations,
            max_evaluations: 0,
            tol_x: 0.0,
            stagnation: 0,
        }
    }
}

/// Whether the stop rule fires after the generation whose stats are last in `history`, with no
/// algorithm's own convergence test ([`stop_reason_with`]).
pub fn stop_reason(history: &[GenerationStats], rule: &StopRule) -> Option<StopReason> {
    stop_reason_with(history, rule, || None)
}

/// Whether the stop rule fires after the generation whose stats are last in `history`. The
/// rules, first firing first: the evaluation budget, the convergence of the mean over
/// `window`, the algorithm's own test (`own`, asked only when `rule.tol_x > 0`), the
/// stagnation of the best design, the generation cap.
pub fn stop_reason_with(
    history: &[GenerationStats],
    rule: &StopRule,
    own: impl FnOnce() -> Option<StopReason>,
) -> Option<StopReason> {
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
    if rule.tol_x > 0.0 {
        if let Some(r) = own() {
            return Some(r);
        }
    }
    if stagnated(history, rule.stagnation) {
        return Some(StopReason::Stagnation);
    }
    if last.generation >= rule.max_generations {
        return Some(StopReason::MaxGenerations);
    }
    None
}

/// Whether the best design so far is the same one (chromosome and objective) as `generations`
/// generations ago: the best ever only changes to a strictly better design, so it has not
/// improved since. Never with `generations = 0` or a shorter history.
pub fn stagnated(history: &[GenerationStats], generations: usize) -> bool {
    if generations == 0 || history.len() <= generations {
        return false;
    }
    let (then, now) = (
        &history[history.len() - 1 - generations],
        &history[history.len() - 1],
    );
    then.best_so_far == now.best_so_far
        && then.best_so_far_objective.to_bits() == now.best_so_far_objective.to_bits()
}

/// One grid step of every field in its unit coordinate (`1 / (2^bits - 1)`, the spacing of
/// [`Encoding::unit`]), field order: the scale of `ga.tol_x`.
pub fn grid_steps(enc: &Encoding) -> Vec<f64> {
    enc.fields()
        .iter()
        .map(|f| 1.0 / ((1u128 << f.bits) - 1) as f64)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(generation: usize, best: u64, objective: f64) -> GenerationStats {
        GenerationStats {
            generation,
            evaluations: 10 * generation as u64,
            best: objective,
            mean: objective + generation as f64,
            worst: objective + 100.0,
            std: 1.0,
            hamming_to_best: 1.0,
            best_so_far: best,
            best_so_far_objective: objective,
        }
    }

    /// The best improves at generation 3, then holds: stagnation after 5 more generations.
    #[test]
    fn stagnation_fires_once_the_best_holds_for_its_window() {
        let history: Vec<GenerationStats> = (0..10)
            .map(|g| {
                if g < 3 {
                    row(g, 7, 2.0)
                } else {
                    row(g, 9, 1.0)
                }
            })
            .collect();
        let rule = StopRule {
            stagnation: 5,
            ..StopRule::generations(100)
        };
        let first = (1..=history.len())
            .find(|&n| stop_reason(&history[..n], &rule).is_some())
            .expect("fires");
        assert_eq!(first, 9, "generation 8 is 5 after generation 3");
        assert_eq!(
            stop_reason(&history[..first], &rule),
            Some(StopReason::Stagnation)
        );
        assert!(!stagnated(&history, 0));
        assert!(!stagnated(&history[..5], 5));
    }

    /// The own test is asked only with `tol_x` set, after the budget and before the cap.
    #[test]
    fn the_own_test_is_asked_in_its_place() {
        let history: Vec<GenerationStats> =
            (0..5).map(|g| row(g, g as u64, 5.0 - g as f64)).collect();
        let own = || Some(StopReason::StepSize);
        let off = StopRule::generations(4);
        assert_eq!(
            stop_reason_with(&history, &off, own),
            Some(StopReason::MaxGenerations)
        );
        let on = StopRule { tol_x: 1.0, ..off };
        assert_eq!(
            stop_reason_with(&history, &on, own),
            Some(StopReason::StepSize)
        );
        let budget = StopRule {
            max_evaluations: 40,
            ..on
        };
        assert_eq!(
            stop_reason_with(&history, &budget, own),
            Some(StopReason::EvaluationBudget)
        );
        assert_eq!(
            stop_reason_with(&history, &StopRule::generations(10), own),
            None
        );
    }

    #[test]
    fn reasons_are_kebab_case() {
        let names: Vec<String> = [
            StopReason::StepSize,
            StopReason::Spread,
            StopReason::Stagnation,
            StopReason::MaxGenerations,
        ]
        .iter()
        .map(|r| serde_json::to_string(r).expect("serialises"))
        .collect();
        assert_eq!(
            names,
            [
                "\"step-size\"",
                "\"spread\"",
                "\"stagnation\"",
                "\"max-generations\""
            ]
        );
    }
}
