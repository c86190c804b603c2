//! The subcommands, one module each: its arguments (clap) next to what it does.

pub mod bench;
pub mod clean;
pub mod compare;
pub mod completions;
pub mod config;
pub mod frf;
pub mod man;
pub mod road;
pub mod run;
pub mod simulate;
pub mod slurm;
pub mod study;
pub mod sweep;
