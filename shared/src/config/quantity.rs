//! The quantities a `[[constraint]]` bounds and an `[[objective]]` scores, by name.
//!
//! | name | what | unit |
//! |---|---|---|
//! | `<scenario>.<metric>` | a metric of one scenario (`accel_ratio`, `peak_seat_accel`, `rms_seat_accel`, `wk_rms`, `vdv`, `mtvv`, `crest_factor`, `max_tyre_deflection`, `max_suspension_travel`) | the metric's |
//! | `<metric>` | the largest value of the metric over every scenario (every load case) | the metric's |
//! | `static_deflection_suspension` | (ms + mp) g / ksp of the design on `[vehicle]`: the body's sag | m |
//! | `static_deflection_seat` | mp g / kse | m |
//! | `natural_frequency_1`, `_2`, `_3` | undamped natural frequencies, ascending | Hz |
//! | `damping_ratio_1`, `_2`, `_3` | damping ratios of the damped modes, ascending by frequency | - |
//! | `<scenario>.<design quantity>` | a design quantity with the scenario's vehicle (its load case) | as above |
//! | `exposure.a_w`, `exposure.a8`, `exposure.points`, `exposure.hours_to_action`, `exposure.hours_to_limit` | the exposure assessment (of the largest a_w over the scenarios) | m/s^2, m/s^2, points, h, h |
//!
//! A name is resolved once, against the config's scenario names, into a [`Quantity`]; the
//! objective layer evaluates it for each design.

/// The metrics every scenario reports, by name, in the record's order.
pub const METRICS: [&str; 9] = [
    "accel_ratio",
    "peak_seat_accel",
    "rms_seat_accel",
    "wk_rms",
    "vdv",
    "mtvv",
    "crest_factor",
    "max_tyre_deflection",
    "max_suspension_travel",
];

/// The design-level quantities, by name.
pub const DESIGN: [&str; 8] = [
    "static_deflection_suspension",
    "static_deflection_seat",
    "natural_frequency_1",
    "natural_frequency_2",
    "natural_frequency_3",
    "damping_ratio_1",
    "damping_ratio_2",
    "damping_ratio_3",
];

/// The exposure quantities, by name (after `exposure.`).
pub const EXPOSURE: [&str; 5] = ["a_w", "a8", "points", "hours_to_action", "hours_to_limit"];

/// A design-level quantity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DesignQuantity {
    /// (ms + mp) g / ksp (m).
    StaticDeflectionSuspension,
    /// mp g / kse (m).
    StaticDeflectionSeat,
    /// Undamped natural frequency k (0-based, ascending; Hz).
    NaturalFrequency(usize),
    /// Damping ratio of damped mode k (0-based, ascending by frequency; -).
    DampingRatio(usize),
}

impl DesignQuantity {
    fn of_index(i: usize) -> DesignQuantity {
        match i {
            0 => DesignQuantity::StaticDeflectionSuspension,
            1 => DesignQuantity::StaticDeflectionSeat,
            2..=4 => DesignQuantity::NaturalFrequency(i - 2),
            _ => DesignQuantity::DampingRatio(i - 5),
        }
    }

    fn index(self) -> usize {
        match self {
            DesignQuantity::StaticDeflectionSuspension => 0,
            DesignQuantity::StaticDeflectionSeat => 1,
            DesignQuantity::NaturalFrequency(k) => 2 + k,
            DesignQuantity::DampingRatio(k) => 5 + k,
        }
    }

    /// The quantity's name.
    pub fn name(self) -> &'static str {
        DESIGN[self.index()]
    }

    /// The quantity's unit.
    pub fn unit(self) -> &'static str {
        match self {
            DesignQuantity::StaticDeflectionSuspension | DesignQuantity::StaticDeflectionSeat => {
                "m"
            }
            DesignQuantity::NaturalFrequency(_) => "Hz",
            DesignQuantity::DampingRatio(_) => "-",
        }
    }
}

/// A quantity of the exposure assessment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExposureQuantity {
    /// The assessed a_w (m/s^2).
    AW,
    /// A(8) (m/s^2).
    A8,
    /// Exposure points.
    Points,
    /// Daily hours to the action value (h).
    HoursToAction,
    /// Daily hours to the limit value (h).
    HoursToLimit,
}

impl ExposureQuantity {
    const ALL: [ExposureQuantity; 5] = [
        ExposureQuantity::AW,
        ExposureQuantity::A8,
        ExposureQuantity::Points,
        ExposureQuantity::HoursToAction,
        ExposureQuantity::HoursToLimit,
    ];

    /// The name after `exposure.`.
    pub fn name(self) -> &'static str {
        EXPOSURE[ExposureQuantity::ALL
            .iter()
            .position(|&q| q == self)
            .expect("listed")]
    }

    /// The quantity's unit.
    pub fn unit(self) -> &'static str {
        match self {
            ExposureQuantity::AW | ExposureQuantity::A8 => "m/s^2",
            ExposureQuantity::Points => "points",
            ExposureQuantity::HoursToAction | ExposureQuantity::HoursToLimit => "h",
        }
    }
}

/// A resolved quantity: what to read of an evaluated design.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// Metric `metric` (an index into [`METRICS`]) of scenario `scenario`, or the largest over
    /// every scenario when `None`.
    Metric {
        /// The scenario's index, or every scenario.
        scenario: Option<usize>,
        /// Index into [`METRICS`].
        metric: usize,
    },
    /// A design-level quantity with the vehicle of scenario `scenario` (its load case), or of
    /// `[vehicle]` when `None`.
    Design {
        /// The scenario whose vehicle it is computed with, or `[vehicle]`.
        scenario: Option<usize>,
        /// Which.
        what: DesignQuantity,
    },
    /// A quantity of the exposure assessment.
    Exposure(ExposureQuantity),
}

