//! The objective a design is scored by: a weighted sum of one metric per
//! scenario, times the exposure weight, times the constraint penalty (or the config's own
//! `[[objective]]` terms instead of the sum and the weight: [`goals`]).
//!
//! ```text
//! J     = sum_s weight_s * metric_s                       ("raw")
//! w     = max(1, P / P_action)                            ("exposure_weight", 1 if disabled)
//! pen   = rho * sum_i max(0, g_i / limit_i - 1)           ("penalty")
//! value = J * w * (1 + pen)
//! ```
//!
//! g_i is the worst value over the scenarios of each enabled constraint of the shorthand
//! `[constraints]` (max tyre deflection, max suspension travel), then each `[[constraint]]`
//! adds its relative violation ([`constraints`]). The exposure is assessed on the largest a_w of the scenarios (the
//! design is judged by its worst load case). Everything that does not depend on the design (road
//! samples, Wk filters, spectral grids) is prepared once in [`Objective::new`], so an evaluation
//! only discretises and steps the model.
//!
//! A scenario with a load case (`[scenario.vehicle]`) is driven with the design on that case's
//! vehicle ([`Objective::case_params`]); the design's models and exact discretisations are
//! built once per distinct load case and step ([`cases`]).

use crate::config::{
    ConfigError, Method, MetricKind, Scenario, ScenarioRoad, SineWave, ValidConfig,
};
use crate::physics::batch;
use crate::physics::exposure::{self, Exposure};
use crate::physics::integrate::{
    needs_midpoints, simulate, Discrete, Excitation, Integrator, Response,
};
use crate::physics::metrics::{self, Metrics, Signals};
use crate::physics::model::{Model, Nonlinear, Params};
use crate::physics::road::{Iso8608Road, ProfileRoad, Road};
use crate::physics::spectral::{Peaks, SpectralGrid};
use crate::physics::wk::WkFilter;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

pub mod cases;
pub mod constraints;
pub mod goals;
pub mod quantities;

use crate::objective::cases::LoadCases;

/// One prepared scenario.
#[derive(Debug, Clone)]
pub struct Prepared {
    /// Output name.
    pub name: String,
    /// Weight in the sum.
    pub weight: f64,
    /// Scored metric.
    pub metric: MetricKind,
    /// Window (s).
    pub window: f64,
    /// How it is evaluated.
    pub kind: PreparedKind,
    /// How a spectral scenario reads its maxima, and over what duration (s).
    pub peaks: (Peaks, f64),
}

impl Prepared {
    /// The metrics of a spectral scenario (`spectral.peaks` over `spectral.duration`).
    fn spectral(&self, g: &SpectralGrid, model: &Model) -> Metrics {
        let (peaks, duration) = self.peaks;
        match peaks {
            Peaks::ThreeSigma => g.evaluate(model).metrics(self.window),
            Peaks::ExpectedMax => {
                g.evaluate_with_rates(model)
                    .metrics_with(self.window, peaks, duration)
            }
        }
    }
}

/// The design-independent data of a scenario.
#[derive(Debug, Clone)]
pub enum PreparedKind {
    /// Time domain: the sampled road, its acceleration, and the Wk filter for its rate.
    Time {
        /// Sampled road.
        ex: Excitation,
        /// q'' on the grid (m/s^2).
        qdd: Vec<f64>,
        /// Trapezoid integral of |q''| (the denominator of eq. 5), once per scenario.
        road_trapz: f64,
        /// Wk filter at 1 / dt.
        wk: Box<WkFilter>,
    },
    /// Frequency domain: the quadrature grid with the road PSD.
    Spectral(SpectralGrid),
}

/// One scenario's outcome.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenarioResult {
    /// Scenario name.
    pub name: String,
    /// `time` or `spectral`.
    pub method: Method,
    /// Every metric.
    pub metrics: Metrics,
}

/// The parts of the objective value.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ObjectiveParts {
    /// Weighted sum of the scenario metrics.
    pub raw: f64,
    /// Exposure weight w >= 1.
    pub exposure_weight: f64,
    /// Penalty term rho * sum of relative violations (0 when feasible).
    pub penalty: f64,
    /// raw * exposure_weight * (1 + penalty): what is minimised.
    pub value: f64,
}

/// The full evaluation of one design.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// The evaluated parameters.
    pub design: Params,
    /// Per-scenario metrics.
    pub scenarios: Vec<ScenarioResult>,
    /// The objective.
    pub objective: ObjectiveParts,
    /// The exposure assessment.
    pub exposure: Exposure,
    /// Whether every enabled constraint holds in every scenario.
    pub feasible: bool,
    /// The total relative violation of every constraint: sum_i max(0, g_i / limit_i - 1) of the
    /// enabled shorthand ones, then each `[[constraint]]`'s ([`constraints`]) (0 exactly when
    /// `feasible`; what Deb's rules compare infeasible designs by). Not written
    /// to result files: `objective.penalty` is rho times it.
    #[serde(skip)]
    pub violation: f64,
    /// Why the evaluation is not a number: the first metric or part of the objective that came
    /// out NaN or infinite (a model too stiff for the step, an exponential refused). Such a
    /// design has an infinite objective, is infeasible and has an infinite violation, so a
    /// search ranks it below every design with a finite evaluation; a command that prints or
    /// writes one design refuses it with this reason instead (no NaN is printed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failure: Option<String>,
    /// Every constraint of the design (the shorthand's, then each `[[constraint]]`) with its
    /// value, bounds, margin and whether it binds.
    #[serde(default)]
    pub constraints: Vec<constraints::ConstraintStatus>,
    /// The `[[objective]]` terms: each quantity, its sense, weight and value for this design
    /// (absent without `[[objective]]`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub objectives: Vec<goals::Term>,
}

