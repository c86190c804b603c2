//! Descriptive statistics and two-sample comparisons for seeded multi-run studies.
//!
//! This module owns the numbers a study reports when it compares optimiser configurations over
//! independent seeded runs: a five-number [`Summary`] (with mean and sample standard deviation),
//! quantiles, the Mann-Whitney U test ([`mann_whitney`]), the Vargha-Delaney A12 effect size
//! ([`vargha_delaney_a12`], [`a12_magnitude`]) and the standard normal CDF ([`normal_cdf`]) the
//! test's large-sample p-value needs. Everything is a pure, serial function of its input: no
//! randomness, no parallel reductions, so a report is reproducible bit for bit. The crate has no
//! statistics dependency, and these few routines are small enough to own and to test against
//! hand-worked values rather than pull one in. Hand-written also for bit-exactness: a study's
//! summary.json is compared byte for byte between a local and a merged run, so the order of
//! every floating-point operation here is part of the contract.
//!
//! Conventions (chosen to match what researchers cross-check against, R and numpy):
//!
//! - **Standard deviation** is the *sample* one, divisor n - 1 (R `sd`, numpy `ddof=1`), because
//!   runs are a sample of the seed population; it is 0 for n = 1. It is computed in two passes
//!   with the compensating term of Chan, Golub & LeVeque's corrected two-pass algorithm.
//! - **Quantiles** use linear interpolation between order statistics, Hyndman & Fan type 7: the
//!   p-quantile of sorted x_0..x_{n-1} is x_j + g (x_{j+1} - x_j) with h = (n - 1) p, j = floor h,
//!   g = h - j. This is R's `quantile` default and numpy's default `method="linear"`, so q1, q3
//!   and the IQR agree with both. The **median** is the 0.5-quantile, which for even n is the mean
//!   of the middle two values (and the middle value for odd n).
//! - **Order independence**: sums run over the *sorted* values, so a summary does not depend (even
//!   in the last bit) on the order in which runs finished.
//! - **Bad input**: every function returns `None` for an empty sample. [`summary`] and [`iqr`]
//!   also return `None` if any value is NaN *or infinite*: a mean or standard deviation with an
//!   infinite member is meaningless (inf - inf), and silently dropping values would change n
//!   behind the caller's back; filter first if that is what you want. The rank-based
//!   [`mann_whitney`] and [`vargha_delaney_a12`] accept +-inf (an infeasible design scored +inf
//!   still ranks last, which is exactly right) and return `None` only for NaN, which has no rank.
//! - **Mann-Whitney ranks** pool both samples and give tied values the average of the ranks they
//!   span; U1 = R1 - n1 (n1 + 1) / 2 counts the pairs (a_i, b_j) with a_i > b_j plus half the
//!   ties, and U1 + U2 = n1 n2.
//! - **Mann-Whitney p-value** (two-sided), as R's `wilcox.test`:
//!   *exact* when there are no ties anywhere in the pooled sample and both n1, n2 <=
//!   [`EXACT_MAX_N`] (= 50): the null distribution of U is counted exactly with the Mann & Whitney
//!   (1947) recurrence and p = min(1, 2 min(P(U <= U1), P(U >= U1))). Otherwise the *normal
//!   approximation*: mu = n1 n2 / 2, sigma^2 = n1 n2 / 12 ((n + 1) - sum(t^3 - t) / (n (n - 1)))
//!   with t the size of each tie group (the tie correction), z = (U1 - mu -+ 0.5) / sigma with a
//!   continuity correction of 0.5 towards zero, and p = 2 Phi(-|z|) (at most 1). If every value is
//!   tied, sigma = 0 and p = 1. Ties within one sample also disable the exact path, as in R: the
//!   tabulated distribution assumes distinct values.
//! - **A12** = P(A > B) + 0.5 P(A = B) = U1 / (n1 n2). For a *minimised* objective (ridega's
//!   comfort objective), A12 < 0.5 means A tends to give *smaller*, i.e. better, values than B.
//!   Magnitude labels follow Vargha & Delaney (2000): |A12 - 0.5| < 0.06 negligible, < 0.14 small,
//!   < 0.21 medium, else large (A12 = 0.56 / 0.64 / 0.71 and their mirrors 0.44 / 0.36 / 0.29).
//! - **Normal CDF** Phi(z) = erfc(-z / sqrt 2) / 2 with W. J. Cody's (1969, 1993 SPECFUN
//!   `CALERF`) rational Chebyshev approximations of erf/erfc on |x| <= 0.46875, <= 4 and > 4.
//!   Their own relative error is near f64 round-off; what remains is the rounding of z / sqrt 2,
//!   amplified by z^2 in the tail. Measured against a 40-digit reference (mpmath) on a grid over
//!   [-38, 9]: absolute error < 1e-16 everywhere, relative error < 1e-14 for z >= -10 and < 2e-13
//!   down to z = -38 (the unit tests check published values to 1e-12).

/// Largest sample size (each of n1, n2) for which [`mann_whitney`] uses the exact null
/// distribution of U (when there are no ties). Beyond it the normal approximation is accurate to
/// about 1e-3 near the centre, and the exact counts (C(n1 + n2, n1), held in `u128`) grow fast.
pub const EXACT_MAX_N: usize = 50;

/// Descriptive summary of one sample. Field names and order are a JSON contract.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Summary {
    /// Number of values.
    pub n: usize,
    /// Arithmetic mean.
    pub mean: f64,
    /// Sample standard deviation (divisor n - 1); 0 for n = 1.
    pub std: f64,
    /// Smallest value.
    pub min: f64,
    /// Median (type-7 0.5-quantile: mean of the middle two values for even n).
    pub median: f64,
    /// Largest value.
    pub max: f64,
    /// First quartile (type-7 0.25-quantile).
    pub q1: f64,
    /// Third quartile (type-7 0.75-quantile).
    pub q3: f64,
}

