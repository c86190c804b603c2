//! `ridega road`: synthesise ISO 8608 random road profiles, compute the IRI of a profile.

use crate::args::TableOrJson;
use crate::error::bad;
use crate::output::csv::CsvText;
use crate::output::{check_output_path, emit, write_output};
use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use ridega::physics::iri::iri as iri_of;
use ridega::physics::road::{Iso8608Road, ProfileRoad, RoadClass, RoadError};
use serde_json::json;
use std::path::{Path, PathBuf};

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
    #[arg(short = 's', long, default_value_t = 1, value_name = "N")]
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
    /// Write to this file instead of standard output, and what made the profile (class, seed,
    /// frequencies, components, version) to FILE.csv.json beside it.
    #[arg(short = 'o', long, value_name = "FILE.csv")]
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
    // The band of a random road, as for a scenario's `n_min` and `n_max`.
    let band = ridega::config::PhysicalRange::WAVENUMBER;
    for (flag, v) in [("--n-min", a.n_min), ("--n-max", a.n_max)] {
        if !band.contains(v) {
            return Err(bad(format!(
                "{flag} {}: must be {band}",
                ridega::config::short(v)
            )));
        }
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
    let mut csv = CsvText::new(["distance_m", "elevation_m"])?;
    for (xi, yi) in x.iter().zip(&y) {
        csv.record([format!("{xi:.6}"), format!("{yi:.9e}")])?;
    }
    match &a.out {
        Some(p) => {
            let meta = metadata_path(p);
            check_output_path("--out", &meta)?;
            let doc = json!({
                "class": class.letter().to_string(),
                "seed": a.seed,
                "length_m": a.length,
                "dx_m": a.dx,
                "n_min": a.n_min,
                "n_max": a.n_max,
                "components": a.components,
                "version": ridega::build::VERSION,
            });
            write_output("--out", p, &csv.into_bytes()?)?;
            write_output(
                "--out",
                &meta,
                format!("{}\n", serde_json::to_string_pretty(&doc)?).as_bytes(),
            )?;
        }
        None => emit(&csv.into_string()?)?,
    }
    Ok(())
}

/// Where `road generate --out FILE` writes what made the profile: `FILE.json` beside it (the
/// CSV itself is a header line and the samples, nothing else).
fn metadata_path(csv: &Path) -> PathBuf {
    let mut name = csv.as_os_str().to_owned();
    name.push(".json");
    PathBuf::from(name)
}

fn iri(a: &IriArgs) -> Result<()> {
    let prof = ProfileRoad::from_csv(Path::new(&a.file))?;
    let v = iri_of(prof.x(), prof.y()).with_context(|| format!("profile {}", a.file.display()))?;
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
