//! `road generate` and `road iri`, and a measured-profile road in a config.

use crate::harness::{
    assert_bad_input, dir_entries, f, generate_args, ridega, run, run_json, run_ok, simulate_json,
    simulate_trace, stderr, temp_dir, write_file,
};
use std::process::Stdio;

fn generate(class: &str, length: &str, seed: &str) -> String {
    run_ok(&[
        "road", "generate", "--class", class, "--length", length, "--seed", seed,
    ])
}

#[test]
fn road_generate_writes_a_profile_csv_on_the_sampling_grid() {
    let text = generate("C", "500", "3");
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("distance_m,elevation_m"));
    let rows: Vec<(f64, f64)> = lines
        .map(|l| {
            let (x, y) = l.split_once(',').expect("two columns");
            (x.parse().expect("distance"), y.parse().expect("elevation"))
        })
        .collect();
    assert_eq!(rows.len(), 10001, "500 m / 0.05 m + 1");
    for (i, (x, y)) in rows.iter().enumerate() {
        assert!((x - i as f64 * 0.05).abs() < 1e-6, "x[{i}] = {x}");
        assert!(y.is_finite() && y.abs() < 0.5, "y[{i}] = {y}");
    }
    assert!(
        rows.iter().any(|r| r.1 != 0.0),
        "a class C road is not flat"
    );
    // Lower-case class names are accepted too.
    assert_eq!(generate("c", "500", "3"), text);
}

#[test]
fn road_generate_is_a_pure_function_of_the_seed() {
    let a = generate("C", "500", "3");
    let b = generate("C", "500", "3");
    assert_eq!(a, b, "same seed, same bytes");
    let c = generate("C", "500", "4");
    assert_ne!(a, c, "a different seed gives a different road");
    let d = generate("D", "500", "3");
    assert_ne!(a, d, "a different class gives a different road");
}

#[test]
fn road_generate_out_writes_the_file_atomically() {
    let dir = temp_dir("gen-out");
    let out = dir.join("road.csv");
    let o = run(&generate_args(
        "C",
        "500",
        &["--seed", "3", "--out", out.to_str().unwrap()],
    ));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(o.stdout.is_empty(), "with --out nothing goes to stdout");
    assert_eq!(
        dir_entries(&dir),
        ["road.csv", "road.csv.json"],
        "the profile and what made it, no temp file left behind"
    );
    let written = std::fs::read_to_string(&out).expect("written");
    assert_eq!(written, generate("C", "500", "3"));
    // Overwriting an existing file replaces it, again without leftovers.
    let o = run(&generate_args("C", "10", &["--out", out.to_str().unwrap()]));
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(&out).unwrap().lines().count(),
        1 + 201
    );
    assert_eq!(dir_entries(&dir), ["road.csv", "road.csv.json"]);
}

#[test]
fn road_iri_of_a_class_c_road_is_near_8_8_m_per_km() {
    let dir = temp_dir("iri-c");
    let out = dir.join("c.csv");
    let p = out.to_str().unwrap();
    run_ok(&[
        "road", "generate", "--class", "C", "--length", "2000", "--seed", "1", "--out", p,
    ]);
    let doc = run_json(&["road", "iri", p, "--format", "json"]);
    let iri = f(&doc, "iri_m_per_km");
    assert!(
        (iri - 8.8).abs() <= 0.88,
        "class C IRI {iri} m/km, expected 8.8 +- 10%"
    );
    assert!((f(&doc, "length_m") - 2000.0).abs() < 1e-9);
    assert_eq!(doc["points"].as_u64(), Some(40001));
    // The table form prints the same number.
    let table = run_ok(&["road", "iri", p]);
    assert!(table.contains(&format!("IRI {iri:.4} m/km")), "{table}");
}

#[test]
fn road_iri_of_a_flat_or_constant_grade_profile_is_zero() {
    let dir = temp_dir("iri-flat");
    let mut flat = String::from("distance_m,elevation_m\n");
    let mut grade = flat.clone();
    for i in 0..=2000 {
        let x = i as f64 * 0.05;
        flat.push_str(&format!("{x},0.3\n"));
        grade.push_str(&format!("{x},{}\n", 0.02 * x));
    }
    for (name, text) in [("flat.csv", flat), ("grade.csv", grade)] {
        let p = write_file(&dir, name, &text);
        let doc = run_json(&["road", "iri", p.to_str().unwrap(), "--format", "json"]);
        let iri = f(&doc, "iri_m_per_km");
        assert!(iri.abs() < 1e-9, "{name}: IRI {iri}");
    }
}

