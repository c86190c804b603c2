//! `ridega simulate`: one design on the config's scenarios (metrics, exposure, objective), with
//! its time history and the seed's figures 6 and 10 on request: the config's `[design]`
//! (`--config`), or a finished run's best design on that run's config (`--result DIR`).

use crate::args::{load_config, TableOrJson};
use crate::error::bad;
use crate::output::csv::CsvText;
use crate::output::figures::seat_chart;
use crate::output::finished::read_finished;
use crate::output::{check_output_path, emit, write_output, write_svg};
use crate::text::{evaluation_json, evaluation_table};
use anyhow::Result;
use clap::{ArgGroup, Args};
use ridega::config::{short, ValidConfig};
use ridega::objective::Objective;
use ridega::physics::model::Params;
use ridega::report::figures::comfort_chart;
use std::path::{Path, PathBuf};

/// `ridega simulate`.
#[derive(Debug, Args)]
#[command(group(
    ArgGroup::new("input")
        .required(true)
        .multiple(false)
        .args(["config", "result"])
))]
pub struct SimulateArgs {
    /// The TOML config file (or --result).
    #[arg(short = 'c', long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Override a config key, e.g. `--set design.ksp=34000` (repeatable; dotted keys, arrays by index).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// A finished run's result folder (a run's --out, or a study's runs/<k>): evaluate its best
    /// design with its own config.toml, as result.json reports it (no --config, no --set: to
    /// change it, simulate --config DIR/best.toml --set ...).
    #[arg(long, value_name = "DIR", conflicts_with_all = ["config", "set"])]
    pub result: Option<PathBuf>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = TableOrJson::Table)]
    pub format: TableOrJson,
    /// Write the time history (scenario, t, q, z1, z2, z3, seat acceleration) to this CSV.
    #[arg(long, value_name = "FILE.csv")]
    pub trace: Option<PathBuf>,
    /// Plot the seat acceleration against time for each scenario (the paper's Fig. 6), SVG.
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
    /// Plot the design's a_w against the ISO 2631-1 comfort bands and the Directive's action
    /// and limit values over daily hours (the paper's Fig. 10), SVG.
    #[arg(long, value_name = "FILE.svg")]
    pub comfort_plot: Option<PathBuf>,
}

/// Runs `simulate`.
pub fn simulate(a: &SimulateArgs) -> Result<()> {
    for (flag, p) in [
        ("--trace", &a.trace),
        ("--plot", &a.plot),
        ("--comfort-plot", &a.comfort_plot),
    ] {
        if let Some(p) = p {
            check_output_path(flag, p)?;
        }
    }
    let (cfg, p) = match (&a.result, &a.config) {
        (Some(dir), _) => {
            let run = read_finished("--result", dir)?;
            (run.cfg, run.best)
        }
        (None, Some(path)) => {
            let cfg = load_config("--config", path, &a.set)?;
            let p = cfg.params();
            (cfg, p)
        }
        (None, None) => return Err(bad("--config or --result is required")),
    };
    let obj = Objective::new(&cfg)?;
    let ev = obj.evaluate(&p);
    if let Some(path) = &a.trace {
        write_trace(path, &obj, &p)?;
    }
    if let Some(path) = &a.plot {
        write_seat_plot(path, &obj, &p)?;
    }
    if let Some(path) = &a.comfort_plot {
        write_svg("--comfort-plot", path, &comfort_chart(ev.exposure.a_w))?;
    }
    match a.format {
        TableOrJson::Json => {
            let mut doc = evaluation_json(&cfg, &ev)?;
            add_load_cases(&mut doc, &cfg);
            emit(&format!("{}\n", serde_json::to_string_pretty(&doc)?))
        }
        TableOrJson::Table => emit(&format!(
            "{}{}",
            evaluation_table(&cfg, &ev)?,
            load_case_lines(&cfg)
        )),
    }
}

/// The load cases of the scenarios, as the table ends with them (nothing without one): each
/// scenario with a `[scenario.vehicle]`, its values next to `[vehicle]`'s.
fn load_case_lines(cfg: &ValidConfig) -> String {
    let base = cfg.params();
    let mut out = String::new();
    for s in cfg.scenarios().iter().filter(|s| !s.vehicle.is_empty()) {
        let values: Vec<String> = s
            .vehicle
            .given()
            .map(|(k, v)| {
                let unit = match k {
                    "kt" => "N/m",
                    "ct" => "Ns/m",
                    _ => "kg",
                };
                let was = base.get(k).map(short).unwrap_or_default();
                format!("{k} {} {unit} (vehicle {was} {unit})", short(v))
            })
            .collect();
        out.push_str(&format!("load case {}: {}\n", s.name, values.join(", ")));
    }
    out
}

/// The load case of each scenario that has one, as `"vehicle": {"ms": 300.0}` in its entry of
/// the JSON document.
fn add_load_cases(doc: &mut serde_json::Value, cfg: &ValidConfig) {
    let Some(entries) = doc["scenarios"].as_array_mut() else {
        return;
    };
    for (entry, s) in entries.iter_mut().zip(cfg.scenarios()) {
        if !s.vehicle.is_empty() {
            let case: serde_json::Map<String, serde_json::Value> = s
                .vehicle
                .given()
                .map(|(k, v)| (k.into(), v.into()))
                .collect();
            entry["vehicle"] = case.into();
        }
    }
}

/// `--trace`: the time history of every time-domain scenario, the record only.
fn write_trace(path: &Path, obj: &Objective, p: &Params) -> Result<()> {
    let mut csv = CsvText::new(["scenario", "t", "q", "z1", "z2", "z3", "seat_acc"])?;
    for i in 0..obj.scenarios().len() {
        let Some((r, ex)) = obj.response(i, p) else {
            continue;
        };
        let name = &obj.scenarios()[i].name;
        let q = ex.q();
        // The record only: the lead-in's samples come first in the response.
        let l = r.lead;
        for (k, qk) in q.iter().enumerate().take(r.z1.len() - l) {
            csv.record([
                name.clone(),
                format!("{:e}", k as f64 * r.dt),
                format!("{qk:e}"),
                format!("{:e}", r.z1[l + k]),
                format!("{:e}", r.z2[l + k]),
                format!("{:e}", r.z3[l + k]),
                format!("{:e}", r.seat_acc[l + k]),
            ])?;
        }
    }
    write_output("--trace", path, &csv.into_bytes()?)
}

/// `--plot`: the seat acceleration against time (the seed's Fig. 6).
fn write_seat_plot(path: &Path, obj: &Objective, p: &Params) -> Result<()> {
    let chart = seat_chart(obj, p)
        .ok_or_else(|| bad("--plot: the config has no time-domain scenario to plot"))?;
    write_svg("--plot", path, &chart)
}
