//! The island model end to end: determinism across worker counts and threads, crash recovery
//! with a real SIGKILL, stop and resume, isolation of concurrent runs, the output files.
//!
//! Every run that uses iceoryx2 gets its own namespace: `RIDEGA_RUN_ID` fixes the run id, so the
//! test knows the run's shared-memory prefix and can check that nothing of it is left behind.

use crate::harness::{
    assert_bad_input, assert_no_shm, assert_same_files, assert_success, island_cmd, island_files,
    read, read_json, ridega, run_id, stderr, temp_dir, with_faults, Proc, MIXED, SMALL,
};
use std::path::Path;
use std::process::Output;

/// The paper-islands run of [`SMALL`] into `out` (`--force`) on `workers` workers with `extra`
/// arguments and `env`, under its own run id; returns its output and shared-memory prefix.
fn island_run(
    out: &Path,
    workers: usize,
    extra: &[&str],
    env: &[(&str, String)],
) -> (Output, String) {
    let id = run_id();
    let mut c = island_cmd(out, SMALL);
    c.arg("--force")
        .args(["--set", &format!("islands.workers={workers}")])
        .args(extra);
    id.set(&mut c);
    for (k, v) in env {
        c.env(k, v);
    }
    let o = with_faults(&c).output();
    (o.expect("ridega runs"), id.prefix())
}

