//! Results one can act on: `simulate --result DIR` (a finished run's best design on its own
//! config), every run folder's `best.toml`, the best design `study` names at its end, and the
//! figures of the best design a run writes into its folder.

use crate::harness::{
    assert_bad_input, assert_exit, island_cmd, path, read, read_json, ridega, run_json, run_ok,
    stderr, stdout, temp_dir, write_file, ROUGH_ROAD, SMALL, SMOKE,
};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// A short GA run of the smoke config.
const GA: &[&str] = &[
    "--set",
    "ga.population=16",
    "--set",
    "ga.max_generations=6",
    "--set",
    "ga.window=0",
];

const FIG6: &str = "fig6-seat-acceleration.svg";
const FIG8: &str = "fig8-transmissibility.svg";

/// `ridega run --quiet --config <config> --out <out>` and `args`, which must succeed.
fn ga_run(config: &str, out: &Path, args: &[&str], threads: &str) {
    let o = ridega()
        .args(["run", "--quiet", "--config", config, "--out"])
        .arg(out)
        .args(args)
        .env("RAYON_NUM_THREADS", threads)
        .output()
        .expect("ridega runs");
    assert!(o.status.success(), "{}", stderr(&o));
}

/// An in-process island run of the paper-islands case (4 islands, 20 generations) into `out`.
fn island_run(out: &Path) {
    let o = island_cmd(out, SMALL)
        .args(["--set", "islands.workers=0"])
        .output()
        .expect("ridega runs");
    assert!(o.status.success(), "{}", stderr(&o));
}

/// `simulate --format json` with `args`, parsed.
fn simulate(args: &[&str]) -> Value {
    let mut a = vec!["simulate", "--format", "json"];
    a.extend_from_slice(args);
    run_json(&a)
}

/// Asserts that an evaluation `simulate` printed is the run's best of `result.json`, number for
/// number: the objective's parts, every scenario's metrics, the exposure, feasibility and the
/// model parameters.
fn assert_is_best(ev: &Value, result: &Value, what: &str) {
    let best = &result["best"];
    assert!(best["objective"]["value"].as_f64().is_some(), "{result}");
    for (printed, stored) in [
        ("objective", "objective"),
        ("scenarios", "scenarios"),
        ("exposure", "exposure"),
        ("feasible", "feasible"),
        ("design", "params"),
    ] {
        assert_eq!(ev[printed], best[stored], "{what}: {printed}");
    }
}

/// `simulate --result DIR` and `simulate --config DIR/best.toml` both print the run's best.
fn assert_acts_on(dir: &Path, what: &str) {
    let result = read_json(&dir.join("result.json"));
    let ev = simulate(&["--result", path(dir)]);
    assert_is_best(&ev, &result, &format!("{what}: --result"));
    assert_eq!(ev["config_hash"], result["config_hash"], "{what}");
    let best_toml = dir.join("best.toml");
    let ev = simulate(&["--config", path(&best_toml)]);
    assert_is_best(&ev, &result, &format!("{what}: best.toml"));
}

