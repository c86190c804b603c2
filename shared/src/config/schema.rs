//! The schema: what the user writes in TOML, section by section, with units and defaults.
//! serde reads it with `deny_unknown_fields`, so a typo is an error, not a silent default.

use crate::config::constraint::ConstraintTable;
use crate::config::error::CheckpointEveryError;
use crate::config::scenario::ScenarioTable;
use crate::physics::exposure::Standard;
use crate::physics::integrate::Integrator;
use crate::physics::model::{Damper, Nonlinear, Params};
use crate::physics::spectral::Peaks;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// The whole configuration file: the keys outside any table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Seed of the run's random numbers (default 1), any integer from 0 to 2^64 - 1: from 2^63
    /// up TOML (whose integers are signed 64-bit) holds it as a string of digits,
    /// `seed = "18446744073709551615"`.
    #[serde(default = "default_seed", with = "crate::config::seed")]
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
    #[serde(
        rename = "scenario",
        deserialize_with = "crate::config::scenario::deserialize_scenarios"
    )]
    pub scenarios: Vec<ScenarioTable>,
    /// Constraints of seed eq. 7-8 and their penalty.
    #[serde(default)]
    pub constraints: Constraints,
    /// Bounds on any quantity (`[[constraint]]` tables, in order; none by default).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub constraint: Vec<ConstraintTable>,
    /// Exposure assessment and weighting.
    #[serde(default)]
    pub exposure: ExposureConfig,
    /// The objective's own terms (`[[objective]]` tables); absent = the weighted sum of the
    /// scenario metrics.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub objective: Vec<crate::config::goal::ObjectiveTable>,
    /// Frequency grid of the spectral method.
    #[serde(default)]
    pub spectral: SpectralConfig,
    /// The genetic algorithm.
    #[serde(default)]
    pub ga: GaConfig,
    /// The island model; absent = one population (the seed's GA).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub islands: Option<IslandsConfig>,
    /// How often a run under way writes its `checkpoint.bin` (absent = the defaults). It
    /// decides nothing about the results, so the config hash leaves it out.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checkpoint: Option<CheckpointConfig>,
}

/// `[checkpoint]`: how often a single-population run writes `checkpoint.bin` (an island run
/// writes one after every epoch). It changes no result, so the config hash leaves it out.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CheckpointConfig {
    /// Seconds between two checkpoints (a number from 0 to 86400, default 1), or generations as
    /// a string (`"10 generations"`, N >= 1). A checkpoint follows the first generation (or
    /// polish poll) that ends once that much has passed since the last one; a step is never
    /// cut short.
    pub every: CheckpointEveryToml,
}

impl Default for CheckpointConfig {
    fn default() -> Self {
        CheckpointConfig {
            every: CheckpointEveryToml::Seconds(1.0),
        }
    }
}

/// `checkpoint.every` as written: a number of seconds or a `"N generations"` string.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum CheckpointEveryToml {
    /// Seconds.
    Seconds(f64),
    /// `"N generations"` (or `"N generation"`).
    Text(String),
}

/// `checkpoint.every`, validated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CheckpointEvery {
    /// At most this many seconds between checkpoints (0 = after every step).
    Seconds(f64),
    /// A checkpoint after every N generations (N >= 1), counting polish polls as steps too.
    Generations(u64),
}

/// Most seconds `checkpoint.every` may be (a day): a longer gap keeps nothing safe.
pub const MAX_CHECKPOINT_SECONDS: f64 = 86_400.0;

impl CheckpointEveryToml {
    /// The validated value, or why it is not one (for key `checkpoint.every`).
    pub fn parse(&self) -> Result<CheckpointEvery, CheckpointEveryError> {
        match self {
            CheckpointEveryToml::Seconds(s) if (0.0..=MAX_CHECKPOINT_SECONDS).contains(s) => {
                Ok(CheckpointEvery::Seconds(*s))
            }
            CheckpointEveryToml::Seconds(_) => Err(CheckpointEveryError),
            CheckpointEveryToml::Text(t) => {
                let mut words = t.split_whitespace();
                let n = words.next().and_then(|n| n.parse::<u64>().ok());
                let unit = words.next();
                match (n, unit, words.next()) {
                    (Some(n), Some("generations" | "generation"), None) if n >= 1 => {
                        Ok(CheckpointEvery::Generations(n))
                    }
                    _ => Err(CheckpointEveryError),
                }
            }
        }
    }
}

