//! One run identity, independent of where files live: a result folder whose `config.toml`
//! repeats the run from any working directory and after the folder is moved (profile roads
//! included), one config hash for every spelling of a path, profile roads through `study` and
//! island runs with workers, and a worker that cannot load its config failing the run at once.

use crate::harness::{
    assert_bad_input, assert_success, dir_entries, generate_args, path, read, ridega, run_id,
    run_ok, stderr, stdout, temp_dir, with_faults, TestDir, ISLAND_FILES, TWO_ISLANDS,
};
use std::path::Path;
use std::process::Output;

/// A measured-profile scenario at a path relative to the config, a small GA, a short window.
fn profile_config(path: &str) -> String {
    format!(
        "seed = 1\n\
         [bounds]\n\
         ksp = {{ lo = 10000.0, hi = 40000.0, precision = 1.0 }}\n\
         csp = {{ lo = 1800.0, hi = 2500.0, precision = 0.1 }}\n\
         kse = {{ lo = 3000.0, hi = 6500.0, precision = 1.0 }}\n\
         cse = {{ lo = 1000.0, hi = 3000.0, precision = 1.0 }}\n\
         [simulation]\n\
         dt = 1e-3\n\
         window = 0.5\n\
         [ga]\n\
         population = 10\n\
         max_generations = 3\n\
         window = 0\n\
         [[scenario]]\n\
         name = \"site\"\n\
         road = \"profile\"\n\
         speed_kmh = 36.0\n\
         path = \"{path}\"\n\
         metric = \"wk_rms\"\n"
    )
}

/// `<root>/cfg/site.toml` naming `<root>/cfg/site.csv` as `site.csv` (relative to the config).
fn site(tag: &str) -> TestDir {
    let root = temp_dir(tag);
    let cfg = root.join("cfg");
    std::fs::create_dir_all(&cfg).unwrap();
    run_ok(&generate_args(
        "C",
        "200",
        &[
            "--seed",
            "3",
            "--out",
            cfg.join("site.csv").to_str().unwrap(),
        ],
    ));
    std::fs::write(cfg.join("site.toml"), profile_config("site.csv")).unwrap();
    root
}

/// `ridega ARGS` run from `cwd`.
/// `ridega run --config <config> --out <out> --quiet` from `cwd`.
fn run_quiet_in(cwd: &Path, config: &str, out: &str) -> Output {
    run_in(cwd, &["run", "--config", config, "--out", out, "--quiet"])
}

/// `ridega study --config <config> --runs 2 --out <out> --quiet` from `cwd`.
fn study_in(cwd: &Path, config: &str, out: &str) -> Output {
    run_in(
        cwd,
        &[
            "study", "--config", config, "--runs", "2", "--out", out, "--quiet",
        ],
    )
}

fn run_in(cwd: &Path, args: &[&str]) -> Output {
    ridega()
        .current_dir(cwd)
        .args(args)
        .output()
        .expect("ridega runs")
}

fn hash_of(result: &Path) -> String {
    let r: serde_json::Value = serde_json::from_str(&read(&result.join("result.json"))).unwrap();
    r["config_hash"].as_str().expect("config_hash").to_string()
}

