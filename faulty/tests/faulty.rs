//! The test-only binaries on their own. (Being an integration test of this package also makes
//! `cargo test --workspace` build `ridega-faulty` and `ridega-worker-faulty`, which the
//! coordinator's reliability tests start.)

use std::process::Command;

/// `--version` of a binary of this package.
fn version(exe: &str) -> String {
    let o = Command::new(exe)
        .arg("--version")
        .env_clear()
        .output()
        .expect("runs");
    assert!(o.status.success(), "{exe} --version failed");
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn both_binaries_say_they_carry_armed_fault_hooks() {
    for exe in [
        env!("CARGO_BIN_EXE_ridega-faulty"),
        env!("CARGO_BIN_EXE_ridega-worker-faulty"),
    ] {
        let v = version(exe);
        let features = v
            .lines()
            .find(|l| l.starts_with("features:"))
            .unwrap_or_else(|| panic!("{exe} --version has no features line: {v}"));
        assert!(features.contains("fault-injection"), "{exe}: {v}");
    }
}
