//! Trust of messages (issue 11, points 1-3 and 7): real forged messages published into a live
//! run's iceoryx2 services by this test process, as any process of the same user could (it
//! reads the run id and config hash from a worker's command line, as from `ps`), and a worker
//! frozen with SIGSTOP. Each run must end byte-identical to an undisturbed one.

use crate::util::{island_files, ridega, stderr, temp_dir, ISLAND_FILES};
use ridega::fabric::iceoryx::{worker_service, Injector, COORDINATOR_SERVICE};
use ridega::fabric::wire::{kind, IslandMsg};
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// Long enough (about 3 s on 2 cores) to forge messages into while it runs: 4 islands of 40,
/// 400 epochs of 5 generations.
const LONG: &[&str] = &[
    "--set",
    "simulation.dt=5e-4",
    "--set",
    "simulation.window=0.5",
    "--set",
    "ga.population=40",
    "--set",
    "ga.max_generations=2000",
    "--set",
    "ga.window=0",
    "--set",
    "islands.interval=5",
    "--seed",
    "5",
];

/// A run id unique to this test process and call (its own high-bits tag).
fn run_id() -> u64 {
    static N: AtomicU64 = AtomicU64::new(0);
    (u64::from(std::process::id()) << 24) ^ 0xf04e_0000_0000_0000 ^ N.fetch_add(1, Ordering::SeqCst)
}

fn start(out: &Path, workers: usize, id: u64) -> Child {
    start_with(out, workers, id, &[])
}

fn start_with(out: &Path, workers: usize, id: u64, env: &[(&str, &str)]) -> Child {
    let mut c = ridega();
    c.envs(env.iter().copied())
        .args([
            "run",
            "--config",
            "configs/paper-islands.toml",
            "--quiet",
            "--force",
            "--out",
        ])
        .arg(out)
        .args(LONG)
        .args(["--set", &format!("islands.workers={workers}")])
        .env("RIDEGA_RUN_ID", format!("{id:016x}"));
    crate::util::with_faults(&c)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("ridega starts")
}

/// The undisturbed run's files (in-process, no IPC), computed once.
fn reference() -> &'static Vec<String> {
    static REF: OnceLock<Vec<String>> = OnceLock::new();
    REF.get_or_init(|| {
        let d = temp_dir("forged-ref");
        let out: PathBuf = d.join("r");
        let o = start(&out, 0, run_id()).wait_with_output().expect("wait");
        assert!(o.status.success(), "{}", stderr(&o));
        island_files(&out)
    })
}

fn timing(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("timing.json")).expect("timing"))
        .expect("json")
}

