//! What the command line says: every usage error is one line naming
//! the flag and the value plus the `--help` hint; summaries print the config's words; every CSV
//! starts with its header; thread counts from the environment are bounded.

use crate::harness::{
    assert_bad_input, generate_args, hermetic, ridega, run, run_ok, stderr, stdout, temp_dir,
    worker_exe, Proc, FRF_COLUMNS, PAPER, SMOKE,
};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The `--help` hint, the second and last line of every usage error.
const HINT: &str = "For more information, try '--help'.";

/// Asserts a usage error: exit code 2, nothing on stdout, exactly two lines on stderr, the
/// first `ridega: error: ...` naming every one of `needles`, the second [`HINT`].
fn assert_usage(args: &[&str], needles: &[&str]) {
    let o = run(args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(o.stdout.is_empty(), "{args:?}: stdout {}", stdout(&o));
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(
        lines.len(),
        2,
        "{args:?}: one line and the hint, got {err:?}"
    );
    assert!(lines[0].starts_with("ridega: error: "), "{args:?}: {err:?}");
    assert_eq!(lines[1], HINT, "{args:?}");
    for n in needles {
        assert!(lines[0].contains(n), "{args:?}: should name {n:?}: {err:?}");
    }
}

/// Usage errors of every kind (missing values, missing arguments, unknown flags and
/// subcommands, bad numbers, negative numbers, bad choices, conflicts, repeats), in every
/// subcommand: one line naming the flag and the value, then the hint.
#[test]
fn usage_errors_are_one_line_naming_the_flag_and_the_value() {
    let n = numbers_refused() + choices_arguments_and_flags_refused();
    assert!(n >= 40);
}

/// Asserts every usage error of `cases`; returns how many there were.
fn assert_usage_cases(cases: &[(&[&str], &[&str])]) -> usize {
    for (args, needles) in cases {
        assert_usage(args, needles);
    }
    cases.len()
}

/// Negative numbers, values that are not numbers or are too large.
fn numbers_refused() -> usize {
    let smoke = SMOKE;
    assert_usage_cases(&[
        // Negative numbers are values of the flag, not unknown flags.
        (&["run", "--seed", "-1"], &["'--seed <N>'", "'-1'"]),
        (
            &["study", "--config", smoke, "--runs", "-1"],
            &["'--runs <R>'", "'-1'"],
        ),
        (
            &["study", "--config", smoke, "--runs", "2", "--jobs", "-2"],
            &["--jobs", "'-2'"],
        ),
        (
            &[
                "road", "generate", "--class", "C", "--length", "10", "--seed", "-3",
            ],
            &["--seed", "'-3'"],
        ),
        (
            &generate_args("C", "10", &["--components", "-5"]),
            &["--components", "'-5'"],
        ),
        (
            &["frf", "--config", smoke, "--points", "-3"],
            &["--points", "'-3'"],
        ),
        (&["bench", "eval", "--evals", "-1"], &["--evals", "'-1'"]),
        // Not numbers, or too large.
        (
            &["run", "--config", smoke, "--seed", "abc"],
            &["--seed", "'abc'", "not a whole number"],
        ),
        (
            &[
                "run",
                "--config",
                smoke,
                "--seed",
                "99999999999999999999999",
            ],
            &["--seed", "'99999999999999999999999'", "too large"],
        ),
        (
            &["study", "--config", smoke, "--runs", "1.5"],
            &["--runs", "'1.5'"],
        ),
        (
            &["road", "generate", "--class", "C", "--length", "x"],
            &["--length", "'x'", "not a number"],
        ),
        (
            &[
                "road", "generate", "--class", "C", "--length", "10", "--dx", "abc",
            ],
            &["--dx", "'abc'"],
        ),
        (
            &["frf", "--config", smoke, "--f-min", "abc"],
            &["--f-min", "'abc'"],
        ),
        (
            &["sweep", "--config", smoke, "--points", "abc"],
            &["--points", "'abc'"],
        ),
        (
            &["sweep", "--config", smoke, "--lambda-min", "x"],
            &["--lambda-min", "'x'"],
        ),
        (
            &["compare", "--target", "x", "a", "b"],
            &["--target", "'x'"],
        ),
        (&["bench", "ga", "--rounds", "x"], &["--rounds", "'x'"]),
    ])
}

/// Bad choices, missing values and arguments, unknown flags and subcommands, conflicts and
/// repeats.
fn choices_arguments_and_flags_refused() -> usize {
    let smoke = SMOKE;
    assert_usage_cases(&[
        // Choices.
        (
            &["frf", "--config", smoke, "--format", "xml"],
            &["--format", "'xml'", "csv, json"],
        ),
        (
            &["compare", "--format", "yaml", "a", "b"],
            &["--format", "'yaml'", "table, json, md"],
        ),
        (&["completions", "nosh"], &["<SHELL>", "'nosh'", "bash"]),
        // Missing values and arguments.
        (&["simulate", "--config"], &["--config"]),
        (&["simulate", "--config="], &["--config"]),
        (&["run", "--config", smoke, "--seed"], &["--seed"]),
        (&["man", "--out"], &["--out"]),
        (
            &["simulate", "--config", smoke, "--format"],
            &["--format", "table, json"],
        ),
        (&["simulate"], &["--config <FILE>"]),
        (&["road", "generate", "--class", "C"], &["--length <M>"]),
        (&["road", "iri"], &["<FILE>"]),
        (&["frf", "--config", smoke, "--sweep", "csp=1"], &["--plot"]),
        (&["compare", "onlyone"], &["<DIR>", "only 1"]),
        // Unknown flags and subcommands (with clap's tip on the same line).
        (&["run", "--bogus"], &["'--bogus'"]),
        (&["run", "-x"], &["'-x'"]),
        (&["clean", "--bogus"], &["'--bogus'"]),
        (&["run", "--sed", "1"], &["'--sed'", "'--seed'"]),
        (&["frob"], &["'frob'", "'frf'"]),
        (&["road", "frob"], &["'frob'"]),
        (&["bench", "frob"], &["'frob'"]),
        // Conflicts and repeats.
        (
            &["run", "--config", "a.toml", "--resume", "b"],
            &["--config", "--resume"],
        ),
        (
            &["study", "--merge", "--config", smoke],
            &["--merge", "--config"],
        ),
        (
            &["run", "--config", smoke, "--config", smoke],
            &["--config", "multiple times"],
        ),
    ])
}

/// Help and the version still go to stdout with exit code 0.
#[test]
fn help_and_version_are_not_errors() {
    for args in [&["--help"][..], &["run", "--help"], &["-V"]] {
        let o = run(args);
        assert_eq!(o.status.code(), Some(0), "{args:?}: {}", stderr(&o));
        assert!(!o.stdout.is_empty() && o.stderr.is_empty(), "{args:?}");
    }
}

/// `compare --target inf`: a target that is not a number is refused by name; a negative one is
/// a real target (a maximised `[[objective]]` term makes J negative) and is taken.
#[test]
fn compare_refuses_a_target_that_is_not_finite_and_takes_a_negative_one() {
    let dir = temp_dir("msg-compare");
    let (a, b) = (dir.join("A"), dir.join("B"));
    for (d, seed) in [(&a, "1"), (&b, "7")] {
        run_ok(&[
            "study",
            "--config",
            SMOKE,
            "--runs",
            "2",
            "--seed",
            seed,
            "--out",
            d.to_str().unwrap(),
        ]);
    }
    let (a, b) = (a.to_str().unwrap(), b.to_str().unwrap());
    for t in ["inf", "NaN"] {
        assert_bad_input(&run(&["compare", "--target", t, a, b]), &["--target", t]);
    }
    assert_bad_input(&run(&["compare", "--target", "inf", a, b]), &["finite"]);
    run_ok(&["compare", "--target", "0.5", a, b]);
    // A maximised `[[objective]]` term makes J negative: a negative target is a real one.
    run_ok(&["compare", "--target", "-1", a, b]);
}

/// A worker run by hand with a `--parent-pid` that is not its parent says so in one line and
/// exits 2 (it exited 1 without a word).
#[test]
fn a_worker_with_a_wrong_parent_pid_says_so() {
    let o = worker()
        .args(["--parent-pid", "1"])
        .args(WORKER_ARGS)
        .output()
        .expect("ridega-worker runs");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "{err:?}");
    assert!(
        lines[0].starts_with("ridega-worker: error: --parent-pid 1: not this process's parent"),
        "{err}"
    );
}

