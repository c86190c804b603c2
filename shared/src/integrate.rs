//! Time integration of the model over a sampled road input.
//!
//! Two schemes, one loop. While no non-linear effect is engaged the model is linear and is stepped
//! by its exact discretisation: x[k+1] = Phi x[k] + G0 u[k] + G1 u[k+1], with Phi, G0, G1 read off
//! the exponential of the augmented matrix [[A dt, B dt, 0], [0, 0, I], [0, 0, 0]] (a first-order
//! hold on u = (q, q')). It has no stability limit and no truncation error for piecewise-linear
//! input. When an effect engages (tyre lift-off, bump stop, actuator saturation) at the start or
//! the end of a step, that step is taken by classic RK4 on the full non-linear equations, so the
//! switch happens at the step where an effect engages or releases. `rk4` forces RK4 everywhere
//! and `exact` the linear discretisation everywhere (valid only with every effect switched off).
//!
//! The road is sampled once per scenario (at dt, or at dt/2 when RK4 may need mid-step values)
//! and shared by every design evaluated on it.

use crate::linalg::expm;
use crate::model::{Model, State};
use crate::road::{Road, RoadSamples};
use nalgebra::SMatrix;
use serde::{Deserialize, Serialize};

/// Integration scheme (config `simulation.integrator`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Integrator {
    /// Exact discretisation while linear, RK4 on the steps where a non-linear effect is engaged.
    #[default]
    Auto,
    /// Exact discretisation of the linear model on every step (non-linear effects must be off).
    Exact,
    /// Classic fourth-order Runge-Kutta on every step, on the full non-linear equations.
    Rk4,
}

/// The road input sampled on the simulation grid t = k dt, k = 0..=n, optionally with the
/// mid-step values RK4 needs.
#[derive(Debug, Clone)]
pub struct Excitation {
    dt: f64,
    n: usize,
    stride: usize,
    s: RoadSamples,
}

impl Excitation {
    /// Samples `road` for `n` steps of `dt`; `with_midpoints` adds the values at (k + 1/2) dt.
    pub fn new(road: &Road, dt: f64, n: usize, with_midpoints: bool) -> Excitation {
        let stride = if with_midpoints { 2 } else { 1 };
        let s = road.sample(dt / stride as f64, n * stride);
        Excitation { dt, n, stride, s }
    }

    /// Step (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Number of steps; there are n + 1 samples.
    pub fn steps(&self) -> usize {
        self.n
    }

    /// Whether mid-step samples are present.
    pub fn has_midpoints(&self) -> bool {
        self.stride == 2
    }

    /// (q, q') at sample k.
    #[inline]
    pub fn u(&self, k: usize) -> (f64, f64) {
        let i = k * self.stride;
        (self.s.q[i], self.s.qd[i])
    }

    /// (q, q') at t = (k + 1/2) dt; only with mid-points.
    #[inline]
    pub(crate) fn u_mid(&self, k: usize) -> (f64, f64) {
        let i = k * 2 + 1;
        (self.s.q[i], self.s.qd[i])
    }

    /// Road displacement q at every grid sample (m).
    pub fn q(&self) -> Vec<f64> {
        self.s.q.iter().step_by(self.stride).copied().collect()
    }

    /// Road acceleration q'' at every grid sample (m/s^2).
    pub fn qdd(&self) -> Vec<f64> {
        self.s.qdd.iter().step_by(self.stride).copied().collect()
    }
}

/// The exact discretisation of the linear model for one step size.
#[derive(Debug, Clone, Copy)]
pub struct Discrete {
    pub(crate) phi: [[f64; 6]; 6],
    pub(crate) g0: [[f64; 2]; 6],
    pub(crate) g1: [[f64; 2]; 6],
}

