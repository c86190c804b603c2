//! The design-level quantities of a model, independent of any road: static deflections under
//! gravity, the undamped natural frequencies and the damped modes (natural frequency and
//! damping ratio of each eigenvalue pair of the linear state matrix).
//!
//! A damped mode is a pair of eigenvalues of the state matrix A of [`Model::state_space`]:
//!
//! * an underdamped mode, a complex pair lambda = -zeta w_n +- i w_n sqrt(1 - zeta^2): natural
//!   frequency w_n = |lambda|, damping ratio zeta = -Re(lambda) / |lambda|;
//! * an overdamped mode, two real eigenvalues l1, l2 < 0, the roots of s^2 + 2 zeta w_n s +
//!   w_n^2: w_n = sqrt(l1 l2), zeta = -(l1 + l2) / (2 w_n) >= 1. The real eigenvalues are paired
//!   in order of magnitude (the two smallest, then the next two), which is exact when one mode is
//!   overdamped and an approximation of the modal coupling when two are.
//!
//! The modes are ordered by ascending w_n. The skyhook damper's non-symmetric damping matrix is
//! part of A, so its modes are the closed loop's.

use crate::physics::model::{Model, G};

/// One damped mode of the linear model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mode {
    /// Natural frequency w_n / 2 pi of the eigenvalue pair (Hz).
    pub natural_hz: f64,
    /// Damped frequency Im(lambda) / 2 pi (Hz; 0 for an overdamped mode).
    pub damped_hz: f64,
    /// Damping ratio zeta (-; 1 or more for an overdamped mode, negative for an unstable one).
    pub damping_ratio: f64,
}

/// The design-level quantities of a model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DesignQuantities {
    /// Static deflection of the suspension spring under the body and the seat, (ms + mp) g / ksp
    /// (m): the body's sag.
    pub static_deflection_suspension: f64,
    /// Static deflection of the seat spring under the seat and passenger, mp g / kse (m).
    pub static_deflection_seat: f64,
    /// Undamped natural frequencies (Hz), ascending ([`Model::natural_frequencies`]).
    pub natural_frequencies: [f64; 3],
    /// The damped modes, ascending by natural frequency.
    pub modes: [Mode; 3],
}

impl DesignQuantities {
    /// The quantities of a model.
    pub fn of(model: &Model) -> DesignQuantities {
        let p = &model.p;
        DesignQuantities {
            static_deflection_suspension: (p.ms + p.mp) * G / p.ksp,
            static_deflection_seat: p.mp * G / p.kse,
            natural_frequencies: model.natural_frequencies(),
            modes: damped_modes(model),
        }
    }

    /// The damping ratios of the damped modes, ascending by frequency.
    pub fn damping_ratios(&self) -> [f64; 3] {
        self.modes.map(|m| m.damping_ratio)
    }
}

