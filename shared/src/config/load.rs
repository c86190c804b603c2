//! Reading a config: the file, its `--set` overrides, path resolution, the canonical TOML and
//! the content hash that names a run's configuration.

use crate::config::error::{invalid, ConfigError};
use crate::config::schema::{Config, IslandsConfig, Preset};
use crate::config::set::{apply_set, parse_set_value};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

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

/// Why the input file at `resolved` (already resolved) cannot be read as one of at most `max`
/// bytes, in words for a message naming its key; `None` when it can. A missing file, a
/// directory, a FIFO or a device and a file too large are each called what they are.
pub(crate) fn input_file_problem(resolved: &Path, max: u64) -> Option<String> {
    match crate::files::check_regular(resolved, max) {
        Ok(_) => None,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Some(format!(
            "no such file ({}; a relative path is relative to the config file's folder)",
            resolved.display()
        )),
        Err(e) => Some(format!("{e} ({})", resolved.display())),
    }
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

/// The dotted key path of each line of a TOML text that sets a key or opens a table (`[a.b]`
/// and `[[a]]` headers followed; the n-th `[[a]]` table is `a.n`), by line number from 1. A
/// key line's path is its table's path and the key as written before `=` (quotes dropped); a
/// header's is its table's (an error about a whole table points at its header).
fn key_paths(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut table = String::new();
    let mut counts: BTreeMap<String, usize> = BTreeMap::new();
    let unquote = |k: &str| {
        k.split('.')
            .map(|p| p.trim().trim_matches('"').trim_matches('\'').to_string())
            .collect::<Vec<_>>()
            .join(".")
    };
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if let Some(h) = line.strip_prefix("[[") {
            let name = unquote(h.split("]]").next().unwrap_or(""));
            let n = counts.entry(name.clone()).or_insert(0);
            table = format!("{name}.{n}");
            *n += 1;
            out.push((i + 1, table.clone()));
        } else if let Some(h) = line.strip_prefix('[') {
            table = unquote(h.split(']').next().unwrap_or(""));
            out.push((i + 1, table.clone()));
        } else if let Some((k, _)) = line.split_once('=') {
            if !line.starts_with('#') && !k.trim().is_empty() {
                let k = unquote(k);
                let path = if table.is_empty() {
                    k
                } else {
                    format!("{table}.{k}")
                };
                out.push((i + 1, path));
            }
        }
    }
    out
}

/// Whether dotted paths `a` and `b` are the same key or one holds the other.
fn overlaps(a: &str, b: &str) -> bool {
    let under = |x: &str, y: &str| x == y || x.starts_with(&format!("{y}."));
    under(a, b) || under(b, a)
}

/// The dotted path of what a span of `text` covers: the key of its line, or, for a span over
/// several key lines (an error about a whole table, such as a `[[scenario]]` whose keys do not fit
/// its road), the path those keys share.
fn span_path(text: &str, span: std::ops::Range<usize>) -> Option<String> {
    let line_of = |at: usize| text[..at.min(text.len())].matches('\n').count() + 1;
    let (first, last) = (
        line_of(span.start),
        line_of(span.end.max(span.start + 1) - 1),
    );
    let paths: Vec<String> = key_paths(text)
        .into_iter()
        .filter(|(l, _)| (first..=last).contains(l))
        .map(|(_, p)| p)
        .collect();
    let (head, rest) = paths.split_first()?;
    let mut common: Vec<&str> = head.split('.').collect();
    for p in rest {
        let n = common
            .iter()
            .zip(p.split('.'))
            .take_while(|(a, b)| *a == b)
            .count();
        common.truncate(n);
    }
    (!common.is_empty()).then(|| common.join("."))
}

/// The error of the config merged from the file and its `--set`s, told in the user's terms: the
/// `--set` that wrote the offending key, or else the file's own line of that key (the merged
/// text is the program's, so its line numbers mean nothing to the user).
fn merged_error(
    text: &str,
    origin: &str,
    sets: &[String],
    merged: &str,
    e: &toml::de::Error,
) -> ConfigError {
    let msg = e.message().trim().replace('\n', " ");
    let path = e.span().and_then(|span| span_path(merged, span));
    let Some(path) = path else {
        return ConfigError::Parse {
            origin: format!("{origin} with --set"),
            message: one_line_toml_error(merged, e),
        };
    };
    // The last --set of the key wins, as it did in the merge.
    if let Some(arg) = sets.iter().rev().find(|s| {
        s.split_once('=')
            .is_some_and(|(k, _)| overlaps(k.trim(), &path))
    }) {
        return ConfigError::Set {
            arg: arg.clone(),
            reason: format!("{msg} (key {path})"),
        };
    }
    // The file's line: the deepest key or table line whose path holds the offending key (a
    // line inside it would name another key).
    let found = key_paths(text)
        .into_iter()
        .filter(|(_, p)| *p == path || path.starts_with(&format!("{p}.")))
        .max_by_key(|(_, p)| p.len());
    let message = match found {
        Some((line_no, _)) => {
            let line = text.lines().nth(line_no - 1).unwrap_or("").trim();
            format!("line {line_no} (`{line}`): {msg}")
        }
        None => format!("key {path}: {msg}"),
    };
    ConfigError::Parse {
        origin: origin.to_string(),
        message,
    }
}

