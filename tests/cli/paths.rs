//! Paths as a hostile or careless user gives them.
//!
//! Output paths: a FIFO, a device node, a symbolic link (to a regular file, to a device, or
//! dangling) where `--trace`, `--plot`, `--comfort-plot`, `frf --plot`, `road generate --out`,
//! `man --out` or `--slurm-script` would write is refused (exit 2 naming the flag) and left as
//! it was; an unwritable folder is named by the flag, not by a temporary file. Input paths: a
//! config, a profile, a secret or Zenoh file, a study folder's files that are FIFOs, devices or
//! huge sparse files are refused before a byte is read. Every case runs the binary under a
//! 20 s limit ([`bounded`]), so a regression that blocks on a FIFO fails instead of hanging.
//!
//! The Slurm script: files named with `$(...)`, backquotes, both quotes, spaces and `%`, run
//! for real with `bash`, `sbatch` a stub on PATH that records its arguments; the array tasks and
//! the merge job then run the study itself from those arguments.
//!
//! Device nodes are made with `mknod` in the test's own folder (root only: without root those
//! cases are left out and the test says so); nothing here can write to the system's `/dev`.

use crate::harness::{
    assert_bad_input, ridega, root, stderr, stdout, temp_dir, uid, write_file, PAPER_ISLANDS, SMOKE,
};
use std::os::unix::fs::FileTypeExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Duration;

/// The longest any case may take before it counts as blocked.
const LIMIT: Duration = Duration::from_secs(20);

/// Runs `c` to its end, or kills it after [`LIMIT`] and fails naming `what`.
fn bounded(c: Command, what: &str) -> Output {
    crate::harness::output_within(c, LIMIT, &format!("{what} (blocked on its path?)"))
}

fn mkfifo(p: &Path) {
    let o = Command::new("mkfifo").arg(p).output().expect("mkfifo");
    assert!(o.status.success(), "mkfifo: {}", stderr(&o));
}

/// A character device node `major:minor` at `p` (root only); false when it cannot be made.
fn mknod(p: &Path, major: u32, minor: u32) -> bool {
    Command::new("mknod")
        .arg(p)
        .arg("c")
        .arg(major.to_string())
        .arg(minor.to_string())
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

/// A node of some kind at a path, and how to tell it is still there, unchanged.
#[derive(Clone, Copy, Debug)]
enum Node {
    Fifo,
    /// A copy of /dev/full (1:7) made in the test's folder.
    Device,
    /// A link to a regular file (which must keep its bytes).
    LinkToFile,
    /// A link to a device node made in the test's folder.
    LinkToDevice,
    /// A link to nothing.
    Dangling,
}

impl Node {
    const ALL: [Node; 5] = [
        Node::Fifo,
        Node::Device,
        Node::LinkToFile,
        Node::LinkToDevice,
        Node::Dangling,
    ];

    /// Makes the node at `p` (helpers beside it in `aside`); false when it needs root.
    fn make(self, p: &Path, aside: &Path) -> bool {
        std::fs::create_dir_all(aside).expect("aside folder");
        match self {
            Node::Fifo => mkfifo(p),
            Node::Device => return mknod(p, 1, 7),
            Node::LinkToFile => {
                std::fs::write(aside.join("target.txt"), b"keep me\n").expect("target");
                std::os::unix::fs::symlink(aside.join("target.txt"), p).expect("symlink");
            }
            Node::LinkToDevice => {
                if !mknod(&aside.join("full"), 1, 7) {
                    return false;
                }
                std::os::unix::fs::symlink(aside.join("full"), p).expect("symlink");
            }
            Node::Dangling => {
                std::os::unix::fs::symlink(aside.join("nothing"), p).expect("symlink");
            }
        }
        true
    }

    /// What the message calls it.
    fn word(self) -> &'static str {
        match self {
            Node::Fifo => "is a FIFO",
            Node::Device => "is a character device",
            _ => "is a symbolic link",
        }
    }

    /// Panics unless `p` is still this node (and a linked file still holds its bytes).
    fn assert_intact(self, p: &Path, aside: &Path, case: &str) {
        let t = p
            .symlink_metadata()
            .unwrap_or_else(|e| panic!("{case}: {} is gone: {e}", p.display()))
            .file_type();
        let ok = match self {
            Node::Fifo => t.is_fifo(),
            Node::Device => t.is_char_device(),
            Node::LinkToFile | Node::LinkToDevice | Node::Dangling => t.is_symlink(),
        };
        assert!(ok, "{case}: {} was replaced ({t:?})", p.display());
        if let Node::LinkToFile = self {
            assert_eq!(
                std::fs::read(aside.join("target.txt")).expect("target"),
                b"keep me\n",
                "{case}: the linked file was written"
            );
        }
        if let Node::LinkToDevice = self {
            assert!(
                aside
                    .join("full")
                    .symlink_metadata()
                    .expect("node")
                    .file_type()
                    .is_char_device(),
                "{case}: the linked device node was replaced"
            );
        }
    }
}

