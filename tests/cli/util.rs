//! Helpers: the binary's path, the repo root, unique temp dirs, running a command.

use std::ops::Deref;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository root (the workspace).
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A `ridega` command with a cleared environment, run from the repository root.
pub fn ridega() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_ridega"));
    c.env_clear()
        .env("PATH", std::env::var_os("PATH").unwrap_or_default())
        .current_dir(root());
    c
}

/// The test-only `ridega-faulty` ([`faulty_exe`]: `ridega` with the fault hooks armed) as
/// [`ridega`] makes a command.
pub fn ridega_faulty() -> Command {
    let mut c = Command::new(faulty_exe());
    c.env_clear()
        .env("PATH", std::env::var_os("PATH").unwrap_or_default())
        .current_dir(root());
    c
}

/// The same command (arguments, environment, working folder; set its stdio afterwards), run by
/// the test-only `ridega-faulty` when it sets a `RIDEGA_FAULT_*` variable: the fault hooks are
/// armed only there (`ridega::fault`), and `ridega` ignores those variables. Otherwise run by the
/// same program.
pub fn with_faults(c: &Command) -> Command {
    let faults = c
        .get_envs()
        .any(|(k, v)| v.is_some() && k.to_string_lossy().starts_with("RIDEGA_FAULT_"));
    let mut n = if faults {
        Command::new(faulty_exe())
    } else {
        Command::new(c.get_program())
    };
    n.env_clear().args(c.get_args());
    for (k, v) in c.get_envs() {
        match v {
            Some(v) => n.env(k, v),
            None => n.env_remove(k),
        };
    }
    if let Some(d) = c.get_current_dir() {
        n.current_dir(d);
    }
    n
}

/// `ridega-faulty` (package `faulty/`), next to the `ridega` under test with its
/// `ridega-worker-faulty`. `cargo test --workspace` builds both; a run of this test target alone
/// does not, so they are checked to be there and no older than the libraries they link.
pub fn faulty_exe() -> PathBuf {
    static CHECKED: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    CHECKED
        .get_or_init(|| {
            let ridega = Path::new(env!("CARGO_BIN_EXE_ridega"));
            let build = "build them: `cargo build --release -p ridega-faulty` (`cargo test \
                         --release --workspace` does)";
            let mtime = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
            let mut oldest = None;
            for name in ["ridega-faulty", "ridega-worker-faulty"] {
                let p = ridega.with_file_name(name);
                let t = mtime(&p)
                    .unwrap_or_else(|| panic!("{} is missing; {build}", p.display()));
                oldest = Some(oldest.map_or(t, |o: std::time::SystemTime| o.min(t)));
            }
            // The libraries the test build just made (the command line's and ridega's).
            let deps = ridega.with_file_name("deps");
            let newest_lib = std::fs::read_dir(&deps)
                .map(|d| {
                    d.flatten()
                        .filter(|e| {
                            let n = e.file_name().to_string_lossy().into_owned();
                            (n.starts_with("libridega_coordinator-")
                                || n.starts_with("libridega-"))
                                && n.ends_with(".rlib")
                        })
                        .filter_map(|e| mtime(&e.path()))
                        .max()
                })
                .ok()
                .flatten();
            if let (Some(lib), Some(bin)) = (newest_lib, oldest) {
                assert!(
                    bin >= lib,
                    "ridega-faulty or ridega-worker-faulty is older than the libraries in {}; {build}",
                    deps.display()
                );
            }
            ridega.with_file_name("ridega-faulty")
        })
        .clone()
}

/// Runs a command with arguments and returns its output.
pub fn run(args: &[&str]) -> Output {
    ridega().args(args).output().expect("ridega runs")
}

/// A test's temporary folder (`ridega-test-<tag>-<random>` in the temporary folder), removed
/// with everything in it when dropped; kept, and its path printed, when dropped by a failing
/// (panicking) test, to look at. Derefs to its path. Keep it in a variable for as long as the
/// folder is used: `temp_dir("x").join("r")` would remove the folder at once.
#[derive(Debug)]
#[must_use = "the folder is removed when this is dropped"]
pub struct TestDir(Option<tempfile::TempDir>);

impl Deref for TestDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        self.0.as_ref().expect("a live test folder").path()
    }
}

impl AsRef<Path> for TestDir {
    fn as_ref(&self) -> &Path {
        self
    }
}

impl AsRef<std::ffi::OsStr> for TestDir {
    fn as_ref(&self) -> &std::ffi::OsStr {
        self.as_os_str()
    }
}

impl Drop for TestDir {
    fn drop(&mut self) {
        if let Some(d) = self.0.take() {
            if std::thread::panicking() {
                eprintln!("test folder kept: {}", d.keep().display());
            }
        }
    }
}

/// A fresh, empty temp dir unique to this call, removed when the returned guard is dropped.
pub fn temp_dir(tag: &str) -> TestDir {
    let d = tempfile::Builder::new()
        .prefix(&format!("ridega-test-{tag}-"))
        .tempdir()
        .expect("temp dir");
    TestDir(Some(d))
}

