//! One `[[scenario]]` as the user writes it: the keys every road takes and the road with its
//! own keys, a tagged enum (`road = "..."`) whose variants refuse the keys of another road by
//! name.
//!
//! serde's `flatten` does not combine with `deny_unknown_fields`, so a scenario table is read in
//! two steps: the table is split into the common keys ([`ScenarioCommon`]) and the road's keys,
//! and each part is read by serde with `deny_unknown_fields`. A key that belongs to neither is
//! refused with the scenario's index, its road and the keys that road takes. It is written back
//! (to the resolved config and so to the config hash) as one flat table in the order it always
//! had, so the hash of every config is the one it had before the road became an enum.
//!
//! A scenario may carry a load case, the sub-table `[scenario.vehicle]` ([`LoadCase`]): vehicle
//! data of `[vehicle]` that differ on this scenario (a laden body, a heavy passenger). It is
//! read apart from the other keys, refusing a key that is not a vehicle key by name, and is
//! written back only when it overrides something, so a config without one hashes as before.

use crate::config::seed;
use crate::physics::integrate::Start;
use crate::physics::model::Params;
use crate::physics::road::RoadClass;
use serde::de::{Error as _, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize};
use std::fmt;
use std::path::PathBuf;

/// The kind of road of a scenario (`road = "..."`).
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

impl RoadKind {
    /// The name as `road = "..."` writes it.
    pub fn name(self) -> &'static str {
        match self {
            RoadKind::Bump => "bump",
            RoadKind::Sine => "sine",
            RoadKind::Iso8608 => "iso8608",
            RoadKind::Profile => "profile",
        }
    }

    /// The keys of this road (beside the keys every scenario takes).
    pub fn keys(self) -> &'static [&'static str] {
        match self {
            RoadKind::Bump => BumpTable::KEYS,
            RoadKind::Sine => SineTable::KEYS,
            RoadKind::Iso8608 => Iso8608Table::KEYS,
            RoadKind::Profile => ProfileTable::KEYS,
        }
    }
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

/// One `[[scenario]]`: a load case the objective sums over, a road at a speed, what is scored
/// and how much it counts. `road` (`bump`, `sine`, `iso8608` or `profile`) decides which road
/// keys the table may hold; a key of another road is refused by name.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(into = "FlatScenario")]
pub struct ScenarioTable {
    /// The keys every scenario takes.
    pub common: ScenarioCommon,
    /// The road and its keys.
    pub road: RoadTable,
    /// The scenario's load case (`[scenario.vehicle]`; empty when the scenario drives
    /// `[vehicle]`).
    pub vehicle: LoadCase,
}

/// `[scenario.vehicle]`: the load case of the `[[scenario]]` it follows: `[vehicle]` data that
/// differ on this scenario only (a laden body `ms = 300.0`, a heavy passenger `mp = 110.0`),
/// each within the physical range of its `[vehicle]` key. The design is scored, and must meet
/// every constraint, on each scenario with that scenario's vehicle. A key the search varies
/// (`ga.variables`) cannot be overridden; a value `[design]` gives a vehicle key is, on this
/// scenario.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadCase {
    /// Unsprung mass on this scenario (kg; default `vehicle.mu`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mu: Option<f64>,
    /// Sprung mass on this scenario (kg; default `vehicle.ms`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ms: Option<f64>,
    /// Seat + passenger mass on this scenario (kg; default `vehicle.mp`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mp: Option<f64>,
    /// Tyre stiffness on this scenario (N/m; default `vehicle.kt`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kt: Option<f64>,
    /// Tyre damping on this scenario (Ns/m; default `vehicle.ct`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ct: Option<f64>,
}

