//! The seed's figures as [`Chart`]s: the plot engine ([`crate::report::plot`]) knows charts, this
//! module knows what the seed plots.

use crate::physics::exposure::{COMFORT_BANDS, DIRECTIVE_ACTION_A8, DIRECTIVE_LIMIT_A8};
use crate::physics::model::Model;
use crate::report::plot::{Band, Chart, HLine, Series};

/// The seed's Fig. 6: the seat acceleration z3'' against time, one line per named trace
/// (a scenario's record: `(name, dt, samples)`, the first sample at t = 0).
pub fn seat_acceleration_chart<'a>(
    traces: impl IntoIterator<Item = (&'a str, f64, &'a [f64])>,
) -> Chart {
    let mut chart = Chart::new(
        "Seat acceleration",
        "time (s)",
        "seat acceleration z3'' (m/s^2)",
    );
    for (name, dt, acc) in traces {
        chart.series.push(Series::new(
            name,
            acc.iter()
                .enumerate()
                .map(|(k, v)| (k as f64 * dt, *v))
                .collect(),
        ));
    }
    chart
}

/// The frequencies of a transmissibility curve: `points` (at least 2) log-spaced from `f_min`
/// to `f_max` (Hz).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrequencySweep {
    /// Lowest frequency (Hz).
    pub f_min: f64,
    /// Highest frequency (Hz).
    pub f_max: f64,
    /// Number of frequencies.
    pub points: usize,
}

impl FrequencySweep {
    /// `ridega frf`'s default sweep: 200 frequencies from 0.1 to 100 Hz.
    pub const DEFAULT: FrequencySweep = FrequencySweep {
        f_min: 0.1,
        f_max: 100.0,
        points: 200,
    };

    /// The i-th frequency (Hz).
    fn at(&self, i: usize) -> f64 {
        let n = self.points.max(2);
        self.f_min * ((self.f_max / self.f_min).ln() * i as f64 / (n - 1) as f64).exp()
    }
}

/// The seed's Fig. 8: the seat transmissibility |z3 / q| against lambda = f / f1 (f1: the
/// first natural frequency of each design), log-log, one curve per labelled design.
pub fn transmissibility_chart<'a>(
    designs: impl IntoIterator<Item = (String, &'a Model)>,
    sweep: FrequencySweep,
) -> Chart {
    let mut chart = Chart::new(
        "Seat transmissibility",
        "lambda = f / f1 (f1: first natural frequency of each design)",
        "|z3 / q|",
    );
    chart.log_x = true;
    chart.log_y = true;
    for (label, m) in designs {
        let f1 = m.natural_frequencies()[0];
        let pts = (0..sweep.points.max(2))
            .map(|i| {
                let f = sweep.at(i);
                (f / f1, m.frf(f).z3_q.norm())
            })
            .collect();
        chart.series.push(Series::new(label, pts));
    }
    chart
}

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::model::{Nonlinear, Params};

    #[test]
    fn the_seat_chart_has_a_line_per_trace_in_time() {
        let a = [0.0, 1.0, -2.0];
        let c = seat_acceleration_chart([("bump", 0.5, &a[..]), ("sine", 0.25, &a[..2])]);
        assert_eq!(c.series.len(), 2);
        assert_eq!(c.series[0].points, [(0.0, 0.0), (0.5, 1.0), (1.0, -2.0)]);
        assert_eq!(c.series[1].name, "sine");
        assert_eq!(c.series[1].points.last(), Some(&(0.25, 1.0)));
    }

    #[test]
    fn the_transmissibility_runs_over_the_sweep_against_lambda() {
        let m = Model::new(Params::seed(), Nonlinear::off());
        let sweep = FrequencySweep::DEFAULT;
        let c = transmissibility_chart([("design".to_string(), &m)], sweep);
        assert!(c.log_x && c.log_y);
        let pts = &c.series[0].points;
        assert_eq!(pts.len(), 200);
        let f1 = m.natural_frequencies()[0];
        assert_eq!(pts[0].0, 0.1 / f1);
        assert!(
            (pts[199].0 * f1 - 100.0).abs() < 1e-9,
            "{}",
            pts[199].0 * f1
        );
        // Near 1 far below the first mode, small far above it.
        assert!(
            (pts[0].1 - 1.0).abs() < 0.05 && pts[199].1 < 1e-2,
            "{pts:?}"
        );
    }
}
