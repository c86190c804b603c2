//! Run claims: a live run's exclusive hold on its run id, so that two runs never share an id
//! (and its iceoryx2 services), and so that the leftovers of a dead run are removed by the
//! next run that takes its id, or by `ridega clean` ([`clean_dead_runs`]).

use std::path::PathBuf;
use tracing::debug;

use crate::fabric::iceoryx::{nodes_maybe_alive, run_prefix};
use crate::fabric::leftovers::{leftover_files, remove_leftovers, run_ids_with_files};

/// Folder of this user's run claims ([`RunClaim`]): `<tmp>/ridega-runs-<uid>`, one per user, so
/// that a folder made by one user never keeps another from claiming (the uid is the owner of
/// `/proc/self`, this process's).
fn claim_dir() -> PathBuf {
    use std::os::unix::fs::MetadataExt;
    let uid = std::fs::metadata("/proc/self")
        .map(|m| m.uid())
        .unwrap_or(0);
    std::env::temp_dir().join(format!("ridega-runs-{uid}"))
}

/// Why a run id cannot be claimed.
#[derive(Debug, thiserror::Error)]
pub enum ClaimError {
    /// Another live process holds the id (its claim, or a live iceoryx2 node of its prefix).
    #[error("run id {0:016x} is in use by a live run")]
    InUse(u64),
    /// The claim file could not be made.
    #[error("cannot claim run id {id:016x} ({path})")]
    Io {
        /// The run id.
        id: u64,
        /// The claim file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
}

impl crate::error::BadInput for ClaimError {
    /// An id in use is the user's to change (`RIDEGA_RUN_ID`); a claim file that cannot be
    /// made is a failure.
    fn is_bad_input(&self) -> bool {
        matches!(self, ClaimError::InUse(_))
    }
}

/// A live run's claim on its id: an exclusive lock (`flock`) on
/// `<tmp>/ridega-runs-<uid>/<prefix>lock`,
/// held by the coordinator for its whole life. The kernel drops the lock when the process dies,
/// SIGKILL included, so "the claim can be taken" means "no live coordinator has this id", with
/// no pid files to go stale and no pid reuse to fool it. A run of an earlier ridega (no claim)
/// is protected by the second test: an id whose iceoryx2 nodes are alive is in use too.
/// Taking the claim of a dead run removes what that run left behind. Dropping the claim removes
/// the file while still holding the lock.
#[derive(Debug)]
pub struct RunClaim {
    id: u64,
    path: PathBuf,
    file: std::fs::File,
}

impl RunClaim {
    /// Claims `id` for this process, or says it is in use; on success the leftovers of a dead
    /// run with the same id are gone.
    pub fn acquire(id: u64) -> Result<RunClaim, ClaimError> {
        use std::os::unix::fs::MetadataExt;
        let dir = claim_dir();
        let path = dir.join(format!("{}lock", run_prefix(id)));
        let io = |source| ClaimError::Io {
            id,
            path: path.display().to_string(),
            source,
        };
        std::fs::create_dir_all(&dir).map_err(io)?;
        loop {
            let file = std::fs::OpenOptions::new()
                .create(true)
                .truncate(false)
                .write(true)
                .open(&path)
                .map_err(io)?;
            match file.try_lock() {
                Ok(()) => {}
                Err(std::fs::TryLockError::WouldBlock) => {
                    debug!(claim = %path.display(), "run id claimed by a live run");
                    return Err(ClaimError::InUse(id));
                }
                Err(std::fs::TryLockError::Error(e)) => return Err(io(e)),
            }
            // The file may have been removed (by its previous owner's drop) between our open
            // and our lock: then the lock is on an unlinked file and another process could
            // claim a new one. Keep the lock only if the path still names our file.
            let ours = file.metadata().map_err(io)?;
            match std::fs::metadata(&path) {
                Ok(m) if m.dev() == ours.dev() && m.ino() == ours.ino() => {}
                _ => continue,
            }
            let claim = RunClaim { id, path, file };
            let prefix = run_prefix(id);
            if nodes_maybe_alive(&prefix) {
                debug!(prefix, "run id has live iceoryx2 nodes");
                return Err(ClaimError::InUse(id));
            }
            remove_leftovers(&prefix);
            debug!(claim = %claim.path.display(), "run id claimed");
            return Ok(claim);
        }
    }

    /// The claimed id.
    pub fn id(&self) -> u64 {
        self.id
    }
}

impl Drop for RunClaim {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
        let _ = self.file.unlock();
    }
}

/// What [`clean_dead_runs`] removed for one dead run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Cleaned {
    /// The run id.
    pub id: u64,
    /// The files removed.
    pub files: Vec<PathBuf>,
}

/// Finds every run id that left files in /dev/shm or iceoryx2's root folder and removes the
/// files of those with no live process (the claim can be taken and no node is alive). A live
/// run's files are never touched.
pub fn clean_dead_runs() -> Vec<Cleaned> {
    let ids = run_ids_with_files();
    let mut out = Vec::new();
    for id in ids {
        let prefix = run_prefix(id);
        // Taking the claim removes the leftovers; count them first.
        let before = leftover_files(&prefix);
        if let Ok(claim) = RunClaim::acquire(id) {
            let files = before.into_iter().filter(|p| !p.exists()).collect();
            drop(claim);
            out.push(Cleaned { id, files });
        }
    }
    out
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may panic
mod tests {
    use super::*;

    /// A claim is exclusive while held and free again once dropped; a held claim is what
    /// [`clean_dead_runs`] respects.
    #[test]
    fn a_run_claim_is_exclusive_while_held() {
        let id = 0x1ef7_c1a1_0000_0000 ^ u64::from(std::process::id());
        let claim = RunClaim::acquire(id).unwrap();
        assert_eq!(claim.id(), id);
        assert!(matches!(RunClaim::acquire(id), Err(ClaimError::InUse(i)) if i == id));
        assert!(clean_dead_runs().iter().all(|c| c.id != id));
        drop(claim);
        drop(RunClaim::acquire(id).unwrap());
    }
}
