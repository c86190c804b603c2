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

use crate::harness::zenoh::{
    assert_exits, assert_worker_exits_0, coordinator, endpoint, external_sets, free_port,
    reference, resume_cmd, secret_file, secret_worker, start_external, timing, under_way,
    wait_listening, worker, zenoh_sets, External, LONG,
};
use crate::harness::{
    assert_bad_input, assert_no_shm, assert_same_files, count, dir_entries, island_files, stderr,
    stdout, temp_dir, write_file, Proc, MIXED, SMALL,
};
use std::time::Duration;

/// A Zenoh configuration file that sets nothing.
const EMPTY_ZENOH_FILE: &str = "{\n  // Zenoh's defaults\n}\n";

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

#[test]
fn zenoh_results_are_byte_identical_to_iceoryx2_and_in_process() {
    let want = reference(SMALL, "1");
    let d = temp_dir("zen-det");
    let port = free_port();
    let mut listen2 = zenoh_sets(2);
    listen2.push(format!("islands.listen=\"{}\"", endpoint(port)));
    // A Zenoh file of the user's (here an empty one: Zenoh's defaults), passed to the workers.
    let file = write_file(&d, "zenoh.json5", EMPTY_ZENOH_FILE);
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
fn slow_zenoh_after_a_sigkilled_local_worker_is_respawned_and_the_bytes_are_unchanged() {
    let want = reference(SMALL, "3");
    let d = temp_dir("zen-crash");
    for (epoch_worker, workers) in [("1:0", 2), ("2:1", 2), ("0:0", 1)] {
        let out = d.join(format!("w{workers}-{}", epoch_worker.replace(':', "-")));
        let mut sets = zenoh_sets(workers);
        sets.push("seed=3".to_string());
        let (mut c, prefix) = coordinator(&out, SMALL, &sets);
        // The coordinator SIGKILLs local worker W right after handing out epoch E.
        let o = crate::harness::with_faults(c.env("RIDEGA_FAULT_KILL_WORKER", epoch_worker))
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
fn slow_an_external_worker_sigkilled_mid_run_and_a_third_joining_late_leave_the_bytes_unchanged() {
    let want = reference(LONG, "1");
    let d = temp_dir("zen-ext-kill");
    // The first checkpoint: the run is under way on both workers.
    let (run, a, b) = under_way(&d.join("r"));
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
fn slow_an_external_run_left_without_workers_fails_after_join_timeout_keeps_its_checkpoint_and_resumes_identical(
) {
    let want = reference(LONG, "1");
    let d = temp_dir("zen-ext-none");
    let port = free_port();
    let out = d.join("r");
    let (c, prefix) = coordinator(&out, LONG, &external_sets(1, port, 2));
    let External {
        mut coordinator,
        secret,
        ..
    } = External::listening(Proc::spawn(c), &out, port, prefix.clone());
    let only = secret_worker(port, &secret, "60", &[]);
    coordinator.wait_for_file(&out.join("checkpoint.bin"));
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
    let (c, id) = resume_cmd(&out);
    let run = External::listening(Proc::spawn(c), &out, port, id.prefix());
    let w = run.worker(&[]);
    let err = run.succeed("the resumed external run");
    assert_same_files(&out, &want, "an external run resumed", &err);
    assert!(!out.join("checkpoint.bin").exists());
    assert_worker_exits_0(w, "the resumed run's worker");
}

#[test]
fn slow_a_frozen_external_worker_is_dropped_after_its_lease_and_the_other_finishes_identical() {
    let want = reference(LONG, "1");
    let d = temp_dir("zen-ext-stop");
    let (run, a, b) = under_way(&d.join("r"));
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
    let intruder = secret_worker(run.port, &wrong, "60", &[]);
    // Refused: exit 2, and the refused worker says why.
    assert_exits(
        intruder,
        "the worker with a wrong secret",
        2,
        &["refused", "secret"],
    );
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
    let w = secret_worker(port, &secret, "2", &[]);
    // The message names the endpoint and what is missing.
    let err = assert_exits(
        w,
        "a worker with nobody to join",
        2,
        &[&endpoint(port), "coordinator"],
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
    let mut early = secret_worker(port, &secret, "60", &[]);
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
    assert!(o.stdout.is_empty(), "{}", stdout(&o));
    let last = err.lines().last().unwrap_or_default();
    assert!(last.starts_with("ridega: error: "), "{err}");
    assert!(
        last.contains("islands.join_timeout") && last.contains("ridega-worker --connect"),
        "the error names the key and how to start workers: {err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        !out.exists() || dir_entries(&out).is_empty(),
        "a run that never started leaves nothing: {:?}",
        out.exists().then(|| dir_entries(&out))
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
    assert!(!out.exists(), "nothing written: {:?}", dir_entries(&out));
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
    assert!(!out.exists(), "nothing written: {:?}", dir_entries(&out));
    assert_no_shm(&prefix);
}

#[test]
fn sigint_while_waiting_for_external_workers_exits_130_and_leaves_nothing() {
    let d = temp_dir("zen-sigint");
    let out = d.join("r");
    let port = free_port();
    let (c, prefix) = coordinator(&out, SMALL, &external_sets(2, port, 60));
    let mut coordinator = Proc::spawn(c);
    coordinator.wait_for_file(&out.join("secret"));
    wait_listening(port, &mut coordinator);
    coordinator.signal(nix::sys::signal::Signal::SIGINT);
    let (status, err) = coordinator.finish("the interrupted coordinator");
    assert_eq!(status.code(), Some(130), "{status}; stderr: {err}");
    assert!(err.contains("interrupted"), "{err}");
    assert!(
        !out.exists(),
        "a run stopped before its first epoch leaves nothing: {:?}",
        dir_entries(&out)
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
    assert!(!out.exists(), "{:?}", dir_entries(&out));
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
        let (status, err) = secret_worker(free_port(), &secret, "2", &[("RIDEGA_ISA", v)])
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
    let mixed: Vec<String> = MIXED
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

/// An external worker keeps the run's config in memory once it has loaded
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
    run.coordinator
        .wait_for_file(&run.out.join("checkpoint.bin"));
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