impl std::fmt::Display for CheckpointEveryToml {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CheckpointEveryToml::Seconds(s) => write!(f, "{s}"),
            CheckpointEveryToml::Text(t) => write!(f, "{t:?}"),
        }
    }
}

pub use crate::search::topology::{Emigrants, Replacement, Topology, TopologyName};

/// `[[islands.island]]`: the settings of one island that differ from `[ga]` (heterogeneous
/// islands); a key left out takes the `[ga]` value, and each island has at most one table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IslandOverride {
    /// The island these settings are for (required; 0 to `islands.count` - 1).
    pub index: usize,
    /// This island's `ga.population`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub population: Option<usize>,
    /// This island's `ga.selection`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub selection: Option<crate::search::ga::Selection>,
    /// This island's `ga.tournament_size`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tournament_size: Option<usize>,
    /// This island's `ga.crossover`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crossover: Option<crate::search::ga::Crossover>,
    /// This island's `ga.crossover_rate`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crossover_rate: Option<f64>,
    /// This island's `ga.crossover_bits`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crossover_bits: Option<u32>,
    /// This island's `ga.mutation_rate`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mutation_rate: Option<f64>,
    /// This island's `ga.elitism`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elitism: Option<usize>,
    /// This island's `ga.algorithm`: islands of different algorithms make a heterogeneous
    /// archipelago.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub algorithm: Option<crate::search::operators::Algorithm>,
}

/// `[islands]`: the island model, N populations that exchange their best designs every
/// `interval` generations. Absent: one population. Where the islands run (`workers`,
/// `transport`, `spawn`, ...) changes no result, so the config hash leaves those keys out.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IslandsConfig {
    /// Number of islands N (default 4; 1 to 4096).
    pub count: usize,
    /// Worker processes W (default 0: every island in the coordinator's process; at most N
    /// and at most 64).
    pub workers: usize,
    /// Generations per epoch; migrants move between epochs (default 10; 1 to 256).
    pub interval: usize,
    /// Emigrants per island per epoch (default 2; below every island's population).
    pub migrants: usize,
    /// Who sends migrants to whom: `ring` (default), `full`, `star`, or a list of edges
    /// `[[from, to], ...]` between different islands below N.
    pub topology: Topology,
    /// Which designs emigrate: `best` (default) or `random`.
    pub emigrants: Emigrants,
    /// Which designs the immigrants replace: `worst-if-better` (default), `worst` or `random`.
    pub replacement: Replacement,
    /// Times a worker may be respawned after dying before the run fails (default 3).
    pub max_restarts: usize,
    /// Per-island overrides of the GA settings (`[[islands.island]]` tables).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub island: Vec<IslandOverride>,
    /// How workers are reached: `iceoryx2` (default, shared memory on this host) or `zenoh`
    /// (the network; needs the `zenoh` build feature).
    #[serde(default, skip_serializing_if = "is_default")]
    pub transport: TransportKind,
    /// Zenoh endpoint the coordinator listens on, e.g. `tcp/0.0.0.0:7447` (required with
    /// `spawn = "external"`; a free port of 127.0.0.1 for local workers otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub listen: Option<String>,
    /// Who starts the workers: `local` (default: the coordinator, on this host) or `external`
    /// (they join with `ridega-worker --connect`; Zenoh only).
    #[serde(default, skip_serializing_if = "is_default")]
    pub spawn: SpawnKind,
    /// A Zenoh JSON5 configuration file (TLS, access control, the user's network); the
    /// coordinator's mode, endpoints and scouting are set on top of it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zenoh_config: Option<PathBuf>,
    /// An existing secret file (32 hex digits, mode 0600) to use instead of a new
    /// `<out>/secret`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub secret_file: Option<PathBuf>,
    /// Seconds an external run waits for its workers to join, and the longest it runs on
    /// with no worker left before it fails (default 60; above 0, at most 86400).
    #[serde(
        default = "default_join_timeout",
        skip_serializing_if = "is_default_join_timeout"
    )]
    pub join_timeout: f64,
}

fn is_default<T: Default + PartialEq>(v: &T) -> bool {
    *v == T::default()
}

fn default_join_timeout() -> f64 {
    60.0
}

fn is_default_join_timeout(v: &f64) -> bool {
    *v == default_join_timeout()
}

/// `islands.transport`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TransportKind {
    /// iceoryx2 shared memory (workers on this host).
    #[default]
    Iceoryx2,
    /// Zenoh over TCP (workers on any host).
    Zenoh,
}

