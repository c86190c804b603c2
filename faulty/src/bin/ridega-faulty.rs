//! `ridega-faulty`: `ridega` with the fault hooks armed (`ridega::fault::arm`), for the
//! reliability tests only. It runs `ridega`'s own main, and its island runs start
//! `ridega-worker-faulty`. Never installed: the `ridega` a user runs cannot arm them.

fn main() -> std::process::ExitCode {
    ridega::fault::arm();
    ridega_coordinator::main()
}
