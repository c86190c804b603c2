//! The configuration reference (`ridega config reference`, `docs/config.md`), generated from
//! the schema itself: the doc comments of the schema's structs and fields (read from their
//! source, so they are the one place a key is documented), the defaults as the schema's own
//! `Default`s write them, the allowed values of each enum as serde names them, and the physical
//! ranges validation checks.
//!
//! The sources are formatted by rustfmt, so a struct is `pub struct Name {` up to a line `}`,
//! and a field is its `///` lines, its attributes and `pub name: Type,` on one line. A unit test
//! checks that every key the resolved config can hold is in the reference.

use crate::config::range::{param_range, PhysicalRange};
use crate::config::scenario::{Method, MetricKind, RoadKind};
use crate::config::schema::{
    CheckpointConfig, Constraints, Design, ExposureConfig, GaConfig, IslandsConfig,
    NonlinearConfig, Preset, Simulation, SpawnKind, SpectralConfig, Suspension, TransportKind,
    Vehicle,
};
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::fmt::Write as _;

/// The source files whose structs the reference documents.
const SOURCES: [&str; 4] = [
    include_str!("schema.rs"),
    include_str!("scenario.rs"),
    include_str!("constraint.rs"),
    include_str!("goal.rs"),
];

/// A struct of the schema as its source declares it.
struct StructDoc {
    name: String,
    doc: String,
    fields: Vec<FieldDoc>,
}

/// A field of a schema struct: its TOML key, Rust type and doc comment.
struct FieldDoc {
    key: String,
    ty: String,
    doc: String,
}

/// Every `pub struct` of the sources, with its fields.
fn structs() -> Vec<StructDoc> {
    let mut out = Vec::new();
    for src in SOURCES {
        let mut doc = Vec::new();
        let mut lines = src.lines();
        while let Some(line) = lines.next() {
            let t = line.trim();
            if let Some(d) = t.strip_prefix("///") {
                doc.push(d.trim().to_string());
            } else if let Some(rest) = t.strip_prefix("pub struct ") {
                if let Some(name) = rest.strip_suffix(" {") {
                    let fields = fields(&mut lines);
                    out.push(StructDoc {
                        name: name.to_string(),
                        doc: doc.join(" "),
                        fields,
                    });
                }
                doc.clear();
            } else if !t.starts_with("#[") {
                doc.clear();
            }
        }
    }
    out
}

/// The fields of a struct whose body `lines` is at, up to its closing `}`.
fn fields<'a>(lines: &mut impl Iterator<Item = &'a str>) -> Vec<FieldDoc> {
    let mut out = Vec::new();
    let (mut doc, mut attrs) = (Vec::new(), String::new());
    for line in lines.by_ref() {
        let t = line.trim();
        if t == "}" {
            break;
        }
        if let Some(d) = t.strip_prefix("///") {
            doc.push(d.trim().to_string());
        } else if let Some(f) = t.strip_prefix("pub ") {
            let (name, ty) = f.split_once(": ").unwrap_or((f, ""));
            let key = serde_rename(&attrs).unwrap_or_else(|| name.to_string());
            out.push(FieldDoc {
                key,
                ty: ty.trim_end_matches(',').to_string(),
                doc: doc.join(" "),
            });
            doc.clear();
            attrs.clear();
        } else {
            attrs.push_str(t);
        }
    }
    out
}

/// The name `#[serde(rename = "...")]` gives a field.
fn serde_rename(attrs: &str) -> Option<String> {
    let rest = attrs.split("rename = \"").nth(1)?;
    Some(rest.split('"').next()?.to_string())
}

/// The names serde accepts for a unit-variant enum, read from its refusal of a name it does
/// not know ("unknown variant `x`, expected one of `a`, `b`").
fn variants<T: DeserializeOwned>() -> String {
    let e = match T::deserialize(toml::Value::String("\u{1}".into())) {
        Ok(_) => return String::new(),
        Err(e) => e.message().to_string(),
    };
    let list = e
        .split("expected one of ")
        .nth(1)
        .or_else(|| e.split("expected ").nth(1))
        .unwrap_or("");
    list.split(", ").collect::<Vec<_>>().join(", ")
}

