//! The tyre-suspension-seat model: a 3-degree-of-freedom quarter car with a seat and passenger.
//!
//! Bodies move vertically from static equilibrium, positive up: `z1` the unsprung mass (wheel),
//! `z2` the sprung mass (body), `z3` the seat with its passenger; `q` is the road under the tyre.
//! This module owns the equations of motion (with the three damper laws and the three switchable
//! non-linear effects), their matrix and state-space forms, the undamped natural frequencies and
//! the analytic frequency response. The integrators live in [`crate::physics::integrate`]; keeping the
//! physics here in one place means every path (exact, RK4, spectral) reads the same equations.

use nalgebra::{Complex, Matrix3, SMatrix, SymmetricEigen, Vector3};
use serde::{Deserialize, Serialize};

/// Standard gravity (m/s^2), used for the static tyre load.
pub const G: f64 = 9.80665;

/// How the suspension force between wheel and body is produced (config `suspension.damper`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Damper {
    /// A passive damper: Fd = csp (z1' - z2').
    #[default]
    Passive,
    /// An ideal skyhook actuator: Fd = -csp z2' (-csp z2' on the body, +csp z2' on the wheel).
    Skyhook,
    /// A passive damper plus a skyhook actuator: Fd = csp (z1' - z2') - c_sky z2'.
    Hybrid,
}

/// Physical parameters of the model. All SI.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Params {
    /// Unsprung mass (kg). Seed: 25.
    pub mu: f64,
    /// Sprung (body) mass (kg). Seed: 250.
    pub ms: f64,
    /// Seat + passenger mass (kg). Seed: 80.
    pub mp: f64,
    /// Tyre stiffness (N/m). Seed: 100e3.
    pub kt: f64,
    /// Tyre damping (Ns/m). Seed: 800.
    pub ct: f64,
    /// Suspension stiffness (N/m). Seed: 25e3.
    pub ksp: f64,
    /// Suspension damping, or skyhook constant for `skyhook` (Ns/m). Seed: 2150.
    pub csp: f64,
    /// Seat stiffness (N/m). Seed: 4e3.
    pub kse: f64,
    /// Seat damping (Ns/m). Seed: 1500.
    pub cse: f64,
    /// Skyhook gain of the `hybrid` damper (Ns/m). Default 0.
    pub c_sky: f64,
    /// Damper law.
    pub damper: Damper,
}

impl Params {
    /// The seed's Table I medium sedan with its initial design.
    pub fn seed() -> Params {
        Params {
            mu: 25.0,
            ms: 250.0,
            mp: 80.0,
            kt: 100e3,
            ct: 800.0,
            ksp: 25e3,
            csp: 2150.0,
            kse: 4e3,
            cse: 1500.0,
            c_sky: 0.0,
            damper: Damper::Passive,
        }
    }

    /// Names of the numeric parameters, as used by `design.<name>` and `vehicle.<name>`.
    pub const NAMES: [&'static str; 10] = [
        "mu", "ms", "mp", "kt", "ct", "ksp", "csp", "kse", "cse", "c_sky",
    ];

    /// A numeric parameter by name.
    pub fn get(&self, name: &str) -> Option<f64> {
        Some(match name {
            "mu" => self.mu,
            "ms" => self.ms,
            "mp" => self.mp,
            "kt" => self.kt,
            "ct" => self.ct,
            "ksp" => self.ksp,
            "csp" => self.csp,
            "kse" => self.kse,
            "cse" => self.cse,
            "c_sky" => self.c_sky,
            _ => return None,
        })
    }

    /// Sets a numeric parameter by name; `false` if there is no such parameter.
    pub fn set(&mut self, name: &str, value: f64) -> bool {
        let slot = match name {
            "mu" => &mut self.mu,
            "ms" => &mut self.ms,
            "mp" => &mut self.mp,
            "kt" => &mut self.kt,
            "ct" => &mut self.ct,
            "ksp" => &mut self.ksp,
            "csp" => &mut self.csp,
            "kse" => &mut self.kse,
            "cse" => &mut self.cse,
            "c_sky" => &mut self.c_sky,
            _ => return false,
        };
        *slot = value;
        true
    }

