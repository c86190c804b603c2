//! The algorithms' own stops (`ga.tol_x`: CMA-ES's step size, DE's spread) and the stagnation
//! stop (`ga.stagnation`), end to end: the reliable preset stops by its step size long before
//! its 1000 generations with the same best design as running them all, on both bundled
//! configs; the reason is printed and in result.json; DE stops by its spread or by stagnation;
//! a run stopped and resumed ends with the same bytes; an island run stops when every island
//! has converged, the same bytes in-process and on workers; bad values are bad input.

use crate::harness::{
    assert_bad_input, island_cmd, island_files, read_json, ridega, stderr, stdout, temp_dir,
    with_faults, PAPER, ROUGH_ROAD,
};
use std::path::Path;
use std::process::{Command, Output};

/// The preset, as `--set` arguments, and more.
const RELIABLE: &str = "ga.preset=\"reliable\"";

/// `ridega run --config CONFIG --out OUT --set RELIABLE --set S...`.
fn cmd(out: &Path, config: &str, sets: &[&str]) -> Command {
    let mut c = ridega();
    c.args(["run", "--config", config, "--force", "--out"])
        .arg(out)
        .args(["--set", RELIABLE]);
    for s in sets {
        c.args(["--set", s]);
    }
    c
}

/// [`cmd`] that must succeed; returns its stdout and result.json.
fn run(out: &Path, config: &str, sets: &[&str]) -> (String, serde_json::Value) {
    let o = cmd(out, config, sets).output().expect("ridega runs");
    assert!(o.status.success(), "{config} {sets:?}: {}", stderr(&o));
    (stdout(&o), read_json(&out.join("result.json")))
}

fn number(r: &serde_json::Value, pointer: &str) -> f64 {
    r.pointer(pointer)
        .and_then(serde_json::Value::as_f64)
        .unwrap_or_else(|| panic!("{pointer} in {r}"))
}

/// Both bundled configs: the preset stops by its step size within 100 generations (it ran all
/// 1000 before), with the same evaluations and the same best design as the preset with both
/// stops off, and far fewer cache hits.
#[test]
fn the_reliable_preset_stops_by_its_step_size_at_the_same_best() {
    let d = temp_dir("stops-preset");
    for config in [PAPER, ROUGH_ROAD] {
        let tag = config.replace('/', "_");
        let (text, early) = run(&d.join(format!("{tag}-early")), config, &[]);
        let off = ["ga.tol_x=0", "ga.stagnation=0"];
        let (_, full) = run(&d.join(format!("{tag}-full")), config, &off);
        assert_eq!(early["stop_reason"], "step-size", "{config}");
        assert_eq!(full["stop_reason"], "max-generations", "{config}");
        let generations = number(&early, "/generations");
        assert!(generations < 100.0, "{config}: {generations} generations");
        assert_eq!(number(&full, "/generations"), 1000.0, "{config}");
        assert!(
            text.contains(&format!(
                "stopped: step-size after {generations} generations"
            )),
            "{text}"
        );
        for key in ["/best/objective/value", "/search_best/objective/value"] {
            assert_eq!(number(&early, key), number(&full, key), "{config} {key}");
        }
        assert_eq!(early["best"]["design"], full["best"]["design"], "{config}");
        assert_eq!(early["evaluations"], full["evaluations"], "{config}");
        let hits = (number(&early, "/cache_hits"), number(&full, "/cache_hits"));
        assert!(hits.0 * 50.0 < hits.1, "{config}: cache hits {hits:?}");
        let cfg = std::fs::read_to_string(d.join(format!("{tag}-early/config.toml"))).expect("cfg");
        assert!(
            cfg.contains("tol_x = 1.0") && cfg.contains("stagnation = 100"),
            "{cfg}"
        );
    }
}

/// DE under the preset: by its spread on the paper's corner optimum, by stagnation on the
/// rough road (its members stay spread along the active travel constraint), both at the optimum.
#[test]
fn de_stops_by_its_spread_or_by_stagnation() {
    let d = temp_dir("stops-de");
    let de = [
        "ga.algorithm=\"de\"",
        "ga.de_variant=\"current-to-best-1-bin\"",
        "ga.population=40",
    ];
    for (config, reason, optimum) in [
        (PAPER, "spread", 0.003471909307780915),
        (ROUGH_ROAD, "stagnation", 19.245719394525192),
    ] {
        let (_, r) = run(&d.join(config.replace('/', "_")), config, &de);
        assert_eq!(r["stop_reason"], reason, "{config}");
        assert!(number(&r, "/generations") < 300.0, "{config}");
        let best = number(&r, "/best/objective/value");
        assert!(best <= optimum * (1.0 + 1e-9), "{config}: {best}");
    }
    // With stagnation alone (no tol_x), the paper's DE run stops by stagnation instead.
    let only = [&de[..], &["ga.tol_x=0", "ga.stagnation=20"]].concat();
    let (_, r) = run(&d.join("stagnation"), PAPER, &only);
    assert_eq!(r["stop_reason"], "stagnation");
}