/// The `[ga]` keys and values of a preset name (`seed` sets nothing: the defaults are the
/// seed's).
fn preset_keys(v: &toml::Value) -> Result<&'static [(&'static str, &'static str)], ConfigError> {
    match v {
        toml::Value::String(p) if p == "seed" => Ok(&[]),
        toml::Value::String(p) if p == "reliable" => Ok(Preset::RELIABLE),
        other => Err(invalid(
            "ga.preset",
            other.to_string(),
            "expected \"seed\" or \"reliable\"",
        )),
    }
}

/// Applies `ga.preset`: a preset written in the config file fills in the `[ga]` keys the file
/// does not set; a preset given by `--set` also overrides the file's values of its keys (the
/// bundled configs spell out the seed's settings). Explicit `--set` keys, applied after this,
/// always win.
fn apply_preset(table: &mut toml::Table, sets: &[String]) -> Result<(), ConfigError> {
    let from_set = sets
        .iter()
        .rev()
        .filter_map(|s| s.split_once('='))
        .find(|(k, _)| k.trim() == "ga.preset")
        .map(|(_, v)| parse_set_value(v.trim()));
    let ga = match table
        .entry("ga")
        .or_insert_with(|| toml::Value::Table(toml::Table::new()))
    {
        toml::Value::Table(t) => t,
        _ => return Ok(()), // `ga` that is not a table: serde names it
    };
    let (keys, overwrite) = match (&from_set, ga.get("preset")) {
        (Some(v), _) => (preset_keys(v)?, true),
        (None, Some(v)) => (preset_keys(v)?, false),
        (None, None) => return Ok(()),
    };
    for (k, v) in keys {
        if overwrite || !ga.contains_key(*k) {
            ga.insert((*k).to_string(), parse_set_value(v));
        }
    }
    Ok(())
}

/// Drops `ga.preset` once [`apply_preset`] has expanded it (its value was checked there), so
/// the loaded config holds only what the preset resolved to: the config written back out
/// ([`Config::to_toml`]) and read again gets the same settings, not the preset applied a second
/// time over the keys left at their defaults.
fn expanded(table: &mut toml::Table) {
    if let Some(toml::Value::Table(ga)) = table.get_mut("ga") {
        ga.remove("preset");
    }
}

impl Config {
    /// Reads a config file, applies `--set` overrides and resolves relative paths; validate it
    /// with [`Config::validate`] (or read and validate at once with [`crate::config::ValidConfig::load`]).
    ///
    /// Every `scenario.path` is resolved once, here: a relative path (a `--set` value too) is
    /// taken relative to the config file's folder and made absolute, so the loaded config means
    /// the same files whatever the working directory. A profile road whose file does not exist
    /// is an error naming `scenario[i].path`, the value as written and where it was looked for.
    pub fn read(path: &Path, sets: &[String]) -> Result<Config, ConfigError> {
        let text = crate::files::read_regular_text(path, crate::files::MAX_CONFIG_BYTES).map_err(
            |source| ConfigError::Io {
                path: path.to_path_buf(),
                source,
            },
        )?;
        let origin = path.display().to_string();
        let mut cfg = Config::parse_with_sets(&text, &origin, sets)?;
        let base = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        for (i, path) in cfg.scenarios.iter_mut().enumerate() {
            let Some(path) = path.path_mut() else {
                continue;
            };
            if let Some(p) = path.take() {
                let resolved = resolve_path(base, &p);
                if let Some(why) = input_file_problem(&resolved, crate::files::MAX_PROFILE_BYTES) {
                    return Err(invalid(
                        format!("scenario[{i}].path"),
                        format!("\"{}\"", p.display()),
                        why,
                    ));
                }
                *path = Some(resolved);
            }
        }
        if let Some(isl) = cfg.islands.as_mut() {
            for (key, p) in [
                ("islands.zenoh_config", &mut isl.zenoh_config),
                ("islands.secret_file", &mut isl.secret_file),
            ] {
                if let Some(v) = p.take() {
                    let resolved = resolve_path(base, &v);
                    if let Some(why) =
                        input_file_problem(&resolved, crate::files::MAX_SMALL_FILE_BYTES)
                    {
                        return Err(invalid(key, format!("\"{}\"", v.display()), why));
                    }
                    *p = Some(resolved);
                }
            }
        }
        Ok(cfg)
    }

