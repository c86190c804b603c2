//! `ridega frf`: natural frequencies and the frequency response of the configured design, and
//! the seed's Fig. 8 (seat transmissibility against lambda) on request.

use crate::args::{ConfigArgs, CsvOrJson};
use crate::error::bad;
use crate::output::csv::CsvText;
use crate::output::{check_output_path, emit, write_svg};
use anyhow::Result;
use clap::Args;
use ridega::config::ValidConfig;
use ridega::physics::model::{Model, Params};
use ridega::physics::wk::wk_magnitude;
use ridega::report::figures::{transmissibility_chart, FrequencySweep};
use serde_json::json;
use std::path::{Path, PathBuf};

/// `ridega frf`.
#[derive(Debug, Args)]
pub struct FrfArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Lowest frequency (Hz).
    #[arg(
        long,
        allow_negative_numbers = true,
        default_value_t = 0.1,
        value_name = "HZ"
    )]
    pub f_min: f64,
    /// Highest frequency (Hz).
    #[arg(
        long,
        allow_negative_numbers = true,
        default_value_t = 100.0,
        value_name = "HZ"
    )]
    pub f_max: f64,
    /// Number of log-spaced frequencies.
    #[arg(long, default_value_t = 200, value_name = "N")]
    pub points: usize,
    /// Output format.
    #[arg(long, value_enum, default_value_t = CsvOrJson::Csv)]
    pub format: CsvOrJson,
    /// Plot the seat transmissibility |z3/q| against lambda (the paper's Fig. 8), SVG.
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
    /// With --plot: one curve per value of a parameter, e.g. `csp=1800,2150,2500`.
    #[arg(long, value_name = "PARAM=V1,V2,...", requires = "plot")]
    pub sweep: Option<String>,
}

/// Most frequencies of `frf --points` (each row is kept until written).
pub const MAX_FRF_POINTS: usize = 1_000_000;

/// Highest frequency of `frf` (Hz): far above any mode of a vehicle, and low enough that the
/// response's powers of the frequency stay finite.
pub const MAX_FRF_HZ: f64 = 1e6;

/// Runs `frf`.
pub fn frf(a: &FrfArgs) -> Result<()> {
    check(a)?;
    if let Some(p) = &a.plot {
        check_output_path("--plot", p)?;
    }
    let cfg = a.config.load()?;
    let model = Model::new(cfg.params(), cfg.nonlinear());
    let fnat = model.natural_frequencies();
    if let Some(path) = &a.plot {
        let designs = match &a.sweep {
            None => vec![("design".to_string(), cfg.params())],
            Some(spec) => parse_sweep(spec, &cfg)?,
        };
        write_plot(path, a, &cfg, designs)?;
    }
    let ratio = (a.f_max / a.f_min).ln() / (a.points - 1) as f64;
    let rows: Vec<_> = (0..a.points)
        .map(|i| {
            let f = a.f_min * (ratio * i as f64).exp();
            let r = model.frf(f);
            (f, f / fnat[0], r, wk_magnitude(f))
        })
        .collect();
    let values = rows.iter().flat_map(|(f, l, r, wk)| {
        [
            *f,
            *l,
            r.z3_q.norm(),
            r.z3_q.arg(),
            r.travel_q.norm(),
            r.tyre_q.norm(),
            *wk,
        ]
    });
    if let Some(v) = fnat.iter().copied().chain(values).find(|v| !v.is_finite()) {
        return Err(bad(format!(
            "the design's frequency response is {v}, not a number: its values are too extreme"
        )));
    }
    match a.format {
        CsvOrJson::Csv => {
            let mut csv = CsvText::new([
                "f_hz",
                "lambda",
                "z3_q",
                "z3_q_phase_deg",
                "travel_q",
                "tyre_q",
                "wk",
            ])?;
            for (f, l, r, wk) in &rows {
                csv.record([
                    format!("{f:.6e}"),
                    format!("{l:.6e}"),
                    format!("{:.6e}", r.z3_q.norm()),
                    format!("{:.4}", r.z3_q.arg().to_degrees()),
                    format!("{:.6e}", r.travel_q.norm()),
                    format!("{:.6e}", r.tyre_q.norm()),
                    format!("{wk:.6e}"),
                ])?;
            }
            emit(&csv.into_string()?)
        }
        CsvOrJson::Json => {
            let pts: Vec<_> = rows
                .iter()
                .map(|(f, l, r, wk)| {
                    json!({"f_hz": f, "lambda": l, "z3_q": r.z3_q.norm(), "z3_q_phase_deg": r.z3_q.arg().to_degrees(),
                           "travel_q": r.travel_q.norm(), "tyre_q": r.tyre_q.norm(), "wk": wk})
                })
                .collect();
            let doc =
                json!({"natural_frequencies_hz": fnat, "design": cfg.params(), "points": pts});
            emit(&format!("{}\n", serde_json::to_string_pretty(&doc)?))
        }
    }
}