/// The files of a run folder a resumed run must reproduce.
fn files(dir: &Path) -> Vec<Vec<u8>> {
    ["config.toml", "generations.csv", "result.json"]
        .iter()
        .map(|f| std::fs::read(dir.join(f)).unwrap_or_else(|e| panic!("{f}: {e}")))
        .collect()
}

fn resume(dir: &Path, fault: Option<&str>) -> Output {
    let mut c = ridega();
    c.args(["run", "--quiet", "--resume"]).arg(dir);
    if let Some(f) = fault {
        c.env("RIDEGA_FAULT_SIGNAL_AT_STEP", f);
    }
    with_faults(&c).output().expect("resume runs")
}

/// A preset run stopped in the search (before its step size stops it) and again in the
/// polish, then resumed, ends with the bytes of a run never stopped; so does one whose stops
/// were turned off, whose config.toml keeps them off.
#[test]
fn a_preset_run_resumed_is_byte_identical() {
    let d = temp_dir("stops-resume");
    for (tag, sets) in [
        ("on", vec![]),
        ("off", vec!["ga.tol_x=0", "ga.stagnation=0"]),
    ] {
        let reference = d.join(format!("{tag}-ref"));
        run(&reference, ROUGH_ROAD, &sets);
        let dir = d.join(tag);
        let mut c = cmd(&dir, ROUGH_ROAD, &sets);
        c.arg("--quiet")
            .env("RIDEGA_FAULT_SIGNAL_AT_STEP", "30:INT");
        let o = with_faults(&c).output().expect("runs");
        assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
        // The second stop is in the polish: after 78 search steps (generation 77) with the stops
        // on, after 1001 with them off.
        let second = if tag == "on" { "50:TERM" } else { "973:TERM" };
        let o = resume(&dir, Some(second));
        assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
        let o = resume(&dir, None);
        assert!(o.status.success(), "{}", stderr(&o));
        assert_eq!(
            files(&dir),
            files(&reference),
            "{tag}: the resumed run differs"
        );
    }
    let cfg = std::fs::read_to_string(d.join("off/config.toml")).expect("config.toml");
    assert!(
        cfg.contains("tol_x = 0.0") && cfg.contains("stagnation = 0"),
        "{cfg}"
    );
}

/// Two CMA-ES islands under the preset stop by their step size at an epoch boundary, long
/// before the cap, with the same bytes in-process and on two worker processes.
#[test]
fn an_island_run_stops_when_every_island_has_converged() {
    let d = temp_dir("stops-islands");
    let mut outs = Vec::new();
    for workers in [0, 2] {
        let out = d.join(format!("w{workers}"));
        let mut c = island_cmd(&out, &["--set", RELIABLE]);
        c.args(["--set", "islands.count=2", "--set", "islands.interval=10"])
            .arg("--set")
            .arg(format!("islands.workers={workers}"));
        let o = c.output().expect("runs");
        assert!(o.status.success(), "{}", stderr(&o));
        let r = read_json(&out.join("result.json"));
        assert_eq!(r["stop_reason"], "step-size");
        let generations = number(&r, "/generations");
        assert!(
            generations < 200.0 && generations % 10.0 == 0.0,
            "{generations}"
        );
        outs.push(island_files(&out));
    }
    assert_eq!(outs[0], outs[1], "in-process and on workers");
}

/// A `ga.tol_x` that is negative, not a number or infinite, and a negative or fractional
/// `ga.stagnation`, are bad input naming the key and the value; nothing is written.
#[test]
fn bad_stop_values_are_bad_input() {
    let d = temp_dir("stops-bad");
    for (set, needles) in [
        ("ga.tol_x=-1", vec!["ga.tol_x", "-1"]),
        ("ga.tol_x=nan", vec!["ga.tol_x", "NaN"]),
        ("ga.tol_x=inf", vec!["ga.tol_x", "inf"]),
        ("ga.tol_x=\"one\"", vec!["ga.tol_x", "one"]),
        ("ga.stagnation=-5", vec!["ga.stagnation", "-5"]),
        ("ga.stagnation=2.5", vec!["ga.stagnation", "2.5"]),
    ] {
        let out = d.join("never");
        let o = cmd(&out, ROUGH_ROAD, &[set]).output().expect("runs");
        assert_bad_input(&o, &needles);
        assert!(!out.exists(), "{set}: {} was written", out.display());
    }
}
