//! The bad-input contract: exit code 2, one message on stderr naming the key or file and the bad
//! value, nothing on stdout, no output file written.

use crate::harness::{
    assert_bad_input, dir_entries, generate_args, paper_text, paper_with_line, run, simulate_trace,
    stderr, temp_dir, write_file, PAPER,
};

/// `simulate --config <file>` on a temp copy of the paper config with one line replaced.
fn simulate_paper_with(tag: &str, prefix: &str, line: &str) -> (std::process::Output, String) {
    let dir = temp_dir(tag);
    let cfg = write_file(&dir, "bad.toml", &paper_with_line(prefix, line));
    let cfg = cfg.to_str().expect("utf-8 path").to_string();
    (run(&["simulate", "--config", &cfg]), cfg)
}

/// `simulate --config configs/paper.toml --set <s>`.
fn simulate_set(s: &str) -> std::process::Output {
    run(&["simulate", "--config", PAPER, "--set", s])
}

#[test]
fn unknown_key_in_the_config_file_names_the_key_and_the_file() {
    let (o, cfg) = simulate_paper_with("typo", "mu = 25.0", "mux = 25.0");
    assert_bad_input(&o, &["mux", &cfg, "unknown field"]);
}

#[test]
fn unknown_top_level_table_is_rejected() {
    let dir = temp_dir("typo-table");
    let cfg = write_file(
        &dir,
        "bad.toml",
        &(paper_text() + "\n[vehicel]\nmu = 30.0\n"),
    );
    let o = run(&["simulate", "--config", cfg.to_str().unwrap()]);
    assert_bad_input(&o, &["vehicel"]);
}

#[test]
fn wrong_type_in_the_file_names_the_key_and_the_value() {
    let (o, cfg) = simulate_paper_with("type", "ksp = 25000.0", "ksp = \"abc\"");
    assert_bad_input(&o, &["ksp", "abc", &cfg]);
}

#[test]
fn wrong_type_via_set_names_the_key_and_the_value() {
    assert_bad_input(&simulate_set("design.ksp=abc"), &["ksp", "abc"]);
}

#[test]
fn non_positive_mass_is_rejected() {
    for v in ["0", "-1"] {
        assert_bad_input(
            &simulate_set(&format!("vehicle.mu={v}")),
            &[&format!("vehicle.mu = {v}"), "mass"],
        );
        let (o, _) = simulate_paper_with("mass", "mu = 25.0", &format!("mu = {v}.0"));
        assert_bad_input(&o, &[&format!("vehicle.mu = {v}")]);
    }
    assert_bad_input(&simulate_set("vehicle.mp=0"), &["vehicle.mp = 0"]);
}

#[test]
fn non_positive_stiffness_is_rejected() {
    assert_bad_input(
        &simulate_set("design.ksp=0"),
        &["design.ksp = 0", "stiffness"],
    );
    assert_bad_input(&simulate_set("design.kse=-5"), &["design.kse = -5"]);
}

#[test]
fn bounds_with_lo_above_hi_are_rejected() {
    let (o, _) = simulate_paper_with(
        "bounds",
        "ksp = { lo = 10000.0, hi = 40000.0",
        "ksp = { lo = 40000.0, hi = 10000.0, precision = 1.0 }",
    );
    assert_bad_input(&o, &["bounds.ksp.lo = 40000", "10000"]);
    assert_bad_input(
        &simulate_set("bounds.csp.lo=3000"),
        &["bounds.csp.lo = 3000", "2500"],
    );
}

#[test]
fn non_positive_time_step_is_rejected() {
    for v in ["0", "-1"] {
        assert_bad_input(
            &simulate_set(&format!("simulation.dt={v}")),
            &[&format!("simulation.dt = {v}")],
        );
    }
}

