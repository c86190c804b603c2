//! The optimisers beyond the seed's GA: `ga.constraints`, `ga.polish`, `ga.algorithm` and
//! `ga.preset`, end to end: the reference optima of the bundled configs are reached, a run is
//! the same bits on any thread count, explicit keys beat the preset, bad settings are bad input.

use crate::harness::{assert_bad_input, read_json, ridega, stderr, temp_dir, PAPER, ROUGH_ROAD};
use std::path::Path;

/// The optima of the bundled configs on the chromosome's grid, from the dense search
/// (`cargo run --release -p ridega-coordinator --example optimum -- <config>`, README "Which
/// optimiser"): paper.toml at the corner (10000, 1800, 3000, 1000); rough-road.toml at
/// (10000, 1854.7796, 3000, 1000) with the suspension travel on its limit.
const PAPER_OPTIMUM: f64 = 0.003471909307780915;
const ROUGH_OPTIMUM: f64 = 19.245719394525192;

fn run(out: &Path, config: &str, sets: &[&str], threads: usize) -> std::process::Output {
    let mut c = ridega();
    c.args(["run", "--config", config, "--quiet", "--force", "--out"])
        .arg(out)
        .env("RAYON_NUM_THREADS", threads.to_string());
    for s in sets {
        c.args(["--set", s]);
    }
    c.output().expect("ridega runs")
}

/// [`run`] that must succeed; returns its `result.json`.
fn result_of(out: &Path, config: &str, sets: &[&str], threads: usize) -> serde_json::Value {
    let o = run(out, config, sets, threads);
    assert!(o.status.success(), "{}", stderr(&o));
    read_json(&out.join("result.json"))
}

fn files(d: &Path) -> Vec<Vec<u8>> {
    ["result.json", "generations.csv", "config.toml"]
        .iter()
        .map(|f| std::fs::read(d.join(f)).unwrap_or_else(|e| panic!("{f}: {e}")))
        .collect()
}

#[test]
fn the_reliable_preset_reaches_both_optima_within_its_budget() {
    let d = temp_dir("alg-reliable");
    for (config, optimum) in [(PAPER, PAPER_OPTIMUM), (ROUGH_ROAD, ROUGH_OPTIMUM)] {
        for seed in ["1", "2"] {
            let out = d.join(format!("{}-{seed}", config.replace('/', "_")));
            let o = run(
                &out,
                config,
                &["ga.preset=\"reliable\"", &format!("seed={seed}")],
                2,
            );
            assert!(o.status.success(), "{config}: {}", stderr(&o));
            let r = read_json(&out.join("result.json"));
            let best = r["best"]["objective"]["value"].as_f64().expect("best");
            let searched = r["search_best"]["objective"]["value"]
                .as_f64()
                .expect("search_best is kept beside best");
            assert!(
                r["best"]["feasible"].as_bool().expect("feasible"),
                "{config}"
            );
            assert!(
                best <= optimum * 1.001,
                "{config} seed {seed}: {best} vs {optimum}"
            );
            assert!(best <= searched, "the polish never makes the design worse");
            let evals = r["evaluations"].as_u64().expect("evaluations");
            let polish = r["polish"]["evaluations"].as_u64().expect("polish");
            assert!(evals <= 5000, "{config}: {evals} evaluations");
            assert!(polish <= evals);
            let cfg = std::fs::read_to_string(out.join("config.toml")).expect("config.toml");
            // The preset is expanded when the config is read: config.toml holds its keys, not
            // its name, so reading the folder back cannot apply it a second time.
            assert!(!cfg.contains("preset"), "{cfg}");
            assert!(cfg.contains("algorithm = \"cmaes\""), "{cfg}");
            assert!(cfg.contains("polish = \"pattern\""), "{cfg}");
        }
    }
}

#[test]
fn explicit_keys_override_the_preset() {
    let d = temp_dir("alg-override");
    let out = d.join("r");
    let r = result_of(
        &out,
        ROUGH_ROAD,
        &[
            "ga.preset=\"reliable\"",
            "ga.max_evaluations=1500",
            "ga.polish_evaluations=300",
            "ga.algorithm=\"de\"",
        ],
        2,
    );
    assert!(r["evaluations"].as_u64().expect("evaluations") <= 1500);
    let cfg = std::fs::read_to_string(out.join("config.toml")).expect("config.toml");
    assert!(cfg.contains("algorithm = \"de\""), "{cfg}");
    assert!(cfg.contains("max_evaluations = 1500"), "{cfg}");
    // The seed's preset is the defaults: the same bytes as no preset at all.
    let (a, b) = (d.join("a"), d.join("b"));
    let quick = ["ga.max_generations=5", "ga.population=20"];
    assert!(run(&a, ROUGH_ROAD, &quick, 2).status.success());
    let mut seed = quick.to_vec();
    seed.push("ga.preset=\"seed\"");
    assert!(run(&b, ROUGH_ROAD, &seed, 2).status.success());
    assert_eq!(
        std::fs::read(a.join("result.json")).expect("a"),
        std::fs::read(b.join("result.json")).expect("b")
    );
}