impl Metrics {
    /// Every metric with its name, in the record's order.
    fn named(&self) -> [(&'static str, f64); 9] {
        [
            ("accel_ratio", self.accel_ratio),
            ("peak_seat_accel", self.peak_seat_accel),
            ("rms_seat_accel", self.rms_seat_accel),
            ("wk_rms", self.wk_rms),
            ("vdv", self.vdv),
            ("mtvv", self.mtvv),
            ("crest_factor", self.crest_factor),
            ("max_tyre_deflection", self.max_tyre_deflection),
            ("max_suspension_travel", self.max_suspension_travel),
        ]
    }
}

/// The first number of an evaluation that is NaN or infinite, as a reason naming it: every
/// metric of every scenario, then the objective's parts and the exposure's a_w, points and A(8)
/// (its hours to the action and limit values are infinite for a_w = 0 by definition).
fn first_non_finite(
    scenarios: &[ScenarioResult],
    parts: &ObjectiveParts,
    exposure: &Exposure,
) -> Option<String> {
    for r in scenarios {
        if let Some((name, v)) = r.metrics.named().into_iter().find(|(_, v)| !v.is_finite()) {
            return Some(format!(
                "scenario `{}`: {name} is {v} (a value of the model, the road or the step \
                 is too extreme to compute with)",
                r.name
            ));
        }
    }
    for (name, v) in [
        ("objective.raw", parts.raw),
        ("objective.exposure_weight", parts.exposure_weight),
        ("objective.penalty", parts.penalty),
        ("objective.value", parts.value),
        ("exposure.a_w", exposure.a_w),
        ("exposure.points", exposure.points),
        ("exposure.a8", exposure.a8),
    ] {
        if !v.is_finite() {
            return Some(format!("{name} is {v}"));
        }
    }
    None
}

/// The objective of a config, ready to evaluate designs.
#[derive(Debug, Clone)]
pub struct Objective {
    cfg: ValidConfig,
    nl: Nonlinear,
    integrator: Integrator,
    scenarios: Vec<Prepared>,
    cases: LoadCases,
    clock: KernelClock,
}

/// Thread time spent evaluating designs ([`Objective::evaluate`], [`Objective::evaluate_batch`]),
/// summed over threads: how `timing.json` and `ridega bench ga` tell the kernel's share of a
/// run's time from the search's. Diagnostics only: it decides no value.
#[derive(Debug, Default)]
pub struct KernelClock(std::sync::atomic::AtomicU64);

impl KernelClock {
    fn time<T>(&self, f: impl FnOnce() -> T) -> T {
        let t = std::time::Instant::now();
        let v = f();
        self.0.fetch_add(
            t.elapsed().as_nanos() as u64,
            std::sync::atomic::Ordering::Relaxed,
        );
        v
    }