/// The commands that write a file a flag names: (flag, the arguments with the path last or
/// in place of `@`).
fn output_cases(d: &Path) -> Vec<(&'static str, Vec<String>)> {
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let smoke = ["--config", SMOKE];
    vec![
        (
            "--trace",
            s(&[&["simulate"][..], &smoke, &["--trace", "@"]].concat()),
        ),
        (
            "--plot",
            s(&[&["simulate"][..], &smoke, &["--plot", "@"]].concat()),
        ),
        (
            "--comfort-plot",
            s(&[&["simulate"][..], &smoke, &["--comfort-plot", "@"]].concat()),
        ),
        (
            "--plot",
            s(&[&["frf"][..], &smoke, &["--plot", "@"]].concat()),
        ),
        (
            "--out",
            s(&[
                "road", "generate", "--class", "A", "--length", "10", "--out", "@",
            ]),
        ),
        (
            "--slurm-script",
            s(&[
                &["study"][..],
                &smoke,
                &[
                    "--runs",
                    "2",
                    "--tasks",
                    "1",
                    "--slurm-script",
                    "@",
                    "--out",
                ],
                &[d.join("study").to_str().expect("utf-8")],
            ]
            .concat()),
        ),
    ]
}

fn with_path(args: &[String], p: &Path) -> Vec<std::ffi::OsString> {
    args.iter()
        .map(|a| {
            if a == "@" {
                p.as_os_str().to_owned()
            } else {
                a.into()
            }
        })
        .collect()
}

#[test]
fn output_paths_that_are_not_regular_files_are_refused_and_left_as_they_were() {
    let d = temp_dir("out-nodes");
    let (mut tried, mut refused, mut skipped) = (0, 0, 0);
    for (i, (flag, args)) in output_cases(&d).into_iter().enumerate() {
        for node in Node::ALL {
            let case = format!("{flag} of `{}` on {node:?}", args[0]);
            let dir = d.join(format!("c{i}-{node:?}"));
            std::fs::create_dir_all(&dir).expect("case folder");
            let p = dir.join("target.out");
            if !node.make(&p, &d.join(format!("aside{i}-{node:?}"))) {
                skipped += 1;
                continue;
            }
            tried += 1;
            let mut c = ridega();
            c.args(with_path(&args, &p));
            let o = bounded(c, &case);
            assert_bad_input(&o, &[flag, &p.display().to_string(), node.word()]);
            node.assert_intact(&p, &d.join(format!("aside{i}-{node:?}")), &case);
            // Nothing else was left in the folder (no temporary file, no probe).
            assert_eq!(
                crate::harness::dir_entries(&dir),
                ["target.out"],
                "{case}: left files behind"
            );
            assert!(!d.join("study").exists(), "{case}: made the study folder");
            refused += 1;
        }
    }
    // man --out DIR: a page's name held by a FIFO, a device or a link; nothing is written.
    for node in Node::ALL {
        let case = format!("man --out on {node:?}");
        let dir = d.join(format!("man-{node:?}"));
        std::fs::create_dir_all(&dir).expect("man folder");
        let p = dir.join("ridega-simulate.1");
        if !node.make(&p, &d.join(format!("aside-man-{node:?}"))) {
            skipped += 1;
            continue;
        }
        tried += 1;
        let mut c = ridega();
        c.args(["man", "--out"]).arg(&dir);
        let o = bounded(c, &case);
        assert_bad_input(&o, &["--out", &p.display().to_string(), node.word()]);
        node.assert_intact(&p, &d.join(format!("aside-man-{node:?}")), &case);
        assert_eq!(
            crate::harness::dir_entries(&dir),
            ["ridega-simulate.1"],
            "{case}: wrote pages before refusing"
        );
        refused += 1;
    }
    eprintln!(
        "output paths: {tried} non-regular targets tried, {refused} refused cleanly and left intact{}",
        if skipped > 0 {
            format!(" ({skipped} device-node cases left out: mknod needs root)")
        } else {
            String::new()
        }
    );
    assert_eq!(tried, refused);
    if uid() == "0" {
        assert_eq!(skipped, 0, "mknod failed as root");
    }
}

