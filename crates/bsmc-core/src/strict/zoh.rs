//! Exact zero-order-hold discretisation of a linear system `x' = A x + u`
//! (`u` held over the period), and a Schur test, with fixed-size matrices,
//! bounded loops and no allocation (they run once, in `new()`).

use nalgebra::SMatrix;

use crate::scalar::{c, Real};

/// `(Phi, Gamma)` with `Phi = e^{A T}` and `Gamma = int_0^T e^{A s} ds`, so
/// that `x(T) = Phi x(0) + Gamma u` for a held `u`.
///
/// Scaling and squaring: the pair is computed for `h = T / 2^k` (`||A h||_1
/// <= 1/2`) by its Taylor series to 24 terms, then doubled `k` times with
/// `Phi_2h = Phi_h^2`, `Gamma_2h = (I + Phi_h) Gamma_h`. No inverse of `A`
/// is needed, so a singular `A` (a pure chain of integrators) is fine.
/// `None` if `A T` is not finite or too large to scale (`k > 200`).
pub fn zoh<T: Real, const D: usize>(
    a: &SMatrix<T, D, D>,
    dt: T,
) -> Option<(SMatrix<T, D, D>, SMatrix<T, D, D>)> {
    let norm = norm1(a) * dt;
    if !norm.is_finite() {
        return None;
    }
    let half = c::<T>(0.5);
    let mut k = 0u32;
    let mut h = dt;
    while norm1(a) * h > half {
        h *= half;
        k += 1;
        if k > 200 {
            return None;
        }
    }
    let ah = a * h;
    let eye = SMatrix::<T, D, D>::identity();
    // Phi = sum (Ah)^j / j!,  Gamma = h sum (Ah)^j / (j+1)!
    let mut term = eye;
    let mut phi = eye;
    let mut gamma = eye;
    for j in 1..24u32 {
        term = term * ah / c::<T>(f64::from(j));
        phi += term;
        gamma += term / c::<T>(f64::from(j + 1));
    }
    gamma *= h;
    for _ in 0..k {
        gamma = (eye + phi) * gamma;
        phi = phi * phi;
    }
    (phi.iter().chain(gamma.iter()).all(|x| x.is_finite())).then_some((phi, gamma))
}

/// The induced 1-norm (largest absolute column sum).
pub fn norm1<T: Real, const D: usize>(a: &SMatrix<T, D, D>) -> T {
    a.column_iter().fold(T::zero(), |m, col| {
        m.max(col.iter().fold(T::zero(), |s, x| s + x.abs()))
    })
}

/// An estimate of the spectral radius of `phi` and whether it is below 1
/// (Schur stable): `rho = lim ||Phi^m||^(1/m)` (Gelfand), evaluated at
/// `m = 2^j` by repeated squaring, `j <= 48`. `Phi` is Schur iff some power
/// has norm below 1; the estimate is an upper bound that tightens with `m`.
pub fn schur<T: Real, const D: usize>(phi: &SMatrix<T, D, D>) -> (T, bool) {
    let mut p = *phi;
    let mut m = T::one();
    let mut best = norm1(&p);
    for _ in 0..48 {
        // (checked entry by entry: `max` would step over a NaN from inf - inf)
        if !p.iter().all(|x| x.is_finite()) {
            return (best.max(T::one()), false);
        }
        let n = norm1(&p);
        let est = if n > T::zero() {
            nalgebra::ComplexField::powf(n, T::one() / m)
        } else {
            T::zero()
        };
        best = best.min(est);
        if n < T::one() {
            return (best, true);
        }
        p = p * p;
        m += m;
    }
    (best, false)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use nalgebra::Matrix2;

    #[test]
    fn zoh_of_a_double_integrator_and_a_damped_oscillator() {
        let a = Matrix2::new(0.0, 1.0, 0.0, 0.0);
        let (phi, gamma) = zoh(&a, 0.1).unwrap();
        assert!((phi - Matrix2::new(1.0, 0.1, 0.0, 1.0)).norm() < 1e-15);
        assert!((gamma - Matrix2::new(0.1, 0.005, 0.0, 0.1)).norm() < 1e-15);
        // a stiff stable system: compare with fine forward-Euler integration
        let a = Matrix2::new(-2000.0, 1.0, -3.0e6, -10.0);
        let dt = 1e-3;
        let (phi, gamma) = zoh(&a, dt).unwrap();
        let (mut x, mut g) = (Matrix2::identity(), Matrix2::zeros());
        let n = 200_000;
        let h = dt / n as f64;
        for _ in 0..n {
            g += x * h;
            x += a * x * h;
        }
        assert!((phi - x).norm() < 1e-3 * x.norm().max(1e-9), "{phi} {x}");
        assert!((gamma - g).norm() < 1e-3 * g.norm(), "{gamma} {g}");
        let (rho, stable) = schur(&phi);
        assert!(stable && rho < 1.0);
    }

    #[test]
    fn schur_rejects_an_unstable_matrix() {
        // a power overflows (inf - inf = NaN in the next product): not Schur
        let big = Matrix2::new(0.7, -470.0, 9e-4, 0.84);
        assert!(!schur(&big).1, "{:?}", schur(&big));
        let (rho, stable) = schur(&Matrix2::new(0.5, 10.0, 0.0, 1.01));
        assert!(!stable && rho > 1.0 && rho < 1.02, "{rho}");
        let (rho, stable) = schur(&Matrix2::new(0.9, 100.0, 0.0, 0.95));
        assert!(stable && rho < 1.0, "{rho}");
    }
}
