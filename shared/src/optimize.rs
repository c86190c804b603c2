//! A design optimisation run: the config's objective as a GA [`Problem`] over the config's
//! design variables, and the run's report. The report holds nothing that depends on time, and of
//! the machine only the build identity (`build`: the binary and the instruction set it runs), so
//! two runs of one binary with the same config and seed serialise to the same bytes.

use crate::config::{ConfigError, ValidConfig};
use crate::objective::constraints::ConstraintStatus;
use crate::objective::{Evaluation, Objective, ObjectiveParts, ScenarioResult};
use crate::physics::exposure::Exposure;
use crate::physics::model::Params;
use crate::search::encoding::{Chromosome, Encoding, Field};
use crate::search::islands::{drive, exec::ExecError, Executor, RunState};
use crate::search::polish::{self, Polish, Polished};
use crate::search::population::GenerationStats;
use crate::search::problem::Problem;
use crate::search::run::StopReason;
use crate::search::score::Score;
use crate::search::single::{SingleState, Step};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The objective of a config as a function of the GA variables.
#[derive(Debug)]
pub struct DesignProblem<'a> {
    /// The prepared objective.
    pub objective: &'a Objective,
    /// The chromosome layout.
    pub encoding: &'a Encoding,
}

impl DesignProblem<'_> {
    /// Model parameters of decoded variable values.
    pub fn params(&self, x: &[f64]) -> Params {
        self.objective.config().params_with(self.encoding, x)
    }

    /// The full evaluation of a chromosome.
    pub fn evaluation(&self, c: Chromosome) -> Evaluation {
        self.objective
            .evaluate(&self.params(&self.encoding.decode(c)))
    }
}

impl Problem for DesignProblem<'_> {
    fn objective(&self, x: &[f64]) -> f64 {
        self.objective.evaluate(&self.params(x)).objective.value
    }

    fn objectives(&self, xs: &[Vec<f64>]) -> Vec<f64> {
        self.scores(xs).iter().map(|s| s.value).collect()
    }

    fn scores(&self, xs: &[Vec<f64>]) -> Vec<Score> {
        let ps: Vec<Params> = xs.iter().map(|x| self.params(x)).collect();
        scores_of(&self.objective.evaluate_batch(&ps))
    }

    /// One full batch of the SIMD kernel (a shorter last chunk runs the narrower kernel).
    fn batch(&self) -> usize {
        crate::physics::batch::LANES
    }

    /// The whole list planned over the pool by the objective itself
    /// ([`Objective::evaluate_many`]: tier-sized batches, scenarios as tasks, longest first).
    fn scores_parallel(&self, xs: &[Vec<f64>]) -> Vec<Score> {
        let ps: Vec<Params> = xs.iter().map(|x| self.params(x)).collect();
        scores_of(&self.objective.evaluate_many(&ps))
    }
}

/// What the search compares of evaluations: objective value and total violation.
fn scores_of(evals: &[Evaluation]) -> Vec<Score> {
    evals
        .iter()
        .map(|e| Score {
            value: e.objective.value,
            violation: e.violation,
        })
        .collect()
}

/// The best design of a run, with everything `simulate` reports about it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BestDesign {
    /// The chromosome, first bit first.
    pub chromosome: String,
    /// Decoded design variables.
    pub design: BTreeMap<String, f64>,
    /// All model parameters of the design.
    pub params: Params,
    /// The objective's parts.
    pub objective: ObjectiveParts,
    /// Metrics per scenario.
    pub scenarios: Vec<ScenarioResult>,
    /// Exposure assessment.
    pub exposure: Exposure,
    /// Whether every constraint holds.
    pub feasible: bool,
    /// Every constraint with its value, bounds, margin and whether it binds
    /// ([`Evaluation::constraints`]; absent from results of versions before the listing).
    #[serde(default)]
    pub constraints: Vec<ConstraintStatus>,
    /// Why the design's evaluation is not a number ([`Evaluation::failure`]); absent when it is.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failure: Option<String>,
    /// The `[[objective]]` terms of the design (quantity, sense, weight, value); absent
    /// without `[[objective]]`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub objectives: Vec<crate::objective::goals::Term>,
}

