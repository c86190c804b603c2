//! Figures: line charts rendered to SVG text (seed Figs. 6, 7, 8 and 10).
//!
//! This module owns turning numbers the rest of the crate computes into a picture: a [`Chart`]
//! (titled, labelled axes, linear or log, any number of [`Series`], shaded horizontal [`Band`]s
//! and labelled reference [`HLine`]s) becomes SVG text through [`render`]. It uses the
//! `plotters` crate with only its `svg_backend` and `line_series` features: no font files, no
//! system font lookup and no services. Text is written as SVG `<text>` elements
//! (`font-family="sans-serif"`) that the viewer renders; plotters' built-in "naive" font (used
//! when neither its `ttf` nor `ab_glyph` feature is on) only estimates text extents for layout
//! (0.7 em per character), so nothing is ever rasterised here. The result is a `String` so the
//! caller decides where it goes and can write the file atomically; rendering is deterministic
//! (the same chart gives the same bytes).
//!
//! Layout rules, so the product's figures need no per-figure tuning:
//!
//! - Ranges come from the data. The x range is that of the plotted points; the y range is that of
//!   the points and the reference lines, widened towards finite band edges by at most one
//!   data span each way (so the comfort bands show without squashing a small design), then
//!   padded by 2 % (x) or 5 % (y). Infinite band edges (e.g. "> 2 m/s^2") run to the plot edge.
//! - Log axes (`log_x`, `log_y`) need positive values: points with a non-positive coordinate on a
//!   log axis are skipped (the line joins its neighbours), band edges at or below zero run to the
//!   bottom of the plot, and a reference line at or below zero on a log y axis is an error.
//!   Any NaN or infinite point or line is an error, never silently dropped.
//! - Each series gets the next colour of a fixed ten-colour palette (cycling). With more than 20
//!   series the solid lines are drawn thinner and half transparent; dashed series are drawn last,
//!   on top. The legend sits in its own column right of the plot (never over the data): it lists
//!   every named series, or with more than 12 the first 10 plus up to 5 dashed ones and "... and N
//!   more series", then the bands, then the reference lines. Series with an empty name are left
//!   out of the legend. Legend rows and the title are shortened with "..." (the title first
//!   shrunk) when they cannot fit; the legend is at most 40 % of the width.
//! - Reference lines are labelled on the plot too, above (else below) the line at the right
//!   (else left) end, whichever crosses fewest data lines.
//! - Series far denser than the plot's pixel columns are thinned to each column's first, lowest,
//!   highest and last point, which draws the same picture with a bounded file size.

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::ops::Range;

/// Why a chart could not be rendered.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// No series has a point that can be plotted (none at all, or none positive on a log axis).
    #[error("nothing to plot: no series has a plottable point (log axes need positive values)")]
    NoData,
    /// A point, band edge or reference line is NaN (or, for points and lines, infinite).
    #[error("non-finite value in {what}")]
    NonFinite {
        /// Which input held it, e.g. `series "run 3" point 17`.
        what: String,
    },
    /// A reference line at or below zero on a log y axis.
    #[error("{what} is not positive but the y axis is logarithmic")]
    NonPositiveOnLogAxis {
        /// Which input it was.
        what: String,
    },
    /// The requested picture size is unusable.
    #[error("chart size {width}x{height} px is outside {MIN_WIDTH}..={MAX_SIDE} x {MIN_HEIGHT}..={MAX_SIDE}")]
    BadSize {
        /// Requested width (px).
        width: u32,
        /// Requested height (px).
        height: u32,
    },
    /// The drawing library failed (message from plotters).
    #[error("drawing failed: {0}")]
    Drawing(String),
}

/// Charts are built by the program from its results: a chart that cannot be drawn is a
/// failure.
impl crate::error::BadInput for PlotError {
    fn is_bad_input(&self) -> bool {
        false
    }
}

/// One line on a chart.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text (an empty name keeps the series out of the legend).
    pub name: String,
    /// The (x, y) points, joined in order.
    pub points: Vec<(f64, f64)>,
    /// Draw dashed instead of solid.
    pub dashed: bool,
}

impl Series {
    /// A solid series.
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>) -> Series {
        Series {
            name: name.into(),
            points,
            dashed: false,
        }
    }

    /// A dashed series.
    pub fn dashed(name: impl Into<String>, points: Vec<(f64, f64)>) -> Series {
        Series {
            dashed: true,
            ..Series::new(name, points)
        }
    }
}

/// A horizontal band (the y range `lo..hi`, either order) shaded across the whole plot behind the
/// lines and listed in the legend. Edges may be infinite (open-ended bands); NaN is an error.
#[derive(Debug, Clone, Default)]
pub struct Band {
    /// One edge of the band (y).
    pub lo: f64,
    /// The other edge of the band (y).
    pub hi: f64,
    /// Legend text.
    pub label: String,
}

/// A horizontal reference line across the plot, labelled on the plot (at the end whose label
/// crosses fewest lines, right preferred) and in the legend.
#[derive(Debug, Clone, Default)]
pub struct HLine {
    /// Height of the line (y); must be finite.
    pub y: f64,
    /// Label text.
    pub label: String,
}

/// Everything one figure shows. Build with [`Chart::new`] and fill the public fields.
#[derive(Debug, Clone)]
pub struct Chart {
    /// Title above the plot (empty: none).
    pub title: String,
    /// Text under the x axis.
    pub x_label: String,
    /// Text beside the y axis.
    pub y_label: String,
    /// Logarithmic x axis (non-positive x are skipped).
    pub log_x: bool,
    /// Logarithmic y axis (non-positive y are skipped).
    pub log_y: bool,
    /// The lines, drawn in order (dashed ones last).
    pub series: Vec<Series>,
    /// Shaded bands behind the lines.
    pub bands: Vec<Band>,
    /// Reference lines over the data.
    pub hlines: Vec<HLine>,
    /// Picture width (px).
    pub width: u32,
    /// Picture height (px).
    pub height: u32,
}

impl Chart {
    /// An empty 900x560 px chart with linear axes.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Chart {
        Chart {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            log_x: false,
            log_y: false,
            series: Vec::new(),
            bands: Vec::new(),
            hlines: Vec::new(),
            width: 900,
            height: 560,
        }
    }
}

/// Smallest accepted width (px).
const MIN_WIDTH: u32 = 300;
/// Smallest accepted height (px).
const MIN_HEIGHT: u32 = 200;
/// Largest accepted side (px).
const MAX_SIDE: u32 = 16_384;

