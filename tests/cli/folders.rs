//! Result folders under concurrent and careless use: two commands
//! started at once on one folder, a folder another process holds, shards of different counts,
//! a full study beside a shard, and a merge over a damaged run. Every race is a real one: the
//! processes are started together, several times over, and the outcome is checked against a
//! reference made alone.

use crate::harness::{
    assert_bad_input, assert_success, dir_entries, hermetic, island_files, ridega, run_id, stderr,
    temp_dir, Proc, COARSE, PAPER, SMOKE,
};
use crate::shard::{assert_same_study, study_files};
use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Output};

/// The lock file every command that writes a result folder holds while it works.
const LOCK: &str = ".ridega.lock";

/// How many times each race is run.
const TRIES: usize = 6;

/// A study of the paper config, short runs: long enough for two starts to overlap.
fn study_cmd(out: &Path, runs: usize, generations: usize, extra: &[&str]) -> Command {
    let mut c = ridega();
    c.args([
        "study",
        "--config",
        PAPER,
        "--quiet",
        "--runs",
        &runs.to_string(),
        "--set",
        "ga.window=0",
        "--set",
    ])
    .arg(format!("ga.max_generations={generations}"))
    .arg("--out")
    .arg(out)
    .args(extra);
    c
}

/// The paper-islands case on a coarse step, 60 generations, on `workers` workers (with a run
/// id of its own when there are any).
fn island_cmd(out: &Path, workers: usize) -> Command {
    let mut c = crate::harness::island_cmd(out, COARSE);
    c.args(["--set", "ga.max_generations=60", "--set"])
        .arg(format!("islands.workers={workers}"));
    if workers > 0 {
        run_id().set(&mut c);
    }
    c
}

/// `c` run by a shell that first waits for a line on its standard input: the starting gate.
fn gated(c: &Command) -> (Proc, std::process::ChildStdin) {
    let mut g = hermetic("sh");
    g.arg("-c")
        .arg("read _ && exec \"$0\" \"$@\"")
        .arg(c.get_program())
        .args(c.get_args());
    g.env_clear();
    for (k, v) in c.get_envs() {
        if let Some(v) = v {
            g.env(k, v);
        }
    }
    if let Some(d) = c.get_current_dir() {
        g.current_dir(d);
    }
    Proc::spawn_with_stdin(g)
}

/// Starts both commands at the same moment (each waits at a gate, both gates open together)
/// and waits for both.
fn at_once(a: &mut Command, b: &mut Command) -> (Output, Output) {
    let ((ca, mut ga), (cb, mut gb)) = (gated(a), gated(b));
    for g in [&mut ga, &mut gb] {
        std::io::Write::write_all(g, b"go\n").expect("open the gate");
    }
    (ca.output("a"), cb.output("b"))
}

fn ok(o: &Output) {
    assert_success(o, "the command");
}

/// Every file under `dir` (its path inside, its bytes), each run's timing.json left out.
fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    study_files(dir)
}

/// Asserts two study folders hold the same files with the same bytes (timing.json aside, and
/// study.json's `shards`, which only a sharded study records).
fn assert_same(a: &Path, b: &Path, what: &str) {
    // Shown only when the test fails: which try.
    eprintln!("comparing {what}");
    assert_same_study(a, b);
}

/// Of two outcomes of a race: the winner (exit 0) and the loser, which must have been refused
/// as bad input naming `needles` (exit 2, one line), or have found the work done (exit 0).
fn winner_and_loser<'a>(a: &'a Output, b: &'a Output, needles: &[&str]) -> (&'a Output, bool) {
    for o in [a, b] {
        assert!(
            matches!(o.status.code(), Some(0) | Some(2)),
            "a racer failed (exit {:?}): {}",
            o.status.code(),
            stderr(o)
        );
    }
    let refused = [a, b].iter().filter(|o| o.status.code() == Some(2)).count();
    assert!(refused < 2, "both refused: {} / {}", stderr(a), stderr(b));
    let (win, lose) = if a.status.success() { (a, b) } else { (b, a) };
    if lose.status.code() == Some(2) {
        assert_bad_input(lose, needles);
    }
    (win, lose.status.code() == Some(2))
}

/// A study of the smoke config's tiny runs (a tenth of a second): many tries in seconds.
fn tiny_study_cmd(out: &Path) -> Command {
    let mut c = ridega();
    c.args([
        "study", "--config", SMOKE, "--quiet", "--runs", "3", "--out",
    ])
    .arg(out)
    .args(crate::study::TINY);
    c
}

