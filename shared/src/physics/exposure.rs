//! Daily vibration exposure: points, zones, allowed hours and comfort bands.
//!
//! This module owns the step from a weighted acceleration a_w (m/s^2) and a daily exposure time
//! to the numbers every result reports (points, zone, A(8), hours to the action and limit values,
//! ISO 2631-1 comfort bands) and to the exposure weight the objective multiplies by. Two standards
//! are supported, both reduced to "points" with the action value at 100 so one weight rule
//! serves both:
//!
//! - [`Standard::Hse`], the seed's Table II: the HSE exposure-points ready reckoner,
//!   points = 2 a^2 t (a in m/s^2, t in h), action 100 and limit 400 points. The table itself ships
//!   as data (`configs/exposure/hse-table2.csv`, [`ReadyReckoner`]) and the tests check every cell
//!   against the formula, so the formula used here and the table the seed printed cannot drift.
//! - [`Standard::Directive`], Directive 2002/44/EC whole-body vibration: A(8) = a_w sqrt(T / 8 h),
//!   action 0.5 m/s^2 and limit 1.15 m/s^2; points = 100 (A(8) / 0.5)^2 (HSE's whole-body
//!   points), so the action value is 100 points and the limit 529.
//!
//! Everything here is a closed-form function of its arguments and cannot fail; only parsing a
//! ready-reckoner text returns errors ([`ExposureError`]).

/// HSE action value in exposure points.
pub const HSE_ACTION_POINTS: f64 = 100.0;
/// HSE limit value in exposure points.
pub const HSE_LIMIT_POINTS: f64 = 400.0;
/// Directive 2002/44/EC whole-body daily exposure action value, A(8) (m/s^2).
pub const DIRECTIVE_ACTION_A8: f64 = 0.5;
/// Directive 2002/44/EC whole-body daily exposure limit value, A(8) (m/s^2).
pub const DIRECTIVE_LIMIT_A8: f64 = 1.15;
/// Directive 2002/44/EC whole-body VDV action value (m/s^1.75).
pub const VDV_ACTION: f64 = 9.1;
/// Directive 2002/44/EC whole-body VDV limit value (m/s^1.75).
pub const VDV_LIMIT: f64 = 21.0;
/// Reference duration of A(8) (h).
pub const REFERENCE_HOURS: f64 = 8.0;

/// The ready reckoner shipped with the crate (seed Table II).
const BUNDLED_TABLE: &str = include_str!("../../../configs/exposure/hse-table2.csv");

/// The exposure standard a result is assessed against (config value `hse` or `directive`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Standard {
    /// HSE exposure points, 2 a^2 t (seed Table II); action 100, limit 400 points. The default.
    #[default]
    Hse,
    /// Directive 2002/44/EC whole body, A(8); action 0.5 m/s^2 (100 points), limit 1.15 m/s^2
    /// (529 points).
    Directive,
}

impl Standard {
    /// Exposure points of a_w (m/s^2) for `hours` (h) a day.
    pub fn points(self, a_w: f64, hours: f64) -> f64 {
        match self {
            Standard::Hse => 2.0 * a_w * a_w * hours,
            Standard::Directive => {
                let r = a8(a_w, hours) / DIRECTIVE_ACTION_A8;
                HSE_ACTION_POINTS * r * r
            }
        }
    }

    /// The action value in points (100 for both standards).
    pub fn action_points(self) -> f64 {
        HSE_ACTION_POINTS
    }

    /// The limit value in points (400 for HSE, 100 (1.15 / 0.5)^2 = 529 for the Directive).
    pub fn limit_points(self) -> f64 {
        match self {
            Standard::Hse => HSE_LIMIT_POINTS,
            Standard::Directive => {
                let r = DIRECTIVE_LIMIT_A8 / DIRECTIVE_ACTION_A8;
                HSE_ACTION_POINTS * r * r
            }
        }
    }

    /// Zone of a points value: green below the action value, red above the limit, yellow
    /// between (both boundaries inclusive). NaN is red: an undefined exposure is not safe.
    pub fn zone(self, points: f64) -> Zone {
        if points < self.action_points() {
            Zone::Green
        } else if points <= self.limit_points() {
            Zone::Yellow
        } else {
            Zone::Red
        }
    }

