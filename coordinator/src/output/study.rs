//! The files of a study folder: study.json (what identifies the study), the runs' folders
//! (`runs/<k>/`, read back here), and the summary files, computed from the runs' result files
//! alone, in run order: summary.csv, summary.json, table.md (the seed's Table III layout),
//! convergence.csv and convergence.svg (the seed's Fig. 7).

use super::csv::CsvText;
use super::write_atomic;
use crate::error::bad;
use anyhow::{Context, Result};
use ridega::optimize::RunReport;
use ridega::report::plot::{Chart, Series};
use ridega::report::stats;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// What study.json records: enough to recognise the same study when it is started again.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyInfo {
    /// Program version.
    pub version: String,
    /// The config file as given.
    pub config: String,
    /// Hash of the resolved base config (seed excluded: each run sets its own).
    pub config_hash: String,
    /// `--set` arguments.
    pub sets: Vec<String>,
    /// R.
    pub runs: usize,
    /// S.
    pub seed: u64,
    /// Seed of each run, run 1 first.
    pub seeds: Vec<u64>,
    /// How run k's seed is derived.
    pub seed_rule: String,
    /// N of a study run as shards (`--shard I/N`), recorded by its first shard: a shard of
    /// another N is refused. Absent for a study run in one go.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shards: Option<usize>,
}

/// The finished runs of a study folder: (k, report), in run order.
pub fn load_runs(dir: &Path) -> Result<Vec<(usize, RunReport)>> {
    let info: StudyInfo = serde_json::from_str(
        &ridega::files::read_regular_text(&dir.join("study.json"), ridega::files::MAX_RESULT_BYTES)
            .map_err(|e| bad(format!("{}: not a study folder ({e})", dir.display())))?,
    )
    .map_err(|e| bad(format!("{}/study.json: {e}", dir.display())))?;
    let mut out = Vec::with_capacity(info.runs);
    for k in 1..=info.runs {
        let p = dir.join("runs").join(k.to_string()).join("result.json");
        let text = ridega::files::read_regular_text(&p, ridega::files::MAX_RESULT_BYTES)
            .map_err(|e| bad(format!("{}: {e} (is the study finished?)", p.display())))?;
        let r: RunReport =
            serde_json::from_str(&text).map_err(|e| bad(format!("{}: {e}", p.display())))?;
        out.push((k, r));
    }
    Ok(out)
}

/// One generation of one run, from its generations.csv.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GenRow {
    /// Generation.
    pub generation: usize,
    /// Evaluations so far.
    pub evaluations: u64,
    /// Population mean objective.
    pub mean: f64,
    /// Best objective so far.
    pub best_so_far: f64,
}

/// Reads a run's generations.csv (a strict CSV reader: every record has the header's fields).
pub fn read_generations(path: &Path) -> Result<Vec<GenRow>> {
    let text = ridega::files::read_regular_text(path, ridega::files::MAX_RESULT_BYTES)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let mut rdr = csv::ReaderBuilder::new().from_reader(text.as_bytes());
    let header = rdr
        .headers()
        .with_context(|| format!("{}: header", path.display()))?
        .clone();
    if header.is_empty() {
        anyhow::bail!("{}: empty generations.csv", path.display());
    }
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .with_context(|| format!("{}: no column {name}", path.display()))
    };
    let (g, e, m, b) = (
        col("generation")?,
        col("evaluations")?,
        col("mean")?,
        col("best_so_far")?,
    );
    rdr.records()
        .enumerate()
        .map(|(i, rec)| {
            let rec = rec.with_context(|| format!("{} line {}", path.display(), i + 2))?;
            let num = |c: usize| -> Result<f64> {
                rec.get(c)
                    .and_then(|v| v.parse::<f64>().ok())
                    .with_context(|| format!("{} line {}: column {c}", path.display(), i + 2))
            };
            Ok(GenRow {
                generation: num(g)? as usize,
                evaluations: num(e)? as u64,
                mean: num(m)?,
                best_so_far: num(b)?,
            })
        })
        .collect()
}