/// Series colours (the "tab10" palette), cycled.
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];
/// Band colours, mild to severe so ordered bands (comfort classes) read as a scale; cycled.
const BAND_PALETTE: [RGBColor; 6] = [
    RGBColor(46, 160, 67),
    RGBColor(166, 206, 57),
    RGBColor(255, 204, 0),
    RGBColor(255, 140, 0),
    RGBColor(220, 40, 40),
    RGBColor(128, 0, 128),
];
/// Opacity of band shading.
const BAND_ALPHA: f64 = 0.2;
/// Reference-line colours, cycled.
const HLINE_PALETTE: [RGBColor; 3] = [
    RGBColor(20, 20, 20),
    RGBColor(139, 0, 0),
    RGBColor(0, 0, 139),
];

/// With more series than this the legend shows only [`LEGEND_HEAD`] of them (plus dashed ones).
const LEGEND_MAX_SERIES: usize = 12;
/// Series listed when the legend is abbreviated.
const LEGEND_HEAD: usize = 10;
/// Dashed series listed beyond the head when the legend is abbreviated.
const LEGEND_EXTRA_DASHED: usize = 5;
/// With more series than this, solid lines are thin and translucent.
const MANY_SERIES: usize = 20;

/// Font family written into the SVG (resolved by the viewer).
const FONT: &str = "sans-serif";
/// plotters font sizes (the SVG gets size / 1.24).
const TITLE_SIZE: f64 = 24.0;
const DESC_SIZE: f64 = 17.0;
const TICK_SIZE: f64 = 14.0;
const LEGEND_SIZE: f64 = 14.0;
/// Legend geometry (px).
const LEGEND_ROW: i32 = 19;
const LEGEND_SWATCH: i32 = 26;
const LEGEND_PAD: i32 = 8;
/// Chart margin and label areas (px).
const MARGIN: i32 = 14;
const X_LABEL_AREA: i32 = 52;
const Y_LABEL_AREA: i32 = 78;

/// Render a chart to SVG text.
///
/// See the module documentation for the range, log-axis, colour and legend rules.
///
/// # Errors
///
/// [`PlotError::NoData`] if no point can be plotted, [`PlotError::NonFinite`] for NaN/infinite
/// inputs, [`PlotError::NonPositiveOnLogAxis`] for a reference line at or below zero on a log y
/// axis, [`PlotError::BadSize`] for a size outside 300..=16384 x 200..=16384 px and
/// [`PlotError::Drawing`] if plotters fails.
pub fn render(chart: &Chart) -> Result<String, PlotError> {
    if !(MIN_WIDTH..=MAX_SIDE).contains(&chart.width)
        || !(MIN_HEIGHT..=MAX_SIDE).contains(&chart.height)
    {
        return Err(PlotError::BadSize {
            width: chart.width,
            height: chart.height,
        });
    }
    let data = Prepared::new(chart)?;
    let mut svg = String::new();
    {
        let root =
            SVGBackend::with_string(&mut svg, (chart.width, chart.height)).into_drawing_area();
        draw(&root, chart, &data)?;
        root.present().map_err(drawing)?;
    }
    Ok(svg)
}

/// Wrap a plotters error.
fn drawing<E: std::fmt::Display>(e: E) -> PlotError {
    PlotError::Drawing(e.to_string())
}

/// How an axis maps values to its linear drawing coordinate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Scale {
    Linear,
    Log,
}

impl Scale {
    fn of(log: bool) -> Scale {
        if log {
            Scale::Log
        } else {
            Scale::Linear
        }
    }

    /// Value to axis coordinate (`None` if the value cannot be shown on this axis).
    fn fwd(self, v: f64) -> Option<f64> {
        match self {
            Scale::Linear => Some(v),
            Scale::Log if v > 0.0 => Some(v.log10()),
            Scale::Log => None,
        }
    }

    /// Axis coordinate back to value.
    fn inv(self, a: f64) -> f64 {
        match self {
            Scale::Linear => a,
            Scale::Log => 10f64.powf(a),
        }
    }
}

/// The chart's inputs validated and mapped into axis coordinates, with ranges and ticks.
#[derive(Debug)]
struct Prepared {
    /// Per series (same index as the chart's), the points in axis coordinates.
    series: Vec<Vec<(f64, f64)>>,
    /// Per band, its (bottom, top) in axis coordinates clipped to the y range (`None`: not
    /// visible).
    bands: Vec<Option<(f64, f64)>>,
    /// Per reference line, its y in axis coordinates.
    hlines: Vec<f64>,
    x: Axis,
    y: Axis,
}

impl Prepared {
    fn new(chart: &Chart) -> Result<Prepared, PlotError> {
        let (sx, sy) = (Scale::of(chart.log_x), Scale::of(chart.log_y));
        let mut series = Vec::with_capacity(chart.series.len());
        for s in &chart.series {
            let mut pts = Vec::with_capacity(s.points.len());
            for (i, &(x, y)) in s.points.iter().enumerate() {
                if !x.is_finite() || !y.is_finite() {
                    return Err(PlotError::NonFinite {
                        what: format!("series {:?} point {i}", s.name),
                    });
                }
                if let (Some(ax), Some(ay)) = (sx.fwd(x), sy.fwd(y)) {
                    pts.push((ax, ay));
                }
            }
            series.push(pts);
        }
        let mut hlines = Vec::with_capacity(chart.hlines.len());
        for (i, h) in chart.hlines.iter().enumerate() {
            let what = || format!("reference line {i} ({:?})", h.label);
            if !h.y.is_finite() {
                return Err(PlotError::NonFinite { what: what() });
            }
            hlines.push(
                sy.fwd(h.y)
                    .ok_or_else(|| PlotError::NonPositiveOnLogAxis { what: what() })?,
            );
        }
        for (i, b) in chart.bands.iter().enumerate() {
            if b.lo.is_nan() || b.hi.is_nan() {
                return Err(PlotError::NonFinite {
                    what: format!("band {i} ({:?})", b.label),
                });
            }
        }

        let (x_lo, x_hi) = extent(series.iter().flatten().map(|p| p.0)).ok_or(PlotError::NoData)?;
        let (mut y_lo, mut y_hi) = extent(
            series
                .iter()
                .flatten()
                .map(|p| p.1)
                .chain(hlines.iter().copied()),
        )
        .ok_or(PlotError::NoData)?;
        // Let finite band edges widen the y range, by at most one data span each way.
        let reach = if y_hi > y_lo {
            y_hi - y_lo
        } else {
            y_lo.abs().max(1.0)
        };
        let (limit_lo, limit_hi) = (y_lo - reach, y_hi + reach);
        for b in &chart.bands {
            for edge in [b.lo, b.hi] {
                if let Some(a) = sy.fwd(edge).filter(|a| a.is_finite()) {
                    y_lo = y_lo.min(a.max(limit_lo));
                    y_hi = y_hi.max(a.min(limit_hi));
                }
            }
        }
        let (x_lo, x_hi) = pad(x_lo, x_hi, 0.02, sx);
        let (y_lo, y_hi) = pad(y_lo, y_hi, 0.05, sy);

        let bands = chart
            .bands
            .iter()
            .map(|b| {
                let to_axis = |v: f64| match sy {
                    Scale::Log if v <= 0.0 => f64::NEG_INFINITY,
                    _ => sy.fwd(v).unwrap_or(f64::NEG_INFINITY),
                };
                let (a, b) = (to_axis(b.lo.min(b.hi)), to_axis(b.lo.max(b.hi)));
                let (a, b) = (a.clamp(y_lo, y_hi), b.clamp(y_lo, y_hi));
                (b > a).then_some((a, b))
            })
            .collect();

        let x_ticks = ((chart.width as f64 - 260.0) / 95.0).clamp(3.0, 12.0) as usize;
        let y_ticks = ((chart.height as f64 - 140.0) / 55.0).clamp(3.0, 12.0) as usize;
        Ok(Prepared {
            series,
            bands,
            hlines,
            x: Axis::new(sx, x_lo, x_hi, x_ticks),
            y: Axis::new(sy, y_lo, y_hi, y_ticks),
        })
    }
}

