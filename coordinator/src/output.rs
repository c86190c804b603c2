//! Writing results: atomically (temp file in the same folder, then rename), so a reader never
//! sees a half-written file and a failed run leaves nothing behind.

use anyhow::{Context, Result};
use std::io::Write;
use std::path::Path;

/// Writes `bytes` to `path` via a temporary sibling and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .with_context(|| format!("{} is not a file path", path.display()))?;
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| -> Result<()> {
        let mut f = std::fs::File::create(&tmp)
            .with_context(|| format!("cannot create {}", tmp.display()))?;
        f.write_all(bytes)
            .with_context(|| format!("cannot write {}", tmp.display()))?;
        f.sync_all()
            .with_context(|| format!("cannot sync {}", tmp.display()))?;
        std::fs::rename(&tmp, path)
            .with_context(|| format!("cannot rename into {}", path.display()))?;
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Writes a folder's `config.toml` so that it repeats the run from any working directory and
/// after the folder is moved: each profile file a scenario reads is copied into the folder
/// (`profiles/<scenario index>/<file name>`) and `config.toml` names the copy by a path relative
/// to the folder. The copies are written before `config.toml` (a copy onto itself, as on
/// `--resume`, rewrites the same bytes); the folder's config has the same hash as `cfg`.
pub fn write_config(dir: &Path, cfg: &ridega::config::ValidConfig) -> Result<()> {
    let (folder_cfg, copies) = cfg.for_folder();
    for (from, rel) in &copies {
        let bytes =
            std::fs::read(from).with_context(|| format!("cannot read {}", from.display()))?;
        let to = dir.join(rel);
        if let Some(parent) = to.parent() {
            std::fs::create_dir_all(parent)
                .with_context(|| format!("cannot create {}", parent.display()))?;
        }
        write_atomic(&to, &bytes)?;
    }
    write_atomic(&dir.join("config.toml"), folder_cfg.to_toml()?.as_bytes())
}

/// A number for a table: 6 significant digits, "inf" for infinity.
pub fn num(v: f64) -> String {
    if v.is_infinite() {
        "inf".to_string()
    } else if v == 0.0 || (1e-3..1e6).contains(&v.abs()) {
        let digits = if v == 0.0 {
            0
        } else {
            (5 - v.abs().log10().floor() as i32).max(0) as usize
        };
        format!("{v:.digits$}")
    } else {
        format!("{v:.5e}")
    }
}

/// Writes text to standard output. A closed pipe (`ridega ... | head`) is not an error: the
/// reader has what it wanted, so the rest is dropped quietly.
pub fn emit(text: &str) -> Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(e).context("cannot write to standard output")
        }
        _ => Ok(()),
    }
}

/// Checks, before any work is done, that an output file can be created where the user asked:
/// its folder exists and the path is not a folder. Bad input (exit 2) otherwise.
pub fn check_output_path(flag: &str, path: &Path) -> Result<()> {
    let bad = |why: String| {
        anyhow::Error::new(crate::cmd::BadInput(format!(
            "{flag} {}: {why}",
            path.display()
        )))
    };
    if path.is_dir() {
        return Err(bad("is a directory".to_string()));
    }
    if path.file_name().is_none() {
        return Err(bad("is not a file path".to_string()));
    }
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() && !d.is_dir() => {
            Err(bad(format!("folder {} does not exist", d.display())))
        }
        _ => Ok(()),
    }
}

/// A 30-character progress bar for `done` of `total`.
pub fn bar(done: usize, total: usize) -> String {
    let w = (done * 30 / total.max(1)).min(30);
    format!("[{}{}]", "#".repeat(w), " ".repeat(30 - w))
}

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
        let bad = |why: String| {
            anyhow::Error::new(crate::cmd::BadInput(format!(
                "{flag} {}: {why}",
                dir.display()
            )))
        };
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
            (Some(names), std::fs::read(dir.join("config.toml")).ok())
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
