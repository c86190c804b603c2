//! Numbers at the edges: values no vehicle has are
//! refused with exit 2 naming the key, the value and the range; what passes validation but
//! cannot be computed is never printed as NaN nor called feasible; nothing hangs; a profile road
//! gets a lead-in by default; `--set` cannot smuggle a second key, and its errors cite the
//! user's words.

use crate::harness::{
    assert_bad_input, generate_args, path, ridega, run, simulate_json, stderr, stdout, temp_dir,
    write_file, ROUGH_ROAD, SMOKE, TWO_ISLANDS,
};
use std::path::Path;
use std::process::Output;
use std::time::Duration;

/// Runs `ridega` with `args`, killing it and failing the test if it has not ended after 20 s:
/// a hang is a failure, not a stuck suite.
fn run_bounded(args: &[&str]) -> Output {
    let mut c = ridega();
    c.args(args);
    crate::harness::output_within(c, Duration::from_secs(20), &format!("ridega {args:?}"))
}

/// `simulate` of the smoke config with `sets`, bounded.
fn simulate_with(sets: &[&str]) -> Output {
    let mut args = vec!["simulate", "--config", SMOKE];
    for s in sets {
        args.extend(["--set", s]);
    }
    run_bounded(&args)
}

/// Neither stream holds a non-finite number as Rust or serde_json would write one.
fn assert_no_non_finite(o: &Output) {
    let out = stdout(o);
    for bad in ["NaN", "inf", "null"] {
        assert!(
            !out.split(|c: char| !c.is_alphanumeric()).any(|w| w == bad),
            "stdout holds {bad}: {out}"
        );
    }
}

/// The values of the issue that hung or printed `objective.value: null` with `feasible: true`:
/// each is refused at once, naming the key, the value and the range.
#[test]
fn a_value_no_vehicle_has_is_refused_with_its_range_and_never_hangs() {
    let cases: &[(&str, &[&str])] = &[
        ("vehicle.mu=1e-320", &["vehicle.mu = 1e-320", "mass", "kg"]),
        ("vehicle.mp=1e-310", &["vehicle.mp = 1e-310", "mass"]),
        ("vehicle.mp=1e-300", &["vehicle.mp = 1e-300", "mass"]),
        (
            "vehicle.kt=1e300",
            &["vehicle.kt = 1e300", "stiffness", "N/m"],
        ),
        ("vehicle.kt=1e308", &["vehicle.kt = 1e308", "stiffness"]),
        (
            "vehicle.ct=1e300",
            &["vehicle.ct = 1e300", "damping", "Ns/m"],
        ),
        ("design.kse=1e308", &["design.kse = 1e308", "stiffness"]),
        ("design.csp=-1", &["design.csp = -1", "damping"]),
        ("design.c_sky=1e9", &["design.c_sky = 1e9", "damping"]),
        ("vehicle.ms=0.5", &["vehicle.ms = 0.5", "from 1 to"]),
        (
            "scenario.0.speed_kmh=1e9",
            &["scenario[0].speed_kmh", "500 km/h"],
        ),
        ("scenario.0.height=1e200", &["scenario[0].height", "1e200"]),
        ("scenario.0.length=1e6", &["scenario[0].length", "1000"]),
        (
            "nonlinear.bump_stop_k=1e300",
            &["nonlinear.bump_stop_k", "1e300"],
        ),
        (
            "constraints.max_tyre_deflection=1e300",
            &["constraints.max_tyre_deflection"],
        ),
        (
            "bounds.ksp.hi=1e300",
            &["bounds.ksp.hi = 1e300", "stiffness"],
        ),
        ("bounds.csp.lo=-5", &["bounds.csp.lo = -5", "damping"]),
    ];
    for (set, needles) in cases {
        let o = simulate_with(&[set]);
        assert_bad_input(&o, needles);
    }
    // The same refusal before a run creates its folder.
    let dir = temp_dir("edges-run");
    let out = dir.join("r");
    let o = run_bounded(&[
        "run",
        "--config",
        SMOKE,
        "--out",
        out.to_str().unwrap(),
        "--set",
        "vehicle.mu=1e-320",
    ]);
    assert_bad_input(&o, &["vehicle.mu = 1e-320"]);
    assert!(!out.exists(), "a refused run leaves no folder");
}

