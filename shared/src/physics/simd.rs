//! `L` f64 lanes operated on together: the value type of the batched kernel ([`crate::physics::batch`]).
//!
//! Every operation is a loop over the lanes with no dependence between them, which the compiler
//! turns into one SIMD instruction per register's worth of lanes. Each lane gets exactly the
//! IEEE operation its scalar counterpart would (no fused multiply-add, no reassociation), so
//! a lane computes the bits the scalar code computes.
//!
//! Hand-written rather than `std::simd` (unstable) or a SIMD crate: the batched kernel must give
//! the scalar path's bits on every instruction set, which needs exact control of each
//! operation (no FMA contraction, no reordered reductions); plain arrays in loops give that and
//! still compile to one vector instruction per register on AVX2 and AVX-512.

use std::ops::{Add, AddAssign, Div, Mul, Sub};

/// The environment variable that forces the kernels' instruction set: `baseline`, `avx2` or
/// `avx512`.
pub const ISA_ENV: &str = "RIDEGA_ISA";

/// An instruction set a kernel is compiled for (chosen at run time, see [`dispatch`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Isa {
    /// What every x86-64 (or other) CPU has: SSE2 on x86-64.
    Baseline,
    /// AVX2 (256-bit vectors).
    Avx2,
    /// AVX-512F (512-bit vectors).
    Avx512,
}

impl Isa {
    /// Name for benchmark output: `baseline`, `avx2`, `avx512`.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Baseline => "baseline",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }

