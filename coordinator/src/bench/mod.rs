//! The benchmarks of `ridega bench`, one module per target, each with its own flags:
//! throughput figures measured in one run, so that ratios between them are meaningful on a
//! shared, noisy machine. Benchmarks live here (and in criterion benches), never in timed test
//! assertions.

pub mod all;
mod c_kernel;
pub mod eval;
pub mod ga;
mod measure;
pub mod migration;
pub mod scale;
pub mod stress;