/// `islands.spawn`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SpawnKind {
    /// The coordinator starts the workers on its host.
    #[default]
    Local,
    /// Workers join from anywhere (`ridega-worker --connect ENDPOINT --secret-file FILE`).
    External,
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
            transport: TransportKind::Iceoryx2,
            listen: None,
            spawn: SpawnKind::Local,
            zenoh_config: None,
            secret_file: None,
            join_timeout: default_join_timeout(),
        }
    }
}

/// `[ga]`: the search (the seed's binary genetic algorithm and its settings by default; DE and
/// CMA-ES on the same grid).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GaConfig {
    /// Design variables, each with a `[bounds.<variable>]` table (default the seed's `ksp`,
    /// `csp`, `kse`, `cse`; any of `mu`, `ms` (alias `msp`), `mp`, `kt`, `ct`, `ksp`, `csp`,
    /// `kse`, `cse`, `c_sky`, each once; at most 64 chromosome bits in all).
    pub variables: Vec<String>,
    /// Population size (default 100; at least 2, 4 for DE; at most 1024 on an island).
    pub population: usize,
    /// Generation cap (default 200; 1 to 1000000).
    pub max_generations: usize,
    /// Evaluation budget: model evaluations actually run (default 0: no budget).
    pub max_evaluations: u64,
    /// Converged when the population's mean objective changes by less than this, relative,
    /// over `window` generations (default 1e-3; at least 0).
    pub tolerance: f64,
    /// Generations the convergence test spans (default 20; 0 disables it).
    pub window: usize,
    /// Parent selection: `roulette` (default) or `tournament`.
    pub selection: crate::search::ga::Selection,
    /// Tournament size (default 2; 1 to `population`).
    pub tournament_size: usize,
    /// Roulette fitness of the minimised objective J: `inverse` 1/J (default; needs J > 0, so
    /// it is refused with a `max` term of `[[objective]]`) or `window` J_worst - J.
    pub fitness: crate::search::ga::FitnessTransform,
    /// `tail` (the seed's: swap the last `crossover_bits` bits; default), `one-point`,
    /// `two-point`, `uniform`.
    pub crossover: crate::search::ga::Crossover,
    /// Probability that two mates are crossed (default 0.25; 0 to 1).
    pub crossover_rate: f64,
    /// Bits swapped by the `tail` crossover (default 10; 1 to the chromosome's bits).
    pub crossover_bits: u32,
    /// Per-bit flip probability (default 0.01; 0 to 1).
    pub mutation_rate: f64,
    /// Best individuals copied unchanged into the next generation (default 0; below
    /// `population`).
    pub elitism: usize,
    /// `seed` (default: the paper's settings, as the keys above default) or `reliable` (the
    /// recommended combination: `algorithm = "cmaes"`, `population = 20`, `cmaes_sigma = 0.3`,
    /// `constraints = "feasibility"`, `polish = "pattern"`, `polish_evaluations = 1000`,
    /// `max_evaluations = 5000`, `max_generations = 1000`, `window = 0`, `tol_x = 1`,
    /// `stagnation = 100`: CMA-ES stops once converged, then the polish): a preset fills in
    /// every `[ga]` key the config does not set; explicit keys (and `--set`) override it.
    /// Reading the config expands the preset into those keys and keeps no preset (a loaded
    /// config's `preset` is `seed`), and the resolved config never writes it: a run folder's
    /// `config.toml` holds the expanded keys, reads back to the same settings and has the
    /// config hash of the same keys written out.
    #[serde(skip_serializing)]
    pub preset: Preset,
    /// `ga` (the seed's binary GA, default), `de` (differential evolution) or `cmaes` (CMA-ES),
    /// all on the chromosome's grid.
    #[serde(skip_serializing_if = "is_default")]
    pub algorithm: crate::search::operators::Algorithm,
    /// `penalty` (compare by the penalised objective, the seed's; default) or `feasibility`
    /// (Deb's rules: feasible first, then by violation, then by objective).
    #[serde(skip_serializing_if = "is_default")]
    pub constraints: crate::search::score::Constraints,
    /// `none` (default) or `pattern`: a pattern search on the grid from the search's best
    /// design at the end of the run.
    #[serde(skip_serializing_if = "is_default")]
    pub polish: crate::search::polish::Polish,
    /// The polish's evaluations (default 1000; at least 1 with a polish). With
    /// `max_evaluations` set (which must then exceed it), the search stops this many
    /// evaluations early and the polish spends what is left, so the run keeps to the budget.
    #[serde(skip_serializing_if = "is_default_polish_evaluations")]
    pub polish_evaluations: u64,
    /// DE's strategy: `rand-1-bin` (default) or `current-to-best-1-bin`.
    #[serde(skip_serializing_if = "is_default")]
    pub de_variant: crate::search::de::DeVariant,
    /// DE's differential weight F (default 0.5; above 0, at most 2).
    #[serde(skip_serializing_if = "is_default_de_f")]
    pub de_f: f64,
    /// DE's crossover probability CR (default 0.9; 0 to 1).
    #[serde(skip_serializing_if = "is_default_de_cr")]
    pub de_cr: f64,
    /// CMA-ES's initial step size as a share of each variable's range (default 0.3; above 0,
    /// at most 1).
    #[serde(skip_serializing_if = "is_default_cmaes_sigma")]
    pub cmaes_sigma: f64,
    /// The algorithms' own convergence stop, in grid steps of each variable (one step of a
    /// variable is its `(hi - lo) / (2^bits - 1)`; unset or 0: off; `reliable`: 1; at least
    /// 0, finite): CMA-ES stops (`step-size`) once its distribution extends at most this many
    /// steps along every variable (sigma times the larger of sqrt(C_ii) and the evolution
    /// path's |p_c,i|, as pycma's `tolx`), DE (`spread`) once its members lie within this
    /// many steps of each other in every variable (pagmo's `xtol`). The GA has no such test.
    /// On the islands the run stops when every island's test holds at an epoch boundary.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tol_x: Option<f64>,
    /// Stop when the best design has not improved for this many generations (`stagnation`,
    /// any algorithm; unset or 0: off; `reliable`: 100). On the islands: the run's best so
    /// far, checked at epoch boundaries.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stagnation: Option<usize>,
}

