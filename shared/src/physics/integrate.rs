//! Time integration of the model over a sampled road input.
//!
//! Two schemes, one loop. While no non-linear effect is engaged the model is linear and is stepped
//! by its exact discretisation: `x[k+1] = Phi x[k] + G0 u[k] + G1 u[k+1]`, with Phi, G0, G1 read off
//! the exponential of the augmented matrix [[A dt, B dt, 0], [0, 0, I], [0, 0, 0]] (a first-order
//! hold on u = (q, q')). It has no stability limit and no truncation error for piecewise-linear
//! input. When an effect engages (tyre lift-off, bump stop, actuator saturation) at the start or
//! the end of a step, that step is taken by classic RK4 on the full non-linear equations, so the
//! switch happens at the step where an effect engages or releases. `rk4` forces RK4 everywhere
//! and `exact` the linear discretisation everywhere (valid only with every effect switched off).
//!
//! The road is sampled once per scenario (at dt, or at dt/2 when RK4 may need mid-step values)
//! and shared by every design evaluated on it.
//!
//! **Start and lead-in.** A scenario's grid may begin `lead` steps before its record: the
//! lead-in is simulated (the bodies and the Wk filter move through it) but excluded from every
//! metric. For the bump, the sine and the random road the record starts at t = 0 and the lead-in
//! is the road before it (flat before a bump, the same cosines continued backwards for the sine
//! and the random road); a measured profile cannot be continued before its first point, so its
//! lead-in is the profile's first V x lead_in metres and the record starts there. The bodies
//! start either at rest ([`Start::Rest`]: z = q, z' = q' at the first sample, the static
//! equilibrium over the road's start) or in the periodic steady state of the linear model
//! ([`Start::SteadyState`]: a road that is a sum of cosines, sine or random, has the exact
//! periodic response x_ss(t) = dc + sum_i Re(H_x(j w_i) A_i e^{j (w_i t + phi_i)}) for every
//! state x, and the Wk filter's sections have the matching steady state of their digital
//! response; see [`steady_state`]). With a non-linear effect on, the linear steady state is the
//! start and the lead-in absorbs the rest.

use crate::physics::linalg::expm;
use crate::physics::model::{Model, State};
use crate::physics::road::{Cosines, Road, RoadSamples};
use crate::physics::wk::WkFilter;
use nalgebra::{Complex, SMatrix};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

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

/// How the bodies start on a scenario's road (config `scenario.start`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Start {
    /// In the periodic steady state of the linear model on a road that is a sum of cosines
    /// (sine, ISO 8608); the default for those roads. On a bump it is rest (the road is flat
    /// before the bump).
    SteadyState,
    /// At rest at the first sample: z = q, z' = q'. The default for bumps and profiles.
    Rest,
}

/// The state a simulation starts from: the bodies and the four Wk sections (Direct Form II
/// transposed states, in application order).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Initial {
    /// [z1, z2, z3, z1', z2', z3'] at the first sample (m, m/s).
    pub x: State,
    /// The Wk filter's section states before the first sample.
    pub wk: [[f64; 2]; 4],
}

/// The road input sampled on the simulation grid (lead-in and record), optionally with the
/// mid-step values RK4 needs, and how the bodies start on it.
#[derive(Debug, Clone)]
pub struct Excitation {
    dt: f64,
    /// Steps simulated: lead-in plus record.
    n: usize,
    /// Steps of the lead-in: the record starts at sample `lead`.
    lead: usize,
    stride: usize,
    s: RoadSamples,
    start: Start,
    /// The design-independent part of the steady-state start (none at rest).
    steady: Option<Arc<SteadyTable>>,
}

