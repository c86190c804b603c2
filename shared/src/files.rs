//! Reading the files a user names (a config, a road profile, a secret, a result folder's
//! files): only a regular file, and only up to a stated size. A FIFO blocks its reader until
//! someone writes, a device such as `/dev/zero` feeds it without end and a sparse file can
//! claim gigabytes, so each is refused before a byte is read, with an error that says what the
//! path is instead.
//!
//! The errors are [`std::io::Error`]s (kind `InvalidInput` for a file of the wrong type or
//! size), so a caller reports them as it reports any other read error.

use std::fs::Metadata;
use std::io::{self, Read};
use std::path::Path;

/// The largest config file read (16 MiB; the bundled configs are a few kB).
pub const MAX_CONFIG_BYTES: u64 = 16 << 20;

/// The largest road profile read (2 GiB: the longest profile `ridega road generate` writes,
/// 5e7 samples, is about 1.6 GB).
pub const MAX_PROFILE_BYTES: u64 = 2 << 30;

/// The largest `islands.zenoh_config` (a Zenoh JSON5 file) or secret file read (1 MiB).
pub const MAX_SMALL_FILE_BYTES: u64 = 1 << 20;

/// The largest file of a result folder read back (`study.json`, `result.json`,
/// `generations.csv`, `timing.json`, `table.md`: 1 GiB).
pub const MAX_RESULT_BYTES: u64 = 1 << 30;

/// What a file is, in words for a message: `a regular file`, `a directory`, `a FIFO`,
/// `a character device`, `a block device`, `a socket`, `a symbolic link`.
pub fn kind(meta: &Metadata) -> &'static str {
    let t = meta.file_type();
    if t.is_file() {
        return "a regular file";
    }
    if t.is_dir() {
        return "a directory";
    }
    if t.is_symlink() {
        return "a symbolic link";
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    "not a regular file"
}

/// `n` bytes as people read a size (`812 bytes`, `16.0 MiB`, `7.0 GiB`).
fn size(n: u64) -> String {
    const UNITS: [&str; 4] = ["KiB", "MiB", "GiB", "TiB"];
    if n < 1024 {
        return format!("{n} bytes");
    }
    let mut v = n as f64 / 1024.0;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    format!("{v:.1} {}", UNITS[u])
}

fn refused(why: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, why)
}

/// The error for a file that is not a regular one, saying what it is.
fn not_regular(meta: &Metadata) -> io::Error {
    refused(format!("is {}, not a regular file", kind(meta)))
}

/// The error for a regular file of more than `max` bytes.
fn too_large(len: u64, max: u64) -> io::Error {
    refused(format!(
        "is {}, more than the {} read",
        size(len),
        size(max)
    ))
}

/// Checks that `path` (a symbolic link followed) is a regular file of at most `max` bytes,
/// without opening it; returns its metadata.
pub fn check_regular(path: &Path, max: u64) -> io::Result<Metadata> {
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        return Err(not_regular(&meta));
    }
    if meta.len() > max {
        return Err(too_large(meta.len(), max));
    }
    Ok(meta)
}

/// Opens a file without waiting for a writer, should it have become a FIFO since it was
/// checked (`O_NONBLOCK`, which changes nothing for a regular file's reads).
fn open_no_wait(path: &Path) -> io::Result<std::fs::File> {
    let mut o = std::fs::OpenOptions::new();
    o.read(true);
    // O_NONBLOCK's value on the architectures where Linux gives it 0o4000.
    #[cfg(all(
        target_os = "linux",
        any(
            target_arch = "x86_64",
            target_arch = "x86",
            target_arch = "aarch64",
            target_arch = "arm",
            target_arch = "riscv64",
            target_arch = "powerpc64",
            target_arch = "s390x"
        )
    ))]
    std::os::unix::fs::OpenOptionsExt::custom_flags(&mut o, 0o4000);
    o.open(path)
}

/// Reads `path` (a symbolic link followed) when it is a regular file of at most `max` bytes.
/// The type and size are checked before the file is opened and again on the open file, and at
/// most `max` bytes are read whatever the file does meanwhile.
pub fn read_regular(path: &Path, max: u64) -> io::Result<Vec<u8>> {
    check_regular(path, max)?;
    let f = open_no_wait(path)?;
    let meta = f.metadata()?;
    if !meta.is_file() {
        return Err(not_regular(&meta));
    }
    let mut bytes = Vec::with_capacity(meta.len().min(max) as usize);
    f.take(max.saturating_add(1)).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max {
        return Err(too_large(bytes.len() as u64, max));
    }
    Ok(bytes)
}

/// [`read_regular`] of a UTF-8 text file.
pub fn read_regular_text(path: &Path, max: u64) -> io::Result<String> {
    String::from_utf8(read_regular(path, max)?)
        .map_err(|_| io::Error::new(io::ErrorKind::InvalidData, "is not UTF-8 text".to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_regular_file_is_read_and_a_larger_one_refused() {
        let d = tempfile::tempdir().expect("temp dir");
        let p = d.path().join("c.toml");
        std::fs::write(&p, b"seed = 1\n").expect("write");
        assert_eq!(read_regular_text(&p, 9).expect("read"), "seed = 1\n");
        let e = read_regular(&p, 8).expect_err("too large");
        assert_eq!(e.kind(), io::ErrorKind::InvalidInput);
        assert_eq!(e.to_string(), "is 9 bytes, more than the 8 bytes read");
        let e = read_regular(d.path(), 8).expect_err("a directory");
        assert_eq!(e.to_string(), "is a directory, not a regular file");
    }

    #[cfg(unix)]
    #[test]
    fn a_device_is_refused_before_it_is_read() {
        let e = read_regular(Path::new("/dev/zero"), MAX_CONFIG_BYTES).expect_err("device");
        assert_eq!(e.to_string(), "is a character device, not a regular file");
    }

    #[test]
    fn sizes_read_as_people_write_them() {
        assert_eq!(size(812), "812 bytes");
        assert_eq!(size(MAX_CONFIG_BYTES), "16.0 MiB");
        assert_eq!(size(7 << 30), "7.0 GiB");
    }
}
