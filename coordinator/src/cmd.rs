//! The `simulate`, `frf` and `road` subcommands.

use crate::csv_out::CsvText;
use crate::output::{check_output_path, emit, num, write_atomic};
use anyhow::{Context, Result};
use clap::{Args, Subcommand, ValueEnum};
use ridega::config::{ConfigError, ValidConfig};
use ridega::objective::{Evaluation, Objective};
use ridega::physics::iri::IriError;
use ridega::physics::road::{Iso8608Road, ProfileRoad, RoadClass, RoadError};
use ridega::physics::wk::wk_magnitude;
use serde_json::json;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Bad input from the user (flags, files): exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);

/// Whether an error is the user's input (config, flags, input files) rather than a failure.
pub fn is_bad_input(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.is::<BadInput>() || c.is::<ConfigError>() || c.is::<RoadError>() || c.is::<IriError>()
    })
}

fn bad(msg: impl Into<String>) -> anyhow::Error {
    anyhow::Error::new(BadInput(msg.into()))
}

/// Config file and overrides, shared by the subcommands that read a config.
#[derive(Debug, Args)]
pub struct ConfigArgs {
    /// The TOML config file.
    #[arg(long, value_name = "FILE")]
    pub config: PathBuf,
    /// Override a config key, e.g. `--set design.ksp=34000` (repeatable; dotted keys, arrays by index).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

impl ConfigArgs {
    /// Loads and validates the config with the overrides applied.
    pub fn load(&self) -> Result<ValidConfig> {
        Ok(ValidConfig::load(&self.config, &self.set)?)
    }
}

/// Output format of `compare`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TableOrJsonOrMd {
    /// Aligned text.
    Table,
    /// One JSON document.
    Json,
    /// Markdown tables.
    Md,
}

/// Output format of `simulate`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TableOrJson {
    /// Human-readable table.
    Table,
    /// One JSON document.
    Json,
}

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
    /// Plot the seat acceleration against time for each scenario (the seed's Fig. 6), SVG.
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
    /// Plot the design's a_w against the ISO 2631-1 comfort bands and the Directive's action
    /// and limit values over daily hours (the seed's Fig. 10), SVG.
    #[arg(long, value_name = "FILE.svg")]
    pub comfort_plot: Option<PathBuf>,
}

/// The JSON document of one evaluation (the `simulate` contract).
pub fn evaluation_json(cfg: &ValidConfig, ev: &Evaluation) -> Result<serde_json::Value> {
    let scenarios: Vec<_> = ev
        .scenarios
        .iter()
        .map(|s| json!({"name": s.name, "method": s.method, "metrics": s.metrics}))
        .collect();
    Ok(json!({
        "version": ridega::VERSION,
        "config_hash": cfg.hash(),
        "seed": cfg.seed,
        "design": ev.design,
        "natural_frequencies_hz": ridega::physics::model::Model::new(ev.design, cfg.nonlinear.to_model()).natural_frequencies(),
        "scenarios": scenarios,
        "objective": ev.objective,
        "exposure": ev.exposure,
        "feasible": ev.feasible,
    }))
}

/// Reads one metric off a record.
type MetricGetter = fn(&ridega::physics::metrics::Metrics) -> f64;

