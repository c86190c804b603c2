//! The run's secret and the keyed hash every network message carries (feature `zenoh`).
//!
//! Over shared memory the transport names a message's sender (its process id, see
//! [`crate::fabric::iceoryx::Received`]); over a network nothing does, so every message proves that its
//! sender knows the run's secret: 128 random bits, made by the coordinator for each run and
//! handed to workers in a file of mode 0600 or in the environment variable [`SECRET_ENV`]
//! (never on a command line, never in a log: [`Secret`]'s `Debug` prints no bits).
//!
//! A sealed message is `seq (u64 LE) | bound (u64 LE) | payload | tag (32 bytes)`, the tag
//! being HMAC-SHA3-256 under the secret of a domain string (what the message is and for whom:
//! the run id and the worker's id are part of it), `seq`, `bound` and the payload. `seq` is the
//! sender's counter, which the receiver requires to grow (a replayed request is refused);
//! `bound` ties a reply to the request it answers (a replayed reply answers no open request).
//! The tag is compared in constant time (`hmac`'s `verify_slice`).

use hmac::{Hmac, Mac};
use sha3::Sha3_256;
use std::path::Path;

/// The environment variable a worker reads the secret from (hex) when it is given no
/// `--secret-file`; Slurm's `srun` passes it on to the tasks.
pub const SECRET_ENV: &str = "RIDEGA_SECRET";

/// Bytes of the tag.
pub const TAG: usize = 32;

type HmacSha3 = Hmac<Sha3_256>;

/// The run's secret.
#[derive(Clone, PartialEq, Eq)]
pub struct Secret([u8; 16]);

impl std::fmt::Debug for Secret {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Secret(<128 bits, not shown>)")
    }
}

/// Why a secret could not be had, or a sealed message was refused.
#[derive(Debug, thiserror::Error)]
pub enum AuthError {
    /// The operating system gave no random bits.
    #[error("no random bits from the system")]
    Random(#[source] getrandom::Error),
    /// A secret file that cannot be read (`what` names it).
    #[error("{what}: cannot read it")]
    Unreadable {
        /// The file, as `secret file PATH`.
        what: String,
        /// The error reading it.
        #[source]
        source: std::io::Error,
    },
    /// A secret file that is not a regular file.
    #[error("{what}: is {kind}, not a regular file")]
    NotAFile {
        /// The file, as `secret file PATH`.
        what: String,
        /// What it is instead.
        kind: &'static str,
    },
    /// A secret file that others than its owner can read or write.
    #[error("{what}: mode {mode:04o} lets others read it; make it 0600 (chmod 600)")]
    Readable {
        /// The file, as `secret file PATH`.
        what: String,
        /// Its permission bits.
        mode: u32,
    },
    /// A text that is not 32 hex digits.
    #[error("{what}: not a ridega secret (32 hexadecimal digits, {found} characters found)")]
    NotASecret {
        /// Where the text came from (the file or the variable).
        what: String,
        /// How many characters it has.
        found: usize,
    },
    /// A message whose tag does not verify: its sender does not know the run's secret, or it
    /// was altered.
    #[error("authentication failed (the sender does not know the run's secret, or the message was altered)")]
    Tag,
    /// A message too short to hold its header and tag.
    #[error("a sealed message of {0} bytes is shorter than its header and tag")]
    Short(usize),
}

impl crate::error::BadInput for AuthError {
    /// A secret the user gave that is not usable; a refused message is not the user's.
    fn is_bad_input(&self) -> bool {
        matches!(
            self,
            AuthError::Unreadable { .. }
                | AuthError::NotAFile { .. }
                | AuthError::Readable { .. }
                | AuthError::NotASecret { .. }
        )
    }
}

impl Secret {
    /// 128 bits from the operating system's random source.
    pub fn generate() -> Result<Secret, AuthError> {
        let mut b = [0u8; 16];
        getrandom::getrandom(&mut b).map_err(AuthError::Random)?;
        Ok(Secret(b))
    }

    /// Parses 32 hex digits (surrounding white space ignored); `what` names the source in the
    /// error (the bits are never shown).
    pub fn from_hex(text: &str, what: &str) -> Result<Secret, AuthError> {
        let t = text.trim();
        let bad = || AuthError::NotASecret {
            what: what.to_string(),
            found: t.len(),
        };
        if t.len() != 32 || !t.bytes().all(|c| c.is_ascii_hexdigit()) {
            return Err(bad());
        }
        let mut b = [0u8; 16];
        for (i, byte) in b.iter_mut().enumerate() {
            *byte = u8::from_str_radix(&t[2 * i..2 * i + 2], 16).map_err(|_| bad())?;
        }
        Ok(Secret(b))
    }

    /// 32 lower-case hex digits: the file's and the variable's form.
    pub fn to_hex(&self) -> String {
        self.0.iter().map(|b| format!("{b:02x}")).collect()
    }

    /// Reads a secret file. Refuses one that others than its owner can read or write (mode
    /// must be 0600 or 0400, as ssh asks of a private key): the secret is the run's only
    /// protection against foreign processes on the network.
    pub fn read_file(path: &Path) -> Result<Secret, AuthError> {
        use std::os::unix::fs::PermissionsExt;
        let what = format!("secret file {}", path.display());
        let unreadable = |source| AuthError::Unreadable {
            what: what.clone(),
            source,
        };
        let meta = std::fs::metadata(path).map_err(unreadable)?;
        if !meta.is_file() {
            return Err(AuthError::NotAFile {
                what,
                kind: crate::files::kind(&meta),
            });
        }
        let mode = meta.permissions().mode() & 0o777;
        if mode & 0o077 != 0 {
            return Err(AuthError::Readable { what, mode });
        }
        // 32 hex digits and a line end: 4 KiB is far more than a secret file holds.
        let text = crate::files::read_regular_text(path, 4096).map_err(unreadable)?;
        Secret::from_hex(&text, &what)
    }

