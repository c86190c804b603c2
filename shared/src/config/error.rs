//! The one error type of configuration: every message names the file or key and the value.

use super::*;

/// A configuration problem. Displayed as one line naming the file or key and the value.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read config file {}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The TOML is malformed or does not fit the schema (unknown key, wrong type).
    #[error("{origin}: {message}")]
    Parse {
        /// The file (or `--set` result) being parsed.
        origin: String,
        /// Position, offending line and the parser's message.
        message: String,
    },
    /// A `--set KEY=VALUE` argument that cannot be applied.
    #[error("--set {arg}: {reason}")]
    Set {
        /// The argument as given.
        arg: String,
        /// Why it cannot be applied.
        reason: String,
    },
    /// A value that parses but is not acceptable.
    #[error("{key} = {value}: {reason}")]
    Invalid {
        /// Dotted key, e.g. `vehicle.mu` or `scenario[1].speed_kmh`.
        key: String,
        /// The value as given.
        value: String,
        /// What is required.
        reason: String,
    },
}

/// Every config problem is the user's: a file, a key or a `--set` they can correct.
impl crate::error::BadInput for ConfigError {
    fn is_bad_input(&self) -> bool {
        true
    }
}

pub(crate) fn invalid(
    key: impl Into<String>,
    value: impl std::fmt::Display,
    reason: impl Into<String>,
) -> ConfigError {
    ConfigError::Invalid {
        key: key.into(),
        value: value.to_string(),
        reason: reason.into(),
    }
}
