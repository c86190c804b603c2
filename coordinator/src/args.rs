//! Arguments and output formats that several subcommands share.

use crate::error::bad;
use anyhow::Result;
use clap::{Args, ValueEnum};
use ridega::config::{ConfigError, ValidConfig};
use std::path::{Path, PathBuf};

/// Config file and overrides, shared by the subcommands that read a config.
#[derive(Debug, Args)]
pub struct ConfigArgs {
    /// The TOML config file.
    #[arg(short = 'c', long, value_name = "FILE")]
    pub config: PathBuf,
    /// Override a config key, e.g. `--set design.ksp=34000` (repeatable; dotted keys, arrays by index).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

impl ConfigArgs {
    /// Loads and validates the config with the overrides applied.
    pub fn load(&self) -> Result<ValidConfig> {
        load_config("--config", &self.config, &self.set)
    }
}

/// Loads and validates the config file option `flag` names, with `sets` applied. A file that
/// cannot be read (missing, a directory, a FIFO, a device, too large) is bad input naming
/// `flag`, the path and what the path is.
pub fn load_config(flag: &str, path: &Path, sets: &[String]) -> Result<ValidConfig> {
    ValidConfig::load(path, sets).map_err(|e| match e {
        ConfigError::Io { path, source } => bad(format!(
            "{flag} {}: cannot read config file: {source}",
            path.display()
        )),
        e => e.into(),
    })
}

/// Output format: a table for people or one JSON document.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TableOrJson {
    /// Human-readable table.
    Table,
    /// One JSON document.
    Json,
}

/// Output format of `compare`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TableOrJsonOrMd {
    /// Aligned text.
    Table,
    /// One JSON document.
    Json,
    /// Markdown tables.
    Md,
}

/// Output format of `frf`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CsvOrJson {
    /// CSV: a header line, then one row per frequency (the natural frequencies are in JSON).
    Csv,
    /// One JSON document.
    Json,
}
