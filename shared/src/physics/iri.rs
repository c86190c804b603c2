//! The International Roughness Index of a longitudinal profile, by the Sayers "golden car".
//!
//! IRI is the yardstick road engineers quote for a profile, so results on ISO 8608 and measured
//! roads can be compared with published roughness figures. It must be the standard number, not a
//! look-alike: this module follows the ASTM E1926 / World Bank TP-46 algorithm exactly (golden-car
//! parameters per unit sprung mass, 80 km/h, 250 mm moving-average slope input, 11 m lead-in
//! initialisation, exact zero-order-hold discretisation) and normalises the sampling so that the
//! answer does not depend on how the profile was measured. Units: distances and elevations in m,
//! slopes in m/m, IRI in m/km.

use nalgebra::{Matrix4, Matrix5, Vector4};

/// Moving-average baseline of the slope input (m).
const BASELINE: f64 = 0.25;
/// Length of the lead-in whose mean slope initialises the car (m).
const LEAD_IN: f64 = 11.0;
/// Relative tolerance for "uniformly spaced" and "divides 0.25 m".
const SPACING_TOL: f64 = 1e-6;

/// Errors from computing an IRI; each names the problem and the value.
#[derive(Debug, thiserror::Error)]
pub enum IriError {
    /// Distance and elevation vectors of different lengths.
    #[error("IRI: {x} distances but {y} elevations")]
    LengthMismatch {
        /// Number of distances.
        x: usize,
        /// Number of elevations.
        y: usize,
    },
    /// A NaN or infinite distance or elevation.
    #[error("IRI: {what} at sample {index} is {value}, not finite")]
    NotFinite {
        /// "distance" or "elevation".
        what: &'static str,
        /// Sample index (0-based).
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// A distance not strictly greater than the one before it.
    #[error("IRI: distance {x} m at sample {index} is not greater than the previous {prev} m")]
    NotIncreasing {
        /// Sample index (0-based).
        index: usize,
        /// The offending distance (m).
        x: f64,
        /// The previous distance (m).
        prev: f64,
    },
    /// A sample spacing that is not positive or does not divide the 0.25 m baseline.
    #[error("IRI: sample spacing {dx} m must be positive and divide the 0.25 m baseline (use `iri` to resample)")]
    BadSpacing {
        /// The spacing (m).
        dx: f64,
    },
    /// A profile no longer than the 11 m lead-in plus the 0.25 m baseline.
    #[error("IRI: profile is {length} m long; it must be longer than 11.25 m (11 m lead-in + 0.25 m baseline)")]
    TooShort {
        /// The profile length (m).
        length: f64,
    },
}

/// Every IRI problem is the user's: the profile they measured.
impl crate::error::BadInput for IriError {
    fn is_bad_input(&self) -> bool {
        true
    }
}

/// The golden quarter car, all parameters per unit sprung mass.
///
/// State [zs, zs', zu, zu'] (sprung and unsprung displacement and velocity); input the profile
/// slope u (m/m) through the tyre:
///
/// ```text
/// zs'' = -k2 (zs - zu) - c (zs' - zu')
/// zu'' = (k2 (zs - zu) + c (zs' - zu') - k1 (zu - u)) / mu
/// ```
///
/// Driving the car with the slope instead of the elevation makes the states distance derivatives
/// of the elevation-driven ones, so the IRI, the accumulated |zs' - zu'| dt per unit length,
/// becomes the mean of |zs - zu| over distance (m/m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoldenCar {
    /// Tyre stiffness / sprung mass (1/s^2) (default: 653).
    pub k1: f64,
    /// Suspension stiffness / sprung mass (1/s^2) (default: 63.3).
    pub k2: f64,
    /// Unsprung / sprung mass ratio (-) (default: 0.15).
    pub mu: f64,
    /// Damping / sprung mass (1/s) (default: 6.0).
    pub c: f64,
    /// Simulated speed (m/s) (default: 80 km/h = 22.222 m/s).
    pub speed: f64,
}

impl Default for GoldenCar {
    fn default() -> Self {
        GoldenCar {
            k1: 653.0,
            k2: 63.3,
            mu: 0.15,
            c: 6.0,
            speed: 80.0 / 3.6,
        }
    }
}

