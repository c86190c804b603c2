//! Fault injection for the reliability tests: a hook named `X` is armed by the environment
//! variable `RIDEGA_FAULT_X`, in a process that called [`arm`] first.
//!
//! Only the test-only binaries `ridega-faulty` and `ridega-worker-faulty` (the workspace package
//! `faulty/`, never published or installed) call [`arm`], before they run the same mains as
//! `ridega` and `ridega-worker`. `ridega` and `ridega-worker` never do, so no environment
//! variable can make a user's run misbehave, and the binaries a user builds are the same bytes
//! whether `cargo build --release` or `cargo test --release --workspace` made them (no cargo
//! feature differs between the two builds).

use std::sync::atomic::{AtomicBool, Ordering};

/// Whether this process armed the hooks.
static ARMED: AtomicBool = AtomicBool::new(false);

/// Arms the hooks of this process: from now on [`hook`] reads `RIDEGA_FAULT_<name>`, and an
/// island run starts `ridega-worker-faulty` ([`worker_binary`]). Call it first thing in `main`
/// of a test-only binary, and nowhere else.
pub fn arm() {
    ARMED.store(true, Ordering::SeqCst);
}

/// Whether [`arm`] was called in this process.
pub fn armed() -> bool {
    ARMED.load(Ordering::SeqCst)
}

/// The value of fault hook `name` (`RIDEGA_FAULT_<name>`) when this process armed the hooks;
/// `None` otherwise, whatever the environment holds.
pub fn hook(name: &str) -> Option<String> {
    if !armed() {
        return None;
    }
    std::env::var(format!("RIDEGA_FAULT_{name}")).ok()
}

/// The worker binary an island run starts next to itself: `ridega-worker`, or its test-only
/// twin `ridega-worker-faulty` when this process armed the hooks (so a worker's hooks are armed
/// exactly when its coordinator's are).
pub fn worker_binary() -> &'static str {
    if armed() {
        "ridega-worker-faulty"
    } else {
        "ridega-worker"
    }
}