fn scenario_names(runs: &[(usize, RunReport)]) -> Vec<String> {
    runs.first()
        .map(|(_, r)| r.best.scenarios.iter().map(|s| s.name.clone()).collect())
        .unwrap_or_default()
}

/// The numeric columns of summary.csv for one run, in order (name, value).
fn numeric_fields(r: &RunReport, scen: &[String]) -> Vec<(String, f64)> {
    let mut v: Vec<(String, f64)> = r
        .variables
        .iter()
        .map(|f| {
            (
                f.name.clone(),
                r.best.design.get(&f.name).copied().unwrap_or(f64::NAN),
            )
        })
        .collect();
    let o = &r.best.objective;
    v.push(("objective".into(), o.value));
    v.push(("raw".into(), o.raw));
    v.push(("exposure_weight".into(), o.exposure_weight));
    v.push(("penalty".into(), o.penalty));
    for name in scen {
        let peak = r
            .best
            .scenarios
            .iter()
            .find(|s| &s.name == name)
            .map(|s| s.metrics.peak_seat_accel)
            .unwrap_or(f64::NAN);
        v.push((format!("peak_seat_accel_{name}"), peak));
    }
    v.push(("generations".into(), r.generations as f64));
    v.push(("evaluations".into(), r.evaluations as f64));
    v
}

fn summary_csv(runs: &[(usize, RunReport)], scen: &[String]) -> Result<Vec<u8>> {
    let mut header = vec!["run".to_string(), "seed".to_string()];
    if let Some((_, r)) = runs.first() {
        header.extend(numeric_fields(r, scen).into_iter().map(|(name, _)| name));
    }
    header.extend(["feasible".to_string(), "stop_reason".to_string()]);
    let mut c = CsvText::new(&header)?;
    for (k, r) in runs {
        let mut row = vec![k.to_string(), r.seed.to_string()];
        row.extend(
            numeric_fields(r, scen)
                .into_iter()
                .map(|(_, v)| v.to_string()),
        );
        let stop = serde_json::to_string(&r.stop_reason).unwrap_or_default();
        row.push(r.best.feasible.to_string());
        row.push(stop.trim_matches('"').to_string());
        c.record(&row)?;
    }
    c.into_bytes()
}

/// The best run: lowest objective, then lowest run number.
pub fn best_run(runs: &[(usize, RunReport)]) -> Option<&(usize, RunReport)> {
    runs.iter()
        .fold(None, |b: Option<&(usize, RunReport)>, x| match b {
            Some(y) if y.1.best.objective.value <= x.1.best.objective.value => Some(y),
            _ => Some(x),
        })
}

/// The study's best design, as `ridega study` names it at the end: feasible runs before
/// infeasible ones, then the lowest objective value, then the lowest run number (the order
/// `ridega compare` counts a success by: a feasible final design with a low objective).
pub fn best_design_run(runs: &[(usize, RunReport)]) -> Option<&(usize, RunReport)> {
    let key = |(k, r): &(usize, RunReport)| (*k, r.best.feasible, r.best.objective.value);
    runs.iter().min_by(|a, b| design_order(key(a), key(b)))
}

/// The order of [`best_design_run`] on (run number, feasible, objective value).
fn design_order(a: (usize, bool, f64), b: (usize, bool, f64)) -> std::cmp::Ordering {
    (!a.1)
        .cmp(&!b.1)
        .then(a.2.total_cmp(&b.2))
        .then(a.0.cmp(&b.0))
}

/// The line `ridega study` ends with: the best design ([`best_design_run`]) and its run, and
/// the command that simulates it. Design variables in the chromosome's order.
pub fn best_line(dir: &Path, runs: &[(usize, RunReport)]) -> Option<String> {
    let (k, r) = best_design_run(runs)?;
    let run = dir.join("runs").join(k.to_string());
    let mut s = format!("best: run {k} (seed {}, {}):", r.seed, run.display());
    for f in &r.variables {
        if let Some(v) = r.best.design.get(&f.name) {
            let _ = write!(s, " {} {}", f.name, crate::text::num(*v));
        }
    }
    let _ = write!(
        s,
        ", J {}, {}\nsimulate it: ridega simulate --config {}\n",
        crate::text::num(r.best.objective.value),
        if r.best.feasible {
            "feasible"
        } else {
            "infeasible"
        },
        run.join(super::best::BEST_TOML).display()
    );
    Some(s)
}

