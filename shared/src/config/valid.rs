//! The validated configuration: what every caller past the command line holds. It is built
//! once by [`Config::validate`] (and so by [`ValidConfig::load`]), cannot be built otherwise and
//! cannot be changed, so nothing downstream checks a value again or finishes validation itself.
//! It carries what the layers below need, derived once: the model parameters, the GA encoding,
//! every island's operators and the archipelago plan, the content hash, and the scenarios as
//! [`Scenario`] values with their road as an enum and every default filled in (profile paths
//! resolved).
//!
//! One design can be evaluated without `[bounds]`, so a config whose search part does not hold
//! (no bounds for a GA variable, too many bits) still validates; its verdict on the search is
//! kept, and [`ValidConfig::encoding`] (which the optimising commands ask for) returns it.
//!
//! Its sections are read through accessors (`cfg.simulation().dt`, `cfg.seed()`), never by
//! reaching into the file form; a caller that needs a variant of the config (a study's seeds, a
//! sweep's roads) clones [`ValidConfig::config`], changes the copy and validates it again.

use crate::config::constraint::{self, QuantityConstraint};
use crate::config::error::ConfigError;
use crate::config::goal::Goal;
use crate::config::scenario::{LoadCase, Method, MetricKind, RoadKind, RoadTable, ScenarioTable};
use crate::config::schema::{
    CheckpointEvery, Config, Constraints, ExposureConfig, GaConfig, IslandsConfig, Simulation,
    SpectralConfig,
};
use crate::physics::integrate::Start;
use crate::physics::model::{Nonlinear, Params};
use crate::physics::road::RoadClass;
use crate::search::checkpoint::ExpectSingle;
use crate::search::encoding::Encoding;
use crate::search::islands::{Archipelago, RunState};
use crate::search::operators::Operators;
use crate::search::single::SingleState;
use std::path::{Path, PathBuf};

/// The road of a validated scenario, with its parameters (defaults filled in).
#[derive(Debug, Clone, PartialEq)]
pub enum ScenarioRoad {
    /// Seed eq. 9: one half-cosine crossbar of height h, length l and correction c.
    Bump {
        /// Height h (m).
        height: f64,
        /// Length l (m).
        length: f64,
        /// Length correction c (-).
        correction: f64,
    },
    /// Seed eq. 2-3: a sinusoidal road over the whole window.
    Sine {
        /// Height, peak to peak (m).
        height: f64,
        /// Its wavelength or its frequency ratio.
        wave: SineWave,
    },
    /// ISO 8608 random road of a class, as a sum of cosines.
    Iso8608 {
        /// Class A..H.
        class: RoadClass,
        /// Seed of the phases.
        seed: u64,
        /// Number of cosines.
        components: usize,
        /// Lowest spatial frequency (cycles/m).
        n_min: f64,
        /// Highest spatial frequency (cycles/m).
        n_max: f64,
    },
    /// A measured profile (CSV of distance and elevation).
    Profile {
        /// The profile file, resolved (absolute).
        path: PathBuf,
    },
}

/// How a sine road's spatial period is given.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SineWave {
    /// Wavelength (m).
    Wavelength(f64),
    /// Frequency as a ratio to the first natural frequency (-).
    Lambda(f64),
}

/// A validated `[[scenario]]`: a road, a speed, what is scored, how and how much it counts.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Name used in outputs (`name`, or `<road>-<speed>`).
    pub name: String,
    /// Vehicle speed (km/h).
    pub speed_kmh: f64,
    /// Weight in the objective's sum.
    pub weight: f64,
    /// Scored metric.
    pub metric: MetricKind,
    /// Time domain or spectral.
    pub method: Method,
    /// Recorded window (s).
    pub window: f64,
    /// Time step (s).
    pub dt: f64,
    /// How the bodies start.
    pub start: Start,
    /// Lead-in simulated before the record (s).
    pub lead_in: f64,
    /// The road.
    pub road: ScenarioRoad,
    /// The load case: the `[vehicle]` data this scenario drives with instead (empty: none).
    pub vehicle: LoadCase,
}

impl Scenario {
    /// Speed (m/s).
    pub fn speed(&self) -> f64 {
        self.speed_kmh / 3.6
    }

    /// The kind of road.
    pub fn kind(&self) -> RoadKind {
        match self.road {
            ScenarioRoad::Bump { .. } => RoadKind::Bump,
            ScenarioRoad::Sine { .. } => RoadKind::Sine,
            ScenarioRoad::Iso8608 { .. } => RoadKind::Iso8608,
            ScenarioRoad::Profile { .. } => RoadKind::Profile,
        }
    }

