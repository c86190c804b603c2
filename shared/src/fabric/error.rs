//! What can go wrong in the fabric, whatever the transport, and how such an error is shown.

use crate::error::BadInput;
use crate::fabric::wire::WireError;
use std::error::Error;

/// What can go wrong in the fabric.
///
/// The text of a variant says what failed; the library's error under it is its source
/// ([`Cause`]), so the whole message is the chain ([`report`], or anyhow's `{:#}`).
#[derive(Debug, thiserror::Error)]
pub enum FabricError {
    /// SIGINT or SIGTERM was received (seen via `Node::wait` or a WaitSet run result).
    #[error("termination requested (SIGINT/SIGTERM)")]
    Terminated,
    /// A wait ran out of time.
    #[error("timed out")]
    Timeout,
    /// An iceoryx2 call failed: what failed, and iceoryx2's error (none when the failure is
    /// the fabric's own finding, e.g. a message that reached no subscriber).
    #[error("iceoryx2: {what}")]
    Iceoryx {
        /// What failed.
        what: String,
        /// iceoryx2's error.
        #[source]
        source: Option<Cause>,
    },
    /// A message failed validation.
    #[error(transparent)]
    Invalid(#[from] WireError),
    /// A Zenoh call failed: what failed, and the error under it (none when the failure is the
    /// fabric's own finding, e.g. no worker in a slot).
    #[error("zenoh: {what}")]
    Zenoh {
        /// What failed.
        what: String,
        /// The error under it.
        #[source]
        source: Option<Cause>,
    },
    /// The transport's settings are unusable (bad input: the text names the key and value).
    #[error("{what}")]
    Config {
        /// The key and value, and what is wrong with them.
        what: String,
        /// The error under it.
        #[source]
        source: Option<Cause>,
    },
    /// The resolved config cannot be offered to workers (written as TOML).
    #[error(transparent)]
    Offer(crate::config::ConfigError),
    /// An endpoint the user gave is not one (bad input).
    #[error("{what} = \"{endpoint}\": not a Zenoh endpoint such as tcp/10.0.0.1:7447 ({reason})")]
    Endpoint {
        /// The flag or key that gave it.
        what: String,
        /// The endpoint as given.
        endpoint: String,
        /// Why it does not parse (shown in the message, in parentheses).
        reason: Cause,
    },
}

impl FabricError {
    /// An iceoryx2 call that failed: what failed and iceoryx2's error.
    pub(crate) fn iceoryx(
        what: impl std::fmt::Display,
        e: impl Error + Send + Sync + 'static,
    ) -> FabricError {
        FabricError::Iceoryx {
            what: what.to_string(),
            source: Some(Cause::debug(e)),
        }
    }

    /// Settings that are unusable: the key, the value and what is wrong, with the error under
    /// it when there is one.
    #[cfg(feature = "zenoh")]
    pub(crate) fn config(what: impl Into<String>, source: Option<Cause>) -> FabricError {
        FabricError::Config {
            what: what.into(),
            source,
        }
    }
}

impl BadInput for FabricError {
    fn is_bad_input(&self) -> bool {
        matches!(
            self,
            FabricError::Config { .. } | FabricError::Endpoint { .. }
        )
    }
}

/// A library's error under a fabric error: kept (see [`Cause::error`]) and shown as the
/// fabric has always shown it, in one line: iceoryx2's by its `Debug` form (the variant; its
/// `Display` repeats the type's name), Zenoh's without the source locations it appends
/// (`fabric::zenoh::plain`), any other by its `Display`. What it says already includes what
/// its own sources say, so the chain ends here.
#[derive(Debug)]
pub struct Cause {
    shown: String,
    error: Box<dyn Error + Send + Sync>,
}

impl Cause {
    /// `error`, shown as `shown`.
    pub fn shown(shown: String, error: impl Into<Box<dyn Error + Send + Sync>>) -> Cause {
        Cause {
            shown,
            error: error.into(),
        }
    }

    /// `error`, shown by its `Display`.
    pub fn of(error: impl Error + Send + Sync + 'static) -> Cause {
        Cause::shown(error.to_string(), error)
    }

    /// `error`, shown by its `Debug` form (iceoryx2's errors).
    pub fn debug(error: impl Error + Send + Sync + 'static) -> Cause {
        Cause::shown(format!("{error:?}"), error)
    }

    /// The library's error.
    pub fn error(&self) -> &(dyn Error + Send + Sync + 'static) {
        &*self.error
    }
}

impl std::fmt::Display for Cause {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.shown)
    }
}

impl Error for Cause {}

/// An error and its sources in one line, `: `-separated (as anyhow's `{:#}`): how a binary or
/// a string-carrying error shows a fabric error in full.
pub fn report(e: &dyn Error) -> String {
    let mut text = e.to_string();
    let mut next = e.source();
    while let Some(s) = next {
        text.push_str(": ");
        text.push_str(&s.to_string());
        next = s.source();
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The chain reads as the one-string messages did: what failed, then the library's error.
    #[test]
    fn a_fabric_error_reports_what_failed_then_its_cause() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "gone");
        let e = FabricError::Zenoh {
            what: "cannot read /x".into(),
            source: Some(Cause::of(io)),
        };
        assert_eq!(e.to_string(), "zenoh: cannot read /x");
        assert_eq!(report(&e), "zenoh: cannot read /x: gone");
        let cause = e.source().expect("a source");
        assert!(cause.source().is_none(), "the cause ends the chain");
        let e = FabricError::Iceoryx {
            what: "publish on ridega/w0: no subscriber connected".into(),
            source: None,
        };
        assert_eq!(
            report(&e),
            "iceoryx2: publish on ridega/w0: no subscriber connected"
        );
        assert!(!e.is_bad_input());
        let bad = FabricError::Config {
            what: "islands.listen = \"x\": no".into(),
            source: None,
        };
        assert!(bad.is_bad_input());
    }
}
