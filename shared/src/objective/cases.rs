//! The load cases of an objective: the distinct vehicles its scenarios are driven with
//! (`[scenario.vehicle]`, see [`LoadCase`]), and which one each scenario takes. The batched
//! kernel builds a design's models and exact discretisations once per load case (and step),
//! not once per scenario; a config without load cases has one case, the empty one, whose
//! models are the design's own.

use crate::config::{LoadCase, Scenario};
use crate::physics::model::Params;

/// The distinct load cases of a config's scenarios, in the order of the first scenario that
/// takes each, and the case of every scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadCases {
    cases: Vec<LoadCase>,
    of_scenario: Vec<usize>,
}

impl LoadCases {
    /// The load cases of `scenarios` (two scenarios with equal overrides share one case).
    pub fn of(scenarios: &[Scenario]) -> LoadCases {
        let mut cases: Vec<LoadCase> = Vec::new();
        let of_scenario = scenarios
            .iter()
            .map(|s| match cases.iter().position(|c| *c == s.vehicle) {
                Some(c) => c,
                None => {
                    cases.push(s.vehicle);
                    cases.len() - 1
                }
            })
            .collect();
        LoadCases { cases, of_scenario }
    }

    /// How many distinct cases.
    pub fn len(&self) -> usize {
        self.cases.len()
    }

    /// Whether there is no case (a config without scenarios).
    pub fn is_empty(&self) -> bool {
        self.cases.is_empty()
    }

    /// The case scenario `i` is driven with (an index below [`Self::len`]).
    pub fn of_scenario(&self, i: usize) -> usize {
        self.of_scenario[i]
    }

    /// Design `p` on case `c`'s vehicle.
    pub fn params(&self, c: usize, p: &Params) -> Params {
        self.cases[c].apply(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Config, ValidConfig};
    use crate::objective::{Objective, ScenarioResult};

    const PAPER: &str = include_str!("../../../configs/paper.toml");

    fn config(sets: &[&str]) -> ValidConfig {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        Config::parse_with_sets(PAPER, "paper.toml", &sets)
            .expect("paper config parses")
            .validate()
            .expect("paper config validates")
    }

    fn objective(sets: &[&str]) -> Objective {
        Objective::new(&config(sets)).expect("objective")
    }

    fn bits(r: &[ScenarioResult]) -> Vec<(String, Vec<u64>)> {
        r.iter()
            .map(|s| {
                let v = s.metrics.named().iter().map(|(_, v)| v.to_bits()).collect();
                (s.name.clone(), v)
            })
            .collect()
    }

    /// A soft and a stiff design of the paper's box.
    fn designs(o: &Objective) -> Vec<Params> {
        let mut soft = o.config().params();
        (soft.ksp, soft.kse) = (12e3, 3.2e3);
        let mut stiff = o.config().params();
        (stiff.ksp, stiff.csp, stiff.cse) = (38e3, 2400.0, 2500.0);
        vec![soft, stiff]
    }

    /// Scenarios with equal overrides share a case; an empty case is the design itself.
    #[test]
    fn equal_overrides_share_one_case_and_an_empty_case_is_the_design() {
        let cfg = config(&[
            "scenario.0.vehicle.ms=300",
            "scenario.1.vehicle={ ms = 300.0 }",
        ]);
        let cases = LoadCases::of(cfg.scenarios());
        assert_eq!((cases.len(), cases.of_scenario(1)), (1, 0));
        let p = cfg.params();
        assert_eq!(cases.params(0, &p).ms, 300.0);
        assert_eq!(cases.params(0, &p).mp, p.mp);
        let plain = LoadCases::of(config(&["scenario.1.vehicle.mp=110"]).scenarios());
        assert_eq!((plain.len(), plain.of_scenario(1)), (2, 1));
        assert_eq!(plain.params(0, &p), p);
        assert_eq!(plain.params(1, &p).mp, 110.0);
    }

    /// `case_params` applies scenario i's overrides, and only to that scenario.
    #[test]
    fn case_params_puts_a_design_on_its_scenario_s_vehicle() {
        let o = objective(&["scenario.1.vehicle.mp=110", "scenario.1.vehicle.kt=150000"]);
        let p = designs(&o)[1];
        assert_eq!(o.case_params(0, &p), p);
        let q = o.case_params(1, &p);
        assert_eq!((q.mp, q.kt), (110.0, 150e3));
        assert_eq!((q.ksp, q.csp, q.ms, q.mu), (p.ksp, p.csp, p.ms, p.mu));
    }

    /// A laden case (`ms = 300` on one scenario) gives, on that scenario, the bits of a config
    /// whose `[vehicle] ms = 300`, and on the other the bits of the plain config: on every
    /// path (one design, batched, planned over 1 and 2 threads, recorded) and integrator.
    #[test]
    fn a_laden_case_scores_its_scenario_as_a_laden_config_bit_for_bit() {
        for extra in [
            vec![],
            vec![
                "nonlinear.tyre_liftoff=false",
                "simulation.integrator=\"exact\"",
            ],
            vec!["simulation.integrator=\"rk4\"", "simulation.window=0.3"],
        ] {
            let with = |more: &[&str]| {
                let mut sets = extra.clone();
                sets.extend_from_slice(more);
                objective(&sets)
            };
            let case = with(&["scenario.1.vehicle.ms=300"]);
            let laden = with(&["vehicle.ms=300"]);
            let plain = with(&[]);
            let ps = designs(&case);
            let batch = case.scenario_metrics_batch(&ps);
            for (k, p) in ps.iter().enumerate() {
                let one = case.scenario_metrics(p);
                let mut laden_p = *p;
                laden_p.ms = 300.0;
                let want = [
                    bits(&plain.scenario_metrics(p))[0].clone(),
                    bits(&laden.scenario_metrics(&laden_p))[1].clone(),
                ];
                assert_eq!(bits(&one), want, "{extra:?}");
                assert_eq!(bits(&batch[k]), want, "{extra:?}");
                assert_eq!(bits(&case.scenario_metrics_recorded(p)), want, "{extra:?}");
            }
            assert_ne!(
                bits(&batch[0])[1],
                bits(&plain.scenario_metrics(&ps[0]))[1],
                "the case moves its scenario"
            );
            for threads in [1, 2] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .expect("pool");
                let many = pool.install(|| case.scenario_metrics_many(&ps));
                assert_eq!(many.iter().map(|r| bits(r)).collect::<Vec<_>>(), {
                    batch.iter().map(|r| bits(r)).collect::<Vec<_>>()
                });
            }
        }
    }

