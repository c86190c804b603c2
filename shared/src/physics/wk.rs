//! ISO 2631-1 frequency weighting Wk (vertical whole-body vibration, seated person).
//!
//! This module owns the weighting that turns the seat acceleration z3'' into the weighted
//! acceleration a_w every comfort metric is computed from (`wk_rms`, `vdv`, `mtvv`,
//! `crest_factor`). It holds two forms of the same filter:
//!
//! - [`wk_analog`] / [`wk_magnitude`]: the analog definition of ISO 2631-1 Annex A, the product of
//!   band limiting (high-pass 0.4 Hz and low-pass 100 Hz, both Butterworth, Q = 1/sqrt 2), the
//!   acceleration-velocity transition (f3 = f4 = 12.5 Hz, Q4 = 0.63) and the upward step
//!   (f5 = 2.37 Hz, Q5 = 0.91, f6 = 3.35 Hz, Q6 = 0.91). The spectral evaluation uses this one,
//!   and it is the reference the digital filter is tested against (|Wk| = 0.482 at 1 Hz, 1.054 at
//!   6.31 Hz, 0.0887 at 100 Hz).
//! - [`WkFilter`]: a digital realisation as four second-order sections for time-domain records.
//!   Each analog section is mapped with the bilinear transform after pre-warping every
//!   characteristic frequency of the section (w' = 2 fs tan(w / (2 fs))), so that each pole pair
//!   and zero pair keeps its natural frequency and Q. At the simulation rate (fs = 10 kHz) the
//!   digital magnitude is within 0.0013 dB of the analog Wk over 0.5-80 Hz (0.031 dB at fs = 2 kHz);
//!   the tests pin both.
//!
//! The filter is built once per sample rate and reused: it holds only coefficients, and
//! [`WkFilter::apply`] starts every record from zero state, so filtering is a pure function of
//! the input.

use nalgebra::Complex;
use std::f64::consts::{PI, SQRT_2};

/// Band-limiting high-pass corner f1 (Hz).
pub const F1: f64 = 0.4;
/// Band-limiting low-pass corner f2 (Hz).
pub const F2: f64 = 100.0;
/// Acceleration-velocity transition zero f3 (Hz).
pub const F3: f64 = 12.5;
/// Acceleration-velocity transition pole f4 (Hz).
pub const F4: f64 = 12.5;
/// Quality factor of the transition pole pair Q4.
pub const Q4: f64 = 0.63;
/// Upward-step zero pair f5 (Hz).
pub const F5: f64 = 2.37;
/// Quality factor of the upward-step zero pair Q5.
pub const Q5: f64 = 0.91;
/// Upward-step pole pair f6 (Hz).
pub const F6: f64 = 3.35;
/// Quality factor of the upward-step pole pair Q6.
pub const Q6: f64 = 0.91;
/// Quality factor of both band-limiting stages (Butterworth), 1/sqrt 2.
const Q_BAND: f64 = 1.0 / SQRT_2;

/// An analog second-order section in s: `(n[2] s^2 + n[1] s + n[0]) / (d[2] s^2 + d[1] s + d[0])`
/// (coefficients in ascending powers of s, s in rad/s).
#[derive(Debug, Clone, Copy)]
struct AnalogSection {
    n: [f64; 3],
    d: [f64; 3],
}

impl AnalogSection {
    fn eval(&self, s: Complex<f64>) -> Complex<f64> {
        let num = (s * self.n[2] + self.n[1]) * s + self.n[0];
        let den = (s * self.d[2] + self.d[1]) * s + self.d[0];
        num / den
    }

    /// The bilinear transform s = k (1 - z^-1) / (1 + z^-1), normalised to a[0] = 1.
    fn bilinear(&self, k: f64) -> Biquad {
        let map = |c: &[f64; 3]| {
            let k2 = c[2] * k * k;
            let k1 = c[1] * k;
            [k2 + k1 + c[0], 2.0 * (c[0] - k2), k2 - k1 + c[0]]
        };
        let b = map(&self.n);
        let a = map(&self.d);
        let a0 = a[0];
        Biquad {
            b: [b[0] / a0, b[1] / a0, b[2] / a0],
            a: [1.0, a[1] / a0, a[2] / a0],
        }
    }
}

