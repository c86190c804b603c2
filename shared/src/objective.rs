//! The objective a design is scored by (DESIGN sections 3-4): a weighted sum of one metric per
//! scenario, times the exposure weight, times the constraint penalty.
//!
//! ```text
//! J     = sum_s weight_s * metric_s                       ("raw")
//! w     = max(1, P / P_action)                            ("exposure_weight", 1 if disabled)
//! pen   = rho * sum_i max(0, g_i / limit_i - 1)           ("penalty")
//! value = J * w * (1 + pen)
//! ```
//!
//! g_i is the worst value over the scenarios of each enabled constraint (max tyre deflection,
//! max suspension travel). The exposure is assessed on the largest a_w of the scenarios (the
//! design is judged by its worst load case). Everything that does not depend on the design (road
//! samples, Wk filters, spectral grids) is prepared once in [`Objective::new`], so an evaluation
//! only discretises and steps the model.

use crate::batch;
use crate::config::{Config, ConfigError, Method, MetricKind, RoadKind, Scenario};
use crate::exposure::{self, Exposure};
use crate::integrate::{needs_midpoints, simulate, Discrete, Excitation, Integrator, Response};
use crate::metrics::{self, Metrics, Signals};
use crate::model::{Model, Nonlinear, Params};
use crate::road::{Iso8608Road, ProfileRoad, Road};
use crate::spectral::SpectralGrid;
use crate::wk::WkFilter;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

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
}

/// The objective of a config, ready to evaluate designs.
#[derive(Debug, Clone)]
pub struct Objective {
    cfg: Config,
    nl: Nonlinear,
    integrator: Integrator,
    scenarios: Vec<Prepared>,
}

