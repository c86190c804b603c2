//! Report: statistics of repeated runs and the plot engine with the seed's figures.

#[cfg(feature = "plot")]
pub mod figures;
#[cfg(feature = "plot")]
pub mod plot;
pub mod stats;
