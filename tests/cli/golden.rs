//! Golden search results pinned across commits.
//!
//! The determinism tests compare one binary with itself, so a change that reorders random draws
//! (or moves the last bit of an objective) passes them. This test runs a few fixed cases of
//! `ridega run` and compares the best chromosome, the bits of its objective, the generations,
//! the evaluations and the stop reason with `tests/golden/search.json`, which is checked in.
//!
//! When a change is *meant* to move the search path, regenerate the file with
//!
//! ```text
//! cargo build --release && RIDEGA_BLESS=1 cargo test --release --test cli golden::
//! ```
//!
//! and say so in the commit message (and in README.md, "Search path last moved"). The
//! `cargo build` is there because `--test cli` rebuilds `ridega` but not `ridega-worker`, which the
//! worker case runs.

use crate::harness::{ridega, root, stderr, temp_dir};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The regeneration command, printed on every mismatch.
const BLESS: &str =
    "cargo build --release && RIDEGA_BLESS=1 cargo test --release --test cli golden::";

/// The cases: (config, seed, `--set` overrides). Every one must have exactly one entry in the
/// golden file, in this order.
const CASES: &[(&str, u64, &[&str])] = &[
    ("configs/smoke.toml", 1, &[]),
    ("configs/smoke.toml", 2, &[]),
    ("configs/smoke.toml", 3, &[]),
    ("configs/paper.toml", 1, &[]),
    ("configs/paper.toml", 2, &[]),
    // In-process islands (the reference path; byte-identical to worker runs by contract).
    ("configs/paper-islands.toml", 1, &["islands.workers=0"]),
    (
        "configs/paper-islands.toml",
        2,
        &["islands.workers=0", "ga.max_generations=40"],
    ),
    // The multi-process path: 2 `ridega-worker` processes over iceoryx2, a full run.
    ("configs/paper-islands.toml", 2, &["islands.workers=2"]),
];

/// The golden file.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Golden {
    about: String,
    regenerate: String,
    cases: Vec<Entry>,
}

/// One pinned run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Entry {
    config: String,
    seed: u64,
    sets: Vec<String>,
    /// `best.chromosome` of `result.json`.
    best_chromosome: String,
    /// `f64::to_bits` of `best.objective.value`, 16 hex digits: what is compared.
    objective_bits: String,
    /// The same value in decimal, for humans (checked against `objective_bits`).
    objective: f64,
    generations: u64,
    evaluations: u64,
    stop_reason: String,
}

impl Entry {
    fn key(&self) -> String {
        format!(
            "{} --seed {}{}",
            self.config,
            self.seed,
            self.sets
                .iter()
                .map(|s| format!(" --set {s}"))
                .collect::<String>()
        )
    }
}

fn golden_path() -> PathBuf {
    root().join("tests/golden/search.json")
}

/// Runs one case into `dir` and reads the pinned fields from its `result.json`.
fn run_case(dir: &Path, config: &str, seed: u64, sets: &[&str]) -> Entry {
    let mut c = ridega();
    c.args(["run", "--config", config, "--seed", &seed.to_string()])
        .args(["--quiet", "--out"])
        .arg(dir);
    for s in sets {
        c.args(["--set", s]);
    }
    let o = c.output().expect("ridega runs");
    assert!(
        o.status.success(),
        "ridega run --config {config} --seed {seed} {sets:?} failed ({:?}; a worker run needs a \
         current target/release/ridega-worker: `cargo build --release`): {}",
        o.status.code(),
        stderr(&o)
    );
    let text = std::fs::read_to_string(dir.join("result.json")).expect("result.json");
    let r: serde_json::Value = serde_json::from_str(&text).expect("result.json is JSON");
    let field = |ptr: &str| {
        r.pointer(ptr)
            .unwrap_or_else(|| panic!("result.json has no {ptr}: {text}"))
            .clone()
    };
    let objective = field("/best/objective/value")
        .as_f64()
        .expect("best.objective.value is a number");
    Entry {
        config: config.to_string(),
        seed,
        sets: sets.iter().map(|s| (*s).to_string()).collect(),
        best_chromosome: field("/best/chromosome")
            .as_str()
            .expect("best.chromosome is a string")
            .to_string(),
        objective_bits: format!("{:016x}", objective.to_bits()),
        objective,
        generations: field("/generations").as_u64().expect("generations"),
        evaluations: field("/evaluations").as_u64().expect("evaluations"),
        stop_reason: field("/stop_reason")
            .as_str()
            .expect("stop_reason")
            .to_string(),
    }
}

