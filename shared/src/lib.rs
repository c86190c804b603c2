//! ridega: design a car's tyre-suspension-seat system for ride comfort.
//!
//! # Crate map
//!
//! Layers, bottom to top; a module imports only from layers below it (a unit test,
//! `layers::imports_only_go_down`, reads the sources and holds every file to it):
//!
//! | layer | modules | what it is |
//! |---|---|---|
//! | 1 | [`physics`] | the 3-DoF quarter car with a seat: model, integrators, roads, IRI, Wk, metrics, exposure, spectral evaluation, the batched kernel and its one instruction-set dispatcher |
//! | 1 | [`report`] | statistics of repeated runs, the plot engine and the seed's figures (`plot`) |
//! | 2 | [`search`] | the encoding, the GA's operators and loop, the island model's epochs, topologies and migration, the checkpoint |
//! | 3 | [`config`] | the TOML schema, `--set`, loading and hashing, and validation into one [`ValidConfig`] that carries what the layers below need |
//! | 4 | [`objective`] | the bridge: a validated config's scenarios as an objective a design is scored by |
//! | 5 | [`optimize`] | a run: the objective as the search's problem, driven to a report |
//! | 6 | [`fabric`] | islands on worker processes (feature `fabric`): wire type, iceoryx2 transport, conversion, the worker pool (a pure epoch ledger and a supervisor of the worker processes, composed over the transport's link) and the worker's serve loop |
//! | 1 | [`build`] | the binary's identity (commit, rustc, features, the kernel's instruction set) |
//! | 0 | [`error`] | what every error of the library says about itself: whether it is the user's bad input |
//! | 0 | [`fault`] | test-only fault hooks, armed only by the test-only binaries |
//! | 0 | [`files`] | reading a file the user names: a regular file of bounded size only |
//! | 0 | [`threads`] | thread counts from the environment, bounded by the cores |
//! | 0 | [`usage`] | a command line's usage error as one line |
//!
//! `config` sits above `search` (not below, as a first sketch had it): validation builds the
//! search's own types (the encoding, every island's operators, the archipelago plan), so the
//! search layer never sees a file format and config is where user input becomes typed values
//! of every layer beneath it.
//!
//! Features: `fabric` (iceoryx2) and `plot` (plotters) are on by default; without them the
//! crate still builds the physics, config, objective, search and statistics
//! (`cargo build -p ridega-shared --no-default-features`).
//!
//! The definitions follow the team's DESIGN reference; every quantity is SI unless a name says
//! otherwise (`speed_kmh`).

pub mod build;
pub mod config;
pub mod error;
#[cfg(feature = "fabric")]
pub mod fabric;
pub mod fault;
pub mod files;
pub mod objective;
pub mod optimize;
pub mod physics;
pub mod report;
pub mod search;
pub mod threads;
pub mod usage;

// The facade: the types the binaries use, by their short paths.
pub use config::{Config, ConfigError, Scenario, ScenarioRoad, ValidConfig};
pub use objective::{Evaluation, Objective};
pub use optimize::{DesignProblem, RunReport};
pub use physics::model::{Model, Params};
pub use physics::simd::Isa;
pub use search::ga::{Encoding, GenerationStats, Problem};
pub use search::islands::RunState;

/// Standard gravity (m/s^2), used for the static tyre load.
pub const G: f64 = 9.80665;

/// The program version written into every result.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// 64-bit FNV-1a: the stable, dependency-free hash behind config hashes and population digests
/// (the same bytes give the same hash on every machine and in every version). Hand-written on
/// purpose: the hashes are written into results and checkpoints, so the function must never
/// change under a dependency update, and ten lines pin it better than a crate's version.
#[derive(Debug, Clone, Copy)]
pub struct Fnv1a(u64);

impl Default for Fnv1a {
    fn default() -> Self {
        Fnv1a(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv1a {
    /// Feeds bytes.
    pub fn eat(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 ^= u64::from(*b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    /// The hash so far.
    pub fn finish(&self) -> u64 {
        self.0
    }
}

#[cfg(test)]
mod layers {
    //! The crate map's rule, checked on the sources: every `crate::<module>` path in a file
    //! names a module of the same or a lower layer (test modules included).

    use std::path::Path;

    /// The layer of a top-level module (`None`: not layered: the crate root's items).
    fn layer(module: &str) -> Option<u32> {
        Some(match module {
            "error" | "fault" | "files" | "threads" | "usage" => 0,
            "physics" | "report" | "build" => 1,
            "search" => 2,
            "config" => 3,
            "objective" => 4,
            "optimize" => 5,
            "fabric" => 6,
            _ => return None,
        })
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

    #[test]
    fn imports_only_go_down() {
        let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
        let mut all = Vec::new();
        files(&src, &mut all);
        let mut wrong = Vec::new();
        for f in &all {
            let rel = f.strip_prefix(&src).expect("under src");
            let top = rel.iter().next().and_then(|c| c.to_str()).unwrap_or("");
            let top = top.trim_end_matches(".rs");
            let Some(own) = layer(top) else { continue };
            let text = std::fs::read_to_string(f).expect("readable");
            for (n, line) in text.lines().enumerate() {
                let mut rest = line;
                while let Some(i) = rest.find("crate::") {
                    rest = &rest[i + 7..];
                    let name: String = rest
                        .chars()
                        .take_while(|c| c.is_ascii_lowercase() || *c == '_')
                        .collect();
                    if let Some(l) = layer(&name) {
                        if l > own {
                            wrong.push(format!("{}:{}: {top} -> {name}", rel.display(), n + 1));
                        }
                    }
                }
            }
        }
        assert!(
            wrong.is_empty(),
            "imports against the layers:\n{}",
            wrong.join("\n")
        );
        assert!(all.len() > 30, "found only {} sources", all.len());
    }
}
