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
use crate::output::study::{best_line, load_runs, write_all, StudyInfo};
use crate::output::{
    emit, held_message, write_atomic, write_config, FolderLock, Hold, OutDir, LOCK,
};
use crate::progress::Progress;
use crate::text::count;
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
    #[arg(
        short = 'c',
        long,
        value_name = "FILE",
        required_unless_present = "merge"
    )]
    pub config: Option<PathBuf>,
    /// Number of runs R.
    #[arg(long, value_name = "R", required_unless_present = "merge")]
    pub runs: Option<usize>,
    /// Base seed S: run k uses seed S + k - 1.
    #[arg(short = 's', long, default_value_t = 1, value_name = "S")]
    pub seed: u64,
    /// Study folder (default: a new folder under results/; required with --shard, --merge and
    /// --slurm-script).
    #[arg(short = 'o', long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Runs at a time (default: cores / max(1, islands.workers); cores = SLURM_CPUS_PER_TASK
    /// when set).
    #[arg(short = 'j', long, value_name = "J")]
    pub jobs: Option<usize>,
    /// Override a config key for every run (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// No progress bar and no summary.
    #[arg(short = 'q', long)]
    pub quiet: bool,
    /// Run only shard I of N (`I/N`, 1 <= I <= N): the runs k with (k - 1) mod N = I - 1, into
    /// `<out>/runs/<k>/`; no summary (see --merge). `slurm`: I and N from
    /// SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN + 1 and SLURM_ARRAY_TASK_COUNT.
    #[arg(long, value_name = "I/N|slurm", conflicts_with_all = ["merge", "slurm_script"])]
    pub shard: Option<String>,
    /// Assemble the summary files of the study in --out from the runs present, computing
    /// nothing; exit 1 listing the runs that are missing or invalid.
    #[arg(long, conflicts_with_all = ["config", "runs", "set", "jobs", "slurm_script"])]
    pub merge: bool,
    /// Write an sbatch script that runs the study as a Slurm job array of --tasks shards and
    /// merges it; `bash FILE` submits both and prints the job ids.
    #[arg(long, value_name = "FILE")]
    pub slurm_script: Option<PathBuf>,
    /// Array tasks (shards) of --slurm-script (default: min(R, 100)).
    #[arg(long, value_name = "N", requires = "slurm_script")]
    pub tasks: Option<usize>,
    /// At most this many array tasks at a time (`--array=1-N%M`; default: no limit).
    #[arg(long, value_name = "M", requires = "slurm_script")]
    pub parallel: Option<usize>,
    /// An extra `#SBATCH` option for the array and the merge job (repeatable), e.g.
    /// `--sbatch-opt=--partition=long`.
    #[arg(
        long,
        value_name = "OPT",
        requires = "slurm_script",
        allow_hyphen_values = true
    )]
    pub sbatch_opt: Vec<String>,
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

/// The lock file of shard I of N, which each shard holds exclusively beside the folder's shared
/// lock: a second instance of the shard is refused, and so is a shard of another N while one is
/// live.
fn shard_lock_name(s: Shard) -> String {
    format!("study-shard-{}-of-{}.lock", s.index, s.count)
}

/// The shard `name` is the lock file of (`study-shard-I-of-N.lock`).
fn shard_of_lock(name: &str) -> Option<Shard> {
    let rest = name.strip_prefix("study-shard-")?.strip_suffix(".lock")?;
    let (i, n) = rest.split_once("-of-")?;
    Some(Shard {
        index: i.parse().ok()?,
        count: n.parse().ok()?,
    })
}

/// The live shards of the study in `dir` (those whose lock a live process holds) among those
/// `asked` accepts. A shard never asks about its own lock: on a network file system, where
/// `flock` is a POSIX lock, closing any descriptor of the file would release it.
fn live_shards(dir: &Path, asked: impl Fn(Shard) -> bool) -> Vec<Shard> {
    let mut v: Vec<Shard> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .filter_map(|e| {
            let e = e.ok()?;
            let s = shard_of_lock(&e.file_name().to_string_lossy()).filter(|&s| asked(s))?;
            FolderLock::held(&e.path()).then_some(s)
        })
        .collect();
    v.sort_by_key(|s| (s.count, s.index));
    v
}