/// Summary of `x`: n, mean, sample std, min, median, max and the type-7 quartiles.
///
/// `None` if `x` is empty or holds any non-finite value (NaN or +-inf); see the module notes.
pub fn summary(x: &[f64]) -> Option<Summary> {
    let sorted = sorted_finite(x)?;
    let n = sorted.len();
    let nf = n as f64;
    let mean = sorted.iter().sum::<f64>() / nf;
    let std = if n < 2 {
        0.0
    } else {
        // Corrected two-pass: sum d^2 - (sum d)^2 / n removes the rounding error of `mean`.
        let (ss, sd) = sorted.iter().fold((0.0, 0.0), |(ss, sd), &v| {
            let d = v - mean;
            (ss + d * d, sd + d)
        });
        ((ss - sd * sd / nf) / (nf - 1.0)).max(0.0).sqrt()
    };
    Some(Summary {
        n,
        mean,
        std,
        min: sorted[0],
        median: quantile(&sorted, 0.5),
        max: sorted[n - 1],
        q1: quantile(&sorted, 0.25),
        q3: quantile(&sorted, 0.75),
    })
}

/// The p-quantile of an ascending-sorted sample by linear interpolation between order statistics
/// (Hyndman & Fan type 7; R's default, numpy's default `method="linear"`): with h = (n - 1) p and
/// j = floor h, the result is x_j + (h - j) (x_{j+1} - x_j). p = 0 gives the minimum, p = 1 the
/// maximum.
///
/// `sorted` must be sorted ascending and free of NaN (checked by a debug assertion only, so the
/// call stays O(1)). Returns NaN for an empty slice or p outside [0, 1] (including NaN).
pub fn quantile(sorted: &[f64], p: f64) -> f64 {
    let n = sorted.len();
    if n == 0 || !(0.0..=1.0).contains(&p) {
        return f64::NAN;
    }
    debug_assert!(
        sorted.windows(2).all(|w| w[0] <= w[1]),
        "quantile: input must be sorted ascending and free of NaN"
    );
    let h = (n - 1) as f64 * p;
    let j = (h.floor() as usize).min(n - 1);
    let g = h - j as f64;
    if j + 1 >= n || g == 0.0 {
        return sorted[j];
    }
    let (lo, hi) = (sorted[j], sorted[j + 1]);
    if lo == hi {
        return lo;
    }
    // Interpolate from the nearer end (as numpy does), so the result is exact at both ends and
    // never leaves [lo, hi] through rounding.
    if g < 0.5 {
        lo + (hi - lo) * g
    } else {
        hi - (hi - lo) * (1.0 - g)
    }
}

/// Interquartile range q3 - q1 (type-7 quartiles). `None` as for [`summary`].
pub fn iqr(x: &[f64]) -> Option<f64> {
    let sorted = sorted_finite(x)?;
    Some(quantile(&sorted, 0.75) - quantile(&sorted, 0.25))
}

/// Result of a two-sided Mann-Whitney U (Wilcoxon rank-sum) test of sample a against sample b.
/// Field names and order are a JSON contract.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MannWhitney {
    /// U of the first sample: #(a_i > b_j) + 0.5 #(a_i = b_j) = R1 - n1 (n1 + 1) / 2.
    pub u1: f64,
    /// U of the second sample; u1 + u2 = n1 n2.
    pub u2: f64,
    /// min(u1, u2), the statistic tables quote.
    pub u: f64,
    /// Normal-approximation statistic (U1 - n1 n2 / 2 -+ 0.5) / sigma with tie-corrected sigma and
    /// continuity correction; positive when a tends to be larger than b. Always reported, also
    /// when the p-value is exact; 0 when every value is tied.
    pub z: f64,
    /// Two-sided p-value: exact if `exact`, else from the normal approximation.
    pub p_two_sided: f64,
    /// True if `p_two_sided` comes from the exact null distribution of U (no ties and both
    /// sample sizes <= [`EXACT_MAX_N`]).
    pub exact: bool,
}

/// Two-sided Mann-Whitney U test of `a` against `b`; see the module notes for the ranking, the
/// exact distribution and the normal approximation.
///
/// `None` if either sample is empty or any value is NaN. Infinite values are ranked normally.
pub fn mann_whitney(a: &[f64], b: &[f64]) -> Option<MannWhitney> {
    let r = rank_first(a, b)?;
    let (n1, n2) = (a.len() as f64, b.len() as f64);
    let n = n1 + n2;
    let u1 = r.rank_sum - n1 * (n1 + 1.0) / 2.0;
    let u2 = n1 * n2 - u1;
    let u = u1.min(u2);

    let mu = n1 * n2 / 2.0;
    let var = n1 * n2 / 12.0 * ((n + 1.0) - r.tie_term / (n * (n - 1.0)));
    let (z, p_normal) = if var > 0.0 && var.is_finite() {
        let d = u1 - mu;
        // |U1 - mu| is a multiple of 0.5, so this moves it 0.5 towards zero (or leaves 0).
        let corrected = (d.abs() - 0.5).max(0.0);
        let signed = if d < 0.0 { -corrected } else { corrected };
        let z = signed / var.sqrt();
        (z, (2.0 * normal_cdf(-z.abs())).min(1.0))
    } else {
        // Every value tied: U1 = mu necessarily and there is no evidence of a difference.
        (0.0, 1.0)
    };

    let exact_p = if !r.any_ties && a.len() <= EXACT_MAX_N && b.len() <= EXACT_MAX_N {
        // Without ties U1 is a whole number of pairs.
        exact_p_two_sided(a.len(), b.len(), u1.round() as usize)
    } else {
        None
    };
    let (p_two_sided, exact) = match exact_p {
        Some(p) => (p, true),
        None => (p_normal, false),
    };
    Some(MannWhitney {
        u1,
        u2,
        u,
        z,
        p_two_sided,
        exact,
    })
}

/// Vargha-Delaney A12 = P(A > B) + 0.5 P(A = B), estimated over all n1 n2 pairs; equals
/// U1 / (n1 n2) = (R1 / n1 - (n1 + 1) / 2) / n2.
///
/// Direction: A12 > 0.5 means values from `a` tend to be larger than values from `b`. For a
/// *minimised* objective, A12 < 0.5 therefore means `a` tends to give smaller (better) values.
/// 0.5 means no tendency (always the case if every value is tied).
///
/// `None` if either sample is empty or any value is NaN.
pub fn vargha_delaney_a12(a: &[f64], b: &[f64]) -> Option<f64> {
    let r = rank_first(a, b)?;
    let (n1, n2) = (a.len() as f64, b.len() as f64);
    let u1 = r.rank_sum - n1 * (n1 + 1.0) / 2.0;
    Some(u1 / (n1 * n2))
}

