//! `ridega bench TARGET`: the benchmarks ([`crate::bench`]) as subcommands; `ridega bench`
//! with no target (and the flags of `eval`) is `ridega bench eval`.

use crate::bench::all::AllArgs;
use crate::bench::eval::EvalArgs;
use crate::bench::ga::GaArgs;
use crate::bench::migration::MigrationArgs;
use crate::bench::scale::ScaleArgs;
use crate::bench::stress::StressArgs;
use anyhow::Result;
use clap::{Args, Subcommand};

/// `ridega bench`.
#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_required = false)]
pub struct BenchArgs {
    /// What to benchmark (default: eval).
    #[command(subcommand)]
    pub target: Option<Target>,
    /// The flags of `bench eval`, for `ridega bench` without a target.
    #[command(flatten)]
    pub eval: EvalArgs,
}

/// What to benchmark.
#[derive(Debug, Subcommand)]
pub enum Target {
    /// Evaluations per second of the objective per path (exact, auto, RK4, spectral), next to
    /// the C reference kernel.
    Eval(EvalArgs),
    /// Generations per second of the paper GA, and the share of its time spent evaluating.
    Ga(GaArgs),
    /// Round-trip latency of an island batch to a worker process, and the share of wall time
    /// outside evaluation for the islands config on its workers.
    Migration(MigrationArgs),
    /// Islands 1..32 on 1 and 2 workers at a fixed evaluation budget: throughput and
    /// parallel efficiency.
    Scale(ScaleArgs),
    /// Many islands (64) for many epochs on 2 workers: every request answered, peak memory,
    /// nothing left in /dev/shm; fails loudly otherwise.
    Stress(StressArgs),
    /// Every benchmark above, one after the other, in one run.
    All(AllArgs),
}

/// Runs `bench`.
pub fn bench(a: &BenchArgs) -> Result<()> {
    match &a.target {
        None => crate::bench::eval::eval(&a.eval),
        Some(Target::Eval(e)) => crate::bench::eval::eval(e),
        Some(Target::Ga(g)) => crate::bench::ga::ga(g),
        Some(Target::Migration(m)) => crate::bench::migration::migration(m),
        Some(Target::Scale(s)) => crate::bench::scale::scale(s),
        Some(Target::Stress(s)) => crate::bench::stress::stress(s),
        Some(Target::All(x)) => crate::bench::all::all(x),
    }
}
