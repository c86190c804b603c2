//! The run configuration: what the user writes in TOML, how `--set KEY=VALUE` overrides it, and
//! the checks that turn it into settings every other module can trust.
//!
//! Two stages, as in ripgrep's flags: serde reads the raw file (`deny_unknown_fields`, so a typo
//! is an error, not a silent default), then [`Config::validate`] checks every value once, at the
//! edge, so that the simulation itself cannot fail. Every error names the key and the bad value.
//! Every field documents its unit and default; the defaults are the seed's (Calì & Oliveri 2021,
//! Table I) where it has one.

use crate::physics::exposure::Standard;
use crate::physics::integrate::{Integrator, Start};
use crate::physics::model::{Damper, Nonlinear, Params};
use crate::physics::road::RoadClass;
use crate::physics::spectral::Peaks;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A configuration problem. Displayed as one line naming the file or key and the value.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read config file {}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The TOML is malformed or does not fit the schema (unknown key, wrong type).
    #[error("{origin}: {message}")]
    Parse {
        /// The file (or `--set` result) being parsed.
        origin: String,
        /// Position, offending line and the parser's message.
        message: String,
    },
    /// A `--set KEY=VALUE` argument that cannot be applied.
    #[error("--set {arg}: {reason}")]
    Set {
        /// The argument as given.
        arg: String,
        /// Why it cannot be applied.
        reason: String,
    },
    /// A value that parses but is not acceptable.
    #[error("{key} = {value}: {reason}")]
    Invalid {
        /// Dotted key, e.g. `vehicle.mu` or `scenario[1].speed_kmh`.
        key: String,
        /// The value as given.
        value: String,
        /// What is required.
        reason: String,
    },
}

fn invalid(
    key: impl Into<String>,
    value: impl std::fmt::Display,
    reason: impl Into<String>,
) -> ConfigError {
    ConfigError::Invalid {
        key: key.into(),
        value: value.to_string(),
        reason: reason.into(),
    }
}

/// The whole configuration file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Seed of the run's random numbers (default 1), any u64: from 2^63 up TOML (whose integers
    /// are signed 64-bit) holds it as a string of digits, `seed = "18446744073709551615"`.
    #[serde(default = "default_seed", with = "seed_serde")]
    pub seed: u64,
    /// Fixed vehicle data (masses, tyre).
    #[serde(default)]
    pub vehicle: Vehicle,
    /// Damper law.
    #[serde(default)]
    pub suspension: Suspension,
    /// The design evaluated by `simulate` and `frf` (the GA's starting point).
    #[serde(default)]
    pub design: Design,
    /// Search bounds of the design variables: name -> {lo, hi, precision}.
    #[serde(default)]
    pub bounds: BTreeMap<String, Bound>,
    /// Non-linear effects.
    #[serde(default)]
    pub nonlinear: NonlinearConfig,
    /// Time stepping.
    #[serde(default)]
    pub simulation: Simulation,
    /// The load cases the objective sums over (`[[scenario]]`, at least one).
    #[serde(rename = "scenario")]
    pub scenarios: Vec<Scenario>,
    /// Constraints of seed eq. 7-8 and their penalty.
    #[serde(default)]
    pub constraints: Constraints,
    /// Exposure assessment and weighting.
    #[serde(default)]
    pub exposure: ExposureConfig,
    /// Frequency grid of the spectral method.
    #[serde(default)]
    pub spectral: SpectralConfig,
    /// The genetic algorithm.
    #[serde(default)]
    pub ga: GaConfig,
    /// The island model; absent = one population (the seed's GA).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub islands: Option<IslandsConfig>,
}

pub use crate::search::topology::{Emigrants, Replacement, Topology, TopologyName};

/// `[[islands.island]]`: per-island GA settings (heterogeneous islands).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IslandOverride {
    /// Island index.
    pub index: usize,
    /// Population of this island.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub population: Option<usize>,
    /// Selection of this island.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub selection: Option<crate::search::ga::Selection>,
    /// Tournament size of this island.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tournament_size: Option<usize>,
    /// Crossover of this island.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crossover: Option<crate::search::ga::Crossover>,
    /// Crossover rate of this island.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crossover_rate: Option<f64>,
    /// Tail crossover bits of this island.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crossover_bits: Option<u32>,
    /// Mutation rate of this island.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mutation_rate: Option<f64>,
    /// Elitism of this island.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elitism: Option<usize>,
}

/// `[islands]`: the island model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IslandsConfig {
    /// Number of islands N (default 4).
    pub count: usize,
    /// Worker processes W (default 0 = every island in-process, no IPC; W <= N).
    pub workers: usize,
    /// Generations per epoch; migrants move between epochs (default 10).
    pub interval: usize,
    /// Emigrants per island per epoch (default 2).
    pub migrants: usize,
    /// `ring` (default), `full`, `star`, or `[[from, to], ...]`.
    pub topology: Topology,
    /// `best` (default) or `random`.
    pub emigrants: Emigrants,
    /// `worst-if-better` (default), `worst` or `random`.
    pub replacement: Replacement,
    /// Times a worker may be respawned after dying before the run fails (default 3).
    pub max_restarts: usize,
    /// Per-island overrides of the GA settings.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub island: Vec<IslandOverride>,
}

impl Default for IslandsConfig {
    fn default() -> Self {
        IslandsConfig {
            count: 4,
            workers: 0,
            interval: 10,
            migrants: 2,
            topology: Topology::Named(TopologyName::Ring),
            emigrants: Emigrants::Best,
            replacement: Replacement::WorstIfBetter,
            max_restarts: 3,
            island: Vec::new(),
        }
    }
}

impl Config {
    /// The GA operators of island `i` (the `[ga]` settings with that island's overrides).
    pub fn island_operators(&self, i: usize) -> crate::search::ga::Operators {
        let mut o = self.ga.operators();
        if let Some(isl) = &self.islands {
            for ov in isl.island.iter().filter(|ov| ov.index == i) {
                if let Some(v) = ov.population {
                    o.population = v;
                }
                if let Some(v) = ov.selection {
                    o.selection = v;
                }
                if let Some(v) = ov.tournament_size {
                    o.tournament_size = v;
                }
                if let Some(v) = ov.crossover {
                    o.crossover = v;
                }
                if let Some(v) = ov.crossover_rate {
                    o.crossover_rate = v;
                }
                if let Some(v) = ov.crossover_bits {
                    o.crossover_bits = v;
                }
                if let Some(v) = ov.mutation_rate {
                    o.mutation_rate = v;
                }
                if let Some(v) = ov.elitism {
                    o.elitism = v;
                }
            }
        }
        o
    }