/// A folder no file can be created in: a 0555 folder of the test's own for a user other than
/// root; for root (who writes anywhere the mode forbids), /sys, where no file can be created.
fn unwritable_folder(d: &Path) -> PathBuf {
    let ro = d.join("read-only");
    std::fs::create_dir_all(&ro).expect("folder");
    let mut perms = std::fs::metadata(&ro).expect("meta").permissions();
    std::os::unix::fs::PermissionsExt::set_mode(&mut perms, 0o555);
    std::fs::set_permissions(&ro, perms).expect("chmod");
    for candidate in [ro, PathBuf::from("/sys")] {
        let probe = candidate.join(format!(".ridega-test-probe-{}", std::process::id()));
        match std::fs::File::create(&probe) {
            Ok(_) => {
                let _ = std::fs::remove_file(&probe);
            }
            Err(_) => return candidate,
        }
    }
    panic!("no folder here refuses a new file (neither a 0555 folder nor /sys)");
}

#[test]
fn an_unwritable_output_folder_is_bad_input_naming_the_flag() {
    let d = temp_dir("out-unwritable");
    let ro = unwritable_folder(&d);
    let mut cases: Vec<(&str, Vec<std::ffi::OsString>, PathBuf)> = Vec::new();
    for (flag, args) in output_cases(&d) {
        let p = ro.join("target.out");
        cases.push((flag, with_path(&args, &p), p));
    }
    cases.push((
        "--out",
        vec!["man".into(), "--out".into(), ro.clone().into()],
        ro.clone(),
    ));
    let n = cases.len();
    for (flag, args, p) in cases {
        let case = format!("{flag} in {}", ro.display());
        let mut c = ridega();
        c.args(&args);
        let o = bounded(c, &case);
        assert_bad_input(
            &o,
            &[flag, &p.display().to_string(), "cannot create a file"],
        );
        assert!(
            !stderr(&o).contains(".tmp-"),
            "{case}: names the temporary file: {}",
            stderr(&o)
        );
    }
    let mut perms = std::fs::metadata(d.join("read-only"))
        .expect("meta")
        .permissions();
    std::os::unix::fs::PermissionsExt::set_mode(&mut perms, 0o755);
    std::fs::set_permissions(d.join("read-only"), perms).expect("chmod back");
    eprintln!("unwritable output folders: {n} tried, {n} refused naming the flag");
}

/// A config with one profile scenario reading `path`.
fn profile_config(d: &Path, name: &str, path: &Path) -> PathBuf {
    write_file(
        d,
        name,
        &format!(
            "[[scenario]]\nname = \"site\"\nroad = \"profile\"\nspeed_kmh = 50.0\npath = \"{}\"\n",
            path.display()
        ),
    )
}

/// A refusal to check: what, the arguments, the words the one-line message must hold.
type NodeCase = (String, Vec<std::ffi::OsString>, Vec<String>);

/// Arguments as the command line takes them.
fn os(v: &[&dyn AsRef<std::ffi::OsStr>]) -> Vec<std::ffi::OsString> {
    v.iter().map(|x| x.as_ref().to_owned()).collect()
}

