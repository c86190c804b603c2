//! `ridega study` and `ridega compare`, and the figures: files, resumability, scale, statistics.

use crate::harness::{assert_bad_input, read, ridega, stderr, stdout, temp_dir, PAPER, SMOKE};
use std::path::Path;

/// Tiny runs of the smoke config: a few milliseconds each.
pub const TINY: &[&str] = &[
    "--set",
    "ga.population=8",
    "--set",
    "ga.max_generations=4",
    "--set",
    "ga.window=0",
];

/// `ridega study` of the smoke config's tiny runs into `out`.
pub fn study(
    out: &Path,
    runs: usize,
    seed: u64,
    extra: &[&str],
    env: &[(&str, &str)],
) -> std::process::Output {
    let mut c = ridega();
    c.args([
        "study",
        "--config",
        SMOKE,
        "--quiet",
        "--runs",
        &runs.to_string(),
        "--seed",
        &seed.to_string(),
        "--out",
    ])
    .arg(out)
    .args(TINY)
    .args(extra);
    for (k, v) in env {
        c.env(k, v);
    }
    crate::harness::with_faults(&c)
        .output()
        .expect("ridega runs")
}

const SUMMARY_FILES: [&str; 7] = [
    "summary.csv",
    "summary.json",
    "table.md",
    "convergence.csv",
    "convergence.svg",
    "study.json",
    "config.toml",
];

#[test]
fn study_writes_every_summary_file_in_the_seeds_layout() {
    let d = temp_dir("study-files");
    let out = d.join("s");
    let o = study(&out, 4, 10, &[], &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in SUMMARY_FILES {
        assert!(out.join(f).is_file(), "{f}");
    }
    for k in 1..=4 {
        assert!(out.join(format!("runs/{k}/result.json")).is_file());
    }
    let info: serde_json::Value =
        serde_json::from_str(&read(&out.join("study.json"))).expect("json");
    assert_eq!(info["seeds"], serde_json::json!([10, 11, 12, 13]));
    let csv = read(&out.join("summary.csv"));
    let mut lines = csv.lines();
    let header = lines.next().expect("header");
    assert_eq!(
        header,
        "run,seed,ksp,csp,kse,cse,objective,raw,exposure_weight,penalty,peak_seat_accel_bump-27,generations,evaluations,feasible,stop_reason"
    );
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    assert_eq!(rows.len(), 4);
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r[0], (i + 1).to_string());
        assert_eq!(r[1], (10 + i).to_string());
        // Each row is the run's own result.json.
        let res: serde_json::Value =
            serde_json::from_str(&read(&out.join(format!("runs/{}/result.json", i + 1))))
                .expect("json");
        assert_eq!(
            r[6].parse::<f64>().ok(),
            res["best"]["objective"]["value"].as_f64()
        );
        assert_eq!(r[14], "max-generations");
    }
    let j: Vec<f64> = rows
        .iter()
        .map(|r| r[6].parse().expect("objective"))
        .collect();
    let best = (0..4).min_by(|&a, &b| j[a].total_cmp(&j[b])).expect("best") + 1;
    let table = read(&out.join("table.md"));
    for row in [
        "msp (kg)",
        "kt (N/m)",
        "ct (Ns/m)",
        "ksp (N/m)",
        "csp (Ns/m)",
        "kse (N/m)",
        "cse (Ns/m)",
        "max \\|z3''\\| bump-27",
        "objective J",
    ] {
        assert!(table.contains(row), "table.md lacks {row}:\n{table}");
    }
    assert!(table.contains(&format!("**Run {best}** (best)")), "{table}");
    assert!(table
        .lines()
        .next()
        .expect("header")
        .ends_with("| mean | std |"));
    let summary: serde_json::Value =
        serde_json::from_str(&read(&out.join("summary.json"))).expect("json");
    assert_eq!(summary["best_run"]["run"], best);
    let mean = j.iter().sum::<f64>() / 4.0;
    assert!(
        (summary["fields"]["objective"]["mean"]
            .as_f64()
            .expect("mean")
            - mean)
            .abs()
            <= 1e-12 * mean
    );
    let conv = read(&out.join("convergence.csv"));
    assert_eq!(
        conv.lines().next(),
        Some("run,seed,generation,evaluations,mean,best_so_far")
    );
    assert_eq!(conv.lines().count(), 1 + 4 * 5);
    let svg = read(&out.join("convergence.svg"));
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
}