    /// Whether this CPU can run the instruction set.
    pub fn supported(self) -> bool {
        match self {
            Isa::Baseline => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// Every instruction set this CPU can run, narrowest first.
    pub fn available() -> Vec<Isa> {
        [Isa::Baseline, Isa::Avx2, Isa::Avx512]
            .into_iter()
            .filter(|i| i.supported())
            .collect()
    }

    /// The instruction set the kernels use: the one [`ISA_ENV`] names when it is set (and
    /// valid, see [`Isa::from_env`]), otherwise the widest this CPU can run. Every set gives the
    /// same bits, so forcing one (cluster nodes differ) changes speed only.
    pub fn best() -> Isa {
        // Asked once per batch and scenario: decided once.
        static BEST: std::sync::OnceLock<Isa> = std::sync::OnceLock::new();
        *BEST.get_or_init(|| {
            Isa::from_env()
                .ok()
                .flatten()
                .unwrap_or_else(|| Isa::available().into_iter().max().unwrap_or(Isa::Baseline))
        })
    }

    /// The instruction set [`ISA_ENV`] forces: `None` when unset; an error naming the variable
    /// and its value when it names no set or one this CPU lacks (the binaries check it at
    /// start and exit with code 2).
    pub fn from_env() -> Result<Option<Isa>, IsaError> {
        let Ok(v) = std::env::var(ISA_ENV) else {
            return Ok(None);
        };
        let isa = match v.trim() {
            "baseline" => Isa::Baseline,
            "avx2" => Isa::Avx2,
            "avx512" => Isa::Avx512,
            other => return Err(IsaError::Unknown(other.to_string())),
        };
        if !isa.supported() {
            return Err(IsaError::Unsupported {
                isa: isa.name(),
                available: Isa::available()
                    .iter()
                    .map(|i| i.name())
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        }
        Ok(Some(isa))
    }
}

/// An instruction set [`ISA_ENV`] asks for that cannot be used; the message names the variable
/// and its value.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum IsaError {
    /// A value that names no instruction set.
    #[error("{ISA_ENV}={0}: not an instruction set (baseline, avx2 or avx512)")]
    Unknown(String),
    /// An instruction set this CPU lacks.
    #[error("{ISA_ENV}={isa}: this CPU cannot run it (it can: {available})")]
    Unsupported {
        /// The set asked for.
        isa: &'static str,
        /// The sets this CPU can run, comma-separated.
        available: String,
    },
}

impl crate::error::BadInput for IsaError {
    fn is_bad_input(&self) -> bool {
        true
    }
}

/// A computation that [`dispatch`] runs compiled for an instruction set. Implementations mark
/// `run` (and the loop it calls) `#[inline(always)]`, so that each instruction set's copy is
/// compiled with that set's vectors. The lane types perform the same IEEE operations on every
/// set (no fused multiply-add, no reassociation), so the copies return the same bits.
pub trait Kernel {
    /// What the computation returns.
    type Output;
    /// The computation.
    fn run(self) -> Self::Output;
}

/// The one instruction-set dispatcher of the crate: runs `k` compiled for `isa` when this CPU
/// has it, otherwise for the baseline (SSE2 on x86-64).
#[allow(unsafe_code)]
pub fn dispatch<K: Kernel>(isa: Isa, k: K) -> K::Output {
    match isa {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `supported` detected AVX-512F on this CPU (std caches the detection).
        Isa::Avx512 if isa.supported() => unsafe { run_avx512(k) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `supported` detected AVX2 on this CPU.
        Isa::Avx2 if isa.supported() => unsafe { run_avx2(k) },
        _ => k.run(),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn run_avx512<K: Kernel>(k: K) -> K::Output {
    k.run()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn run_avx2<K: Kernel>(k: K) -> K::Output {
    k.run()
}

/// `L` lanes of f64, aligned for 512-bit loads.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(64))]
pub struct F64s<const L: usize>(pub [f64; L]);

/// `L` lane flags (the result of a lane comparison).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Mask<const L: usize>(pub [bool; L]);

impl<const L: usize> F64s<L> {
    /// Every lane `v`.
    #[inline(always)]
    pub fn splat(v: f64) -> F64s<L> {
        F64s([v; L])
    }

    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> F64s<L> {
        let mut o = self.0;
        for v in o.iter_mut() {
            *v = f(*v);
        }
        F64s(o)
    }

    #[inline(always)]
    fn zip(self, r: F64s<L>, f: impl Fn(f64, f64) -> f64) -> F64s<L> {
        let mut o = self.0;
        for (a, b) in o.iter_mut().zip(r.0.iter()) {
            *a = f(*a, *b);
        }
        F64s(o)
    }

    /// |x| per lane.
    #[inline(always)]
    pub fn abs(self) -> F64s<L> {
        self.map(f64::abs)
    }

    /// [`f64::max`] per lane (a NaN operand gives the other one).
    #[inline(always)]
    pub fn max(self, r: F64s<L>) -> F64s<L> {
        self.zip(r, f64::max)
    }

    /// Per lane: `r` where `r > self`, else `self` (a NaN `r` keeps `self`).
    #[inline(always)]
    pub fn keep_larger(self, r: F64s<L>) -> F64s<L> {
        self.zip(r, |a, b| if b > a { b } else { a })
    }

    /// Lanes that are NaN.
    #[inline(always)]
    pub fn is_nan(self) -> Mask<L> {
        let mut m = [false; L];
        for (f, v) in m.iter_mut().zip(self.0) {
            *f = v.is_nan();
        }
        Mask(m)
    }

    /// Lanes where `self < r`.
    #[inline(always)]
    pub fn lt(self, r: F64s<L>) -> Mask<L> {
        let mut m = [false; L];
        for ((f, a), b) in m.iter_mut().zip(self.0).zip(r.0) {
            *f = a < b;
        }
        Mask(m)
    }

    /// Lanes where `self > r`.
    #[inline(always)]
    pub fn gt(self, r: F64s<L>) -> Mask<L> {
        r.lt(self)
    }
}

impl<const L: usize> Mask<L> {
    /// No lane set.
    #[inline(always)]
    pub fn none() -> Mask<L> {
        Mask([false; L])
    }

    /// Lane-wise or.
    #[inline(always)]
    pub fn or(self, r: Mask<L>) -> Mask<L> {
        let mut o = self.0;
        for (a, b) in o.iter_mut().zip(r.0) {
            *a |= b;
        }
        Mask(o)
    }

    /// Whether any lane is set.
    #[inline(always)]
    pub fn any(self) -> bool {
        self.0.iter().fold(false, |a, &b| a | b)
    }
}

macro_rules! binop {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const L: usize> $tr for F64s<L> {
            type Output = F64s<L>;
            #[inline(always)]
            fn $f(self, r: F64s<L>) -> F64s<L> {
                self.zip(r, |a, b| a $op b)
            }
        }
        impl<const L: usize> $tr<f64> for F64s<L> {
            type Output = F64s<L>;
            #[inline(always)]
            fn $f(self, r: f64) -> F64s<L> {
                self.map(|a| a $op r)
            }
        }
    };
}

binop!(Add, add, +);
binop!(Sub, sub, -);
binop!(Mul, mul, *);
binop!(Div, div, /);

impl<const L: usize> Sub<F64s<L>> for f64 {
    type Output = F64s<L>;
    #[inline(always)]
    fn sub(self, r: F64s<L>) -> F64s<L> {
        r.map(|b| self - b)
    }
}

impl<const L: usize> AddAssign for F64s<L> {
    #[inline(always)]
    fn add_assign(&mut self, r: F64s<L>) {
        *self = *self + r;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lane_operations_are_the_scalar_operations() {
        let a = F64s([1.5, -2.0, 0.1, f64::NAN]);
        let b = F64s([0.3, 4.0, -0.7, 1.0]);
        for l in 0..3 {
            assert_eq!((a + b).0[l], a.0[l] + b.0[l]);
            assert_eq!((a - b).0[l], a.0[l] - b.0[l]);
            assert_eq!((a * b).0[l], a.0[l] * b.0[l]);
            assert_eq!((a / b).0[l], a.0[l] / b.0[l]);
            assert_eq!((a * 0.1).0[l], a.0[l] * 0.1);
            assert_eq!((0.1 - a).0[l], 0.1 - a.0[l]);
        }
        assert_eq!(a.abs().0[1], 2.0);
        assert_eq!(a.max(b).0[3], 1.0, "f64::max ignores a NaN");
        assert_eq!(b.keep_larger(a).0, [1.5, 4.0, 0.1, 1.0]);
        assert_eq!(a.is_nan().0, [false, false, false, true]);
        assert_eq!(a.lt(b).0, [false, true, false, false]);
        assert!(a.gt(b).or(Mask::none()).any());
        assert!(!Mask::<4>::none().any());
    }
}