impl Discrete {
    /// Phi, G0 = Gamma1 - Gamma2, G1 = Gamma2 from exp of the 10x10 augmented matrix.
    pub fn new(model: &Model, dt: f64) -> Discrete {
        let (a, b) = model.state_space();
        let mut m = SMatrix::<f64, 10, 10>::zeros();
        for i in 0..6 {
            for j in 0..6 {
                m[(i, j)] = a[(i, j)] * dt;
            }
            m[(i, 6)] = b[(i, 0)] * dt;
            m[(i, 7)] = b[(i, 1)] * dt;
        }
        m[(6, 8)] = 1.0;
        m[(7, 9)] = 1.0;
        let e = expm(&m);
        let mut d = Discrete {
            phi: [[0.0; 6]; 6],
            g0: [[0.0; 2]; 6],
            g1: [[0.0; 2]; 6],
        };
        for i in 0..6 {
            for j in 0..6 {
                d.phi[i][j] = e[(i, j)];
            }
            for j in 0..2 {
                d.g1[i][j] = e[(i, 8 + j)];
                d.g0[i][j] = e[(i, 6 + j)] - e[(i, 8 + j)];
            }
        }
        d
    }

    /// One exact step from x with input u0 at the start and u1 at the end.
    #[inline]
    pub fn step(&self, x: &State, u0: (f64, f64), u1: (f64, f64)) -> State {
        let mut out = [0.0; 6];
        for (r, o) in out.iter_mut().enumerate() {
            let mut s = self.g0[r][0] * u0.0 + self.g0[r][1] * u0.1;
            s += self.g1[r][0] * u1.0 + self.g1[r][1] * u1.1;
            for (c, xc) in x.iter().enumerate() {
                s += self.phi[r][c] * xc;
            }
            *o = s;
        }
        out
    }
}

impl Discrete {
    /// [`Discrete::step`] under zero road input at both ends (u0 = u1 = 0): Phi x alone. It
    /// equals the full step in value (the input terms are zeros); only the sign of an exactly
    /// zero result can differ. Every time-domain path takes it on the same steps.
    #[inline]
    pub fn step_free(&self, x: &State) -> State {
        let mut out = [0.0; 6];
        for (r, o) in out.iter_mut().enumerate() {
            let phi = &self.phi[r];
            let mut s = phi[0] * x[0];
            for (p, xc) in phi.iter().zip(x).skip(1) {
                s += p * xc;
            }
            *o = s;
        }
        out
    }
}

/// Whether a step's road input is zero at both ends (a bump road away from its bump), so the
/// exact step is [`Discrete::step_free`].
#[inline(always)]
pub fn is_free(u0: (f64, f64), u1: (f64, f64)) -> bool {
    u0.0 == 0.0 && u0.1 == 0.0 && u1.0 == 0.0 && u1.1 == 0.0
}

