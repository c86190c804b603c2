//! Validation, once at the edge, and what a valid config builds for the layers below: the
//! model parameters, the encoding, every island's operators and the archipelago plan.

use crate::config::error::{invalid, ConfigError, EndpointError};
use crate::config::load::input_file_problem;
use crate::config::range::{
    canonical_variable, check_param, finite, non_negative, param_range, positive, short,
    PhysicalRange,
};
use crate::config::scenario::{
    Iso8608Table, LoadCase, Method, MetricKind, RoadKind, RoadTable, ScenarioTable,
};
use crate::config::schema::{
    CheckpointEvery, Config, IslandsConfig, SpawnKind, Topology, TransportKind,
};
use crate::physics::integrate::{Integrator, Start};
use crate::physics::model::Params;

impl Config {
    /// The GA operators of island `i` (the `[ga]` settings with that island's overrides).
    pub(crate) fn island_operators(&self, i: usize) -> crate::search::operators::Operators {
        let mut o = self.ga.operators();
        if let Some(isl) = &self.islands {
            for ov in isl.island.iter().filter(|ov| ov.index == i) {
                if let Some(v) = ov.population {
                    o.common.population = v;
                }
                if let Some(v) = ov.selection {
                    o.ga.selection = v;
                }
                if let Some(v) = ov.tournament_size {
                    o.ga.tournament_size = v;
                }
                if let Some(v) = ov.crossover {
                    o.ga.crossover = v;
                }
                if let Some(v) = ov.crossover_rate {
                    o.ga.crossover_rate = v;
                }
                if let Some(v) = ov.crossover_bits {
                    o.ga.crossover_bits = v;
                }
                if let Some(v) = ov.mutation_rate {
                    o.ga.mutation_rate = v;
                }
                if let Some(v) = ov.elitism {
                    o.common.elitism = v;
                }
                if let Some(v) = ov.algorithm {
                    o.algorithm = v;
                }
            }
        }
        o
    }

    /// The island model's plan: every island's operators, the stop rule, the topology and the
    /// migration policies (one island and the `[islands]` defaults without an `[islands]` table).
    pub(crate) fn archipelago(&self) -> crate::search::islands::Archipelago {
        let default = IslandsConfig::default();
        let isl = self.islands.as_ref().unwrap_or(&default);
        let n = self.islands.as_ref().map(|i| i.count).unwrap_or(1);
        crate::search::islands::Archipelago {
            seed: self.seed,
            operators: (0..n).map(|i| self.island_operators(i)).collect(),
            stop: self.ga.stop_rule(),
            interval: isl.interval,
            migrants: isl.migrants,
            topology: isl.topology.clone(),
            emigrants: isl.emigrants,
            replacement: isl.replacement,
        }
    }

    /// Checks how the workers are reached: `islands.transport`, `spawn`, `listen`,
    /// `join_timeout`.
    fn validate_transport(&self, isl: &IslandsConfig) -> Result<(), ConfigError> {
        let zenoh = isl.transport == TransportKind::Zenoh;
        if zenoh && !cfg!(feature = "zenoh") {
            return Err(invalid(
                "islands.transport",
                "\"zenoh\"",
                "this ridega was built without Zenoh; build it with `cargo build --release \
                 -p ridega-coordinator -p ridega-worker --features zenoh`",
            ));
        }
        if zenoh && isl.workers == 0 {
            return Err(invalid(
                "islands.transport",
                "\"zenoh\"",
                "needs worker processes: set islands.workers >= 1",
            ));
        }
        if isl.spawn == SpawnKind::External && !zenoh {
            return Err(invalid(
                "islands.spawn",
                "\"external\"",
                "workers join over the network only: set islands.transport = \"zenoh\"",
            ));
        }
        if let Some(l) = &isl.listen {
            if !zenoh {
                return Err(invalid(
                    "islands.listen",
                    format!("\"{l}\""),
                    "is a Zenoh endpoint: set islands.transport = \"zenoh\"",
                ));
            }
            check_endpoint(l).map_err(|source| ConfigError::Endpoint {
                value: format!("\"{l}\""),
                source,
            })?;
        } else if isl.spawn == SpawnKind::External {
            return Err(invalid(
                "islands.listen",
                "(none)",
                "required with islands.spawn = \"external\": the endpoint workers connect to, \
                 e.g. \"tcp/0.0.0.0:7447\"",
            ));
        }
        if isl.zenoh_config.is_some() && !zenoh {
            return Err(invalid(
                "islands.zenoh_config",
                isl.zenoh_config
                    .as_ref()
                    .map(|p| p.display().to_string())
                    .unwrap_or_default(),
                "is read by the Zenoh transport only: set islands.transport = \"zenoh\"",
            ));
        }
        if !(isl.join_timeout.is_finite() && isl.join_timeout > 0.0 && isl.join_timeout <= 86400.0)
        {
            return Err(invalid(
                "islands.join_timeout",
                isl.join_timeout,
                "seconds, above 0 and at most 86400",
            ));
        }
        Ok(())
    }