#[test]
fn study_resumes_after_an_abrupt_stop_and_ends_with_the_same_files() {
    let d = temp_dir("study-resume");
    let whole = d.join("whole");
    let o = study(&whole, 6, 3, &["--jobs", "2"], &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let cut = d.join("cut");
    let o = study(
        &cut,
        6,
        3,
        &["--jobs", "2"],
        &[("RIDEGA_FAULT_STUDY_STOP_AFTER", "2")],
    );
    assert_eq!(o.status.code(), Some(137), "{}", stderr(&o));
    assert!(
        !cut.join("summary.csv").exists(),
        "an interrupted study has no summary yet"
    );
    // A run that left a broken result behind is redone, not trusted.
    std::fs::create_dir_all(cut.join("runs/5")).expect("mkdir");
    std::fs::write(cut.join("runs/5/result.json"), "{ not json").expect("write");
    let o = study(&cut, 6, 3, &["--jobs", "1"], &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in SUMMARY_FILES {
        assert_eq!(read(&whole.join(f)), read(&cut.join(f)), "{f}");
    }
    for k in 1..=6 {
        let f = format!("runs/{k}/result.json");
        assert_eq!(read(&whole.join(&f)), read(&cut.join(&f)), "{f}");
    }
}

#[test]
fn study_refuses_a_folder_holding_another_study() {
    let d = temp_dir("study-other");
    let out = d.join("s");
    assert!(study(&out, 2, 1, &[], &[]).status.success());
    let o = study(&out, 3, 1, &[], &[]);
    assert_bad_input(&o, &["--out", "other arguments"]);
    let o = study(&d.join("x"), 0, 1, &[], &[]);
    assert_bad_input(&o, &["--runs 0"]);
}

/// Scale: summaries stay correct for many runs (1000 tiny ones).
#[test]
fn slow_study_of_a_thousand_tiny_runs_has_correct_summaries() {
    let d = temp_dir("study-scale");
    let out = d.join("s");
    let o = study(
        &out,
        1000,
        1,
        &[
            "--set",
            "ga.population=4",
            "--set",
            "ga.max_generations=1",
            "--set",
            "simulation.dt=1e-3",
            "--set",
            "simulation.window=0.1",
        ],
        &[],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = read(&out.join("summary.csv"));
    let j: Vec<f64> = csv
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .nth(6)
                .expect("objective")
                .parse()
                .expect("number")
        })
        .collect();
    assert_eq!(j.len(), 1000);
    let seeds: Vec<u64> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).expect("seed").parse().expect("seed"))
        .collect();
    assert_eq!(seeds, (1..=1000).collect::<Vec<u64>>());
    let summary: serde_json::Value =
        serde_json::from_str(&read(&out.join("summary.json"))).expect("json");
    let f = &summary["fields"]["objective"];
    let mut sorted = j.clone();
    sorted.sort_by(f64::total_cmp);
    assert_eq!(f["min"].as_f64(), Some(sorted[0]));
    assert_eq!(f["max"].as_f64(), Some(sorted[999]));
    assert_eq!(
        f["median"].as_f64(),
        Some((sorted[499] + sorted[500]) / 2.0)
    );
    let mean = j.iter().sum::<f64>() / 1000.0;
    assert!((f["mean"].as_f64().expect("mean") - mean).abs() < 1e-12 * mean);
    assert_eq!(summary["runs"], 1000);
    let table = read(&out.join("table.md"));
    assert_eq!(
        table
            .lines()
            .next()
            .expect("header")
            .matches("Run ")
            .count(),
        1000
    );
}

