//! `ridega study`: R seeded runs of one config, J at a time, resumable, summarised the way the
//! seed's Table III shows its four runs.
//!
//! Run k (1-based) uses seed S + k - 1, so two studies with the same S are paired run by run.
//! Each run is a full `ridega run` in its own child process writing `runs/<k>/`; a run counts
//! as finished when its `result.json` parses, carries that seed, and hashes to that run's
//! config. Started again with the same arguments, a study keeps finished runs, redoes the others
//! and ends with the same files as an uninterrupted one. Every summary file is computed from
//! the runs' result files alone (nothing time-dependent), in run order.

use crate::error::{bad, interrupted};
use crate::output::study::{load_runs, write_all, StudyInfo};
use crate::output::{emit, write_atomic, write_config, OutDir};
use crate::progress::Progress;
use anyhow::{Context, Result};
use clap::Args;
use ridega::config::ValidConfig;
use ridega::optimize::RunReport;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// `ridega study`.
#[derive(Debug, Args)]
pub struct StudyArgs {
    /// The TOML config file.
    #[arg(short = 'c', long, value_name = "FILE")]
    pub config: PathBuf,
    /// Number of runs R.
    #[arg(long, value_name = "R")]
    pub runs: usize,
    /// Base seed S: run k uses seed S + k - 1.
    #[arg(short = 's', long, default_value_t = 1, value_name = "S")]
    pub seed: u64,
    /// Study folder (default: a new folder under results/).
    #[arg(short = 'o', long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Runs at a time (default: cores / max(1, islands.workers)).
    #[arg(short = 'j', long, value_name = "J")]
    pub jobs: Option<usize>,
    /// Override a config key for every run (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// No progress bar and no summary.
    #[arg(short = 'q', long)]
    pub quiet: bool,
}

/// Most runs of one study (`--runs`).
pub const MAX_RUNS: usize = 100_000;

/// The environment variable that makes `ridega` die with the process whose pid it holds
/// ([`ridega::fabric::lifetime::die_with_parent`]): set by a study for its runs.
pub const DIE_WITH_PARENT: &str = "RIDEGA_DIE_WITH_PARENT";

/// Run k's seed.
pub fn run_seed(s: u64, k: usize) -> u64 {
    s.wrapping_add(k as u64 - 1)
}

/// Stops the runs in flight: SIGTERM to each run's process group (the run and its workers stop
/// at an epoch boundary), then SIGKILL to what is still there after 10 s.
fn stop_runs(running: &mut Vec<(usize, Child)>) {
    #[cfg(target_os = "linux")]
    for (_, c) in running.iter() {
        let pgid = nix::unistd::Pid::from_raw(c.id() as i32);
        let _ = nix::sys::signal::killpg(pgid, nix::sys::signal::Signal::SIGTERM);
    }
    let t0 = Instant::now();
    for (_, c) in running.iter_mut() {
        loop {
            match c.try_wait() {
                Ok(Some(_)) | Err(_) => break,
                Ok(None) if t0.elapsed() > Duration::from_secs(10) => {
                    let _ = c.kill();
                    let _ = c.wait();
                    break;
                }
                Ok(None) => std::thread::sleep(Duration::from_millis(20)),
            }
        }
    }
    running.clear();
}

/// Kills the runs in flight at once (a failed run ends the study).
fn kill_runs(running: &mut Vec<(usize, Child)>) {
    for (_, mut c) in running.drain(..) {
        let _ = c.kill();
        let _ = c.wait();
    }
}

/// The lock of a live study on its folder: an exclusive `flock` on `<dir>/study.lock`, held for
/// the study's life. The kernel drops it when the process dies, so the lock of a killed study
/// is simply taken over; the file goes when the study ends.
#[derive(Debug)]
struct StudyLock {
    path: PathBuf,
    file: std::fs::File,
}

impl StudyLock {
    fn take(dir: &Path) -> Result<StudyLock> {
        let path = dir.join("study.lock");
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .with_context(|| format!("cannot create {}", path.display()))?;
        match file.try_lock() {
            Ok(()) => Ok(StudyLock { path, file }),
            Err(std::fs::TryLockError::WouldBlock) => Err(bad(format!(
                "--out {}: another live study is running in this folder",
                dir.display()
            ))),
            Err(std::fs::TryLockError::Error(e)) => {
                Err(anyhow::Error::new(e).context(format!("cannot lock {}", path.display())))
            }
        }
    }
}

impl Drop for StudyLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
        let _ = self.file.unlock();
    }
}

/// Whether run k's folder holds a finished run of this study.
fn finished(dir: &Path, seed: u64, hash: &str) -> bool {
    let Ok(text) = std::fs::read_to_string(dir.join("result.json")) else {
        return false;
    };
    let Ok(r) = serde_json::from_str::<RunReport>(&text) else {
        return false;
    };
    r.seed == seed && r.config_hash == hash && dir.join("generations.csv").is_file()
}

