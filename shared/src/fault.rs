//! Fault injection for the reliability tests: a hook named `X` is armed by the environment
//! variable `RIDEGA_FAULT_X`. The hooks exist only in a build with the `fault-injection` feature
//! (the test suite enables it through the coordinator's dev-dependency); in a release build
//! [`hook`] is a constant `None`, so no environment variable can make a user's run misbehave.

/// The value of fault hook `name` (`RIDEGA_FAULT_<name>`), when armed in a fault-injection build.
#[cfg(feature = "fault-injection")]
pub fn hook(name: &str) -> Option<String> {
    std::env::var(format!("RIDEGA_FAULT_{name}")).ok()
}

/// Always `None`: this build has no fault injection.
#[cfg(not(feature = "fault-injection"))]
pub fn hook(_name: &str) -> Option<String> {
    None
}

/// Whether this build carries the fault-injection hooks.
pub const ENABLED: bool = cfg!(feature = "fault-injection");
