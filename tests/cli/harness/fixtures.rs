//! The configurations and settings the tests share: the small and long island cases, the mixed
//! archipelago, the paper config's text and its one-line variants, an island run's files.

use crate::harness::command::{root, PAPER};
use std::path::Path;

/// The paper-islands case on a coarser step, 4 islands of 20 in epochs of 5 generations, and
/// more arguments after.
macro_rules! coarse {
    ($($more:expr),*) => {
        &[
            "--set",
            "simulation.dt=5e-4",
            "--set",
            "simulation.window=0.5",
            "--set",
            "ga.population=20",
            "--set",
            "ga.window=0",
            "--set",
            "islands.interval=5",
            $($more),*
        ]
    };
}
#[cfg(feature = "zenoh")]
pub(crate) use coarse;

/// Fast but real: the coarse case for 20 generations, 4 epochs of 5.
pub const SMALL: &[&str] = coarse!("--set", "ga.max_generations=20");

/// [`SMALL`] without its generation count (the tests that set `ga.max_generations`
/// themselves).
pub const COARSE: &[&str] = coarse!();

/// A minimal island model: 2 islands, epochs of one generation, one migrant (set
/// `islands.workers` beside it).
pub const TWO_ISLANDS: &[&str] = &[
    "--set",
    "islands.count=2",
    "--set",
    "islands.interval=1",
    "--set",
    "islands.migrants=1",
];

/// A heterogeneous archipelago on top of SMALL: island 0 and 3 the GA, island 1 DE, island 2
/// CMA-ES, Deb's feasibility rules, a pattern polish at the end; migrants cross algorithms.
pub const MIXED: &[&str] = &[
    "--set",
    "ga.constraints=\"feasibility\"",
    "--set",
    "ga.selection=\"tournament\"",
    "--set",
    "ga.polish=\"pattern\"",
    "--set",
    "ga.polish_evaluations=60",
    "--set",
    "islands.island=[{index=1,algorithm=\"de\"},{index=2,algorithm=\"cmaes\"}]",
];

/// The text of `configs/paper.toml`.
pub fn paper_text() -> String {
    std::fs::read_to_string(root().join(PAPER)).expect("configs/paper.toml")
}

/// `configs/paper.toml` with the first line starting with `prefix` replaced by `line`
/// (panics if no line starts with `prefix`, so a changed config cannot silently void a test).
pub fn paper_with_line(prefix: &str, line: &str) -> String {
    let text = paper_text();
    let mut found = false;
    let out: Vec<String> = text
        .lines()
        .map(|l| {
            if !found && l.starts_with(prefix) {
                found = true;
                line.to_string()
            } else {
                l.to_string()
            }
        })
        .collect();
    assert!(
        found,
        "configs/paper.toml has no line starting with {prefix:?}"
    );
    out.join("\n") + "\n"
}

/// The columns of `ridega frf`'s CSV, and the keys of each of its JSON points.
pub const FRF_COLUMNS: [&str; 7] = [
    "f_hz",
    "lambda",
    "z3_q",
    "z3_q_phase_deg",
    "travel_q",
    "tyre_q",
    "wk",
];

/// The files of an island run that the determinism contract covers: the results and the
/// figures of the best design (config.toml and best.toml record `islands.workers`, which the
/// runs compared differ in).
pub const ISLAND_FILES: [&str; 6] = [
    "result.json",
    "generations.csv",
    "epochs.csv",
    "migrations.csv",
    "fig6-seat-acceleration.svg",
    "fig8-transmissibility.svg",
];

/// The contents of [`ISLAND_FILES`] in an island run's folder.
pub fn island_files(dir: &Path) -> Vec<String> {
    ISLAND_FILES
        .iter()
        .map(|f| {
            std::fs::read_to_string(dir.join(f))
                .unwrap_or_else(|e| panic!("{}/{f}: {e}", dir.display()))
        })
        .collect()
}
