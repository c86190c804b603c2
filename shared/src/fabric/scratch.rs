//! A worker's scratch folder: where a worker that joined over the network unpacks the config
//! and profile files its coordinator sent, for as long as loading them takes. The worker then
//! holds all it needs in memory (the validated config, the objective with its roads sampled)
//! and the folder is gone, so a worker killed while it serves leaves nothing behind.
//!
//! The folder is `<tmp>/ridega-worker-XXXXXX` (mode 0700). While it exists its worker holds an
//! exclusive lock (`flock`) on it, and the kernel drops the lock when the process dies, SIGKILL
//! included: a folder whose lock can be taken has no live owner, with no pid file to go stale
//! and no pid reuse to fool the test (as the run claims of [`crate::fabric::claim`]). A worker killed while
//! it was loading leaves its folder; the next worker on the host and `ridega clean` remove it
//! ([`clean_dead`]). A folder of an earlier ridega (which locked none) counts as dead too: its
//! worker needed it only while loading.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::time::Duration;
use tracing::{debug, info};

/// The name every scratch folder starts with, in the temporary folder.
pub const PREFIX: &str = "ridega-worker-";

/// How old an empty, unlocked scratch folder must be to count as dead: a worker locks its
/// folder right after making it and writes into it only then, so a young empty one may be a
/// live worker's between the two.
const EMPTY_GRACE: Duration = Duration::from_secs(60);

/// A locked scratch folder; dropping it removes the folder (still locked), then unlocks.
#[derive(Debug)]
pub struct Scratch {
    // Fields drop in this order: the folder goes while the lock is held.
    dir: tempfile::TempDir,
    _lock: File,
}

impl Scratch {
    /// Removes the folders of dead workers ([`clean_dead`]), then makes and locks a new one.
    pub fn new() -> std::io::Result<Scratch> {
        clean_dead();
        let dir = tempfile::Builder::new().prefix(PREFIX).tempdir()?;
        let lock = File::open(dir.path())?;
        // Blocks only while a `clean_dead` looks at the new, empty folder (and leaves it).
        lock.lock()?;
        debug!(folder = %dir.path().display(), "scratch folder made");
        Ok(Scratch { dir, _lock: lock })
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        self.dir.path()
    }
}

/// This process's user id (the owner of `/proc/self`).
fn uid() -> Option<u32> {
    use std::os::unix::fs::MetadataExt;
    std::fs::metadata("/proc/self").map(|m| m.uid()).ok()
}

/// Removes the scratch folders of this user's dead workers in the temporary folder (their
/// lock can be taken; an empty one only when older than a minute) and returns them. A live
/// worker's folder is never touched; neither is anything that is not a folder of this user
/// (a symbolic link named like one included).
pub fn clean_dead() -> Vec<PathBuf> {
    use std::os::unix::fs::MetadataExt;
    let Some(me) = uid() else {
        return Vec::new();
    };
    let Ok(entries) = std::fs::read_dir(std::env::temp_dir()) else {
        return Vec::new();
    };
    let mut removed = Vec::new();
    for e in entries.flatten() {
        if !e.file_name().to_string_lossy().starts_with(PREFIX) {
            continue;
        }
        let path = e.path();
        let Ok(meta) = std::fs::symlink_metadata(&path) else {
            continue;
        };
        if !meta.is_dir() || meta.uid() != me {
            continue;
        }
        let Ok(lock) = File::open(&path) else {
            continue;
        };
        if lock.try_lock().is_err() {
            continue; // a live worker's
        }
        let empty = std::fs::read_dir(&path).is_ok_and(|mut d| d.next().is_none());
        let young = meta
            .modified()
            .ok()
            .and_then(|t| t.elapsed().ok())
            .is_none_or(|age| age < EMPTY_GRACE);
        if empty && young {
            continue;
        }
        if std::fs::remove_dir_all(&path).is_ok() {
            info!(folder = %path.display(), "removed a dead worker's scratch folder");
            removed.push(path);
        }
        drop(lock);
    }
    removed.sort();
    removed
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may panic
mod tests {
    use super::*;

    #[test]
    fn a_live_scratch_folder_is_kept_and_goes_when_dropped() {
        let s = Scratch::new().unwrap();
        std::fs::write(s.path().join("config.toml"), "x").unwrap();
        let path = s.path().to_path_buf();
        assert!(!clean_dead().contains(&path), "a live folder was removed");
        assert!(path.join("config.toml").is_file());
        drop(s);
        assert!(!path.exists(), "the folder outlived its Scratch");
    }
}