    /// Total static load on the tyre (N).
    pub fn static_tyre_load(&self) -> f64 {
        (self.mu + self.ms + self.mp) * G
    }
}

/// The non-linear effects, each switchable (config `[nonlinear]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Nonlinear {
    /// The total tyre force (static load plus Ft) cannot go negative: the wheel leaves the road.
    pub tyre_liftoff: bool,
    /// A stiff spring engages beyond `bump_stop_travel` of suspension travel.
    pub bump_stop: bool,
    /// Free suspension travel before the bump stop engages, either way (m).
    pub bump_stop_travel: f64,
    /// Bump stop stiffness (N/m).
    pub bump_stop_k: f64,
    /// The active force of a skyhook or hybrid damper is limited to `actuator_max_force`.
    pub actuator_saturation: bool,
    /// Actuator force limit (N).
    pub actuator_max_force: f64,
}

impl Nonlinear {
    /// Every effect off: the model is linear.
    pub fn off() -> Nonlinear {
        Nonlinear {
            tyre_liftoff: false,
            bump_stop: false,
            bump_stop_travel: 0.1,
            bump_stop_k: 1e6,
            actuator_saturation: false,
            actuator_max_force: 3000.0,
        }
    }

    /// Whether any effect is switched on.
    pub fn any(&self) -> bool {
        self.tyre_liftoff || self.bump_stop || self.actuator_saturation
    }
}

/// Complex frequency response per unit road displacement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frf {
    /// Seat displacement z3 / q.
    pub z3_q: Complex<f64>,
    /// Suspension travel (z2 - z1) / q.
    pub travel_q: Complex<f64>,
    /// Tyre deflection (q - z1) / q.
    pub tyre_q: Complex<f64>,
}

/// State vector [z1, z2, z3, z1', z2', z3'] (m, m/s).
pub type State = [f64; 6];

/// The constants of the state derivative of one design ([`Model::derivative`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct DerivativeCoefficients {
    pub(crate) kt: f64,
    pub(crate) ct: f64,
    pub(crate) static_load: f64,
    pub(crate) ksp: f64,
    pub(crate) c_pas: f64,
    pub(crate) c_sky: f64,
    pub(crate) kse: f64,
    pub(crate) cse: f64,
    pub(crate) mu: f64,
    pub(crate) ms: f64,
    pub(crate) mp: f64,
}

impl DerivativeCoefficients {
    /// The full (non-linear where switched on) state derivative: the one definition behind
    /// [`Model::derivative`] and the lanes of the batched kernel.
    #[inline(always)]
    pub(crate) fn derivative(&self, nl: &Nonlinear, x: &State, q: f64, qd: f64) -> State {
        let mut ft = self.kt * (q - x[0]) + self.ct * (qd - x[3]);
        if nl.tyre_liftoff {
            // Total tyre force W + Ft >= 0: a lifted wheel carries no load.
            ft = ft.max(-self.static_load);
        }
        let travel = x[0] - x[1];
        let mut fs = self.ksp * travel;
        if nl.bump_stop {
            let excess = travel.abs() - nl.bump_stop_travel;
            if excess > 0.0 {
                fs += nl.bump_stop_k * excess * travel.signum();
            }
        }
        let mut active = -self.c_sky * x[4];
        if nl.actuator_saturation {
            active = active.clamp(-nl.actuator_max_force, nl.actuator_max_force);
        }
        fs += self.c_pas * (x[3] - x[4]) + active;
        let fse = self.kse * (x[1] - x[2]) + self.cse * (x[4] - x[5]);
        [
            x[3],
            x[4],
            x[5],
            (ft - fs) / self.mu,
            (fs - fse) / self.ms,
            fse / self.mp,
        ]
    }
}

