//! Arguments and output formats that several subcommands share.

use anyhow::Result;
use clap::{Args, ValueEnum};
use ridega::config::ValidConfig;
use std::path::PathBuf;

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
        Ok(ValidConfig::load(&self.config, &self.set)?)
    }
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