/// `ridega-worker`'s own usage errors are one line naming the flag and the value too, then
/// the `--help` hint, exit 2; its `--help` is not an error.
#[test]
fn the_workers_usage_errors_are_one_line() {
    let cases: [(&[&str], &str); 4] = [
        (&["--worker"], "--worker"),
        (&["--worker", "x"], "--worker"),
        (&["--no-such-flag"], "--no-such-flag"),
        (&["--parent-pid", "-5"], "--parent-pid"),
    ];
    for (args, flag) in cases {
        let o = worker().args(args).output().expect("ridega-worker runs");
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        let lines: Vec<&str> = err.lines().collect();
        assert_eq!(lines.len(), 2, "{args:?}: {err:?}");
        assert!(lines[0].starts_with("ridega-worker: error: "), "{err}");
        assert!(lines[0].contains(flag), "{args:?}: {err}");
        assert_eq!(lines[1], "For more information, try '--help'.");
    }
    let o = worker().arg("--help").output().expect("ridega-worker runs");
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(!o.stdout.is_empty());
}

/// `ridega-worker`, as `ridega()` is run: a cleared environment, from the repository root.
fn worker() -> Command {
    hermetic(worker_exe())
}

/// A worker's arguments as a coordinator passes them (a run that does not exist).
const WORKER_ARGS: &[&str] = &[
    "--prefix",
    "x",
    "--worker",
    "0",
    "--workers",
    "1",
    "--run-id",
    "1",
    "--config",
    SMOKE,
    "--config-hash",
    "0",
];