/// The model: parameters and non-linear switches. Cheap to copy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Model {
    /// Physical parameters.
    pub p: Params,
    /// Non-linear effects.
    pub nl: Nonlinear,
}

impl Model {
    /// A model from its parameters and switches.
    pub fn new(p: Params, nl: Nonlinear) -> Model {
        Model { p, nl }
    }

    /// Mass matrix M (kg).
    pub fn mass(&self) -> Matrix3<f64> {
        Matrix3::from_diagonal(&Vector3::new(self.p.mu, self.p.ms, self.p.mp))
    }

    /// Stiffness matrix K (N/m) of M z'' + C z' + K z = f(q, q'), without the bump stop.
    pub fn stiffness(&self) -> Matrix3<f64> {
        let p = &self.p;
        Matrix3::new(
            p.kt + p.ksp,
            -p.ksp,
            0.0,
            -p.ksp,
            p.ksp + p.kse,
            -p.kse,
            0.0,
            -p.kse,
            p.kse,
        )
    }

    /// Damping matrix C (Ns/m) for the configured damper law (not symmetric with a skyhook),
    /// without actuator saturation.
    pub fn damping(&self) -> Matrix3<f64> {
        let p = &self.p;
        let (c_pas, c_sky) = self.damper_gains();
        // Passive part between wheel and body; skyhook part: -c_sky z2' on the body and its
        // reaction +c_sky z2' on the wheel.
        Matrix3::new(
            p.ct + c_pas,
            -c_pas - c_sky,
            0.0,
            -c_pas,
            c_pas + c_sky + p.cse,
            -p.cse,
            0.0,
            -p.cse,
            p.cse,
        )
    }

    /// (passive gain, skyhook gain) of the damper law (Ns/m).
    pub fn damper_gains(&self) -> (f64, f64) {
        match self.p.damper {
            Damper::Passive => (self.p.csp, 0.0),
            Damper::Skyhook => (0.0, self.p.csp),
            Damper::Hybrid => (self.p.csp, self.p.c_sky),
        }
    }

    /// Linear state-space form x' = A x + B u, x = [z, z'], u = [q, q'].
    pub fn state_space(&self) -> (SMatrix<f64, 6, 6>, SMatrix<f64, 6, 2>) {
        let m_inv = Vector3::new(1.0 / self.p.mu, 1.0 / self.p.ms, 1.0 / self.p.mp);
        let k = self.stiffness();
        let c = self.damping();
        let mut a = SMatrix::<f64, 6, 6>::zeros();
        for i in 0..3 {
            a[(i, i + 3)] = 1.0;
            for j in 0..3 {
                a[(i + 3, j)] = -k[(i, j)] * m_inv[i];
                a[(i + 3, j + 3)] = -c[(i, j)] * m_inv[i];
            }
        }
        let mut b = SMatrix::<f64, 6, 2>::zeros();
        b[(3, 0)] = self.p.kt * m_inv[0];
        b[(3, 1)] = self.p.ct * m_inv[0];
        (a, b)
    }

    /// Seconds the slowest-decaying free motion of the linear model takes to shrink to
    /// `fraction` (0 < fraction < 1) of its amplitude: ln(1 / fraction) / sigma, with sigma the
    /// smallest decay rate -Re(lambda) over the eigenvalues lambda of the state matrix.
    /// Infinite when a mode does not decay (sigma <= 0 or not a number).
    pub fn decay_time(&self, fraction: f64) -> f64 {
        let (a, _) = self.state_space();
        let sigma = a
            .complex_eigenvalues()
            .iter()
            .map(|l| -l.re)
            .fold(f64::INFINITY, f64::min);
        if sigma > 0.0 && sigma.is_finite() {
            (1.0 / fraction).ln() / sigma
        } else {
            f64::INFINITY
        }
    }