    /// Parses TOML text with overrides, without validating.
    pub fn parse_with_sets(
        text: &str,
        origin: &str,
        sets: &[String],
    ) -> Result<Config, ConfigError> {
        // A preset in the file is applied on the table (cheap text test: a false hit only takes
        // the table path, which reads the same config).
        if sets.is_empty() && !text.contains("preset") {
            return toml::from_str(text).map_err(|e| ConfigError::Parse {
                origin: origin.to_string(),
                message: one_line_toml_error(text, &e),
            });
        }
        let mut table: toml::Table = toml::from_str(text).map_err(|e| ConfigError::Parse {
            origin: origin.to_string(),
            message: one_line_toml_error(text, &e),
        })?;
        apply_preset(&mut table, sets)?;
        for s in sets {
            apply_set(&mut table, s)?;
        }
        expanded(&mut table);
        let merged = toml::to_string(&table).map_err(|e| ConfigError::Parse {
            origin: format!("{origin} with --set"),
            message: e.to_string(),
        })?;
        toml::from_str(&merged).map_err(|e| merged_error(text, origin, sets, &merged, &e))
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
    pub fn content_hash(&self) -> Result<String, ConfigError> {
        let mut canonical = self.clone();
        // How often a checkpoint is written cannot change a bit.
        canonical.checkpoint = None;
        if let Some(i) = canonical.islands.as_mut() {
            let d = IslandsConfig::default();
            i.workers = d.workers;
            i.max_restarts = d.max_restarts;
            // Where the workers run and how they are reached cannot change a bit.
            i.transport = d.transport;
            i.listen = d.listen;
            i.spawn = d.spawn;
            i.zenoh_config = d.zenoh_config;
            i.secret_file = d.secret_file;
            i.join_timeout = d.join_timeout;
        }
        for (i, path) in canonical
            .scenarios
            .iter_mut()
            .filter_map(|s| s.path_mut())
            .enumerate()
        {
            if let Some(p) = path {
                let bytes = crate::files::read_regular(p, crate::files::MAX_PROFILE_BYTES)
                    .map_err(|e| {
                        invalid(
                            format!("scenario[{i}].path"),
                            p.display(),
                            format!("cannot read the profile: {e}"),
                        )
                    })?;
                let mut h = crate::hash::Fnv1a::default();
                h.eat(&bytes);
                *path = Some(PathBuf::from(format!(
                    "fnv1a64:{:016x}:{}",
                    h.finish(),
                    bytes.len()
                )));
            }
        }
        let text = canonical.to_toml()?;
        let mut h = crate::hash::Fnv1a::default();
        h.eat(HASH_VERSION.as_bytes());
        h.eat(b"\n");
        h.eat(text.as_bytes());
        Ok(format!("{:016x}", h.finish()))
    }

    /// The config as a result folder records it, with the copies of its profile files that
    /// make the folder self-contained: each `scenario.path` becomes [`profile_copy_path`]
    /// (relative, so it resolves against the folder wherever it is moved), and the list holds
    /// (the file now, its place relative to the folder). Copying the files and loading the
    /// returned config from the folder gives a config with the same [`Config::content_hash`].
    pub fn for_folder(&self) -> (Config, Vec<(PathBuf, PathBuf)>) {
        let mut out = self.clone();
        let mut copies = Vec::new();
        for (i, s) in out.scenarios.iter_mut().enumerate() {
            if let Some(path) = s.path_mut() {
                if let Some(p) = path.take() {
                    let rel = profile_copy_path(i, &p);
                    copies.push((p, rel.clone()));
                    *path = Some(rel);
                }
            }
        }
        (out, copies)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PAPER: &str = include_str!("../../../configs/paper.toml");

    /// A `--set` that breaks a whole `[[scenario]]` table (a key of another road) is named as
    /// the `--set` it is, not as an unrelated line of the file; a file's own bad table is named
    /// by its `[[scenario]]` line.
    #[test]
    fn a_bad_scenario_table_is_told_by_its_set_or_its_own_line() {
        let sets = vec!["scenario.1.class=\"E\"".to_string()];
        let e = Config::parse_with_sets(PAPER, "paper.toml", &sets)
            .expect_err("a bump takes no class")
            .to_string();
        assert!(
            e.starts_with("--set scenario.1.class=\"E\": scenario[1]"),
            "{e}"
        );
        assert!(!e.contains("line "), "{e}");
        let text = "[ga]\npreset = \"reliable\"\n[[scenario]]\nroad = \"bump\"\nspeed_kmh = 27.0\nclass = \"E\"\n";
        let e = Config::parse_with_sets(text, "x.toml", &[])
            .expect_err("a bump takes no class")
            .to_string();
        assert!(
            e.starts_with("x.toml: line 3 (`[[scenario]]`): scenario[0]"),
            "{e}"
        );
    }
}
