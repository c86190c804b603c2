//! The worker's transport seam: what the one serve loop ([`crate::fabric::serve::serve`]) needs
//! of a transport, implemented by iceoryx2 ([`crate::fabric::iceoryx::WorkerEndpoint`]) and by
//! Zenoh (`fabric::zenoh::ZenohEndpoint`, feature `zenoh`). The coordinator's seam is
//! [`crate::fabric::link::Link`].
//!
//! The loop, written once above this trait, validates and answers requests, gathers the
//! requests of one epoch into a batch, ignores and counts what does not come from the
//! coordinator, stops on a shutdown, a termination request or a coordinator gone, and holds the
//! worker's fault hooks. A transport only says what it heard and from whom, answers, and says
//! whether its coordinator is still there:
//!
//! * iceoryx2 believes a message whose sender (by process id, as the transport names it) is
//!   the coordinator that started the worker; its answers are messages to the coordinator; its
//!   coordinator is gone when the worker's parent is.
//! * Zenoh believes a request sealed under the run's secret with a counter above the last one
//!   taken (`fabric::auth`); its answers are sealed replies to the query; its coordinator is
//!   gone when the coordinator's liveliness token has been gone for a grace period.

use crate::fabric::error::FabricError;
use crate::fabric::wire::IslandMsg;
use std::time::Duration;

/// What a worker's transport heard.
#[derive(Debug)]
pub enum Incoming<T> {
    /// A message from the coordinator (as the transport vouches), not yet validated, and what
    /// answering it takes.
    Request {
        /// What [`Endpoint::answer`] needs to answer it.
        ticket: T,
        /// The message (boxed: it is large, a refusal is small).
        msg: Box<IslandMsg>,
    },
    /// Something not from the coordinator: ignored, counted and reported by the serve loop
    /// (a transport that answers refusals has answered it already).
    Refused(Refusal),
}

/// A message the transport does not believe, as the worker reports it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refusal {
    /// The line the worker writes on stderr about it.
    pub report: String,
}

/// A transport from a worker to its coordinator.
pub trait Endpoint {
    /// What answering a request takes (iceoryx2: nothing, an answer is a message to the
    /// coordinator; Zenoh: the query the request came on and its counter).
    type Ticket;
    /// How long one wait for a message lasts before the loop checks the coordinator's liveness.
    const POLL: Duration;
    /// Whether a shutdown is answered (a request transport answers every request) before the
    /// worker stops.
    const ANSWERS_SHUTDOWN: bool;
    /// How many refusals the worker reports on stderr (every one is counted and logged).
    const REPORTED: u64 = 20;

    /// Tells the coordinator this worker is ready (iceoryx2: a HELLO message; Zenoh: nothing,
    /// the coordinator probes the worker's key).
    fn hello(&mut self) -> Result<(), FabricError>;
    /// The next thing heard, waiting up to `timeout`; `Ok(None)` when nothing came,
    /// `Err(Terminated)` on SIGINT/SIGTERM (once what is already buffered is handed out).
    fn receive(&mut self, timeout: Duration)
        -> Result<Option<Incoming<Self::Ticket>>, FabricError>;
    /// Sends `reply` as the answer to the request of `ticket`.
    fn answer(&mut self, ticket: Self::Ticket, reply: IslandMsg) -> Result<(), FabricError>;
    /// Whether the coordinator is gone (the worker then stops).
    fn coordinator_gone(&mut self) -> bool;
}