/// The human-readable summary of one evaluation.
pub fn evaluation_table(cfg: &ValidConfig, ev: &Evaluation) -> Result<String> {
    let mut s = String::new();
    let p = &ev.design;
    let _ = writeln!(
        s,
        "design: ksp {} N/m, csp {} Ns/m, kse {} N/m, cse {} Ns/m, damper {:?}{}",
        num(p.ksp),
        num(p.csp),
        num(p.kse),
        num(p.cse),
        p.damper,
        if p.damper == ridega::physics::model::Damper::Hybrid {
            format!(", c_sky {} Ns/m", num(p.c_sky))
        } else {
            String::new()
        }
    );
    let _ = writeln!(s, "config hash {}", cfg.hash());
    let _ = writeln!(s);
    let names: Vec<&str> = ev.scenarios.iter().map(|r| r.name.as_str()).collect();
    let _ = write!(s, "{:<24}", "metric");
    for n in &names {
        let _ = write!(s, " {n:>14}");
    }
    let _ = writeln!(s);
    let rows: [(&str, MetricGetter); 9] = [
        ("accel_ratio", |m| m.accel_ratio),
        ("peak_seat_accel m/s2", |m| m.peak_seat_accel),
        ("rms_seat_accel m/s2", |m| m.rms_seat_accel),
        ("wk_rms m/s2", |m| m.wk_rms),
        ("vdv m/s1.75", |m| m.vdv),
        ("mtvv m/s2", |m| m.mtvv),
        ("crest_factor", |m| m.crest_factor),
        ("max_tyre_deflection m", |m| m.max_tyre_deflection),
        ("max_suspension_travel m", |m| m.max_suspension_travel),
    ];
    for (label, f) in rows {
        let _ = write!(s, "{label:<24}");
        for r in &ev.scenarios {
            let _ = write!(s, " {:>14}", num(f(&r.metrics)));
        }
        let _ = writeln!(s);
    }
    let o = &ev.objective;
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "objective {} = raw {} x exposure weight {} x (1 + penalty {})",
        num(o.value),
        num(o.raw),
        num(o.exposure_weight),
        num(o.penalty)
    );
    let e = &ev.exposure;
    let _ = writeln!(
        s,
        "exposure ({:?}, {} h/day): a_w {} m/s2, points {}, zone {:?}, A(8) {} m/s2, hours to action {}, to limit {}",
        e.standard,
        num(e.hours),
        num(e.a_w),
        num(e.points),
        e.zone,
        num(e.a8),
        num(e.hours_to_action),
        num(e.hours_to_limit)
    );
    let _ = writeln!(s, "comfort (ISO 2631-1): {}", e.comfort.join(", "));
    let _ = writeln!(s, "feasible: {}", ev.feasible);
    Ok(s)
}

fn plot_svg(chart: &ridega::report::plot::Chart) -> Result<String> {
    ridega::report::plot::render(chart).map_err(|e| anyhow::anyhow!("plot: {e}"))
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
        let mut csv = CsvText::new(["scenario", "t", "q", "z1", "z2", "z3", "seat_acc"])?;
        for i in 0..obj.scenarios().len() {
            let Some((r, ex)) = obj.response(i, &p) else {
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
        write_atomic(path, &csv.into_bytes()?)?;
    }
    if let Some(path) = &a.plot {
        let mut chart = ridega::report::plot::Chart::new(
            "Seat acceleration",
            "time (s)",
            "seat acceleration z3'' (m/s^2)",
        );
        for i in 0..obj.scenarios().len() {
            let Some((r, _)) = obj.response(i, &p) else {
                continue;
            };
            chart.series.push(ridega::report::plot::Series {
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
                "--plot: the config has no time-domain scenario to plot".to_string(),
            ));
        }
        write_atomic(path, plot_svg(&chart)?.as_bytes())?;
    }
    if let Some(path) = &a.comfort_plot {
        write_atomic(
            path,
            plot_svg(&ridega::report::figures::comfort_chart(ev.exposure.a_w))?.as_bytes(),
        )?;
    }
    match a.format {
        TableOrJson::Json => emit(&format!(
            "{}\n",
            serde_json::to_string_pretty(&evaluation_json(&cfg, &ev)?)?
        ))?,
        TableOrJson::Table => emit(&evaluation_table(&cfg, &ev)?)?,
    }
    Ok(())
}

/// Output format of `frf`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CsvOrJson {
    /// CSV with the natural frequencies in a leading comment line.
    Csv,
    /// One JSON document.
    Json,
}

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
    /// Plot the seat transmissibility |z3/q| against lambda (the seed's Fig. 8), SVG.
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
    /// With --plot: one curve per value of a parameter, e.g. `csp=1800,2150,2500`.
    #[arg(long, value_name = "PARAM=V1,V2,...", requires = "plot")]
    pub sweep: Option<String>,
}

/// Most frequencies of `frf --points` (each row is kept until written).
pub const MAX_FRF_POINTS: usize = 1_000_000;

/// Most lambdas of `sweep --points` (one simulation each).
pub const MAX_SWEEP_POINTS: usize = 100_000;

/// Most time steps of one `sweep` simulation, `--window` / dt: each of the simulations running
/// at once (one per core) keeps its road and response, about 100 bytes a step (1 GB).
pub const MAX_SWEEP_STEPS: f64 = 1e7;

