//! Trust of messages: real forged messages published into a live
//! run's iceoryx2 services by this test process, as any process of the same user could (it
//! reads the run id and config hash from a worker's command line, as from `ps`), and a worker
//! frozen with SIGSTOP. Each run must end byte-identical to an undisturbed one.

use crate::harness::{
    count, island_cmd, island_files, read_json, run_id, stderr, temp_dir, with_faults, Proc, RunId,
    TestDir, ISLAND_FILES,
};
use ridega::fabric::iceoryx::{worker_service, Injector, COORDINATOR_SERVICE};
use ridega::fabric::wire::{kind, IslandMsg};
use std::path::{Path, PathBuf};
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

fn start(out: &Path, workers: usize, id: RunId) -> Proc {
    start_with(out, workers, id, &[])
}

fn start_with(out: &Path, workers: usize, id: RunId, env: &[(&str, &str)]) -> Proc {
    let mut c = island_cmd(out, LONG);
    c.envs(env.iter().copied())
        .arg("--force")
        .args(["--set", &format!("islands.workers={workers}")]);
    id.set(&mut c);
    Proc::spawn(with_faults(&c))
}

/// A run of [`LONG`] on 2 workers started after the reference, with `env`: its folder, its
/// output folder, the process and its run id.
fn live(tag: &str, env: &[(&str, &str)]) -> (TestDir, PathBuf, Proc, RunId) {
    reference();
    let id = run_id();
    let d = temp_dir(tag);
    let out = d.join("r");
    let child = start_with(&out, 2, id, env);
    (d, out, child, id)
}

/// Asserts the run's stall and respawn counts in `timing.json`, with its stderr `e`.
fn assert_stalls_respawns(out: &Path, stalls: u64, respawns: u64, e: &str) {
    let t = timing(out);
    assert_eq!(t["worker_stalls"], stalls, "{e}");
    assert_eq!(t["worker_respawns"], respawns, "{e}");
}

/// The undisturbed run's files (in-process, no IPC), computed once.
fn reference() -> &'static Vec<String> {
    static REF: OnceLock<Vec<String>> = OnceLock::new();
    REF.get_or_init(|| {
        let d = temp_dir("forged-ref");
        let out: PathBuf = d.join("r");
        let o = start(&out, 0, run_id()).output("the reference run");
        assert!(o.status.success(), "{}", stderr(&o));
        island_files(&out)
    })
}

fn timing(out: &Path) -> serde_json::Value {
    read_json(&out.join("timing.json"))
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
fn slow_forged_results_hellos_and_errors_to_the_coordinator_are_discarded_and_counted() {
    let want = reference();
    assert_eq!(want.len(), ISLAND_FILES.len());
    let (_d, out, child, _) = live("forged-results", &[]);
    let workers = workers_of(child.pid(), 2);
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
    let o = child.output("the run");
    assert_identical(&out, &o);
    let t = timing(&out);
    assert_eq!(
        count(&t, "invalid_messages"),
        forged.len() as u64,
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
fn slow_a_forged_shutdown_or_request_to_a_worker_is_ignored() {
    let (_d, out, child, _) = live("forged-shutdown", &[]);
    let workers = workers_of(child.pid(), 2);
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
    let o = child.output("the run");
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
fn slow_a_frozen_worker_is_detected_killed_and_replaced() {
    let (_d, out, child, _) = live("forged-stop", &[]);
    let workers = workers_of(child.pid(), 2);
    let prefix = arg(&workers[0].1, "--prefix");
    std::thread::sleep(Duration::from_millis(300));
    let t0 = Instant::now();
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(i32::try_from(workers[0].0).expect("a pid")),
        nix::sys::signal::Signal::SIGSTOP,
    )
    .expect("SIGSTOP");
    let o = child.output("the run");
    let took = t0.elapsed();
    assert_identical(&out, &o);
    let e = stderr(&o);
    assert!(e.contains("used no CPU time"), "{e}");
    assert_stalls_respawns(&out, 1, 1, &e);
    assert!(took < Duration::from_secs(30), "took {took:?}");
    assert!(!Path::new(&format!("/proc/{}", workers[0].0)).exists());
    assert!(ridega::fabric::leftovers::shm_files(&prefix).is_empty());
}

#[test]
fn slow_a_worker_that_never_says_hello_is_killed_and_replaced() {
    let t0 = Instant::now();
    let (_d, out, child, id) = live("forged-nohello", &[("RIDEGA_FAULT_WORKER_NO_HELLO", "1")]);
    let o = child.output("the run");
    let took = t0.elapsed();
    assert_identical(&out, &o);
    let e = stderr(&o);
    assert!(
        e.contains("worker 1") && e.contains("did not say hello"),
        "{e}"
    );
    assert_stalls_respawns(&out, 1, 1, &e);
    // Killed at the 30 s hello timeout, long before the 120 s no-result backstop (a loaded
    // machine adds its start-up and run time on top).
    assert!(took < Duration::from_secs(100), "took {took:?}");
    assert!(id.shm_files().is_empty());
}

#[test]
fn slow_stopping_and_continuing_the_whole_run_blames_no_worker() {
    let (_d, out, child, _) = live("forged-stopall", &[]);
    let mut pids: Vec<u32> = workers_of(child.pid(), 2).iter().map(|w| w.0).collect();
    pids.push(child.pid());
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
    let o = child.output("the run");
    assert_identical(&out, &o);
    assert_stalls_respawns(&out, 0, 0, &stderr(&o));
}
