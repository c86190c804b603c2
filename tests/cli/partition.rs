//! A network partition under a Zenoh island run (build feature `zenoh`), with real network
//! namespaces and a veth pair: `tests/netns/partition.sh` runs the coordinator and one worker in
//! one namespace, a second worker in another, cuts the veth (`ip link set ... down`) once the run
//! is under way, and checks that the remote worker is reported lost, the run ends on the other
//! worker byte-identical to the in-process run, and `timing.json` counts the loss. A second run
//! (`heal`) brings the link back once the loss is reported: the remote worker must join again
//! and exit 0 on the run's shutdown, and the bytes are the same. The detection times (link down
//! to the coordinator's "worker K lost" line) are printed. The script also measures a SIGKILLed
//! and a SIGSTOPped worker (`--mode kill,freeze`), which this test does not run.
//!
//! Namespaces need root (and a kernel that allows them): without them the test says why and
//! passes; with `RIDEGA_REQUIRE_NETNS=1` that is a failure instead. The binaries are the ones built
//! for this test: `ridega` (CARGO_BIN_EXE_ridega) and the `ridega-worker` next to it, both with
//! Zenoh (`cargo build --release -p ridega-coordinator -p ridega-worker --features zenoh`).

use crate::harness::{root, stderr, stdout, worker_exe};
use std::process::Command;

/// The script's exit code for "cannot run here" (automake's skip).
const SKIP: i32 = 77;

/// Why the test cannot run here, before the script is asked.
fn missing() -> Option<String> {
    let uid = crate::harness::uid();
    if uid != "0" {
        return Some(format!(
            "not root (uid {uid}): network namespaces need CAP_SYS_ADMIN and CAP_NET_ADMIN"
        ));
    }
    None
}

fn skip_or_fail(why: &str) {
    assert!(
        std::env::var("RIDEGA_REQUIRE_NETNS").as_deref() != Ok("1"),
        "RIDEGA_REQUIRE_NETNS=1 but {why}"
    );
    eprintln!("skipped: {why}");
}

#[test]
fn a_cut_link_loses_the_remote_worker_and_the_run_ends_byte_identical() {
    if let Some(why) = missing() {
        skip_or_fail(&why);
        return;
    }
    let worker = worker_exe();
    assert!(
        worker.is_file(),
        "{} not found: build it with `cargo build --release -p ridega-worker --features zenoh` \
         (the same profile and target folder as this test)",
        worker.display()
    );
    let o = Command::new("bash")
        .arg(root().join("tests/netns/partition.sh"))
        .args(["--mode", "cut,heal"])
        .arg(env!("CARGO_BIN_EXE_ridega"))
        .arg(&worker)
        .current_dir(root())
        .output()
        .expect("bash runs");
    let (out, err) = (stdout(&o), stderr(&o));
    if o.status.code() == Some(SKIP) {
        let why = err
            .lines()
            .rev()
            .find_map(|l| l.strip_prefix("partition: SKIP: "))
            .unwrap_or("tests/netns/partition.sh cannot run here")
            .to_string();
        skip_or_fail(&why);
        return;
    }
    eprint!("{err}");
    assert!(
        o.status.success(),
        "tests/netns/partition.sh failed ({:?}):\n{out}{err}",
        o.status.code()
    );
    for mode in ["cut", "heal"] {
        let line = out
            .lines()
            .find(|l| l.starts_with(&format!("partition: {mode} detected in ")))
            .unwrap_or_else(|| {
                panic!("no {mode} detection time in the script's output:\n{out}{err}")
            });
        eprintln!("{line}");
    }
}
