//! The one run-id helper: every run that starts workers gets its own iceoryx2 namespace.

use std::fmt;
use std::process::Command;
use std::sync::atomic::{AtomicU64, Ordering};

/// A run id (`RIDEGA_RUN_ID`) unique to this test process and call: the test then knows the
/// run's shared-memory prefix and can check that nothing of it is left behind. Prints as the 16
/// hex digits the variable takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RunId(pub u64);

impl RunId {
    /// A fresh id: this process's id in the high bits, a counter in the low ones.
    pub fn fresh() -> RunId {
        static N: AtomicU64 = AtomicU64::new(0);
        RunId(
            (u64::from(std::process::id()) << 24)
                ^ 0x5eed_0000_0000_0000
                ^ N.fetch_add(1, Ordering::SeqCst),
        )
    }

    /// Sets `RIDEGA_RUN_ID` of `c` to this id.
    pub fn set(self, c: &mut Command) -> &mut Command {
        c.env("RIDEGA_RUN_ID", self.to_string())
    }

    /// The run's shared-memory prefix (`ridega::fabric::iceoryx::run_prefix`).
    pub fn prefix(self) -> String {
        ridega::fabric::iceoryx::run_prefix(self.0)
    }

    /// The run's files in /dev/shm.
    pub fn shm_files(self) -> Vec<std::path::PathBuf> {
        ridega::fabric::leftovers::shm_files(&self.prefix())
    }

    /// The run's files in /dev/shm and iceoryx2's folder.
    pub fn leftovers(self) -> Vec<std::path::PathBuf> {
        ridega::fabric::leftovers::leftover_files(&self.prefix())
    }
}

impl fmt::Display for RunId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:016x}", self.0)
    }
}

/// A fresh [`RunId`].
pub fn run_id() -> RunId {
    RunId::fresh()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fresh_run_ids_differ_and_print_as_16_hex_digits() {
        let (a, b) = (run_id(), run_id());
        assert_ne!(a, b);
        for id in [a, b] {
            let s = id.to_string();
            assert_eq!(s.len(), 16, "{s}");
            assert_eq!(u64::from_str_radix(&s, 16).ok(), Some(id.0));
        }
        assert_eq!(a.prefix(), ridega::fabric::iceoryx::run_prefix(a.0));
    }
}
