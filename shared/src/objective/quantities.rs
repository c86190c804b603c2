//! Reading a [`Quantity`] of an evaluated design: a metric of a scenario (or the largest over
//! the scenarios), a design-level quantity with a load case's vehicle, or the exposure's.

use crate::config::quantity::{DesignQuantity, ExposureQuantity, Quantity};
use crate::objective::ScenarioResult;
use crate::physics::exposure::Exposure;
use crate::physics::model::Model;
use crate::physics::modes::DesignQuantities;
use std::cell::OnceCell;

/// What the quantities of one evaluated design are read from. The design-level quantities of
/// each vehicle are computed on first use (an eigenvalue problem per vehicle), so a config that
/// asks for none pays nothing.
#[derive(Debug)]
pub struct Reader<'a> {
    scenarios: &'a [ScenarioResult],
    exposure: &'a Exposure,
    /// The design on `[vehicle]`, then on each scenario's vehicle.
    models: Vec<Model>,
    design: Vec<OnceCell<DesignQuantities>>,
}

impl<'a> Reader<'a> {
    /// A reader of a design's scenario results and exposure; `base` is the design on
    /// `[vehicle]`, `cases[i]` the design on scenario i's vehicle.
    pub fn new(
        scenarios: &'a [ScenarioResult],
        exposure: &'a Exposure,
        base: Model,
        cases: Vec<Model>,
    ) -> Reader<'a> {
        let mut models = Vec::with_capacity(1 + cases.len());
        models.push(base);
        models.extend(cases);
        let design = models.iter().map(|_| OnceCell::new()).collect();
        Reader {
            scenarios,
            exposure,
            models,
            design,
        }
    }

    /// The design-level quantities on `[vehicle]` (`None`) or on scenario i's vehicle.
    pub fn design(&self, scenario: Option<usize>) -> &DesignQuantities {
        let i = scenario.map_or(0, |s| s + 1);
        self.design[i].get_or_init(|| DesignQuantities::of(&self.models[i]))
    }

    /// The value of a quantity.
    pub fn value(&self, q: &Quantity) -> f64 {
        match *q {
            Quantity::Metric {
                scenario: Some(s),
                metric,
            } => self.scenarios[s].metrics.named()[metric].1,
            Quantity::Metric {
                scenario: None,
                metric,
            } => self
                .scenarios
                .iter()
                .map(|r| r.metrics.named()[metric].1)
                .fold(f64::NEG_INFINITY, f64::max),
            Quantity::Design { scenario, what } => {
                let d = self.design(scenario);
                match what {
                    DesignQuantity::StaticDeflectionSuspension => d.static_deflection_suspension,
                    DesignQuantity::StaticDeflectionSeat => d.static_deflection_seat,
                    DesignQuantity::NaturalFrequency(k) => d.natural_frequencies[k],
                    DesignQuantity::DampingRatio(k) => d.modes[k].damping_ratio,
                }
            }
            Quantity::Exposure(e) => match e {
                ExposureQuantity::AW => self.exposure.a_w,
                ExposureQuantity::A8 => self.exposure.a8,
                ExposureQuantity::Points => self.exposure.points,
                ExposureQuantity::HoursToAction => self.exposure.hours_to_action,
                ExposureQuantity::HoursToLimit => self.exposure.hours_to_limit,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::objective::Objective;

    /// On the paper config: a scoped metric is the scenario's, an unscoped one the largest of
    /// the two bumps, a design quantity the model's, an exposure quantity the assessment's.
    #[test]
    fn a_reader_reads_what_each_quantity_names() {
        let cfg = Config::parse_with_sets(
            include_str!("../../../configs/paper.toml"),
            "paper.toml",
            &[],
        )
        .expect("paper parses")
        .validate()
        .expect("paper validates");
        let o = Objective::new(&cfg).expect("objective");
        let p = cfg.params();
        let e = o.evaluate(&p);
        let names: Vec<String> = e.scenarios.iter().map(|s| s.name.clone()).collect();
        let base = o.model(&p);
        let r = Reader::new(&e.scenarios, &e.exposure, base, vec![base; names.len()]);
        let q = |n: &str| r.value(&Quantity::parse(n, &names).expect("valid name"));
        let (a, b) = (&e.scenarios[0].metrics, &e.scenarios[1].metrics);
        assert_eq!(
            q(&format!("{}.max_suspension_travel", names[1])),
            b.max_suspension_travel
        );
        assert_eq!(q("vdv"), a.vdv.max(b.vdv));
        assert_eq!(q("natural_frequency_2"), base.natural_frequencies()[1]);
        assert_eq!(
            q("static_deflection_suspension"),
            (p.ms + p.mp) * crate::physics::model::G / p.ksp
        );
        assert_eq!(q("exposure.a8"), e.exposure.a8);
        assert_eq!(
            q(&format!("{}.damping_ratio_1", names[0])),
            crate::physics::modes::damped_modes(&base)[0].damping_ratio
        );
    }
}
