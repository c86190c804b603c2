//! A result folder made ready before any work, held by this process while it works, and undone
//! if the work fails before its first result.
//!
//! Every command that writes a result folder (`run`, `run --resume`, `study`, its shards and
//! `--merge`) holds the folder's lock, an OS lock (`flock`) on [`LOCK`] inside it, for as long as
//! it works: the kernel drops the lock of a process that dies, so a killed holder's folder is
//! simply taken over. The lock is taken before anything else is written, and a command that
//! does not get it exits 2 and removes nothing, not even a folder it created itself (the holder
//! works in it).

use super::write_atomic;
use crate::error::bad;
use anyhow::Result;
use std::ffi::OsString;
use std::fs::{File, OpenOptions, TryLockError};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The lock file of a result folder. It exists while a command holds the folder (and after a
/// holder was killed, holding nothing); the last holder removes it.
pub const LOCK: &str = ".ridega.lock";

/// How a command holds a folder: alone, or beside others that hold it the same way (the shards
/// of one study).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Hold {
    /// No other holder.
    Exclusive,
    /// Other shared holders, no exclusive one.
    Shared,
}

/// An OS lock on a file (`flock`, exclusive or shared), held until dropped; the kernel drops it
/// when the process dies. Dropped, an exclusive holder removes the file; a shared one only when
/// no other process holds it. A lock taken on a file that the previous holder removed meanwhile
/// holds nothing, so [`FolderLock::try_file`] checks that the path still names the locked file,
/// and starts again if not.
#[derive(Debug)]
pub struct FolderLock {
    path: PathBuf,
    file: File,
    hold: Hold,
}

/// Whether `path` names the file `file` is open on.
fn names(path: &Path, file: &File) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (std::fs::metadata(path), file.metadata()) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

impl FolderLock {
    /// Takes the lock on `path` (creating the file, never truncating it): `None` when another
    /// process holds it in a conflicting way.
    pub fn try_file(path: &Path, hold: Hold) -> std::io::Result<Option<FolderLock>> {
        for _ in 0..1000 {
            let file = OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(path)?;
            let taken = match hold {
                Hold::Exclusive => file.try_lock(),
                Hold::Shared => file.try_lock_shared(),
            };
            match taken {
                Ok(()) if names(path, &file) => {
                    return Ok(Some(FolderLock {
                        path: path.to_path_buf(),
                        file,
                        hold,
                    }))
                }
                // The holder before removed the file after it was opened here: again.
                Ok(()) => continue,
                Err(TryLockError::WouldBlock) => return Ok(None),
                Err(TryLockError::Error(e)) => return Err(e),
            }
        }
        Err(std::io::Error::other(format!(
            "{}: the lock file keeps being replaced",
            path.display()
        )))
    }

    /// Whether a live process holds `path` exclusively (never creates the file).
    pub fn held(path: &Path) -> bool {
        File::open(path).is_ok_and(|f| matches!(f.try_lock_shared(), Err(TryLockError::WouldBlock)))
    }

    /// Takes the lock of the existing folder `dir` for a command that changes files in it
    /// (`--resume`, `--merge`): `Ok(None)` when `dir` is not a folder (the command says why),
    /// bad input naming `flag` when another process holds it.
    pub fn hold(flag: &str, dir: &Path) -> Result<Option<FolderLock>> {
        if !dir.is_dir() {
            return Ok(None);
        }
        match FolderLock::try_file(&dir.join(LOCK), Hold::Exclusive) {
            Ok(Some(l)) => Ok(Some(l)),
            Ok(None) => Err(bad(held_message(flag, dir))),
            Err(e) => Err(bad(format!(
                "{flag} {}: cannot write into the folder: {e}",
                dir.display()
            ))),
        }
    }

    /// Whether this process holds the lock alone. A shared holder tries to take it exclusively
    /// (and holds it so from then on, or, when others hold it, no longer at all: it only asks
    /// on its way out).
    fn alone(&mut self) -> bool {
        if self.hold == Hold::Exclusive {
            return true;
        }
        let alone = self.file.try_lock().is_ok();
        if alone {
            self.hold = Hold::Exclusive;
        }
        alone
    }
}

