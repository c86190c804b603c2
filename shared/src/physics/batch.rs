//! Batched time-domain evaluation: several designs stepped together over one sampled road.
//!
//! The GA scores a whole population on the same scenarios, so the road samples, the Wk filter
//! and the grid are shared and only the design differs. This module steps [`LANES`] designs at
//! once with every per-design quantity (state, Phi, G0, G1, Wk filter state, running sums) laid
//! out as `[f64; LANES]`, so that each arithmetic operation of the scalar loop becomes one
//! SIMD instruction across the designs, and the lanes are independent chains that hide each
//! other's latency.
//!
//! **Bit-identical to one design at a time.** Each lane performs, operation for operation and
//! in the same order, the arithmetic of [`crate::physics::integrate::step`] with
//! [`crate::physics::metrics::Streaming`]: the same Phi x + G0 u0 + G1 u1 sums, the same Wk sections, the
//! same running sums. Rust never contracts a multiply and an add into an FMA, and `+ - * /` and
//! `sqrt` are correctly rounded on every SIMD width, so a lane's result does not depend on the
//! instruction set, on its lane, on the other designs of its batch, or on the thread it ran on
//! (tests check all four).
//!
//! **Non-linear episodes keep their exact handling.** With a non-linear effect switched on and
//! the `auto` integrator, the engagement test of [`crate::physics::model::Model::nonlinear_engaged`] is
//! evaluated on every lane at the end of every step (and at its start after a step where a lane
//! took RK4: an exact step's end test already cleared the next start); when a lane is engaged,
//! RK4 of the full non-linear equations is taken on every lane at once (the one
//! `DerivativeCoefficients::derivative` of [`crate::physics::model::Model::derivative`], per lane) and
//! kept on the engaged lanes, exactly the step the one-design loop takes, while the other lanes
//! keep their exact step. With `rk4` everywhere each design runs the scalar loop.
//!
//! **Instruction set.** The kernel is compiled three times (baseline x86-64 SSE2, AVX2, AVX-512F)
//! and the widest the CPU supports is chosen at run time; [`Isa`] lets a benchmark or a test
//! pick one.

use crate::physics::integrate::{is_free, step, Discrete, Excitation, Initial, Integrator};
use crate::physics::metrics::{Metrics, Streaming, StreamingLanes};
use crate::physics::model::{DerivativeCoefficients, Model, State};
use crate::physics::simd::{self, F64s, Kernel, Mask};
use crate::physics::wk::WkFilter;

/// The most designs stepped together: a full batch. Sixteen f64 lanes are two AVX-512
/// registers per quantity (four AVX2, eight SSE2), whose independent dependency chains overlap
/// each other's latency: measured per design, 16 lanes beat 8 by 14% (linear) to 22% (with
/// lift-off) and 32 lanes lose again to register spills. A shorter batch (the remainder of a
/// generation, a small island) runs the narrowest kernel of [`TIERS`] that holds it instead of
/// padding a wide one.
pub const LANES: usize = 16;

/// The lane count of the kernel that serves batches of 5 to 8 designs.
pub const HALF: usize = 8;

/// The lane counts the kernel is built for; a batch of n designs runs the smallest that holds
/// it ([`lanes_for`]). A lane's arithmetic does not depend on how many lanes run beside it, so
/// the tier decides the time only, never a bit. Measured on the paper objective with lift-off
/// (AVX2, one thread, the GA's own batches of `ridega run --config configs/paper.toml`): a batch
/// cost 0.21, 0.28, 0.32, 0.54, 0.76 and 1 times a full one for 1, 2, 4, 8, 12 and 16 lanes;
/// with only the 8- and 16-lane kernels, a batch of 1 to 8 designs cost 0.55 and one of 9 to 15 a
/// full one.
pub const TIERS: [usize; 6] = [1, 2, 4, HALF, 12, LANES];

/// The time of a batch on each kernel of [`TIERS`], as a fraction of a full batch's: the
/// measurement quoted there. It plans the work ([`chunk_sizes`]) and decides no bit.
pub const TIER_COST: [f64; 6] = [0.21, 0.28, 0.32, 0.54, 0.76, 1.0];

/// The lane count of the kernel that runs a batch of `n` designs (1 to [`LANES`]).
pub fn lanes_for(n: usize) -> usize {
    TIERS.iter().copied().find(|&l| l >= n).unwrap_or(LANES)
}

