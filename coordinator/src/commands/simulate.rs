//! `ridega simulate`: one design on the config's scenarios (metrics, exposure, objective), with
//! its time history and the seed's figures 6 and 10 on request.

use crate::args::{ConfigArgs, TableOrJson};
use crate::error::bad;
use crate::output::csv::CsvText;
use crate::output::{check_output_path, emit, write_output, write_svg};
use crate::text::{evaluation_json, evaluation_table};
use anyhow::Result;
use clap::Args;
use ridega::config::{short, ValidConfig};
use ridega::objective::Objective;
use ridega::physics::model::Params;
use ridega::report::figures::comfort_chart;
use ridega::report::plot::{Chart, Series};
use std::path::{Path, PathBuf};

/// `ridega simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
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
    let cfg = a.config.load()?;
    let obj = Objective::new(&cfg)?;
    let p = cfg.params();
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
    let mut chart = Chart::new(
        "Seat acceleration",
        "time (s)",
        "seat acceleration z3'' (m/s^2)",
    );
    for i in 0..obj.scenarios().len() {
        let Some((r, _)) = obj.response(i, p) else {
            continue;
        };
        chart.series.push(Series {
            name: obj.scenarios()[i].name.clone(),
            points: r.seat_acc[r.lead..]
                .iter()
                .enumerate()
                .map(|(k, v)| (k as f64 * r.dt, *v))
                .collect(),
            dashed: false,
        });
    }
    if chart.series.is_empty() {
        return Err(bad(
            "--plot: the config has no time-domain scenario to plot",
        ));
    }
    write_svg("--plot", path, &chart)
}