    /// The secret in [`SECRET_ENV`], if the variable is set.
    pub fn from_env() -> Option<Result<Secret, AuthError>> {
        let v = std::env::var(SECRET_ENV).ok()?;
        Some(Secret::from_hex(&v, SECRET_ENV))
    }

    /// Writes the secret to a new file of mode 0600, atomically (a temporary file of mode 0600
    /// in the same folder, then renamed), so no reader ever sees a partial or readable file.
    pub fn write_file(&self, path: &Path) -> std::io::Result<()> {
        use std::io::Write;
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        // tempfile creates its files with mode 0600.
        let mut f = tempfile::Builder::new()
            .prefix(".secret")
            .tempfile_in(dir)?;
        writeln!(f, "{}", self.to_hex())?;
        f.as_file().sync_all()?;
        f.persist(path).map_err(|e| e.error)?;
        Ok(())
    }

    fn mac(&self, domain: &[u8], seq: u64, bound: u64, payload: &[u8]) -> HmacSha3 {
        // HMAC takes keys of any length.
        #[allow(clippy::expect_used)]
        let mut m = HmacSha3::new_from_slice(&self.0).expect("HMAC takes any key length");
        m.update(&(domain.len() as u64).to_le_bytes());
        m.update(domain);
        m.update(&seq.to_le_bytes());
        m.update(&bound.to_le_bytes());
        m.update(payload);
        m
    }

    /// Seals `payload` for `domain`: header, payload, tag.
    pub fn seal(&self, domain: &[u8], seq: u64, bound: u64, payload: &[u8]) -> Vec<u8> {
        let tag = self
            .mac(domain, seq, bound, payload)
            .finalize()
            .into_bytes();
        let mut b = Vec::with_capacity(16 + payload.len() + TAG);
        b.extend_from_slice(&seq.to_le_bytes());
        b.extend_from_slice(&bound.to_le_bytes());
        b.extend_from_slice(payload);
        b.extend_from_slice(&tag);
        b
    }

    /// Opens a sealed message of `domain`: its `seq`, `bound` and payload when the tag
    /// verifies. The caller checks `seq` and `bound`.
    pub fn open<'a>(&self, domain: &[u8], b: &'a [u8]) -> Result<Sealed<'a>, AuthError> {
        if b.len() < 16 + TAG {
            return Err(AuthError::Short(b.len()));
        }
        let (body, tag) = b.split_at(b.len() - TAG);
        let seq = u64::from_le_bytes(body[..8].try_into().map_err(|_| AuthError::Tag)?);
        let bound = u64::from_le_bytes(body[8..16].try_into().map_err(|_| AuthError::Tag)?);
        let payload = &body[16..];
        self.mac(domain, seq, bound, payload)
            .verify_slice(tag)
            .map_err(|_| AuthError::Tag)?;
        Ok(Sealed {
            seq,
            bound,
            payload,
        })
    }
}

/// An opened message.
#[derive(Debug, Clone, Copy)]
pub struct Sealed<'a> {
    /// The sender's counter.
    pub seq: u64,
    /// The request this answers (0 for a request).
    pub bound: u64,
    /// The message.
    pub payload: &'a [u8],
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sealed_message_opens_only_with_its_secret_domain_and_bytes() {
        let s = Secret::generate().expect("random");
        let other = Secret::generate().expect("random");
        assert_ne!(s, other);
        let b = s.seal(b"ridega/request/1/2", 7, 3, b"island");
        let o = s.open(b"ridega/request/1/2", &b).expect("opens");
        assert_eq!((o.seq, o.bound, o.payload), (7, 3, &b"island"[..]));
        assert!(matches!(
            other.open(b"ridega/request/1/2", &b).err(),
            Some(AuthError::Tag)
        ));
        assert!(matches!(
            s.open(b"ridega/request/1/3", &b).err(),
            Some(AuthError::Tag)
        ));
        for i in 0..b.len() {
            let mut t = b.clone();
            t[i] ^= 1;
            assert!(
                matches!(
                    s.open(b"ridega/request/1/2", &t).err(),
                    Some(AuthError::Tag)
                ),
                "byte {i}"
            );
        }
        assert!(matches!(
            s.open(b"x", &b[..10]).err(),
            Some(AuthError::Short(10))
        ));
    }

    #[test]
    fn the_secret_file_is_0600_round_trips_and_is_never_printed() {
        use std::os::unix::fs::PermissionsExt;
        let d = tempfile::tempdir().expect("temp dir");
        let p = d.path().join("secret");
        let s = Secret::generate().expect("random");
        s.write_file(&p).expect("written");
        let mode = std::fs::metadata(&p).expect("meta").permissions().mode() & 0o777;
        assert_eq!(mode, 0o600);
        assert_eq!(Secret::read_file(&p).expect("read"), s);
        assert!(!format!("{s:?}").contains(&s.to_hex()));
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o644)).expect("chmod");
        let e = Secret::read_file(&p).expect_err("refused").to_string();
        assert!(e.contains("mode 0644") && e.contains("chmod 600"), "{e}");
        let e = Secret::from_hex("abc", "RIDEGA_SECRET")
            .expect_err("refused")
            .to_string();
        assert!(
            e.contains("RIDEGA_SECRET") && e.contains("32 hexadecimal"),
            "{e}"
        );
    }
}