    /// Checks `[islands]` against the GA (part of the encoding's checks).
    fn validate_islands(&self, bits: u32, variables: usize) -> Result<(), ConfigError> {
        let Some(isl) = &self.islands else {
            return Ok(());
        };
        let n = isl.count;
        if n == 0 || n > 4096 {
            return Err(invalid("islands.count", n, "between 1 and 4096"));
        }
        if isl.workers > n {
            return Err(invalid(
                "islands.workers",
                isl.workers,
                format!("at most islands.count = {n}"),
            ));
        }
        if isl.workers > 64 {
            return Err(invalid(
                "islands.workers",
                isl.workers,
                "at most 64 worker processes",
            ));
        }
        if isl.interval == 0 || isl.interval > crate::search::islands::MAX_EPOCH_GENERATIONS {
            return Err(invalid(
                "islands.interval",
                isl.interval,
                format!(
                    "between 1 and {} generations",
                    crate::search::islands::MAX_EPOCH_GENERATIONS
                ),
            ));
        }
        if let Topology::Edges(edges) = &isl.topology {
            for (k, [a, b]) in edges.iter().enumerate() {
                if *a >= n || *b >= n || a == b {
                    return Err(invalid(
                        format!("islands.topology[{k}]"),
                        format!("[{a}, {b}]"),
                        format!("an edge between two different islands below {n}"),
                    ));
                }
            }
        }
        for (k, ov) in isl.island.iter().enumerate() {
            if ov.index >= n {
                return Err(invalid(
                    format!("islands.island[{k}].index"),
                    ov.index,
                    format!("below islands.count = {n}"),
                ));
            }
            if let Some(j) = isl.island[..k].iter().position(|o| o.index == ov.index) {
                return Err(invalid(
                    format!("islands.island[{k}].index"),
                    ov.index,
                    format!(
                        "islands.island[{j}] is island {} too; one [[islands.island]] per island",
                        ov.index
                    ),
                ));
            }
        }
        for i in 0..n {
            let o = self.island_operators(i);
            o.validate(bits, variables).map_err(|e| match e {
                crate::search::params::GaError::Invalid { key, value, reason } => {
                    ConfigError::Invalid {
                        key: if isl.island.iter().any(|ov| ov.index == i) {
                            format!("{key} (island {i})")
                        } else {
                            key
                        },
                        value,
                        reason,
                    }
                }
            })?;
            if o.common.population > crate::search::islands::MAX_POPULATION {
                return Err(invalid(
                    "ga.population",
                    o.common.population,
                    format!(
                        "an island carries at most {} individuals",
                        crate::search::islands::MAX_POPULATION
                    ),
                ));
            }
            if isl.migrants >= o.common.population {
                return Err(invalid(
                    "islands.migrants",
                    isl.migrants,
                    format!(
                        "must be below island {i}'s population {}",
                        o.common.population
                    ),
                ));
            }
        }
        Ok(())
    }
}

impl Config {
    /// The model parameters of the configured design.
    pub(crate) fn params(&self) -> Params {
        let d = &self.design;
        Params {
            mu: d.mu.unwrap_or(self.vehicle.mu),
            ms: d.ms.unwrap_or(self.vehicle.ms),
            mp: d.mp.unwrap_or(self.vehicle.mp),
            kt: d.kt.unwrap_or(self.vehicle.kt),
            ct: d.ct.unwrap_or(self.vehicle.ct),
            ksp: self.design.ksp,
            csp: self.design.csp,
            kse: self.design.kse,
            cse: self.design.cse,
            c_sky: self.design.c_sky,
            damper: self.suspension.damper,
        }
    }

