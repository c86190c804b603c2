//! `ridega bench all`: every benchmark, one after the other, in one run, each introduced by a
//! `== bench <target>` line. Takes the flags of every target; all are checked before the first
//! benchmark starts.

use super::eval::EvalArgs;
use super::ga::GaArgs;
use super::measure::TransportArg;
use super::migration::MigrationArgs;
use super::scale::ScaleArgs;
use super::stress::StressArgs;
use crate::output::emit;
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

/// `ridega bench all`: the flags of `eval` (with `--config` shared with `ga`) and of the island
/// benchmarks (with `--islands-config` shared by `migration`, `scale` and `stress`, and
/// `--generations` by `ga`, `migration` and `stress`).
#[derive(Debug, Clone, Args)]
pub struct AllArgs {
    #[command(flatten)]
    pub eval: EvalArgs,
    /// The island config of `migration`, `scale` and `stress`.
    #[arg(
        long,
        default_value = "configs/paper-islands.toml",
        value_name = "FILE"
    )]
    pub islands_config: PathBuf,
    /// Round trips measured by `migration`.
    #[arg(long, default_value_t = 1000, value_name = "N")]
    pub round_trips: usize,
    /// Generation cap of the runs timed by `ga`, `migration` and `stress`.
    #[arg(long, default_value_t = 60, value_name = "N")]
    pub generations: usize,
    /// Islands of `stress`.
    #[arg(long, default_value_t = 64, value_name = "N")]
    pub islands: usize,
    /// Evaluation budget per configuration of `scale`.
    #[arg(long, default_value_t = 4000, value_name = "N")]
    pub budget: u64,
    /// The transport of `migration` and `scale`: iceoryx2, zenoh (a build with
    /// `--features zenoh`), or both side by side, measured alternately.
    #[arg(long, value_enum, default_value_t = TransportArg::Iceoryx2)]
    pub transport: TransportArg,
    /// With `--transport both`: runs per transport of `scale`'s comparison at interval 10.
    #[arg(long, default_value_t = 3, value_name = "N")]
    pub repeat: usize,
    /// With `--transport both`: evaluation budget of each run of `scale`'s comparison.
    #[arg(long, default_value_t = 40_000, value_name = "N")]
    pub compare_budget: u64,
}

impl AllArgs {
    fn ga(&self) -> GaArgs {
        GaArgs {
            config: self.eval.config.clone(),
            islands_config: self.islands_config.clone(),
            generations: self.generations,
            rounds: self.eval.rounds,
            evals: 0,
            format: self.eval.format,
        }
    }

    fn migration(&self) -> MigrationArgs {
        MigrationArgs {
            islands_config: self.islands_config.clone(),
            round_trips: self.round_trips,
            generations: self.generations,
            transport: self.transport,
            format: self.eval.format,
        }
    }

    fn scale(&self) -> ScaleArgs {
        ScaleArgs {
            islands_config: self.islands_config.clone(),
            budget: self.budget,
            transport: self.transport,
            repeat: self.repeat,
            compare_budget: self.compare_budget,
            format: self.eval.format,
        }
    }

    fn stress(&self) -> StressArgs {
        StressArgs {
            islands_config: self.islands_config.clone(),
            islands: self.islands,
            generations: self.generations,
            format: self.eval.format,
        }
    }
}

/// Runs `bench all`.
pub fn all(a: &AllArgs) -> Result<()> {
    let (ga, migration, scale, stress) = (a.ga(), a.migration(), a.scale(), a.stress());
    a.eval.check()?;
    ga.check()?;
    migration.check()?;
    scale.check()?;
    stress.check()?;
    emit("== bench eval\n")?;
    super::eval::eval(&a.eval)?;
    emit("== bench ga\n")?;
    super::ga::ga(&ga)?;
    emit("== bench migration\n")?;
    super::migration::migration(&migration)?;
    emit("== bench scale\n")?;
    super::scale::scale(&scale)?;
    emit("== bench stress\n")?;
    super::stress::stress(&stress)
}
