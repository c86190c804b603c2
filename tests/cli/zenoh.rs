//! The Zenoh transport (build feature `zenoh`) end to end: byte-identical results against the
//! in-process and iceoryx2 runs, recovery from a SIGKILLed local worker, external workers
//! (`islands.spawn = "external"`, started here as `ridega-worker --connect`) on different
//! instruction sets, killed, joining late or frozen, and the bad input of both ends (a wrong
//! secret, a closed port, no worker joining, a broken Zenoh file, inconsistent keys, a readable
//! secret file, an unknown `RIDEGA_ISA`).
//!
//! Every coordinator gets its own run id (`RIDEGA_RUN_ID`) and every listening coordinator its
//! own port of 127.0.0.1 (a free one, found by binding port 0). The workers are the
//! `ridega-worker` next to the `ridega` under test, which must be built with the feature too:
//!
//! ```text
//! cargo build --release -p ridega-coordinator -p ridega-worker --features zenoh
//! cargo test --release -p ridega-coordinator --features zenoh --test cli zenoh::
//! ```

use crate::util::{
    assert_bad_input, island_files, ridega, stderr, temp_dir, write_file, ISLAND_FILES,
};
use std::collections::HashMap;
use std::io::Read;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

/// Fast but real: 4 islands of 20, 4 epochs of 5 generations.
use crate::islands::SMALL;

/// Long enough (a few seconds) to kill, freeze or add a worker while it runs: 4 islands of 20,
/// 300 epochs of 5 generations.
pub(crate) const LONG: &[&str] = &[
    "--set",
    "simulation.dt=5e-4",
    "--set",
    "simulation.window=0.5",
    "--set",
    "ga.population=20",
    "--set",
    "ga.max_generations=1500",
    "--set",
    "ga.window=0",
    "--set",
    "islands.interval=5",
];

/// How long anything here may take before the test gives up on it (never reached when things
/// work; no assertion is about speed).
const PATIENCE: Duration = Duration::from_secs(120);

/// A run id unique to this test process and call (its own high-bits tag).
pub(crate) fn run_id() -> u64 {
    static N: AtomicU64 = AtomicU64::new(0);
    (u64::from(std::process::id()) << 24) ^ 0x2e40_0000_0000_0000 ^ N.fetch_add(1, Ordering::SeqCst)
}

/// A free TCP port of 127.0.0.1 (bound, read and released).
pub(crate) fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port()
}

/// The `ridega-worker` next to the `ridega` under test.
pub(crate) fn worker_exe() -> PathBuf {
    let p = Path::new(env!("CARGO_BIN_EXE_ridega")).with_file_name("ridega-worker");
    assert!(
        p.is_file(),
        "{} missing: cargo build --release -p ridega-worker --features zenoh",
        p.display()
    );
    p
}

/// `ridega run` of the paper-islands case with `settings` (SMALL or LONG), `sets`, its own run
/// id and the worker next to it; returns the command and the run's shared-memory prefix.
pub(crate) fn coordinator(out: &Path, settings: &[&str], sets: &[String]) -> (Command, String) {
    let id = run_id();
    let mut c = ridega();
    c.args([
        "run",
        "--config",
        "configs/paper-islands.toml",
        "--quiet",
        "--force",
        "--out",
    ])
    .arg(out)
    .args(settings);
    for s in sets {
        c.args(["--set", s]);
    }
    c.env("RIDEGA_RUN_ID", format!("{id:016x}"))
        .env("RIDEGA_WORKER", worker_exe());
    (c, ridega::fabric::iceoryx::run_prefix(id))
}

/// The `--set`s of a Zenoh run on `workers` workers.
fn zenoh_sets(workers: usize) -> Vec<String> {
    vec![
        format!("islands.workers={workers}"),
        "islands.transport=\"zenoh\"".to_string(),
    ]
}

/// The `--set`s of a run waiting for `workers` external workers at `tcp/127.0.0.1:port`.
pub(crate) fn external_sets(workers: usize, port: u16, join_timeout: u32) -> Vec<String> {
    let mut s = zenoh_sets(workers);
    s.push("islands.spawn=\"external\"".to_string());
    s.push(format!("islands.listen=\"tcp/127.0.0.1:{port}\""));
    s.push(format!("islands.join_timeout={join_timeout}"));
    s
}

