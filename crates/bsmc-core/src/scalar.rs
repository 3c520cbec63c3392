//! The scalar abstraction: every type in the crate is generic over `T: Real`.

use nalgebra::RealField;

/// A real scalar usable by the controller: `f64` (default) or `f32` (for a
/// single-precision FPU such as the Cortex-M4F).
///
/// `nalgebra::RealField + Copy`, implemented for exactly these two types
/// (the trait is sealed): each brings its own `sin_cos`, so that `f32`
/// never goes through double precision.
pub trait Real: RealField + Copy + sealed::Sealed {
    /// `(sin x, cos x)` in this precision.
    #[doc(hidden)]
    fn sin_cos_in_precision(self) -> (Self, Self);
}

mod sealed {
    pub trait Sealed {}
    impl Sealed for f32 {}
    impl Sealed for f64 {}
}

impl Real for f64 {
    #[inline(always)]
    fn sin_cos_in_precision(self) -> (f64, f64) {
        <f64 as nalgebra::ComplexField>::sin_cos(self)
    }
}

// Without `std`, `libm::sincosf` computes in `f64`, which a Cortex-M4F
// emulates in software: `f32` uses the crate's single-precision routine
// (`sincos_f32`).
impl Real for f32 {
    #[inline(always)]
    fn sin_cos_in_precision(self) -> (f32, f32) {
        crate::sincos_f32::sin_cos(self)
    }
}

/// Converts an `f64` literal to `T`.
///
/// Used for constants only; with optimisation the conversion of a literal is
/// folded at compile time, so the `f32` path does no double-precision work.
#[inline(always)]
pub(crate) fn c<T: Real>(x: f64) -> T {
    nalgebra::convert(x)
}

/// `(sin x, cos x)` in `T`'s own precision (see [`Real`]).
#[inline(always)]
pub(crate) fn sin_cos<T: Real>(x: T) -> (T, T) {
    x.sin_cos_in_precision()
}

/// `min(max(x, lo), hi)` that never panics (unlike `f64::clamp` with `lo > hi`)
/// and maps NaN to `lo`.
#[inline]
pub(crate) fn clamp<T: Real>(x: T, lo: T, hi: T) -> T {
    if x > hi {
        hi
    } else if x >= lo {
        x
    } else {
        lo
    }
}

/// Saturation function `sat(x) = clamp(x, -1, 1)`.
#[inline]
pub(crate) fn sat<T: Real>(x: T) -> T {
    clamp(x, -T::one(), T::one())
}

/// `1` if `x > 0`, `-1` if `x < 0`, `0` otherwise (also for NaN).
#[inline]
pub(crate) fn sgn<T: Real>(x: T) -> T {
    if x > T::zero() {
        T::one()
    } else if x < T::zero() {
        -T::one()
    } else {
        T::zero()
    }
}