/// The allowed values of a field of Rust type `ty` (its last path segment names it), when the
/// type is an enum of names.
fn allowed(ty: &str) -> String {
    let name = ty.trim_start_matches("Option<").trim_end_matches('>');
    let last = name.rsplit("::").next().unwrap_or(name);
    match last {
        "Damper" => variants::<crate::physics::model::Damper>(),
        "Integrator" => variants::<crate::physics::integrate::Integrator>(),
        "Start" => variants::<crate::physics::integrate::Start>(),
        "RoadClass" => variants::<crate::physics::road::RoadClass>(),
        "Peaks" => variants::<crate::physics::spectral::Peaks>(),
        "Standard" => variants::<crate::physics::exposure::Standard>(),
        "Selection" => variants::<crate::search::ga::Selection>(),
        "FitnessTransform" => variants::<crate::search::ga::FitnessTransform>(),
        "Crossover" => variants::<crate::search::ga::Crossover>(),
        "Algorithm" => variants::<crate::search::operators::Algorithm>(),
        "Constraints" if name.contains("score") => variants::<crate::search::score::Constraints>(),
        "Polish" => variants::<crate::search::polish::Polish>(),
        "DeVariant" => variants::<crate::search::de::DeVariant>(),
        "Emigrants" => variants::<crate::search::topology::Emigrants>(),
        "Replacement" => variants::<crate::search::topology::Replacement>(),
        "Topology" => "`ring`, `full`, `star`, or a list of edges `[[from, to], ...]`".into(),
        "TransportKind" => variants::<TransportKind>(),
        "SpawnKind" => variants::<SpawnKind>(),
        "Preset" => variants::<Preset>(),
        "MetricKind" => variants::<MetricKind>(),
        "Method" => variants::<Method>(),
        "RoadKind" => variants::<RoadKind>(),
        "Sense" => variants::<crate::config::goal::Sense>(),
        _ => String::new(),
    }
}

/// The type of a field as the TOML file writes it.
fn toml_type(ty: &str) -> &'static str {
    let inner = ty.trim_start_matches("Option<").trim_end_matches('>');
    match inner {
        "f64" => "number",
        "usize" | "u32" => "integer",
        "u64" => "integer",
        "bool" => "boolean",
        "String" => "string",
        "PathBuf" => "path",
        "Vec<String" => "array of strings",
        "CheckpointEveryToml" => "number or string",
        t if t.ends_with("Topology") => "string or array",
        _ => "string",
    }
}

/// The physical range validation checks a number against, by its key.
fn range(section: &str, key: &str) -> Option<PhysicalRange> {
    match (section, key) {
        ("vehicle" | "design" | "bounds.<variable>" | "scenario.vehicle", k) => param_range(k),
        ("[[scenario]]", "speed_kmh") => Some(PhysicalRange::SPEED),
        ("nonlinear", "bump_stop_travel") => Some(PhysicalRange::TRAVEL),
        ("nonlinear", "bump_stop_k") => Some(PhysicalRange::BUMP_STOP_STIFFNESS),
        ("nonlinear", "actuator_max_force") => Some(PhysicalRange::FORCE),
        ("constraints", "max_tyre_deflection" | "max_suspension_travel") => {
            Some(PhysicalRange::TRAVEL)
        }
        (s, "height") if s.contains("bump") || s.contains("sine") => Some(PhysicalRange::HEIGHT),
        (s, "length") if s.contains("bump") => Some(PhysicalRange::BUMP_LENGTH),
        (s, "correction") if s.contains("bump") => Some(PhysicalRange::CORRECTION),
        (s, "wavelength") if s.contains("sine") => Some(PhysicalRange::WAVELENGTH),
        (s, "lambda") if s.contains("sine") => Some(PhysicalRange::LAMBDA),
        (s, "n_min" | "n_max") if s.contains("iso8608") => Some(PhysicalRange::WAVENUMBER),
        _ => None,
    }
}

/// A section's defaults as the schema's `Default` writes them.
fn defaults_of<T: Serialize + Default>() -> Option<toml::Table> {
    toml::Table::try_from(T::default()).ok()
}