/// Smallest and largest of some values (`None` if there are none).
fn extent(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values.fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// Widen a range by `frac` of its span each side; a degenerate range gets a sensible width.
fn pad(lo: f64, hi: f64, frac: f64, scale: Scale) -> (f64, f64) {
    let span = hi - lo;
    if span > 1e-12 * lo.abs().max(hi.abs()).max(1e-300) {
        let p = span * frac;
        (lo - p, hi + p)
    } else {
        let half = match scale {
            Scale::Log => 0.5,
            Scale::Linear if lo != 0.0 => lo.abs() * 0.1,
            Scale::Linear => 1.0,
        };
        (lo - half, hi + half)
    }
}

/// One axis: range and tick positions in axis coordinates, and how to print tick labels. It is
/// its own plotters coordinate (linear in axis coordinates, ticks exactly where we put them).
#[derive(Debug, Clone)]
struct Axis {
    scale: Scale,
    lo: f64,
    hi: f64,
    /// Labelled ticks (bold grid lines).
    bold: Vec<f64>,
    /// Unlabelled light grid lines.
    light: Vec<f64>,
    /// Linear axes: fixed decimals of the labels (`None`: scientific notation).
    decimals: Option<usize>,
}

impl Axis {
    fn new(scale: Scale, lo: f64, hi: f64, target: usize) -> Axis {
        match scale {
            Scale::Linear => {
                let step = nice_step(hi - lo, target);
                let big = lo.abs().max(hi.abs());
                let decimals = if !(1e-3..1e5).contains(&big) {
                    None
                } else if step >= 1.0 {
                    Some(0)
                } else {
                    Some((-step.log10() - 1e-9).ceil().max(0.0) as usize)
                };
                Axis {
                    scale,
                    lo,
                    hi,
                    bold: multiples(lo, hi, step),
                    light: Vec::new(),
                    decimals,
                }
            }
            Scale::Log => {
                let (bold, light) = log_ticks(lo, hi, target);
                Axis {
                    scale,
                    lo,
                    hi,
                    bold,
                    light,
                    decimals: None,
                }
            }
        }
    }

    /// The tick label at axis coordinate `a`.
    fn label(&self, a: f64) -> String {
        let v = self.scale.inv(a);
        match (self.scale, self.decimals) {
            (Scale::Linear, Some(d)) => {
                let v = if v.abs() < 0.5 * 10f64.powi(-(d as i32)) {
                    0.0
                } else {
                    v
                };
                format!("{v:.d$}")
            }
            (Scale::Linear, None) => clean_sci(v),
            (Scale::Log, _) if (1e-3..1e5).contains(&v.abs()) => clean_fixed(v),
            (Scale::Log, _) => clean_sci(v),
        }
    }
}

impl Ranged for Axis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let t = (value - self.lo) / (self.hi - self.lo);
        let px = f64::from(limit.1 - limit.0) * t.clamp(-1.0, 2.0);
        limit.0 + (px + 1e-3).floor() as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.light.clone()
        } else {
            self.bold.clone()
        }
    }

    fn range(&self) -> Range<f64> {
        self.lo..self.hi
    }
}

/// A 1-2-5 step giving about `target` intervals over `span`.
fn nice_step(span: f64, target: usize) -> f64 {
    let raw = span / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let norm = raw / mag;
    let nice = if norm < 1.5 {
        1.0
    } else if norm < 3.5 {
        2.0
    } else if norm < 7.5 {
        5.0
    } else {
        10.0
    };
    nice * mag
}

/// The multiples of `step` within `lo..=hi`.
fn multiples(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    let (k0, k1) = ((lo / step - 1e-9).ceil(), (hi / step + 1e-9).floor());
    if !(k0.is_finite() && k1.is_finite()) || k1 - k0 > 1000.0 {
        return Vec::new();
    }
    (k0 as i64..=k1 as i64).map(|k| k as f64 * step).collect()
}

/// Ticks of a log axis spanning axis coordinates (decades) `lo..hi`: (labelled, light).
fn log_ticks(lo: f64, hi: f64, target: usize) -> (Vec<f64>, Vec<f64>) {
    let (k0, k1) = (lo.floor() as i64, hi.ceil() as i64);
    let within = |a: f64| a >= lo - 1e-9 && a <= hi + 1e-9;
    let at = |mantissas: &[f64]| -> Vec<f64> {
        (k0..=k1)
            .flat_map(|k| mantissas.iter().map(move |m| m.log10() + k as f64))
            .filter(|&a| within(a))
            .collect()
    };
    const ALL: [f64; 9] = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0];
    let decades = at(&[1.0]);
    if decades.len() >= 3 {
        let stride = decades.len().div_ceil(target.max(1)).max(1) as i64;
        let (bold, rest): (Vec<f64>, Vec<f64>) = decades
            .iter()
            .partition(|a| (a.round() as i64).rem_euclid(stride) == 0);
        let light = if decades.len() <= 8 {
            at(&ALL[1..])
        } else {
            rest
        };
        return (bold, light);
    }
    let bold = at(&[1.0, 2.0, 5.0]);
    if bold.len() >= 3 {
        return (bold, at(&ALL));
    }
    let bold = at(&ALL);
    if bold.len() >= 3 {
        return (bold, Vec::new());
    }
    // Less than a factor of ~3: plain 1-2-5 ticks in value space.
    let (vlo, vhi) = (10f64.powf(lo), 10f64.powf(hi));
    let bold = multiples(vlo, vhi, nice_step(vhi - vlo, 4))
        .into_iter()
        .filter(|&v| v > 0.0)
        .map(f64::log10)
        .collect();
    (bold, Vec::new())
}