/// The three damped modes of a model's linear state matrix, ascending by natural frequency.
/// A mode whose eigenvalues are not numbers (a singular model) is all NaN.
pub fn damped_modes(model: &Model) -> [Mode; 3] {
    let (a, _) = model.state_space();
    let eig = a.complex_eigenvalues();
    let two_pi = 2.0 * std::f64::consts::PI;
    let mut modes: Vec<Mode> = Vec::with_capacity(3);
    let mut reals: Vec<f64> = Vec::new();
    for l in eig.iter() {
        if l.im > 0.0 {
            let wn = l.norm();
            modes.push(Mode {
                natural_hz: wn / two_pi,
                damped_hz: l.im / two_pi,
                damping_ratio: -l.re / wn,
            });
        } else if l.im == 0.0 {
            reals.push(l.re);
        }
    }
    reals.sort_by(|x, y| x.abs().total_cmp(&y.abs()));
    for pair in reals.chunks_exact(2) {
        let wn = (pair[0] * pair[1]).sqrt();
        modes.push(Mode {
            natural_hz: wn / two_pi,
            damped_hz: 0.0,
            damping_ratio: -(pair[0] + pair[1]) / (2.0 * wn),
        });
    }
    let nan = Mode {
        natural_hz: f64::NAN,
        damped_hz: f64::NAN,
        damping_ratio: f64::NAN,
    };
    modes.resize(3, nan);
    modes.sort_by(|x, y| x.natural_hz.total_cmp(&y.natural_hz));
    [modes[0], modes[1], modes[2]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::integrate::{rk4_step, Discrete};
    use crate::physics::model::{Damper, Nonlinear, Params, State};
    use nalgebra::{Complex, SMatrix, SVector};
    use std::f64::consts::PI;

    /// The seed's initial design: sags from their closed forms; its seat (cse 1500 Ns/m on mp
    /// 80 kg and kse 4000 N/m) is overdamped; and the modes hold the state matrix's invariants:
    /// the eigenvalues of a pair sum to -2 zeta w_n and multiply to w_n^2, so the sum over the
    /// modes of -2 zeta w_n is trace(A) and the product of w_n^2 is det(A).
    #[test]
    fn the_seed_design_modes_hold_the_trace_and_determinant_of_the_state_matrix() {
        let m = Model::new(Params::seed(), Nonlinear::off());
        let q = DesignQuantities::of(&m);
        assert_eq!(q.static_deflection_suspension, 330.0 * G / 25e3);
        assert_eq!(q.static_deflection_seat, 80.0 * G / 4e3);
        let (a, _) = m.state_space();
        let w = |k: usize| 2.0 * std::f64::consts::PI * q.modes[k].natural_hz;
        let trace: f64 = (0..3).map(|k| -2.0 * q.modes[k].damping_ratio * w(k)).sum();
        let det: f64 = (0..3).map(|k| w(k).powi(2)).product();
        assert!(
            (trace - a.trace()).abs() < 1e-9 * a.trace().abs(),
            "{trace} {}",
            a.trace()
        );
        assert!(
            (det - a.determinant()).abs() < 1e-8 * det,
            "{det} {}",
            a.determinant()
        );
        assert!(q.modes[0].natural_hz < q.modes[1].natural_hz);
        assert!(q.modes[1].natural_hz < q.modes[2].natural_hz);
        let overdamped: Vec<&Mode> = q.modes.iter().filter(|m| m.damped_hz == 0.0).collect();
        assert_eq!(overdamped.len(), 1, "{:?}", q.modes);
        assert!(overdamped[0].damping_ratio >= 1.0);
        for mode in q.modes.iter().filter(|m| m.damped_hz > 0.0) {
            let want = mode.natural_hz * (1.0 - mode.damping_ratio.powi(2)).sqrt();
            assert!((mode.damped_hz - want).abs() < 1e-9 * want, "{mode:?}");
        }
    }

    /// A lightly damped seat (cse 100 Ns/m) is underdamped: every mode has zeta below 1.
    #[test]
    fn a_lightly_damped_seat_gives_three_underdamped_modes() {
        let mut p = Params::seed();
        p.cse = 100.0;
        let q = DesignQuantities::of(&Model::new(p, Nonlinear::off()));
        assert!(
            q.modes
                .iter()
                .all(|m| m.damping_ratio < 1.0 && m.damped_hz > 0.0),
            "{:?}",
            q.modes
        );
    }

    // ---- References computed another way ----

    /// Relative difference, for the assertions.
    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    /// The eigenvalues of one mode from its (w_n, zeta): a complex pair's upper member, or the
    /// two real roots of s^2 + 2 zeta w_n s + w_n^2 of an overdamped one.
    fn eigenvalues_of(mode: &Mode) -> Vec<Complex<f64>> {
        let wn = 2.0 * PI * mode.natural_hz;
        let z = mode.damping_ratio;
        if mode.damped_hz > 0.0 {
            vec![Complex::new(-z * wn, 2.0 * PI * mode.damped_hz)]
        } else {
            let r = (z * z - 1.0).sqrt();
            vec![
                Complex::new(-wn * (z - r), 0.0),
                Complex::new(-wn * (z + r), 0.0),
            ]
        }
    }

    /// An eigenvector of A for the eigenvalue nearest `lambda`, by inverse iteration with a
    /// shift just off `lambda` (the iteration converges to the eigenvalue nearest the shift,
    /// so a wrong `lambda` gives the eigenvector of another mode and the decay test fails).
    fn eigenvector(a: &SMatrix<f64, 6, 6>, lambda: Complex<f64>) -> SVector<Complex<f64>, 6> {
        let shift = lambda * Complex::new(1.0 + 1e-9, 1e-9);
        let m = a.map(|x| Complex::new(x, 0.0)) - SMatrix::<Complex<f64>, 6, 6>::identity() * shift;
        let lu = m.lu();
        let mut v = SVector::<Complex<f64>, 6>::repeat(Complex::new(1.0, 0.3));
        for _ in 0..4 {
            v = lu.solve(&v).expect("a shift off the spectrum");
            v /= Complex::new(v.norm(), 0.0);
        }
        v
    }

    /// The real initial state of the free motion Re(v e^{lambda t}) of an eigenvector, scaled
    /// to a largest displacement of 1 (with the phase that makes that displacement real).
    fn modal_state(v: &SVector<Complex<f64>, 6>) -> (State, usize) {
        let j = (0..3)
            .max_by(|&a, &b| v[a].norm().total_cmp(&v[b].norm()))
            .expect("three displacements");
        let phase = v[j].conj() / Complex::new(v[j].norm().powi(2), 0.0);
        let mut x = [0.0; 6];
        for (i, xi) in x.iter_mut().enumerate() {
            *xi = (v[i] * phase).re;
        }
        (x, j)
    }

    /// The free motion (road at rest) from x0: `steps` steps of dt by the exact discretisation
    /// (`exact`) or by RK4 on the equations of motion ([`Model::derivative`], which does not
    /// go through the state matrix); the sampled coordinate `j`.
    fn free_decay(m: &Model, x0: State, j: usize, dt: f64, steps: usize, exact: bool) -> Vec<f64> {
        let d = Discrete::new(m, dt);
        let mut x = x0;
        let mut out = vec![x[j]];
        for _ in 0..steps {
            x = if exact {
                d.step_free(&x)
            } else {
                rk4_step(m, &x, dt, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0))
            };
            out.push(x[j]);
        }
        out
    }

    /// Times of the sign changes of a sampled signal (linear interpolation).
    fn zero_crossings(x: &[f64], dt: f64) -> Vec<f64> {
        (1..x.len())
            .filter(|&k| x[k - 1] != 0.0 && (x[k - 1] < 0.0) != (x[k] < 0.0))
            .map(|k| dt * (k as f64 - 1.0 + x[k - 1] / (x[k - 1] - x[k])))
            .collect()
    }

    /// The local maxima of |x| as (time, |x|), refined by a parabola through three samples.
    fn peaks(x: &[f64], dt: f64) -> Vec<(f64, f64)> {
        (1..x.len() - 1)
            .filter(|&k| x[k].abs() > x[k - 1].abs() && x[k].abs() >= x[k + 1].abs())
            .map(|k| {
                let (a, b, c) = (x[k - 1].abs(), x[k].abs(), x[k + 1].abs());
                let d = 0.5 * (a - c) / (a - 2.0 * b + c);
                (dt * (k as f64 + d), b - 0.25 * (a - c) * d)
            })
            .collect()
    }

    /// The least-squares slope of y over t.
    fn slope(points: &[(f64, f64)]) -> f64 {
        let n = points.len() as f64;
        let (st, sy) = points
            .iter()
            .fold((0.0, 0.0), |(a, b), (t, y)| (a + t, b + y));
        let (mt, my) = (st / n, sy / n);
        let num: f64 = points.iter().map(|(t, y)| (t - mt) * (y - my)).sum();
        let den: f64 = points.iter().map(|(t, _)| (t - mt).powi(2)).sum();
        num / den
    }

    /// Measured from a free decay on one underdamped mode's eigenvector: (the decay rate of
    /// the envelope, the damped angular frequency from the zero crossings).
    fn measure_underdamped(m: &Model, mode: &Mode, exact: bool) -> (f64, f64) {
        let (a, _) = m.state_space();
        let lambda = eigenvalues_of(mode)[0];
        let (x0, j) = modal_state(&eigenvector(&a, lambda));
        // Six periods, or until the mode has decayed by 1e-8 (below that, what is left of the
        // other modes in the rounded eigenvector would show).
        let period = 1.0 / mode.damped_hz;
        let dt = period / 2000.0;
        let sigma = mode.damping_ratio * 2.0 * PI * mode.natural_hz;
        let steps = (6.0 * period).min(1e8f64.ln() / sigma) / dt;
        let x = free_decay(m, x0, j, dt, steps as usize, exact);
        let crossings = zero_crossings(&x, dt);
        let half = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
        let logs: Vec<(f64, f64)> = peaks(&x, dt).iter().map(|&(t, p)| (t, p.ln())).collect();
        (-slope(&logs), PI / half)
    }

    /// Every underdamped mode of `m` against its own free decay: zeta w_n is the envelope's
    /// decay rate and 2 pi f_d the zero-crossing frequency.
    fn check_underdamped_modes_by_free_decay(m: &Model, exact: bool) {
        for mode in DesignQuantities::of(m)
            .modes
            .iter()
            .filter(|m| m.damped_hz > 0.0)
        {
            let (sigma, wd) = measure_underdamped(m, mode, exact);
            let want_sigma = mode.damping_ratio * 2.0 * PI * mode.natural_hz;
            assert!(
                rel(sigma, want_sigma) < 1e-5,
                "{mode:?}: decay {sigma} vs {want_sigma}"
            );
            let want_wd = 2.0 * PI * mode.damped_hz;
            assert!(
                rel(wd, want_wd) < 1e-5,
                "{mode:?}: frequency {wd} vs {want_wd}"
            );
        }
    }

    /// The seed's design, a lightly damped seat, a soft suspension at the GA's corner and the
    /// hatchback of the docs' example: each underdamped mode's decay rate and damped frequency
    /// are those the free motion on its eigenvector shows under the exact integrator.
    #[test]
    fn underdamped_modes_match_a_free_decay_under_the_exact_integrator() {
        let mut light = Params::seed();
        light.cse = 100.0;
        let mut soft = Params::seed();
        (soft.ksp, soft.csp, soft.kse, soft.cse) = (10e3, 2500.0, 3000.0, 1000.0);
        let mut hatch = Params::seed();
        (hatch.mu, hatch.ms, hatch.mp, hatch.kt) = (35.0, 300.0, 75.0, 180e3);
        for p in [Params::seed(), light, soft, hatch] {
            check_underdamped_modes_by_free_decay(&Model::new(p, Nonlinear::off()), true);
        }
    }

    /// The overdamped seat of the seed's design (cse 1500 on mp 80, kse 4000): each of the two
    /// real eigenvalues its mode is paired from is the pure exponential decay rate of the free
    /// motion on its eigenvector, so w_n^2 is their product and 2 zeta w_n their sum.
    #[test]
    fn the_overdamped_seat_mode_is_the_pair_of_its_measured_decay_rates() {
        let m = Model::new(Params::seed(), Nonlinear::off());
        let (a, _) = m.state_space();
        let mode = DesignQuantities::of(&m)
            .modes
            .into_iter()
            .find(|m| m.damped_hz == 0.0);
        let mode = mode.expect("the seed's seat is overdamped");
        let mut rates = Vec::new();
        for lambda in eigenvalues_of(&mode) {
            let (x0, j) = modal_state(&eigenvector(&a, lambda));
            // Until the mode has decayed by 1e-6, in 1000 steps.
            let t = 1e6f64.ln() / -lambda.re;
            let x = free_decay(&m, x0, j, t / 1000.0, 1000, true);
            let rate = (x[1000] / x[0]).ln() / t;
            assert!(rel(rate, lambda.re) < 1e-9, "{rate} vs {lambda}");
            rates.push(rate);
        }
        let wn = 2.0 * PI * mode.natural_hz;
        assert!(rel(rates[0] * rates[1], wn * wn) < 1e-9);
        assert!(rel(-(rates[0] + rates[1]), 2.0 * mode.damping_ratio * wn) < 1e-9);
    }

    /// The roots of a real polynomial (coefficients from the highest power), by the
    /// Durand-Kerner iteration: a reference that shares nothing with the state matrix.
    fn roots(coefficients: &[f64]) -> Vec<Complex<f64>> {
        let lead = coefficients[0];
        let monic: Vec<f64> = coefficients.iter().map(|c| c / lead).collect();
        let n = monic.len() - 1;
        let eval = |z: Complex<f64>| {
            monic
                .iter()
                .fold(Complex::new(0.0, 0.0), |acc, &c| acc * z + c)
        };
        let mut r: Vec<Complex<f64>> = (0..n)
            .map(|k| Complex::new(0.4, 0.9).powu(k as u32) * 10.0)
            .collect();
        for _ in 0..500 {
            for i in 0..n {
                let den = (0..n)
                    .filter(|&k| k != i)
                    .fold(Complex::new(1.0, 0.0), |acc, k| acc * (r[i] - r[k]));
                let step = eval(r[i]) / den;
                r[i] -= step;
            }
        }
        r
    }

    /// Products and differences of polynomials (coefficients from the highest power).
    fn poly_mul(a: &[f64], b: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; a.len() + b.len() - 1];
        for (i, x) in a.iter().enumerate() {
            for (j, y) in b.iter().enumerate() {
                out[i + j] += x * y;
            }
        }
        out
    }

    fn poly_sub(a: &[f64], b: &[f64]) -> Vec<f64> {
        let n = a.len().max(b.len());
        let at = |p: &[f64], k: usize| {
            if k + p.len() >= n {
                p[k + p.len() - n]
            } else {
                0.0
            }
        };
        (0..n).map(|k| at(a, k) - at(b, k)).collect()
    }

    /// The modes (w_n rad/s, zeta) of a set of roots in conjugate pairs or real pairs (the
    /// real ones paired as [`damped_modes`] documents), ascending by w_n.
    fn modes_of_roots(rs: &[Complex<f64>]) -> Vec<(f64, f64)> {
        let tiny = 1e-9;
        let mut out: Vec<(f64, f64)> = rs
            .iter()
            .filter(|r| r.im > tiny * r.norm())
            .map(|r| (r.norm(), -r.re / r.norm()))
            .collect();
        let mut reals: Vec<f64> = rs
            .iter()
            .filter(|r| r.im.abs() <= tiny * r.norm())
            .map(|r| r.re)
            .collect();
        reals.sort_by(|x, y| x.abs().total_cmp(&y.abs()));
        for pair in reals.chunks_exact(2) {
            let wn = (pair[0] * pair[1]).sqrt();
            out.push((wn, -(pair[0] + pair[1]) / (2.0 * wn)));
        }
        out.sort_by(|x, y| x.0.total_cmp(&y.0));
        out
    }

    /// The body and seat on a rigid wheel (z1 = 0), with `c_body` the damping of the body to
    /// the ground (csp for a passive damper, the skyhook gain for a skyhook): the roots of
    /// det [[ms s^2 + (c_body + cse) s + ksp + kse, -(cse s + kse)], [-(cse s + kse), mp s^2 +
    /// cse s + kse]] as modes (w_n, zeta).
    fn rigid_wheel_modes(p: &Params, c_body: f64) -> Vec<(f64, f64)> {
        let body = [p.ms, c_body + p.cse, p.ksp + p.kse];
        let seat = [p.mp, p.cse, p.kse];
        let coupling = [p.cse, p.kse];
        let chi = poly_sub(&poly_mul(&body, &seat), &poly_mul(&coupling, &coupling));
        modes_of_roots(&roots(&chi))
    }

    /// The two lower modes of a model against a reference list of (w_n, zeta).
    fn check_against(m: &Model, want: &[(f64, f64)], tolerance: f64) {
        let got = DesignQuantities::of(m).modes;
        for (mode, &(wn, zeta)) in got.iter().zip(want) {
            let w = 2.0 * PI * mode.natural_hz;
            assert!(rel(w, wn) < tolerance, "{got:?} vs {want:?}");
            assert!(
                rel(mode.damping_ratio, zeta) < tolerance,
                "{got:?} vs {want:?}"
            );
        }
    }

    /// A rigid wheel (kt 1e10 N/m): the body and seat modes are the roots of the 2-DoF
    /// characteristic polynomial, for the seed's (overdamped) seat, a lightly damped one, and
    /// the skyhook damper, whose body damping goes to the ground.
    #[test]
    fn a_rigid_wheel_gives_the_modes_of_the_two_dof_body_and_seat() {
        let mut light = Params::seed();
        light.cse = 100.0;
        for (p, damper) in [
            (Params::seed(), Damper::Passive),
            (light, Damper::Passive),
            (Params::seed(), Damper::Skyhook),
            (light, Damper::Skyhook),
        ] {
            let mut p = p;
            p.kt = 1e10;
            p.damper = damper;
            check_against(
                &Model::new(p, Nonlinear::off()),
                &rigid_wheel_modes(&p, p.csp),
                1e-5,
            );
        }
    }

    /// A body of 1e9 kg does not move: the seat is a 1-DoF oscillator on it, w_n = sqrt(kse /
    /// mp), zeta = cse / (2 sqrt(kse mp)), overdamped for the seed's seat, and the wheel one
    /// between the road and the body, sqrt((kt + ksp) / mu), (ct + csp) / (2 sqrt((kt + ksp)
    /// mu)). The body's own mode tends to 0 Hz and comes first.
    #[test]
    fn a_fixed_body_gives_the_one_dof_seat_and_wheel() {
        for cse in [1500.0, 100.0, 3000.0] {
            let mut p = Params::seed();
            p.ms = 1e9;
            p.cse = cse;
            let one_dof = |k: f64, c: f64, m: f64| ((k / m).sqrt(), c / (2.0 * (k * m).sqrt()));
            let seat = one_dof(p.kse, p.cse, p.mp);
            let wheel = one_dof(p.kt + p.ksp, p.ct + p.csp, p.mu);
            let m = Model::new(p, Nonlinear::off());
            let modes = DesignQuantities::of(&m).modes;
            assert!(modes[0].natural_hz < 1e-2, "{modes:?}");
            let got = |k: usize| (2.0 * PI * modes[k].natural_hz, modes[k].damping_ratio);
            for (k, want) in [(1, seat), (2, wheel)] {
                let (w, z) = got(k);
                assert!(
                    rel(w, want.0) < 1e-6 && rel(z, want.1) < 1e-6,
                    "{modes:?} vs {want:?}"
                );
            }
            assert_eq!(modes[1].damped_hz == 0.0, seat.1 > 1.0, "{modes:?}");
        }
    }

    /// The skyhook damper's closed-loop modes (its damping matrix is not symmetric) against the
    /// free decay of the equations of motion by RK4, which reads the damper law from
    /// [`Model::derivative`], not from the state matrix the modes come from.
    #[test]
    fn skyhook_modes_match_a_free_decay_of_the_equations_of_motion() {
        let mut p = Params::seed();
        p.damper = Damper::Skyhook;
        p.cse = 300.0;
        check_underdamped_modes_by_free_decay(&Model::new(p, Nonlinear::off()), false);
        p.damper = Damper::Hybrid;
        p.c_sky = 1500.0;
        check_underdamped_modes_by_free_decay(&Model::new(p, Nonlinear::off()), false);
    }
}