    /// The island model's plan: every island's operators, the stop rule, the topology and the
    /// migration policies (one island and the `[islands]` defaults without an `[islands]` table).
    pub fn archipelago(&self) -> crate::search::islands::Archipelago {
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

    /// The island run's state before its first epoch.
    pub fn initial_state(
        &self,
        enc: &crate::search::ga::Encoding,
    ) -> Result<crate::search::islands::RunState, ConfigError> {
        Ok(crate::search::islands::RunState::new(
            &self.archipelago(),
            enc,
            self.hash()?,
        ))
    }

    /// Checks `[islands]` against the GA (called with [`Config::encoding`]).
    fn validate_islands(&self, bits: u32) -> Result<(), ConfigError> {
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
            o.validate(bits).map_err(|e| match e {
                crate::search::ga::GaError::Invalid { key, value, reason } => {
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
            if o.population > crate::search::islands::MAX_POPULATION {
                return Err(invalid(
                    "ga.population",
                    o.population,
                    format!(
                        "an island carries at most {} individuals",
                        crate::search::islands::MAX_POPULATION
                    ),
                ));
            }
            if isl.migrants >= o.population {
                return Err(invalid(
                    "islands.migrants",
                    isl.migrants,
                    format!("must be below island {i}'s population {}", o.population),
                ));
            }
        }
        Ok(())
    }
}

/// `[ga]`: the genetic algorithm (the seed's settings by default).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GaConfig {
    /// Design variables, each with a `[bounds]` entry (default the seed's ksp, csp, kse, cse).
    pub variables: Vec<String>,
    /// Population size (default 100).
    pub population: usize,
    /// Generation cap (default 200).
    pub max_generations: usize,
    /// Evaluation budget, model evaluations actually run (default 0 = none).
    pub max_evaluations: u64,
    /// Converged when the population's mean objective changes by less than this, relative,
    /// over `window` generations (default 1e-3).
    pub tolerance: f64,
    /// Generations the convergence test spans (default 20; 0 disables it).
    pub window: usize,
    /// `roulette` (default) or `tournament`.
    pub selection: crate::search::ga::Selection,
    /// Tournament size (default 2).
    pub tournament_size: usize,
    /// Roulette fitness of the minimised objective J: `inverse` 1/J (default) or `window`
    /// J_worst - J.
    pub fitness: crate::search::ga::FitnessTransform,
    /// `tail` (the seed's: swap the last `crossover_bits` bits; default), `one-point`,
    /// `two-point`, `uniform`.
    pub crossover: crate::search::ga::Crossover,
    /// Probability that two mates are crossed (default 0.25).
    pub crossover_rate: f64,
    /// Bits swapped by the `tail` crossover (default 10).
    pub crossover_bits: u32,
    /// Per-bit flip probability (default 0.01).
    pub mutation_rate: f64,
    /// Best individuals copied unchanged into the next generation (default 0).
    pub elitism: usize,
}

impl Default for GaConfig {
    fn default() -> Self {
        let o = crate::search::ga::Operators::paper();
        GaConfig {
            variables: ["ksp", "csp", "kse", "cse"]
                .iter()
                .map(|s| s.to_string())
                .collect(),
            population: o.population,
            max_generations: 200,
            max_evaluations: 0,
            tolerance: 1e-3,
            window: 20,
            selection: o.selection,
            tournament_size: o.tournament_size,
            fitness: o.fitness,
            crossover: o.crossover,
            crossover_rate: o.crossover_rate,
            crossover_bits: o.crossover_bits,
            mutation_rate: o.mutation_rate,
            elitism: o.elitism,
        }
    }
}

impl GaConfig {
    /// The operator settings.
    pub fn operators(&self) -> crate::search::ga::Operators {
        crate::search::ga::Operators {
            population: self.population,
            selection: self.selection,
            tournament_size: self.tournament_size,
            fitness: self.fitness,
            crossover: self.crossover,
            crossover_rate: self.crossover_rate,
            crossover_bits: self.crossover_bits,
            mutation_rate: self.mutation_rate,
            elitism: self.elitism,
        }
    }

    /// The stopping rule.
    pub fn stop_rule(&self) -> crate::search::ga::StopRule {
        crate::search::ga::StopRule {
            tolerance: self.tolerance,
            window: self.window,
            max_generations: self.max_generations,
            max_evaluations: self.max_evaluations,
        }
    }
}

fn default_seed() -> u64 {
    1
}

/// Serde of a u64 seed in a format whose integers are signed 64-bit (TOML): a seed from 2^63 up
/// is written as a string of digits, and read from an integer >= 0 or from such a string. A
/// binary format (not human-readable) carries the u64 as is.
pub mod seed_serde {
    use serde::de::{Error, Visitor};
    use serde::{Deserialize, Deserializer, Serializer};
    use std::fmt;

    /// Writes the seed: an integer below 2^63, else a string of digits (human-readable formats).
    pub fn serialize<S: Serializer>(v: &u64, s: S) -> Result<S::Ok, S::Error> {
        if s.is_human_readable() && i64::try_from(*v).is_err() {
            s.serialize_str(&v.to_string())
        } else {
            s.serialize_u64(*v)
        }
    }

    /// Reads a seed: an integer in 0..=2^64-1 or a string of its digits.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<u64, D::Error> {
        if d.is_human_readable() {
            d.deserialize_any(SeedVisitor)
        } else {
            u64::deserialize(d)
        }
    }

    struct SeedVisitor;

    impl Visitor<'_> for SeedVisitor {
        type Value = u64;

        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            write!(
                f,
                "a seed: an integer in 0..={} (from 2^63 up as a string of digits)",
                u64::MAX
            )
        }

        fn visit_u64<E: Error>(self, v: u64) -> Result<u64, E> {
            Ok(v)
        }

        fn visit_i64<E: Error>(self, v: i64) -> Result<u64, E> {
            u64::try_from(v).map_err(|_| {
                E::custom(format!(
                    "seed {v} is negative: a seed is an integer in 0..={}",
                    u64::MAX
                ))
            })
        }

        fn visit_str<E: Error>(self, v: &str) -> Result<u64, E> {
            let t = v.trim();
            if !t.is_empty() && t.bytes().all(|b| b.is_ascii_digit()) {
                t.parse::<u64>().map_err(|_| {
                    E::custom(format!("seed {t} is out of the u64 range 0..={}", u64::MAX))
                })
            } else {
                Err(E::invalid_value(serde::de::Unexpected::Str(v), &self))
            }
        }
    }

    /// The same for an optional seed.
    pub mod option {
        use serde::de::Visitor;
        use serde::{Deserialize, Deserializer, Serialize, Serializer};
        use std::fmt;

        /// Writes `Some` as [`super::serialize`].
        pub fn serialize<S: Serializer>(v: &Option<u64>, s: S) -> Result<S::Ok, S::Error> {
            if !s.is_human_readable() {
                return v.serialize(s);
            }
            match v {
                Some(v) => super::serialize(v, s),
                None => s.serialize_none(),
            }
        }

        /// Reads a present value as [`super::deserialize`].
        pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<u64>, D::Error> {
            if !d.is_human_readable() {
                return Option::<u64>::deserialize(d);
            }
            d.deserialize_option(OptVisitor)
        }

        struct OptVisitor;

        impl<'de> Visitor<'de> for OptVisitor {
            type Value = Option<u64>;

            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an optional seed")
            }

            fn visit_none<E: serde::de::Error>(self) -> Result<Option<u64>, E> {
                Ok(None)
            }

            fn visit_unit<E: serde::de::Error>(self) -> Result<Option<u64>, E> {
                Ok(None)
            }

            fn visit_some<D: Deserializer<'de>>(self, d: D) -> Result<Option<u64>, D::Error> {
                super::deserialize(d).map(Some)
            }
        }
    }
}

