//! `ridega man`: the manual page (roff, clap_mangen) on standard output, or with `--out DIR`
//! one page per command and subcommand (`ridega.1`, `ridega-run.1`, `ridega-bench-eval.1`, ...).

use crate::error::bad;
use crate::output::{emit, write_atomic};
use anyhow::{Context, Result};
use clap::Args;
use clap_mangen::Man;
use std::path::{Path, PathBuf};

/// `ridega man`.
#[derive(Debug, Args)]
pub struct ManArgs {
    /// Write one page per command and subcommand into this folder (it must exist) instead of
    /// the top-level page to standard output.
    #[arg(short = 'o', long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

fn render(cmd: clap::Command) -> Result<Vec<u8>> {
    let mut page = Vec::new();
    Man::new(cmd)
        .render(&mut page)
        .context("cannot render the manual page")?;
    Ok(page)
}

/// Writes the page of `cmd` and of each of its subcommands, depth first; returns the files.
fn write_pages(cmd: clap::Command, dir: &Path, files: &mut Vec<PathBuf>) -> Result<()> {
    for sub in cmd.get_subcommands().filter(|s| !s.is_hide_set()) {
        write_pages(sub.clone(), dir, files)?;
    }
    let name = format!("{}.1", cmd.get_display_name().unwrap_or(cmd.get_name()));
    let path = dir.join(name);
    write_atomic(&path, &render(cmd)?)?;
    files.push(path);
    Ok(())
}

/// Writes the manual page of `cmd` (the whole command line).
pub fn man(a: &ManArgs, cmd: clap::Command) -> Result<()> {
    let mut cmd = cmd.disable_help_subcommand(true);
    // Names the subcommands' pages (`ridega-road-generate`).
    cmd.build();
    match &a.out {
        None => emit(&String::from_utf8(render(cmd)?).context("the page is not UTF-8")?),
        Some(dir) => {
            if !dir.is_dir() {
                return Err(bad(format!(
                    "--out {}: not an existing folder",
                    dir.display()
                )));
            }
            let mut files = Vec::new();
            write_pages(cmd, dir, &mut files)?;
            let list: Vec<String> = files.iter().map(|f| format!("{}\n", f.display())).collect();
            emit(&list.concat())
        }
    }
}