/// What `result.json` holds: a function of the config, the seed and the program version only,
/// so the same bytes whichever build of the same source wrote them. The build's identity
/// (commit, compiler, features, the kernel's instruction set) is in `timing.json`, beside the
/// other facts of where and how the run happened; a `build` key in a result of an earlier
/// version is ignored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunReport {
    /// Program version.
    pub version: String,
    /// The run's seed.
    pub seed: u64,
    /// Hash of the resolved config.
    pub config_hash: String,
    /// Chromosome layout.
    pub variables: Vec<Field>,
    /// Chromosome length (bits).
    pub bits: u32,
    /// The design the run returns: the search's best, polished when `ga.polish` is on.
    pub best: BestDesign,
    /// With `ga.polish`: the search's best before polishing.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub search_best: Option<BestDesign>,
    /// With `ga.polish`: what the polish did.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub polish: Option<PolishReport>,
    /// Generations bred after the initial population.
    pub generations: usize,
    /// Model evaluations run.
    pub evaluations: u64,
    /// Evaluations answered by the chromosome cache.
    pub cache_hits: u64,
    /// Why the run stopped.
    pub stop_reason: StopReason,
    /// The island table (island runs only): each island's best.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub islands: Option<Vec<IslandBest>>,
}

/// `result.json`'s `polish`: the pattern search's work.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolishReport {
    /// Model evaluations the polish ran (included in `evaluations`).
    pub evaluations: u64,
    /// Moves to a better design.
    pub moves: u32,
    /// Whether it ended at a grid point no one-quantum move improves (false: the budget ran
    /// out first).
    pub converged: bool,
}

/// One row of the island table of `result.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IslandBest {
    /// Island index.
    pub island: usize,
    /// Its best-ever chromosome.
    pub chromosome: String,
    /// Its objective.
    pub objective: f64,
    /// Decoded design variables.
    pub design: BTreeMap<String, f64>,
    /// Model evaluations the island ran.
    pub evaluations: u64,
}

/// A finished run: the report and the per-generation history.
#[derive(Debug, Clone)]
pub struct Finished {
    /// The report.
    pub report: RunReport,
    /// Per-generation statistics.
    pub history: Vec<GenerationStats>,
    /// The layout, to decode the history's best-so-far chromosomes.
    pub encoding: Encoding,
    /// The island run's final state (epochs and migrations logs), for island runs.
    pub islands: Option<RunState>,
    /// Thread seconds this process spent inside the objective (summed over its threads; worker
    /// processes report theirs through the pool): for `kernel_share` in timing.json.
    pub kernel_seconds: f64,
}

fn decoded(encoding: &Encoding, c: Chromosome) -> BTreeMap<String, f64> {
    encoding
        .fields()
        .iter()
        .zip(encoding.decode(c))
        .map(|(f, v)| (f.name.clone(), v))
        .collect()
}

/// The design a chromosome is, with everything `simulate` reports about it.
fn best_design(problem: &DesignProblem<'_>, c: Chromosome) -> BestDesign {
    let encoding = problem.encoding;
    let ev = problem.evaluation(c);
    BestDesign {
        chromosome: encoding.to_bits(c),
        design: decoded(encoding, c),
        params: ev.design,
        objective: ev.objective,
        scenarios: ev.scenarios,
        exposure: ev.exposure,
        feasible: ev.feasible,
        constraints: ev.constraints,
        failure: ev.failure,
        objectives: ev.objectives,
    }
}

/// Polishes the search's best when the config asks for it (an island run's polish, run at
/// once; a single-population run polishes step by step in [`optimize_single`]).
fn polish_now(
    cfg: &ValidConfig,
    problem: &DesignProblem<'_>,
    best: Chromosome,
    score: Score,
    used: u64,
) -> Option<Polished> {
    if cfg.ga().polish == Polish::None {
        return None;
    }
    Some(polish::pattern(
        problem,
        problem.encoding,
        best,
        score,
        cfg.ga().constraints,
        cfg.ga().polish_budget(used),
    ))
}

/// The report of a finished search.
#[allow(clippy::too_many_arguments)] // the run's outcome, spelled out
fn report(
    cfg: &ValidConfig,
    problem: &DesignProblem<'_>,
    best: Chromosome,
    generations: usize,
    evaluations: u64,
    cache_hits: u64,
    stop: StopReason,
    polished: Option<Polished>,
) -> Result<RunReport, ConfigError> {
    let encoding = problem.encoding;
    let (returned, polish) = match polished {
        None => (best, None),
        Some(p) => (
            p.best,
            Some(PolishReport {
                evaluations: p.evaluations,
                moves: p.moves,
                converged: p.converged,
            }),
        ),
    };
    let search_best = polish.as_ref().map(|_| best_design(problem, best));
    let evaluations = evaluations + polish.as_ref().map(|p| p.evaluations).unwrap_or(0);
    Ok(RunReport {
        version: crate::build::VERSION.to_string(),
        seed: cfg.seed(),
        config_hash: cfg.hash().to_string(),
        variables: encoding.fields().to_vec(),
        bits: encoding.bits(),
        best: best_design(problem, returned),
        search_best,
        polish,
        generations,
        evaluations,
        cache_hits,
        stop_reason: stop,
        islands: None,
    })
}

