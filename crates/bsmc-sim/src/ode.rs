//! The plants' default integrator: Dormand–Prince 5(4) with error control
//! (issue 34). The link runs it on the same per-period kernel as its fixed
//! RK4 sub-steps (`plant/kernel.rs`), the plants of higher order on their
//! reference right-hand sides.
//!
//! Why: the fixed 0.1 ms RK4 sub-steps are sized for the few hundred
//! milliseconds in which the link moves fast and the bristle state is stiff
//! (`sigma0 |v| / g(v)` is 4e4 1/s at 1 rad/s); most of a run tracks a slow
//! reference with the link in stick or slow slip, where a step of a whole
//! 2 ms period is as accurate. An embedded pair estimates each step's local
//! error and sizes the next step to it, so the slow stretches take a few
//! long steps and the fast ones as many short ones as the error needs (at
//! the stiff bristle's explicit stability bound, `h sigma0 |v| / g` about
//! 3.3, the error control itself keeps the step stable).
//!
//! * The pair: Dormand & Prince (1980), the method of `ode45` and SciPy's
//!   `RK45`; seven stages, the last one at the step's end (first same as
//!   last: six new evaluations per accepted step). The solution advanced is
//!   the fifth-order one (local extrapolation).
//! * The error norm: the largest of `|err_i| / (atol_i + rtol max(|x_i|,
//!   |x_new_i|))` over the states, with [`Tolerance`]'s absolute
//!   tolerance scaled per state (angles in rad, velocities in rad/s, a
//!   current in A, the bristle deflection to its size `F_c / sigma0`); a
//!   step is accepted when it is at most 1.
//! * The step-size rule: `h_new = h min(5, max(0.2, 0.9 err^(-1/5)))`, at
//!   most 1 after a rejection (Hairer, Nørsett & Wanner, *Solving ODEs I*,
//!   II.4). The step carries from one period to the next; a period ends on a
//!   step (the last one shortened to reach it), because the voltage changes
//!   there.
//! * Bounded: a step at the floor `h_min` (the plants' `substep_secs /`
//!   [`STEP_FLOOR_DIVISOR`]) is accepted whatever its error, so a period
//!   takes at most `period / h_min` steps (at six evaluations each, no more
//!   than RK4's four for each of its at most [`crate::MAX_SPLIT`] pieces a
//!   sub-step), and past `4 period / h_min + 64` attempts every step is
//!   accepted; a non-finite error (a non-finite state) is accepted as it is
//!   and propagates, as with RK4.

/// The plants' shortest adaptive step is their `substep_secs` divided by
/// this: the stiff bristle's explicit stability bound at `|v|` up to about
/// 1,600 rad/s with the paper's friction, as far as RK4's split rule reaches.
pub(crate) const STEP_FLOOR_DIVISOR: f64 = 2048.0;

/// The error tolerances of the adaptive integrator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerance {
    /// Absolute tolerance on an angle (rad) per step; a velocity's is this
    /// per second (rad/s), a current's this in A, the bristle deflection's
    /// this times `F_c / (sigma0 rad)` (scaled to its size).
    pub absolute: f64,
    /// Relative tolerance on every state.
    pub relative: f64,
}

impl Default for Tolerance {
    fn default() -> Self {
        Self {
            absolute: 1e-10,
            relative: 0.0,
        }
    }
}

// Dormand–Prince 5(4) coefficients.
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const B1: f64 = 35.0 / 384.0;
const B3: f64 = 500.0 / 1113.0;
const B4: f64 = 125.0 / 192.0;
const B5: f64 = -2187.0 / 6784.0;
const B6: f64 = 11.0 / 84.0;
// b - b* (fifth minus fourth order weights)
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;

/// A state the adaptive integrator can advance: linear combinations and
/// the error norm, component by component.
pub(crate) trait OdeState: Copy {
    /// `x + h sum_j a_j k_j`.
    fn combine(x: &Self, h: f64, terms: &[(f64, &Self)]) -> Self;
    /// `max_i |e_i| / (atol_i + rtol max(|x0_i|, |x1_i|))`, NaN if any
    /// `e_i` or `x1_i` is NaN.
    fn error_norm(e: &Self, x0: &Self, x1: &Self, atol: &Self, rtol: f64) -> f64;
    /// Zero.
    fn zero() -> Self;
}

#[inline(always)]
pub(crate) fn ratio(e: f64, a: f64, rtol: f64, x0: f64, x1: f64) -> f64 {
    let r = e.abs() / (a + rtol * x0.abs().max(x1.abs()));
    // f64::max drops a NaN: carry it explicitly
    if e.is_nan() || x1.is_nan() {
        f64::NAN
    } else {
        r
    }
}

/// The largest of `ratio`s, NaN if one is.
#[inline(always)]
pub(crate) fn worst(rs: impl Iterator<Item = f64>) -> f64 {
    rs.fold(0.0, |m: f64, r| {
        if r.is_nan() || m.is_nan() {
            f64::NAN
        } else {
            m.max(r)
        }
    })
}

