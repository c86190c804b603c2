//! Studies as Slurm job arrays on a real one-node Slurm (Debian's packages), started for the
//! test under its own folder by `tests/slurm/cluster.sh` and stopped at the end. Without Slurm
//! the test says why and passes; with `RIDEGA_REQUIRE_SLURM=1` (set by `.ci/run`, which
//! installs the packages) a missing Slurm is a failure, so in CI it can pass only by running.
//!
//! One test, three cases on one cluster (a cluster takes a few seconds to start):
//! a 12-run paper study as 4 array tasks through the generated script, merged, byte-identical
//! to the local study; the same with a task cancelled mid-way (scancel) and the script
//! submitted again; an islands study (workers on every task) as an array.

use super::shard::assert_same_study;
use crate::harness::{ridega, root, stderr, stdout, temp_dir, PAPER, PAPER_ISLANDS};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// The first of `binaries` that `sh -c "<search>command -v B"` does not find, as a reason to
/// skip.
fn not_installed(binaries: &[&str], search: &str) -> Option<String> {
    for b in binaries {
        let found = Command::new("sh")
            .arg("-c")
            .arg(format!("{search}command -v {b}"))
            .output()
            .map(|o| o.status.success())
            .unwrap_or(false);
        if !found {
            return Some(format!(
                "`{b}` is not installed (tests/slurm/cluster.sh install)"
            ));
        }
    }
    None
}

/// Why this machine cannot run the test, if it cannot.
fn missing() -> Option<String> {
    if let Some(why) = not_installed(
        &[
            "sbatch",
            "squeue",
            "scancel",
            "slurmctld",
            "slurmd",
            "munged",
        ],
        "PATH=$PATH:/usr/sbin:/sbin ",
    ) {
        return Some(why);
    }
    let uid = crate::harness::uid();
    if uid != "0" {
        return Some("the one-node test cluster needs root (slurmd launches the jobs)".into());
    }
    None
}

/// A running test cluster; stopped when dropped.
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
}

impl Cluster {
    /// Starts a cluster in `dir`; `offset` keeps the ports of two clusters of one test
    /// process apart.
    fn start(dir: &Path, offset: u32) -> Cluster {
        // Ports of this test's own (never a system Slurm's 6817/6818).
        let port = 20000 + 2 * ((std::process::id() + offset) % 10000) as u16;
        let o = Command::new("bash")
            .arg(root().join("tests/slurm/cluster.sh"))
            .arg("start")
            .arg(dir)
            .env("RIDEGA_SLURMCTLD_PORT", port.to_string())
            .env("RIDEGA_SLURMD_PORT", (port + 1).to_string())
            .output()
            .expect("cluster.sh runs");
        assert!(
            o.status.success(),
            "the test cluster did not start:\n{}{}",
            stdout(&o),
            stderr(&o)
        );
        Cluster {
            dir: dir.to_path_buf(),
            conf: dir.join("slurm.conf"),
        }
    }

