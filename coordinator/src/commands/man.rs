//! `ridega man`: the manual page (roff, clap_mangen) on standard output, or with `--out DIR`
//! one page per command and subcommand (`ridega.1`, `ridega-run.1`, `ridega-bench-eval.1`, ...).

use crate::error::bad;
use crate::output::{check_output_path, check_writable_dir, emit, write_output};
use anyhow::{Context, Result};
use clap::Args;
use clap_mangen::Man;
use std::path::PathBuf;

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

/// The page of `cmd` and of each of its subcommands, depth first: (file name, roff).
fn pages(cmd: clap::Command, out: &mut Vec<(String, Vec<u8>)>) -> Result<()> {
    for sub in cmd.get_subcommands().filter(|s| !s.is_hide_set()) {
        pages(sub.clone(), out)?;
    }
    let name = format!("{}.1", cmd.get_display_name().unwrap_or(cmd.get_name()));
    out.push((name, render(cmd)?));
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
            // Every page's place is checked before the first is written: a folder that takes
            // no file, or a page name held by a FIFO, a device or a link, writes nothing.
            check_writable_dir(dir).map_err(|e| bad(format!("--out {}: {e}", dir.display())))?;
            let mut all = Vec::new();
            pages(cmd, &mut all)?;
            for (name, _) in &all {
                check_output_path("--out", &dir.join(name))?;
            }
            let mut list = String::new();
            for (name, page) in &all {
                let path = dir.join(name);
                write_output("--out", &path, page)?;
                list.push_str(&format!("{}\n", path.display()));
            }
            emit(&list)
        }
    }
}