impl<const D: usize> OdeState for nalgebra::SVector<f64, D> {
    #[inline(always)]
    fn combine(x: &Self, h: f64, terms: &[(f64, &Self)]) -> Self {
        let mut s = Self::zeros();
        for (a, k) in terms {
            s.axpy(*a, k, 1.0);
        }
        x + s * h
    }
    #[inline(always)]
    fn error_norm(e: &Self, x0: &Self, x1: &Self, atol: &Self, rtol: f64) -> f64 {
        worst((0..D).map(|i| ratio(e[i], atol[i], rtol, x0[i], x1[i])))
    }
    fn zero() -> Self {
        Self::zeros()
    }
}

/// A right-hand side `x' = f(x)` held over a period.
///
/// A trait rather than a closure so that the link's kernel is inlined
/// into the FMA copy of `Plant::advance`: a closure is compiled on its own,
/// without the enclosing function's target features, and its `mul_add`s
/// would become calls to the C library's `fma`.
pub(crate) trait Rhs<S> {
    /// `f(x)`.
    fn eval(&self, x: &S) -> S;
}

/// A closure as a [`Rhs`].
pub(crate) struct FnRhs<F>(pub(crate) F);

impl<S, F: Fn(&S) -> S> Rhs<S> for FnRhs<F> {
    #[inline(always)]
    fn eval(&self, x: &S) -> S {
        (self.0)(x)
    }
}

/// The state of the adaptive integrator between periods.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Stepper {
    /// The next step to try (s).
    pub(crate) h: f64,
    /// Accepted steps so far.
    pub(crate) accepted: u64,
    /// Rejected steps so far.
    pub(crate) rejected: u64,
}

impl Stepper {
    pub(crate) fn new(h0: f64) -> Self {
        Self {
            h: h0,
            accepted: 0,
            rejected: 0,
        }
    }

    /// Advances `x` over `period` under the held right-hand side `f`,
    /// with steps no shorter than `h_min` unless the period's end needs one
    /// and absolute tolerances `atol` per state.
    #[inline(always)]
    pub(crate) fn advance<S: OdeState>(
        &mut self,
        rhs: &impl Rhs<S>,
        x: S,
        period: f64,
        h_min: f64,
        atol: &S,
        rtol: f64,
    ) -> S {
        let f = |x: &S| rhs.eval(x);
        let mut x = x;
        let mut k1 = f(&x);
        let mut t = 0.0;
        // `h` may have been left NaN or zero by a non-finite period: start over
        let mut h = if self.h.is_finite() && self.h > 0.0 {
            self.h
        } else {
            h_min.max(f64::MIN_POSITIVE)
        };
        let mut rejected_last = false;
        // at most period / h_min accepted steps, each after at most
        // log(h / h_min) / log(1 / 0.9) rejections: bounded
        // a hard cap on the attempts besides: past it every step is accepted
        let budget = 4.0 * (period / h_min).min(1e9) + 64.0;
        let mut attempts = 0.0;
        while t < period {
            attempts += 1.0;
            let remaining = period - t;
            // a step that would leave a sliver under 1 % of itself takes it too
            let last = h >= 0.99 * remaining;
            let hs = if last { remaining } else { h };
            let k2 = f(&S::combine(&x, hs, &[(A21, &k1)]));
            let k3 = f(&S::combine(&x, hs, &[(A31, &k1), (A32, &k2)]));
            let k4 = f(&S::combine(&x, hs, &[(A41, &k1), (A42, &k2), (A43, &k3)]));
            let k5 = f(&S::combine(
                &x,
                hs,
                &[(A51, &k1), (A52, &k2), (A53, &k3), (A54, &k4)],
            ));
            let k6 = f(&S::combine(
                &x,
                hs,
                &[(A61, &k1), (A62, &k2), (A63, &k3), (A64, &k4), (A65, &k5)],
            ));
            let x_new = S::combine(
                &x,
                hs,
                &[(B1, &k1), (B3, &k3), (B4, &k4), (B5, &k5), (B6, &k6)],
            );
            let k7 = f(&x_new);
            let e = S::combine(
                &S::zero(),
                hs,
                &[
                    (E1, &k1),
                    (E3, &k3),
                    (E4, &k4),
                    (E5, &k5),
                    (E6, &k6),
                    (E7, &k7),
                ],
            );
            let err = S::error_norm(&e, &x, &x_new, atol, rtol);
            // a NaN error (a non-finite state) is accepted: it propagates
            // at the floor (`h`, not `hs`: a last step shortened to the
            // period's end may exceed h_min by a rounding error)
            let accept = err <= 1.0 || err.is_nan() || h <= h_min || attempts > budget;
            // 0.9 err^(-1/5), between 0.2 and 5 (and 5 for err = 0)
            let factor = if err > 0.0 {
                (0.9 * err.powf(-0.2)).clamp(0.2, 5.0)
            } else {
                5.0
            };
            if accept {
                x = x_new;
                k1 = k7;
                t = if last { period } else { t + hs };
                self.accepted += 1;
                let grow = if rejected_last {
                    factor.min(1.0)
                } else {
                    factor
                };
                // a shortened last step does not shrink the next period's
                h = if last { h.max(hs * grow) } else { hs * grow }.max(h_min);
                rejected_last = false;
            } else {
                self.rejected += 1;
                h = (hs * factor).max(h_min);
                rejected_last = true;
            }
            if !h.is_finite() {
                h = h_min;
            }
        }
        self.h = h;
        x
    }
}

#[cfg(test)]
mod tests;
