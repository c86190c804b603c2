//! CMA-ES in the unit cube `[0,1]^n`, after N. Hansen, "The CMA Evolution Strategy: A Tutorial"
//! (arXiv:1604.00772), with its default parameters, and the clipping of injected solutions of
//! N. Hansen, "Injecting External Solutions Into CMA-ES" (arXiv:1110.4181, 2011).
//!
//! # State
//!
//! The whole distribution is one flat `f64` array (so a checkpoint stores it and the wire sends
//! it as is): `[g, sigma, m(n), p_sigma(n), p_c(n), C(n*n, row-major)]`, of length
//! [`state_len`]`(n) = 2 + 3n + n^2`. `g` counts the updates done. Only `C` is held: its
//! eigendecomposition `C = B D^2 B^T` is recomputed (cyclic Jacobi, see below) wherever it is
//! needed, in [`update`] and in [`sample`].
//!
//! # Parameters (the tutorial's Table 1, positive weights only)
//!
//! For `n` variables and `lambda` points (`lambda >= 2`; the default and the least this module's
//! users accept is [`min_population`]`(n) = 4 + floor(3 ln n)`):
//!
//! * `mu = floor(lambda / 2)`, `w'_i = ln((lambda + 1) / 2) - ln i` for `i = 1..mu`,
//!   `w_i = w'_i / sum_j w'_j`;
//! * `mu_eff = (sum w_i)^2 / sum w_i^2 = 1 / sum w_i^2`;
//! * `c_sigma = (mu_eff + 2) / (n + mu_eff + 5)`;
//! * `d_sigma = 1 + 2 max(0, sqrt((mu_eff - 1) / (n + 1)) - 1) + c_sigma`;
//! * `c_c = (4 + mu_eff / n) / (n + 4 + 2 mu_eff / n)`;
//! * `c_1 = 2 / ((n + 1.3)^2 + mu_eff)`;
//! * `c_mu = min(1 - c_1, 2 (mu_eff - 2 + 1 / mu_eff) / ((n + 2)^2 + mu_eff))`
//!   (`alpha_mu = 2`);
//! * `c_m = 1`;
//! * `E||N(0,I)|| ~ sqrt(n) (1 - 1/(4n) + 1/(21 n^2))`.
//!
//! # One update ([`update`])
//!
//! With the points ranked best first, `y_i = (x_i - m) / sigma` for the `mu` best, each clipped
//! (scaled down) so that `||C^{-1/2} y_i|| <= sqrt(n) + 2n / (n + 2)` (Hansen 2011: a point that
//! did not come from the distribution, a migrant from another island or a sample clipped into
//! the cube, cannot throw the mean, the paths, sigma or `C` arbitrarily far), then
//!
//! * `<y>_w = sum w_i y_i`, `m <- m + c_m sigma <y>_w` (kept in the cube);
//! * `p_sigma <- (1 - c_sigma) p_sigma + sqrt(c_sigma (2 - c_sigma) mu_eff) C^{-1/2} <y>_w`;
//! * `h_sigma = [||p_sigma|| / sqrt(1 - (1 - c_sigma)^(2(g+1))) < (1.4 + 2/(n+1)) E||N(0,I)||]`;
//! * `p_c <- (1 - c_c) p_c + h_sigma sqrt(c_c (2 - c_c) mu_eff) <y>_w`;
//! * `C <- (1 + c_1 delta(h_sigma) - c_1 - c_mu sum w_j) C + c_1 p_c p_c^T
//!   + c_mu sum w_i y_i y_i^T`, `delta(h_sigma) = (1 - h_sigma) c_c (2 - c_c)`;
//! * `sigma <- sigma exp((c_sigma / d_sigma) (||p_sigma|| / E||N(0,I)|| - 1))`.
//!
//! Safeguards: `C` is kept exactly symmetric (the upper triangle is computed and mirrored), its
//! eigenvalues are floored at `1e-20`, sigma is held in `[1e-12, 1e3]`, and if anything turns
//! non-finite, `C` goes back to `I` and both paths to 0 (the mean is kept).
//!
//! # Determinism
//!
//! Everything is serial with a fixed order of summation (loops over indices in increasing
//! order), no hashing, no threads; the eigendecomposition is a hand-written cyclic Jacobi method
//! with a fixed sweep order, and the normal deviates are a hand-written Box–Muller transform of
//! the caller's RNG stream. So the same inputs give the same bits on any thread count with the
//! same binary (and the same platform `libm` for `ln`, `exp`, `sin`, `cos`, `sqrt`, `powf`).
//!
//! The sampling draws from the caller's `rng` only, serially: points in sample order, the
//! coordinates of a point's `z ~ N(0, I)` in coordinate order. A pair of uniforms
//! `u1 = 1 - U` (in `(0, 1]`, so `ln u1` is finite) and `u2 = U`, each `U = rng.random::<f64>()`
//! drawn in that order, gives the two deviates `sqrt(-2 ln u1) cos(2 pi u2)` and then
//! `sqrt(-2 ln u1) sin(2 pi u2)`; both are used, in that order, across coordinates, resamples
//! and points, and a spare left at the end of one [`sample`] call is dropped.

// Matrix code over row-major slices reads best with explicit indices.
#![allow(clippy::needless_range_loop)]