/// Why a study cannot take its folder: the shards that hold it, or another live study or run.
fn busy(dir: &Path, shard: Option<Shard>) -> String {
    let live = live_shards(dir, |_| shard.is_none());
    match (shard, live.first()) {
        (None, Some(s)) => format!(
            "--out {}: shard {}/{} of a study is running in this folder (--shard); a full study cannot run beside its shards, wait for them to end",
            dir.display(),
            s.index,
            s.count
        ),
        (Some(s), _) => format!(
            "--out {}: another live study or run holds this folder ({LOCK}); --shard {}/{} runs only beside the other shards of its study",
            dir.display(),
            s.index,
            s.count
        ),
        (None, None) => held_message("--out", dir),
    }
}

/// Shard I of N's own lock, taken after the folder's shared lock: refused while another
/// instance of the shard, or a shard of another N, is live. Every shard takes its own lock
/// before it looks for the others', so of two shards of different N started together at least
/// one sees the other.
fn take_shard(dir: &Path, s: Shard) -> Result<FolderLock> {
    let path = dir.join(shard_lock_name(s));
    let lock = FolderLock::try_file(&path, Hold::Exclusive)
        .map_err(|e| {
            bad(format!(
                "--out {}: cannot write into the folder: {e}",
                dir.display()
            ))
        })?
        .ok_or_else(|| {
            bad(format!(
                "--out {}: shard {}/{} of this study is already running",
                dir.display(),
                s.index,
                s.count
            ))
        })?;
    if let Some(o) = live_shards(dir, |o| o.count != s.count).first() {
        return Err(bad(format!(
            "--shard {}/{}: shard {}/{} of this study is running in --out {}; a study is cut into one number of shards",
            s.index,
            s.count,
            o.index,
            o.count,
            dir.display()
        )));
    }
    Ok(lock)
}

/// Whether run k's folder holds a finished run of this study.
fn finished(dir: &Path, seed: u64, hash: &str) -> bool {
    let Ok(text) =
        ridega::files::read_regular_text(&dir.join("result.json"), ridega::files::MAX_RESULT_BYTES)
    else {
        return false;
    };
    let Ok(r) = serde_json::from_str::<RunReport>(&text) else {
        return false;
    };
    r.seed == seed && r.config_hash == hash && dir.join("generations.csv").is_file()
}

/// Worker processes per run (at least one: the run itself).
fn per_run(cfg: &ValidConfig) -> usize {
    cfg.islands().map(|i| i.workers).unwrap_or(0).max(1)
}

/// The flags that need no config.
fn check(runs: usize, a: &StudyArgs) -> Result<()> {
    if runs == 0 {
        return Err(bad("--runs 0: at least one run"));
    }
    if a.jobs == Some(0) {
        return Err(bad("--jobs 0: at least one"));
    }
    if let Some(j) = a.jobs {
        ridega::threads::check(&format!("--jobs {j}"), j).map_err(|e| bad(e.to_string()))?;
    }
    cores()?;
    if runs > MAX_RUNS {
        return Err(bad(format!("--runs {runs}: at most {MAX_RUNS}")));
    }
    if a.seed.checked_add(runs as u64 - 1).is_none() {
        return Err(bad(format!(
            "--seed {} --runs {runs}: run {runs} would need seed S + R - 1 above {} (the u64 range)",
            a.seed,
            u64::MAX
        )));
    }
    Ok(())
}

/// The first free `results/study-<stem>-seed<S>-<k>`.
fn default_dir(config: &Path, seed: u64) -> PathBuf {
    let stem = config
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "study".into());
    let mut k = 1;
    loop {
        let p = Path::new("results").join(format!("study-{stem}-seed{seed}-{k}"));
        if !p.exists() {
            return p;
        }
        k += 1;
    }
}