/// Runs `frf`.
pub fn frf(a: &FrfArgs) -> Result<()> {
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
    if a.points < 2 {
        return Err(bad(format!("--points {}: at least 2", a.points)));
    }
    if a.points > MAX_FRF_POINTS {
        return Err(bad(format!(
            "--points {}: at most {MAX_FRF_POINTS}",
            a.points
        )));
    }
    if let Some(p) = &a.plot {
        check_output_path("--plot", p)?;
    }
    let cfg = a.config.load()?;
    let model = ridega::physics::model::Model::new(cfg.params(), cfg.nonlinear.to_model());
    let fnat = model.natural_frequencies();
    if let Some(path) = &a.plot {
        let sweep: Vec<(String, ridega::physics::model::Params)> = match &a.sweep {
            None => vec![("design".to_string(), cfg.params())],
            Some(spec) => {
                let (name, values) = spec
                    .split_once('=')
                    .ok_or_else(|| bad(format!("--sweep {spec}: expected PARAM=V1,V2,...")))?;
                let name = name.trim();
                if cfg.params().get(name).is_none() {
                    return Err(bad(format!(
                        "--sweep {spec}: unknown parameter `{name}`; expected one of {}",
                        ridega::physics::model::Params::NAMES.join(", ")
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
                    let mut p = cfg.params();
                    p.set(name, x);
                    out.push((format!("{name} = {x}"), p));
                }
                out
            }
        };
        let mut chart = ridega::report::plot::Chart::new(
            "Seat transmissibility",
            "lambda = f / f1 (f1: first natural frequency of each design)",
            "|z3 / q|",
        );
        chart.log_x = true;
        chart.log_y = true;
        for (label, p) in sweep {
            let m = ridega::physics::model::Model::new(p, cfg.nonlinear.to_model());
            let f1 = m.natural_frequencies()[0];
            let pts = (0..a.points.max(2))
                .map(|i| {
                    let f = a.f_min
                        * ((a.f_max / a.f_min).ln() * i as f64 / (a.points.max(2) - 1) as f64)
                            .exp();
                    (f / f1, m.frf(f).z3_q.norm())
                })
                .collect();
            chart.series.push(ridega::report::plot::Series {
                name: label,
                points: pts,
                dashed: false,
            });
        }
        write_atomic(path, plot_svg(&chart)?.as_bytes())?;
    }
    let ratio = (a.f_max / a.f_min).ln() / (a.points - 1) as f64;
    let rows: Vec<_> = (0..a.points)
        .map(|i| {
            let f = a.f_min * (ratio * i as f64).exp();
            let r = model.frf(f);
            (f, f / fnat[0], r, wk_magnitude(f))
        })
        .collect();
    match a.format {
        CsvOrJson::Csv => {
            let mut csv = CsvText::with_comments(
                format!(
                    "# natural_frequencies_hz: {:.6}, {:.6}, {:.6}\n",
                    fnat[0], fnat[1], fnat[2]
                ),
                [
                    "f_hz",
                    "lambda",
                    "z3_q",
                    "z3_q_phase_deg",
                    "travel_q",
                    "tyre_q",
                    "wk",
                ],
            )?;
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
            emit(&csv.into_string()?)?;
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
            emit(&format!("{}\n", serde_json::to_string_pretty(&doc)?))?;
        }
    }
    Ok(())
}

/// `ridega road ...`.
#[derive(Debug, Subcommand)]
pub enum RoadCommand {
    /// Synthesise an ISO 8608 random profile (CSV: distance_m,elevation_m).
    Generate(GenerateArgs),
    /// International Roughness Index (m/km) of a profile CSV (distance m, elevation m).
    Iri(IriArgs),
}

/// `ridega road generate`.
#[derive(Debug, Args)]
pub struct GenerateArgs {
    /// Road class A..H.
    #[arg(long)]
    pub class: String,
    /// Profile length (m).
    #[arg(long, allow_negative_numbers = true, value_name = "M")]
    pub length: f64,
    /// Seed of the random phases.
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub seed: u64,
    /// Sample spacing (m).
    #[arg(
        long,
        allow_negative_numbers = true,
        default_value_t = 0.05,
        value_name = "M"
    )]
    pub dx: f64,
    /// Lowest spatial frequency (cycles/m).
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.01)]
    pub n_min: f64,
    /// Highest spatial frequency (cycles/m).
    #[arg(long, allow_negative_numbers = true, default_value_t = 10.0)]
    pub n_max: f64,
    /// Number of cosine components.
    #[arg(long, default_value_t = 1000)]
    pub components: usize,
    /// Write to this file instead of standard output.
    #[arg(long, value_name = "FILE.csv")]
    pub out: Option<PathBuf>,
}