use crate::search::encoding::{Chromosome, Encoding};
use crate::search::params::{invalid, Common, GaError};
use crate::search::population::{Population, RngState};
use crate::search::stop::{self, StopReason};
use crate::search::strategy::Strategy;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Largest number of variables CMA-ES takes (the flat state's size is bounded by it).
pub const MAX_VARIABLES: usize = 16;

/// Eigenvalues of `C` are floored here.
const EIGEN_FLOOR: f64 = 1e-20;
/// Least step size.
const SIGMA_MIN: f64 = 1e-12;
/// Greatest step size.
const SIGMA_MAX: f64 = 1e3;
/// Resamples of a point with a coordinate outside the cube before it is clipped.
const RESAMPLES: usize = 10;
/// Upper bound on Jacobi sweeps (convergence takes well under 20 for n <= 16).
const MAX_SWEEPS: usize = 100;

/// Length of the flat state of n variables: `[g, sigma, mean(n), p_sigma(n), p_c(n), C(n*n row-major)]` = 2 + 3n + n^2.
pub fn state_len(n: usize) -> usize {
    2 + 3 * n + n * n
}

/// The smallest population CMA-ES accepts for n variables: 4 + floor(3 ln n) (Hansen's default lambda).
///
/// (4 for n <= 1.)
pub fn min_population(n: usize) -> usize {
    if n <= 1 {
        return 4;
    }
    4 + (3.0 * (n as f64).ln()).floor() as usize
}

/// A fresh state: mean = `mean` (unit coords, len n), sigma = sigma0, C = I, paths 0, g = 0.
///
/// `sigma0` is taken as given (it is not clamped: [`well_formed`] tells whether it is usable);
/// the first [`update`] brings sigma into `[1e-12, 1e3]`.
pub fn init(mean: &[f64], sigma0: f64) -> Vec<f64> {
    let n = mean.len();
    let mut s = vec![0.0; state_len(n)];
    s[1] = sigma0;
    s[2..2 + n].copy_from_slice(mean);
    let c0 = 2 + 3 * n;
    for i in 0..n {
        s[c0 + i * n + i] = 1.0;
    }
    s
}

/// n of a state (solves state_len(n) == len), None when len fits no n.
///
/// Only `1..=MAX_VARIABLES` are considered: any other length is `None`.
pub fn variables(len: usize) -> Option<usize> {
    (1..=MAX_VARIABLES).find(|&n| state_len(n) == len)
}

/// Whether a flat state is well formed for n variables (length, all finite, sigma > 0, diagonal of C > 0): used to validate checkpoints/wire.
///
/// Also `1 <= n <= MAX_VARIABLES` and the update count `g >= 0`.
pub fn well_formed(state: &[f64], n: usize) -> bool {
    if n == 0 || n > MAX_VARIABLES || state.len() != state_len(n) {
        return false;
    }
    if !state.iter().all(|v| v.is_finite()) {
        return false;
    }
    if state[0] < 0.0 || state[1] <= 0.0 {
        return false;
    }
    let c0 = 2 + 3 * n;
    (0..n).all(|i| state[c0 + i * n + i] > 0.0)
}

/// The strategy parameters of n variables and lambda points (see the module doc).
struct Params {
    /// Recombination weights of the mu best, summing to 1.
    w: Vec<f64>,
    mu_eff: f64,
    c_sigma: f64,
    d_sigma: f64,
    c_c: f64,
    c_1: f64,
    c_mu: f64,
    /// E||N(0,I)||.
    chi_n: f64,
}

impl Params {
    fn new(n: usize, lambda: usize) -> Params {
        let nf = n as f64;
        let mu = (lambda / 2).max(1);
        let half = (lambda as f64 + 1.0) / 2.0;
        let raw: Vec<f64> = (1..=mu).map(|i| half.ln() - (i as f64).ln()).collect();
        let mut total = 0.0;
        for &v in &raw {
            total += v;
        }
        let w: Vec<f64> = raw.iter().map(|&v| v / total).collect();
        let mut sq = 0.0;
        for &v in &w {
            sq += v * v;
        }
        let mu_eff = 1.0 / sq;
        let c_sigma = (mu_eff + 2.0) / (nf + mu_eff + 5.0);
        let d_sigma = 1.0 + 2.0 * (((mu_eff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + c_sigma;
        let c_c = (4.0 + mu_eff / nf) / (nf + 4.0 + 2.0 * mu_eff / nf);
        let alpha_cov = 2.0;
        let c_1 = alpha_cov / ((nf + 1.3) * (nf + 1.3) + mu_eff);
        let c_mu = (1.0 - c_1).min(
            alpha_cov * (mu_eff - 2.0 + 1.0 / mu_eff)
                / ((nf + 2.0) * (nf + 2.0) + alpha_cov * mu_eff / 2.0),
        );
        let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));
        Params {
            w,
            mu_eff,
            c_sigma,
            d_sigma,
            c_c,
            c_1,
            c_mu,
            chi_n,
        }
    }
}

/// Eigendecomposition of the symmetric n x n row-major matrix `a` by the cyclic Jacobi method:
/// returns the eigenvalues `d` (unsorted, raw) and `B` (row-major, column k the eigenvector of
/// `d[k]`), `a = B diag(d) B^T`. Only the upper triangle of `a` is read. Sweeps visit (p, q),
/// p < q, in row order; an off-diagonal element negligible against both its diagonal elements
/// (by 100 |a_pq| in floating point) is set to zero, and the sweeps stop when the off-diagonal
/// part is zero (or after `MAX_SWEEPS`).
fn jacobi(a_in: &[f64], n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut a = vec![0.0; n * n];
    for i in 0..n {
        for j in i..n {
            a[i * n + j] = a_in[i * n + j];
            a[j * n + i] = a_in[i * n + j];
        }
    }
    let mut v = vec![0.0; n * n];
    for i in 0..n {
        v[i * n + i] = 1.0;
    }
    for _ in 0..MAX_SWEEPS {
        let mut off = 0.0;
        for p in 0..n {
            for q in p + 1..n {
                off += a[p * n + q] * a[p * n + q];
            }
        }
        if off == 0.0 || !off.is_finite() {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[p * n + q];
                if apq == 0.0 {
                    continue;
                }
                let app = a[p * n + p];
                let aqq = a[q * n + q];
                let g = 100.0 * apq.abs();
                if app.abs() + g == app.abs() && aqq.abs() + g == aqq.abs() {
                    a[p * n + q] = 0.0;
                    a[q * n + p] = 0.0;
                    continue;
                }
                let theta = (aqq - app) / (2.0 * apq);
                let t = if theta.abs() > 1e150 {
                    0.5 / theta
                } else {
                    let t = 1.0 / (theta.abs() + (theta * theta + 1.0).sqrt());
                    if theta < 0.0 {
                        -t
                    } else {
                        t
                    }
                };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                a[p * n + p] = app - t * apq;
                a[q * n + q] = aqq + t * apq;
                a[p * n + q] = 0.0;
                a[q * n + p] = 0.0;
                for r in 0..n {
                    if r == p || r == q {
                        continue;
                    }
                    let arp = a[r * n + p];
                    let arq = a[r * n + q];
                    let nrp = c * arp - s * arq;
                    let nrq = s * arp + c * arq;
                    a[r * n + p] = nrp;
                    a[p * n + r] = nrp;
                    a[r * n + q] = nrq;
                    a[q * n + r] = nrq;
                }
                for k in 0..n {
                    let vkp = v[k * n + p];
                    let vkq = v[k * n + q];
                    v[k * n + p] = c * vkp - s * vkq;
                    v[k * n + q] = s * vkp + c * vkq;
                }
            }
        }
    }
    let d = (0..n).map(|i| a[i * n + i]).collect();
    (d, v)
}

/// `B diag(d) B^T`, exactly symmetric (upper triangle computed, then mirrored).
fn compose(b: &[f64], d: &[f64], n: usize) -> Vec<f64> {
    let mut c = vec![0.0; n * n];
    for i in 0..n {
        for j in i..n {
            let mut s = 0.0;
            for k in 0..n {
                s += b[i * n + k] * d[k] * b[j * n + k];
            }
            c[i * n + j] = s;
            c[j * n + i] = s;
        }
    }
    c
}

/// `B diag(scale) B^T v`.
fn apply(b: &[f64], scale: &[f64], v: &[f64], n: usize) -> Vec<f64> {
    let mut t = vec![0.0; n];
    for k in 0..n {
        let mut s = 0.0;
        for i in 0..n {
            s += b[i * n + k] * v[i];
        }
        t[k] = s * scale[k];
    }
    let mut out = vec![0.0; n];
    for i in 0..n {
        let mut s = 0.0;
        for k in 0..n {
            s += b[i * n + k] * t[k];
        }
        out[i] = s;
    }
    out
}

fn norm(v: &[f64]) -> f64 {
    let mut s = 0.0;
    for &x in v {
        s += x * x;
    }
    s.sqrt()
}

/// The n of a state, or a panic naming the bad length.
fn dimension(len: usize) -> usize {
    match variables(len) {
        Some(n) => n,
        None => panic!("CMA-ES state of length {len} fits no 1..={MAX_VARIABLES} variables"),
    }
}

/// One update of the distribution from lambda evaluated points `ranked` (unit coordinates, best first,
/// already sorted by the caller; ranked.len() = lambda >= 2): weighted recombination of the mu = lambda/2 best
/// with Hansen's positive log weights, cumulative step-size adaptation (CSA), rank-one + rank-mu update
/// of C with the h_sigma stall, c_m = 1. Robustness for "injected" points (migrants from other islands
/// may be anywhere): each y_i = (x_i - m)/sigma is clipped so that ||C^{-1/2} y_i|| <= sqrt(n) + 2n/(n+2)
/// (Hansen 2011, "Injecting external solutions into CMA-ES"). Keep C symmetric; floor eigenvalues at
/// 1e-20 and cap sigma into `[1e-12, 1e3]`; if anything becomes non-finite, reset C to I and the paths to 0 (keep the mean).
///
/// The formulas are in the module doc. Only the `mu` best points are read (the rest carry no
/// weight). The new mean is clamped into `[0,1]^n` (with every point in the cube it is there
/// anyway: it is a convex combination of the old mean and the points). On a reset the mean is
/// the new one if finite, else the old one; sigma likewise (clamped); `g` still counts up.
///
/// # Panics
///
/// If `state.len()` is no [`state_len`] of `1..=MAX_VARIABLES`, if `ranked.len() < 2`, or if a
/// ranked point's length is not n.
pub fn update(state: &mut [f64], ranked: &[Vec<f64>]) {
    let n = dimension(state.len());
    let lambda = ranked.len();
    assert!(
        lambda >= 2,
        "CMA-ES update needs at least 2 points, got {lambda}"
    );
    for x in ranked {
        assert_eq!(
            x.len(),
            n,
            "CMA-ES point of {} coordinates, state has {n}",
            x.len()
        );
    }
    let p = Params::new(n, lambda);
    let old = Distribution::of(state, n);
    let new = old.updated(&p, ranked);
    new.store(state, &old);
}

/// The distribution of a flat state, unpacked (`g`, sigma, m, p_sigma, p_c, C).
struct Distribution {
    n: usize,
    g: f64,
    sigma: f64,
    m: Vec<f64>,
    ps: Vec<f64>,
    pc: Vec<f64>,
    c: Vec<f64>,
}

/// An update's outcome: the new distribution (its `g` unused) and the eigenvalues of its C.
struct Updated {
    d: Distribution,
    eigen: Vec<f64>,
}

impl Distribution {
    fn of(state: &[f64], n: usize) -> Distribution {
        let (i_m, i_ps, i_pc, i_c) = (2, 2 + n, 2 + 2 * n, 2 + 3 * n);
        Distribution {
            n,
            g: state[0],
            sigma: state[1],
            m: state[i_m..i_m + n].to_vec(),
            ps: state[i_ps..i_ps + n].to_vec(),
            pc: state[i_pc..i_pc + n].to_vec(),
            c: state[i_c..i_c + n * n].to_vec(),
        }
    }

    /// The mu best steps `y_i = (x_i - m) / sigma`, each clipped in the Mahalanobis norm of
    /// `C^{-1/2} = B diag(inv_d) B^T`, and their weighted mean `<y>_w`.
    fn steps(
        &self,
        p: &Params,
        ranked: &[Vec<f64>],
        b: &[f64],
        inv_d: &[f64],
    ) -> (Vec<Vec<f64>>, Vec<f64>) {
        let n = self.n;
        let nf = n as f64;
        let c_y = nf.sqrt() + 2.0 * nf / (nf + 2.0);
        let ys: Vec<Vec<f64>> = ranked[..p.w.len()]
            .iter()
            .map(|x| {
                let mut y: Vec<f64> = (0..n).map(|j| (x[j] - self.m[j]) / self.sigma).collect();
                let z = norm(&apply(b, inv_d, &y, n));
                if z > c_y {
                    let s = c_y / z;
                    for v in y.iter_mut() {
                        *v *= s;
                    }
                }
                y
            })
            .collect();
        let mut yw = vec![0.0; n];
        for (y, &w) in ys.iter().zip(&p.w) {
            for j in 0..n {
                yw[j] += w * y[j];
            }
        }
        (ys, yw)
    }

    /// The covariance matrix after the update: rank-one + rank-mu, upper triangle mirrored,
    /// eigenvalues floored; with the eigenvalues of the unfloored one.
    fn covariance(
        &self,
        p: &Params,
        ys: &[Vec<f64>],
        pc_new: &[f64],
        delta: f64,
    ) -> (Vec<f64>, Vec<f64>) {
        let n = self.n;
        let mut w_sum = 0.0;
        for &w in &p.w {
            w_sum += w;
        }
        let keep = 1.0 + p.c_1 * delta - p.c_1 - p.c_mu * w_sum;
        let mut c_new = vec![0.0; n * n];
        for i in 0..n {
            for j in i..n {
                let mut rank_mu = 0.0;
                for (y, &w) in ys.iter().zip(&p.w) {
                    rank_mu += w * y[i] * y[j];
                }
                let v = keep * self.c[i * n + j] + p.c_1 * pc_new[i] * pc_new[j] + p.c_mu * rank_mu;
                c_new[i * n + j] = v;
                c_new[j * n + i] = v;
            }
        }
        let (e_new, b_new) = jacobi(&c_new, n);
        if e_new.iter().any(|&e| e < EIGEN_FLOOR) && e_new.iter().all(|e| e.is_finite()) {
            let floored: Vec<f64> = e_new.iter().map(|&e| e.max(EIGEN_FLOOR)).collect();
            c_new = compose(&b_new, &floored, n);
        }
        (c_new, e_new)
    }

    /// The update of the module doc: mean, both paths, C and sigma.
    fn updated(&self, p: &Params, ranked: &[Vec<f64>]) -> Updated {
        let n = self.n;
        let nf = n as f64;
        let sigma = self.sigma;

        // C^{-1/2} = B D^{-1} B^T of the current C.
        let (d2, b) = jacobi(&self.c, n);
        let inv_d: Vec<f64> = d2
            .iter()
            .map(|&e| 1.0 / e.max(EIGEN_FLOOR).sqrt())
            .collect();
        let (ys, yw) = self.steps(p, ranked, &b, &inv_d);

        // Mean.
        let m_new: Vec<f64> = (0..n)
            .map(|j| (self.m[j] + sigma * yw[j]).clamp(0.0, 1.0))
            .collect();

        // Step-size path and h_sigma.
        let zw = apply(&b, &inv_d, &yw, n);
        let k_s = (p.c_sigma * (2.0 - p.c_sigma) * p.mu_eff).sqrt();
        let ps_new: Vec<f64> = (0..n)
            .map(|j| (1.0 - p.c_sigma) * self.ps[j] + k_s * zw[j])
            .collect();
        let ps_norm = norm(&ps_new);
        let fade = (1.0 - (1.0 - p.c_sigma).powf(2.0 * (self.g + 1.0))).sqrt();
        let h_sigma = ps_norm / fade < (1.4 + 2.0 / (nf + 1.0)) * p.chi_n;

        // Covariance path.
        let k_c = (p.c_c * (2.0 - p.c_c) * p.mu_eff).sqrt();
        let h = if h_sigma { 1.0 } else { 0.0 };
        let pc_new: Vec<f64> = (0..n)
            .map(|j| (1.0 - p.c_c) * self.pc[j] + h * k_c * yw[j])
            .collect();
        let delta = (1.0 - h) * p.c_c * (2.0 - p.c_c);

        let (c_new, eigen) = self.covariance(p, &ys, &pc_new, delta);

        // Step size.
        let sigma_new = sigma * ((p.c_sigma / p.d_sigma) * (ps_norm / p.chi_n - 1.0)).exp();
        Updated {
            d: Distribution {
                n,
                g: self.g,
                sigma: sigma_new,
                m: m_new,
                ps: ps_new,
                pc: pc_new,
                c: c_new,
            },
            eigen,
        }
    }
}

impl Updated {
    /// Writes the update into the flat state, or, when anything is not finite, the reset of the
    /// module doc (C = I, paths 0, the mean and sigma kept where they are usable).
    fn store(&self, state: &mut [f64], old: &Distribution) {
        let d = &self.d;
        let n = d.n;
        let (i_m, i_ps, i_pc, i_c) = (2, 2 + n, 2 + 2 * n, 2 + 3 * n);
        let (g, sigma, sigma_new) = (old.g, old.sigma, d.sigma);
        let finite = d.m.iter().all(|v| v.is_finite())
            && d.ps.iter().all(|v| v.is_finite())
            && d.pc.iter().all(|v| v.is_finite())
            && d.c.iter().all(|v| v.is_finite())
            && self.eigen.iter().all(|v| v.is_finite())
            && sigma_new.is_finite()
            && sigma_new > 0.0;
        state[0] = if g.is_finite() && g >= 0.0 {
            g + 1.0
        } else {
            1.0
        };
        if finite {
            state[1] = sigma_new.clamp(SIGMA_MIN, SIGMA_MAX);
            state[i_m..i_m + n].copy_from_slice(&d.m);
            state[i_ps..i_ps + n].copy_from_slice(&d.ps);
            state[i_pc..i_pc + n].copy_from_slice(&d.pc);
            state[i_c..i_c + n * n].copy_from_slice(&d.c);
            return;
        }
        state[1] = if sigma_new.is_finite() && sigma_new > 0.0 {
            sigma_new.clamp(SIGMA_MIN, SIGMA_MAX)
        } else if sigma.is_finite() && sigma > 0.0 {
            sigma.clamp(SIGMA_MIN, SIGMA_MAX)
        } else {
            SIGMA_MIN
        };
        for j in 0..n {
            if d.m[j].is_finite() {
                state[i_m + j] = d.m[j];
            }
        }
        for v in &mut state[i_ps..i_c] {
            *v = 0.0;
        }
        for i in 0..n {
            for j in 0..n {
                state[i_c + i * n + j] = if i == j { 1.0 } else { 0.0 };
            }
        }
    }
}

/// Standard normal deviates by Box–Muller from a uniform stream, both deviates of a pair used in
/// order (see the module doc).
struct Normals {
    spare: Option<f64>,
}

impl Normals {
    fn next<R: Rng>(&mut self, rng: &mut R) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let u1 = 1.0 - rng.random::<f64>();
        let u2 = rng.random::<f64>();
        let r = (-2.0 * u1.ln()).sqrt();
        let th = 2.0 * std::f64::consts::PI * u2;
        self.spare = Some(r * th.sin());
        r * th.cos()
    }
}