/// The spectral wavenumber band and the ISO road's band are ranged too (`n_max = 1e300`
/// printed null).
#[test]
fn a_spectral_wavenumber_out_of_range_is_refused() {
    for (set, key) in [
        ("scenario.0.n_max=1e300", "scenario[0].n_max = 1e300"),
        ("scenario.0.n_min=1e-300", "scenario[0].n_min = 1e-300"),
    ] {
        let o = run_bounded(&["simulate", "--config", ROUGH_ROAD, "--set", set]);
        assert_bad_input(&o, &[key, "cycles/m"]);
    }
}

/// `sweep --lambda-max 1e300` printed -inf and NaN rows with exit 0.
#[test]
fn sweep_refuses_a_lambda_no_road_excites() {
    let o = run_bounded(&[
        "sweep",
        "--config",
        SMOKE,
        "--lambda-max",
        "1e300",
        "--points",
        "3",
    ]);
    assert_bad_input(&o, &["--lambda-max 1e300", "1000"]);
    let o = run_bounded(&[
        "sweep", "--config", SMOKE, "--height", "1e200", "--points", "3",
    ]);
    assert_bad_input(&o, &["--height", "10 m"]);
}

/// `frf` at frequencies whose powers overflow, and a `--sweep` value no vehicle has.
#[test]
fn frf_refuses_frequencies_and_sweep_values_out_of_range() {
    let o = run_bounded(&["frf", "--config", SMOKE, "--f-max", "1e300"]);
    assert_bad_input(&o, &["--f-max", "1e6 Hz"]);
    let dir = temp_dir("edges-frf");
    let plot = dir.join("p.svg");
    let o = run_bounded(&[
        "frf",
        "--config",
        SMOKE,
        "--plot",
        plot.to_str().unwrap(),
        "--sweep",
        "ksp=20000,1e300",
    ]);
    assert_bad_input(&o, &["--sweep", "1e300", "stiffness"]);
    assert!(!plot.exists());
}

/// `road generate` takes the band of a scenario's random road: a wavenumber out of it is
/// refused naming the flag and the range, and nothing is written.
#[test]
fn road_generate_refuses_a_band_out_of_range() {
    let dir = temp_dir("edges-road");
    let out = dir.join("r.csv");
    for (flag, v) in [
        ("--n-max", "1e300"),
        ("--n-min", "1e-300"),
        ("--n-max", "5000"),
    ] {
        let o = run_bounded(&generate_args(
            "C",
            "100",
            &[flag, v, "--out", out.to_str().unwrap()],
        ));
        assert_bad_input(&o, &[flag, "cycles/m"]);
        assert!(!out.exists(), "{flag} {v}: a file was written");
    }
}

/// A profile with elevations of +-1e150 gave J = 0 for an infeasible design: refused, naming
/// the file's line.
#[test]
fn a_profile_elevation_out_of_range_is_refused() {
    let dir = temp_dir("edges-elev");
    let mut csv = String::from("distance_m,elevation_m\n");
    for i in 0..=200 {
        let z = if i % 2 == 0 { 1e150 } else { -1e150 };
        csv.push_str(&format!("{},{z:e}\n", i as f64 * 0.1));
    }
    let p = write_file(&dir, "huge.csv", &csv);
    let cfg = write_file(
        &dir,
        "huge.toml",
        &format!(
            "[[scenario]]\nname = \"site\"\nroad = \"profile\"\nspeed_kmh = 36.0\npath = \"{}\"\nmetric = \"wk_rms\"\nlead_in = 0\n",
            p.display()
        ),
    );
    let o = run_bounded(&["simulate", "--config", cfg.to_str().unwrap()]);
    assert_bad_input(&o, &["huge.csv line 2", "elevation 1e150", "10000 m"]);
}

