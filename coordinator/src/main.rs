//! `ridega`: the user's command line. Short glue over the `ridega` library: parse, run, turn the
//! error chain into one message and an exit code (2 for bad input, 1 for anything else).

mod bench;
mod bench_migration;
mod clean;
mod cmd;
mod compare;
mod csv_out;
mod island_run;
mod output;
mod run;
mod study;
mod study_summary;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Design a car's tyre-suspension-seat system for ride comfort.
#[derive(Debug, Parser)]
#[command(name = "ridega", version, about, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Optimise the design with the seed's genetic algorithm; writes a result folder.
    Run(run::RunArgs),
    /// R seeded runs of a config, summarised as the seed's Table III (resumable).
    Study(study::StudyArgs),
    /// Compare studies: final-objective statistics, success rates, Mann-Whitney U and A12.
    Compare(compare::CompareArgs),
    /// Evaluate one design on the config's scenarios: metrics, exposure, objective.
    Simulate(cmd::SimulateArgs),
    /// Natural frequencies and the frequency response of the configured design.
    Frf(cmd::FrfArgs),
    /// Sine-road sweep over lambda = w / w_first (seed eq. 2-3, 6) in the time domain, as CSV.
    Sweep(cmd::SweepArgs),
    /// Road profiles: synthesise ISO 8608 roads, compute the IRI of a profile.
    Road {
        #[command(subcommand)]
        command: cmd::RoadCommand,
    },
    /// Benchmarks (evaluations per second), reported as figures measured in one run.
    Bench(bench::BenchArgs),
    /// Remove what dead runs left in shared memory and iceoryx2's folder (never a live run's).
    Clean(clean::CleanArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // A run started by a study dies with the study (the study sets the variable to its pid).
    if let Ok(pid) = std::env::var(study::DIE_WITH_PARENT) {
        ridega::fabric::lifetime::die_with_parent(pid.trim().parse().ok());
    }
    let result = match cli.command {
        Command::Run(a) => run::run(&a),
        Command::Study(a) => study::study(&a),
        Command::Compare(a) => compare::compare(&a),
        Command::Simulate(a) => cmd::simulate(&a),
        Command::Frf(a) => cmd::frf(&a),
        Command::Sweep(a) => cmd::sweep(&a),
        Command::Road { command } => cmd::road(&command),
        Command::Bench(a) => bench::run(&a),
        Command::Clean(a) => clean::clean(&a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            if e.is::<island_run::Interrupted>() || e.is::<study::Interrupted>() {
                eprintln!("ridega: {e:#}");
                return ExitCode::from(130);
            }
            eprintln!("ridega: error: {e:#}");
            if cmd::is_bad_input(&e) {
                ExitCode::from(2)
            } else {
                ExitCode::from(1)
            }
        }
    }
}