impl LoadCase {
    /// The keys, in the order of the struct: the `[vehicle]` keys.
    pub const KEYS: &'static [&'static str] = &["mu", "ms", "mp", "kt", "ct"];

    /// Every key with its value, `None` where `[vehicle]` holds.
    pub fn entries(&self) -> [(&'static str, Option<f64>); 5] {
        [
            ("mu", self.mu),
            ("ms", self.ms),
            ("mp", self.mp),
            ("kt", self.kt),
            ("ct", self.ct),
        ]
    }

    /// The keys this case overrides, with their values, in key order.
    pub fn given(&self) -> impl Iterator<Item = (&'static str, f64)> {
        self.entries()
            .into_iter()
            .filter_map(|(k, v)| v.map(|v| (k, v)))
    }

    /// Whether the case overrides nothing (the scenario drives `[vehicle]`).
    pub fn is_empty(&self) -> bool {
        self.given().next().is_none()
    }

    /// Design `p` with this case's values in place of its vehicle data: `p` itself, bit for
    /// bit, when the case is empty.
    pub fn apply(&self, p: &Params) -> Params {
        let mut q = *p;
        for (k, v) in self.given() {
            q.set(k, v);
        }
        q
    }
}

/// The keys of a `[[scenario]]` that every road takes.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioCommon {
    /// Name used in outputs (default `<road>-<speed>`, e.g. `bump-27`); unique among the
    /// scenarios.
    #[serde(default)]
    pub name: Option<String>,
    /// Vehicle speed (km/h, required; above 0, at most 500).
    pub speed_kmh: f64,
    /// Weight in the objective's sum (-, default 1; at least 0, and one scenario above 0).
    #[serde(default = "one")]
    pub weight: f64,
    /// Scored metric: `accel_ratio` (default, seed eq. 5), `peak_seat_accel`,
    /// `rms_seat_accel`, `wk_rms`, `vdv`, `mtvv` or `crest_factor`.
    #[serde(default = "default_metric")]
    pub metric: MetricKind,
    /// `time` (default: a time-domain simulation) or `spectral` (the response PSD's integral;
    /// `iso8608` roads and the linear model only).
    #[serde(default)]
    pub method: Method,
    /// Recorded window of this scenario (s, default `simulation.window`).
    #[serde(default)]
    pub window: Option<f64>,
    /// Time step of this scenario (s, default `simulation.dt`; at most the window).
    #[serde(default)]
    pub dt: Option<f64>,
    /// How the bodies start (time domain): `steady-state` (default for `sine` and `iso8608`)
    /// or `rest` (default for `bump` and `profile`; a profile allows `rest` only).
    #[serde(default)]
    pub start: Option<Start>,
    /// Lead-in (s, at least 0): simulated before the record and excluded from every metric.
    /// Default 0, except on a profile road: the time the slowest mode of the `[design]` (on
    /// the scenario's vehicle) takes to decay to 1%, rounded up to 0.1 s, at most 10 s.
    #[serde(default)]
    pub lead_in: Option<f64>,
}

impl ScenarioCommon {
    /// The keys, in the order of the struct.
    pub const KEYS: &'static [&'static str] = &[
        "name",
        "speed_kmh",
        "weight",
        "metric",
        "method",
        "window",
        "dt",
        "start",
        "lead_in",
    ];
}

fn one() -> f64 {
    1.0
}

fn default_metric() -> MetricKind {
    MetricKind::AccelRatio
}

/// The road of a `[[scenario]]` with the keys of its kind, as written (absent keys `None`).
#[derive(Debug, Clone, PartialEq)]
pub enum RoadTable {
    /// `road = "bump"`.
    Bump(BumpTable),
    /// `road = "sine"`.
    Sine(SineTable),
    /// `road = "iso8608"`.
    Iso8608(Iso8608Table),
    /// `road = "profile"`.
    Profile(ProfileTable),
}

impl RoadTable {
    /// The kind of road.
    pub fn kind(&self) -> RoadKind {
        match self {
            RoadTable::Bump(_) => RoadKind::Bump,
            RoadTable::Sine(_) => RoadKind::Sine,
            RoadTable::Iso8608(_) => RoadKind::Iso8608,
            RoadTable::Profile(_) => RoadKind::Profile,
        }
    }
}

/// The keys of `road = "bump"` (seed eq. 9: one half-cosine crossbar).
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BumpTable {
    /// Bump height h, peak to peak (m, default 0.05; above 0, at most 10).
    #[serde(default)]
    pub height: Option<f64>,
    /// Bump length l (m, default 0.05; above 0, at most 1000).
    #[serde(default)]
    pub length: Option<f64>,
    /// Bump length correction c of seed eq. 9 (-, default 2.5; above 0, at most 100).
    #[serde(default)]
    pub correction: Option<f64>,
}