    /// Daily hours at a_w (m/s^2) until `points` are reached: HSE t = P / (2 a^2); Directive
    /// T = 8 h (a / a_w)^2 with a the A(8) that gives P. `f64::INFINITY` for a_w = 0.
    pub fn hours_to_points(self, a_w: f64, points: f64) -> f64 {
        match self {
            Standard::Hse => points / (2.0 * a_w * a_w),
            Standard::Directive => {
                let a = DIRECTIVE_ACTION_A8 * (points / HSE_ACTION_POINTS).sqrt();
                REFERENCE_HOURS * (a / a_w) * (a / a_w)
            }
        }
    }

    /// Daily hours at a_w (m/s^2) until the action value is reached.
    pub fn hours_to_action(self, a_w: f64) -> f64 {
        match self {
            Standard::Hse => self.hours_to_points(a_w, HSE_ACTION_POINTS),
            Standard::Directive => hours_to_a8(a_w, DIRECTIVE_ACTION_A8),
        }
    }

    /// Daily hours at a_w (m/s^2) until the limit value is reached.
    pub fn hours_to_limit(self, a_w: f64) -> f64 {
        match self {
            Standard::Hse => self.hours_to_points(a_w, HSE_LIMIT_POINTS),
            Standard::Directive => hours_to_a8(a_w, DIRECTIVE_LIMIT_A8),
        }
    }
}

/// T = 8 h (a8 / a_w)^2, the daily hours at which A(8) reaches `a8`.
fn hours_to_a8(a_w: f64, a8: f64) -> f64 {
    let r = a8 / a_w;
    REFERENCE_HOURS * r * r
}

/// Traffic-light zone of an exposure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Zone {
    /// Below the action value.
    Green,
    /// At or above the action value, at or below the limit value.
    Yellow,
    /// Above the limit value.
    Red,
}

/// The exposure assessment of one result. The first six fields (names and order) are a JSON
/// contract. Hours are `f64::INFINITY` when a_w = 0 (never reached); serde_json writes that as
/// `null`, which JSON callers map back.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Exposure {
    /// Weighted RMS acceleration a_w assessed (m/s^2).
    pub a_w: f64,
    /// Exposure points under `standard` for `hours` a day (points; action value = 100).
    pub points: f64,
    /// Zone of `points` under `standard`.
    pub zone: Zone,
    /// A(8) = a_w sqrt(hours / 8 h), daily exposure normalised to 8 h (m/s^2).
    pub a8: f64,
    /// Daily hours at a_w before the action value is reached (h).
    pub hours_to_action: f64,
    /// Daily hours at a_w before the limit value is reached (h).
    pub hours_to_limit: f64,
    /// Standard the points and zone follow.
    pub standard: Standard,
    /// Daily exposure time assessed (h).
    pub hours: f64,
    /// ISO 2631-1 comfort bands containing a_w (see [`comfort_bands`]).
    pub comfort: Vec<String>,
}

/// Assesses a weighted acceleration a_w (m/s^2, >= 0) for `hours` (h, >= 0) a day under
/// `standard`. For a_w = 0 the hours to the action and limit values are `f64::INFINITY`.
pub fn assess(a_w: f64, hours: f64, standard: Standard) -> Exposure {
    let points = standard.points(a_w, hours);
    Exposure {
        a_w,
        points,
        zone: standard.zone(points),
        a8: a8(a_w, hours),
        hours_to_action: standard.hours_to_action(a_w),
        hours_to_limit: standard.hours_to_limit(a_w),
        standard,
        hours,
        comfort: comfort_bands(a_w).into_iter().map(String::from).collect(),
    }
}

/// The exposure weight of the objective: w = max(1, points / points at the action value).
/// Designs below the action value are not penalised; above it the weight grows with the dose.
/// A NaN `points` gives NaN, so a broken evaluation is never mistaken for a safe one.
pub fn weight(e: &Exposure) -> f64 {
    let r = e.points / e.standard.action_points();
    if r.is_nan() {
        f64::NAN
    } else {
        r.max(1.0)
    }
}

/// ISO 2631-1 Annex C comfort bands (overlapping) containing a_w (m/s^2). Each band is a
/// half-open interval [lo, hi), so a value can lie in two bands.
pub const COMFORT_BANDS: [(f64, f64, &str); 6] = [
    (f64::NEG_INFINITY, 0.315, "not uncomfortable"),
    (0.315, 0.63, "a little uncomfortable"),
    (0.5, 1.0, "fairly uncomfortable"),
    (0.8, 1.6, "uncomfortable"),
    (1.25, 2.5, "very uncomfortable"),
    (2.0, f64::INFINITY, "extremely uncomfortable"),
];

