//! Observer gains placed on the nominal model (MODEL.md section 9).

use nalgebra::{SMatrix, SVector};

use crate::scalar::Real;

/// Observer gains `K` that put every eigenvalue of `A - K e1^T` at `-p`,
/// where `A` is the nominal linear model (the chain plus `nominal.linear`):
/// Ackermann's formula `K = (A + p I)^N O^{-1} e_N` with the observability
/// matrix `O = [e1^T; e1^T A; ..]`, lower triangular with a unit diagonal
/// for a strict-feedback chain (so always invertible).
pub fn observer_gains_for<T: Real, const N: usize>(
    linear: &SMatrix<T, N, N>,
    p: T,
) -> Option<SVector<T, N>> {
    let mut a = *linear;
    for i in 0..N.saturating_sub(1) {
        if let Some(e) = a.get_mut((i, i + 1)) {
            *e += T::one();
        }
    }
    let mut o = SMatrix::<T, N, N>::zeros();
    let mut row = SMatrix::<T, 1, N>::zeros();
    if let Some(e) = row.get_mut(0) {
        *e = T::one();
    }
    for i in 0..N {
        o.set_row(i, &row);
        row *= a;
    }
    let shifted = a + SMatrix::<T, N, N>::identity() * p;
    let mut phi = SMatrix::<T, N, N>::identity();
    for _ in 0..N {
        phi *= shifted;
    }
    let mut e_n = SVector::<T, N>::zeros();
    if let Some(e) = e_n.get_mut(N - 1) {
        *e = T::one();
    }
    let v = o.solve_lower_triangular(&e_n)?;
    let k = phi * v;
    k.iter().all(|x| x.is_finite()).then_some(k)
}

/// Steady-state Kalman gains for the observer (MODEL.md section 10), as the
/// continuous gains `K` of (21) that [`crate::ObserverDiscretization::ZeroOrderHold`]
/// holds over the period.
///
/// The model is the zero-order hold of the nominal linear model `A` (the
/// chain plus `linear`), `x+ = Phi x + g w`, `y = x1 + v`, with the process
/// noise `w` a disturbance on `x_n'` held over the period (`g = Gamma e_n`,
/// variance `process_variance`) and `v` the measurement noise (variance
/// `measurement_variance`, e.g. `q^2/12 + sigma^2` for an encoder of
/// resolution `q` and white noise `sigma`). The prediction covariance `P`
/// solves the discrete Riccati equation
/// `P = Phi P Phi^T + Q - Phi P C^T (C P C^T + r)^-1 C P Phi^T` (by the
/// structure-preserving doubling algorithm, at most 80 doublings); the
/// predictor gain `L = Phi P C^T / (C P C^T + r)` puts the estimation error
/// on `x~+ = (Phi - L C) x~`, and `K = Gamma^-1 L` gives the same error
/// matrix `Phi - Gamma K e1^T` the law discretises.
///
/// `None` if a variance is not finite and positive, `dt` is not, the hold
/// cannot be computed or inverted, or the doubling does not converge.
pub fn kalman_gains_for<T: Real, const N: usize>(
    linear: &SMatrix<T, N, N>,
    dt: T,
    measurement_variance: T,
    process_variance: T,
) -> Option<SVector<T, N>> {
    let pos = |x: T| x.is_finite() && x > T::zero();
    if !(pos(dt) && pos(measurement_variance) && pos(process_variance)) {
        return None;
    }
    let mut a = *linear;
    for i in 0..N.saturating_sub(1) {
        if let Some(e) = a.get_mut((i, i + 1)) {
            *e += T::one();
        }
    }
    let (phi, gamma) = super::zoh::zoh(&a, dt)?;
    let g = gamma.column(N - 1).into_owned();
    let q = g * g.transpose() * process_variance;
    let mut c = SMatrix::<T, 1, N>::zeros();
    if let Some(e) = c.get_mut(0) {
        *e = T::one();
    }
    // SDA for X = A^T X (I + G X)^-1 A + H with A = Phi^T, G = C^T C / r, H = Q
    let eye = SMatrix::<T, N, N>::identity();
    let mut ak = phi.transpose();
    let mut gk = c.transpose() * c / measurement_variance;
    let mut hk = q;
    let mut converged = false;
    for _ in 0..80 {
        let w = (eye + gk * hk).try_inverse()?;
        let a_next = ak * w * ak;
        let g_next = gk + ak * w * gk * ak.transpose();
        let h_next = hk + ak.transpose() * hk * w * ak;
        let change = (h_next - hk).abs().max();
        let scale = h_next.abs().max();
        ak = a_next;
        gk = g_next;
        hk = h_next;
        if !scale.is_finite() {
            return None;
        }
        if change <= scale * crate::scalar::c::<T>(1e-13) {
            converged = true;
            break;
        }
    }
    if !converged {
        return None;
    }
    let p = (hk + hk.transpose()) * crate::scalar::c::<T>(0.5);
    let s = p.get((0, 0)).copied()? + measurement_variance;
    let l = phi * p * c.transpose() / s;
    let k = gamma.try_inverse()? * l;
    let k = SVector::<T, N>::from_iterator(k.iter().copied());
    k.iter().all(|x| x.is_finite()).then_some(k)
}