impl BumpTable {
    /// The keys.
    pub const KEYS: &'static [&'static str] = &["height", "length", "correction"];
}

/// The keys of `road = "sine"` (seed eq. 2-3: a sinusoidal road over the whole window).
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SineTable {
    /// Sine height, peak to peak (m, default 0.05; above 0, at most 10).
    #[serde(default)]
    pub height: Option<f64>,
    /// Sine road wavelength (m; above 0, at most 10000); give this or `lambda`.
    #[serde(default)]
    pub wavelength: Option<f64>,
    /// Sine road frequency as a ratio to the first natural frequency (-; above 0, at most
    /// 1000); give this or `wavelength`.
    #[serde(default)]
    pub lambda: Option<f64>,
}

impl SineTable {
    /// The keys.
    pub const KEYS: &'static [&'static str] = &["height", "wavelength", "lambda"];
}

/// The keys of `road = "iso8608"` (an ISO 8608 random road of a class, a sum of cosines).
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Iso8608Table {
    /// ISO 8608 class, `A` (best) to `H` (worst) (required).
    #[serde(default)]
    pub class: Option<RoadClass>,
    /// Seed of the random road's phases (default 1; any u64, as `seed`).
    #[serde(default, with = "seed::option")]
    pub road_seed: Option<u64>,
    /// Number of cosines of the random road (default 1000; 1 to 1000000, and at most
    /// 10000000 over all the iso8608 scenarios).
    #[serde(default)]
    pub components: Option<usize>,
    /// Lowest spatial frequency of the random road (cycles/m, default 0.01; 1e-4 to 1000, below
    /// `n_max`).
    #[serde(default)]
    pub n_min: Option<f64>,
    /// Highest spatial frequency of the random road (cycles/m, default 10; 1e-4 to 1000).
    #[serde(default)]
    pub n_max: Option<f64>,
}

impl Iso8608Table {
    /// The keys.
    pub const KEYS: &'static [&'static str] =
        &["class", "road_seed", "components", "n_min", "n_max"];
}

/// The keys of `road = "profile"` (a measured road profile).
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProfileTable {
    /// Profile CSV (columns distance m, elevation m; required), relative to the config file's
    /// folder. The config hash covers the file's bytes, not its name.
    #[serde(default)]
    pub path: Option<PathBuf>,
}

impl ProfileTable {
    /// The keys.
    pub const KEYS: &'static [&'static str] = &["path"];
}

impl ScenarioTable {
    /// The kind of road.
    pub fn kind(&self) -> RoadKind {
        self.road.kind()
    }

    /// The profile file of a profile road (`None` on another road or when not given).
    pub fn path(&self) -> Option<&PathBuf> {
        match &self.road {
            RoadTable::Profile(p) => p.path.as_ref(),
            _ => None,
        }
    }

    /// The profile file of a profile road, to change in place.
    pub fn path_mut(&mut self) -> Option<&mut Option<PathBuf>> {
        match &mut self.road {
            RoadTable::Profile(p) => Some(&mut p.path),
            _ => None,
        }
    }

    /// Display name.
    pub fn display_name(&self) -> String {
        match &self.common.name {
            Some(n) => n.clone(),
            None => format!("{}-{}", self.kind().name(), self.common.speed_kmh),
        }
    }

    /// Speed (m/s).
    pub fn speed(&self) -> f64 {
        self.common.speed_kmh / 3.6
    }

    /// The start in force: `start`, else steady state on the roads that are sums of cosines
    /// (sine, ISO 8608) and rest on the others (bump, profile).
    pub fn start(&self) -> Start {
        self.common.start.unwrap_or(match self.kind() {
            RoadKind::Sine | RoadKind::Iso8608 => Start::SteadyState,
            RoadKind::Bump | RoadKind::Profile => Start::Rest,
        })
    }