/// The ISO 2631-1 comfort bands that contain a_w (m/s^2), mildest first: < 0.315 "not
/// uncomfortable", 0.315-0.63 "a little uncomfortable", 0.5-1 "fairly uncomfortable", 0.8-1.6
/// "uncomfortable", 1.25-2.5 "very uncomfortable", > 2 "extremely uncomfortable". The bands
/// overlap, so one or two are returned (each band includes its lower bound); none for NaN.
pub fn comfort_bands(a_w: f64) -> Vec<&'static str> {
    COMFORT_BANDS
        .iter()
        .filter(|(lo, hi, _)| *lo <= a_w && a_w < *hi)
        .map(|(_, _, name)| *name)
        .collect()
}

/// A(8) = a_w sqrt(hours / 8 h): the daily exposure normalised to 8 h (m/s^2), from a_w (m/s^2)
/// and the daily exposure time (h).
pub fn a8(a_w: f64, hours: f64) -> f64 {
    a_w * (hours / REFERENCE_HOURS).sqrt()
}

/// A VDV checked against the Directive's whole-body VDV action and limit values.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct VdvCheck {
    /// The vibration dose value checked (m/s^1.75).
    pub vdv: f64,
    /// Green below 9.1, yellow 9.1-21, red above 21 m/s^1.75.
    pub zone: Zone,
    /// `vdv` >= the action value 9.1 m/s^1.75.
    pub exceeds_action: bool,
    /// `vdv` > the limit value 21 m/s^1.75.
    pub exceeds_limit: bool,
}

/// Checks a daily VDV (m/s^1.75) against the action (9.1) and limit (21) values.
pub fn assess_vdv(vdv: f64) -> VdvCheck {
    let zone = if vdv < VDV_ACTION {
        Zone::Green
    } else if vdv <= VDV_LIMIT {
        Zone::Yellow
    } else {
        Zone::Red
    };
    VdvCheck {
        vdv,
        zone,
        exceeds_action: zone != Zone::Green,
        exceeds_limit: zone == Zone::Red,
    }
}

/// Errors of parsing a ready-reckoner table. Lines are 1-based, columns 1-based.
#[derive(Debug, thiserror::Error)]
pub enum ExposureError {
    /// The text holds no header row.
    #[error("ready reckoner: no header row (expected `magnitude_ms2,0.25h,...`)")]
    NoHeader,
    /// A header cell is not an exposure time like `0.5h`.
    #[error("ready reckoner: header column {column}: `{text}` is not an exposure time like `2h`")]
    BadHours {
        /// Column of the bad cell.
        column: usize,
        /// The cell's text.
        text: String,
    },
    /// A header with no hour columns.
    #[error("ready reckoner: the header has no exposure-time columns")]
    NoHours,
    /// A data cell is not a number.
    #[error("ready reckoner: line {line}, column {column}: `{text}` is not a number")]
    BadNumber {
        /// Line of the bad cell.
        line: usize,
        /// Column of the bad cell.
        column: usize,
        /// The cell's text.
        text: String,
    },
    /// A data row with a different number of cells than the header.
    #[error("ready reckoner: line {line} has {found} cells, the header has {expected}")]
    RowLength {
        /// Line of the row.
        line: usize,
        /// Cells in the header.
        expected: usize,
        /// Cells in the row.
        found: usize,
    },
    /// A header but no data rows.
    #[error("ready reckoner: no magnitude rows")]
    NoRows,
}

/// The ready reckoner is the bundled table, not the user's input: a problem in it is a failure.
impl crate::error::BadInput for ExposureError {
    fn is_bad_input(&self) -> bool {
        false
    }
}

/// An exposure-points ready reckoner: points for each (magnitude, daily hours) pair.
#[derive(Debug, Clone, PartialEq)]
pub struct ReadyReckoner {
    /// Vibration magnitudes of the rows (m/s^2).
    pub magnitudes: Vec<f64>,
    /// Daily exposure times of the columns (h).
    pub hours: Vec<f64>,
    /// Points, `points[row][column]` for `magnitudes[row]` and `hours[column]`.
    pub points: Vec<Vec<f64>>,
}