#[test]
fn slow_two_identical_studies_started_at_once_end_with_one_complete_study() {
    let d = temp_dir("folders-study-race");
    let reference = d.join("reference");
    ok(&tiny_study_cmd(&reference).output().expect("runs"));
    // The window is narrow (without the lock taken first, a loser that listed or created the
    // folder a few microseconds before the winner wrote into it removed the winner's files):
    // many tries.
    const STUDY_TRIES: usize = 30;
    let mut refused = 0;
    for t in 0..STUDY_TRIES {
        // A new folder, and (every other try) one that exists and is empty.
        let out = d.join(format!("s{t}"));
        if t % 2 == 1 {
            std::fs::create_dir(&out).expect("mkdir");
        }
        let (a, b) = at_once(&mut tiny_study_cmd(&out), &mut tiny_study_cmd(&out));
        let (_, was_refused) = winner_and_loser(&a, &b, &["--out"]);
        refused += usize::from(was_refused);
        assert_same(&reference, &out, &format!("try {t}"));
        assert!(!out.join(LOCK).exists(), "try {t}: the lock file stays");
    }
    eprintln!("{STUDY_TRIES} races, {refused} losers refused, {STUDY_TRIES} complete studies");
}

#[test]
fn two_runs_started_at_once_on_one_new_folder_leave_the_winners_results() {
    let d = temp_dir("folders-run-race");
    let reference = d.join("reference");
    ok(&island_cmd(&reference, 0).output().expect("runs"));
    let want = island_files(&reference);
    // In-process islands, and (the last two tries) islands on two worker processes each; a new
    // folder, and (every other try) an existing one that both are told to `--force` into.
    for t in 0..TRIES {
        let workers = if t + 2 >= TRIES { 2 } else { 0 };
        let out = d.join(format!("r{t}"));
        let force: &[&str] = if t % 2 == 1 {
            std::fs::create_dir(&out).expect("mkdir");
            &["--force"]
        } else {
            &[]
        };
        let (a, b) = at_once(
            island_cmd(&out, workers).args(force),
            island_cmd(&out, workers).args(force),
        );
        // A folder holds one run: the second is refused, whether it finds the folder held or
        // already written.
        let (_, was_refused) = winner_and_loser(&a, &b, &["--out"]);
        assert!(was_refused, "try {t}: two runs wrote one folder");
        assert_eq!(island_files(&out), want, "try {t}: the winner's results");
        let left = dir_entries(&out);
        assert!(
            !left.iter().any(|n| n == "checkpoint.bin" || n == LOCK),
            "try {t}: {left:?}"
        );
    }
    ridega::fabric::claim::clean_dead_runs();
}

/// Holds `dir`'s lock as a live run or study would, until dropped.
fn hold(dir: &Path) -> std::fs::File {
    let lock = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(dir.join(LOCK))
        .expect("lock file");
    lock.lock().expect("lock");
    lock
}

#[test]
fn a_folder_another_process_holds_is_never_touched() {
    let d = temp_dir("folders-held");
    // A stopped island run (a real SIGTERM after epoch 2): a folder `--resume` continues.
    let run = d.join("r");
    let o =
        crate::harness::with_faults(island_cmd(&run, 0).env("RIDEGA_FAULT_SIGTERM_AT_EPOCH", "2"))
            .output()
            .expect("runs");
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    std::fs::write(run.join("notes.txt"), "mine").expect("write");
    // Half a sharded study: a folder the same study, its other shard and a merge continue.
    let study = d.join("s");
    ok(&study_cmd(&study, 2, 5, &["--shard", "1/2"])
        .output()
        .expect("runs"));
    let held = [hold(&run), hold(&study)];
    let (run_before, study_before) = (files(&run), files(&study));
    let resume = |dir: &Path| {
        ridega()
            .args(["run", "--quiet", "--resume"])
            .arg(dir)
            .output()
            .expect("runs")
    };
    let cases: Vec<(&str, &Path, Output)> = vec![
        ("--resume", &run, resume(&run)),
        (
            "--out",
            &run,
            island_cmd(&run, 0).arg("--force").output().expect("runs"),
        ),
        (
            "--out",
            &run,
            ridega()
                .args(["run", "--config", SMOKE, "--quiet", "--force"])
                .arg("--out")
                .arg(&run)
                .output()
                .expect("runs"),
        ),
        (
            "--out",
            &study,
            study_cmd(&study, 2, 5, &[]).output().expect("runs"),
        ),
        (
            "--out",
            &study,
            study_cmd(&study, 2, 5, &["--shard", "2/2"])
                .output()
                .expect("runs"),
        ),
        (
            "--out",
            &study,
            ridega()
                .args(["study", "--merge", "--quiet", "--out"])
                .arg(&study)
                .output()
                .expect("runs"),
        ),
    ];
    for (flag, dir, o) in &cases {
        assert_bad_input(o, &[flag, "another"]);
        assert_eq!(
            files(&run),
            run_before,
            "{flag}: the held run folder was touched"
        );
        assert_eq!(
            files(&study),
            study_before,
            "{flag}: the held study was touched"
        );
        assert!(dir.join(LOCK).is_file(), "{flag}: the lock file removed");
    }
    // Once the holder is gone, both continue.
    drop(held);
    ok(&resume(&run));
    let reference = d.join("reference");
    ok(&island_cmd(&reference, 0).output().expect("runs"));
    assert_eq!(island_files(&run), island_files(&reference));
    assert!(!run.join(LOCK).exists());
    ok(&study_cmd(&study, 2, 5, &["--shard", "2/2"])
        .output()
        .expect("runs"));
    ok(&ridega()
        .args(["study", "--merge", "--quiet", "--out"])
        .arg(&study)
        .output()
        .expect("runs"));
    assert!(study.join("summary.json").is_file() && !study.join(LOCK).exists());
    eprintln!("{} starts on a held folder, all refused", cases.len());
}

