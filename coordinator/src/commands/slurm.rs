//! `ridega study --slurm-script FILE`: a study as a Slurm job array of shards plus a merge job
//! that depends on it (`afterok`). Slurm schedules; ridega only cuts the study into shards
//! (`--shard slurm`) and merges the runs (`--merge`).
//!
//! The script is one file with two roles. Run by a user (`bash FILE`), it submits itself as
//! the array (`sbatch --parsable FILE`: the `#SBATCH` lines apply) and then the merge job, and
//! prints both job ids. Run by Slurm as array task K, it runs shard K of the study. Its tasks
//! and the merge job work in the folder the script was written from, with the config and
//! study folder spelled as given, so the study is the same command as a local one (and its
//! study.json the same bytes); the script itself, the binary and the logs are named by absolute
//! paths, so it can be submitted from any folder of a node that sees the same file system.

use super::study::StudyArgs;
use crate::error::bad;
use crate::output::{check_output_path, emit, write_output};
use anyhow::Result;
use ridega::config::ValidConfig;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Most array tasks of one script (Slurm's default MaxArraySize is 1001).
pub const MAX_TASKS: usize = 1000;

/// `'text'` for a POSIX shell: every character as it is (`$`, backquotes, both quotes, white
/// space), a `'` as `'\''`.
fn quote(text: &str) -> String {
    format!("'{}'", text.replace('\'', r"'\''"))
}

/// `text` for a Slurm file name pattern (`--output`): `%` as `%%`, so that only the patterns
/// the script adds (`%a`) are replaced.
fn pattern(text: &str) -> String {
    text.replace('%', "%%")
}

/// A job name sbatch reads the same in an `#SBATCH` line and on a command line: the config
/// file's stem with every character but ASCII letters, digits, `.`, `_` and `-` made `_`, at
/// most 64 characters (the name only labels the jobs in squeue).
fn job_name(config: &Path) -> String {
    let stem = config
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "study".into());
    let safe: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-') {
                c
            } else {
                '_'
            }
        })
        .take(64)
        .collect();
    format!("ridega-{safe}")
}

/// A path the script names, as text: refused (bad input naming `what`) when it holds a line
/// break, which would end a comment line of the script, or is not UTF-8, which the script
/// cannot spell.
fn script_text<'a>(what: &str, p: &'a Path) -> Result<&'a str> {
    let text = p.to_str().ok_or_else(|| {
        bad(format!(
            "{what} {}: not UTF-8, which the Slurm script cannot spell",
            p.display()
        ))
    })?;
    if text.contains('\n') || text.contains('\r') {
        return Err(bad(format!(
            "{what} {text:?}: a path with a line break is refused (it would end a line of the Slurm script)"
        )));
    }
    Ok(text)
}

/// `p` made absolute against the working directory (not resolved: links stay as written).
fn absolute(p: &Path) -> Result<PathBuf> {
    Ok(if p.is_absolute() {
        p.to_path_buf()
    } else {
        std::env::current_dir()?.join(p)
    })
}

/// Writes the script of `a`'s study (config at `config`, `runs` runs of `base`).
pub fn write_script(
    a: &StudyArgs,
    script: &Path,
    config: &Path,
    runs: usize,
    base: &ValidConfig,
) -> Result<()> {
    let out = a
        .out
        .as_deref()
        .ok_or_else(|| bad("--slurm-script needs --out: the study folder every task writes"))?;
    let tasks = checked_tasks(a, runs)?;
    check_output_path("--slurm-script", script)?;
    let exe = std::env::current_exe()?;
    let cwd = std::env::current_dir()?;
    let script_abs = absolute(script)?;
    let logs = script_abs.with_extension("logs");
    let paths = Paths::new(config, out, &script_abs, &logs, &cwd, &exe)?;
    // Cores per task: the run's workers when it has islands on workers, else one rayon thread
    // per core the task is given (a task runs its shard's runs one after another).
    let cpus = base.islands().map(|i| i.workers).unwrap_or(0).max(1);
    let job = Job {
        a,
        paths: &paths,
        name: job_name(config),
        runs,
        tasks,
        cpus,
    };
    write_output("--slurm-script", script, job.text().as_bytes())?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(script, std::fs::Permissions::from_mode(0o755))?;
    }
    if !a.quiet {
        emit(&format!(
            "wrote {}: {tasks} array tasks of {runs} runs, {cpus} core(s) each; submit with `bash {}`\n",
            script.display(),
            script_abs.display()
        ))?;
    }
    Ok(())
}

/// The array's task count (`--tasks`, else one per run up to 100), with `--parallel` and
/// `--sbatch-opt` checked.
fn checked_tasks(a: &StudyArgs, runs: usize) -> Result<usize> {
    let tasks = a.tasks.unwrap_or(runs.min(100));
    if tasks == 0 || tasks > runs.min(MAX_TASKS) {
        return Err(bad(format!(
            "--tasks {tasks}: between 1 and min(--runs, {MAX_TASKS}) = {}",
            runs.min(MAX_TASKS)
        )));
    }
    if a.parallel == Some(0) {
        return Err(bad("--parallel 0: at least one task at a time"));
    }
    for o in &a.sbatch_opt {
        if !o.starts_with('-') || o.contains('\n') {
            return Err(bad(format!(
                "--sbatch-opt {o:?}: an sbatch option on one line, such as --partition=long"
            )));
        }
    }
    Ok(tasks)
}

/// The paths the script names, as text ([`script_text`]).
struct Paths<'a> {
    config: &'a str,
    out: &'a str,
    script: &'a str,
    logs: &'a str,
    cwd: &'a str,
    exe: &'a str,
}