/// Summaries print what a user writes in a config (`passive`, `hse`, `green`), not Rust's
/// names (`Passive`, `Hse`, `Green`), and count runs in English.
#[test]
fn summaries_use_the_configs_words() {
    let table = run_ok(&["simulate", "--config", SMOKE]);
    for w in ["damper passive", "exposure (hse, ", "zone green"] {
        assert!(table.contains(w), "{w:?} in {table}");
    }
    let other = run_ok(&[
        "simulate",
        "--config",
        SMOKE,
        "--set",
        "suspension.damper=skyhook",
        "--set",
        "exposure.standard=directive",
    ]);
    for w in ["damper skyhook", "exposure (directive, "] {
        assert!(other.contains(w), "{w:?} in {other}");
    }
    let dir = temp_dir("msg-words");
    let out = dir.join("r");
    let summary = run_ok(&["run", "--config", SMOKE, "--out", out.to_str().unwrap()]);
    assert!(summary.contains("damper passive"), "{summary}");
    for text in [&table, &other, &summary] {
        for debug in [
            "Passive",
            "Skyhook",
            "Hse",
            "Directive",
            "Green",
            "Yellow",
            "Red",
        ] {
            assert!(!text.contains(debug), "{debug:?} in {text}");
        }
    }
    let s = dir.join("S");
    let study = |runs: &str| {
        run_ok(&[
            "study",
            "--config",
            SMOKE,
            "--runs",
            runs,
            "--out",
            s.to_str().unwrap(),
        ])
    };
    let first = study("2");
    assert!(first.contains(": 2 runs of "), "{first}");
    assert!(first.contains("(2 runs now, "), "{first}");
    let again = study("2");
    assert!(again.contains("(0 runs now, "), "{again}");
    let s1 = dir.join("S1");
    let one = run_ok(&[
        "study",
        "--config",
        SMOKE,
        "--runs",
        "1",
        "--out",
        s1.to_str().unwrap(),
    ]);
    assert!(
        one.contains(": 1 run of ") && one.contains("(1 run now, "),
        "{one}"
    );
}

/// The manual page's NAME line describes the tool (it read "ridega: the user's command line").
#[test]
fn the_manual_page_names_what_the_tool_does() {
    let page = run_ok(&["man"]);
    let mut lines = page.lines();
    lines.find(|l| *l == ".SH NAME").expect("a NAME section");
    let name = lines.next().expect("the NAME line");
    assert!(name.starts_with("ridega \\- Design a car"), "{name}");
    assert!(
        name.contains("ride comfort") && !name.contains("user"),
        "{name}"
    );
}

/// Reads a CSV file the way a plain reader does (the `csv` crate's defaults: the first line is
/// the header, no comment lines, every record as long as the header) and checks the header.
fn read_plain(what: &str, bytes: &[u8], header: &[&str]) -> usize {
    assert_ne!(bytes.first(), Some(&b'#'), "{what}: starts with a comment");
    let mut r = csv::Reader::from_reader(bytes);
    let h = r
        .headers()
        .unwrap_or_else(|e| panic!("{what}: {e}"))
        .clone();
    assert_eq!(h.iter().collect::<Vec<_>>(), header, "{what}: header");
    r.records()
        .map(|x| {
            let rec = x.unwrap_or_else(|e| panic!("{what}: {e}"));
            assert!(rec.iter().all(|v| !v.starts_with('#')), "{what}: {rec:?}");
        })
        .count()
}