impl GoldenCar {
    /// The exact zero-order-hold step over a distance `dx` (m), dt = dx / speed:
    /// (ST, PR) with ST = exp(A dt) and PR = A^-1 (ST - I) B, so z_{k+1} = ST z_k + PR u_k.
    ///
    /// PR is evaluated as the integral of exp(A s) B over [0, dt], read from the exponential of
    /// the augmented matrix [[A, B], [0, 0]] dt (Van Loan); that equals A^-1 (ST - I) B without
    /// inverting A.
    pub fn transition(&self, dx: f64) -> (Matrix4<f64>, Vector4<f64>) {
        let GoldenCar { k1, k2, mu, c, .. } = *self;
        let dt = dx / self.speed;
        #[rustfmt::skip]
        let aug = Matrix5::new(
            0.0,      1.0,     0.0,              0.0,     0.0,
            -k2,      -c,      k2,               c,       0.0,
            0.0,      0.0,     0.0,              1.0,     0.0,
            k2 / mu,  c / mu,  -(k1 + k2) / mu,  -c / mu, k1 / mu,
            0.0,      0.0,     0.0,              0.0,     0.0,
        ) * dt;
        let e = aug.exp();
        let st: Matrix4<f64> = e.fixed_view::<4, 4>(0, 0).into_owned();
        let pr: Vector4<f64> = e.fixed_view::<4, 1>(0, 4).into_owned();
        (st, pr)
    }
}

/// IRI (m/km) of a profile at distances `x` (m, finite, strictly increasing) with elevations `y`
/// (m, finite).
///
/// A profile whose spacing is uniform (to 1e-6 relative) and divides 0.25 m goes straight to
/// [`iri_uniform`]; any other is first resampled by linear interpolation to dx = 0.25 / k m,
/// k = ceil(0.25 m / median spacing), from x_first for as many whole steps as fit.
pub fn iri(x: &[f64], y: &[f64]) -> Result<f64, IriError> {
    if x.len() != y.len() {
        return Err(IriError::LengthMismatch {
            x: x.len(),
            y: y.len(),
        });
    }
    for (index, (&xi, &yi)) in x.iter().zip(y).enumerate() {
        if !xi.is_finite() {
            return Err(IriError::NotFinite {
                what: "distance",
                index,
                value: xi,
            });
        }
        if !yi.is_finite() {
            return Err(IriError::NotFinite {
                what: "elevation",
                index,
                value: yi,
            });
        }
        if index > 0 && xi <= x[index - 1] {
            return Err(IriError::NotIncreasing {
                index,
                x: xi,
                prev: x[index - 1],
            });
        }
    }
    if x.len() < 2 {
        return Err(IriError::TooShort { length: 0.0 });
    }
    let length = x[x.len() - 1] - x[0];
    if length <= LEAD_IN + BASELINE {
        return Err(IriError::TooShort { length });
    }
    let mean_dx = length / (x.len() - 1) as f64;
    let uniform = x
        .windows(2)
        .all(|w| ((w[1] - w[0]) - mean_dx).abs() <= SPACING_TOL * mean_dx);
    if uniform && divides_baseline(mean_dx).is_some() {
        return iri_uniform(mean_dx, y);
    }
    let mut gaps: Vec<f64> = x.windows(2).map(|w| w[1] - w[0]).collect();
    gaps.sort_by(f64::total_cmp);
    // Lower and upper middle coincide for an odd count.
    let median = 0.5 * (gaps[(gaps.len() - 1) / 2] + gaps[gaps.len() / 2]);
    let k = (BASELINE / median).ceil().max(1.0);
    let dx = BASELINE / k;
    let steps = (length / dx * (1.0 + 1e-12)).floor() as usize;
    let mut resampled = Vec::with_capacity(steps + 1);
    let mut j = 0;
    for i in 0..=steps {
        let xi = (x[0] + i as f64 * dx).min(x[x.len() - 1]);
        while j + 2 < x.len() && x[j + 1] <= xi {
            j += 1;
        }
        let t = (xi - x[j]) / (x[j + 1] - x[j]);
        resampled.push(y[j] + t * (y[j + 1] - y[j]));
    }
    iri_uniform(dx, &resampled)
}

