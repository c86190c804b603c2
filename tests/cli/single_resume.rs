//! A single-population run (no `[islands]`) stopped by a real SIGINT or SIGTERM writes its
//! checkpoint, exits 130 naming `ridega run --resume DIR`, and `--resume` ends with the same
//! config.toml, generations.csv and result.json as a run never stopped (timing.json holds wall
//! times): for the GA, DE, CMA-ES and a run with the polish, stopped mid-search and mid-polish,
//! by a signal of the test's own once the run's first checkpoint is there, or by the run's
//! `SIGNAL_AT_STEP` fault hook (a real signal it sends itself after a given step). A checkpoint
//! of another config is refused, and a `checkpoint.bin` that is a FIFO, a symlink to
//! `/dev/zero`, a folder or a 7 GB sparse file is refused before it is read, for single and
//! island runs alike.

use crate::harness::{ridega, stderr, temp_dir, with_faults, Proc, PAPER, PAPER_ISLANDS, SMOKE};
use std::path::Path;
use std::process::{Command, Output};
use std::time::Duration;

/// The files a resumed run must reproduce byte for byte.
const SAME: [&str; 3] = ["config.toml", "generations.csv", "result.json"];

/// The paper's case on a small population, without the convergence window.
fn cmd(out: &Path, generations: u32, extra: &[&str]) -> Command {
    let mut c = ridega();
    c.args(["run", "--config", PAPER, "--quiet", "--seed", "7"])
        .args(["--set", "ga.population=20", "--set", "ga.window=0", "--set"])
        .arg(format!("ga.max_generations={generations}"))
        .args(extra)
        .arg("--out")
        .arg(out);
    c
}

fn files(dir: &Path) -> Vec<Vec<u8>> {
    SAME.iter()
        .map(|f| {
            std::fs::read(dir.join(f)).unwrap_or_else(|e| panic!("{}/{f}: {e}", dir.display()))
        })
        .collect()
}

fn reference(out: &Path, generations: u32, extra: &[&str]) -> Vec<Vec<u8>> {
    let o = cmd(out, generations, extra).output().expect("runs");
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!out.join("checkpoint.bin").exists());
    files(out)
}

/// The contract of a stopped run: exit 130, one message naming the exact resume command, the
/// checkpoint kept and no result.
fn assert_stopped(o: &Output, dir: &Path) -> String {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(130), "{err}");
    let want = format!("continue with `ridega run --resume {}`", dir.display());
    assert!(err.contains(&want), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(dir.join("checkpoint.bin").is_file());
    assert!(!dir.join("result.json").exists());
    err
}

fn resume(dir: &Path, env: &[(&str, String)]) -> Output {
    with_faults(
        ridega()
            .args(["run", "--quiet", "--resume"])
            .arg(dir)
            .envs(env.iter().map(|(k, v)| (*k, v.as_str()))),
    )
    .output()
    .expect("resume runs")
}