/// The frequency range and count.
fn check(a: &FrfArgs) -> Result<()> {
    if !(a.f_min.is_finite() && a.f_min > 0.0) {
        return Err(bad(format!(
            "--f-min {}: must be a positive frequency (Hz)",
            a.f_min
        )));
    }
    if !(a.f_max.is_finite() && a.f_max > a.f_min) {
        return Err(bad(format!(
            "--f-max {}: must be above --f-min {}",
            a.f_max, a.f_min
        )));
    }
    for (flag, v) in [("--f-min", a.f_min), ("--f-max", a.f_max)] {
        if v > MAX_FRF_HZ {
            return Err(bad(format!(
                "{flag} {}: must be a frequency of at most {MAX_FRF_HZ:e} Hz",
                ridega::config::short(v)
            )));
        }
    }
    if a.points < 2 {
        return Err(bad(format!("--points {}: at least 2", a.points)));
    }
    if a.points > MAX_FRF_POINTS {
        return Err(bad(format!(
            "--points {}: at most {MAX_FRF_POINTS}",
            a.points
        )));
    }
    Ok(())
}

/// `--sweep PARAM=V1,V2,...`: one design per value, labelled.
fn parse_sweep(spec: &str, cfg: &ValidConfig) -> Result<Vec<(String, Params)>> {
    let (name, values) = spec
        .split_once('=')
        .ok_or_else(|| bad(format!("--sweep {spec}: expected PARAM=V1,V2,...")))?;
    let name = name.trim();
    if cfg.params().get(name).is_none() {
        return Err(bad(format!(
            "--sweep {spec}: unknown parameter `{name}`; expected one of {}",
            Params::NAMES.join(", ")
        )));
    }
    let mut out = Vec::new();
    for v in values.split(',') {
        let x: f64 = v
            .trim()
            .parse()
            .map_err(|_| bad(format!("--sweep {spec}: `{v}` is not a number")))?;
        if !(x.is_finite() && x > 0.0) {
            return Err(bad(format!("--sweep {spec}: {x} must be a positive value")));
        }
        ridega::config::check_param(name, x).map_err(|e| bad(format!("--sweep {spec}: {e}")))?;
        let mut p = cfg.params();
        p.set(name, x);
        out.push((format!("{name} = {x}"), p));
    }
    Ok(out)
}

/// `--plot`: |z3/q| against lambda, one curve per design (the seed's Fig. 8).
fn write_plot(
    path: &Path,
    a: &FrfArgs,
    cfg: &ValidConfig,
    designs: Vec<(String, Params)>,
) -> Result<()> {
    let models: Vec<(String, Model)> = designs
        .into_iter()
        .map(|(label, p)| (label, Model::new(p, cfg.nonlinear())))
        .collect();
    let sweep = FrequencySweep {
        f_min: a.f_min,
        f_max: a.f_max,
        points: a.points,
    };
    let chart = transmissibility_chart(models.iter().map(|(l, m)| (l.clone(), m)), sweep);
    write_svg("--plot", path, &chart)
}
