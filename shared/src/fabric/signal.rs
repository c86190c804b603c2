//! The signal latch: whether this process was asked to stop (SIGINT or SIGTERM).
//!
//! iceoryx2 installs a capturing handler for SIGINT, SIGTERM (and the other non-fatal
//! fetchable signals) the first time its global `SignalHandler` is touched, and its check
//! *consumes* a pending signal. So every place that sees a termination request latches it
//! here (`latch`), and from then on [`terminated`] stays true for the process: the iceoryx2
//! transport ([`crate::fabric::iceoryx`]) hands out what is already buffered and then reports
//! [`crate::fabric::error::FabricError::Terminated`] instead of waiting.

use std::sync::atomic::{AtomicBool, Ordering};

/// Set once a SIGINT/SIGTERM has been observed (iceoryx2's check consumes the signal).
static TERMINATED: AtomicBool = AtomicBool::new(false);

/// True once a SIGINT/SIGTERM has been observed by this process's fabric.
pub fn terminated() -> bool {
    TERMINATED.load(Ordering::Relaxed)
}

/// Installs iceoryx2's SIGINT/SIGTERM handling (idempotent; the first call installs it) and says
/// whether a termination has been requested. Sticky: once seen, it stays true for the process.
/// For processes that wait on no node or WaitSet (the in-process island path).
pub fn termination_requested() -> bool {
    if TERMINATED.load(Ordering::Relaxed) {
        return true;
    }
    if iceoryx2_bb_posix::signal::SignalHandler::termination_requested() {
        latch();
        return true;
    }
    false
}

/// Records that a SIGINT/SIGTERM has been observed (by a wait of the transport).
pub(crate) fn latch() {
    TERMINATED.store(true, Ordering::Relaxed);
}