/// `v` with the fewest decimals (up to 6) that represent it.
fn clean_fixed(v: f64) -> String {
    for d in 0..6 {
        let s = format!("{v:.d$}");
        if s.parse::<f64>()
            .is_ok_and(|p| (p - v).abs() <= 1e-6 * v.abs())
        {
            return s;
        }
    }
    format!("{v:.6}")
}

/// `v` in scientific notation with the fewest mantissa digits (up to 4) that represent it.
fn clean_sci(v: f64) -> String {
    if v == 0.0 {
        return "0".to_owned();
    }
    for d in 0..4 {
        let s = format!("{v:.d$e}");
        if s.parse::<f64>()
            .is_ok_and(|p| (p - v).abs() <= 1e-6 * v.abs())
        {
            return s;
        }
    }
    format!("{v:.4e}")
}

/// Keep, of each run of consecutive points falling into the same pixel column, the first, lowest,
/// highest and last (in their original order): the drawn line is unchanged.
fn thin(points: &[(f64, f64)], x_lo: f64, x_hi: f64, columns: u32) -> Vec<(f64, f64)> {
    let columns = f64::from(columns.max(1));
    if points.len() <= 4 * columns as usize || x_hi <= x_lo {
        return points.to_vec();
    }
    let column = |x: f64| ((x - x_lo) / (x_hi - x_lo) * columns).floor() as i64;
    let mut out = Vec::new();
    let mut start = 0;
    while start < points.len() {
        let c = column(points[start].0);
        let mut end = start + 1;
        while end < points.len() && column(points[end].0) == c {
            end += 1;
        }
        let run = &points[start..end];
        let (mut i_min, mut i_max) = (0, 0);
        for (i, p) in run.iter().enumerate() {
            if p.1 < run[i_min].1 {
                i_min = i;
            }
            if p.1 > run[i_max].1 {
                i_max = i;
            }
        }
        let mut keep = [0, i_min, i_max, run.len() - 1];
        keep.sort_unstable();
        let mut last = None;
        for k in keep {
            if last != Some(k) {
                out.push(run[k]);
                last = Some(k);
            }
        }
        start = end;
    }
    out
}

/// Whether the segment `a`-`b` meets the box `xs` x `ys` (Liang-Barsky clipping).
fn segment_hits_box(a: (f64, f64), b: (f64, f64), xs: (f64, f64), ys: (f64, f64)) -> bool {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
    for (p, q) in [
        (-dx, a.0 - xs.0),
        (dx, xs.1 - a.0),
        (-dy, a.1 - ys.0),
        (dy, ys.1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return false;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
            if t0 > t1 {
                return false;
            }
        }
    }
    true
}

/// What a legend row shows left of its text.
#[derive(Debug, Clone, Copy)]
enum Swatch {
    Line { color: RGBColor, dashed: bool },
    Band(RGBColor),
    HLine(RGBColor),
    None,
}

/// The legend rows, in order.
fn legend_rows(chart: &Chart) -> Vec<(Swatch, String)> {
    let mut rows = Vec::new();
    let named: Vec<usize> = (0..chart.series.len())
        .filter(|&i| !chart.series[i].name.is_empty())
        .collect();
    let shown: Vec<usize> = if named.len() > LEGEND_MAX_SERIES {
        let mut extra = 0;
        named
            .iter()
            .enumerate()
            .filter(|&(n, &i)| {
                if n < LEGEND_HEAD {
                    true
                } else if chart.series[i].dashed && extra < LEGEND_EXTRA_DASHED {
                    extra += 1;
                    true
                } else {
                    false
                }
            })
            .map(|(_, &i)| i)
            .collect()
    } else {
        named.clone()
    };
    for &i in &shown {
        let s = &chart.series[i];
        rows.push((
            Swatch::Line {
                color: PALETTE[i % PALETTE.len()],
                dashed: s.dashed,
            },
            s.name.clone(),
        ));
    }
    if shown.len() < named.len() {
        rows.push((
            Swatch::None,
            format!("... and {} more series", named.len() - shown.len()),
        ));
    }
    for (i, b) in chart.bands.iter().enumerate() {
        if !b.label.is_empty() {
            rows.push((
                Swatch::Band(BAND_PALETTE[i % BAND_PALETTE.len()]),
                b.label.clone(),
            ));
        }
    }
    for (i, h) in chart.hlines.iter().enumerate() {
        if !h.label.is_empty() {
            rows.push((
                Swatch::HLine(HLINE_PALETTE[i % HLINE_PALETTE.len()]),
                h.label.clone(),
            ));
        }
    }
    rows
}

/// `text` shortened with "..." until its estimated width fits `max_px`.
fn fit_text(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    text: &str,
    style: &TextStyle,
    max_px: u32,
) -> String {
    let width = |s: &str| {
        area.estimate_text_size(s, style)
            .map(|(w, _)| w)
            .unwrap_or(u32::MAX)
    };
    if width(text) <= max_px {
        return text.to_owned();
    }
    let mut chars: Vec<char> = text.chars().collect();
    while !chars.is_empty() {
        chars.pop();
        let s: String = chars.iter().collect::<String>() + "...";
        if width(&s) <= max_px {
            return s;
        }
    }
    "...".to_owned()
}

/// The drawing area of the whole picture.
type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

/// The plot's coordinate system, drawn onto.
type Ctx<'a, 'b> =
    ChartContext<'a, SVGBackend<'b>, plotters::coord::cartesian::Cartesian2d<Axis, Axis>>;

/// Draw the whole figure onto `root`.
fn draw(root: &Area<'_>, chart: &Chart, data: &Prepared) -> Result<(), PlotError> {
    root.fill(&WHITE).map_err(drawing)?;
    let body = draw_title(root, chart)?;
    let legend = Legend::lay_out(root, chart, &body);
    let (plot_area, legend_area) = body.split_horizontally(chart.width as i32 - legend.width);

    let mut ctx = ChartBuilder::on(&plot_area)
        .margin(MARGIN)
        .margin_right(if legend.width > 0 { 6 } else { 2 * MARGIN })
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(data.x.clone(), data.y.clone())
        .map_err(drawing)?;
    draw_mesh(&mut ctx, chart, data)?;
    draw_bands(&mut ctx, data)?;
    draw_lines(&mut ctx, chart, data)?;
    draw_hlines(root, &mut ctx, chart, data)?;
    legend.draw(&legend_area)
}

