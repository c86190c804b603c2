//! Bad input that used to abort or mislead: sizes that allocate are refused
//! before anything is allocated, with the limit in the message; seeds cover the whole u64 range;
//! a duplicate island override, a study's broken generations.csv and a few misleading messages.
//! Every refusal exits 2 with one line naming the key or flag and the value, and writes nothing.

use crate::harness::{
    assert_bad_input, ridega, run, simulate_json_with, stderr, stdout, temp_dir, write_file, PAPER,
    PAPER_ISLANDS, ROUGH_ROAD, SMOKE,
};
use std::path::Path;
use std::process::Output;

/// A tiny GA on the smoke config: milliseconds.
const TINY: &[&str] = &[
    "--set",
    "ga.population=8",
    "--set",
    "ga.max_generations=2",
    "--set",
    "ga.window=0",
];

fn with_out(args: &[&str], out: &Path) -> Output {
    ridega()
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .expect("ridega runs")
}

/// Runs `args --out <fresh path>` and asserts the bad-input contract and that the output folder
/// was not created.
fn refused_with_out(tag: &str, args: &[&str], needles: &[&str]) {
    let d = temp_dir(tag);
    let out = d.join("out");
    let o = with_out(args, &out);
    assert_bad_input(&o, needles);
    assert!(!out.exists(), "{args:?}: {} was written", out.display());
    let _ = std::fs::remove_dir_all(&d);
}

fn rough_time(sets: &[&str]) -> Output {
    let mut args = vec![
        "simulate",
        "--config",
        ROUGH_ROAD,
        "--set",
        "scenario.0.method=\"time\"",
    ];
    for s in sets {
        args.extend(["--set", s]);
    }
    run(&args)
}

// --- 13: sizes that allocate -------------------------------------------------------------

#[test]
fn study_runs_are_bounded() {
    for runs in ["100000000000", "100001"] {
        refused_with_out(
            "runs",
            &["study", "--config", SMOKE, "--runs", runs],
            &[&format!("--runs {runs}"), "at most 100000"],
        );
    }
}

#[test]
fn frf_and_sweep_points_are_bounded() {
    let o = run(&["frf", "--config", PAPER, "--points", "100000000000"]);
    assert_bad_input(&o, &["--points 100000000000", "at most 1000000"]);
    let o = run(&["sweep", "--config", PAPER, "--points", "1000000000000"]);
    assert_bad_input(&o, &["--points 1000000000000", "at most 100000"]);
    // 2000 s at the paper's 1e-4 s: 2e7 steps per lambda.
    let o = run(&["sweep", "--config", PAPER, "--window", "2000"]);
    assert_bad_input(&o, &["--window 2000", "1e7"]);
}