    /// The lead-in in force (s): `lead_in`, else `profile_default` on a profile road and 0 on
    /// the others.
    pub fn lead_in(&self, profile_default: f64) -> f64 {
        self.common.lead_in.unwrap_or(match self.kind() {
            RoadKind::Profile => profile_default,
            _ => 0.0,
        })
    }

    /// Reads scenario `index` from its TOML table: the road, then the common keys and the
    /// road's keys, each with `deny_unknown_fields`.
    fn from_table(
        index: usize,
        mut table: toml::Table,
    ) -> Result<ScenarioTable, ScenarioTableError> {
        let at = |source: toml::de::Error| ScenarioTableError::Keys { index, source };
        let kind = match table.remove("road") {
            None => return Err(ScenarioTableError::MissingRoad { index }),
            Some(v) => RoadKind::deserialize(v)
                .map_err(|source| ScenarioTableError::Road { index, source })?,
        };
        let vehicle = match table.remove("vehicle") {
            None => LoadCase::default(),
            Some(v) => LoadCase::from_value(index, v)?,
        };
        let mut road = toml::Table::new();
        let mut common = toml::Table::new();
        for (key, value) in table {
            if ScenarioCommon::KEYS.contains(&key.as_str()) {
                common.insert(key, value);
            } else if kind.keys().contains(&key.as_str()) {
                road.insert(key, value);
            } else {
                return Err(ScenarioTableError::UnknownKey { index, kind, key });
            }
        }
        let common = ScenarioCommon::deserialize(toml::Value::Table(common)).map_err(at)?;
        let road = toml::Value::Table(road);
        let road = match kind {
            RoadKind::Bump => RoadTable::Bump(BumpTable::deserialize(road).map_err(at)?),
            RoadKind::Sine => RoadTable::Sine(SineTable::deserialize(road).map_err(at)?),
            RoadKind::Iso8608 => RoadTable::Iso8608(Iso8608Table::deserialize(road).map_err(at)?),
            RoadKind::Profile => RoadTable::Profile(ProfileTable::deserialize(road).map_err(at)?),
        };
        Ok(ScenarioTable {
            common,
            road,
            vehicle,
        })
    }
}

impl LoadCase {
    /// Reads the load case of scenario `index` from its `vehicle` value: a table of vehicle
    /// keys, each a number.
    fn from_value(index: usize, value: toml::Value) -> Result<LoadCase, ScenarioTableError> {
        let toml::Value::Table(table) = value else {
            return Err(ScenarioTableError::VehicleNotATable {
                index,
                value: value.to_string(),
            });
        };
        if let Some((key, value)) = table
            .iter()
            .find(|(k, _)| !LoadCase::KEYS.contains(&k.as_str()))
        {
            return Err(ScenarioTableError::UnknownVehicleKey {
                index,
                key: key.clone(),
                value: value.to_string(),
            });
        }
        LoadCase::deserialize(toml::Value::Table(table))
            .map_err(|source| ScenarioTableError::VehicleKeys { index, source })
    }
}

/// Why a `[[scenario]]` table cannot be read. Its text is what the user sees (serde carries
/// it as the load error's message), so it names the scenario by index and the key.
#[derive(Debug, thiserror::Error)]
enum ScenarioTableError {
    /// No `road` key.
    #[error("scenario[{index}]: missing key \"road\" (bump, sine, iso8608 or profile)")]
    MissingRoad { index: usize },
    /// A `road` that is not a road kind.
    #[error("scenario[{index}].road: {}", .source.message().trim())]
    Road {
        index: usize,
        #[source]
        source: toml::de::Error,
    },
    /// A key that is neither a common scenario key nor one of the road's.
    #[error("{}", unknown_key(*.index, *.kind, .key))]
    UnknownKey {
        index: usize,
        kind: RoadKind,
        key: String,
    },
    /// A common or road key of the wrong type or value.
    #[error("scenario[{index}]: {}", .source.message().trim())]
    Keys {
        index: usize,
        #[source]
        source: toml::de::Error,
    },
    /// A `vehicle` key that is not a table of vehicle keys.
    #[error(
        "scenario[{index}].vehicle = {value}: expected a table of vehicle keys \
         ([scenario.vehicle] after the [[scenario]], or vehicle = {{ ms = 300.0 }})"
    )]
    VehicleNotATable { index: usize, value: String },
    /// A load-case key that is not a vehicle key.
    #[error("{}", unknown_vehicle_key(*.index, .key, .value))]
    UnknownVehicleKey {
        index: usize,
        key: String,
        value: String,
    },
    /// A load-case key of the wrong type.
    #[error("scenario[{index}].vehicle: {}", .source.message().trim())]
    VehicleKeys {
        index: usize,
        #[source]
        source: toml::de::Error,
    },
}

