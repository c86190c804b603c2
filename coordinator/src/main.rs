//! `ridega`: the user's command line (the code is the library target, `src/lib.rs`).

fn main() -> std::process::ExitCode {
    ridega_coordinator::main()
}