/// `[vehicle]`: fixed vehicle data.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Vehicle {
    /// Unsprung mass (kg, default 25).
    pub mu: f64,
    /// Sprung mass (kg, default 250; the seed's range 230-300, fixed in its GA).
    pub ms: f64,
    /// Seat + passenger mass (kg, default 80).
    pub mp: f64,
    /// Tyre stiffness (N/m, default 100000).
    pub kt: f64,
    /// Tyre damping (Ns/m, default 800).
    pub ct: f64,
}

impl Default for Vehicle {
    fn default() -> Self {
        let p = Params::seed();
        Vehicle {
            mu: p.mu,
            ms: p.ms,
            mp: p.mp,
            kt: p.kt,
            ct: p.ct,
        }
    }
}

/// `[suspension]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Suspension {
    /// `passive` (default), `skyhook` or `hybrid`.
    pub damper: Damper,
}

/// `[design]`: the tunable spring and damper values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Design {
    /// Suspension stiffness (N/m, default 25000).
    pub ksp: f64,
    /// Suspension damping, or the skyhook constant (Ns/m, default 2150).
    pub csp: f64,
    /// Seat stiffness (N/m, default 4000).
    pub kse: f64,
    /// Seat damping (Ns/m, default 1500).
    pub cse: f64,
    /// Skyhook gain of the hybrid damper (Ns/m, default 0).
    pub c_sky: f64,
    /// Unsprung mass when it is a design variable (kg; default `vehicle.mu`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mu: Option<f64>,
    /// Sprung mass when it is a design variable (kg; default `vehicle.ms`; alias `msp`).
    #[serde(alias = "msp", skip_serializing_if = "Option::is_none")]
    pub ms: Option<f64>,
    /// Seat + passenger mass when it is a design variable (kg; default `vehicle.mp`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mp: Option<f64>,
    /// Tyre stiffness when it is a design variable (N/m; default `vehicle.kt`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kt: Option<f64>,
    /// Tyre damping when it is a design variable (Ns/m; default `vehicle.ct`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ct: Option<f64>,
}

impl Default for Design {
    fn default() -> Self {
        let p = Params::seed();
        Design {
            ksp: p.ksp,
            csp: p.csp,
            kse: p.kse,
            cse: p.cse,
            c_sky: p.c_sky,
            mu: None,
            ms: None,
            mp: None,
            kt: None,
            ct: None,
        }
    }
}

/// Search interval and resolution of one design variable.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bound {
    /// Lower bound (unit of the variable).
    pub lo: f64,
    /// Upper bound (unit of the variable).
    pub hi: f64,
    /// Resolution: the chromosome has ceil(log2((hi - lo) / precision + 1)) bits (default 1).
    #[serde(default = "default_precision")]
    pub precision: f64,
}

fn default_precision() -> f64 {
    1.0
}

/// `[nonlinear]`: the switchable non-linear effects.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NonlinearConfig {
    /// Tyre lift-off: total tyre force cannot go negative (default false).
    pub tyre_liftoff: bool,
    /// Bump stop beyond `bump_stop_travel` (default false).
    pub bump_stop: bool,
    /// Free travel before the bump stop (m, default 0.1).
    pub bump_stop_travel: f64,
    /// Bump stop stiffness (N/m, default 1e6).
    pub bump_stop_k: f64,
    /// Actuator saturation of skyhook/hybrid dampers (default false).
    pub actuator_saturation: bool,
    /// Actuator force limit (N, default 3000).
    pub actuator_max_force: f64,
}

impl Default for NonlinearConfig {
    fn default() -> Self {
        let n = Nonlinear::off();
        NonlinearConfig {
            tyre_liftoff: n.tyre_liftoff,
            bump_stop: n.bump_stop,
            bump_stop_travel: n.bump_stop_travel,
            bump_stop_k: n.bump_stop_k,
            actuator_saturation: n.actuator_saturation,
            actuator_max_force: n.actuator_max_force,
        }
    }
}

impl NonlinearConfig {
    /// As the model's switches.
    pub fn to_model(&self) -> Nonlinear {
        Nonlinear {
            tyre_liftoff: self.tyre_liftoff,
            bump_stop: self.bump_stop,
            bump_stop_travel: self.bump_stop_travel,
            bump_stop_k: self.bump_stop_k,
            actuator_saturation: self.actuator_saturation,
            actuator_max_force: self.actuator_max_force,
        }
    }
}

/// `[simulation]`: time stepping shared by all time-domain scenarios.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Simulation {
    /// Time step (s, default 1e-4).
    pub dt: f64,
    /// Simulated window [0, T] (s, default 1).
    pub window: f64,
    /// `auto` (default: exact while linear, RK4 while a non-linear effect is engaged), `exact`, `rk4`.
    pub integrator: Integrator,
}

impl Default for Simulation {
    fn default() -> Self {
        Simulation {
            dt: 1e-4,
            window: 1.0,
            integrator: Integrator::Auto,
        }
    }
}

/// The kind of road of a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RoadKind {
    /// Seed eq. 9: one half-cosine crossbar.
    Bump,
    /// Seed eq. 2-3: a sinusoidal road over the whole window.
    Sine,
    /// ISO 8608 random road of a class.
    Iso8608,
    /// Measured profile from CSV.
    Profile,
}

/// What a scenario scores.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MetricKind {
    /// Seed eq. 5, integral |z3''| / integral |q''|.
    AccelRatio,
    /// max |z3''| (m/s^2).
    PeakSeatAccel,
    /// RMS of z3'' (m/s^2).
    RmsSeatAccel,
    /// ISO 2631-1 Wk-weighted RMS a_w (m/s^2).
    WkRms,
    /// Vibration dose value (m/s^1.75).
    Vdv,
    /// Maximum transient vibration value (m/s^2).
    Mtvv,
    /// Crest factor of the weighted acceleration (-).
    CrestFactor,
}

/// How a scenario is evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Time-domain simulation (default).
    #[default]
    Time,
    /// Frequency-domain integral of the response PSD (ISO 8608 roads, linear model only).
    Spectral,
}

/// One `[[scenario]]`: a road, a speed, what is scored and how much it counts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name used in outputs (default `<road>-<speed>`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// `bump`, `sine`, `iso8608` or `profile`.
    pub road: RoadKind,
    /// Vehicle speed (km/h).
    pub speed_kmh: f64,
    /// Weight in the objective's sum (default 1).
    #[serde(default = "one")]
    pub weight: f64,
    /// Scored metric (default `accel_ratio`).
    #[serde(default = "default_metric")]
    pub metric: MetricKind,
    /// `time` (default) or `spectral`.
    #[serde(default)]
    pub method: Method,
    /// Window override for this scenario (s, default `simulation.window`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub window: Option<f64>,
    /// Step override for this scenario (s, default `simulation.dt`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dt: Option<f64>,
    /// Bump or sine height h, peak to peak (m, default 0.05).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height: Option<f64>,
    /// Bump length l (m, default 0.05).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub length: Option<f64>,
    /// Bump length correction c of eq. 9 (-, default 2.5).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub correction: Option<f64>,
    /// Sine road wavelength (m); give this or `lambda`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wavelength: Option<f64>,
    /// Sine road frequency as a ratio to the first natural frequency (-); give this or `wavelength`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lambda: Option<f64>,
    /// ISO 8608 class `A`..`H`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub class: Option<RoadClass>,
    /// Seed of the random road's phases (default 1; any u64, as `seed`).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        with = "seed_serde::option"
    )]
    pub road_seed: Option<u64>,
    /// Number of cosines of the random road (default 1000).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub components: Option<usize>,
    /// Lowest spatial frequency of the random road (cycles/m, default 0.01).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub n_min: Option<f64>,
    /// Highest spatial frequency of the random road (cycles/m, default 10).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub n_max: Option<f64>,
    /// Profile CSV (distance m, elevation m), relative to the config file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub path: Option<PathBuf>,
    /// How the bodies start (time domain): `steady-state` (default for `sine` and `iso8608`)
    /// or `rest` (default for `bump` and `profile`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<Start>,
    /// Lead-in (s, default 0): simulated before the record and excluded from every metric.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lead_in: Option<f64>,
}