fn cores() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// Worker processes per run (at least one: the run itself).
fn per_run(cfg: &ValidConfig) -> usize {
    cfg.islands.as_ref().map(|i| i.workers).unwrap_or(0).max(1)
}

/// The flags that need no config.
fn check(a: &StudyArgs) -> Result<()> {
    if a.runs == 0 {
        return Err(bad("--runs 0: at least one run"));
    }
    if a.jobs == Some(0) {
        return Err(bad("--jobs 0: at least one"));
    }
    if a.runs > MAX_RUNS {
        return Err(bad(format!("--runs {}: at most {MAX_RUNS}", a.runs)));
    }
    if a.seed.checked_add(a.runs as u64 - 1).is_none() {
        return Err(bad(format!(
            "--seed {} --runs {}: run {} would need seed S + R - 1 above {} (the u64 range)",
            a.seed,
            a.runs,
            a.runs,
            u64::MAX
        )));
    }
    Ok(())
}

/// The first free `results/study-<stem>-seed<S>-<k>`.
fn default_dir(a: &StudyArgs) -> PathBuf {
    let stem = a
        .config
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "study".into());
    let mut k = 1;
    loop {
        let p = Path::new("results").join(format!("study-{stem}-seed{}-{k}", a.seed));
        if !p.exists() {
            return p;
        }
        k += 1;
    }
}

/// The study.json to write: the folder's own when it holds the same study (it keeps the
/// spelling it was started with), `info` for a new study; bad input for a folder holding
/// another study or other files.
fn same_study(dir: &Path, info: StudyInfo) -> Result<StudyInfo> {
    let info_path = dir.join("study.json");
    if info_path.is_file() {
        let old: StudyInfo = serde_json::from_str(&std::fs::read_to_string(&info_path)?)
            .map_err(|e| bad(format!("{}: {e}", info_path.display())))?;
        // The config file may be named another way (another working directory, an absolute
        // path): the study is the same when everything else is, its hash included.
        let same = StudyInfo {
            config: old.config.clone(),
            ..info.clone()
        } == old;
        if !same {
            return Err(bad(format!(
                "--out {}: holds a study with other arguments (config hash {}, {} runs, seed {}); use another folder",
                dir.display(),
                old.config_hash,
                old.runs,
                old.seed
            )));
        }
        return Ok(old);
    }
    if dir.is_dir() && std::fs::read_dir(dir)?.next().is_some() {
        return Err(bad(format!(
            "--out {}: the folder is not empty and holds no study",
            dir.display()
        )));
    }
    if dir.is_file() {
        return Err(bad(format!(
            "--out {}: is a file, not a folder",
            dir.display()
        )));
    }
    Ok(info)
}

/// Runs `study`.
pub fn study(a: &StudyArgs) -> Result<()> {
    check(a)?;
    let base = ValidConfig::load(&a.config, &a.set)?;
    base.encoding()?;
    let seeds: Vec<u64> = (1..=a.runs).map(|k| run_seed(a.seed, k)).collect();
    let mut hashless = base.config().clone();
    hashless.seed = 0;
    let info = StudyInfo {
        version: ridega::VERSION.to_string(),
        config: a.config.display().to_string(),
        config_hash: hashless.content_hash()?,
        sets: a.set.clone(),
        runs: a.runs,
        seed: a.seed,
        seeds: seeds.clone(),
        seed_rule: "run k (1-based) uses seed S + k - 1".into(),
    };
    let dir = a.out.clone().unwrap_or_else(|| default_dir(a));
    let info = same_study(&dir, info)?;
    // Created and probed before any work; undone if no run finishes.
    let mut out_dir = OutDir::prepare("--out", &dir)?;
    // One live study per folder (dropped before `out_dir`, declared after it).
    let _lock = StudyLock::take(&dir)?;
    // SIGINT and SIGTERM are captured from here on: the loop below stops the runs cleanly.
    let _ = ridega::fabric::termination_requested();
    std::fs::create_dir_all(dir.join("runs"))
        .with_context(|| format!("cannot create {}", dir.display()))?;
    write_atomic(
        &dir.join("study.json"),
        format!("{}\n", serde_json::to_string_pretty(&info)?).as_bytes(),
    )?;
    // The resolved base config every run reads (its seed is overridden per run), with the
    // profiles it reads copied into the study folder.
    write_config(&dir, &base)?;
    let jobs = a
        .jobs
        .unwrap_or_else(|| (cores() / per_run(&base)).max(1))
        .min(a.runs);
    let mut todo: Vec<usize> = Vec::with_capacity(a.runs);
    for k in 1..=a.runs {
        let mut c = base.config().clone();
        c.seed = seeds[k - 1];
        if !finished(
            &dir.join("runs").join(k.to_string()),
            seeds[k - 1],
            &c.content_hash()?,
        ) {
            todo.push(k);
        }
    }
    let t0 = Instant::now();
    let runner = Runner {
        dir: &dir,
        seeds: &seeds,
        jobs,
        threads: (cores() / (jobs * per_run(&base))).max(1),
        exe: std::env::current_exe()?,
        progress: Progress::runs(a.runs, a.quiet),
    };
    runner.run_all(&todo, &mut out_dir)?;
    let runs = load_runs(&dir)?;
    let files = write_all(&dir, &runs)?;
    out_dir.keep();
    if !a.quiet {
        let mut s = format!(
            "ridega study: {} runs of {} (seeds {}..={}) -> {} in {:.1} s ({} run now, {} at a time)\n",
            a.runs,
            a.config.display(),
            seeds[0],
            seeds[seeds.len() - 1],
            dir.display(),
            t0.elapsed().as_secs_f64(),
            todo.len(),
            jobs
        );
        let _ = writeln!(s, "files: {}", files.join(", "));
        s.push_str(&std::fs::read_to_string(dir.join("table.md")).unwrap_or_default());
        emit(&s)?;
    }
    Ok(())
}

