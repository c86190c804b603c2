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
//! ([`crate::simd::F64s`], compiled for SSE2, AVX2 and AVX-512F like the batched time-domain
//! kernel) with one partial sum per lane, added up in a fixed order at the end, so a result does
//! not depend on the machine's instruction set or thread count. [`SpectralGrid::evaluate_by_frf`]
//! is the reference (the model's frequency response, summed point by point); a test checks the
//! two agree to 1e-12.
//!
//! The peak-type quantities of the time domain have no exact spectral counterpart; for a
//! stationary Gaussian signal the method reports the usual estimates, documented here and in the
//! README: maxima (peak seat acceleration, max tyre deflection, max suspension travel) as
//! 3 sigma; accel_ratio as sigma(z3'') / sigma(q'') (the ratio of mean absolute values of two
//! Gaussian signals); VDV as (3 a_w^4 T)^(1/4) (the fourth moment of a Gaussian is 3 sigma^4);
//! MTVV as a_w (stationary); crest factor 3.

use crate::metrics::Metrics;
use crate::model::Model;
use crate::road::{iso8608_gd, RoadClass};
use crate::simd::F64s;
use crate::wk::wk_magnitude;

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
        self.result(dispatch(&Coefficients::new(model), &self.lanes))
    }

    /// The standard deviations from the integrals of (seat acceleration, a_w, travel, tyre).
    fn result(&self, [acc, aw, tr, ty]: [f64; 4]) -> SpectralResult {
        SpectralResult {
            sigma_seat_acc: acc.sqrt(),
            a_w: aw.sqrt(),
            sigma_travel: tr.sqrt(),
            sigma_tyre: ty.sqrt(),
            sigma_road_acc: self.sigma_road_acc,
        }
    }

    /// The same integrals from the model's frequency response ([`Model::frf`]) point by point:
    /// the reference [`Self::evaluate`] is tested against.
    pub fn evaluate_by_frf(&self, model: &Model) -> SpectralResult {
        let (mut acc, mut aw, mut tr, mut ty) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..self.f.len() {
            let r = model.frf(self.f[i]);
            let om2 = (2.0 * std::f64::consts::PI * self.f[i]).powi(2);
            let a2 = r.z3_q.norm_sqr() * om2 * om2 * self.weight[i];
            acc += a2;
            aw += a2 * self.wk2[i];
            tr += r.travel_q.norm_sqr() * self.weight[i];
            ty += r.tyre_q.norm_sqr() * self.weight[i];
        }
        self.result([acc, aw, tr, ty])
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
fn kernel(c: &Coefficients, grid: &[GridLanes]) -> [f64; 4] {
    let mut sums = [[0.0; SL]; 4];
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
            sums[0][l] += z3 * g.acc_weight.0[l];
            sums[1][l] += z3 * g.aw_weight.0[l];
            sums[2][l] += b2 * norm2((d10_d22.0 + n1.0, d10_d22.1 + n1.1)) * inv * g.weight.0[l];
            sums[3][l] += norm2((n0.0 - bn1.0, n0.1 - bn1.1)) * inv * g.weight.0[l];
        }
    }
    // Lanes added in a fixed order: the result is the same on every instruction set.
    sums.map(|v| v.iter().sum())
}

#[allow(unsafe_code)]
fn dispatch(c: &Coefficients, grid: &[GridLanes]) -> [f64; 4] {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: AVX-512F was detected on this CPU just above.
            return unsafe { kernel_avx512(c, grid) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: AVX2 was detected on this CPU just above.
            return unsafe { kernel_avx2(c, grid) };
        }
    }
    kernel(c, grid)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn kernel_avx512(c: &Coefficients, grid: &[GridLanes]) -> [f64; 4] {
    kernel(c, grid)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn kernel_avx2(c: &Coefficients, grid: &[GridLanes]) -> [f64; 4] {
    kernel(c, grid)
}

impl SpectralResult {
    /// The Gaussian estimates of every metric for a window of `window` seconds (module docs).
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrate::{simulate, Excitation, Integrator};
    use crate::metrics::rms;
    use crate::model::{Nonlinear, Params};
    use crate::road::{Iso8608Road, Road};
    use crate::wk::WkFilter;
    use std::sync::Arc;

    /// The closed-form kernel against the model's frequency response summed point by point,
    /// for every damper law and the GA box's corners.
    #[test]
    fn cramer_kernel_matches_the_frequency_response() {
        use crate::model::Damper;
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

    /// The spectral a_w and standard deviations agree with a long time-domain simulation on a
    /// synthesised road of the same class (linear model, exact integrator).
    #[test]
    fn spectral_agrees_with_long_time_domain_simulation() {
        let m = Model::new(Params::seed(), Nonlinear::off());
        let speed = 100.0 / 3.6;
        let grid = SpectralGrid::new(RoadClass::E, speed, 0.01, 10.0, 2001);
        let s = grid.evaluate(&m);
        let dt = 1e-4;
        let t_end = 120.0;
        let skip = (10.0 / dt) as usize;
        let mut got = [0.0; 3];
        let seeds = [11_u64, 12];
        for seed in seeds {
            let road = Road::Iso8608 {
                road: Arc::new(Iso8608Road::new(RoadClass::E, seed, 0.01, 10.0, 1000)),
                speed,
            };
            let ex = Excitation::new(&road, dt, (t_end / dt) as usize, false);
            let r = simulate(&m, &ex, Integrator::Exact);
            let aw = WkFilter::new(1.0 / dt).apply(&r.seat_acc);
            got[0] += rms(&aw[skip..]).powi(2);
            got[1] += rms(&r.suspension_travel[skip..]).powi(2);
            got[2] += rms(&r.tyre_deflection[skip..]).powi(2);
        }
        let n = seeds.len() as f64;
        let got = got.map(|v| (v / n).sqrt());
        for (name, t, f) in [
            ("a_w", got[0], s.a_w),
            ("travel", got[1], s.sigma_travel),
            ("tyre", got[2], s.sigma_tyre),
        ] {
            assert!((t - f).abs() / f < 0.03, "{name}: time {t}, spectral {f}");
        }
    }
}