/// `ridega road iri`.
#[derive(Debug, Args)]
pub struct IriArgs {
    /// Profile CSV: distance (m), elevation (m).
    pub file: PathBuf,
    /// Output format.
    #[arg(long, value_enum, default_value_t = TableOrJson::Table)]
    pub format: TableOrJson,
}

/// Runs `road ...`.
pub fn road(c: &RoadCommand) -> Result<()> {
    match c {
        RoadCommand::Generate(a) => generate(a),
        RoadCommand::Iri(a) => iri(a),
    }
}

fn generate(a: &GenerateArgs) -> Result<()> {
    if let Some(o) = &a.out {
        check_output_path("--out", o)?;
    }
    let class: RoadClass = a
        .class
        .parse()
        .map_err(|e: RoadError| bad(format!("--class {}: {e}", a.class)))?;
    if !(a.length.is_finite() && a.length > 0.0) {
        return Err(bad(format!(
            "--length {}: must be a positive length (m)",
            a.length
        )));
    }
    if !(a.dx.is_finite() && a.dx > 0.0 && a.dx <= a.length) {
        return Err(bad(format!(
            "--dx {}: must be positive and at most --length",
            a.dx
        )));
    }
    if a.length / a.dx > 5e7 {
        return Err(bad(format!(
            "--dx {}: --length / --dx = {:.3e} samples; at most 5e7",
            a.dx,
            a.length / a.dx
        )));
    }
    let road = Iso8608Road::try_new(class, a.seed, a.n_min, a.n_max, a.components)
        .map_err(|e| bad(format!("--n-min/--n-max/--components: {e}")))?;
    if a.dx > 0.5 / a.n_max {
        return Err(bad(format!(
            "--dx {}: must be at most 1 / (2 n_max) = {} m to resolve the highest frequency",
            a.dx,
            0.5 / a.n_max
        )));
    }
    let (x, y) = road.sample_profile(a.length, a.dx);
    let mut csv = CsvText::with_comments(
        format!(
            "# ISO 8608 class {} road, seed {}, n {}..{} cycles/m, {} components, ridega {}\n",
            class.letter(),
            a.seed,
            a.n_min,
            a.n_max,
            a.components,
            ridega::VERSION
        ),
        ["distance_m", "elevation_m"],
    )?;
    for (xi, yi) in x.iter().zip(&y) {
        csv.record([format!("{xi:.6}"), format!("{yi:.9e}")])?;
    }
    match &a.out {
        Some(p) => write_atomic(p, &csv.into_bytes()?)?,
        None => emit(&csv.into_string()?)?,
    }
    Ok(())
}

fn iri(a: &IriArgs) -> Result<()> {
    let prof = ProfileRoad::from_csv(Path::new(&a.file))?;
    let v = ridega::physics::iri::iri(prof.x(), prof.y())
        .with_context(|| format!("profile {}", a.file.display()))?;
    match a.format {
        TableOrJson::Table => emit(&format!(
            "IRI {v:.4} m/km over {:.2} m ({} points)\n",
            prof.length(),
            prof.x().len()
        ))?,
        TableOrJson::Json => emit(&format!(
            "{}\n",
            serde_json::to_string_pretty(
                &json!({"iri_m_per_km": v, "length_m": prof.length(), "points": prof.x().len()})
            )?
        ))?,
    }
    Ok(())
}

/// `ridega sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Lowest lambda = w / w_first (seed eq. 6).
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.2)]
    pub lambda_min: f64,
    /// Highest lambda.
    #[arg(long, allow_negative_numbers = true, default_value_t = 5.0)]
    pub lambda_max: f64,
    /// Number of log-spaced lambdas.
    #[arg(long, default_value_t = 40, value_name = "N")]
    pub points: usize,
    /// Sine road height h, peak to peak (m).
    #[arg(
        long,
        allow_negative_numbers = true,
        default_value_t = 0.01,
        value_name = "M"
    )]
    pub height: f64,
    /// Simulated window per lambda (s); the response starts in its steady state, so the
    /// transmissibility is read over the whole window.
    #[arg(
        long,
        allow_negative_numbers = true,
        default_value_t = 20.0,
        value_name = "S"
    )]
    pub window: f64,
}

