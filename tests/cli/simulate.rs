//! `simulate`: the JSON contract on the paper config, `--set` overrides, `--trace`.

use crate::harness::{f, paper_json, run, run_ok, stderr, temp_dir, PAPER};
use serde_json::Value;
use std::collections::BTreeSet;

const METRICS: [&str; 9] = [
    "accel_ratio",
    "peak_seat_accel",
    "rms_seat_accel",
    "wk_rms",
    "vdv",
    "mtvv",
    "crest_factor",
    "max_tyre_deflection",
    "max_suspension_travel",
];

fn keys(v: &Value) -> BTreeSet<String> {
    v.as_object()
        .unwrap_or_else(|| panic!("not an object: {v}"))
        .keys()
        .cloned()
        .collect()
}

fn set_of(k: &[&str]) -> BTreeSet<String> {
    k.iter().map(|s| (*s).to_string()).collect()
}

fn scenario(doc: &Value, i: usize) -> &Value {
    &doc["scenarios"][i]
}

fn metric(doc: &Value, i: usize, m: &str) -> f64 {
    f(&scenario(doc, i)["metrics"], m)
}

fn rel_close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * a.abs().max(b.abs())
}

#[test]
fn simulate_json_has_the_contract_keys_and_sane_values() {
    let doc = paper_json(&[]);
    assert_top_level_keys(&doc);
    // design: the paper's Table I design.
    let d = &doc["design"];
    assert_eq!(f(d, "ksp"), 25000.0);
    assert_eq!(f(d, "csp"), 2150.0);
    assert_eq!(f(d, "kse"), 4000.0);
    assert_eq!(f(d, "cse"), 1500.0);

    assert_scenarios(&doc);
    let pen = assert_objective(&doc);
    assert_exposure(&doc);
    assert_eq!(doc["feasible"].as_bool(), Some(true));
    assert_eq!(pen, 0.0, "a feasible design has no penalty");
}

/// The contract's keys, and only documented extras beside them.
fn assert_top_level_keys(doc: &serde_json::Value) {
    let top = keys(doc);
    let contract = set_of(&["design", "scenarios", "objective", "exposure", "feasible"]);
    assert!(
        contract.is_subset(&top),
        "missing contract keys: {:?}",
        contract.difference(&top).collect::<Vec<_>>()
    );
    // Only documented extras beside the contract (version, hash, seed, the frequencies and
    // the constraint listing).
    let extras: BTreeSet<String> = top.difference(&contract).cloned().collect();
    assert!(
        extras.is_subset(&set_of(&[
            "version",
            "config_hash",
            "seed",
            "natural_frequencies_hz",
            "constraints"
        ])),
        "unexpected top-level keys: {extras:?}"
    );
}

/// The paper's scenarios, each with its metrics in range.
fn assert_scenarios(doc: &serde_json::Value) {
    // scenarios: bump-27 and bump-40, each with all nine metrics, finite and non-negative.
    let sc = doc["scenarios"].as_array().expect("scenarios is an array");
    let names: Vec<&str> = sc
        .iter()
        .map(|s| s["name"].as_str().expect("name"))
        .collect();
    assert_eq!(names, ["bump-27", "bump-40"]);
    for s in sc {
        let m = &s["metrics"];
        assert_eq!(keys(m), set_of(&METRICS), "metrics keys of {s}");
        for k in METRICS {
            let v = f(m, k);
            assert!(v.is_finite() && v >= 0.0, "{k} = {v}");
        }
        assert!(f(m, "accel_ratio") > 0.0);
        assert!(f(m, "accel_ratio") < 1.0, "the seat isolates: {m}");
        assert!(f(m, "peak_seat_accel") >= f(m, "rms_seat_accel"));
        assert!(f(m, "peak_seat_accel") > 0.1 && f(m, "peak_seat_accel") < 50.0);
        assert!(f(m, "crest_factor") >= 1.0);
        // A 5 cm crossbar cannot deflect the tyre or the suspension by metres.
        assert!(f(m, "max_tyre_deflection") > 0.0 && f(m, "max_tyre_deflection") < 0.2);
        assert!(f(m, "max_suspension_travel") > 0.0 && f(m, "max_suspension_travel") < 0.2);
    }
    // The two speeds are different load cases.
    assert_ne!(metric(doc, 0, "accel_ratio"), metric(doc, 1, "accel_ratio"));
}

