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
    use crate::physics::model::{Nonlinear, Params};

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
}