    fn nanos(&self) -> u64 {
        self.0.load(std::sync::atomic::Ordering::Relaxed)
    }
}

impl Clone for KernelClock {
    /// A copy starts from the time counted so far.
    fn clone(&self) -> KernelClock {
        KernelClock(std::sync::atomic::AtomicU64::new(self.nanos()))
    }
}

/// What the scenarios of one batch share: its designs on each load case.
struct Prep {
    cases: Vec<CasePrep>,
}

/// A batch's designs on one load case: their models and exact discretisations, one list per
/// distinct step of the case's scenarios.
struct CasePrep {
    models: Vec<Model>,
    discs: Vec<Vec<Discrete>>,
}

fn gcd(a: usize, b: usize) -> usize {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

/// The batches of [`Objective::scenario_metrics_many`]: `n` designs in `shares` near-equal
/// contiguous shares, each cut by the kernel's tiers ([`batch::chunk_sizes`]); the one planner
/// ([`crate::plan::batches`]). Ranges in design order.
pub fn plan_chunks(n: usize, shares: usize) -> Vec<std::ops::Range<usize>> {
    crate::plan::batches(n, shares, crate::plan::Cut::Sizes(&batch::chunk_sizes))
}

/// Builds the road of a time-domain scenario. The first natural frequency is needed for a sine
/// road given by `lambda`.
pub fn build_road(s: &Scenario, first_natural_hz: f64) -> Result<Road, ConfigError> {
    let v = s.speed();
    Ok(match &s.road {
        ScenarioRoad::Bump {
            height,
            length,
            correction,
        } => Road::bump(*height, *length, *correction, v),
        ScenarioRoad::Sine { height, wave } => match *wave {
            SineWave::Wavelength(l) => Road::sine_wavelength(*height, l, v),
            SineWave::Lambda(lambda) => Road::sine_omega(
                *height,
                lambda * 2.0 * std::f64::consts::PI * first_natural_hz,
            ),
        },
        ScenarioRoad::Iso8608 {
            class,
            seed,
            components,
            n_min,
            n_max,
        } => Road::Iso8608 {
            road: Arc::new(Iso8608Road::new(*class, *seed, *n_min, *n_max, *components)),
            speed: v,
        },
        ScenarioRoad::Profile { path } => {
            let road = ProfileRoad::from_csv(path).map_err(|e| ConfigError::Invalid {
                key: format!("scenario `{}`.path", s.name),
                value: path.display().to_string(),
                reason: e.to_string(),
            })?;
            Road::Profile {
                road: Arc::new(road),
                speed: v,
            }
        }
    })
}

/// Prepares scenario `i` of a validated config: what does not depend on the design.
fn prepare_scenario(cfg: &ValidConfig, i: usize, s: &Scenario) -> Result<Prepared, ConfigError> {
    let kind = match (s.method, &s.road) {
        (
            Method::Spectral,
            ScenarioRoad::Iso8608 {
                class,
                n_min,
                n_max,
                ..
            },
        ) => PreparedKind::Spectral(SpectralGrid::new(
            *class,
            s.speed(),
            *n_min,
            *n_max,
            cfg.spectral().points,
        )),
        (Method::Spectral, _) => {
            return Err(ConfigError::Invalid {
                key: format!("scenario[{i}].method"),
                value: "\"spectral\"".into(),
                reason: "needs road = \"iso8608\"".into(),
            })
        }
        (Method::Time, _) => prepare_time(cfg, i, s)?,
    };
    Ok(Prepared {
        name: s.name.clone(),
        weight: s.weight,
        metric: s.metric,
        window: s.window,
        kind,
        peaks: (
            cfg.spectral().peaks,
            cfg.spectral().duration.unwrap_or(s.window),
        ),
    })
}

/// The sampled road of time-domain scenario `i`, its acceleration and Wk filter. A sine road
/// given by `lambda` takes the first natural frequency of the config's design on the scenario's
/// vehicle (its load case).
fn prepare_time(cfg: &ValidConfig, i: usize, s: &Scenario) -> Result<PreparedKind, ConfigError> {
    let (window, dt) = (s.window, s.dt);
    let integrator = cfg.simulation().integrator;
    let model = Model::new(s.vehicle.apply(&cfg.params()), cfg.nonlinear());
    let road = build_road(s, model.natural_frequencies()[0])?;
    let lead = (s.lead_in / dt).round() as usize;
    if let Road::Profile { road: p, speed } = &road {
        check_profile_length(cfg, i, s, p.length(), speed * (window + lead as f64 * dt))?;
    }
    let n = (window / dt).round() as usize;
    let ex = Excitation::with_start(
        &road,
        dt,
        lead,
        n,
        needs_midpoints(&model, integrator),
        s.start,
    );
    let qdd = ex.qdd();
    Ok(PreparedKind::Time {
        ex,
        road_trapz: metrics::trapz_abs(&qdd, dt),
        qdd,
        wk: Box::new(WkFilter::new(1.0 / dt)),
    })
}

/// Refuses a profile of `length` m that is shorter than the `need` m the lead-in and window of
/// scenario `i` cover.
fn check_profile_length(
    cfg: &ValidConfig,
    i: usize,
    s: &Scenario,
    length: f64,
    need: f64,
) -> Result<(), ConfigError> {
    if length < need {
        return Err(profile_too_short(cfg, i, s, length, need));
    }
    Ok(())
}

/// The error of a profile too short for its scenario (see [`check_profile_length`]).
fn profile_too_short(
    cfg: &ValidConfig,
    i: usize,
    s: &Scenario,
    length: f64,
    need: f64,
) -> ConfigError {
    ConfigError::Invalid {
        key: format!("scenario[{i}].path"),
        value: match &s.road {
            ScenarioRoad::Profile { path } => path.display().to_string(),
            _ => String::new(),
        },
        reason: format!(
            "profile is {length:.3} m long; the lead-in and window need {need:.3} m at {} km/h{}",
            s.speed_kmh,
            if cfg.config().scenarios[i].common.lead_in.is_none() {
                format!(
                    " (the default lead-in of a profile road is {} s; \
                     set lead_in = 0 to start the record at its first point)",
                    s.lead_in
                )
            } else {
                String::new()
            }
        ),
    }
}

impl Objective {
    /// Prepares every scenario of a validated config.
    pub fn new(cfg: &ValidConfig) -> Result<Objective, ConfigError> {
        let scenarios = cfg
            .scenarios()
            .iter()
            .enumerate()
            .map(|(i, s)| prepare_scenario(cfg, i, s))
            .collect::<Result<Vec<Prepared>, ConfigError>>()?;
        Ok(Objective {
            clock: KernelClock::default(),
            cfg: cfg.clone(),
            nl: cfg.nonlinear(),
            integrator: cfg.simulation().integrator,
            cases: LoadCases::of(cfg.scenarios()),
            scenarios,
        })
    }

    /// The prepared scenarios.
    pub fn scenarios(&self) -> &[Prepared] {
        &self.scenarios
    }

    /// The config this objective was built from.
    pub fn config(&self) -> &ValidConfig {
        &self.cfg
    }

    /// The model of a design.
    pub fn model(&self, p: &Params) -> Model {
        Model::new(*p, self.nl)
    }

    /// Design `p` on the vehicle of scenario `i`: with the values of its load case
    /// (`[scenario.vehicle]`) in place of `[vehicle]`'s; `p` itself without one.
    pub fn case_params(&self, i: usize, p: &Params) -> Params {
        self.cases.params(self.cases.of_scenario(i), p)
    }

    /// The distinct load cases of the scenarios.
    pub fn load_cases(&self) -> &LoadCases {
        &self.cases
    }

    /// A reader of the quantities of design `p`, given its scenario results and exposure.
    pub fn reader<'a>(
        &self,
        p: &Params,
        scenarios: &'a [ScenarioResult],
        exposure: &'a Exposure,
    ) -> quantities::Reader<'a> {
        let cases = (0..self.scenarios.len())
            .map(|i| self.model(&self.case_params(i, p)))
            .collect();
        quantities::Reader::new(scenarios, exposure, self.model(p), cases)
    }

    /// Simulates time-domain scenario `i` (None for a spectral one), for traces and plots.
    pub fn response(&self, i: usize, p: &Params) -> Option<(Response, &Excitation)> {
        match &self.scenarios.get(i)?.kind {
            PreparedKind::Time { ex, .. } => {
                let model = self.model(&self.case_params(i, p));
                Some((simulate(&model, ex, self.integrator), ex))
            }
            PreparedKind::Spectral(_) => None,
        }
    }

