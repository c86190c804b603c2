//! Frequency-domain evaluation of the linear model on an ISO 8608 random road.
//!
//! On a stationary Gaussian road the response of a linear model is stationary Gaussian too, and
//! its variances follow exactly from the frequency response: sigma^2 = integral |H(f)|^2 G_q(f) df,
//! with the temporal road PSD G_q(f) = Gd(n) / V at n = f / V (one-sided). This gives a_w with no
//! time stepping at all, for the cost of one complex 3x3 solve per grid frequency. The grid,
//! road PSD and Wk weighting are computed once per scenario and shared by all designs.
//!
//! The integral runs over spatial frequencies n_min..n_max (0.01 to 10 cycles/m by default) on a
//! log-spaced grid with Simpson's rule in ln f (log spacing resolves the 1-2 Hz body and the
//! 10-12 Hz wheel-hop resonances with the same relative resolution).
//!
//! **The kernel.** Only |z3|^2, |z2 - z1|^2 and |1 - z1|^2 are needed, so the 3x3 solve is
//! written by Cramer's rule on the tridiagonal dynamic stiffness D (b = kt + j w ct):
//!
//! ```text
//! N1 = d11 d22 - d12 d21,   N0 = det D = d00 N1 - d01 d10 d22
//! z1 = b N1 / N0,   z2 = -b d10 d22 / N0,   z3 = b d10 d21 / N0
//! |z3|^2 = |b|^2 |d10|^2 |d21|^2 / |N0|^2
//! |z2 - z1|^2 = |b|^2 |d10 d22 + N1|^2 / |N0|^2,   |1 - z1|^2 = |N0 - b N1|^2 / |N0|^2
//! ```
//!
//! one real division per frequency instead of eight. The frequencies are processed in lanes
//! ([`crate::physics::simd::F64s`], compiled for SSE2, AVX2 and AVX-512F like the batched time-domain
//! kernel) with one partial sum per lane, added up in a fixed order at the end, so a result does
//! not depend on the machine's instruction set or thread count. [`SpectralGrid::evaluate_by_frf`]
//! is the reference (the model's frequency response, summed point by point); a test checks the
//! two agree to 1e-12.
//!
//! The peak-type quantities of the time domain have no exact spectral counterpart; for a
//! stationary Gaussian signal the method reports the usual estimates, documented here and in the
//! README: maxima (peak seat acceleration, max tyre deflection, max suspension travel) as
//! 3 sigma (`spectral.peaks = "3sigma"`, the default) or as the expected maximum of |x| over
//! `spectral.duration` seconds (`"expected-max"`: Davenport's peak factor
//! [`davenport_peak_factor`] from each quantity's zero up-crossing rate, sqrt(m2 / m0) / 2 pi,
//! its second spectral moment m2 integrated on the same grid); accel_ratio as sigma(z3'') / sigma(q'') (the ratio of mean absolute values of two
//! Gaussian signals); VDV as (3 a_w^4 T)^(1/4) (the fourth moment of a Gaussian is 3 sigma^4);
//! MTVV as a_w (stationary); crest factor 3.

use crate::physics::metrics::Metrics;
use crate::physics::model::Model;
use crate::physics::road::{iso8608_gd, RoadClass};
use crate::physics::simd::{self, F64s, Isa, Kernel};
use crate::physics::wk::wk_magnitude;

/// The quadrature grid of one spectral scenario: frequencies and weights that already include
/// the road PSD, so that sigma^2 = sum_i weight_i |H(f_i)|^2.
#[derive(Debug, Clone)]
pub struct SpectralGrid {
    f: Vec<f64>,
    weight: Vec<f64>,
    wk2: Vec<f64>,
    sigma_road_acc: f64,
    /// The kernel's lanes: w = 2 pi f, w^2, weight (travel, tyre), w^4 weight (seat
    /// acceleration) and w^4 weight |Wk|^2 (a_w), padded to whole lanes with zero weights.
    lanes: Vec<GridLanes>,
}

/// Lane count of the spectral kernel.
const SL: usize = 8;

#[derive(Debug, Clone, Copy)]
struct GridLanes {
    w: F64s<SL>,
    w2: F64s<SL>,
    weight: F64s<SL>,
    acc_weight: F64s<SL>,
    aw_weight: F64s<SL>,
}