/// IRI (m/km) of elevations `y` (m) sampled every `dx` m, where dx must divide 0.25 m (to 1e-6
/// relative) and the profile must be longer than 11.25 m.
///
/// ASTM E1926: the car starts with zs = zu = (y(11 m) - y(0)) / 11 m, zs' = zu' = 0; each step
/// feeds the slope `(y[i + b] - y[i])` / 0.25 m, b = 0.25 m / dx, and the IRI is the mean of
/// |zs - zu| over the steps, times 1000.
pub fn iri_uniform(dx: f64, y: &[f64]) -> Result<f64, IriError> {
    let ibase = divides_baseline(dx).ok_or(IriError::BadSpacing { dx })?;
    if let Some((index, &value)) = y.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(IriError::NotFinite {
            what: "elevation",
            index,
            value,
        });
    }
    let length = y.len().saturating_sub(1) as f64 * dx;
    if y.len() < 2 || length <= LEAD_IN + BASELINE {
        return Err(IriError::TooShort { length });
    }
    let i11 = (LEAD_IN / dx).round() as usize;
    let lead_slope = (y[i11] - y[0]) / LEAD_IN;
    let (st, pr) = GoldenCar::default().transition(dx);
    let mut z = Vector4::new(lead_slope, 0.0, lead_slope, 0.0);
    let steps = y.len() - ibase;
    let mut sum = 0.0;
    for i in 0..steps {
        let slope = (y[i + ibase] - y[i]) / BASELINE;
        z = st * z + pr * slope;
        sum += (z[0] - z[2]).abs();
    }
    Ok(1000.0 * sum / steps as f64)
}