/// Vargha & Delaney (2000) magnitude label of an A12 value, on d = |A12 - 0.5|: `"negligible"`
/// (d < 0.06), `"small"` (d < 0.14), `"medium"` (d < 0.21), else `"large"`; `"undefined"` for NaN.
///
/// A value within 1e-9 of a threshold counts as reaching it, so the tabulated boundaries A12 =
/// 0.56, 0.64, 0.71 (and 0.44, 0.36, 0.29) get the larger label despite binary rounding (0.71 -
/// 0.5 is 0.20999999999999996 in f64).
pub fn a12_magnitude(a12: f64) -> &'static str {
    const SLACK: f64 = 1e-9;
    if a12.is_nan() {
        return "undefined";
    }
    let d = (a12 - 0.5).abs();
    if d < 0.06 - SLACK {
        "negligible"
    } else if d < 0.14 - SLACK {
        "small"
    } else if d < 0.21 - SLACK {
        "medium"
    } else {
        "large"
    }
}

/// Standard normal cumulative distribution Phi(z) = erfc(-z / sqrt 2) / 2.
///
/// Uses Cody's rational approximations of erfc (see the module notes): absolute error < 1e-16,
/// relative error < 1e-14 for z >= -10 and < 2e-13 below; 0 below z ~ -37.5 (underflow), 1
/// above z ~ 8.3 (rounding), NaN for NaN.
pub fn normal_cdf(z: f64) -> f64 {
    0.5 * erfc(-z * std::f64::consts::FRAC_1_SQRT_2)
}

// ---------------------------------------------------------------------------------------------
// Internals

/// A sorted copy of `x`, or `None` if it is empty or holds a non-finite value.
fn sorted_finite(x: &[f64]) -> Option<Vec<f64>> {
    if x.is_empty() || x.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let mut s = x.to_vec();
    s.sort_by(f64::total_cmp);
    Some(s)
}

/// What the pooled ranking of two samples gives the rank-based statistics.
struct PooledRanks {
    /// R1: sum of the (average) ranks of the first sample, ranks 1..=n1+n2.
    rank_sum: f64,
    /// sum over tie groups of t^3 - t (0 without ties).
    tie_term: f64,
    /// Whether any value occurs more than once in the pooled sample.
    any_ties: bool,
}

/// Ranks the pooled samples with average ranks for ties. `None` if either sample is empty or any
/// value is NaN.
fn rank_first(a: &[f64], b: &[f64]) -> Option<PooledRanks> {
    if a.is_empty() || b.is_empty() || a.iter().chain(b).any(|v| v.is_nan()) {
        return None;
    }
    let mut pooled: Vec<(f64, bool)> = a
        .iter()
        .map(|&v| (v, true))
        .chain(b.iter().map(|&v| (v, false)))
        .collect();
    // total_cmp is a total order without NaN; it separates -0.0 and +0.0, but they are adjacent,
    // so grouping by `==` below still ties them.
    pooled.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut rank_sum = 0.0;
    let mut tie_term = 0.0;
    let mut any_ties = false;
    let mut i = 0;
    while i < pooled.len() {
        let mut j = i + 1;
        while j < pooled.len() && pooled[j].0 == pooled[i].0 {
            j += 1;
        }
        // Positions i..j (0-based) hold ranks i+1..=j; their average is (i + 1 + j) / 2.
        let avg = (i + 1 + j) as f64 / 2.0;
        let first = pooled[i..j].iter().filter(|e| e.1).count();
        rank_sum += avg * first as f64;
        let t = (j - i) as f64;
        if j - i > 1 {
            any_ties = true;
            tie_term += t * t * t - t;
        }
        i = j;
    }
    Some(PooledRanks {
        rank_sum,
        tie_term,
        any_ties,
    })
}