    /// Metrics of every scenario for a design, with `time` computing those of a time-domain
    /// scenario from (its load case, the design's model on it, sampled road, q'', Wk filter,
    /// trapezoid integral of |q''|).
    fn per_scenario(
        &self,
        p: &Params,
        mut time: impl FnMut(usize, &Model, &Excitation, &[f64], &WkFilter, f64) -> Metrics,
    ) -> Vec<ScenarioResult> {
        let models: Vec<Model> = (0..self.cases.len())
            .map(|c| self.model(&self.cases.params(c, p)))
            .collect();
        self.scenarios
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let case = self.cases.of_scenario(i);
                let model = &models[case];
                let (method, metrics) = match &s.kind {
                    PreparedKind::Time {
                        ex,
                        qdd,
                        wk,
                        road_trapz,
                    } => (Method::Time, time(case, model, ex, qdd, wk, *road_trapz)),
                    PreparedKind::Spectral(g) => (Method::Spectral, s.spectral(g, model)),
                };
                ScenarioResult {
                    name: s.name.clone(),
                    method,
                    metrics,
                }
            })
            .collect()
    }

    /// Metrics of every scenario for a design, one design at a time. Time-domain scenarios
    /// stream their metrics while stepping ([`metrics::Streaming`]); scenarios with the same
    /// load case and step share one exact discretisation.
    pub fn scenario_metrics(&self, p: &Params) -> Vec<ScenarioResult> {
        let mut discs: Vec<((usize, f64), Discrete)> = Vec::new();
        let integrator = self.integrator;
        self.per_scenario(p, |case, model, ex, _, wk, road_trapz| {
            let key = (case, ex.dt());
            let disc = if integrator == Integrator::Rk4 {
                None
            } else {
                let i = match discs.iter().position(|(k, _)| *k == key) {
                    Some(i) => i,
                    None => {
                        discs.push((key, Discrete::new(model, key.1)));
                        discs.len() - 1
                    }
                };
                Some(&discs[i].1)
            };
            let sc = batch::Scenario { ex, wk, road_trapz };
            batch::metrics_one(model, &sc, integrator, disc)
        })
    }

    /// [`Self::scenario_metrics`] of several designs, stepped [`batch::LANES`] at a time by the
    /// batched kernel on the calling thread: element i is bit-identical to
    /// `scenario_metrics(&ps[i])`.
    pub fn scenario_metrics_batch(&self, ps: &[Params]) -> Vec<Vec<ScenarioResult>> {
        let steps = self.steps();
        let mut out = Vec::with_capacity(ps.len());
        for chunk in ps.chunks(batch::LANES) {
            let prep = self.prepare(chunk, &steps);
            let results: Vec<(Method, Vec<Metrics>)> = (0..self.scenarios.len())
                .map(|k| self.run_scenario(k, &prep, &steps))
                .collect();
            self.gather(&mut out, chunk.len(), results);
        }
        out
    }

    /// [`Self::scenario_metrics_batch`] spread over the current rayon pool, bit for bit the
    /// same. The work is planned so that the pool's threads finish together:
    ///
    /// 1. The designs are cut into batches of the kernel's tiers ([`batch::chunk_sizes`]), in
    ///    `t / gcd(t, s)` equal shares for `t` threads and `s` scenarios, so that the
    ///    (batch, scenario) tasks come in a multiple of `t` of like costs (one share of 52
    ///    designs for 2 threads and 2 scenarios: 16 + 12 + 12 + 12, 8 tasks).
    /// 2. The tasks run longest first ([`batch::TIER_COST`] times the scenario's steps), each
    ///    thread taking the next one when it is free (list scheduling in LPT order), after the
    ///    batches' models and discretisations, which are tasks of their own.
    ///
    /// Results are stored per task and taken back in design and scenario order, so neither the
    /// plan nor the thread a task runs on decides a bit.
    pub fn scenario_metrics_many(&self, ps: &[Params]) -> Vec<Vec<ScenarioResult>> {
        use std::sync::atomic::{AtomicUsize, Ordering};
        use std::sync::OnceLock;
        let threads = rayon::current_num_threads().max(1);
        let nscen = self.scenarios.len();
        if ps.is_empty() || nscen == 0 {
            return self.scenario_metrics_batch(ps);
        }
        let steps = self.steps();
        let chunks = plan_chunks(ps.len(), threads / gcd(threads, nscen));
        // The tasks: every batch's preparation, then its scenario runs, longest first (a stable
        // sort keeps batch-major order among equals).
        let mut runs: Vec<(usize, usize, f64)> = Vec::with_capacity(chunks.len() * nscen);
        for (c, r) in chunks.iter().enumerate() {
            for (k, sc) in self.scenarios.iter().enumerate() {
                let cost = match &sc.kind {
                    PreparedKind::Time { ex, .. } if self.integrator == Integrator::Rk4 => {
                        ex.steps() as f64 * r.len() as f64 / batch::LANES as f64
                    }
                    PreparedKind::Time { ex, .. } => ex.steps() as f64 * batch::batch_cost(r.len()),
                    PreparedKind::Spectral(_) => 0.0,
                };
                runs.push((c, k, cost));
            }
        }
        runs.sort_by(|a, b| b.2.total_cmp(&a.2));
        let preps: Vec<OnceLock<Prep>> = chunks.iter().map(|_| OnceLock::new()).collect();
        let results: Vec<OnceLock<(Method, Vec<Metrics>)>> =
            runs.iter().map(|_| OnceLock::new()).collect();
        let prep = |c: usize| preps[c].get_or_init(|| self.prepare(&ps[chunks[c].clone()], &steps));
        let next = AtomicUsize::new(0);
        let work = || loop {
            let i = next.fetch_add(1, Ordering::Relaxed);
            if i < chunks.len() {
                prep(i);
            } else if let Some(&(c, k, _)) = runs.get(i - chunks.len()) {
                let r = self.run_scenario(k, prep(c), &steps);
                let _ = results[c * nscen + k].set(r);
            } else {
                break;
            }
        };
        if threads == 1 {
            work();
        } else {
            rayon::scope(|sc| {
                for _ in 1..threads {
                    sc.spawn(|_| work());
                }
                work();
            });
        }
        let mut results: Vec<Option<(Method, Vec<Metrics>)>> =
            results.into_iter().map(OnceLock::into_inner).collect();
        let mut out = Vec::with_capacity(ps.len());
        for (c, r) in chunks.iter().enumerate() {
            let mine: Vec<(Method, Vec<Metrics>)> = (0..nscen)
                .map(|k| results[c * nscen + k].take().expect("every task ran"))
                .collect();
            self.gather(&mut out, r.len(), mine);
        }
        out
    }

    /// The distinct steps of the time-domain scenarios of each load case: one discretisation
    /// per design each.
    fn steps(&self) -> Vec<Vec<f64>> {
        let mut steps: Vec<Vec<f64>> = vec![Vec::new(); self.cases.len()];
        for (i, s) in self.scenarios.iter().enumerate() {
            if let PreparedKind::Time { ex, .. } = &s.kind {
                let of_case = &mut steps[self.cases.of_scenario(i)];
                if !of_case.contains(&ex.dt()) {
                    of_case.push(ex.dt());
                }
            }
        }
        steps
    }

    /// What a batch's scenarios share: per load case, the batch's models on it and their
    /// discretisations for the case's `steps`.
    fn prepare(&self, chunk: &[Params], steps: &[Vec<f64>]) -> Prep {
        self.clock.time(|| {
            let cases = steps
                .iter()
                .enumerate()
                .map(|(c, steps)| {
                    let models: Vec<Model> = chunk
                        .iter()
                        .map(|p| self.model(&self.cases.params(c, p)))
                        .collect();
                    let discs: Vec<Vec<Discrete>> = if self.integrator == Integrator::Rk4 {
                        Vec::new()
                    } else {
                        steps
                            .iter()
                            .map(|&dt| models.iter().map(|m| Discrete::new(m, dt)).collect())
                            .collect()
                    };
                    CasePrep { models, discs }
                })
                .collect();
            Prep { cases }
        })
    }

    /// Scenario `k` of a prepared batch: its method and the metrics per design.
    fn run_scenario(&self, k: usize, prep: &Prep, steps: &[Vec<f64>]) -> (Method, Vec<Metrics>) {
        let s = &self.scenarios[k];
        let case = self.cases.of_scenario(k);
        let (models, steps) = (&prep.cases[case].models, &steps[case]);
        self.clock.time(|| match &s.kind {
            PreparedKind::Time {
                ex, wk, road_trapz, ..
            } => {
                let sc = batch::Scenario {
                    ex,
                    wk,
                    road_trapz: *road_trapz,
                };
                let m = if self.integrator == Integrator::Rk4 {
                    models
                        .iter()
                        .map(|m| batch::metrics_one(m, &sc, Integrator::Rk4, None))
                        .collect()
                } else {
                    let i = steps.iter().position(|&d| d == ex.dt()).unwrap_or(0);
                    let d: Vec<&Discrete> = prep.cases[case].discs[i].iter().collect();
                    batch::metrics(models, &d, &sc, self.integrator)
                };
                (Method::Time, m)
            }
            PreparedKind::Spectral(g) => (
                Method::Spectral,
                models.iter().map(|m| s.spectral(g, m)).collect(),
            ),
        })
    }

    /// Appends a batch of `n` designs to `out`, given its per-scenario results in scenario
    /// order.
    fn gather(
        &self,
        out: &mut Vec<Vec<ScenarioResult>>,
        n: usize,
        results: Vec<(Method, Vec<Metrics>)>,
    ) {
        let mut per_design: Vec<Vec<ScenarioResult>> = (0..n)
            .map(|_| Vec::with_capacity(self.scenarios.len()))
            .collect();
        for (s, (method, metrics)) in self.scenarios.iter().zip(results) {
            for (d, m) in per_design.iter_mut().zip(metrics) {
                d.push(ScenarioResult {
                    name: s.name.clone(),
                    method,
                    metrics: m,
                });
            }
        }
        out.extend(per_design);
    }

    /// The same metrics from the recorded time histories (the reference path of the tests).
    pub fn scenario_metrics_recorded(&self, p: &Params) -> Vec<ScenarioResult> {
        self.per_scenario(p, |_, model, ex, _, wk, _| {
            let r = simulate(model, ex, self.integrator);
            let qdd = ex.qdd_all();
            let sig = Signals {
                dt: ex.dt(),
                lead: ex.lead(),
                wk_state: ex.initial(model, Some(wk)).wk,
                seat_acc: &r.seat_acc,
                road_acc: &qdd,
                tyre_deflection: &r.tyre_deflection,
                suspension_travel: &r.suspension_travel,
            };
            metrics::compute(&sig, wk)
        })
    }

    /// Evaluates a design: metrics, exposure, penalty and the objective value.
    pub fn evaluate(&self, p: &Params) -> Evaluation {
        self.clock
            .time(|| self.assemble(p, self.scenario_metrics(p)))
    }

    /// Thread nanoseconds spent evaluating designs since the objective was prepared, summed over
    /// threads: [`Self::evaluate`], and [`Self::evaluate_batch`] and [`Self::evaluate_many`]
    /// (or their `scenario_metrics_*`) timed per task (a batch's preparation, each scenario run,
    /// the assembly), since the tasks of one call may run on several threads.
    pub fn kernel_nanos(&self) -> u64 {
        self.clock.nanos()
    }

    /// Evaluates several designs with the batched kernel on the calling thread; element i is
    /// bit-identical to `evaluate(&ps[i])`.
    pub fn evaluate_batch(&self, ps: &[Params]) -> Vec<Evaluation> {
        // Timed in parts: the preparation and each scenario (as the tasks of `evaluate_many`).
        self.assemble_all(ps, self.scenario_metrics_batch(ps))
    }

    /// [`Self::evaluate_batch`] spread over the current rayon pool
    /// ([`Self::scenario_metrics_many`]); bit for bit the same.
    pub fn evaluate_many(&self, ps: &[Params]) -> Vec<Evaluation> {
        self.assemble_all(ps, self.scenario_metrics_many(ps))
    }

    /// The evaluations of designs from their scenario metrics, timed.
    fn assemble_all(&self, ps: &[Params], metrics: Vec<Vec<ScenarioResult>>) -> Vec<Evaluation> {
        self.clock.time(|| {
            ps.iter()
                .zip(metrics)
                .map(|(p, s)| self.assemble(p, s))
                .collect()
        })
    }

    /// The objective of a design from its scenario metrics.
    fn assemble(&self, p: &Params, scenarios: Vec<ScenarioResult>) -> Evaluation {
        let a_w = scenarios
            .iter()
            .map(|r| r.metrics.wk_rms)
            .fold(0.0, f64::max);
        let ex = self.cfg.exposure();
        let exposure = exposure::assess(a_w, ex.hours, ex.standard);
        let goals = self.goals(p, &scenarios, &exposure);
        let c = self.cfg.constraints();
        let verdict =
            constraints::Verdict::of(c, self.cfg.quantity_constraints(), &scenarios, || {
                self.reader(p, &scenarios, &exposure)
            });
        let (violation, feasible) = (verdict.violation, verdict.feasible);
        let penalty = c.rho * violation;
        let value = goals.value(penalty);
        // A limit exceeded by less than a rounding error still counts as a violation.
        let violation = if feasible {
            0.0
        } else {
            f64::max(violation, f64::MIN_POSITIVE)
        };
        let mut objective = ObjectiveParts {
            raw: goals.raw,
            exposure_weight: goals.exposure_weight,
            penalty,
            value,
        };
        let failure = first_non_finite(&scenarios, &objective, &exposure).or(verdict.failure);
        let (feasible, violation) = if failure.is_some() {
            // A NaN maximum is skipped by f64::max above and would pass as feasible: a design
            // that is not a number is neither feasible nor better than any that is.
            objective.value = f64::INFINITY;
            (false, f64::INFINITY)
        } else {
            (feasible, violation)
        };
        Evaluation {
            design: *p,
            scenarios,
            objective,
            exposure,
            feasible,
            violation,
            failure,
            constraints: verdict.listing,
            objectives: goals.terms,
        }
    }
}