/// lambda samples x = m + sigma * B * (D .* z), z ~ N(0, I) drawn serially from `rng`, in sample
/// order then coordinate order; each coordinate outside `[0,1]` is resampled (the whole point) up to
/// 10 times, then clipped into `[0,1]`.
///
/// That is: a point takes at most 11 draws of z (the first and 10 resamples); the first draw with
/// every coordinate in `[0,1]` is the point, else the 11th clipped. `B`, `D` are recomputed from
/// the state's `C` (eigenvalues floored at `1e-20`). The normal deviates are Box–Muller pairs
/// (module doc). A coordinate that is not finite (only from a malformed state) is replaced by
/// the mean's coordinate clipped, or 0.5.
///
/// # Panics
///
/// If `state.len()` is no [`state_len`] of `1..=MAX_VARIABLES`.
pub fn sample<R: Rng>(state: &[f64], lambda: usize, rng: &mut R) -> Vec<Vec<f64>> {
    let n = dimension(state.len());
    let sigma = state[1];
    let m = &state[2..2 + n];
    let c = &state[2 + 3 * n..];
    let (d2, b) = jacobi(c, n);
    // A = sigma B D, so that x = m + A z.
    let mut a = vec![0.0; n * n];
    for i in 0..n {
        for k in 0..n {
            a[i * n + k] = sigma * b[i * n + k] * d2[k].max(EIGEN_FLOOR).sqrt();
        }
    }
    let mut normals = Normals { spare: None };
    let mut z = vec![0.0; n];
    let mut out = Vec::with_capacity(lambda);
    for _ in 0..lambda {
        let mut x = vec![0.0; n];
        for _ in 0..=RESAMPLES {
            for zk in z.iter_mut() {
                *zk = normals.next(rng);
            }
            for i in 0..n {
                let mut s = 0.0;
                for k in 0..n {
                    s += a[i * n + k] * z[k];
                }
                x[i] = m[i] + s;
            }
            if x.iter().all(|&v| (0.0..=1.0).contains(&v)) {
                break;
            }
        }
        for i in 0..n {
            x[i] = if x[i].is_finite() {
                x[i].clamp(0.0, 1.0)
            } else if m[i].is_finite() {
                m[i].clamp(0.0, 1.0)
            } else {
                0.5
            };
        }
        out.push(x);
    }
    out
}

