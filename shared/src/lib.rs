//! ridega: design a car's tyre-suspension-seat system for ride comfort.
//!
//! This crate holds everything the binaries share: the 3-DoF quarter-car-with-seat model
//! ([`model`]), its time integrators ([`integrate`]), road inputs ([`road`], [`iri`]), comfort
//! metrics ([`wk`], [`metrics`]), exposure assessment ([`exposure`]), the frequency-domain
//! evaluation on random roads ([`spectral`]), the configuration ([`config`]) and the objective a
//! design is scored by ([`objective`]). The definitions follow the team's DESIGN reference; every
//! quantity is SI unless a name says otherwise (`speed_kmh`).

pub mod build;
pub mod config;
#[cfg(feature = "fabric")]
pub mod fabric;
pub mod fault;
pub mod objective;
pub mod optimize;
pub mod physics;
pub mod report;
pub mod search;

/// Standard gravity (m/s^2), used for the static tyre load.
pub const G: f64 = 9.80665;

/// The program version written into every result.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// 64-bit FNV-1a: the stable, dependency-free hash behind config hashes and population digests
/// (the same bytes give the same hash on every machine and in every version).
#[derive(Debug, Clone, Copy)]
pub struct Fnv1a(u64);

impl Default for Fnv1a {
    fn default() -> Self {
        Fnv1a(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv1a {
    /// Feeds bytes.
    pub fn eat(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 ^= u64::from(*b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    /// The hash so far.
    pub fn finish(&self) -> u64 {
        self.0
    }
}