/// How the spectral method reads the peak-type quantities (config `spectral.peaks`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, Default)]
pub enum Peaks {
    /// 3 sigma (the default; the results of earlier versions).
    #[default]
    #[serde(rename = "3sigma")]
    ThreeSigma,
    /// The expected maximum of |x| over a duration, by Davenport's peak factor.
    #[serde(rename = "expected-max")]
    ExpectedMax,
}

/// Euler's constant, in Davenport's peak factor.
const EULER_GAMMA: f64 = 0.577_215_664_901_532_9;

/// Davenport's (1964) peak factor: the expected maximum of |x| over `duration` seconds of a
/// stationary Gaussian process with zero up-crossing rate `nu0` (Hz), in units of its standard
/// deviation: a + 0.5772 / a with a = sqrt(2 ln(2 nu0 T)), 2 nu0 T being the expected number of
/// crossings of the mean either way (the absolute maximum counts both signs). The asymptotic
/// form needs many crossings; below e of them (a < sqrt 2, where a + 0.5772 / a stops falling
/// towards its minimum and turns up) the count is held at e, which gives 1.82.
pub fn davenport_peak_factor(nu0: f64, duration: f64) -> f64 {
    let a = (2.0 * (2.0 * nu0 * duration).max(std::f64::consts::E).ln()).sqrt();
    a + EULER_GAMMA / a
}

/// Standard deviations (RMS about the static equilibrium) of the response on the road.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpectralResult {
    /// RMS seat acceleration (m/s^2).
    pub sigma_seat_acc: f64,
    /// Wk-weighted RMS seat acceleration a_w (m/s^2).
    pub a_w: f64,
    /// RMS suspension travel (m).
    pub sigma_travel: f64,
    /// RMS tyre deflection (m).
    pub sigma_tyre: f64,
    /// RMS road acceleration (m/s^2).
    pub sigma_road_acc: f64,
    /// Zero up-crossing rates nu0 = sqrt(m2 / m0) / (2 pi) (Hz) of the seat acceleration, the
    /// suspension travel and the tyre deflection, from the spectral moments on the same grid;
    /// `None` unless asked for ([`SpectralGrid::evaluate_with_rates`]).
    pub rates: Option<[f64; 3]>,
}

impl SpectralGrid {
    /// Grid for a class of road at `speed` (m/s) over spatial frequencies n_min..n_max
    /// (cycles/m) with `points` (odd) log-spaced points.
    pub fn new(
        class: RoadClass,
        speed: f64,
        n_min: f64,
        n_max: f64,
        points: usize,
    ) -> SpectralGrid {
        let points = if points.is_multiple_of(2) {
            points + 1
        } else {
            points
        }
        .max(3);
        let (f_lo, f_hi) = (n_min * speed, n_max * speed);
        let h = (f_hi / f_lo).ln() / (points - 1) as f64;
        let mut f = Vec::with_capacity(points);
        let mut weight = Vec::with_capacity(points);
        let mut wk2 = Vec::with_capacity(points);
        let mut road_acc2 = 0.0;
        for i in 0..points {
            let fi = f_lo * (h * i as f64).exp();
            let simpson = if i == 0 || i == points - 1 {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            };
            // d f = f d(ln f); G_q(f) = Gd(f / V) / V.
            let gq = iso8608_gd(class, fi / speed) / speed;
            let w = simpson * h / 3.0 * fi * gq;
            let om2 = (2.0 * std::f64::consts::PI * fi).powi(2);
            road_acc2 += w * om2 * om2;
            f.push(fi);
            weight.push(w);
            let wk = wk_magnitude(fi);
            wk2.push(wk * wk);
        }
        let lanes = f
            .chunks(SL)
            .enumerate()
            .map(|(c, fs)| {
                let z = F64s::splat(0.0);
                let mut g = GridLanes {
                    w: z,
                    w2: z,
                    weight: z,
                    acc_weight: z,
                    aw_weight: z,
                };
                for l in 0..SL {
                    // Padding repeats the last frequency with zero weight.
                    let i = (c * SL + l).min(points - 1);
                    let w = 2.0 * std::f64::consts::PI * f[i];
                    let om2 = w * w;
                    let wt = if l < fs.len() { weight[i] } else { 0.0 };
                    g.w.0[l] = w;
                    g.w2.0[l] = om2;
                    g.weight.0[l] = wt;
                    g.acc_weight.0[l] = om2 * om2 * wt;
                    g.aw_weight.0[l] = om2 * om2 * wt * wk2[i];
                }
                g
            })
            .collect();
        SpectralGrid {
            f,
            weight,
            wk2,
            sigma_road_acc: road_acc2.sqrt(),
            lanes,
        }
    }