#[test]
fn every_algorithm_and_rule_is_the_same_bits_on_one_and_two_threads() {
    let d = temp_dir("alg-threads");
    let coarse = ["simulation.dt=5e-4", "simulation.window=0.5"];
    for (name, sets) in [
        (
            "ga-feasibility-polish",
            vec![
                "ga.constraints=\"feasibility\"",
                "ga.selection=\"tournament\"",
                "ga.elitism=2",
                "ga.polish=\"pattern\"",
                "ga.max_generations=15",
                "ga.population=30",
            ],
        ),
        (
            "de",
            vec![
                "ga.algorithm=\"de\"",
                "ga.de_variant=\"rand-1-bin\"",
                "ga.max_generations=15",
                "ga.population=30",
            ],
        ),
        (
            "cmaes",
            vec![
                "ga.algorithm=\"cmaes\"",
                "ga.constraints=\"feasibility\"",
                "ga.max_generations=15",
                "ga.population=12",
            ],
        ),
    ] {
        let mut all = coarse.to_vec();
        all.extend(sets);
        let runs: Vec<Vec<Vec<u8>>> = [1, 2, 2]
            .iter()
            .enumerate()
            .map(|(k, &t)| {
                let out = d.join(format!("{name}-{k}"));
                let o = run(&out, PAPER, &all, t);
                assert!(o.status.success(), "{name}: {}", stderr(&o));
                files(&out)
            })
            .collect();
        assert_eq!(runs[0], runs[1], "{name}: 1 vs 2 threads");
        assert_eq!(runs[1], runs[2], "{name}: repeat");
    }
}

#[test]
fn polish_spends_at_most_the_rest_of_the_budget_and_reports_it() {
    let d = temp_dir("alg-polish");
    let out = d.join("r");
    let r = result_of(
        &out,
        ROUGH_ROAD,
        &[
            "ga.polish=\"pattern\"",
            "ga.max_evaluations=1200",
            "ga.polish_evaluations=200",
            "ga.window=0",
        ],
        2,
    );
    let evals = r["evaluations"].as_u64().expect("evaluations");
    assert!(evals <= 1200, "{evals}");
    let p = r["polish"]["evaluations"].as_u64().expect("polish");
    assert!(p >= 1, "the polish ran");
    // The search stopped at the first generation at or past 1000; the polish had the rest.
    let g = std::fs::read_to_string(out.join("generations.csv")).expect("generations");
    let last: u64 = g
        .lines()
        .last()
        .and_then(|l| l.split(',').nth(1))
        .and_then(|v| v.parse().ok())
        .expect("evaluations column");
    assert!(last >= 1000, "{last}");
    assert_eq!(last + p, evals);
    let best = r["best"]["objective"]["value"].as_f64().expect("best");
    let searched = r["search_best"]["objective"]["value"]
        .as_f64()
        .expect("search");
    assert!(best <= searched);
}

#[test]
fn bad_optimiser_settings_are_bad_input() {
    let d = temp_dir("alg-bad");
    let out = d.join("r");
    for (sets, needles) in [
        (vec!["ga.algorithm=\"pso\""], vec!["pso", "ga"]),
        (vec!["ga.constraints=\"death\""], vec!["death"]),
        (vec!["ga.polish=\"newton\""], vec!["newton"]),
        (vec!["ga.preset=\"fast\""], vec!["ga.preset", "fast"]),
        (vec!["ga.de_variant=\"best-2-exp\""], vec!["best-2-exp"]),
        (
            vec!["ga.algorithm=\"cmaes\"", "ga.population=5"],
            vec!["ga.population", "5", "CMA-ES"],
        ),
        (
            vec!["ga.algorithm=\"de\"", "ga.population=3"],
            vec!["ga.population", "3", "at least 4"],
        ),
        (vec!["ga.algorithm=\"de\"", "ga.de_f=0"], vec!["ga.de_f"]),
        (
            vec!["ga.algorithm=\"cmaes\"", "ga.cmaes_sigma=2.5"],
            vec!["ga.cmaes_sigma", "2.5"],
        ),
        (
            vec!["ga.constraints=\"feasibility\""],
            vec!["ga.constraints", "tournament"],
        ),
        (
            vec!["ga.polish=\"pattern\"", "ga.max_evaluations=800"],
            vec!["ga.max_evaluations", "800", "ga.polish_evaluations"],
        ),
        (
            vec!["ga.polish=\"pattern\"", "ga.polish_evaluations=0"],
            vec!["ga.polish_evaluations"],
        ),
        // Polish steps on every variable's grid; a variable always has one (precision defaults
        // to 1), and a precision that makes no grid is refused.
        (
            vec![
                "ga.polish=\"pattern\"",
                "bounds.ksp={lo=10000.0,hi=40000.0,precision=0.0}",
            ],
            vec!["bounds.ksp.precision"],
        ),
        (
            vec![
                "islands.count=2",
                "islands.island=[{index=1,algorithm=\"bfgs\"}]",
            ],
            vec!["bfgs"],
        ),
        (
            vec![
                "islands.count=2",
                "ga.population=6",
                "islands.migrants=1",
                "islands.island=[{index=1,algorithm=\"cmaes\"}]",
            ],
            vec!["ga.population (island 1)", "CMA-ES"],
        ),
    ] {
        let o = run(&out, PAPER, &sets, 1);
        assert_bad_input(&o, &needles);
        assert!(!out.exists(), "{sets:?}: nothing written");
    }
}