/// What the steady-state start on a road of cosines shares between designs, per component i:
/// w_i, the phasor P_i = A_i e^{j (w_i t0 + phi_i)} at the first sample's road time t0, and for
/// each Wk section k the complex factors D1_ik, D2_ik that turn the design's seat displacement
/// response Z3(w_i) into the section's states, s1_k = sum_i Re(Z3 D1_ik) and s2_k = sum_i Re(Z3
/// D2_ik) (see [`steady_state`]: D1_ik = (H_k - b0_k) G_ik (-w_i^2 P_i) and D2_ik = (b2_k -
/// a2_k H_k) z_i^-1 G_ik (-w_i^2 P_i), G_ik the gain of the sections before k). Per design only
/// the frequency response is left: a third of the work of [`steady_state`].
#[derive(Debug, Clone)]
struct SteadyTable {
    dc: f64,
    w: Vec<f64>,
    p: Vec<Complex<f64>>,
    /// The Wk filter the factors are for (its sections).
    wk: [crate::physics::wk::Biquad; 4],
    factors: Vec<[[Complex<f64>; 2]; 4]>,
}

impl SteadyTable {
    fn new(c: &Cosines, t0: f64, wk: &WkFilter, dt: f64) -> SteadyTable {
        let n = c.amplitude.len();
        let (mut w, mut p, mut factors) = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        );
        for i in 0..n {
            let wi = c.omega[i];
            let pi = Complex::from_polar(c.amplitude[i], wi * t0 + c.phase[i]);
            let z_inv = Complex::from_polar(1.0, -wi * dt);
            let mut gain = pi * (-wi * wi);
            let mut f = [[Complex::new(0.0, 0.0); 2]; 4];
            for (sec, fk) in wk.sections().iter().zip(f.iter_mut()) {
                let h = sec.response_at(z_inv);
                fk[0] = (h - sec.b[0]) * gain;
                fk[1] = (-(h * sec.a[2]) + sec.b[2]) * z_inv * gain;
                gain *= h;
            }
            w.push(wi);
            p.push(pi);
            factors.push(f);
        }
        SteadyTable {
            dc: c.dc,
            w,
            p,
            wk: *wk.sections(),
            factors,
        }
    }

    /// The steady state of `model`, with the Wk states when `wk` is the table's filter. The
    /// frequency response is [`Model::displacement_response`]'s solve written by Cramer's rule
    /// on the tridiagonal dynamic stiffness D (as in [`crate::physics::spectral`]): N1 = d11 d22 - d12
    /// d21, N0 = d00 N1 - d01 d10 d22, r = (kt + j w ct) / N0, z1 = r N1, z2 = -r d10 d22,
    /// z3 = r d10 d21: one complex division per component instead of three.
    fn initial(&self, model: &Model, with_wk: bool) -> Initial {
        let pm = &model.p;
        let (c_pas, c_sky) = model.damper_gains();
        let c = |re: f64, im: f64| Complex::new(re, im);
        let mut x = [self.dc, self.dc, self.dc, 0.0, 0.0, 0.0];
        let mut s = [[0.0; 2]; 4];
        for ((&w, p), f) in self.w.iter().zip(&self.p).zip(&self.factors) {
            let w2 = w * w;
            let d00 = c(pm.kt + pm.ksp - w2 * pm.mu, w * (pm.ct + c_pas));
            let d01 = c(-pm.ksp, -w * (c_pas + c_sky));
            let d10 = c(-pm.ksp, -w * c_pas);
            let d11 = c(pm.ksp + pm.kse - w2 * pm.ms, w * (c_pas + c_sky + pm.cse));
            let d12 = c(-pm.kse, -w * pm.cse);
            let d22 = c(pm.kse - w2 * pm.mp, w * pm.cse);
            let n1 = d11 * d22 - d12 * d12;
            let d10_d22 = d10 * d22;
            let r = c(pm.kt, w * pm.ct) / (d00 * n1 - d01 * d10_d22);
            let z = [r * n1, -(r * d10_d22), r * (d10 * d12)];
            for j in 0..3 {
                let zp = z[j] * p;
                x[j] += zp.re;
                // Re(j w Z P) = -w Im(Z P).
                x[j + 3] -= w * zp.im;
            }
            if with_wk {
                for (sk, fk) in s.iter_mut().zip(f) {
                    sk[0] += (z[2] * fk[0]).re;
                    sk[1] += (z[2] * fk[1]).re;
                }
            }
        }
        Initial { x, wk: s }
    }
}

