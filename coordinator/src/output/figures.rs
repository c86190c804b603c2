//! The seed's figures of one design, as `simulate --plot` draws them and as a finished run
//! writes them into its folder: `fig6-seat-acceleration.svg` (the seat acceleration of every
//! time-domain scenario against time, Fig. 6) and `fig8-transmissibility.svg` (the seat
//! transmissibility |z3 / q| over 0.1-100 Hz, Fig. 8). The charts come from
//! [`ridega::report::figures`]; the same design gives the same bytes.

use super::write_atomic;
use anyhow::Result;
use ridega::config::ValidConfig;
use ridega::objective::Objective;
use ridega::physics::model::{Model, Params};
use ridega::report::figures::{seat_acceleration_chart, transmissibility_chart, FrequencySweep};
use ridega::report::plot::{render, Chart};
use std::path::Path;

/// A run folder's Fig. 6.
pub const FIG6: &str = "fig6-seat-acceleration.svg";
/// A run folder's Fig. 8.
pub const FIG8: &str = "fig8-transmissibility.svg";

/// Fig. 6 of design `p`: one line per time-domain scenario (its record, the lead-in left
/// out); `None` when the config has no time-domain scenario.
pub fn seat_chart(obj: &Objective, p: &Params) -> Option<Chart> {
    let responses: Vec<_> = (0..obj.scenarios().len())
        .filter_map(|i| Some((obj.scenarios()[i].name.as_str(), obj.response(i, p)?.0)))
        .collect();
    if responses.is_empty() {
        return None;
    }
    Some(seat_acceleration_chart(
        responses
            .iter()
            .map(|(name, r)| (*name, r.dt, &r.seat_acc[r.lead..])),
    ))
}

/// Fig. 8 of design `p`: its transmissibility over `ridega frf`'s default sweep.
pub fn transmissibility(cfg: &ValidConfig, p: &Params) -> Chart {
    let m = Model::new(*p, cfg.nonlinear());
    transmissibility_chart([("design".to_string(), &m)], FrequencySweep::DEFAULT)
}

/// The figures of a run's best design `p` as (file name, SVG text): Fig. 6 when the config has
/// a time-domain scenario, and Fig. 8. One simulation per time-domain scenario and one
/// frequency sweep.
pub fn run_figures(
    cfg: &ValidConfig,
    obj: &Objective,
    p: &Params,
) -> Result<Vec<(&'static str, String)>> {
    let charts = seat_chart(obj, p)
        .map(|c| (FIG6, c))
        .into_iter()
        .chain([(FIG8, transmissibility(cfg, p))]);
    charts
        .map(|(name, c)| {
            let svg = render(&c).map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
            Ok((name, svg))
        })
        .collect()
}

/// Writes [`run_figures`] into the run folder `dir` (each file atomically).
pub fn write_run_figures(dir: &Path, cfg: &ValidConfig, obj: &Objective, p: &Params) -> Result<()> {
    for (name, svg) in run_figures(cfg, obj, p)? {
        write_atomic(&dir.join(name), svg.as_bytes())?;
    }
    Ok(())
}
