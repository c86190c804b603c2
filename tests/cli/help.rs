//! `--help` and `--version` of both binaries.

use crate::harness::{run, stderr, stdout, worker_exe, SMOKE};
use std::process::Command;

#[test]
fn ridega_help_and_subcommand_help_exit_zero() {
    for args in [
        &["--help"][..],
        &["simulate", "--help"],
        &["frf", "--help"],
        &["road", "--help"],
        &["road", "generate", "--help"],
        &["road", "iri", "--help"],
        &["bench", "--help"],
        &["bench", "eval", "--help"],
        &["bench", "ga", "--help"],
        &["bench", "migration", "--help"],
        &["bench", "scale", "--help"],
        &["bench", "stress", "--help"],
        &["bench", "all", "--help"],
        &["sweep", "--help"],
        &["run", "--help"],
        &["study", "--help"],
        &["compare", "--help"],
        &["clean", "--help"],
        &["completions", "--help"],
        &["man", "--help"],
    ] {
        let o = run(args);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
        assert!(stdout(&o).contains("Usage:"), "{args:?}: {}", stdout(&o));
    }
    let top = stdout(&run(&["--help"]));
    for sub in [
        "run",
        "study",
        "compare",
        "simulate",
        "frf",
        "sweep",
        "road",
        "bench",
        "clean",
        "completions",
        "man",
    ] {
        assert!(top.contains(sub), "--help lists {sub}: {top}");
    }
    let sim = stdout(&run(&["simulate", "--help"]));
    for flag in ["--config", "--set", "--format", "--trace"] {
        assert!(sim.contains(flag), "simulate --help lists {flag}: {sim}");
    }
}

#[test]
fn ridega_version_is_the_package_version() {
    let o = run(&["-V"]);
    assert!(o.status.success());
    assert_eq!(
        stdout(&o).trim(),
        format!("ridega {}", env!("CARGO_PKG_VERSION"))
    );
}

/// `--version` (the long version) prints the build identity: version, git commit, rustc,
/// enabled features and the kernel's instruction set.
#[test]
fn ridega_long_version_prints_the_build_identity() {
    let o = run(&["--version"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some(format!("ridega {}", env!("CARGO_PKG_VERSION")).as_str()),
        "{text}"
    );
    for key in ["commit:", "rustc:", "features:", "isa:"] {
        let line = text
            .lines()
            .find(|l| l.starts_with(key))
            .unwrap_or_else(|| panic!("--version has no {key} line: {text}"));
        assert!(line.len() > key.len() + 1, "{line}");
    }
    // The binary a user runs has no fault hooks, also when the test build made it.
    assert!(!text.contains("fault-injection"), "{text}");
    assert!(
        ["baseline", "avx2", "avx512"]
            .iter()
            .any(|isa| text.contains(&format!("isa:      {isa}"))),
        "{text}"
    );
}

#[test]
fn ridega_without_a_subcommand_is_a_usage_error() {
    let o = run(&[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(o.stdout.is_empty());
}

#[test]
fn ridega_worker_help_exits_zero() {
    let worker = worker_exe();
    if !worker.exists() {
        println!(
            "note: {} is not built (build the workspace); skipping",
            worker.display()
        );
        return;
    }
    let o = Command::new(&worker)
        .arg("--help")
        .env_clear()
        .output()
        .expect("ridega-worker runs");
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("Usage:"), "{}", stdout(&o));
}

/// The top-level help lists the exit codes and what they mean.
#[test]
fn ridega_help_lists_the_exit_codes() {
    let top = stdout(&run(&["--help"]));
    assert!(top.contains("Exit codes:"), "{top}");
    for (code, what) in [
        ("0", "done"),
        ("1", "failure"),
        ("2", "bad input"),
        ("130", "interrupted"),
    ] {
        assert!(
            top.lines()
                .any(|l| l.trim_start().starts_with(code) && l.contains(what)),
            "exit code {code} ({what}) in --help: {top}"
        );
    }
}

/// `run` says in its usage that one of --config and --resume is required; neither (or both)
/// is a usage error, exit code 2, with nothing on stdout.
#[test]
fn run_requires_one_of_config_and_resume() {
    let help = stdout(&run(&["run", "--help"]));
    assert!(
        help.contains("<--config <FILE>|--resume <DIR>>"),
        "run --help usage: {help}"
    );
    for args in [
        &["run"][..],
        &["run", "--quiet"],
        &["run", "--config", SMOKE, "--resume", "x"],
    ] {
        let o = run(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(o.stdout.is_empty());
        let err = stderr(&o);
        assert!(
            err.contains("--config") && err.contains("--resume"),
            "{err}"
        );
    }
}

/// The short flags of the common options are listed next to their long names.
#[test]
fn common_options_have_short_flags() {
    for (args, shorts) in [
        (
            &["run", "--help"][..],
            &["-c, --config", "-s, --seed", "-o, --out", "-q, --quiet"][..],
        ),
        (
            &["study", "--help"],
            &[
                "-c, --config",
                "-s, --seed",
                "-o, --out",
                "-j, --jobs",
                "-q, --quiet",
            ],
        ),
        (&["simulate", "--help"], &["-c, --config"]),
        (
            &["road", "generate", "--help"],
            &["-s, --seed", "-o, --out"],
        ),
        (&["bench", "eval", "--help"], &["-c, --config"]),
        (&["--help"], &["-v, --verbose"]),
    ] {
        let h = stdout(&run(args));
        for s in shorts {
            assert!(h.contains(s), "{args:?} lists {s}: {h}");
        }
    }
}

/// `ridega completions SHELL` prints a script for each shell clap_complete knows, naming the
/// subcommands.
#[test]
fn completions_for_every_shell_name_the_subcommands() {
    for shell in ["bash", "zsh", "fish", "elvish", "powershell"] {
        let o = run(&["completions", shell]);
        assert!(o.status.success(), "{shell}: {}", stderr(&o));
        let script = stdout(&o);
        for sub in ["simulate", "study", "bench", "completions"] {
            assert!(script.contains(sub), "{shell} completion names {sub}");
        }
    }
    let o = run(&["completions", "tcsh"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

/// `ridega man` prints the roff page naming the subcommands; `--out DIR` writes one page per
/// command and subcommand.
#[test]
fn man_prints_the_page_and_writes_one_per_subcommand() {
    let o = run(&["man"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let page = stdout(&o);
    assert!(page.starts_with(".ie") || page.contains(".TH"), "{page}");
    for sub in ["simulate", "study", "bench"] {
        assert!(page.contains(sub), "the page names {sub}");
    }
    let d = crate::harness::temp_dir("man");
    let o = crate::harness::ridega()
        .args(["man", "--out"])
        .arg(&*d)
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", stderr(&o));
    for page in [
        "ridega.1",
        "ridega-run.1",
        "ridega-bench-eval.1",
        "ridega-road-generate.1",
    ] {
        let text = std::fs::read_to_string(d.join(page)).unwrap_or_else(|e| panic!("{page}: {e}"));
        assert!(text.contains(".TH"), "{page}: {text}");
    }
    let o = run(&["man", "--out", "no/such/folder"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("no/such/folder"));
}