#[test]
fn compare_reports_statistics_that_match_the_studies() {
    let d = temp_dir("compare");
    let a = d.join("a");
    let b = d.join("b");
    assert!(study(&a, 5, 1, &[], &[]).status.success());
    assert!(study(&b, 5, 1, &["--set", "ga.mutation_rate=0.2"], &[])
        .status
        .success());
    let o = ridega()
        .arg("compare")
        .arg(&a)
        .arg(&b)
        .args(["--format", "json"])
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", stderr(&o));
    let doc: serde_json::Value = serde_json::from_str(&stdout(&o)).expect("json");
    let finals = |dir: &Path| -> Vec<f64> {
        read(&dir.join("summary.csv"))
            .lines()
            .skip(1)
            .map(|l| l.split(',').nth(6).expect("J").parse().expect("number"))
            .collect()
    };
    let (ja, jb) = (finals(&a), finals(&b));
    let best = ja.iter().chain(&jb).copied().fold(f64::INFINITY, f64::min);
    assert_eq!(doc["target"].as_f64(), Some(best));
    let s = &doc["studies"];
    assert_eq!(s[0]["runs"], 5);
    assert_eq!(
        s[0]["best"].as_f64(),
        Some(ja.iter().copied().fold(f64::INFINITY, f64::min))
    );
    let succ = |j: &[f64]| j.iter().filter(|v| **v <= best + 1e-3 * best.abs()).count();
    assert_eq!(s[0]["successes"].as_u64(), Some(succ(&ja) as u64));
    assert_eq!(s[1]["successes"].as_u64(), Some(succ(&jb) as u64));
    let mw = ridega::report::stats::mann_whitney(&ja, &jb).expect("mw");
    let pair = &doc["pairs"][0];
    assert_eq!(pair["p_two_sided"].as_f64(), Some(mw.p_two_sided));
    assert_eq!(
        pair["a12"].as_f64(),
        ridega::report::stats::vargha_delaney_a12(&ja, &jb)
    );
    // Markdown and table forms, and an explicit target.
    let o = ridega()
        .arg("compare")
        .arg(&a)
        .arg(&b)
        .args(["--format", "md", "--target", "1"])
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("| study | runs |") && stdout(&o).contains("5/5 (100%)"),
        "{}",
        stdout(&o)
    );
    let o = ridega()
        .arg("compare")
        .arg(&a)
        .arg(&d)
        .output()
        .expect("runs");
    assert_bad_input(&o, &["not a study folder"]);
}

#[test]
fn figures_are_svg_from_the_cli() {
    let d = temp_dir("figs");
    let (p1, p2, p3) = (d.join("fig6.svg"), d.join("fig10.svg"), d.join("fig8.svg"));
    let o = ridega()
        .args(["simulate", "--config", PAPER, "--plot"])
        .arg(&p1)
        .arg("--comfort-plot")
        .arg(&p2)
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", stderr(&o));
    let fig6 = read(&p1);
    assert!(fig6.starts_with("<svg") && fig6.contains("bump-27") && fig6.contains("bump-40"));
    let fig10 = read(&p2);
    assert!(
        fig10.contains("fairly uncomfortable")
            && fig10.contains("action value")
            && fig10.contains("design a_w")
    );
    let o = ridega()
        .args(["frf", "--config", PAPER, "--plot"])
        .arg(&p3)
        .args(["--sweep", "csp=1800,2150,2500"])
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", stderr(&o));
    let fig8 = read(&p3);
    for v in ["csp = 1800", "csp = 2150", "csp = 2500"] {
        assert!(fig8.contains(v), "{v}");
    }
    let o = ridega()
        .args(["frf", "--config", PAPER, "--plot"])
        .arg(d.join("x.svg"))
        .args(["--sweep", "cspp=1"])
        .output()
        .expect("runs");
    assert_bad_input(&o, &["--sweep", "cspp"]);
    assert!(!d.join("x.svg").exists());
}