    /// Number of grid points.
    pub fn len(&self) -> usize {
        self.f.len()
    }

    /// Whether the grid is empty (never, for a grid made by `new`).
    pub fn is_empty(&self) -> bool {
        self.f.is_empty()
    }

    /// RMS of the road displacement over the grid (m), the integral of G_q alone.
    pub fn sigma_road(&self) -> f64 {
        self.weight.iter().sum::<f64>().sqrt()
    }

    /// Integrates the model's responses over the grid (module docs: the kernel).
    pub fn evaluate(&self, model: &Model) -> SpectralResult {
        let s = dispatch::<false>(&Coefficients::new(model), &self.lanes);
        self.result([s[0], s[1], s[2], s[3]], None)
    }

    /// [`Self::evaluate`] with the second spectral moments m2 = integral (2 pi f)^2 G(f) df of
    /// the seat acceleration, travel and tyre deflection as well, for their zero up-crossing
    /// rates ([`SpectralResult::rates`]). The standard deviations are those of `evaluate`, bit
    /// for bit (the same sums in the same order; three more beside them).
    pub fn evaluate_with_rates(&self, model: &Model) -> SpectralResult {
        let s = dispatch::<true>(&Coefficients::new(model), &self.lanes);
        self.result([s[0], s[1], s[2], s[3]], Some([s[4], s[5], s[6]]))
    }

    /// The standard deviations from the integrals of (seat acceleration, a_w, travel, tyre),
    /// and the rates from the second moments of (seat acceleration, travel, tyre).
    fn result(&self, [acc, aw, tr, ty]: [f64; 4], m2: Option<[f64; 3]>) -> SpectralResult {
        let rate = |m2: f64, m0: f64| (m2 / m0).sqrt() / (2.0 * std::f64::consts::PI);
        SpectralResult {
            sigma_seat_acc: acc.sqrt(),
            a_w: aw.sqrt(),
            sigma_travel: tr.sqrt(),
            sigma_tyre: ty.sqrt(),
            sigma_road_acc: self.sigma_road_acc,
            rates: m2.map(|[a, t, y]| [rate(a, acc), rate(t, tr), rate(y, ty)]),
        }
    }

    /// The same integrals from the model's frequency response ([`Model::frf`]) point by point:
    /// the reference [`Self::evaluate`] is tested against.
    pub fn evaluate_by_frf(&self, model: &Model) -> SpectralResult {
        let (mut acc, mut aw, mut tr, mut ty) = (0.0, 0.0, 0.0, 0.0);
        let mut m2 = [0.0; 3];
        for i in 0..self.f.len() {
            let r = model.frf(self.f[i]);
            let om2 = (2.0 * std::f64::consts::PI * self.f[i]).powi(2);
            let a2 = r.z3_q.norm_sqr() * om2 * om2 * self.weight[i];
            let t2 = r.travel_q.norm_sqr() * self.weight[i];
            let y2 = r.tyre_q.norm_sqr() * self.weight[i];
            acc += a2;
            aw += a2 * self.wk2[i];
            tr += t2;
            ty += y2;
            m2[0] += a2 * om2;
            m2[1] += t2 * om2;
            m2[2] += y2 * om2;
        }
        self.result([acc, aw, tr, ty], Some(m2))
    }
}

