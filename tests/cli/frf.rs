//! `frf`: natural frequencies and the frequency response, as CSV and JSON.

use crate::harness::{f, paper_json, run_json, run_ok, FRF_COLUMNS, PAPER};

const MID: [&str; 4] = ["--set", "design.kse=4750", "--set", "design.cse=2000"];
const HEADER: &str = "f_hz,lambda,z3_q,z3_q_phase_deg,travel_q,tyre_q,wk";

fn frf(extra: &[&str]) -> String {
    let mut a = vec!["frf", "--config", PAPER];
    a.extend_from_slice(extra);
    run_ok(&a)
}

/// The data rows of the CSV (its first line is the header).
fn parse_csv(text: &str) -> Vec<Vec<f64>> {
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(HEADER));
    lines
        .map(|l| {
            let r: Vec<f64> = l.split(',').map(|x| x.parse().expect("number")).collect();
            assert_eq!(r.len(), 7, "{l}");
            r
        })
        .collect()
}

/// The natural frequencies of `frf --format json` with `extra`.
fn natural_frequencies(extra: &[&str]) -> Vec<f64> {
    let mut a = vec!["frf", "--config", PAPER, "--format", "json"];
    a.extend_from_slice(extra);
    run_json(&a)["natural_frequencies_hz"]
        .as_array()
        .expect("natural_frequencies_hz")
        .iter()
        .map(|v| v.as_f64().expect("number"))
        .collect()
}

#[test]
fn frf_csv_natural_frequencies_match_the_design_check_values() {
    let rows = parse_csv(&frf(&MID));
    let fnat = natural_frequencies(&MID);
    assert_eq!(fnat.len(), 3);
    for (got, want) in fnat.iter().zip([1.008, 1.728, 11.277]) {
        assert!((got - want).abs() < 1e-3, "natural frequencies {fnat:?}");
    }
    assert_eq!(rows.len(), 200, "default --points");
    assert!((rows[0][0] - 0.1).abs() < 1e-9 && (rows[199][0] - 100.0).abs() < 1e-6);
    for r in &rows {
        assert!(r.iter().all(|v| v.is_finite()), "{r:?}");
        assert!(
            (r[1] - r[0] / fnat[0]).abs() <= 1e-5 * r[1],
            "lambda = f / f1: {r:?}"
        );
        assert!(r[3].abs() <= 180.0, "phase in degrees: {r:?}");
    }
}

#[test]
fn frf_points_and_frequency_bounds_are_honoured() {
    let rows = parse_csv(&frf(&["--points", "50"]));
    assert_eq!(rows.len(), 50);
    let rows = parse_csv(&frf(&["--f-min", "1", "--f-max", "10", "--points", "11"]));
    assert_eq!(rows.len(), 11);
    assert!((rows[0][0] - 1.0).abs() < 1e-9, "{}", rows[0][0]);
    assert!((rows[10][0] - 10.0).abs() < 1e-8, "{}", rows[10][0]);
    // Log-spaced: a constant ratio of 10^(1/10) between neighbours.
    for w in rows.windows(2) {
        let ratio = w[1][0] / w[0][0];
        assert!((ratio - 10f64.powf(0.1)).abs() < 1e-5, "ratio {ratio}");
    }
}

#[test]
fn frf_physics_limits_and_wk_at_1_hz() {
    let rows = parse_csv(&frf(&[
        "--f-min", "0.01", "--f-max", "1000", "--points", "6",
    ]));
    // f = 0.01, 0.1, 1, 10, 100, 1000 Hz.
    let lo = &rows[0];
    assert!(
        (lo[2] - 1.0).abs() < 1e-2,
        "the seat follows a slow road: {lo:?}"
    );
    assert!(lo[5] < 1e-2, "no tyre deflection at low frequency: {lo:?}");
    let hi = &rows[5];
    assert!(
        hi[2] < 1e-4,
        "the seat is isolated at high frequency: {hi:?}"
    );
    assert!(
        (hi[5] - 1.0).abs() < 1e-2,
        "the tyre takes all of a fast road: {hi:?}"
    );
    // |Wk| of ISO 2631-1.
    assert!(
        (rows[2][6] - 0.482).abs() < 0.005,
        "|Wk(1 Hz)| = {}",
        rows[2][6]
    );
    assert!(
        (rows[4][6] - 0.0887).abs() < 0.002,
        "|Wk(100 Hz)| = {}",
        rows[4][6]
    );
}

#[test]
fn frf_json_has_frequencies_and_points_consistent_with_the_csv() {
    let mut a = vec!["frf", "--config", PAPER, "--format", "json"];
    a.extend_from_slice(&MID);
    a.extend_from_slice(&["--f-min", "1", "--f-max", "10", "--points", "5"]);
    let doc = run_json(&a);
    let fnat: Vec<f64> = doc["natural_frequencies_hz"]
        .as_array()
        .expect("natural_frequencies_hz")
        .iter()
        .map(|v| v.as_f64().expect("number"))
        .collect();
    assert_eq!(fnat.len(), 3);
    assert!((fnat[0] - 1.008).abs() < 1e-3, "{fnat:?}");
    let pts = doc["points"].as_array().expect("points");
    assert_eq!(pts.len(), 5);
    for p in pts {
        for k in FRF_COLUMNS {
            assert!(f(p, k).is_finite(), "{k} in {p}");
        }
        assert!((f(p, "lambda") - f(p, "f_hz") / fnat[0]).abs() < 1e-12 * f(p, "lambda"));
    }
    assert!((f(&pts[0], "f_hz") - 1.0).abs() < 1e-12);
    assert!((f(&pts[0], "wk") - 0.482).abs() < 0.005, "{}", pts[0]);
    assert_eq!(f(&doc["design"], "kse"), 4750.0);

    // The CSV of the same request agrees (6 significant digits).
    let mut c = MID.to_vec();
    c.extend_from_slice(&["--f-min", "1", "--f-max", "10", "--points", "5"]);
    let rows = parse_csv(&frf(&c));
    for (r, p) in rows.iter().zip(pts) {
        assert!(
            (r[0] / r[1] - fnat[0]).abs() < 1e-5,
            "f1 = f / lambda: {r:?}"
        );
        assert!(
            (r[2] - f(p, "z3_q")).abs() <= 1e-6 * f(p, "z3_q"),
            "{r:?} vs {p}"
        );
        assert!((r[4] - f(p, "travel_q")).abs() <= 1e-6 * f(p, "travel_q"));
    }
}

#[test]
fn frf_and_simulate_report_the_same_natural_frequencies() {
    let sim = paper_json(&[]);
    let mut a = vec!["frf", "--config", PAPER, "--format", "json"];
    a.extend_from_slice(&["--points", "2"]);
    let frf = run_json(&a);
    assert_eq!(sim["natural_frequencies_hz"], frf["natural_frequencies_hz"]);
}
