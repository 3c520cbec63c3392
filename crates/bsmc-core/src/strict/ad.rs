//! Forward-mode automatic differentiation for the order-`n` law: nested
//! dual numbers of fixed size, no heap, `no_std`.
//!
//! The exact mode needs, at step `i`, the derivative of `lam_(i-1)` along
//! the estimated dynamics (`Omega_i`) and its partial with respect to `y`
//! (the nonlinear damping). Both are first-order directional derivatives of
//! `lam_(i-1)` as a function of the extended state `X`: along `F(X)` (the
//! estimated vector field) and along `e_y`. A [`Dual2`] carries a value and
//! those two tangents. `lam_(i-1)` itself contains the same two derivatives of
//! `lam_(i-2)`, so it is evaluated on `Dual2<Dual2<..>>`: the nesting depth
//! is `n - 1` and every mixed partial of the paper's `(40)` comes out of
//! the chain rule, none written by hand.

use core::ops::{Add, Div, Mul, Neg, Sub};

use crate::scalar::{sin_cos, Real};

/// A number the law can be evaluated on: a real `T` or a nested [`Dual2`]
/// over `T`.
pub trait Ad<T: Real>:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// A constant (all tangents zero).
    fn cst(x: T) -> Self;
    /// A quantity at `v` moving at the constant rate `rate` along the
    /// estimated dynamics: `v` with tangent `rate` along `F` at every
    /// nesting level (and 0 along `y`). An adaptive estimate, whose rate is
    /// the previous sample's update.
    fn with_rate(v: T, rate: T) -> Self;
    /// The innermost real value (for branches: `|x|`, `upsilon`).
    fn re(&self) -> T;
    /// `self * k` for a real `k`.
    fn scale(self, k: T) -> Self;
    /// `e^self`.
    fn exp(self) -> Self;
    /// `(sin self, cos self)`.
    fn sin_cos(self) -> (Self, Self);
    /// `tanh self`.
    fn tanh(self) -> Self;
    /// `u(self)` for a univariate `u` with a known derivative: on a dual
    /// number the tangents are multiplied by `u'(value)` (one product per
    /// tangent instead of the chain rule through `u`'s operations). Also
    /// returns the real value of `u`'s auxiliary output.
    fn apply<U: Univariate<T>>(self, u: &U) -> (Self, T);
    /// `|self|`, differentiated as `sgn(re) self` (the derivative at 0 is
    /// taken as that of `+x`).
    #[inline]
    fn abs(self) -> Self {
        if self.re() < T::zero() {
            -self
        } else {
            self
        }
    }
}

/// A function of one variable with its derivative, evaluable on any [`Ad`] number.
pub trait Univariate<T: Real> {
    /// `(u(x), u'(x), aux(x))`: the value, the derivative, and an
    /// intermediate the caller wants to reuse (only its real value is kept).
    fn value_and_derivative<S: Ad<T>>(&self, x: S) -> (S, S, S);
}

impl<T: Real> Ad<T> for T {
    #[inline(always)]
    fn with_rate(v: T, _rate: T) -> Self {
        v
    }
    #[inline(always)]
    fn apply<U: Univariate<T>>(self, u: &U) -> (Self, T) {
        let (v, _, aux) = u.value_and_derivative(self);
        (v, aux)
    }
    #[inline(always)]
    fn cst(x: T) -> Self {
        x
    }
    #[inline(always)]
    fn re(&self) -> T {
        *self
    }
    #[inline(always)]
    fn scale(self, k: T) -> Self {
        self * k
    }
    #[inline(always)]
    fn exp(self) -> Self {
        nalgebra::ComplexField::exp(self)
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        sin_cos(self)
    }
    #[inline(always)]
    fn tanh(self) -> Self {
        nalgebra::ComplexField::tanh(self)
    }
}

/// `v + a eps_F + b eps_y` with `eps_F^2 = eps_y^2 = eps_F eps_y = 0`: a value
/// and its derivatives along the estimated dynamics (`a`) and along the
/// measurement `y` (`b`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dual2<S> {
    /// The value.
    pub v: S,
    /// Derivative along the estimated dynamics `F(X)`.
    pub a: S,
    /// Partial derivative with respect to `y`.
    pub b: S,
}

impl<S: Copy> Dual2<S> {
    /// A value with the given tangents.
    #[inline(always)]
    pub fn new(v: S, a: S, b: S) -> Self {
        Self { v, a, b }
    }
}

impl<S: Add<Output = S>> Add for Dual2<S> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Dual2 {
            v: self.v + o.v,
            a: self.a + o.a,
            b: self.b + o.b,
        }
    }
}

impl<S: Sub<Output = S>> Sub for Dual2<S> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Dual2 {
            v: self.v - o.v,
            a: self.a - o.a,
            b: self.b - o.b,
        }
    }
}