impl FolderLock {
    /// Removes the lock file while the lock is held, if the path still names it; a process that
    /// opened it meanwhile finds it gone once it has the lock, and starts again.
    fn remove(&mut self) {
        if names(&self.path, &self.file) {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        if self.alone() {
            self.remove();
        }
    }
}

/// The message of a command that finds its folder held by another process.
pub fn held_message(flag: &str, dir: &Path) -> String {
    format!(
        "{flag} {}: another live study or run holds this folder ({LOCK}); wait for it to end or use another folder",
        dir.display()
    )
}

/// A result folder made ready before any work: created (with any missing parents), locked
/// ([`FolderLock`] on [`LOCK`]) and probed for writing, so a folder another process holds or an
/// unwritable location is bad input up front rather than a failure after the work. Until
/// [`OutDir::keep`] (the run's first checkpoint or its results), dropping it undoes the start:
/// the folders it created are removed (an exclusive holder removes its own folder with
/// everything in it; a shared holder removes only empty folders, and only when no other holds
/// the folder); in a folder that existed, an exclusive holder removes the entries that appeared
/// and gives a `config.toml` that was overwritten its old bytes back (files overwritten deeper
/// inside, e.g. under a pre-existing `profiles/`, are not restored).
#[derive(Debug)]
pub struct OutDir {
    /// The folder, and the folders this process created for it, outermost first (the folder
    /// itself last, when it is one of them).
    dir: PathBuf,
    made: Vec<PathBuf>,
    /// The names the folder held before (when it existed), and its old config.toml.
    before: Option<std::collections::BTreeSet<OsString>>,
    old_config: Option<Vec<u8>>,
    keep: bool,
    /// Whether the folder is held shared (a shard).
    shared: bool,
    /// Dropped after the undoing below.
    lock: FolderLock,
}

/// Creates the missing folders of `dir` one by one; returns those this process created,
/// outermost first (one another process created meanwhile is not among them).
fn create_missing(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut missing = Vec::new();
    let mut p = Some(dir);
    while let Some(d) = p.filter(|d| !d.as_os_str().is_empty()) {
        if d.symlink_metadata().is_ok() {
            break;
        }
        missing.push(d.to_path_buf());
        p = d.parent();
    }
    let mut made = Vec::new();
    for d in missing.into_iter().rev() {
        match std::fs::create_dir(&d) {
            Ok(()) => made.push(d),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && d.is_dir() => {}
            Err(e) => {
                remove_empty(&made);
                return Err(e);
            }
        }
    }
    Ok(made)
}

/// Removes the folders of `made` that are empty, innermost first.
fn remove_empty(made: &[PathBuf]) {
    for d in made.iter().rev() {
        let _ = std::fs::remove_dir(d);
    }
}

impl OutDir {
    /// Creates `dir`, takes its lock exclusively and checks that a file can be written in it (a
    /// probe file, written and removed). `flag` names the option in messages (`--out`).
    pub fn prepare(flag: &str, dir: &Path) -> Result<OutDir> {
        OutDir::prepare_as(flag, dir, Hold::Exclusive, &|| held_message(flag, dir))
    }