/// Draws the title (if any) and returns the area below it.
fn draw_title<'a>(root: &Area<'a>, chart: &Chart) -> Result<Area<'a>, PlotError> {
    if chart.title.is_empty() {
        return Ok(root.margin(8, 0, 0, 0));
    }
    // Shrink a long title (down to the tick size), then shorten it, to fit the width.
    let room = chart.width.saturating_sub(16);
    let full = TextStyle::from((FONT, TITLE_SIZE).into_font());
    let (w, _) = root
        .estimate_text_size(&chart.title, &full)
        .map_err(drawing)?;
    let size = if w > room {
        (TITLE_SIZE * f64::from(room) / f64::from(w)).max(TICK_SIZE)
    } else {
        TITLE_SIZE
    };
    let style = TextStyle::from((FONT, size).into_font());
    let title = fit_text(root, &chart.title, &style, room);
    root.titled(&title, style).map_err(drawing)
}

/// The legend column: its rows (fitted to the width, the overflow summed up in a last row) and
/// its width in pixels (0: no legend).
struct Legend<'s> {
    rows: Vec<(Swatch, String)>,
    style: TextStyle<'s>,
    text_x: i32,
    width: i32,
}

impl Legend<'_> {
    /// As wide as its longest row, at most 40 % of the picture; as many rows as fit the body.
    fn lay_out(root: &Area<'_>, chart: &Chart, body: &Area<'_>) -> Self {
        let style = TextStyle::from((FONT, LEGEND_SIZE).into_font())
            .pos(Pos::new(HPos::Left, VPos::Center));
        let text_x = LEGEND_PAD + LEGEND_SWATCH + 6;
        let max_text = (chart.width as f64 * 0.4) as u32 - (text_x + LEGEND_PAD) as u32;
        let mut rows: Vec<(Swatch, String)> = legend_rows(chart)
            .into_iter()
            .map(|(sw, text)| (sw, fit_text(root, &text, &style, max_text)))
            .collect();
        let (_, body_h) = body.dim_in_pixel();
        let max_rows = ((body_h as i32 - 2 * MARGIN) / LEGEND_ROW).max(1) as usize;
        if rows.len() > max_rows {
            let hidden = rows.len() - (max_rows - 1);
            rows.truncate(max_rows - 1);
            rows.push((Swatch::None, format!("... and {hidden} more")));
        }
        let width = rows
            .iter()
            .map(|(_, t)| {
                root.estimate_text_size(t, &style)
                    .map(|(w, _)| w)
                    .unwrap_or(0)
            })
            .max()
            .map_or(0, |w| w as i32 + text_x + LEGEND_PAD);
        Legend {
            rows,
            style,
            text_x,
            width,
        }
    }

    /// Draws the rows, top-aligned with the plot.
    fn draw(&self, area: &Area<'_>) -> Result<(), PlotError> {
        for (row, (swatch, text)) in self.rows.iter().enumerate() {
            let yc = MARGIN + LEGEND_ROW / 2 + row as i32 * LEGEND_ROW;
            draw_swatch(area, *swatch, yc)?;
            area.draw_text(text, &self.style, (self.text_x, yc))
                .map_err(drawing)?;
        }
        Ok(())
    }
}

/// Draws one legend row's swatch, centred on the pixel row `yc`.
fn draw_swatch(area: &Area<'_>, swatch: Swatch, yc: i32) -> Result<(), PlotError> {
    let (x0, x1) = (LEGEND_PAD, LEGEND_PAD + LEGEND_SWATCH);
    let rect = |from: (i32, i32), to: (i32, i32), style: ShapeStyle| {
        area.draw(&Rectangle::new([from, to], style))
            .map_err(drawing)
    };
    match swatch {
        Swatch::Line {
            color,
            dashed: false,
        } => rect((x0, yc - 1), (x1, yc + 2), color.filled()),
        Swatch::Line {
            color,
            dashed: true,
        } => {
            for (a, b) in [(0, 8), (13, 21)] {
                rect((x0 + a, yc - 1), (x0 + b, yc + 2), color.filled())?;
            }
            Ok(())
        }
        Swatch::Band(color) => rect(
            (x0, yc - 6),
            (x1, yc + 7),
            color.mix(BAND_ALPHA * 2.0).filled(),
        ),
        Swatch::HLine(color) => rect((x0, yc - 1), (x1, yc + 1), color.filled()),
        Swatch::None => Ok(()),
    }
}

/// The axes, their labels and the grid.
fn draw_mesh(ctx: &mut Ctx<'_, '_>, chart: &Chart, data: &Prepared) -> Result<(), PlotError> {
    let x_fmt = |a: &f64| data.x.label(*a);
    let y_fmt = |a: &f64| data.y.label(*a);
    ctx.configure_mesh()
        .x_desc(chart.x_label.as_str())
        .y_desc(chart.y_label.as_str())
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .label_style((FONT, TICK_SIZE))
        .axis_desc_style((FONT, DESC_SIZE))
        .bold_line_style(RGBColor(205, 205, 205))
        .light_line_style(RGBColor(238, 238, 238))
        .axis_style(BLACK)
        .draw()
        .map_err(drawing)
}

/// Bands over the grid (translucent, so the grid shows through) and under the lines.
fn draw_bands(ctx: &mut Ctx<'_, '_>, data: &Prepared) -> Result<(), PlotError> {
    let (x_lo, x_hi) = (data.x.lo, data.x.hi);
    for (i, band) in data.bands.iter().enumerate() {
        if let Some((lo, hi)) = *band {
            let color = BAND_PALETTE[i % BAND_PALETTE.len()].mix(BAND_ALPHA);
            ctx.draw_series(std::iter::once(Rectangle::new(
                [(x_lo, hi), (x_hi, lo)],
                color.filled(),
            )))
            .map_err(drawing)?;
        }
    }
    Ok(())
}

