//! A result folder made ready before any work, and undone if the work fails before its first
//! result.

use super::write_atomic;
use crate::error::bad;
use anyhow::Result;
use std::io::Write;
use std::path::Path;

/// A result folder made ready before any work: created (with any missing parents) and probed
/// for writing, so an unwritable location is bad input up front rather than a failure after the
/// work. Until [`OutDir::keep`] (the run's first checkpoint or its results), dropping it undoes
/// the start: a folder it created is removed with everything in it; in a folder that existed,
/// the entries that appeared are removed and a `config.toml` that was overwritten gets its old
/// bytes back (files overwritten deeper inside, e.g. under a pre-existing `profiles/`, are not
/// restored).
#[derive(Debug)]
pub struct OutDir {
    /// What to remove: the topmost folder created, when the folder did not exist.
    created: Option<std::path::PathBuf>,
    /// The folder, and the names it held before (when it existed).
    dir: std::path::PathBuf,
    before: Option<std::collections::BTreeSet<std::ffi::OsString>>,
    old_config: Option<Vec<u8>>,
    keep: bool,
}

impl OutDir {
    /// Creates `dir` and checks that a file can be written in it (a probe file, written and
    /// removed). `flag` names the option in messages (`--out`).
    pub fn prepare(flag: &str, dir: &Path) -> Result<OutDir> {
        let bad = |why: String| bad(format!("{flag} {}: {why}", dir.display()));
        // The topmost missing ancestor is what a failed start removes.
        let mut created = None;
        let mut p = Some(dir);
        while let Some(d) = p.filter(|d| !d.as_os_str().is_empty()) {
            if d.symlink_metadata().is_ok() {
                break;
            }
            created = Some(d.to_path_buf());
            p = d.parent();
        }
        let (before, old_config) = if created.is_none() {
            let names = std::fs::read_dir(dir)
                .map_err(|e| bad(format!("cannot read the folder: {e}")))?
                .filter_map(|e| e.ok().map(|e| e.file_name()))
                .collect();
            (
                Some(names),
                ridega::files::read_regular(
                    &dir.join("config.toml"),
                    ridega::files::MAX_CONFIG_BYTES,
                )
                .ok(),
            )
        } else {
            (None, None)
        };
        let out = OutDir {
            created,
            dir: dir.to_path_buf(),
            before,
            old_config,
            keep: false,
        };
        std::fs::create_dir_all(dir).map_err(|e| bad(format!("cannot create the folder: {e}")))?;
        let probe = dir.join(format!(".ridega-probe-{}", std::process::id()));
        let written = std::fs::File::create(&probe)
            .and_then(|mut f| f.write_all(b"probe").and_then(|()| f.sync_all()));
        let removed = std::fs::remove_file(&probe);
        written
            .and(removed)
            .map_err(|e| bad(format!("cannot write into the folder: {e}")))?;
        Ok(out)
    }

    /// The run has started (a checkpoint or its results are written): keep the folder.
    pub fn keep(&mut self) {
        self.keep = true;
    }
}

impl Drop for OutDir {
    fn drop(&mut self) {
        if self.keep {
            return;
        }
        if let Some(top) = &self.created {
            let _ = std::fs::remove_dir_all(top);
            return;
        }
        let Some(before) = &self.before else { return };
        if let Ok(entries) = std::fs::read_dir(&self.dir) {
            for e in entries.flatten() {
                if !before.contains(&e.file_name()) {
                    let p = e.path();
                    let _ = if p.is_dir() && !p.is_symlink() {
                        std::fs::remove_dir_all(&p)
                    } else {
                        std::fs::remove_file(&p)
                    };
                }
            }
        }
        if let Some(old) = &self.old_config {
            let _ = write_atomic(&self.dir.join("config.toml"), old);
        }
    }
}
