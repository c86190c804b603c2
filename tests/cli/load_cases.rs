//! Load cases end to end (`[scenario.vehicle]`): `simulate` scores and lists each scenario on
//! its own vehicle, a run is scored on every case, island workers rebuild the same objective
//! from the config text, and a bad load case is refused before anything is written.

use crate::harness::{
    assert_bad_input, assert_same_files, assert_success, island_cmd, island_files, paper_json,
    path, read, read_json, ridega, run, run_id, run_json, run_ok, stderr, temp_dir, write_file,
    PAPER, SMALL,
};

/// The smoke case on two bumps: a laden body on the first, a heavy passenger on the second.
const TWO_CASES: &str = "seed = 1\n\n\
    [design]\nksp = 25000.0\ncsp = 2150.0\nkse = 4000.0\ncse = 1500.0\n\n\
    [bounds]\nksp = { lo = 10000.0, hi = 40000.0, precision = 1.0 }\n\
    csp = { lo = 1800.0, hi = 2500.0, precision = 0.1 }\n\
    kse = { lo = 3000.0, hi = 6500.0, precision = 1.0 }\n\
    cse = { lo = 1000.0, hi = 3000.0, precision = 1.0 }\n\n\
    [simulation]\ndt = 5e-4\nwindow = 0.5\n\n\
    [[scenario]]\nname = \"laden\"\nroad = \"bump\"\nspeed_kmh = 27.0\n\n\
    [scenario.vehicle]\nms = 300.0\n\n\
    [[scenario]]\nname = \"heavy-passenger\"\nroad = \"bump\"\nspeed_kmh = 40.0\n\n\
    [scenario.vehicle]\nmp = 110.0\n\n\
    [ga]\npopulation = 20\nmax_generations = 10\nwindow = 0\n";

/// The metrics of scenario `i` of a `simulate` or `result.json` document.
fn metrics(doc: &serde_json::Value, i: usize) -> &serde_json::Value {
    &doc["scenarios"][i]["metrics"]
}

/// `simulate` scores each scenario on its case: the laden bump gives the metrics of the paper
/// config with `[vehicle] ms = 300`, the heavy passenger's those of `mp = 110`, to the last
/// digit; both are listed with their values in the table and the JSON.
#[test]
fn simulate_scores_and_lists_each_scenario_on_its_case() {
    let cases = ["scenario.0.vehicle.ms=300", "scenario.1.vehicle.mp=110"];
    let doc = paper_json(&cases);
    let laden = paper_json(&["vehicle.ms=300"]);
    let heavy = paper_json(&["vehicle.mp=110"]);
    let plain = paper_json(&[]);
    assert_eq!(metrics(&doc, 0), metrics(&laden, 0));
    assert_eq!(metrics(&doc, 1), metrics(&heavy, 1));
    assert_ne!(
        metrics(&doc, 0),
        metrics(&plain, 0),
        "the case moves its scenario"
    );
    assert_ne!(metrics(&doc, 1), metrics(&plain, 1));
    assert_eq!(
        doc["scenarios"][0]["vehicle"],
        serde_json::json!({"ms": 300.0})
    );
    assert_eq!(
        doc["scenarios"][1]["vehicle"],
        serde_json::json!({"mp": 110.0})
    );
    assert!(plain["scenarios"][0].get("vehicle").is_none());
    assert_eq!(doc["design"], plain["design"], "the design is on [vehicle]");
    let table = run_ok(&[
        "simulate", "--config", PAPER, "--set", cases[0], "--set", cases[1],
    ]);
    assert!(
        table.contains("load case bump-27: ms 300 kg (vehicle 250 kg)\n")
            && table.contains("load case bump-40: mp 110 kg (vehicle 80 kg)\n"),
        "{table}"
    );
    let table = run_ok(&["simulate", "--config", PAPER]);
    assert!(!table.contains("load case"), "{table}");
}

/// `simulate --trace` records the laden scenario's response: its rows are those of the laden
/// config's.
#[test]
fn the_trace_of_a_case_is_the_laden_vehicle_s() {
    let d = temp_dir("load-case-trace");
    let trace = |name: &str, set: &str| {
        let out = d.join(name);
        let o = run(&[
            "simulate",
            "--config",
            PAPER,
            "--set",
            set,
            "--trace",
            path(&out),
        ]);
        assert_success(&o, name);
        read(&out)
    };
    let case = trace("case.csv", "scenario.0.vehicle.ms=300");
    let laden = trace("laden.csv", "vehicle.ms=300");
    let rows = |t: &str, s: &str| -> Vec<String> {
        t.lines()
            .filter(|l| l.starts_with(s))
            .map(String::from)
            .collect()
    };
    assert!(rows(&case, "bump-27,").len() > 100);
    assert_eq!(rows(&case, "bump-27,"), rows(&laden, "bump-27,"));
    assert_ne!(rows(&case, "bump-40,"), rows(&laden, "bump-40,"));
}