impl<S: Neg<Output = S>> Neg for Dual2<S> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Dual2 {
            v: -self.v,
            a: -self.a,
            b: -self.b,
        }
    }
}

impl<S: Copy + Add<Output = S> + Mul<Output = S>> Mul for Dual2<S> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        Dual2 {
            v: self.v * o.v,
            a: self.a * o.v + self.v * o.a,
            b: self.b * o.v + self.v * o.b,
        }
    }
}

impl<S: Copy + Sub<Output = S> + Mul<Output = S> + Div<Output = S>> Div for Dual2<S> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        let q = self.v / o.v;
        Dual2 {
            v: q,
            a: (self.a - q * o.a) / o.v,
            b: (self.b - q * o.b) / o.v,
        }
    }
}

impl<T: Real, S: Ad<T>> Ad<T> for Dual2<S> {
    #[inline(always)]
    fn with_rate(v: T, rate: T) -> Self {
        Dual2 {
            v: S::with_rate(v, rate),
            a: S::cst(rate),
            b: S::cst(T::zero()),
        }
    }
    #[inline(always)]
    fn apply<U: Univariate<T>>(self, u: &U) -> (Self, T) {
        // the value on S by S's own operations (for S = T the same
        // operations as u alone), the tangents through u'
        let (v, d, aux) = u.value_and_derivative(self.v);
        (
            Dual2 {
                v,
                a: d * self.a,
                b: d * self.b,
            },
            aux.re(),
        )
    }
    #[inline(always)]
    fn cst(x: T) -> Self {
        let z = S::cst(T::zero());
        Dual2 {
            v: S::cst(x),
            a: z,
            b: z,
        }
    }
    #[inline(always)]
    fn re(&self) -> T {
        self.v.re()
    }
    #[inline(always)]
    fn scale(self, k: T) -> Self {
        Dual2 {
            v: self.v.scale(k),
            a: self.a.scale(k),
            b: self.b.scale(k),
        }
    }
    #[inline(always)]
    fn exp(self) -> Self {
        let e = self.v.exp();
        Dual2 {
            v: e,
            a: self.a * e,
            b: self.b * e,
        }
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = self.v.sin_cos();
        (
            Dual2 {
                v: s,
                a: self.a * c,
                b: self.b * c,
            },
            Dual2 {
                v: c,
                a: -(self.a * s),
                b: -(self.b * s),
            },
        )
    }
    #[inline(always)]
    fn tanh(self) -> Self {
        let t = self.v.tanh();
        let d = S::cst(T::one()) - t * t;
        Dual2 {
            v: t,
            a: self.a * d,
            b: self.b * d,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    type D = Dual2<f64>;
    type DD = Dual2<D>;

    fn f<S: Ad<f64>>(x: S, y: S) -> S {
        let (s, c) = (x * y).sin_cos();
        (x.exp() * s + c / (y * y + S::cst(1.0))).tanh() - (x - y).abs().scale(0.3)
    }

    fn fd(g: impl Fn(f64, f64) -> f64, x: f64, y: f64, dx: f64, dy: f64) -> f64 {
        let h = 1e-6;
        (g(x + h * dx, y + h * dy) - g(x - h * dx, y - h * dy)) / (2.0 * h)
    }

    #[test]
    fn first_derivatives_match_central_differences() {
        for &(x, y) in &[(0.3, -0.7), (-1.1, 0.4), (0.05, 2.0)] {
            let r = f(D::new(x, 1.0, 0.0), D::new(y, 0.0, 1.0));
            let g = |x, y| f::<f64>(x, y);
            assert!((r.v - g(x, y)).abs() < 1e-15);
            assert!((r.a - fd(g, x, y, 1.0, 0.0)).abs() < 1e-8, "{r:?}");
            assert!((r.b - fd(g, x, y, 0.0, 1.0)).abs() < 1e-8, "{r:?}");
        }
    }

    #[test]
    fn nested_duals_give_the_mixed_second_derivative() {
        let (x, y) = (0.3, -0.7);
        // inner tangent a: d/dx; outer tangent b: d/dy
        let xx = DD::new(D::new(x, 1.0, 0.0), D::new(0.0, 0.0, 0.0), D::cst(0.0));
        let yy = DD::new(D::new(y, 0.0, 0.0), D::cst(0.0), D::new(1.0, 0.0, 0.0));
        let r = f(xx, yy);
        let dfdx = |x: f64, y: f64| f(D::new(x, 1.0, 0.0), D::new(y, 0.0, 0.0)).a;
        let want = fd(dfdx, x, y, 0.0, 1.0);
        assert!((r.b.a - want).abs() < 1e-7, "{} vs {want}", r.b.a);
        assert!((r.v.a - dfdx(x, y)).abs() < 1e-14);
    }
}