fn summary_json(runs: &[(usize, RunReport)], scen: &[String]) -> Result<String> {
    let mut fields = serde_json::Map::new();
    if let Some((_, r0)) = runs.first() {
        let names: Vec<String> = numeric_fields(r0, scen)
            .into_iter()
            .map(|(n, _)| n)
            .collect();
        for (i, name) in names.iter().enumerate() {
            let vals: Vec<f64> = runs
                .iter()
                .map(|(_, r)| numeric_fields(r, scen)[i].1)
                .collect();
            let s = stats::summary(&vals);
            fields.insert(
                name.clone(),
                match s {
                    Some(s) => serde_json::json!({"mean": s.mean, "std": s.std, "min": s.min, "median": s.median, "max": s.max}),
                    None => serde_json::Value::Null,
                },
            );
        }
    }
    let feasible = runs.iter().filter(|(_, r)| r.best.feasible).count();
    let best = best_run(runs).map(|(k, r)| serde_json::json!({"run": k, "seed": r.seed, "objective": r.best.objective.value, "chromosome": r.best.chromosome, "design": r.best.design}));
    let doc = serde_json::json!({
        "runs": runs.len(),
        "feasible_runs": feasible,
        "fields": fields,
        "best_run": best,
    });
    Ok(format!("{}\n", serde_json::to_string_pretty(&doc)?))
}

fn table_md(runs: &[(usize, RunReport)], scen: &[String]) -> String {
    let best = best_run(runs).map(|(k, _)| *k);
    let mut s = String::from("|  |");
    for (k, _) in runs {
        if Some(*k) == best {
            let _ = write!(s, " **Run {k}** (best) |");
        } else {
            let _ = write!(s, " Run {k} |");
        }
    }
    s.push_str(" mean | std |\n|---|");
    for _ in runs {
        s.push_str("---:|");
    }
    s.push_str("---:|---:|\n");
    type Getter<'a> = Box<dyn Fn(&RunReport) -> f64 + 'a>;
    let mut rows: Vec<(String, Getter<'_>, usize)> = vec![
        (
            "msp (kg)".into(),
            Box::new(|r: &RunReport| r.best.params.ms),
            1,
        ),
        (
            "kt (N/m)".into(),
            Box::new(|r: &RunReport| r.best.params.kt),
            0,
        ),
        (
            "ct (Ns/m)".into(),
            Box::new(|r: &RunReport| r.best.params.ct),
            1,
        ),
        (
            "ksp (N/m)".into(),
            Box::new(|r: &RunReport| r.best.params.ksp),
            0,
        ),
        (
            "csp (Ns/m)".into(),
            Box::new(|r: &RunReport| r.best.params.csp),
            1,
        ),
        (
            "kse (N/m)".into(),
            Box::new(|r: &RunReport| r.best.params.kse),
            0,
        ),
        (
            "cse (Ns/m)".into(),
            Box::new(|r: &RunReport| r.best.params.cse),
            1,
        ),
    ];
    for name in scen {
        let n = name.clone();
        rows.push((
            format!("max \\|z3''\\| {name} (m/s²)"),
            Box::new(move |r: &RunReport| {
                r.best
                    .scenarios
                    .iter()
                    .find(|s| s.name == n)
                    .map(|s| s.metrics.peak_seat_accel)
                    .unwrap_or(f64::NAN)
            }),
            3,
        ));
    }
    rows.push((
        "objective J".into(),
        Box::new(|r: &RunReport| r.best.objective.value),
        6,
    ));
    for (label, get, digits) in &rows {
        let vals: Vec<f64> = runs.iter().map(|(_, r)| get(r)).collect();
        let _ = write!(s, "| {label} |");
        for (i, v) in vals.iter().enumerate() {
            if Some(runs[i].0) == best {
                let _ = write!(s, " **{v:.digits$}** |");
            } else {
                let _ = write!(s, " {v:.digits$} |");
            }
        }
        match stats::summary(&vals) {
            Some(st) => {
                let _ = writeln!(s, " {:.digits$} | {:.digits$} |", st.mean, st.std);
            }
            None => s.push_str(" - | - |\n"),
        }
    }
    s
}

