//! Processes that die with the process that started them: a worker with its coordinator, a
//! study's runs with the study. On Linux the kernel sends the child SIGKILL the moment its
//! parent exits (`PR_SET_PDEATHSIG`), whoever adopts it afterwards (init, or a subreaper such as
//! `systemd --user` or `tini -s`, where a "parent is init" test never fires); a parent that died
//! before the call is caught by comparing the parent's pid with the one the child was given.
//! SIGKILL rather than SIGTERM: a process in the middle of an epoch looks at termination
//! requests only between epochs, and what it leaves in shared memory is removed by the next
//! run ([`crate::fabric::claim::clean_dead_runs`]).

/// Whether the process that started us is gone: our parent is no longer `expected`, or, with
/// no expected pid, our parent is init.
pub fn parent_gone(expected: Option<u32>) -> bool {
    let now = std::os::unix::process::parent_id();
    match expected {
        Some(p) => now != p,
        None => now == 1,
    }
}

/// Arranges for this process to be killed when its parent exits, and exits at once (code 1)
/// if the parent `expected` is already gone. Call first thing in `main`.
pub fn die_with_parent(expected: Option<u32>) {
    #[cfg(target_os = "linux")]
    if let Err(e) = nix::sys::prctl::set_pdeathsig(nix::sys::signal::Signal::SIGKILL) {
        eprintln!("ridega: cannot set the parent-death signal: {e}");
    }
    if parent_gone(expected) {
        tracing::warn!(
            expected,
            parent = std::os::unix::process::parent_id(),
            "the parent is already gone; exiting"
        );
        std::process::exit(1);
    }
}
