//! Small dense linear algebra the model needs and nalgebra does not give in the form we want:
//! the matrix exponential used by the exact discretisation.
//!
//! The exponential is computed by scaling and squaring with a Taylor series: the matrix is halved
//! until its 1-norm is at most 1/2, the series is summed to 20 terms (truncation below 1e-25
//! relative), and the result is squared back. For the 10x10 augmented matrices of the quarter car
//! this is accurate to a few ulps times the number of squarings, is deterministic, and costs a few
//! microseconds, paid once per design.
//!
//! A matrix whose 1-norm is not finite or exceeds [`MAX_NORM`] is refused with an error: the
//! halving would not end on an infinite norm, and past 2^64 the squarings lose every digit.
//!
//! Hand-written on purpose: the discretisation's bits are pinned by the golden results, and this
//! fixed sequence of operations gives the same bits on every machine and version, which a
//! library routine free to change its algorithm (nalgebra's Pade exponential) does not promise.

use nalgebra::SMatrix;

/// The largest 1-norm [`expm`] takes: 2^64 (64 squarings).
pub const MAX_NORM: f64 = 18_446_744_073_709_551_616.0;

/// Why [`expm`] refused a matrix.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ExpmError {
    /// An entry is NaN or infinite, or the 1-norm overflows.
    #[error("the matrix exponential's input is not finite (1-norm {0})")]
    NotFinite(f64),
    /// The 1-norm exceeds [`MAX_NORM`].
    #[error("the matrix exponential's input has 1-norm {0:e}, above 2^64")]
    TooLarge(f64),
}

/// A matrix exponential that cannot be taken is a failure of the computation.
impl crate::error::BadInput for ExpmError {
    fn is_bad_input(&self) -> bool {
        false
    }
}

/// exp(a) for a square static matrix; an error for a non-finite matrix or a 1-norm above
/// [`MAX_NORM`]. A finite result is not promised for a large norm (the squarings may overflow);
/// the caller checks what it computes from it.
pub fn expm<const N: usize>(a: &SMatrix<f64, N, N>) -> Result<SMatrix<f64, N, N>, ExpmError> {
    // A NaN entry makes its column sum NaN, which f64::max would skip: test every entry.
    if a.iter().any(|v| !v.is_finite()) {
        return Err(ExpmError::NotFinite(f64::NAN));
    }
    let norm = (0..N)
        .map(|j| (0..N).map(|i| a[(i, j)].abs()).sum::<f64>())
        .fold(0.0_f64, f64::max);
    if !norm.is_finite() {
        return Err(ExpmError::NotFinite(norm));
    }
    if norm > MAX_NORM {
        return Err(ExpmError::TooLarge(norm));
    }
    let mut squarings = 0_i32;
    let mut scaled_norm = norm;
    while scaled_norm > 0.5 {
        scaled_norm *= 0.5;
        squarings += 1;
    }
    let s = a * 2.0_f64.powi(-squarings);
    let mut result = SMatrix::<f64, N, N>::identity();
    let mut term = SMatrix::<f64, N, N>::identity();
    for k in 1..=20 {
        term = term * s / (k as f64);
        result += term;
    }
    for _ in 0..squarings {
        result = result * result;
    }
    Ok(result)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Matrix3};

    fn expm<const N: usize>(a: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
        super::expm(a).expect("a finite matrix of a small norm")
    }

    #[test]
    fn exp_of_zero_is_identity() {
        assert_eq!(expm(&Matrix3::<f64>::zeros()), Matrix3::identity());
    }

    #[test]
    fn exp_of_rotation_generator_is_rotation() {
        let th = 2.7_f64;
        let a = Matrix2::new(0.0, -th, th, 0.0);
        let e = expm(&a);
        let r = Matrix2::new(th.cos(), -th.sin(), th.sin(), th.cos());
        assert!((e - r).abs().max() < 1e-14, "{e} vs {r}");
    }

    #[test]
    fn exp_of_nilpotent_is_polynomial() {
        // exp([[0,1],[0,0]] t) = [[1,t],[0,1]] exactly.
        let a = Matrix2::new(0.0, 3.5, 0.0, 0.0);
        let e = expm(&a);
        assert_eq!(e, Matrix2::new(1.0, 3.5, 0.0, 1.0));
    }

    #[test]
    fn exp_of_diagonal_with_large_norm() {
        let a = Matrix2::new(-40.0, 0.0, 0.0, 3.0);
        let e = expm(&a);
        assert!(((e[(0, 0)] - (-40.0_f64).exp()) / (-40.0_f64).exp()).abs() < 1e-10);
        assert!(((e[(1, 1)] - 3.0_f64.exp()) / 3.0_f64.exp()).abs() < 1e-13);
    }

    #[test]
    fn exp_of_a_non_finite_matrix_is_an_error_not_a_hang() {
        for bad in [f64::INFINITY, f64::NEG_INFINITY, f64::NAN] {
            let a = Matrix2::new(0.0, bad, 1.0, 0.0);
            assert!(
                matches!(super::expm(&a), Err(ExpmError::NotFinite(_))),
                "{bad}"
            );
        }
        // Finite entries whose column sum overflows.
        let a = Matrix2::new(f64::MAX, 0.0, f64::MAX, 0.0);
        assert!(matches!(super::expm(&a), Err(ExpmError::NotFinite(_))));
    }

    #[test]
    fn exp_of_a_huge_norm_is_an_error() {
        for big in [1e20, 1e300, f64::MAX] {
            let a = Matrix2::new(-big, 0.0, 0.0, 0.0);
            assert!(
                matches!(super::expm(&a), Err(ExpmError::TooLarge(_))),
                "{big}"
            );
        }
        // The largest accepted norm still returns (64 squarings).
        let a = Matrix2::new(-MAX_NORM, 0.0, 0.0, 0.0);
        assert!(super::expm(&a).is_ok());
    }
}