/// A run with a laden and a heavy-passenger case: its best design, evaluated again by
/// `simulate` with the same cases, has the run's metrics and objective to the last digit, which
/// are not the plain config's.
#[test]
fn a_run_scores_its_best_design_on_every_case() {
    let d = temp_dir("load-case-run");
    let cfg = write_file(&d, "cases.toml", TWO_CASES);
    let plain_text: String = TWO_CASES
        .replace("[scenario.vehicle]\nms = 300.0\n\n", "")
        .replace("[scenario.vehicle]\nmp = 110.0\n\n", "");
    let plain_cfg = write_file(&d, "plain.toml", &plain_text);
    for (c, out) in [(&cfg, "run"), (&plain_cfg, "plain")] {
        let o = run(&[
            "run",
            "--config",
            path(c),
            "--quiet",
            "--out",
            path(&d.join(out)),
        ]);
        assert_success(&o, out);
    }
    let best = &read_json(&d.join("run/result.json"))["best"];
    let plain = &read_json(&d.join("plain/result.json"))["best"];
    let mut args = vec!["simulate", "--config", path(&cfg), "--format", "json"];
    let sets: Vec<String> = ["ksp", "csp", "kse", "cse"]
        .iter()
        .map(|k| format!("design.{k}={}", best["design"][k]))
        .collect();
    for s in &sets {
        args.extend(["--set", s.as_str()]);
    }
    let again = run_json(&args);
    for i in 0..2 {
        assert_eq!(
            metrics(&again, i),
            &best["scenarios"][i]["metrics"],
            "scenario {i}"
        );
    }
    assert_eq!(again["objective"], best["objective"]);
    assert_ne!(
        best["objective"], plain["objective"],
        "the cases are scored"
    );
    let saved = read(&d.join("run/config.toml"));
    assert!(
        saved.contains("[scenario.vehicle]\nms = 300.0\n"),
        "{saved}"
    );
}

/// Island workers rebuild the objective from the run's config text: a run with load cases on
/// two workers writes the bytes of the in-process run.
#[test]
fn islands_on_workers_score_load_cases_as_in_process() {
    let d = temp_dir("load-case-islands");
    let files = |workers: &str| {
        let out = d.join(format!("w{workers}"));
        let mut c = island_cmd(&out, SMALL);
        c.args([
            "--set",
            "scenario.0.vehicle.ms=300",
            "--set",
            "scenario.1.vehicle.mp=110",
            "--set",
            &format!("islands.workers={workers}"),
        ]);
        run_id().set(&mut c);
        let o = c.output().expect("ridega runs");
        assert_success(&o, &format!("workers={workers}"));
        (out, stderr(&o))
    };
    let (reference, _) = files("0");
    let want = island_files(&reference);
    let (out, log) = files("2");
    assert_same_files(&out, &want, "load cases on 2 workers", &log);
    let result = read(&reference.join("result.json"));
    let plain = d.join("plain");
    let o = island_cmd(&plain, SMALL)
        .args(["--set", "islands.workers=0"])
        .output()
        .expect("ridega runs");
    assert_success(&o, "plain");
    assert_ne!(result, read(&plain.join("result.json")), "the cases count");
}

/// A bad load case is bad input: one line naming `scenario[i].vehicle.<key>` and the value,
/// exit 2, no result folder.
#[test]
fn bad_input_load_cases_name_the_key_and_value_and_write_nothing() {
    let d = temp_dir("load-case-bad");
    for (set, needles) in [
        (
            "scenario.1.vehicle.ksp=30000",
            &[
                "scenario[1].vehicle.ksp = 30000",
                "not a vehicle key",
                "\"mu\", \"ms\", \"mp\", \"kt\", \"ct\"",
            ][..],
        ),
        (
            "scenario.0.vehicle.ms=0",
            &["scenario[0].vehicle.ms = 0", "a mass from 1 to 100000 kg"],
        ),
        (
            "scenario.0.vehicle.kt=nan",
            &["scenario[0].vehicle.kt = NaN"],
        ),
        (
            "scenario.0.vehicle.mp=inf",
            &["scenario[0].vehicle.mp = inf"],
        ),
        ("scenario.0.vehicle.ct=-5", &["scenario[0].vehicle.ct = -5"]),
        (
            "scenario.0.vehicle.mu=\"light\"",
            &["scenario[0].vehicle", "invalid type", "\"light\""],
        ),
        (
            "scenario.0.vehicle=[1, 2]",
            &["scenario[0].vehicle = [1, 2]", "a table of vehicle keys"],
        ),
    ] {
        let out = d.join("never");
        let o = run(&["run", "--config", PAPER, "--set", set, "--out", path(&out)]);
        assert_bad_input(&o, needles);
        assert!(!out.exists(), "{set}: nothing written");
        assert_bad_input(
            &run(&["simulate", "--config", PAPER, "--set", set]),
            needles,
        );
    }
    let variable = ridega()
        .args(["run", "--config", PAPER, "--out"])
        .arg(d.join("never"))
        .args([
            "--set",
            "ga.variables=[\"ksp\", \"csp\", \"kse\", \"cse\", \"mp\"]",
            "--set",
            "bounds.mp={lo=60.0, hi=120.0, precision=1.0}",
            "--set",
            "scenario.1.vehicle.mp=110",
        ])
        .output()
        .expect("ridega runs");
    assert_bad_input(
        &variable,
        &[
            "scenario[1].vehicle.mp = 110",
            "mp is a design variable (ga.variables[4] = \"mp\")",
        ],
    );
    assert!(!d.join("never").exists());
}
