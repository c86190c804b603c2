//! The one error type of the command line and its exit codes.
//!
//! Every command returns `anyhow::Result`; what the exit code should be is read off the error
//! chain by [`exit_code`]: an interruption anywhere in the chain ends with 130; otherwise a
//! cause that is bad input ([`BadInput`]: this crate's [`Error`], or any library error, which
//! `ridega::Error::is_bad_input_cause` recognises without the coordinator naming its types)
//! makes it 2. Everything else is a failure.

use ridega::error::BadInput;

/// The exit codes of `ridega` (listed in `ridega --help`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    /// 0: done.
    Ok = 0,
    /// 1: the work failed (an I/O error, a worker that cannot be started, a failed run).
    Failure = 1,
    /// 2: bad input (a flag, a config key, an input file); nothing was written.
    BadInput = 2,
    /// 130: stopped by SIGINT or SIGTERM; the message says how to continue.
    Interrupted = 130,
}

impl Exit {
    /// The process exit code.
    pub fn code(self) -> u8 {
        self as u8
    }
}

/// The `after_help` of `ridega --help`: what each exit code means.
pub const EXIT_CODES_HELP: &str = "\
Exit codes:
  0    done
  1    failure (I/O, a worker that cannot be started, a failed run)
  2    bad input (a flag, a config key or an input file), nothing written
  130  interrupted by SIGINT/SIGTERM (the message says how to continue)";

/// Ends a command line that clap refused: help and the version as clap prints them, every other
/// error as one line (`ridega: error: ...`, naming the flag and the value, with clap's tips and
/// lists on the same line) and the `--help` hint, exit code 2.
pub fn usage(e: &clap::Error) -> std::process::ExitCode {
    use clap::error::ErrorKind;
    if matches!(
        e.kind(),
        ErrorKind::DisplayHelp
            | ErrorKind::DisplayVersion
            | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
    ) {
        let _ = e.print();
        return std::process::ExitCode::from(u8::try_from(e.exit_code()).unwrap_or(2));
    }
    eprintln!(
        "ridega: error: {}\nFor more information, try '--help'.",
        ridega::usage::one_line(&e.render().to_string())
    );
    std::process::ExitCode::from(Exit::BadInput.code())
}

/// The errors whose exit code is not 1.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Bad input from the user (flags, files): exit code 2. The message names the flag or key
    /// and the value.
    #[error("{0}")]
    BadInput(String),
    /// Stopped by a signal (exit code 130); the message says what was kept and how to continue.
    #[error("{0}")]
    Interrupted(String),
}

impl BadInput for Error {
    fn is_bad_input(&self) -> bool {
        matches!(self, Error::BadInput(_))
    }
}

/// A bad-input error (exit code 2).
pub fn bad(msg: impl Into<String>) -> anyhow::Error {
    anyhow::Error::new(Error::BadInput(msg.into()))
}

/// An interruption (exit code 130).
pub fn interrupted(msg: impl Into<String>) -> anyhow::Error {
    anyhow::Error::new(Error::Interrupted(msg.into()))
}

/// The exit code an error ends the program with.
pub fn exit_code(e: &anyhow::Error) -> Exit {
    let mut code = Exit::Failure;
    for c in e.chain() {
        let bad = match c.downcast_ref::<Error>() {
            Some(Error::Interrupted(_)) => return Exit::Interrupted,
            Some(own) => own.is_bad_input(),
            None => ridega::Error::is_bad_input_cause(c),
        };
        if bad {
            code = Exit::BadInput;
        }
    }
    code
}

#[cfg(test)]
mod tests {
    use super::*;
    use anyhow::Context as _;

    #[test]
    fn the_chain_decides_the_code() {
        assert_eq!(exit_code(&anyhow::anyhow!("io")), Exit::Failure);
        assert_eq!(exit_code(&bad("--x 1: no")), Exit::BadInput);
        let wrapped = Err::<(), _>(bad("--x 1: no")).context("while starting");
        assert_eq!(exit_code(&wrapped.expect_err("an error")), Exit::BadInput);
        assert_eq!(exit_code(&interrupted("stopped")), Exit::Interrupted);
        assert_eq!(Exit::Interrupted.code(), 130);
        let config = ridega::ValidConfig::from_toml_str("no_such_key = 1").expect_err("refused");
        let wrapped = Err::<(), _>(config).context("loading");
        assert_eq!(exit_code(&wrapped.expect_err("an error")), Exit::BadInput);
        let threads = ridega::threads::check("--jobs", usize::MAX).expect_err("refused");
        let converted = anyhow::Error::new(ridega::Error::from(threads));
        assert_eq!(exit_code(&converted), Exit::BadInput);
    }
}