/// The cost of a batch of `n` designs (1 to [`LANES`]) in full batches ([`TIER_COST`]).
pub fn batch_cost(n: usize) -> f64 {
    TIERS
        .iter()
        .position(|&l| l >= n)
        .map_or(1.0, |i| TIER_COST[i])
}

/// The sizes of the batches that run `n` designs in the least kernel time by [`TIER_COST`]
/// (largest first; they sum to `n`): 52 designs run as 16 + 12 + 12 + 12 (3.28 full batches)
/// rather than 16 + 16 + 16 + 4 (3.32). Ties go to fewer batches. A dynamic programme over
/// `n`, O(16 n); speed only, never a bit.
pub fn chunk_sizes(n: usize) -> Vec<usize> {
    // best[m] = (cost, batches) of m designs, and the size of the batch that ends it.
    let mut best: Vec<(f64, usize)> = vec![(0.0, 0); n + 1];
    let mut last = vec![0usize; n + 1];
    for m in 1..=n {
        let mut b = (f64::INFINITY, usize::MAX);
        for k in 1..=LANES.min(m) {
            let (c, count) = best[m - k];
            let cand = (c + batch_cost(k), count + 1);
            // Costs are sums of a few two-digit constants: compare them with a tolerance.
            if cand.0 < b.0 - 1e-9 || ((cand.0 - b.0).abs() <= 1e-9 && cand.1 < b.1) {
                b = cand;
                last[m] = k;
            }
        }
        best[m] = b;
    }
    let mut out = Vec::new();
    let mut m = n;
    while m > 0 {
        out.push(last[m]);
        m -= last[m];
    }
    out.sort_unstable_by(|a, b| b.cmp(a));
    out
}

pub use crate::physics::simd::Isa;

/// One time-domain scenario of a batch: its sampled road, Wk filter and the trapezoid integral
/// of |q''| (the denominator of eq. 5).
#[derive(Debug, Clone, Copy)]
pub struct Scenario<'a> {
    /// The sampled road.
    pub ex: &'a Excitation,
    /// The Wk filter for 1 / dt.
    pub wk: &'a WkFilter,
    /// Trapezoid integral of |q''| over the grid.
    pub road_trapz: f64,
}

/// The streamed metrics of one design on one scenario, one design at a time: the reference the
/// batch reproduces bit for bit. `disc` is the exact discretisation of `model` for the
/// scenario's step (`None` for `rk4`).
pub fn metrics_one(
    model: &Model,
    sc: &Scenario<'_>,
    integrator: Integrator,
    disc: Option<&Discrete>,
) -> Metrics {
    let init = sc.ex.initial(model, Some(sc.wk));
    let mut acc = Streaming::for_record(sc.wk, sc.ex.dt(), sc.ex.record_steps() + 1)
        .starting(sc.ex.lead(), &init.wk);
    step(model, sc.ex, integrator, disc, &init.x, |x, q| {
        acc.push(model.seat_accel(x), q - x[0], x[1] - x[0]);
    });
    acc.finish(sc.road_trapz)
}

/// The streamed metrics of up to [`LANES`] designs on one scenario, with the widest instruction
/// set of this CPU. `discs[i]` is the exact discretisation of `models[i]` for the scenario's
/// step; both slices have the same length, 1 to [`LANES`]. Returns one [`Metrics`] per design,
/// bit-identical to [`metrics_one`].
pub fn metrics(
    models: &[Model],
    discs: &[&Discrete],
    sc: &Scenario<'_>,
    integrator: Integrator,
) -> Vec<Metrics> {
    metrics_with(Isa::best(), models, discs, sc, integrator)
}