/// Stdout as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Asserts the bad-input contract: exit code 2, nothing on stdout, exactly one line on stderr
/// (`ridega: error: ...`) that contains every one of `needles`.
pub fn assert_bad_input(o: &Output, needles: &[&str]) {
    let err = stderr(o);
    assert_eq!(
        o.status.code(),
        Some(2),
        "expected exit code 2, got {:?}; stderr: {err}",
        o.status.code()
    );
    assert!(
        o.stdout.is_empty(),
        "stdout must be empty, got: {}",
        stdout(o)
    );
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "expected one line on stderr, got: {err:?}");
    assert!(
        lines[0].starts_with("ridega: error: "),
        "stderr should start with `ridega: error: `: {err:?}"
    );
    assert!(
        !err.contains("panicked"),
        "a panic is not an error message: {err}"
    );
    for n in needles {
        assert!(err.contains(n), "stderr should name {n:?}: {err:?}");
    }
}

/// Writes `text` to `dir/name` and returns the path.
pub fn write_file(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write temp file");
    p
}

/// The text of `configs/paper.toml`.
pub fn paper_text() -> String {
    std::fs::read_to_string(root().join("configs/paper.toml")).expect("configs/paper.toml")
}

/// `configs/paper.toml` with the first line starting with `prefix` replaced by `line`
/// (panics if no line starts with `prefix`, so a changed config cannot silently void a test).
pub fn paper_with_line(prefix: &str, line: &str) -> String {
    let text = paper_text();
    let mut found = false;
    let out: Vec<String> = text
        .lines()
        .map(|l| {
            if !found && l.starts_with(prefix) {
                found = true;
                line.to_string()
            } else {
                l.to_string()
            }
        })
        .collect();
    assert!(
        found,
        "configs/paper.toml has no line starting with {prefix:?}"
    );
    out.join("\n") + "\n"
}

/// Runs a command that must succeed and returns its stdout.
pub fn run_ok(args: &[&str]) -> String {
    let o = run(args);
    assert!(
        o.status.success(),
        "ridega {args:?} failed ({:?}): {}",
        o.status.code(),
        stderr(&o)
    );
    stdout(&o)
}

/// Runs a command that must succeed and parses its stdout as JSON.
pub fn run_json(args: &[&str]) -> serde_json::Value {
    let out = run_ok(args);
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("ridega {args:?}: not JSON ({e}): {out}"))
}

/// `simulate --config configs/paper.toml --format json` with extra `--set` overrides.
pub fn paper_json(sets: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "simulate",
        "--config",
        "configs/paper.toml",
        "--format",
        "json",
    ];
    for s in sets {
        args.push("--set");
        args.push(s);
    }
    run_json(&args)
}

/// A JSON number as f64 (panics with the key if it is not a number).
pub fn f(v: &serde_json::Value, key: &str) -> f64 {
    v.get(key)
        .and_then(serde_json::Value::as_f64)
        .unwrap_or_else(|| panic!("{key} is not a number in {v}"))
}

/// The names of the files in a directory, sorted.
pub fn dir_entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .expect("read dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// The files of an island run that the determinism contract covers.
pub const ISLAND_FILES: [&str; 4] = [
    "result.json",
    "generations.csv",
    "epochs.csv",
    "migrations.csv",
];

/// The contents of [`ISLAND_FILES`] in an island run's folder.
pub fn island_files(dir: &Path) -> Vec<String> {
    ISLAND_FILES
        .iter()
        .map(|f| {
            std::fs::read_to_string(dir.join(f))
                .unwrap_or_else(|e| panic!("{}/{f}: {e}", dir.display()))
        })
        .collect()
}

/// This process's user id as `id -u` prints it (empty when `id` cannot run): root-only tests
/// skip with a reason elsewhere.
pub fn uid() -> String {
    std::process::Command::new("id")
        .arg("-u")
        .output()
        .map(|o| stdout(&o).trim().to_string())
        .unwrap_or_default()
}

/// Runs `c` to its end (standard input closed, both outputs read while it runs, so a chatty
/// process never blocks on a full pipe), or kills it after `limit` and fails naming `what`: a
/// hang is a failure, not a stuck suite.
pub fn output_within(mut c: Command, limit: std::time::Duration, what: &str) -> Output {
    use std::io::Read;
    use std::process::Stdio;
    let mut child = c
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the command starts");
    let mut out = child.stdout.take().expect("stdout");
    let mut err = child.stderr.take().expect("stderr");
    let read_out = std::thread::spawn(move || {
        let mut b = Vec::new();
        let _ = out.read_to_end(&mut b);
        b
    });
    let read_err = std::thread::spawn(move || {
        let mut b = Vec::new();
        let _ = err.read_to_end(&mut b);
        b
    });
    let t0 = std::time::Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break s;
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what}: still running after {limit:?} (a hang)");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    Output {
        status,
        stdout: read_out.join().expect("stdout reader"),
        stderr: read_err.join().expect("stderr reader"),
    }
}