#[test]
fn random_road_components_are_bounded() {
    let o = rough_time(&["scenario.0.components=1000000000"]);
    assert_bad_input(
        &o,
        &["scenario[0].components = 1000000000", "at most 1000000"],
    );
    refused_with_out(
        "components",
        &[
            "run",
            "--config",
            ROUGH_ROAD,
            "--set",
            "scenario.0.method=\"time\"",
            "--set",
            "scenario.0.components=1000000000",
        ],
        &["scenario[0].components = 1000000000"],
    );
    let d = temp_dir("gen");
    let out = d.join("road.csv");
    let o = ridega()
        .args([
            "road",
            "generate",
            "--class",
            "C",
            "--length",
            "100",
            "--seed",
            "1",
            "--components",
            "1000000000",
            "--out",
        ])
        .arg(&out)
        .output()
        .expect("runs");
    assert_bad_input(&o, &["--components", "1000000000", "at most 1000000"]);
    assert!(!out.exists());
    let o = run(&[
        "road", "generate", "--class", "C", "--length", "1e12", "--seed", "1",
    ]);
    assert_bad_input(&o, &["--dx 0.05", "at most 5e7"]);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn time_domain_steps_are_bounded_per_scenario_and_in_all() {
    let o = rough_time(&["simulation.dt=1e-9"]);
    assert_bad_input(&o, &["simulation.dt = 0.000000001", "at most 5e7"]);
    let o = rough_time(&["scenario.0.lead_in=1e4"]);
    assert_bad_input(&o, &["scenario[0].lead_in = 10000", "at most 5e7"]);
    // Each of the paper's two bumps is 3e7 steps, both together 6e7.
    let o = run(&[
        "simulate",
        "--config",
        PAPER,
        "--set",
        "simulation.window=3000",
    ]);
    assert_bad_input(
        &o,
        &["scenario[1] = 3.000e7 steps", "6.000e7", "at most 5e7"],
    );
    refused_with_out(
        "steps",
        &["run", "--config", PAPER, "--set", "simulation.window=3000"],
        &["scenario[1]", "at most 5e7"],
    );
}

#[test]
fn ga_and_spectral_sizes_are_bounded() {
    let o = run(&[
        "simulate",
        "--config",
        ROUGH_ROAD,
        "--set",
        "spectral.points=100000001",
    ]);
    assert_bad_input(&o, &["spectral.points = 100000001", "at most 1000001"]);
    for (set, needles) in [
        (
            "ga.max_generations=10000000000",
            ["ga.max_generations = 10000000000", "at most 1000000"],
        ),
        (
            "ga.population=2000000000",
            ["ga.population = 2000000000", "at most 1000000"],
        ),
    ] {
        refused_with_out("ga", &["run", "--config", SMOKE, "--set", set], &needles);
    }
    refused_with_out(
        "islands",
        &[
            "run",
            "--config",
            PAPER_ISLANDS,
            "--set",
            "islands.count=1000000000",
        ],
        &["islands.count = 1000000000", "4096"],
    );
}

// --- 14: seeds -----------------------------------------------------------------------------

#[test]
fn a_seed_of_2_pow_64_minus_1_runs_and_its_config_round_trips() {
    let d = temp_dir("bigseed");
    let out = d.join("run");
    let mut args = vec![
        "run",
        "--config",
        SMOKE,
        "--quiet",
        "--seed",
        "18446744073709551615",
    ];
    args.extend(TINY);
    let o = with_out(&args, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    let toml = std::fs::read_to_string(out.join("config.toml")).expect("config.toml");
    assert!(
        toml.contains("seed = \"18446744073709551615\""),
        "a seed from 2^63 up is a string of digits in TOML: {toml}"
    );
    let result: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("result.json")).expect("result.json"),
    )
    .expect("json");
    assert_eq!(result["seed"].as_u64(), Some(u64::MAX));
    // The resolved config reads back with the same seed and identity.
    let cfg = out.join("config.toml");
    let o = ridega()
        .args(["simulate", "--format", "json", "--config"])
        .arg(&cfg)
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", stderr(&o));
    let doc: serde_json::Value = serde_json::from_str(&stdout(&o)).expect("json");
    assert_eq!(doc["seed"].as_u64(), Some(u64::MAX));
    assert_eq!(doc["config_hash"], result["config_hash"]);
    // 2^63 through --set, and as a string in the file.
    simulate_json_with(SMOKE, &["seed=9223372036854775808"]);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn seeds_outside_the_u64_range_are_refused() {
    let o = run(&[
        "simulate",
        "--config",
        SMOKE,
        "--set",
        "seed=18446744073709551616",
    ]);
    assert_bad_input(&o, &["seed 18446744073709551616", "out of the u64 range"]);
    assert!(!stderr(&o).contains("invalid type"), "{}", stderr(&o));
    let o = run(&["simulate", "--config", SMOKE, "--set", "seed=-1"]);
    assert_bad_input(&o, &["seed -1", "negative"]);
}

#[test]
fn study_seeds_must_not_overflow() {
    refused_with_out(
        "overflow",
        &[
            "study",
            "--config",
            SMOKE,
            "--runs",
            "3",
            "--seed",
            "18446744073709551615",
        ],
        &["--seed 18446744073709551615 --runs 3", "S + R - 1"],
    );
    // The last two seeds of the range are a study.
    let d = temp_dir("lastseeds");
    let out = d.join("study");
    let mut args = vec![
        "study",
        "--config",
        SMOKE,
        "--quiet",
        "--runs",
        "2",
        "--seed",
        "18446744073709551614",
    ];
    args.extend(TINY);
    let o = with_out(&args, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("study.json")).expect("study.json"))
            .expect("json");
    let seeds: Vec<u64> = info["seeds"]
        .as_array()
        .expect("seeds")
        .iter()
        .map(|v| v.as_u64().expect("u64"))
        .collect();
    assert_eq!(seeds, vec![u64::MAX - 1, u64::MAX]);
    let _ = std::fs::remove_dir_all(&d);
}

// --- 15: a duplicate island override --------------------------------------------------------

#[test]
fn a_duplicate_island_index_is_refused() {
    let d = temp_dir("dupisland");
    let text = std::fs::read_to_string(crate::harness::root().join(PAPER_ISLANDS))
        .expect("paper-islands.toml")
        + "\n[[islands.island]]\nindex = 1\npopulation = 60\n\n[[islands.island]]\nindex = 1\nelitism = 2\n";
    let cfg = write_file(&d, "dup.toml", &text);
    let out = d.join("out");
    let o = ridega()
        .arg("run")
        .arg("--config")
        .arg(&cfg)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("runs");
    assert_bad_input(&o, &["islands.island[1].index = 1", "islands.island[0]"]);
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&d);
}