impl Excitation {
    /// Samples `road` for `n` steps of `dt` from t = 0, starting at rest, with no lead-in;
    /// `with_midpoints` adds the values at (k + 1/2) dt.
    pub fn new(road: &Road, dt: f64, n: usize, with_midpoints: bool) -> Excitation {
        Excitation::with_start(road, dt, 0, n, with_midpoints, Start::Rest)
    }

    /// Samples `road` for a lead-in of `lead` steps and a record of `n` steps of `dt` (module
    /// docs: where the lead-in lies on each road), the bodies starting as `start` says.
    pub fn with_start(
        road: &Road,
        dt: f64,
        lead: usize,
        n: usize,
        with_midpoints: bool,
        start: Start,
    ) -> Excitation {
        let stride = if with_midpoints { 2 } else { 1 };
        // A profile's record starts `lead` steps into the profile; every other road's at t = 0.
        let k0 = match road {
            Road::Profile { .. } => 0,
            _ => -((lead * stride) as i64),
        };
        let h = dt / stride as f64;
        let s = road.sample_from(k0, h, (lead + n) * stride);
        // The Wk filter of the metrics at this step (the objective's, built the same way).
        let steady = match start {
            Start::SteadyState => road.cosines().map(|c| {
                Arc::new(SteadyTable::new(
                    &c,
                    k0 as f64 * h,
                    &WkFilter::new(1.0 / dt),
                    dt,
                ))
            }),
            Start::Rest => None,
        };
        Excitation {
            dt,
            n: lead + n,
            lead,
            stride,
            s,
            start,
            steady,
        }
    }

    /// Step (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Number of steps simulated, lead-in included; there are n + 1 samples.
    pub fn steps(&self) -> usize {
        self.n
    }

    /// Steps of the lead-in: sample `lead()` is the record's first (its t = 0).
    pub fn lead(&self) -> usize {
        self.lead
    }

    /// Steps of the record (the metrics' window).
    pub fn record_steps(&self) -> usize {
        self.n - self.lead
    }

    /// How the bodies start.
    pub fn start(&self) -> Start {
        self.start
    }

    /// Whether mid-step samples are present.
    pub fn has_midpoints(&self) -> bool {
        self.stride == 2
    }

    /// (q, q') at sample k of the simulated grid.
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

    /// Road displacement q at every sample of the record (m).
    pub fn q(&self) -> Vec<f64> {
        self.record(&self.s.q)
    }

    /// Road acceleration q'' at every sample of the record (m/s^2).
    pub fn qdd(&self) -> Vec<f64> {
        self.record(&self.s.qdd)
    }

    /// Road acceleration q'' at every simulated sample, lead-in included (m/s^2).
    pub fn qdd_all(&self) -> Vec<f64> {
        self.s.qdd.iter().step_by(self.stride).copied().collect()
    }

    fn record(&self, v: &[f64]) -> Vec<f64> {
        v.iter()
            .step_by(self.stride)
            .skip(self.lead)
            .copied()
            .collect()
    }