/// The four analog sections of Wk with the given angular frequencies (rad/s), in the order
/// high-pass, low-pass, a-v transition, upward step. `w` = [w1, w2, w3, w4, w5, w6].
fn analog_sections(w: [f64; 6]) -> [AnalogSection; 4] {
    let [w1, w2, w3, w4, w5, w6] = w;
    [
        // High-pass: s^2 / (s^2 + s w1 / Q + w1^2).
        AnalogSection {
            n: [0.0, 0.0, 1.0],
            d: [w1 * w1, w1 / Q_BAND, 1.0],
        },
        // Low-pass: w2^2 / (s^2 + s w2 / Q + w2^2).
        AnalogSection {
            n: [w2 * w2, 0.0, 0.0],
            d: [w2 * w2, w2 / Q_BAND, 1.0],
        },
        // A-v transition: (s / w3 + 1) / (s^2 / w4^2 + s / (Q4 w4) + 1).
        AnalogSection {
            n: [1.0, 1.0 / w3, 0.0],
            d: [1.0, 1.0 / (Q4 * w4), 1.0 / (w4 * w4)],
        },
        // Upward step: (s^2 + s w5 / Q5 + w5^2) / (s^2 + s w6 / Q6 + w6^2); the (w5/w6)^2 of the
        // standard's normalised form cancels into these monic polynomials (DC gain (w5/w6)^2,
        // high-frequency gain 1).
        AnalogSection {
            n: [w5 * w5, w5 / Q5, 1.0],
            d: [w6 * w6, w6 / Q6, 1.0],
        },
    ]
}

fn analog_frequencies() -> [f64; 6] {
    [F1, F2, F3, F4, F5, F6].map(|f| 2.0 * PI * f)
}

/// The analog Wk weighting of ISO 2631-1 Annex A: complex gain at s = j 2 pi f (f in Hz).
///
/// Dimensionless (weighted acceleration per unweighted acceleration). Check values:
/// |Wk| = 0.482 at 1 Hz, 1.054 at 6.31 Hz, 0.0887 at 100 Hz.
pub fn wk_analog(f_hz: f64) -> Complex<f64> {
    let s = Complex::new(0.0, 2.0 * PI * f_hz);
    analog_sections(analog_frequencies())
        .iter()
        .fold(Complex::new(1.0, 0.0), |h, sec| h * sec.eval(s))
}

/// |Wk| at f (Hz), the analog magnitude of [`wk_analog`].
pub fn wk_magnitude(f_hz: f64) -> f64 {
    wk_analog(f_hz).norm()
}

/// One digital second-order section
/// `H(z) = (b[0] + b[1] z^-1 + b[2] z^-2) / (a[0] + a[1] z^-1 + a[2] z^-2)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Biquad {
    /// Numerator coefficients, ascending powers of z^-1 (dimensionless).
    pub b: [f64; 3],
    /// Denominator coefficients, ascending powers of z^-1 (dimensionless); `a[0]` is always 1.
    pub a: [f64; 3],
}

impl Biquad {
    /// The section's response at `z^-1` (a point on the unit circle for a frequency response).
    pub fn response_at(&self, z_inv: Complex<f64>) -> Complex<f64> {
        let num = (z_inv * self.b[2] + self.b[1]) * z_inv + self.b[0];
        let den = (z_inv * self.a[2] + self.a[1]) * z_inv + self.a[0];
        num / den
    }

    /// Filters `y` in place from the state `[s1, s2]`, Direct Form II transposed.
    fn run_in_place(&self, y: &mut [f64], [mut s1, mut s2]: [f64; 2]) {
        let [b0, b1, b2] = self.b;
        let [_, a1, a2] = self.a;
        for v in y.iter_mut() {
            let x = *v;
            let out = b0 * x + s1;
            s1 = b1 * x - a1 * out + s2;
            s2 = b2 * x - a2 * out;
            *v = out;
        }
    }
}

/// The digital Wk filter for one sample rate: four [`Biquad`]s applied in series.
///
/// Build it once per sample rate with [`WkFilter::new`] and reuse it; it carries no state
/// between records.
#[derive(Debug, Clone)]
pub struct WkFilter {
    sections: [Biquad; 4],
    fs: f64,
}