/// The design's entries of the dynamic stiffness D(w) = K - w^2 M + j w C: d_ij = k_ij - w^2
/// m_ij + j w c_ij (model.rs, `Model::frf`).
#[derive(Debug, Clone, Copy)]
struct Coefficients {
    k00: f64,
    c00: f64,
    mu: f64,
    k01: f64,
    c01: f64,
    k10: f64,
    c10: f64,
    k11: f64,
    c11: f64,
    ms: f64,
    k12: f64,
    c12: f64,
    k22: f64,
    c22: f64,
    mp: f64,
    kt: f64,
    ct: f64,
}

impl Coefficients {
    fn new(model: &Model) -> Coefficients {
        let p = &model.p;
        let (c_pas, c_sky) = model.damper_gains();
        Coefficients {
            k00: p.kt + p.ksp,
            c00: p.ct + c_pas,
            mu: p.mu,
            k01: -p.ksp,
            c01: -(c_pas + c_sky),
            k10: -p.ksp,
            c10: -c_pas,
            k11: p.ksp + p.kse,
            c11: c_pas + c_sky + p.cse,
            ms: p.ms,
            k12: -p.kse,
            c12: -p.cse,
            k22: p.kse,
            c22: p.cse,
            mp: p.mp,
            kt: p.kt,
            ct: p.ct,
        }
    }
}

/// Sums of (seat acceleration, a_w, travel, tyre) squared responses over the grid. The body is
/// written per lane (scalar complex arithmetic on lane `l` of each group), a loop the compiler
/// vectorises across the lanes (written with lane-wise value types instead, its complex
/// arithmetic was left scalar by the compiler and ran 6 times slower).
#[inline(always)]
#[allow(clippy::needless_range_loop)] // one index over several arrays is the vectorisable form
fn kernel<const RATES: bool>(c: &Coefficients, grid: &[GridLanes]) -> [f64; 7] {
    let mut sums = [[0.0; SL]; 7];
    for g in grid {
        for l in 0..SL {
            let (w, w2) = (g.w.0[l], g.w2.0[l]);
            let mul = |a: (f64, f64), b: (f64, f64)| (a.0 * b.0 - a.1 * b.1, a.0 * b.1 + a.1 * b.0);
            let norm2 = |a: (f64, f64)| a.0 * a.0 + a.1 * a.1;
            let d00 = (c.k00 - w2 * c.mu, w * c.c00);
            let d01 = (c.k01, w * c.c01);
            let d10 = (c.k10, w * c.c10);
            let d11 = (c.k11 - w2 * c.ms, w * c.c11);
            let d12 = (c.k12, w * c.c12);
            let d22 = (c.k22 - w2 * c.mp, w * c.c22);
            let b = (c.kt, w * c.ct);
            let p = mul(d11, d22);
            let q = mul(d12, d12);
            let n1 = (p.0 - q.0, p.1 - q.1);
            let d10_d22 = mul(d10, d22);
            let p = mul(d00, n1);
            let q = mul(d01, d10_d22);
            let n0 = (p.0 - q.0, p.1 - q.1);
            let inv = 1.0 / norm2(n0);
            let b2 = norm2(b);
            let z3 = b2 * norm2(d10) * norm2(d12) * inv;
            let bn1 = mul(b, n1);
            let acc = z3 * g.acc_weight.0[l];
            let travel = b2 * norm2((d10_d22.0 + n1.0, d10_d22.1 + n1.1)) * inv * g.weight.0[l];
            let tyre = norm2((n0.0 - bn1.0, n0.1 - bn1.1)) * inv * g.weight.0[l];
            sums[0][l] += acc;
            sums[1][l] += z3 * g.aw_weight.0[l];
            sums[2][l] += travel;
            sums[3][l] += tyre;
            if RATES {
                // Second spectral moments: the same integrands times w^2.
                sums[4][l] += acc * w2;
                sums[5][l] += travel * w2;
                sums[6][l] += tyre * w2;
            }
        }
    }
    // Lanes added in a fixed order: the result is the same on every instruction set.
    sums.map(|v| v.iter().sum())
}

/// The grid loop as a [`Kernel`], so [`simd::dispatch`] compiles it per instruction set.
struct Sums<'c, 'g, const RATES: bool> {
    c: &'c Coefficients,
    grid: &'g [GridLanes],
}

impl<const RATES: bool> Kernel for Sums<'_, '_, RATES> {
    type Output = [f64; 7];