impl<'a> Paths<'a> {
    fn new(
        config: &'a Path,
        out: &'a Path,
        script_abs: &'a Path,
        logs: &'a Path,
        cwd: &'a Path,
        exe: &'a Path,
    ) -> Result<Paths<'a>> {
        let config = script_text("--config", config)?;
        let out = script_text("--out", out)?;
        let script = script_text("--slurm-script", script_abs)?;
        let logs = script_text("--slurm-script", logs)?;
        if logs.contains('\\') {
            return Err(bad(format!(
                "--slurm-script {script:?}: a backslash in the path is refused (sbatch's --output takes a path with one literally and no longer fills in %a)"
            )));
        }
        Ok(Paths {
            config,
            out,
            script,
            logs,
            cwd: script_text("the working directory", cwd)?,
            exe: script_text("the ridega binary", exe)?,
        })
    }
}

/// What the script says: the study, its paths, the job's name and shape.
struct Job<'a> {
    a: &'a StudyArgs,
    paths: &'a Paths<'a>,
    name: String,
    runs: usize,
    tasks: usize,
    cpus: usize,
}

impl Job<'_> {
    /// The whole script.
    fn text(&self) -> String {
        let mut t = String::new();
        self.header(&mut t);
        self.submit(&mut t);
        let _ = writeln!(t, "cd {}", quote(self.paths.cwd));
        let _ = writeln!(t, "exec {}", self.shard_command());
        t
    }

    /// The comments and the `#SBATCH` lines.
    fn header(&self, t: &mut String) {
        let (a, p, runs, tasks, name) = (self.a, self.paths, self.runs, self.tasks, &self.name);
        let (config_s, out_s, cwd_s) = (p.config, p.out, p.cwd);
        let array = match a.parallel {
            Some(m) => format!("1-{tasks}%{m}"),
            None => format!("1-{tasks}"),
        };
        let _ = writeln!(t, "#!/usr/bin/env bash");
        // The comments name the paths as they are (a line break in one is refused above).
        let _ = writeln!(
            t,
            "# ridega {}: {runs} runs of {config_s} (seeds {}..={}) as a Slurm job array of {tasks} shards",
            ridega::build::VERSION,
            a.seed,
            a.seed + runs as u64 - 1
        );
        let _ = writeln!(
            t,
            "# (run k goes to shard (k - 1) mod {tasks} + 1), into {out_s} in {cwd_s}, then merged."
        );
        let _ = writeln!(
            t,
            "# Submit the array and the merge job: bash {}",
            quote(p.script)
        );
        let _ = writeln!(
            t,
            "# A failed or cancelled task ends the merge job too: submit the script again, finished runs are kept."
        );
        let _ = writeln!(
            t,
            "# The logs: {}/shard-<task>.out and merge.out (given to sbatch below).",
            p.logs
        );
        // sbatch reads these lines itself, by rules of its own: they hold no path, and the job
        // name only the characters [`job_name`] keeps.
        let _ = writeln!(t, "#SBATCH --job-name={name}");
        let _ = writeln!(t, "#SBATCH --array={array}");
        let _ = writeln!(t, "#SBATCH --ntasks=1");
        let _ = writeln!(t, "#SBATCH --cpus-per-task={}", self.cpus);
        let _ = writeln!(t, "#SBATCH --requeue");
        for o in &a.sbatch_opt {
            let _ = writeln!(t, "#SBATCH {o}");
        }
    }

    /// Run by a user (no task id): submit the array and the merge job after it, then stop.
    fn submit(&self, t: &mut String) {
        let (p, name, tasks) = (self.paths, &self.name, self.tasks);
        let merge = format!(
            "cd {} && exec {} study --merge --out={} --quiet",
            quote(p.cwd),
            quote(p.exe),
            quote(p.out)
        );
        let extra: String = self
            .a
            .sbatch_opt
            .iter()
            .map(|o| format!(" {}", quote(o)))
            .collect();
        let _ = writeln!(t, "set -euo pipefail");
        let _ = writeln!(t, "if [ -z \"${{SLURM_ARRAY_TASK_ID:-}}\" ]; then");
        let _ = writeln!(t, "    mkdir -p {}", quote(p.logs));
        let _ = writeln!(
            t,
            "    array=$(sbatch --parsable --output={} {})",
            quote(&format!("{}/shard-%a.out", pattern(p.logs))),
            quote(p.script)
        );
        let _ = writeln!(t, "    array=${{array%%;*}}");
        let _ = writeln!(
            t,
            "    merge=$(sbatch --parsable --job-name={} --dependency=afterok:\"$array\" --kill-on-invalid-dep=yes --ntasks=1 --cpus-per-task=1 --output={}{extra} --wrap {})",
            quote(&format!("{name}-merge")),
            quote(&format!("{}/merge.out", pattern(p.logs))),
            quote(&merge)
        );
        let _ = writeln!(t, "    merge=${{merge%%;*}}");
        let _ = writeln!(
            t,
            "    echo \"array job $array ({tasks} tasks), merge job $merge (after the array succeeds)\""
        );
        let _ = writeln!(t, "    exit 0");
        let _ = writeln!(t, "fi");
    }

    /// Run by Slurm as array task K: shard K of the study. Every value from the user or the
    /// file system is one shell word, quoted ([`quote`]), and joined to its option by `=` (so a
    /// value that starts with `-` stays a value).
    fn shard_command(&self) -> String {
        let (a, p) = (self.a, self.paths);
        let mut shard = format!(
            "{} study --config={} --runs {} --seed {} --out={} --shard slurm --quiet",
            quote(p.exe),
            quote(p.config),
            self.runs,
            a.seed,
            quote(p.out),
        );
        for s in &a.set {
            let _ = write!(shard, " --set={}", quote(s));
        }
        shard
    }
}