/// The files that are no regular file of a sane size, made in the test folder.
struct Nodes {
    fifo: PathBuf,
    zero_link: PathBuf,
    null_link: PathBuf,
    /// A device node of the test's own (`mknod` needs root), when it could be made.
    own_zero: Option<PathBuf>,
}

impl Nodes {
    fn make(d: &Path) -> Nodes {
        let fifo = d.join("in.fifo");
        mkfifo(&fifo);
        let zero_link = d.join("zero-link");
        std::os::unix::fs::symlink("/dev/zero", &zero_link).expect("symlink");
        let null_link = d.join("null-link");
        std::os::unix::fs::symlink("/dev/null", &null_link).expect("symlink");
        let own_zero = d.join("zero");
        let have_node = mknod(&own_zero, 1, 5);
        Nodes {
            fifo,
            zero_link,
            null_link,
            own_zero: have_node.then_some(own_zero),
        }
    }
}

/// Every command's `--config` of a FIFO, a device, a link to one and a 7 GiB sparse file.
fn config_cases(d: &Path, n: &Nodes) -> Vec<NodeCase> {
    let sparse = d.join("huge.toml");
    std::fs::File::create(&sparse)
        .and_then(|f| f.set_len(7 << 30))
        .expect("a 7 GiB sparse file");
    let mut configs: Vec<(&Path, &str)> = vec![
        (&n.fifo, "is a FIFO"),
        (Path::new("/dev/zero"), "is a character device"),
        (&n.zero_link, "is a character device"),
        (&sparse, "more than the 16.0 MiB"),
    ];
    if let Some(own) = &n.own_zero {
        configs.push((own, "is a character device"));
    }
    let mut cases = Vec::new();
    for (p, word) in &configs {
        for cmd in ["simulate", "run", "study", "frf", "sweep"] {
            let mut args = os(&[&cmd, &"--config", p]);
            if cmd == "study" {
                args.extend(os(&[&"--runs", &"2"]));
            }
            if cmd == "run" || cmd == "study" {
                args.extend(os(&[&"--out", &d.join("never")]));
            }
            cases.push((
                format!("{cmd} --config {}", p.display()),
                args,
                vec!["--config".into(), p.display().to_string(), (*word).into()],
            ));
        }
    }
    cases
}

/// Profiles: a scenario's `path`, and `road iri FILE`.
fn profile_cases(d: &Path, n: &Nodes) -> Vec<NodeCase> {
    let sparse_csv = d.join("huge.csv");
    std::fs::File::create(&sparse_csv)
        .and_then(|f| f.set_len(3 << 30))
        .expect("a 3 GiB sparse file");
    let mut profiles: Vec<(&Path, &str)> = vec![
        (&n.fifo, "is a FIFO"),
        (Path::new("/dev/null"), "is a character device"),
        (&n.null_link, "is a character device"),
        (Path::new("/dev/zero"), "is a character device"),
        (&sparse_csv, "more than the 2.0 GiB"),
    ];
    if let Some(own) = &n.own_zero {
        profiles.push((own, "is a character device"));
    }
    let mut cases = Vec::new();
    for (k, (p, word)) in profiles.iter().enumerate() {
        let cfg = profile_config(d, &format!("profile-{k}.toml"), p);
        cases.push((
            format!("a scenario path of {}", p.display()),
            os(&[&"simulate", &"--config", &cfg]),
            vec!["scenario[0].path".into(), (*word).into()],
        ));
        cases.push((
            format!("road iri {}", p.display()),
            os(&[&"road", &"iri", p]),
            vec![p.display().to_string(), (*word).into()],
        ));
    }
    cases
}