/// The extent of a state's distribution along each variable, in unit coordinates:
/// `sigma * max(sqrt(C_ii), |p_c,i|)`, the measure of pycma's `tolx` (the standard deviation
/// along the variable, or the evolution path when the mean is still moving further).
///
/// # Panics
///
/// If `state.len()` is no [`state_len`] of `1..=MAX_VARIABLES`.
pub fn extent(state: &[f64]) -> Vec<f64> {
    let n = dimension(state.len());
    let sigma = state[1];
    let (i_pc, i_c) = (2 + 2 * n, 2 + 3 * n);
    (0..n)
        .map(|i| {
            sigma
                * state[i_c + i * n + i]
                    .max(0.0)
                    .sqrt()
                    .max(state[i_pc + i].abs())
        })
        .collect()
}

/// CMA-ES's own settings (`ga.cmaes_sigma`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CmaesParams {
    /// The initial step size, in unit coordinates of the box.
    pub sigma: f64,
}

impl CmaesParams {
    /// The default: sigma = 0.3 of each variable's range.
    pub fn paper() -> CmaesParams {
        CmaesParams { sigma: 0.3 }
    }

    /// Sigma is a step size in (0, 1].
    pub fn check(&self) -> Result<(), GaError> {
        if !(self.sigma > 0.0 && self.sigma <= 1.0) {
            return Err(invalid(
                "ga.cmaes_sigma",
                self.sigma,
                "a step size in (0, 1] (a share of each variable's range)",
            ));
        }
        Ok(())
    }

