//! Everything the command line writes goes through here: files atomically ([`write_atomic`]:
//! a temporary file in the same folder, fsynced, renamed, the folder fsynced), so a reader never
//! sees a half-written file; standard output through [`emit`]; output paths checked before any
//! work ([`check_output_path`], [`OutDir`]). The files of a run ([`run`], with its best design
//! as a config, [`best`], and its figures, [`figures`]) and of a study ([`study`]) are built and
//! written in their modules; CSV text comes from [`csv`].

pub mod best;
pub mod csv;
pub mod figures;
pub mod finished;
mod out_dir;
pub mod run;
pub mod study;

pub use out_dir::{held_message, FolderLock, Hold, OutDir, LOCK};

use crate::error::bad;
use anyhow::{Context, Result};
use std::io::Write;
use std::path::Path;

/// This machine's host name, for temporary file names (`localhost` when it cannot be read).
pub fn host() -> String {
    #[cfg(target_os = "linux")]
    if let Ok(h) = nix::unistd::gethostname() {
        let h = h.to_string_lossy();
        if !h.is_empty() && !h.contains('/') {
            return h.into_owned();
        }
    }
    "localhost".into()
}

/// Writes `bytes` to `path` atomically: a temporary file in the same folder
/// (`.<name>.tmp-<host>-<pid>`, created new, with the permissions `File::create` would give), the bytes
/// written and the file fsynced, then renamed over `path` (tempfile's `persist`) and the folder
/// fsynced, so that the rename itself survives a crash. A reader sees the old file or the new
/// one, never a part; on any error the temporary file is removed and `path` is untouched.
///
/// The temporary name is fixed (no random part), so that a test can block it; a stale regular
/// file of that name (left by a killed process with the same host and pid) is removed first.
///
/// Only a regular file is ever replaced: a FIFO, a device node, a symbolic link or a socket at
/// `path` is bad input (exit 2) and stays as it is (the rename would put a regular file in its
/// place: `/dev/full` replaced by a CSV).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    if let Some(what) = not_regular(path) {
        return Err(bad(format!(
            "{}: is {what}; ridega replaces only a regular file",
            path.display()
        )));
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .with_context(|| format!("{} is not a file path", path.display()))?;
    // Named by host and process: the shards of a study on several nodes of a shared file
    // system write study.json and config.toml into one folder at once.
    let prefix = format!(
        ".{}.tmp-{}-{}",
        name.to_string_lossy(),
        host(),
        std::process::id()
    );
    let tmp = dir.join(&prefix);
    if tmp.symlink_metadata().is_ok_and(|m| m.is_file()) {
        let _ = std::fs::remove_file(&tmp);
    }
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).rand_bytes(0);
    // 0666 less the umask, as `File::create` gives (tempfile's default, 0600, would hide results
    // from the other users of a shared machine).
    #[cfg(unix)]
    builder.permissions(std::os::unix::fs::PermissionsExt::from_mode(0o666));
    let mut f = builder
        .tempfile_in(dir)
        .with_context(|| format!("cannot create {}", tmp.display()))?;
    f.write_all(bytes)
        .with_context(|| format!("cannot write {}", tmp.display()))?;
    f.as_file()
        .sync_all()
        .with_context(|| format!("cannot sync {}", tmp.display()))?;
    // Checked again just before the rename: the file may have been made since.
    if let Some(what) = not_regular(path) {
        return Err(bad(format!(
            "{}: is {what}; ridega replaces only a regular file",
            path.display()
        )));
    }
    f.persist(path)
        .map_err(|e| e.error)
        .with_context(|| format!("cannot rename into {}", path.display()))?;
    sync_dir(dir).with_context(|| format!("cannot sync the folder {}", dir.display()))
}

/// What is at `path` when it is there and not a regular file (`a FIFO`, `a symbolic link to
/// /dev/full`, ...), the link itself not followed; `None` for a regular file or nothing.
fn not_regular(path: &Path) -> Option<String> {
    let meta = path.symlink_metadata().ok()?;
    if meta.is_file() {
        return None;
    }
    let what = ridega::files::kind(&meta);
    Some(match std::fs::read_link(path) {
        Ok(to) if meta.file_type().is_symlink() => format!("{what} to {}", to.display()),
        _ => what.to_string(),
    })
}

/// [`write_atomic`] of the file an option names: an error names the option and the path.
pub fn write_output(flag: &str, path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic(path, bytes).with_context(|| format!("{flag} {}", path.display()))
}

/// fsync of a folder, so that a rename in it is durable.
fn sync_dir(dir: &Path) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        std::fs::File::open(dir)?.sync_all()
    }
    #[cfg(not(unix))]
    {
        let _ = dir;
        Ok(())
    }
}

/// Writes a folder's `config.toml` so that it repeats the run from any working directory and
/// after the folder is moved: each profile file a scenario reads is copied into the folder
/// (`profiles/<scenario index>/<file name>`) and `config.toml` names the copy by a path relative
/// to the folder. The copies are written before `config.toml` (a copy onto itself, as on
/// `--resume`, rewrites the same bytes); the folder's config has the same hash as `cfg`.
pub fn write_config(dir: &Path, cfg: &ridega::config::ValidConfig) -> Result<()> {
    let (folder_cfg, copies) = cfg.for_folder();
    for (from, rel) in &copies {
        let bytes = ridega::files::read_regular(from, ridega::files::MAX_PROFILE_BYTES)
            .with_context(|| format!("cannot read {}", from.display()))?;
        let to = dir.join(rel);
        if let Some(parent) = to.parent() {
            std::fs::create_dir_all(parent)
                .with_context(|| format!("cannot create {}", parent.display()))?;
        }
        write_atomic(&to, &bytes)?;
    }
    write_atomic(&dir.join("config.toml"), folder_cfg.to_toml()?.as_bytes())
}