/// The islands' secret and Zenoh files, and a study folder whose study.json is a FIFO
/// (`--merge` and `compare` read it).
fn islands_and_study_cases(d: &Path, n: &Nodes) -> Vec<NodeCase> {
    let mut cases = Vec::new();
    for key in ["islands.secret_file", "islands.zenoh_config"] {
        for (p, word) in [
            (&n.fifo, "is a FIFO"),
            (&n.zero_link, "is a character device"),
        ] {
            cases.push((
                format!("{key} = {}", p.display()),
                os(&[
                    &"simulate",
                    &"--config",
                    &PAPER_ISLANDS,
                    &"--set",
                    &format!("{key}={}", p.display()),
                ]),
                vec![key.into(), (*word).into()],
            ));
        }
    }
    let study = d.join("study");
    std::fs::create_dir_all(&study).expect("study folder");
    mkfifo(&study.join("study.json"));
    cases.push((
        "study --merge on a FIFO study.json".into(),
        os(&[&"study", &"--merge", &"--out", &study]),
        vec!["--out".into(), "is a FIFO".into()],
    ));
    cases.push((
        "compare with a FIFO study.json".into(),
        os(&[&"compare", &study, &study]),
        vec![study.display().to_string(), "is a FIFO".into()],
    ));
    cases
}

#[test]
fn input_files_that_are_not_regular_or_too_large_are_refused_without_blocking() {
    let d = temp_dir("in-nodes");
    let nodes = Nodes::make(&d);
    let mut cases = config_cases(&d, &nodes);
    cases.extend(profile_cases(&d, &nodes));
    cases.extend(islands_and_study_cases(&d, &nodes));
    let have_node = nodes.own_zero.is_some();

    let n = cases.len();
    for (what, args, needles) in cases {
        let mut c = ridega();
        c.args(&args);
        let o = bounded(c, &what);
        let needles: Vec<&str> = needles.iter().map(String::as_str).collect();
        assert_bad_input(&o, &needles);
        assert!(
            !stderr(&o).contains("no such file"),
            "{what}: called no such file: {}",
            stderr(&o)
        );
    }
    assert!(!d.join("never").exists(), "a refused run made its folder");
    eprintln!(
        "input paths: {n} FIFOs, devices and sparse files tried, {n} refused cleanly within {LIMIT:?}{}",
        if have_node { "" } else { " (own device nodes left out: mknod needs root)" }
    );
}

/// The stub `sbatch`: records each call's arguments (NUL-separated) as `call-<n>` beside it
/// and answers as `sbatch --parsable` does, `<job id>;<cluster>`.
const SBATCH_STUB: &str = r#"#!/bin/bash
here=$(dirname -- "$0")
n=$(( $(cat "$here/count" 2>/dev/null || echo 0) + 1 ))
echo "$n" >"$here/count"
printf '%s\0' "$@" >"$here/call-$n"
echo "10$n;test"
"#;

fn calls(bin: &Path, n: usize) -> Vec<String> {
    let b = std::fs::read(bin.join(format!("call-{n}")))
        .unwrap_or_else(|e| panic!("sbatch call {n} not recorded: {e}"));
    let mut v: Vec<String> = String::from_utf8(b)
        .expect("utf-8")
        .split('\0')
        .map(str::to_string)
        .collect();
    assert_eq!(v.pop().as_deref(), Some(""), "NUL-terminated");
    v
}

/// Files and folders named `PWNED*` under `dir` (recursively): what an injected `touch` makes.
fn pwned(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).expect("list").flatten() {
        let p = e.path();
        if e.file_name().to_string_lossy().starts_with("PWNED") {
            out.push(p.clone());
        }
        if p.is_dir() && !p.is_symlink() {
            pwned(&p, out);
        }
    }
}

/// Writes the Slurm script of a hostile study from `cwd` and returns the output.
fn slurm_script(cwd: &Path, config: &str, out: &str, script: &str, extra: &[&str]) -> Output {
    let mut c = ridega();
    c.current_dir(cwd)
        .args(["study", "--config", config, "--runs", "2", "--out", out])
        .args(["--slurm-script", script, "--tasks", "2"])
        .args(extra);
    bounded(c, "study --slurm-script")
}

/// The folder `bin` with an executable `sbatch` stub in it.
fn install_sbatch_stub(bin: &Path) {
    std::fs::create_dir_all(bin).expect("bin");
    write_file(bin, "sbatch", SBATCH_STUB);
    let mut perms = std::fs::metadata(bin.join("sbatch"))
        .expect("stub")
        .permissions();
    std::os::unix::fs::PermissionsExt::set_mode(&mut perms, 0o755);
    std::fs::set_permissions(bin.join("sbatch"), perms).expect("chmod");
}