    /// The state `model` starts from on this road; the Wk states are those of `wk` (zero when
    /// `None` or at rest). In the steady state it equals [`steady_state`] to rounding (a test),
    /// computed from the design-independent table the excitation holds for the Wk filter at
    /// 1 / dt (another filter falls back on [`steady_state`]'s own road: never on the paths
    /// the objective takes).
    pub fn initial(&self, model: &Model, wk: Option<&WkFilter>) -> Initial {
        match &self.steady {
            Some(t) => match wk {
                Some(f) if f.sections() != &t.wk => {
                    let c = Cosines {
                        dc: t.dc,
                        amplitude: t.p.iter().map(|p| p.norm()).collect(),
                        omega: t.w.clone(),
                        phase: t.p.iter().map(|p| p.arg()).collect(),
                    };
                    steady_state(model, &c, 0.0, Some(f), self.dt)
                }
                _ => t.initial(model, wk.is_some()),
            },
            None => {
                let (q0, qd0) = self.u(0);
                Initial {
                    x: [q0, q0, q0, qd0, qd0, qd0],
                    wk: [[0.0; 2]; 4],
                }
            }
        }
    }
}

/// The periodic steady state of the linear model at time `t` on the road q(t) = dc + sum_i A_i
/// cos(w_i t + phi_i), component by component from the frequency response
/// ([`Model::displacement_response`]): z = dc + sum Re(Z_i P_i), z' = sum Re(j w_i Z_i P_i), with
/// the phasor P_i = A_i e^{j (w_i t + phi_i)}. With `wk`, the Wk filter's section states for a
/// sampled input at step `dt`: the seat acceleration -w^2 Z3 P enters the first section, and a
/// Direct Form II transposed section driven by X z^k (z = e^{j w dt}) with response H has the
/// states s1 = (H - b0) X and s2 = (b2 - a2 H) X z^-1 before sample 0; its output H X drives
/// the next section.
pub fn steady_state(model: &Model, c: &Cosines, t: f64, wk: Option<&WkFilter>, dt: f64) -> Initial {
    let mut x = [c.dc, c.dc, c.dc, 0.0, 0.0, 0.0];
    let mut s = [[0.0; 2]; 4];
    for i in 0..c.amplitude.len() {
        let w = c.omega[i];
        let z = model.displacement_response(w);
        let p = Complex::from_polar(c.amplitude[i], w * t + c.phase[i]);
        let jw = Complex::new(0.0, w);
        for j in 0..3 {
            let zj = z[j] * p;
            x[j] += zj.re;
            x[j + 3] += (zj * jw).re;
        }
        if let Some(wk) = wk {
            let z_inv = Complex::from_polar(1.0, -w * dt);
            let mut input = z[2] * p * (-w * w);
            for (sec, st) in wk.sections().iter().zip(s.iter_mut()) {
                let out = sec.response_at(z_inv) * input;
                st[0] += (out - input * sec.b[0]).re;
                st[1] += ((input * sec.b[2] - out * sec.a[2]) * z_inv).re;
                input = out;
            }
        }
    }
    Initial { x, wk: s }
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
        // A model whose matrix the exponential refuses (not finite, norm above 2^64) gets a
        // discretisation of NaNs: every step is then NaN, and the objective reports the
        // evaluation as not finite (an infinite objective, infeasible) instead of a number.
        let e = expm(&m).unwrap_or_else(|_| SMatrix::<f64, 10, 10>::repeat(f64::NAN));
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

/// Time histories of one simulation, sampled at every step of the grid, lead-in included
/// (sample `lead` is the record's t = 0).
#[derive(Debug, Clone, Default)]
pub struct Response {
    /// Step (s).
    pub dt: f64,
    /// Samples of the lead-in before the record.
    pub lead: usize,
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

/// Simulates `model` on the road from the start the excitation says ([`Excitation::initial`]),
/// recording every sample.
///
/// `integrator` must be `Auto` or `Rk4` when a non-linear effect is on (the config layer checks
/// it); RK4 steps need an [`Excitation`] with mid-points.
pub fn simulate(model: &Model, ex: &Excitation, integrator: Integrator) -> Response {
    let n = ex.steps();
    let mut r = Response {
        dt: ex.dt(),
        lead: ex.lead(),
        z1: Vec::with_capacity(n + 1),
        z2: Vec::with_capacity(n + 1),
        z3: Vec::with_capacity(n + 1),
        seat_acc: Vec::with_capacity(n + 1),
        tyre_deflection: Vec::with_capacity(n + 1),
        suspension_travel: Vec::with_capacity(n + 1),
        rk4_steps: 0,
    };
    let disc = (integrator != Integrator::Rk4).then(|| Discrete::new(model, ex.dt()));
    let x0 = ex.initial(model, None).x;
    r.rk4_steps = step(model, ex, integrator, disc.as_ref(), &x0, |x, q| {
        r.z1.push(x[0]);
        r.z2.push(x[1]);
        r.z3.push(x[2]);
        r.seat_acc.push(model.seat_accel(x));
        r.tyre_deflection.push(q - x[0]);
        r.suspension_travel.push(x[1] - x[0]);
    });
    r
}

/// The one stepping loop behind every time-domain result: from the state `x0` at sample 0,
/// calls `visit(state, q)` for the initial state and after every step (lead-in included), and
/// returns the number of RK4 steps. `disc` is the exact discretisation for `ex.dt()` (needed
/// unless `integrator` is `Rk4`; built here if `None`), so a caller evaluating several
/// scenarios with one step size builds it once.
pub fn step(
    model: &Model,
    ex: &Excitation,
    integrator: Integrator,
    disc: Option<&Discrete>,
    x0: &State,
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
    let q0 = ex.u(0).0;
    let mut x: State = *x0;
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
    use crate::physics::model::{Nonlinear, Params};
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

    /// The analytic steady state of every state, and of the Wk-weighted seat acceleration
    /// (through the digital filter's frequency response), at road time `t`.
    fn analytic(m: &Model, c: &Cosines, wk: &WkFilter, t: f64) -> ([f64; 6], f64) {
        let x = steady_state(m, c, t, None, 1.0).x;
        let mut aw = 0.0;
        for i in 0..c.amplitude.len() {
            let w = c.omega[i];
            let p = Complex::from_polar(c.amplitude[i], w * t + c.phase[i]);
            let acc = m.displacement_response(w)[2] * p * (-w * w);
            aw += (wk.response(w / (2.0 * PI)) * acc).re;
        }
        (x, aw)
    }

    /// Errors of the simulated response against the analytic steady state: the largest
    /// |difference| of the displacements (m), the velocities (m/s) and a_w (m/s^2), and the
    /// largest |value| of each, over every `every`-th sample of the whole record.
    fn steady_state_errors(
        m: &Model,
        road: &Road,
        dt: f64,
        lead: usize,
        n: usize,
        start: Start,
        every: usize,
    ) -> ([f64; 3], [f64; 3]) {
        let ex = Excitation::with_start(road, dt, lead, n, false, start);
        let wk = WkFilter::new(1.0 / dt);
        let r = simulate(m, &ex, Integrator::Exact);
        let init = ex.initial(m, Some(&wk));
        let aw = wk.apply_from(&r.seat_acc, &init.wk);
        let c = road.cosines().expect("a sum of cosines");
        let (mut err, mut scale) = ([0.0_f64; 3], [0.0_f64; 3]);
        let mut x = [0.0; 6];
        for k in (lead..=lead + n).step_by(every) {
            let t = (k as f64 - lead as f64) * dt;
            let (want, aw_want) = analytic(m, &c, &wk, t);
            x[0] = r.z1[k];
            x[1] = r.z2[k];
            x[2] = r.z3[k];
            // The response keeps no velocities: z3'' ties the seat's, and the displacements
            // cover the rest; compare the displacements and a_w.
            for i in 0..3 {
                err[0] = err[0].max((x[i] - want[i]).abs());
                scale[0] = scale[0].max(want[i].abs());
            }
            let acc = r.seat_acc[k];
            let acc_want = (m.p.kse * (want[1] - want[2]) + m.p.cse * (want[4] - want[5])) / m.p.mp;
            err[1] = err[1].max((acc - acc_want).abs());
            scale[1] = scale[1].max(acc_want.abs());
            err[2] = err[2].max((aw[k] - aw_want).abs());
            scale[2] = scale[2].max(aw_want.abs());
        }
        (err, scale)
    }

    fn test_roads() -> Vec<(&'static str, Road)> {
        use crate::physics::road::{Iso8608Road, RoadClass};
        vec![
            ("sine 1.5 Hz", Road::sine_omega(0.05, 2.0 * PI * 1.5)),
            (
                "class E, 50 km/h, 0.01-2 cycles/m, 300 cosines",
                Road::Iso8608 {
                    road: Arc::new(Iso8608Road::new(RoadClass::E, 1, 0.01, 2.0, 300)),
                    speed: 50.0 / 3.6,
                },
            ),
        ]
    }

    /// From the steady-state start the response is the superposition of the analytic
    /// steady-state responses of the road's cosines over the whole record (the Wk-weighted
    /// seat acceleration too): no start transient. What is left is the exact discretisation's
    /// truncation error on a smooth input, O((w dt)^2): below 1e-9 m on the displacements and
    /// 1e-7 of the peak on the accelerations at dt = 5e-6, falling four-fold when dt halves.
    /// From rest the same comparison is off by centimetres. Passive and skyhook dampers.
    #[test]
    fn steady_state_start_equals_the_analytic_steady_state() {
        for damper in [
            crate::physics::model::Damper::Passive,
            crate::physics::model::Damper::Skyhook,
        ] {
            let mut p = Params::seed();
            p.damper = damper;
            let m = Model::new(p, Nonlinear::off());
            for (name, road) in test_roads() {
                let run = |dt: f64, start| {
                    steady_state_errors(&m, &road, dt, 0, steps(3.0, dt), start, 7)
                };
                let (err, scale) = run(5e-6, Start::SteadyState);
                assert!(
                    err[0] < 1e-9,
                    "{damper:?} {name}: displacement error {} m",
                    err[0]
                );
                assert!(
                    err[1] < 1e-7 * scale[1],
                    "{damper:?} {name}: seat acc {err:?}"
                );
                assert!(err[2] < 1e-7 * scale[2], "{damper:?} {name}: a_w {err:?}");
                let (coarse, _) = run(1e-5, Start::SteadyState);
                let ratio = coarse[0] / err[0];
                assert!(
                    (3.5..4.5).contains(&ratio),
                    "{damper:?} {name}: dt^2 ratio {ratio}"
                );
                let (rest, _) = run(5e-6, Start::Rest);
                assert!(rest[0] > 1e-3, "{damper:?} {name}: rest start {rest:?}");
            }
        }
    }

    /// The excitation's table-driven steady state is [`steady_state`] to rounding, bodies and
    /// Wk sections, at the first sample of a grid with a lead-in; and it is cheap (timed here
    /// only to report, never asserted).
    #[test]
    fn the_tabled_steady_state_is_the_direct_one() {
        use crate::physics::road::{Iso8608Road, RoadClass};
        let road = Road::Iso8608 {
            road: Arc::new(Iso8608Road::new(RoadClass::E, 4, 0.01, 10.0, 1000)),
            speed: 100.0 / 3.6,
        };
        let (dt, lead) = (1e-4, 1234);
        let ex = Excitation::with_start(&road, dt, lead, 10, false, Start::SteadyState);
        let wk = WkFilter::new(1.0 / dt);
        let c = road.cosines().expect("cosines");
        for damper in [
            crate::physics::model::Damper::Passive,
            crate::physics::model::Damper::Hybrid,
        ] {
            let mut p = Params::seed();
            (p.damper, p.c_sky) = (damper, 700.0);
            let m = Model::new(p, Nonlinear::off());
            let t = std::time::Instant::now();
            let got = ex.initial(&m, Some(&wk));
            eprintln!("tabled steady state of 1000 cosines: {:?}", t.elapsed());
            let want = steady_state(&m, &c, -(lead as f64) * dt, Some(&wk), dt);
            let close = |a: f64, b: f64, scale: f64| (a - b).abs() <= 1e-11 * scale;
            let xs = want.x.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
            for i in 0..6 {
                assert!(
                    close(got.x[i], want.x[i], xs),
                    "{damper:?} x[{i}]: {got:?} {want:?}"
                );
            }
            let ws = want
                .wk
                .iter()
                .flatten()
                .fold(0.0_f64, |m, v| m.max(v.abs()));
            for (a, b) in got.wk.iter().flatten().zip(want.wk.iter().flatten()) {
                assert!(close(*a, *b, ws), "{damper:?} wk: {got:?} {want:?}");
            }
            // Another filter than the table's falls back on the direct computation.
            let other = WkFilter::new(0.5 / dt);
            let direct = steady_state(&m, &c, -(lead as f64) * dt, Some(&other), dt);
            let fallback = ex.initial(&m, Some(&other));
            for (a, b) in fallback.wk.iter().flatten().zip(direct.wk.iter().flatten()) {
                assert!(
                    close(*a, *b, ws),
                    "{damper:?} fallback: {fallback:?} {direct:?}"
                );
            }
            assert_eq!(ex.initial(&m, None).wk, [[0.0; 2]; 4]);
        }
    }

    /// A lead-in is simulated before the record's t = 0 on the same road: from rest with a
    /// 12 s lead-in the start transient has decayed (by e^-12 at the slowest mode's rate and
    /// more) and the record matches the steady state; from the steady state a lead-in changes
    /// nothing but the truncation error.
    #[test]
    fn a_lead_in_absorbs_the_start_transient_before_the_record() {
        let m = paper_model();
        let decay = slowest_decay(&m);
        for (name, road) in test_roads() {
            let dt = 1e-4;
            let lead = steps(12.0 / decay, dt);
            let (err, scale) =
                steady_state_errors(&m, &road, dt, lead, steps(3.0, dt), Start::Rest, 3);
            assert!(
                err[0] < 1e-5 * scale[0],
                "{name}: rest + lead-in {err:?} of {scale:?}"
            );
            let (err, _) =
                steady_state_errors(&m, &road, dt, lead, steps(3.0, dt), Start::SteadyState, 3);
            assert!(err[0] < 1e-7, "{name}: steady state + lead-in {err:?}");
            let ex = Excitation::with_start(&road, dt, lead, steps(3.0, dt), false, Start::Rest);
            assert_eq!(
                (ex.lead(), ex.record_steps(), ex.steps()),
                (lead, steps(3.0, dt), lead + steps(3.0, dt))
            );
            assert_eq!(ex.q().len(), ex.record_steps() + 1);
            let (q0, want) = (ex.q()[0], road.eval(0.0)[0]);
            assert!((q0 - want).abs() < 1e-12, "{name}: q(0) {q0} vs {want}");
        }
    }

    /// A measured profile has no samples before its first point: its lead-in is the profile's
    /// first stretch and the record starts V x lead-in metres in.
    #[test]
    fn a_profile_lead_in_is_the_profile_s_first_stretch() {
        use crate::physics::road::ProfileRoad;
        let x: Vec<f64> = (0..=400).map(|i| i as f64 * 0.25).collect();
        let y: Vec<f64> = x.iter().map(|v| 0.01 * (0.7 * v).sin()).collect();
        let road = Road::Profile {
            road: Arc::new(ProfileRoad::from_points(x, y).expect("profile")),
            speed: 10.0,
        };
        let dt = 1e-3;
        let ex = Excitation::with_start(&road, dt, 500, 1000, false, Start::Rest);
        assert_eq!(ex.q()[0], road.eval(0.5)[0]);
        assert_eq!(ex.u(0).0, road.eval(0.0)[0]);
        let x0 = ex.initial(&paper_model(), None).x;
        assert_eq!(x0[0], road.eval(0.0)[0]);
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