    /// Checks every value; the first problem found is returned.
    pub(crate) fn check(&self) -> Result<(), ConfigError> {
        self.check_model()?;
        self.check_load_cases()?;
        self.check_bounds()?;
        let any_nl = self.check_nonlinear()?;
        self.check_scenarios(any_nl)?;
        if let Some(isl) = &self.islands {
            self.validate_transport(isl)?;
        }
        self.checkpoint_every()?;
        self.goals()?;
        self.check_limits()
    }

    /// The `[[objective]]` terms, validated and resolved against the scenario names
    /// ([`crate::config::goal::resolve`]).
    pub(crate) fn goals(&self) -> Result<Vec<crate::config::goal::Goal>, ConfigError> {
        let names: Vec<String> = self.scenarios.iter().map(|s| s.display_name()).collect();
        crate::config::goal::resolve(&self.objective, &names)
    }

    /// The selection rules a `max` objective term rules out, on `[ga]` and on every island
    /// ([`crate::config::goal::check_selection`]).
    fn check_goal_selection(&self) -> Result<(), ConfigError> {
        let n = self.islands.as_ref().map_or(1, |i| i.count);
        let own = |i: usize| {
            self.islands
                .as_ref()
                .is_some_and(|isl| isl.island.iter().any(|ov| ov.index == i))
        };
        crate::config::goal::check_selection(
            &self.objective,
            (0..n).map(|i| (i, self.island_operators(i), own(i))),
        )
    }

    /// `checkpoint.every`, validated (1 s when `[checkpoint]` is absent).
    pub fn checkpoint_every(&self) -> Result<CheckpointEvery, ConfigError> {
        let c = self.checkpoint.clone().unwrap_or_default();
        c.every
            .parse()
            .map_err(|source| ConfigError::CheckpointEvery {
                value: c.every.to_string(),
                source,
            })
    }

    /// `[vehicle]` and `[design]`: masses, stiffnesses and dampings, each within its
    /// [`param_range`].
    fn check_model(&self) -> Result<(), ConfigError> {
        let v = &self.vehicle;
        let d = &self.design;
        for (key, val) in [
            ("design.mu", d.mu),
            ("design.ms", d.ms),
            ("design.mp", d.mp),
            ("design.kt", d.kt),
            ("design.ct", d.ct),
        ] {
            if let Some(x) = val {
                check_param(key, x)?;
            }
        }
        for (key, val) in [
            ("vehicle.mu", v.mu),
            ("vehicle.ms", v.ms),
            ("vehicle.mp", v.mp),
            ("vehicle.kt", v.kt),
            ("vehicle.ct", v.ct),
            ("design.ksp", d.ksp),
            ("design.csp", d.csp),
            ("design.kse", d.kse),
            ("design.cse", d.cse),
            ("design.c_sky", d.c_sky),
        ] {
            check_param(key, val)?;
        }
        Ok(())
    }

