//! The files of a run under damage and failure: a damaged, truncated or
//! foreign checkpoint is refused at `--resume` (exit 2, naming the file); a checkpoint write that
//! fails is reported and retried, and the results are written anyway; an unwritable `--out` is
//! bad input before any work; a run that fails before its first checkpoint or result leaves
//! nothing behind. Every fault is provoked for real through the binary.
//!
//! The failed write is provoked with a directory at the checkpoint's temporary path
//! (`.checkpoint.bin.tmp-<host>-<pid>`, see `write_atomic`): creating a file there fails for every
//! user, root included (permissions would not stop root, and a full tmpfs needs mount rights).

use crate::harness::{
    assert_bad_input, dir_entries, island_files, ridega, run_id, stderr, temp_dir, with_faults,
    Proc, COARSE, PAPER, PAPER_ISLANDS,
};
use std::path::{Path, PathBuf};
use std::process::Output;

/// The paper-islands case on a coarse step in process: 4 islands of 20, epochs of 5
/// generations.
fn island_cmd(out: &Path, seed: &str, generations: &str) -> std::process::Command {
    let mut c = crate::harness::island_cmd(out, COARSE);
    c.args(["--set", "islands.workers=0", "--seed", seed, "--set"])
        .arg(format!("ga.max_generations={generations}"));
    c
}

fn reference(out: &Path, seed: &str, generations: &str) -> Vec<String> {
    let o = island_cmd(out, seed, generations).output().expect("runs");
    assert!(o.status.success(), "{}", stderr(&o));
    island_files(out)
}

/// An island run stopped by a real SIGTERM after `epoch` epochs: its folder holds a checkpoint.
fn stopped(out: &Path, seed: &str, epoch: u32) -> Vec<u8> {
    let o = with_faults(
        island_cmd(out, seed, "20").env("RIDEGA_FAULT_SIGTERM_AT_EPOCH", epoch.to_string()),
    )
    .output()
    .expect("runs");
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    std::fs::read(out.join("checkpoint.bin")).expect("a checkpoint")
}

fn resume(dir: &Path) -> Output {
    ridega()
        .args(["run", "--quiet", "--resume"])
        .arg(dir)
        .output()
        .expect("resume runs")
}

/// What the folder holds, file by file.
fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    dir_entries(dir)
        .into_iter()
        .filter(|n| dir.join(n).is_file())
        .map(|n| {
            let b = std::fs::read(dir.join(&n)).expect("read");
            (n, b)
        })
        .collect()
}

#[test]
fn resume_refuses_a_damaged_truncated_garbage_or_foreign_checkpoint_and_writes_nothing() {
    let d = temp_dir("ck-damage");
    let want = reference(&d.join("ref"), "5", "20");
    let dir = d.join("r");
    let good = stopped(&dir, "5", 2);
    let foreign = stopped(&d.join("other"), "6", 1);
    let n = good.len();
    let flip = |at: usize, bit: u8| {
        let mut b = good.clone();
        b[at] ^= 1 << bit;
        b
    };
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("a flipped bit in the state", flip(n / 2, 3), "damaged"),
        (
            "a flipped bit in the last state byte",
            flip(n - 9, 0),
            "damaged",
        ),
        ("a flipped bit in the checksum", flip(n - 1, 7), "damaged"),
        (
            "a flipped bit in the magic",
            flip(0, 1),
            "not a ridega checkpoint",
        ),
        (
            "a flipped bit in the format version",
            flip(8, 0),
            "format version",
        ),
        ("a flipped bit in the config hash", flip(20, 0), "damaged"),
        (
            "several flipped bytes",
            {
                let mut b = good.clone();
                for k in (64..n - 8).step_by(97) {
                    b[k] = b[k].wrapping_add(0x5a);
                }
                b
            },
            "damaged",
        ),
        ("truncated to half", good[..n / 2].to_vec(), "truncated"),
        ("truncated by one byte", good[..n - 1].to_vec(), "truncated"),
        ("empty", Vec::new(), "not a ridega checkpoint"),
        (
            "garbage",
            (0..4096u32)
                .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
                .collect(),
            "not a ridega checkpoint",
        ),
        (
            "garbage after the magic",
            [b"RIDEGACK".as_slice(), &[0xff; 64]].concat(),
            "format version",
        ),
        (
            "two checkpoints in one file",
            [good.as_slice(), good.as_slice()].concat(),
            "after the checksum",
        ),
        (
            "another config's checkpoint",
            foreign.clone(),
            "belongs to config",
        ),
    ];
    let ck = dir.join("checkpoint.bin");
    for (what, bytes, needle) in &cases {
        std::fs::write(&ck, bytes).expect("write");
        let before = snapshot(&dir);
        let o = resume(&dir);
        let ck_name = ck.display().to_string();
        assert_bad_input(&o, &["--resume", &ck_name, needle]);
        assert_eq!(snapshot(&dir), before, "{what}: the folder changed");
        assert!(!dir.join("result.json").exists(), "{what}");
    }
    assert_eq!(cases.len(), 14);
    // The intact checkpoint still resumes, to the uninterrupted result.
    std::fs::write(&ck, &good).expect("write");
    let o = resume(&dir);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(island_files(&dir), want);
}

