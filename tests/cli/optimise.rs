//! `ridega run`: the seed's GA end to end: outputs, determinism, and the paper case's quality.

use crate::harness::{
    assert_bad_input, dir_entries, read, read_json, ridega, root, run, stderr, stdout, temp_dir,
    PAPER, SMOKE,
};
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use std::path::Path;

fn run_in(
    out: &Path,
    config: &str,
    extra: &[&str],
    threads: Option<usize>,
) -> std::process::Output {
    let mut c = ridega();
    c.args(["run", "--config", config, "--out"])
        .arg(out)
        .arg("--quiet")
        .args(extra);
    if let Some(t) = threads {
        c.env("RAYON_NUM_THREADS", t.to_string());
    }
    c.output().expect("ridega runs")
}

/// [`run_in`] that must succeed; returns its `result.json`.
fn result_of(
    out: &Path,
    config: &str,
    extra: &[&str],
    threads: Option<usize>,
) -> serde_json::Value {
    let o = run_in(out, config, extra, threads);
    assert!(o.status.success(), "{}", stderr(&o));
    read_json(&out.join("result.json"))
}

/// Small but real: the smoke config's bump with the seed's operators.
const SMALL: &[&str] = &[
    "--set",
    "ga.population=30",
    "--set",
    "ga.max_generations=12",
];

#[test]
fn determinism_result_json_identical_for_rayon_1_and_2_threads_and_repeats() {
    let d = temp_dir("det");
    for seed in ["3", "17"] {
        let mut files = Vec::new();
        for (i, threads) in [Some(1), Some(2), Some(2)].into_iter().enumerate() {
            let out = d.join(format!("s{seed}-{i}"));
            let mut args = SMALL.to_vec();
            args.extend(["--seed", seed]);
            let o = run_in(&out, SMOKE, &args, threads);
            assert!(o.status.success(), "{}", stderr(&o));
            files.push((
                read(&out.join("result.json")),
                read(&out.join("generations.csv")),
            ));
        }
        assert_eq!(files[0], files[1], "seed {seed}: 1 vs 2 threads");
        assert_eq!(files[1], files[2], "seed {seed}: repeat");
    }
    let a = read(&d.join("s3-0/result.json"));
    let b = read(&d.join("s17-0/result.json"));
    assert_ne!(a, b, "different seeds must differ");
}

#[test]
fn run_writes_its_files_with_their_contract() {
    let d = temp_dir("files");
    let out = d.join("r");
    let o = run_in(&out, SMOKE, SMALL, None);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).is_empty(), "--quiet prints nothing");
    assert_eq!(
        dir_entries(&out),
        [
            "best.toml",
            "config.toml",
            "fig6-seat-acceleration.svg",
            "fig8-transmissibility.svg",
            "generations.csv",
            "result.json",
            "timing.json"
        ]
    );
    let r = assert_result_contract(&out);
    assert_timing_contract(&out, &r);
    assert_generations_contract(&out, &r);
}

/// `result.json` of the [`SMALL`] run in `out`: its keys, its best design, nothing
/// time-dependent, and a `config.toml` that hashes to its `config_hash`; returns it.
fn assert_result_contract(out: &Path) -> serde_json::Value {
    let r = read_json(&out.join("result.json"));
    for k in [
        "version",
        "seed",
        "config_hash",
        "variables",
        "bits",
        "best",
        "generations",
        "evaluations",
        "cache_hits",
        "stop_reason",
    ] {
        assert!(r.get(k).is_some(), "result.json lacks {k}");
    }
    assert_eq!(r["bits"], 51);
    assert_eq!(r["seed"], 1);
    assert_eq!(r["stop_reason"], "max-generations");
    assert_eq!(r["generations"], 12);
    let best = &r["best"];
    let chrom = best["chromosome"].as_str().expect("bits string");
    assert_eq!(chrom.len(), 51);
    assert!(chrom.chars().all(|c| c == '0' || c == '1'));
    for k in [
        "design",
        "params",
        "objective",
        "scenarios",
        "exposure",
        "feasible",
    ] {
        assert!(best.get(k).is_some(), "best lacks {k}");
    }
    for k in [
        "accel_ratio",
        "peak_seat_accel",
        "wk_rms",
        "max_tyre_deflection",
        "max_suspension_travel",
    ] {
        assert!(best["scenarios"][0]["metrics"][k].as_f64().is_some(), "{k}");
    }
    // Nothing time-dependent in result.json.
    let text = read(&out.join("result.json"));
    assert!(!text.contains("seconds") && !text.contains("wall"));

    // The resolved config reads back and hashes to the same value.
    let cfg = ridega::config::ValidConfig::load(&out.join("config.toml"), &[])
        .expect("config.toml loads");
    assert_eq!(cfg.hash(), r["config_hash"].as_str().expect("hash"));
    assert_eq!(cfg.ga().population, 30);

    r
}