// --- 16: compare on a study with a broken generations.csv -----------------------------------

#[test]
fn compare_names_a_missing_or_corrupt_generations_csv() {
    let d = temp_dir("cmpgen");
    let s = d.join("s");
    let mut args = vec!["study", "--config", SMOKE, "--quiet", "--runs", "2"];
    args.extend(TINY);
    let o = with_out(&args, &s);
    assert!(o.status.success(), "{}", stderr(&o));
    let gens = |k: usize| s.join("runs").join(k.to_string()).join("generations.csv");
    let compare = || {
        ridega()
            .arg("compare")
            .arg(&s)
            .arg(&s)
            .output()
            .expect("runs")
    };
    // Every run: whichever is a success, its file is broken.
    for k in 1..=2 {
        std::fs::write(
            gens(k),
            "generation,evaluations,mean,best_so_far\n0,8,abc,1\n",
        )
        .expect("corrupt");
    }
    assert_bad_input(&compare(), &["generations.csv", "line 2"]);
    for k in 1..=2 {
        std::fs::write(gens(k), "generation,evaluations\n0,8\n").expect("corrupt");
    }
    assert_bad_input(&compare(), &["generations.csv", "no column mean"]);
    for k in 1..=2 {
        std::fs::remove_file(gens(k)).expect("remove");
    }
    assert_bad_input(&compare(), &["generations.csv", "cannot read"]);
    let _ = std::fs::remove_dir_all(&d);
}

// --- 17: messages ---------------------------------------------------------------------------

#[test]
fn positive_keys_say_what_they_need_once() {
    for key in ["height", "length", "correction"] {
        let o = run(&[
            "simulate",
            "--config",
            PAPER,
            "--set",
            &format!("scenario.0.{key}=-1"),
        ]);
        assert_bad_input(
            &o,
            &[&format!("scenario[0].{key} = -1"), "must be a positive"],
        );
        assert!(!stderr(&o).contains("must be must be"), "{}", stderr(&o));
    }
    let d = temp_dir("sine");
    for key in ["lambda", "wavelength"] {
        let cfg = write_file(
            &d,
            "sine.toml",
            &format!("[[scenario]]\nroad = \"sine\"\nspeed_kmh = 50.0\n{key} = -2\n"),
        );
        let o = ridega()
            .arg("simulate")
            .arg("--config")
            .arg(&cfg)
            .output()
            .expect("runs");
        assert_bad_input(
            &o,
            &[&format!("scenario[0].{key} = -2"), "must be a positive"],
        );
        assert!(!stderr(&o).contains("must be must be"), "{}", stderr(&o));
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn too_many_chromosome_bits_name_the_variables_and_the_bits() {
    refused_with_out(
        "bits",
        &[
            "run",
            "--config",
            SMOKE,
            "--set",
            "bounds.ksp.precision=1e-25",
        ],
        &[
            "ga.variables = [\"ksp\", \"csp\", \"kse\", \"cse\"]",
            "bits (ksp ",
            "at most 64",
        ],
    );
}

#[test]
fn a_config_without_scenarios_says_so_without_quoting_a_comment() {
    let d = temp_dir("noscen");
    let cfg = write_file(
        &d,
        "none.toml",
        "# a config whose first line is a comment\nseed = 3\n\n[design]\nksp = 25000.0\n",
    );
    let o = ridega()
        .arg("simulate")
        .arg("--config")
        .arg(&cfg)
        .output()
        .expect("runs");
    assert_bad_input(&o, &["none.toml", "[[scenario]]", "required"]);
    assert!(!stderr(&o).contains("a config whose"), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_directory_is_called_a_directory() {
    let d = temp_dir("dirpath");
    std::fs::create_dir_all(d.join("prof")).expect("dir");
    let cfg = write_file(
        &d,
        "p.toml",
        "[[scenario]]\nroad = \"profile\"\nspeed_kmh = 50.0\npath = \"prof\"\n",
    );
    let o = ridega()
        .arg("simulate")
        .arg("--config")
        .arg(&cfg)
        .output()
        .expect("runs");
    assert_bad_input(&o, &["scenario[0].path = \"prof\"", "is a directory"]);
    assert!(!stderr(&o).contains("no such file"), "{}", stderr(&o));
    let o = ridega()
        .arg("simulate")
        .arg("--config")
        .arg(&d)
        .output()
        .expect("runs");
    assert_bad_input(&o, &["cannot read config file", "directory"]);
    let o = ridega()
        .args(["road", "iri"])
        .arg(d.join("prof"))
        .output()
        .expect("runs");
    assert_bad_input(&o, &["prof", "directory"]);
    let _ = std::fs::remove_dir_all(&d);
}
