//! `ridega-worker-faulty`: `ridega-worker` with the fault hooks armed (`ridega::fault::arm`),
//! for the reliability tests only; `ridega-faulty` starts it. The worker's main is compiled here
//! from its own source file, so both binaries run the same code.

#[path = "../../../worker/src/main.rs"]
mod worker;

fn main() -> std::process::ExitCode {
    ridega::fault::arm();
    worker::main()
}