    /// Undamped natural frequencies (Hz), ascending: the square roots of the eigenvalues of
    /// M^-1 K, computed from the symmetric M^-1/2 K M^-1/2.
    pub fn natural_frequencies(&self) -> [f64; 3] {
        let s = Vector3::new(self.p.mu, self.p.ms, self.p.mp).map(|m| 1.0 / m.sqrt());
        let k = self.stiffness();
        let sym = Matrix3::from_fn(|i, j| s[i] * k[(i, j)] * s[j]);
        let mut f: Vec<f64> = SymmetricEigen::new(sym)
            .eigenvalues
            .iter()
            .map(|&l| l.max(0.0).sqrt() / (2.0 * std::f64::consts::PI))
            .collect();
        f.sort_by(f64::total_cmp);
        [f[0], f[1], f[2]]
    }

    /// Analytic frequency response at `f_hz` of the linear model, from
    /// (K - w^2 M + j w C) Z = (kt + j w ct, 0, 0) q.
    ///
    /// The dynamic stiffness matrix is tridiagonal for every damper law (the skyhook term
    /// couples only wheel and body), so the solve is elimination from the seat row up: three
    /// complex divisions instead of a pivoted LU. [`Model::frf_lu`] is the general solve the
    /// tests check it against.
    pub fn frf(&self, f_hz: f64) -> Frf {
        let [z1, z2, z3] = self.displacement_response(2.0 * std::f64::consts::PI * f_hz);
        Frf {
            z3_q: z3,
            travel_q: z2 - z1,
            tyre_q: Complex::new(1.0, 0.0) - z1,
        }
    }

    /// The complex displacements [z1, z2, z3] per unit road displacement at angular frequency
    /// `w` (rad/s): the solve behind [`Model::frf`] (see there). Velocities follow as j w z,
    /// accelerations as -w^2 z.
    pub fn displacement_response(&self, w: f64) -> [Complex<f64>; 3] {
        let p = &self.p;
        let w2 = w * w;
        let (c_pas, c_sky) = self.damper_gains();
        let c = |re: f64, im: f64| Complex::new(re, im);
        let d00 = c(p.kt + p.ksp - w2 * p.mu, w * (p.ct + c_pas));
        let d01 = c(-p.ksp, -w * (c_pas + c_sky));
        let d10 = c(-p.ksp, -w * c_pas);
        let d11 = c(p.ksp + p.kse - w2 * p.ms, w * (c_pas + c_sky + p.cse));
        let d12 = c(-p.kse, -w * p.cse);
        let d21 = d12;
        let d22 = c(p.kse - w2 * p.mp, w * p.cse);
        // Seat row: z3 = -(d21 / d22) z2. Body row: z2 = -(d10 / s1) z1. Wheel row: z1 = r / s0.
        let r32 = d21 / d22;
        let s1 = d11 - d12 * r32;
        let r21 = d10 / s1;
        let s0 = d00 - d01 * r21;
        let z1 = c(p.kt, w * p.ct) / s0;
        let z2 = -(r21 * z1);
        let z3 = -(r32 * z2);
        [z1, z2, z3]
    }

    /// The same response by a general pivoted LU solve of the 3x3 system (reference).
    pub fn frf_lu(&self, f_hz: f64) -> Frf {
        let w = 2.0 * std::f64::consts::PI * f_hz;
        let m = self.mass();
        let k = self.stiffness();
        let c = self.damping();
        let dyn_m =
            Matrix3::from_fn(|i, j| Complex::new(k[(i, j)] - w * w * m[(i, j)], w * c[(i, j)]));
        let rhs = Vector3::new(
            Complex::new(self.p.kt, w * self.p.ct),
            Complex::new(0.0, 0.0),
            Complex::new(0.0, 0.0),
        );
        let z = dyn_m
            .lu()
            .solve(&rhs)
            .unwrap_or_else(|| Vector3::from_element(Complex::new(f64::NAN, f64::NAN)));
        Frf {
            z3_q: z[2],
            travel_q: z[1] - z[0],
            tyre_q: Complex::new(1.0, 0.0) - z[0],
        }
    }