impl WkFilter {
    /// Designs the filter for sample rate `fs` (Hz): bilinear transform of each analog section
    /// with every characteristic frequency pre-warped, w' = 2 fs tan(w / (2 fs)).
    ///
    /// `fs` must be positive and finite; it should be well above 200 Hz (twice the 100 Hz band
    /// limit) for the result to resemble Wk. A characteristic frequency at or above fs/2 cannot
    /// be pre-warped and is used unwarped, which still gives a stable filter. Accuracy against
    /// the analog Wk over 0.5-80 Hz: within 0.0013 dB at 10 kHz, within 0.031 dB at 2 kHz (tests).
    pub fn new(fs: f64) -> WkFilter {
        debug_assert!(
            fs.is_finite() && fs > 0.0,
            "WkFilter: sample rate must be positive and finite, got {fs}"
        );
        let k = 2.0 * fs;
        let warped = analog_frequencies().map(|w| {
            let half = w / k;
            if half < 0.49 * PI {
                k * half.tan()
            } else {
                w
            }
        });
        let sections = analog_sections(warped).map(|sec| sec.bilinear(k));
        WkFilter { sections, fs }
    }

    /// Filters `x` (any unit; the output has the same unit) from zero initial state and returns
    /// the weighted signal, one output per input sample.
    pub fn apply(&self, x: &[f64]) -> Vec<f64> {
        let mut out = Vec::with_capacity(x.len());
        self.apply_into(x, &mut out);
        out
    }

    /// As [`WkFilter::apply`], writing into `out` (cleared first) to reuse its allocation.
    pub fn apply_into(&self, x: &[f64], out: &mut Vec<f64>) {
        self.apply_from_into(x, &[[0.0; 2]; 4], out);
    }

    /// As [`WkFilter::apply`], from the section states `init` (Direct Form II transposed
    /// `[s1, s2]` per section, in application order) instead of zero: a record that starts in
    /// a steady state ([`crate::physics::integrate::steady_state`]).
    pub fn apply_from(&self, x: &[f64], init: &[[f64; 2]; 4]) -> Vec<f64> {
        let mut out = Vec::with_capacity(x.len());
        self.apply_from_into(x, init, &mut out);
        out
    }

    fn apply_from_into(&self, x: &[f64], init: &[[f64; 2]; 4], out: &mut Vec<f64>) {
        out.clear();
        out.extend_from_slice(x);
        for (sec, st) in self.sections.iter().zip(init) {
            sec.run_in_place(out, *st);
        }
    }

    /// The digital frequency response at f (Hz): H(e^{j 2 pi f / fs}).
    pub fn response(&self, f_hz: f64) -> Complex<f64> {
        let z_inv = Complex::from_polar(1.0, -2.0 * PI * f_hz / self.fs);
        self.sections
            .iter()
            .fold(Complex::new(1.0, 0.0), |h, sec| h * sec.response_at(z_inv))
    }

    /// The sample rate the filter was designed for (Hz).
    pub fn fs(&self) -> f64 {
        self.fs
    }