/// [`metrics`] with a chosen instruction set; one the CPU lacks falls back to the widest it has.
pub fn metrics_with(
    isa: Isa,
    models: &[Model],
    discs: &[&Discrete],
    sc: &Scenario<'_>,
    integrator: Integrator,
) -> Vec<Metrics> {
    assert!(
        !models.is_empty() && models.len() <= LANES && discs.len() == models.len(),
        "batch::metrics: {} models and {} discretisations (1 to {LANES} of each expected)",
        models.len(),
        discs.len()
    );
    let shared_nl = models.iter().all(|m| m.nl == models[0].nl);
    if integrator == Integrator::Rk4 || !shared_nl {
        return models
            .iter()
            .zip(discs)
            .map(|(m, d)| metrics_one(m, sc, integrator, Some(d)))
            .collect();
    }
    let isa = if isa.supported() { isa } else { Isa::best() };
    match lanes_for(models.len()) {
        1 => run::<1>(isa, models, discs, sc, integrator),
        2 => run::<2>(isa, models, discs, sc, integrator),
        4 => run::<4>(isa, models, discs, sc, integrator),
        HALF => run::<HALF>(isa, models, discs, sc, integrator),
        12 => run::<12>(isa, models, discs, sc, integrator),
        _ => run::<LANES>(isa, models, discs, sc, integrator),
    }
}

fn run<const L: usize>(
    isa: Isa,
    models: &[Model],
    discs: &[&Discrete],
    sc: &Scenario<'_>,
    integrator: Integrator,
) -> Vec<Metrics> {
    let lanes = Lanes::<L>::new(models, discs);
    let inits: Vec<Initial> = models
        .iter()
        .map(|m| sc.ex.initial(m, Some(sc.wk)))
        .collect();
    let acc = simd::dispatch(
        isa,
        Step {
            lanes: &lanes,
            inits: &inits,
            sc,
            integrator,
        },
    );
    (0..models.len())
        .map(|l| acc.finish(l, sc.road_trapz))
        .collect()
}

/// One batch's stepping loop as a [`Kernel`], so [`simd::dispatch`] compiles it per
/// instruction set.
struct Step<'l, 'm, 'i, 's, 'a, const L: usize> {
    lanes: &'l Lanes<'m, L>,
    inits: &'i [Initial],
    sc: &'s Scenario<'a>,
    integrator: Integrator,
}

impl<'a, const L: usize> Kernel for Step<'_, '_, '_, '_, 'a, L> {
    type Output = StreamingLanes<'a, L>;

    #[inline(always)]
    fn run(self) -> StreamingLanes<'a, L> {
        kernel(self.lanes, self.inits, self.sc, self.integrator)
    }
}

/// The per-design data of a batch, lane-major. Lanes past the last design repeat design 0 and
/// are never read back.
struct Lanes<'m, const L: usize> {
    models: Vec<&'m Model>,
    phi: [[F64s<L>; 6]; 6],
    g0: [[F64s<L>; 2]; 6],
    g1: [[F64s<L>; 2]; 6],
    kse: F64s<L>,
    cse: F64s<L>,
    inv_mp: F64s<L>,
    kt: F64s<L>,
    ct: F64s<L>,
    static_load: F64s<L>,
    c_sky: F64s<L>,
    /// The rest of the derivative's constants, for the lane-wise RK4 of non-linear episodes.
    ksp: F64s<L>,
    c_pas: F64s<L>,
    mu: F64s<L>,
    ms: F64s<L>,
    mp: F64s<L>,
}