/// A quantity name that names nothing of the config.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown quantity `{name}`; valid: {}", valid.join(", "))]
pub struct UnknownQuantity {
    /// The name as given.
    pub name: String,
    /// Every valid name for the config's scenarios.
    pub valid: Vec<String>,
}

impl crate::error::BadInput for UnknownQuantity {
    fn is_bad_input(&self) -> bool {
        true
    }
}

impl Quantity {
    /// Resolves a name against the config's scenario names.
    pub fn parse(name: &str, scenarios: &[String]) -> Result<Quantity, UnknownQuantity> {
        Quantity::resolve(name, scenarios).ok_or_else(|| UnknownQuantity {
            name: name.to_string(),
            valid: Quantity::names(scenarios),
        })
    }

    fn resolve(name: &str, scenarios: &[String]) -> Option<Quantity> {
        if let Some(q) = Quantity::unscoped(name, None) {
            return Some(q);
        }
        if let Some(rest) = name.strip_prefix("exposure.") {
            if let Some(i) = EXPOSURE.iter().position(|&e| e == rest) {
                return Some(Quantity::Exposure(ExposureQuantity::ALL[i]));
            }
        }
        // A scenario name may hold dots: the quantity is what follows the last one.
        let (scenario, rest) = name.rsplit_once('.')?;
        let s = scenarios.iter().position(|n| n == scenario)?;
        Quantity::unscoped(rest, Some(s))
    }

    fn unscoped(name: &str, scenario: Option<usize>) -> Option<Quantity> {
        if let Some(metric) = METRICS.iter().position(|&m| m == name) {
            return Some(Quantity::Metric { scenario, metric });
        }
        let i = DESIGN.iter().position(|&d| d == name)?;
        Some(Quantity::Design {
            scenario,
            what: DesignQuantity::of_index(i),
        })
    }

    /// Every valid name for the given scenario names: the unscoped metrics and design
    /// quantities, the exposure's, then each scenario's.
    pub fn names(scenarios: &[String]) -> Vec<String> {
        let mut v: Vec<String> = METRICS
            .iter()
            .chain(&DESIGN)
            .map(|s| s.to_string())
            .collect();
        v.extend(EXPOSURE.iter().map(|e| format!("exposure.{e}")));
        for s in scenarios {
            v.extend(METRICS.iter().chain(&DESIGN).map(|m| format!("{s}.{m}")));
        }
        v
    }

    /// The quantity's name for the given scenario names (the form [`Quantity::parse`] reads).
    pub fn name(&self, scenarios: &[String]) -> String {
        let scoped = |s: Option<usize>, q: &str| match s {
            Some(i) => format!("{}.{q}", scenarios[i]),
            None => q.to_string(),
        };
        match *self {
            Quantity::Metric { scenario, metric } => scoped(scenario, METRICS[metric]),
            Quantity::Design { scenario, what } => scoped(scenario, what.name()),
            Quantity::Exposure(e) => format!("exposure.{}", e.name()),
        }
    }

    /// The quantity's unit (`-` for a ratio).
    pub fn unit(&self) -> &'static str {
        match *self {
            Quantity::Metric { metric, .. } => match METRICS[metric] {
                "accel_ratio" | "crest_factor" => "-",
                "vdv" => "m/s^1.75",
                "max_tyre_deflection" | "max_suspension_travel" => "m",
                _ => "m/s^2",
            },
            Quantity::Design { what, .. } => what.unit(),
            Quantity::Exposure(e) => e.unit(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names() -> Vec<String> {
        vec!["bump-27".into(), "class.e".into()]
    }

    /// Every listed name resolves, and to a quantity that is named back the same way.
    #[test]
    fn every_listed_name_resolves_and_round_trips() {
        let s = names();
        let all = Quantity::names(&s);
        assert_eq!(all.len(), 9 + 8 + 5 + 2 * (9 + 8));
        for n in &all {
            let q = Quantity::parse(n, &s).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(&q.name(&s), n);
        }
    }

    #[test]
    fn scoped_names_resolve_to_their_scenario() {
        let s = names();
        assert_eq!(
            Quantity::parse("class.e.max_suspension_travel", &s).expect("valid"),
            Quantity::Metric {
                scenario: Some(1),
                metric: 8
            }
        );
        assert_eq!(
            Quantity::parse("bump-27.natural_frequency_2", &s).expect("valid"),
            Quantity::Design {
                scenario: Some(0),
                what: DesignQuantity::NaturalFrequency(1)
            }
        );
        assert_eq!(
            Quantity::parse("damping_ratio_3", &s).expect("valid"),
            Quantity::Design {
                scenario: None,
                what: DesignQuantity::DampingRatio(2)
            }
        );
        assert_eq!(
            Quantity::parse("exposure.a8", &s).expect("valid"),
            Quantity::Exposure(ExposureQuantity::A8)
        );
    }

    /// A name of no scenario, metric or design quantity is refused with the valid names.
    #[test]
    fn unknown_names_list_the_valid_ones() {
        let s = names();
        for bad in [
            "bump-40.accel_ratio",
            "natural_frequency_4",
            "exposure.zone",
            "bump-27.exposure.a8",
            "",
            "bump-27.",
        ] {
            let e = Quantity::parse(bad, &s).expect_err("unknown");
            assert_eq!(e.name, bad);
            assert!(e.to_string().contains("bump-27.max_tyre_deflection"), "{e}");
        }
    }
}