    /// The typed form of a `[[scenario]]` table that passed validation, under `sim`'s defaults
    /// and a profile road's default lead-in.
    fn of(t: &ScenarioTable, sim: &Simulation, profile_lead_in: f64) -> Scenario {
        let road = match &t.road {
            RoadTable::Bump(b) => ScenarioRoad::Bump {
                height: b.height.unwrap_or(0.05),
                length: b.length.unwrap_or(0.05),
                correction: b.correction.unwrap_or(2.5),
            },
            RoadTable::Sine(w) => ScenarioRoad::Sine {
                height: w.height.unwrap_or(0.05),
                wave: match (w.wavelength, w.lambda) {
                    (Some(l), _) => SineWave::Wavelength(l),
                    (None, Some(lambda)) => SineWave::Lambda(lambda),
                    (None, None) => SineWave::Wavelength(1.0),
                },
            },
            RoadTable::Iso8608(r) => ScenarioRoad::Iso8608 {
                class: r.class.unwrap_or(RoadClass::A),
                seed: r.road_seed.unwrap_or(1),
                components: r.components.unwrap_or(1000),
                n_min: r.n_min.unwrap_or(0.01),
                n_max: r.n_max.unwrap_or(10.0),
            },
            RoadTable::Profile(p) => ScenarioRoad::Profile {
                path: p.path.clone().unwrap_or_default(),
            },
        };
        let c = &t.common;
        Scenario {
            name: t.display_name(),
            speed_kmh: c.speed_kmh,
            weight: c.weight,
            metric: c.metric,
            method: c.method,
            window: c.window.unwrap_or(sim.window),
            dt: c.dt.unwrap_or(sim.dt),
            start: t.start(),
            lead_in: t.lead_in(profile_lead_in),
            road,
            vehicle: t.vehicle,
        }
    }
}

/// A configuration that passed every check, with everything the layers below need derived
/// from it once (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct ValidConfig {
    config: Config,
    hash: String,
    params: Params,
    /// The encoding and the plan, or `None` when the search part is invalid (see `encoding`).
    search: Option<(Encoding, Archipelago)>,
    scenarios: Vec<Scenario>,
    goals: Vec<Goal>,
    checkpoint_every: CheckpointEvery,
    quantity_constraints: Vec<QuantityConstraint>,
}

impl Config {
    /// Checks every value and builds the validated configuration. The only way to get a
    /// [`ValidConfig`].
    pub fn validate(&self) -> Result<ValidConfig, ConfigError> {
        self.check()?;
        let hash = self.content_hash()?;
        Ok(ValidConfig {
            params: self.params(),
            search: self
                .build_encoding()
                .ok()
                .map(|enc| (enc, self.archipelago())),
            scenarios: self
                .scenarios
                .iter()
                .map(|t| Scenario::of(t, &self.simulation, self.profile_lead_in_of(t)))
                .collect(),
            goals: self.goals()?,
            hash,
            checkpoint_every: self.checkpoint_every()?,
            quantity_constraints: constraint::validate_all(
                &self.constraint,
                &self
                    .scenarios
                    .iter()
                    .map(|t| t.display_name())
                    .collect::<Vec<_>>(),
            )?,
            config: self.clone(),
        })
    }
}

impl ValidConfig {
    /// Reads a config file, applies `--set` overrides, resolves relative paths and validates
    /// (see [`Config::read`]).
    pub fn load(path: &Path, sets: &[String]) -> Result<ValidConfig, ConfigError> {
        Config::read(path, sets)?.validate()
    }

    /// Parses and validates TOML text (paths resolved against the working directory).
    pub fn from_toml_str(text: &str) -> Result<ValidConfig, ConfigError> {
        Config::parse_with_sets(text, "config", &[])?.validate()
    }

    /// The file form (every default written out, paths resolved): to write it out, or to
    /// clone, change and validate again for a variant of this config.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// The seed of the run's random numbers.
    pub fn seed(&self) -> u64 {
        self.config.seed
    }

    /// The model's non-linear effects.
    pub fn nonlinear(&self) -> Nonlinear {
        self.config.nonlinear.to_model()
    }

    /// The time stepping every time-domain scenario defaults to.
    pub fn simulation(&self) -> &Simulation {
        &self.config.simulation
    }

