//! `ridega compare`: two or more studies side by side, and for every pair a rank test and an
//! effect size on the final objective, the way optimiser comparisons should be reported: not
//! only the best run, but the distribution over seeds.

use crate::args::TableOrJsonOrMd;
use crate::error::bad;
use crate::output::emit;
use crate::output::study::{load_runs, read_generations};
use anyhow::Result;
use clap::Args;
use ridega::optimize::RunReport;
use ridega::report::stats;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// `ridega compare`.
#[derive(Debug, Args)]
pub struct CompareArgs {
    /// Study folders (at least two).
    #[arg(required = true, num_args = 2.., value_name = "DIR")]
    pub dirs: Vec<PathBuf>,
    /// Target objective: a run succeeds when its final design is feasible and its objective is
    /// within 0.1% of it (default: the best final objective over all studies).
    #[arg(long, allow_negative_numbers = true, value_name = "X")]
    pub target: Option<f64>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = TableOrJsonOrMd::Table)]
    pub format: TableOrJsonOrMd,
}

#[derive(Debug, Serialize)]
struct StudyRow {
    study: String,
    runs: usize,
    best: f64,
    mean: f64,
    std: f64,
    median: f64,
    success_rate: f64,
    successes: usize,
    evaluations_to_target_median: Option<f64>,
    evaluations_to_target_iqr: Option<f64>,
    wall_seconds_per_run: Option<f64>,
}

#[derive(Debug, Serialize)]
struct PairRow {
    a: String,
    b: String,
    mann_whitney_u: f64,
    p_two_sided: f64,
    exact: bool,
    a12: f64,
    a12_magnitude: &'static str,
}

/// One study as read: its name (the folder as given), folder and finished runs.
type Study = (String, PathBuf, Vec<(usize, RunReport)>);

/// Runs `compare`.
pub fn compare(a: &CompareArgs) -> Result<()> {
    if let Some(x) = a.target {
        if !x.is_finite() {
            return Err(bad(format!(
                "--target {x}: must be a finite objective value"
            )));
        }
    }
    let mut studies: Vec<Study> = Vec::new();
    for d in &a.dirs {
        let runs = load_runs(d)?;
        if runs.is_empty() {
            return Err(bad(format!("{}: the study has no runs", d.display())));
        }
        studies.push((d.display().to_string(), d.clone(), runs));
    }
    let best_all = studies
        .iter()
        .flat_map(|(_, _, r)| r.iter().map(|(_, x)| x.best.objective.value))
        .fold(f64::INFINITY, f64::min);
    let target = a.target.unwrap_or(best_all);
    let threshold = target + 1e-3 * target.abs();
    let mut rows = Vec::new();
    let mut finals = Vec::new();
    for (name, dir, runs) in &studies {
        let j: Vec<f64> = runs.iter().map(|(_, r)| r.best.objective.value).collect();
        rows.push(study_row(name, dir, runs, &j, threshold)?);
        finals.push(j);
    }
    let pairs = pair_rows(&rows, &finals)?;
    check_finite(target, threshold, &rows, &pairs)?;
    match a.format {
        TableOrJsonOrMd::Json => emit(&format!(
            "{}\n",
            serde_json::to_string_pretty(
                &serde_json::json!({"target": target, "success_threshold": threshold, "studies": rows, "pairs": pairs})
            )?
        )),
        TableOrJsonOrMd::Table | TableOrJsonOrMd::Md => emit(&tables(
            target,
            threshold,
            &rows,
            &pairs,
            a.format == TableOrJsonOrMd::Md,
        )),
    }
}

/// Refuses statistics that are not numbers (result files whose objectives overflow a sum, a
/// test that cannot be computed): exit 2 naming the statistic, instead of printing NaN or inf.
fn check_finite(target: f64, threshold: f64, rows: &[StudyRow], pairs: &[PairRow]) -> Result<()> {
    let mut all: Vec<(String, f64)> = vec![
        ("target".into(), target),
        ("success threshold".into(), threshold),
    ];
    for r in rows {
        for (k, v) in [
            ("best", Some(r.best)),
            ("mean", Some(r.mean)),
            ("std", Some(r.std)),
            ("median", Some(r.median)),
            ("evaluations to target", r.evaluations_to_target_median),
            ("evaluations to target IQR", r.evaluations_to_target_iqr),
            ("wall seconds per run", r.wall_seconds_per_run),
        ] {
            if let Some(v) = v {
                all.push((format!("{}: {k}", r.study), v));
            }
        }
    }
    for p in pairs {
        for (k, v) in [
            ("Mann-Whitney U", p.mann_whitney_u),
            ("p", p.p_two_sided),
            ("A12", p.a12),
        ] {
            all.push((format!("{} vs {}: {k}", p.a, p.b), v));
        }
    }
    match all.into_iter().find(|(_, v)| !v.is_finite()) {
        None => Ok(()),
        Some((what, v)) => Err(bad(format!(
            "{what} is {v}: the studies' result files hold objectives too large to compare"
        ))),
    }
}

