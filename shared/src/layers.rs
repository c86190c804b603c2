//! The crate map's rules, checked on the sources (test-only):
//!
//! - every `crate::<module>` path in a file names a module of the same or a lower layer (test
//!   modules and comments included);
//! - no module names an item of the crate root (`crate::Name`): the root is the facade for the
//!   binaries, above every layer, so an item defined or re-exported there and used from a module
//!   would be an import going up;
//! - the module-level import graph has no cycle: `crate::a::b::Item` used in the code of module
//!   `c` (not its comments, not its test module: a test may use a sibling to build its inputs)
//!   is an edge from `c` to the longest prefix `a::b` that is a module of its own file.
//!
//! Paths relative to a module (`super::`, `self::`) are not followed; the crate's style is
//! explicit `crate::` paths.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The layer of a top-level module; `None` for a module the crate map does not list.
fn layer(module: &str) -> Option<u32> {
    Some(match module {
        "error" | "fault" | "files" | "hash" | "plan" | "threads" | "usage" => 0,
        "physics" | "report" | "build" => 1,
        "search" => 2,
        "config" => 3,
        "objective" => 4,
        "optimize" => 5,
        "fabric" => 6,
        "library_error" => 7,
        _ => return None,
    })
}

/// The files that are not held to the map: the crate root (modules and the facade) and this
/// checker (its test sources are string literals full of `crate::` paths).
const UNCHECKED: [&str; 2] = ["lib.rs", "layers.rs"];

/// One source file: its path under `src` (with `/`) and its text.
struct Source {
    rel: String,
    text: String,
}

impl Source {
    /// The module the file is: `search/ga.rs` is `search::ga`, `search/mod.rs` is `search`.
    fn module(&self) -> String {
        let stem = self.rel.trim_end_matches(".rs");
        let stem = stem.strip_suffix("/mod").unwrap_or(stem);
        stem.replace('/', "::")
    }

    /// The top-level module the file belongs to.
    fn top(&self) -> &str {
        let first = self.rel.split('/').next().unwrap_or("");
        first.trim_end_matches(".rs")
    }
}

/// One `crate::` path in a source: its line (1-based), its segments, and whether it stands in a
/// comment or in the file's test module.
struct CratePath {
    line: usize,
    segments: Vec<String>,
    in_comment: bool,
    in_test: bool,
}

/// Every `crate::` path in a text (`$crate::` in macros excluded). A file's test module is the
/// `#[cfg(test)] mod` at its end: every line from there on is test code.
fn crate_paths(text: &str) -> Vec<CratePath> {
    let mut out = Vec::new();
    let mut in_test = false;
    let mut after_cfg_test = false;
    let mut start = 0;
    for (n, line) in text.split('\n').enumerate() {
        let code = line.trim_start();
        in_test |= after_cfg_test && (code.starts_with("mod ") || code.starts_with("pub mod "));
        after_cfg_test = code == "#[cfg(test)]" || (after_cfg_test && code.starts_with("#["));
        let comment_at = line.find("//").unwrap_or(line.len());
        let mut from = 0;
        while let Some(i) = line[from..].find("crate::") {
            let at = from + i;
            from = at + "crate::".len();
            if line[..at].ends_with('$') || line[..at].ends_with(is_ident) {
                continue;
            }
            for segments in paths(&text[start + from..]) {
                out.push(CratePath {
                    line: n + 1,
                    segments,
                    in_comment: at >= comment_at,
                    in_test,
                });
            }
        }
        start += line.len() + 1;
    }
    out
}