/// What a study folder may hold before its study.json exists, while the shards of one study
/// start together: the study's own entries, being written by another shard.
fn own_entry(name: &str) -> bool {
    matches!(
        name,
        "runs" | "config.toml" | "profiles" | "study.lock" | LOCK
    ) || name.starts_with(".ridega-probe-")
        || (name.starts_with("study-shard-") && name.ends_with(".lock"))
        || (name.starts_with('.') && name.contains(".tmp-"))
}

/// The study.json to write: the folder's own when it holds the same study (it keeps the
/// spelling it was started with, and a shard adds its N when the study has none), `info` for a
/// new study; bad input for a folder holding another study, a study cut into another number
/// of shards than `shard`'s, or other files. With `shard`, other shards of the study may be
/// creating the folder.
fn same_study(dir: &Path, info: StudyInfo, shard: Option<Shard>) -> Result<StudyInfo> {
    let info_path = dir.join("study.json");
    if info_path.is_file() {
        let old: StudyInfo = serde_json::from_str(&ridega::files::read_regular_text(
            &info_path,
            ridega::files::MAX_RESULT_BYTES,
        )?)
        .map_err(|e| bad(format!("{}: {e}", info_path.display())))?;
        // The config file may be named another way (another working directory, an absolute
        // path): the study is the same when everything else is, its hash included.
        let same = StudyInfo {
            config: old.config.clone(),
            shards: old.shards,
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
        return match (shard, old.shards) {
            (Some(s), Some(n)) if n != s.count => Err(bad(format!(
                "--shard {}/{}: the study in --out {} is cut into {n} shards (study.json: shards = {n}); use --shard I/{n}",
                s.index,
                s.count,
                dir.display()
            ))),
            (Some(s), None) => Ok(StudyInfo {
                shards: Some(s.count),
                ..old
            }),
            _ => Ok(old),
        };
    }
    if dir.is_file() {
        return Err(bad(format!(
            "--out {}: is a file, not a folder",
            dir.display()
        )));
    }
    if dir.is_dir() {
        let foreign = std::fs::read_dir(dir)?
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .any(|n| n != LOCK && !(shard.is_some() && own_entry(&n)));
        if foreign {
            return Err(bad(format!(
                "--out {}: the folder is not empty and holds no study",
                dir.display()
            )));
        }
    }
    Ok(StudyInfo {
        shards: shard.map(|s| s.count),
        ..info
    })
}

/// The cores a study may use: SLURM_CPUS_PER_TASK inside a Slurm job (bounded as
/// `ridega::threads` says), else the machine's.
fn cores() -> Result<usize> {
    Ok(ridega::threads::from_env(ridega::threads::SLURM_ENV)
        .map_err(|e| bad(e.to_string()))?
        .unwrap_or_else(ridega::threads::cores))
}

/// A study's arguments resolved against its config: what every mode shares.
struct Plan {
    config: PathBuf,
    runs: usize,
    base: ValidConfig,
    info: StudyInfo,
    seeds: Vec<u64>,
}

impl Plan {
    fn new(a: &StudyArgs) -> Result<Plan> {
        let (Some(config), Some(runs)) = (a.config.clone(), a.runs) else {
            return Err(bad("--config and --runs are required"));
        };
        check(runs, a)?;
        let base = crate::args::load_config("--config", &config, &a.set)?;
        base.encoding()?;
        let seeds: Vec<u64> = (1..=runs).map(|k| run_seed(a.seed, k)).collect();
        let mut hashless = base.config().clone();
        hashless.seed = 0;
        let info = StudyInfo {
            version: ridega::build::VERSION.to_string(),
            config: config.display().to_string(),
            config_hash: hashless.content_hash()?,
            sets: a.set.clone(),
            runs,
            seed: a.seed,
            seeds: seeds.clone(),
            seed_rule: "run k (1-based) uses seed S + k - 1".into(),
            shards: None,
        };
        Ok(Plan {
            config,
            runs,
            base,
            info,
            seeds,
        })
    }

    /// The runs of `shard` (all without one) whose folder holds no finished run.
    fn todo(&self, dir: &Path, shard: Option<Shard>) -> Result<Vec<usize>> {
        let mut todo = Vec::new();
        for k in (1..=self.runs).filter(|&k| shard.is_none_or(|s| s.owns(k))) {
            let mut c = self.base.config().clone();
            c.seed = self.seeds[k - 1];
            if !finished(
                &dir.join("runs").join(k.to_string()),
                self.seeds[k - 1],
                &c.content_hash()?,
            ) {
                todo.push(k);
            }
        }
        Ok(todo)
    }
}

/// Runs `study`: the whole study, one shard of it, its merge, or its Slurm script.
pub fn study(a: &StudyArgs) -> Result<()> {
    if a.merge {
        return merge(a);
    }
    let shard = a.shard.as_deref().map(Shard::parse).transpose()?;
    let plan = Plan::new(a)?;
    if let Some(script) = &a.slurm_script {
        return super::slurm::write_script(a, script, &plan.config, plan.runs, &plan.base);
    }
    if shard.is_some() && a.out.is_none() {
        return Err(bad(
            "--shard needs --out: every shard of a study writes the same study folder",
        ));
    }
    let dir = a
        .out
        .clone()
        .unwrap_or_else(|| default_dir(&plan.config, a.seed));
    // Refused early, before anything is created; checked again under the lock.
    same_study(&dir, plan.info.clone(), shard)?;
    // Created, locked and probed before any work: a full study holds its folder alone, a shard
    // beside the other shards of its study. Undone if no run finishes (a shard keeps the folder
    // once its checks pass: the other shards of the study write into it).
    let hold = if shard.is_some() {
        Hold::Shared
    } else {
        Hold::Exclusive
    };
    let mut out_dir = OutDir::prepare_as("--out", &dir, hold, &|| busy(&dir, shard))?;
    // One live instance of each shard, and shards of one N (dropped before `out_dir`).
    let _shard_lock = shard.map(|s| take_shard(&dir, s)).transpose()?;
    let info = same_study(&dir, plan.info.clone(), shard)?;
    if shard.is_some() {
        out_dir.keep();
    }
    // SIGINT and SIGTERM are captured from here on: the loop below stops the runs cleanly.
    let _ = ridega::fabric::signal::termination_requested();
    std::fs::create_dir_all(dir.join("runs"))
        .with_context(|| format!("cannot create {}", dir.display()))?;
    write_atomic(
        &dir.join("study.json"),
        format!("{}\n", serde_json::to_string_pretty(&info)?).as_bytes(),
    )?;
    // The resolved base config every run reads (its seed is overridden per run), with the
    // profiles it reads copied into the study folder.
    write_config(&dir, &plan.base)?;
    let todo = plan.todo(&dir, shard)?;
    let mine = match shard {
        Some(s) => (1..=plan.runs).filter(|&k| s.owns(k)).count(),
        None => plan.runs,
    };
    let jobs = a
        .jobs
        .unwrap_or((cores()? / per_run(&plan.base)).max(1))
        .min(mine.max(1));
    let t0 = Instant::now();
    let runner = Runner {
        dir: &dir,
        seeds: &plan.seeds,
        jobs,
        threads: (cores()? / (jobs * per_run(&plan.base))).max(1),
        exe: std::env::current_exe()?,
        progress: Progress::runs(mine, a.quiet),
    };
    runner.run_all(&todo, mine, &mut out_dir)?;
    let done = Done {
        plan: &plan,
        dir: &dir,
        started: t0,
        now: todo.len(),
        jobs,
    };
    if let Some(s) = shard {
        if !a.quiet {
            emit(&done.shard_line(s, mine))?;
        }
        return Ok(());
    }
    let runs = load_runs(&dir)?;
    let files = write_all(&dir, &runs)?;
    out_dir.keep();
    if !a.quiet {
        emit(&done.study_summary(&files))?;
        emit(
            &best_line(&dir, &runs)
                .map(|b| format!("\n{b}"))
                .unwrap_or_default(),
        )?;
    }
    Ok(())
}

/// What a study (or a shard of it) did, for the line it prints at the end.
struct Done<'a> {
    plan: &'a Plan,
    dir: &'a Path,
    started: Instant,
    /// The runs run now (the others were finished before).
    now: usize,
    jobs: usize,
}