/// `timing.json` of the run in `out`, whose result is `r`.
fn assert_timing_contract(out: &Path, r: &serde_json::Value) {
    let t = read_json(&out.join("timing.json"));
    assert!(t["wall_seconds"].as_f64().expect("wall") > 0.0);
    assert_eq!(t["evaluations"], r["evaluations"]);
    assert!(t["batch_lanes"].as_u64().is_some_and(|l| l >= 1));
    assert!(["baseline", "avx2", "avx512"].contains(&t["isa"].as_str().expect("isa")));
    // The kernel's share of the search threads' time: thread seconds inside the objective over
    // wall x threads, so between 0 and 1 (and most of the run on this tiny config too).
    let kernel = t["kernel_seconds"].as_f64().expect("kernel_seconds");
    let share = t["kernel_share"].as_f64().expect("kernel_share");
    assert!(kernel > 0.0, "{t}");
    assert!(share > 0.0 && share <= 1.0 + 1e-9, "{t}");
}

/// `generations.csv` of the run in `out`, whose result is `r`: one row a generation, the
/// evaluations and the best so far monotone, the last row the result's.
fn assert_generations_contract(out: &Path, r: &serde_json::Value) {
    let best = &r["best"];
    let csv = read(&out.join("generations.csv"));
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("generation,evaluations,best,mean,worst,std,mean_hamming_to_best,best_so_far,best_so_far_ksp,best_so_far_csp,best_so_far_kse,best_so_far_cse")
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
        .collect();
    assert_eq!(rows.len(), 13, "generations 0..=12");
    let mut prev_evals = 0.0;
    let mut prev_best = f64::INFINITY;
    for (g, row) in rows.iter().enumerate() {
        assert_eq!(row.len(), 12);
        assert_eq!(row[0], g as f64);
        assert!(row[1] >= prev_evals, "evaluations never decrease");
        assert!(
            row[2] <= row[3] && row[3] <= row[4],
            "best <= mean <= worst"
        );
        assert!(row[7] <= prev_best, "best so far never worsens");
        prev_evals = row[1];
        prev_best = row[7];
    }
    assert_eq!(rows[12][1], r["evaluations"].as_f64().expect("evals"));
    assert_eq!(
        rows[12][7],
        best["objective"]["value"].as_f64().expect("value")
    );
    // The population starts at 30 distinct-or-not chromosomes: at most 30 evaluations.
    assert!(rows[0][1] <= 30.0 && rows[0][1] >= 1.0);
}

#[test]
fn evaluations_count_only_model_runs_and_the_budget_stops_the_run() {
    let d = temp_dir("budget");
    let out = d.join("r");
    let r = result_of(
        &out,
        SMOKE,
        &[
            "--set",
            "ga.population=20",
            "--set",
            "ga.max_evaluations=70",
            "--set",
            "ga.window=0",
        ],
        None,
    );
    assert_eq!(r["stop_reason"], "evaluation-budget");
    let evals = r["evaluations"].as_u64().expect("evals");
    let hits = r["cache_hits"].as_u64().expect("hits");
    let gens = r["generations"].as_u64().expect("gens");
    assert!((70..90).contains(&evals), "{evals}");
    // Every member of every generation was either evaluated or answered by the cache.
    assert_eq!(evals + hits, 20 * (gens + 1));
}

#[test]
fn existing_non_empty_out_is_refused_unless_forced() {
    let d = temp_dir("force");
    let out = d.join("r");
    std::fs::create_dir_all(&out).expect("mkdir");
    std::fs::write(out.join("keep.txt"), "x").expect("write");
    let o = run_in(&out, SMOKE, SMALL, None);
    assert_bad_input(&o, &["--out", "not empty", "--force"]);
    assert!(!out.join("result.json").exists());
    let o = run_in(&out, SMOKE, &[SMALL, &["--force"]].concat(), None);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("result.json").exists() && out.join("keep.txt").exists());
}

#[test]
fn default_out_is_a_new_folder_under_results() {
    let d = temp_dir("default-out");
    let config = root().join(SMOKE);
    let mut c = ridega();
    c.current_dir(&d)
        .arg("run")
        .arg("--config")
        .arg(&config)
        .args(SMALL);
    let o = c.output().expect("runs");
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("results/smoke-seed1-1"),
        "{}",
        stdout(&o)
    );
    assert!(d.join("results/smoke-seed1-1/result.json").exists());
    let o = c.output().expect("runs again");
    assert!(o.status.success());
    assert!(
        d.join("results/smoke-seed1-2/result.json").exists(),
        "a second run gets a new folder"
    );
    assert_eq!(
        read(&d.join("results/smoke-seed1-1/result.json")),
        read(&d.join("results/smoke-seed1-2/result.json"))
    );
}

