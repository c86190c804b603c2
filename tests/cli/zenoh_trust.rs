//! Whom an external Zenoh run trusts and waits for (build feature `zenoh`): a peer of the
//! test's own without the run's secret that takes over a killed worker's liveliness token, a
//! coordinator SIGKILLed and resumed while workers hold its secret, and fewer workers than
//! `islands.workers` joining.
//!
//! ```text
//! cargo build --release -p ridega-coordinator -p ridega-worker --features zenoh
//! cargo test --release -p ridega-coordinator --features zenoh --test cli zenoh_trust::
//! ```

use crate::harness::zenoh::{
    assert_worker_exits_0, coordinator, endpoint, external_sets, free_port, mode, reference,
    resume_cmd, secret_worker, start_external, timing, under_way, External, LONG,
};
use crate::harness::{assert_no_shm, assert_same_files, count, temp_dir, Proc, SMALL};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// How long a run may go on after its worker was killed before the test calls it delayed. The
/// run needs seconds; a peer taken for the dead worker held it for the 120 s request deadline.
/// A liveness bound, not a measure of speed.
const DELAYED: Duration = Duration::from_secs(60);

/// How long the test waits for what it watches the run do.
const WATCH: Duration = Duration::from_secs(60);

#[test]
fn a_peer_without_the_secret_holding_a_killed_workers_token_gets_no_work_and_the_run_ends_identical(
) {
    let want = reference(LONG, "1");
    let d = temp_dir("zen-token");
    let mut run = start_external(&d.join("r"), LONG, 2);
    let a = run.worker(&[]);
    let b = run.worker(&[]);
    // The intruder: a Zenoh client of its own on the coordinator's endpoint, without the
    // secret, watching every liveliness token of the run.
    let cfg = ridega::fabric::zenoh::session_config(None, "client", &[], &[endpoint(run.port)])
        .expect("a Zenoh config");
    let intruder = zenoh::open(cfg).wait().expect("the intruder's session");
    let tokens: Arc<Mutex<Vec<(String, bool)>>> = Arc::default();
    let seen = Arc::clone(&tokens);
    let _watch = intruder
        .liveliness()
        .declare_subscriber("ridega/**")
        .history(true)
        .callback(move |s| {
            seen.lock().expect("tokens").push((
                s.key_expr().as_str().to_string(),
                s.kind() == zenoh::sample::SampleKind::Put,
            ));
        })
        .wait()
        .expect("the intruder's liveliness subscriber");
    let workers_up = || {
        let t = tokens.lock().expect("tokens");
        t.iter()
            .filter(|(k, up)| *up && k.contains("/alive/w/"))
            .count()
    };
    run.coordinator
        .wait_until_within("the intruder saw both workers' tokens", WATCH, || {
            workers_up() >= 2
        });
    run.coordinator
        .wait_for_file(&run.out.join("checkpoint.bin"));
    a.signal(nix::sys::signal::Signal::SIGKILL);
    let killed = Instant::now();
    let (status, _) = a.finish("the killed worker");
    assert_eq!(status.code(), None, "killed by a signal");
    let gone = || {
        let t = tokens.lock().expect("tokens");
        t.iter()
            .find(|(k, up)| !*up && k.contains("/alive/w/"))
            .map(|(k, _)| k.clone())
    };
    run.coordinator
        .wait_until_within("the killed worker's token disappeared", WATCH, || {
            gone().is_some()
        });
    let token_key = gone().expect("the dead worker's token");
    // It answers nothing: every query it receives is held, never replied to.
    let held: Arc<Mutex<Vec<zenoh::query::Query>>> = Arc::default();
    let keep = Arc::clone(&held);
    let _silent = intruder
        .declare_queryable(token_key.replace("/alive/w/", "/w/"))
        .callback(move |q| keep.lock().expect("queries").push(q))
        .wait()
        .expect("the intruder's queryable");
    let _token = intruder
        .liveliness()
        .declare_token(&token_key)
        .wait()
        .expect("the intruder's token");
    // The coordinator reacts to the token while the run goes on (before the fix: an epoch
    // request, the fake taken for the dead worker; now: a sealed probe it cannot answer).
    run.coordinator
        .wait_until_within("the coordinator sent the intruder a query", WATCH, || {
            !held.lock().expect("queries").is_empty()
        });
    let out = run.out.clone();
    let err = run.succeed("the run with an intruder on a dead worker's token");
    let after = killed.elapsed();
    assert!(
        after < DELAYED,
        "the intruder delayed the run: it ended {after:.0?} after the kill; stderr: {err}"
    );
    assert_same_files(
        &out,
        &want,
        "an intruder holding a dead worker's token",
        &err,
    );
    let t = timing(&out);
    assert_eq!(
        count(&t, "workers_joined"),
        2,
        "the intruder never counts as a worker: {t}; stderr: {err}"
    );
    assert!(
        !err.contains("worker 2 joined"),
        "the intruder was taken for a worker: {err}"
    );
    assert_worker_exits_0(b, "the surviving worker");
}