impl Done<'_> {
    /// The end of a shard: what it ran and how to merge.
    fn shard_line(&self, s: Shard, mine: usize) -> String {
        let (plan, dir) = (self.plan, self.dir);
        format!(
            "ridega study: shard {}/{} of {} runs of {} -> {} in {:.1} s ({} of its {} now, {} at a time); merge with `ridega study --merge --out {}`\n",
            s.index,
            s.count,
            plan.runs,
            plan.config.display(),
            dir.display(),
            self.started.elapsed().as_secs_f64(),
            self.now,
            count(mine, "run"),
            self.jobs,
            dir.display()
        )
    }

    /// The end of a whole study: what it ran, the files written and the table.
    fn study_summary(&self, files: &[String]) -> String {
        let (plan, dir) = (self.plan, self.dir);
        let mut s = format!(
            "ridega study: {} of {} (seeds {}..={}) -> {} in {:.1} s ({} now, {} at a time)\n",
            count(plan.runs, "run"),
            plan.config.display(),
            plan.seeds[0],
            plan.seeds[plan.seeds.len() - 1],
            dir.display(),
            self.started.elapsed().as_secs_f64(),
            count(self.now, "run"),
            self.jobs
        );
        let _ = writeln!(s, "files: {}", files.join(", "));
        s.push_str(&std::fs::read_to_string(dir.join("table.md")).unwrap_or_default());
        s
    }
}

