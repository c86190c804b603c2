//! The C kernels of `bench eval`: the repository's own reference kernel
//! (`coordinator/bench/reference.c`, embedded in the binary, written from the equations), and
//! optionally a second file with the same command-line contract as a cross-check
//! (`--c-kernel FILE`, when given). Each is compiled with
//! `cc -O3 -march=native` into a temporary folder, removed when the kernel is dropped.

use super::measure::Figure;
use crate::output::write_atomic;
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

/// The embedded reference kernel's source.
pub const REFERENCE_C: &str = include_str!("../../bench/reference.c");

/// A compiled C kernel: `EXE exact|rk4 N [dt] [T]` prints `<x> evals/s` and `J_last=<j>`.
#[derive(Debug)]
pub struct CKernel {
    /// The folder of the executable (and of the embedded source), removed on drop.
    _dir: tempfile::TempDir,
    exe: PathBuf,
    /// Where the source came from, for the figures' conditions.
    origin: String,
    /// The figures' path names are `<prefix><scheme>`: `c-exact`, `c-limit-rk4`, ...
    prefix: &'static str,
}

/// Why a kernel is not there.
#[derive(Debug)]
pub enum Missing {
    /// No `cc` on PATH.
    NoCompiler,
    /// The compiler failed (its message).
    BuildFailed(String),
}

impl CKernel {
    /// Compiles the embedded reference kernel (rows `c-exact`, `c-rk4`).
    pub fn reference() -> Result<std::result::Result<CKernel, Missing>> {
        let dir = temp()?;
        let src = dir.path().join("reference.c");
        write_atomic(&src, REFERENCE_C.as_bytes())?;
        Ok(Self::compile(
            dir,
            &src,
            "embedded coordinator/bench/reference.c".into(),
            "c-",
        ))
    }

    /// Compiles a cross-check kernel from a file (rows `c-limit-exact`, `c-limit-rk4`); `None`
    /// when the file does not exist.
    pub fn cross_check(src: &Path) -> Result<Option<std::result::Result<CKernel, Missing>>> {
        if !src.is_file() {
            return Ok(None);
        }
        Ok(Some(Self::compile(
            temp()?,
            src,
            src.display().to_string(),
            "c-limit-",
        )))
    }

    fn compile(
        dir: tempfile::TempDir,
        src: &Path,
        origin: String,
        prefix: &'static str,
    ) -> std::result::Result<CKernel, Missing> {
        let exe = dir.path().join("kernel");
        let out = std::process::Command::new("cc")
            .args(["-O3", "-march=native", "-o"])
            .arg(&exe)
            .arg(src)
            .arg("-lm")
            .output();
        match out {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Err(Missing::NoCompiler),
            Err(e) => Err(Missing::BuildFailed(e.to_string())),
            Ok(o) if !o.status.success() => Err(Missing::BuildFailed(format!(
                "{}: {}",
                o.status,
                String::from_utf8_lossy(&o.stderr).trim()
            ))),
            Ok(_) => Ok(CKernel {
                _dir: dir,
                exe,
                origin,
                prefix,
            }),
        }
    }

    /// Runs `n` evaluations with `scheme` (`exact` or `rk4`).
    pub fn measure(&self, scheme: &str, n: usize) -> Result<Figure> {
        let o = std::process::Command::new(&self.exe)
            .arg(scheme)
            .arg(n.to_string())
            .output()
            .with_context(|| format!("cannot run the C kernel {}", self.origin))?;
        let text = String::from_utf8_lossy(&o.stdout).to_string();
        let eps = text
            .split_whitespace()
            .collect::<Vec<_>>()
            .windows(2)
            .find(|w| w[1] == "evals/s")
            .and_then(|w| w[0].parse::<f64>().ok())
            .with_context(|| format!("cannot read the C kernel's output: {text}"))?;
        let j = text
            .split("J_last=")
            .nth(1)
            .and_then(|s| s.trim().parse::<f64>().ok())
            .unwrap_or(f64::NAN);
        Ok(Figure {
            path: format!("{}{scheme}", self.prefix),
            conditions: format!(
                "{} (cc -O3 -march=native), linear, 2 bumps, dt 1e-4, T 1 s",
                self.origin
            ),
            threads: 1,
            evals: n,
            rounds: 1,
            seconds: n as f64 / eps,
            evals_per_s: eps,
            us_per_eval: 1e6 / eps,
            j_last: j,
        })
    }
}

fn temp() -> Result<tempfile::TempDir> {
    tempfile::Builder::new()
        .prefix("ridega-bench-c-")
        .tempdir()
        .context("cannot create a temporary folder for the C kernel")
}