#[test]
fn simulate_result_and_best_toml_give_a_ga_run_s_best_bit_for_bit() {
    let d = temp_dir("act-ga");
    let out = d.join("r");
    ga_run(SMOKE, &out, GA, "2");
    assert_acts_on(&out, "GA run");
    // The table is the one `simulate --config` prints, of the run's own config.
    let table = run_ok(&["simulate", "--result", path(&out)]);
    let cfg_table = run_ok(&["simulate", "--config", path(&out.join("best.toml"))]);
    let hash = read_json(&out.join("result.json"))["config_hash"]
        .as_str()
        .expect("hash")
        .to_string();
    assert!(table.contains(&format!("config hash {hash}")), "{table}");
    let body = |t: &str| {
        t.lines()
            .filter(|l| !l.starts_with("config hash"))
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(body(&table), body(&cfg_table));
    // --trace and --plot as for a config; the plot is the run folder's Fig. 6, byte for byte.
    let (trace, plot) = (d.join("t.csv"), d.join("p.svg"));
    let o = ridega()
        .args([
            "simulate",
            "--result",
            path(&out),
            "--trace",
            path(&trace),
            "--plot",
            path(&plot),
        ])
        .output()
        .expect("ridega runs");
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(read(&trace).starts_with("scenario,t,q,z1,z2,z3,seat_acc\nbump-27,"));
    assert_eq!(
        read(&plot),
        read(&out.join(FIG6)),
        "simulate --plot is the run's Fig. 6"
    );
}

#[test]
fn simulate_result_and_best_toml_give_an_island_run_s_best_bit_for_bit() {
    let d = temp_dir("act-isl");
    let out = d.join("r");
    island_run(&out);
    assert!(read_json(&out.join("result.json"))["islands"].is_array());
    assert_acts_on(&out, "island run");
}

#[test]
fn best_toml_is_the_folder_s_config_with_the_best_design_masses_included() {
    let d = temp_dir("act-toml");
    let out = d.join("r");
    let mut args = GA.to_vec();
    args.extend([
        "--set",
        "ga.variables=[\"ksp\",\"csp\",\"kse\",\"cse\",\"ms\"]",
        "--set",
        "bounds.ms={lo=200.0,hi=300.0,precision=0.5}",
    ]);
    ga_run(SMOKE, &out, &args, "1");
    let result = read_json(&out.join("result.json"));
    let table = |name: &str| -> toml::Table { read(&out.join(name)).parse().expect(name) };
    let (mut best, mut config) = (table("best.toml"), table("config.toml"));
    let design = best.remove("design").expect("[design]");
    config.remove("design");
    assert_eq!(best, config, "best.toml is config.toml but for [design]");
    for (name, v) in result["best"]["design"].as_object().expect("best.design") {
        assert_eq!(design[name].as_float(), v.as_f64(), "design.{name}");
    }
    assert_eq!(design.as_table().expect("table").len(), 6, "{design}");
    assert!(
        design.get("ms").is_some() && design.get("mp").is_none(),
        "{design}"
    );
    assert_acts_on(&out, "ms as a design variable");
    // A resumed run writes the same best.toml and figures as one never stopped.
    let resumed = d.join("resumed");
    let o = crate::harness::with_faults(
        ridega()
            .args(["run", "--quiet", "--config", SMOKE, "--out"])
            .arg(&resumed)
            .args(&args)
            .env("RIDEGA_FAULT_SIGNAL_AT_STEP", "2:TERM"),
    )
    .output()
    .expect("ridega runs");
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    assert!(
        !resumed.join("best.toml").exists(),
        "an unfinished run has no best.toml"
    );
    let o = ridega()
        .args(["run", "--quiet", "--resume"])
        .arg(&resumed)
        .output()
        .expect("ridega runs");
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["result.json", "best.toml", FIG6, FIG8] {
        assert_eq!(
            read(&resumed.join(f)),
            read(&out.join(f)),
            "{f} after --resume"
        );
    }
}

/// A copy of the run folder `from` as `to`, with `edit` applied.
fn damaged(from: &Path, to: PathBuf, edit: impl FnOnce(&Path)) -> PathBuf {
    std::fs::create_dir_all(&to).expect("folder");
    for e in std::fs::read_dir(from).expect("list") {
        let p = e.expect("entry").path();
        if p.is_file() {
            std::fs::copy(&p, to.join(p.file_name().expect("name"))).expect("copy");
        }
    }
    edit(&to);
    to
}

#[test]
fn simulate_result_refuses_a_folder_that_is_not_a_finished_run() {
    let d = temp_dir("act-bad");
    let out = d.join("r");
    ga_run(SMOKE, &out, GA, "2");
    let bad = |dir: &Path, needles: &[&str]| {
        let o = ridega()
            .args(["simulate", "--result"])
            .arg(dir)
            .output()
            .expect("ridega runs");
        assert_bad_input(&o, needles);
    };
    bad(
        &d.join("missing"),
        &["--result", "missing", "no such folder"],
    );
    bad(&out.join("result.json"), &["--result", "is not a folder"]);
    let unfinished = damaged(&out, d.join("unfinished"), |p| {
        std::fs::remove_file(p.join("result.json")).expect("rm")
    });
    bad(
        &unfinished,
        &[
            "--result",
            "unfinished",
            "no result.json",
            "not a finished run",
        ],
    );
    let corrupt = damaged(&out, d.join("corrupt"), |p| {
        std::fs::write(p.join("result.json"), "{\"best\": 1").expect("write")
    });
    bad(&corrupt, &["corrupt/result.json", "not a run's result"]);
    let foreign = damaged(&out, d.join("foreign"), |p| {
        let text = read(&p.join("config.toml")).replacen("seed = 1\n", "seed = 2\n", 1);
        std::fs::write(p.join("config.toml"), text).expect("write")
    });
    bad(
        &foreign,
        &[
            "foreign/config.toml",
            "config_hash",
            "not this run's config",
        ],
    );
    let no_config = damaged(&out, d.join("no-config"), |p| {
        std::fs::remove_file(p.join("config.toml")).expect("rm")
    });
    bad(
        &no_config,
        &["--result", "no-config/config.toml", "cannot read"],
    );
    // --result takes the design and config as the run has them: no --config, no --set.
    for extra in [&["--config", SMOKE][..], &["--set", "design.ksp=20000"]] {
        let o = ridega()
            .args(["simulate", "--result", path(&out)])
            .args(extra)
            .output()
            .expect("ridega runs");
        // A usage error as clap reports it: one line and the `--help` hint.
        let err = assert_exit(&o, 2, &["--result", extra[0], "cannot be used with"]);
        assert!(
            err.starts_with("ridega: error: ") && o.stdout.is_empty(),
            "{err}"
        );
    }
}

/// The runs' (k, feasible, objective) of a study folder, from their result.json files.
fn runs_of(dir: &Path, runs: usize) -> Vec<(usize, bool, f64)> {
    (1..=runs)
        .map(|k| {
            let r = read_json(&dir.join(format!("runs/{k}/result.json")));
            let b = &r["best"];
            (
                k,
                b["feasible"].as_bool().expect("feasible"),
                b["objective"]["value"].as_f64().expect("value"),
            )
        })
        .collect()
}

/// The `best: run K` line of a study's output: K.
fn best_run_of(out: &str) -> usize {
    let line = out
        .lines()
        .find(|l| l.starts_with("best: run "))
        .unwrap_or_else(|| panic!("no best line: {out}"));
    line["best: run ".len()..]
        .split(' ')
        .next()
        .and_then(|k| k.parse().ok())
        .unwrap_or_else(|| panic!("{line}"))
}

#[test]
fn study_ends_with_its_best_design_and_the_best_toml_to_simulate_it() {
    let d = temp_dir("act-study");
    let dir = d.join("s");
    let study = || {
        ridega()
            .args([
                "study", "--config", SMOKE, "--runs", "4", "--seed", "5", "-j", "2", "--out",
            ])
            .arg(&dir)
            .args(GA)
            .output()
            .expect("ridega runs")
    };
    let o = study();
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let runs = runs_of(&dir, 4);
    let want = runs
        .iter()
        .copied()
        .min_by(|a, b| {
            (!a.1)
                .cmp(&!b.1)
                .then(a.2.total_cmp(&b.2))
                .then(a.0.cmp(&b.0))
        })
        .expect("runs");
    let k = best_run_of(&text);
    assert_eq!(k, want.0, "{runs:?}\n{text}");
    let run = dir.join("runs").join(k.to_string());
    let result = read_json(&run.join("result.json"));
    let seed = result["seed"].as_u64().expect("seed");
    let line = text
        .lines()
        .find(|l| l.starts_with("best: run "))
        .expect("line");
    assert!(
        line.contains(&format!("(seed {seed}, {})", run.display())),
        "{line}"
    );
    assert!(
        line.ends_with(if want.1 { ", feasible" } else { ", infeasible" }),
        "{line}"
    );
    for v in ["ksp ", " csp ", " kse ", " cse ", ", J "] {
        assert!(line.contains(v), "{line}");
    }
    let best_toml = run.join("best.toml");
    let hint = format!(
        "simulate it: ridega simulate --config {}",
        best_toml.display()
    );
    assert!(text.contains(&hint), "{text}");
    // The study's runs are run folders like any other.
    assert_acts_on(&run, "a study's run");
    // Started again with every run finished, and merged: the same line.
    let o = study();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(best_run_of(&stdout(&o)), k);
    assert!(stdout(&o).contains(&hint));
    let merged = run_ok(&["study", "--merge", "--out", path(&dir)]);
    assert_eq!(best_run_of(&merged), k, "{merged}");
    assert!(merged.contains(&hint), "{merged}");
}

#[test]
fn the_help_names_the_new_flags() {
    let sim = run_ok(&["simulate", "--help"]);
    assert!(sim.contains("--result <DIR>"), "{sim}");
    let run = run_ok(&["run", "--help"]);
    for flag in ["--figures", "--no-figures"] {
        assert!(run.contains(flag), "{run}");
    }
}

/// Asserts `svg` is one SVG document with drawn lines.
fn assert_svg(svg: &str, what: &str) {
    assert!(
        svg.starts_with("<svg"),
        "{what}: {}",
        &svg[..svg.len().min(80)]
    );
    assert!(svg.trim_end().ends_with("</svg>"), "{what}");
    assert!(
        svg.contains("<polyline") || svg.contains("<path"),
        "{what}: no line"
    );
    assert_eq!(svg.matches("<svg").count(), 1, "{what}");
}

#[test]
fn a_run_writes_the_seed_s_figures_of_its_best_design_the_same_bytes_every_time() {
    let d = temp_dir("act-fig");
    let (a, b) = (d.join("a"), d.join("b"));
    ga_run(SMOKE, &a, GA, "1");
    ga_run(SMOKE, &b, &[GA, &["--figures"]].concat(), "2");
    for f in [FIG6, FIG8] {
        let svg = read(&a.join(f));
        assert_svg(&svg, f);
        assert_eq!(svg, read(&b.join(f)), "{f}: 1 thread vs 2");
    }
    assert!(
        read(&a.join(FIG6)).contains("bump-27"),
        "the scenario's line"
    );
    // Fig. 8 is `frf --plot` of the best design (the same chart and sweep).
    let frf = d.join("frf.svg");
    run_ok(&[
        "frf",
        "--config",
        path(&a.join("best.toml")),
        "--plot",
        path(&frf),
    ]);
    assert_eq!(read(&frf), read(&a.join(FIG8)), "frf --plot of best.toml");
    // Another seed's best design draws other figures.
    let c = d.join("c");
    ga_run(SMOKE, &c, &[GA, &["--seed", "9"]].concat(), "2");
    assert_ne!(read(&c.join(FIG8)), read(&a.join(FIG8)));
}

#[test]
fn no_figures_skips_them_and_a_spectral_config_has_fig8_only() {
    let d = temp_dir("act-nofig");
    let out = d.join("n");
    ga_run(
        SMOKE,
        &out,
        &[GA, &["--figures", "--no-figures"]].concat(),
        "2",
    );
    assert!(out.join("best.toml").is_file());
    assert!(!out.join(FIG6).exists() && !out.join(FIG8).exists());
    let spectral = d.join("s");
    ga_run(ROUGH_ROAD, &spectral, crate::study::TINY, "2");
    assert!(
        !spectral.join(FIG6).exists(),
        "no time-domain scenario, no Fig. 6"
    );
    assert_svg(&read(&spectral.join(FIG8)), FIG8);
    let plot = write_file(&d, "x.svg", "");
    let o = ridega()
        .args([
            "simulate",
            "--result",
            path(&spectral),
            "--plot",
            path(&plot),
        ])
        .output()
        .expect("ridega runs");
    assert_bad_input(&o, &["--plot", "no time-domain scenario"]);
}