    /// The first distribution, from the evaluated first population (`ranked` best first, in
    /// unit coordinates): the mean at the weighted recombination of the better half, sigma as
    /// set, C = I.
    fn start(&self, ranked: &[Vec<f64>], n: usize) -> Vec<f64> {
        let mu = (ranked.len() / 2).max(1);
        let w: Vec<f64> = (1..=mu)
            .map(|i| ((ranked.len() as f64 + 1.0) / 2.0).ln() - (i as f64).ln())
            .map(|w| w.max(0.0))
            .collect();
        let total: f64 = w.iter().sum();
        let mut mean = vec![0.0; n];
        for (x, wi) in ranked.iter().zip(&w) {
            for (m, v) in mean.iter_mut().zip(x) {
                *m += wi / total.max(f64::MIN_POSITIVE) * v;
            }
        }
        init(&mean, self.sigma)
    }
}

impl Strategy for CmaesParams {
    fn name(&self) -> &'static str {
        "cmaes"
    }

    fn check_fit(&self, common: &Common, variables: usize) -> Result<(), GaError> {
        if variables > MAX_VARIABLES {
            return Err(invalid(
                "ga.algorithm",
                "\"cmaes\"",
                &format!(
                    "CMA-ES takes at most {MAX_VARIABLES} variables, ga.variables has {variables}"
                ),
            ));
        }
        let min = min_population(variables);
        if common.population < min {
            return Err(invalid(
                "ga.population",
                common.population,
                &format!(
                    "CMA-ES on {variables} variables needs a population of at least \
                     {min} (4 + floor(3 ln n))"
                ),
            ));
        }
        Ok(())
    }

    /// The distribution is updated from the evaluated members, ranked under the constraint
    /// rule (the first time it is set up from them, `CmaesParams::start`), then
    /// `common.population` new members are sampled, serially from the island's RNG, and put on
    /// the grid. The distribution is the population's strategy state.
    fn breed(&self, pop: &mut Population, enc: &Encoding, common: &Common) -> Vec<Chromosome> {
        let order = pop.ranked(common.constraints);
        let ranked: Vec<Vec<f64>> = order.iter().map(|&i| enc.unit(pop.members[i])).collect();
        if pop.strategy.is_empty() {
            pop.strategy = self.start(&ranked, enc.fields().len());
        } else {
            update(&mut pop.strategy, &ranked);
        }
        let mut generator = pop.rng.rng();
        let xs = sample(&pop.strategy, common.population, &mut generator);
        pop.members = xs.iter().map(|u| enc.from_unit(u)).collect();
        pop.rng = RngState::of(&generator);
        pop.generation += 1;
        pop.members.clone()
    }

    /// The step size: stops when the distribution that sampled the members extends at most
    /// `tol_x` grid steps along every variable ([`extent`]): its samples then fall on the
    /// mean's grid point or its neighbours, and the cache answers nearly all of them.
    fn converged(&self, pop: &Population, enc: &Encoding, tol_x: f64) -> Option<StopReason> {
        if pop.strategy.is_empty() {
            return None;
        }
        let steps = stop::grid_steps(enc);
        extent(&pop.strategy)
            .iter()
            .zip(&steps)
            .all(|(e, q)| *e <= tol_x * q)
            .then_some(StopReason::StepSize)
    }

    /// No distribution before the first generation, a well-formed one of `variables` after.
    fn state_fits(&self, pop: &Population, variables: usize) -> bool {
        if pop.generation == 0 {
            pop.strategy.is_empty()
        } else {
            well_formed(&pop.strategy, variables)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// Runs `gens` generations on `f` (sample, rank by f, update); returns the final state and
    /// the best f seen.
    fn run(
        f: &dyn Fn(&[f64]) -> f64,
        mean: &[f64],
        sigma0: f64,
        lambda: usize,
        gens: usize,
        seed: u64,
    ) -> (Vec<f64>, f64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut s = init(mean, sigma0);
        let mut best = f64::INFINITY;
        for _ in 0..gens {
            let xs = sample(&s, lambda, &mut rng);
            let mut scored: Vec<(f64, Vec<f64>)> = xs.into_iter().map(|x| (f(&x), x)).collect();
            scored.sort_by(|a, b| a.0.total_cmp(&b.0));
            best = best.min(scored[0].0);
            let ranked: Vec<Vec<f64>> = scored.into_iter().map(|(_, x)| x).collect();
            update(&mut s, &ranked);
            assert!(well_formed(&s, mean.len()));
        }
        (s, best)
    }

    fn mean_of(s: &[f64]) -> Vec<f64> {
        let n = variables(s.len()).expect("a state");
        s[2..2 + n].to_vec()
    }

    fn sphere(x: &[f64]) -> f64 {
        x.iter().map(|v| (v - 0.3) * (v - 0.3)).sum()
    }

    /// A population of CMA-ES on `n` variables of [-1, 1] at 1e-3 (11 bits: one grid step is
    /// 1/2047 of the range) with distribution `state`.
    fn population_with(state: Vec<f64>, n: usize) -> (Population, Encoding) {
        let enc = Encoding::new(
            (0..n)
                .map(|i| crate::search::encoding::Field::new(&format!("x{i}"), -1.0, 1.0, 1e-3))
                .collect(),
        )
        .expect("fits");
        let mut pop = Population::new(&enc, &Common::paper(), 1, 0);
        pop.strategy = state;
        (pop, enc)
    }

    /// The step-size stop fires at `tol_x` grid steps along every variable, from the standard
    /// deviation or the evolution path, whichever is larger.
    #[test]
    fn a_distribution_within_tol_x_grid_steps_stops_by_its_step_size() {
        let step = 1.0 / 2047.0;
        let p = CmaesParams::paper();
        let at = |sigma: f64, tol_x: f64| {
            let (pop, enc) = population_with(init(&[0.5, 0.2], sigma), 2);
            p.converged(&pop, &enc, tol_x)
        };
        assert_eq!(at(0.9 * step, 1.0), Some(StopReason::StepSize));
        assert_eq!(at(1.1 * step, 1.0), None);
        assert_eq!(at(2.5 * step, 3.0), Some(StopReason::StepSize));
        assert_eq!(at(0.3, 1.0), None);
        // A long evolution path (the mean still moving) keeps it going.
        let mut s = init(&[0.5, 0.2], 0.5 * step);
        s[2 + 2 * 2 + 1] = 3.0;
        let (pop, enc) = population_with(s, 2);
        assert_eq!(extent(&pop.strategy)[1], 1.5 * step);
        assert_eq!(p.converged(&pop, &enc, 1.0), None);
        // No distribution yet: no test.
        let (pop, enc) = population_with(Vec::new(), 2);
        assert_eq!(p.converged(&pop, &enc, 1.0), None);
    }

    /// A distribution converged on the sphere is within a grid step; the first one is not.
    #[test]
    fn a_converged_distribution_stops_and_a_fresh_one_does_not() {
        let (s, _) = run(&sphere, &[0.8; 4], 0.3, 8, 150, 1);
        let (pop, enc) = population_with(s, 4);
        let p = CmaesParams::paper();
        assert_eq!(p.converged(&pop, &enc, 1.0), Some(StopReason::StepSize));
        let (pop, enc) = population_with(init(&[0.8; 4], 0.3), 4);
        assert_eq!(p.converged(&pop, &enc, 1.0), None);
    }

    #[test]
    fn parameters_match_the_tutorial() {
        // n = 4, lambda = 8: mu = 4; weights ln 4.5 - ln i.
        let p = Params::new(4, 8);
        assert_eq!(p.w.len(), 4);
        let raw: Vec<f64> = (1..=4).map(|i| 4.5f64.ln() - (i as f64).ln()).collect();
        let t: f64 = raw.iter().sum();
        for (w, r) in p.w.iter().zip(&raw) {
            assert!((w - r / t).abs() < 1e-15);
        }
        assert!((p.mu_eff - 2.6).abs() < 0.05, "{}", p.mu_eff);
        assert!((p.c_sigma - (p.mu_eff + 2.0) / (p.mu_eff + 9.0)).abs() < 1e-15);
        assert!(p.c_1 > 0.0 && p.c_mu > 0.0 && p.c_1 + p.c_mu <= 1.0);
        assert!((p.chi_n - 2.0 * (1.0 - 1.0 / 16.0 + 1.0 / 336.0)).abs() < 1e-15);
        assert_eq!(min_population(4), 8);
        assert_eq!(min_population(6), 9);
        assert_eq!(min_population(16), 12);
        assert_eq!(min_population(1), 4);
        // lambda = 2: one parent, c_mu = 0.
        let p = Params::new(3, 2);
        assert_eq!(p.w, vec![1.0]);
        assert_eq!(p.c_mu, 0.0);
    }

    #[test]
    fn sphere_converges() {
        let (s, best) = run(&sphere, &[0.8; 4], 0.3, 8, 150, 1);
        let fm = sphere(&mean_of(&s));
        assert!(
            fm < 1e-10,
            "f(mean) = {fm:e}, best {best:e}, sigma {:e}",
            s[1]
        );
        assert!(best < 1e-10, "best {best:e}");
    }

    #[test]
    fn sphere_converges_for_several_seeds() {
        for seed in 0..10 {
            let (s, _) = run(&sphere, &[0.8; 4], 0.3, 8, 150, 100 + seed);
            let fm = sphere(&mean_of(&s));
            assert!(fm < 1e-10, "seed {seed}: f(mean) = {fm:e}");
        }
    }

    /// A random orthogonal n x n matrix (Gram–Schmidt of Gaussian columns), row-major.
    fn rotation(n: usize, seed: u64) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut g = Normals { spare: None };
        let mut q = vec![0.0; n * n];
        for col in 0..n {
            let mut v: Vec<f64> = (0..n).map(|_| g.next(&mut rng)).collect();
            for prev in 0..col {
                let dot: f64 = (0..n).map(|i| v[i] * q[i * n + prev]).sum();
                for i in 0..n {
                    v[i] -= dot * q[i * n + prev];
                }
            }
            let l = norm(&v);
            for i in 0..n {
                q[i * n + col] = v[i] / l;
            }
        }
        q
    }

    #[test]
    fn rotated_ellipsoid_converges() {
        let n = 6;
        let r = rotation(n, 7);
        let opt: Vec<f64> = (0..n).map(|i| 0.35 + 0.05 * i as f64).collect();
        let f = move |x: &[f64]| {
            let mut s = 0.0;
            for i in 0..n {
                let mut z = 0.0;
                for j in 0..n {
                    z += r[i * n + j] * (x[j] - opt[j]);
                }
                s += 10f64.powf(4.0 * i as f64 / (n - 1) as f64) * z * z;
            }
            s
        };
        let lambda = min_population(n);
        for seed in 0..5 {
            let (s, best) = run(&f, &[0.7; 6], 0.3, lambda, 400, 10 + seed);
            let fm = f(&mean_of(&s));
            assert!(fm < 1e-8, "seed {seed}: f(mean) = {fm:e}, best {best:e}");
        }
    }

    #[test]
    fn optimum_on_the_bound() {
        let f = |x: &[f64]| x.iter().sum::<f64>();
        for seed in 0..5 {
            let (s, _) = run(&f, &[0.6; 4], 0.3, 8, 150, 20 + seed);
            let m = mean_of(&s);
            assert!(
                m.iter().all(|&v| (0.0..1e-3).contains(&v)),
                "seed {seed}: mean {m:?}"
            );
        }
    }

    #[test]
    fn same_seed_same_bits() {
        let bits = |s: &[f64]| s.iter().map(|v| v.to_bits()).collect::<Vec<u64>>();
        let (a, _) = run(&sphere, &[0.8; 4], 0.3, 8, 60, 42);
        let (b, _) = run(&sphere, &[0.8; 4], 0.3, 8, 60, 42);
        assert_eq!(bits(&a), bits(&b));
        let (c, _) = run(&sphere, &[0.8; 4], 0.3, 8, 60, 43);
        assert_ne!(bits(&a), bits(&c));
        // Sampling alone, too.
        let xa = sample(&a, 8, &mut ChaCha8Rng::seed_from_u64(5));
        let xb = sample(&a, 8, &mut ChaCha8Rng::seed_from_u64(5));
        assert_eq!(
            xa.iter().map(|x| bits(x)).collect::<Vec<_>>(),
            xb.iter().map(|x| bits(x)).collect::<Vec<_>>()
        );
    }

    #[test]
    fn injected_wild_point_is_clipped() {
        // Converge partway, so sigma is small and the far corner is thousands of sigmas away.
        let (s, _) = run(&sphere, &[0.8; 4], 0.3, 8, 60, 3);
        let sigma = s[1];
        assert!(sigma < 1e-3, "sigma {sigma:e}");
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut xs = sample(&s, 8, &mut rng);
        xs.sort_by(|a, b| sphere(a).total_cmp(&sphere(b)));
        let m_before = mean_of(&s);
        // The migrant is ranked best (as if it scored best on its own island's objective).
        let mut ranked = vec![vec![1.0; 4]];
        ranked.extend(xs.into_iter().take(7));
        let mut t = s.clone();
        update(&mut t, &ranked);
        assert!(well_formed(&t, 4));
        let ratio = t[1] / sigma;
        assert!(ratio < 2.0, "sigma grew by {ratio}");
        // The mean moved by a bounded number of sigmas, not to the corner.
        let shift = norm(
            &mean_of(&t)
                .iter()
                .zip(&m_before)
                .map(|(a, b)| a - b)
                .collect::<Vec<_>>(),
        );
        assert!(
            shift < 10.0 * sigma,
            "mean moved {shift:e} with sigma {sigma:e}"
        );
        // Repeated injections: sigma grows at most geometrically, boundedly per update.
        for _ in 0..5 {
            let before = t[1];
            update(&mut t, &ranked);
            assert!(t[1] / before < 2.0);
            assert!(well_formed(&t, 4));
        }
    }

    #[test]
    fn flat_state_round_trip() {
        for n in 1..=MAX_VARIABLES {
            assert_eq!(state_len(n), 2 + 3 * n + n * n);
            assert_eq!(variables(state_len(n)), Some(n));
            let s = init(&vec![0.5; n], 0.2);
            assert_eq!(s.len(), state_len(n));
            assert!(well_formed(&s, n));
            assert!(!well_formed(&s, n + 1));
            assert_eq!(s[0], 0.0);
            assert_eq!(s[1], 0.2);
        }
        assert_eq!(variables(0), None);
        assert_eq!(variables(2), None);
        assert_eq!(variables(7), None); // between n = 1 (6) and n = 2 (12)
        assert_eq!(variables(state_len(MAX_VARIABLES + 1)), None);
        assert!(!well_formed(&[], 0));
        let good = init(&[0.5; 3], 0.2);
        let c0 = 2 + 3 * 3;
        let bad = |i: usize, v: f64| {
            let mut s = good.clone();
            s[i] = v;
            s
        };
        assert!(!well_formed(&bad(1, 0.0), 3));
        assert!(!well_formed(&bad(1, -0.1), 3));
        assert!(!well_formed(&bad(1, f64::NAN), 3));
        assert!(!well_formed(&bad(3, f64::INFINITY), 3));
        assert!(!well_formed(&bad(c0 + 4, 0.0), 3)); // C[1][1]
        assert!(!well_formed(&bad(c0 + 8, -1.0), 3)); // C[2][2]
        assert!(!well_formed(&bad(0, -1.0), 3));
        assert!(!well_formed(&good[..good.len() - 1], 3));
        // An updated state survives a trip through a flat array.
        let (s, _) = run(&sphere, &[0.8; 4], 0.3, 8, 20, 4);
        let wire: Vec<f64> = s.to_vec();
        assert_eq!(variables(wire.len()), Some(4));
        assert!(well_formed(&wire, 4));
    }

    #[test]
    fn non_finite_resets_c_and_paths() {
        let (mut s, _) = run(&sphere, &[0.8; 4], 0.3, 8, 20, 6);
        let m = mean_of(&s);
        let mut ranked = sample(&s, 8, &mut ChaCha8Rng::seed_from_u64(1));
        ranked[0][2] = f64::NAN;
        update(&mut s, &ranked);
        assert!(well_formed(&s, 4));
        let n = 4;
        assert!(s[2 + n..2 + 3 * n].iter().all(|&v| v == 0.0));
        for i in 0..n {
            for j in 0..n {
                assert_eq!(s[2 + 3 * n + i * n + j], if i == j { 1.0 } else { 0.0 });
            }
        }
        assert_eq!(mean_of(&s)[2], m[2]);
    }

    #[test]
    fn sigma_is_capped() {
        let mut s = init(&[0.5; 2], 1e-30);
        let ranked = vec![vec![0.5; 2], vec![0.5; 2], vec![0.5; 2], vec![0.5; 2]];
        update(&mut s, &ranked);
        assert!(s[1] >= SIGMA_MIN);
        let mut s = init(&[0.5; 2], 1e9);
        update(&mut s, &ranked);
        assert!(s[1] <= SIGMA_MAX);
    }

    #[test]
    fn samples_are_in_the_cube() {
        let s = init(&[0.95, 0.0, 1.0], 2.0);
        let xs = sample(&s, 50, &mut ChaCha8Rng::seed_from_u64(2));
        assert_eq!(xs.len(), 50);
        assert!(xs.iter().flatten().all(|v| (0.0..=1.0).contains(v)));
    }

    #[test]
    fn box_muller_is_standard_normal() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut g = Normals { spare: None };
        let k = 200_000;
        let (mut s1, mut s2) = (0.0, 0.0);
        for _ in 0..k {
            let z = g.next(&mut rng);
            assert!(z.is_finite());
            s1 += z;
            s2 += z * z;
        }
        let mean = s1 / k as f64;
        let var = s2 / k as f64 - mean * mean;
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((var - 1.0).abs() < 0.02, "{var}");
    }

    #[test]
    fn jacobi_reconstructs_spd() {
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        for &n in &[1usize, 2, 5, 16] {
            // A = M M^T + 0.1 I, M uniform in [-1, 1].
            let mm: Vec<f64> = (0..n * n)
                .map(|_| 2.0 * rng.random::<f64>() - 1.0)
                .collect();
            let mut a = vec![0.0; n * n];
            for i in 0..n {
                for j in 0..n {
                    let mut s = if i == j { 0.1 } else { 0.0 };
                    for k in 0..n {
                        s += mm[i * n + k] * mm[j * n + k];
                    }
                    a[i * n + j] = s;
                }
            }
            let (d, b) = jacobi(&a, n);
            assert!(d.iter().all(|&e| e > 0.0));
            let r = compose(&b, &d, n);
            let scale = a.iter().fold(0.0f64, |x, v| x.max(v.abs()));
            for i in 0..n * n {
                assert!(
                    (r[i] - a[i]).abs() <= 1e-12 * scale,
                    "n {n}: {} vs {}",
                    r[i],
                    a[i]
                );
            }
            // B is orthogonal.
            for p in 0..n {
                for q in 0..n {
                    let dot: f64 = (0..n).map(|i| b[i * n + p] * b[i * n + q]).sum();
                    let want = if p == q { 1.0 } else { 0.0 };
                    assert!((dot - want).abs() < 1e-12);
                }
            }
        }
        // Ill-conditioned: eigenvalues 1e-12 .. 1 under a rotation.
        let n = 8;
        let q = rotation(n, 17);
        let ev: Vec<f64> = (0..n).map(|i| 10f64.powf(-12.0 * i as f64 / 7.0)).collect();
        let a = compose(&q, &ev, n);
        let (d, b) = jacobi(&a, n);
        let r = compose(&b, &d, n);
        for i in 0..n * n {
            assert!((r[i] - a[i]).abs() <= 1e-14);
        }
    }
}
