//! `ridega config`: what a configuration file can hold.

use anyhow::{Context, Result};
use clap::Subcommand;
use std::io::Write;

/// `ridega config ...`.
#[derive(Debug, Subcommand)]
pub enum ConfigCommand {
    /// Print the configuration reference as Markdown: every key with its TOML path, type,
    /// default, range or allowed values and meaning, generated from the schema's documentation
    /// (docs/config.md is this output).
    Reference,
}

/// Runs `ridega config ...`.
pub fn config(c: &ConfigCommand) -> Result<()> {
    match c {
        ConfigCommand::Reference => {
            let text = ridega::config::reference();
            let mut out = std::io::stdout().lock();
            out.write_all(text.as_bytes())
                .and_then(|()| out.flush())
                .context("cannot write the reference to standard output")
        }
    }
}
