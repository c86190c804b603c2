//! Integration tests: the built `ridega` binary, run as a user would, with hermetic temp dirs.
#![allow(clippy::unwrap_used)]

mod harness;

mod act;
mod algorithms;
mod bad_input;
mod bad_input_limits;
mod bench;
mod build_identity;
mod checkpoint_files;
mod config_reference;
mod configs;
mod constraints;
mod csv_output;
mod docs;
mod edges_numeric;
mod engineering;
mod folders;
mod forged;
mod frf;
mod golden;
mod help;
mod identity;
mod islands;
mod leftovers;
mod load_cases;
mod messages;
mod objectives;
mod optimise;
#[cfg(feature = "zenoh")]
mod partition;
mod paths;
mod plumbing;
mod preset_roundtrip;
mod road;
mod shard;
mod simulate;
mod single_resume;
mod slurm;
mod start;
mod stops;
mod study;
mod study_signals;
mod worker_scratch;
#[cfg(feature = "zenoh")]
mod zenoh;
#[cfg(feature = "zenoh")]
mod zenoh_trust;
