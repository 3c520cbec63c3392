//! The state observer (paper (21)), forward Euler at the sample period.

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

/// The observer state `(x1_hat, x2_hat)`: link angle (rad) and velocity (rad/s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StateObserver<T> {
    /// `x1_hat` (rad).
    pub x1_hat: T,
    /// `x2_hat` (rad/s).
    pub x2_hat: T,
}

impl<T: Real> StateObserver<T> {
    /// The derivatives `(x1_hat', x2_hat')`:
    /// `x1_hat' = x2_hat + k1 x1t + f1_hat`,
    /// `x2_hat' = drive + k2 x1t + f2_hat - b_hat F_f_hat`,
    /// with `x1t = y - x1_hat`, `drive` the applied (default) or desired acceleration.
    #[inline]
    pub fn derivatives(
        &self,
        x1t: T,
        k1: T,
        k2: T,
        f1_hat: T,
        drive: T,
        f2_minus_friction: T,
    ) -> (T, T) {
        (
            self.x2_hat + k1 * x1t + f1_hat,
            drive + k2 * x1t + f2_minus_friction,
        )
    }

    /// Forward Euler step.
    #[inline]
    pub fn advance(&mut self, d: (T, T), dt: T) {
        self.x1_hat += dt * d.0;
        self.x2_hat += dt * d.1;
    }
}