/// One shard of a study: runs k with (k - 1) mod N = I - 1, so the N shards' sizes differ by at
/// most one and run k's shard never depends on anything but k and N.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// I, 1-based.
    pub index: usize,
    /// N.
    pub count: usize,
}

impl Shard {
    /// Whether run k (1-based) is this shard's.
    pub fn owns(self, k: usize) -> bool {
        (k - 1) % self.count == self.index - 1
    }

    /// `I/N` or `slurm` (from the array task's environment).
    fn parse(spec: &str) -> Result<Shard> {
        if spec == "slurm" {
            return Shard::from_slurm(|name| std::env::var(name).ok());
        }
        let parsed = spec.split_once('/').and_then(|(i, n)| {
            Some((
                i.trim().parse::<usize>().ok()?,
                n.trim().parse::<usize>().ok()?,
            ))
        });
        match parsed {
            Some((index, count)) if index >= 1 && index <= count => Ok(Shard { index, count }),
            Some((index, count)) => Err(bad(format!(
                "--shard {spec}: I = {index} must be between 1 and N = {count}"
            ))),
            None => Err(bad(format!(
                "--shard {spec}: expected I/N (two whole numbers, 1 <= I <= N) or `slurm`"
            ))),
        }
    }

    /// I = SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN + 1, N = SLURM_ARRAY_TASK_COUNT.
    fn from_slurm(var: impl Fn(&str) -> Option<String>) -> Result<Shard> {
        let get = |name: &str| -> Result<usize> {
            let v = var(name).ok_or_else(|| {
                bad(format!(
                    "--shard slurm: {name} is not set (not inside a Slurm job array task?)"
                ))
            })?;
            v.trim().parse().map_err(|_| {
                bad(format!(
                    "--shard slurm: {name} = {v:?} is not a whole number"
                ))
            })
        };
        let id = get("SLURM_ARRAY_TASK_ID")?;
        let min = get("SLURM_ARRAY_TASK_MIN")?;
        let count = get("SLURM_ARRAY_TASK_COUNT")?;
        if count == 0 || id < min || id - min >= count {
            return Err(bad(format!(
                "--shard slurm: SLURM_ARRAY_TASK_ID = {id} is not one of the {count} tasks from SLURM_ARRAY_TASK_MIN = {min} (an array --array=MIN-MAX without gaps or steps)"
            )));
        }
        if count == 1 && min > 1 {
            // `sbatch --array=K` by hand: the task cannot know the study's shard count, and
            // taking it for 1 would run every unfinished run beside the other shards.
            return Err(bad(format!(
                "--shard slurm: SLURM_ARRAY_TASK_COUNT = 1 with SLURM_ARRAY_TASK_MIN = {min}: a single task resubmitted by hand does not know the study's shard count; submit the whole script again (finished runs are kept) or use scontrol requeue"
            )));
        }
        Ok(Shard {
            index: id - min + 1,
            count,
        })
    }
}

