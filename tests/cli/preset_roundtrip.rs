//! A config under `ga.preset` whose keys are set back to their defaults (`ga.algorithm = "ga"`,
//! `ga.polish = "none"`) means the same when a run folder's `config.toml` is read again: each
//! run of a study (which reads the study's `config.toml`) and a run repeated from its folder's
//! `config.toml` are the bytes of `ridega run` with the same settings and seed, the GA's.

use crate::harness::{read, ridega, stderr, temp_dir, PAPER};
use std::path::Path;

/// The preset with the GA and no polish, at a small budget (tournament selection: Deb's rules
/// need it with the GA).
const SETS: [&str; 5] = [
    "ga.preset=\"reliable\"",
    "ga.algorithm=\"ga\"",
    "ga.selection=\"tournament\"",
    "ga.polish=\"none\"",
    "ga.max_evaluations=300",
];

/// `ridega run --config CONFIG --out OUT` with [`SETS`] and `extra`, which must succeed.
fn run(config: &Path, out: &Path, extra: &[&str]) {
    let mut c = ridega();
    c.args(["run", "--quiet", "--config"])
        .arg(config)
        .arg("--out")
        .arg(out);
    for s in SETS.iter().chain(extra) {
        c.args(["--set", s]);
    }
    let o = c.output().expect("ridega runs");
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn each_study_run_is_the_run_of_its_settings_under_a_preset() {
    let d = temp_dir("preset-roundtrip");
    let study = d.join("study");
    let mut c = ridega();
    c.args([
        "study", "--config", PAPER, "--quiet", "--runs", "2", "--seed", "5",
    ])
    .arg("--out")
    .arg(&study);
    for s in SETS {
        c.args(["--set", s]);
    }
    let o = c.output().expect("ridega runs");
    assert!(o.status.success(), "{}", stderr(&o));
    let written = read(&study.join("config.toml"));
    assert!(
        !written.contains("preset") && written.contains("stagnation = 100"),
        "the preset is written expanded:\n{written}"
    );
    for (k, seed) in [(1, 5), (2, 6)] {
        let alone = d.join(format!("run-{seed}"));
        run(Path::new(PAPER), &alone, &[&format!("seed={seed}")]);
        let run_dir = study.join(format!("runs/{k}"));
        for f in ["result.json", "generations.csv", "config.toml"] {
            assert_eq!(read(&run_dir.join(f)), read(&alone.join(f)), "run {k}: {f}");
        }
        let result: serde_json::Value =
            serde_json::from_str(&read(&alone.join("result.json"))).expect("json");
        assert_eq!(result["stop_reason"], "evaluation-budget", "run {k}");
        // The GA of population 20 (CMA-ES's stops and its polish would end elsewhere).
        let generations = result["generations"].as_u64().expect("generations");
        let evaluations = result["evaluations"].as_u64().expect("evaluations");
        assert!(
            (300..320).contains(&evaluations) && generations >= 15,
            "run {k}: {generations} generations, {evaluations} evaluations"
        );
        // Repeated from the folder's config.toml (as --resume and the workers read it): the same.
        let again = d.join(format!("again-{seed}"));
        let mut c = ridega();
        c.args(["run", "--quiet", "--config"])
            .arg(run_dir.join("config.toml"))
            .arg("--out")
            .arg(&again);
        let o = c.output().expect("ridega runs");
        assert!(o.status.success(), "{}", stderr(&o));
        assert_eq!(
            read(&again.join("result.json")),
            read(&alone.join("result.json")),
            "run {k} from its config.toml"
        );
    }
}
