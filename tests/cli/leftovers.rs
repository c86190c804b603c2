//! Run ids, leftovers and orphans, provoked for real: a second
//! run with a live run's `RIDEGA_RUN_ID` is refused and touches nothing of it; a whole process
//! group killed with SIGKILL leaves its shared memory behind, and the next run (or `ridega
//! clean`) removes it, never a live run's; workers adopted by a subreaper when their
//! coordinator is SIGKILLed die within 2 s.

use crate::harness::{
    assert_success, hermetic, island_cmd, ridega, run_id, stderr, stdout, temp_dir, Proc, RunId,
    PAPER_ISLANDS,
};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

/// A run on 2 workers long enough to be caught alive (the paper-islands case, 300 generations:
/// several seconds here).
fn long_run(out: &Path, id: RunId) -> Command {
    let mut c = island_cmd(
        out,
        &["--set", "ga.max_generations=300", "--set", "ga.window=0"],
    );
    c.arg("--force");
    id.set(&mut c);
    c
}

/// Waits until the run has files in /dev/shm (its fabric exists), at most 30 s.
fn wait_for_fabric(child: &mut Proc, id: RunId) {
    child.wait_until_within("the run's fabric appeared", Duration::from_secs(30), || {
        !id.shm_files().is_empty()
    });
}

#[test]
fn slow_a_live_run_s_id_is_refused_and_its_files_are_left_alone() {
    let d = temp_dir("claim-live");
    let id = run_id();
    let mut a = Proc::spawn(long_run(&d.join("a"), id));
    wait_for_fabric(&mut a, id);
    let before = id.shm_files();
    let b = long_run(&d.join("b"), id).output().expect("run b runs");
    assert_eq!(b.status.code(), Some(2), "{}", stderr(&b));
    assert!(
        stderr(&b).contains(&format!("run id {id} is in use by a live run")),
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
    let ours = id.to_string();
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
    assert_success(&a.output("run a"), "run a");
    assert!(d.join("a").join("result.json").is_file());
    assert!(id.leftovers().is_empty(), "{:?}", id.leftovers());
}

#[test]
fn a_killed_run_s_leftovers_are_removed_by_the_next_run_and_by_clean() {
    let d = temp_dir("claim-dead");
    for (k, by_clean) in [(2u64, false), (3, true)] {
        let id = run_id();
        // A process group of its own, killed whole with SIGKILL: coordinator and workers.
        let mut c = long_run(&d.join(format!("dead-{k}")), id);
        std::os::unix::process::CommandExt::process_group(&mut c, 0);
        let mut child = Proc::spawn(c);
        wait_for_fabric(&mut child, id);
        std::thread::sleep(Duration::from_millis(300));
        let pgid = child.pid();
        let killed = Command::new("kill")
            .args(["-9", "--", &format!("-{pgid}")])
            .status()
            .expect("kill runs");
        assert!(killed.success());
        let _ = child.output("the killed run");
        // Give the workers (same group) a moment to be gone.
        std::thread::sleep(Duration::from_millis(300));
        let left = id.leftovers();
        // Every island run on workers cleans up dead runs first, so a concurrent test's run
        // may have removed these already: that is the mechanism under test too, and then the
        // report below cannot name them.
        if left.is_empty() {
            eprintln!("run {id}: its leftovers were removed by a concurrent run first");
            continue;
        }
        if by_clean {
            let o = ridega().args(["clean"]).output().expect("clean runs");
            assert!(o.status.success(), "{}", stderr(&o));
            let ours = format!("run {id}: ");
            if let Some(line) = stdout(&o).lines().find(|l| l.starts_with(&ours)) {
                assert_eq!(
                    line,
                    format!("{ours}{} files", left.len()),
                    "{}",
                    stdout(&o)
                );
            }
        } else {
            // The next island run on workers (another id) cleans up first and says so.
            let next = run_id();
            let o = ridega()
                .args(["run", "--config", PAPER_ISLANDS, "--force", "--out"])
                .arg(d.join(format!("next-{k}")))
                .args(["--set", "ga.max_generations=10", "--set", "ga.window=0"])
                .env("RIDEGA_RUN_ID", next.to_string())
                .output()
                .expect("next run");
            assert!(o.status.success(), "{}", stderr(&o));
            assert!(next.leftovers().is_empty());
        }
        assert!(
            id.leftovers().is_empty(),
            "still there: {:?}",
            id.leftovers()
        );
    }
}

/// The pids of the run's worker processes (by their command line: `--prefix <the run's>`).
fn worker_pids(id: RunId) -> Vec<i32> {
    let prefix = id.prefix();
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").expect("/proc").flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        let Ok(cmd) = std::fs::read(e.path().join("cmdline")) else {
            continue;
        };
        let args: Vec<String> = cmd
            .split(|b| *b == 0)
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .collect();
        if args.iter().any(|a| a.ends_with("ridega-worker")) && args.contains(&prefix) {
            out.push(pid);
        }
    }
    out
}

