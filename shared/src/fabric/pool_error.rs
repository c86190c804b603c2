//! Why a pool of workers failed ([`PoolError`]), shared by the pool and its supervisor, and how
//! that becomes the search's [`ExecError`].

use crate::error::BadInput;
use crate::fabric::error::FabricError;
use crate::search::islands::exec::ExecError;
use std::path::PathBuf;
use std::process::ExitStatus;
use std::time::Duration;

/// Why the pool failed. Converts into the search's [`ExecError`].
#[derive(Debug, thiserror::Error)]
pub enum PoolError {
    /// The transport could not be opened (a [`FabricError::Config`] is bad input).
    #[error(transparent)]
    Open(FabricError),
    /// The transport failed during the run (`Terminated`: SIGINT/SIGTERM).
    #[error(transparent)]
    Fabric(#[from] FabricError),
    /// No worker executable.
    #[error("worker executable {} not found (build ridega-worker, or set RIDEGA_WORKER)", .0.display())]
    NoWorkerExe(PathBuf),
    /// The config hash is not 16 hex digits.
    #[error("config hash: {0}")]
    ConfigHash(#[source] std::num::ParseIntError),
    /// A worker process could not be started.
    #[error("cannot start {}: {source}", exe.display())]
    Start {
        /// The executable.
        exe: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The state of a worker process could not be read.
    #[error("worker {slot}: {source}")]
    Wait {
        /// Its slot.
        slot: usize,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// A worker exited with [`crate::fabric::supervisor::WORKER_CONFIG_ERROR`] before its
    /// hello: it cannot load the run's config, and a respawn would fail the same way.
    #[error("worker {slot} could not load the run's config {} ({status}; its message is above)", config.display())]
    WorkerConfig {
        /// Its slot.
        slot: usize,
        /// The config.
        config: PathBuf,
        /// Its exit status.
        status: ExitStatus,
    },
    /// A worker died more often than `islands.max_restarts` allows.
    #[error("worker {slot} died {times} times (islands.max_restarts = {max}); last: {status}")]
    Died {
        /// Its slot.
        slot: usize,
        /// How often.
        times: usize,
        /// `islands.max_restarts`.
        max: usize,
        /// Its last exit status.
        status: ExitStatus,
    },
    /// A worker reported an error.
    #[error("worker {slot} reported: {text}")]
    Reported {
        /// The worker it says it is.
        slot: u32,
        /// Its message.
        text: String,
    },
    /// A local worker could not be reached for the pool's reach timeout (30 s).
    #[error("worker {slot} unreachable for 30 s: {source}")]
    Unreachable {
        /// Its slot.
        slot: usize,
        /// The last failure.
        #[source]
        source: FabricError,
    },
    /// Every external worker was lost and none joined for `islands.join_timeout`.
    #[error(
        "no worker has been ready for {join_timeout:.0?} (islands.join_timeout): every worker \
         was lost and none joined; start workers with `ridega-worker --connect ENDPOINT \
         --secret-file FILE`"
    )]
    NoneLeft {
        /// `islands.join_timeout`.
        join_timeout: Duration,
    },
    /// No external worker joined within `islands.join_timeout`.
    #[error(
        "0 of islands.workers = {workers} workers joined within {join_timeout:.0?} \
         (islands.join_timeout); start them with `ridega-worker --connect ENDPOINT \
         --secret-file FILE` (see the line above)"
    )]
    NoneJoined {
        /// `islands.workers`.
        workers: usize,
        /// `islands.join_timeout`.
        join_timeout: Duration,
    },
}

impl BadInput for PoolError {
    fn is_bad_input(&self) -> bool {
        matches!(
            self,
            PoolError::Open(FabricError::Config { .. })
                | PoolError::WorkerConfig { .. }
                | PoolError::NoneJoined { .. }
        )
    }
}

impl From<PoolError> for ExecError {
    fn from(e: PoolError) -> ExecError {
        match e {
            PoolError::Open(FabricError::Terminated)
            | PoolError::Fabric(FabricError::Terminated) => ExecError::Interrupted,
            e if e.is_bad_input() => ExecError::Config(Box::new(e)),
            e => ExecError::Failed(Box::new(e)),
        }
    }
}