/// Runs (or resumes) an island run of a validated config on an executor. `after_epoch` sees
/// the state after every completed epoch (write the checkpoint there).
pub fn optimize_islands<E: Executor>(
    cfg: &ValidConfig,
    objective: &Objective,
    state: &mut RunState,
    exec: &mut E,
    after_epoch: impl FnMut(&RunState),
) -> Result<Result<Finished, ExecError>, ConfigError> {
    let encoding = cfg.encoding()?;
    let stop = match drive(cfg.archipelago()?, encoding, state, exec, after_epoch) {
        Ok(s) => s,
        Err(e) => return Ok(Err(e)),
    };
    let problem = DesignProblem {
        objective,
        encoding,
    };
    let (_, best, score) = state.best_by(cfg.ga().constraints);
    let lookups: u64 = state
        .islands
        .iter()
        .map(|s| s.members.len() as u64 * (s.generation + 1))
        .sum();
    let evaluations = state.evaluations();
    let generations = state
        .islands
        .first()
        .map(|s| s.generation as usize)
        .unwrap_or(0);
    let polished = polish_now(cfg, &problem, best, score, evaluations);
    let mut r = report(
        cfg,
        &problem,
        best,
        generations,
        evaluations,
        lookups.saturating_sub(evaluations),
        stop,
        polished,
    )?;
    r.islands = Some(
        state
            .islands
            .iter()
            .map(|s| IslandBest {
                island: s.index,
                chromosome: encoding.to_bits(s.best.0),
                objective: s.best.1,
                design: decoded(encoding, s.best.0),
                evaluations: s.evaluations,
            })
            .collect(),
    );
    Ok(Ok(Finished {
        report: r,
        history: state.history.clone(),
        encoding: encoding.clone(),
        islands: Some(state.clone()),
        kernel_seconds: objective.kernel_nanos() as f64 * 1e-9,
    }))
}

/// Runs the GA of a validated config. `progress` sees every generation.
pub fn optimize(
    cfg: &ValidConfig,
    mut progress: impl FnMut(&GenerationStats),
) -> Result<Finished, ConfigError> {
    let objective = Objective::new(cfg)?;
    let mut state = cfg.initial_single()?;
    let done = optimize_single(cfg, &objective, &mut state, |s, step, _| {
        if step == Step::Generation {
            if let Some(h) = s.history.last() {
                progress(h);
            }
        }
        true
    })?;
    // The callback never stops the run.
    done.ok_or_else(|| ConfigError::Invalid {
        key: "ga".into(),
        value: String::new(),
        reason: "the run stopped early".into(),
    })
}

/// Runs (or resumes) a single-population run of a validated config from `state`, step by step
/// ([`SingleState::step`]: a generation, or a poll of the polish). `after_step` sees the state
/// after every step with the step and whether the run is complete; it returns whether to go on
/// (write the checkpoint there, and answer `false` to stop at this step: the run then returns
/// `None` and `state` is where a resumed run continues). A complete run goes on whatever it
/// answers.
pub fn optimize_single(
    cfg: &ValidConfig,
    objective: &Objective,
    state: &mut SingleState,
    mut after_step: impl FnMut(&SingleState, Step, bool) -> bool,
) -> Result<Option<Finished>, ConfigError> {
    let encoding = cfg.encoding()?;
    let problem = DesignProblem {
        objective,
        encoding,
    };
    let ops = cfg.ga().operators();
    let rule = cfg.ga().stop_rule();
    let with_polish = cfg.ga().polish != Polish::None;
    let budget = |used: u64| cfg.ga().polish_budget(used);
    let polish = with_polish.then_some((cfg.ga().constraints, &budget as &dyn Fn(u64) -> u64));
    while !state.finished(with_polish) {
        let step = state.step(&problem, encoding, &ops, &rule, polish);
        let complete = state.finished(with_polish);
        if !after_step(state, step, complete) && !complete {
            return Ok(None);
        }
    }
    let out = state.outcome();
    let report = report(
        cfg,
        &problem,
        out.best.0,
        out.history.last().map(|h| h.generation).unwrap_or(0),
        out.evaluations,
        out.cache_hits,
        out.stop,
        state.polished(),
    )?;
    Ok(Some(Finished {
        report,
        history: out.history,
        encoding: encoding.clone(),
        islands: None,
        kernel_seconds: objective.kernel_nanos() as f64 * 1e-9,
    }))
}