    fn cmd(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf);
        c
    }

    /// Runs a Slurm client command and returns its stdout.
    fn run(&self, program: &str, args: &[&str]) -> String {
        let o = self.cmd(program).args(args).output().expect("slurm client");
        assert!(o.status.success(), "{program} {args:?}: {}", stderr(&o));
        stdout(&o)
    }

    /// `bash SCRIPT`: submits the array and the merge job; returns their ids.
    fn submit(&self, script: &Path) -> (String, String) {
        let o = self.cmd("bash").arg(script).output().expect("bash");
        assert!(o.status.success(), "submit: {}{}", stdout(&o), stderr(&o));
        let text = stdout(&o);
        let id = |after: &str| -> String {
            text.split(after)
                .nth(1)
                .and_then(|t| t.split_whitespace().next())
                .unwrap_or_else(|| panic!("no {after:?} in {text:?}"))
                .to_string()
        };
        (id("array job "), id("merge job "))
    }

    /// The states of a job's elements still known to squeue (empty when it has left).
    fn states(&self, job: &str) -> Vec<String> {
        let o = self
            .cmd("squeue")
            .args(["-h", "-r", "-j", job, "-o", "%i %T"])
            .output()
            .expect("squeue");
        stdout(&o).lines().map(|l| l.trim().to_string()).collect()
    }

    /// Waits until `job` has left the queue.
    fn wait_gone(&self, job: &str, limit: Duration) {
        let t0 = Instant::now();
        while !self.states(job).is_empty() {
            assert!(
                t0.elapsed() < limit,
                "job {job} still queued after {limit:?}: {:?}\n{}",
                self.states(job),
                self.logs()
            );
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    fn logs(&self) -> String {
        ["slurmctld.log", "slurmd.log"]
            .iter()
            .map(|f| {
                let t = std::fs::read_to_string(self.dir.join("log").join(f))
                    .or_else(|_| std::fs::read_to_string(self.dir.join(f)))
                    .unwrap_or_default();
                let tail: Vec<&str> = t.lines().rev().take(15).collect();
                format!(
                    "--- {f}\n{}",
                    tail.into_iter().rev().collect::<Vec<_>>().join("\n")
                )
            })
            .collect::<Vec<_>>()
            .join("\n")
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = Command::new("bash")
            .arg(root().join("tests/slurm/cluster.sh"))
            .arg("stop")
            .arg(&self.dir)
            .output();
    }
}

fn study(args: &[&str], out: &Path) {
    let o = ridega()
        .arg("study")
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .expect("ridega runs");
    assert!(o.status.success(), "{}{}", stdout(&o), stderr(&o));
}

/// Writes the study's script: `tasks` array tasks, at most 2 at a time.
fn script(args: &[&str], out: &Path, file: &Path, tasks: usize) {
    let o = ridega()
        .arg("study")
        .args(args)
        .arg("--out")
        .arg(out)
        .arg("--slurm-script")
        .arg(file)
        .args(["--tasks", &tasks.to_string(), "--parallel", "2"])
        .output()
        .expect("ridega runs");
    assert!(o.status.success(), "{}{}", stdout(&o), stderr(&o));
}

/// Whether the test skips for `why` (Slurm is not there): a failure instead with
/// `RIDEGA_REQUIRE_SLURM=1`.
fn skipped(why: Option<String>) -> bool {
    let Some(why) = why else {
        return false;
    };
    assert!(
        std::env::var("RIDEGA_REQUIRE_SLURM").as_deref() != Ok("1"),
        "RIDEGA_REQUIRE_SLURM=1 but {why}"
    );
    eprintln!("skipped: {why}");
    true
}

#[test]
fn slow_studies_run_as_slurm_job_arrays_and_merge_to_the_local_bytes() {
    if skipped(missing()) {
        return;
    }
    let d = temp_dir("slurm");
    let cluster = Cluster::start(&d.join("cluster"), 0);
    let limit = Duration::from_secs(300);
    a_paper_study_as_an_array_is_the_local_study(&cluster, &d, limit);
    a_cancelled_task_submitted_again_gives_the_same_bytes(&cluster, &d, limit);
    an_islands_study_as_an_array_is_the_local_study(&cluster, &d, limit);
    drop(cluster);
}

/// 1. A 12-run paper study as 4 array tasks, merged, equals the local study.
fn a_paper_study_as_an_array_is_the_local_study(cluster: &Cluster, d: &Path, limit: Duration) {
    let paper = ["--config", PAPER, "--runs", "12", "--quiet"];
    let local = d.join("local");
    let t0 = Instant::now();
    study(&paper, &local);
    let local_s = t0.elapsed().as_secs_f64();
    let (arrayed, file) = (d.join("arrayed"), d.join("paper.sbatch"));
    script(&paper, &arrayed, &file, 4);
    let t0 = Instant::now();
    let (array, merge) = cluster.submit(&file);
    cluster.wait_gone(&merge, limit);
    let array_s = t0.elapsed().as_secs_f64();
    assert!(
        arrayed.join("summary.json").is_file(),
        "the merge job did not write the summary\n{}",
        cluster.logs()
    );
    assert_same_study(&local, &arrayed);
    eprintln!(
        "12-run paper study: local {local_s:.1} s, as a 4-task array (2 at a time) {array_s:.1} s (job {array})"
    );
}

/// 2. A task cancelled mid-way, the script submitted again: the same bytes.
fn a_cancelled_task_submitted_again_gives_the_same_bytes(
    cluster: &Cluster,
    d: &Path,
    limit: Duration,
) {
    let slow = [
        "--config",
        PAPER,
        "--runs",
        "12",
        "--quiet",
        "--set",
        "ga.window=0",
        "--set",
        "ga.max_generations=150",
    ];
    let local = d.join("local-slow");
    study(&slow, &local);
    let (arrayed, file) = (d.join("cancelled"), d.join("slow.sbatch"));
    script(&slow, &arrayed, &file, 4);
    let (array, merge) = cluster.submit(&file);
    let task = format!("{array}_2");
    let t0 = Instant::now();
    while !cluster.states(&task).iter().any(|s| s.ends_with("RUNNING")) {
        assert!(
            t0.elapsed() < limit,
            "task {task} never ran\n{}",
            cluster.logs()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    // Mid-way: its first run is under way.
    std::thread::sleep(Duration::from_millis(700));
    cluster.run("scancel", &[&task]);
    cluster.wait_gone(&array, limit);
    // The merge job can never start now (afterok): Slurm removes it (--kill-on-invalid-dep).
    cluster.wait_gone(&merge, limit);
    assert!(
        !arrayed.join("summary.json").exists(),
        "merged without task 2"
    );
    let (_, merge) = cluster.submit(&file);
    cluster.wait_gone(&merge, limit);
    assert!(
        arrayed.join("summary.json").is_file(),
        "the second merge did not run\n{}",
        cluster.logs()
    );
    assert_same_study(&local, &arrayed);
}

/// 3. An islands study, each task's runs on a worker process, as an array.
fn an_islands_study_as_an_array_is_the_local_study(cluster: &Cluster, d: &Path, limit: Duration) {
    let islands = [
        "--config",
        PAPER_ISLANDS,
        "--runs",
        "4",
        "--quiet",
        "--set",
        "islands.workers=1",
        "--set",
        "ga.max_generations=30",
    ];
    let local = d.join("local-islands");
    study(&islands, &local);
    let (arrayed, file) = (d.join("islands"), d.join("islands.sbatch"));
    script(&islands, &arrayed, &file, 2);
    let (_, merge) = cluster.submit(&file);
    cluster.wait_gone(&merge, limit);
    assert!(
        arrayed.join("summary.json").is_file(),
        "the islands merge did not run\n{}",
        cluster.logs()
    );
    assert_same_study(&local, &arrayed);
}

/// Why the Slurm island job cannot run here: `srun` or `scontrol` missing.
#[cfg(feature = "zenoh")]
fn srun_missing() -> Option<String> {
    not_installed(&["srun", "scontrol"], "")
}

/// `sbatch configs/slurm-islands.sbatch` of the run of `config` and `sets` into `out` (its log
/// `<d>/job.out`), the coordinator on a free port of this host.
#[cfg(feature = "zenoh")]
fn submit_island_job(
    cluster: &Cluster,
    d: &Path,
    config: &Path,
    out: &Path,
    sets: &[&str],
    worker: &Path,
) -> std::process::Output {
    // The coordinator's port: a free one of this host (bound, read and released).
    let zenoh_port = std::net::TcpListener::bind("0.0.0.0:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port();
    cluster
        .cmd("sbatch")
        .arg("--parsable")
        .arg("--ntasks=2")
        .arg("-o")
        .arg(d.join("job.out"))
        .arg(root().join("configs/slurm-islands.sbatch"))
        .arg(config)
        .arg(out)
        .args(sets)
        .env("RIDEGA", env!("CARGO_BIN_EXE_ridega"))
        .env("RIDEGA_WORKER", worker)
        .env("RIDEGA_PORT", zenoh_port.to_string())
        .env("RIDEGA_JOIN_TIMEOUT", "60")
        .current_dir(d)
        .output()
        .expect("sbatch")
}

/// The job's log `text`: a result in `out`, both workers joined, the coordinator exited 0, no
/// worker lost, the secret gone.
#[cfg(feature = "zenoh")]
fn assert_job_log(text: &str, out: &Path, cluster: &Cluster) {
    assert!(
        out.join("result.json").is_file(),
        "the job wrote no result:\n{text}\n{}",
        cluster.logs()
    );
    for k in 0..2 {
        assert!(
            text.contains(&format!("ridega: worker {k} joined")),
            "worker {k} did not join:\n{text}"
        );
    }
    assert!(
        text.contains("ridega-islands: the coordinator exited with 0"),
        "{text}"
    );
    assert!(!text.contains("lost"), "a worker was lost:\n{text}");
    assert!(!out.join("secret").exists(), "the secret outlived the run");
}

/// One island run as a Slurm job (`configs/slurm-islands.sbatch`): the coordinator in the batch
/// step with `islands.spawn = "external"`, two `ridega-worker --connect` tasks started by `srun`
/// on the allocation (one node here, 2 CPUs: `--ntasks=2`, the batch step holds none of them
/// against steps), the secret handed over as the coordinator's `<out>/secret` (mode 0600, a
/// shared file system). The result files must be byte-identical to the same run in one process.
#[cfg(feature = "zenoh")]
#[test]
fn an_island_run_with_srun_workers_over_zenoh_matches_the_local_bytes() {
    use crate::harness::{island_files, ISLAND_FILES};
    if skipped(missing().or_else(srun_missing)) {
        return;
    }
    let worker = crate::harness::worker_exe();
    assert!(
        worker.is_file(),
        "{} not found: build it with `cargo build --release -p ridega-worker --features zenoh`",
        worker.display()
    );
    let d = temp_dir("slurm-isl");
    let out = d.join("slurm");
    let log = d.join("job.out");
    // Ports of its own: another offset than the other test's cluster in this process.
    let cluster = Cluster::start(&d.join("cluster"), 5000);
    let config = root().join(PAPER_ISLANDS);
    // The islands tests' small case, run for 40 generations.
    let mut sets = crate::harness::SMALL.to_vec();
    sets.extend(["--set", "ga.max_generations=40"]);
    let local = d.join("local");
    let o = ridega()
        .args(["run", "--quiet", "--config"])
        .arg(&config)
        .arg("--out")
        .arg(&local)
        .args(&sets)
        .args(["--set", "islands.workers=0"])
        .output()
        .expect("ridega runs");
    assert!(o.status.success(), "{}", stderr(&o));

    let t0 = Instant::now();
    let o = submit_island_job(&cluster, &d, &config, &out, &sets, &worker);
    assert!(o.status.success(), "sbatch: {}{}", stdout(&o), stderr(&o));
    let job = stdout(&o).trim().to_string();
    cluster.wait_gone(&job, Duration::from_secs(300));
    let job_s = t0.elapsed().as_secs_f64();
    let text = std::fs::read_to_string(&log).unwrap_or_default();
    assert_job_log(&text, &out, &cluster);
    let timing: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("timing.json")).unwrap()).unwrap();
    assert_eq!(timing["transport"], "zenoh", "{timing}");
    assert_eq!(timing["workers_joined"], 2, "{timing}");
    let (a, b) = (island_files(&local), island_files(&out));
    for (i, f) in ISLAND_FILES.iter().enumerate() {
        assert!(
            a[i] == b[i],
            "{f} differs between the local run and the Slurm job"
        );
    }
    eprintln!("island run as a Slurm job (1 coordinator, 2 srun workers over Zenoh): {job_s:.1} s from sbatch to the end (job {job})");
    drop(cluster);
}
