//! The Zenoh and worker launcher (build feature `zenoh`): coordinators of the paper-islands
//! case with their own run id, `ridega-worker --connect` processes, external runs waiting for
//! them ([`External`]), and the in-process reference each run is compared with.

use crate::harness::assert::{assert_no_shm, assert_success};
use crate::harness::command::{island_cmd, ridega, worker_exe};
use crate::harness::dir::{read_json, temp_dir, write_file};
use crate::harness::fixtures::{coarse, island_files};
use crate::harness::process::Proc;
use crate::harness::run_id::{run_id, RunId};
use std::collections::HashMap;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Arc, Mutex, OnceLock};

/// Long enough (a few seconds) to kill, freeze or add a worker while it runs: 4 islands of 20,
/// 300 epochs of 5 generations.
pub const LONG: &[&str] = coarse!("--set", "ga.max_generations=1500");

/// The permission bits of a file.
pub fn mode(p: &Path) -> u32 {
    std::fs::metadata(p)
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        .permissions()
        .mode()
        & 0o777
}

/// A free TCP port of 127.0.0.1 (bound, read and released).
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port()
}

/// `tcp/127.0.0.1:<port>`.
pub fn endpoint(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

/// The worker next to the `ridega` under test, checked to be there.
fn built_worker() -> PathBuf {
    let p = worker_exe();
    assert!(
        p.is_file(),
        "{} missing: cargo build --release -p ridega-worker --features zenoh",
        p.display()
    );
    p
}

/// `ridega run` of the paper-islands case (`--force`) with `settings` (SMALL or LONG), `sets`,
/// its own run id and the worker next to it; returns the command and the run's shared-memory
/// prefix.
pub fn coordinator(out: &Path, settings: &[&str], sets: &[String]) -> (Command, String) {
    let id = run_id();
    let mut c = island_cmd(out, settings);
    c.arg("--force");
    for s in sets {
        c.args(["--set", s]);
    }
    id.set(&mut c).env("RIDEGA_WORKER", built_worker());
    (c, id.prefix())
}

/// `ridega run --quiet --resume <out>` with a new run id and the worker next to it.
pub fn resume_cmd(out: &Path) -> (Command, RunId) {
    let id = run_id();
    let mut c = ridega();
    c.args(["run", "--quiet", "--resume"]).arg(out);
    id.set(&mut c).env("RIDEGA_WORKER", built_worker());
    (c, id)
}

/// The `--set`s of a Zenoh run on `workers` workers.
pub fn zenoh_sets(workers: usize) -> Vec<String> {
    vec![
        format!("islands.workers={workers}"),
        "islands.transport=\"zenoh\"".to_string(),
    ]
}

/// The `--set`s of a run waiting for `workers` external workers at `tcp/127.0.0.1:port`.
pub fn external_sets(workers: usize, port: u16, join_timeout: u32) -> Vec<String> {
    let mut s = zenoh_sets(workers);
    s.push("islands.spawn=\"external\"".to_string());
    s.push(format!("islands.listen=\"{}\"", endpoint(port)));
    s.push(format!("islands.join_timeout={join_timeout}"));
    s
}

/// `ridega-worker --connect tcp/127.0.0.1:port` with a cleared environment plus `env`, and
/// `args` (e.g. `--secret-file F`).
pub fn worker(port: u16, args: &[&str], env: &[(&str, &str)]) -> Command {
    let mut c = Command::new(built_worker());
    c.env_clear()
        .env("PATH", std::env::var_os("PATH").unwrap_or_default())
        .envs(env.iter().copied())
        .args(["--connect", &endpoint(port)])
        .args(args);
    c
}

/// A worker started with `--secret-file <secret> --join-timeout <join_timeout>` and `env`.
pub fn secret_worker(port: u16, secret: &Path, join_timeout: &str, env: &[(&str, &str)]) -> Proc {
    let secret = secret.to_str().expect("utf-8 path");
    Proc::spawn(worker(
        port,
        &["--secret-file", secret, "--join-timeout", join_timeout],
        env,
    ))
}

/// Waits until something accepts TCP connections on 127.0.0.1:`port` (the coordinator listens).
pub fn wait_listening(port: u16, coordinator: &mut Proc) {
    coordinator.wait_until(&format!("it listened on {port}"), || {
        std::net::TcpStream::connect(("127.0.0.1", port)).is_ok()
    });
}

/// The in-process run's files (`islands.workers = 0`) for `settings` and `seed`, computed once
/// per test process.
pub fn reference(settings: &'static [&'static str], seed: &str) -> Vec<String> {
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
        assert_success(&c.output().expect("ridega runs"), "reference run");
        island_files(&out)
    })
    .clone()
}

/// The run's `timing.json`.
pub fn timing(out: &Path) -> serde_json::Value {
    read_json(&out.join("timing.json"))
}

/// A secret file of mode `mode` holding `hex` (32 hex digits for a valid one).
pub fn secret_file(dir: &Path, name: &str, hex: &str, mode: u32) -> PathBuf {
    let p = write_file(dir, name, &format!("{hex}\n"));
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(mode)).expect("chmod");
    p
}

/// A started external run: the coordinator, its folder, port and shared-memory prefix, and
/// the secret file it wrote (checked to be mode 0600), once it listens.
#[derive(Debug)]
pub struct External {
    pub coordinator: Proc,
    pub out: PathBuf,
    pub port: u16,
    pub prefix: String,
    pub secret: PathBuf,
}

/// An external run of `workers` workers into `out`, started and listening.
pub fn start_external(out: &Path, settings: &[&str], workers: usize) -> External {
    let port = free_port();
    let (c, prefix) = coordinator(out, settings, &external_sets(workers, port, 60));
    External::listening(Proc::spawn(c), out, port, prefix)
}

impl External {
    /// The run of `coordinator` into `out` on `port`, once its secret file (mode 0600) is
    /// written and it listens.
    pub fn listening(mut coordinator: Proc, out: &Path, port: u16, prefix: String) -> External {
        let secret = out.join("secret");
        coordinator.wait_for_file(&secret);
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

    /// A worker joining this run with `--secret-file <out>/secret` and `env`.
    pub fn worker(&self, env: &[(&str, &str)]) -> Proc {
        secret_worker(self.port, &self.secret, "60", env)
    }

    /// Waits for the coordinator's success; checks that the secret file and the run's shared
    /// memory are gone; returns its stderr.
    pub fn succeed(self, what: &str) -> String {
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

/// An external run of [`LONG`] into `out` on two workers, once its first checkpoint is
/// written: the run is under way on both.
pub fn under_way(out: &Path) -> (External, Proc, Proc) {
    let mut run = start_external(out, LONG, 2);
    let a = run.worker(&[]);
    let b = run.worker(&[]);
    run.coordinator.wait_for_file(&out.join("checkpoint.bin"));
    (run, a, b)
}

/// A worker that served a run exits 0 after the run's shutdown.
pub fn assert_worker_exits_0(w: Proc, what: &str) {
    let (status, err) = w.finish(what);
    assert_eq!(status.code(), Some(0), "{what}: {status}; stderr: {err}");
}

/// A process that must exit with `code` and name every one of `needles` on stderr (without a
/// panic); returns its stderr.
pub fn assert_exits(p: Proc, what: &str, code: i32, needles: &[&str]) -> String {
    let (status, err) = p.finish(what);
    assert_eq!(status.code(), Some(code), "{what}: {status}; stderr: {err}");
    for n in needles {
        assert!(err.contains(n), "{what}: should name {n:?}: {err}");
    }
    assert!(!err.contains("panicked"), "{what}: {err}");
    err
}
