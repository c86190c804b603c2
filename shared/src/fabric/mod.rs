//! Layer 6, the fabric: islands on worker processes.
//!
//! * the wire type ([`wire`]) and the conversion of islands to and from it ([`convert`]);
//! * the two seams, one per side: the coordinator's [`link::Link`] and the worker's
//!   [`endpoint::Endpoint`];
//! * one file per transport holding both its ends: iceoryx2 shared memory on one host
//!   ([`iceoryx`]) and Zenoh across hosts (`zenoh`, feature `zenoh`, with the run's secret
//!   in `auth`);
//! * the coordinator's worker pool ([`pool`]) and the worker's serve loop ([`serve`]);
//! * what every transport shares: its errors ([`error`]), the signal latch ([`signal`]), and
//!   process lifetime ([`lifetime`]);
//! * what a run holds and leaves on its host: run claims ([`claim`]), the clean-up of a run's
//!   shared-memory files ([`leftovers`]) and a network worker's scratch folder ([`scratch`]).

#[cfg(feature = "zenoh")]
pub mod auth;
pub mod claim;
pub mod convert;
pub mod endpoint;
pub mod error;
pub mod iceoryx;
pub mod ledger;
pub mod leftovers;
pub mod lifetime;
pub mod link;
pub mod pool;
pub mod pool_error;
pub mod scratch;
pub mod serve;
pub mod signal;
pub mod supervisor;
pub mod wire;
#[cfg(feature = "zenoh")]
pub mod zenoh;
