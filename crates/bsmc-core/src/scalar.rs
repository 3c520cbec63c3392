//! The scalar abstraction: every type in the crate is generic over `T: Real`.

use nalgebra::RealField;

/// A real scalar usable by the controller: `f64` (default) or `f32` (for a
/// single-precision FPU such as the Cortex-M4F).
///
/// This is `nalgebra::RealField + Copy`; it is implemented for every such type.
pub trait Real: RealField + Copy {}

impl<T: RealField + Copy> Real for T {}

/// Converts an `f64` literal to `T`.
///
/// Used for constants only; with optimisation the conversion of a literal is
/// folded at compile time, so the `f32` path does no double-precision work.
#[inline(always)]
pub(crate) fn c<T: Real>(x: f64) -> T {
    nalgebra::convert(x)
}

/// `(sin x, cos x)`. For `T = f32` this is the single-precision routine of
/// [`crate::sincos_f32`] (without `std`, `libm::sincosf` computes in `f64`,
/// which a Cortex-M4F emulates in software); every other type keeps its own
/// `sin_cos`, so `f64` results are unchanged. The type test is on
/// `TypeId`s and folds away at compile time.
#[inline(always)]
pub(crate) fn sin_cos<T: Real>(x: T) -> (T, T) {
    if let Some(x32) = (&x as &dyn core::any::Any).downcast_ref::<f32>() {
        let (s, co) = crate::sincos_f32::sin_cos(*x32);
        return (nalgebra::convert(s), nalgebra::convert(co));
    }
    x.sin_cos()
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