/// Runs a study's runs, `jobs` at a time, each a `ridega run` child process.
struct Runner<'a> {
    dir: &'a Path,
    seeds: &'a [u64],
    jobs: usize,
    /// Rayon threads per run.
    threads: usize,
    exe: PathBuf,
    progress: Progress,
}

impl Runner<'_> {
    /// Starts run k in a process group of its own (with its workers), so that the study alone
    /// decides when it stops (a Ctrl-C at the terminal reaches the study, which stops the
    /// runs), and dying with the study if the study is killed.
    fn spawn(&self, k: usize) -> Result<Child> {
        let run_dir = self.dir.join("runs").join(k.to_string());
        let _ = std::fs::remove_dir_all(&run_dir);
        let mut cmd = Command::new(&self.exe);
        std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
        tracing::debug!(run = k, seed = self.seeds[k - 1], "starting a run");
        cmd.env(DIE_WITH_PARENT, std::process::id().to_string())
            .arg("run")
            .arg("--config")
            .arg(self.dir.join("config.toml"))
            .arg("--seed")
            .arg(self.seeds[k - 1].to_string())
            .arg("--out")
            .arg(&run_dir)
            .arg("--quiet")
            .env("RAYON_NUM_THREADS", self.threads.to_string())
            .env_remove("RIDEGA_FAULT_STUDY_STOP_AFTER")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .with_context(|| format!("cannot start run {k}"))
    }

    /// Runs every run of `todo`; the first finished run keeps the study folder.
    fn run_all(&self, todo: &[usize], out_dir: &mut OutDir) -> Result<()> {
        let stop_after: Option<usize> =
            ridega::fault::hook("STUDY_STOP_AFTER").and_then(|v| v.parse().ok());
        let runs = self.seeds.len();
        let mut running: Vec<(usize, Child)> = Vec::new();
        let mut next = 0;
        let mut done = runs - todo.len();
        let mut completed_now = 0;
        self.progress.set(done, String::new());
        while next < todo.len() || !running.is_empty() {
            while running.len() < self.jobs && next < todo.len() {
                running.push((todo[next], self.spawn(todo[next])?));
                next += 1;
            }
            std::thread::sleep(Duration::from_millis(20));
            if ridega::fabric::termination_requested() {
                stop_runs(&mut running);
                self.progress.finish();
                return Err(interrupted(format!(
                    "study {} stopped by a signal with {done} of {runs} runs finished; run the same command again to continue",
                    self.dir.display()
                )));
            }
            let mut i = 0;
            while i < running.len() {
                let Some(status) = running[i].1.try_wait()? else {
                    i += 1;
                    continue;
                };
                let (k, child) = running.swap_remove(i);
                let out = child.wait_with_output()?;
                if !status.success() {
                    kill_runs(&mut running);
                    self.progress.finish();
                    anyhow::bail!(
                        "run {k} (seed {}) failed ({status}): {}",
                        self.seeds[k - 1],
                        String::from_utf8_lossy(&out.stderr).trim()
                    );
                }
                done += 1;
                completed_now += 1;
                out_dir.keep();
                self.progress.set(done, String::new());
                if stop_after == Some(completed_now) {
                    // Fault injection for the resume test: stop abruptly, runs in flight killed.
                    kill_runs(&mut running);
                    std::process::exit(137);
                }
            }
        }
        self.progress.finish();
        Ok(())
    }
}