impl ReadyReckoner {
    /// Parses a CSV table: `#` comment lines and blank lines are skipped; the first other line
    /// is the header (a label, then exposure times such as `0.25h`, `8h`); each further line is a
    /// magnitude (m/s^2) followed by one points value per time.
    pub fn parse(text: &str) -> Result<ReadyReckoner, ExposureError> {
        let mut rows = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
        let (_, header) = rows.next().ok_or(ExposureError::NoHeader)?;
        let hours = header
            .split(',')
            .enumerate()
            .skip(1)
            .map(|(i, cell)| {
                let cell = cell.trim();
                cell.strip_suffix('h')
                    .and_then(|v| v.trim().parse::<f64>().ok())
                    .ok_or_else(|| ExposureError::BadHours {
                        column: i + 1,
                        text: cell.to_string(),
                    })
            })
            .collect::<Result<Vec<f64>, _>>()?;
        if hours.is_empty() {
            return Err(ExposureError::NoHours);
        }
        let mut magnitudes = Vec::new();
        let mut points = Vec::new();
        for (line, row) in rows {
            let cells = row
                .split(',')
                .enumerate()
                .map(|(i, cell)| {
                    let cell = cell.trim();
                    cell.parse::<f64>().map_err(|_| ExposureError::BadNumber {
                        line,
                        column: i + 1,
                        text: cell.to_string(),
                    })
                })
                .collect::<Result<Vec<f64>, _>>()?;
            if cells.len() != hours.len() + 1 {
                return Err(ExposureError::RowLength {
                    line,
                    expected: hours.len() + 1,
                    found: cells.len(),
                });
            }
            magnitudes.push(cells[0]);
            points.push(cells[1..].to_vec());
        }
        if magnitudes.is_empty() {
            return Err(ExposureError::NoRows);
        }
        Ok(ReadyReckoner {
            magnitudes,
            hours,
            points,
        })
    }

    /// The table shipped with the crate (`configs/exposure/hse-table2.csv`, seed Table II).
    /// It is embedded at compile time and a test parses it, so this returns `Ok` in any build
    /// that passed the tests; it returns a `Result` rather than panicking because the library
    /// does not unwrap.
    pub fn bundled() -> Result<ReadyReckoner, ExposureError> {
        ReadyReckoner::parse(BUNDLED_TABLE)
    }

    /// The points the table prints for magnitude `a` (m/s^2) and `hours` (h), if both are one of
    /// its rows and columns (matched to a relative 1e-9). No interpolation: for other values use
    /// [`Standard::points`], which the table is checked against.
    pub fn lookup(&self, a: f64, hours: f64) -> Option<f64> {
        let near = |x: f64, y: f64| (x - y).abs() <= 1e-9 * y.abs().max(1.0);
        let row = self.magnitudes.iter().position(|m| near(*m, a))?;
        let col = self.hours.iter().position(|h| near(*h, hours))?;
        self.points.get(row)?.get(col).copied()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * b.abs().max(1.0)
    }

    #[test]
    fn bundled_table_layout() -> Result<(), ExposureError> {
        let t = ReadyReckoner::bundled()?;
        assert_eq!(
            t.magnitudes,
            [2.5, 3.0, 3.5, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 12.0, 14.0, 16.0, 20.0]
        );
        assert_eq!(t.hours, [0.25, 0.5, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0]);
        assert_eq!(t.points.len(), t.magnitudes.len());
        assert!(t.points.iter().all(|r| r.len() == t.hours.len()));
        // Corners and HSE's own worked example (5 m/s^2 for 3 h = 150 points).
        assert_eq!(t.lookup(2.5, 0.25), Some(3.0));
        assert_eq!(t.lookup(20.0, 8.0), Some(6400.0));
        assert_eq!(t.lookup(5.0, 3.0), Some(150.0));
        assert_eq!(t.lookup(2.5, 8.0), Some(100.0));
        assert_eq!(t.lookup(2.6, 8.0), None);
        assert_eq!(t.lookup(2.5, 7.0), None);
        Ok(())
    }

    #[test]
    fn every_table_cell_is_the_hse_formula_rounded_to_an_integer() -> Result<(), ExposureError> {
        // HSE prints integer points; the bundled table rounds 2 a^2 t to the nearest integer.
        let t = ReadyReckoner::bundled()?;
        for (a, row) in t.magnitudes.iter().zip(&t.points) {
            for (h, cell) in t.hours.iter().zip(row) {
                let exact = Standard::Hse.points(*a, *h);
                assert!(
                    (cell - exact).abs() <= 0.5,
                    "{a} m/s^2 {h} h: {cell} vs {exact}"
                );
                assert_eq!(cell.fract(), 0.0, "{a} m/s^2 {h} h: {cell} not an integer");
            }
        }
        Ok(())
    }