    /// Every scenario on one load case is the config with that `[vehicle]`: the same
    /// evaluation (metrics, exposure, objective) bit for bit, on a sine road given by `lambda`
    /// (whose frequency follows the case's first natural frequency) and a bump; and a profile
    /// road's default lead-in is the laden design's decay time.
    #[test]
    fn a_case_on_every_scenario_is_the_config_with_that_vehicle() {
        let sine = "scenario.0={name=\"s\", road=\"sine\", speed_kmh=27.0, lambda=1.1}";
        let case = objective(&[
            sine,
            "scenario.0.vehicle.ms=400",
            "scenario.1.vehicle.ms=400",
        ]);
        let laden = objective(&[sine, "vehicle.ms=400"]);
        let plain = objective(&[sine]);
        for p in designs(&case) {
            let mut q = p;
            q.ms = 400.0;
            let (a, b) = (case.evaluate(&p), laden.evaluate(&q));
            assert_eq!(bits(&a.scenarios), bits(&b.scenarios));
            assert_eq!(
                (a.objective, a.exposure, a.feasible),
                (b.objective, b.exposure, b.feasible)
            );
            assert_ne!(bits(&a.scenarios), bits(&plain.evaluate(&p).scenarios));
        }
        let tmp = tempfile::Builder::new()
            .prefix("ridega-load-case-")
            .tempdir()
            .expect("temp dir");
        let csv = tmp.path().join("p.csv");
        std::fs::write(&csv, "distance_m,elevation_m\n0,0\n100,0.01\n200,0\n").expect("csv");
        let profile = format!(
            "scenario.1={{name=\"p\", road=\"profile\", speed_kmh=36.0, path={:?}}}",
            csv.display().to_string()
        );
        let lead = |sets: &[&str]| config(sets).scenarios()[1].lead_in;
        let heavy = lead(&[&profile, "scenario.1.vehicle.ms=2000"]);
        assert_eq!(heavy, lead(&[&profile, "vehicle.ms=2000"]));
        assert_ne!(heavy, lead(&[&profile]), "the case's decay time");
        assert_eq!(
            lead(&[&profile, "scenario.0.vehicle.ms=2000"]),
            lead(&[&profile])
        );
    }
}
