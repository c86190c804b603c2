//! What can go wrong in the fabric, whatever the transport.

use crate::fabric::wire::WireError;

/// What can go wrong in the fabric.
#[derive(Debug, thiserror::Error)]
pub enum FabricError {
    /// SIGINT or SIGTERM was received (seen via `Node::wait` or a WaitSet run result).
    #[error("termination requested (SIGINT/SIGTERM)")]
    Terminated,
    /// A wait ran out of time.
    #[error("timed out")]
    Timeout,
    /// An iceoryx2 call failed: what failed and the error.
    #[error("iceoryx2: {0}")]
    Iceoryx(String),
    /// A message failed validation.
    #[error(transparent)]
    Invalid(#[from] WireError),
    /// A Zenoh call failed: what failed and the error.
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// The transport's settings are unusable (bad input: the text names the key and value).
    #[error("{0}")]
    Config(String),
}
