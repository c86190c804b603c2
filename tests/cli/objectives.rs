//! `[[objective]]` end to end: an objective on any quantity, minimised or maximised, runs and
//! improves what it scores; the selection rules a `max` term rules out and bad tables are bad
//! input (exit 2, one line, nothing written).

use crate::harness::{
    assert_bad_input, path, read_json, ridega, root, run, run_json, stderr, temp_dir, write_file,
    ROUGH_ROAD,
};
use std::path::{Path, PathBuf};

/// `configs/rough-road.toml` with `extra` TOML appended, written to `dir/name`.
fn rough_with(dir: &Path, name: &str, extra: &str) -> PathBuf {
    let text = std::fs::read_to_string(root().join(ROUGH_ROAD)).expect("rough-road.toml");
    write_file(dir, name, &format!("{text}\n{extra}"))
}

/// A small run (20 designs, 15 generations) of `config` into `out`; its output.
fn small_run(config: &Path, out: &Path, sets: &[&str]) -> std::process::Output {
    let mut c = ridega();
    c.args([
        "run",
        "--config",
        path(config),
        "--quiet",
        "--out",
        path(out),
    ]);
    for s in ["ga.population=20", "ga.max_generations=15", "ga.window=0"]
        .iter()
        .chain(sets)
    {
        c.args(["--set", s]);
    }
    c.output().expect("ridega runs")
}

/// `simulate --format json` of `config`.
fn simulate(config: &Path) -> serde_json::Value {
    run_json(&["simulate", "--config", path(config), "--format", "json"])
}

fn num(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// Minimising A(8) on the rough road with no constraint finds a design whose A(8) is below the
/// initial design's; J is A(8) itself and the exposure weight 1.
#[test]
fn minimising_a8_finds_a_design_below_the_initial_one() {
    let d = temp_dir("obj-a8");
    let config = rough_with(&d, "a8.toml", "[[objective]]\nquantity = \"exposure.a8\"\n");
    let initial = simulate(&config);
    let a8_0 = num(&initial["exposure"]["a8"]);
    assert_eq!(num(&initial["objectives"][0]["value"]), a8_0);
    assert_eq!(num(&initial["objective"]["raw"]), a8_0);
    let out = d.join("run");
    let o = small_run(
        &config,
        &out,
        &[
            "constraints.tyre_deflection=false",
            "constraints.suspension_travel=false",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let best = &read_json(&out.join("result.json"))["best"];
    let a8 = num(&best["exposure"]["a8"]);
    eprintln!("A(8): initial {a8_0:.6} m/s2, best {a8:.6} m/s2");
    assert!(a8 < 0.97 * a8_0, "best {a8}, initial {a8_0}");
    let term = &best["objectives"][0];
    assert_eq!(term["quantity"], "exposure.a8");
    assert_eq!(term["sense"], "min");
    assert_eq!(num(&term["value"]), a8);
    assert_eq!(num(&best["objective"]["value"]), a8);
    assert_eq!(num(&best["objective"]["exposure_weight"]), 1.0);
}

/// Maximising the body's frequency under tournament selection runs and raises it above the
/// initial design's; J is minus the frequency. With the default roulette on 1/J the same config
/// is refused before anything is written.
#[test]
fn a_max_objective_with_tournaments_raises_the_maximised_quantity() {
    let d = temp_dir("obj-max");
    let config = rough_with(
        &d,
        "f2.toml",
        "[[objective]]\nquantity = \"natural_frequency_2\"\nsense = \"max\"\nweight = 2.0\n",
    );
    let f2_0 = num(&simulate(&config)["objectives"][0]["value"]);
    let out = d.join("run");
    let o = small_run(&config, &out, &["ga.selection=\"tournament\""]);
    assert!(o.status.success(), "{}", stderr(&o));
    let best = &read_json(&out.join("result.json"))["best"];
    let term = &best["objectives"][0];
    let f2 = num(&term["value"]);
    eprintln!("f2: initial {f2_0:.4} Hz, best {f2:.4} Hz");
    assert_eq!(term["sense"], "max");
    assert_eq!(num(&term["weight"]), 2.0);
    assert!(f2 > 1.05 * f2_0, "best {f2}, initial {f2_0}");
    assert_eq!(num(&best["objective"]["raw"]), -2.0 * f2);
    assert!(num(&best["objective"]["value"]) < 0.0);
    let refused = d.join("refused");
    let o = small_run(&config, &refused, &[]);
    assert_bad_input(
        &o,
        &[
            "ga.selection = \"roulette\"",
            "ga.fitness = \"inverse\" needs J > 0",
            "objective[0] maximises natural_frequency_2",
        ],
    );
    assert!(!refused.exists(), "nothing written");
}

/// `simulate` prints each term on its own line under the objective.
#[test]
fn simulate_lists_the_terms() {
    let d = temp_dir("obj-text");
    let config = rough_with(
        &d,
        "two.toml",
        "[[objective]]\nquantity = \"class-e-100.wk_rms\"\n\
         [[objective]]\nquantity = \"damping_ratio_1\"\nsense = \"max\"\nweight = 0.1\n",
    );
    let o = run(&["simulate", "--config", path(&config)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(text.contains("+ |raw| x penalty"), "{text}");
    assert!(
        text.contains("  min 1.00000 x class-e-100.wk_rms = 2.6"),
        "{text}"
    );
    assert!(
        text.contains("  max 0.100000 x damping_ratio_1 = 0.33"),
        "{text}"
    );
}

/// Bad `[[objective]]` tables: exit 2, one line naming the key and value, nothing written.
#[test]
fn bad_objective_tables_are_bad_input() {
    let d = temp_dir("obj-bad");
    for (k, (body, needles)) in [
        (
            "quantity = \"class-e-80.wk_rms\"",
            &[
                "objective[0].quantity",
                "unknown quantity `class-e-80.wk_rms`",
                "class-e-100.wk_rms",
            ][..],
        ),
        (
            "quantity = \"a9\"",
            &["unknown quantity `a9`", "exposure.a8"],
        ),
        (
            "quantity = \"vdv\"\nweight = nan",
            &["objective[0].weight = NaN"],
        ),
        (
            "quantity = \"vdv\"\nweight = -inf",
            &["objective[0].weight = -inf"],
        ),
        ("quantity = \"vdv\"\nweight = 0", &["objective[0].weight"]),
        (
            "quantity = \"vdv\"\nsense = \"up\"",
            &["unknown variant `up`", "`max`"],
        ),
        ("quantity = \"vdv\"\nmax = 1.0", &["unknown field `max`"]),
    ]
    .into_iter()
    .enumerate()
    {
        let config = rough_with(
            &d,
            &format!("bad{k}.toml"),
            &format!("[[objective]]\n{body}\n"),
        );
        let o = run(&["simulate", "--config", path(&config)]);
        assert_bad_input(&o, needles);
        let out = d.join(format!("run{k}"));
        assert_bad_input(&small_run(&config, &out, &[]), needles);
        assert!(!out.exists(), "{body}: nothing written");
    }
}