/// The subreaper side of [`workers_adopted_by_a_subreaper_die_with_their_coordinator`]: run
/// by that test as a process of its own (this test binary, `--ignored --exact`), because
/// becoming a subreaper changes the process for good. It makes itself a child subreaper
/// (`PR_SET_CHILD_SUBREAPER`, as `systemd --user` or `tini -s` do), starts an island run on 2
/// workers, SIGKILLs the coordinator once both workers are up, and reaps the workers it then
/// adopts: they must be gone within 2 s.
#[test]
#[ignore = "a helper process of workers_adopted_by_a_subreaper_die_with_their_coordinator"]
fn subreaper_process() {
    use nix::sys::wait::{waitpid, WaitPidFlag, WaitStatus};
    use nix::unistd::Pid;
    let Ok(dir) = std::env::var("RIDEGA_TEST_SUBREAPER_DIR") else {
        return;
    };
    nix::sys::prctl::set_child_subreaper(true).expect("PR_SET_CHILD_SUBREAPER");
    let id = run_id();
    let mut child = Proc::spawn(long_run(&Path::new(&dir).join("orphans"), id));
    let t = Instant::now();
    let pids = loop {
        let p = worker_pids(id);
        if p.len() == 2 {
            break p;
        }
        assert!(
            t.elapsed() < Duration::from_secs(30),
            "workers never came up: {p:?}"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    child.kill();
    let killed = Instant::now();
    let mut left: Vec<i32> = pids.clone();
    while !left.is_empty() && killed.elapsed() < Duration::from_secs(2) {
        left.retain(|&p| {
            !matches!(
                waitpid(Pid::from_raw(p), Some(WaitPidFlag::WNOHANG)),
                Ok(WaitStatus::Exited(..)) | Ok(WaitStatus::Signaled(..)) | Err(_)
            )
        });
        std::thread::sleep(Duration::from_millis(20));
    }
    let took = killed.elapsed();
    for &p in &left {
        let _ = nix::sys::signal::kill(Pid::from_raw(p), nix::sys::signal::Signal::SIGKILL);
        let _ = waitpid(Pid::from_raw(p), None);
    }
    assert!(
        left.is_empty(),
        "workers {left:?} of {pids:?} outlived their coordinator by 2 s"
    );
    println!(
        "workers {pids:?} gone {} ms after their coordinator",
        took.as_millis()
    );
    // What the killed run left goes with the next clean-up.
    ridega::fabric::claim::clean_dead_runs();
}

#[test]
fn workers_adopted_by_a_subreaper_die_with_their_coordinator() {
    let d = temp_dir("subreaper");
    let exe = std::env::current_exe().expect("this test binary");
    let o = hermetic(exe)
        .args([
            "--ignored",
            "--exact",
            "leftovers::subreaper_process",
            "--nocapture",
        ])
        .env("RIDEGA_TEST_SUBREAPER_DIR", &d)
        .output()
        .expect("the subreaper process runs");
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && out.contains("gone"),
        "{out}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
}