/// Writes text to standard output. A closed pipe (`ridega ... | head`) is not an error: the
/// reader has what it wanted, so the rest is dropped quietly.
pub fn emit(text: &str) -> Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(e).context("cannot write to standard output")
        }
        _ => Ok(()),
    }
}

/// Checks, before any work is done, that an output file can be created where the user asked:
/// the path names no line break, is not a folder, a FIFO, a device node, a socket or a
/// symbolic link (only a regular file is replaced), and its folder exists and takes a new file
/// (a probe file, created and removed at once). Bad input (exit 2) naming `flag` otherwise.
pub fn check_output_path(flag: &str, path: &Path) -> Result<()> {
    let bad = |why: String| bad(format!("{flag} {}: {why}", path.display()));
    if path.as_os_str().as_encoded_bytes().contains(&b'\n') {
        return Err(crate::error::bad(format!(
            "{flag} {path:?}: a path with a line break is refused"
        )));
    }
    if path.is_dir() {
        return Err(bad("is a directory".to_string()));
    }
    if path.file_name().is_none() {
        return Err(bad("is not a file path".to_string()));
    }
    if let Some(what) = not_regular(path) {
        return Err(bad(format!(
            "is {what}; ridega replaces only a regular file"
        )));
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        return Err(bad(format!("folder {} does not exist", dir.display())));
    }
    check_writable_dir(dir).map_err(|e| bad(e.to_string()))
}

/// Whether a new file can be made in `dir`: a probe file (`.ridega-probe-*`, random suffix)
/// created and removed at once. The error says which folder and why.
pub fn check_writable_dir(dir: &Path) -> Result<()> {
    tempfile::Builder::new()
        .prefix(".ridega-probe-")
        .tempfile_in(dir)
        .map(drop)
        .map_err(|e| {
            anyhow::anyhow!(
                "cannot create a file in the folder {}: {}",
                dir.display(),
                e.kind()
            )
        })
}

/// Renders a chart and writes it as the SVG file option `flag` names ([`write_output`]).
pub fn write_svg(flag: &str, path: &Path, chart: &ridega::report::plot::Chart) -> Result<()> {
    let svg = ridega::report::plot::render(chart).map_err(|e| anyhow::anyhow!("plot: {e}"))?;
    write_output(flag, path, svg.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn write_atomic_replaces_the_file_and_leaves_no_temporary() {
        let d = tempfile::tempdir().expect("temp dir");
        let p = d.path().join("result.json");
        write_atomic(&p, b"one").expect("first write");
        write_atomic(&p, b"two").expect("second write");
        assert_eq!(std::fs::read(&p).expect("read"), b"two");
        let names: Vec<_> = std::fs::read_dir(d.path())
            .expect("list")
            .map(|e| e.expect("entry").file_name())
            .collect();
        assert_eq!(names, ["result.json"]);
        // The mode File::create gives (0666 less the umask), not tempfile's 0600.
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&p).expect("meta").permissions().mode() & 0o777;
            let probe = d.path().join("probe");
            std::fs::File::create(&probe).expect("probe");
            let want = std::fs::metadata(&probe)
                .expect("meta")
                .permissions()
                .mode()
                & 0o777;
            assert_eq!(mode, want);
        }
    }

    #[cfg(unix)]
    #[test]
    fn a_fifo_or_a_link_is_never_replaced() {
        use std::os::unix::fs::FileTypeExt;
        let d = tempfile::tempdir().expect("temp dir");
        let fifo = d.path().join("result.json");
        let made = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .expect("mkfifo");
        assert!(made.success());
        let e = write_atomic(&fifo, b"{}").expect_err("a FIFO");
        assert!(format!("{e:#}").contains("is a FIFO"), "{e:#}");
        assert_eq!(crate::error::exit_code(&e), crate::error::Exit::BadInput);
        let t = fifo.symlink_metadata().expect("still there").file_type();
        assert!(t.is_fifo());
        let link = d.path().join("timing.json");
        std::os::unix::fs::symlink(d.path().join("elsewhere"), &link).expect("symlink");
        let e = write_atomic(&link, b"{}").expect_err("a link");
        assert!(format!("{e:#}").contains("is a symbolic link to"), "{e:#}");
        assert!(link
            .symlink_metadata()
            .expect("link")
            .file_type()
            .is_symlink());
        assert!(!d.path().join("elsewhere").exists());
        // No temporary file was left.
        let mut names: Vec<_> = std::fs::read_dir(d.path())
            .expect("list")
            .map(|e| e.expect("entry").file_name())
            .collect();
        names.sort();
        assert_eq!(names, ["result.json", "timing.json"]);
    }

    #[test]
    fn a_blocked_temporary_name_fails_and_keeps_the_old_file() {
        let d = tempfile::tempdir().expect("temp dir");
        let p = d.path().join("checkpoint.bin");
        write_atomic(&p, b"old").expect("write");
        let blocker = d.path().join(format!(
            ".checkpoint.bin.tmp-{}-{}",
            host(),
            std::process::id()
        ));
        std::fs::create_dir(&blocker).expect("blocker");
        assert!(write_atomic(&p, b"new").is_err());
        assert_eq!(std::fs::read(&p).expect("read"), b"old");
        std::fs::remove_dir(&blocker).expect("blocker");
        write_atomic(&p, b"new").expect("write once unblocked");
        assert_eq!(std::fs::read(&p).expect("read"), b"new");
    }
}