fn convergence(dir: &Path, runs: &[(usize, RunReport)]) -> Result<(Vec<u8>, String)> {
    let mut csv = CsvText::new([
        "run",
        "seed",
        "generation",
        "evaluations",
        "mean",
        "best_so_far",
    ])?;
    let mut series = Vec::new();
    let mut envelope: BTreeMap<usize, f64> = BTreeMap::new();
    let mut per_run_best = Vec::new();
    for (k, r) in runs {
        // A run's files are the input here: a damaged one is bad input, naming it.
        let rows = read_generations(&dir.join("runs").join(k.to_string()).join("generations.csv"))
            .map_err(|e| bad(format!("{e:#}")))?;
        for g in &rows {
            csv.record([
                k.to_string(),
                r.seed.to_string(),
                g.generation.to_string(),
                g.evaluations.to_string(),
                g.mean.to_string(),
                g.best_so_far.to_string(),
            ])?;
            let e = envelope.entry(g.generation).or_insert(f64::INFINITY);
            *e = e.min(g.best_so_far);
        }
        series.push(Series {
            name: format!("run {k} mean"),
            points: rows.iter().map(|g| (g.generation as f64, g.mean)).collect(),
            dashed: false,
        });
        per_run_best.push(Series {
            name: format!("run {k} best so far"),
            points: rows
                .iter()
                .map(|g| (g.generation as f64, g.best_so_far))
                .collect(),
            dashed: true,
        });
    }
    if runs.len() <= 10 {
        series.extend(per_run_best);
    } else {
        series.push(Series {
            name: "best so far (all runs)".into(),
            points: envelope.iter().map(|(g, v)| (*g as f64, *v)).collect(),
            dashed: true,
        });
    }
    let mut chart = Chart::new(
        "Convergence: population mean objective per generation",
        "generation",
        "objective J",
    );
    chart.series = series;
    let svg = ridega::report::plot::render(&chart)
        .map_err(|e| anyhow::anyhow!("convergence.svg: {e}"))?;
    Ok((csv.into_bytes()?, svg))
}

/// Writes every summary file; returns their names. Everything is computed (every run's
/// generations.csv read) before the first file is written, so a damaged run writes nothing.
pub fn write_all(dir: &Path, runs: &[(usize, RunReport)]) -> Result<Vec<String>> {
    let scen = scenario_names(runs);
    let (convergence_csv, svg) = convergence(dir, runs)?;
    let files: [(&str, Vec<u8>); 5] = [
        ("summary.csv", summary_csv(runs, &scen)?),
        ("summary.json", summary_json(runs, &scen)?.into_bytes()),
        ("table.md", table_md(runs, &scen).into_bytes()),
        ("convergence.csv", convergence_csv),
        ("convergence.svg", svg.into_bytes()),
    ];
    for (name, bytes) in &files {
        write_atomic(&dir.join(name), bytes)?;
    }
    Ok(files
        .iter()
        .map(|(name, _)| name.to_string())
        .chain(["study.json".to_string()])
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_best_design_is_feasible_first_then_lowest_then_first() {
        let runs = [
            (1, false, 0.001),
            (2, true, 0.004),
            (3, true, 0.003),
            (4, true, 0.003),
        ];
        let best = runs
            .iter()
            .copied()
            .min_by(|a, b| design_order(*a, *b))
            .expect("a run");
        assert_eq!(
            best.0, 3,
            "feasible before a lower infeasible one, ties to the first"
        );
        let infeasible = [(1, false, 0.5), (2, false, 0.2)];
        let best = infeasible
            .iter()
            .copied()
            .min_by(|a, b| design_order(*a, *b))
            .expect("a run");
        assert_eq!(best.0, 2, "among infeasible runs the lowest objective");
    }
}