#[test]
fn a_result_folder_repeats_a_profile_run_from_any_directory_and_after_a_move() {
    let root = site("id-repeat");
    // Run from the config's parent, the config and the output named relative to it.
    let o = run_in(
        &root,
        &["run", "--config", "cfg/site.toml", "--out", "a", "--quiet"],
    );
    assert_success(&o, "run");
    let a = root.join("a");
    // The folder is self-contained: the profile is copied and named relative to the folder.
    assert_eq!(
        std::fs::read(a.join("profiles/0/site.csv")).unwrap(),
        std::fs::read(root.join("cfg/site.csv")).unwrap()
    );
    let cfg_text = read(&a.join("config.toml"));
    assert!(
        cfg_text.contains("path = \"profiles/0/site.csv\""),
        "{cfg_text}"
    );
    // Repeated from a third directory by the folder's config.toml: the same bytes.
    let elsewhere = temp_dir("id-elsewhere");
    let b = root.join("b");
    let o = run_quiet_in(
        &elsewhere,
        a.join("config.toml").to_str().unwrap(),
        b.to_str().unwrap(),
    );
    assert_success(&o, "run --config <result>/config.toml");
    for f in ["result.json", "generations.csv", "config.toml"] {
        assert_eq!(read(&a.join(f)), read(&b.join(f)), "{f}");
    }
    assert_eq!(
        std::fs::read(b.join("profiles/0/site.csv")).unwrap(),
        std::fs::read(root.join("cfg/site.csv")).unwrap()
    );
    // After the folder is moved (and the original profile is gone), from inside the folder.
    let moved = elsewhere.join("moved");
    std::fs::rename(&a, &moved).unwrap();
    std::fs::remove_dir_all(root.join("cfg")).unwrap();
    let c = elsewhere.join("c");
    let o = run_quiet_in(&moved, "config.toml", c.to_str().unwrap());
    assert_success(&o, "run from a moved folder");
    assert_eq!(
        read(&moved.join("result.json")),
        read(&c.join("result.json"))
    );
    // `simulate` of the moved folder's config reports the run's hash.
    let doc: serde_json::Value = serde_json::from_str(&stdout(&run_in(
        &elsewhere,
        &[
            "simulate",
            "--config",
            "moved/config.toml",
            "--format",
            "json",
        ],
    )))
    .expect("simulate json");
    assert_eq!(doc["config_hash"].as_str(), Some(hash_of(&c).as_str()));
}

#[test]
fn three_spellings_of_one_config_path_give_one_hash() {
    let root = site("id-spellings");
    let abs = root.join("cfg/site.toml");
    let hash = |cwd: &Path, config: &str| -> String {
        let o = run_in(cwd, &["simulate", "--config", config, "--format", "json"]);
        assert_success(&o, config);
        let doc: serde_json::Value = serde_json::from_str(&stdout(&o)).expect("json");
        doc["config_hash"].as_str().expect("hash").to_string()
    };
    let h = hash(&root.join("cfg"), "site.toml");
    assert_eq!(h, hash(&root, "cfg/site.toml"));
    assert_eq!(h, hash(&temp_dir("id-cwd"), abs.to_str().unwrap()));
    assert_eq!(h, hash(&root, "./cfg/../cfg/site.toml"));
    // The profile named by an absolute path in the config: the same file, the same identity.
    let other = root.join("other.toml");
    let p = root.join("cfg/site.csv");
    std::fs::write(&other, profile_config(p.to_str().unwrap())).unwrap();
    assert_eq!(h, hash(&root, "other.toml"));
    // And a run's result.json carries that hash.
    let out = root.join("r");
    let o = run_quiet_in(&root, "cfg/site.toml", out.to_str().unwrap());
    assert_success(&o, "run");
    assert_eq!(hash_of(&out), h);
}

#[test]
fn a_study_on_a_profile_road_runs_from_another_directory() {
    let root = site("id-study");
    let out = root.join("s");
    let o = study_in(&root.join("cfg"), "site.toml", out.to_str().unwrap());
    assert_success(&o, "study");
    assert!(out.join("table.md").is_file());
    for k in ["1", "2"] {
        let run = out.join("runs").join(k);
        assert!(run.join("profiles/0/site.csv").is_file(), "run {k}");
        assert!(run.join("result.json").is_file(), "run {k}");
    }
    // Started again from elsewhere with another spelling: the runs are kept, the files the same.
    let before = read(&out.join("summary.csv"));
    let o = study_in(&root, "cfg/site.toml", out.to_str().unwrap());
    assert_success(&o, "study again");
    assert_eq!(read(&out.join("summary.csv")), before);
}