/// Keys as a message lists them: `"a", "b"`.
fn quoted(keys: &[&str]) -> String {
    keys.iter()
        .map(|k| format!("\"{k}\""))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The message of a load-case key that is not a vehicle key.
fn unknown_vehicle_key(index: usize, key: &str, value: &str) -> String {
    format!(
        "scenario[{index}].vehicle.{key} = {value}: not a vehicle key; a load case overrides {} (the \
         [vehicle] keys; the design's springs and dampers are the search's)",
        quoted(LoadCase::KEYS)
    )
}

/// The message of a key that is neither a common scenario key nor one of the road's.
fn unknown_key(index: usize, kind: RoadKind, key: &str) -> String {
    format!(
        "scenario[{index}] (road = \"{}\"): unknown key \"{key}\"; keys of this road: {}; keys \
         of every scenario: \"road\", {}, and the load case table \"vehicle\"",
        kind.name(),
        quoted(kind.keys()),
        quoted(ScenarioCommon::KEYS),
    )
}

/// Reads the `[[scenario]]` array, each table knowing its index for its messages.
pub(crate) fn deserialize_scenarios<'de, D: Deserializer<'de>>(
    d: D,
) -> Result<Vec<ScenarioTable>, D::Error> {
    d.deserialize_seq(ScenariosVisitor)
}

struct ScenariosVisitor;

impl<'de> Visitor<'de> for ScenariosVisitor {
    type Value = Vec<ScenarioTable>;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an array of [[scenario]] tables")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
        let mut out = Vec::new();
        while let Some(table) = seq.next_element::<toml::Table>()? {
            out.push(ScenarioTable::from_table(out.len(), table).map_err(A::Error::custom)?);
        }
        Ok(out)
    }
}

/// A scenario as it is written out: one flat table in the order the keys have always had
/// (the config hash reads this text).
#[derive(Serialize)]
struct FlatScenario {
    #[serde(skip_serializing_if = "Option::is_none")]
    name: Option<String>,
    road: RoadKind,
    speed_kmh: f64,
    weight: f64,
    metric: MetricKind,
    method: Method,
    #[serde(skip_serializing_if = "Option::is_none")]
    window: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    dt: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    height: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    length: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    correction: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    wavelength: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    lambda: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    class: Option<RoadClass>,
    #[serde(skip_serializing_if = "Option::is_none", with = "seed::option")]
    road_seed: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    components: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    n_min: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    n_max: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    path: Option<PathBuf>,
    #[serde(skip_serializing_if = "Option::is_none")]
    start: Option<Start>,
    #[serde(skip_serializing_if = "Option::is_none")]
    lead_in: Option<f64>,
    #[serde(skip_serializing_if = "LoadCase::is_empty")]
    vehicle: LoadCase,
}