    #[inline(always)]
    fn run(self) -> [f64; 7] {
        kernel::<RATES>(self.c, self.grid)
    }
}

fn dispatch<const RATES: bool>(c: &Coefficients, grid: &[GridLanes]) -> [f64; 7] {
    simd::dispatch(Isa::best(), Sums::<RATES> { c, grid })
}

impl SpectralResult {
    /// The Gaussian estimates of every metric for a window of `window` seconds (module docs),
    /// the maxima as 3 sigma.
    pub fn metrics(&self, window: f64) -> Metrics {
        Metrics {
            accel_ratio: self.sigma_seat_acc / self.sigma_road_acc,
            peak_seat_accel: 3.0 * self.sigma_seat_acc,
            rms_seat_accel: self.sigma_seat_acc,
            wk_rms: self.a_w,
            vdv: (3.0 * self.a_w.powi(4) * window).powf(0.25),
            mtvv: self.a_w,
            crest_factor: 3.0,
            max_tyre_deflection: 3.0 * self.sigma_tyre,
            max_suspension_travel: 3.0 * self.sigma_travel,
        }
    }

    /// [`Self::metrics`] with the maxima read as `peaks` says: 3 sigma, or the expected maximum
    /// of |x| over `duration` seconds by [`davenport_peak_factor`] from each quantity's own
    /// zero up-crossing rate (which needs [`SpectralGrid::evaluate_with_rates`]; without the
    /// rates, 3 sigma). The crest factor of a_w stays 3 in both readings.
    pub fn metrics_with(&self, window: f64, peaks: Peaks, duration: f64) -> Metrics {
        let mut m = self.metrics(window);
        if let (Peaks::ExpectedMax, Some([acc, travel, tyre])) = (peaks, self.rates) {
            m.peak_seat_accel = davenport_peak_factor(acc, duration) * self.sigma_seat_acc;
            m.max_suspension_travel = davenport_peak_factor(travel, duration) * self.sigma_travel;
            m.max_tyre_deflection = davenport_peak_factor(tyre, duration) * self.sigma_tyre;
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::model::{Nonlinear, Params};

    /// The closed-form kernel against the model's frequency response summed point by point,
    /// for every damper law and the GA box's corners.
    #[test]
    fn cramer_kernel_matches_the_frequency_response() {
        use crate::physics::model::Damper;
        for damper in [Damper::Passive, Damper::Skyhook, Damper::Hybrid] {
            for (ksp, csp, kse, cse) in [
                (25e3, 2150.0, 4e3, 1500.0),
                (10e3, 1800.0, 3e3, 1000.0),
                (40e3, 2500.0, 6.5e3, 3e3),
            ] {
                let mut p = Params::seed();
                (p.ksp, p.csp, p.kse, p.cse, p.damper, p.c_sky) =
                    (ksp, csp, kse, cse, damper, 800.0);
                let m = Model::new(p, Nonlinear::off());
                // An odd grid length that leaves a partial last lane.
                let g = SpectralGrid::new(RoadClass::E, 100.0 / 3.6, 0.01, 10.0, 2003);
                let (a, b) = (g.evaluate(&m), g.evaluate_by_frf(&m));
                for (name, x, y) in [
                    ("seat", a.sigma_seat_acc, b.sigma_seat_acc),
                    ("a_w", a.a_w, b.a_w),
                    ("travel", a.sigma_travel, b.sigma_travel),
                    ("tyre", a.sigma_tyre, b.sigma_tyre),
                ] {
                    assert!((x - y).abs() <= 1e-12 * y, "{damper:?} {name}: {x} vs {y}");
                }
            }
        }
    }

    #[test]
    fn road_variance_matches_closed_form() {
        // sigma^2 = Gd(n0) n0^2 (1/n_min - 1/n_max) for the n^-2 PSD.
        let g = SpectralGrid::new(RoadClass::A, 20.0, 0.01, 10.0, 2001);
        let want = (16e-6 * 0.01 * (100.0 - 0.1_f64)).sqrt();
        assert!(
            (g.sigma_road() - want).abs() / want < 1e-6,
            "{}",
            g.sigma_road()
        );
    }

    #[test]
    fn response_scales_with_sqrt_of_class_psd() {
        let m = Model::new(Params::seed(), Nonlinear::off());
        let a = SpectralGrid::new(RoadClass::C, 27.0, 0.01, 10.0, 1001).evaluate(&m);
        let b = SpectralGrid::new(RoadClass::D, 27.0, 0.01, 10.0, 1001).evaluate(&m);
        assert!((b.a_w / a.a_w - 2.0).abs() < 1e-12);
        assert!((b.sigma_tyre / a.sigma_tyre - 2.0).abs() < 1e-12);
    }

    #[test]
    fn grid_is_converged() {
        let m = Model::new(Params::seed(), Nonlinear::off());
        let a = SpectralGrid::new(RoadClass::E, 100.0 / 3.6, 0.01, 10.0, 2001).evaluate(&m);
        let b = SpectralGrid::new(RoadClass::E, 100.0 / 3.6, 0.01, 10.0, 8001).evaluate(&m);
        assert!((a.a_w - b.a_w).abs() / b.a_w < 1e-6);
        assert!((a.sigma_travel - b.sigma_travel).abs() / b.sigma_travel < 1e-6);
    }

    /// The moments behind the expected maximum: the kernel's rates equal the frequency
    /// response's to 1e-12, and asking for them leaves the standard deviations' bits alone.
    #[test]
    fn rates_match_the_frequency_response_and_leave_the_sigmas_alone() {
        let m = Model::new(Params::seed(), Nonlinear::off());
        let g = SpectralGrid::new(RoadClass::E, 100.0 / 3.6, 0.01, 10.0, 2001);
        let (plain, with, frf) = (
            g.evaluate(&m),
            g.evaluate_with_rates(&m),
            g.evaluate_by_frf(&m),
        );
        assert_eq!(plain.rates, None);
        assert_eq!(
            [
                plain.sigma_seat_acc,
                plain.a_w,
                plain.sigma_travel,
                plain.sigma_tyre
            ]
            .map(f64::to_bits),
            [
                with.sigma_seat_acc,
                with.a_w,
                with.sigma_travel,
                with.sigma_tyre
            ]
            .map(f64::to_bits)
        );
        let (a, b) = (with.rates.expect("rates"), frf.rates.expect("rates"));
        for i in 0..3 {
            assert!(
                (a[i] - b[i]).abs() <= 1e-12 * b[i],
                "rate {i}: {} vs {}",
                a[i],
                b[i]
            );
        }
        // The travel crosses its mean at a body-to-wheel rate, the tyre deflection faster.
        assert!(a[1] > 1.0 && a[2] > a[1], "{a:?}");
        // 3 sigma is the default reading, bit for bit.
        assert_eq!(
            with.metrics_with(10.0, Peaks::ThreeSigma, 120.0),
            plain.metrics(10.0)
        );
        let e = with.metrics_with(10.0, Peaks::ExpectedMax, 120.0);
        assert_eq!(
            e.max_tyre_deflection,
            davenport_peak_factor(a[2], 120.0) * with.sigma_tyre
        );
        assert_eq!(e.wk_rms, with.a_w);
    }

    /// Davenport's peak factor: a + 0.5772 / a, a = sqrt(2 ln(2 nu0 T)); it grows with the
    /// duration and passes 3 at 2 nu0 T = 49.4 crossings, and is held at e crossings below.
    #[test]
    fn davenport_peak_factor_values() {
        // 2 nu0 T = 1000: a = sqrt(2 ln 1000) = 3.7169, factor 3.8722.
        let k = davenport_peak_factor(5.0, 100.0);
        assert!(
            (k - (3.716_922 + 0.577_215_66 / 3.716_922)).abs() < 1e-5,
            "{k}"
        );
        assert!(davenport_peak_factor(1.0, 10.0) < davenport_peak_factor(1.0, 100.0));
        assert!(davenport_peak_factor(1.0, 24.0) < 3.0 && davenport_peak_factor(1.0, 25.0) > 3.0);
        let floor = 2f64.sqrt() + 0.577_215_664_901_532_9 / 2f64.sqrt();
        assert!((davenport_peak_factor(1e-3, 1.0) - floor).abs() < 1e-12);
    }
}
