//! A study's processes, provoked for real: a SIGKILLed study takes its runs
//! and their workers with it; SIGTERM stops a study cleanly (exit 130, a message, no process
//! left) and the same command continues it; a folder holds one live study at a time.

use crate::harness::{ridega, stderr, temp_dir, Proc, PAPER, PAPER_ISLANDS};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

/// Pids of the processes whose command line mentions `dir` (a study's runs and their workers:
/// every run's `--out` and every worker's `--label` lie inside the study folder), but not `me`.
fn processes_under(dir: &Path, me: u32) -> Vec<u32> {
    let needle = dir.display().to_string();
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").expect("/proc").flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        if pid == me {
            continue;
        }
        let Ok(cmd) = std::fs::read(e.path().join("cmdline")) else {
            continue;
        };
        let stat = std::fs::read_to_string(e.path().join("stat")).unwrap_or_default();
        // A zombie (state Z) has exited already.
        let zombie = stat
            .rsplit(')')
            .next()
            .is_some_and(|r| r.trim_start().starts_with('Z'));
        if !zombie && String::from_utf8_lossy(&cmd).contains(&needle) {
            out.push(pid);
        }
    }
    out
}

fn study(out: &Path, config: &str, extra: &[&str]) -> Command {
    let mut c = ridega();
    c.args([
        "study", "--config", config, "--runs", "2", "--seed", "3", "--quiet", "--out",
    ])
    .arg(out)
    .args(extra);
    c
}

fn gone_within(dir: &Path, me: u32, limit: Duration) -> Vec<u32> {
    let t = Instant::now();
    loop {
        let left = processes_under(dir, me);
        if left.is_empty() || t.elapsed() > limit {
            return left;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn a_killed_study_takes_its_runs_and_their_workers_with_it() {
    let d = temp_dir("study-kill");
    let out = d.join("s");
    let long = ["--set", "ga.max_generations=300", "--set", "ga.window=0"];
    let mut c = study(&out, PAPER_ISLANDS, &long);
    c.args(["--jobs", "1"]);
    let mut child = Proc::spawn(c).patience(Duration::from_secs(60));
    let me = child.pid();
    // The run and its two workers are up.
    child.wait_until("a run with its workers", || {
        processes_under(&out, me).len() >= 3
    });
    child.kill();
    let left = gone_within(&out, me, Duration::from_secs(2));
    for &p in &left {
        let _ = Command::new("kill").args(["-9", &p.to_string()]).status();
    }
    assert!(
        left.is_empty(),
        "processes {left:?} outlived their study by 2 s"
    );
    ridega::fabric::claim::clean_dead_runs();
}

#[test]
fn slow_sigterm_stops_a_study_cleanly_and_the_same_command_continues_it() {
    let d = temp_dir("study-term");
    let out = d.join("s");
    let long = ["--set", "ga.max_generations=100", "--set", "ga.window=0"];
    let mut a = Proc::spawn(study(&out, PAPER, &long)).patience(Duration::from_secs(60));
    let me = a.pid();
    a.wait_until("its runs", || !processes_under(&out, me).is_empty());
    // One live study per folder: the same study started again is refused, touching nothing.
    let b = study(&out, PAPER, &long).output().expect("study b");
    assert_eq!(b.status.code(), Some(2), "{}", stderr(&b));
    assert!(stderr(&b).contains("another live study"), "{}", stderr(&b));
    let term = Command::new("kill")
        .args(["-TERM", &me.to_string()])
        .status()
        .expect("kill runs");
    assert!(term.success());
    let o = a.output("study a");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(
        err.contains("stopped by a signal") && err.contains("run the same command again"),
        "{err}"
    );
    assert!(processes_under(&out, me).is_empty());
    assert!(!out.join(".ridega.lock").exists());
    // The same command finishes the study.
    let c = study(&out, PAPER, &long).output().expect("study c");
    assert!(c.status.success(), "{}", stderr(&c));
    for f in [
        "summary.csv",
        "table.md",
        "runs/1/result.json",
        "runs/2/result.json",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
}