/// One study's statistics: final objectives, success within the threshold, evaluations to the
/// target and wall time per run.
fn study_row(
    name: &str,
    dir: &Path,
    runs: &[(usize, RunReport)],
    j: &[f64],
    threshold: f64,
) -> Result<StudyRow> {
    let s =
        stats::summary(j).ok_or_else(|| anyhow::anyhow!("{name}: objectives are not numbers"))?;
    let mut to_target = Vec::new();
    let mut walls = Vec::new();
    let mut successes = 0;
    for (k, r) in runs {
        let run_dir = dir.join("runs").join(k.to_string());
        if r.best.objective.value <= threshold && r.best.feasible {
            successes += 1;
            // A study's files are the input here: a missing or corrupt one is bad input.
            let gens = read_generations(&run_dir.join("generations.csv"))
                .map_err(|e| bad(format!("{e:#}")))?;
            match gens.iter().find(|g| g.best_so_far <= threshold) {
                Some(g) => to_target.push(g.evaluations as f64),
                // Reached by the polish after the search (`ga.polish`): its whole budget.
                None if r.polish.is_some() => to_target.push(r.evaluations as f64),
                None => {}
            }
        }
        if let Ok(t) = ridega::files::read_regular_text(
            &run_dir.join("timing.json"),
            ridega::files::MAX_RESULT_BYTES,
        ) {
            if let Some(w) = serde_json::from_str::<serde_json::Value>(&t)
                .ok()
                .and_then(|v| v["wall_seconds"].as_f64())
            {
                walls.push(w);
            }
        }
    }
    let tt = stats::summary(&to_target);
    Ok(StudyRow {
        study: name.to_string(),
        runs: runs.len(),
        best: s.min,
        mean: s.mean,
        std: s.std,
        median: s.median,
        success_rate: successes as f64 / runs.len() as f64,
        successes,
        evaluations_to_target_median: tt.map(|t| t.median),
        evaluations_to_target_iqr: tt.map(|t| t.q3 - t.q1),
        wall_seconds_per_run: stats::summary(&walls).map(|w| w.mean),
    })
}

/// For every pair of studies: Mann-Whitney U and Vargha-Delaney A12 on the final objectives.
fn pair_rows(rows: &[StudyRow], finals: &[Vec<f64>]) -> Result<Vec<PairRow>> {
    let mut pairs = Vec::new();
    for i in 0..finals.len() {
        for k in i + 1..finals.len() {
            let mw = stats::mann_whitney(&finals[i], &finals[k])
                .ok_or_else(|| anyhow::anyhow!("Mann-Whitney needs two non-empty samples"))?;
            let a12 = stats::vargha_delaney_a12(&finals[i], &finals[k]).unwrap_or(f64::NAN);
            pairs.push(PairRow {
                a: rows[i].study.clone(),
                b: rows[k].study.clone(),
                mann_whitney_u: mw.u1,
                p_two_sided: mw.p_two_sided,
                exact: mw.exact,
                a12,
                a12_magnitude: stats::a12_magnitude(a12),
            });
        }
    }
    Ok(pairs)
}

/// The text (or Markdown) report: the studies, then the pairs.
fn tables(target: f64, threshold: f64, rows: &[StudyRow], pairs: &[PairRow], md: bool) -> String {
    let opt =
        |v: Option<f64>, d: usize| v.map(|x| format!("{x:.d$}")).unwrap_or_else(|| "-".into());
    let mut s =
        format!("target {target:.9} (success: a feasible final design with objective <= {threshold:.9}, within 0.1%)\n\n");
    let head = [
        "study",
        "runs",
        "best",
        "mean",
        "std",
        "median",
        "success",
        "evals to target (median)",
        "IQR",
        "wall s/run",
    ];
    let body: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            vec![
                r.study.clone(),
                r.runs.to_string(),
                format!("{:.6e}", r.best),
                format!("{:.6e}", r.mean),
                format!("{:.3e}", r.std),
                format!("{:.6e}", r.median),
                format!(
                    "{}/{} ({:.0}%)",
                    r.successes,
                    r.runs,
                    100.0 * r.success_rate
                ),
                opt(r.evaluations_to_target_median, 0),
                opt(r.evaluations_to_target_iqr, 0),
                opt(r.wall_seconds_per_run, 2),
            ]
        })
        .collect();
    s.push_str(&grid(&head, &body, md));
    s.push('\n');
    let head = [
        "A",
        "B",
        "U (A)",
        "p (two-sided)",
        "method",
        "A12",
        "effect",
    ];
    let body: Vec<Vec<String>> = pairs
        .iter()
        .map(|p| {
            vec![
                p.a.clone(),
                p.b.clone(),
                format!("{}", p.mann_whitney_u),
                format!("{:.4}", p.p_two_sided),
                if p.exact {
                    "exact".into()
                } else {
                    "normal approx.".into()
                },
                format!("{:.3}", p.a12),
                p.a12_magnitude.to_string(),
            ]
        })
        .collect();
    s.push_str(&grid(&head, &body, md));
    let _ = writeln!(s, "\nA12 = P(final J of A > final J of B) + P(equal)/2: below 0.5, A tends to give lower (better) objectives.");
    s
}

fn grid(head: &[&str], body: &[Vec<String>], md: bool) -> String {
    let mut s = String::new();
    if md {
        let _ = writeln!(s, "| {} |", head.join(" | "));
        let _ = writeln!(s, "|{}", "---|".repeat(head.len()));
        for r in body {
            let _ = writeln!(s, "| {} |", r.join(" | "));
        }
        return s;
    }
    let w: Vec<usize> = (0..head.len())
        .map(|c| {
            body.iter()
                .map(|r| r[c].len())
                .chain([head[c].len()])
                .max()
                .unwrap_or(0)
        })
        .collect();
    let line = |cells: Vec<&str>| {
        cells
            .iter()
            .enumerate()
            .map(|(c, v)| format!("{v:<width$}", width = w[c]))
            .collect::<Vec<_>>()
            .join("  ")
    };
    let _ = writeln!(s, "{}", line(head.to_vec()));
    for r in body {
        let _ = writeln!(s, "{}", line(r.iter().map(String::as_str).collect()));
    }
    s
}