/// Every CSV the command line writes starts with its header: a plain reader (the `csv` crate's
/// defaults) takes the first line as the header, and no record is a comment. `road generate`
/// and `frf` began with a `#` line that such a reader took as the header.
#[test]
fn every_csv_starts_with_its_header() {
    let road = printed_csvs();
    let dir = temp_dir("msg-csv");
    generated_road_files(&dir, &road);
    written_csvs(&dir);
}

/// The CSVs printed on stdout (`frf`, `sweep`, `road generate`) under their headers; returns
/// the road's.
fn printed_csvs() -> String {
    let smoke = SMOKE;
    let frf = run_ok(&["frf", "--config", smoke, "--points", "20"]);
    let frf_h = FRF_COLUMNS;
    assert_eq!(read_plain("frf", frf.as_bytes(), &frf_h), 20);
    let sweep = run_ok(&["sweep", "--config", smoke, "--points", "3"]);
    let sweep_h = [
        "lambda",
        "f_hz",
        "transmissibility_time",
        "transmissibility_analytic",
        "accel_ratio",
        "peak_seat_accel",
        "rms_seat_accel",
        "wk_rms",
        "max_tyre_deflection",
        "max_suspension_travel",
    ];
    assert_eq!(read_plain("sweep", sweep.as_bytes(), &sweep_h), 3);
    let road_h = ["distance_m", "elevation_m"];
    let road = run_ok(&[
        "road", "generate", "--class", "C", "--length", "50", "--seed", "3",
    ]);
    assert_eq!(read_plain("road", road.as_bytes(), &road_h), 1001);

    road
}

/// `road generate --out` into `dir`: the same CSV as `road` and what made it in FILE.json
/// beside it; it loads as a profile road, and so does an old profile with a `#` line.
fn generated_road_files(dir: &Path, road: &str) {
    let file = |name: &str| dir.join(name);
    let read = |p: &PathBuf| std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let prof = file("road.csv");
    run_ok(&generate_args(
        "C",
        "50",
        &["--seed", "3", "--out", prof.to_str().unwrap()],
    ));
    assert_eq!(read(&prof), road.as_bytes());
    let meta: serde_json::Value =
        serde_json::from_slice(&read(&file("road.csv.json"))).expect("road.csv.json is JSON");
    assert_eq!(meta["class"], "C");
    assert_eq!(meta["seed"], 3);
    assert_eq!(meta["components"], 1000);
    // It still loads as a profile road, and so does an old profile with a `#` line.
    let old = file("old.csv");
    std::fs::write(&old, format!("# ISO 8608 class C road, seed 3\n{road}")).expect("old.csv");
    for p in [&prof, &old] {
        let cfg = file("profile.toml");
        std::fs::write(
            &cfg,
            format!(
                "[[scenario]]\nname = \"site\"\nroad = \"profile\"\nspeed_kmh = 18.0\npath = \"{}\"\nmetric = \"wk_rms\"\n[simulation]\nwindow = 1.0\n",
                p.display()
            ),
        )
        .expect("profile.toml");
        run_ok(&["simulate", "--config", cfg.to_str().unwrap()]);
        run_ok(&["road", "iri", p.to_str().unwrap()]);
    }
}