/// `ga.preset`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// The paper's settings (the defaults of every key).
    #[default]
    Seed,
    /// The recommended combination ([`Preset::RELIABLE`]).
    Reliable,
}

impl Preset {
    /// The `[ga]` keys `reliable` sets, as TOML values (each applied only when the config does
    /// not set that key). Chosen from the 20-seed studies in README "Which optimiser".
    pub const RELIABLE: &'static [(&'static str, &'static str)] = &[
        ("algorithm", "\"cmaes\""),
        ("population", "20"),
        ("cmaes_sigma", "0.3"),
        ("constraints", "\"feasibility\""),
        ("polish", "\"pattern\""),
        ("polish_evaluations", "1000"),
        ("max_evaluations", "5000"),
        ("max_generations", "1000"),
        ("window", "0"),
        ("tol_x", "1.0"),
        ("stagnation", "100"),
    ];
}

fn default_polish_evaluations() -> u64 {
    1000
}

fn is_default_polish_evaluations(v: &u64) -> bool {
    *v == default_polish_evaluations()
}

fn is_default_de_f(v: &f64) -> bool {
    *v == crate::search::operators::Operators::paper().de.f
}

fn is_default_de_cr(v: &f64) -> bool {
    *v == crate::search::operators::Operators::paper().de.cr
}

fn is_default_cmaes_sigma(v: &f64) -> bool {
    *v == crate::search::operators::Operators::paper().cmaes.sigma
}

impl Default for GaConfig {
    fn default() -> Self {
        let o = crate::search::operators::Operators::paper();
        GaConfig {
            variables: ["ksp", "csp", "kse", "cse"]
                .iter()
                .map(|s| s.to_string())
                .collect(),
            population: o.common.population,
            max_generations: 200,
            max_evaluations: 0,
            tolerance: 1e-3,
            window: 20,
            selection: o.ga.selection,
            tournament_size: o.ga.tournament_size,
            fitness: o.ga.fitness,
            crossover: o.ga.crossover,
            crossover_rate: o.ga.crossover_rate,
            crossover_bits: o.ga.crossover_bits,
            mutation_rate: o.ga.mutation_rate,
            elitism: o.common.elitism,
            preset: Preset::Seed,
            algorithm: o.algorithm,
            constraints: o.common.constraints,
            polish: crate::search::polish::Polish::None,
            polish_evaluations: default_polish_evaluations(),
            de_variant: o.de.variant,
            de_f: o.de.f,
            de_cr: o.de.cr,
            cmaes_sigma: o.cmaes.sigma,
            tol_x: None,
            stagnation: None,
        }
    }
}