/// Spawns a run, puts a directory at its checkpoint's temporary path at once, and returns the
/// process and that path.
fn spawn_blocked(out: &Path, generations: &str, env: &[(&str, &str)]) -> (Proc, PathBuf) {
    std::fs::create_dir_all(out).expect("out");
    let mut c = island_cmd(out, "7", generations);
    // --force: the blocker may appear before the run checks that its folder is empty.
    c.arg("--force");
    for (k, v) in env {
        c.env(k, v);
    }
    let child = Proc::spawn(with_faults(&c));
    let host = nix::unistd::gethostname().expect("host name");
    let blocker = out.join(format!(
        ".checkpoint.bin.tmp-{}-{}",
        host.to_string_lossy(),
        child.pid()
    ));
    std::fs::create_dir(&blocker).expect("blocker");
    (child, blocker)
}

#[test]
fn checkpoint_writes_that_keep_failing_still_end_with_the_results() {
    let d = temp_dir("ck-fail-all");
    let want = reference(&d.join("ref"), "7", "30");
    let out = d.join("r");
    let (child, blocker) = spawn_blocked(&out, "30", &[]);
    let o = child.output("a run whose checkpoints cannot be written");
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    let warnings: Vec<&str> = err
        .lines()
        .filter(|l| l.contains("cannot write the checkpoint"))
        .collect();
    // 30 generations in epochs of 5: 6 epochs, the first one possibly written before the
    // blocker appeared.
    assert!(warnings.len() >= 5, "{err}");
    assert!(
        warnings[0].contains("retrying after the next epoch"),
        "{err}"
    );
    assert!(
        warnings[warnings.len() - 1].contains("results are written next"),
        "{err}"
    );
    assert!(warnings.iter().all(|l| l.contains("--resume")), "{err}");
    assert_eq!(
        island_files(&out),
        want,
        "the results are written all the same"
    );
    assert!(!out.join("checkpoint.bin").exists());
    std::fs::remove_dir(&blocker).expect("blocker still there");
}

#[test]
fn a_failed_checkpoint_write_is_retried_after_the_next_epoch_and_resume_ends_identical() {
    let d = temp_dir("ck-fail-once");
    let want = reference(&d.join("ref"), "7", "100");
    let out = d.join("r");
    // Stopped by a real SIGTERM after epoch 8; the blocker goes away after the first warning.
    let (mut child, blocker) =
        spawn_blocked(&out, "100", &[("RIDEGA_FAULT_SIGTERM_AT_EPOCH", "8")]);
    child.wait_for_stderr("cannot write the checkpoint");
    let _ = std::fs::remove_dir(&blocker);
    let (status, err) = child.finish("a run whose first checkpoint write fails");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(status.code(), Some(130), "{err}");
    let warned = lines
        .iter()
        .position(|l| l.contains("cannot write the checkpoint"))
        .unwrap_or_else(|| panic!("no warning: {err}"));
    assert!(lines[warned].contains("--resume"), "{err}");
    let rewritten = lines
        .iter()
        .position(|l| l.contains("written after epoch"))
        .unwrap_or_else(|| panic!("never retried: {err}"));
    assert!(rewritten > warned, "{err}");
    assert!(
        err.contains("interrupted after epoch 8: checkpoint written"),
        "{err}"
    );
    let o = resume(&out);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        island_files(&out),
        want,
        "retried checkpoints resume to the same result"
    );
}