#[test]
fn time_step_longer_than_the_window_is_rejected() {
    assert_bad_input(
        &simulate_set("simulation.dt=2"),
        &["simulation.dt = 2", "window"],
    );
    let (o, _) = simulate_paper_with("window", "window = 1.0", "window = 0.00005");
    assert_bad_input(&o, &["simulation.dt = 0.0001", "window"]);
}

#[test]
fn nan_is_rejected_from_set_and_from_the_file() {
    let o = simulate_set("design.csp=nan");
    assert_bad_input(&o, &["design.csp"]);
    assert!(stderr(&o).to_lowercase().contains("nan"), "{}", stderr(&o));
    let (o, _) = simulate_paper_with("nan", "csp = 2150.0", "csp = nan");
    assert_bad_input(&o, &["design.csp"]);
    assert!(stderr(&o).to_lowercase().contains("nan"), "{}", stderr(&o));
}

#[test]
fn missing_or_unreadable_config_file_is_named() {
    let dir = temp_dir("missing");
    let missing = dir.join("nope.toml");
    let missing = missing.to_str().unwrap();
    assert_bad_input(&run(&["simulate", "--config", missing]), &[missing]);
    assert_bad_input(&run(&["frf", "--config", missing]), &[missing]);
    // A directory is not a readable config file.
    let d = dir.to_str().unwrap();
    assert_bad_input(&run(&["simulate", "--config", d]), &[d]);
}

#[test]
fn missing_file_message_states_the_cause_once() {
    let dir = temp_dir("missing-once");
    let missing = dir.join("nope.toml");
    let o = run(&["simulate", "--config", missing.to_str().unwrap()]);
    assert_eq!(
        stderr(&o).matches("os error 2").count(),
        1,
        "{}",
        stderr(&o)
    );
    let missing = dir.join("nope.csv");
    let o = run(&["road", "iri", missing.to_str().unwrap()]);
    assert_eq!(
        stderr(&o).matches("os error 2").count(),
        1,
        "{}",
        stderr(&o)
    );
}

#[test]
fn set_without_equals_is_rejected() {
    assert_bad_input(&simulate_set("design.ksp"), &["design.ksp", "KEY=VALUE"]);
    assert_bad_input(&simulate_set("=3"), &["=3"]);
}

#[test]
fn set_of_an_unknown_key_is_rejected() {
    assert_bad_input(&simulate_set("design.foo=1"), &["foo", "unknown field"]);
    assert_bad_input(&simulate_set("vehicle.mass=1"), &["mass"]);
}

#[test]
fn set_with_a_bad_array_index_is_rejected() {
    assert_bad_input(
        &simulate_set("scenario.5.speed_kmh=60"),
        &["scenario.5.speed_kmh=60", "5", "out of range"],
    );
    assert_bad_input(
        &simulate_set("scenario.x.speed_kmh=60"),
        &["scenario.x.speed_kmh=60", "`x`"],
    );
}

#[test]
fn invalid_scenario_value_names_the_scenario_index() {
    assert_bad_input(
        &simulate_set("scenario.1.speed_kmh=0"),
        &["scenario[1].speed_kmh = 0"],
    );
}

#[test]
fn simulate_with_a_bad_config_writes_no_trace_file() {
    let dir = temp_dir("trace-bad");
    let cfg = write_file(&dir, "bad.toml", &paper_with_line("mu = 25.0", "mu = 0.0"));
    let out = temp_dir("trace-bad-out");
    let trace = out.join("trace.csv");
    let o = simulate_trace(&cfg, &trace);
    assert_bad_input(&o, &["vehicle.mu = 0"]);
    assert!(!trace.exists(), "trace written despite the bad config");
    assert!(dir_entries(&out).is_empty(), "{:?}", dir_entries(&out));

    let o = run(&[
        "simulate",
        "--config",
        PAPER,
        "--set",
        "design.csp=nan",
        "--trace",
        trace.to_str().unwrap(),
    ]);
    assert_bad_input(&o, &["design.csp"]);
    assert!(dir_entries(&out).is_empty(), "{:?}", dir_entries(&out));
}