/// The differences between a golden entry and a fresh run, one line each.
fn diff(want: &Entry, got: &Entry) -> Vec<String> {
    let mut d = Vec::new();
    let mut cmp = |name: &str, w: String, g: String| {
        if w != g {
            d.push(format!("    {name}: golden {w}, now {g}"));
        }
    };
    cmp(
        "best_chromosome",
        want.best_chromosome.clone(),
        got.best_chromosome.clone(),
    );
    cmp(
        "objective_bits",
        format!(
            "{} ({:e})",
            want.objective_bits,
            u64::from_str_radix(&want.objective_bits, 16).map_or(f64::NAN, f64::from_bits)
        ),
        format!("{} ({:e})", got.objective_bits, got.objective),
    );
    cmp(
        "generations",
        want.generations.to_string(),
        got.generations.to_string(),
    );
    cmp(
        "evaluations",
        want.evaluations.to_string(),
        got.evaluations.to_string(),
    );
    cmp(
        "stop_reason",
        want.stop_reason.clone(),
        got.stop_reason.clone(),
    );
    d
}

/// A golden entry whose decimal value disagrees with its bits was edited by hand.
fn self_consistent(e: &Entry) -> Result<(), String> {
    let bits = u64::from_str_radix(&e.objective_bits, 16)
        .ok()
        .filter(|_| e.objective_bits.len() == 16)
        .ok_or_else(|| format!("objective_bits {:?} is not 16 hex digits", e.objective_bits))?;
    if f64::from_bits(bits) != e.objective {
        return Err(format!(
            "objective {:e} is not the value of objective_bits {} ({:e})",
            e.objective,
            e.objective_bits,
            f64::from_bits(bits)
        ));
    }
    Ok(())
}

fn write_atomically(path: &Path, text: &str) {
    let dir = path.parent().expect("golden file has a parent");
    std::fs::create_dir_all(dir).expect("create tests/golden");
    let tmp = dir.join(format!(".search.json.{}.tmp", std::process::id()));
    std::fs::write(&tmp, text).expect("write golden temp file");
    std::fs::rename(&tmp, path).expect("rename golden file into place");
}

#[test]
fn golden_search_results_match_tests_golden_search_json() {
    let d = temp_dir("golden");
    let got: Vec<Entry> = CASES
        .iter()
        .enumerate()
        .map(|(k, (config, seed, sets))| run_case(&d.join(k.to_string()), config, *seed, sets))
        .collect();
    let _ = std::fs::remove_dir_all(&d);
    let path = golden_path();

    if std::env::var_os("RIDEGA_BLESS").is_some_and(|v| !v.is_empty() && v != "0") {
        let golden = Golden {
            about: "Golden results of `ridega run` (best chromosome, objective bits, generations, \
                    evaluations, stop reason), compared by tests/cli/golden.rs. Regenerate only \
                    when a change is meant to move the search path, and say so in the commit \
                    message and in README.md."
                .to_string(),
            regenerate: BLESS.to_string(),
            cases: got,
        };
        let text = serde_json::to_string_pretty(&golden).expect("serialise golden") + "\n";
        write_atomically(&path, &text);
        eprintln!("golden: wrote {}", path.display());
        return;
    }

    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e}\nRegenerate it with: {BLESS}", path.display()));
    let golden: Golden = serde_json::from_str(&text).unwrap_or_else(|e| {
        panic!(
            "{} is not a valid golden file: {e}\nRegenerate it with: {BLESS}",
            path.display()
        )
    });

    let mut problems = Vec::new();
    for e in &golden.cases {
        if let Err(m) = self_consistent(e) {
            problems.push(format!("  {}: {m}", e.key()));
        }
    }
    for g in &got {
        let matching: Vec<&Entry> = golden.cases.iter().filter(|w| w.key() == g.key()).collect();
        match matching.as_slice() {
            [] => problems.push(format!("  {}: missing from the golden file", g.key())),
            [w] => {
                let d = diff(w, g);
                if !d.is_empty() {
                    problems.push(format!("  {}: moved", g.key()));
                    problems.extend(d);
                }
            }
            _ => problems.push(format!("  {}: listed more than once", g.key())),
        }
    }
    for w in &golden.cases {
        if !got.iter().any(|g| g.key() == w.key()) {
            problems.push(format!(
                "  {}: in the golden file but not a case of tests/cli/golden.rs",
                w.key()
            ));
        }
    }
    assert!(
        problems.is_empty(),
        "the search path differs from {}:\n{}\n\
         If this change is meant to move the search path, regenerate with\n    {BLESS}\n\
         and say so in the commit message and README.md (\"Search path last moved\"); \
         otherwise it is a regression.",
        path.display(),
        problems.join("\n")
    );
}