    /// Seat (passenger) acceleration z3'' (m/s^2) at a state: the seat is always linear.
    ///
    /// The seat force is multiplied by 1 / mp rather than divided by mp: the two differ by at
    /// most a rounding, and the reciprocal is loop-invariant, so the time-domain loops (scalar
    /// and batched, which compute it the same way) carry a multiply per sample, not a division.
    #[inline]
    pub fn seat_accel(&self, x: &State) -> f64 {
        (self.p.kse * (x[1] - x[2]) + self.p.cse * (x[4] - x[5])) * self.p.mp.recip()
    }

    /// Whether any switched-on non-linear effect is engaged at this state and road input.
    pub fn nonlinear_engaged(&self, x: &State, q: f64, qd: f64) -> bool {
        let nl = &self.nl;
        if nl.tyre_liftoff {
            let ft = self.p.kt * (q - x[0]) + self.p.ct * (qd - x[3]);
            if self.p.static_tyre_load() + ft < 0.0 {
                return true;
            }
        }
        if nl.bump_stop && (x[0] - x[1]).abs() > nl.bump_stop_travel {
            return true;
        }
        if nl.actuator_saturation {
            let (_, c_sky) = self.damper_gains();
            if (c_sky * x[4]).abs() > nl.actuator_max_force {
                return true;
            }
        }
        false
    }

    /// The full (non-linear where switched on) state derivative.
    #[inline]
    pub fn derivative(&self, x: &State, q: f64, qd: f64) -> State {
        self.derivative_coefficients()
            .derivative(&self.nl, x, q, qd)
    }

    /// The design's constants of [`Model::derivative`], so that a loop (or the lanes of the
    /// batched kernel) evaluates the derivative without re-deriving them.
    pub(crate) fn derivative_coefficients(&self) -> DerivativeCoefficients {
        let p = &self.p;
        let (c_pas, c_sky) = self.damper_gains();
        DerivativeCoefficients {
            kt: p.kt,
            ct: p.ct,
            static_load: p.static_tyre_load(),
            ksp: p.ksp,
            c_pas,
            c_sky,
            kse: p.kse,
            cse: p.cse,
            mu: p.mu,
            ms: p.ms,
            mp: p.mp,
        }
    }