/// Exact null distribution of U for sample sizes n1, n2 without ties: entry k is the number of
/// the C(n1 + n2, n1) equally likely assignments of ranks to the first sample with U1 = k, for
/// k = 0..=n1 n2. `None` if a count would overflow `u128` (not before n1 = n2 = 63).
///
/// Mann & Whitney's recurrence: with f(i, j, k) the count for i first-sample and j second-sample
/// values, look at the largest value. If it is from the first sample it beats all j others, so
/// f(i, j, k) = f(i - 1, j, k - j) + f(i, j - 1, k), with f(0, j, k) = f(i, 0, k) = [k = 0].
/// The distribution is symmetric in (n1, n2), so the smaller size is the inner index.
fn exact_u_counts(n1: usize, n2: usize) -> Option<Vec<u128>> {
    let (m, n) = if n1 >= n2 { (n1, n2) } else { (n2, n1) };
    let width = m.checked_mul(n)? + 1;
    let mut unit = vec![0u128; width];
    unit[0] = 1;
    // prev[j] = f(i - 1, j, .), cur[j] = f(i, j, .); i = 0 is all unit vectors.
    let mut prev = vec![unit.clone(); n + 1];
    let mut cur = vec![unit; n + 1];
    for _ in 1..=m {
        for j in 1..=n {
            let (done, rest) = cur.split_at_mut(j);
            let left = &done[j - 1];
            let up = &prev[j];
            let out = &mut rest[0];
            for (k, o) in out.iter_mut().enumerate() {
                *o = if k >= j {
                    left[k].checked_add(up[k - j])?
                } else {
                    left[k]
                };
            }
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev.pop()
}

/// Exact two-sided p = min(1, 2 min(P(U <= u1), P(U >= u1))) under the no-ties null.
fn exact_p_two_sided(n1: usize, n2: usize, u1: usize) -> Option<f64> {
    let counts = exact_u_counts(n1, n2)?;
    if u1 >= counts.len() {
        return None;
    }
    let mut total: u128 = 0;
    for &c in &counts {
        total = total.checked_add(c)?;
    }
    let mut lower: u128 = 0;
    for &c in &counts[..=u1] {
        lower = lower.checked_add(c)?;
    }
    // P(U >= u1) = 1 - P(U <= u1 - 1); lower >= counts[u1], so no underflow.
    let upper = total - (lower - counts[u1]);
    let twice_tail = lower.min(upper).checked_mul(2)?;
    if twice_tail >= total {
        Some(1.0)
    } else {
        Some(twice_tail as f64 / total as f64)
    }
}

/// Complementary error function, W. J. Cody's `CALERF` (SPECFUN, netlib) with `JINT = 1`:
/// near-minimax rational approximations on |x| <= 0.46875 (erf), 0.46875 < |x| <= 4 and |x| > 4
/// (erfc), the exp(-x^2) factor split as exp(-r^2) exp(-(x - r)(x + r)) with r = x truncated to
/// 1/16 to avoid the rounding of x^2.
// The coefficients (beside each range's function) are Cody's, digit for digit as published (18
// significant digits), so they can be compared with SPECFUN's CALERF directly; f64 rounds them
// on parsing.
fn erfc(x: f64) -> f64 {
    /// erfc(x) underflows to 0 for x >= XBIG (IEEE double).
    const XBIG: f64 = 26.543;

    if x.is_nan() {
        return f64::NAN;
    }
    let y = x.abs();
    if y <= ERFC_THRESH {
        return erfc_near_zero(x, y);
    }
    let r = if y <= 4.0 {
        erfc_mid(y)
    } else if y >= XBIG {
        0.0
    } else {
        erfc_tail(y)
    };
    if x < 0.0 {
        2.0 - r
    } else {
        r
    }
}

/// Where [`erfc`] switches from the erf approximation to the erfc ones.
const ERFC_THRESH: f64 = 0.46875;

/// exp(-y^2) without the rounding error of y^2 (Cody's split at multiples of 1/16).
fn exp_neg_sq(y: f64) -> f64 {
    let r = (y * 16.0).trunc() / 16.0;
    let del = (y - r) * (y + r);
    (-r * r).exp() * (-del).exp()
}

/// erfc(x) = 1 - erf(x) for |x| = y <= [`ERFC_THRESH`].
#[allow(clippy::excessive_precision)]
fn erfc_near_zero(x: f64, y: f64) -> f64 {
    const A: [f64; 5] = [
        3.16112374387056560e00,
        1.13864154151050156e02,
        3.77485237685302021e02,
        3.20937758913846947e03,
        1.85777706184603153e-1,
    ];
    const B: [f64; 4] = [
        2.36012909523441209e01,
        2.44024637934444173e02,
        1.28261652607737228e03,
        2.84423683343917062e03,
    ];
    /// Below this |x|, x^2 is negligible against 1.
    const XSMALL: f64 = 1.11e-16;

    let ysq = if y > XSMALL { y * y } else { 0.0 };
    let mut num = A[4] * ysq;
    let mut den = ysq;
    for (a, b) in A[..3].iter().zip(&B[..3]) {
        num = (num + a) * ysq;
        den = (den + b) * ysq;
    }
    // erf(x) is odd; erfc = 1 - erf holds for either sign here.
    1.0 - x * (num + A[3]) / (den + B[3])
}

/// erfc(y) for [`ERFC_THRESH`] < y <= 4.
#[allow(clippy::excessive_precision)]
fn erfc_mid(y: f64) -> f64 {
    const C: [f64; 9] = [
        5.64188496988670089e-1,
        8.88314979438837594e00,
        6.61191906371416295e01,
        2.98635138197400131e02,
        8.81952221241769090e02,
        1.71204761263407058e03,
        2.05107837782607147e03,
        1.23033935479799725e03,
        2.15311535474403846e-8,
    ];
    const D: [f64; 8] = [
        1.57449261107098347e01,
        1.17693950891312499e02,
        5.37181101862009858e02,
        1.62138957456669019e03,
        3.29079923573345963e03,
        4.36261909014324716e03,
        3.43936767414372164e03,
        1.23033935480374942e03,
    ];

    let mut num = C[8] * y;
    let mut den = y;
    for (c, d) in C[..7].iter().zip(&D[..7]) {
        num = (num + c) * y;
        den = (den + d) * y;
    }
    exp_neg_sq(y) * (num + C[7]) / (den + D[7])
}

/// erfc(y) for 4 < y < 26.543 (above, it underflows to 0).
#[allow(clippy::excessive_precision)]
fn erfc_tail(y: f64) -> f64 {
    const P: [f64; 6] = [
        3.05326634961232344e-1,
        3.60344899949804439e-1,
        1.25781726111229246e-1,
        1.60837851487422766e-2,
        6.58749161529837803e-4,
        1.63153871373020978e-2,
    ];
    const Q: [f64; 5] = [
        2.56852019228982242e00,
        1.87295284992346047e00,
        5.27905102951428412e-1,
        6.05183413124413191e-2,
        2.33520497626869185e-3,
    ];
    /// 1 / sqrt(pi).
    const SQRPI: f64 = 5.6418958354775628695e-1;

    let ysq = 1.0 / (y * y);
    let mut num = P[5] * ysq;
    let mut den = ysq;
    for (p, q) in P[..4].iter().zip(&Q[..4]) {
        num = (num + p) * ysq;
        den = (den + q) * ysq;
    }
    let s = ysq * (num + P[4]) / (den + Q[4]);
    exp_neg_sq(y) * (SQRPI - s) / y
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[track_caller]
    fn assert_close(a: f64, b: f64, tol: f64) {
        assert!(
            close(a, b, tol),
            "{a} vs {b} (tol {tol}, diff {})",
            (a - b).abs()
        );
    }

    /// C(n, k) in u128, for checking counts.
    fn binom(n: u128, k: u128) -> u128 {
        (0..k).fold(1u128, |acc, i| acc * (n - i) / (i + 1))
    }

    /// U1 by direct pair counting, independent of the rank code.
    fn u1_by_pairs(a: &[f64], b: &[f64]) -> f64 {
        let mut u = 0.0;
        for &x in a {
            for &y in b {
                if x > y {
                    u += 1.0;
                } else if x == y {
                    u += 0.5;
                }
            }
        }
        u
    }

    #[test]
    fn stats_summary_of_1_2_3_4() {
        // mean = 10 / 4 = 2.5; deviations -1.5, -0.5, 0.5, 1.5, squares sum 2.25 + 0.25 + 0.25 +
        // 2.25 = 5, sample variance 5 / 3, std = sqrt(5/3) = 1.2909944487358056.
        // Type 7: q1 at h = 3 * 0.25 = 0.75 -> 1 + 0.75 (2 - 1) = 1.75; median h = 1.5 -> 2.5
        // (mean of the middle two); q3 h = 2.25 -> 3 + 0.25 (4 - 3) = 3.25.
        // numpy: np.percentile([1,2,3,4], [25,50,75]) = [1.75, 2.5, 3.25].
        let s = summary(&[4.0, 2.0, 1.0, 3.0]).expect("non-empty");
        assert_eq!(s.n, 4);
        assert_close(s.mean, 2.5, 1e-15);
        assert_close(s.std, (5.0f64 / 3.0).sqrt(), 1e-15);
        assert_close(s.std, 1.290_994_448_735_805_6, 1e-15);
        assert_eq!((s.min, s.max), (1.0, 4.0));
        assert_close(s.median, 2.5, 1e-15);
        assert_close(s.q1, 1.75, 1e-15);
        assert_close(s.q3, 3.25, 1e-15);
        assert_close(iqr(&[1.0, 2.0, 3.0, 4.0]).expect("non-empty"), 1.5, 1e-15);
    }

    #[test]
    fn stats_summary_of_single_value() {
        // n = 1: std is defined as 0 (not NaN from 0/0); every location statistic is the value.
        let s = summary(&[5.0]).expect("non-empty");
        let want = Summary {
            n: 1,
            mean: 5.0,
            std: 0.0,
            min: 5.0,
            median: 5.0,
            max: 5.0,
            q1: 5.0,
            q3: 5.0,
        };
        assert_eq!(s, want);
        assert_eq!(iqr(&[5.0]), Some(0.0));
    }

    #[test]
    fn stats_summary_odd_n_median_and_order_independence() {
        // [3, 1, 2]: median is the middle value 2; mean 2; std = sqrt((1 + 0 + 1) / 2) = 1.
        let s = summary(&[3.0, 1.0, 2.0]).expect("non-empty");
        assert_eq!((s.median, s.mean, s.std), (2.0, 2.0, 1.0));
        // Sums run over sorted values: any permutation gives a bit-identical summary.
        let x = [0.1, 0.7, 1e-3, 12.5, 0.2, 3.3, 0.30000000000000004];
        let mut y = x;
        y.reverse();
        y.swap(1, 4);
        assert_eq!(summary(&x), summary(&y));
    }

    #[test]
    fn stats_summary_rejects_empty_nan_inf() {
        assert_eq!(summary(&[]), None);
        assert_eq!(summary(&[1.0, f64::NAN]), None);
        assert_eq!(summary(&[1.0, f64::INFINITY]), None);
        assert_eq!(summary(&[f64::NEG_INFINITY, 1.0]), None);
        assert_eq!(iqr(&[]), None);
        assert_eq!(iqr(&[f64::NAN]), None);
    }

    #[test]
    fn stats_quantiles_of_known_vector() {
        // x = [10, 2, 38, 23, 38, 23, 21], sorted [2, 10, 21, 23, 23, 38, 38], n = 7, h = 6 p.
        //   p = 0    h = 0   -> 2
        //   p = 0.1  h = 0.6 -> 2 + 0.6 (10 - 2)    = 6.8
        //   p = 0.25 h = 1.5 -> 10 + 0.5 (21 - 10)  = 15.5
        //   p = 0.5  h = 3   -> 23
        //   p = 0.75 h = 4.5 -> 23 + 0.5 (38 - 23) = 30.5
        //   p = 0.9  h = 5.4 -> 38 + 0.4 (38 - 38) = 38
        //   p = 1    h = 6   -> 38
        // These are numpy's np.percentile(x, [0, 10, 25, 50, 75, 90, 100]) (default 'linear').
        let x = [10.0, 2.0, 38.0, 23.0, 38.0, 23.0, 21.0];
        let mut s = x.to_vec();
        s.sort_by(f64::total_cmp);
        let cases = [
            (0.0, 2.0),
            (0.1, 6.8),
            (0.25, 15.5),
            (0.5, 23.0),
            (0.75, 30.5),
            (0.9, 38.0),
            (1.0, 38.0),
        ];
        for (p, want) in cases {
            assert_close(quantile(&s, p), want, 1e-12);
        }
        // IQR = 30.5 - 15.5 = 15.
        assert_close(iqr(&x).expect("finite"), 15.0, 1e-12);

        // Even n: [1, 2, 3, 4, 5, 6], h = 5 p: p = 0.5 -> h = 2.5 -> 3.5 (mean of 3 and 4);
        // p = 0.2 -> h = 1 -> 2 exactly; p = 0.3 -> h = 1.5 -> 2.5.
        let e = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        assert_close(quantile(&e, 0.5), 3.5, 1e-15);
        assert_close(quantile(&e, 0.2), 2.0, 1e-15);
        assert_close(quantile(&e, 0.3), 2.5, 1e-15);
    }

    #[test]
    fn stats_quantile_edge_cases() {
        assert!(quantile(&[], 0.5).is_nan());
        assert!(quantile(&[1.0, 2.0], -0.1).is_nan());
        assert!(quantile(&[1.0, 2.0], 1.1).is_nan());
        assert!(quantile(&[1.0, 2.0], f64::NAN).is_nan());
        assert_eq!(quantile(&[7.0], 0.3), 7.0);
        // Exact at the ends and monotone in p.
        let s = [0.1, 0.2, 0.7, 1.3];
        assert_eq!(quantile(&s, 0.0), 0.1);
        assert_eq!(quantile(&s, 1.0), 1.3);
        let mut last = f64::NEG_INFINITY;
        for i in 0..=1000 {
            let q = quantile(&s, i as f64 / 1000.0);
            assert!(q >= last && (0.1..=1.3).contains(&q));
            last = q;
        }
    }

    #[test]
    fn stats_exact_distribution_3_3_by_hand() {
        // U1 = (sum of the first sample's ranks) - 6. The 20 rank sets of size 3 from 1..6 by sum:
        //   6 {123}; 7 {124}; 8 {125,134}; 9 {126,135,234}; 10 {136,145,235};
        //   11 {146,236,245}; 12 {156,246,345}; 13 {256,346}; 14 {356}; 15 {456}
        // so the counts of U = 0..=9 are 1 1 2 3 3 3 3 2 1 1 (total 20).
        let c = exact_u_counts(3, 3).expect("small");
        assert_eq!(c, vec![1, 1, 2, 3, 3, 3, 3, 2, 1, 1]);
    }

    #[test]
    fn stats_exact_distribution_matches_brute_force() {
        // Enumerate all C(n1 + n2, n1) assignments of ranks 1..=n to the first sample.
        for n1 in 1..=7usize {
            for n2 in 1..=7usize {
                let n = n1 + n2;
                let mut hist = vec![0u128; n1 * n2 + 1];
                for mask in 0u32..(1 << n) {
                    if mask.count_ones() as usize != n1 {
                        continue;
                    }
                    let r1: usize = (0..n).filter(|i| (mask >> i) & 1 == 1).map(|i| i + 1).sum();
                    hist[r1 - n1 * (n1 + 1) / 2] += 1;
                }
                let c = exact_u_counts(n1, n2).expect("small");
                assert_eq!(c, hist, "n1 = {n1}, n2 = {n2}");
                assert_eq!(c.iter().sum::<u128>(), binom(n as u128, n1 as u128));
            }
        }
        // The largest exact case: counts sum to C(100, 50) and are symmetric.
        let c = exact_u_counts(50, 50).expect("fits u128");
        assert_eq!(c.iter().sum::<u128>(), binom(100, 50));
        assert!(c.iter().eq(c.iter().rev()));
        // Order of the sizes does not matter.
        assert_eq!(exact_u_counts(2, 9), exact_u_counts(9, 2));
    }

    #[test]
    fn stats_exact_p_matches_brute_force_relabelling() {
        // For data without ties, relabel the pooled values in every possible way, count U1 by
        // pairs, and compare the two-sided p with mann_whitney's exact p.
        let data: [(&[f64], &[f64]); 4] = [
            (&[1.0, 2.0, 3.0], &[4.0, 5.0, 6.0]),
            (&[1.0, 3.0, 5.0], &[2.0, 4.0, 6.0]),
            (&[0.3, 9.1, 2.2, 7.7, 5.0], &[1.1, 0.2, 3.9, 4.4]),
            (
                &[10.0, 11.0, 12.5, 0.5, 13.0, 14.0],
                &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0],
            ),
        ];
        for (a, b) in data {
            let pooled: Vec<f64> = a.iter().chain(b).copied().collect();
            let n = pooled.len();
            let u_obs = u1_by_pairs(a, b);
            let (mut le, mut ge, mut total) = (0u64, 0u64, 0u64);
            for mask in 0u32..(1 << n) {
                if mask.count_ones() as usize != a.len() {
                    continue;
                }
                let (x, y): (Vec<f64>, Vec<f64>) = {
                    let (mut x, mut y) = (Vec::new(), Vec::new());
                    for (i, &v) in pooled.iter().enumerate() {
                        if (mask >> i) & 1 == 1 {
                            x.push(v);
                        } else {
                            y.push(v);
                        }
                    }
                    (x, y)
                };
                let u = u1_by_pairs(&x, &y);
                total += 1;
                le += u64::from(u <= u_obs);
                ge += u64::from(u >= u_obs);
            }
            let p_brute = (2.0 * le.min(ge) as f64 / total as f64).min(1.0);
            let m = mann_whitney(a, b).expect("valid");
            assert!(m.exact);
            assert_eq!(m.u1, u_obs);
            assert_close(m.p_two_sided, p_brute, 1e-15);
        }
    }

    #[test]
    fn stats_mann_whitney_separated_samples() {
        // a = [1,2,3], b = [4,5,6]: ranks of a are 1,2,3, R1 = 6, U1 = 6 - 3*4/2 = 0, U2 = 9.
        // Only one of the C(6,3) = 20 rank sets gives U = 0, so P(U <= 0) = 1/20 and the exact
        // two-sided p = 2/20 = 0.1.
        let m = mann_whitney(&[1.0, 2.0, 3.0], &[4.0, 5.0, 6.0]).expect("valid");
        assert_eq!((m.u1, m.u2, m.u), (0.0, 9.0, 0.0));
        assert!(m.exact);
        assert_close(m.p_two_sided, 0.1, 1e-15);
        // z (reported alongside): mu = 4.5, sigma^2 = 9/12 * 7 = 5.25, z = -(4.5 - 0.5)/sqrt(5.25).
        assert_close(m.z, -4.0 / 5.25f64.sqrt(), 1e-12);
    }

    #[test]
    fn stats_mann_whitney_interleaved_samples() {
        // a = [1,3,5], b = [2,4,6]: pooled ranks equal the values, R1 = 1 + 3 + 5 = 9,
        // U1 = 9 - 6 = 3 (pairs a > b: 3>2, 5>2, 5>4), U2 = 9 - 3 = 6.
        // From the 3x3 table (counts 1 1 2 3 3 3 3 2 1 1): P(U <= 3) = (1+1+2+3)/20 = 7/20,
        // P(U >= 3) = 1 - (1+1+2)/20 = 16/20; p = 2 * 7/20 = 0.7.
        let m = mann_whitney(&[1.0, 3.0, 5.0], &[2.0, 4.0, 6.0]).expect("valid");
        assert_eq!((m.u1, m.u2, m.u), (3.0, 6.0, 3.0));
        assert!(m.exact);
        assert_close(m.p_two_sided, 0.7, 1e-15);
        // A U at the centre of the distribution gives p = 1 (clamped from 2 * P > 1):
        // a = [1,4,5], b = [2,3,6] has R1 = 10, U1 = 4; P(U <= 4) = 10/20, P(U >= 4) = 16/20,
        // 2 * 10/20 = 1.
        let c = mann_whitney(&[1.0, 4.0, 5.0], &[2.0, 3.0, 6.0]).expect("valid");
        assert_eq!(c.u1, 4.0);
        assert_eq!(c.p_two_sided, 1.0);
    }

    #[test]
    fn stats_mann_whitney_with_ties() {
        // a = [1,2,2,3], b = [2,3,3,4], n1 = n2 = 4, n = 8. Pooled, sorted:
        //   1(a) | 2(a) 2(a) 2(b) | 3(a) 3(b) 3(b) | 4(b)
        //   rank 1 | ranks 2,3,4 -> 3 | ranks 5,6,7 -> 6 | rank 8
        // R1 = 1 + 3 + 3 + 6 = 13, U1 = 13 - 4*5/2 = 3; R2 = 3 + 6 + 6 + 8 = 23, U2 = 13.
        // (Pairs: a=1 wins 0; each a=2 ties b=2 -> 0.5, twice -> 1; a=3 beats 2 and ties 3,3 -> 2;
        // total 3. U1 + U2 = 16 = n1 n2.)
        // Tie groups of size 3 and 3: sum(t^3 - t) = 24 + 24 = 48, n (n - 1) = 56.
        // sigma^2 = 16/12 * (9 - 48/56) = 4/3 * 57/7 = 76/7 = 10.857142857, sigma = 3.2950179.
        // mu = 8, U1 - mu = -5, continuity-corrected -4.5, z = -4.5 / 3.2950179 = -1.365698.
        // Phi(1.36) = 0.913085, Phi(1.37) = 0.914657 (tables); linear interpolation at 0.5698:
        // Phi(1.365698) = 0.913085 + 0.5698 * 0.001572 = 0.913981, so Phi(-1.365698) = 0.086019
        // and p = 2 * 0.086019 = 0.1720 (4 d.p.). Ties, so the normal approximation is used.
        let m = mann_whitney(&[1.0, 2.0, 2.0, 3.0], &[2.0, 3.0, 3.0, 4.0]).expect("valid");
        assert_eq!((m.u1, m.u2, m.u), (3.0, 13.0, 3.0));
        assert!(!m.exact);
        let sigma = (76.0f64 / 7.0).sqrt();
        assert_close(sigma, 3.295_017_9, 1e-7);
        assert_close(m.z, -4.5 / sigma, 1e-12);
        assert_close(m.z, -1.365_698, 1e-6);
        assert_close(m.p_two_sided, 0.1720, 1e-4);
    }

    #[test]
    fn stats_all_values_tied() {
        // a = [2,2,2], b = [2,2]: one tie group of 5, every rank is 3, R1 = 9, U1 = 9 - 6 = 3,
        // U2 = 3 = mu. sigma^2 = 6/12 * (6 - (125 - 5)/20) = 0.5 * (6 - 6) = 0 -> p = 1, z = 0.
        let m = mann_whitney(&[2.0, 2.0, 2.0], &[2.0, 2.0]).expect("valid");
        assert_eq!((m.u1, m.u2, m.u), (3.0, 3.0, 3.0));
        assert_eq!((m.z, m.p_two_sided, m.exact), (0.0, 1.0, false));
        assert_eq!(vargha_delaney_a12(&[2.0, 2.0, 2.0], &[2.0, 2.0]), Some(0.5));
        // -0.0 and +0.0 are the same value and tie.
        let z = mann_whitney(&[-0.0, 0.0], &[0.0]).expect("valid");
        assert_eq!((z.u1, z.p_two_sided), (1.0, 1.0));
    }

    #[test]
    fn stats_mann_whitney_invalid_and_infinite_input() {
        assert_eq!(mann_whitney(&[], &[1.0]), None);
        assert_eq!(mann_whitney(&[1.0], &[]), None);
        assert_eq!(mann_whitney(&[1.0, f64::NAN], &[2.0]), None);
        assert_eq!(mann_whitney(&[1.0], &[f64::NAN]), None);
        assert_eq!(vargha_delaney_a12(&[], &[1.0]), None);
        assert_eq!(vargha_delaney_a12(&[f64::NAN], &[1.0]), None);
        // +inf ranks last: a = [1, 2, inf], b = [3, 4, 5] -> ranks 1, 2, 6, R1 = 9, U1 = 3.
        let m = mann_whitney(&[1.0, 2.0, f64::INFINITY], &[3.0, 4.0, 5.0]).expect("valid");
        assert_eq!(m.u1, 3.0);
        assert!(m.exact);
    }

    #[test]
    fn stats_mann_whitney_symmetry() {
        let cases: [(&[f64], &[f64]); 5] = [
            (&[1.0, 3.0, 5.0], &[2.0, 4.0, 6.0]),
            (&[1.0, 2.0, 2.0, 3.0], &[2.0, 3.0, 3.0, 4.0]),
            (&[0.5, 0.1, 0.9, 0.3, 0.35], &[0.2, 0.8, 0.7]),
            (&[1.0, 1.0, 5.0], &[2.0, 8.0, 8.0, 9.0, 1.0]),
            (&[4.0], &[1.0, 2.0]),
        ];
        for (a, b) in cases {
            let ab = mann_whitney(a, b).expect("valid");
            let ba = mann_whitney(b, a).expect("valid");
            let n1n2 = (a.len() * b.len()) as f64;
            assert_eq!(ab.p_two_sided, ba.p_two_sided);
            assert_eq!(ab.exact, ba.exact);
            assert_eq!(ab.u1 + ab.u2, n1n2);
            assert_eq!((ab.u1, ab.u2, ab.u), (ba.u2, ba.u1, ba.u));
            assert_eq!(ab.z, -ba.z);
            assert_eq!(ab.u1, u1_by_pairs(a, b));
            assert!((0.0..=1.0).contains(&ab.p_two_sided));
        }
    }

    #[test]
    fn stats_mann_whitney_large_uses_normal_approximation() {
        // a = 0, 2, ..., 118 and b = 1, 3, ..., 119 (60 each, no ties): a_i = 2i has rank 2i + 1,
        // R1 = sum_{i<60} (2i + 1) = 60^2 = 3600, U1 = 3600 - 60*61/2 = 1770, U2 = 1830.
        // mu = 1800, sigma^2 = 3600/12 * 121 = 36300, sigma = 190.52558883.
        // z = (1770 - 1800 + 0.5) / 190.52558883 = -29.5 / 190.52558883 = -0.15483484.
        // Phi(-0.15483484) = 0.43847576, p = 0.87695152.
        let a: Vec<f64> = (0..60).map(|i| 2.0 * i as f64).collect();
        let b: Vec<f64> = (0..60).map(|i| 2.0 * i as f64 + 1.0).collect();
        let m = mann_whitney(&a, &b).expect("valid");
        assert!(!m.exact);
        assert_eq!((m.u1, m.u2), (1770.0, 1830.0));
        assert_close(m.z, -29.5 / 36300f64.sqrt(), 1e-12);
        assert_close(m.z, -0.154_834_84, 1e-8);
        assert_close(m.p_two_sided, 0.876_951_52, 1e-7);
        // The exact distribution is still countable in u128 for 60 x 60 (C(120, 60) ~ 9.7e34);
        // the approximation agrees with it to about 5e-4 here (exact p = 0.87741).
        let exact = exact_p_two_sided(60, 60, 1770).expect("fits u128");
        assert_close(exact, 0.877_41, 1e-5);
        assert_close(m.p_two_sided, exact, 1e-3);

        // The boundary: 50 x 50 without ties is exact, 51 x 50 is not.
        let a50: Vec<f64> = (0..50).map(|i| 2.0 * i as f64).collect();
        let b50: Vec<f64> = (0..50).map(|i| 2.0 * i as f64 + 1.0).collect();
        let m50 = mann_whitney(&a50, &b50).expect("valid");
        assert!(m50.exact);
        let a51: Vec<f64> = (0..51).map(|i| 2.0 * i as f64).collect();
        assert!(!mann_whitney(&a51, &b50).expect("valid").exact);
        // At 50 x 50 the exact and normal p-values are close as well.
        let sigma = (2500.0f64 / 12.0 * 101.0).sqrt();
        let d = m50.u1 - 1250.0;
        let p_normal = 2.0 * normal_cdf(-(d.abs() - 0.5) / sigma);
        assert_close(m50.p_two_sided, p_normal, 1e-3);
    }

    #[test]
    fn stats_a12_values() {
        // a = [1,2,3] below b = [4,5,6]: no pair with a > b, A12 = 0; reversed, all 9 pairs win.
        assert_eq!(
            vargha_delaney_a12(&[1.0, 2.0, 3.0], &[4.0, 5.0, 6.0]),
            Some(0.0)
        );
        assert_eq!(
            vargha_delaney_a12(&[4.0, 5.0, 6.0], &[1.0, 2.0, 3.0]),
            Some(1.0)
        );
        // a = [1,2,2], b = [2,2,3]: a = 1 wins 0, ties 0; each a = 2 ties b = 2 twice (4 ties in
        // all) and loses to 3; wins 0. A12 = (0 + 0.5 * 4) / 9 = 2/9.
        // By ranks: 1 -> 1, the four 2s -> 3.5, 3 -> 6; R1 = 8, (8/3 - 2) / 3 = 2/9.
        let a12 = vargha_delaney_a12(&[1.0, 2.0, 2.0], &[2.0, 2.0, 3.0]).expect("valid");
        assert_close(a12, 2.0 / 9.0, 1e-15);
        // Minimisation reading: a gives smaller values, A12 < 0.5, a is better.
        assert!(a12 < 0.5);
    }

    #[test]
    fn stats_a12_consistent_with_u() {
        let cases: [(&[f64], &[f64]); 4] = [
            (&[1.0, 2.0, 2.0, 3.0], &[2.0, 3.0, 3.0, 4.0]),
            (&[1.0, 3.0, 5.0], &[2.0, 4.0, 6.0]),
            (&[0.5, 0.1, 0.9, 0.3, 0.35], &[0.2, 0.8, 0.7, 0.35]),
            (&[7.0], &[7.0, 8.0]),
        ];
        for (a, b) in cases {
            let m = mann_whitney(a, b).expect("valid");
            let a12 = vargha_delaney_a12(a, b).expect("valid");
            let n1n2 = (a.len() * b.len()) as f64;
            assert_close(a12, m.u1 / n1n2, 1e-15);
            assert_close(a12, u1_by_pairs(a, b) / n1n2, 1e-15);
            // A12(a, b) + A12(b, a) = 1.
            let ba = vargha_delaney_a12(b, a).expect("valid");
            assert_close(a12 + ba, 1.0, 1e-15);
        }
    }

    #[test]
    fn stats_a12_magnitude_thresholds() {
        let cases = [
            (0.5, "negligible"),
            (0.55, "negligible"),
            (0.45, "negligible"),
            (0.56, "small"),
            (0.44, "small"),
            (14.0 / 25.0, "small"),
            (0.63, "small"),
            (0.64, "medium"),
            (0.36, "medium"),
            (16.0 / 25.0, "medium"),
            (0.70, "medium"),
            (0.71, "large"),
            (0.29, "large"),
            (1.0 - 0.71, "large"),
            (71.0 / 100.0, "large"),
            (0.0, "large"),
            (1.0, "large"),
        ];
        for (a12, want) in cases {
            assert_eq!(a12_magnitude(a12), want, "A12 = {a12}");
        }
        assert_eq!(a12_magnitude(f64::NAN), "undefined");
    }

    #[test]
    fn stats_normal_cdf_known_values() {
        // Reference values (e.g. Abramowitz & Stegun Table 26.1, scipy.stats.norm.cdf).
        assert_eq!(normal_cdf(0.0), 0.5);
        assert_close(normal_cdf(1.96), 0.975_002_104_851_779_5, 1e-12);
        assert_close(normal_cdf(-3.0), 0.001_349_898_031_630_1, 1e-12);
        assert_close(normal_cdf(5.0), 0.999_999_713_348_428_1, 1e-12);
        assert_close(normal_cdf(-1.0), 0.158_655_253_931_457_05, 1e-12);
        assert_close(normal_cdf(1.0), 0.841_344_746_068_542_9, 1e-12);
        assert_close(normal_cdf(0.3), 0.617_911_422_188_952_6, 1e-12);
        assert_close(normal_cdf(-0.5), 0.308_537_538_725_986_9, 1e-12);
        // Relative accuracy in the lower tail (third erfc interval, |x| > 4).
        let rel = |got: f64, want: f64| ((got - want) / want).abs();
        assert!(rel(normal_cdf(-5.0), 2.866_515_718_791_939e-7) < 1e-12);
        assert!(rel(normal_cdf(-10.0), 7.619_853_024_160_526e-24) < 1e-12);
        // Limits and NaN.
        assert_eq!(normal_cdf(f64::NEG_INFINITY), 0.0);
        assert_eq!(normal_cdf(f64::INFINITY), 1.0);
        assert_eq!(normal_cdf(-40.0), 0.0);
        assert!(normal_cdf(f64::NAN).is_nan());
    }

    #[test]
    fn stats_normal_cdf_symmetric_and_monotone() {
        let mut last = 0.0;
        for i in -800..=800 {
            let z = i as f64 / 100.0;
            let p = normal_cdf(z);
            assert_close(p + normal_cdf(-z), 1.0, 1e-15);
            assert!(p >= last, "not monotone at {z}");
            last = p;
        }
    }
}