/// The job name's rule: `ridega-` and the config's stem, every character but
/// [A-Za-z0-9._-] made `_`, at most 64 of them.
fn job_name(config: &str) -> String {
    let job: String = config
        .trim_end_matches(".toml")
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._-".contains(c) {
                c
            } else {
                '_'
            }
        })
        .take(64)
        .collect();
    format!("ridega-{job}")
}

/// sbatch parses the #SBATCH lines by rules of its own: none holds a character of a name
/// except the user's own --sbatch-opt line (`comment`); the job is named `job`.
fn assert_sbatch_lines(text: &str, comment: &str, job: &str) {
    for line in text.lines().filter(|l| l.starts_with("#SBATCH")) {
        if line == format!("#SBATCH {comment}") {
            continue;
        }
        assert!(
            line.chars()
                .all(|c| c.is_ascii_alphanumeric() || " #=-_.%:/,".contains(c)),
            "an #SBATCH line with a character sbatch may read otherwise: {line:?}"
        );
    }
    assert!(
        text.contains(&format!("#SBATCH --job-name={job}\n")),
        "{text}"
    );
}

/// Submits the script in `d` as a user does, with the stub `sbatch` of `bin` first on `path`;
/// checks both sbatch calls and returns the merge job's `--wrap` command.
fn submit(d: &Path, bin: &Path, path: &str, script: &str, job: &str, comment: &str) -> String {
    let script_path = d.join(script);
    let mut c = Command::new("bash");
    c.arg(&script_path).current_dir(d).env("PATH", path);
    let o = bounded(c, "bash SCRIPT");
    assert!(o.status.success(), "submit: {}{}", stdout(&o), stderr(&o));
    assert_eq!(
        stdout(&o),
        "array job 101 (2 tasks), merge job 102 (after the array succeeds)\n"
    );
    let logs = d.join(script).with_extension("logs");
    let logs_pattern = logs.display().to_string().replace('%', "%%");
    assert!(
        logs.is_dir(),
        "the logs folder {} was not made",
        logs.display()
    );
    assert_eq!(
        calls(bin, 1),
        [
            "--parsable".to_string(),
            format!("--output={logs_pattern}/shard-%a.out"),
            script_path.display().to_string(),
        ]
    );
    let merge = calls(bin, 2);
    let wrap = merge.last().expect("the --wrap command").clone();
    assert_eq!(
        merge[..merge.len() - 1],
        [
            "--parsable".to_string(),
            format!("--job-name={job}-merge"),
            "--dependency=afterok:101".to_string(),
            "--kill-on-invalid-dep=yes".to_string(),
            "--ntasks=1".to_string(),
            "--cpus-per-task=1".to_string(),
            format!("--output={logs_pattern}/merge.out"),
            comment.to_string(),
            "--wrap".to_string(),
        ]
    );
    wrap
}

/// The array's two tasks as Slurm runs them (from another folder: the script cds), then the
/// merge job's command `wrap` as sbatch --wrap runs it (`sh -c`).
fn run_tasks_and_merge(script_path: &Path, path: &str, wrap: &str) {
    for task in ["1", "2"] {
        let mut c = Command::new("bash");
        c.arg(script_path)
            .current_dir("/")
            .env("PATH", path)
            .env("SLURM_ARRAY_TASK_ID", task)
            .env("SLURM_ARRAY_TASK_MIN", "1")
            .env("SLURM_ARRAY_TASK_COUNT", "2");
        let o = bounded(c, "an array task");
        assert!(
            o.status.success(),
            "task {task}: {}{}",
            stdout(&o),
            stderr(&o)
        );
    }
    let mut c = Command::new("sh");
    c.arg("-c").arg(wrap).current_dir("/").env("PATH", path);
    let o = bounded(c, "the merge job");
    assert!(o.status.success(), "merge: {}{}", stdout(&o), stderr(&o));
}

