//! The top layer: every error of the library as one enum, [`Error`] (`ridega::Error`), and the
//! one question a binary asks of an error chain: is a cause the user's bad input?
//!
//! Each layer keeps its own error enum, and each implements [`BadInput`]. A binary that works
//! with `anyhow` gets those errors in two forms: converted into [`Error`] (`?` into a
//! `Result<_, ridega::Error>`, or `.map_err(ridega::Error::from)`), or as they are (`?` straight
//! into `anyhow::Result`, maybe under a context or inside another error's `#[source]`). So a
//! binary does not name the library's error types: it hands each cause of the chain to
//! [`Error::is_bad_input_cause`], which recognises both forms. The enum and that recognition
//! are generated from one list below, so adding an error to the library is one line here (and
//! its `BadInput` impl beside it).

use crate::error::BadInput;

/// Generates [`Error`] (one transparent variant per error type, with `From`), its [`BadInput`]
/// by delegation, and [`Error::is_bad_input_cause`] from one list of `Variant(Type)`.
macro_rules! library_errors {
    ($($(#[cfg($cfg:meta)])? $(#[doc = $doc:literal])* $variant:ident($ty:ty),)*) => {
        /// Any error of the library. Displays as the error it holds; its `source` is that
        /// error's source.
        #[derive(Debug, thiserror::Error)]
        pub enum Error {
            $(
                $(#[cfg($cfg)])?
                $(#[doc = $doc])*
                #[error(transparent)]
                $variant(#[from] $ty),
            )*
        }

        impl BadInput for Error {
            fn is_bad_input(&self) -> bool {
                match self {
                    $(
                        $(#[cfg($cfg)])?
                        Error::$variant(e) => e.is_bad_input(),
                    )*
                }
            }
        }

        impl Error {
            /// Whether one cause of an error chain (of any type) is a library error, converted
            /// into [`Error`] or as it is, that is the user's bad input. A cause of another type
            /// is not.
            pub fn is_bad_input_cause(cause: &(dyn std::error::Error + 'static)) -> bool {
                if let Some(e) = cause.downcast_ref::<Error>() {
                    return e.is_bad_input();
                }
                $(
                    $(#[cfg($cfg)])?
                    if let Some(e) = cause.downcast_ref::<$ty>() {
                        return e.is_bad_input();
                    }
                )*
                false
            }
        }
    };
}

library_errors! {
    /// A configuration problem (file, key, `--set`).
    Config(crate::config::ConfigError),
    /// A road class or profile that cannot be used.
    Road(crate::physics::road::RoadError),
    /// A profile whose IRI cannot be computed.
    Iri(crate::physics::iri::IriError),
    /// The ready reckoner's table cannot be read.
    Exposure(crate::physics::exposure::ExposureError),
    /// A matrix exponential that cannot be taken.
    Expm(crate::physics::linalg::ExpmError),
    /// An instruction set that cannot be used.
    Isa(crate::physics::simd::IsaError),
    #[cfg(feature = "plot")]
    /// A chart that cannot be drawn.
    Plot(crate::report::plot::PlotError),
    /// A thread count that is refused.
    Threads(crate::threads::ThreadsError),
    /// Search settings that cannot work together.
    Ga(crate::search::params::GaError),
    /// A population state that does not fit its algorithm.
    State(crate::search::operators::StateError),
    /// A run state whose bytes cannot be read or written.
    Codec(crate::search::islands::CodecError),
    /// An island run that could not go on.
    Exec(crate::search::islands::exec::ExecError),
    /// A checkpoint that cannot be used.
    Checkpoint(crate::search::checkpoint::CheckpointError),
    #[cfg(feature = "fabric")]
    /// The transport between the coordinator and its workers.
    Fabric(crate::fabric::error::FabricError),
    #[cfg(feature = "fabric")]
    /// The coordinator's pool of workers.
    Pool(crate::fabric::pool_error::PoolError),
    #[cfg(feature = "fabric")]
    /// A worker that cannot serve.
    Serve(crate::fabric::serve::ServeError),
    #[cfg(feature = "fabric")]
    /// A run id that another run holds.
    Claim(crate::fabric::claim::ClaimError),
    #[cfg(feature = "zenoh")]
    /// The run's secret or a message's seal.
    Auth(crate::fabric::auth::AuthError),
}

#[cfg(test)]
mod tests {
    use super::Error;
    use crate::config::ConfigError;
    use crate::error::BadInput;
    use crate::physics::linalg::ExpmError;
    use crate::physics::road::RoadError;

    /// An error of another crate that holds a library error as its source.
    #[derive(Debug, thiserror::Error)]
    #[error("while loading")]
    struct Outer(#[source] ConfigError);

    fn config_error() -> ConfigError {
        ConfigError::Set {
            arg: "x=1".into(),
            reason: "no such key".into(),
        }
    }

    #[test]
    fn the_enum_says_what_the_error_it_holds_says() {
        let road = Error::from(RoadError::UnknownClass("Z".into()));
        assert!(road.is_bad_input());
        assert_eq!(
            road.to_string(),
            RoadError::UnknownClass("Z".into()).to_string()
        );
        assert!(!Error::from(ExpmError::TooLarge(1e30)).is_bad_input());
    }

    #[test]
    fn a_cause_is_recognised_converted_or_as_it_is() {
        let converted = Error::from(config_error());
        assert!(Error::is_bad_input_cause(&converted));
        assert!(Error::is_bad_input_cause(&config_error()));
        assert!(!Error::is_bad_input_cause(&ExpmError::NotFinite(f64::NAN)));
        let outer = Outer(config_error());
        assert!(!Error::is_bad_input_cause(&outer));
        let cause = std::error::Error::source(&outer).expect("a source");
        assert!(Error::is_bad_input_cause(cause));
        assert!(!Error::is_bad_input_cause(&std::io::Error::other("disk")));
    }
}