    /// [`OutDir::prepare`] with the lock taken as `hold`; `busy` is the message when another
    /// process holds the folder.
    pub fn prepare_as(
        flag: &str,
        dir: &Path,
        hold: Hold,
        busy: &dyn Fn() -> String,
    ) -> Result<OutDir> {
        let bad = |why: String| bad(format!("{flag} {}: {why}", dir.display()));
        if dir.symlink_metadata().is_ok() && !dir.is_dir() {
            return Err(bad("is a file, not a folder".into()));
        }
        let mut made = Vec::new();
        let mut lock = None;
        let mut waits = 20;
        // A folder can vanish between its creation and its lock (removed by a failed start that
        // held it): created again, a few times.
        for _ in 0..100 {
            made.extend(
                create_missing(dir).map_err(|e| bad(format!("cannot create the folder: {e}")))?,
            );
            match FolderLock::try_file(&dir.join(LOCK), hold) {
                Ok(Some(l)) => {
                    lock = Some(l);
                    break;
                }
                // A shared holder on its way out takes the lock alone for a moment, to remove
                // the lock file if it is the last: a shared start waits that moment out.
                Ok(None) if hold == Hold::Shared && waits > 0 => {
                    waits -= 1;
                    std::thread::sleep(std::time::Duration::from_millis(10));
                }
                // Another process holds the folder: nothing here is this process's to remove.
                Ok(None) => return Err(crate::error::bad(busy())),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                    made.retain(|d| d.is_dir());
                }
                Err(e) => {
                    remove_empty(&made);
                    return Err(bad(format!("cannot write into the folder: {e}")));
                }
            }
        }
        let lock = lock.ok_or_else(|| bad("the folder keeps being removed".into()))?;
        let (before, old_config) = if made.last().map(PathBuf::as_path) == Some(dir) {
            (None, None)
        } else {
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
        };
        let out = OutDir {
            dir: dir.to_path_buf(),
            made,
            before,
            old_config,
            keep: false,
            shared: hold == Hold::Shared,
            lock,
        };
        let probe = dir.join(format!(".ridega-probe-{}", std::process::id()));
        let written = File::create(&probe)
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
        if self.shared {
            // A shard keeps its folder before it writes anything: what the folder holds now
            // is other shards'. Only its lock file and the empty folders it created go, and only
            // when no other process holds the folder.
            if self.lock.alone() {
                self.lock.remove();
                remove_empty(&self.made);
            }
            return;
        }
        if self.made.last() == Some(&self.dir) {
            let _ = std::fs::remove_dir_all(&self.dir);
            remove_empty(&self.made);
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
        remove_empty(&self.made);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_exclusive_lock_excludes_every_other_and_its_file_goes_with_it() {
        let d = tempfile::tempdir().expect("temp dir");
        let p = d.path().join(LOCK);
        let a = FolderLock::try_file(&p, Hold::Exclusive).expect("lock");
        assert!(a.is_some());
        assert!(FolderLock::held(&p));
        for hold in [Hold::Exclusive, Hold::Shared] {
            assert!(FolderLock::try_file(&p, hold).expect("try").is_none());
        }
        drop(a);
        assert!(!p.exists() && !FolderLock::held(&p));
    }

    #[test]
    fn shared_locks_coexist_and_the_last_one_removes_the_file() {
        let d = tempfile::tempdir().expect("temp dir");
        let p = d.path().join(LOCK);
        let a = FolderLock::try_file(&p, Hold::Shared).expect("lock");
        let b = FolderLock::try_file(&p, Hold::Shared).expect("lock");
        assert!(a.is_some() && b.is_some());
        assert!(FolderLock::try_file(&p, Hold::Exclusive)
            .expect("try")
            .is_none());
        drop(a);
        assert!(p.exists(), "removed under another holder");
        drop(b);
        assert!(!p.exists());
    }

    #[test]
    fn a_start_that_fails_removes_only_what_it_created() {
        let d = tempfile::tempdir().expect("temp dir");
        let top = d.path().join("a");
        let dir = top.join("b");
        let out = OutDir::prepare("--out", &dir).expect("prepare");
        assert!(dir.join(LOCK).is_file());
        // A second start finds the folder held: refused, and removes nothing.
        assert!(OutDir::prepare("--out", &dir).is_err());
        assert!(dir.join(LOCK).is_file());
        drop(out);
        assert!(!top.exists());
        // In a folder that existed, only what appeared goes.
        std::fs::create_dir(&top).expect("mkdir");
        std::fs::write(top.join("mine"), "x").expect("write");
        let out = OutDir::prepare("--out", &top).expect("prepare");
        std::fs::write(top.join("new"), "y").expect("write");
        drop(out);
        let names: Vec<_> = std::fs::read_dir(&top)
            .expect("list")
            .map(|e| e.expect("entry").file_name())
            .collect();
        assert_eq!(names, ["mine"]);
    }
}