/// The baseline in samples, 0.25 m / dx, if dx is positive and divides it to [`SPACING_TOL`].
fn divides_baseline(dx: f64) -> Option<usize> {
    if !(dx.is_finite() && dx > 0.0 && dx <= BASELINE * (1.0 + SPACING_TOL)) {
        return None;
    }
    let k = BASELINE / dx;
    let r = k.round();
    ((k - r).abs() <= SPACING_TOL * k).then_some(r as usize)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::road::{Iso8608Road, RoadClass};

    #[test]
    fn transition_matches_tp46_reference_at_quarter_metre() {
        let (st, pr) = GoldenCar::default().transition(0.25);
        // Published TP-46 / ASTM E1926 values (7 significant digits).
        let row = [0.9966071, 0.01091514, -0.002083274, 0.0003190145];
        let pr_pub = [0.005476107, 1.388776, 0.2275968, 35.79262];
        // The same quantities to 12 digits from a 40-digit mpmath evaluation of exp(A dt) and
        // A^-1 (ST - I) B.
        let row_exact = [
            0.996607069153,
            0.0109151441133,
            -0.00208327473952,
            0.000319014531087,
        ];
        let pr_exact = [0.00547620558661, 1.388776592, 0.227596878089, 35.7926220296];
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
        for j in 0..4 {
            assert!(
                rel(st[(0, j)], row[j]) < 1e-6,
                "ST[0][{j}] = {}",
                st[(0, j)]
            );
            assert!(
                rel(st[(0, j)], row_exact[j]) < 1e-10,
                "ST[0][{j}] = {}",
                st[(0, j)]
            );
            assert!(rel(pr[j], pr_exact[j]) < 1e-10, "PR[{j}] = {}", pr[j]);
        }
        for j in 1..4 {
            assert!(rel(pr[j], pr_pub[j]) < 1e-6, "PR[{j}] = {}", pr[j]);
        }
        // PR[0] = 0.0054762056 differs from the published 0.005476107 by 1.8e-5 relative, while
        // the high-precision value agrees with ours: the published figure carries the
        // cancellation in ST[0][0] - 1 = -0.0034 of the original single-precision program.
        assert!(rel(pr[0], pr_pub[0]) < 2e-5, "PR[0] = {}", pr[0]);
    }

    #[test]
    fn transition_equals_inverse_formula() {
        // PR = A^-1 (ST - I) B, checked against the Van Loan form used in `transition`.
        let car = GoldenCar::default();
        let dx = 0.05;
        let (st, pr) = car.transition(dx);
        #[rustfmt::skip]
        let a = Matrix4::new(
            0.0, 1.0, 0.0, 0.0,
            -car.k2, -car.c, car.k2, car.c,
            0.0, 0.0, 0.0, 1.0,
            car.k2 / car.mu, car.c / car.mu, -(car.k1 + car.k2) / car.mu, -car.c / car.mu,
        );
        let b = Vector4::new(0.0, 0.0, 0.0, car.k1 / car.mu);
        let inv = a.try_inverse().expect("A is invertible");
        let pr2 = inv * (st - Matrix4::identity()) * b;
        assert!((pr - pr2).norm() < 1e-12 * pr.norm());
        let st2 = (a * (dx / car.speed)).exp();
        assert!((st - st2).norm() < 1e-14);
    }

    fn grid(dx: f64, length: f64) -> Vec<f64> {
        (0..=(length / dx).round() as usize)
            .map(|i| i as f64 * dx)
            .collect()
    }

    #[test]
    fn flat_and_constant_slope_give_zero() {
        let x = grid(0.25, 100.0);
        let flat = vec![0.3; x.len()];
        assert_eq!(iri(&x, &flat).expect("valid"), 0.0);
        let ramp: Vec<f64> = x.iter().map(|v| 0.02 * v - 1.0).collect();
        let value = iri(&x, &ramp).expect("valid");
        assert!(value.abs() < 1e-9, "ramp IRI {value}");
    }

    #[test]
    fn iri_scales_linearly_with_amplitude() {
        let road = Iso8608Road::new(RoadClass::C, 11, 0.01, 10.0, 300);
        let (x, y) = road.sample_profile(300.0, 0.05);
        let base = iri(&x, &y).expect("valid");
        assert!(base > 0.0);
        for s in [0.5, 3.0] {
            let scaled: Vec<f64> = y.iter().map(|v| s * v).collect();
            let v = iri(&x, &scaled).expect("valid");
            assert!((v / (s * base) - 1.0).abs() < 1e-12, "scale {s}");
        }
    }

    #[test]
    fn sampling_does_not_change_the_answer() {
        // Irregular spacing is resampled; a fine uniform grid and its resampled copy agree.
        let road = Iso8608Road::new(RoadClass::B, 5, 0.01, 2.0, 400);
        let x: Vec<f64> = (0..8000)
            .map(|i| i as f64 * 0.05 + 0.01 * ((i % 3) as f64))
            .collect();
        let y: Vec<f64> = x.iter().map(|&v| road.elevation(v)).collect();
        let irregular = iri(&x, &y).expect("valid");
        let (xu, yu) = road.sample_profile(x[x.len() - 1], 0.05);
        let uniform = iri(&xu, &yu).expect("valid");
        assert!(
            (irregular / uniform - 1.0).abs() < 0.01,
            "{irregular} vs {uniform}"
        );
    }

    #[test]
    fn input_errors_name_the_problem() {
        let x = grid(0.25, 20.0);
        let y = vec![0.0; x.len()];
        let msg = |r: Result<f64, IriError>| r.expect_err("must fail").to_string();
        assert!(msg(iri(&x[..10], &y[..10])).contains("2.25 m long"));
        let mut xb = x.clone();
        xb[5] = xb[4];
        assert!(msg(iri(&xb, &y)).contains("sample 5"));
        let mut yb = y.clone();
        yb[3] = f64::NAN;
        assert!(msg(iri(&x, &yb)).contains("elevation at sample 3 is NaN"));
        assert!(msg(iri_uniform(0.3, &y)).contains("0.3 m"));
        assert!(msg(iri(&x, &y[1..])).contains("elevations"));
    }

    #[test]
    fn iso8608_classes_give_published_iri() {
        // Target figures from the brief: classes A, B, C about 2.2, 4.4, 8.8 m/km.
        let mut means = Vec::new();
        for class in [RoadClass::A, RoadClass::B, RoadClass::C] {
            let mut sum = 0.0;
            for seed in 1..=4 {
                let road = Iso8608Road::new(class, seed, 0.01, 10.0, 1000);
                let (x, y) = road.sample_profile(2000.0, 0.05);
                sum += iri(&x, &y).expect("valid");
            }
            means.push(sum / 4.0);
        }
        eprintln!("IRI A/B/C: {means:?}");
        for (m, want) in means.iter().zip([2.2, 4.4, 8.8]) {
            assert!(
                (m / want - 1.0).abs() < 0.10,
                "IRI {m} vs {want}: {means:?}"
            );
        }
    }
}