/// The worker processes of `parent`: (pid, command line), once `n` of them are up.
fn workers_of(parent: u32, n: usize) -> Vec<(u32, Vec<String>)> {
    let t0 = Instant::now();
    loop {
        let mut found = Vec::new();
        for e in std::fs::read_dir("/proc").expect("/proc").flatten() {
            let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
                continue;
            };
            let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
                continue;
            };
            let Some(rest) = stat.rfind(')').map(|i| &stat[i + 1..]) else {
                continue;
            };
            let ppid = rest.split_whitespace().nth(1).and_then(|p| p.parse().ok());
            if ppid != Some(parent) {
                continue;
            }
            let cmd = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
            let args: Vec<String> = cmd
                .split(|b| *b == 0)
                .map(|a| String::from_utf8_lossy(a).into_owned())
                .collect();
            if args.iter().any(|a| a == "--config-hash") {
                found.push((pid, args));
            }
        }
        if found.len() >= n {
            found.sort();
            return found;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "workers did not start"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The value after `flag` on a command line.
fn arg(args: &[String], flag: &str) -> String {
    let i = args.iter().position(|a| a == flag).expect(flag);
    args[i + 1].clone()
}

/// Opens `service` of the run and sends every message, retrying while the receiver is not up
/// yet; keeps the publisher a second so that its samples are read before it goes.
fn forge(prefix: &str, service: &str, msgs: &[IslandMsg]) {
    let t0 = Instant::now();
    let inj = loop {
        match Injector::open(prefix, service) {
            Ok(i) => break i,
            Err(e) => {
                assert!(
                    t0.elapsed() < Duration::from_secs(20),
                    "open {service}: {e}"
                );
                std::thread::sleep(Duration::from_millis(20));
            }
        }
    };
    for m in msgs {
        while let Err(e) = inj.send(m) {
            assert!(
                t0.elapsed() < Duration::from_secs(20),
                "send to {service}: {e}"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    std::thread::sleep(Duration::from_secs(1));
}

fn ids(args: &[String]) -> (u64, u64) {
    let hex = |s: String| u64::from_str_radix(&s, 16).expect("hex");
    (hex(arg(args, "--run-id")), hex(arg(args, "--config-hash")))
}

fn msg(kind: u32, (run_id, config_hash): (u64, u64)) -> IslandMsg {
    let mut m = IslandMsg::new(kind);
    m.run_id = run_id;
    m.config_hash = config_hash;
    m
}

fn assert_identical(out: &Path, o: &std::process::Output) {
    assert!(o.status.success(), "{}", stderr(o));
    assert!(
        island_files(out) == *reference(),
        "the run must end byte-identical to an undisturbed one; stderr: {}",
        stderr(o)
    );
}

#[test]
fn forged_results_hellos_and_errors_to_the_coordinator_are_discarded_and_counted() {
    let want = reference();
    assert_eq!(want.len(), ISLAND_FILES.len());
    let id = run_id();
    let d = temp_dir("forged-results");
    let out = d.join("r");
    let child = start(&out, 2, id);
    let workers = workers_of(child.id(), 2);
    let ids = ids(&workers[0].1);
    let prefix = arg(&workers[0].1, "--prefix");
    let mut forged = Vec::new();
    // A result for island 0 of each of the first 20 epochs: a fake objective 1e-9, and a
    // population of 2 (it would shrink the island from 40). Valid in every field a message
    // can be checked by on its own.
    for epoch in 0..20u32 {
        let mut m = msg(kind::EPOCH_RESULT, ids);
        m.epoch = epoch;
        m.island = 0;
        m.worker = 0;
        m.generations = 5;
        m.initial = u32::from(epoch == 0);
        m.n_stats = 5 + m.initial;
        m.population = 2;
        m.generation = 5 * u64::from(epoch + 1);
        m.members[..2].copy_from_slice(&[1, 2]);
        m.objectives[..2].copy_from_slice(&[1e-9, 1e-9]);
        m.best_chromosome = 1;
        m.best_objective = 1e-9;
        forged.push(m);
    }
    // Hellos: a wrong run id, a NaN objective, an oversized population, a bad hash, and a
    // perfect one claiming to be worker 1; an error report that would have failed the run.
    let mut h = msg(kind::HELLO, ids);
    h.run_id ^= 1;
    forged.push(h);
    let mut h = msg(kind::HELLO, ids);
    h.best_objective = f64::NAN;
    h.objectives[0] = f64::NAN;
    forged.push(h);
    let mut h = msg(kind::HELLO, ids);
    h.population = 5000;
    forged.push(h);
    let mut h = msg(kind::HELLO, ids);
    h.config_hash ^= 0xdead;
    forged.push(h);
    let mut h = msg(kind::HELLO, ids);
    h.worker = 1;
    forged.push(h);
    let mut e = msg(kind::ERROR, ids);
    e.set_text("forged failure");
    forged.push(e);
    forge(&prefix, COORDINATOR_SERVICE, &forged);
    let o = child.wait_with_output().expect("wait");
    assert_identical(&out, &o);
    let t = timing(&out);
    assert_eq!(
        t["invalid_messages"].as_u64(),
        Some(forged.len() as u64),
        "every forged message is counted; stderr: {}",
        stderr(&o)
    );
    assert_eq!(t["worker_respawns"], 0, "no real worker is blamed");
    let e = stderr(&o);
    assert!(
        e.contains("discarded") && e.contains("not a worker of this run"),
        "{e}"
    );
    assert!(ridega::fabric::leftovers::shm_files(&prefix).is_empty());
}

#[test]
fn a_forged_shutdown_or_request_to_a_worker_is_ignored() {
    reference();
    let id = run_id();
    let d = temp_dir("forged-shutdown");
    let out = d.join("r");
    let child = start(&out, 2, id);
    let workers = workers_of(child.id(), 2);
    let ids = ids(&workers[0].1);
    let prefix = arg(&workers[0].1, "--prefix");
    let mut req = msg(kind::EPOCH_REQUEST, ids);
    req.config_hash ^= 1; // a bad-hash request: the worker used to answer with an ERROR
    req.population = 40;
    let shutdown = msg(kind::SHUTDOWN, ids);
    for k in 0..2 {
        forge(&prefix, &worker_service(k), &[shutdown, req]);
    }
    let still: Vec<bool> = workers
        .iter()
        .map(|(pid, _)| Path::new(&format!("/proc/{pid}")).exists())
        .collect();
    let o = child.wait_with_output().expect("wait");
    assert_identical(&out, &o);
    assert_eq!(
        still,
        [true, true],
        "both workers outlive the forged shutdown"
    );
    let t = timing(&out);
    assert_eq!(t["worker_respawns"], 0, "{}", stderr(&o));
    let e = stderr(&o);
    assert_eq!(
        e.matches("ignored a message").count(),
        4,
        "each worker ignores the shutdown and the request: {e}"
    );
    assert!(ridega::fabric::leftovers::shm_files(&prefix).is_empty());
}

#[test]
fn a_frozen_worker_is_detected_killed_and_replaced() {
    reference();
    let id = run_id();
    let d = temp_dir("forged-stop");
    let out = d.join("r");
    let child = start(&out, 2, id);
    let workers = workers_of(child.id(), 2);
    let prefix = arg(&workers[0].1, "--prefix");
    std::thread::sleep(Duration::from_millis(300));
    let t0 = Instant::now();
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(workers[0].0 as i32),
        nix::sys::signal::Signal::SIGSTOP,
    )
    .expect("SIGSTOP");
    let o = child.wait_with_output().expect("wait");
    let took = t0.elapsed();
    assert_identical(&out, &o);
    let e = stderr(&o);
    assert!(e.contains("used no CPU time"), "{e}");
    let t = timing(&out);
    assert_eq!(t["worker_stalls"], 1, "{e}");
    assert_eq!(t["worker_respawns"], 1, "{e}");
    assert!(took < Duration::from_secs(30), "took {took:?}");
    assert!(!Path::new(&format!("/proc/{}", workers[0].0)).exists());
    assert!(ridega::fabric::leftovers::shm_files(&prefix).is_empty());
}

#[test]
fn a_worker_that_never_says_hello_is_killed_and_replaced() {
    reference();
    let id = run_id();
    let d = temp_dir("forged-nohello");
    let out = d.join("r");
    let t0 = Instant::now();
    let child = start_with(&out, 2, id, &[("RIDEGA_FAULT_WORKER_NO_HELLO", "1")]);
    let o = child.wait_with_output().expect("wait");
    let took = t0.elapsed();
    assert_identical(&out, &o);
    let e = stderr(&o);
    assert!(
        e.contains("worker 1") && e.contains("did not say hello"),
        "{e}"
    );
    let t = timing(&out);
    assert_eq!(t["worker_stalls"], 1, "{e}");
    assert_eq!(t["worker_respawns"], 1, "{e}");
    // Killed at the 30 s hello timeout, long before the 120 s no-result backstop (a loaded
    // machine adds its start-up and run time on top).
    assert!(took < Duration::from_secs(100), "took {took:?}");
    let prefix = ridega::fabric::iceoryx::run_prefix(id);
    assert!(ridega::fabric::leftovers::shm_files(&prefix).is_empty());
}

#[test]
fn stopping_and_continuing_the_whole_run_blames_no_worker() {
    reference();
    let id = run_id();
    let d = temp_dir("forged-stopall");
    let out = d.join("r");
    let child = start(&out, 2, id);
    let mut pids: Vec<u32> = workers_of(child.id(), 2).iter().map(|w| w.0).collect();
    pids.push(child.id());
    std::thread::sleep(Duration::from_millis(300));
    let signal = |s| {
        for &p in &pids {
            let _ = nix::sys::signal::kill(nix::unistd::Pid::from_raw(p as i32), s);
        }
    };
    signal(nix::sys::signal::Signal::SIGSTOP);
    // longer than the CPU-time stall bound
    std::thread::sleep(Duration::from_secs(11));
    signal(nix::sys::signal::Signal::SIGCONT);
    let o = child.wait_with_output().expect("wait");
    assert_identical(&out, &o);
    let t = timing(&out);
    assert_eq!(t["worker_stalls"], 0, "{}", stderr(&o));
    assert_eq!(t["worker_respawns"], 0, "{}", stderr(&o));
}