impl<'m, const L: usize> Lanes<'m, L> {
    fn new(models: &'m [Model], discs: &[&Discrete]) -> Lanes<'m, L> {
        let z = F64s::splat(0.0);
        let mut b = Lanes {
            models: (0..L)
                .map(|l| &models[if l < models.len() { l } else { 0 }])
                .collect(),
            phi: [[z; 6]; 6],
            g0: [[z; 2]; 6],
            g1: [[z; 2]; 6],
            kse: z,
            cse: z,
            inv_mp: z,
            kt: z,
            ct: z,
            static_load: z,
            c_sky: z,
            ksp: z,
            c_pas: z,
            mu: z,
            ms: z,
            mp: z,
        };
        for l in 0..L {
            let i = if l < models.len() { l } else { 0 };
            let (m, d) = (&models[i], discs[i]);
            for r in 0..6 {
                for c in 0..6 {
                    b.phi[r][c].0[l] = d.phi[r][c];
                }
                for j in 0..2 {
                    b.g0[r][j].0[l] = d.g0[r][j];
                    b.g1[r][j].0[l] = d.g1[r][j];
                }
            }
            b.kse.0[l] = m.p.kse;
            b.cse.0[l] = m.p.cse;
            b.inv_mp.0[l] = m.p.mp.recip();
            b.kt.0[l] = m.p.kt;
            b.ct.0[l] = m.p.ct;
            b.static_load.0[l] = m.p.static_tyre_load();
            let dc = m.derivative_coefficients();
            b.c_sky.0[l] = dc.c_sky;
            b.ksp.0[l] = dc.ksp;
            b.c_pas.0[l] = dc.c_pas;
            b.mu.0[l] = dc.mu;
            b.ms.0[l] = dc.ms;
            b.mp.0[l] = dc.mp;
        }
        b
    }

    /// [`Discrete::step`] on every lane, the same sums in the same order.
    #[inline(always)]
    fn step(&self, x: &[F64s<L>; 6], u0: (f64, f64), u1: (f64, f64), out: &mut [F64s<L>; 6]) {
        // Plain loops: `std::array::from_fn` is not inlined into the target-feature kernels.
        for (r, o) in out.iter_mut().enumerate() {
            let (g0, g1, phi) = (&self.g0[r], &self.g1[r], &self.phi[r]);
            let mut s = g0[0] * u0.0 + g0[1] * u0.1;
            s += g1[0] * u1.0 + g1[1] * u1.1;
            for (p, xc) in phi.iter().zip(x) {
                s += *p * *xc;
            }
            *o = s;
        }
    }

    /// [`Discrete::step_free`] on every lane: the step under zero road input.
    #[inline(always)]
    fn step_free(&self, x: &[F64s<L>; 6], out: &mut [F64s<L>; 6]) {
        for (o, phi) in out.iter_mut().zip(&self.phi) {
            let mut s = phi[0] * x[0];
            for (p, xc) in phi.iter().zip(x).skip(1) {
                s += *p * *xc;
            }
            *o = s;
        }
    }

    /// [`Model::nonlinear_engaged`] on every lane (every lane has the same switches).
    #[inline(always)]
    fn engaged(&self, x: &[F64s<L>; 6], q: f64, qd: f64) -> Mask<L> {
        let nl = &self.models[0].nl;
        let mut e = Mask::none();
        if nl.tyre_liftoff {
            let ft = self.kt * (q - x[0]) + self.ct * (qd - x[3]);
            e = e.or((self.static_load + ft).lt(F64s::splat(0.0)));
        }
        if nl.bump_stop {
            e = e.or((x[0] - x[1]).abs().gt(F64s::splat(nl.bump_stop_travel)));
        }
        if nl.actuator_saturation {
            e = e.or((self.c_sky * x[4])
                .abs()
                .gt(F64s::splat(nl.actuator_max_force)));
        }
        e
    }

    /// [`Model::derivative`] on every lane: the same function of each lane's constants,
    /// written per lane so that the compiler vectorises the loop over the lanes.
    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // one index over several lane arrays vectorises
    fn derivative(&self, x: &[F64s<L>; 6], q: f64, qd: f64, out: &mut [F64s<L>; 6]) {
        let nl = &self.models[0].nl;
        for l in 0..L {
            let c = DerivativeCoefficients {
                kt: self.kt.0[l],
                ct: self.ct.0[l],
                static_load: self.static_load.0[l],
                ksp: self.ksp.0[l],
                c_pas: self.c_pas.0[l],
                c_sky: self.c_sky.0[l],
                kse: self.kse.0[l],
                cse: self.cse.0[l],
                mu: self.mu.0[l],
                ms: self.ms.0[l],
                mp: self.mp.0[l],
            };
            let d = c.derivative(nl, &lane_state(x, l), q, qd);
            for i in 0..6 {
                out[i].0[l] = d[i];
            }
        }
    }

    /// [`crate::physics::integrate::rk4_step`] on every lane, the same stages in the same order.
    #[inline(always)]
    fn rk4(
        &self,
        x: &[F64s<L>; 6],
        dt: f64,
        (u0, uh, u1): ((f64, f64), (f64, f64), (f64, f64)),
        out: &mut [F64s<L>; 6],
    ) {
        let z = [F64s::splat(0.0); 6];
        let (mut k1, mut k2, mut k3, mut k4, mut xt) = (z, z, z, z, z);
        let add = |k: &[F64s<L>; 6], h: f64, xt: &mut [F64s<L>; 6]| {
            for i in 0..6 {
                xt[i] = x[i] + k[i] * h;
            }
        };
        self.derivative(x, u0.0, u0.1, &mut k1);
        add(&k1, dt / 2.0, &mut xt);
        self.derivative(&xt, uh.0, uh.1, &mut k2);
        add(&k2, dt / 2.0, &mut xt);
        self.derivative(&xt, uh.0, uh.1, &mut k3);
        add(&k3, dt, &mut xt);
        self.derivative(&xt, u1.0, u1.1, &mut k4);
        for i in 0..6 {
            out[i] = x[i] + (k1[i] + k2[i] * 2.0 + k3[i] * 2.0 + k4[i]) * (dt / 6.0);
        }
    }

    /// Pushes the sample of state `x` over road height `q` into the accumulator.
    #[inline(always)]
    fn visit(&self, acc: &mut StreamingLanes<'_, L>, x: &[F64s<L>; 6], q: f64) {
        // Model::seat_accel.
        let seat = (self.kse * (x[1] - x[2]) + self.cse * (x[4] - x[5])) * self.inv_mp;
        acc.push(seat, q - x[0], x[1] - x[0]);
    }
}

/// Lane `l` of a lane-wise state (a literal, not `std::array::from_fn`, which is not inlined
/// into the target-feature kernels).
#[inline(always)]
fn lane_state<const L: usize>(x: &[F64s<L>; 6], l: usize) -> State {
    [
        x[0].0[l], x[1].0[l], x[2].0[l], x[3].0[l], x[4].0[l], x[5].0[l],
    ]
}

/// The stepping loop of [`crate::physics::integrate::step`] on every lane, feeding the accumulator.
#[inline(always)]
fn kernel<'a, const L: usize>(
    lanes: &Lanes<'_, L>,
    inits: &[Initial],
    sc: &Scenario<'a>,
    integrator: Integrator,
) -> StreamingLanes<'a, L> {
    let ex = sc.ex;
    let dt = ex.dt();
    let wk_states: Vec<[[f64; 2]; 4]> = inits.iter().map(|i| i.wk).collect();
    let mut acc = StreamingLanes::for_record(sc.wk, dt, ex.record_steps() + 1)
        .starting(ex.lead(), &wk_states);
    let linear_only = integrator == Integrator::Exact || !lanes.models[0].nl.any();
    let mut start_clear = false;
    let q0 = ex.u(0).0;
    // Each lane starts from its design's initial state (lanes past the last design repeat
    // design 0, as in `Lanes::new`, and are never read back).
    let mut x0 = [F64s::splat(0.0); 6];
    for (i, xi) in x0.iter_mut().enumerate() {
        for l in 0..L {
            xi.0[l] = inits[if l < inits.len() { l } else { 0 }].x[i];
        }
    }
    // Two state buffers, the step writing one from the other and the references swapped after
    // it: the state is never copied (a copy of 6 x L lanes per step cost a memmove call).
    let mut bufs = [x0, [F64s::splat(0.0); 6]];
    let [b0, b1] = &mut bufs;
    let (mut x, mut next) = (b0, b1);
    let mut episode = [F64s::splat(0.0); 6];
    lanes.visit(&mut acc, x, q0);
    for k in 0..ex.steps() {
        let u0 = ex.u(k);
        let u1 = ex.u(k + 1);
        if is_free(u0, u1) {
            lanes.step_free(x, next);
        } else {
            lanes.step(x, u0, u1, next);
        }
        if !linear_only {
            // As in the scalar loop, a lane whose last step was exact is known clear at this
            // step's start; the start test runs only after a step where a lane took RK4 (and
            // gives "clear" again on the lanes that did not).
            let mut rk4 = lanes.engaged(next, u1.0, u1.1);
            if !start_clear {
                rk4 = rk4.or(lanes.engaged(x, u0.0, u0.1));
            }
            start_clear = !rk4.any();
            if !start_clear {
                // RK4 on every lane at once, kept on the lanes where an effect is engaged.
                lanes.rk4(x, dt, (u0, ex.u_mid(k), u1), &mut episode);
                for (l, &engaged) in rk4.0.iter().enumerate() {
                    if engaged {
                        for (ni, ei) in next.iter_mut().zip(&episode) {
                            ni.0[l] = ei.0[l];
                        }
                    }
                }
            }
        }
        lanes.visit(&mut acc, next, u1.0);
        std::mem::swap(&mut x, &mut next);
    }
    acc
}
