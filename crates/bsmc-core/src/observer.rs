//! The `n = 2` observer's gain check (paper (21), forward Euler at the
//! sample period); the observer itself runs in the order-`n` law.

use crate::error::ConfigError;
use crate::scalar::Real;

/// Checks that `A = [[-k1, 1], [-k2, 0]]` is Hurwitz (`k1, k2 > 0`) and that
/// its forward-Euler discretisation `I + T A` is Schur stable (Jury test on
/// `z^2 - (2 - T k1) z + (1 - T k1 + T^2 k2)`).
pub fn validate_observer_gains<T: Real>(k1: T, k2: T, dt: T) -> Result<(), ConfigError> {
    crate::error::check::finite(k1, "observer.k1")?;
    crate::error::check::finite(k2, "observer.k2")?;
    if !(k1 > T::zero() && k2 > T::zero()) {
        return Err(ConfigError::ObserverNotHurwitz);
    }
    let two = T::one() + T::one();
    let det = T::one() - dt * k1 + dt * dt * k2;
    let tr = two - dt * k1;
    let stable =
        det.abs() < T::one() && T::one() - tr + det > T::zero() && T::one() + tr + det > T::zero();
    if stable {
        Ok(())
    } else {
        Err(ConfigError::ObserverUnstableAtSamplePeriod)
    }
}