/// The CSVs of `simulate --trace`, a run, an island run and a study, written into `dir`.
fn written_csvs(dir: &Path) {
    let smoke = SMOKE;
    let file = |name: &str| dir.join(name);
    let read = |p: &PathBuf| std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    // `simulate --trace`, a run's and an island run's CSVs, a study's.
    let trace = file("trace.csv");
    run_ok(&[
        "simulate",
        "--config",
        smoke,
        "--trace",
        trace.to_str().unwrap(),
    ]);
    let trace_h = ["scenario", "t", "q", "z1", "z2", "z3", "seat_acc"];
    assert!(read_plain("trace", &read(&trace), &trace_h) > 0);
    let r = file("r");
    run_ok(&[
        "run",
        "--config",
        smoke,
        "--out",
        r.to_str().unwrap(),
        "--quiet",
    ]);
    let gens = read(&r.join("generations.csv"));
    let gens_h: Vec<String> = String::from_utf8_lossy(&gens)
        .lines()
        .next()
        .expect("a header")
        .split(',')
        .map(String::from)
        .collect();
    assert_eq!(&gens_h[..3], ["generation", "evaluations", "best"]);
    let gens_h: Vec<&str> = gens_h.iter().map(String::as_str).collect();
    assert!(read_plain("generations.csv", &gens, &gens_h) > 0);
    let isl = file("isl");
    run_ok(&[
        "run",
        "--config",
        smoke,
        "--set",
        "islands.count=2",
        "--set",
        "islands.workers=0",
        "--set",
        "islands.interval=2",
        "--set",
        "islands.migrants=1",
        "--out",
        isl.to_str().unwrap(),
        "--quiet",
    ]);
    let epochs_h = ["epoch", "island", "generation", "best", "mean", "digest"];
    assert!(read_plain("epochs.csv", &read(&isl.join("epochs.csv")), &epochs_h) > 0);
    let mig_h = ["epoch", "from", "to", "chromosome", "objective", "accepted"];
    read_plain("migrations.csv", &read(&isl.join("migrations.csv")), &mig_h);
    let s = file("S");
    run_ok(&[
        "study",
        "--config",
        smoke,
        "--runs",
        "2",
        "--out",
        s.to_str().unwrap(),
        "--quiet",
    ]);
    for name in ["summary.csv", "convergence.csv"] {
        let bytes = read(&s.join(name));
        let first = String::from_utf8_lossy(&bytes)
            .lines()
            .next()
            .unwrap_or("")
            .to_string();
        let h: Vec<&str> = first.split(',').collect();
        assert!(
            h.len() >= 3 && h.iter().all(|f| !f.is_empty()),
            "{name}: {first}"
        );
        assert!(read_plain(name, &bytes, &h) >= 2, "{name}");
    }
}

/// The cores this test may use, as the binaries count them.
fn max_threads() -> usize {
    4 * std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// `RAYON_NUM_THREADS=100000` started threads without end and `SLURM_CPUS_PER_TASK=100000`
/// gave each study run 50000: a count above 4 x the cores (or not a number) is refused at start
/// by name, by `ridega` and `ridega-worker`, with nothing written; so is `study --jobs`.
#[test]
fn thread_counts_from_the_environment_are_bounded() {
    let over = (max_threads() + 1).to_string();
    let dir = temp_dir("msg-threads");
    let s = dir.join("S");
    let study = [
        "study",
        "--config",
        SMOKE,
        "--runs",
        "2",
        "--out",
        s.to_str().unwrap(),
    ];
    for v in ["100000", over.as_str(), "abc", "-4", "1e3"] {
        for (var, args) in [
            ("RAYON_NUM_THREADS", &["simulate", "--config", SMOKE][..]),
            ("RAYON_NUM_THREADS", &study),
            ("SLURM_CPUS_PER_TASK", &study),
        ] {
            let o = ridega().env(var, v).args(args).output().expect("runs");
            assert_bad_input(&o, &[&format!("{var}={v}")]);
        }
        assert!(!s.exists(), "a refused study writes nothing");
        let o = worker()
            .env("RAYON_NUM_THREADS", v)
            .args(WORKER_ARGS)
            .output()
            .expect("ridega-worker runs");
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert_eq!(err.lines().count(), 1, "{err:?}");
        assert!(err.contains(&format!("RAYON_NUM_THREADS={v}")), "{err}");
    }
    let mut jobs = study.to_vec();
    jobs.extend(["--jobs", over.as_str()]);
    assert_bad_input(&run(&jobs), &[&format!("--jobs {over}"), "at most"]);
    assert!(!s.exists(), "a refused study writes nothing");
    // The bound itself is accepted, and the run keeps to it while it runs.
    let max = max_threads().to_string();
    let r = dir.join("r");
    let mut c = ridega();
    c.env("RAYON_NUM_THREADS", &max)
        .args(["run", "--config", PAPER, "--set", "ga.population=60"])
        .args([
            "--set",
            "ga.max_generations=150",
            "--set",
            "ga.window=0",
            "--quiet",
        ])
        .arg("--out")
        .arg(&r);
    let mut child = Proc::spawn(c);
    let status = format!("/proc/{}/status", child.pid());
    let mut most = 0;
    let mut samples = 0;
    while !child.exited() {
        if let Some(n) = threads_of(&status) {
            most = most.max(n);
            samples += 1;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let o = child.output("the run on RAYON_NUM_THREADS threads");
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(samples > 0, "the run was never seen running");
    assert!(
        most <= max_threads() + 4,
        "{most} threads with RAYON_NUM_THREADS={max}"
    );
    assert!(r.join("result.json").is_file());
}

/// The `Threads:` line of a /proc status file.
fn threads_of(status: &str) -> Option<usize> {
    let text = std::fs::read_to_string(status).ok()?;
    let line = text.lines().find(|l| l.starts_with("Threads:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}
