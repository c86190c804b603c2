//! The one error type of configuration: every message names the file or key and the value.

use std::path::PathBuf;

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
    /// A `--set KEY=VALUE` whose key does not lead to a place in the config's tables.
    #[error("--set {arg}")]
    SetPath {
        /// The argument as given.
        arg: String,
        /// Where the key's path breaks off.
        #[source]
        source: SetPathError,
    },
    /// `islands.listen` is not an endpoint the Zenoh transport can listen on.
    #[error("islands.listen = {value}")]
    Endpoint {
        /// The value as given, quoted.
        value: String,
        /// What is wrong with it.
        #[source]
        source: EndpointError,
    },
    /// `checkpoint.every` is neither a number of seconds nor `"N generations"`.
    #[error("checkpoint.every = {value}")]
    CheckpointEvery {
        /// The value as written.
        value: String,
        /// What is required.
        #[source]
        source: CheckpointEveryError,
    },
    /// A quantity name (of an `[[objective]]` or a `[[constraint]]`) that names nothing of the
    /// config; the source lists the valid names.
    #[error("{key}")]
    Quantity {
        /// Dotted key, e.g. `objective[0].quantity`.
        key: String,
        /// The name and the valid ones.
        #[source]
        source: crate::config::quantity::UnknownQuantity,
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

/// Why a `--set` key's dotted path cannot be followed through the config's tables.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SetPathError {
    /// A segment below an array that is not a number.
    #[error("`{part}` is not an index into an array")]
    NotAnIndex {
        /// The segment.
        part: String,
    },
    /// An index past the array's end.
    #[error("index {index} out of range (the array has {len} entries)")]
    OutOfRange {
        /// The index given.
        index: usize,
        /// The array's length.
        len: usize,
    },
    /// A segment below a value that is neither a table nor an array.
    #[error("`{path}` is not a table")]
    NotATable {
        /// The dotted path of the value.
        path: String,
    },
}

/// Why a value of `islands.listen` is not a Zenoh endpoint (`tcp/HOST:PORT`).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum EndpointError {
    /// `tls/...` in a build without TLS.
    #[error("a TLS endpoint needs a build with feature zenoh-tls")]
    TlsNotBuilt,
    /// Not `tcp/...` (or `tls/...`).
    #[error("not a Zenoh TCP endpoint such as \"tcp/0.0.0.0:7447\"")]
    NotTcp,
    /// No `:PORT`.
    #[error("no port in \"{addr}\" (tcp/HOST:PORT)")]
    NoPort {
        /// The address after the protocol.
        addr: String,
    },
    /// Nothing before `:PORT`.
    #[error("no host (tcp/HOST:PORT; 0.0.0.0 listens on every interface)")]
    NoHost,
    /// A port that is not 1..=65535.
    #[error("port \"{port}\" is not a number from 1 to 65535")]
    BadPort {
        /// The port as written.
        port: String,
    },
}

/// Why a value of `checkpoint.every` is refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("seconds from 0 to 86400 (a number) or \"N generations\" with N >= 1")]
pub struct CheckpointEveryError;
