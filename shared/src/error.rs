//! Layer 0: what every error of the library can say about itself.
/// Whether an error is the user's bad input (exit code 2) rather than a failure (exit code 1).
pub trait BadInput {
    /// True when the error was caused by input the user can correct (a flag, a config key, a
    /// file, a message), false when the work itself failed.
    fn is_bad_input(&self) -> bool;
}