fn one() -> f64 {
    1.0
}

fn default_metric() -> MetricKind {
    MetricKind::AccelRatio
}

impl Scenario {
    /// Display name.
    pub fn display_name(&self) -> String {
        match &self.name {
            Some(n) => n.clone(),
            None => format!("{:?}-{}", self.road, self.speed_kmh).to_lowercase(),
        }
    }

    /// Speed (m/s).
    pub fn speed(&self) -> f64 {
        self.speed_kmh / 3.6
    }

    /// The start in force: `start`, else steady state on the roads that are sums of cosines
    /// (sine, ISO 8608) and rest on the others (bump, profile).
    pub fn start(&self) -> Start {
        self.start.unwrap_or(match self.road {
            RoadKind::Sine | RoadKind::Iso8608 => Start::SteadyState,
            RoadKind::Bump | RoadKind::Profile => Start::Rest,
        })
    }

    /// The lead-in in force (s).
    pub fn lead_in(&self) -> f64 {
        self.lead_in.unwrap_or(0.0)
    }
}

/// `[constraints]`: seed eq. 7-8 and the penalty J (1 + rho sum max(0, g/limit - 1)).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Constraints {
    /// Apply the road-holding constraint max |q - z1| <= max_tyre_deflection (default true).
    pub tyre_deflection: bool,
    /// Tyre deflection limit (m, default 0.051).
    pub max_tyre_deflection: f64,
    /// Apply the working-space constraint max |z2 - z1| <= max_suspension_travel (default true).
    pub suspension_travel: bool,
    /// Suspension travel limit (m, default 0.125).
    pub max_suspension_travel: f64,
    /// Penalty factor rho (-, default 10).
    pub rho: f64,
}

impl Default for Constraints {
    fn default() -> Self {
        Constraints {
            tyre_deflection: true,
            max_tyre_deflection: 0.051,
            suspension_travel: true,
            max_suspension_travel: 0.125,
            rho: 10.0,
        }
    }
}

/// `[exposure]`: daily exposure assessment and its weight on the objective.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExposureConfig {
    /// `hse` (the seed's Table II points, default) or `directive` (2002/44/EC A(8)).
    pub standard: Standard,
    /// Daily exposure time (h, default 8).
    pub hours: f64,
    /// Multiply the objective by w = max(1, P / P_action) (default true).
    pub weight: bool,
}

impl Default for ExposureConfig {
    fn default() -> Self {
        ExposureConfig {
            standard: Standard::Hse,
            hours: 8.0,
            weight: true,
        }
    }
}

/// `[spectral]`: quadrature of the spectral method.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SpectralConfig {
    /// Log-spaced frequency points of the PSD integral (odd, for Simpson's rule; default 2001).
    pub points: usize,
    /// How the maxima (constraints, peak seat acceleration) are read: `3sigma` (default) or
    /// `expected-max` (Davenport's expected maximum over `duration`).
    pub peaks: Peaks,
    /// Duration of the expected maximum (s; default the scenario's window).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub duration: Option<f64>,
}

impl Default for SpectralConfig {
    fn default() -> Self {
        SpectralConfig {
            points: 2001,
            peaks: Peaks::ThreeSigma,
            duration: None,
        }
    }
}

/// Parses a `--set` value: any TOML value (`34000`, `true`, `"x"`, `[1, 2]`), or else a bare string.
fn parse_set_value(raw: &str) -> toml::Value {
    match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or(toml::Value::String(raw.to_string())),
        Err(_) => toml::Value::String(raw.to_string()),
    }
}

/// Applies one `KEY=VALUE` (dotted key; a number indexes an array: `scenario.0.speed_kmh`).
pub fn apply_set(table: &mut toml::Table, arg: &str) -> Result<(), ConfigError> {
    let err = |reason: &str| ConfigError::Set {
        arg: arg.to_string(),
        reason: reason.to_string(),
    };
    let (key, raw) = arg
        .split_once('=')
        .ok_or_else(|| err("expected KEY=VALUE"))?;
    let key = key.trim();
    if key.is_empty() {
        return Err(err("empty key"));
    }
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(err("empty key segment"));
    }
    let value = parse_set_value(raw.trim());
    let mut root = toml::Value::Table(std::mem::take(table));
    let result = set_path(&mut root, &parts, value).map_err(|r| err(&r));
    if let toml::Value::Table(t) = root {
        *table = t;
    }
    result
}

fn set_path(root: &mut toml::Value, parts: &[&str], value: toml::Value) -> Result<(), String> {
    let mut cur = root;
    for (i, part) in parts.iter().enumerate() {
        let last = i + 1 == parts.len();
        cur = match cur {
            toml::Value::Table(t) => {
                if last {
                    t.insert((*part).to_string(), value);
                    return Ok(());
                }
                t.entry((*part).to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            }
            toml::Value::Array(a) => {
                let idx: usize = part
                    .parse()
                    .map_err(|_| format!("`{part}` is not an index into an array"))?;
                let len = a.len();
                let slot = a.get_mut(idx).ok_or_else(|| {
                    format!("index {idx} out of range (the array has {len} entries)")
                })?;
                if last {
                    *slot = value;
                    return Ok(());
                }
                slot
            }
            _ => return Err(format!("`{}` is not a table", parts[..i].join("."))),
        };
    }
    Ok(())
}

/// The first line of the config hash's input; changed whenever what the hash covers changes,
/// so an old result or checkpoint is never taken for a run of the new kind.
pub const HASH_VERSION: &str = "ridega config hash v2";

/// `path` resolved against `base` (when relative) and made absolute against the working
/// directory. Symbolic links and `..` are kept as written: only the file's bytes enter the hash.
fn resolve_path(base: &Path, path: &Path) -> PathBuf {
    let joined = if path.is_relative() {
        base.join(path)
    } else {
        path.to_path_buf()
    };
    std::path::absolute(&joined).unwrap_or(joined)
}

/// Where a result folder keeps its copy of scenario `i`'s profile `source`:
/// `profiles/<i>/<file name>` (the same place when the source is already such a copy).
pub fn profile_copy_path(i: usize, source: &Path) -> PathBuf {
    let name = source
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "profile.csv".to_string());
    Path::new("profiles").join(i.to_string()).join(name)
}