/// Runs `sweep`: the time-domain response to the sine road of seed eq. 2-3 over a range of
/// lambda, next to the analytic transmissibility, as CSV.
pub fn sweep(a: &SweepArgs) -> Result<()> {
    use rayon::prelude::*;
    use ridega::config::{Method, MetricKind, RoadKind, ScenarioTable};
    if !(a.lambda_min.is_finite() && a.lambda_min > 0.0) {
        return Err(bad(format!(
            "--lambda-min {}: must be positive",
            a.lambda_min
        )));
    }
    if !(a.lambda_max.is_finite() && a.lambda_max > a.lambda_min) {
        return Err(bad(format!(
            "--lambda-max {}: must be above --lambda-min {}",
            a.lambda_max, a.lambda_min
        )));
    }
    if a.points < 2 {
        return Err(bad(format!("--points {}: at least 2", a.points)));
    }
    if a.points > MAX_SWEEP_POINTS {
        return Err(bad(format!(
            "--points {}: at most {MAX_SWEEP_POINTS} (one simulation each)",
            a.points
        )));
    }
    if !(a.height.is_finite() && a.height > 0.0) {
        return Err(bad(format!(
            "--height {}: must be a positive height (m)",
            a.height
        )));
    }
    let base = a.config.load()?;
    if !(a.window.is_finite() && a.window >= 2.0 * base.simulation.dt) {
        return Err(bad(format!(
            "--window {}: must be at least two steps",
            a.window
        )));
    }
    let steps = a.window / base.simulation.dt;
    if steps > MAX_SWEEP_STEPS {
        return Err(bad(format!(
            "--window {}: {steps:.3e} steps of simulation.dt = {} s; at most {MAX_SWEEP_STEPS:e} per lambda (memory)",
            a.window, base.simulation.dt
        )));
    }
    let model = ridega::physics::model::Model::new(base.params(), base.nonlinear.to_model());
    let f1 = model.natural_frequencies()[0];
    let ratio = (a.lambda_max / a.lambda_min).ln() / (a.points - 1) as f64;
    let lambdas: Vec<f64> = (0..a.points)
        .map(|i| a.lambda_min * (ratio * i as f64).exp())
        .collect();
    let rows: Vec<Result<Vec<String>>> = lambdas
        .par_iter()
        .map(|&lambda| {
            let mut cfg = base.config().clone();
            cfg.simulation.window = a.window;
            cfg.scenarios = vec![ScenarioTable {
                name: Some(format!("sine-lambda-{lambda:.4}")),
                road: RoadKind::Sine,
                speed_kmh: 50.0,
                weight: 1.0,
                metric: MetricKind::AccelRatio,
                method: Method::Time,
                window: None,
                dt: None,
                height: Some(a.height),
                length: None,
                correction: None,
                wavelength: None,
                lambda: Some(lambda),
                class: None,
                road_seed: None,
                components: None,
                n_min: None,
                n_max: None,
                path: None,
                start: None,
                lead_in: None,
            }];
            let cfg = cfg.validate()?;
            let obj = Objective::new(&cfg)?;
            let p = cfg.params();
            let ev = obj.evaluate(&p);
            let (r, _) = obj
                .response(0, &p)
                .context("sine scenario is time-domain")?;
            // The sine road starts in its steady state: the whole record is periodic.
            let (lo, hi) = r.z3[r.lead..]
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
                    (l.min(v), h.max(v))
                });
            let m = &ev.scenarios[0].metrics;
            let f = lambda * f1;
            Ok([
                lambda,
                f,
                (hi - lo) / a.height,
                model.frf(f).z3_q.norm(),
                m.accel_ratio,
                m.peak_seat_accel,
                m.rms_seat_accel,
                m.wk_rms,
                m.max_tyre_deflection,
                m.max_suspension_travel,
            ]
            .iter()
            .map(|v| format!("{v:.6e}"))
            .collect())
        })
        .collect();
    let mut csv = CsvText::with_comments(
        format!(
            "# sine road h = {} m, window {} s, first natural frequency {f1:.6} Hz\n",
            a.height, a.window
        ),
        [
            "lambda",
            "f_hz",
            "transmissibility_time",
            "transmissibility_analytic",
            "accel_ratio",
            "peak_seat_accel",
            "rms_seat_accel",
            "wk_rms",
            "max_tyre_deflection",
            "max_suspension_travel",
        ],
    )?;
    for r in rows {
        csv.record(&r?)?;
    }
    emit(&csv.into_string()?)?;
    Ok(())
}