/// `ridega study --merge --out DIR`: the summary files from the runs present, nothing computed.
fn merge(a: &StudyArgs) -> Result<()> {
    let dir = a
        .out
        .clone()
        .ok_or_else(|| bad("--merge needs --out (the study folder)"))?;
    // No study or shard may be writing the folder while its summary is written.
    let _held = FolderLock::hold("--out", &dir).map_err(|e| match live_shards(&dir, |_| true).first() {
        Some(s) => bad(format!(
            "--out {}: shard {}/{} of the study is running in this folder; merge once every shard has ended",
            dir.display(),
            s.index,
            s.count
        )),
        None => e,
    })?;
    let info_path = dir.join("study.json");
    let text = ridega::files::read_regular_text(&info_path, ridega::files::MAX_RESULT_BYTES)
        .map_err(|e| {
            bad(format!(
                "--out {}: not a study folder (no readable study.json: {e})",
                dir.display()
            ))
        })?;
    let info: StudyInfo = serde_json::from_str(&text)
        .map_err(|e| bad(format!("{}: not a study.json ({e})", info_path.display())))?;
    let base = ValidConfig::load(&dir.join("config.toml"), &[])?;
    let mut hashless = base.config().clone();
    hashless.seed = 0;
    if hashless.content_hash()? != info.config_hash || info.seeds.len() != info.runs {
        return Err(bad(format!(
            "--out {}: its config.toml does not hash to the study's config hash {} (not written by this study)",
            dir.display(),
            info.config_hash
        )));
    }
    let mut missing = Vec::new();
    for (k, &seed) in (1..=info.runs).zip(&info.seeds) {
        let mut c = base.config().clone();
        c.seed = seed;
        let run = dir.join("runs").join(k.to_string());
        if !finished(&run, seed, &c.content_hash()?) {
            let why = if run.join("result.json").is_file() {
                "invalid"
            } else {
                "missing"
            };
            missing.push(format!("{k} ({why})"));
        }
    }
    if !missing.is_empty() {
        anyhow::bail!(
            "study {}: {} of {} runs are missing or invalid, nothing written: runs {}; run the shards that own them again (a shard keeps its finished runs)",
            dir.display(),
            missing.len(),
            info.runs,
            missing.join(", ")
        );
    }
    let runs = load_runs(&dir)?;
    let files = write_all(&dir, &runs)?;
    if !a.quiet {
        let mut s = format!(
            "ridega study: merged {} runs of {} -> {}\n",
            info.runs,
            info.config,
            dir.display()
        );
        let _ = writeln!(s, "files: {}", files.join(", "));
        s.push_str(&std::fs::read_to_string(dir.join("table.md")).unwrap_or_default());
        s.push_str(
            &best_line(&dir, &runs)
                .map(|b| format!("\n{b}"))
                .unwrap_or_default(),
        );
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
    fn run_all(&self, todo: &[usize], runs: usize, out_dir: &mut OutDir) -> Result<()> {
        let stop_after: Option<usize> =
            ridega::fault::hook("STUDY_STOP_AFTER").and_then(|v| v.parse().ok());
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
            if ridega::fabric::signal::termination_requested() {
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
