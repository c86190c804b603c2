//! Commands of the binaries under test, each with a cleared environment: [`ridega`],
//! [`ridega_faulty`], [`with_faults`], the island-run builder [`island_cmd`], and the
//! one-call runners [`run`], [`run_ok`], [`run_json`], [`paper_json`].

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository root (the workspace).
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A command of `program` with a cleared environment (no `RIDEGA_*`, `HOME`, `TMPDIR` or
/// `RAYON_NUM_THREADS` of the caller's: only `PATH`), run from the repository root.
pub fn hermetic(program: impl AsRef<std::ffi::OsStr>) -> Command {
    let mut c = Command::new(program);
    c.env_clear()
        .env("PATH", std::env::var_os("PATH").unwrap_or_default())
        .current_dir(root());
    c
}

/// A `ridega` command with a cleared environment, run from the repository root.
pub fn ridega() -> Command {
    hermetic(env!("CARGO_BIN_EXE_ridega"))
}

/// The test-only `ridega-faulty` ([`faulty_exe`]: `ridega` with the fault hooks armed) as
/// [`ridega`] makes a command.
pub fn ridega_faulty() -> Command {
    hermetic(faulty_exe())
}

/// The `ridega-worker` next to the `ridega` under test.
pub fn worker_exe() -> PathBuf {
    Path::new(env!("CARGO_BIN_EXE_ridega")).with_file_name("ridega-worker")
}

/// The same command (arguments, environment, working folder; set its stdio afterwards), run by
/// the test-only `ridega-faulty` when it sets a `RIDEGA_FAULT_*` variable: the fault hooks are
/// armed only there (`ridega::fault`), and `ridega` ignores those variables. Otherwise run by the
/// same program.
pub fn with_faults(c: &Command) -> Command {
    let faults = c
        .get_envs()
        .any(|(k, v)| v.is_some() && k.to_string_lossy().starts_with("RIDEGA_FAULT_"));
    let mut n = if faults {
        Command::new(faulty_exe())
    } else {
        Command::new(c.get_program())
    };
    n.env_clear().args(c.get_args());
    for (k, v) in c.get_envs() {
        match v {
            Some(v) => n.env(k, v),
            None => n.env_remove(k),
        };
    }
    if let Some(d) = c.get_current_dir() {
        n.current_dir(d);
    }
    n
}

/// `ridega-faulty` (package `faulty/`), next to the `ridega` under test with its
/// `ridega-worker-faulty`. `cargo test --workspace` builds both; a run of this test target alone
/// does not, so they are checked to be there and no older than the libraries they link.
pub fn faulty_exe() -> PathBuf {
    static CHECKED: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    CHECKED.get_or_init(check_faulty).clone()
}

fn check_faulty() -> PathBuf {
    let ridega = Path::new(env!("CARGO_BIN_EXE_ridega"));
    let build = "build them: `cargo build --release -p ridega-faulty` (`cargo test \
                 --release --workspace` does)";
    let mtime = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
    let mut oldest = None;
    for name in ["ridega-faulty", "ridega-worker-faulty"] {
        let p = ridega.with_file_name(name);
        let t = mtime(&p).unwrap_or_else(|| panic!("{} is missing; {build}", p.display()));
        oldest = Some(oldest.map_or(t, |o: std::time::SystemTime| o.min(t)));
    }
    // The libraries the test build just made (the command line's and ridega's).
    let deps = ridega.with_file_name("deps");
    let newest_lib = std::fs::read_dir(&deps)
        .map(|d| {
            d.flatten()
                .filter(|e| {
                    let n = e.file_name().to_string_lossy().into_owned();
                    (n.starts_with("libridega_coordinator-") || n.starts_with("libridega-"))
                        && n.ends_with(".rlib")
                })
                .filter_map(|e| mtime(&e.path()))
                .max()
        })
        .ok()
        .flatten();
    if let (Some(lib), Some(bin)) = (newest_lib, oldest) {
        assert!(
            bin >= lib,
            "ridega-faulty or ridega-worker-faulty is older than the libraries in {}; {build}",
            deps.display()
        );
    }
    ridega.with_file_name("ridega-faulty")
}

/// `ridega run --config configs/paper-islands.toml --quiet --out <out>` and `settings` (e.g.
/// [`crate::harness::fixtures::SMALL`]); add `--force`, more `--set`s, a run id as the test
/// needs.
pub fn island_cmd(out: &Path, settings: &[&str]) -> Command {
    let mut c = ridega();
    c.args([
        "run",
        "--config",
        "configs/paper-islands.toml",
        "--quiet",
        "--out",
    ])
    .arg(out)
    .args(settings);
    c
}

/// The paper's config, as the tests name it (from the repository root).
pub const PAPER: &str = "configs/paper.toml";

/// The smoke config: a small case that runs in milliseconds.
pub const SMOKE: &str = "configs/smoke.toml";

/// The paper's case as an island model.
pub const PAPER_ISLANDS: &str = "configs/paper-islands.toml";

/// A rough-road case (random road, spectral or time domain).
pub const ROUGH_ROAD: &str = "configs/rough-road.toml";

/// A path as a command-line argument (the tests' paths are UTF-8).
pub fn path(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 path")
}

/// `road generate --class <class> --length <length>` and `rest`, as arguments.
pub fn generate_args<'a>(class: &'a str, length: &'a str, rest: &[&'a str]) -> Vec<&'a str> {
    let mut v = vec!["road", "generate", "--class", class, "--length", length];
    v.extend_from_slice(rest);
    v
}

/// Runs a command with arguments and returns its output.
pub fn run(args: &[&str]) -> Output {
    ridega().args(args).output().expect("ridega runs")
}

/// Runs a command that must succeed and returns its stdout.
pub fn run_ok(args: &[&str]) -> String {
    let o = run(args);
    assert!(
        o.status.success(),
        "ridega {args:?} failed ({:?}): {}",
        o.status.code(),
        stderr(&o)
    );
    stdout(&o)
}

/// Runs a command that must succeed and parses its stdout as JSON.
pub fn run_json(args: &[&str]) -> serde_json::Value {
    let out = run_ok(args);
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("ridega {args:?}: not JSON ({e}): {out}"))
}

/// `simulate --config <config> --format json`, which must succeed, parsed.
pub fn simulate_json(config: &Path) -> serde_json::Value {
    run_json(&["simulate", "--config", path(config), "--format", "json"])
}

/// `simulate --config <config> --trace <trace>`.
pub fn simulate_trace(config: &Path, trace: &Path) -> Output {
    run(&["simulate", "--config", path(config), "--trace", path(trace)])
}

/// `simulate --config <config> --format json` with `--set` overrides, which must succeed,
/// parsed.
pub fn simulate_json_with(config: &str, sets: &[&str]) -> serde_json::Value {
    let mut args = vec!["simulate", "--config", config, "--format", "json"];
    for s in sets {
        args.push("--set");
        args.push(s);
    }
    run_json(&args)
}

/// `simulate --config configs/paper.toml --format json` with extra `--set` overrides.
pub fn paper_json(sets: &[&str]) -> serde_json::Value {
    simulate_json_with(PAPER, sets)
}

/// Stdout as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// This process's user id as `id -u` prints it (empty when `id` cannot run): root-only tests
/// skip with a reason elsewhere.
pub fn uid() -> String {
    Command::new("id")
        .arg("-u")
        .output()
        .map(|o| stdout(&o).trim().to_string())
        .unwrap_or_default()
}
