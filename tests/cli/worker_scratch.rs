//! The scratch folders (`<tmp>/ridega-worker-*`) of workers that were
//! killed. A worker that joins over Zenoh unpacks the config its coordinator sent into such a
//! folder, holds an exclusive lock (flock) on it while it exists, and removes it as soon as it
//! has loaded (`ridega::fabric::scratch`); one killed meanwhile leaves it, and so did every
//! worker before this fix, for as long as it ran. `ridega clean` and the next island run remove
//! those whose lock can be taken, never a live worker's.
//!
//! The worker that makes such folders is the Zenoh one (`tests/cli/zenoh.rs` SIGKILLs one mid
//! run and finds no folder left). Here the holders are `flock DIR sleep` process groups, which
//! take the very lock a worker takes (flock(2) on the folder), killed with a real SIGKILL. The
//! folders are in a temporary folder of the test's own (`<test folder>/tmp`, the `TMPDIR` of the
//! commands it runs), so that no other test's island run or `ridega clean` removes them first,
//! and removed by a guard when the test ends.

use crate::harness::{hermetic, ridega, stderr, stdout, temp_dir, Proc, PAPER_ISLANDS, SMALL};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The test's folders named as scratch folders in the test's temporary folder, removed when
/// dropped.
struct Names {
    unique: String,
    /// The temporary folder of the commands the test runs (their `TMPDIR`).
    tmp: PathBuf,
    made: Vec<PathBuf>,
}

impl Names {
    /// Names unique to the test folder `d`.
    fn new(d: &Path) -> Names {
        let unique = d
            .file_name()
            .expect("a name")
            .to_string_lossy()
            .into_owned();
        let tmp = d.join("tmp");
        std::fs::create_dir_all(&tmp).expect("the test's temporary folder");
        Names {
            unique,
            tmp,
            made: Vec::new(),
        }
    }

    /// `ridega` with the test's temporary folder as its `TMPDIR`.
    fn ridega(&self) -> Command {
        let mut c = ridega();
        c.env("TMPDIR", &self.tmp);
        c
    }

    /// `<tmp>/ridega-worker-<unique>-<tag>`.
    fn path(&mut self, tag: &str) -> PathBuf {
        let p = self
            .tmp
            .join(format!("ridega-worker-{}-{tag}", self.unique));
        self.made.push(p.clone());
        p
    }

    /// A folder named as a worker's scratch folder, holding a config as a worker's does.
    fn scratch(&mut self, tag: &str) -> PathBuf {
        let d = self.path(tag);
        std::fs::create_dir(&d).expect("scratch folder");
        std::fs::write(d.join("config.toml"), "seed = 1\n").expect("config");
        d
    }
}

impl Drop for Names {
    fn drop(&mut self) {
        for p in &self.made {
            if p.symlink_metadata().is_ok_and(|m| m.is_symlink()) {
                let _ = std::fs::remove_file(p);
            } else {
                let _ = std::fs::remove_dir_all(p);
            }
        }
    }
}

/// Whether some process holds the lock on `dir`.
fn locked(dir: &Path) -> bool {
    let f = std::fs::File::open(dir).expect("open the folder");
    matches!(f.try_lock(), Err(std::fs::TryLockError::WouldBlock))
}

/// A process group (`flock DIR sleep 600`) that holds the lock on `dir` as its worker would;
/// returns once the lock is held.
fn hold(dir: &Path) -> Proc {
    let mut c = hermetic("flock");
    c.arg(dir).args(["sleep", "600"]).process_group(0);
    let mut child = Proc::spawn(c);
    child.wait_until_within("flock took the lock", Duration::from_secs(20), || {
        locked(dir)
    });
    child
}

/// SIGKILLs the holder's whole process group and reaps it.
fn kill(holder: Proc) {
    let group = format!("-{}", holder.pid());
    let killed = Command::new("kill")
        .args(["-9", "--", &group])
        .status()
        .expect("kill runs");
    assert!(killed.success());
    drop(holder);
    let t0 = Instant::now();
    // The group's last member gone, the kernel drops the lock.
    while Command::new("pgrep")
        .args(["-g", &group[1..]])
        .stdout(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
    {
        assert!(t0.elapsed() < Duration::from_secs(20), "the group lives on");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn ridega_clean_removes_dead_workers_folders_and_never_a_live_ones() {
    let d = temp_dir("scratch-clean");
    let mut names = Names::new(&d);
    // Killed while it held its folder (a worker SIGKILLed while loading).
    let dead = names.scratch("dead");
    kill(hold(&dead));
    // What a worker before this fix left after any SIGKILL: a folder it never locked.
    let old = names.scratch("old");
    // A live worker's, and one that a worker has just made and not yet locked (empty, young).
    let live = names.scratch("live");
    let holder = hold(&live);
    let fresh = names.path("new");
    std::fs::create_dir(&fresh).expect("fresh");
    // Not a folder of a worker: a symbolic link named like one, to a folder elsewhere.
    let elsewhere = d.join("elsewhere");
    std::fs::create_dir(&elsewhere).expect("elsewhere");
    std::fs::write(elsewhere.join("keep"), "x").expect("keep");
    let link = names.path("link");
    std::os::unix::fs::symlink(&elsewhere, &link).expect("symlink");

    let o = names
        .ridega()
        .args(["clean", "--format", "json"])
        .output()
        .expect("clean runs");
    assert!(o.status.success(), "{}", stderr(&o));
    let doc: serde_json::Value = serde_json::from_str(&stdout(&o)).expect("json");
    let removed: Vec<&str> = doc["worker_folders"]
        .as_array()
        .unwrap_or_else(|| panic!("no worker_folders: {doc}"))
        .iter()
        .map(|v| v.as_str().expect("a path"))
        .collect();
    let named = |p: &Path| removed.contains(&p.to_str().expect("utf-8"));
    assert!(named(&dead) && named(&old), "{doc}");
    assert!(!named(&live) && !named(&fresh) && !named(&link), "{doc}");
    assert!(!dead.exists() && !old.exists());
    assert!(
        live.join("config.toml").is_file(),
        "a live worker's folder was removed"
    );
    assert!(fresh.is_dir(), "a folder being made was removed");
    assert!(link.symlink_metadata().is_ok() && elsewhere.join("keep").is_file());

    // Its worker gone, the live one's goes too (the table names it).
    kill(holder);
    let o = names.ridega().arg("clean").output().expect("clean runs");
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains(&format!(
            "removed {}: a dead worker's folder",
            live.display()
        )),
        "{}",
        stdout(&o)
    );
    assert!(!live.exists());
    assert!(fresh.is_dir() && link.symlink_metadata().is_ok());
}

#[test]
fn the_next_island_run_removes_a_dead_workers_folder_and_keeps_a_live_ones() {
    let d = temp_dir("scratch-run");
    let mut names = Names::new(&d);
    let dead = names.scratch("dead");
    kill(hold(&dead));
    let live = names.scratch("live");
    let holder = hold(&live);
    let o = names
        .ridega()
        .args(["run", "--config", PAPER_ISLANDS, "--quiet"])
        .arg("--out")
        .arg(d.join("r"))
        .args(SMALL)
        .args(["--set", "islands.workers=1"])
        .output()
        .expect("ridega runs");
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!dead.exists(), "the dead worker's folder is still there");
    assert!(
        live.join("config.toml").is_file(),
        "a live worker's folder was removed"
    );
    kill(holder);
}