impl From<ScenarioTable> for FlatScenario {
    fn from(s: ScenarioTable) -> FlatScenario {
        let c = s.common;
        let mut flat = FlatScenario {
            name: c.name,
            road: s.road.kind(),
            speed_kmh: c.speed_kmh,
            weight: c.weight,
            metric: c.metric,
            method: c.method,
            window: c.window,
            dt: c.dt,
            height: None,
            length: None,
            correction: None,
            wavelength: None,
            lambda: None,
            class: None,
            road_seed: None,
            components: None,
            n_min: None,
            n_max: None,
            path: None,
            start: c.start,
            lead_in: c.lead_in,
            vehicle: s.vehicle,
        };
        match s.road {
            RoadTable::Bump(b) => {
                (flat.height, flat.length, flat.correction) = (b.height, b.length, b.correction)
            }
            RoadTable::Sine(w) => {
                (flat.height, flat.wavelength, flat.lambda) = (w.height, w.wavelength, w.lambda)
            }
            RoadTable::Iso8608(r) => {
                (flat.class, flat.road_seed, flat.components) =
                    (r.class, r.road_seed, r.components);
                (flat.n_min, flat.n_max) = (r.n_min, r.n_max);
            }
            RoadTable::Profile(p) => flat.path = p.path,
        }
        flat
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> Result<Vec<ScenarioTable>, String> {
        #[derive(Deserialize)]
        struct Doc {
            #[serde(rename = "scenario", deserialize_with = "deserialize_scenarios")]
            scenarios: Vec<ScenarioTable>,
        }
        toml::from_str::<Doc>(text)
            .map(|d| d.scenarios)
            .map_err(|e| e.message().to_string())
    }

    /// Every key list names the fields its struct reads, and a key of another road is refused
    /// naming the scenario, the road and the key.
    #[test]
    fn each_road_takes_its_own_keys_and_refuses_the_others_by_name() {
        let samples = [
            ("bump", "height = 0.1\nlength = 0.2\ncorrection = 2.0"),
            ("sine", "height = 0.1\nwavelength = 4.0\nlambda = 1.0"),
            (
                "iso8608",
                "class = \"C\"\nroad_seed = 3\ncomponents = 10\nn_min = 0.1\nn_max = 1.0",
            ),
            ("profile", "path = \"x.csv\""),
        ];
        let all: Vec<&str> = samples
            .iter()
            .flat_map(|(_, t)| t.lines().map(|l| l.split(" =").next().unwrap_or("")))
            .collect();
        for (road, keys) in samples {
            let text = format!(
                "[[scenario]]\nroad = \"{road}\"\nspeed_kmh = 1.0\nname = \"n\"\nlead_in = 0.5\n{keys}\n"
            );
            let s = read(&text).expect("reads");
            let flat = toml::to_string(&s[0]).expect("writes");
            for line in keys.lines() {
                assert!(flat.contains(line), "{road}: {line} in {flat}");
            }
            let kind = s[0].kind();
            assert_eq!(kind.name(), road);
            for other in all.iter().filter(|k| !kind.keys().contains(k)) {
                let text = format!("{text}{other} = 1\n");
                let m = read(&text).expect_err("refused");
                assert!(
                    m.contains(&format!(
                        "scenario[0] (road = \"{road}\"): unknown key \"{other}\"; keys of this road: "
                    )),
                    "{m}"
                );
            }
        }
    }

    /// The flat form keeps the key order the config hash has always read.
    #[test]
    fn the_written_form_is_one_flat_table_in_the_old_order() {
        let text = "[[scenario]]\nlead_in = 1.0\nheight = 0.1\nroad = \"bump\"\nspeed_kmh = 27.0\nname = \"a\"\n";
        let s = read(text).expect("reads");
        assert_eq!(
            toml::to_string(&s[0]).expect("writes"),
            "name = \"a\"\nroad = \"bump\"\nspeed_kmh = 27.0\nweight = 1.0\n\
             metric = \"accel_ratio\"\nmethod = \"time\"\nheight = 0.1\nlead_in = 1.0\n"
        );
        let laden = format!("{text}[scenario.vehicle]\nmp = 110.0\nms = 300.0\n");
        let s = read(&laden).expect("reads a load case");
        assert_eq!(
            toml::to_string(&s[0]).expect("writes"),
            "name = \"a\"\nroad = \"bump\"\nspeed_kmh = 27.0\nweight = 1.0\n\
             metric = \"accel_ratio\"\nmethod = \"time\"\nheight = 0.1\nlead_in = 1.0\n\n\
             [vehicle]\nms = 300.0\nmp = 110.0\n"
        );
        let empty = read(&format!("{text}[scenario.vehicle]\n")).expect("an empty case");
        assert!(empty[0].vehicle.is_empty());
        assert_eq!(
            toml::to_string(&empty[0]).expect("writes"),
            toml::to_string(&read(text).expect("reads")[0]).expect("writes"),
            "an empty load case is written as none"
        );
        let m = read("[[scenario]]\nspeed_kmh = 1.0\n").expect_err("no road");
        assert!(m.contains("scenario[0]: missing key \"road\""), "{m}");
        let m = read("[[scenario]]\nroad = \"bumpy\"\nspeed_kmh = 1.0\n").expect_err("bad road");
        assert!(m.contains("scenario[0].road") && m.contains("bumpy"), "{m}");
    }

    fn validate(sets: &[&str]) -> Result<crate::config::ValidConfig, String> {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        crate::config::Config::parse_with_sets(
            include_str!("../../../configs/paper.toml"),
            "paper.toml",
            &sets,
        )
        .and_then(|c| c.validate())
        .map_err(|e| e.to_string())
    }

    /// A load case is read from `[scenario.vehicle]` or `--set scenario.i.vehicle.<key>`, and
    /// is carried by the valid scenario; a config with one has its own hash, pinned here.
    #[test]
    fn a_load_case_is_read_from_its_table_or_by_set_and_hashed() {
        let text = "[[scenario]]\nname = \"laden\"\nroad = \"bump\"\nspeed_kmh = 27.0\n\n\
                    [scenario.vehicle]\nms = 300.0\n\n\
                    [[scenario]]\nroad = \"bump\"\nspeed_kmh = 40.0\n";
        let s = read(text).expect("reads");
        assert_eq!(s[0].vehicle.ms, Some(300.0));
        assert!(
            s[1].vehicle.is_empty(),
            "a case belongs to its own scenario"
        );
        let c = validate(&["scenario.0.vehicle.mp=110"]).expect("by --set");
        let v = c.scenarios()[0].vehicle;
        assert_eq!(v.given().collect::<Vec<_>>(), vec![("mp", 110.0)]);
        assert!(c.scenarios()[1].vehicle.is_empty());
        let plain = validate(&[]).expect("paper");
        assert_ne!(c.hash(), plain.hash());
        assert_eq!(c.hash(), "13258f7035f548fe");
        let back = crate::config::ValidConfig::from_toml_str(&c.to_toml().expect("toml"))
            .expect("reads back");
        assert_eq!(back.scenarios(), c.scenarios());
        assert_eq!(back.hash(), c.hash());
    }

    /// Bad load cases: a key that is not a vehicle key (the valid ones listed), a value of the
    /// wrong type, out of range or not finite, a vehicle key the search varies, and a
    /// `vehicle` that is not a table; each message names `scenario[i].vehicle.<key>` and the
    /// value.
    #[test]
    fn a_bad_load_case_is_refused_by_key_and_value() {
        for (set, want) in [
            (
                "scenario.1.vehicle.ksp=30000",
                "scenario[1].vehicle.ksp = 30000: not a vehicle key; a load case overrides \
                 \"mu\", \"ms\", \"mp\", \"kt\", \"ct\"",
            ),
            (
                "scenario.0.vehicle.mp=\"heavy\"",
                "scenario[0].vehicle: invalid type",
            ),
            (
                "scenario.0.vehicle.ms=0.5",
                "scenario[0].vehicle.ms = 0.5: must be a mass from 1 to 100000 kg",
            ),
            (
                "scenario.0.vehicle.kt=nan",
                "scenario[0].vehicle.kt = NaN: must be",
            ),
            (
                "scenario.1.vehicle.ct=inf",
                "scenario[1].vehicle.ct = inf: must be",
            ),
            (
                "scenario.0.vehicle.ct=-1",
                "scenario[0].vehicle.ct = -1: must be a damping",
            ),
            (
                "scenario.0.vehicle=300",
                "scenario[0].vehicle = 300: expected a table",
            ),
        ] {
            let m = validate(&[set]).expect_err(set);
            assert!(m.contains(want), "{set}: {m}");
        }
        let m = validate(&[
            "ga.variables=[\"ksp\", \"msp\"]",
            "bounds.msp={lo=230.0, hi=300.0}",
            "scenario.1.vehicle.ms=300",
        ])
        .expect_err("a design variable");
        assert!(
            m.contains(
                "scenario[1].vehicle.ms = 300: ms is a design variable (ga.variables[1] = \"msp\")"
            ),
            "{m}"
        );
    }
}