#[test]
fn road_generate_into_a_closed_pipe_does_not_panic() {
    let mut child = ridega()
        .args(["road", "generate", "--class", "C", "--length", "2000"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    drop(child.stdout.take());
    let o = child.wait_with_output().expect("wait");
    let err = stderr(&o);
    assert!(!err.contains("panicked"), "{err}");
    assert_ne!(o.status.code(), Some(101), "{err}");
}

/// A config with one measured-profile scenario at 36 km/h (10 m in the 1 s window).
fn profile_config(path: &str) -> String {
    format!(
        "[[scenario]]\nname = \"site\"\nroad = \"profile\"\nspeed_kmh = 36.0\npath = \"{path}\"\nmetric = \"wk_rms\"\n"
    )
}

#[test]
fn simulate_runs_on_a_measured_profile_road() {
    let dir = temp_dir("profile");
    let prof = dir.join("site.csv");
    run_ok(&generate_args(
        "C",
        "50",
        &["--seed", "3", "--out", prof.to_str().unwrap()],
    ));
    let cfg = write_file(&dir, "site.toml", &profile_config(prof.to_str().unwrap()));
    let doc = simulate_json(&cfg);
    let s = &doc["scenarios"][0];
    assert_eq!(s["name"].as_str(), Some("site"));
    let wk = f(&s["metrics"], "wk_rms");
    assert!(wk > 0.0 && wk.is_finite(), "{s}");
    assert!(
        (f(&doc["objective"], "raw") - wk).abs() <= 1e-12 * wk,
        "the objective scores wk_rms: {doc}"
    );
    // A relative path is resolved against the config file's folder, not the working directory
    // (the test runs from the repo root).
    let rel = write_file(&dir, "rel.toml", &profile_config("site.csv"));
    let doc2 = simulate_json(&rel);
    assert_eq!(doc["scenarios"], doc2["scenarios"]);
    // A flat profile gives no seat acceleration (40 m: the window and the default lead-in).
    let mut flat = String::from("distance_m,elevation_m\n");
    for i in 0..=800 {
        flat.push_str(&format!("{},0\n", i as f64 * 0.05));
    }
    let fp = write_file(&dir, "flat.csv", &flat);
    let cfg = write_file(&dir, "flat.toml", &profile_config(fp.to_str().unwrap()));
    let doc = simulate_json(&cfg);
    for (k, v) in doc["scenarios"][0]["metrics"].as_object().expect("metrics") {
        assert_eq!(v.as_f64(), Some(0.0), "{k} on a flat road");
    }
    assert_eq!(f(&doc["objective"], "value"), 0.0);
    assert_eq!(doc["feasible"].as_bool(), Some(true));
}

#[test]
fn simulate_rejects_a_profile_too_short_for_the_window() {
    let dir = temp_dir("profile-short");
    let prof = dir.join("short.csv");
    let p = prof.to_str().unwrap();
    run_ok(&[
        "road", "generate", "--class", "C", "--length", "5", "--out", p,
    ]);
    // No lead-in: the window alone needs 10 m (the default lead-in's need is in
    // edges_numeric.rs).
    let cfg = write_file(
        &dir,
        "short.toml",
        &format!("{}lead_in = 0\n", profile_config(p)),
    );
    let trace = dir.join("trace.csv");
    let o = simulate_trace(&cfg, &trace);
    assert_bad_input(&o, &["scenario[0].path", p, "5.000 m", "10.000 m"]);
    assert!(!trace.exists());
    // A missing profile file is named too.
    let missing = dir.join("nope.csv");
    let cfg = write_file(
        &dir,
        "missing.toml",
        &profile_config(missing.to_str().unwrap()),
    );
    let o = run(&["simulate", "--config", cfg.to_str().unwrap()]);
    assert_bad_input(&o, &["scenario[0].path", missing.to_str().unwrap()]);
}