/// The objective's parts and their sum; returns the penalty.
fn assert_objective(doc: &serde_json::Value) -> f64 {
    // objective = raw x exposure weight x (1 + penalty); raw = the weighted sum (weights 1).
    let o = &doc["objective"];
    assert_eq!(
        keys(o),
        set_of(&["raw", "exposure_weight", "penalty", "value"])
    );
    let (raw, w, pen, val) = (
        f(o, "raw"),
        f(o, "exposure_weight"),
        f(o, "penalty"),
        f(o, "value"),
    );
    assert!(raw > 0.0 && w >= 1.0 && pen >= 0.0, "{o}");
    assert!(rel_close(val, raw * w * (1.0 + pen), 1e-12), "{o}");
    let sum = metric(doc, 0, "accel_ratio") + metric(doc, 1, "accel_ratio");
    assert!(rel_close(raw, sum, 1e-12), "raw {raw} vs sum {sum}");

    pen
}

/// The exposure: HSE points, A(8) and the hours to the action and limit values.
fn assert_exposure(doc: &serde_json::Value) {
    // exposure: HSE points = 2 a_w^2 t (8 h); A(8) = a_w at 8 h; action 100 points, limit 400.
    let e = &doc["exposure"];
    for k in [
        "a_w",
        "points",
        "zone",
        "a8",
        "hours_to_action",
        "hours_to_limit",
    ] {
        assert!(e.get(k).is_some(), "exposure has no {k}: {e}");
    }
    let a_w = f(e, "a_w");
    assert!(a_w > 0.0 && a_w.is_finite());
    assert!(
        rel_close(f(e, "points"), 2.0 * a_w * a_w * 8.0, 1e-9),
        "{e}"
    );
    assert!(rel_close(f(e, "a8"), a_w, 1e-9), "{e}");
    assert!(
        rel_close(f(e, "hours_to_action"), 100.0 / (2.0 * a_w * a_w), 1e-9),
        "{e}"
    );
    assert!(
        rel_close(f(e, "hours_to_limit"), 400.0 / (2.0 * a_w * a_w), 1e-9),
        "{e}"
    );
    assert_eq!(e["zone"].as_str(), Some("green"), "{e}");
    // The exposure's a_w is the worst scenario's wk_rms.
    let worst = metric(doc, 0, "wk_rms").max(metric(doc, 1, "wk_rms"));
    assert!(
        rel_close(a_w, worst, 1e-12),
        "a_w {a_w} vs worst wk_rms {worst}"
    );
}

#[test]
fn simulate_is_deterministic_byte_for_byte() {
    let args = ["simulate", "--config", PAPER, "--format", "json"];
    let a = run(&args);
    let b = run(&args);
    assert!(a.status.success(), "{}", stderr(&a));
    assert_eq!(a.stdout, b.stdout);
    let t1 = run_ok(&["simulate", "--config", PAPER]);
    let t2 = run_ok(&["simulate", "--config", PAPER]);
    assert_eq!(t1, t2);
    assert!(t1.contains("bump-27") && t1.contains("bump-40"), "{t1}");
    assert!(t1.contains("feasible: true"), "{t1}");
}

#[test]
fn set_design_ksp_changes_the_design_and_the_metrics() {
    let base = paper_json(&[]);
    let stiff = paper_json(&["design.ksp=34000"]);
    assert_eq!(f(&stiff["design"], "ksp"), 34000.0);
    assert_eq!(f(&stiff["design"], "csp"), 2150.0, "other keys unchanged");
    for i in 0..2 {
        assert_ne!(
            metric(&base, i, "accel_ratio"),
            metric(&stiff, i, "accel_ratio")
        );
    }
    // A stiffer suspension passes more of the bump to the seat.
    assert!(metric(&stiff, 0, "accel_ratio") > metric(&base, 0, "accel_ratio"));
    assert_ne!(
        f(&base["objective"], "value"),
        f(&stiff["objective"], "value")
    );
    // The same design given in the file and with --set gives the same output.
    let again = paper_json(&["design.ksp=34000.0"]);
    assert_eq!(stiff, again);
}