/// Builds the road of a time-domain scenario. The first natural frequency is needed for a sine
/// road given by `lambda`.
pub fn build_road(s: &Scenario, first_natural_hz: f64) -> Result<Road, ConfigError> {
    let v = s.speed();
    Ok(match s.road {
        RoadKind::Bump => Road::bump(
            s.height.unwrap_or(0.05),
            s.length.unwrap_or(0.05),
            s.correction.unwrap_or(2.5),
            v,
        ),
        RoadKind::Sine => {
            let h = s.height.unwrap_or(0.05);
            match (s.wavelength, s.lambda) {
                (Some(l), _) => Road::sine_wavelength(h, l, v),
                (None, Some(lambda)) => {
                    Road::sine_omega(h, lambda * 2.0 * std::f64::consts::PI * first_natural_hz)
                }
                (None, None) => Road::sine_wavelength(h, 1.0, v),
            }
        }
        RoadKind::Iso8608 => {
            let class = s.class.unwrap_or(crate::road::RoadClass::A);
            Road::Iso8608 {
                road: Arc::new(Iso8608Road::new(
                    class,
                    s.road_seed.unwrap_or(1),
                    s.n_min.unwrap_or(0.01),
                    s.n_max.unwrap_or(10.0),
                    s.components.unwrap_or(1000),
                )),
                speed: v,
            }
        }
        RoadKind::Profile => {
            let path = s.path.clone().unwrap_or_default();
            let road = ProfileRoad::from_csv(&path).map_err(|e| ConfigError::Invalid {
                key: format!("scenario `{}`.path", s.display_name()),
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

impl Objective {
    /// Prepares every scenario of a validated config.
    pub fn new(cfg: &Config) -> Result<Objective, ConfigError> {
        let nl = cfg.nonlinear.to_model();
        let integrator = cfg.simulation.integrator;
        let base = Model::new(cfg.params(), nl);
        let f1 = base.natural_frequencies()[0];
        let mut scenarios = Vec::with_capacity(cfg.scenarios.len());
        for (i, s) in cfg.scenarios.iter().enumerate() {
            let window = s.window.unwrap_or(cfg.simulation.window);
            let dt = s.dt.unwrap_or(cfg.simulation.dt);
            let kind = match s.method {
                Method::Spectral => PreparedKind::Spectral(SpectralGrid::new(
                    s.class.unwrap_or(crate::road::RoadClass::A),
                    s.speed(),
                    s.n_min.unwrap_or(0.01),
                    s.n_max.unwrap_or(10.0),
                    cfg.spectral.points,
                )),
                Method::Time => {
                    let road = build_road(s, f1)?;
                    let lead = (s.lead_in() / dt).round() as usize;
                    if let Road::Profile { road: p, speed } = &road {
                        let need = speed * (window + lead as f64 * dt);
                        if p.length() < need {
                            return Err(ConfigError::Invalid {
                                key: format!("scenario[{i}].path"),
                                value: s.path.as_ref().map(|p| p.display().to_string()).unwrap_or_default(),
                                reason: format!(
                                    "profile is {:.3} m long; the lead-in and window need {need:.3} m at {} km/h",
                                    p.length(),
                                    s.speed_kmh
                                ),
                            });
                        }
                    }
                    let n = (window / dt).round() as usize;
                    let ex = Excitation::with_start(
                        &road,
                        dt,
                        lead,
                        n,
                        needs_midpoints(&base, integrator),
                        s.start(),
                    );
                    let qdd = ex.qdd();
                    PreparedKind::Time {
                        ex,
                        road_trapz: metrics::trapz_abs(&qdd, dt),
                        qdd,
                        wk: Box::new(WkFilter::new(1.0 / dt)),
                    }
                }
            };
            scenarios.push(Prepared {
                name: s.display_name(),
                weight: s.weight,
                metric: s.metric,
                window,
                kind,
            });
        }
        Ok(Objective {
            cfg: cfg.clone(),
            nl,
            integrator,
            scenarios,
        })
    }

    /// The prepared scenarios.
    pub fn scenarios(&self) -> &[Prepared] {
        &self.scenarios
    }

    /// The config this objective was built from.
    pub fn config(&self) -> &Config {
        &self.cfg
    }

    /// The model of a design.
    pub fn model(&self, p: &Params) -> Model {
        Model::new(*p, self.nl)
    }

    /// Simulates time-domain scenario `i` (None for a spectral one), for traces and plots.
    pub fn response(&self, i: usize, p: &Params) -> Option<(Response, &Excitation)> {
        match &self.scenarios.get(i)?.kind {
            PreparedKind::Time { ex, .. } => {
                Some((simulate(&self.model(p), ex, self.integrator), ex))
            }
            PreparedKind::Spectral(_) => None,
        }
    }

    /// Metrics of every scenario for a design, with `time` computing those of a time-domain
    /// scenario from (model, sampled road, q'', Wk filter, trapezoid integral of |q''|).
    fn per_scenario(
        &self,
        p: &Params,
        mut time: impl FnMut(&Model, &Excitation, &[f64], &WkFilter, f64) -> Metrics,
    ) -> Vec<ScenarioResult> {
        let model = self.model(p);
        self.scenarios
            .iter()
            .map(|s| {
                let (method, metrics) = match &s.kind {
                    PreparedKind::Time {
                        ex,
                        qdd,
                        wk,
                        road_trapz,
                    } => (Method::Time, time(&model, ex, qdd, wk, *road_trapz)),
                    PreparedKind::Spectral(g) => {
                        (Method::Spectral, g.evaluate(&model).metrics(s.window))
                    }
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
    /// step share one exact discretisation.
    pub fn scenario_metrics(&self, p: &Params) -> Vec<ScenarioResult> {
        let mut discs: Vec<(f64, Discrete)> = Vec::new();
        let integrator = self.integrator;
        self.per_scenario(p, |model, ex, _, wk, road_trapz| {
            let dt = ex.dt();
            let disc = if integrator == Integrator::Rk4 {
                None
            } else {
                let i = match discs.iter().position(|(d, _)| *d == dt) {
                    Some(i) => i,
                    None => {
                        discs.push((dt, Discrete::new(model, dt)));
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
    /// batched kernel: element i is bit-identical to `scenario_metrics(&ps[i])`.
    pub fn scenario_metrics_batch(&self, ps: &[Params]) -> Vec<Vec<ScenarioResult>> {
        let mut out = Vec::with_capacity(ps.len());
        // The distinct steps of the time-domain scenarios: one discretisation per design each.
        let mut steps: Vec<f64> = Vec::new();
        for s in &self.scenarios {
            if let PreparedKind::Time { ex, .. } = &s.kind {
                if !steps.contains(&ex.dt()) {
                    steps.push(ex.dt());
                }
            }
        }
        for chunk in ps.chunks(batch::LANES) {
            let models: Vec<Model> = chunk.iter().map(|p| self.model(p)).collect();
            let discs: Vec<Vec<Discrete>> = if self.integrator == Integrator::Rk4 {
                Vec::new()
            } else {
                steps
                    .iter()
                    .map(|&dt| models.iter().map(|m| Discrete::new(m, dt)).collect())
                    .collect()
            };
            let mut per_design: Vec<Vec<ScenarioResult>> = (0..chunk.len())
                .map(|_| Vec::with_capacity(self.scenarios.len()))
                .collect();
            for s in &self.scenarios {
                let (method, metrics): (Method, Vec<Metrics>) = match &s.kind {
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
                            let d: Vec<&Discrete> = discs[i].iter().collect();
                            batch::metrics(&models, &d, &sc, self.integrator)
                        };
                        (Method::Time, m)
                    }
                    PreparedKind::Spectral(g) => (
                        Method::Spectral,
                        models
                            .iter()
                            .map(|m| g.evaluate(m).metrics(s.window))
                            .collect(),
                    ),
                };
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
        out
    }

    /// The same metrics from the recorded time histories (the reference path of the tests).
    pub fn scenario_metrics_recorded(&self, p: &Params) -> Vec<ScenarioResult> {
        self.per_scenario(p, |model, ex, _, wk, _| {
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
        self.assemble(p, self.scenario_metrics(p))
    }

    /// Evaluates several designs with the batched kernel; element i is bit-identical to
    /// `evaluate(&ps[i])`.
    pub fn evaluate_batch(&self, ps: &[Params]) -> Vec<Evaluation> {
        ps.iter()
            .zip(self.scenario_metrics_batch(ps))
            .map(|(p, s)| self.assemble(p, s))
            .collect()
    }

    /// The objective of a design from its scenario metrics.
    fn assemble(&self, p: &Params, scenarios: Vec<ScenarioResult>) -> Evaluation {
        let raw: f64 = self
            .scenarios
            .iter()
            .zip(&scenarios)
            .map(|(s, r)| s.weight * metric_value(&r.metrics, s.metric))
            .sum();
        let a_w = scenarios
            .iter()
            .map(|r| r.metrics.wk_rms)
            .fold(0.0, f64::max);
        let ex = &self.cfg.exposure;
        let exposure = exposure::assess(a_w, ex.hours, ex.standard);
        let exposure_weight = if ex.weight {
            exposure::weight(&exposure)
        } else {
            1.0
        };
        let c = &self.cfg.constraints;
        let mut violation = 0.0;
        let mut feasible = true;
        if c.tyre_deflection {
            let g = scenarios
                .iter()
                .map(|r| r.metrics.max_tyre_deflection)
                .fold(0.0, f64::max);
            violation += (g / c.max_tyre_deflection - 1.0).max(0.0);
            feasible &= g <= c.max_tyre_deflection;
        }
        if c.suspension_travel {
            let g = scenarios
                .iter()
                .map(|r| r.metrics.max_suspension_travel)
                .fold(0.0, f64::max);
            violation += (g / c.max_suspension_travel - 1.0).max(0.0);
            feasible &= g <= c.max_suspension_travel;
        }
        let penalty = c.rho * violation;
        let value = raw * exposure_weight * (1.0 + penalty);
        Evaluation {
            design: *p,
            scenarios,
            objective: ObjectiveParts {
                raw,
                exposure_weight,
                penalty,
                value,
            },
            exposure,
            feasible,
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

    const PAPER: &str = include_str!("../../configs/paper.toml");

    fn paper(sets: &[&str]) -> Objective {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let cfg = Config::parse_with_sets(PAPER, "paper.toml", &sets).expect("paper config parses");
        cfg.validate().expect("paper config validates");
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

    /// Independent reference: ../shared/bench/limit.c (`limit exact 2000` and `limit rk4 2000`)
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