/// The value of one metric kind.
pub fn metric_value(m: &Metrics, k: MetricKind) -> f64 {
    match k {
        MetricKind::AccelRatio => m.accel_ratio,
        MetricKind::PeakSeatAccel => m.peak_seat_accel,
        MetricKind::RmsSeatAccel => m.rms_seat_accel,
        MetricKind::WkRms => m.wk_rms,
        MetricKind::Vdv => m.vdv,
        MetricKind::Mtvv => m.mtvv,
        MetricKind::CrestFactor => m.crest_factor,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    /// The plan's batches cover the list in order, in `shares` shares whose sizes differ by at
    /// most one design, each cut as `batch::chunk_sizes` cuts it.
    #[test]
    fn the_plan_cuts_near_equal_shares_into_cheap_batches() {
        for n in 0..120 {
            for shares in 1..=4 {
                let plan = plan_chunks(n, shares);
                let mut at = 0;
                for r in &plan {
                    assert_eq!(r.start, at, "n {n} shares {shares}");
                    assert!(!r.is_empty() && r.len() <= batch::LANES);
                    at = r.end;
                }
                assert_eq!(at, n);
                if shares == 1 {
                    let sizes: Vec<usize> = plan.iter().map(|r| r.len()).collect();
                    assert_eq!(sizes, batch::chunk_sizes(n));
                }
            }
        }
        // 52 designs in two shares (one scenario on two threads): 26 each, 16 + 10.
        assert_eq!(plan_chunks(52, 2), vec![0..16, 16..26, 26..42, 42..52]);
        assert_eq!(plan_chunks(3, 8), vec![0..1, 1..2, 2..3]);
        assert_eq!(gcd(2, 2), 2);
        assert_eq!(gcd(4, 6), 2);
        assert_eq!(gcd(3, 1), 1);
    }

    const PAPER: &str = include_str!("../../configs/paper.toml");

    fn paper(sets: &[&str]) -> Objective {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let cfg = Config::parse_with_sets(PAPER, "paper.toml", &sets)
            .expect("paper config parses")
            .validate()
            .expect("paper config validates");
        Objective::new(&cfg).expect("objective")
    }

    fn design(o: &Objective) -> Params {
        let mut p = o.config().params();
        p.ksp = 34e3;
        p.csp = 2100.0;
        p.kse = 3e3;
        p.cse = 1000.0;
        p
    }

    /// Independent reference: a C kernel written from the paper's equations apart from this
    /// code (`limit exact 2000` and `limit rk4 2000`)
    /// prints J_last = 0.004226646 (exact) and 0.004227330 (RK4) for the design (34e3, 2100,
    /// 3e3, 1000) on the two linear bumps, with J = sum over scenarios of
    /// sum_{k<N} |z3''_k| / sum_{k<N} |q''_k| (rectangle rule). The same sums over our responses
    /// must give the same figure to the digits it prints.
    #[test]
    fn paper_bumps_match_the_c_reference_kernel() {
        for (integrator, want) in [("exact", 0.004226646), ("rk4", 0.004227330)] {
            let set = format!("simulation.integrator=\"{integrator}\"");
            let o = paper(&["nonlinear.tyre_liftoff=false", &set]);
            let p = design(&o);
            let mut j = 0.0;
            for i in 0..o.scenarios().len() {
                let (r, ex) = o.response(i, &p).expect("time-domain scenario");
                let n = ex.steps();
                let qdd = ex.qdd();
                let sa: f64 = r.seat_acc[..n].iter().map(|v| v.abs()).sum();
                let sq: f64 = qdd[..n].iter().map(|v| v.abs()).sum();
                j += sa / sq;
            }
            assert!(
                (j - want).abs() / want < 2e-7,
                "{integrator}: J = {j:.9}, C kernel {want}"
            );
        }
    }

    /// The streamed metrics are the recorded ones, bit for bit, on every path.
    #[test]
    fn streamed_metrics_equal_recorded_metrics_bit_for_bit() {
        for sets in [
            vec![],
            vec![
                "nonlinear.tyre_liftoff=false",
                "simulation.integrator=\"exact\"",
            ],
            vec!["simulation.integrator=\"rk4\""],
            vec!["simulation.window=0.4"],
            vec![
                "scenario.0={name=\"e\", road=\"iso8608\", class=\"E\", speed_kmh=50.0, components=40, lead_in=0.1}",
                "scenario.1={name=\"s\", road=\"sine\", speed_kmh=50.0, lambda=0.8}",
            ],
        ] {
            let o = paper(&sets);
            for p in [o.config().params(), design(&o)] {
                assert_eq!(
                    o.scenario_metrics(&p),
                    o.scenario_metrics_recorded(&p),
                    "{sets:?}"
                );
            }
        }
    }

    const ROUGH: &str = include_str!("../../configs/rough-road.toml");

    fn rough(sets: &[String]) -> Objective {
        let cfg = Config::parse_with_sets(ROUGH, "rough-road.toml", sets)
            .expect("rough config")
            .validate()
            .expect("rough config validates");
        Objective::new(&cfg).expect("objective")
    }

    /// One record of the rough road in the time domain (steady-state start): the metrics,
    /// the standard deviations of travel and tyre deflection over the record, and the a_w of
    /// an infinitely long record of the same synthesised road (the sum over its cosines of
    /// A_i^2 / 2 |Wk(w_i) w_i^2 Z3(w_i)|^2, with the digital Wk), which the record tends to.
    struct RoughRecord {
        seed: u64,
        window: f64,
        time: Metrics,
        sigma_travel: f64,
        sigma_tyre: f64,
        limit_aw: f64,
    }

    fn rough_records(cases: &[(u64, f64)]) -> Vec<RoughRecord> {
        use rayon::prelude::*;
        cases
            .par_iter()
            .map(|&(seed, window)| {
                let o = rough(&[
                    "scenario.0.method=\"time\"".to_string(),
                    format!("scenario.0.road_seed={seed}"),
                    format!("simulation.window={window}"),
                ]);
                let p = o.config().params();
                let m = o.model(&p);
                let time = o.scenario_metrics(&p)[0].metrics;
                let (r, _) = o.response(0, &p).expect("time-domain scenario");
                let PreparedKind::Time { wk, .. } = &o.scenarios()[0].kind else {
                    panic!("time-domain scenario");
                };
                let road = build_road(&o.config().scenarios()[0], 1.0).expect("road");
                let c = road.cosines().expect("a sum of cosines");
                let mut limit = 0.0;
                for i in 0..c.amplitude.len() {
                    let w = c.omega[i];
                    let acc = m.displacement_response(w)[2] * (-w * w * c.amplitude[i]);
                    let h = wk.response(w / (2.0 * std::f64::consts::PI));
                    limit += (h * acc).norm_sqr() / 2.0;
                }
                let l = r.lead;
                RoughRecord {
                    seed,
                    window,
                    time,
                    sigma_travel: crate::physics::metrics::rms(&r.suspension_travel[l..]),
                    sigma_tyre: crate::physics::metrics::rms(&r.tyre_deflection[l..]),
                    limit_aw: limit.sqrt(),
                }
            })
            .collect()
    }

    fn rough_spectral(sets: &[&str]) -> crate::physics::spectral::SpectralResult {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let o = rough(&sets);
        let PreparedKind::Spectral(g) = &o.scenarios()[0].kind else {
            panic!("rough road scenario 0 is spectral");
        };
        g.evaluate_with_rates(&o.model(&o.config().params()))
    }

    /// 120 s time-domain records of the rough road (class E at 100 km/h, the
    /// bundled config's initial design), started in their steady state, against the exact
    /// spectral values, road seeds 1-4: the standard deviations of suspension travel and tyre
    /// deflection within 2%, a_w within 1% for seeds 1, 2 and 4. Seed 3 misses a_w by 1.2% at
    /// 120 s: a finite record of a sum of cosines keeps cross terms between neighbouring
    /// components (1 / (dw T) is not small for components 0.7% apart near 1 Hz), so its
    /// 480 s record must come within 0.3%, and every seed's infinitely long record (the sum
    /// over the cosines) within 0.05% of the spectral a_w: the synthesis is right, the scatter
    /// is the record's. And the spectral expected maximum over 120 s (Davenport) against the
    /// record maxima of road seeds 1-8: their mean within 10% of it, with 3 sigma below it,
    /// for the travel, the tyre deflection and the seat acceleration.
    #[test]
    fn rough_road_time_domain_matches_spectral_over_120_s() {
        let spectral = rough_spectral(&[]);
        let mut cases: Vec<(u64, f64)> = (1..=8).map(|s| (s, 120.0)).collect();
        cases.push((3, 480.0));
        let records = rough_records(&cases);
        for r in records.iter().filter(|r| r.seed <= 4) {
            let aw_bound = match (r.seed, r.window) {
                (3, 120.0) => 0.015,
                (3, _) => 0.003,
                _ => 0.01,
            };
            for (name, t, f, bound) in [
                ("a_w", r.time.wk_rms, spectral.a_w, aw_bound),
                ("a_w of the infinite record", r.limit_aw, spectral.a_w, 5e-4),
                ("sigma travel", r.sigma_travel, spectral.sigma_travel, 0.02),
                ("sigma tyre", r.sigma_tyre, spectral.sigma_tyre, 0.02),
            ] {
                let rel = (t - f) / f;
                eprintln!(
                    "seed {} {} s: {name} time {t:.6} spectral {f:.6} ({:+.2}%)",
                    r.seed,
                    r.window,
                    100.0 * rel
                );
                assert!(
                    rel.abs() < bound,
                    "seed {} {} s: {name} time {t}, spectral {f}",
                    r.seed,
                    r.window
                );
            }
        }
        let expected =
            rough_spectral(&["spectral.peaks=\"expected-max\"", "spectral.duration=120"]);
        let m = expected.metrics_with(120.0, crate::physics::spectral::Peaks::ExpectedMax, 120.0);
        let three = expected.metrics(120.0);
        let at_120: Vec<&RoughRecord> = records.iter().filter(|r| r.window == 120.0).collect();
        let n = at_120.len() as f64;
        let mean = |f: fn(&Metrics) -> f64| at_120.iter().map(|r| f(&r.time)).sum::<f64>() / n;
        for (name, mean, want, three_sigma) in [
            (
                "travel",
                mean(|m| m.max_suspension_travel),
                m.max_suspension_travel,
                three.max_suspension_travel,
            ),
            (
                "tyre",
                mean(|m| m.max_tyre_deflection),
                m.max_tyre_deflection,
                three.max_tyre_deflection,
            ),
            (
                "seat acceleration",
                mean(|m| m.peak_seat_accel),
                m.peak_seat_accel,
                three.peak_seat_accel,
            ),
        ] {
            eprintln!(
                "{name}: mean record maximum {mean:.6}, expected maximum {want:.6} ({:+.1}%), 3 sigma {three_sigma:.6}",
                100.0 * (mean - want) / want
            );
            assert!(
                (mean - want).abs() < 0.1 * want,
                "{name}: mean max {mean}, expected {want}"
            );
            assert!(
                three_sigma < want,
                "{name}: 3 sigma {three_sigma}, expected max {want}"
            );
        }
    }

    /// The bundled 10 s record of the rough road in the time domain has no start transient:
    /// the RMS of a_w(t) and of the suspension travel over its first second lies within the
    /// mean +- 3 standard deviations of the RMS over each of the other nine seconds, for road
    /// seeds 1-4. From rest the first second is far outside (the test can fail).
    #[test]
    fn a_ten_second_record_has_no_start_transient() {
        let per_second = |start: &str, seed: u64| -> [Vec<f64>; 2] {
            let o = rough(&[
                "scenario.0.method=\"time\"".to_string(),
                format!("scenario.0.road_seed={seed}"),
                format!("scenario.0.start=\"{start}\""),
            ]);
            let p = o.config().params();
            let (r, ex) = o.response(0, &p).expect("time-domain scenario");
            let PreparedKind::Time { wk, .. } = &o.scenarios()[0].kind else {
                panic!("time-domain scenario");
            };
            let init = ex.initial(&o.model(&p), Some(wk));
            let aw = wk.apply_from(&r.seat_acc, &init.wk);
            let per = (1.0 / ex.dt()).round() as usize;
            let l = r.lead;
            let rms_of = |x: &[f64]| -> Vec<f64> {
                x[l..l + 10 * per]
                    .chunks(per)
                    .map(crate::physics::metrics::rms)
                    .collect()
            };
            [rms_of(&aw), rms_of(&r.suspension_travel)]
        };
        let outside = |v: &[f64]| {
            let rest = &v[1..];
            let mean = rest.iter().sum::<f64>() / rest.len() as f64;
            let sd = (rest.iter().map(|x| (x - mean).powi(2)).sum::<f64>()
                / (rest.len() - 1) as f64)
                .sqrt();
            (v[0] - mean).abs() / sd
        };
        for seed in 1..=4 {
            for (what, v) in ["a_w", "travel"]
                .iter()
                .zip(per_second("steady-state", seed))
            {
                let z = outside(&v);
                eprintln!(
                    "seed {seed} {what}: first second {:.4} at {z:.2} sd ({v:.4?})",
                    v[0]
                );
                assert!(
                    z < 3.0,
                    "seed {seed} {what}: first second at {z:.2} sd: {v:?}"
                );
            }
        }
        let [aw, travel] = per_second("rest", 1);
        assert!(
            outside(&aw) > 3.0 && outside(&travel) > 3.0,
            "rest: {aw:?} {travel:?}"
        );
    }

    #[test]
    fn objective_parts_compose() {
        let o = paper(&[]);
        let e = o.evaluate(&o.config().params());
        let raw: f64 = e.scenarios.iter().map(|s| s.metrics.accel_ratio).sum();
        assert_eq!(e.objective.raw, raw);
        assert_eq!(
            e.objective.value,
            e.objective.raw * e.objective.exposure_weight * (1.0 + e.objective.penalty)
        );
        assert!(e.feasible && e.objective.penalty == 0.0);
        assert_eq!(
            e.exposure.a_w,
            e.scenarios
                .iter()
                .map(|s| s.metrics.wk_rms)
                .fold(0.0, f64::max)
        );
    }

    #[test]
    fn violated_constraint_is_penalised() {
        let o = paper(&["constraints.max_tyre_deflection=0.02"]);
        let e = o.evaluate(&o.config().params());
        let g = e
            .scenarios
            .iter()
            .map(|s| s.metrics.max_tyre_deflection)
            .fold(0.0, f64::max);
        assert!(!e.feasible);
        let want = 10.0 * (g / 0.02 - 1.0);
        assert!((e.objective.penalty - want).abs() < 1e-12 * want);
    }

    #[test]
    fn exposure_weight_applies_above_the_action_value() {
        let o = paper(&[
            "exposure.standard=\"directive\"",
            "exposure.hours=24",
            "scenario.0.metric=\"wk_rms\"",
        ]);
        let e = o.evaluate(&o.config().params());
        let want = (e.exposure.points / 100.0).max(1.0);
        assert_eq!(e.objective.exposure_weight, want);
        let o2 = paper(&[
            "exposure.standard=\"directive\"",
            "exposure.hours=24",
            "exposure.weight=false",
        ]);
        assert_eq!(
            o2.evaluate(&o2.config().params()).objective.exposure_weight,
            1.0
        );
    }
}
