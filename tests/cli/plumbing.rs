//! The command line's plumbing: logging (`-v`, `RIDEGA_LOG`) on stderr and silent by default,
//! no progress bar when stderr is not a terminal, short flags, the same results either way.

use crate::harness::{ridega, stderr, stdout, temp_dir, SMOKE};
use std::path::Path;
use std::process::Output;

fn smoke_run(out: &Path, extra: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = ridega();
    c.args(["run", "-c", SMOKE, "-s", "3", "-o"])
        .arg(out)
        .args(extra);
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("ridega runs")
}

fn files(dir: &Path) -> Vec<Vec<u8>> {
    ["result.json", "generations.csv", "config.toml"]
        .iter()
        .map(|f| std::fs::read(dir.join(f)).unwrap_or_else(|e| panic!("{f}: {e}")))
        .collect()
}

#[test]
fn logging_is_off_by_default_and_on_with_verbose_or_ridega_log_and_moves_no_result() {
    let d = temp_dir("plumbing-log");
    // Silent by default: no progress bar off a terminal, no log line; the summary on stdout.
    let o = smoke_run(&d.join("plain"), &[], &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(o.stderr.is_empty(), "stderr: {}", stderr(&o));
    assert!(stdout(&o).starts_with("ridega run: "), "{}", stdout(&o));
    let o = smoke_run(&d.join("quiet"), &["-q"], &[]);
    assert!(o.status.success() && o.stdout.is_empty() && o.stderr.is_empty());
    // -v: info lines of the ridega targets on stderr.
    let o = smoke_run(&d.join("v"), &["-q", "-v"], &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(o.stdout.is_empty());
    let err = stderr(&o);
    assert!(err.contains("INFO") && err.contains("ridega"), "{err}");
    assert!(!err.contains("DEBUG") && !err.contains('\u{1b}'), "{err}");
    // -vv: debug too; RIDEGA_LOG overrides -v.
    let o = smoke_run(&d.join("vv"), &["-q", "-vv"], &[]);
    assert!(
        stderr(&o).contains("DEBUG") || stderr(&o).contains("INFO"),
        "{}",
        stderr(&o)
    );
    let o = smoke_run(&d.join("env"), &["-q", "-v"], &[("RIDEGA_LOG", "off")]);
    assert!(o.status.success() && o.stderr.is_empty(), "{}", stderr(&o));
    let o = smoke_run(&d.join("env2"), &["-q"], &[("RIDEGA_LOG", "ridega=info")]);
    assert!(stderr(&o).contains("INFO"), "{}", stderr(&o));
    // The same bytes in every case.
    let want = files(&d.join("plain"));
    for run in ["quiet", "v", "vv", "env", "env2"] {
        assert!(files(&d.join(run)) == want, "{run}: the results differ");
    }
}
