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

/// Applies one `KEY=VALUE` (dotted key; a number indexes an array: `scenario.0.speed_kmh`; index
/// 0 of an absent key starts an array of tables: `constraint.0.quantity="vdv"`).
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
                // A missing key followed by index 0 starts an array of tables
                // (`constraint.0.max=0.1` in a config without `[[constraint]]`).
                let starts_array = parts[i + 1] == "0";
                t.entry((*part).to_string()).or_insert_with(|| {
                    if starts_array {
                        toml::Value::Array(vec![toml::Value::Table(toml::Table::new())])
                    } else {
                        toml::Value::Table(toml::Table::new())
                    }
                })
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Index 0 of an absent key starts an array of tables that later sets fill in; an index
    /// past an existing array's end is still refused.
    #[test]
    fn index_0_of_an_absent_key_starts_an_array_of_tables() {
        let mut t = toml::Table::new();
        apply_set(&mut t, "constraint.0.quantity=\"vdv\"").expect("starts the array");
        apply_set(&mut t, "constraint.0.max=0.1").expect("fills entry 0");
        let want: toml::Table =
            toml::from_str("[[constraint]]\nquantity = \"vdv\"\nmax = 0.1\n").expect("toml");
        assert_eq!(t, want);
        apply_set(&mut t, "constraint.0={quantity=\"mtvv\", max=2}").expect("replaces entry 0");
        assert_eq!(t["constraint"][0]["quantity"].as_str(), Some("mtvv"));
        let e = apply_set(&mut t, "constraint.1.max=1").expect_err("past the end");
        assert!(e.to_string().contains("--set constraint.1.max=1"), "{e}");
        let mut t = toml::Table::new();
        apply_set(&mut t, "a.1.b=1").expect("a table keyed `1`, refused later by the schema");
        assert!(t["a"].is_table());
    }
}
