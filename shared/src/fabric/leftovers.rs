//! What a run leaves behind: its files in `/dev/shm` and in iceoryx2's root folder (services,
//! nodes and events, every name starting with the run's prefix,
//! [`crate::fabric::iceoryx::run_prefix`]), found and removed. A run's own files are removed
//! once all its processes have exited ([`remove_shm_files`]); what a dead run left is removed
//! by whoever takes its claim next ([`crate::fabric::claim`]).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use tracing::{debug, info};

use crate::fabric::iceoryx::{iceoryx_root, remove_dead_nodes_of, run_id_of};

/// Where iceoryx2 keeps its shared memory on Linux.
const SHM_DIR: &str = "/dev/shm";

/// Files in `/dev/shm` whose name contains `prefix`.
pub fn shm_files(prefix: &str) -> Vec<PathBuf> {
    let mut out = Vec::new();
    if prefix.is_empty() {
        return out;
    }
    if let Ok(dir) = std::fs::read_dir(SHM_DIR) {
        for entry in dir.flatten() {
            if entry.file_name().to_string_lossy().contains(prefix) {
                out.push(entry.path());
            }
        }
    }
    out.sort();
    out
}

/// Removes the run's files from `/dev/shm` (call only when every process of the run has
/// exited); returns how many were removed.
pub fn remove_shm_files(prefix: &str) -> usize {
    shm_files(prefix)
        .into_iter()
        .filter(|p| std::fs::remove_file(p).is_ok())
        .inspect(|p| debug!(file = %p.display(), "removed a run's file"))
        .count()
}

/// Every file a run with this prefix left: in /dev/shm and in iceoryx2's root folder (its
/// top level, `services/`, `nodes/` and each node's folder).
pub fn leftover_files(prefix: &str) -> Vec<PathBuf> {
    let mut out = shm_files(prefix);
    if prefix.is_empty() {
        return out;
    }
    for d in iceoryx_dirs() {
        if let Ok(entries) = std::fs::read_dir(&d) {
            for e in entries.flatten() {
                if e.file_name().to_string_lossy().starts_with(prefix) && e.path().is_file() {
                    out.push(e.path());
                }
            }
        }
    }
    out.sort();
    out
}

/// Removes every file of a run that has no live process: first iceoryx2's own clean-up of its
/// dead nodes, then what is left ([`leftover_files`]), then node folders left empty. Returns
/// the files removed. Call only for a run known dead (a held [`crate::fabric::claim::RunClaim`], and no node alive).
pub(crate) fn remove_leftovers(prefix: &str) -> Vec<PathBuf> {
    remove_dead_nodes_of(prefix);
    let removed: Vec<PathBuf> = leftover_files(prefix)
        .into_iter()
        .filter(|p| std::fs::remove_file(p).is_ok())
        .inspect(|p| debug!(file = %p.display(), "removed a dead run's file"))
        .collect();
    if !removed.is_empty() {
        info!(
            prefix,
            files = removed.len(),
            "removed what a dead run left"
        );
    }
    // Only the node folders this run's files were in, and only when empty now (remove_dir
    // refuses the others): another run's node folder is empty for a moment while iceoryx2
    // creates that node, and removing it then fails the other run's start (seen with four runs
    // starting at once).
    let nodes = iceoryx_root().join("nodes");
    let mut folders: Vec<&Path> = removed
        .iter()
        .filter_map(|p| p.parent())
        .filter(|d| d.parent() == Some(nodes.as_path()))
        .collect();
    folders.sort();
    folders.dedup();
    for d in folders {
        let _ = std::fs::remove_dir(d);
    }
    removed
}

/// The folders of iceoryx2's root where runs leave files: its top level, `services/`, `nodes/`
/// and each node's folder.
fn iceoryx_dirs() -> Vec<PathBuf> {
    let root = iceoryx_root();
    let mut dirs = vec![root.clone(), root.join("services"), root.join("nodes")];
    if let Ok(nodes) = std::fs::read_dir(root.join("nodes")) {
        dirs.extend(nodes.flatten().map(|e| e.path()).filter(|p| p.is_dir()));
    }
    dirs
}

/// Every run id that left files in `/dev/shm` or iceoryx2's root folder, live or dead.
pub(crate) fn run_ids_with_files() -> BTreeSet<u64> {
    let mut ids = BTreeSet::new();
    let mut dirs = vec![PathBuf::from(SHM_DIR)];
    dirs.extend(iceoryx_dirs());
    for d in dirs {
        if let Ok(entries) = std::fs::read_dir(&d) {
            for e in entries.flatten() {
                if let Some(id) = run_id_of(&e.file_name().to_string_lossy()) {
                    ids.insert(id);
                }
            }
        }
    }
    ids
}
