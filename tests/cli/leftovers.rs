//! Run ids and leftovers (issue 11, points 4 and 8), provoked for real: a second run with a
//! live run's `RIDEGA_RUN_ID` is refused and touches nothing of it; a whole process group
//! killed with SIGKILL leaves its shared memory behind, and the next run (or `ridega clean`)
//! removes it, never a live run's.

use crate::util::{ridega, stderr, stdout, temp_dir};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// An id unique to this test process and tag (the islands tests use 0x5eed...).
fn run_id(tag: u64) -> u64 {
    0x1ef7_0000_0000_0000 ^ (u64::from(std::process::id()) << 16) ^ tag
}

/// A run on 2 workers long enough to be caught alive (the paper-islands case, 300 generations:
/// several seconds here).
fn long_run(out: &Path, id: u64) -> Command {
    let mut c = ridega();
    c.args([
        "run",
        "--config",
        "configs/paper-islands.toml",
        "--quiet",
        "--force",
        "--out",
    ])
    .arg(out)
    .args(["--set", "ga.max_generations=300", "--set", "ga.window=0"])
    .env("RIDEGA_RUN_ID", format!("{id:016x}"));
    c
}

/// Files of a run id in /dev/shm and iceoryx2's folder.
fn leftovers(id: u64) -> Vec<std::path::PathBuf> {
    ridega::fabric::leftover_files(&ridega::fabric::run_prefix(id))
}

/// Waits until the run has files in /dev/shm (its fabric exists), at most 30 s.
fn wait_for_fabric(child: &mut Child, id: u64) {
    let t = Instant::now();
    while ridega::fabric::shm_files(&ridega::fabric::run_prefix(id)).is_empty() {
        assert!(
            child.try_wait().expect("wait").is_none(),
            "the run ended early"
        );
        assert!(
            t.elapsed() < Duration::from_secs(30),
            "the run's fabric never appeared"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn a_live_run_s_id_is_refused_and_its_files_are_left_alone() {
    let d = temp_dir("claim-live");
    let id = run_id(1);
    let mut a = long_run(&d.join("a"), id)
        .stderr(Stdio::piped())
        .spawn()
        .expect("run a starts");
    wait_for_fabric(&mut a, id);
    let before = ridega::fabric::shm_files(&ridega::fabric::run_prefix(id));
    let b = long_run(&d.join("b"), id).output().expect("run b runs");
    assert_eq!(b.status.code(), Some(2), "{}", stderr(&b));
    assert!(
        stderr(&b).contains(&format!("run id {id:016x} is in use by a live run")),
        "{}",
        stderr(&b)
    );
    // `ridega clean` leaves the live run alone too.
    let c = ridega()
        .args(["clean", "--format", "json"])
        .output()
        .expect("clean runs");
    assert!(c.status.success(), "{}", stderr(&c));
    let doc: serde_json::Value = serde_json::from_str(&stdout(&c)).expect("json");
    let ours = format!("{id:016x}");
    assert!(
        doc["runs"]
            .as_array()
            .expect("runs")
            .iter()
            .all(|r| r["run_id"] != ours.as_str()),
        "{doc}"
    );
    for f in &before {
        assert!(f.exists(), "{} of the live run was removed", f.display());
    }
    let out = a.wait_with_output().expect("run a ends");
    assert!(
        out.status.success(),
        "run a: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(d.join("a").join("result.json").is_file());
    assert!(leftovers(id).is_empty(), "{:?}", leftovers(id));
}

#[test]
fn a_killed_run_s_leftovers_are_removed_by_the_next_run_and_by_clean() {
    let d = temp_dir("claim-dead");
    for (k, by_clean) in [(2u64, false), (3, true)] {
        let id = run_id(k);
        // A process group of its own, killed whole with SIGKILL: coordinator and workers.
        let mut c = long_run(&d.join(format!("dead-{k}")), id);
        std::os::unix::process::CommandExt::process_group(&mut c, 0);
        let mut child = c.stderr(Stdio::null()).spawn().expect("run starts");
        wait_for_fabric(&mut child, id);
        std::thread::sleep(Duration::from_millis(300));
        let pgid = child.id() as i32;
        let killed = Command::new("kill")
            .args(["-9", "--", &format!("-{pgid}")])
            .status()
            .expect("kill runs");
        assert!(killed.success());
        let _ = child.wait();
        // Give the workers (same group) a moment to be gone.
        std::thread::sleep(Duration::from_millis(300));
        let left = leftovers(id);
        assert!(!left.is_empty(), "a SIGKILLed run leaves files behind");
        if by_clean {
            let o = ridega().args(["clean"]).output().expect("clean runs");
            assert!(o.status.success(), "{}", stderr(&o));
            assert!(
                stdout(&o).contains(&format!("run {id:016x}: {} files", left.len())),
                "{}",
                stdout(&o)
            );
        } else {
            // The next island run on workers (another id) cleans up first and says so.
            let next = run_id(10 + k);
            let o = ridega()
                .args([
                    "run",
                    "--config",
                    "configs/paper-islands.toml",
                    "--force",
                    "--out",
                ])
                .arg(d.join(format!("next-{k}")))
                .args(["--set", "ga.max_generations=10", "--set", "ga.window=0"])
                .env("RIDEGA_RUN_ID", format!("{next:016x}"))
                .output()
                .expect("next run");
            assert!(o.status.success(), "{}", stderr(&o));
            assert!(stderr(&o).contains("left by"), "{}", stderr(&o));
            assert!(leftovers(next).is_empty());
        }
        assert!(leftovers(id).is_empty(), "still there: {:?}", leftovers(id));
    }
}
