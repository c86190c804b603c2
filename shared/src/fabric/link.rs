//! The coordinator's transport seam: what the worker pool ([`crate::fabric::pool`]) needs of a
//! transport, and the two transports that provide it, iceoryx2 shared memory
//! ([`crate::fabric::iceoryx::Iceoryx2Link`], workers on the coordinator's host) and Zenoh
//! (`fabric::zenoh::ZenohLink`, feature `zenoh`, workers on any host). The worker's seam is
//! [`crate::fabric::endpoint`].
//!
//! The epoch protocol, the validation of every message, the choice of whom to believe and the
//! recovery (resend to live workers, respawn, stall detection) are written once, in the pool,
//! above this trait. A transport only moves [`IslandMsg`]s to and from worker *slots* and says
//! who sent what:
//!
//! * iceoryx2 names a sender by its process id ([`Origin::Pid`]): the pool believes its own
//!   unreaped children. A worker's hello is an ordinary message.
//! * Zenoh names a sender by the slot of the authenticated peer that answered
//!   ([`Origin::Slot`]): a reply comes back on the query it answers and carries a keyed hash
//!   under the run's secret (`fabric::auth`). A worker joins by proving that it knows
//!   the secret; the transport reports it as [`Heard::Joined`] once it answers a sealed probe
//!   at its key (a liveliness token alone proves nothing: anyone can declare one), the pool
//!   gives it a slot ([`Link::bind`]), and a peer that disappears (liveliness lost, a request
//!   answered by nobody, a link lease expired) is [`Heard::Lost`].

use crate::fabric::error::FabricError;
use crate::fabric::wire::IslandMsg;
use std::time::Duration;

/// Who sent a message, as the transport vouches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Origin {
    /// The process id of the sender (iceoryx2), if the transport could find it.
    Pid(Option<u32>),
    /// The authenticated peer bound to this slot (Zenoh).
    Slot(usize),
}

/// What a transport heard.
#[derive(Debug, Clone)]
pub enum Heard {
    /// A message, not yet validated.
    Message {
        /// Its sender.
        origin: Origin,
        /// The message.
        msg: Box<IslandMsg>,
    },
    /// A peer proved it knows the run's secret and answered at its key: bind it to a slot.
    Joined {
        /// The transport's name for the peer.
        peer: u64,
        /// Its process id and host, as it says (authenticated).
        pid: u32,
        /// Its host name.
        host: String,
        /// The slot it was started for (`--worker K` of a worker the coordinator spawned).
        slot: Option<usize>,
    },
    /// The peer of a slot is gone (or unreachable): what it owes must go elsewhere.
    Lost {
        /// The slot.
        slot: usize,
        /// Why, for the log.
        why: String,
    },
    /// A message from someone who failed authentication (counted and logged; no effect).
    Refused {
        /// Who, as far as the transport knows.
        who: String,
        /// Why it was refused.
        why: String,
    },
}

/// A transport from the coordinator to its workers.
pub trait Link: std::fmt::Debug {
    /// `iceoryx2` or `zenoh`.
    fn name(&self) -> &'static str;
    /// Sends `msg` to the worker of `slot`. `deadline` is how long the worker may take to
    /// answer (a request transport fails the request after it).
    fn send(&mut self, slot: usize, msg: &IslandMsg, deadline: Duration)
        -> Result<(), FabricError>;
    /// The next thing heard, waiting up to `timeout`; `Err(Terminated)` on SIGINT/SIGTERM.
    fn receive(&mut self, timeout: Duration) -> Result<Option<Heard>, FabricError>;
    /// Gives a joined peer its slot (Zenoh; iceoryx2 slots are fixed).
    fn bind(&mut self, _peer: u64, _slot: usize) {}
    /// Forgets the peer of a slot (it was dropped by the pool).
    fn forget(&mut self, _slot: usize) {}
    /// Removes what dead workers left behind; returns how many were cleaned.
    fn cleanup_dead(&mut self) -> usize {
        0
    }
}

/// This host's name (`unknown` if it has none): how a worker on the network says where it
/// runs ([`Heard::Joined`]'s `host`).
pub fn host_name() -> String {
    nix::unistd::gethostname()
        .ok()
        .and_then(|h| h.into_string().ok())
        .unwrap_or_else(|| "unknown".into())
}

// The coordinator's set-up of a transport: what a pool asks of it before the first message.

/// Who starts the workers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Spawn {
    /// The pool starts them on this host and respawns them.
    Local,
    /// They join from anywhere; the run waits up to `join_timeout` for all of them (then
    /// starts with those that joined), and fails when none has joined or none is left for
    /// that long.
    External {
        /// The bound.
        join_timeout: std::time::Duration,
    },
}

/// The run a transport is opened for.
#[derive(Debug, Clone, Copy)]
pub struct Opening<'a> {
    /// The run's iceoryx2 prefix.
    pub prefix: &'a str,
    /// Run id.
    pub run_id: u64,
    /// Resolved config file.
    pub config: &'a std::path::Path,
    /// Its hash (16 hex digits).
    pub config_hash: &'a str,
    /// Workers of the run (`islands.workers`).
    pub workers: usize,
    /// Islands of the run.
    pub islands: usize,
}

/// The transport's part of a local worker's command line: its arguments and environment
/// (which may hold a secret, so `Debug` shows the variables' names only).
#[derive(Clone, Default)]
pub struct WorkerArgs {
    /// Arguments, before the ones every worker gets (`--worker`, `--label`, ...).
    pub args: Vec<std::ffi::OsString>,
    /// Environment variables.
    pub env: Vec<(&'static str, String)>,
}

impl std::fmt::Debug for WorkerArgs {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WorkerArgs")
            .field("args", &self.args)
            .field("env", &self.env.iter().map(|(k, _)| k).collect::<Vec<_>>())
            .finish()
    }
}

/// What an opened transport gives the pool.
#[derive(Debug)]
pub struct Opened {
    /// The coordinator's end.
    pub link: Box<dyn Link>,
    /// Who starts the workers.
    pub spawn: Spawn,
    /// Most worker slots the transport gives out (worker indices below it are valid).
    pub max_slots: usize,
    /// How a worker the pool starts reaches this transport.
    pub worker: WorkerArgs,
}

/// A transport as the pool sees it before the run: a name and a way to open the coordinator's
/// end. Each transport implements it next to its [`Link`]; the pool knows no transport by name.
pub trait Transport: std::fmt::Debug + Send + Sync {
    /// `iceoryx2` or `zenoh` (in `timing.json`).
    fn name(&self) -> &'static str;
    /// Opens the coordinator's end for `run`. A [`FabricError::Config`] is the user's bad
    /// input (a setting of the transport).
    fn open(&self, run: &Opening) -> Result<Opened, FabricError>;
}