/// A profile whose points are 1e-100 m apart passes every range but its accelerations
/// overflow: the evaluation is not finite. `simulate` says so (exit 2, the reason) instead of
/// printing inf/NaN or `feasible: true`, in table and JSON; a run whose every design is such
/// a design writes no result.
#[test]
fn a_design_whose_evaluation_is_not_finite_is_never_printed_nor_feasible() {
    let dir = temp_dir("edges-spike");
    let p = write_file(
        &dir,
        "spike.csv",
        "x,z\n0,0\n1e-100,1e4\n2e-100,-1e4\n3e-100,0\n500,0\n",
    );
    let text = format!(
        "seed = 1\n[bounds]\nksp = {{ lo = 10000.0, hi = 40000.0, precision = 1.0 }}\n\
         [ga]\npopulation = 4\nmax_generations = 1\nvariables = [\"ksp\"]\n\
         [[scenario]]\nname = \"spike\"\nroad = \"profile\"\nspeed_kmh = 36.0\npath = \"{}\"\nmetric = \"wk_rms\"\nlead_in = 0\n",
        p.display()
    );
    let cfg = write_file(&dir, "spike.toml", &text);
    let c = cfg.to_str().unwrap();
    for fmt in ["table", "json"] {
        let o = run_bounded(&["simulate", "--config", c, "--format", fmt]);
        assert_bad_input(&o, &["not finite", "infeasible", "scenario `spike`"]);
        assert_no_non_finite(&o);
    }
    let out = dir.join("r");
    let o = run_bounded(&["run", "--config", c, "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("no design the search evaluated has a finite objective"),
        "{}",
        stderr(&o)
    );
    assert!(!out.join("result.json").exists(), "no result of NaNs");
    // Nothing a resume could finish: no checkpoint kept, and no `--resume` offered.
    assert!(!out.join("checkpoint.bin").exists());
    assert!(!stderr(&o).contains("--resume"), "{}", stderr(&o));
    // On islands, in process and on a worker process: an infinite objective is a design's
    // value, not a forged message (a worker sending one is not killed); the run refuses the
    // same way.
    for workers in ["0", "1"] {
        let out = dir.join(format!("islands-{workers}"));
        let w = format!("islands.workers={workers}");
        let mut args = vec!["run", "--config", c, "--out", path(&out), "--set", &w];
        args.extend(TWO_ISLANDS);
        let o = run_bounded(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "workers {workers}: {err}");
        assert!(
            err.contains("no design the search evaluated has a finite objective"),
            "{err}"
        );
        assert!(!err.contains("invalid"), "workers {workers}: {err}");
        assert!(!err.contains("--resume"), "workers {workers}: {err}");
        assert!(!out.join("result.json").exists());
        assert!(!out.join("checkpoint.bin").exists());
    }
}

/// `--set $'ga.population=5\nfoo=1'` set the population and dropped `foo=1` silently.
#[test]
fn a_set_with_a_line_break_is_refused() {
    for arg in ["ga.population=5\nfoo=1", "ga.population=5\r\nga.elitism=1"] {
        let o = simulate_with(&[arg]);
        assert_bad_input(&o, &["--set ga.population=5\\", "line break"]);
    }
}

/// `ga.de_f = 0`, `ga.de_cr = 1.1` and `ga.cmaes_sigma = 0` were accepted while
/// `algorithm = "ga"`.
#[test]
fn every_algorithm_setting_is_checked_whatever_the_algorithm() {
    let dir = temp_dir("edges-algo");
    for (set, key) in [
        ("ga.de_f=0", "ga.de_f = 0"),
        ("ga.de_cr=1.1", "ga.de_cr = 1.1"),
        ("ga.cmaes_sigma=0", "ga.cmaes_sigma = 0"),
        ("ga.cmaes_sigma=2", "ga.cmaes_sigma = 2"),
    ] {
        let out = dir.join(set.replace(['.', '='], "-"));
        let o = run_bounded(&[
            "run",
            "--config",
            SMOKE,
            "--out",
            out.to_str().unwrap(),
            "--set",
            "ga.algorithm=\"ga\"",
            "--set",
            set,
        ]);
        assert_bad_input(&o, &[key]);
        assert!(!out.exists());
    }
}

/// A `--set` error cited a line of the merged file ("line 96" of an 89-line file): it names
/// the `--set`, and an error in the file names the file's own line.
#[test]
fn set_errors_cite_the_set_or_the_users_line() {
    let o = simulate_with(&["design.ksp=\"abc\""]);
    assert_bad_input(&o, &["--set design.ksp=\"abc\"", "design.ksp"]);
    assert!(!stderr(&o).contains("line "), "{}", stderr(&o));
    let o = simulate_with(&["scenario.0.speed_kmh=\"fast\""]);
    assert_bad_input(&o, &["--set scenario.0.speed_kmh=\"fast\""]);
    let o = simulate_with(&["design.foo=1"]);
    assert_bad_input(&o, &["--set design.foo=1", "unknown field"]);
    // The file's own mistake, with an unrelated --set: the file's line, not the merged one.
    let dir = temp_dir("edges-line");
    let smoke = std::fs::read_to_string(Path::new(SMOKE))
        .or_else(|_| std::fs::read_to_string(crate::harness::root().join(SMOKE)))
        .unwrap();
    let text = smoke.replace("cse = 1500.0", "cse = \"soft\"");
    let line = text
        .lines()
        .position(|l| l.contains("cse = \"soft\""))
        .unwrap()
        + 1;
    let cfg = write_file(&dir, "bad.toml", &text);
    let o = run_bounded(&[
        "simulate",
        "--config",
        cfg.to_str().unwrap(),
        "--set",
        "design.ksp=30000",
    ]);
    assert_bad_input(&o, &[&format!("line {line} (`cse = \"soft\"`)")]);
}

/// The default lead-in of a profile road: long enough for the slowest mode of the config's
/// design to decay to 1%, so the start transient no longer dominates; `lead_in = 0` still
/// starts the record at the profile's first point. On a sine profile (2 m waves at 10 m/s, five
/// periods a window) the steady response is the same whatever stretch the record covers, so
/// the default must give what a 20 s lead-in gives, and no lead-in the transient.
#[test]
fn a_profile_road_gets_a_lead_in_by_default() {
    let dir = temp_dir("edges-lead");
    let mut csv = String::from("distance_m,elevation_m\n");
    for i in 0..=15000 {
        let x = i as f64 * 0.02;
        csv.push_str(&format!(
            "{x:.2},{:.9}\n",
            0.01 * (2.0 * std::f64::consts::PI * x / 2.0).sin()
        ));
    }
    let prof = write_file(&dir, "sine.csv", &csv);
    let text = |p: &Path, lead: &str| {
        format!(
            "[[scenario]]\nname = \"site\"\nroad = \"profile\"\nspeed_kmh = 36.0\npath = \"{}\"\nmetric = \"wk_rms\"\n{lead}",
            p.display()
        )
    };
    let metrics = |name: &str, lead: &str| {
        let cfg = write_file(&dir, name, &text(&prof, lead));
        let doc = simulate_json(&cfg);
        let m = &doc["scenarios"][0]["metrics"];
        (
            m["wk_rms"].as_f64().unwrap(),
            m["max_suspension_travel"].as_f64().unwrap(),
        )
    };
    let default = metrics("default.toml", "");
    let zero = metrics("zero.toml", "lead_in = 0\n");
    let long = metrics("long.toml", "lead_in = 20\n");
    let close = |a: f64, b: f64, tol: f64| (a - b).abs() <= tol * b;
    assert!(
        close(default.0, long.0, 0.01) && close(default.1, long.1, 0.05),
        "default {default:?} long {long:?}"
    );
    assert!(
        zero.0 > 1.1 * long.0 && zero.1 > 2.0 * long.1,
        "zero {zero:?} long {long:?}: the transient should show without a lead-in"
    );
    // The length check covers the default lead-in and says how to do without it.
    let short = write_file(
        &dir,
        "short.csv",
        &csv.lines().take(602).collect::<Vec<_>>().join("\n"),
    );
    let cfg = write_file(&dir, "short.toml", &text(&short, ""));
    let o = run(&["simulate", "--config", cfg.to_str().unwrap()]);
    assert_bad_input(&o, &["scenario[0].path", "default lead-in", "lead_in = 0"]);
    let cfg = write_file(&dir, "short0.toml", &text(&short, "lead_in = 0\n"));
    let o = run(&["simulate", "--config", cfg.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
}
