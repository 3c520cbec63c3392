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
