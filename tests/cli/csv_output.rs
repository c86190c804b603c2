//! Every CSV the command line writes is RFC 4180: a strict reader (every record with the
//! header's field count) reads it back, and a scenario name holding a comma or a double quote
//! comes back as written. Duplicate scenario names are refused at load.

use crate::harness::{
    assert_bad_input, generate_args, path, root, run, run_ok, temp_dir, write_file, PAPER, SMOKE,
};
use std::path::{Path, PathBuf};

const COMMA: &str = "bump, 27 km/h";
const QUOTE: &str = "bump \"40\"";

/// configs/smoke.toml with two scenarios, one named with a comma and one with a double quote
/// (and, with `islands`, an [islands] table of 2 in-process islands).
fn config(dir: &Path, islands: bool) -> PathBuf {
    let smoke = std::fs::read_to_string(root().join(SMOKE)).expect("smoke.toml");
    let named = "name = \"bump-27\"";
    assert!(
        smoke.contains(named),
        "smoke.toml names its scenario bump-27"
    );
    let mut text = smoke.replace(named, "name = \"bump, 27 km/h\"");
    text.push_str(
        "\n[[scenario]]\nname = 'bump \"40\"'\nroad = \"bump\"\nspeed_kmh = 40.0\nmetric = \"accel_ratio\"\n",
    );
    if islands {
        text.push_str("\n[islands]\ncount = 2\nworkers = 0\ninterval = 5\nmigrants = 2\n");
    }
    write_file(dir, "names.toml", &text)
}

/// Reads CSV text with a strict reader (`#` lines are comments); returns the header and records.
fn read_strict(what: &str, bytes: &[u8]) -> (csv::StringRecord, Vec<csv::StringRecord>) {
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(false)
        .comment(Some(b'#'))
        .from_reader(bytes);
    let header = rdr
        .headers()
        .unwrap_or_else(|e| panic!("{what}: header: {e}"))
        .clone();
    assert!(header.len() >= 2, "{what}: header {header:?}");
    let records: Vec<csv::StringRecord> = rdr
        .records()
        .map(|r| r.unwrap_or_else(|e| panic!("{what}: {e}")))
        .collect();
    assert!(!records.is_empty(), "{what}: no records");
    for r in &records {
        assert_eq!(r.len(), header.len(), "{what}: {r:?} under {header:?}");
    }
    (header, records)
}

fn read_file(p: &Path) -> (csv::StringRecord, Vec<csv::StringRecord>) {
    let bytes = std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    read_strict(&p.display().to_string(), &bytes)
}

/// Every *.csv under `dir`, read strictly; returns how many there were.
fn read_every_csv(dir: &Path) -> usize {
    let mut n = 0;
    for e in std::fs::read_dir(dir).expect("read dir") {
        let p = e.expect("entry").path();
        if p.is_dir() {
            n += read_every_csv(&p);
        } else if p.extension().is_some_and(|x| x == "csv") {
            read_file(&p);
            n += 1;
        }
    }
    n
}

/// A column's index by name.
fn col(header: &csv::StringRecord, name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name:?} in {header:?}"))
}

/// `run` of [`config`] (quiet) into `<dir>/out`; returns that folder.
fn run_names(dir: &Path, islands: bool) -> PathBuf {
    let cfg = config(dir, islands);
    let out = dir.join("out");
    run_ok(&[
        "run",
        "--config",
        path(&cfg),
        "--out",
        path(&out),
        "--quiet",
    ]);
    out
}

fn result_names(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("result.json")).expect("result.json");
    let v: serde_json::Value = serde_json::from_str(&text).expect("result.json is JSON");
    v["best"]["scenarios"]
        .as_array()
        .expect("best.scenarios")
        .iter()
        .map(|s| s["name"].as_str().expect("name").to_string())
        .collect()
}

#[test]
fn run_csv_files_parse_strictly_with_names_holding_commas_and_quotes() {
    let dir = temp_dir("csv-run");
    let out = run_names(&dir, false);
    assert_eq!(result_names(&out), [COMMA, QUOTE]);
    assert_eq!(read_every_csv(&out), 1);
    let (h, recs) = read_file(&out.join("generations.csv"));
    assert_eq!(h.len(), 8 + 4, "{h:?}");
    assert_eq!(&h[0], "generation");
    assert_eq!(recs.len(), 11, "generations 0 to 10");
}

#[test]
fn study_summary_has_one_column_per_scenario_name() {
    let dir = temp_dir("csv-study");
    let cfg = config(&dir, false);
    let out = dir.join("study");
    let (cfg, out_s) = (path(&cfg), path(&out));
    run_ok(&[
        "study", "--config", cfg, "--runs", "2", "--out", out_s, "--quiet",
    ]);
    // summary.csv, convergence.csv and each run's generations.csv.
    assert_eq!(read_every_csv(&out), 4);
    let (h, recs) = read_file(&out.join("summary.csv"));
    assert_eq!(recs.len(), 2);
    let peak_comma = col(&h, &format!("peak_seat_accel_{COMMA}"));
    let peak_quote = col(&h, &format!("peak_seat_accel_{QUOTE}"));
    assert_ne!(peak_comma, peak_quote);
    for r in &recs {
        let a: f64 = r[peak_comma].parse().expect("a number");
        let b: f64 = r[peak_quote].parse().expect("a number");
        assert!(a.is_finite() && b.is_finite() && a != b, "{r:?}");
    }
    assert_eq!(&h[h.len() - 1], "stop_reason");
    let (h, recs) = read_file(&out.join("convergence.csv"));
    assert_eq!(&h[0], "run");
    assert_eq!(recs.len(), 2 * 11);
}