/// The sections of the reference: heading, TOML path (as [`range`] and [`key_prefix`] know
/// it) and the struct that holds its keys.
const SECTIONS: [(&str, &str, &str); 22] = [
    ("Top level", "", "Config"),
    ("`[vehicle]`", "vehicle", "Vehicle"),
    ("`[suspension]`", "suspension", "Suspension"),
    ("`[design]`", "design", "Design"),
    ("`[bounds.<variable>]`", "bounds.<variable>", "Bound"),
    ("`[nonlinear]`", "nonlinear", "NonlinearConfig"),
    ("`[simulation]`", "simulation", "Simulation"),
    ("`[[scenario]]`", "[[scenario]]", "ScenarioCommon"),
    ("`[[scenario]]` with `road = \"bump\"`", "bump", "BumpTable"),
    ("`[[scenario]]` with `road = \"sine\"`", "sine", "SineTable"),
    (
        "`[[scenario]]` with `road = \"iso8608\"`",
        "iso8608",
        "Iso8608Table",
    ),
    (
        "`[[scenario]]` with `road = \"profile\"`",
        "profile",
        "ProfileTable",
    ),
    ("`[scenario.vehicle]`", "scenario.vehicle", "LoadCase"),
    ("`[constraints]`", "constraints", "Constraints"),
    ("`[[constraint]]`", "constraint", "ConstraintTable"),
    ("`[exposure]`", "exposure", "ExposureConfig"),
    ("`[[objective]]`", "objective", "ObjectiveTable"),
    ("`[spectral]`", "spectral", "SpectralConfig"),
    ("`[ga]`", "ga", "GaConfig"),
    ("`[islands]`", "islands", "IslandsConfig"),
    ("`[[islands.island]]`", "islands.island", "IslandOverride"),
    ("`[checkpoint]`", "checkpoint", "CheckpointConfig"),
];

/// The defaults of the section held by struct `name`, as its `Default` writes them (`None`
/// for a struct without one: its doc comments say the defaults).
fn defaults(name: &str) -> Option<toml::Table> {
    match name {
        "Config" => Some(toml::Table::from_iter([(
            "seed".to_string(),
            toml::Value::Integer(1),
        )])),
        "Vehicle" => defaults_of::<Vehicle>(),
        "Suspension" => defaults_of::<Suspension>(),
        "Design" => defaults_of::<Design>(),
        "NonlinearConfig" => defaults_of::<NonlinearConfig>(),
        "Simulation" => defaults_of::<Simulation>(),
        "Constraints" => defaults_of::<Constraints>(),
        "ExposureConfig" => defaults_of::<ExposureConfig>(),
        "SpectralConfig" => defaults_of::<SpectralConfig>(),
        "GaConfig" => defaults_of::<GaConfig>(),
        "IslandsConfig" => defaults_of::<IslandsConfig>(),
        "CheckpointConfig" => defaults_of::<CheckpointConfig>(),
        "ObjectiveTable" => Some(toml::Table::from_iter([
            ("weight".to_string(), toml::Value::Float(1.0)),
            ("sense".to_string(), toml::Value::String("min".into())),
        ])),
        _ => None,
    }
}

/// The fields of a section that are sections of their own (and so not rows of it).
fn is_subsection(struct_name: &str, key: &str) -> bool {
    match struct_name {
        "Config" => key != "seed",
        "IslandsConfig" => key == "island",
        _ => false,
    }
}

/// The dotted path a section's keys start with (`vehicle.`, `scenario.`; none at the top).
fn key_prefix(path: &str) -> String {
    match path {
        "" => String::new(),
        "[[scenario]]" | "bump" | "sine" | "iso8608" | "profile" => "scenario.".into(),
        p => format!("{p}."),
    }
}

/// A section struct's doc comment without the `[section]`: it starts with (the heading says
/// it), as a sentence.
fn section_doc(doc: &str) -> String {
    let rest = match doc.split_once("`: ") {
        Some((head, rest)) if head.starts_with("`[") && !head.contains(' ') => rest,
        _ => doc,
    };
    let mut chars = rest.chars();
    match chars.next() {
        Some(c) => c.to_uppercase().chain(chars).collect(),
        None => String::new(),
    }
}

/// Doc-comment text as a table cell: intra-doc link brackets dropped, pipes escaped.
fn cell(text: &str) -> String {
    text.replace("[`", "`")
        .replace("`]", "`")
        .replace('|', "\\|")
}

