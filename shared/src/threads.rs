//! Thread counts taken from the environment, bounded. A count above what the machine can run
//! never makes a run faster and, large enough, exhausts the process table (`RAYON_NUM_THREADS
//! = 100000` had started 1573 threads after 12 s and kept going), so every count a binary takes
//! from the environment (`RAYON_NUM_THREADS`, `SLURM_CPUS_PER_TASK`) or a flag (`study
//! --jobs`) is at most [`PER_CORE`] times the cores this process may run on; the binaries
//! refuse a larger one at start (exit code 2, naming the variable and its value).

/// Rayon's thread count: every binary's pool and each worker process's.
pub const RAYON_ENV: &str = "RAYON_NUM_THREADS";

/// The cores of a Slurm task: what a study shares out over its runs.
pub const SLURM_ENV: &str = "SLURM_CPUS_PER_TASK";

/// The most threads per core a count may ask for.
pub const PER_CORE: usize = 4;

/// The cores this process may run on (its CPU affinity and cgroup quota), at least 1.
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// The largest count accepted: [`PER_CORE`] x [`cores`].
pub fn max_threads() -> usize {
    PER_CORE * cores()
}

/// A thread count that is refused; the message names the flag or variable and its value.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ThreadsError {
    /// A count above [`max_threads`].
    #[error("{what}: at most {max} ({PER_CORE} x the {cores} cores this process may use)")]
    TooMany {
        /// The flag or variable with its value, e.g. `--jobs 99`.
        what: String,
        /// The largest count accepted.
        max: usize,
        /// The cores this process may run on.
        cores: usize,
    },
    /// A variable whose value is not a whole number.
    #[error("{var}={value}: not a whole number of threads (unset it for one per core)")]
    NotANumber {
        /// The variable.
        var: String,
        /// Its value, trimmed.
        value: String,
    },
}

impl crate::error::BadInput for ThreadsError {
    fn is_bad_input(&self) -> bool {
        true
    }
}

/// Checks a count against [`max_threads`]; the error names `what` and the value.
pub fn check(what: &str, n: usize) -> Result<usize, ThreadsError> {
    let max = max_threads();
    if n > max {
        return Err(ThreadsError::TooMany {
            what: what.to_string(),
            max,
            cores: cores(),
        });
    }
    Ok(n)
}

/// The count in the environment variable `var`: `None` when it is unset, empty or 0 (rayon's
/// "one per core"); an error naming the variable and its value when it is not a whole number or
/// above [`max_threads`].
pub fn from_env(var: &str) -> Result<Option<usize>, ThreadsError> {
    let Some(raw) = std::env::var_os(var) else {
        return Ok(None);
    };
    let text = raw.to_string_lossy();
    let v = text.trim();
    if v.is_empty() {
        return Ok(None);
    }
    let n: usize = v.parse().map_err(|_| ThreadsError::NotANumber {
        var: var.to_string(),
        value: v.to_string(),
    })?;
    if n == 0 {
        return Ok(None);
    }
    check(&format!("{var}={v}"), n).map(Some)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_count_above_the_bound_is_named() {
        let max = max_threads();
        assert_eq!(check("--jobs 3", max), Ok(max));
        let e = check("RAYON_NUM_THREADS=100000", max + 1).expect_err("refused");
        assert!(
            e.to_string()
                .starts_with("RAYON_NUM_THREADS=100000: at most "),
            "{e}"
        );
    }
}