fn island_run(root: &Path, out: &Path, workers: usize, env: &[(&str, &str)]) -> Output {
    let mut c = ridega();
    c.current_dir(root)
        .args([
            "run",
            "--config",
            "cfg/site.toml",
            "--quiet",
            "--out",
            path(out),
        ])
        .args(TWO_ISLANDS)
        .args(["--set", &format!("islands.workers={workers}")]);
    run_id().set(&mut c);
    for (k, v) in env {
        c.env(k, v);
    }
    with_faults(&c).output().expect("ridega runs")
}

#[test]
fn an_island_run_on_a_profile_road_with_workers_equals_the_in_process_run() {
    let root = site("id-islands");
    let (w0, w2) = (root.join("w0"), root.join("w2"));
    assert_success(&island_run(&root, &w0, 0, &[]), "islands.workers = 0");
    let o = island_run(&root, &w2, 2, &[]);
    assert_success(&o, "islands.workers = 2");
    assert!(!stderr(&o).contains("died"), "{}", stderr(&o));
    for f in ISLAND_FILES {
        assert_eq!(read(&w0.join(f)), read(&w2.join(f)), "{f}");
    }
    // Stopped after epoch 1 and resumed from another directory: the folder's own profile copy
    // is read (by the workers too) and the run ends the same.
    let r = root.join("r");
    let o = island_run(&root, &r, 2, &[("RIDEGA_FAULT_SIGTERM_AT_EPOCH", "1")]);
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    let elsewhere = temp_dir("id-resume");
    let o = ridega()
        .current_dir(&*elsewhere)
        .args(["run", "--quiet", "--resume", r.to_str().unwrap()])
        .env("RIDEGA_RUN_ID", run_id().to_string())
        .output()
        .expect("ridega runs");
    assert_success(&o, "--resume");
    for f in ISLAND_FILES {
        assert_eq!(read(&w0.join(f)), read(&r.join(f)), "{f} after resume");
    }
}

#[test]
fn a_worker_that_cannot_load_its_config_fails_the_run_at_once() {
    use std::os::unix::fs::PermissionsExt;
    let root = site("id-worker-config");
    // A stand-in worker that fails the way a worker with a bad config does (exit 2 before its
    // hello), counting its starts.
    let starts = root.join("starts");
    let fake = root.join("fake-worker");
    std::fs::write(
        &fake,
        format!("#!/bin/sh\necho start >> '{}'\nexit 2\n", starts.display()),
    )
    .unwrap();
    std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o755)).unwrap();
    let out = root.join("r");
    let o = island_run(&root, &out, 2, &[("RIDEGA_WORKER", fake.to_str().unwrap())]);
    assert_bad_input(&o, &["could not load the run's config", "exit status: 2"]);
    let n = read(&starts).lines().count();
    assert!(
        n <= 2,
        "a worker with a config error was respawned: {n} starts"
    );
    assert!(!out.join("result.json").exists());
}

#[test]
fn a_missing_profile_is_bad_input_and_nothing_is_written() {
    let root = temp_dir("id-missing");
    std::fs::create_dir_all(root.join("cfg")).unwrap();
    std::fs::write(root.join("cfg/site.toml"), profile_config("nope.csv")).unwrap();
    let want = root.join("cfg/nope.csv");
    for args in [
        &["run", "--config", "cfg/site.toml", "--out", "out"][..],
        &[
            "study",
            "--config",
            "cfg/site.toml",
            "--runs",
            "2",
            "--out",
            "out",
        ][..],
        &["simulate", "--config", "cfg/site.toml"][..],
    ] {
        let o = run_in(&root, args);
        assert_bad_input(
            &o,
            &["scenario[0].path", "\"nope.csv\"", want.to_str().unwrap()],
        );
        assert_eq!(dir_entries(&root), ["cfg"], "{args:?} wrote nothing");
    }
}
