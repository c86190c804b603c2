//! The seed's figures as [`Chart`]s: the plot engine ([`crate::report::plot`]) knows charts, this
//! module knows what the seed plots.

use crate::physics::exposure::{COMFORT_BANDS, DIRECTIVE_ACTION_A8, DIRECTIVE_LIMIT_A8};
use crate::report::plot::{Band, Chart, HLine, Series};

/// The seed's Fig. 10: a design's a_w against the ISO 2631-1 comfort bands (from
/// [`crate::physics::exposure::COMFORT_BANDS`]) and the Directive 2002/44/EC action and limit values as
/// functions of the daily exposure T, a_w allowed = A(8) sqrt(8 h / T), over 0.5-24 h.
pub fn comfort_chart(a_w: f64) -> Chart {
    let mut c = Chart::new(
        "Comfort and exposure (ISO 2631-1, Directive 2002/44/EC)",
        "daily exposure T (h)",
        "a_w (m/s^2)",
    );
    c.log_x = true;
    let hours: Vec<f64> = (0..=60)
        .map(|i| 0.5 * 48f64.powf(i as f64 / 60.0))
        .collect();
    let curve = |a: f64| hours.iter().map(|&t| (t, a * (8.0 / t).sqrt())).collect();
    c.series.push(Series::new(
        format!("action value: {DIRECTIVE_ACTION_A8} sqrt(8 h / T)"),
        curve(DIRECTIVE_ACTION_A8),
    ));
    c.series.push(Series::dashed(
        format!("limit value: {DIRECTIVE_LIMIT_A8} sqrt(8 h / T)"),
        curve(DIRECTIVE_LIMIT_A8),
    ));
    for (lo, hi, label) in COMFORT_BANDS {
        // a_w is never negative: the mildest band starts at 0.
        c.bands.push(Band {
            lo: lo.max(0.0),
            hi,
            label: label.to_owned(),
        });
    }
    // Three decimals, trailing zeros dropped: 0.42 -> "0.42", 0.263820 -> "0.264".
    let shown = format!("{a_w:.3}");
    let shown = shown.trim_end_matches('0').trim_end_matches('.');
    c.hlines.push(HLine {
        y: a_w,
        label: format!("design a_w = {shown} m/s^2"),
    });
    c
}