#[test]
fn set_damper_mode_and_nonlinear_switch_are_accepted_and_change_results() {
    let base = paper_json(&[]);
    let sky = paper_json(&["suspension.damper=skyhook"]);
    assert_eq!(sky["design"]["damper"].as_str(), Some("skyhook"));
    assert_ne!(
        metric(&base, 0, "accel_ratio"),
        metric(&sky, 0, "accel_ratio")
    );
    let lin = paper_json(&["nonlinear.tyre_liftoff=false"]);
    assert_ne!(
        metric(&base, 0, "accel_ratio"),
        metric(&lin, 0, "accel_ratio")
    );
    // Quoted TOML strings work as well as bare ones.
    let sky2 = paper_json(&["suspension.damper=\"skyhook\""]);
    assert_eq!(sky, sky2);
}

#[test]
fn set_with_an_array_index_changes_only_that_scenario() {
    let base = paper_json(&[]);
    let fast = paper_json(&["scenario.1.speed_kmh=60"]);
    assert_eq!(
        scenario(&base, 0),
        scenario(&fast, 0),
        "scenario 0 untouched"
    );
    assert_ne!(
        metric(&base, 1, "accel_ratio"),
        metric(&fast, 1, "accel_ratio")
    );
    assert_eq!(scenario(&fast, 1)["name"].as_str(), Some("bump-40"));
}

#[test]
fn trace_csv_has_the_time_history_matching_the_json() {
    let dir = temp_dir("trace");
    let trace = dir.join("trace.csv");
    let out = run_ok(&[
        "simulate",
        "--config",
        PAPER,
        "--format",
        "json",
        "--trace",
        trace.to_str().unwrap(),
    ]);
    let doc: Value = serde_json::from_str(&out).expect("json");
    // Writing a trace does not change the result.
    assert_eq!(doc, paper_json(&[]));
    let entries = crate::harness::dir_entries(&dir);
    assert_eq!(entries, ["trace.csv"], "no temp file left behind");

    let text = std::fs::read_to_string(&trace).expect("trace");
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("scenario,t,q,z1,z2,z3,seat_acc"));
    let mut rows: std::collections::BTreeMap<String, Vec<[f64; 6]>> = Default::default();
    let mut order = Vec::new();
    for l in lines {
        let c: Vec<&str> = l.split(',').collect();
        assert_eq!(c.len(), 7, "{l}");
        let v: Vec<f64> = c[1..].iter().map(|x| x.parse().expect("number")).collect();
        if !rows.contains_key(c[0]) {
            order.push(c[0].to_string());
        }
        rows.entry(c[0].to_string())
            .or_default()
            .push([v[0], v[1], v[2], v[3], v[4], v[5]]);
    }
    assert_eq!(order, ["bump-27", "bump-40"]);
    for (i, name) in order.iter().enumerate() {
        let r = &rows[name];
        assert_eq!(r.len(), 10001, "{name}: window 1 s / dt 1e-4 + 1");
        for (k, row) in r.iter().enumerate() {
            assert!(
                (row[0] - k as f64 * 1e-4).abs() < 1e-9,
                "{name} t[{k}] = {}",
                row[0]
            );
        }
        assert_eq!(r[0][1], 0.0, "q(0)");
        let qmax = r.iter().map(|x| x[1]).fold(f64::MIN, f64::max);
        assert!(
            (qmax - 0.05).abs() < 1e-5,
            "{name}: q peaks at h = 0.05, got {qmax}"
        );
        assert!(r.iter().all(|x| x[1] >= -1e-15), "{name}: bump q >= 0");
        // After the bump (c l / V = 0.125 m / V) the road is flat again.
        assert_eq!(r[10000][1], 0.0);
        let peak = r.iter().map(|x| x[5].abs()).fold(0.0, f64::max);
        let want = metric(&doc, i, "peak_seat_accel");
        assert!(
            rel_close(peak, want, 1e-6),
            "{name}: trace peak |seat_acc| {peak} vs JSON {want}"
        );
        // max |q - z1| is the tyre deflection metric.
        let tyre = r.iter().map(|x| (x[1] - x[2]).abs()).fold(0.0, f64::max);
        let want = metric(&doc, i, "max_tyre_deflection");
        assert!(rel_close(tyre, want, 1e-6), "{name}: {tyre} vs {want}");
        let travel = r.iter().map(|x| (x[3] - x[2]).abs()).fold(0.0, f64::max);
        let want = metric(&doc, i, "max_suspension_travel");
        assert!(rel_close(travel, want, 1e-6), "{name}: {travel} vs {want}");
    }
}