#[test]
fn slow_a_resumed_external_run_keeps_the_killed_coordinators_secret_so_waiting_workers_join() {
    let want = reference(LONG, "1");
    let d = temp_dir("zen-kill-resume");
    let out = d.join("r");
    let (run, a, b) = under_way(&out);
    let External {
        coordinator: killed,
        port,
        prefix,
        secret: secret_path,
        ..
    } = run;
    killed.signal(nix::sys::signal::Signal::SIGKILL);
    let (status, _) = killed.finish("the killed coordinator");
    assert_eq!(status.code(), None, "killed by a signal");
    assert!(secret_path.is_file(), "a SIGKILL leaves <out>/secret");
    let secret = std::fs::read_to_string(&secret_path).expect("the secret");
    // New workers read the secret the killed coordinator left and wait for a coordinator; the
    // old ones stay up as well.
    let waiting = || secret_worker(port, &secret_path, "60", &[]);
    let mut c = waiting();
    let mut e = waiting();
    std::thread::sleep(Duration::from_millis(1500));
    assert!(!c.exited() && !e.exited(), "{}{}", c.stderr(), e.stderr());
    let (cmd, id) = resume_cmd(&out);
    let resumed = External::listening(Proc::spawn(cmd), &out, port, id.prefix());
    assert_eq!(
        std::fs::read_to_string(&resumed.secret).expect("the secret"),
        secret,
        "the resumed run uses the secret its workers hold"
    );
    assert_eq!(mode(&resumed.secret), 0o600);
    let err = resumed.succeed("the resumed run");
    assert_same_files(&out, &want, "a killed coordinator resumed", &err);
    assert!(!out.join("checkpoint.bin").exists());
    assert_eq!(count(&timing(&out), "workers_joined"), 2, "{err}");
    assert_worker_exits_0(c, "a worker started after the kill");
    assert_worker_exits_0(e, "the other worker started after the kill");
    assert_no_shm(&prefix);
    drop((a, b));
}

#[test]
fn an_external_run_that_one_of_two_workers_joins_starts_with_it_after_join_timeout() {
    let want = reference(SMALL, "1");
    let d = temp_dir("zen-one-of-two");
    let out = d.join("r");
    let port = free_port();
    let (c, prefix) = coordinator(&out, SMALL, &external_sets(2, port, 3));
    let run = External::listening(Proc::spawn(c), &out, port, prefix);
    let only = secret_worker(port, &run.secret, "60", &[]);
    let err = run.succeed("a run that one of two workers joined");
    assert!(
        err.contains("1 of islands.workers = 2 workers joined") && err.contains("starting with"),
        "the coordinator says it starts with fewer workers: {err}"
    );
    assert_same_files(&out, &want, "one of two external workers", &err);
    assert_eq!(count(&timing(&out), "workers_joined"), 1, "{err}");
    assert_worker_exits_0(only, "the only worker");
}
