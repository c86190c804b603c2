//! `[[constraint]]` from the command line: a run bounded by the body mode's frequency lists the
//! constraint in `result.json` as measured, `simulate` prints and writes the listing, and every
//! bad table is refused (exit 2, one line naming the key and the value, nothing written).

use crate::harness::{
    assert_bad_input, f, read_json, ridega, run_json, simulate_json_with, stderr, stdout, temp_dir,
    write_file, ROUGH_ROAD,
};

/// The rough road with `natural_frequency_2 >= 1.5`.
const FLOOR: &[&str] = &[
    "--set",
    "constraint.0.quantity=\"natural_frequency_2\"",
    "--set",
    "constraint.0.min=1.5",
];

/// A small budget: 20 designs for 15 generations.
const SMALL_GA: &[&str] = &[
    "--set",
    "ga.population=20",
    "--set",
    "ga.max_generations=15",
    "--set",
    "ga.window=0",
];

/// A run of the rough road with the frequency floor returns a feasible best whose listing
/// holds the shorthand's two maxima and the floor, with the values `simulate` measures for that
/// design, the margins to the bounds and `binds` as the margins say.
#[test]
fn a_run_with_a_frequency_floor_lists_it_as_measured() {
    let d = temp_dir("constraint-run");
    let out = d.join("run");
    let o = ridega()
        .args(["run", "--config", ROUGH_ROAD, "--out"])
        .arg(&out)
        .args(FLOOR)
        .args(SMALL_GA)
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", stderr(&o));
    let best = &read_json(&out.join("result.json"))["best"];
    assert_eq!(best["feasible"], true, "{best}");
    let list = best["constraints"].as_array().expect("a listing");
    let names: Vec<&str> = list
        .iter()
        .map(|c| c["quantity"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "max_tyre_deflection",
            "max_suspension_travel",
            "natural_frequency_2"
        ]
    );
    let p = &best["params"];
    let sets: Vec<String> = ["ksp", "csp", "kse", "cse"]
        .iter()
        .map(|k| format!("design.{k}={}", f(p, k)))
        .collect();
    let mut all: Vec<&str> = FLOOR.iter().skip(1).step_by(2).copied().collect();
    all.extend(sets.iter().map(String::as_str));
    let sim = simulate_json_with(ROUGH_ROAD, &all);
    assert_eq!(sim["constraints"], best["constraints"], "simulate agrees");
    let f2 = sim["natural_frequencies_hz"][1].as_f64().expect("f2");
    let m = &sim["scenarios"][0]["metrics"];
    for (c, value, bound) in [
        (&list[0], f(m, "max_tyre_deflection"), 0.051),
        (&list[1], f(m, "max_suspension_travel"), 0.125),
        (&list[2], f2, 1.5),
    ] {
        assert_eq!(f(c, "value"), value, "{c}");
        let margin = if c.get("min").is_some() {
            value - bound
        } else {
            bound - value
        };
        assert_eq!(f(c, "margin"), margin, "{c}");
        assert_eq!(f(c, "relative_margin"), margin / bound, "{c}");
        assert_eq!(c["satisfied"], true, "{c}");
        assert_eq!(c["binds"], margin / bound < 0.01, "{c}");
    }
    assert!(f2 >= 1.5, "{f2}");
}

/// `simulate` prints the listing as a table after `feasible`, one row per constraint, the
/// violated one marked.
#[test]
fn simulate_prints_the_constraint_table() {
    let o = ridega()
        .args(["simulate", "--config", ROUGH_ROAD])
        .args(["--set", "constraint.0.quantity=\"static_deflection_seat\""])
        .args(["--set", "constraint.0.max=0.1"])
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    let tail: Vec<&str> = s
        .lines()
        .skip_while(|l| !l.starts_with("feasible"))
        .collect();
    assert_eq!(tail[0], "feasible: false", "{s}");
    assert!(
        tail[1].starts_with("constraint ") && tail[1].ends_with("binds"),
        "{s}"
    );
    assert_eq!(tail.len(), 5, "{s}");
    // 80 kg on 4000 N/m sags 0.196 m: violated by 0.096 m.
    let row = tail[4];
    assert!(row.starts_with("static_deflection_seat m"), "{row}");
    assert!(
        row.contains("0.196133") && row.contains("<= 0.100000"),
        "{row}"
    );
    assert!(
        row.contains("-0.0961330") && row.ends_with("violated"),
        "{row}"
    );
    assert!(tail[2].starts_with("max_tyre_deflection m") && tail[2].ends_with("violated"));
}

