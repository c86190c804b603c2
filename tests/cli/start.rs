//! The start of a time-domain record (`scenario.start`, `scenario.lead_in`) and the spectral
//! peak readings (`spectral.peaks`, `spectral.duration`), through the binary: their bad input
//! and what they change.

use crate::harness::{
    assert_bad_input, f, generate_args, run, run_json, simulate_json_with, ROUGH_ROAD, SMOKE,
};

/// `simulate --config configs/rough-road.toml --format json` with `--set`s.
fn rough_args<'a>(sets: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec!["simulate", "--config", ROUGH_ROAD, "--format", "json"];
    for s in sets {
        args.extend(["--set", s]);
    }
    args
}

fn rough(sets: &[&str]) -> std::process::Output {
    run(&rough_args(sets))
}

fn rough_json(sets: &[&str]) -> serde_json::Value {
    run_json(&rough_args(sets))
}

fn metric(doc: &serde_json::Value, m: &str) -> f64 {
    f(&doc["scenarios"][0]["metrics"], m)
}

#[test]
fn bad_start_and_lead_in_name_the_key_and_the_value() {
    assert_bad_input(&rough(&["scenario.0.start=\"still\""]), &["start", "still"]);
    assert_bad_input(&rough(&["scenario.0.start=3"]), &["start", "3"]);
    for (v, shown) in [
        ("-1", "-1"),
        ("nan", "NaN"),
        ("inf", "inf"),
        ("-inf", "-inf"),
    ] {
        assert_bad_input(
            &rough(&[&format!("scenario.0.lead_in={v}")]),
            &[&format!("scenario[0].lead_in = {shown}")],
        );
    }
    assert_bad_input(&rough(&["scenario.0.lead_in=\"two\""]), &["lead_in", "two"]);
    assert_bad_input(
        &rough(&["scenario.0.lead_in=1e12"]),
        &["scenario[0].lead_in", "too many"],
    );
}

#[test]
fn a_profile_cannot_start_in_a_steady_state() {
    let dir = crate::harness::temp_dir("profile-steady");
    let csv = dir.join("p.csv");
    let o = run(&generate_args(
        "C",
        "100",
        &["--seed", "2", "--out", csv.to_str().unwrap()],
    ));
    assert!(o.status.success(), "{o:?}");
    let path = format!("scenario.0.path=\"{}\"", csv.display());
    let base = [
        "simulate",
        "--config",
        SMOKE,
        "--set",
        "scenario.0.road=\"profile\"",
        "--set",
        &path,
    ];
    let mut args = base.to_vec();
    args.extend(["--set", "scenario.0.start=\"steady-state\""]);
    assert_bad_input(
        &run(&args),
        &["scenario[0].start", "steady-state", "lead_in"],
    );
    // A lead-in that runs past the profile's end is refused, naming the path.
    let mut args = base.to_vec();
    args.extend([
        "--set",
        "scenario.0.lead_in=20",
        "--set",
        "scenario.0.speed_kmh=36",
    ]);
    assert_bad_input(&run(&args), &["path", "lead-in"]);
    let mut args = base.to_vec();
    args.extend(["--set", "scenario.0.lead_in=0.5"]);
    assert!(run(&args).status.success());
}

#[test]
fn bad_spectral_peaks_and_duration_name_the_key_and_the_value() {
    assert_bad_input(&rough(&["spectral.peaks=\"4sigma\""]), &["peaks", "4sigma"]);
    for (v, shown) in [("0", "0"), ("-5", "-5"), ("nan", "NaN"), ("inf", "inf")] {
        assert_bad_input(
            &rough(&[&format!("spectral.duration={v}")]),
            &[&format!("spectral.duration = {shown}")],
        );
    }
}

/// 3 sigma stays the default; the expected maximum over 120 s is above 3 sigma and above the
/// one over the 10 s window (the default duration), over 1 s below 3 sigma, and the RMS values
/// do not move.
#[test]
fn expected_max_reads_the_maxima_over_the_duration() {
    let three = rough_json(&[]);
    let same = rough_json(&["spectral.peaks=\"3sigma\""]);
    assert_eq!(three["scenarios"], same["scenarios"]);
    let long = rough_json(&["spectral.peaks=\"expected-max\"", "spectral.duration=120"]);
    let window = rough_json(&["spectral.peaks=\"expected-max\""]);
    for m in [
        "max_tyre_deflection",
        "max_suspension_travel",
        "peak_seat_accel",
    ] {
        assert!(metric(&long, m) > metric(&three, m), "{m}");
        assert!(metric(&window, m) < metric(&long, m), "{m}");
    }
    let short = rough_json(&["spectral.peaks=\"expected-max\"", "spectral.duration=1"]);
    assert!(metric(&short, "max_suspension_travel") < metric(&three, "max_suspension_travel"));
    for m in ["wk_rms", "rms_seat_accel", "accel_ratio"] {
        assert_eq!(metric(&long, m), metric(&three, m), "{m}");
    }
}

/// The time-domain rough road starts in its steady state by default; from rest its 10 s a_w
/// is far higher (the start transient); a 20 s lead-in from rest brings it back near the
/// steady-state value, and a lead-in on a bump changes nothing (the road is flat before it).
#[test]
fn slow_the_start_decides_the_time_domain_rough_road() {
    let time = "scenario.0.method=\"time\"";
    let steady = rough_json(&[time]);
    let explicit = rough_json(&[time, "scenario.0.start=\"steady-state\""]);
    assert_eq!(steady["scenarios"], explicit["scenarios"]);
    let rest = rough_json(&[time, "scenario.0.start=\"rest\""]);
    let lead = rough_json(&[time, "scenario.0.start=\"rest\"", "scenario.0.lead_in=20"]);
    let (s, r, l) = (
        metric(&steady, "wk_rms"),
        metric(&rest, "wk_rms"),
        metric(&lead, "wk_rms"),
    );
    assert!(r > 1.15 * s, "rest {r} vs steady {s}");
    assert!(
        (l - s).abs() < 0.01 * s,
        "rest + 20 s lead-in {l} vs steady {s}"
    );
    let spectral = metric(&rough_json(&[]), "wk_rms");
    assert!(
        (s - spectral).abs() < 0.05 * spectral,
        "10 s {s} vs spectral {spectral}"
    );
    let bump = run_json(&["simulate", "--config", SMOKE, "--format", "json"]);
    let bump_lead = simulate_json_with(SMOKE, &["scenario.0.lead_in=0.3"]);
    assert_eq!(bump["scenarios"], bump_lead["scenarios"]);
}
