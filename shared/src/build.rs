//! The build identity: which binary produced a result. The determinism promise (same config and
//! seed, same bytes) holds per binary: another commit, compiler, feature set or instruction set
//! of the kernel may move the last bit of an objective. So `--version` prints the identity and
//! `timing.json` records it (`build`); `result.json` keeps only the plain `version`, so that two
//! builds of one source that compute the same bits write the same bytes.
//!
//! The commit and the compiler come from the build script (`shared/build.rs`: `git rev-parse
//! --short=12 HEAD` with `-dirty` for uncommitted changes, `unknown` outside a git checkout;
//! `$RUSTC --version`); the features from `cfg!`; the instruction set is the one the batched
//! kernel picks on this CPU at run time ([`Isa::best`]).
//!
//! ```
//! let id = ridega::build::identity();
//! assert_eq!(id.version, ridega::build::VERSION);
//! println!("{id}"); // 0.1.0 (commit 00bd1f8abcde, rustc 1.89.0 (...), features fabric+plot, isa avx2)
//! println!("{}", id.long()); // the multi-line form of `--version`
//! ```

use crate::physics::simd::Isa;
use serde::{Deserialize, Serialize};
use std::fmt;

/// The program version written into every result.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// The git commit the library was built from (12 hex digits, `-dirty` if the tree had
/// uncommitted changes), or `unknown`.
pub const COMMIT: &str = env!("RIDEGA_GIT_COMMIT");

/// The compiler's version (`$RUSTC --version` without `rustc `), or `unknown`.
pub const RUSTC: &str = env!("RIDEGA_RUSTC");

/// The cargo features of the library this binary was built with, in a fixed order, and
/// `fault-injection` in a test-only binary that armed the fault hooks ([`crate::fault::arm`]).
pub fn features() -> Vec<String> {
    [
        ("fabric", cfg!(feature = "fabric")),
        ("plot", cfg!(feature = "plot")),
        ("zenoh", cfg!(feature = "zenoh")),
        ("zenoh-tls", cfg!(feature = "zenoh-tls")),
        ("fault-injection", crate::fault::armed()),
    ]
    .into_iter()
    .filter(|(_, on)| *on)
    .map(|(name, _)| name.to_string())
    .collect()
}

/// What a run records of the binary beside its version (`build` in `timing.json`).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Build {
    /// [`COMMIT`].
    pub commit: String,
    /// [`RUSTC`].
    pub rustc: String,
    /// [`features`].
    pub features: Vec<String>,
    /// The instruction set the batched kernel uses on this CPU: `baseline`, `avx2`, `avx512`.
    pub isa: String,
}

/// The program version and the [`Build`]: serialises flat (`version`, `commit`, `rustc`,
/// `features`, `isa`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct BuildIdentity {
    /// The package version ([`VERSION`]).
    pub version: String,
    /// The rest of the identity.
    #[serde(flatten)]
    pub build: Build,
}

/// This binary's identity (the instruction set is detected once per process).
pub fn identity() -> BuildIdentity {
    BuildIdentity {
        version: VERSION.to_string(),
        build: Build {
            commit: COMMIT.to_string(),
            rustc: RUSTC.to_string(),
            features: features(),
            isa: Isa::best().name().to_string(),
        },
    }
}

/// [`BuildIdentity::long`] of [`identity`], made once: for clap's `long_version`, which
/// wants a `&'static str`.
pub fn long_version() -> &'static str {
    static LONG: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    LONG.get_or_init(|| identity().long())
}

impl BuildIdentity {
    /// The features joined with `+`, or `none`.
    fn feature_list(&self, sep: &str) -> String {
        if self.build.features.is_empty() {
            "none".to_string()
        } else {
            self.build.features.join(sep)
        }
    }

    /// The multi-line form, for `--version` (clap prints the program name before it):
    ///
    /// ```text
    /// 0.1.0
    /// commit:   00bd1f8abcde
    /// rustc:    1.89.0 (29153d1fa 2025-08-04)
    /// features: fabric, plot
    /// isa:      avx2
    /// ```
    pub fn long(&self) -> String {
        format!(
            "{}\ncommit:   {}\nrustc:    {}\nfeatures: {}\nisa:      {}",
            self.version,
            self.build.commit,
            self.build.rustc,
            self.feature_list(", "),
            self.build.isa
        )
    }
}

/// One line: `0.1.0 (commit 00bd1f8abcde, rustc 1.89.0 (29153d1fa 2025-08-04), features
/// fabric+plot, isa avx2)`.
impl fmt::Display for BuildIdentity {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} (commit {}, rustc {}, features {}, isa {})",
            self.version,
            self.build.commit,
            self.build.rustc,
            self.feature_list("+"),
            self.build.isa
        )
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may panic
mod tests {
    use super::*;

    #[test]
    fn the_identity_names_this_build() {
        let id = identity();
        assert_eq!(id.version, VERSION);
        assert!(!id.build.commit.is_empty() && !id.build.rustc.is_empty());
        let c = id.build.commit.trim_end_matches("-dirty");
        assert!(
            c == "unknown" || (c.len() == 12 && c.bytes().all(|b| b.is_ascii_hexdigit())),
            "{c}"
        );
        assert!(["baseline", "avx2", "avx512"].contains(&id.build.isa.as_str()));
        assert_eq!(
            id.build.features.contains(&"fabric".to_string()),
            cfg!(feature = "fabric")
        );
        let line = id.to_string();
        assert!(!line.contains('\n'), "{line}");
        assert!(line.starts_with(VERSION) && line.contains(&id.build.commit));
        let long = id.long();
        assert_eq!(long.lines().count(), 5, "{long}");
        assert_eq!(long.lines().next(), Some(VERSION));
        assert_eq!(long_version(), long);
    }

    #[test]
    fn the_identity_serialises_flat_and_the_build_round_trips() {
        let id = identity();
        let v = serde_json::to_value(&id).unwrap();
        for k in ["version", "commit", "rustc", "features", "isa"] {
            assert!(v.get(k).is_some(), "{k} missing in {v}");
        }
        let b: Build = serde_json::from_str(&serde_json::to_string(&id.build).unwrap()).unwrap();
        assert_eq!(b, id.build);
    }
}