    /// Every `[scenario.vehicle]`: each value within the physical range of its `[vehicle]` key,
    /// and no key the search varies (`ga.variables`): a design variable is the design's on every
    /// scenario, so a load case overriding it would score another design than the one found.
    fn check_load_cases(&self) -> Result<(), ConfigError> {
        for (i, s) in self.scenarios.iter().enumerate() {
            for (name, v) in s.vehicle.given() {
                let key = format!("scenario[{i}].vehicle.{name}");
                check_param(&key, v)?;
                let variable = self
                    .ga
                    .variables
                    .iter()
                    .position(|g| canonical_variable(g) == Some(name));
                if let Some(j) = variable {
                    return Err(invalid(
                        key,
                        short(v),
                        format!(
                            "{name} is a design variable (ga.variables[{j}] = \"{}\"); a load \
                             case cannot override what the search varies: remove it from \
                             ga.variables or from the scenario's [scenario.vehicle]",
                            self.ga.variables[j]
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// `[bounds]`: known variables, finite and ordered limits, a resolution that fits.
    fn check_bounds(&self) -> Result<(), ConfigError> {
        for (name, b) in &self.bounds {
            let key = format!("bounds.{name}");
            if canonical_variable(name).is_none() {
                return Err(invalid(
                    key,
                    "{..}",
                    format!(
                        "unknown design variable; expected one of {}",
                        Params::NAMES.join(", ")
                    ),
                ));
            }
            finite(&format!("{key}.lo"), b.lo)?;
            finite(&format!("{key}.hi"), b.hi)?;
            if b.lo >= b.hi {
                return Err(invalid(
                    format!("{key}.lo"),
                    b.lo,
                    format!("must be below {key}.hi = {}", b.hi),
                ));
            }
            positive(
                &format!("{key}.precision"),
                b.precision,
                "a positive resolution",
            )?;
            if b.precision > b.hi - b.lo {
                return Err(invalid(
                    format!("{key}.precision"),
                    b.precision,
                    format!("must not exceed hi - lo = {}", b.hi - b.lo),
                ));
            }
            // The search stays inside the variable's physical range.
            let canonical = canonical_variable(name).unwrap_or(name.as_str());
            if let Some(r) = param_range(canonical) {
                r.check(&format!("{key}.lo"), b.lo)?;
                r.check(&format!("{key}.hi"), b.hi)?;
            }
        }
        Ok(())
    }

    /// `[nonlinear]` and whether the integrator can run it; returns whether any effect is on.
    fn check_nonlinear(&self) -> Result<bool, ConfigError> {
        let nl = &self.nonlinear;
        PhysicalRange::TRAVEL.check("nonlinear.bump_stop_travel", nl.bump_stop_travel)?;
        PhysicalRange::BUMP_STOP_STIFFNESS.check("nonlinear.bump_stop_k", nl.bump_stop_k)?;
        PhysicalRange::FORCE.check("nonlinear.actuator_max_force", nl.actuator_max_force)?;
        let any_nl = nl.tyre_liftoff || nl.bump_stop || nl.actuator_saturation;
        if self.simulation.integrator == Integrator::Exact && any_nl {
            let which = if nl.tyre_liftoff {
                "nonlinear.tyre_liftoff"
            } else if nl.bump_stop {
                "nonlinear.bump_stop"
            } else {
                "nonlinear.actuator_saturation"
            };
            return Err(invalid(
                "simulation.integrator",
                "\"exact\"",
                format!("the exact discretisation is linear; switch {which} off or use \"auto\" or \"rk4\""),
            ));
        }
        Ok(any_nl)
    }

    /// `[simulation]` and every `[[scenario]]`: steps, roads, unique names, totals, weights.
    fn check_scenarios(&self, any_nl: bool) -> Result<(), ConfigError> {
        let sim = &self.simulation;
        check_step("simulation", sim.dt, sim.window)?;
        if self.scenarios.is_empty() {
            return Err(invalid(
                "scenario",
                "[]",
                "at least one [[scenario]] is required",
            ));
        }
        for (i, s) in self.scenarios.iter().enumerate() {
            self.validate_scenario(i, s, any_nl)?;
            // Outputs are keyed by the display name (summary columns, trace rows): one per name.
            let name = s.display_name();
            if let Some(j) = self.scenarios[..i]
                .iter()
                .position(|e| e.display_name() == name)
            {
                return Err(invalid(
                    format!("scenario[{i}].name"),
                    format!("{name:?}"),
                    format!(
                        "scenario[{j}] has this name too; scenario names must be unique \
                         (an unnamed scenario is named <road>-<speed>)"
                    ),
                ));
            }
        }
        self.check_totals()?;
        // With `[[objective]]` the scenario weights do not count.
        if self.objective.is_empty() && self.scenarios.iter().all(|s| s.common.weight == 0.0) {
            return Err(invalid(
                "scenario[*].weight",
                0,
                "at least one scenario needs a positive weight",
            ));
        }
        Ok(())
    }

    /// `[constraints]`, `[exposure]` and `[spectral]`.
    fn check_limits(&self) -> Result<(), ConfigError> {
        let c = &self.constraints;
        PhysicalRange::TRAVEL.check("constraints.max_tyre_deflection", c.max_tyre_deflection)?;
        PhysicalRange::TRAVEL
            .check("constraints.max_suspension_travel", c.max_suspension_travel)?;
        non_negative("constraints.rho", c.rho, "a penalty factor >= 0")?;
        positive(
            "exposure.hours",
            self.exposure.hours,
            "a positive daily exposure (h)",
        )?;
        if self.exposure.hours > 24.0 {
            return Err(invalid(
                "exposure.hours",
                self.exposure.hours,
                "a daily exposure cannot exceed 24 h",
            ));
        }
        if let Some(d) = self.spectral.duration {
            if !(d.is_finite() && d > 0.0) {
                return Err(invalid(
                    "spectral.duration",
                    d,
                    "a positive, finite duration (s)",
                ));
            }
        }
        let p = self.spectral.points;
        if p < 101 || p.is_multiple_of(2) {
            return Err(invalid(
                "spectral.points",
                p,
                "must be odd and at least 101 (Simpson's rule)",
            ));
        }
        if p > MAX_SPECTRAL_POINTS {
            return Err(invalid(
                "spectral.points",
                p,
                format!("at most {MAX_SPECTRAL_POINTS}"),
            ));
        }
        Ok(())
    }

    /// The chromosome layout of `ga.variables` over their `[bounds]`, with the GA settings
    /// checked against it (part of [`Config::validate`]).
    pub(crate) fn build_encoding(&self) -> Result<crate::search::encoding::Encoding, ConfigError> {
        let ga = &self.ga;
        let mut fields = Vec::with_capacity(ga.variables.len());
        for (i, name) in ga.variables.iter().enumerate() {
            let key = format!("ga.variables[{i}]");
            let canonical = canonical_variable(name).ok_or_else(|| {
                invalid(
                    &key,
                    format!("\"{name}\""),
                    format!(
                        "unknown design variable; expected one of {}",
                        Params::NAMES.join(", ")
                    ),
                )
            })?;
            if ga.variables[..i]
                .iter()
                .any(|v| canonical_variable(v) == Some(canonical))
            {
                return Err(invalid(&key, format!("\"{name}\""), "listed twice"));
            }
            let b = self
                .bounds
                .get(name)
                .or_else(|| self.bounds.get(canonical))
                .ok_or_else(|| {
                    invalid(
                        &key,
                        format!("\"{name}\""),
                        format!("needs a [bounds.{name}] entry (lo, hi, precision)"),
                    )
                })?;
            fields.push(crate::search::encoding::Field::new(
                canonical,
                b.lo,
                b.hi,
                b.precision,
            ));
        }
        non_negative("ga.tolerance", ga.tolerance, "a relative tolerance >= 0")?;
        check_stops(ga)?;
        if ga.max_generations == 0 {
            return Err(invalid("ga.max_generations", 0, "at least 1"));
        }
        if ga.max_generations > MAX_GENERATIONS {
            return Err(invalid(
                "ga.max_generations",
                ga.max_generations,
                format!("at most {MAX_GENERATIONS} (the history keeps a row per generation)"),
            ));
        }
        finite("ga.crossover_rate", ga.crossover_rate)?;
        finite("ga.mutation_rate", ga.mutation_rate)?;
        let enc = crate::search::encoding::Encoding::new(fields).map_err(ga_error)?;
        for (k, v) in [
            ("ga.de_f", ga.de_f),
            ("ga.de_cr", ga.de_cr),
            ("ga.cmaes_sigma", ga.cmaes_sigma),
        ] {
            finite(k, v)?;
        }
        ga.operators()
            .validate(enc.bits(), enc.fields().len())
            .map_err(ga_error)?;
        if ga.polish != crate::search::polish::Polish::None {
            // Every variable has a grid (bounds.<var>.precision is required above), so the
            // polish can step on each; what it needs besides is a budget.
            if ga.polish_evaluations == 0 {
                return Err(invalid(
                    "ga.polish_evaluations",
                    0,
                    "at least 1 with ga.polish = \"pattern\"",
                ));
            }
            if ga.max_evaluations > 0 && ga.max_evaluations <= ga.polish_evaluations {
                return Err(invalid(
                    "ga.max_evaluations",
                    ga.max_evaluations,
                    format!(
                        "must exceed ga.polish_evaluations = {} (the search gets the rest of \
                         the budget)",
                        ga.polish_evaluations
                    ),
                ));
            }
        }
        self.validate_islands(enc.bits(), enc.fields().len())?;
        self.check_goal_selection()?;
        Ok(enc)
    }

    /// The parameters of the config's design with the GA variables set to `x` (field order).
    pub(crate) fn params_with(&self, enc: &crate::search::encoding::Encoding, x: &[f64]) -> Params {
        let mut p = self.params();
        for (f, v) in enc.fields().iter().zip(x) {
            p.set(&f.name, *v);
        }
        p
    }

    fn validate_scenario(
        &self,
        i: usize,
        s: &ScenarioTable,
        any_nl: bool,
    ) -> Result<(), ConfigError> {
        let k = |f: &str| format!("scenario[{i}].{f}");
        let c = &s.common;
        PhysicalRange::SPEED.check(&k("speed_kmh"), c.speed_kmh)?;
        non_negative(&k("weight"), c.weight, "a weight >= 0")?;
        let window = c.window.unwrap_or(self.simulation.window);
        let dt = c.dt.unwrap_or(self.simulation.dt);
        if c.window.is_some() || c.dt.is_some() {
            check_step(&format!("scenario[{i}]"), dt, window)?;
        }
        check_road(i, &s.road)?;
        if c.method == Method::Spectral {
            if s.kind() != RoadKind::Iso8608 {
                return Err(invalid(
                    k("method"),
                    "\"spectral\"",
                    "the spectral method needs road = \"iso8608\"",
                ));
            }
            if any_nl {
                return Err(invalid(
                    k("method"),
                    "\"spectral\"",
                    "the spectral method is linear: switch every [nonlinear] effect off",
                ));
            }
        }
        if let Some(l) = c.lead_in {
            if !(l.is_finite() && l >= 0.0) {
                return Err(invalid(k("lead_in"), l, "a finite lead-in (s) >= 0"));
            }
            let n = (window + l) / dt;
            if n > MAX_STEPS {
                return Err(invalid(
                    k("lead_in"),
                    l,
                    format!(
                        "(window + lead_in) / dt = {n:.3e} steps is too many: at most {MAX_STEPS:e} (memory)"
                    ),
                ));
            }
        }
        if s.kind() == RoadKind::Profile && c.start == Some(Start::SteadyState) {
            return Err(invalid(
                k("start"),
                "\"steady-state\"",
                "a measured profile is not a sum of cosines: use \"rest\" and a lead_in",
            ));
        }
        let height = match &s.road {
            RoadTable::Bump(b) => b.height,
            RoadTable::Sine(w) => w.height,
            _ => None,
        };
        if let (MetricKind::AccelRatio, Some(h)) = (c.metric, height) {
            // The denominator integral |q''| must not vanish.
            positive(&k("height"), h, "positive for accel_ratio")?;
        }
        Ok(())
    }
}

/// The road keys of a `[[scenario]]`, each within its [`PhysicalRange`], and what each road
/// needs: a sine's wavelength or lambda, an ISO road's class, components and band, a profile's
/// file. (Which keys a road takes at all is settled when the TOML is read.)
fn check_road(i: usize, road: &RoadTable) -> Result<(), ConfigError> {
    let k = |f: &str| format!("scenario[{i}].{f}");
    let ranges = |keys: &[(&str, Option<f64>, PhysicalRange)]| {
        keys.iter().try_for_each(|(name, val, range)| match val {
            Some(v) => range.check(&k(name), *v),
            None => Ok(()),
        })
    };
    match road {
        RoadTable::Bump(b) => ranges(&[
            ("height", b.height, PhysicalRange::HEIGHT),
            ("length", b.length, PhysicalRange::BUMP_LENGTH),
            ("correction", b.correction, PhysicalRange::CORRECTION),
        ]),
        RoadTable::Sine(w) => {
            ranges(&[
                ("height", w.height, PhysicalRange::HEIGHT),
                ("wavelength", w.wavelength, PhysicalRange::WAVELENGTH),
                ("lambda", w.lambda, PhysicalRange::LAMBDA),
            ])?;
            match (w.wavelength, w.lambda) {
                (None, None) => Err(invalid(
                    k("wavelength"),
                    "(missing)",
                    "a sine road needs `wavelength` (m) or `lambda`",
                )),
                (Some(_), Some(_)) => Err(invalid(
                    k("lambda"),
                    "(set)",
                    "give either `wavelength` or `lambda`, not both",
                )),
                _ => Ok(()),
            }
        }
        RoadTable::Iso8608(r) => {
            ranges(&[
                ("n_min", r.n_min, PhysicalRange::WAVENUMBER),
                ("n_max", r.n_max, PhysicalRange::WAVENUMBER),
            ])?;
            check_iso8608(i, r)
        }
        RoadTable::Profile(p) => match &p.path {
            None => Err(invalid(
                k("path"),
                "(missing)",
                "a profile road needs a CSV `path`",
            )),
            Some(p) => match input_file_problem(p, crate::files::MAX_PROFILE_BYTES) {
                Some(why) => Err(invalid(k("path"), p.display(), why)),
                None => Ok(()),
            },
        },
    }
}

/// An ISO 8608 road's class, number of cosines and band.
fn check_iso8608(i: usize, r: &Iso8608Table) -> Result<(), ConfigError> {
    let k = |f: &str| format!("scenario[{i}].{f}");
    if r.class.is_none() {
        return Err(invalid(
            k("class"),
            "(missing)",
            "an iso8608 road needs a class A..H",
        ));
    }
    if r.components == Some(0) {
        return Err(invalid(k("components"), 0, "at least one component"));
    }
    if let Some(c) = r
        .components
        .filter(|&c| c > crate::physics::road::MAX_COMPONENTS)
    {
        return Err(invalid(
            k("components"),
            c,
            format!(
                "at most {} cosines (each is kept in memory)",
                crate::physics::road::MAX_COMPONENTS
            ),
        ));
    }
    let (lo, hi) = (r.n_min.unwrap_or(0.01), r.n_max.unwrap_or(10.0));
    if lo >= hi {
        return Err(invalid(
            k("n_min"),
            lo,
            format!("must be below n_max = {hi}"),
        ));
    }
    Ok(())
}

/// The algorithms' own convergence stop of `[ga]`: `tol_x`, when set, a finite number of grid
/// steps >= 0 (`stagnation` is a count: any value works, 0 is off).
fn check_stops(ga: &crate::config::schema::GaConfig) -> Result<(), ConfigError> {
    match ga.tol_x {
        Some(v) => non_negative("ga.tol_x", v, "a number of grid steps >= 0 (0: off)"),
        None => Ok(()),
    }
}

fn ga_error(e: crate::search::params::GaError) -> ConfigError {
    match e {
        crate::search::params::GaError::Invalid { key, value, reason } => {
            ConfigError::Invalid { key, value, reason }
        }
    }
}

/// Most time steps of the time-domain scenarios, (window + lead_in) / dt, for one scenario and
/// summed over all: a run keeps each scenario's road samples (q, q', q'' per step, twice with
/// RK4's mid-points: up to 56 bytes a step) for its whole length, and `simulate --trace` the
/// response and the CSV text too (about 160 bytes a step more). 5e7 steps: at most 2.8 GB of
/// road samples, about 11 GB with a trace.
pub const MAX_STEPS: f64 = 5e7;

/// Most cosines of all the ISO 8608 scenarios together (about 200 bytes each: 2 GB).
pub const MAX_TOTAL_COMPONENTS: usize = 10_000_000;

/// Most frequency points of the spectral integral.
pub const MAX_SPECTRAL_POINTS: usize = 1_000_001;

/// Most generations of a run (`ga.max_generations`).
pub const MAX_GENERATIONS: usize = 1_000_000;

/// The fraction of its amplitude the slowest mode decays to over a profile road's default
/// lead-in (1%).
pub const PROFILE_LEAD_IN_DECAY: f64 = 0.01;

/// The longest default lead-in of a profile road (s), for a design whose slowest mode barely
/// decays.
pub const MAX_PROFILE_LEAD_IN: f64 = 10.0;

impl Config {
    /// The lead-in a profile road on `[vehicle]` gets when its scenario sets no `lead_in` (s):
    /// the time the slowest-decaying mode of the config's design (`[vehicle]` and `[design]`, the design
    /// `simulate` evaluates and the search starts from) takes to decay to 1%
    /// ([`Model::decay_time`](crate::physics::model::Model::decay_time)), rounded up to a
    /// tenth of a second, at most [`MAX_PROFILE_LEAD_IN`]. A function of the config alone, so
    /// every design a search evaluates, every thread count and instruction set get the same
    /// lead-in.
    pub fn profile_lead_in(&self) -> f64 {
        self.profile_lead_in_with(&LoadCase::default())
    }

    /// The lead-in a profile road of scenario `s` gets when it sets no `lead_in` (s): as
    /// [`Config::profile_lead_in`], with the design on the scenario's load case.
    pub fn profile_lead_in_of(&self, s: &ScenarioTable) -> f64 {
        self.profile_lead_in_with(&s.vehicle)
    }

    /// The default lead-in of a profile road driven with load case `case`.
    fn profile_lead_in_with(&self, case: &LoadCase) -> f64 {
        let p = case.apply(&self.params());
        let model = crate::physics::model::Model::new(p, self.nonlinear.to_model());
        let t = model.decay_time(PROFILE_LEAD_IN_DECAY);
        if t.is_finite() {
            ((t * 10.0).ceil() / 10.0).min(MAX_PROFILE_LEAD_IN)
        } else {
            MAX_PROFILE_LEAD_IN
        }
    }

    /// The bounds over all scenarios together: time steps ([`MAX_STEPS`]) and cosines
    /// ([`MAX_TOTAL_COMPONENTS`]); each scenario is already within its own bounds.
    fn check_totals(&self) -> Result<(), ConfigError> {
        let (mut steps, mut cosines) = (0.0, 0usize);
        for (i, s) in self.scenarios.iter().enumerate() {
            if let RoadTable::Iso8608(r) = &s.road {
                let c = r.components.unwrap_or(1000);
                cosines += c;
                if cosines > MAX_TOTAL_COMPONENTS {
                    return Err(invalid(
                        format!("scenario[{i}].components"),
                        c,
                        format!(
                            "the iso8608 scenarios up to this one have {cosines} cosines in all; \
                             at most {MAX_TOTAL_COMPONENTS} (memory)"
                        ),
                    ));
                }
            }
            if s.common.method == Method::Time {
                let window = s.common.window.unwrap_or(self.simulation.window);
                let dt = s.common.dt.unwrap_or(self.simulation.dt);
                let n = (window + s.lead_in(self.profile_lead_in_of(s))) / dt;
                steps += n;
                if steps > MAX_STEPS {
                    return Err(invalid(
                        format!("scenario[{i}]"),
                        format!("{n:.3e} steps"),
                        format!(
                            "the time-domain scenarios up to this one take {steps:.3e} steps \
                             ((window + lead_in) / dt) in all; at most {MAX_STEPS:e} (memory)"
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}

fn check_step(prefix: &str, dt: f64, window: f64) -> Result<(), ConfigError> {
    positive(&format!("{prefix}.window"), window, "a positive window (s)")?;
    positive(&format!("{prefix}.dt"), dt, "a positive time step (s)")?;
    if dt > window {
        return Err(invalid(
            format!("{prefix}.dt"),
            dt,
            format!("must not exceed the window ({window} s)"),
        ));
    }
    let n = window / dt;
    if n > MAX_STEPS {
        return Err(invalid(
            format!("{prefix}.dt"),
            dt,
            format!("window / dt = {n:.3e} steps is too many: at most {MAX_STEPS:e} (memory)"),
        ));
    }
    Ok(())
}

/// A Zenoh endpoint as `islands.listen` takes it: `tcp/HOST:PORT` (or `tls/HOST:PORT` in a
/// build with feature `zenoh-tls`), the port a number from 1 to 65535 (Zenoh parses the rest
/// when it opens).
fn check_endpoint(e: &str) -> Result<(), EndpointError> {
    let addr = match e.split_once('/') {
        Some(("tcp", a)) => a,
        Some(("tls", a)) if cfg!(feature = "zenoh-tls") => a,
        Some(("tls", _)) => return Err(EndpointError::TlsNotBuilt),
        _ => return Err(EndpointError::NotTcp),
    };
    let (host, port) = addr.rsplit_once(':').ok_or_else(|| EndpointError::NoPort {
        addr: addr.to_string(),
    })?;
    if host.is_empty() {
        return Err(EndpointError::NoHost);
    }
    match port.parse::<u16>() {
        Ok(p) if p > 0 => Ok(()),
        _ => Err(EndpointError::BadPort {
            port: port.to_string(),
        }),
    }
}