    /// The constraints and their penalty.
    pub fn constraints(&self) -> &Constraints {
        &self.config.constraints
    }

    /// The `[[constraint]]` tables, validated, in config order (the shorthand `[constraints]`
    /// is [`Self::constraints`]).
    pub fn quantity_constraints(&self) -> &[QuantityConstraint] {
        &self.quantity_constraints
    }

    /// The exposure assessment.
    pub fn exposure(&self) -> &ExposureConfig {
        &self.config.exposure
    }

    /// The spectral method's quadrature.
    pub fn spectral(&self) -> &SpectralConfig {
        &self.config.spectral
    }

    /// The search's settings (`[ga]`).
    pub fn ga(&self) -> &GaConfig {
        &self.config.ga
    }

    /// The island model, when the config has `[islands]`.
    pub fn islands(&self) -> Option<&IslandsConfig> {
        self.config.islands.as_ref()
    }

    /// How often a single-population run writes its checkpoint.
    pub fn checkpoint_every(&self) -> CheckpointEvery {
        self.checkpoint_every
    }

    /// The resolved config as TOML (see [`Config::to_toml`]).
    pub fn to_toml(&self) -> Result<String, ConfigError> {
        self.config.to_toml()
    }

    /// The config as a result folder records it, and the profile copies (see
    /// [`Config::for_folder`]).
    pub fn for_folder(&self) -> (Config, Vec<(PathBuf, PathBuf)>) {
        self.config.for_folder()
    }

    /// The content hash (16 hex digits) that names this configuration in results and
    /// checkpoints.
    pub fn hash(&self) -> &str {
        &self.hash
    }

    /// The model parameters of the configured design.
    pub fn params(&self) -> Params {
        self.params
    }

    /// The chromosome layout of `ga.variables` over their `[bounds]`; the error (naming the
    /// key and value) when the search part of the config does not hold.
    pub fn encoding(&self) -> Result<&Encoding, ConfigError> {
        match &self.search {
            Some((enc, _)) => Ok(enc),
            None => Err(self.search_error()),
        }
    }

    /// The island model's plan (one island without `[islands]`), when the search part holds.
    pub fn archipelago(&self) -> Result<&Archipelago, ConfigError> {
        match &self.search {
            Some((_, plan)) => Ok(plan),
            None => Err(self.search_error()),
        }
    }

    /// Why the search part does not hold (the same error every time: it is derived again).
    fn search_error(&self) -> ConfigError {
        match self.config.build_encoding() {
            Err(e) => e,
            Ok(_) => unreachable!("the search part was invalid when validated"),
        }
    }

    /// The GA operators of island `i` (the `[ga]` settings with that island's overrides).
    pub fn island_operators(&self, i: usize) -> Operators {
        self.config.island_operators(i)
    }

    /// The scenarios, typed.
    pub fn scenarios(&self) -> &[Scenario] {
        &self.scenarios
    }

    /// The `[[objective]]` terms, resolved (empty: the objective is the weighted sum of the
    /// scenario metrics).
    pub fn goals(&self) -> &[Goal] {
        &self.goals
    }

    /// The single-population run's state before its first generation.
    pub fn initial_single(&self) -> Result<SingleState, ConfigError> {
        let enc = self.encoding()?;
        Ok(SingleState::new(
            enc,
            &self.config.ga.operators(),
            self.config.seed,
            self.hash.clone(),
        ))
    }

    /// What a single-population run's checkpoint must match.
    pub fn expect_single(&self) -> Result<ExpectSingle, ConfigError> {
        let ga = &self.config.ga;
        Ok(ExpectSingle {
            config_hash: self.hash.clone(),
            encoding: self.encoding()?.clone(),
            operators: ga.operators(),
            rule: ga.stop_rule(),
            seed: self.config.seed,
            polish: (ga.polish != crate::search::polish::Polish::None)
                .then_some(ga.polish_evaluations.max(ga.max_evaluations)),
        })
    }

    /// The island run's state before its first epoch.
    pub fn initial_state(&self) -> Result<RunState, ConfigError> {
        let (enc, plan) = self.search.as_ref().ok_or_else(|| self.search_error())?;
        Ok(RunState::new(plan, enc, self.hash.clone()))
    }

    /// The model parameters of decoded values `x` of `enc`'s variables over the configured
    /// design.
    pub fn params_with(&self, enc: &Encoding, x: &[f64]) -> Params {
        self.config.params_with(enc, x)
    }
}