pub(crate) fn endpoint(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

/// `ridega-worker --connect tcp/127.0.0.1:port` with a cleared environment plus `env`, and
/// `args` (e.g. `--secret-file F`); stdout discarded, stderr piped.
pub(crate) fn worker(port: u16, args: &[&str], env: &[(&str, &str)]) -> Command {
    let mut c = Command::new(worker_exe());
    c.env_clear()
        .env("PATH", std::env::var_os("PATH").unwrap_or_default())
        .envs(env.iter().copied())
        .args(["--connect", &endpoint(port)])
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    c
}

/// A child process killed (SIGKILL, also when stopped) and reaped when dropped, so a failing
/// test leaves no process behind. Its stderr is read by a thread, so it never blocks on a full
/// pipe.
pub(crate) struct Proc {
    child: Option<Child>,
    err: Arc<Mutex<Vec<u8>>>,
    reader: Option<std::thread::JoinHandle<()>>,
}

impl Proc {
    pub(crate) fn spawn(mut c: Command) -> Proc {
        let mut child = c.stderr(Stdio::piped()).spawn().expect("process starts");
        let err = Arc::new(Mutex::new(Vec::new()));
        let mut pipe = child.stderr.take().expect("piped stderr");
        let sink = Arc::clone(&err);
        let reader = std::thread::spawn(move || {
            let mut buf = [0u8; 4096];
            while let Ok(n) = pipe.read(&mut buf) {
                if n == 0 {
                    break;
                }
                sink.lock()
                    .expect("stderr buffer")
                    .extend_from_slice(&buf[..n]);
            }
        });
        Proc {
            child: Some(child),
            err,
            reader: Some(reader),
        }
    }

    pub(crate) fn pid(&self) -> u32 {
        self.child.as_ref().expect("a live process").id()
    }

    pub(crate) fn signal(&self, s: nix::sys::signal::Signal) {
        nix::sys::signal::kill(nix::unistd::Pid::from_raw(self.pid() as i32), s)
            .unwrap_or_else(|e| panic!("{s} to {}: {e}", self.pid()));
    }

    /// Whether it has exited (it is reaped then).
    pub(crate) fn exited(&mut self) -> bool {
        let c = self.child.as_mut().expect("a live process");
        c.try_wait().expect("try_wait").is_some()
    }

    /// Waits for the exit (at most [`PATIENCE`], then it is killed and the test fails) and
    /// returns the status and everything it wrote on stderr.
    pub(crate) fn finish(mut self, what: &str) -> (ExitStatus, String) {
        let mut c = self.child.take().expect("a live process");
        let t0 = Instant::now();
        let status = loop {
            if let Some(s) = c.try_wait().expect("try_wait") {
                break s;
            }
            if t0.elapsed() > PATIENCE {
                let _ = c.kill();
                let _ = c.wait();
                panic!(
                    "{what} did not exit within {PATIENCE:?}; stderr: {}",
                    self.stderr()
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        if let Some(r) = self.reader.take() {
            let _ = r.join();
        }
        (status, self.stderr())
    }

    pub(crate) fn stderr(&self) -> String {
        String::from_utf8_lossy(&self.err.lock().expect("stderr buffer")).into_owned()
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Waits until `p` exists (the coordinator's secret, a first checkpoint), failing the test if
/// `coordinator` exits first or after [`PATIENCE`].
pub(crate) fn wait_for_file(p: &Path, coordinator: &mut Proc) {
    let t0 = Instant::now();
    while !p.exists() {
        assert!(
            !coordinator.exited(),
            "the coordinator exited before {} appeared: {}",
            p.display(),
            coordinator.stderr()
        );
        assert!(
            t0.elapsed() < PATIENCE,
            "{} did not appear; coordinator: {}",
            p.display(),
            coordinator.stderr()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Waits until something accepts TCP connections on 127.0.0.1:`port` (the coordinator listens).
pub(crate) fn wait_listening(port: u16, coordinator: &mut Proc) {
    let t0 = Instant::now();
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(
            !coordinator.exited(),
            "the coordinator exited before it listened: {}",
            coordinator.stderr()
        );
        assert!(
            t0.elapsed() < PATIENCE,
            "nothing listens on {port}; coordinator: {}",
            coordinator.stderr()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The in-process run's files (`islands.workers = 0`) for `settings` and `seed`, computed once
/// per test process.
pub(crate) fn reference(settings: &'static [&'static str], seed: &str) -> Vec<String> {
    type Cache = Mutex<HashMap<String, Arc<OnceLock<Vec<String>>>>>;
    static REF: OnceLock<Cache> = OnceLock::new();
    let cell = Arc::clone(
        REF.get_or_init(Cache::default)
            .lock()
            .expect("reference cache")
            .entry(format!("{} --seed {seed}", settings.join(" ")))
            .or_default(),
    );
    cell.get_or_init(|| {
        let d = temp_dir("zen-ref");
        let out = d.join("r");
        let (mut c, _) = coordinator(
            &out,
            settings,
            &["islands.workers=0".to_string(), format!("seed={seed}")],
        );
        let o = c.output().expect("ridega runs");
        assert!(o.status.success(), "reference run: {}", stderr(&o));
        island_files(&out)
    })
    .clone()
}

pub(crate) fn timing(out: &Path) -> serde_json::Value {
    let p = out.join("timing.json");
    serde_json::from_str(
        &std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display())),
    )
    .expect("timing.json is JSON")
}

/// `timing.json`'s `key` as a number.
pub(crate) fn count(t: &serde_json::Value, key: &str) -> u64 {
    t[key]
        .as_u64()
        .unwrap_or_else(|| panic!("timing.json has no count {key}: {t}"))
}

pub(crate) fn assert_same_files(out: &Path, want: &[String], what: &str, log: &str) {
    let got = island_files(out);
    for (k, f) in ISLAND_FILES.iter().enumerate() {
        assert!(
            got[k] == want[k],
            "{what}: {f} differs from the in-process run's; stderr: {log}"
        );
    }
}

pub(crate) fn assert_no_shm(prefix: &str) {
    let left = ridega::fabric::leftovers::shm_files(prefix);
    assert!(left.is_empty(), "left in /dev/shm: {left:?}");
}

pub(crate) fn mode(p: &Path) -> u32 {
    std::fs::metadata(p)
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        .permissions()
        .mode()
        & 0o777
}

/// A secret file of mode `mode` holding 32 hex digits.
fn secret_file(dir: &Path, name: &str, hex: &str, mode: u32) -> PathBuf {
    let p = write_file(dir, name, &format!("{hex}\n"));
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(mode)).expect("chmod");
    p
}

fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// A started external run: the coordinator, its folder, port and shared-memory prefix, and
/// the secret file it wrote (checked to be mode 0600), once it listens.
pub(crate) struct External {
    pub(crate) coordinator: Proc,
    pub(crate) out: PathBuf,
    pub(crate) port: u16,
    pub(crate) prefix: String,
    pub(crate) secret: PathBuf,
}

pub(crate) fn start_external(out: &Path, settings: &[&str], workers: usize) -> External {
    let port = free_port();
    let (c, prefix) = coordinator(out, settings, &external_sets(workers, port, 60));
    let mut coordinator = Proc::spawn(c);
    let secret = out.join("secret");
    wait_for_file(&secret, &mut coordinator);
    assert_eq!(
        mode(&secret),
        0o600,
        "the coordinator's secret file must be mode 0600"
    );
    wait_listening(port, &mut coordinator);
    External {
        coordinator,
        out: out.to_path_buf(),
        port,
        prefix,
        secret,
    }
}

impl External {
    /// A worker joining this run with `--secret-file <out>/secret` and `env`.
    pub(crate) fn worker(&self, env: &[(&str, &str)]) -> Proc {
        let secret = self.secret.to_str().expect("utf-8 path");
        Proc::spawn(worker(
            self.port,
            &["--secret-file", secret, "--join-timeout", "60"],
            env,
        ))
    }

    /// Waits for the coordinator's success; checks that the secret file and the run's shared
    /// memory are gone; returns its stderr.
    pub(crate) fn succeed(self, what: &str) -> String {
        let (status, err) = self.coordinator.finish(what);
        assert!(status.success(), "{what}: {status}; stderr: {err}");
        assert!(
            !self.secret.exists(),
            "{what}: {} must be removed at the end of the run",
            self.secret.display()
        );
        assert_no_shm(&self.prefix);
        err
    }
}

/// A worker that served a run exits 0 after the run's shutdown.
pub(crate) fn assert_worker_exits_0(w: Proc, what: &str) {
    let (status, err) = w.finish(what);
    assert_eq!(status.code(), Some(0), "{what}: {status}; stderr: {err}");
}

#[test]
fn zenoh_results_are_byte_identical_to_iceoryx2_and_in_process() {
    let want = reference(SMALL, "1");
    let d = temp_dir("zen-det");
    let port = free_port();
    let mut listen2 = zenoh_sets(2);
    listen2.push(format!("islands.listen=\"{}\"", endpoint(port)));
    // A Zenoh file of the user's (here an empty one: Zenoh's defaults), passed to the workers.
    let file = write_file(&d, "zenoh.json5", "{\n  // Zenoh's defaults\n}\n");
    let mut with_file = zenoh_sets(2);
    with_file.push(format!("islands.zenoh_config=\"{}\"", file.display()));
    for (what, sets, transport) in [
        (
            "iceoryx2 W=2",
            vec!["islands.workers=2".to_string()],
            "iceoryx2",
        ),
        ("zenoh W=1", zenoh_sets(1), "zenoh"),
        ("zenoh W=2 on a given port", listen2, "zenoh"),
        ("zenoh W=4", zenoh_sets(4), "zenoh"),
        ("zenoh W=2 with a Zenoh file", with_file, "zenoh"),
    ] {
        let out = d.join(what.replace([' ', '='], "-"));
        let (mut c, prefix) = coordinator(&out, SMALL, &sets);
        let o = c.output().expect("ridega runs");
        assert!(o.status.success(), "{what}: {}", stderr(&o));
        assert!(
            o.stderr.is_empty(),
            "{what}: a clean run is silent: {}",
            stderr(&o)
        );
        assert_same_files(&out, &want, what, &stderr(&o));
        let t = timing(&out);
        assert_eq!(t["transport"], transport, "{what}: {t}");
        assert_eq!(count(&t, "invalid_messages"), 0, "{what}: {t}");
        assert_eq!(count(&t, "worker_respawns"), 0, "{what}: {t}");
        assert_eq!(count(&t, "workers_lost"), 0, "{what}: {t}");
        if transport == "zenoh" {
            assert_eq!(
                count(&t, "workers_joined"),
                t["workers"].as_u64().expect("workers"),
                "{what}: every local worker joins once: {t}"
            );
        }
        assert!(
            !out.join("secret").exists(),
            "{what}: local workers need no secret file"
        );
        assert_no_shm(&prefix);
    }
}

#[test]
fn zenoh_after_a_sigkilled_local_worker_is_respawned_and_the_bytes_are_unchanged() {
    let want = reference(SMALL, "3");
    let d = temp_dir("zen-crash");
    for (epoch_worker, workers) in [("1:0", 2), ("2:1", 2), ("0:0", 1)] {
        let out = d.join(format!("w{workers}-{}", epoch_worker.replace(':', "-")));
        let mut sets = zenoh_sets(workers);
        sets.push("seed=3".to_string());
        let (mut c, prefix) = coordinator(&out, SMALL, &sets);
        // The coordinator SIGKILLs local worker W right after handing out epoch E.
        let o = crate::util::with_faults(c.env("RIDEGA_FAULT_KILL_WORKER", epoch_worker))
            .output()
            .expect("ridega runs");
        let what = format!("zenoh W={workers}, worker killed at {epoch_worker}");
        assert!(o.status.success(), "{what}: {}", stderr(&o));
        assert_same_files(&out, &want, &what, &stderr(&o));
        let t = timing(&out);
        assert!(
            count(&t, "worker_respawns") >= 1,
            "{what}: the killed worker is respawned: {t}; stderr: {}",
            stderr(&o)
        );
        assert_eq!(t["transport"], "zenoh");
        assert_no_shm(&prefix);
    }
}

#[test]
fn external_workers_on_baseline_and_avx2_give_the_in_process_bytes_and_the_secret_is_removed() {
    let want = reference(SMALL, "1");
    let d = temp_dir("zen-ext");
    let run = start_external(&d.join("r"), SMALL, 2);
    let second = if avx2() { "avx2" } else { "baseline" };
    let a = run.worker(&[("RIDEGA_ISA", "baseline")]);
    // The second worker takes the secret from the environment instead of the file.
    let hex = std::fs::read_to_string(&run.secret).expect("secret");
    let b = Proc::spawn(worker(
        run.port,
        &["--join-timeout", "60"],
        &[("RIDEGA_ISA", second), ("RIDEGA_SECRET", hex.trim())],
    ));
    let out = run.out.clone();
    let err = run.succeed("external run");
    assert_same_files(&out, &want, "external workers (baseline, avx2)", &err);
    assert!(
        err.contains("worker 0 joined") && err.contains("worker 1 joined"),
        "the coordinator reports each join: {err}"
    );
    assert!(
        err.contains("ridega-worker --connect tcp/127.0.0.1:"),
        "the coordinator says how to start workers: {err}"
    );
    let t = timing(&out);
    assert_eq!(t["transport"], "zenoh");
    assert_eq!(count(&t, "workers_joined"), 2, "{t}");
    assert_eq!(count(&t, "workers_lost"), 0, "{t}");
    assert_eq!(count(&t, "invalid_messages"), 0, "{t}");
    assert_worker_exits_0(a, "the baseline worker");
    assert_worker_exits_0(b, "the second worker");
}

#[test]
fn an_external_worker_sigkilled_mid_run_and_a_third_joining_late_leave_the_bytes_unchanged() {
    let want = reference(LONG, "1");
    let d = temp_dir("zen-ext-kill");
    let mut run = start_external(&d.join("r"), LONG, 2);
    let a = run.worker(&[]);
    let b = run.worker(&[]);
    // The first checkpoint: the run is under way on both workers.
    wait_for_file(&run.out.join("checkpoint.bin"), &mut run.coordinator);
    a.signal(nix::sys::signal::Signal::SIGKILL);
    let (status, _) = a.finish("the killed worker");
    assert_eq!(status.code(), None, "killed by a signal");
    let c = run.worker(&[]);
    let out = run.out.clone();
    let err = run.succeed("external run with a worker killed");
    assert_same_files(&out, &want, "a worker killed, another joining late", &err);
    let t = timing(&out);
    assert!(count(&t, "workers_lost") >= 1, "{t}; stderr: {err}");
    assert!(
        count(&t, "workers_joined") >= 3,
        "the late worker joined: {t}; stderr: {err}"
    );
    assert!(err.contains("lost"), "the loss is reported: {err}");
    assert_worker_exits_0(b, "the surviving worker");
    assert_worker_exits_0(c, "the late worker");
}

#[test]
fn an_external_run_left_without_workers_fails_after_join_timeout_keeps_its_checkpoint_and_resumes_identical(
) {
    let want = reference(LONG, "1");
    let d = temp_dir("zen-ext-none");
    let port = free_port();
    let out = d.join("r");
    let (c, prefix) = coordinator(&out, LONG, &external_sets(1, port, 2));
    let mut coordinator = Proc::spawn(c);
    let secret = out.join("secret");
    wait_for_file(&secret, &mut coordinator);
    wait_listening(port, &mut coordinator);
    let only = Proc::spawn(worker(
        port,
        &[
            "--secret-file",
            secret.to_str().unwrap(),
            "--join-timeout",
            "60",
        ],
        &[],
    ));
    wait_for_file(&out.join("checkpoint.bin"), &mut coordinator);
    only.signal(nix::sys::signal::Signal::SIGKILL);
    drop(only);
    let (status, err) = coordinator.finish("the coordinator left without workers");
    assert_eq!(status.code(), Some(1), "{status}; stderr: {err}");
    let last = err.lines().last().unwrap_or_default();
    assert!(
        last.starts_with("ridega: error: ")
            && last.contains("islands.join_timeout")
            && last.contains("ridega-worker --connect"),
        "{err}"
    );
    assert!(err.contains("worker 0 lost"), "{err}");
    assert!(out.join("checkpoint.bin").is_file(), "the checkpoint stays");
    assert!(!out.join("result.json").exists());
    assert!(!secret.exists(), "the secret goes with the run");
    assert_no_shm(&prefix);

    // The folder's config waits for external workers again, at the same endpoint, with a new
    // secret.
    let id = run_id();
    let mut c = ridega();
    c.args(["run", "--quiet", "--resume"])
        .arg(&out)
        .env("RIDEGA_RUN_ID", format!("{id:016x}"))
        .env("RIDEGA_WORKER", worker_exe());
    let mut run = External {
        coordinator: Proc::spawn(c),
        out: out.clone(),
        port,
        prefix: ridega::fabric::iceoryx::run_prefix(id),
        secret: secret.clone(),
    };
    wait_for_file(&secret, &mut run.coordinator);
    assert_eq!(mode(&secret), 0o600);
    wait_listening(port, &mut run.coordinator);
    let w = run.worker(&[]);
    let err = run.succeed("the resumed external run");
    assert_same_files(&out, &want, "an external run resumed", &err);
    assert!(!out.join("checkpoint.bin").exists());
    assert_worker_exits_0(w, "the resumed run's worker");
}

#[test]
fn a_frozen_external_worker_is_dropped_after_its_lease_and_the_other_finishes_identical() {
    let want = reference(LONG, "1");
    let d = temp_dir("zen-ext-stop");
    let mut run = start_external(&d.join("r"), LONG, 2);
    let a = run.worker(&[]);
    let b = run.worker(&[]);
    wait_for_file(&run.out.join("checkpoint.bin"), &mut run.coordinator);
    a.signal(nix::sys::signal::Signal::SIGSTOP);
    let out = run.out.clone();
    let err = run.succeed("external run with a frozen worker");
    assert_same_files(&out, &want, "a worker frozen mid-run", &err);
    let t = timing(&out);
    assert!(count(&t, "workers_lost") >= 1, "{t}; stderr: {err}");
    assert!(err.contains("lost"), "the loss is reported: {err}");
    assert_worker_exits_0(b, "the worker that was not frozen");
    // Continued after the run, the frozen worker finds its run gone; it is killed on drop
    // whatever it does.
    a.signal(nix::sys::signal::Signal::SIGCONT);
    drop(a);
}

#[test]
fn a_worker_with_a_wrong_secret_is_refused_and_the_run_is_unaffected() {
    let want = reference(SMALL, "1");
    let d = temp_dir("zen-ext-wrong");
    let run = start_external(&d.join("r"), SMALL, 2);
    let right = std::fs::read_to_string(&run.secret).expect("secret");
    let other: String = right
        .trim()
        .chars()
        .map(|c| if c == '0' { '1' } else { '0' })
        .collect();
    let wrong = secret_file(&d, "wrong-secret", &other, 0o600);
    let intruder = Proc::spawn(worker(
        run.port,
        &[
            "--secret-file",
            wrong.to_str().unwrap(),
            "--join-timeout",
            "60",
        ],
        &[],
    ));
    let (status, ierr) = intruder.finish("the worker with a wrong secret");
    assert_eq!(status.code(), Some(2), "refused: exit 2; stderr: {ierr}");
    assert!(
        ierr.contains("refused") && ierr.contains("secret"),
        "the refused worker says why: {ierr}"
    );
    assert!(!ierr.contains("panicked"), "{ierr}");
    let a = run.worker(&[]);
    let b = run.worker(&[]);
    let out = run.out.clone();
    let err = run.succeed("external run with an intruder");
    assert_same_files(&out, &want, "an intruder refused", &err);
    let t = timing(&out);
    assert!(
        count(&t, "invalid_messages") >= 1,
        "the refusal is counted: {t}"
    );
    assert_eq!(count(&t, "workers_joined"), 2, "{t}");
    assert!(err.contains("discarded"), "the refusal is reported: {err}");
    assert_worker_exits_0(a, "worker a");
    assert_worker_exits_0(b, "worker b");
}

#[test]
fn a_worker_connecting_to_a_closed_port_gives_up_with_exit_2() {
    let d = temp_dir("zen-closed");
    let secret = secret_file(&d, "secret", &"ab".repeat(16), 0o600);
    let port = free_port();
    let w = Proc::spawn(worker(
        port,
        &[
            "--secret-file",
            secret.to_str().unwrap(),
            "--join-timeout",
            "2",
        ],
        &[],
    ));
    let (status, err) = w.finish("a worker with nobody to join");
    assert_eq!(status.code(), Some(2), "{status}; stderr: {err}");
    assert!(
        err.contains(&endpoint(port)) && err.contains("coordinator"),
        "the message names the endpoint and what is missing: {err}"
    );
    assert_user_message(&err);
}

/// A message for a user: no panic, no source location of a dependency.
fn assert_user_message(err: &str) {
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        !err.contains(".cargo/registry") && !err.contains(".rs:"),
        "a user's message names no source file of a dependency: {err}"
    );
}

#[test]
fn a_worker_started_before_its_coordinator_keeps_trying_and_joins() {
    let want = reference(SMALL, "1");
    let d = temp_dir("zen-early");
    let out = d.join("r");
    let port = free_port();
    // The run's secret, given to both ends beforehand (islands.secret_file).
    let secret = secret_file(&d, "secret", &"5a".repeat(16), 0o600);
    let mut early = Proc::spawn(worker(
        port,
        &[
            "--secret-file",
            secret.to_str().unwrap(),
            "--join-timeout",
            "60",
        ],
        &[],
    ));
    std::thread::sleep(Duration::from_millis(500));
    assert!(
        !early.exited(),
        "a worker whose coordinator is not up yet keeps trying for --join-timeout: {}",
        early.stderr()
    );
    let mut sets = external_sets(1, port, 60);
    sets.push(format!("islands.secret_file=\"{}\"", secret.display()));
    let (c, prefix) = coordinator(&out, SMALL, &sets);
    let run = Proc::spawn(c);
    let (status, err) = run.finish("the coordinator");
    assert!(status.success(), "{status}; stderr: {err}");
    assert_same_files(&out, &want, "a worker started first", &err);
    assert!(
        secret.exists(),
        "a secret file of the user's is not removed"
    );
    assert_no_shm(&prefix);
    assert_worker_exits_0(early, "the early worker");
}

#[test]
fn an_external_run_that_no_worker_joins_fails_with_exit_2_and_leaves_nothing() {
    let d = temp_dir("zen-nojoin");
    let out = d.join("r");
    let port = free_port();
    let (mut c, prefix) = coordinator(&out, SMALL, &external_sets(2, port, 2));
    let o = c.output().expect("ridega runs");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(o.stdout.is_empty(), "{}", crate::util::stdout(&o));
    let last = err.lines().last().unwrap_or_default();
    assert!(last.starts_with("ridega: error: "), "{err}");
    assert!(
        last.contains("islands.join_timeout") && last.contains("ridega-worker --connect"),
        "the error names the key and how to start workers: {err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        !out.exists() || crate::util::dir_entries(&out).is_empty(),
        "a run that never started leaves nothing: {:?}",
        out.exists().then(|| crate::util::dir_entries(&out))
    );
    assert_no_shm(&prefix);
}

#[test]
fn a_zenoh_config_file_that_is_not_json5_is_bad_input_naming_the_key() {
    let d = temp_dir("zen-badcfg");
    let bad = write_file(&d, "zenoh.json5", "this is { not : json5 ]\n");
    let out = d.join("r");
    let mut sets = zenoh_sets(2);
    sets.push(format!("islands.zenoh_config=\"{}\"", bad.display()));
    let (mut c, prefix) = coordinator(&out, SMALL, &sets);
    let o = c.output().expect("ridega runs");
    assert_bad_input(&o, &["islands.zenoh_config", bad.to_str().unwrap()]);
    assert_user_message(&stderr(&o));
    assert!(
        !out.exists(),
        "nothing written: {:?}",
        crate::util::dir_entries(&out)
    );
    assert_no_shm(&prefix);
}

#[test]
fn a_listen_port_in_use_is_bad_input_naming_islands_listen() {
    let d = temp_dir("zen-inuse");
    let out = d.join("r");
    let taken = std::net::TcpListener::bind("127.0.0.1:0").expect("a port");
    let port = taken.local_addr().expect("address").port();
    let mut sets = zenoh_sets(2);
    sets.push(format!("islands.listen=\"{}\"", endpoint(port)));
    let (mut c, prefix) = coordinator(&out, SMALL, &sets);
    let o = c.output().expect("ridega runs");
    drop(taken);
    assert_bad_input(&o, &["islands.listen", &endpoint(port)]);
    assert_user_message(&stderr(&o));
    assert!(
        !out.exists(),
        "nothing written: {:?}",
        crate::util::dir_entries(&out)
    );
    assert_no_shm(&prefix);
}

#[test]
fn sigint_while_waiting_for_external_workers_exits_130_and_leaves_nothing() {
    let d = temp_dir("zen-sigint");
    let out = d.join("r");
    let port = free_port();
    let (c, prefix) = coordinator(&out, SMALL, &external_sets(2, port, 60));
    let mut coordinator = Proc::spawn(c);
    wait_for_file(&out.join("secret"), &mut coordinator);
    wait_listening(port, &mut coordinator);
    coordinator.signal(nix::sys::signal::Signal::SIGINT);
    let (status, err) = coordinator.finish("the interrupted coordinator");
    assert_eq!(status.code(), Some(130), "{status}; stderr: {err}");
    assert!(err.contains("interrupted"), "{err}");
    assert!(
        !out.exists(),
        "a run stopped before its first epoch leaves nothing: {:?}",
        crate::util::dir_entries(&out)
    );
    assert_no_shm(&prefix);
}

#[test]
fn inconsistent_transport_keys_are_bad_input_naming_the_key() {
    let d = temp_dir("zen-keys");
    let out = d.join("r");
    let port = free_port();
    let with = |base: Vec<String>, more: &[&str]| {
        let mut v = base;
        v.extend(more.iter().map(|s| s.to_string()));
        v
    };
    for (sets, needles) in [
        (
            with(zenoh_sets(2), &["islands.spawn=\"external\""]),
            vec!["islands.listen", "islands.spawn = \"external\""],
        ),
        (
            with(
                vec!["islands.workers=2".to_string()],
                &[&format!("islands.listen=\"{}\"", endpoint(port))],
            ),
            vec!["islands.listen", "islands.transport"],
        ),
        (
            with(zenoh_sets(2), &["islands.listen=\"tcp/nohost\""]),
            vec!["islands.listen", "tcp/nohost"],
        ),
        (
            with(zenoh_sets(2), &["islands.listen=\"udp/127.0.0.1:7447\""]),
            vec!["islands.listen", "udp/127.0.0.1:7447"],
        ),
        (
            with(
                vec!["islands.workers=2".to_string()],
                &["islands.spawn=\"external\""],
            ),
            vec!["islands.spawn", "islands.transport"],
        ),
        (zenoh_sets(0), vec!["islands.transport", "islands.workers"]),
        (
            with(zenoh_sets(2), &["islands.join_timeout=0"]),
            vec!["islands.join_timeout"],
        ),
        (
            with(zenoh_sets(2), &["islands.transport=\"carrier-pigeon\""]),
            vec!["carrier-pigeon"],
        ),
    ] {
        let (mut c, prefix) = coordinator(&out, SMALL, &sets);
        let o = c.output().expect("ridega runs");
        assert_bad_input(&o, &needles);
        assert!(!out.exists(), "{sets:?}: {} was written", out.display());
        assert_no_shm(&prefix);
    }
}

#[test]
fn secret_files_readable_by_others_or_not_a_secret_are_refused_with_exit_2() {
    let d = temp_dir("zen-secret");
    let port = free_port();
    let open = secret_file(&d, "open", &"cd".repeat(16), 0o644);
    let short = secret_file(&d, "short", "abc", 0o600);
    let absent = d.join("absent");
    let (open_s, short_s, absent_s) = (
        open.to_str().unwrap(),
        short.to_str().unwrap(),
        absent.to_str().unwrap(),
    );
    // (arguments, environment, what the message must name)
    type Case<'a> = (Vec<&'a str>, Vec<(&'a str, &'a str)>, Vec<&'a str>);
    let cases: [Case; 5] = [
        (
            vec!["--secret-file", open_s],
            vec![],
            vec!["chmod 600", "--secret-file", "0644"],
        ),
        (
            vec!["--secret-file", short_s],
            vec![],
            vec!["32 hexadecimal digits"],
        ),
        (vec!["--secret-file", absent_s], vec![], vec![absent_s]),
        (
            vec![],
            vec![("RIDEGA_SECRET", "not-hex")],
            vec!["RIDEGA_SECRET"],
        ),
        (vec![], vec![], vec!["--secret-file", "RIDEGA_SECRET"]),
    ];
    for (args, env, needles) in cases {
        let mut all = args.clone();
        all.extend(["--join-timeout", "2"]);
        let (status, err) =
            Proc::spawn(worker(port, &all, &env)).finish("a worker with a bad secret");
        assert_eq!(status.code(), Some(2), "{args:?} {env:?}: {status}; {err}");
        for n in &needles {
            assert!(
                err.contains(n),
                "{args:?} {env:?}: should name {n:?}: {err}"
            );
        }
        assert!(!err.contains("panicked"), "{err}");
    }
    // The coordinator refuses an islands.secret_file that others can read, before anything
    // is written.
    let out = d.join("r");
    let mut sets = external_sets(2, port, 2);
    sets.push(format!("islands.secret_file=\"{}\"", open.display()));
    let (mut c, prefix) = coordinator(&out, SMALL, &sets);
    let o = c.output().expect("ridega runs");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    let last = err.lines().last().unwrap_or_default();
    assert!(
        last.starts_with("ridega: error: ")
            && last.contains("islands.secret_file")
            && last.contains("chmod 600"),
        "{err}"
    );
    assert!(!out.exists(), "{:?}", crate::util::dir_entries(&out));
    assert_no_shm(&prefix);
}

#[test]
fn an_unknown_or_unsupported_ridega_isa_is_bad_input() {
    let d = temp_dir("zen-isa");
    let out = d.join("r");
    let mut values = vec!["sse9"];
    #[cfg(target_arch = "x86_64")]
    if !std::arch::is_x86_feature_detected!("avx512f") {
        values.push("avx512");
    }
    if !avx2() {
        values.push("avx2");
    }
    for v in values {
        let (mut c, _) = coordinator(&out, SMALL, &zenoh_sets(2));
        let o = c.env("RIDEGA_ISA", v).output().expect("ridega runs");
        assert_bad_input(&o, &["RIDEGA_ISA"]);
        assert!(
            !out.exists(),
            "RIDEGA_ISA={v}: {} was written",
            out.display()
        );
        let secret = secret_file(&d, "secret", &"ef".repeat(16), 0o600);
        let (status, err) = Proc::spawn(worker(
            free_port(),
            &[
                "--secret-file",
                secret.to_str().unwrap(),
                "--join-timeout",
                "2",
            ],
            &[("RIDEGA_ISA", v)],
        ))
        .finish("a worker with a bad RIDEGA_ISA");
        assert_eq!(status.code(), Some(2), "RIDEGA_ISA={v}: {status}; {err}");
        assert!(err.contains("RIDEGA_ISA"), "RIDEGA_ISA={v}: {err}");
    }
}

#[test]
fn zenoh_carries_a_mixed_archipelago_with_the_same_bits() {
    // GA, DE and CMA-ES islands under Deb's rules with a polish: the CMA-ES state and the
    // violations travel in the network form too.
    let d = temp_dir("zen-mixed");
    let mixed: Vec<String> = crate::islands::MIXED
        .iter()
        .skip(1)
        .step_by(2)
        .map(|s| s.to_string())
        .collect();
    let (mut c, _) = coordinator(&d.join("ref"), SMALL, &mixed);
    let o = c.output().expect("ridega runs");
    assert!(o.status.success(), "{}", stderr(&o));
    let want = island_files(&d.join("ref"));
    let mut sets = zenoh_sets(2);
    sets.extend(mixed);
    let out = d.join("zenoh-w2");
    let (mut c, prefix) = coordinator(&out, SMALL, &sets);
    let o = c.output().expect("ridega runs");
    assert!(o.status.success(), "{}", stderr(&o));
    assert_same_files(&out, &want, "mixed zenoh W=2", &stderr(&o));
    assert_no_shm(&prefix);
}

/// Issue 25, point 13: an external worker keeps the run's config in memory once it has loaded
/// it (its scratch folder is removed then), so a SIGKILL of the worker and of its coordinator
/// mid-run leaves no `ridega-worker-*` folder in the worker's TMPDIR.
#[test]
fn a_sigkilled_external_worker_leaves_no_scratch_folder() {
    let d = temp_dir("zen-scratch");
    let tmp = d.join("tmp");
    std::fs::create_dir_all(&tmp).expect("tmp");
    let mut run = start_external(&d.join("r"), LONG, 1);
    let w = run.worker(&[("TMPDIR", tmp.to_str().expect("utf-8 path"))]);
    // The first checkpoint: the worker joined, loaded and served.
    wait_for_file(&run.out.join("checkpoint.bin"), &mut run.coordinator);
    w.signal(nix::sys::signal::Signal::SIGKILL);
    run.coordinator.signal(nix::sys::signal::Signal::SIGKILL);
    let (status, _) = w.finish("the killed worker");
    assert_eq!(status.code(), None, "killed by a signal");
    let left: Vec<String> = std::fs::read_dir(&tmp)
        .expect("tmp")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("ridega-worker-"))
        .collect();
    assert!(left.is_empty(), "left in the worker's TMPDIR: {left:?}");
}
