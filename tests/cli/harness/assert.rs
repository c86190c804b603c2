//! The assertions the test files share: the bad-input contract, success, an island run's bytes
//! against a reference, no shared memory left, a number read from JSON.

use crate::harness::command::{stderr, stdout};
use crate::harness::fixtures::{island_files, ISLAND_FILES};
use std::path::Path;
use std::process::Output;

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

/// Asserts that a command exited with `code` and named every one of `needles` on stderr;
/// returns its stderr.
pub fn assert_exit(o: &Output, code: i32, needles: &[&str]) -> String {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(code), "exit code; stderr: {err}");
    for n in needles {
        assert!(err.contains(n), "stderr should name {n:?}: {err}");
    }
    err
}

/// Asserts that a command succeeded, naming `what`, its exit code and its stderr otherwise.
pub fn assert_success(o: &Output, what: &str) {
    assert!(
        o.status.success(),
        "{what}: exit {:?}: {}",
        o.status.code(),
        stderr(o)
    );
}

/// Asserts that the run's shared memory (files under `prefix` in /dev/shm) is gone.
pub fn assert_no_shm(prefix: &str) {
    let left = ridega::fabric::leftovers::shm_files(prefix);
    assert!(left.is_empty(), "left in /dev/shm: {left:?}");
}

/// Asserts that the island run in `out` wrote the bytes of `want` (a reference run's
/// [`island_files`]) in every one of [`ISLAND_FILES`], naming `what` and the file that differs,
/// with `log` (the run's stderr).
pub fn assert_same_files(out: &Path, want: &[String], what: &str, log: &str) {
    let got = island_files(out);
    for (k, f) in ISLAND_FILES.iter().enumerate() {
        assert!(
            got[k] == want[k],
            "{what}: {f} differs from the reference run's; stderr: {log}"
        );
    }
}

/// A JSON number as f64 (panics with the key if it is not a number).
pub fn f(v: &serde_json::Value, key: &str) -> f64 {
    v.get(key)
        .and_then(serde_json::Value::as_f64)
        .unwrap_or_else(|| panic!("{key} is not a number in {v}"))
}

/// A JSON whole number (panics with the key if it is not one).
pub fn count(v: &serde_json::Value, key: &str) -> u64 {
    v[key]
        .as_u64()
        .unwrap_or_else(|| panic!("no count {key}: {v}"))
}