fn is_ident(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// The paths a use tree at the start of `rest` names, each as its identifiers: `a::b::C` is
/// one, `a::{self, b::{C, D}}` three (`a`, `a::b::C`, `a::b::D`).
fn paths(rest: &str) -> Vec<Vec<String>> {
    let mut prefix = Vec::new();
    let mut rest = rest;
    loop {
        let ident: String = rest.chars().take_while(|c| is_ident(*c)).collect();
        if ident.is_empty() {
            break;
        }
        rest = &rest[ident.len()..];
        prefix.push(ident);
        match rest.strip_prefix("::") {
            Some(r) => rest = r,
            None => return vec![prefix],
        }
    }
    let Some(group) = rest.strip_prefix('{') else {
        return vec![prefix];
    };
    let mut out = Vec::new();
    for item in top_level_items(group) {
        let item = item.trim();
        if item == "self" || item.starts_with("self ") {
            out.push(prefix.clone());
            continue;
        }
        for tail in paths(item) {
            out.push(prefix.iter().cloned().chain(tail).collect());
        }
    }
    out
}

/// The comma-separated items of a brace group, up to its closing brace (nested groups kept
/// whole).
fn top_level_items(group: &str) -> Vec<&str> {
    let (mut items, mut depth, mut from) = (Vec::new(), 0usize, 0);
    for (i, c) in group.char_indices() {
        match c {
            '{' => depth += 1,
            '}' if depth == 0 => {
                items.push(&group[from..i]);
                return items;
            }
            '}' => depth -= 1,
            ',' if depth == 0 => {
                items.push(&group[from..i]);
                from = i + 1;
            }
            _ => {}
        }
    }
    items
}

/// What the crate map says about a set of sources: the imports that go up or name the root,
/// the modules without a layer, and the module graph's edges.
#[derive(Default)]
struct Findings {
    wrong: Vec<String>,
    edges: BTreeMap<String, BTreeSet<String>>,
}

fn check(sources: &[Source]) -> Findings {
    let modules: BTreeSet<String> = sources.iter().map(Source::module).collect();
    let tops: BTreeSet<&str> = sources.iter().map(Source::top).collect();
    let mut found = Findings::default();
    for s in sources
        .iter()
        .filter(|s| !UNCHECKED.contains(&s.rel.as_str()))
    {
        let (top, module) = (s.top(), s.module());
        let Some(own) = layer(top) else {
            found.wrong.push(format!(
                "{}: module {top} has no layer in the crate map",
                s.rel
            ));
            continue;
        };
        for p in crate_paths(&s.text) {
            let Some(name) = p.segments.first() else {
                continue;
            };
            let at = format!("{}:{}", s.rel, p.line);
            if !tops.contains(name.as_str()) {
                found
                    .wrong
                    .push(format!("{at}: {module} uses the root item crate::{name}"));
                continue;
            }
            if layer(name).is_some_and(|l| l > own) {
                found.wrong.push(format!("{at}: {top} -> {name}"));
            }
            let target = (1..=p.segments.len())
                .rev()
                .map(|k| p.segments[..k].join("::"))
                .find(|m| modules.contains(m))
                .unwrap_or_else(|| name.clone());
            if !p.in_comment && !p.in_test && target != module {
                found
                    .edges
                    .entry(module.clone())
                    .or_default()
                    .insert(target);
            }
        }
    }
    found
}

/// The cycles of a graph: one per strongly connected component of more than one module, as the
/// component's modules in sorted order and one closed path through them.
fn cycles(edges: &BTreeMap<String, BTreeSet<String>>) -> Vec<(Vec<String>, Vec<String>)> {
    let reach = |from: &str| -> BTreeSet<String> {
        let mut seen = BTreeSet::new();
        let mut todo = vec![from.to_string()];
        while let Some(m) = todo.pop() {
            for t in edges.get(&m).into_iter().flatten() {
                if seen.insert(t.clone()) {
                    todo.push(t.clone());
                }
            }
        }
        seen
    };
    let reaches: BTreeMap<&String, BTreeSet<String>> =
        edges.keys().map(|m| (m, reach(m))).collect();
    let mut out = Vec::new();
    let mut done = BTreeSet::new();
    for (m, r) in &reaches {
        if done.contains(*m) || !r.contains(*m) {
            continue;
        }
        let component: Vec<String> = r
            .iter()
            .filter(|t| reaches.get(t).is_some_and(|rt| rt.contains(*m)))
            .cloned()
            .collect();
        done.extend(component.iter().cloned());
        out.push((component.clone(), closed_path(edges, m, &component)));
    }
    out
}

/// A shortest path from `start` back to itself inside `component` (breadth first).
fn closed_path(
    edges: &BTreeMap<String, BTreeSet<String>>,
    start: &str,
    component: &[String],
) -> Vec<String> {
    let mut before: BTreeMap<String, String> = BTreeMap::new();
    let mut queue = std::collections::VecDeque::from([start.to_string()]);
    while let Some(m) = queue.pop_front() {
        for t in edges.get(&m).into_iter().flatten() {
            if !component.contains(t) || before.contains_key(t) {
                continue;
            }
            before.insert(t.clone(), m.clone());
            if t == start {
                let mut path = vec![start.to_string()];
                let mut at = m.clone();
                while at != start {
                    path.push(at.clone());
                    at = before[&at].clone();
                }
                path.push(start.to_string());
                path.reverse();
                return path;
            }
            queue.push_back(t.clone());
        }
    }
    vec![start.to_string()]
}

fn files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).expect("src readable") {
        let p = e.expect("entry").path();
        if p.is_dir() {
            files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The crate's own sources.
fn crate_sources() -> Vec<Source> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut all = Vec::new();
    files(&src, &mut all);
    all.iter()
        .map(|f| Source {
            rel: f
                .strip_prefix(&src)
                .expect("under src")
                .to_string_lossy()
                .replace('\\', "/"),
            text: std::fs::read_to_string(f).expect("readable"),
        })
        .collect()
}

#[test]
fn imports_only_go_down() {
    let sources = crate_sources();
    let found = check(&sources);
    assert!(
        found.wrong.is_empty(),
        "imports against the layers:\n{}",
        found.wrong.join("\n")
    );
    assert!(sources.len() > 30, "found only {} sources", sources.len());
}

#[test]
fn the_module_graph_has_no_cycle() {
    let found = check(&crate_sources());
    let unknown: Vec<String> = cycles(&found.edges)
        .into_iter()
        .map(|(modules, path)| format!("{} (modules {})", path.join(" -> "), modules.join(", ")))
        .collect();
    assert!(unknown.is_empty(), "import cycles:\n{}", unknown.join("\n"));
}

#[cfg(test)]
mod tests {
    use super::{check, cycles, Source};

    fn sources(files: &[(&str, &str)]) -> Vec<Source> {
        files
            .iter()
            .map(|(rel, text)| Source {
                rel: rel.to_string(),
                text: text.to_string(),
            })
            .collect()
    }

    #[test]
    fn an_import_going_up_is_refused() {
        let found = check(&sources(&[
            ("physics/model.rs", "use crate::config::Config;"),
            ("config/mod.rs", "use crate::physics::model::Model;"),
        ]));
        assert_eq!(found.wrong, ["physics/model.rs:1: physics -> config"]);
    }

    #[test]
    fn a_root_item_used_from_a_module_is_refused() {
        let found = check(&sources(&[
            ("lib.rs", "pub const G: f64 = 9.8;\npub mod physics;"),
            (
                "physics/model.rs",
                "fn w(m: f64) -> f64 {\n    m * crate::G\n}",
            ),
        ]));
        assert_eq!(
            found.wrong,
            ["physics/model.rs:2: physics::model uses the root item crate::G"]
        );
    }

    #[test]
    fn a_module_outside_the_map_is_refused() {
        let found = check(&sources(&[("extra.rs", "")]));
        assert_eq!(
            found.wrong,
            ["extra.rs: module extra has no layer in the crate map"]
        );
    }

    #[test]
    fn a_cycle_is_found_with_its_modules() {
        let found = check(&sources(&[
            ("search/mod.rs", "pub mod a;"),
            ("physics/model.rs", "pub struct M;"),
            (
                "search/a.rs",
                "use crate::search::{\n    self,\n    g::{G, H as I},\n    b,\n};",
            ),
            (
                "search/b.rs",
                "use crate::search::c::C; use crate::physics::model::M;",
            ),
            ("search/c.rs", "pub struct C(crate::search::a::A);"),
            ("search/g.rs", "/// [`crate::physics`]"),
            (
                "search/e.rs",
                "#[cfg(test)]\n#[allow(dead_code)]\nmod tests {\n    use crate::search::d::D;\n}",
            ),
            (
                "search/d.rs",
                "use crate::search::a::A; // crate::search::e: no edge",
            ),
        ]));
        assert!(found.wrong.is_empty(), "{:?}", found.wrong);
        let found = cycles(&found.edges);
        assert_eq!(found.len(), 1);
        assert_eq!(found[0].0, ["search::a", "search::b", "search::c"]);
        assert_eq!(
            found[0].1,
            ["search::a", "search::b", "search::c", "search::a"]
        );
    }

    #[test]
    fn a_tree_has_no_cycle() {
        let found = check(&sources(&[
            (
                "search/a.rs",
                "use crate::search::b::B; use crate::physics::model::M;",
            ),
            ("search/b.rs", "use crate::physics::model::M;"),
            ("physics/model.rs", "pub struct M;"),
        ]));
        assert!(cycles(&found.edges).is_empty());
    }
}