/// One classic RK4 step of the full equations.
#[inline]
pub fn rk4_step(
    model: &Model,
    x: &State,
    dt: f64,
    u0: (f64, f64),
    uh: (f64, f64),
    u1: (f64, f64),
) -> State {
    let add = |x: &State, k: &State, h: f64| -> State {
        let mut o = *x;
        for i in 0..6 {
            o[i] += h * k[i];
        }
        o
    };
    let k1 = model.derivative(x, u0.0, u0.1);
    let k2 = model.derivative(&add(x, &k1, dt / 2.0), uh.0, uh.1);
    let k3 = model.derivative(&add(x, &k2, dt / 2.0), uh.0, uh.1);
    let k4 = model.derivative(&add(x, &k3, dt), u1.0, u1.1);
    let mut o = *x;
    for i in 0..6 {
        o[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    o
}

/// Time histories of one simulation, sampled at t = k dt, k = 0..=n.
#[derive(Debug, Clone, Default)]
pub struct Response {
    /// Step (s).
    pub dt: f64,
    /// Wheel, body and seat displacements (m).
    pub z1: Vec<f64>,
    /// Body displacement (m).
    pub z2: Vec<f64>,
    /// Seat displacement (m).
    pub z3: Vec<f64>,
    /// Seat acceleration z3'' (m/s^2).
    pub seat_acc: Vec<f64>,
    /// Tyre deflection q - z1 (m).
    pub tyre_deflection: Vec<f64>,
    /// Suspension travel z2 - z1 (m).
    pub suspension_travel: Vec<f64>,
    /// Steps taken by RK4 because a non-linear effect was engaged (or `rk4` was asked for).
    pub rk4_steps: usize,
}

/// Simulates `model` from rest on the road (all bodies start at q(0) with velocity q'(0), the
/// static equilibrium over the road's start; the bump and the sine start at 0).
///
/// `integrator` must be `Auto` or `Rk4` when a non-linear effect is on (the config layer checks
/// it); RK4 steps need an [`Excitation`] with mid-points.
pub fn simulate(model: &Model, ex: &Excitation, integrator: Integrator) -> Response {
    let n = ex.steps();
    let mut r = Response {
        dt: ex.dt(),
        z1: Vec::with_capacity(n + 1),
        z2: Vec::with_capacity(n + 1),
        z3: Vec::with_capacity(n + 1),
        seat_acc: Vec::with_capacity(n + 1),
        tyre_deflection: Vec::with_capacity(n + 1),
        suspension_travel: Vec::with_capacity(n + 1),
        rk4_steps: 0,
    };
    let disc = (integrator != Integrator::Rk4).then(|| Discrete::new(model, ex.dt()));
    r.rk4_steps = step(model, ex, integrator, disc.as_ref(), |x, q| {
        r.z1.push(x[0]);
        r.z2.push(x[1]);
        r.z3.push(x[2]);
        r.seat_acc.push(model.seat_accel(x));
        r.tyre_deflection.push(q - x[0]);
        r.suspension_travel.push(x[1] - x[0]);
    });
    r
}

/// The one stepping loop behind every time-domain result: calls `visit(state, q)` for the
/// initial state and after every step, and returns the number of RK4 steps. `disc` is the
/// exact discretisation for `ex.dt()` (needed unless `integrator` is `Rk4`; built here if
/// `None`), so a caller evaluating several scenarios with one step size builds it once.
pub fn step(
    model: &Model,
    ex: &Excitation,
    integrator: Integrator,
    disc: Option<&Discrete>,
    mut visit: impl FnMut(&State, f64),
) -> usize {
    let n = ex.steps();
    let dt = ex.dt();
    let own;
    let disc = match (integrator, disc) {
        (Integrator::Rk4, _) => None,
        (_, Some(d)) => Some(d),
        (_, None) => {
            own = Discrete::new(model, dt);
            Some(&own)
        }
    };
    let linear_only = integrator == Integrator::Exact || !model.nl.any();
    let mut rk4_steps = 0;
    // After an exact step the state is known not to engage an effect at that step's end input,
    // which is the next step's start: the test is not repeated.
    let mut start_clear = false;
    let (q0, qd0) = ex.u(0);
    let mut x: State = [q0, q0, q0, qd0, qd0, qd0];
    visit(&x, q0);
    for k in 0..n {
        let u0 = ex.u(k);
        let u1 = ex.u(k + 1);
        let exact = |d: &Discrete| {
            if is_free(u0, u1) {
                d.step_free(&x)
            } else {
                d.step(&x, u0, u1)
            }
        };
        x = match disc {
            Some(d) if linear_only => exact(d),
            Some(d) => {
                let mut next = None;
                if start_clear || !model.nonlinear_engaged(&x, u0.0, u0.1) {
                    let cand = exact(d);
                    if !model.nonlinear_engaged(&cand, u1.0, u1.1) {
                        next = Some(cand);
                    }
                }
                start_clear = next.is_some();
                match next {
                    Some(c) => c,
                    None => {
                        rk4_steps += 1;
                        rk4_step(model, &x, dt, u0, ex.u_mid(k), u1)
                    }
                }
            }
            None => {
                rk4_steps += 1;
                rk4_step(model, &x, dt, u0, ex.u_mid(k), u1)
            }
        };
        visit(&x, u1.0);
    }
    rk4_steps
}

/// Whether an integrator needs mid-step road samples for this model.
pub fn needs_midpoints(model: &Model, integrator: Integrator) -> bool {
    match integrator {
        Integrator::Exact => false,
        Integrator::Rk4 => true,
        Integrator::Auto => model.nl.any(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Nonlinear, Params};
    use std::f64::consts::PI;

    fn paper_model() -> Model {
        Model::new(Params::seed(), Nonlinear::off())
    }

    fn steps(t: f64, dt: f64) -> usize {
        (t / dt).round() as usize
    }

    /// Slowest decay rate (1/s) of the linear model: transients fall by e per 1/rate.
    fn slowest_decay(m: &Model) -> f64 {
        let (a, _) = m.state_space();
        let ev = a.complex_eigenvalues();
        ev.iter().map(|l| -l.re).fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn steady_sine_amplitude_matches_analytic_transmissibility() {
        let m = paper_model();
        let decay = slowest_decay(&m);
        let dt = 1e-4;
        let mut f = 0.5_f64;
        let mut worst = 0.0_f64;
        while f <= 30.0 + 1e-9 {
            let w = 2.0 * PI * f;
            let h = 0.01;
            let road = Road::sine_omega(h, w);
            let period = 1.0 / f;
            // Long enough for transients to fall below 1e-9, then 10 whole periods measured.
            let t_settle = (21.0 / decay / period).ceil() * period;
            let t_end = t_settle + 10.0 * period;
            let ex = Excitation::new(&road, dt, steps(t_end, dt), false);
            let r = simulate(&m, &ex, Integrator::Exact);
            let k0 = steps(t_settle, dt);
            let (mut c, mut s) = (0.0, 0.0);
            let cnt = r.z3.len() - 1 - k0;
            for k in k0..k0 + cnt {
                let t = k as f64 * dt;
                let v = r.z3[k] - h / 2.0;
                c += v * (w * t).cos();
                s += v * (w * t).sin();
            }
            let amp = 2.0 * (c * c + s * s).sqrt() / cnt as f64;
            let want = m.frf(f).z3_q.norm() * h / 2.0;
            let rel = (amp - want).abs() / want;
            worst = worst.max(rel);
            assert!(
                rel < 2e-3,
                "f = {f} Hz: time domain {amp}, analytic {want}, rel {rel}"
            );
            f *= 1.25;
        }
        assert!(worst < 2e-3);
    }

    #[test]
    fn exact_and_rk4_agree_on_paper_bump_at_small_step() {
        let m = paper_model();
        let dt = 1e-5;
        for kmh in [27.0, 40.0] {
            let road = Road::bump(0.05, 0.05, 2.5, kmh / 3.6);
            let ex = Excitation::new(&road, dt, steps(1.0, dt), true);
            let a = simulate(&m, &ex, Integrator::Exact);
            let b = simulate(&m, &ex, Integrator::Rk4);
            for (name, x, y) in [
                ("seat_acc", &a.seat_acc, &b.seat_acc),
                ("z1", &a.z1, &b.z1),
                ("z2", &a.z2, &b.z2),
                ("z3", &a.z3, &b.z3),
            ] {
                let scale = x.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
                let diff = x
                    .iter()
                    .zip(y)
                    .fold(0.0_f64, |m, (p, q)| m.max((p - q).abs()));
                assert!(diff / scale < 1e-5, "{kmh} km/h {name}: {}", diff / scale);
            }
        }
    }

    #[test]
    fn rk4_error_falls_sixteen_fold_when_step_halves() {
        let m = paper_model();
        let road = Road::sine_omega(0.02, 2.0 * PI * 3.0);
        let t_end = 2.0;
        let run = |dt: f64| {
            let ex = Excitation::new(&road, dt, steps(t_end, dt), true);
            simulate(&m, &ex, Integrator::Rk4)
        };
        let reference = run(1e-3 / 32.0);
        let err = |dt: f64| {
            let r = run(dt);
            let stride = (dt / (1e-3 / 32.0)).round() as usize;
            r.z3.iter()
                .enumerate()
                .map(|(k, v)| (v - reference.z3[k * stride]).abs())
                .fold(0.0_f64, f64::max)
        };
        let e1 = err(2e-3);
        let e2 = err(1e-3);
        let ratio = e1 / e2;
        assert!(
            (13.0..19.0).contains(&ratio),
            "error ratio {ratio} ({e1}, {e2})"
        );
    }

    #[test]
    fn passive_model_released_from_displacement_never_gains_energy() {
        let m = paper_model();
        let road = Road::sine_omega(0.0, 1.0);
        for integ in [Integrator::Exact, Integrator::Rk4] {
            let dt = 1e-3;
            let ex = Excitation::new(&road, dt, steps(5.0, dt), true);
            // Start displaced: reuse the loop by stepping by hand from a displaced state.
            let d = Discrete::new(&m, dt);
            let mut x: State = [0.01, 0.05, -0.03, 0.0, 0.0, 0.0];
            let mut e_prev = m.energy(&x);
            let e0 = e_prev;
            for k in 0..ex.steps() {
                x = match integ {
                    Integrator::Rk4 => rk4_step(&m, &x, dt, ex.u(k), ex.u_mid(k), ex.u(k + 1)),
                    _ => d.step(&x, ex.u(k), ex.u(k + 1)),
                };
                let e = m.energy(&x);
                assert!(
                    e <= e_prev * (1.0 + 1e-12) + 1e-18,
                    "{integ:?} step {k}: {e} > {e_prev}"
                );
                e_prev = e;
            }
            assert!(e_prev < 0.01 * e0, "{integ:?}: energy did not decay");
        }
    }

    #[test]
    fn auto_switches_to_rk4_during_liftoff_and_agrees_with_rk4() {
        let mut m = paper_model();
        m.nl.tyre_liftoff = true;
        let dt = 1e-5;
        let road = Road::bump(0.05, 0.05, 2.5, 40.0 / 3.6);
        let ex = Excitation::new(&road, dt, steps(1.0, dt), true);
        let a = simulate(&m, &ex, Integrator::Auto);
        let b = simulate(&m, &ex, Integrator::Rk4);
        assert!(
            a.rk4_steps > 0 && a.rk4_steps < ex.steps() / 2,
            "{}",
            a.rk4_steps
        );
        let scale = a.seat_acc.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        let diff = a
            .seat_acc
            .iter()
            .zip(&b.seat_acc)
            .fold(0.0_f64, |m, (p, q)| m.max((p - q).abs()));
        assert!(diff / scale < 1e-4, "{}", diff / scale);
        // And lift-off changes the answer compared with the linear model.
        m.nl.tyre_liftoff = false;
        let lin = simulate(&m, &ex, Integrator::Exact);
        let d2 = a
            .seat_acc
            .iter()
            .zip(&lin.seat_acc)
            .fold(0.0_f64, |m, (p, q)| m.max((p - q).abs()));
        assert!(d2 / scale > 1e-3);
    }

    #[test]
    fn free_step_is_the_full_step_under_zero_input() {
        let m = paper_model();
        let d = Discrete::new(&m, 1e-4);
        let x: State = [0.01, -0.02, 0.03, 0.4, -0.5, 0.6];
        let (full, free) = (d.step(&x, (0.0, 0.0), (0.0, 0.0)), d.step_free(&x));
        for i in 0..6 {
            assert!((full[i] - free[i]).abs() <= 1e-15 * full[i].abs(), "{i}");
        }
        assert!(is_free((0.0, 0.0), (0.0, -0.0)));
        assert!(!is_free((0.0, 0.0), (1e-300, 0.0)));
    }

    #[test]
    fn simulation_is_bitwise_repeatable() {
        let mut m = paper_model();
        m.nl.tyre_liftoff = true;
        let road = Road::bump(0.05, 0.05, 2.5, 27.0 / 3.6);
        let ex = Excitation::new(&road, 1e-4, 10_000, true);
        let a = simulate(&m, &ex, Integrator::Auto);
        let b = simulate(&m, &ex, Integrator::Auto);
        assert_eq!(a.seat_acc, b.seat_acc);
    }
}