#[test]
fn an_unwritable_out_is_bad_input_before_any_work_for_run_and_study() {
    let d = temp_dir("ck-out");
    let file = d.join("a-file");
    std::fs::write(&file, "x").expect("write");
    let proc_dir = format!("/proc/ridega-test-{}", std::process::id());
    let cases: Vec<(Vec<&str>, String, &str)> = vec![
        (
            vec!["run", "--config", PAPER],
            proc_dir.clone(),
            "cannot create the folder",
        ),
        (
            vec!["run", "--config", PAPER_ISLANDS],
            proc_dir.clone(),
            "cannot create the folder",
        ),
        (
            vec!["run", "--config", PAPER, "--force"],
            "/sys/kernel".into(),
            "cannot write into the folder",
        ),
        (
            vec!["run", "--config", PAPER],
            file.display().to_string(),
            "is a file",
        ),
        (
            vec!["study", "--config", PAPER, "--runs", "2"],
            proc_dir.clone(),
            "cannot create the folder",
        ),
        (
            vec!["study", "--config", PAPER, "--runs", "2"],
            format!("{proc_dir}/deeper"),
            "cannot create the folder",
        ),
        (
            vec!["study", "--config", PAPER, "--runs", "2"],
            file.display().to_string(),
            "is a file",
        ),
    ];
    for (args, out, needle) in &cases {
        let t0 = std::time::Instant::now();
        let o = ridega()
            .args(args)
            .args(["--quiet", "--out", out])
            .output()
            .expect("runs");
        assert_bad_input(&o, &["--out", out, needle]);
        // Refused before the GA (the paper case alone takes seconds).
        assert!(t0.elapsed().as_secs_f64() < 1.5, "{args:?} {out}");
    }
    assert_eq!(std::fs::read_to_string(&file).expect("file"), "x");
}

#[test]
fn failed_starts_leave_nothing_behind() {
    let d = temp_dir("ck-start");
    let islands = |out: &Path, env: &[(&str, &str)], extra: &[&str]| {
        let mut c = island_cmd(out, "1", "20");
        c.args(["--set", "islands.workers=2"]).args(extra);
        run_id().set(&mut c);
        for (k, v) in env {
            c.env(k, v);
        }
        c.output().expect("runs")
    };
    // A folder the run creates (with its parents) is removed again.
    let top = d.join("new");
    let out = top.join("a").join("b");
    let o = islands(&out, &[("RIDEGA_RUN_ID", "xyz")], &[]);
    assert_bad_input(&o, &["RIDEGA_RUN_ID"]);
    assert!(!top.exists(), "left {:?}", dir_entries(&d));
    let o = islands(
        &out,
        &[("RIDEGA_WORKER", "/nonexistent/ridega-worker")],
        &[],
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("worker executable"), "{}", stderr(&o));
    assert!(!top.exists(), "left {:?}", dir_entries(&d));
    // A folder that existed is left as it was: its files, and an overwritten config.toml.
    let kept = d.join("kept");
    std::fs::create_dir_all(&kept).expect("kept");
    std::fs::write(kept.join("notes.txt"), "mine").expect("write");
    std::fs::write(kept.join("config.toml"), "# an old config\n").expect("write");
    let before = snapshot(&kept);
    for env in [
        ("RIDEGA_RUN_ID", "xyz"),
        ("RIDEGA_WORKER", "/nonexistent/ridega-worker"),
    ] {
        let o = islands(&kept, &[env], &["--force"]);
        assert!(!o.status.success(), "{}", stderr(&o));
        assert_eq!(snapshot(&kept), before, "{env:?}");
        assert_eq!(dir_entries(&kept), ["config.toml", "notes.txt"], "{env:?}");
    }
    // A study whose first run fails leaves no study folder.
    let study = d.join("study");
    let o = ridega()
        .args([
            "study",
            "--config",
            PAPER_ISLANDS,
            "--runs",
            "1",
            "--quiet",
            "--out",
        ])
        .arg(&study)
        .args(COARSE)
        .args(["--set", "islands.workers=0"])
        .args([
            "--set",
            "islands.workers=2",
            "--set",
            "ga.max_generations=10",
        ])
        .env("RIDEGA_WORKER", "/nonexistent/ridega-worker")
        .env("RIDEGA_RUN_ID", run_id().to_string())
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(!study.exists(), "left {:?}", dir_entries(&study));
}