fn reference(d: &Path, seed: &str) -> Vec<String> {
    let out = d.join(format!("ref-{seed}"));
    let (o, _) = island_run(&out, 0, &["--seed", seed], &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    island_files(&out)
}

#[test]
fn slow_determinism_island_results_identical_for_workers_0_1_2_n_threads_1_2_and_repeats() {
    let d = temp_dir("isl-det");
    for seed in ["1", "7"] {
        let want = reference(&d, seed);
        for (workers, threads) in [(0, "1"), (1, "2"), (2, "1"), (2, "2"), (4, "2"), (2, "2")] {
            let out = d.join(format!("s{seed}-w{workers}-t{threads}"));
            let (o, p) = island_run(
                &out,
                workers,
                &["--seed", seed],
                &[("RAYON_NUM_THREADS", threads.to_string())],
            );
            assert!(o.status.success(), "W={workers}: {}", stderr(&o));
            let what = format!("seed {seed}, W={workers}, threads {threads}");
            assert_same_files(&out, &want, &what, &stderr(&o));
            assert_no_shm(&p);
        }
    }
    assert_ne!(
        reference(&d, "1")[0],
        reference(&d, "7")[0],
        "seeds must differ"
    );
    // The same for a heterogeneous archipelago (GA, DE and CMA-ES islands, Deb's rules,
    // polish): the CMA-ES state and the violations travel with every request and result.
    let out = d.join("mixed-ref");
    let (o, _) = island_run(&out, 0, MIXED, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let want = island_files(&out);
    for (workers, threads) in [(0, "2"), (1, "1"), (2, "2"), (4, "1")] {
        let out = d.join(format!("mixed-w{workers}-t{threads}"));
        let (o, p) = island_run(
            &out,
            workers,
            MIXED,
            &[("RAYON_NUM_THREADS", threads.to_string())],
        );
        assert!(o.status.success(), "mixed W={workers}: {}", stderr(&o));
        assert_eq!(
            island_files(&out),
            want,
            "mixed, W={workers}, threads {threads}"
        );
        assert_no_shm(&p);
    }
    let r: serde_json::Value = serde_json::from_str(&want[0]).expect("result.json");
    assert!(
        r["search_best"].is_object() && r["polish"].is_object(),
        "{r}"
    );
}

#[test]
fn island_outputs_have_their_contract() {
    let d = temp_dir("isl-out");
    let out = d.join("r");
    let (o, p) = island_run(&out, 2, &[], &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_no_shm(&p);
    assert!(
        !out.join("checkpoint.bin").exists(),
        "a finished run keeps no checkpoint"
    );
    let r = read_json(&out.join("result.json"));
    let table = r["islands"].as_array().expect("island table");
    assert_eq!(table.len(), 4);
    let best = r["best"]["objective"]["value"].as_f64().expect("best");
    let island_best = table
        .iter()
        .map(|i| i["objective"].as_f64().expect("objective"))
        .fold(f64::INFINITY, f64::min);
    assert_eq!(best, island_best);
    let evals: u64 = table
        .iter()
        .map(|i| i["evaluations"].as_u64().expect("evals"))
        .sum();
    assert_eq!(r["evaluations"].as_u64(), Some(evals));
    assert_eq!(r["generations"], 20);

    let epochs = read(&out.join("epochs.csv"));
    let mut lines = epochs.lines();
    assert_eq!(
        lines.next(),
        Some("epoch,island,generation,best,mean,digest")
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 4 * 4, "4 epochs x 4 islands");
    for (k, row) in rows.iter().enumerate() {
        assert_eq!(row[0], (k / 4).to_string());
        assert_eq!(row[1], (k % 4).to_string());
        assert_eq!(row[2], (5 * (k / 4 + 1)).to_string());
        assert_eq!(row[5].len(), 16);
        assert!(u64::from_str_radix(row[5], 16).is_ok());
    }
    let mig = read(&out.join("migrations.csv"));
    let mut lines = mig.lines();
    assert_eq!(
        lines.next(),
        Some("epoch,from,to,chromosome,objective,accepted")
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    // Ring, 2 migrants, after each epoch but the last.
    assert_eq!(rows.len(), 3 * 4 * 2);
    for row in &rows {
        let (from, to): (usize, usize) =
            (row[1].parse().expect("from"), row[2].parse().expect("to"));
        assert_eq!(to, (from + 1) % 4, "ring");
        assert_eq!(row[3].len(), 51);
        assert!(row[5] == "true" || row[5] == "false");
    }
    let timing = read_json(&out.join("timing.json"));
    assert_eq!(timing["workers"], 2);
    assert_eq!(timing["ipc_prefix"], p.as_str());
    // The workers' kernel time comes back with their results; each worker runs the cores
    // shared out (or RAYON_NUM_THREADS) threads.
    assert!(
        timing["worker_threads"].as_u64().is_some_and(|t| t >= 1),
        "{timing}"
    );
    assert!(
        timing["worker_kernel_seconds"]
            .as_f64()
            .is_some_and(|k| k > 0.0),
        "{timing}"
    );
    let share = timing["kernel_share"].as_f64().expect("kernel_share");
    assert!(share > 0.0 && share <= 1.0 + 1e-9, "{timing}");
}

#[test]
fn crash_recovery_sigkill_of_a_worker_mid_run_gives_the_same_result() {
    let d = temp_dir("isl-crash");
    let want = reference(&d, "3");
    let out = d.join("crashed");
    // The coordinator SIGKILLs worker 0 right after handing out epoch 1.
    let (o, p) = island_run(
        &out,
        2,
        &["--seed", "3"],
        &[("RIDEGA_FAULT_KILL_WORKER", "1:0".to_string())],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("worker 0 died"), "{}", stderr(&o));
    assert_eq!(
        island_files(&out),
        want,
        "a recovered run ends byte-identical to an undisturbed one"
    );
    assert_no_shm(&p);
    // A mixed archipelago too: the resent request carries the CMA-ES state.
    let (o, _) = island_run(&d.join("mixed-ref"), 0, MIXED, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = d.join("mixed-crashed");
    let (o, p) = island_run(
        &out,
        2,
        MIXED,
        &[("RIDEGA_FAULT_KILL_WORKER", "1:0".to_string())],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(island_files(&out), island_files(&d.join("mixed-ref")));
    assert_no_shm(&p);
}

#[test]
fn a_worker_that_keeps_dying_is_reported_after_bounded_retries() {
    let d = temp_dir("isl-dying");
    let out = d.join("r");
    let (o, p) = island_run(
        &out,
        2,
        &["--set", "islands.max_restarts=2"],
        &[("RIDEGA_FAULT_WORKER_EXIT", "3".to_string())],
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("died 3 times")
            && e.contains("islands.max_restarts = 2")
            && e.contains("exit status: 3"),
        "{e}"
    );
    assert!(!out.join("result.json").exists());
    assert_no_shm(&p);
}

fn interrupted_then_resumed(workers: usize, extra: &[&str]) {
    let d = temp_dir(&format!("isl-resume-{workers}"));
    let mut args = vec!["--seed", "5"];
    args.extend(extra);
    let reference = d.join("ref");
    let (o, _) = island_run(&reference, 0, &args, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let want = island_files(&reference);
    let out = d.join("r");
    let (o, p) = island_run(
        &out,
        workers,
        &args,
        &[("RIDEGA_FAULT_SIGTERM_AT_EPOCH", "2".to_string())],
    );
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    assert!(stderr(&o).contains("--resume"), "{}", stderr(&o));
    assert!(out.join("checkpoint.bin").exists());
    assert!(!out.join("result.json").exists());
    assert_no_shm(&p);
    let id = run_id();
    let o = id
        .set(ridega().args(["run", "--quiet", "--resume"]).arg(&out))
        .output()
        .expect("resume runs");
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        island_files(&out),
        want,
        "a resumed run ends byte-identical to an uninterrupted one"
    );
    assert!(!out.join("checkpoint.bin").exists());
    assert_no_shm(&id.prefix());
}

#[test]
fn sigterm_leaves_a_checkpoint_and_resume_ends_identical_on_workers() {
    interrupted_then_resumed(2, &[]);
}

#[test]
fn sigterm_leaves_a_checkpoint_and_resume_ends_identical_in_process() {
    interrupted_then_resumed(0, &[]);
}

#[test]
fn sigterm_and_resume_of_a_mixed_archipelago_end_identical() {
    // The checkpoint carries the CMA-ES state and the violations.
    interrupted_then_resumed(0, MIXED);
}

#[test]
fn resume_refuses_a_folder_without_a_checkpoint_or_of_another_config() {
    let d = temp_dir("isl-resume-bad");
    let o = ridega()
        .args(["run", "--resume"])
        .arg(&d)
        .output()
        .expect("runs");
    assert_bad_input(&o, &["--resume", "config.toml"]);
    let out = d.join("r");
    let (o, _) = island_run(
        &out,
        0,
        &[],
        &[("RIDEGA_FAULT_SIGTERM_AT_EPOCH", "1".to_string())],
    );
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    let cfg = std::fs::read_to_string(out.join("config.toml")).expect("config");
    std::fs::write(out.join("config.toml"), cfg.replace("seed = 1", "seed = 2")).expect("edit");
    let o = ridega()
        .args(["run", "--resume"])
        .arg(&out)
        .output()
        .expect("runs");
    assert_bad_input(&o, &["checkpoint belongs to config"]);
}

#[test]
fn four_concurrent_runs_never_interfere_and_leave_nothing_in_dev_shm() {
    let d = temp_dir("isl-iso");
    let seeds = ["11", "11", "12", "13"];
    let wants: Vec<Vec<String>> = seeds.iter().map(|s| reference(&d, s)).collect();
    let mut children = Vec::new();
    for (k, seed) in seeds.iter().enumerate() {
        let id = run_id();
        let out = d.join(format!("c{k}"));
        let mut c = island_cmd(&out, SMALL);
        c.args(["--seed", seed, "--set", "islands.workers=2"]);
        id.set(&mut c);
        children.push((Proc::spawn(c), out, id.prefix()));
    }
    for (k, (child, out, p)) in children.into_iter().enumerate() {
        assert_success(&child.output(&format!("run {k}")), &format!("run {k}"));
        assert_eq!(island_files(&out), wants[k], "run {k} (seed {})", seeds[k]);
        assert_no_shm(&p);
    }
}

#[test]
fn bad_island_settings_are_bad_input() {
    let d = temp_dir("isl-bad");
    let out = d.join("r");
    for (set, needle) in [
        ("islands.workers=5", "islands.workers"),
        ("islands.count=0", "islands.count"),
        ("islands.interval=0", "islands.interval"),
        ("islands.interval=1000", "islands.interval"),
        ("islands.topology=[[0,9]]", "islands.topology[0]"),
        ("islands.topology=\"torus\"", "topology"),
        ("islands.migrants=20", "islands.migrants"),
        (
            "islands.island=[{index=7,mutation_rate=0.1}]",
            "islands.island[0].index",
        ),
        ("islands.island=[{index=1,mutation_rate=2.0}]", "island 1"),
        ("islands.replacement=\"best\"", "best"),
    ] {
        let (o, _) = island_run(&out, 0, &["--set", set], &[]);
        assert_bad_input(&o, &[needle]);
        assert!(!out.join("result.json").exists(), "{set}");
    }
    let (o, _) = island_run(&out, 2, &[], &[("RIDEGA_RUN_ID", "xyz".to_string())]);
    assert_bad_input(&o, &["RIDEGA_RUN_ID"]);
}

#[test]
fn heterogeneous_islands_use_their_own_settings() {
    let d = temp_dir("isl-het");
    let a = d.join("a");
    let b = d.join("b");
    let (o, _) = island_run(&a, 0, &[], &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (o, _) = island_run(
        &b,
        0,
        &[
            "--set",
            "islands.island=[{index=2,mutation_rate=0.05,selection=\"tournament\"}]",
        ],
        &[],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let ea = std::fs::read_to_string(a.join("epochs.csv")).expect("a");
    let eb = std::fs::read_to_string(b.join("epochs.csv")).expect("b");
    // Epoch 0: islands 0, 1 and 3 evolve alone and identically; island 2 differs.
    let row = |s: &str, k: usize| s.lines().nth(1 + k).map(str::to_string);
    for k in [0, 1, 3] {
        assert_eq!(row(&ea, k), row(&eb, k), "island {k}");
    }
    assert_ne!(row(&ea, 2), row(&eb, 2));
}
