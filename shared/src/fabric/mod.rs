//! Layer 6, the fabric: islands on worker processes. The wire type, the iceoryx2 transport, run
//! claims and process lifetime.

pub mod convert;
pub mod lifetime;
pub mod pool;
pub mod serve;
pub mod transport;
pub mod wire;

pub use transport::*;
