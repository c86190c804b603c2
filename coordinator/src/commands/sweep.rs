//! `ridega sweep`: the sine road of seed eq. 2-3 over a range of lambda = w / w_first (eq. 6),
//! simulated in the time domain, next to the analytic transmissibility, as CSV.

use crate::args::ConfigArgs;
use crate::error::bad;
use crate::output::csv::CsvText;
use crate::output::emit;
use anyhow::{Context, Result};
use clap::Args;
use rayon::prelude::*;
use ridega::config::{
    LoadCase, Method, MetricKind, PhysicalRange, RoadTable, ScenarioCommon, ScenarioTable,
    SineTable, ValidConfig,
};
use ridega::objective::Objective;
use ridega::physics::model::Model;

/// Most lambdas of `sweep --points` (one simulation each).
pub const MAX_SWEEP_POINTS: usize = 100_000;

/// Most time steps of one `sweep` simulation, `--window` / dt: each of the simulations running
/// at once (one per core) keeps its road and response, about 100 bytes a step (1 GB).
pub const MAX_SWEEP_STEPS: f64 = 1e7;

/// `ridega sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Lowest lambda = w / w_first (the paper's eq. 6).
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
    check(a)?;
    let base = a.config.load()?;
    check_window(a, &base)?;
    let model = Model::new(base.params(), base.nonlinear());
    let f1 = model.natural_frequencies()[0];
    let ratio = (a.lambda_max / a.lambda_min).ln() / (a.points - 1) as f64;
    let lambdas: Vec<f64> = (0..a.points)
        .map(|i| a.lambda_min * (ratio * i as f64).exp())
        .collect();
    let rows: Vec<Result<Vec<String>>> = lambdas
        .par_iter()
        .map(|&lambda| sine_row(a, &base, &model, f1, lambda))
        .collect();
    let mut csv = CsvText::new([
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
    ])?;
    for r in rows {
        csv.record(&r?)?;
    }
    emit(&csv.into_string()?)?;
    Ok(())
}

/// The flags that need no config.
fn check(a: &SweepArgs) -> Result<()> {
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
    // A sine scenario's lambda range: a frequency no road excites overflows the response.
    let lambda = PhysicalRange::LAMBDA;
    for (flag, v) in [
        ("--lambda-min", a.lambda_min),
        ("--lambda-max", a.lambda_max),
    ] {
        if !lambda.contains(v) {
            return Err(bad(format!(
                "{flag} {}: must be {lambda}",
                ridega::config::short(v)
            )));
        }
    }
    if !PhysicalRange::HEIGHT.contains(a.height) {
        return Err(bad(format!(
            "--height {}: must be {}",
            ridega::config::short(a.height),
            PhysicalRange::HEIGHT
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
    Ok(())
}

/// `--window`: at least two steps of the config's dt, and bounded.
fn check_window(a: &SweepArgs, base: &ValidConfig) -> Result<()> {
    if !(a.window.is_finite() && a.window >= 2.0 * base.simulation().dt) {
        return Err(bad(format!(
            "--window {}: must be at least two steps",
            a.window
        )));
    }
    let steps = a.window / base.simulation().dt;
    if steps > MAX_SWEEP_STEPS {
        return Err(bad(format!(
            "--window {}: {steps:.3e} steps of simulation.dt = {} s; at most {MAX_SWEEP_STEPS:e} per lambda (memory)",
            a.window, base.simulation().dt
        )));
    }
    Ok(())
}

/// One lambda: the sine scenario simulated, its transmissibility read off the record next to
/// the analytic one, and the metrics, formatted.
fn sine_row(
    a: &SweepArgs,
    base: &ValidConfig,
    model: &Model,
    f1: f64,
    lambda: f64,
) -> Result<Vec<String>> {
    let mut cfg = base.config().clone();
    cfg.simulation.window = a.window;
    cfg.scenarios = vec![ScenarioTable {
        common: ScenarioCommon {
            name: Some(format!("sine-lambda-{lambda:.4}")),
            speed_kmh: 50.0,
            weight: 1.0,
            metric: MetricKind::AccelRatio,
            method: Method::Time,
            window: None,
            dt: None,
            start: None,
            lead_in: None,
        },
        road: RoadTable::Sine(SineTable {
            height: Some(a.height),
            wavelength: None,
            lambda: Some(lambda),
        }),
        vehicle: LoadCase::default(),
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
    crate::text::check_finite(&ev).map_err(|e| bad(format!("lambda {lambda}: {e}")))?;
    let m = &ev.scenarios[0].metrics;
    let f = lambda * f1;
    let row = [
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
    ];
    if let Some(v) = row.iter().find(|v| !v.is_finite()) {
        return Err(bad(format!(
            "lambda {lambda}: the response is {v}, not a number (the model or the step is too \
             extreme for this frequency)"
        )));
    }
    Ok(row.iter().map(|v| format!("{v:.6e}")).collect())
}