/// The files an injected command would have made (`PWNED*`) under `d`, in `/` and in the
/// repository root.
fn injected(d: &Path) -> Vec<PathBuf> {
    let mut found = Vec::new();
    pwned(d, &mut found);
    for p in ["/", root().to_str().expect("utf-8")] {
        for e in std::fs::read_dir(p).expect("list").flatten() {
            if e.file_name().to_string_lossy().starts_with("PWNED") {
                found.push(e.path());
            }
        }
    }
    found
}

#[test]
fn a_slurm_script_of_hostile_file_names_runs_no_injected_command() {
    let d = temp_dir("slurm-names");
    let bin = d.join("bin");
    install_sbatch_stub(&bin);

    // Each name tries every way out of a shell word: $(...), backquotes, both quotes, spaces,
    // a `;`, and `%` (a Slurm file name pattern).
    let config = "x$(touch PWNED-config) `touch PWNED-bq` '; touch PWNED-sq; ' \"; touch PWNED-dq; \" %j.toml";
    let out = "out $(touch PWNED-out) 'a' \"b\" `touch PWNED-out2` %a";
    let script = "s $(touch PWNED-script) 'c' \"d\" `touch PWNED-script2` %j.sbatch";
    let name_set = "scenario.0.name=bump $(touch PWNED-set) 'q' \"r\" `touch PWNED-set2`";
    let comment = "--comment=$(touch PWNED-opt) 'x' \"y\"";
    let smoke = std::fs::read_to_string(root().join(SMOKE)).expect("smoke");
    write_file(&d, config, &smoke);
    let job = job_name(config);
    let o = slurm_script(
        &d,
        config,
        out,
        script,
        &[
            "--set",
            name_set,
            "--set",
            "ga.population=8",
            "--set",
            "ga.max_generations=3",
            "--sbatch-opt",
            comment,
        ],
    );
    assert!(
        o.status.success(),
        "the script was not written: {}",
        stderr(&o)
    );
    let script_path = d.join(script);
    let text = std::fs::read_to_string(&script_path).expect("the script");
    assert_sbatch_lines(&text, comment, &job);

    // Submitted as a user does, `sbatch` the stub.
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let wrap = submit(&d, &bin, &path, script, &job, comment);
    // The tasks and the merge read the config and write the study folder by the names exactly
    // as given.
    run_tasks_and_merge(&script_path, &path, &wrap);
    let study = d.join(out);
    assert!(
        study.join("summary.json").is_file(),
        "no merged study in {}",
        study.display()
    );
    let info: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(study.join("study.json")).expect("study.json"),
    )
    .expect("json");
    assert_eq!(info["config"], config, "{info}");
    assert_eq!(info["sets"][0], name_set, "{info}");

    let found = injected(&d);
    assert!(found.is_empty(), "injected commands ran: {found:?}");
    eprintln!(
        "slurm script: 11 injection attempts ($(), backquotes, quotes, spaces, %) in the config, folder, script, --set and --sbatch-opt, submitted, run and merged: none had an effect"
    );
}

#[test]
fn a_line_break_in_a_slurm_script_path_is_refused() {
    let d = temp_dir("slurm-newline");
    let smoke = std::fs::read_to_string(root().join(SMOKE)).expect("smoke");
    let bad_config = "c\n#SBATCH --wrap=touch PWNED.toml";
    write_file(&d, bad_config, &smoke);
    write_file(&d, "c.toml", &smoke);
    let cases = [
        ("--config", bad_config, "o", "s.sbatch"),
        ("--out", "c.toml", "o\ntouch PWNED", "s.sbatch"),
        ("--slurm-script", "c.toml", "o", "s\ntouch PWNED.sbatch"),
    ];
    for (flag, config, out, script) in cases {
        let o = slurm_script(&d, config, out, script, &[]);
        assert_bad_input(&o, &[flag, "line break"]);
        let mut names = crate::harness::dir_entries(&d);
        names.retain(|n| n != bad_config && n != "c.toml");
        assert!(names.is_empty(), "{flag}: wrote {names:?}");
    }
    eprintln!("slurm script: 3 paths with a line break tried, 3 refused cleanly");
}