    /// Mechanical energy (J) of a state with the road at rest at q = 0: kinetic plus the strain
    /// energy of tyre, suspension and seat springs (linear part).
    pub fn energy(&self, x: &State) -> f64 {
        let p = &self.p;
        0.5 * (p.mu * x[3] * x[3] + p.ms * x[4] * x[4] + p.mp * x[5] * x[5])
            + 0.5
                * (p.kt * x[0] * x[0]
                    + p.ksp * (x[0] - x[1]).powi(2)
                    + p.kse * (x[1] - x[2]).powi(2))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mid_bounds() -> Model {
        let mut p = Params::seed();
        p.ksp = 25000.0;
        p.csp = 2150.0;
        p.kse = 4750.0;
        p.cse = 2000.0;
        Model::new(p, Nonlinear::off())
    }

    #[test]
    fn natural_frequencies_of_mid_bounds_design() {
        let f = mid_bounds().natural_frequencies();
        for (got, want) in f.iter().zip([1.008, 1.728, 11.277]) {
            assert!((got - want).abs() < 5e-4, "{f:?}");
        }
    }

    #[test]
    fn state_space_matches_derivative_in_linear_regime() {
        for damper in [Damper::Passive, Damper::Skyhook, Damper::Hybrid] {
            let mut m = mid_bounds();
            m.p.damper = damper;
            m.p.c_sky = 700.0;
            let (a, b) = m.state_space();
            let x = [0.01, -0.02, 0.03, 0.4, -0.5, 0.6];
            let (q, qd) = (0.02, -0.3);
            let d = m.derivative(&x, q, qd);
            let xs = nalgebra::Vector6::from_row_slice(&x);
            let lin = a * xs + b * nalgebra::Vector2::new(q, qd);
            for i in 0..6 {
                assert!(
                    (d[i] - lin[i]).abs() < 1e-9 * (1.0 + d[i].abs()),
                    "{damper:?} {i}"
                );
            }
        }
    }

    #[test]
    fn skyhook_force_acts_on_body_absolute_velocity() {
        let mut m = mid_bounds();
        m.p.damper = Damper::Skyhook;
        // Only the body moves upward: the actuator pushes the body down and the wheel up.
        let x = [0.0, 0.0, 0.0, 0.0, 1.0, 1.0];
        let d = m.derivative(&x, 0.0, 0.0);
        assert!((d[4] * m.p.ms - (-m.p.csp)).abs() < 1e-9);
        assert!((d[3] * m.p.mu - m.p.csp).abs() < 1e-9);
    }

    #[test]
    fn tridiagonal_frf_equals_the_general_solve() {
        for damper in [Damper::Passive, Damper::Skyhook, Damper::Hybrid] {
            let mut m = mid_bounds();
            m.p.damper = damper;
            m.p.c_sky = 900.0;
            let mut f = 0.01;
            while f < 500.0 {
                let (a, b) = (m.frf(f), m.frf_lu(f));
                // z3 relative; travel and tyre are differences of O(1) displacements, so their
                // error scale is 1 where they are small.
                for (x, y, scale) in [
                    (a.z3_q, b.z3_q, 0.0),
                    (a.travel_q, b.travel_q, 1.0),
                    (a.tyre_q, b.tyre_q, 1.0),
                ] {
                    let tol = 1e-11 * y.norm().max(scale).max(1e-300);
                    assert!((x - y).norm() <= tol, "{damper:?} {f} Hz: {x} vs {y}");
                }
                f *= 1.07;
            }
        }
    }

    #[test]
    fn frf_is_one_at_zero_frequency_and_vanishes_high() {
        let m = mid_bounds();
        let r = m.frf(1e-6);
        assert!((r.z3_q.norm() - 1.0).abs() < 1e-9);
        assert!(r.travel_q.norm() < 1e-9 && r.tyre_q.norm() < 1e-6);
        assert!(m.frf(200.0).z3_q.norm() < 1e-3);
    }

    #[test]
    fn tyre_liftoff_limits_the_tyre_force() {
        let mut m = mid_bounds();
        m.nl.tyre_liftoff = true;
        // Wheel far above the road: the tyre would pull it down without lift-off.
        let x = [0.2, 0.0, 0.0, 0.0, 0.0, 0.0];
        assert!(m.nonlinear_engaged(&x, 0.0, 0.0));
        let d = m.derivative(&x, 0.0, 0.0);
        let ft = d[3] * m.p.mu + m.p.ksp * 0.2;
        assert!((ft + m.p.static_tyre_load()).abs() < 1e-6);
    }

    #[test]
    fn bump_stop_adds_stiffness_beyond_travel() {
        let mut m = mid_bounds();
        m.nl.bump_stop = true;
        m.nl.bump_stop_travel = 0.05;
        m.nl.bump_stop_k = 1e5;
        let x = [0.08, 0.0, 0.0, 0.0, 0.0, 0.0];
        let fs = m.derivative(&x, 0.08, 0.0)[4] * m.p.ms;
        assert!((fs - (m.p.ksp * 0.08 + 1e5 * 0.03)).abs() < 1e-6);
        assert!(!m.nonlinear_engaged(&[0.04, 0.0, 0.0, 0.0, 0.0, 0.0], 0.04, 0.0));
    }

    #[test]
    fn actuator_saturation_clamps_active_force() {
        let mut m = mid_bounds();
        m.p.damper = Damper::Skyhook;
        m.nl.actuator_saturation = true;
        m.nl.actuator_max_force = 500.0;
        let x = [0.0, 0.0, 0.0, 0.0, 1.0, 1.0];
        assert!(m.nonlinear_engaged(&x, 0.0, 0.0));
        let d = m.derivative(&x, 0.0, 0.0);
        assert!((d[4] * m.p.ms + 500.0).abs() < 1e-9);
    }
}