/// Lines: solid ones in order, then dashed ones on top.
fn draw_lines(ctx: &mut Ctx<'_, '_>, chart: &Chart, data: &Prepared) -> Result<(), PlotError> {
    let (x_lo, x_hi) = (data.x.lo, data.x.hi);
    let many = chart.series.len() > MANY_SERIES;
    let columns = ctx.plotting_area().dim_in_pixel().0;
    let order = (0..chart.series.len())
        .filter(|&i| !chart.series[i].dashed)
        .chain((0..chart.series.len()).filter(|&i| chart.series[i].dashed));
    for i in order {
        let pts = thin(&data.series[i], x_lo, x_hi, columns);
        if pts.is_empty() {
            continue;
        }
        let color = PALETTE[i % PALETTE.len()];
        if chart.series[i].dashed {
            ctx.draw_series(DashedLineSeries::new(pts, 9, 5, color.stroke_width(2)))
                .map_err(drawing)?;
        } else {
            let style = if many {
                color.mix(0.55).stroke_width(1)
            } else {
                color.stroke_width(2)
            };
            let marker = if pts.len() == 1 { 3 } else { 0 };
            ctx.draw_series(LineSeries::new(pts, style).point_size(marker))
                .map_err(drawing)?;
        }
    }
    Ok(())
}

/// Reference lines, each labelled at whichever end (above, else below) crosses fewest lines.
fn draw_hlines(
    root: &Area<'_>,
    ctx: &mut Ctx<'_, '_>,
    chart: &Chart,
    data: &Prepared,
) -> Result<(), PlotError> {
    let (x_lo, x_hi) = (data.x.lo, data.x.hi);
    let (plot_w, plot_h) = ctx.plotting_area().dim_in_pixel();
    let (x_span, y_span) = (x_hi - x_lo, data.y.hi - data.y.lo);
    for (i, (&y, h)) in data.hlines.iter().zip(&chart.hlines).enumerate() {
        let color = HLINE_PALETTE[i % HLINE_PALETTE.len()];
        ctx.draw_series(std::iter::once(PathElement::new(
            vec![(x_lo, y), (x_hi, y)],
            color.stroke_width(2),
        )))
        .map_err(drawing)?;
        if h.label.is_empty() {
            continue;
        }
        let style = TextStyle::from((FONT, TICK_SIZE).into_font()).color(&color);
        let (text_w, text_h) = root.estimate_text_size(&h.label, &style).map_err(drawing)?;
        let inset = 0.01 * x_span;
        let dx = f64::from(text_w + 4) / f64::from(plot_w.max(1)) * x_span + inset;
        let dy = f64::from(text_h + 6) / f64::from(plot_h.max(1)) * y_span;
        let (at, h_pos, v_pos) = label_place(data, y, dx, dy, inset);
        ctx.draw_series(std::iter::once(Text::new(
            h.label.clone(),
            (at, y),
            style.pos(Pos::new(h_pos, v_pos)),
        )))
        .map_err(drawing)?;
    }
    Ok(())
}

