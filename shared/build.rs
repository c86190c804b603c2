//! Build script of the library: records the build identity that `ridega::build` reports (the
//! git commit of the source tree and the compiler's version), since the determinism promise is
//! per binary.
//!
//! * `RIDEGA_GIT_COMMIT`: `git rev-parse --short=12 HEAD`, with `-dirty` when `git status
//!   --porcelain` lists anything; `unknown` when git is missing or the crate is not the root of
//!   its own repository's workspace (a crates tarball, a vendored copy inside another repo).
//! * `RIDEGA_RUSTC`: `$RUSTC --version`, without the leading `rustc `.
//!
//! Reruns only when the commit can have changed: HEAD, the branch it points to (its loose ref
//! file, or `packed-refs`), the index (a commit or `git add`) and the HEAD reflog (any move of
//! HEAD), and when this crate's own sources change (they rebuild the crate anyway). An edit
//! elsewhere in the workspace after the last of those does not rerun it, so `-dirty` can be
//! stale until the next commit or `git add`; a commit always refreshes it.

use std::path::{Path, PathBuf};
use std::process::Command;

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=src");
    let manifest = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_default());
    let commit = git_commit(&manifest).unwrap_or_else(|| "unknown".to_string());
    println!("cargo:rustc-env=RIDEGA_GIT_COMMIT={commit}");
    println!("cargo:rustc-env=RIDEGA_RUSTC={}", rustc_version());
}

/// Runs git in `dir` with `args` (never taking optional locks, so that `git status` does not
/// rewrite the index it is watched through); its trimmed stdout on success.
fn git(dir: &Path, args: &[&str]) -> Option<String> {
    let out = Command::new("git")
        .arg("--no-optional-locks")
        .args(args)
        .current_dir(dir)
        .output()
        .ok()?;
    if !out.status.success() {
        return None;
    }
    Some(String::from_utf8_lossy(&out.stdout).trim().to_string())
}

/// The commit of the workspace this crate is built in, if it is a git checkout of its own.
fn git_commit(manifest: &Path) -> Option<String> {
    // The workspace root is the crate's parent folder; it must be the repository's top level,
    // so that a copy of the crate inside some other repository does not report that one.
    let workspace = manifest.parent()?.canonicalize().ok()?;
    let top = PathBuf::from(git(manifest, &["rev-parse", "--show-toplevel"])?);
    if top.canonicalize().ok()? != workspace {
        return None;
    }
    watch(manifest);
    let head = git(manifest, &["rev-parse", "--short=12", "HEAD"])?;
    let dirty = !git(manifest, &["status", "--porcelain"])?.is_empty();
    Some(if dirty { format!("{head}-dirty") } else { head })
}

/// Emits `rerun-if-changed` for the git files that move when the commit or the index does.
/// Only paths that exist: a missing one would make cargo rerun the script on every build.
fn watch(manifest: &Path) {
    let path = |p: &str| {
        git(
            manifest,
            &["rev-parse", "--path-format=absolute", "--git-path", p],
        )
        .map(PathBuf::from)
    };
    let mut files = vec![path("HEAD"), path("index"), path("logs/HEAD")];
    // On a branch: its loose ref, or packed-refs when it has none (and packed-refs anyway,
    // where `git pack-refs` moves it). Detached, HEAD holds the commit itself.
    if let Some(branch) = git(manifest, &["symbolic-ref", "-q", "HEAD"]) {
        files.push(path(&branch));
        files.push(path("packed-refs"));
    }
    for f in files.into_iter().flatten() {
        if f.is_file() {
            println!("cargo:rerun-if-changed={}", f.display());
        }
    }
}

/// `$RUSTC --version` without the leading `rustc ` (`unknown` if it cannot be run).
fn rustc_version() -> String {
    let rustc = std::env::var_os("RUSTC").unwrap_or_else(|| "rustc".into());
    Command::new(rustc)
        .arg("--version")
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .map(|v| v.strip_prefix("rustc ").map(str::to_string).unwrap_or(v))
        .unwrap_or_else(|| "unknown".to_string())
}