#[test]
fn two_resumes_started_at_once_end_identical_to_an_uninterrupted_run() {
    let d = temp_dir("folders-resume-race");
    let reference = d.join("reference");
    ok(&island_cmd(&reference, 0).output().expect("runs"));
    let want = island_files(&reference);
    for t in 0..3 {
        let out = d.join(format!("r{t}"));
        let o = crate::harness::with_faults(
            island_cmd(&out, 0).env("RIDEGA_FAULT_SIGTERM_AT_EPOCH", "2"),
        )
        .output()
        .expect("runs");
        assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
        let resume = || {
            let mut c = ridega();
            c.args(["run", "--quiet", "--resume"]).arg(&out);
            c
        };
        let (a, b) = at_once(&mut resume(), &mut resume());
        // The loser is refused while the winner runs, or finds no checkpoint left after it.
        let codes = [a.status.code(), b.status.code()];
        assert!(
            codes.contains(&Some(0)),
            "try {t}: {codes:?} {}",
            stderr(&a)
        );
        let lose = if a.status.success() { &b } else { &a };
        assert_eq!(lose.status.code(), Some(2), "try {t}: {}", stderr(lose));
        assert_eq!(island_files(&out), want, "try {t}");
    }
}

#[test]
fn shards_of_different_counts_never_share_a_folder() {
    let d = temp_dir("folders-shard-n");
    let mut refused = 0;
    for t in 0..3 {
        let out = d.join(format!("s{t}"));
        let (a, b) = at_once(
            &mut study_cmd(&out, 6, 20, &["--shard", "1/2"]),
            &mut study_cmd(&out, 6, 20, &["--shard", "1/3"]),
        );
        for o in [&a, &b] {
            assert!(
                matches!(o.status.code(), Some(0) | Some(2)),
                "try {t}: exit {:?}: {}",
                o.status.code(),
                stderr(o)
            );
            if o.status.code() == Some(2) {
                assert_bad_input(o, &["--shard"]);
                refused += 1;
            }
        }
        assert!(
            !(a.status.success() && b.status.success()),
            "try {t}: shards 1/2 and 1/3 both ran in one folder"
        );
        // The survivor's runs are whole; the refused shard left no run of its own.
        let survivor = if a.status.success() {
            Some(vec![1, 3, 5])
        } else if b.status.success() {
            Some(vec![1, 4])
        } else {
            None
        };
        if let Some(runs) = survivor {
            for k in 1..=6 {
                let done = out.join(format!("runs/{k}/result.json")).is_file();
                assert_eq!(done, runs.contains(&k), "try {t}: run {k}");
            }
        }
    }
    // A later shard of another count is refused by what study.json records, the folder as it
    // was; one of the recorded count is not.
    let out = d.join("later");
    ok(&study_cmd(&out, 6, 5, &["--shard", "1/2"])
        .output()
        .expect("runs"));
    let info: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("study.json")).expect("study.json"))
            .expect("json");
    assert_eq!(info["shards"], 2, "{info}");
    let before = files(&out);
    for spec in ["1/3", "2/3", "1/1", "3/4"] {
        let o = study_cmd(&out, 6, 5, &["--shard", spec])
            .output()
            .expect("runs");
        assert_bad_input(&o, &["--shard", spec, "2"]);
        assert_eq!(files(&out), before, "--shard {spec} touched the folder");
        refused += 1;
    }
    ok(&study_cmd(&out, 6, 5, &["--shard", "2/2"])
        .output()
        .expect("runs"));
    eprintln!("shards of another count refused: {refused}");
}

