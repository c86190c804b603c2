//! The worker binary on its own. (Being an integration test of this package also makes
//! `cargo test --workspace` build `ridega-worker`, which the coordinator's island tests start.)

use std::process::Command;

fn worker() -> Command {
    Command::new(env!("CARGO_BIN_EXE_ridega-worker"))
}

#[test]
fn help_describes_the_worker() {
    let o = worker().arg("--help").output().expect("runs");
    assert!(o.status.success());
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("--prefix") && s.contains("--config-hash"), "{s}");
}

#[test]
fn a_config_with_another_hash_is_refused_before_any_ipc() {
    let cfg = concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/paper-islands.toml");
    let o = worker()
        .args([
            "--prefix",
            "ridega_test_never_opened_",
            "--worker",
            "0",
            "--workers",
            "1",
            "--run-id",
            "1",
        ])
        .args(["--config", cfg, "--config-hash", "0000000000000000"])
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("hashes to") && e.contains("0000000000000000"),
        "{e}"
    );
    assert!(ridega::fabric::leftovers::shm_files("ridega_test_never_opened_").is_empty());
}
