//! `--set KEY=VALUE`: overrides applied to the TOML table before serde reads it.

use crate::config::error::{ConfigError, SetPathError};

/// Parses a `--set` value: any TOML value (`34000`, `true`, `"x"`, `[1, 2]`), or else a bare string.
pub(crate) fn parse_set_value(raw: &str) -> toml::Value {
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
    if arg.contains(['\n', '\r']) {
        // A TOML value read from text with a line break could set more keys than the one
        // named (`ga.population=5\nfoo=1`): one --set sets one key.
        return Err(ConfigError::Set {
            arg: arg.replace('\n', "\\n").replace('\r', "\\r"),
            reason: "holds a line break; one --set KEY=VALUE sets one key, on one line".into(),
        });
    }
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
    let result = set_path(&mut root, &parts, value).map_err(|source| ConfigError::SetPath {
        arg: arg.to_string(),
        source,
    });
    if let toml::Value::Table(t) = root {
        *table = t;
    }
    result
}

fn set_path(
    root: &mut toml::Value,
    parts: &[&str],
    value: toml::Value,
) -> Result<(), SetPathError> {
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
                let idx: usize = part.parse().map_err(|_| SetPathError::NotAnIndex {
                    part: (*part).to_string(),
                })?;
                let len = a.len();
                let slot = a
                    .get_mut(idx)
                    .ok_or(SetPathError::OutOfRange { index: idx, len })?;
                if last {
                    *slot = value;
                    return Ok(());
                }
                slot
            }
            _ => {
                return Err(SetPathError::NotATable {
                    path: parts[..i].join("."),
                })
            }
        };
    }
    Ok(())
}
