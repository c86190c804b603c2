//! ridega: design a car's tyre-suspension-seat system for ride comfort.
//!
//! # Crate map
//!
//! Layers, bottom to top; a module imports only from its own layer or the layers below it, never
//! an item of the crate root (the root is the facade, above every layer), and the module-level
//! import graph has no cycle (unit tests in `layers` read the sources and hold every file to
//! it):
//!
//! | layer | modules | what it is |
//! |---|---|---|
//! | 0 | [`error`] | the [`error::BadInput`] trait every error of the library implements |
//! | 0 | [`fault`] | test-only fault hooks, armed only by the test-only binaries |
//! | 0 | [`files`] | reading a file the user names: a regular file of bounded size only |
//! | 0 | [`hash`] | the stable FNV-1a hash behind config hashes and population digests |
//! | 0 | [`plan`] | the one batch planner: a list of designs in near-equal shares over threads, each cut into batches |
//! | 0 | [`threads`] | thread counts from the environment, bounded by the cores |
//! | 0 | [`usage`] | a command line's usage error as one line |
//! | 1 | [`physics`] | the 3-DoF quarter car with a seat: model, integrators, roads, IRI, Wk, metrics, exposure, spectral evaluation, the batched kernel and its one instruction-set dispatcher |
//! | 1 | [`report`] | statistics of repeated runs, the plot engine and the seed's figures (`plot`) |
//! | 1 | [`build`] | the binary's identity (commit, rustc, features, the kernel's instruction set) and [`build::VERSION`] |
//! | 2 | [`search`] | the encoding, the problem and its batched evaluation, the population, a `Strategy` per algorithm (GA, DE, CMA-ES), the generation loop, the island model's epochs, topologies and migration, the checkpoint |
//! | 3 | [`config`] | the TOML schema (a scenario's road as a tagged enum), `--set`, loading and hashing, validation into one [`ValidConfig`] that carries what the layers below need, and the configuration reference generated from the schema |
//! | 4 | [`objective`] | the bridge: a validated config's scenarios as an objective a design is scored by |
//! | 5 | [`optimize`] | a run: the objective as the search's problem, driven to a report |
//! | 6 | [`fabric`] | islands on worker processes (feature `fabric`): wire type and conversion, the coordinator's `Link` and the worker's `Endpoint` seams, one file per transport (iceoryx2, Zenoh), the worker pool (a pure epoch ledger and a supervisor of the worker processes, composed over the transport's link) and the worker's one serve loop, signal latch, run claims and clean-up |
//! | 7 | [`library_error`] | every error of the library as one enum, [`Error`], and whether a cause of an error chain is bad input |
//!
//! `config` sits above `search` (not below it): validation builds the
//! search's own types (the encoding, every island's operators, the archipelago plan), so the
//! search layer never sees a file format and config is where user input becomes typed values
//! of every layer beneath it.
//!
//! Features: `fabric` (iceoryx2) and `plot` (plotters) are on by default; without them the
//! crate still builds the physics, config, objective, search and statistics
//! (`cargo build -p ridega-shared --no-default-features`).
//!
//! Every quantity is SI unless a name says otherwise (`speed_kmh`).

pub mod build;
pub mod config;
pub mod error;
#[cfg(feature = "fabric")]
pub mod fabric;
pub mod fault;
pub mod files;
pub mod hash;
pub mod library_error;
pub mod objective;
pub mod optimize;
pub mod physics;
pub mod plan;
pub mod report;
pub mod search;
pub mod threads;
pub mod usage;

// The facade: the types the binaries use, by their short paths.
pub use config::{Config, ConfigError, Scenario, ScenarioRoad, ValidConfig};
pub use library_error::Error;
pub use objective::{Evaluation, Objective};
pub use optimize::{DesignProblem, RunReport};
pub use physics::model::{Model, Params};
pub use physics::simd::Isa;
pub use search::encoding::Encoding;
pub use search::islands::RunState;
pub use search::population::GenerationStats;
pub use search::problem::Problem;

#[cfg(test)]
mod layers;