#[test]
fn slow_a_full_study_and_a_shard_never_share_a_folder() {
    let d = temp_dir("folders-full-shard");
    let reference = d.join("reference");
    ok(&study_cmd(&reference, 4, 40, &[]).output().expect("runs"));
    // A full study live, then a shard: refused, the study ends as if alone.
    let out = d.join("full");
    let mut full = Proc::spawn(study_cmd(&out, 4, 40, &["--jobs", "1"]));
    full.wait_for_file(&out.join("runs/1"));
    let o = study_cmd(&out, 4, 40, &["--shard", "1/2"])
        .output()
        .expect("runs");
    assert_bad_input(&o, &["--out", "--shard"]);
    ok(&full.output("the full study"));
    assert_same(&reference, &out, "full study beside a shard");
    // A shard live, then a full study: refused, the shard's runs whole.
    let out = d.join("shard");
    let mut shard = Proc::spawn(study_cmd(&out, 4, 40, &["--shard", "1/2", "--jobs", "1"]));
    shard.wait_for_file(&out.join("runs/1"));
    let o = study_cmd(&out, 4, 40, &[]).output().expect("runs");
    assert_bad_input(&o, &["--out", "shard"]);
    ok(&shard.output("the shard"));
    // Both at once: one of them is refused, and the folder merges to the reference once the
    // rest of the study is run.
    let mut refused = 2;
    for t in 0..3 {
        let out = d.join(format!("both{t}"));
        let (a, b) = at_once(
            &mut study_cmd(&out, 4, 40, &[]),
            &mut study_cmd(&out, 4, 40, &["--shard", "1/2"]),
        );
        let (_, was_refused) = winner_and_loser(&a, &b, &["--out"]);
        assert!(
            was_refused,
            "try {t}: a full study and a shard ran together"
        );
        refused += 1;
        ok(&study_cmd(&out, 4, 40, &[]).output().expect("runs"));
        assert_same(&reference, &out, &format!("try {t}"));
    }
    eprintln!("full study beside a shard: {refused} refused");
}

#[test]
fn merge_over_a_damaged_generations_csv_writes_nothing() {
    let d = temp_dir("folders-merge");
    let out = d.join("s");
    ok(&study_cmd(&out, 4, 5, &["--shard", "1/1"])
        .output()
        .expect("runs"));
    let gens = out.join("runs/3/generations.csv");
    let good = std::fs::read_to_string(&gens).expect("generations.csv");
    let lines: Vec<&str> = good.lines().collect();
    let with_last = |last: String| {
        let mut v: Vec<String> = lines[..lines.len() - 1]
            .iter()
            .map(|l| l.to_string())
            .collect();
        v.push(last);
        v.join("\n") + "\n"
    };
    let last = lines[lines.len() - 1];
    let damaged = [
        (
            "a value that is not a number",
            with_last(format!("x{last}")),
        ),
        (
            "a short record",
            with_last(last.split(',').take(3).collect::<Vec<_>>().join(",")),
        ),
        ("an empty file", String::new()),
    ];
    let merge = || {
        ridega()
            .args(["study", "--merge", "--quiet", "--out"])
            .arg(&out)
            .output()
            .expect("runs")
    };
    // Every damage refused, the folder as it was but for the damaged file.
    let refused_all = |want: &BTreeMap<String, Vec<u8>>, wrote: &str| {
        for (what, text) in &damaged {
            std::fs::write(&gens, text).expect("damage");
            let o = merge();
            assert_bad_input(&o, &["runs/3/generations.csv"]);
            let mut now = files(&out);
            now.insert("runs/3/generations.csv".into(), good.clone().into_bytes());
            assert_eq!(&now, want, "{what}: merge {wrote} files");
        }
    };
    // Into a folder without summary files: none appears.
    refused_all(&files(&out), "wrote");
    // Over the summary files of an earlier merge: they keep their bytes.
    std::fs::write(&gens, &good).expect("repair");
    ok(&merge());
    refused_all(&files(&out), "rewrote");
    eprintln!("damaged generations.csv refused: {}", 2 * damaged.len());
}

/// Two runs started together without `--out` look for the first free
/// `results/<config>-seed<seed>-<k>` at the same moment: each takes a folder of its own (the
/// one that loses the race for a name takes the next), both exit 0, and every folder holds one
/// complete run.
#[test]
fn runs_started_together_without_out_each_take_their_own_folder() {
    let d = temp_dir("folders-default");
    let config = crate::harness::root().join(SMOKE);
    let cmd = || {
        let mut c = ridega();
        c.current_dir(&*d)
            .args(["run", "--quiet", "--config"])
            .arg(&config);
        c
    };
    let tries = 8;
    for _ in 0..tries {
        let (a, b) = at_once(&mut cmd(), &mut cmd());
        ok(&a);
        ok(&b);
    }
    let results = d.join("results");
    let mut names: Vec<String> = std::fs::read_dir(&results)
        .expect("results/")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names.len(), 2 * tries, "{names:?}");
    for n in &names {
        assert!(n.starts_with("smoke-seed1-"), "{n}");
        assert!(
            results.join(n).join("result.json").is_file(),
            "{n}: no result"
        );
    }
}
