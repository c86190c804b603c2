//! Results do not depend on the build that wrote them, and the binary a user
//! runs is the one `cargo build --release` makes, with no fault hooks, also after the test build.
//!
//! Two builds of the same source are at hand here: `ridega` and the test-only `ridega-faulty`
//! (package `faulty/`, which arms the fault hooks and lists `fault-injection` among its
//! features). Run on the same config and seed without any fault set, they must write the same
//! `result.json` and CSVs; only `timing.json` says which binary ran. (Before, `result.json`
//! recorded `build.features`: a default and a `zenoh` build differed at byte 160.)
//!
//! That `cargo test --release --workspace` leaves `target/release/ridega` byte for byte as
//! `cargo build --release` made it is checked by `.ci/run` (hashes before and after the tests,
//! and after a new `cargo build --release`); a test cannot run cargo itself.

use crate::harness::SMALL;
use crate::harness::{
    faulty_exe, island_files, ridega, ridega_faulty, stderr, stdout, temp_dir, worker_exe,
    PAPER_ISLANDS,
};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// `configs/paper-islands.toml` run small into `out` by `c` (ridega or ridega-faulty).
fn island_run(mut c: Command, out: &Path, workers: usize, env: &[(&str, &str)]) -> Output {
    c.args(["run", "--config", PAPER_ISLANDS, "--quiet"])
        .args(["--force", "--seed", "5", "--out"])
        .arg(out)
        .args(SMALL)
        .args(["--set", &format!("islands.workers={workers}")])
        .envs(env.iter().copied());
    c.output().expect("runs")
}

/// The `build` object of a run's timing.json.
fn timing_build(out: &Path) -> serde_json::Value {
    let t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("timing.json")).expect("timing"))
            .expect("timing.json is JSON");
    t.get("build")
        .cloned()
        .unwrap_or_else(|| panic!("timing.json has no build: {t}"))
}

#[test]
fn result_json_is_the_same_bytes_whichever_build_wrote_it() {
    let d = temp_dir("build-same");
    let (plain, test_build): (PathBuf, PathBuf) = (d.join("ridega"), d.join("ridega-faulty"));
    for (c, out) in [(ridega(), &plain), (ridega_faulty(), &test_build)] {
        let o = island_run(c, out, 0, &[]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    assert_eq!(island_files(&plain), island_files(&test_build));
    let result = std::fs::read_to_string(plain.join("result.json")).expect("result.json");
    let r: serde_json::Value = serde_json::from_str(&result).expect("result.json is JSON");
    assert!(r.get("build").is_none(), "result.json names its build: {r}");
    assert_eq!(r["version"], env!("CARGO_PKG_VERSION"));
    // timing.json says which binary ran each: the builds do differ.
    let (a, b) = (timing_build(&plain), timing_build(&test_build));
    let features = |v: &serde_json::Value| v["features"].to_string();
    assert!(!features(&a).contains("fault-injection"), "{a}");
    assert!(features(&b).contains("fault-injection"), "{b}");
    for k in ["version", "commit", "rustc", "isa"] {
        assert!(a[k].is_string() && a[k] == b[k], "{k}: {a} / {b}");
    }
}

#[test]
fn the_users_ridega_ignores_every_fault_variable() {
    let d = temp_dir("build-nofault");
    let reference = d.join("ref");
    let o = island_run(ridega(), &reference, 0, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    // What the reliability tests arm in ridega-faulty: a SIGTERM after epoch 1, a SIGKILL of
    // worker 0 after epoch 1, a worker that exits on its first request.
    let faults = [
        ("RIDEGA_FAULT_SIGTERM_AT_EPOCH", "1"),
        ("RIDEGA_FAULT_KILL_WORKER", "1:0"),
        ("RIDEGA_FAULT_WORKER_EXIT", "3"),
    ];
    let out = d.join("plain");
    let o = island_run(ridega(), &out, 2, &faults);
    assert_eq!(
        o.status.code(),
        Some(0),
        "ridega obeyed a fault: {}",
        stderr(&o)
    );
    assert!(!stderr(&o).contains("died"), "{}", stderr(&o));
    assert_eq!(island_files(&out), island_files(&reference));
    // The same variable does stop the test-only twin (so the one above was live).
    let o = island_run(ridega_faulty(), &d.join("faulty"), 0, &faults[..1]);
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
}

#[test]
fn version_lists_fault_injection_only_for_the_test_only_binaries() {
    let ridega_exe = PathBuf::from(env!("CARGO_BIN_EXE_ridega"));
    for (exe, armed) in [
        (ridega_exe.clone(), false),
        (worker_exe(), false),
        (faulty_exe(), true),
        (ridega_exe.with_file_name("ridega-worker-faulty"), true),
    ] {
        let o = Command::new(&exe)
            .arg("--version")
            .env_clear()
            .output()
            .expect("runs");
        assert!(o.status.success(), "{}: {}", exe.display(), stderr(&o));
        let text = stdout(&o);
        let features = text
            .lines()
            .find(|l| l.starts_with("features:"))
            .unwrap_or_else(|| panic!("{} --version: {text}", exe.display()));
        assert_eq!(
            features.contains("fault-injection"),
            armed,
            "{}: {features}",
            exe.display()
        );
    }
}