/// Stops a run with its own fault hook: a SIGINT after step `first`, then (resumed) a SIGTERM
/// after `second` more steps, then resumes it to the end; the files match a run never
/// stopped. Returns the two messages.
fn stopped_twice(
    tag: &str,
    generations: u32,
    extra: &[&str],
    first: u32,
    second: u32,
) -> Vec<String> {
    let d = temp_dir(tag);
    let want = reference(&d.join("ref"), generations, extra);
    let dir = d.join("r");
    let o = with_faults(
        cmd(&dir, generations, extra).env("RIDEGA_FAULT_SIGNAL_AT_STEP", format!("{first}:INT")),
    )
    .output()
    .expect("runs");
    let a = assert_stopped(&o, &dir);
    let o = resume(
        &dir,
        &[("RIDEGA_FAULT_SIGNAL_AT_STEP", format!("{second}:TERM"))],
    );
    let b = assert_stopped(&o, &dir);
    let o = resume(&dir, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(files(&dir), want, "{tag}: resumed twice, the files differ");
    assert!(dir.join("timing.json").is_file());
    assert!(!dir.join("checkpoint.bin").exists());
    vec![a, b]
}

#[test]
fn single_ga_stopped_by_sigint_then_sigterm_resumes_byte_identical() {
    let m = stopped_twice("single-ga", 30, &[], 7, 9);
    assert!(m[0].contains("interrupted after generation 6:"), "{}", m[0]);
    assert!(
        m[1].contains("interrupted after generation 15:"),
        "{}",
        m[1]
    );
}

#[test]
fn single_de_stopped_by_sigint_then_sigterm_resumes_byte_identical() {
    stopped_twice("single-de", 30, &["--set", "ga.algorithm=\"de\""], 5, 11);
}

#[test]
fn single_cmaes_stopped_by_sigint_then_sigterm_resumes_byte_identical() {
    // The first stop is before CMA-ES has set up its distribution, the second after.
    stopped_twice(
        "single-cmaes",
        30,
        &["--set", "ga.algorithm=\"cmaes\""],
        1,
        12,
    );
}

#[test]
fn single_run_stopped_in_the_search_and_in_the_polish_resumes_byte_identical() {
    // 11 generation steps, then the polish: stopped after its second and its fifth poll.
    let extra = &["--set", "ga.polish=\"pattern\""];
    let m = stopped_twice("single-polish", 10, extra, 13, 3);
    for s in &m {
        assert!(s.contains("generation 10 and "), "{s}");
        assert!(s.contains(" polish evaluations: checkpoint written"), "{s}");
    }
    let m = stopped_twice("single-polish-search", 10, extra, 4, 10);
    assert!(m[0].contains("generation 3:"), "{}", m[0]);
    assert!(m[1].contains("polish evaluations"), "{}", m[1]);
}

/// A run stopped by the test's own signal once its first checkpoint is written, then resumed.
fn signalled(tag: &str, signal: nix::sys::signal::Signal, extra: &[&str]) {
    let d = temp_dir(tag);
    let generations = 1500;
    let want = reference(&d.join("ref"), generations, extra);
    let dir = d.join("r");
    let mut child = Proc::spawn(cmd(&dir, generations, extra));
    child.wait_for_file(&dir.join("checkpoint.bin"));
    child.signal(signal);
    let o = child.output("the signalled run");
    assert_stopped(&o, &dir);
    let o = resume(&dir, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(files(&dir), want, "{tag}: the resumed run's files differ");
}

#[test]
fn slow_single_run_stopped_by_a_real_sigint_from_outside_resumes_byte_identical() {
    signalled("single-sigint", nix::sys::signal::Signal::SIGINT, &[]);
}

#[test]
fn single_run_stopped_by_a_real_sigterm_from_outside_resumes_byte_identical() {
    signalled(
        "single-sigterm",
        nix::sys::signal::Signal::SIGTERM,
        &["--set", "ga.algorithm=\"de\""],
    );
}

#[test]
fn single_resume_refuses_a_checkpoint_of_another_config() {
    let d = temp_dir("single-foreign");
    let dir = d.join("r");
    let o = with_faults(cmd(&dir, 20, &[]).env("RIDEGA_FAULT_SIGNAL_AT_STEP", "3:TERM"))
        .output()
        .expect("runs");
    assert_stopped(&o, &dir);
    let cfg = std::fs::read_to_string(dir.join("config.toml")).expect("config");
    assert!(cfg.contains("seed = 7"), "{cfg}");
    std::fs::write(dir.join("config.toml"), cfg.replace("seed = 7", "seed = 8")).expect("edit");
    let before = std::fs::read(dir.join("checkpoint.bin")).expect("checkpoint");
    let o = resume(&dir, &[]);
    crate::harness::assert_bad_input(&o, &["checkpoint.bin", "checkpoint belongs to config"]);
    assert_eq!(
        std::fs::read(dir.join("checkpoint.bin")).expect("kept"),
        before
    );
    assert!(!dir.join("result.json").exists());
}

/// `--resume` of `dir` must end within a minute (a FIFO would block it for ever).
fn resume_bounded(dir: &Path) -> Output {
    let mut c = ridega();
    c.args(["run", "--quiet", "--resume"]).arg(dir);
    crate::harness::output_within(
        c,
        Duration::from_secs(60),
        &format!("--resume {}", dir.display()),
    )
}

#[test]
fn a_checkpoint_that_is_a_fifo_a_device_link_a_folder_or_huge_is_refused_before_reading() {
    let d = temp_dir("single-ck-kind");
    let mut tried = 0;
    for (kind, config) in [("single", SMOKE), ("island", PAPER_ISLANDS)] {
        type Make = fn(&Path);
        let cases: [(&str, Make, &str); 4] = [
            (
                "fifo",
                |p| {
                    let s = Command::new("mkfifo").arg(p).status().expect("mkfifo");
                    assert!(s.success());
                },
                "not a regular file (a FIFO)",
            ),
            (
                "dev-zero",
                |p| std::os::unix::fs::symlink("/dev/zero", p).expect("symlink"),
                "not a regular file (a character device), through a symlink",
            ),
            (
                "folder",
                |p| std::fs::create_dir(p).expect("mkdir"),
                "not a regular file (a folder)",
            ),
            (
                "sparse",
                |p| {
                    let f = std::fs::File::create(p).expect("create");
                    f.set_len(7_000_000_000).expect("a sparse 7 GB file");
                },
                "7000000000 bytes, a checkpoint has at most",
            ),
        ];
        for (case, make, want) in cases {
            let dir = d.join(format!("{kind}-{case}"));
            std::fs::create_dir(&dir).expect("mkdir");
            std::fs::copy(crate::harness::root().join(config), dir.join("config.toml"))
                .expect("config");
            let ck = dir.join("checkpoint.bin");
            make(&ck);
            let o = resume_bounded(&dir);
            crate::harness::assert_bad_input(&o, &[&ck.display().to_string(), want]);
            assert!(!dir.join("result.json").exists());
            tried += 1;
        }
    }
    assert_eq!(tried, 8);
}

/// The labels of the checkpoints a run wrote (its debug log), in order.
fn checkpoints_written(o: &Output) -> Vec<String> {
    stderr(o)
        .lines()
        .filter(|l| l.contains("checkpoint written"))
        .map(|l| {
            let at = l.find("label=").expect("a label") + "label=".len();
            l[at..].split(" path=").next().expect("a label").to_string()
        })
        .collect()
}

/// `checkpoint.every = "N generations"` writes the first checkpoint after the first generation
/// and then one every N; a bad value is refused naming the key; the key does not enter the
/// config hash (the result is the same bytes as a run with the default).
#[test]
fn checkpoint_every_sets_the_pace_and_changes_no_result() {
    let d = temp_dir("single-every");
    let plain = reference(&d.join("plain"), 20, &[]);
    let dir = d.join("every");
    let o = cmd(&dir, 20, &["--set", "checkpoint.every=\"5 generations\""])
        .env("RIDEGA_LOG", "ridega=debug")
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", stderr(&o));
    let labels = checkpoints_written(&o);
    let want: Vec<String> = [0, 5, 10, 15]
        .iter()
        .map(|g| format!("generation {g}"))
        .collect();
    assert_eq!(labels, want, "{}", stderr(&o));
    let got = files(&dir);
    // config.toml differs by the [checkpoint] table; the results do not.
    assert_eq!(got[1..], plain[1..]);
    for bad in [
        "checkpoint.every=-1",
        "checkpoint.every=1e9",
        "checkpoint.every=\"0 generations\"",
        "checkpoint.every=\"5 minutes\"",
        "checkpoint.every=\"x generations\"",
    ] {
        let o = cmd(&d.join("bad"), 20, &["--set", bad])
            .output()
            .expect("runs");
        crate::harness::assert_bad_input(&o, &["checkpoint.every"]);
        assert!(!d.join("bad").exists(), "{bad}: the folder was left");
    }
}