/// Where a reference line at `y` gets its label of `dx` x `dy` (axis units): the end and side
/// whose box crosses the fewest series segments (first found on a tie), as the label's x and
/// anchor.
fn label_place(data: &Prepared, y: f64, dx: f64, dy: f64, inset: f64) -> (f64, HPos, VPos) {
    let (x_lo, x_hi) = (data.x.lo, data.x.hi);
    let mut best: Option<(usize, f64, HPos, VPos)> = None;
    for (v_pos, y0, y1) in [(VPos::Bottom, y, y + dy), (VPos::Top, y - dy, y)] {
        if y0 < data.y.lo || y1 > data.y.hi {
            continue;
        }
        for (h_pos, x0, x1, at) in [
            (HPos::Right, x_hi - dx, x_hi, x_hi - inset),
            (HPos::Left, x_lo, x_lo + dx, x_lo + inset),
        ] {
            let hits = data
                .series
                .iter()
                .flat_map(|s| s.windows(2))
                .filter(|w| segment_hits_box(w[0], w[1], (x0, x1), (y0, y1)))
                .count();
            if best.is_none_or(|b| hits < b.0) {
                best = Some((hits, at, h_pos, v_pos));
            }
        }
    }
    let (_, at, h_pos, v_pos) = best.unwrap_or((0, x_hi - inset, HPos::Right, VPos::Bottom));
    (at, h_pos, v_pos)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may panic
mod tests {
    use super::*;
    use crate::report::figures::comfort_chart;

    /// Seed Fig. 6: seat acceleration against time, one series per scenario (10 kHz-ish dense).
    fn fig6() -> Chart {
        let mut c = Chart::new(
            "Seat acceleration over a bump",
            "time t (s)",
            "seat acceleration (m/s^2)",
        );
        for (k, (name, amp, zeta)) in [
            ("smooth road, 60 km/h", 0.8, 0.3),
            ("bump, 40 km/h", 2.5, 0.2),
            ("pothole, 30 km/h", -1.8, 0.25),
        ]
        .into_iter()
        .enumerate()
        {
            let w = 2.0 * std::f64::consts::PI * (1.5 + 0.4 * k as f64);
            let points = (0..10_000)
                .map(|i| {
                    let t = i as f64 * 1e-3;
                    let tt = (t - 1.0).max(0.0);
                    (
                        t,
                        amp * (-zeta * w * tt).exp() * (w * tt).sin() + 0.05 * (37.0 * t).sin(),
                    )
                })
                .collect();
            c.series.push(Series::new(name, points));
        }
        c
    }

    /// Seed Fig. 8: transmissibility against frequency ratio on log axes, one series per damping.
    fn fig8(log_y: bool) -> Chart {
        let mut c = Chart::new("Seat transmissibility", "frequency ratio lambda", "|z3/q|");
        c.log_x = true;
        c.log_y = log_y;
        for zeta in [0.1, 0.2, 0.3, 0.5, 0.7] {
            let points = std::iter::once(0.0)
                .chain((0..=200).map(|i| 10f64.powf(-1.0 + 2.0 * i as f64 / 200.0)))
                .map(|l: f64| {
                    let num = 1.0 + (2.0 * zeta * l).powi(2);
                    let den = (1.0 - l * l).powi(2) + (2.0 * zeta * l).powi(2);
                    (l, (num / den).sqrt())
                })
                .collect();
            c.series.push(Series::new(format!("zeta = {zeta}"), points));
        }
        c
    }

    /// Seed Fig. 7: mean objective per generation, one line per run, plus a dashed best so far.
    fn fig7(runs: usize) -> Chart {
        let mut c = Chart::new("GA convergence", "generation", "mean objective");
        let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut noise = move || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut best = vec![f64::INFINITY; 60];
        for r in 0..runs {
            let start = 3.0 + noise();
            let points: Vec<(f64, f64)> = (0..60)
                .map(|g| {
                    (
                        g as f64,
                        1.0 + start * (-(g as f64) / 12.0).exp() + 0.05 * noise(),
                    )
                })
                .collect();
            for (b, p) in best.iter_mut().zip(&points) {
                *b = b.min(p.1);
            }
            c.series.push(Series::new(format!("run {r}"), points));
        }
        let mut so_far = f64::INFINITY;
        let best = best
            .iter()
            .enumerate()
            .map(|(g, &b)| {
                so_far = so_far.min(b);
                (g as f64, so_far)
            })
            .collect();
        c.series.push(Series::dashed("best so far", best));
        c
    }

    fn well_formed(svg: &str) {
        assert!(svg.starts_with("<svg"), "{}", &svg[..svg.len().min(80)]);
        assert!(svg.trim_end().ends_with("</svg>"));
        assert_eq!(svg.matches("<svg").count(), 1);
    }

    /// The SVG colour plotters writes for a palette entry.
    fn svg_color(c: RGBColor) -> String {
        format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2)
    }

    /// Polylines stroked with series `i`'s colour.
    fn polylines_of(svg: &str, i: usize) -> usize {
        let needle = format!("stroke=\"{}\"", svg_color(PALETTE[i % PALETTE.len()]));
        svg.split("<polyline")
            .skip(1)
            .filter(|el| el.split("/>").next().is_some_and(|e| e.contains(&needle)))
            .count()
    }

    fn has_text(svg: &str, text: &str) -> bool {
        // plotters writes `<text ...>\nTEXT\n</text>`.
        svg.contains(&format!(">\n{text}\n</text>"))
    }

    fn assert_texts(svg: &str, c: &Chart) {
        for t in [&c.title, &c.x_label, &c.y_label] {
            assert!(has_text(svg, t), "missing text {t:?}");
        }
    }

    #[test]
    fn seat_acceleration_time_series() {
        let c = fig6();
        let svg = render(&c).unwrap();
        well_formed(&svg);
        assert_texts(&svg, &c);
        for (i, s) in c.series.iter().enumerate() {
            assert!(has_text(&svg, &s.name), "legend {:?}", s.name);
            assert_eq!(polylines_of(&svg, i), 1, "series {i}");
        }
        // 10 000 samples per series are thinned to a few per pixel column.
        assert!(svg.len() < 150_000, "{} bytes", svg.len());
    }

    #[test]
    fn transmissibility_log_axes() {
        for log_y in [false, true] {
            let c = fig8(log_y);
            let svg = render(&c).unwrap();
            well_formed(&svg);
            assert_texts(&svg, &c);
            for (i, s) in c.series.iter().enumerate() {
                assert!(has_text(&svg, &s.name));
                assert_eq!(polylines_of(&svg, i), 1);
            }
            // Decade ticks of the log x axis (lambda = 0 was skipped, not an error).
            for t in ["0.1", "1", "10"] {
                assert!(has_text(&svg, t), "tick {t} (log_y {log_y})");
            }
        }
        let data = Prepared::new(&fig8(true)).unwrap();
        assert!(data.x.lo < -1.0 && data.x.hi > 1.0 && data.y.lo < 0.0);
        assert!(data.series.iter().all(|s| s.len() == 201));
    }

    #[test]
    fn comfort_bands_and_exposure_curves() {
        let c = comfort_chart(0.42);
        let svg = render(&c).unwrap();
        well_formed(&svg);
        assert_texts(&svg, &c);
        for s in &c.series {
            assert!(has_text(&svg, &s.name), "{:?}", s.name);
        }
        for b in &c.bands {
            assert!(has_text(&svg, &b.label), "{:?}", b.label);
        }
        // The reference line is labelled on the plot and in the legend.
        assert_eq!(
            svg.matches(">\ndesign a_w = 0.42 m/s^2\n</text>").count(),
            2
        );
        assert_eq!(polylines_of(&svg, 0), 1);
        // The dashed series is many short polylines.
        assert!(polylines_of(&svg, 1) > 10);
        // One shaded rectangle per band, all within the plot.
        let band_rects = svg.matches("<rect").filter(|_| true).count();
        assert!(band_rects >= c.bands.len());
        let data = Prepared::new(&c).unwrap();
        assert!(data.bands.iter().all(Option::is_some));
        // y range: data curves reach 1.15 * 4 = 4.6, the bands start at 0.
        assert!(data.y.lo < 0.0 && data.y.hi > 4.6);
        for t in ["1", "10"] {
            assert!(has_text(&svg, t), "tick {t}");
        }
    }

    #[test]
    fn convergence_with_100_runs() {
        let c = fig7(100);
        let svg = render(&c).unwrap();
        well_formed(&svg);
        assert_texts(&svg, &c);
        for r in 0..10 {
            assert!(has_text(&svg, &format!("run {r}")));
        }
        assert!(!has_text(&svg, "run 10"));
        assert!(
            has_text(&svg, "best so far"),
            "dashed series stays in the legend"
        );
        assert!(has_text(&svg, "... and 90 more series"));
        // 100 solid runs cycle the 10 colours: 10 polylines per colour (plus the dashed best).
        let solid: usize = (0..10).map(|i| polylines_of(&svg, i)).sum();
        assert!(solid > 100, "{solid}");
        assert_eq!(polylines_of(&svg, 1), 10);
    }

    #[test]
    fn deterministic() {
        for c in [fig6(), fig7(30), fig8(true), comfort_chart(0.9)] {
            assert_eq!(render(&c).unwrap(), render(&c).unwrap());
        }
    }

    #[test]
    fn rejects_empty_and_non_finite() {
        let empty = Chart::new("t", "x", "y");
        assert!(matches!(render(&empty), Err(PlotError::NoData)));
        let mut c = Chart::new("t", "x", "y");
        c.series.push(Series::new("a", vec![]));
        c.hlines.push(HLine {
            y: 1.0,
            label: "h".into(),
        });
        assert!(matches!(render(&c), Err(PlotError::NoData)));
        let mut c = Chart::new("t", "x", "y");
        c.series
            .push(Series::new("a", vec![(0.0, 1.0), (1.0, f64::NAN)]));
        let e = render(&c).unwrap_err();
        assert!(
            matches!(e, PlotError::NonFinite { .. }) && e.to_string().contains("point 1"),
            "{e}"
        );
        let mut c = Chart::new("t", "x", "y");
        c.series
            .push(Series::new("a", vec![(0.0, 1.0), (f64::INFINITY, 2.0)]));
        assert!(matches!(render(&c), Err(PlotError::NonFinite { .. })));
        let mut c = comfort_chart(0.4);
        c.bands[0].hi = f64::NAN;
        assert!(matches!(render(&c), Err(PlotError::NonFinite { .. })));
        let mut c = comfort_chart(0.4);
        c.hlines[0].y = f64::NAN;
        assert!(matches!(render(&c), Err(PlotError::NonFinite { .. })));
        // Log axes: non-positive data only is no data; a non-positive reference line is an error.
        let mut c = Chart::new("t", "x", "y");
        c.log_y = true;
        c.series
            .push(Series::new("a", vec![(0.0, 0.0), (1.0, -1.0)]));
        assert!(matches!(render(&c), Err(PlotError::NoData)));
        let mut c = fig8(true);
        c.hlines.push(HLine {
            y: 0.0,
            label: "zero".into(),
        });
        assert!(matches!(
            render(&c),
            Err(PlotError::NonPositiveOnLogAxis { .. })
        ));
        let mut c = fig6();
        c.width = 10;
        assert!(matches!(render(&c), Err(PlotError::BadSize { .. })));
    }

    #[test]
    fn single_point_and_escaping() {
        let mut c = Chart::new("a < b & c", "x", "y");
        c.series.push(Series::new("only <one>", vec![(2.0, 3.0)]));
        let svg = render(&c).unwrap();
        well_formed(&svg);
        assert!(has_text(&svg, "a &lt; b &amp; c"));
        assert!(has_text(&svg, "only &lt;one&gt;"));
        assert!(svg.contains("<circle"), "a lone point gets a marker");
    }

    #[test]
    fn ticks_and_labels() {
        let a = Axis::new(Scale::Linear, -0.07, 1.37, 8);
        assert_eq!(
            a.bold.iter().map(|&v| a.label(v)).collect::<Vec<_>>(),
            ["0.0", "0.2", "0.4", "0.6", "0.8", "1.0", "1.2"]
        );
        let a = Axis::new(Scale::Log, 0.5f64.log10(), 24f64.log10(), 8);
        let labels: Vec<String> = a.bold.iter().map(|&v| a.label(v)).collect();
        assert_eq!(labels, ["0.5", "1", "2", "5", "10", "20"]);
        let a = Axis::new(Scale::Log, -4.0, 2.0, 8);
        let labels: Vec<String> = a.bold.iter().map(|&v| a.label(v)).collect();
        assert_eq!(labels, ["1e-4", "0.001", "0.01", "0.1", "1", "10", "100"]);
        // Narrow log range falls back to plain ticks.
        let a = Axis::new(Scale::Log, 0.31f64.log10(), 0.38f64.log10(), 8);
        assert!(a.bold.len() >= 3, "{:?}", a.bold);
        let a = Axis::new(Scale::Linear, 0.0, 2.0e6, 8);
        assert!(a.bold.iter().map(|&v| a.label(v)).any(|l| l == "1e6"));
    }

    #[test]
    fn thinning_keeps_the_envelope() {
        let pts: Vec<(f64, f64)> = (0..10_000)
            .map(|i| (i as f64, ((i * 7919) % 101) as f64))
            .collect();
        let t = thin(&pts, 0.0, 10_000.0, 100);
        assert!(t.len() <= 400 && t.len() >= 200, "{}", t.len());
        assert_eq!(t.first(), pts.first());
        assert_eq!(t.last(), pts.last());
        let max = |v: &[(f64, f64)]| v.iter().map(|p| p.1).fold(f64::MIN, f64::max);
        assert_eq!(max(&t), max(&pts));
    }

    #[test]
    fn small_chart_truncates_the_legend() {
        let mut c = comfort_chart(0.42);
        c.width = MIN_WIDTH;
        c.height = MIN_HEIGHT;
        for k in 0..9 {
            c.series.push(Series::new(
                format!("extra {k}"),
                vec![(1.0, 0.1 * k as f64 + 0.1), (10.0, 1.0)],
            ));
        }
        let svg = render(&c).unwrap();
        well_formed(&svg);
        assert!(
            svg.contains("more\n</text>"),
            "rows beyond the height are summarised"
        );
        // Long names are shortened to fit 40 % of the width.
        assert!(!has_text(&svg, &c.series[0].name));
        assert!(svg.contains("...\n</text>"));
    }

    #[test]
    fn extreme_ranges_do_not_panic() {
        for (log, pts) in [
            (false, vec![(-1e308, -1e308), (1e308, 1e308)]),
            (true, vec![(1e-300, 1e-300), (1e300, 1e300)]),
            (false, vec![(5.0, 1e-9), (5.0, 1e-9)]),
        ] {
            let mut c = Chart::new("t", "x", "y");
            (c.log_x, c.log_y) = (log, log);
            c.series.push(Series::new("a", pts));
            well_formed(&render(&c).unwrap());
        }
    }

    #[test]
    fn reference_label_avoids_lines() {
        let a = (0.0, 0.0);
        assert!(segment_hits_box(a, (2.0, 2.0), (0.9, 1.1), (0.9, 1.1)));
        assert!(!segment_hits_box(a, (2.0, 0.0), (0.9, 1.1), (0.9, 1.1)));
        assert!(segment_hits_box(
            (1.0, -5.0),
            (1.0, 5.0),
            (0.9, 1.1),
            (0.9, 1.1)
        ));
        // Fig. 10's a_w line: the right end is crossed by the action curve, the left is free.
        let svg = render(&comfort_chart(0.42)).unwrap();
        let label = svg.find(">\ndesign a_w").unwrap();
        let tag = &svg[svg[..label].rfind("<text").unwrap()..label];
        assert!(tag.contains("text-anchor=\"start\""), "{tag}");
    }

    /// Writes one sample of each figure to the temp dir's `ridega-plots/` (run with --ignored).
    #[test]
    #[ignore = "writes sample figures for a human to look at"]
    fn write_samples() {
        let dir = std::env::temp_dir().join("ridega-plots");
        std::fs::create_dir_all(&dir).unwrap();
        for (name, c) in [
            ("fig6-seat-acceleration", fig6()),
            ("fig7-convergence", fig7(100)),
            ("fig8-transmissibility", fig8(false)),
            ("fig8-transmissibility-loglog", fig8(true)),
            ("fig10-comfort", comfort_chart(0.42)),
            ("fig10-comfort-small", {
                let mut c = comfort_chart(1.3);
                c.width = 480;
                c.height = 300;
                c
            }),
        ] {
            std::fs::write(dir.join(format!("{name}.svg")), render(&c).unwrap()).unwrap();
        }
    }
}