impl GaConfig {
    /// The operator settings.
    pub fn operators(&self) -> crate::search::operators::Operators {
        crate::search::operators::Operators {
            common: crate::search::params::Common {
                population: self.population,
                elitism: self.elitism,
                constraints: self.constraints,
            },
            algorithm: self.algorithm,
            ga: crate::search::ga::GaParams {
                selection: self.selection,
                tournament_size: self.tournament_size,
                fitness: self.fitness,
                crossover: self.crossover,
                crossover_rate: self.crossover_rate,
                crossover_bits: self.crossover_bits,
                mutation_rate: self.mutation_rate,
            },
            de: crate::search::de::DeParams {
                variant: self.de_variant,
                f: self.de_f,
                cr: self.de_cr,
            },
            cmaes: crate::search::cmaes::CmaesParams {
                sigma: self.cmaes_sigma,
            },
        }
    }

    /// The search's stopping rule. With a polish and an evaluation budget the search's budget
    /// is `max_evaluations - polish_evaluations`: the polish spends the rest.
    pub fn stop_rule(&self) -> crate::search::run::StopRule {
        crate::search::run::StopRule {
            tolerance: self.tolerance,
            window: self.window,
            max_generations: self.max_generations,
            max_evaluations: if self.polish == crate::search::polish::Polish::None {
                self.max_evaluations
            } else {
                self.max_evaluations.saturating_sub(self.polish_evaluations)
            },
            tol_x: self.tol_x.unwrap_or(0.0),
            stagnation: self.stagnation.unwrap_or(0),
        }
    }

    /// The polish's evaluation budget after a search that ran `used` evaluations.
    pub fn polish_budget(&self, used: u64) -> u64 {
        if self.max_evaluations > 0 {
            self.max_evaluations.saturating_sub(used)
        } else {
            self.polish_evaluations
        }
    }
}

fn default_seed() -> u64 {
    1
}

/// `[vehicle]`: the fixed vehicle data of the quarter car with a seat (seed Table I).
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

/// `[suspension]`: the damper law of the suspension.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Suspension {
    /// `passive` (default: a linear damper `csp`), `skyhook` (`csp` is the skyhook constant)
    /// or `hybrid` (passive `csp` plus skyhook `design.c_sky`).
    pub damper: Damper,
}

/// `[design]`: the tunable spring and damper values: the design `simulate` and `frf`
/// evaluate, and the search's starting point.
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

/// `[bounds.<variable>]`: the search interval and resolution of one design variable of
/// `ga.variables` (a single design needs none), within the variable's physical range.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bound {
    /// Lower bound (unit of the variable; required, below `hi`).
    pub lo: f64,
    /// Upper bound (unit of the variable; required).
    pub hi: f64,
    /// Resolution: the chromosome has ceil(log2((hi - lo) / precision + 1)) bits for it
    /// (default 1; above 0, at most hi - lo).
    #[serde(default = "default_precision")]
    pub precision: f64,
}

fn default_precision() -> f64 {
    1.0
}

/// `[nonlinear]`: the switchable non-linear effects (all off by default: the linear model).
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

/// `[simulation]`: the time stepping every time-domain scenario takes unless it sets its own.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Simulation {
    /// Time step (s, default 1e-4; above 0, at most the window; window / dt at most 5e7
    /// steps).
    pub dt: f64,
    /// Recorded window [0, T] (s, default 1; above 0).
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
    /// Penalty factor rho (-, default 10; at least 0).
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

/// `[exposure]`: the daily vibration exposure assessment and its weight on the objective.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExposureConfig {
    /// `hse` (the seed's Table II points, default) or `directive` (2002/44/EC A(8)).
    pub standard: Standard,
    /// Daily exposure time (h, default 8; above 0, at most 24).
    pub hours: f64,
    /// Multiply the objective by w = max(1, P / P_action) (default true; not with
    /// `[[objective]]`, where the exposure is a term or a constraint).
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

/// `[spectral]`: the quadrature of the spectral method (scenarios with `method = "spectral"`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SpectralConfig {
    /// Log-spaced frequency points of the PSD integral (default 2001; odd, for Simpson's rule,
    /// from 101 to 1000001).
    pub points: usize,
    /// How the maxima (constraints, peak seat acceleration) are read: `3sigma` (default) or
    /// `expected-max` (Davenport's expected maximum over `duration`).
    pub peaks: Peaks,
    /// Duration of the expected maximum (s, above 0; default the scenario's window).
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