/// Every bad `[[constraint]]`, given by `--set`, refused by `run` before anything is written.
#[test]
fn bad_constraints_are_refused_naming_the_key_and_the_value() {
    for (table, needles) in [
        (
            "{quantity=\"nope\", max=1}",
            &[
                "constraint[0].quantity",
                "`nope`",
                "class-e-100.wk_rms",
                "natural_frequency_3",
            ][..],
        ),
        (
            "{quantity=\"bump-40.vdv\", max=1}",
            &["constraint[0].quantity", "`bump-40.vdv`", "class-e-100.vdv"],
        ),
        (
            "{quantity=\"wk_rms\"}",
            &[
                "constraint[0].quantity = \"wk_rms\"",
                "a max, a min or both",
            ],
        ),
        (
            "{quantity=\"wk_rms\", min=2, max=1}",
            &["constraint[0].min = 2", "constraint[0].max = 1"],
        ),
        (
            "{quantity=\"wk_rms\", max=nan}",
            &["constraint[0].max = NaN", "finite"],
        ),
        (
            "{quantity=\"wk_rms\", max=-inf}",
            &["constraint[0].max = -inf", "finite"],
        ),
        (
            "{quantity=\"wk_rms\", max=1, scale=nan}",
            &["constraint[0].scale = NaN", "finite"],
        ),
        (
            "{quantity=\"wk_rms\", max=1, scale=0}",
            &["constraint[0].scale = 0", "above 0"],
        ),
        (
            "{quantity=\"wk_rms\", max=1, scale=-2}",
            &["constraint[0].scale = -2", "above 0"],
        ),
        (
            "{quantity=\"exposure.a8\", min=0}",
            &["constraint[0].min = 0", "constraint[0].scale"],
        ),
        (
            "{quantity=\"wk_rms\", min=0.1}",
            &["constraint[0].min = 0.1", "class-e-100.wk_rms"],
        ),
        (
            "{quantity=\"wk_rms\", max=1, lo=0}",
            &["unknown field `lo`", "constraint"],
        ),
    ] {
        let d = temp_dir("bad-constraint");
        let out = d.join("run");
        let set = format!("constraint=[{{quantity=\"vdv\", max=1e9}}, {table}]");
        let o = ridega()
            .args(["run", "--config", ROUGH_ROAD, "--set", &set, "--out"])
            .arg(&out)
            .output()
            .expect("runs");
        let needles: Vec<String> = needles.iter().map(|n| n.replace("[0]", "[1]")).collect();
        let needles: Vec<&str> = needles.iter().map(String::as_str).collect();
        assert_bad_input(&o, &needles);
        assert!(!out.exists(), "{table}: {} was written", out.display());
    }
}

/// A bad table in a config file is refused the same way; a good one in a file runs `simulate`.
#[test]
fn a_constraint_in_a_file_is_checked_and_used() {
    let d = temp_dir("constraint-file");
    let text = std::fs::read_to_string(crate::harness::root().join(ROUGH_ROAD)).expect("config");
    let good =
        text.clone() + "\n[[constraint]]\nquantity = \"damping_ratio_1\"\nmin = 0.2\nmax = 0.4\n";
    let cfg = write_file(&d, "good.toml", &good);
    let doc = run_json(&[
        "simulate",
        "--config",
        cfg.to_str().unwrap(),
        "--format",
        "json",
    ]);
    let c = &doc["constraints"][2];
    assert_eq!((f(c, "min"), f(c, "max")), (0.2, 0.4), "{c}");
    assert!(f(c, "value") > 0.2 && f(c, "value") < 0.4, "{c}");
    let bad =
        text + "\n[[constraint]]\nquantity = \"natural_frequency_2\"\nmin = 1.5\nmaximum = 2.0\n";
    let cfg = write_file(&d, "bad.toml", &bad);
    let out = d.join("run");
    let o = ridega()
        .args(["run", "--config", cfg.to_str().unwrap(), "--out"])
        .arg(&out)
        .output()
        .expect("runs");
    assert_bad_input(&o, &["maximum", "bad.toml"]);
    assert!(!out.exists());
}