    /// The four sections in application order: high-pass, low-pass, a-v transition, upward step.
    pub fn sections(&self) -> &[Biquad; 4] {
        &self.sections
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn db(x: f64) -> f64 {
        20.0 * x.log10()
    }

    /// Max |dB error| of the digital response against the analog Wk over a dense log grid
    /// from 0.5 to 80 Hz.
    fn max_db_error(fs: f64) -> f64 {
        let filt = WkFilter::new(fs);
        let n = 2000;
        let (lo, hi) = (0.5f64.ln(), 80.0f64.ln());
        (0..=n)
            .map(|i| {
                let f = (lo + (hi - lo) * i as f64 / n as f64).exp();
                (db(filt.response(f).norm()) - db(wk_magnitude(f))).abs()
            })
            .fold(0.0, f64::max)
    }

    fn round3(x: f64) -> f64 {
        // Three significant digits.
        let e = x.abs().log10().floor() as i32 - 2;
        let p = 10f64.powi(e);
        (x / p).round() * p
    }

    #[test]
    fn analog_check_values_iso_2631_annex_a() {
        assert!((round3(wk_magnitude(1.0)) - 0.482).abs() < 1e-12);
        assert!((round3(wk_magnitude(6.31)) - 1.05).abs() < 1e-12);
        assert!((wk_magnitude(6.31) - 1.054).abs() < 5e-4);
        assert!((round3(wk_magnitude(100.0)) - 0.0887).abs() < 1e-12);
    }

    #[test]
    fn analog_asymptotes() {
        // Band limiting kills DC and very high frequencies.
        assert!(wk_magnitude(0.01) < 1e-3);
        assert!(wk_magnitude(10_000.0) < 1e-3);
        // Plateau near 1 between the upward step and the transition.
        assert!((wk_magnitude(5.0) - 1.0).abs() < 0.06);
    }

    #[test]
    fn digital_matches_analog_within_0_1_db_at_10_khz() {
        let err = max_db_error(10_000.0);
        assert!(err < 0.1, "max error {err} dB");
        // The design is far better than required; pin it so a regression shows.
        assert!(err < 2e-3, "max error {err} dB");
    }

    #[test]
    fn digital_accuracy_at_2_khz() {
        let err = max_db_error(2_000.0);
        assert!(err < 0.1, "max error {err} dB");
        assert!(err < 0.05, "max error {err} dB");
    }

    #[test]
    fn a0_is_one_and_sections_are_stable() {
        for fs in [500.0, 2_000.0, 10_000.0, 100_000.0] {
            for sec in WkFilter::new(fs).sections() {
                assert_eq!(sec.a[0], 1.0);
                // Stability triangle of a second-order denominator.
                let (a1, a2) = (sec.a[1], sec.a[2]);
                assert!(a2.abs() < 1.0 && a1.abs() < 1.0 + a2, "fs {fs}: {sec:?}");
            }
        }
    }

    #[test]
    fn sine_at_6_31_hz_has_rms_ratio_1_054() {
        let fs = 10_000.0;
        let f = 6.31;
        let filt = WkFilter::new(fs);
        let n = (30.0 * fs) as usize;
        let x: Vec<f64> = (0..n)
            .map(|k| (2.0 * PI * f * k as f64 / fs).sin())
            .collect();
        let y = filt.apply(&x);
        // Steady state: the last 63 whole periods (~10 s), long after the 0.4 Hz transient.
        let m = (63.0 / f * fs).round() as usize;
        let rms = |v: &[f64]| (v.iter().map(|a| a * a).sum::<f64>() / v.len() as f64).sqrt();
        let ratio = rms(&y[n - m..]) / rms(&x[n - m..]);
        assert!((ratio / 1.054 - 1.0).abs() < 0.005, "ratio {ratio}");
        assert!(
            (ratio / wk_magnitude(f) - 1.0).abs() < 1e-3,
            "ratio {ratio}"
        );
    }

    #[test]
    fn apply_into_equals_apply_and_is_stateless() {
        let filt = WkFilter::new(1_000.0);
        let x: Vec<f64> = (0..500).map(|k| ((k * 7919) % 101) as f64 - 50.0).collect();
        let a = filt.apply(&x);
        let mut b = vec![1.0; 3];
        filt.apply_into(&x, &mut b);
        assert_eq!(a, b);
        assert_eq!(filt.apply(&x), a);
        assert_eq!(filt.fs(), 1_000.0);
    }

    #[test]
    fn impulse_response_matches_frequency_response() {
        // The DFT of a long impulse response equals response() at the bin frequencies.
        let fs = 1_000.0;
        let filt = WkFilter::new(fs);
        let n = 20_000;
        let mut x = vec![0.0; n];
        x[0] = 1.0;
        let h = filt.apply(&x);
        for bin in [20usize, 100, 400] {
            let f = bin as f64 * fs / n as f64;
            let dft = h
                .iter()
                .enumerate()
                .fold(Complex::new(0.0, 0.0), |acc, (k, v)| {
                    acc + Complex::from_polar(*v, -2.0 * PI * (bin * k) as f64 / n as f64)
                });
            let r = filt.response(f);
            assert!((dft - r).norm() < 1e-6 * r.norm().max(1.0), "bin {bin}");
        }
    }
}
