//! `ridega study --shard I/N|slurm` and `--merge`: a study cut into shards that write one study
//! folder, merged to the same bytes as the study run in one go; `--slurm-script`'s file.

use crate::harness::{assert_bad_input, ridega, stderr, stdout, temp_dir, PAPER_ISLANDS, SMOKE};
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Output;

/// The smoke config's tiny runs (seed 1).
fn study(out: &Path, runs: usize, extra: &[&str], env: &[(&str, &str)]) -> Output {
    crate::study::study(out, runs, 1, extra, env)
}

fn merge(out: &Path) -> Output {
    ridega()
        .args(["study", "--merge", "--quiet", "--out"])
        .arg(out)
        .output()
        .expect("ridega runs")
}

fn ok(o: &Output) {
    assert!(o.status.success(), "{}{}", stdout(o), stderr(o));
}

/// Every file of a study folder by its path inside it, with its bytes: what a local study and a
/// merged sharded one must share. Left out: each run's `timing.json` (wall times) and the
/// Slurm logs, which no two runs share.
pub fn study_files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    fn walk(root: &Path, d: &Path, out: &mut BTreeMap<String, Vec<u8>>) {
        for e in std::fs::read_dir(d).expect("read dir") {
            let p = e.expect("entry").path();
            let rel = p
                .strip_prefix(root)
                .expect("inside")
                .to_string_lossy()
                .into_owned();
            if p.is_dir() {
                walk(root, &p, out);
            } else if !rel.ends_with("timing.json") {
                out.insert(rel, std::fs::read(&p).expect("read"));
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

/// A study.json without its `shards` key: a sharded study records its shard count, a local one
/// none; everything else is the same bytes.
fn without_shards(bytes: &[u8]) -> String {
    let mut v: serde_json::Value = serde_json::from_slice(bytes).expect("study.json");
    if let Some(o) = v.as_object_mut() {
        o.remove("shards");
    }
    serde_json::to_string_pretty(&v).expect("json")
}

/// Asserts two study folders hold the same files with the same bytes (study.json: apart from
/// its `shards` key).
pub fn assert_same_study(a: &Path, b: &Path) {
    let (fa, fb) = (study_files(a), study_files(b));
    let names = |f: &BTreeMap<String, Vec<u8>>| f.keys().cloned().collect::<Vec<_>>();
    assert_eq!(names(&fa), names(&fb), "the two folders hold other files");
    for (name, bytes) in &fa {
        if name == "study.json" {
            assert_eq!(
                without_shards(bytes),
                without_shards(&fb[name]),
                "{name} differs"
            );
        } else {
            assert!(bytes == &fb[name], "{name} differs");
        }
    }
    for must in [
        "summary.csv",
        "summary.json",
        "table.md",
        "convergence.svg",
        "study.json",
    ] {
        assert!(fa.contains_key(must), "no {must}");
    }
}

fn runs_present(dir: &Path) -> Vec<usize> {
    let mut v: Vec<usize> = std::fs::read_dir(dir.join("runs"))
        .map(|r| {
            r.filter_map(|e| e.ok()?.file_name().to_str()?.parse().ok())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

#[test]
fn a_sharded_study_merged_is_byte_identical_to_the_local_study() {
    let d = temp_dir("shard-identical");
    let (local, sharded) = (d.join("local"), d.join("sharded"));
    ok(&study(&local, 7, &[], &[]));
    // Shard k of 3 owns runs k, k + 3, k + 6: the shards' sizes differ by at most one.
    ok(&study(&sharded, 7, &["--shard", "2/3"], &[]));
    assert_eq!(runs_present(&sharded), [2, 5]);
    assert!(
        !sharded.join("summary.csv").exists(),
        "a shard writes no summary"
    );
    ok(&study(&sharded, 7, &["--shard", "1/3"], &[]));
    ok(&study(&sharded, 7, &["--shard", "3/3"], &[]));
    assert_eq!(runs_present(&sharded), [1, 2, 3, 4, 5, 6, 7]);
    let o = ridega()
        .args(["study", "--merge", "--out"])
        .arg(&sharded)
        .output()
        .expect("runs");
    ok(&o);
    assert!(stdout(&o).contains("merged 7 runs"), "{}", stdout(&o));
    assert_same_study(&local, &sharded);
    // Merging again changes nothing.
    ok(&merge(&sharded));
    assert_same_study(&local, &sharded);
}

#[test]
fn shard_slurm_takes_its_index_and_count_from_the_array_task() {
    let d = temp_dir("shard-slurm-env");
    let out = d.join("s");
    let env = [
        ("SLURM_ARRAY_TASK_ID", "12"),
        ("SLURM_ARRAY_TASK_MIN", "11"),
        ("SLURM_ARRAY_TASK_COUNT", "3"),
        ("SLURM_CPUS_PER_TASK", "1"),
    ];
    ok(&study(&out, 8, &["--shard", "slurm"], &env));
    assert_eq!(runs_present(&out), [2, 5, 8]);
}

#[test]
fn merge_lists_missing_and_invalid_runs_and_writes_nothing() {
    let d = temp_dir("shard-missing");
    let out = d.join("s");
    ok(&study(&out, 5, &["--shard", "1/2"], &[]));
    // Run 3 damaged: it is invalid, not finished.
    std::fs::write(out.join("runs/3/result.json"), "{").expect("damage");
    let o = merge(&out);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    for n in ["2 (missing)", "3 (invalid)", "4 (missing)", "3 of 5 runs"] {
        assert!(e.contains(n), "{n}: {e}");
    }
    assert!(!out.join("summary.csv").exists() && !out.join("table.md").exists());
    // The shard run again redoes run 3 only and keeps runs 1 and 5 as they are.
    let kept = std::fs::metadata(out.join("runs/1/result.json"))
        .and_then(|m| m.modified())
        .expect("mtime");
    ok(&study(&out, 5, &["--shard", "1/2"], &[]));
    let after = std::fs::metadata(out.join("runs/1/result.json"))
        .and_then(|m| m.modified())
        .expect("mtime");
    assert_eq!(kept, after, "a finished run is kept");
    ok(&study(&out, 5, &["--shard", "2/2"], &[]));
    ok(&merge(&out));
    let local = d.join("local");
    ok(&study(&local, 5, &[], &[]));
    assert_same_study(&local, &out);
}

#[test]
fn bad_shards_and_merges_are_refused_with_nothing_written() {
    let d = temp_dir("shard-bad");
    let out = d.join("s");
    for (spec, needle) in [
        ("0/4", "--shard 0/4"),
        ("5/4", "--shard 5/4"),
        ("x/y", "--shard x/y"),
        ("3", "--shard 3"),
    ] {
        let o = study(&out, 4, &["--shard", spec], &[]);
        assert_bad_input(&o, &[needle]);
        assert!(!out.exists(), "{spec}: nothing written");
    }
    // --shard slurm outside an array task, and with an inconsistent array.
    let o = study(&out, 4, &["--shard", "slurm"], &[]);
    assert_bad_input(&o, &["SLURM_ARRAY_TASK_ID"]);
    let env = [
        ("SLURM_ARRAY_TASK_ID", "5"),
        ("SLURM_ARRAY_TASK_MIN", "1"),
        ("SLURM_ARRAY_TASK_COUNT", "4"),
    ];
    let o = study(&out, 4, &["--shard", "slurm"], &env);
    assert_bad_input(&o, &["SLURM_ARRAY_TASK_ID = 5", "SLURM_ARRAY_TASK_MIN = 1"]);
    // One task resubmitted by hand (`sbatch --array=3`) cannot know the shard count.
    let env = [
        ("SLURM_ARRAY_TASK_ID", "3"),
        ("SLURM_ARRAY_TASK_MIN", "3"),
        ("SLURM_ARRAY_TASK_COUNT", "1"),
    ];
    let o = study(&out, 4, &["--shard", "slurm"], &env);
    assert_bad_input(&o, &["SLURM_ARRAY_TASK_COUNT = 1", "resubmitted by hand"]);
    assert!(!out.exists());
    let o = study(
        &out,
        4,
        &["--shard", "1/2"],
        &[("SLURM_ARRAY_TASK_ID", "1")],
    )
    .status
    .code();
    assert_eq!(o, Some(0));
    std::fs::remove_dir_all(&out).expect("clean");
    // --shard with --merge: a usage error (exit 2).
    let o = ridega()
        .args(["study", "--merge", "--shard", "1/2", "--out"])
        .arg(&out)
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--shard"), "{}", stderr(&o));
    // --merge on a folder that is not a study, and without --out.
    std::fs::create_dir_all(d.join("plain")).expect("mkdir");
    assert_bad_input(&merge(&d.join("plain")), &["not a study folder"]);
    assert!(std::fs::read_dir(d.join("plain"))
        .expect("ls")
        .next()
        .is_none());
    let o = ridega().args(["study", "--merge"]).output().expect("runs");
    assert_bad_input(&o, &["--merge needs --out"]);
    // A shard of another config into a study folder: refused, the folder untouched.
    ok(&study(&out, 4, &["--shard", "1/2"], &[]));
    let before = study_files(&out);
    let o = study(
        &out,
        4,
        &["--shard", "2/2", "--set", "ga.mutation_rate=0.02"],
        &[],
    );
    assert_bad_input(&o, &["holds a study with other arguments"]);
    assert_eq!(study_files(&out), before);
    // A shard without --out.
    let o = ridega()
        .args(["study", "--config", SMOKE, "--runs", "2", "--shard", "1/2"])
        .output()
        .expect("runs");
    assert_bad_input(&o, &["--shard needs --out"]);
}

#[test]
fn the_slurm_script_is_an_array_of_shards_and_a_merge_that_waits_for_it() {
    let d = temp_dir("slurm-script");
    let script = d.join("study.sbatch");
    let out = d.join("s");
    let o = ridega()
        .args(["study", "--config", PAPER_ISLANDS, "--runs", "12", "--out"])
        .arg(&out)
        .arg("--slurm-script")
        .arg(&script)
        .args([
            "--tasks",
            "4",
            "--parallel",
            "2",
            "--sbatch-opt=--partition=test",
        ])
        .args(["--sbatch-opt", "--time=10:00"])
        .output()
        .expect("runs");
    ok(&o);
    assert!(stdout(&o).contains("bash "), "{}", stdout(&o));
    assert!(!out.exists(), "writing the script runs nothing");
    let text = std::fs::read_to_string(&script).expect("script");
    for n in [
        "#SBATCH --array=1-4%2",
        "#SBATCH --cpus-per-task=2",
        "#SBATCH --requeue",
        "#SBATCH --partition=test",
        "#SBATCH --time=10:00",
        "--shard slurm",
        "--dependency=afterok:",
        "--kill-on-invalid-dep=yes",
        "study --merge --out",
        "sbatch --parsable",
    ] {
        assert!(text.contains(n), "{n}:\n{text}");
    }
    use std::os::unix::fs::PermissionsExt;
    let mode = std::fs::metadata(&script)
        .expect("meta")
        .permissions()
        .mode();
    assert_eq!(mode & 0o111, 0o111, "executable");
    let syntax = std::process::Command::new("bash")
        .arg("-n")
        .arg(&script)
        .status()
        .expect("bash");
    assert!(syntax.success(), "bash -n: {text}");
    // Bad input: tasks beyond the runs, no --out, an option that is not one.
    let base = ["study", "--config", SMOKE, "--runs", "3"];
    let o = ridega()
        .args(base)
        .args(["--out", "x", "--slurm-script"])
        .arg(&script)
        .args(["--tasks", "4"])
        .output()
        .expect("runs");
    assert_bad_input(&o, &["--tasks 4"]);
    let o = ridega()
        .args(base)
        .arg("--slurm-script")
        .arg(&script)
        .output()
        .expect("runs");
    assert_bad_input(&o, &["--slurm-script needs --out"]);
    let o = ridega()
        .args(base)
        .args(["--out", "x", "--slurm-script"])
        .arg(&script)
        .arg("--sbatch-opt=partition")
        .output()
        .expect("runs");
    assert_bad_input(&o, &["--sbatch-opt \"partition\""]);
}