    #[test]
    fn table_zones_follow_the_100_400_thresholds() -> Result<(), ExposureError> {
        let t = ReadyReckoner::bundled()?;
        let zone = |a, h| t.lookup(a, h).map(|p| Standard::Hse.zone(p));
        assert_eq!(zone(4.0, 3.0), Some(Zone::Green)); // 96
        assert_eq!(zone(2.5, 8.0), Some(Zone::Yellow)); // 100: the action value
        assert_eq!(zone(5.0, 8.0), Some(Zone::Yellow)); // 400: the limit value
        assert_eq!(zone(6.0, 8.0), Some(Zone::Red)); // 576
        assert_eq!(zone(20.0, 0.5), Some(Zone::Yellow)); // 400
        assert_eq!(zone(20.0, 1.0), Some(Zone::Red)); // 800
                                                      // Rounding never moves a cell across a threshold: printed and exact zones agree.
        for (a, row) in t.magnitudes.iter().zip(&t.points) {
            for (h, cell) in t.hours.iter().zip(row) {
                let exact = Standard::Hse.points(*a, *h);
                assert_eq!(
                    Standard::Hse.zone(*cell),
                    Standard::Hse.zone(exact),
                    "{a} {h}"
                );
            }
        }
        Ok(())
    }

    #[test]
    fn parse_errors_name_the_bad_place() {
        assert!(matches!(
            ReadyReckoner::parse("# only a comment\n\n"),
            Err(ExposureError::NoHeader)
        ));
        assert!(matches!(
            ReadyReckoner::parse("m,1h,2x\n1,2,3\n"),
            Err(ExposureError::BadHours { column: 3, .. })
        ));
        assert!(matches!(
            ReadyReckoner::parse("m\n1\n"),
            Err(ExposureError::NoHours)
        ));
        assert!(matches!(
            ReadyReckoner::parse("m,1h,2h\n1,2,3\n2,x,4\n"),
            Err(ExposureError::BadNumber {
                line: 3,
                column: 2,
                ..
            })
        ));
        assert!(matches!(
            ReadyReckoner::parse("#c\nm,1h,2h\n1,2\n"),
            Err(ExposureError::RowLength {
                line: 3,
                expected: 3,
                found: 2
            })
        ));
        assert!(matches!(
            ReadyReckoner::parse("m,1h,2h\n"),
            Err(ExposureError::NoRows)
        ));
        let e = ExposureError::BadNumber {
            line: 3,
            column: 2,
            text: "x".into(),
        };
        assert_eq!(
            e.to_string(),
            "ready reckoner: line 3, column 2: `x` is not a number"
        );
    }

    #[test]
    fn hse_formula_check_values() {
        assert!(close(Standard::Hse.points(2.5, 8.0), 100.0));
        assert!(close(Standard::Hse.points(5.0, 8.0), 400.0));
        let e = assess(2.5, 8.0, Standard::Hse);
        assert_eq!(e.zone, Zone::Yellow);
        assert!(close(e.hours_to_action, 8.0));
        assert!(close(e.hours_to_limit, 32.0));
        assert!(close(e.a8, 2.5));
    }

    #[test]
    fn directive_a8_points_and_hours() {
        assert!(close(a8(0.5, 8.0), 0.5));
        assert!(close(a8(1.0, 2.0), 0.5));
        let e = assess(0.5, 8.0, Standard::Directive);
        assert!(close(e.hours_to_action, 8.0));
        assert!(close(e.hours_to_limit, 8.0 * 2.3 * 2.3));
        assert!(close(e.points, 100.0));
        assert_eq!(e.zone, Zone::Yellow);
        assert!(close(Standard::Directive.limit_points(), 529.0));
        // At the limit A(8) the points are the limit points; just past it is red.
        assert!(close(Standard::Directive.points(1.15, 8.0), 529.0));
        assert_eq!(assess(0.4, 8.0, Standard::Directive).zone, Zone::Green);
        assert_eq!(assess(1.2, 8.0, Standard::Directive).zone, Zone::Red);
        // hours_to_points agrees with the named thresholds.
        let d = Standard::Directive;
        assert!(close(d.hours_to_points(0.7, 100.0), d.hours_to_action(0.7)));
        assert!(close(d.hours_to_points(0.7, 529.0), d.hours_to_limit(0.7)));
        // At the hours to action, the points are exactly the action points.
        assert!(close(d.points(0.7, d.hours_to_action(0.7)), 100.0));
        assert!(close(
            Standard::Hse.points(3.0, Standard::Hse.hours_to_limit(3.0)),
            400.0
        ));
    }

