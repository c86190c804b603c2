//! `configs/engineering.toml`, the bundled engineer's problem: it validates, `simulate` lists its
//! constraints on the laden load case, and the reliable preset finds the dense search's optimum
//! inside the box. Needs `[[constraint]]` tables and `[scenario.vehicle]` load cases.

use crate::harness::{f, read_json, run_json, run_ok, temp_dir};
use serde_json::Value;

const ENGINEERING: &str = "configs/engineering.toml";

/// Standard gravity, as the library's static deflections use it (m/s^2).
const G: f64 = 9.80665;

/// The dense search's optimum of configs/engineering.toml (`cargo run --release -p
/// ridega-coordinator --example optimum -- configs/engineering.toml`: a 17^4 grid, compass
/// searches from the 8 best, all 8 ending at this chromosome, no better design among the 80
/// neighbours one quantum away): ksp 26151.3108, csp 2944.5570, kse 4903.4188, cse 438.6325.
const DENSE_OPTIMUM_J: f64 = 0.00849688156177749;

/// The constraint entries of an evaluation's JSON, by quantity.
fn constraint<'a>(doc: &'a Value, quantity: &str) -> &'a Value {
    doc["constraints"]
        .as_array()
        .unwrap_or_else(|| panic!("no constraints list: {doc}"))
        .iter()
        .find(|c| c["quantity"] == quantity)
        .unwrap_or_else(|| panic!("no constraint {quantity}: {}", doc["constraints"]))
}

/// The initial design (ksp 25000, kse 4000) sags 400 g / 25000 = 0.1569 m laden (ms 300, mp
/// 100): over the 0.15 m limit; its seat 100 g / 4000 = 0.245 m, over 0.2 m. `simulate` lists
/// the shorthand's two and both sags, in that order, and the design is infeasible.
#[test]
fn the_engineering_config_validates_and_simulate_lists_its_constraints() {
    let text = run_ok(&["simulate", "--config", ENGINEERING]);
    for needle in [
        "bump-27-laden",
        "bump-40-laden.static_deflection_suspension",
        "bump-40-laden.static_deflection_seat",
    ] {
        assert!(text.contains(needle), "{needle} missing:\n{text}");
    }
    let doc = run_json(&["simulate", "--config", ENGINEERING, "--format", "json"]);
    let names: Vec<&str> = doc["constraints"]
        .as_array()
        .expect("constraints")
        .iter()
        .map(|c| c["quantity"].as_str().expect("quantity"))
        .collect();
    assert_eq!(
        names,
        [
            "max_tyre_deflection",
            "max_suspension_travel",
            "bump-40-laden.static_deflection_suspension",
            "bump-40-laden.static_deflection_seat",
        ]
    );
    let body = constraint(&doc, "bump-40-laden.static_deflection_suspension");
    assert!(
        (f(body, "value") - 400.0 * G / 25e3).abs() < 1e-12,
        "{body}"
    );
    assert_eq!(body["satisfied"], false, "{body}");
    let seat = constraint(&doc, "bump-40-laden.static_deflection_seat");
    assert!((f(seat, "value") - 100.0 * G / 4e3).abs() < 1e-12, "{seat}");
    assert_eq!(doc["feasible"], false);
    assert_eq!(doc["scenarios"].as_array().map(Vec::len), Some(4));
}

/// `ga.preset = "reliable"` (seed 1) ends feasible, every variable strictly inside its bounds,
/// with J within 0.1% of the dense optimum and both sags binding.
#[test]
fn slow_the_reliable_preset_finds_the_engineering_optimum_inside_the_box() {
    let dir = temp_dir("engineering-reliable");
    let out = dir.join("run");
    let out_s = out.to_str().expect("utf-8 path");
    run_ok(&[
        "run",
        "--config",
        ENGINEERING,
        "--set",
        "ga.preset=\"reliable\"",
        "--out",
        out_s,
        "--quiet",
    ]);
    let best = &read_json(&out.join("result.json"))["best"];
    assert_eq!(best["feasible"], true, "{best}");
    let j = f(&best["objective"], "value");
    assert!(
        (j - DENSE_OPTIMUM_J).abs() <= 1e-3 * DENSE_OPTIMUM_J,
        "J {j} vs the dense optimum {DENSE_OPTIMUM_J}"
    );
    for (name, lo, hi) in [
        ("ksp", 10000.0, 40000.0),
        ("csp", 1800.0, 3500.0),
        ("kse", 3000.0, 6500.0),
        ("cse", 200.0, 3000.0),
    ] {
        let x = f(&best["design"], name);
        let margin = 0.01 * (hi - lo);
        assert!(
            x > lo + margin && x < hi - margin,
            "{name} {x} not inside [{lo}, {hi}]"
        );
    }
    for q in [
        "bump-40-laden.static_deflection_suspension",
        "bump-40-laden.static_deflection_seat",
    ] {
        assert_eq!(constraint(best, q)["binds"], true, "{q}: {best}");
    }
}