/// Formats a toml error as one line: position, the offending line, the message.
fn one_line_toml_error(text: &str, e: &toml::de::Error) -> String {
    let msg = e.message().trim().replace('\n', " ");
    if msg == "missing field `scenario`" {
        // The parser points at the top of the document (often a comment): no line to show.
        return "no [[scenario]]: at least one [[scenario]] table is required".to_string();
    }
    match e.span() {
        Some(span) if span.start == 0 && span.end >= text.trim_end().len() => {
            // The whole document: a top-level problem, no one line to quote.
            msg
        }
        Some(span) => {
            let start = span.start.min(text.len());
            let line_no = text[..start].matches('\n').count() + 1;
            let line = text.lines().nth(line_no - 1).unwrap_or("").trim();
            if line.is_empty() {
                format!("line {line_no}: {msg}")
            } else {
                format!("line {line_no} (`{line}`): {msg}")
            }
        }
        None => msg,
    }
}

impl Config {
    /// Reads a config file, applies `--set` overrides, resolves relative paths and validates.
    ///
    /// Every `scenario.path` is resolved once, here: a relative path (a `--set` value too) is
    /// taken relative to the config file's folder and made absolute, so the loaded config means
    /// the same files whatever the working directory. A profile road whose file does not exist
    /// is an error naming `scenario[i].path`, the value as written and where it was looked for.
    pub fn load(path: &Path, sets: &[String]) -> Result<Config, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let origin = path.display().to_string();
        let mut cfg = Config::parse_with_sets(&text, &origin, sets)?;
        let base = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        for (i, s) in cfg.scenarios.iter_mut().enumerate() {
            if let Some(p) = s.path.take() {
                let resolved = resolve_path(base, &p);
                if s.road == RoadKind::Profile && resolved.is_dir() {
                    return Err(invalid(
                        format!("scenario[{i}].path"),
                        format!("\"{}\"", p.display()),
                        format!("is a directory ({}), not a profile CSV", resolved.display()),
                    ));
                }
                if s.road == RoadKind::Profile && !resolved.is_file() {
                    return Err(invalid(
                        format!("scenario[{i}].path"),
                        format!("\"{}\"", p.display()),
                        format!(
                            "no such file ({}; a relative path is relative to the config file's folder)",
                            resolved.display()
                        ),
                    ));
                }
                s.path = Some(resolved);
            }
        }
        cfg.validate()?;
        Ok(cfg)
    }

    /// Parses TOML text with overrides, without validating.
    pub fn parse_with_sets(
        text: &str,
        origin: &str,
        sets: &[String],
    ) -> Result<Config, ConfigError> {
        if sets.is_empty() {
            return toml::from_str(text).map_err(|e| ConfigError::Parse {
                origin: origin.to_string(),
                message: one_line_toml_error(text, &e),
            });
        }
        let mut table: toml::Table = toml::from_str(text).map_err(|e| ConfigError::Parse {
            origin: origin.to_string(),
            message: one_line_toml_error(text, &e),
        })?;
        for s in sets {
            apply_set(&mut table, s)?;
        }
        let merged = toml::to_string(&table).map_err(|e| ConfigError::Parse {
            origin: format!("{origin} with --set"),
            message: e.to_string(),
        })?;
        toml::from_str(&merged).map_err(|e| ConfigError::Parse {
            origin: format!("{origin} with --set"),
            message: one_line_toml_error(&merged, &e),
        })
    }

    /// Parses and validates TOML text (paths resolved against the working directory).
    pub fn from_toml_str(text: &str) -> Result<Config, ConfigError> {
        let cfg = Config::parse_with_sets(text, "config", &[])?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// The resolved config as TOML (every default written out). Fails only on a value TOML
    /// cannot hold, such as a path that is not UTF-8.
    pub fn to_toml(&self) -> Result<String, ConfigError> {
        toml::to_string(self).map_err(|e| ConfigError::Parse {
            origin: "the resolved config".to_string(),
            message: format!("cannot be written as TOML: {e}"),
        })
    }

    /// The run's identity: a 64-bit FNV-1a hash, as 16 hex digits, of a canonical, versioned
    /// input: the line [`HASH_VERSION`], then the resolved config as TOML (every default written
    /// out, so how a value was spelled or whether it was left to its default does not matter)
    /// with each `scenario.path` replaced by the digest and length of the file's bytes. So
    /// the same profile named `cfg/site.csv`, `site.csv` or by an absolute path, or copied into
    /// a result folder, gives one hash, and editing the file changes it. It leaves out what
    /// only decides where a run happens (`islands.workers`, `islands.max_restarts`), so that a
    /// run's result is the same bytes for any number of worker processes.
    ///
    /// Fails when a profile file cannot be read (key `scenario[i].path`) or the config cannot
    /// be written as TOML; never hashes a partial or empty input.
    pub fn hash(&self) -> Result<String, ConfigError> {
        let mut canonical = self.clone();
        if let Some(i) = canonical.islands.as_mut() {
            let d = IslandsConfig::default();
            i.workers = d.workers;
            i.max_restarts = d.max_restarts;
        }
        for (i, s) in canonical.scenarios.iter_mut().enumerate() {
            if let Some(p) = &s.path {
                let bytes = std::fs::read(p).map_err(|e| {
                    invalid(
                        format!("scenario[{i}].path"),
                        p.display(),
                        format!("cannot read the profile: {e}"),
                    )
                })?;
                let mut h = crate::Fnv1a::default();
                h.eat(&bytes);
                s.path = Some(PathBuf::from(format!(
                    "fnv1a64:{:016x}:{}",
                    h.finish(),
                    bytes.len()
                )));
            }
        }
        let text = canonical.to_toml()?;
        let mut h = crate::Fnv1a::default();
        h.eat(HASH_VERSION.as_bytes());
        h.eat(b"\n");
        h.eat(text.as_bytes());
        Ok(format!("{:016x}", h.finish()))
    }

    /// The config as a result folder records it, with the copies of its profile files that
    /// make the folder self-contained: each `scenario.path` becomes [`profile_copy_path`]
    /// (relative, so it resolves against the folder wherever it is moved), and the list holds
    /// (the file now, its place relative to the folder). Copying the files and loading the
    /// returned config from the folder gives a config with the same [`Config::hash`].
    pub fn for_folder(&self) -> (Config, Vec<(PathBuf, PathBuf)>) {
        let mut out = self.clone();
        let mut copies = Vec::new();
        for (i, s) in out.scenarios.iter_mut().enumerate() {
            if let Some(p) = s.path.take() {
                let rel = profile_copy_path(i, &p);
                copies.push((p, rel.clone()));
                s.path = Some(rel);
            }
        }
        (out, copies)
    }

    /// The model parameters of the configured design.
    pub fn params(&self) -> Params {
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
    pub fn validate(&self) -> Result<(), ConfigError> {
        let v = &self.vehicle;
        let d = &self.design;
        for (key, val) in [
            ("design.mu", d.mu),
            ("design.ms", d.ms),
            ("design.mp", d.mp),
            ("design.kt", d.kt),
        ] {
            if let Some(x) = val {
                positive(key, x, "a positive mass or stiffness")?;
            }
        }
        if let Some(x) = d.ct {
            non_negative("design.ct", x, "a damping (Ns/m) >= 0")?;
        }
        for (key, val, what) in [
            ("vehicle.mu", v.mu, "a positive mass (kg)"),
            ("vehicle.ms", v.ms, "a positive mass (kg)"),
            ("vehicle.mp", v.mp, "a positive mass (kg)"),
            ("vehicle.kt", v.kt, "a positive stiffness (N/m)"),
            ("design.ksp", self.design.ksp, "a positive stiffness (N/m)"),
            ("design.kse", self.design.kse, "a positive stiffness (N/m)"),
        ] {
            positive(key, val, what)?;
        }
        for (key, val) in [
            ("vehicle.ct", v.ct),
            ("design.csp", self.design.csp),
            ("design.cse", self.design.cse),
            ("design.c_sky", self.design.c_sky),
        ] {
            non_negative(key, val, "a damping (Ns/m) >= 0")?;
        }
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
            let must_be_positive =
                matches!(name.as_str(), "mu" | "ms" | "mp" | "kt" | "ksp" | "kse");
            if must_be_positive && b.lo <= 0.0 {
                return Err(invalid(
                    format!("{key}.lo"),
                    b.lo,
                    "must be positive for a mass or stiffness",
                ));
            }
            if b.lo < 0.0 {
                return Err(invalid(
                    format!("{key}.lo"),
                    b.lo,
                    "must be >= 0 for a damping",
                ));
            }
        }
        let nl = &self.nonlinear;
        positive(
            "nonlinear.bump_stop_travel",
            nl.bump_stop_travel,
            "a positive travel (m)",
        )?;
        non_negative(
            "nonlinear.bump_stop_k",
            nl.bump_stop_k,
            "a stiffness (N/m) >= 0",
        )?;
        positive(
            "nonlinear.actuator_max_force",
            nl.actuator_max_force,
            "a positive force (N)",
        )?;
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
        if self.scenarios.iter().all(|s| s.weight == 0.0) {
            return Err(invalid(
                "scenario[*].weight",
                0,
                "at least one scenario needs a positive weight",
            ));
        }
        let c = &self.constraints;
        positive(
            "constraints.max_tyre_deflection",
            c.max_tyre_deflection,
            "a positive limit (m)",
        )?;
        positive(
            "constraints.max_suspension_travel",
            c.max_suspension_travel,
            "a positive limit (m)",
        )?;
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
    /// checked against it. Checked by the commands that optimise, not by [`Config::validate`]:
    /// evaluating one design needs no bounds.
    pub fn encoding(&self) -> Result<crate::search::ga::Encoding, ConfigError> {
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
            fields.push(crate::search::ga::Field::new(
                canonical,
                b.lo,
                b.hi,
                b.precision,
            ));
        }
        non_negative("ga.tolerance", ga.tolerance, "a relative tolerance >= 0")?;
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
        let enc = crate::search::ga::Encoding::new(fields).map_err(ga_error)?;
        ga.operators().validate(enc.bits()).map_err(ga_error)?;
        self.validate_islands(enc.bits())?;
        Ok(enc)
    }

    /// The parameters of the config's design with the GA variables set to `x` (field order).
    pub fn params_with(&self, enc: &crate::search::ga::Encoding, x: &[f64]) -> Params {
        let mut p = self.params();
        for (f, v) in enc.fields().iter().zip(x) {
            p.set(&f.name, *v);
        }
        p
    }

    fn validate_scenario(&self, i: usize, s: &Scenario, any_nl: bool) -> Result<(), ConfigError> {
        let k = |f: &str| format!("scenario[{i}].{f}");
        positive(&k("speed_kmh"), s.speed_kmh, "a positive speed (km/h)")?;
        non_negative(&k("weight"), s.weight, "a weight >= 0")?;
        let window = s.window.unwrap_or(self.simulation.window);
        let dt = s.dt.unwrap_or(self.simulation.dt);
        if s.window.is_some() || s.dt.is_some() {
            check_step(&format!("scenario[{i}]"), dt, window)?;
        }
        let given = |name: &str, present: bool, allowed: bool| -> Result<(), ConfigError> {
            if present && !allowed {
                return Err(invalid(
                    k(name),
                    "(set)",
                    format!(
                        "does not apply to road = \"{}\"",
                        format!("{:?}", s.road).to_lowercase()
                    ),
                ));
            }
            Ok(())
        };
        let bump = s.road == RoadKind::Bump;
        let sine = s.road == RoadKind::Sine;
        let iso = s.road == RoadKind::Iso8608;
        let prof = s.road == RoadKind::Profile;
        given("height", s.height.is_some(), bump || sine)?;
        given("length", s.length.is_some(), bump)?;
        given("correction", s.correction.is_some(), bump)?;
        given("wavelength", s.wavelength.is_some(), sine)?;
        given("lambda", s.lambda.is_some(), sine)?;
        given("class", s.class.is_some(), iso)?;
        given("road_seed", s.road_seed.is_some(), iso)?;
        given("components", s.components.is_some(), iso)?;
        given("n_min", s.n_min.is_some(), iso)?;
        given("n_max", s.n_max.is_some(), iso)?;
        given("path", s.path.is_some(), prof)?;
        for (name, val, what) in [
            ("height", s.height, "a positive height (m)"),
            ("length", s.length, "a positive length (m)"),
            ("correction", s.correction, "a positive length correction"),
            ("wavelength", s.wavelength, "a positive wavelength (m)"),
            ("lambda", s.lambda, "a positive frequency ratio"),
            ("n_min", s.n_min, "a positive spatial frequency (cycles/m)"),
            ("n_max", s.n_max, "a positive spatial frequency (cycles/m)"),
        ] {
            if let Some(v) = val {
                positive(&k(name), v, what)?;
            }
        }
        match s.road {
            RoadKind::Sine => match (s.wavelength, s.lambda) {
                (None, None) => {
                    return Err(invalid(
                        k("wavelength"),
                        "(missing)",
                        "a sine road needs `wavelength` (m) or `lambda`",
                    ))
                }
                (Some(_), Some(_)) => {
                    return Err(invalid(
                        k("lambda"),
                        "(set)",
                        "give either `wavelength` or `lambda`, not both",
                    ))
                }
                _ => {}
            },
            RoadKind::Iso8608 => {
                if s.class.is_none() {
                    return Err(invalid(
                        k("class"),
                        "(missing)",
                        "an iso8608 road needs a class A..H",
                    ));
                }
                if s.components == Some(0) {
                    return Err(invalid(k("components"), 0, "at least one component"));
                }
                if let Some(c) = s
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
                let (lo, hi) = (s.n_min.unwrap_or(0.01), s.n_max.unwrap_or(10.0));
                if lo >= hi {
                    return Err(invalid(
                        k("n_min"),
                        lo,
                        format!("must be below n_max = {hi}"),
                    ));
                }
            }
            RoadKind::Profile => match &s.path {
                None => {
                    return Err(invalid(
                        k("path"),
                        "(missing)",
                        "a profile road needs a CSV `path`",
                    ))
                }
                Some(p) => {
                    if p.is_dir() {
                        return Err(invalid(
                            k("path"),
                            p.display(),
                            "is a directory, not a profile CSV",
                        ));
                    }
                    if !p.is_file() {
                        return Err(invalid(k("path"), p.display(), "no such file"));
                    }
                }
            },
            RoadKind::Bump => {}
        }
        if s.method == Method::Spectral {
            if !iso {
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
        if let Some(l) = s.lead_in {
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
        if prof && s.start == Some(Start::SteadyState) {
            return Err(invalid(
                k("start"),
                "\"steady-state\"",
                "a measured profile is not a sum of cosines: use \"rest\" and a lead_in",
            ));
        }
        if s.metric == MetricKind::AccelRatio {
            // The denominator integral |q''| must not vanish.
            if let Some(h) = s.height {
                positive(&k("height"), h, "positive for accel_ratio")?;
            }
        }
        Ok(())
    }
}

/// The parameter a design-variable name stands for (`msp` is the seed's name for `ms`).
pub fn canonical_variable(name: &str) -> Option<&'static str> {
    if name == "msp" {
        return Some("ms");
    }
    Params::NAMES.iter().find(|n| **n == name).copied()
}

fn ga_error(e: crate::search::ga::GaError) -> ConfigError {
    match e {
        crate::search::ga::GaError::Invalid { key, value, reason } => {
            ConfigError::Invalid { key, value, reason }
        }
    }
}

fn finite(key: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(invalid(key, v, "must be a finite number"))
    }
}

fn positive(key: &str, v: f64, what: &str) -> Result<(), ConfigError> {
    finite(key, v)?;
    if v > 0.0 {
        Ok(())
    } else {
        Err(invalid(key, v, format!("must be {what}")))
    }
}

fn non_negative(key: &str, v: f64, what: &str) -> Result<(), ConfigError> {
    finite(key, v)?;
    if v >= 0.0 {
        Ok(())
    } else {
        Err(invalid(key, v, format!("must be {what}")))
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

impl Config {
    /// The bounds over all scenarios together: time steps ([`MAX_STEPS`]) and cosines
    /// ([`MAX_TOTAL_COMPONENTS`]); each scenario is already within its own bounds.
    fn check_totals(&self) -> Result<(), ConfigError> {
        let (mut steps, mut cosines) = (0.0, 0usize);
        for (i, s) in self.scenarios.iter().enumerate() {
            if s.road == RoadKind::Iso8608 {
                let c = s.components.unwrap_or(1000);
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
            if s.method == Method::Time {
                let window = s.window.unwrap_or(self.simulation.window);
                let dt = s.dt.unwrap_or(self.simulation.dt);
                let n = (window + s.lead_in()) / dt;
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

#[cfg(test)]
mod tests {
    use super::*;

    const PAPER: &str = include_str!("../../../configs/paper.toml");

    fn with(sets: &[&str]) -> Result<Config, ConfigError> {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let c = Config::parse_with_sets(PAPER, "paper.toml", &sets)?;
        c.validate()?;
        Ok(c)
    }

    #[test]
    fn paper_config_is_the_seed_case() {
        let c = with(&[]).expect("paper");
        assert_eq!(
            c.params(),
            Params {
                damper: Damper::Passive,
                ..Params::seed()
            }
        );
        assert_eq!(c.scenarios.len(), 2);
        assert_eq!(c.scenarios[0].speed_kmh, 27.0);
        assert_eq!(c.scenarios[1].speed_kmh, 40.0);
        assert!(c.nonlinear.tyre_liftoff);
        assert_eq!(
            c.bounds["csp"],
            Bound {
                lo: 1800.0,
                hi: 2500.0,
                precision: 0.1
            }
        );
    }

    #[test]
    fn set_overrides_nested_keys_array_entries_and_parses_values() {
        let c = with(&[
            "design.ksp=34000",
            "suspension.damper=skyhook",
            "scenario.1.speed_kmh=60",
            "nonlinear.tyre_liftoff=false",
        ])
        .expect("sets apply");
        assert_eq!(c.design.ksp, 34000.0);
        assert_eq!(c.suspension.damper, Damper::Skyhook);
        assert_eq!(c.scenarios[1].speed_kmh, 60.0);
        assert_eq!(c.scenarios[0].speed_kmh, 27.0);
        assert!(!c.nonlinear.tyre_liftoff);
    }

    fn message(r: Result<Config, ConfigError>) -> String {
        match r {
            Ok(_) => panic!("expected an error"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn errors_name_the_key_and_the_value() {
        let m = message(with(&["vehicle.mu=-1"]));
        assert!(m.contains("vehicle.mu") && m.contains("-1"), "{m}");
        let m = message(with(&["design.csp=nan"]));
        assert!(m.contains("design.csp") && m.contains("NaN"), "{m}");
        let m = message(with(&["bounds.ksp.lo=50000"]));
        assert!(m.contains("bounds.ksp.lo") && m.contains("50000"), "{m}");
        let m = message(with(&["simulation.dt=2"]));
        assert!(m.contains("simulation.dt") && m.contains('2'), "{m}");
        let m = message(with(&["simulation.dt=0"]));
        assert!(m.contains("simulation.dt = 0"), "{m}");
        let m = message(with(&["design.foo=1"]));
        assert!(m.contains("foo"), "{m}");
        let m = message(with(&["design.ksp=\"abc\""]));
        assert!(m.contains("ksp") && m.contains("abc"), "{m}");
        let m = message(with(&["scenario.7.speed_kmh=1"]));
        assert!(m.contains("index 7 out of range"), "{m}");
        let m = message(with(&["noequals"]));
        assert!(m.contains("KEY=VALUE"), "{m}");
        let m = message(with(&["simulation.integrator=\"exact\""]));
        assert!(
            m.contains("simulation.integrator") && m.contains("tyre_liftoff"),
            "{m}"
        );
    }

    #[test]
    fn parse_errors_point_at_the_line() {
        let text = PAPER.replace("mu = 25.0", "mu = \"heavy\"");
        let m = message(Config::parse_with_sets(&text, "x.toml", &[]));
        assert!(
            m.starts_with("x.toml: line ") && m.contains("mu = \"heavy\""),
            "{m}"
        );
        let text = PAPER.replace("mu = 25.0", "muu = 25.0");
        let m = message(Config::parse_with_sets(&text, "x.toml", &[]));
        assert!(m.contains("unknown field `muu`"), "{m}");
    }

    #[test]
    fn hash_is_stable_and_changes_with_the_config() {
        let a = with(&[]).expect("paper");
        let b = with(&[]).expect("paper");
        let h = |c: &Config| c.hash().expect("hash");
        assert_eq!(h(&a), h(&b));
        assert_eq!(h(&a).len(), 16);
        let c = with(&["design.ksp=30000"]).expect("paper");
        assert_ne!(h(&a), h(&c));
        // Where the run happens is not part of its identity.
        let i = with(&["islands.count=4"]).expect("islands");
        let w = with(&[
            "islands.count=4",
            "islands.workers=2",
            "islands.max_restarts=9",
        ])
        .expect("islands");
        assert_eq!(h(&i), h(&w));
        // The resolved TOML reads back to the same config.
        let back: Config = toml::from_str(&a.to_toml().expect("toml")).expect("round trip");
        assert_eq!(back, a);
    }

    #[test]
    fn a_profile_is_hashed_by_its_bytes_not_by_how_its_path_is_spelled() {
        let dir = std::env::temp_dir().join(format!("ridega-config-hash-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("cfg")).expect("temp dir");
        let csv = "distance_m,elevation_m\n0,0\n10,0.01\n20,0\n";
        std::fs::write(dir.join("cfg/site.csv"), csv).expect("profile");
        std::fs::write(dir.join("copy.csv"), csv).expect("copy");
        let text = |path: &str| {
            format!("[[scenario]]\nroad = \"profile\"\nspeed_kmh = 36.0\npath = \"{path}\"\n")
        };
        std::fs::write(dir.join("cfg/a.toml"), text("site.csv")).expect("a");
        std::fs::write(dir.join("b.toml"), text("cfg/site.csv")).expect("b");
        std::fs::write(dir.join("c.toml"), text("copy.csv")).expect("c");
        let hash = |p: &Path| Config::load(p, &[]).expect("load").hash().expect("hash");
        let a = hash(&dir.join("cfg/a.toml"));
        assert_eq!(a, hash(&dir.join("cfg/../cfg/a.toml")));
        assert_eq!(a, hash(&dir.join("b.toml")));
        assert_eq!(a, hash(&dir.join("c.toml")), "a copy has the same identity");
        let loaded = Config::load(&dir.join("b.toml"), &[]).expect("load");
        assert!(loaded.scenarios[0]
            .path
            .as_ref()
            .is_some_and(|p| p.is_absolute()));
        let (folder, copies) = loaded.for_folder();
        assert_eq!(copies.len(), 1);
        assert_eq!(
            folder.scenarios[0].path.as_deref(),
            Some(Path::new("profiles/0/site.csv"))
        );
        std::fs::write(dir.join("copy.csv"), csv.replace("0.01", "0.02")).expect("edit");
        assert_ne!(
            a,
            hash(&dir.join("c.toml")),
            "other bytes, another identity"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn scenario_keys_must_fit_the_road() {
        let m = message(with(&["scenario.0.class=\"C\""]));
        assert!(m.contains("scenario[0].class") && m.contains("bump"), "{m}");
        let m = message(with(&["scenario.0.method=\"spectral\""]));
        assert!(m.contains("scenario[0].method"), "{m}");
    }

    #[test]
    fn a_design_needs_no_bounds_but_the_ga_does() {
        let text = "[[scenario]]\nroad = \"bump\"\nspeed_kmh = 27.0\n";
        let c = Config::from_toml_str(text).expect("bounds are optional for one design");
        let m = c.encoding().expect_err("the GA needs bounds").to_string();
        assert!(
            m.contains("ga.variables[0]") && m.contains("bounds.ksp"),
            "{m}"
        );
        let enc = with(&[]).expect("paper").encoding().expect("paper GA");
        assert_eq!(enc.bits(), 51);
    }

    #[test]
    fn seeds_cover_the_whole_u64_range_and_round_trip_through_toml() {
        let c = with(&["seed=18446744073709551615"]).expect("2^64 - 1 is a seed");
        assert_eq!(c.seed, u64::MAX);
        let text = c.to_toml().expect("writable");
        assert!(text.contains("seed = \"18446744073709551615\""), "{text}");
        let back = Config::from_toml_str(&text).expect("reads back");
        assert_eq!(back, c);
        assert_eq!(back.hash().ok(), c.hash().ok());
        let c = with(&["seed=9223372036854775808"]).expect("2^63 is a seed");
        assert_eq!(c.seed, 1 << 63);
        let c = with(&["seed=9223372036854775807"]).expect("2^63 - 1");
        let text = c.to_toml().expect("writable");
        assert!(
            text.contains("seed = 9223372036854775807\n"),
            "an integer: {text}"
        );
        let m = message(with(&["seed=18446744073709551616"]));
        assert!(
            m.contains("18446744073709551616") && m.contains("out of the u64 range"),
            "{m}"
        );
        assert!(!m.contains("invalid type"), "{m}");
        let m = message(with(&["seed=-1"]));
        assert!(m.contains("-1") && m.contains("negative"), "{m}");
        let m = message(with(&["seed=\"12x\""]));
        assert!(m.contains("12x") && m.contains("a seed"), "{m}");
        let iso = "[[scenario]]\nroad = \"iso8608\"\nclass = \"C\"\nspeed_kmh = 50.0\n\
                   road_seed = \"18446744073709551615\"\n";
        let c = Config::from_toml_str(iso).expect("a road seed of 2^64 - 1");
        assert_eq!(c.scenarios[0].road_seed, Some(u64::MAX));
        let back = Config::from_toml_str(&c.to_toml().expect("writable")).expect("reads back");
        assert_eq!(back, c);
    }

    #[test]
    fn sizes_that_allocate_are_bounded() {
        let iso = |extra: &str| {
            format!("[[scenario]]\nroad = \"iso8608\"\nclass = \"C\"\nspeed_kmh = 50.0\n{extra}")
        };
        let m = message(Config::from_toml_str(&iso("components = 1000000000\n")));
        assert!(
            m.contains("scenario[0].components = 1000000000") && m.contains("1000000"),
            "{m}"
        );
        Config::from_toml_str(&iso("components = 1000000\n")).expect("the bound itself");
        let many: String = (0..11)
            .map(|i| iso(&format!("name = \"r{i}\"\ncomponents = 1000000\n")))
            .collect();
        let m = message(Config::from_toml_str(&many));
        assert!(
            m.contains("scenario[10].components") && m.contains("10000000"),
            "{m}"
        );
        let m = message(with(&["simulation.dt=1e-9"]));
        assert!(
            m.contains("simulation.dt = 0.000000001") && m.contains("5e7"),
            "{m}"
        );
        let m = message(with(&["scenario.0.lead_in=1e4"]));
        assert!(
            m.contains("scenario[0].lead_in = 10000") && m.contains("5e7"),
            "{m}"
        );
        // Each scenario within the bound, together above it.
        let m = message(with(&["simulation.window=3000", "simulation.dt=1e-4"]));
        assert!(m.contains("scenario[1]") && m.contains("5e7"), "{m}");
        let m = message(with(&["spectral.points=1000003"]));
        assert!(
            m.contains("spectral.points = 1000003") && m.contains("1000001"),
            "{m}"
        );
        let m = with(&["ga.max_generations=1000001"])
            .expect("validates")
            .encoding()
            .expect_err("too many generations")
            .to_string();
        assert!(
            m.contains("ga.max_generations = 1000001") && m.contains("1000000"),
            "{m}"
        );
    }

    #[test]
    fn a_duplicate_island_override_is_refused() {
        let text = format!(
            "{PAPER}\n[islands]\ncount = 4\n[[islands.island]]\nindex = 1\npopulation = 50\n\
             [[islands.island]]\nindex = 2\n[[islands.island]]\nindex = 1\nelitism = 1\n"
        );
        let m = Config::from_toml_str(&text)
            .expect("validates")
            .encoding()
            .expect_err("island 1 twice")
            .to_string();
        assert!(
            m.contains("islands.island[2].index = 1") && m.contains("islands.island[0]"),
            "{m}"
        );
    }

    #[test]
    fn messages_name_the_right_thing() {
        for key in ["height", "length", "correction"] {
            let m = message(with(&[&format!("scenario.0.{key}=-1")]));
            assert!(m.contains(&format!("scenario[0].{key} = -1")), "{m}");
            assert!(!m.contains("must be must be"), "{m}");
        }
        let m2 = with(&["bounds.ksp.precision=1e-25"])
            .map(|c| c.encoding().map(|_| ()))
            .expect("validates")
            .expect_err("too many bits")
            .to_string();
        assert!(
            m2.contains("ga.variables = [\"ksp\", \"csp\", \"kse\", \"cse\"]")
                && m2.contains("bits")
                && m2.contains("at most 64"),
            "{m2}"
        );
        let text = "# a comment first\nseed = 1\n";
        let m = message(Config::parse_with_sets(text, "x.toml", &[]));
        assert!(
            m.contains("[[scenario]]") && !m.contains("a comment"),
            "{m}"
        );
    }
}
