//! `ridega completions SHELL`: the shell completion script (clap_complete) on standard output.

use crate::output::emit;
use anyhow::{Context, Result};
use clap::Args;
use clap_complete::Shell;

/// `ridega completions`.
#[derive(Debug, Args)]
#[command(
    after_help = "Install, e.g.: ridega completions bash > ~/.local/share/bash-completion/completions/ridega"
)]
pub struct CompletionsArgs {
    /// The shell to complete in.
    #[arg(value_enum)]
    pub shell: Shell,
}

/// Writes the completion script of `cmd` (the whole command line) for the chosen shell.
pub fn completions(a: &CompletionsArgs, mut cmd: clap::Command) -> Result<()> {
    let mut script = Vec::new();
    clap_complete::generate(a.shell, &mut cmd, "ridega", &mut script);
    emit(&String::from_utf8(script).context("the completion script is not UTF-8")?)
}