    #[test]
    fn zero_acceleration_never_reaches_a_threshold() {
        for s in [Standard::Hse, Standard::Directive] {
            let e = assess(0.0, 8.0, s);
            assert_eq!(e.points, 0.0);
            assert_eq!(e.zone, Zone::Green);
            assert_eq!(e.hours_to_action, f64::INFINITY);
            assert_eq!(e.hours_to_limit, f64::INFINITY);
            assert_eq!(weight(&e), 1.0);
        }
    }

    #[test]
    fn weight_is_one_below_action_and_points_over_100_above() {
        let below = assess(2.0, 8.0, Standard::Hse); // 64 points
        assert_eq!(weight(&below), 1.0);
        let above = assess(4.0, 8.0, Standard::Hse); // 256 points
        assert!(close(weight(&above), 2.56));
        let d = assess(1.0, 8.0, Standard::Directive); // 400 points
        assert!(close(weight(&d), 4.0));
        assert_eq!(weight(&assess(0.3, 8.0, Standard::Directive)), 1.0);
        assert!(weight(&assess(f64::NAN, 8.0, Standard::Hse)).is_nan());
    }

    #[test]
    fn comfort_bands_overlap() {
        assert_eq!(comfort_bands(0.2), ["not uncomfortable"]);
        assert_eq!(
            comfort_bands(0.55),
            ["a little uncomfortable", "fairly uncomfortable"]
        );
        assert_eq!(
            comfort_bands(0.9),
            ["fairly uncomfortable", "uncomfortable"]
        );
        assert_eq!(
            comfort_bands(2.2),
            ["very uncomfortable", "extremely uncomfortable"]
        );
        assert_eq!(comfort_bands(0.7), ["fairly uncomfortable"]);
        assert_eq!(comfort_bands(3.0), ["extremely uncomfortable"]);
        assert!(comfort_bands(f64::NAN).is_empty());
        // Every non-negative value is in one or two bands.
        for i in 0..400 {
            let n = comfort_bands(i as f64 * 0.01).len();
            assert!((1..=2).contains(&n), "a_w {}", i as f64 * 0.01);
        }
        assert_eq!(
            assess(0.9, 8.0, Standard::Hse).comfort,
            ["fairly uncomfortable", "uncomfortable"]
        );
    }

    #[test]
    fn vdv_action_and_limit() {
        let g = assess_vdv(5.0);
        assert_eq!(
            (g.zone, g.exceeds_action, g.exceeds_limit),
            (Zone::Green, false, false)
        );
        let y = assess_vdv(9.1);
        assert_eq!(
            (y.zone, y.exceeds_action, y.exceeds_limit),
            (Zone::Yellow, true, false)
        );
        let r = assess_vdv(21.5);
        assert_eq!(
            (r.zone, r.exceeds_action, r.exceeds_limit),
            (Zone::Red, true, true)
        );
    }

    #[test]
    fn json_contract() -> Result<(), serde_json::Error> {
        let e = assess(0.6, 2.0, Standard::Directive);
        let s = serde_json::to_string(&e)?;
        let keys = [
            "\"a_w\"",
            "\"points\"",
            "\"zone\"",
            "\"a8\"",
            "\"hours_to_action\"",
            "\"hours_to_limit\"",
            "\"standard\"",
            "\"hours\"",
            "\"comfort\"",
        ];
        let pos: Vec<usize> = keys.iter().filter_map(|k| s.find(k)).collect();
        assert_eq!(pos.len(), keys.len(), "{s}");
        assert!(pos.windows(2).all(|w| w[0] < w[1]), "{s}");
        assert!(s.contains("\"standard\":\"directive\""), "{s}");
        assert!(s.contains("\"zone\":\"green\""), "{s}");
        // serde_json's default float parser is not guaranteed to round-trip the last bit.
        let back: Exposure = serde_json::from_str(&s)?;
        assert_eq!(
            (back.zone, back.standard, &back.comfort),
            (e.zone, e.standard, &e.comfort)
        );
        for (x, y) in [
            (back.a_w, e.a_w),
            (back.points, e.points),
            (back.a8, e.a8),
            (back.hours_to_action, e.hours_to_action),
            (back.hours_to_limit, e.hours_to_limit),
            (back.hours, e.hours),
        ] {
            assert!(close(x, y), "{x} vs {y}");
        }
        assert_eq!(serde_json::to_string(&Standard::Hse)?, "\"hse\"");
        assert_eq!(serde_json::from_str::<Zone>("\"red\"")?, Zone::Red);
        assert_eq!(Standard::default(), Standard::Hse);
        Ok(())
    }
}
