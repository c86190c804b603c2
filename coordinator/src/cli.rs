//! The command line's definition (clap) and the dispatch to the subcommands.

use crate::commands::{
    bench, clean, compare, completions, config, frf, man, road, run, simulate, study, sweep,
};
use crate::error::EXIT_CODES_HELP;
use anyhow::Result;
use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

/// Design a car's tyre-suspension-seat system for ride comfort.
///
/// `-V` prints the version, `--version` the build identity too: git commit, rustc, the
/// library's features and the instruction set the kernel uses on this CPU.
#[derive(Debug, Parser)]
#[command(
    name = "ridega",
    version,
    long_version = ridega::build::long_version(),
    about,
    propagate_version = true,
    after_help = EXIT_CODES_HELP
)]
pub struct Cli {
    /// Log to standard error: -v info, -vv debug, -vvv trace (RIDEGA_LOG, an env-filter
    /// directive such as `ridega=debug`, overrides it). Silent by default.
    #[arg(short = 'v', long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Optimise the design (the paper's genetic algorithm, DE or CMA-ES); writes a result folder.
    Run(run::RunArgs),
    /// R seeded runs of a config, summarised as the paper's Table III (resumable).
    Study(study::StudyArgs),
    /// Compare studies: final-objective statistics, success rates, Mann-Whitney U and A12.
    Compare(compare::CompareArgs),
    /// Evaluate one design on the config's scenarios: metrics, exposure, objective.
    Simulate(simulate::SimulateArgs),
    /// Natural frequencies and the frequency response of the configured design.
    Frf(frf::FrfArgs),
    /// Sine-road sweep over lambda = w / w_first (the paper's eq. 2-3, 6), time domain, as CSV.
    Sweep(sweep::SweepArgs),
    /// Road profiles: synthesise ISO 8608 roads, compute the IRI of a profile.
    Road {
        #[command(subcommand)]
        command: road::RoadCommand,
    },
    /// What a config file can hold: `ridega config reference` prints every key (Markdown).
    Config {
        #[command(subcommand)]
        command: config::ConfigCommand,
    },
    /// Benchmarks (evaluations per second), reported as figures measured in one run.
    Bench(bench::BenchArgs),
    /// Remove what dead runs left in shared memory and iceoryx2's folder (never a live run's).
    Clean(clean::CleanArgs),
    /// Print a shell completion script (bash, zsh, fish, elvish, powershell).
    Completions(completions::CompletionsArgs),
    /// Print the manual page (roff), or write one page per subcommand with --out.
    Man(man::ManArgs),
}

/// The whole command line, as clap sees it (for parsing, completions and the manual page).
pub fn command() -> clap::Command {
    negative_numbers(Cli::command())
}

/// Every argument that takes a value takes a negative number as its value (`--seed -1` is a bad
/// value of `--seed`, not an unknown flag `-1`), in every subcommand.
fn negative_numbers(cmd: clap::Command) -> clap::Command {
    cmd.mut_args(|a| {
        if a.get_action().takes_values() {
            a.allow_negative_numbers(true)
        } else {
            a
        }
    })
    .mut_subcommands(negative_numbers)
}

/// Parses the process's arguments.
pub fn parse() -> Result<Cli, clap::Error> {
    Cli::from_arg_matches_mut(&mut command().try_get_matches()?)
}

impl Command {
    /// Runs the subcommand.
    pub fn run(&self) -> Result<()> {
        match self {
            Command::Run(a) => run::run(a),
            Command::Study(a) => study::study(a),
            Command::Compare(a) => compare::compare(a),
            Command::Simulate(a) => simulate::simulate(a),
            Command::Frf(a) => frf::frf(a),
            Command::Sweep(a) => sweep::sweep(a),
            Command::Road { command } => road::road(command),
            Command::Config { command } => config::config(command),
            Command::Bench(a) => bench::bench(a),
            Command::Clean(a) => clean::clean(a),
            Command::Completions(a) => completions::completions(a, command()),
            Command::Man(a) => man::man(a, command()),
        }
    }
}