/// The configuration reference as Markdown (what `ridega config reference` prints).
pub fn reference() -> String {
    let structs = structs();
    let mut out = String::from(
        "# Configuration reference\n\n\
         Every key of a ridega config file (TOML), section by section. `ridega config \
         reference` prints this page; it is generated from the configuration schema's own \
         documentation, so do not edit it by hand: run `ridega config reference > \
         docs/config.md` after changing the schema. A key left out takes its default; an \
         unknown key is an error naming it. `--set KEY=VALUE` overrides any key of a file \
         (`--set design.ksp=34000`, `--set scenario.0.speed_kmh=60`).\n\n\
         Every `[[scenario]]` takes the keys of its own section and those of its road \
         (`road = \"bump\"`, `\"sine\"`, `\"iso8608\"` or `\"profile\"`); a key of another \
         road is refused by name.\n",
    );
    for (heading, path, name) in SECTIONS {
        let defaults = defaults(name);
        let Some(s) = structs.iter().find(|s| s.name == name) else {
            continue;
        };
        let _ = write!(out, "\n## {heading}\n\n{}\n\n", cell(&section_doc(&s.doc)));
        out.push_str("| Key | Type | Default | Range or values | Meaning |\n");
        out.push_str("| --- | --- | --- | --- | --- |\n");
        for f in s.fields.iter().filter(|f| !is_subsection(name, &f.key)) {
            let default = defaults
                .as_ref()
                .and_then(|d| d.get(&f.key))
                .map(|v| format!("`{}`", inline(v)))
                .unwrap_or_else(|| "-".into());
            let mut values = allowed(&f.ty);
            if let Some(r) = range(path, &f.key) {
                values = r.to_string();
            }
            let _ = writeln!(
                out,
                "| `{}{}` | {} | {} | {} | {} |",
                key_prefix(path),
                f.key,
                toml_type(&f.ty),
                cell(&default),
                cell(&values),
                cell(&f.doc)
            );
        }
    }
    out
}

/// A TOML value on one line.
fn inline(v: &toml::Value) -> String {
    match v {
        toml::Value::Table(t) => {
            let parts: Vec<String> = t
                .iter()
                .map(|(k, v)| format!("{k} = {}", inline(v)))
                .collect();
            format!("{{ {} }}", parts.join(", "))
        }
        toml::Value::Array(a) => {
            let parts: Vec<String> = a.iter().map(inline).collect();
            format!("[{}]", parts.join(", "))
        }
        v => v.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::scenario::{
        BumpTable, Iso8608Table, LoadCase, ProfileTable, ScenarioCommon, SineTable,
    };

    /// Every key of a resolved config that sets every section is a row of the reference.
    #[test]
    fn every_key_of_the_schema_is_in_the_reference() {
        let text = reference();
        let all = structs();
        for (_, _, name) in SECTIONS {
            let s = all
                .iter()
                .find(|s| s.name == name)
                .expect("a section's struct");
            assert!(!s.doc.is_empty(), "{name} has a doc comment");
            for f in s.fields.iter().filter(|f| !is_subsection(name, &f.key)) {
                assert!(!f.doc.is_empty(), "{name}.{} has a doc comment", f.key);
                assert!(
                    text.contains(&format!(".{}` |", f.key))
                        || text.contains(&format!("| `{}` |", f.key)),
                    "{}",
                    f.key
                );
            }
        }
        let keys = |t: &toml::Table| t.keys().cloned().collect::<Vec<_>>();
        for (name, table) in [
            ("GaConfig", defaults_of::<GaConfig>()),
            ("IslandsConfig", defaults_of::<IslandsConfig>()),
            ("Vehicle", defaults_of::<Vehicle>()),
        ] {
            let s = all.iter().find(|s| s.name == name).expect("struct");
            for k in keys(&table.expect("defaults")) {
                assert!(s.fields.iter().any(|f| f.key == k), "{name}.{k}");
            }
        }
        for (table, keys) in [
            ("BumpTable", BumpTable::KEYS),
            ("SineTable", SineTable::KEYS),
            ("Iso8608Table", Iso8608Table::KEYS),
            ("ProfileTable", ProfileTable::KEYS),
            ("ScenarioCommon", ScenarioCommon::KEYS),
            ("LoadCase", LoadCase::KEYS),
        ] {
            let s = all.iter().find(|s| s.name == table).expect("struct");
            let fields: Vec<&str> = s.fields.iter().map(|f| f.key.as_str()).collect();
            assert_eq!(fields, keys, "{table}");
        }
        assert!(text.contains("`roulette`"), "enum values listed");
        assert!(text.contains("a mass from 1 to 100000 kg"), "ranges listed");
    }
}