#[test]
fn bad_ga_settings_are_bad_input() {
    let d = temp_dir("bad-ga");
    let out = d.join("r");
    for (set, needle) in [
        ("ga.population=1", "ga.population"),
        ("ga.crossover_rate=1.5", "ga.crossover_rate"),
        ("ga.mutation_rate=-0.1", "ga.mutation_rate"),
        ("ga.crossover_bits=60", "ga.crossover_bits"),
        ("ga.elitism=500", "ga.elitism"),
        ("ga.selection=\"lottery\"", "lottery"),
        ("ga.variables=[\"ksp\",\"zz\"]", "ga.variables[1]"),
        ("ga.variables=[\"ksp\",\"c_sky\"]", "bounds.c_sky"),
        ("ga.max_generations=0", "ga.max_generations"),
    ] {
        let o = run_in(&out, SMOKE, &["--set", set], None);
        assert_bad_input(&o, &[needle]);
        assert!(!out.exists(), "{set}: nothing written");
    }
}

#[test]
fn any_listed_design_variables_are_optimised() {
    let d = temp_dir("vars");
    let out = d.join("r");
    let r = result_of(
        &out,
        SMOKE,
        &[
            "--set",
            "suspension.damper=hybrid",
            "--set",
            "ga.variables=[\"ksp\",\"csp\",\"c_sky\",\"msp\"]",
            "--set",
            "bounds.c_sky={lo=0.0,hi=1500.0,precision=1.0}",
            "--set",
            "bounds.msp={lo=230.0,hi=300.0,precision=0.1}",
            "--set",
            "ga.population=20",
            "--set",
            "ga.max_generations=5",
        ],
        None,
    );
    // 15 + 13 + 11 + 10 bits.
    assert_eq!(r["bits"], 49);
    let design = &r["best"]["design"];
    let c_sky = design["c_sky"].as_f64().expect("c_sky");
    let ms = design["ms"].as_f64().expect("ms");
    assert!((0.0..=1500.0).contains(&c_sky) && (230.0..=300.0).contains(&ms));
    assert_eq!(r["best"]["params"]["c_sky"].as_f64(), Some(c_sky));
    assert_eq!(r["best"]["params"]["ms"].as_f64(), Some(ms));
}

/// The acceptance test of the seed's procedure: on configs/paper.toml the GA stays within the
/// bounds, obeys the constraints, and finds a design no worse than the best of 1,000 uniformly
/// random designs.
#[test]
fn slow_paper_run_is_feasible_in_bounds_and_beats_1000_random_designs() {
    let d = temp_dir("paper");
    let out = d.join("r");
    let r = result_of(&out, PAPER, &["--seed", "5"], None);
    let best = &r["best"];
    assert_eq!(best["feasible"], true);
    for (k, lo, hi) in [
        ("ksp", 10000.0, 40000.0),
        ("csp", 1800.0, 2500.0),
        ("kse", 3000.0, 6500.0),
        ("cse", 1000.0, 3000.0),
    ] {
        let v = best["design"][k].as_f64().expect("variable");
        assert!((lo..=hi).contains(&v), "{k} = {v}");
    }
    for s in best["scenarios"].as_array().expect("scenarios") {
        assert!(s["metrics"]["max_tyre_deflection"].as_f64().expect("tyre") <= 0.051);
        assert!(
            s["metrics"]["max_suspension_travel"]
                .as_f64()
                .expect("travel")
                <= 0.125
        );
    }
    let ga_best = best["objective"]["value"].as_f64().expect("value");

    let cfg = ridega::config::ValidConfig::load(&root().join(PAPER), &[]).expect("paper");
    let enc = cfg.encoding().expect("encoding");
    let obj = ridega::objective::Objective::new(&cfg).expect("objective");
    let problem = ridega::optimize::DesignProblem {
        objective: &obj,
        encoding: enc,
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2024);
    let designs: Vec<u64> = (0..1000)
        .map(|_| rng.random::<u64>() & enc.mask())
        .collect();
    let random_best = designs
        .par_iter()
        .map(|&c| problem.evaluation(c).objective.value)
        .collect::<Vec<f64>>()
        .into_iter()
        .fold(f64::INFINITY, f64::min);
    assert!(
        ga_best <= random_best,
        "GA best {ga_best} vs best of 1000 random {random_best}"
    );
}

#[test]
fn run_summary_names_the_result_folder_and_the_best_design() {
    let d = temp_dir("summary");
    let out = d.join("r");
    let o = ridega()
        .args(["run", "--config", SMOKE, "--out"])
        .arg(&out)
        .args(SMALL)
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    for needle in [
        "ridega run:",
        "stopped: max-generations after 12 generations",
        "best chromosome",
        "objective",
        "feasible",
    ] {
        assert!(s.contains(needle), "summary lacks {needle}:\n{s}");
    }
    // Not a terminal: no progress bar on stderr.
    assert!(stderr(&o).is_empty(), "{}", stderr(&o));
    let _ = run(&["--help"]);
}