#[test]
fn island_run_csv_files_parse_strictly() {
    let dir = temp_dir("csv-islands");
    let out = run_names(&dir, true);
    assert_eq!(result_names(&out), [COMMA, QUOTE]);
    assert_eq!(read_every_csv(&out), 3);
    for (file, first) in [("epochs.csv", "epoch"), ("migrations.csv", "epoch")] {
        let (h, _) = read_file(&out.join(file));
        assert_eq!(&h[0], first, "{file}");
    }
}

#[test]
fn simulate_trace_round_trips_scenario_names() {
    let dir = temp_dir("csv-trace");
    let cfg = config(&dir, false);
    let trace = dir.join("trace.csv");
    run_ok(&["simulate", "--config", path(&cfg), "--trace", path(&trace)]);
    let (h, recs) = read_file(&trace);
    assert_eq!(
        h.iter().collect::<Vec<_>>(),
        ["scenario", "t", "q", "z1", "z2", "z3", "seat_acc"]
    );
    let names: std::collections::BTreeSet<&str> = recs.iter().map(|r| r.get(0).unwrap()).collect();
    assert_eq!(names, [COMMA, QUOTE].into_iter().collect());
    // 0.5 s at 5e-4 s: 1001 steps per scenario.
    assert_eq!(recs.iter().filter(|r| &r[0] == COMMA).count(), 1001);
    for r in &recs {
        for v in r.iter().skip(1) {
            v.parse::<f64>().expect("a number");
        }
    }
    // The quoted fields as RFC 4180 writes them.
    let text = std::fs::read_to_string(&trace).expect("trace");
    assert!(
        text.contains("\n\"bump, 27 km/h\",0e0,"),
        "{}",
        &text[..200]
    );
    assert!(text.contains("\n\"bump \"\"40\"\"\",0e0,"));
}

#[test]
fn frf_sweep_and_road_csv_parse_strictly() {
    let frf = run_ok(&["frf", "--config", SMOKE, "--points", "20"]);
    let (h, recs) = read_strict("frf", frf.as_bytes());
    assert_eq!(&h[0], "f_hz");
    assert_eq!(h.len(), 7);
    assert_eq!(recs.len(), 20);

    let sweep = run_ok(&["sweep", "--config", SMOKE, "--points", "3"]);
    let (h, recs) = read_strict("sweep", sweep.as_bytes());
    assert_eq!(&h[0], "lambda");
    assert_eq!(h.len(), 10);
    assert_eq!(recs.len(), 3);

    let road = run_ok(&["road", "generate", "--class", "C", "--length", "10"]);
    let (h, recs) = read_strict("road", road.as_bytes());
    assert_eq!(h.iter().collect::<Vec<_>>(), ["distance_m", "elevation_m"]);
    assert_eq!(recs.len(), 201);

    let dir = temp_dir("csv-road");
    let p = dir.join("road.csv");
    run_ok(&generate_args("C", "10", &["--out", path(&p)]));
    assert_eq!(std::fs::read_to_string(&p).expect("road.csv"), road);
}

#[test]
fn duplicate_scenario_names_are_refused_before_anything_is_written() {
    let dir = temp_dir("csv-dup");
    let smoke = std::fs::read_to_string(root().join(SMOKE)).expect("smoke.toml");
    // An explicit duplicate, and a name equal to another scenario's default (<road>-<speed>).
    let explicit =
        format!("{smoke}\n[[scenario]]\nname = \"bump-27\"\nroad = \"bump\"\nspeed_kmh = 40.0\n");
    let defaulted = format!("{smoke}\n[[scenario]]\nroad = \"bump\"\nspeed_kmh = 27.0\n");
    for (tag, text) in [("explicit", explicit), ("defaulted", defaulted)] {
        let cfg = write_file(&dir, &format!("{tag}.toml"), &text);
        let cfg = path(&cfg);
        let out = dir.join(format!("{tag}-out"));
        let o = run(&["run", "--config", cfg, "--out", path(&out)]);
        assert_bad_input(&o, &["scenario[1].name", "\"bump-27\"", "scenario[0]"]);
        assert!(!out.exists(), "{tag}: {} was created", out.display());
        let study = dir.join(format!("{tag}-study"));
        let o = run(&[
            "study",
            "--config",
            cfg,
            "--runs",
            "2",
            "--out",
            path(&study),
        ]);
        assert_bad_input(&o, &["scenario[1].name", "\"bump-27\""]);
        assert!(!study.exists(), "{tag}: {} was created", study.display());
        let trace = dir.join(format!("{tag}-trace.csv"));
        let o = run(&["simulate", "--config", cfg, "--trace", path(&trace)]);
        assert_bad_input(&o, &["scenario[1].name", "\"bump-27\""]);
        assert!(!trace.exists());
    }
    // Through --set too.
    let o = run(&[
        "simulate",
        "--config",
        PAPER,
        "--set",
        "scenario.1.name=bump-27",
    ]);
    assert_bad_input(&o, &["scenario[1].name", "\"bump-27\""]);
}
