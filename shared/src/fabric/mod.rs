//! Layer 6, the fabric: islands on worker processes. The wire type, the transport seam
//! ([`link`]) with its two transports (iceoryx2 on one host, Zenoh across hosts with feature
//! `zenoh`), the worker pool and the worker's serve loop, run claims and process lifetime.

#[cfg(feature = "zenoh")]
pub mod auth;
pub mod convert;
pub mod ledger;
pub mod lifetime;
pub mod link;
pub mod pool;
pub mod scratch;
pub mod serve;
pub mod supervisor;
pub mod transport;
pub mod wire;
#[cfg(feature = "zenoh")]
pub mod zenoh;

pub use transport::*;