fn frf(extra: &[&str]) -> std::process::Output {
    let mut a = vec!["frf", "--config", PAPER];
    a.extend_from_slice(extra);
    run(&a)
}

#[test]
fn frf_rejects_bad_frequency_flags() {
    assert_bad_input(&frf(&["--f-min=-1"]), &["--f-min -1", "positive"]);
    assert_bad_input(&frf(&["--f-min", "0"]), &["--f-min 0"]);
    assert_bad_input(&frf(&["--f-min=nan"]), &["--f-min"]);
    assert_bad_input(
        &frf(&["--f-min", "5", "--f-max", "2"]),
        &["--f-max 2", "--f-min 5"],
    );
    assert_bad_input(&frf(&["--points", "1"]), &["--points 1"]);
}

#[test]
fn frf_f_min_negative_with_a_space_is_a_value_error() {
    assert_bad_input(&frf(&["--f-min", "-1"]), &["--f-min -1", "positive"]);
}

#[test]
fn frf_with_a_bad_config_is_bad_input() {
    assert_bad_input(
        &frf(&["--set", "vehicle.kt=0"]),
        &["vehicle.kt = 0", "stiffness"],
    );
}

#[test]
fn road_generate_rejects_an_unknown_class_and_writes_nothing() {
    let dir = temp_dir("class-z");
    let out = dir.join("z.csv");
    let o = run(&generate_args(
        "Z",
        "100",
        &["--out", out.to_str().unwrap()],
    ));
    assert_bad_input(&o, &["--class Z", "'Z'"]);
    assert!(dir_entries(&dir).is_empty(), "{:?}", dir_entries(&dir));
}

#[test]
fn road_generate_rejects_a_non_positive_length() {
    let o = run(&["road", "generate", "--class", "C", "--length=-5"]);
    assert_bad_input(&o, &["--length -5"]);
    let o = run(&["road", "generate", "--class", "C", "--length", "0"]);
    assert_bad_input(&o, &["--length 0"]);
}

#[test]
fn road_iri_of_a_missing_file_names_it() {
    let dir = temp_dir("iri-missing");
    let p = dir.join("nope.csv");
    let p = p.to_str().unwrap();
    assert_bad_input(&run(&["road", "iri", p]), &[p]);
}

#[test]
fn road_iri_of_a_malformed_csv_names_the_file_line_and_value() {
    let dir = temp_dir("iri-bad");
    let p = write_file(&dir, "bad.csv", "distance_m,elevation_m\n0,0\n1,abc\n2,0\n");
    let ps = p.to_str().unwrap();
    assert_bad_input(
        &run(&["road", "iri", ps]),
        &[&format!("{ps} line 3"), "abc"],
    );
    let p = write_file(&dir, "cols.csv", "0,0\n1,1,1\n");
    let ps = p.to_str().unwrap();
    assert_bad_input(&run(&["road", "iri", ps]), &[&format!("{ps} line 2"), "3"]);
    let p = write_file(&dir, "header.csv", "distance_m,elevation_m\n");
    let ps = p.to_str().unwrap();
    assert_bad_input(&run(&["road", "iri", ps]), &[ps]);
}

#[test]
fn road_iri_of_a_too_short_profile_is_bad_input() {
    let dir = temp_dir("iri-short");
    let p = write_file(&dir, "short.csv", "0,0\n0.25,0\n0.5,0.001\n");
    let o = run(&["road", "iri", p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(o.stdout.is_empty());
}

#[test]
fn output_into_a_missing_directory_is_bad_input_naming_the_path() {
    let dir = temp_dir("nodir");
    let out = dir.join("nodir").join("x.csv");
    let o = run(&generate_args("C", "10", &["--out", out.to_str().unwrap()]));
    assert_bad_input(&o, &[out.to_str().unwrap()]);
}
