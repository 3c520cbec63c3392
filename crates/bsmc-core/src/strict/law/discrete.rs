//! The discrete matrices fixed at construction: the observer's, the
//! command filters' and the compensation's zero-order holds.
#![allow(clippy::indexing_slicing)]

use super::*;

/// Discrete matrices fixed at construction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Discrete<T: Real, const N: usize> {
    /// Observer `Phi`, `Gamma` (zero-order hold of its linear part).
    pub(super) obs_phi: SMatrix<T, N, N>,
    pub(super) obs_gamma: SMatrix<T, N, N>,
    /// Command filter `Phi_f` and `Gamma_f B` (a column).
    pub(super) filt_phi: SMatrix<T, 2, 2>,
    pub(super) filt_gamma: Vector2<T>,
    /// Compensation `Phi_xi`, `Gamma_xi`.
    pub(super) comp_phi: SMatrix<T, N, N>,
    pub(super) comp_gamma: SMatrix<T, N, N>,
}

/// The sampled estimation-error matrix `Phi - Gamma K e1^T` of the
/// observer on the nominal linear model (MODEL.md section 9): what
/// `validate()` checks to be Schur.
pub(crate) fn observer_error_matrix<T: Real, const N: usize>(
    phi: &SMatrix<T, N, N>,
    gamma: &SMatrix<T, N, N>,
    k: &SVector<T, N>,
) -> SMatrix<T, N, N> {
    let mut e = *phi;
    let gk = gamma * k;
    for i in 0..N {
        e[(i, 0)] -= gk[i];
    }
    e
}

/// The discrete matrices of a configuration: the observer's (zero-order
/// hold or forward Euler, checked Schur), the command filter's and the
/// compensation's.
pub(crate) fn discretize<T: Real, const N: usize, const M: usize>(
    cfg: &StrictConfig<T, N, M>,
) -> Result<Discrete<T, N>, ConfigError> {
    let dt = cfg.dt_secs;
    // observer: the nominal linear model A = chain + linear part of F, with
    // the innovation K (y - x1_hat) held over the period as an input
    // (MODEL.md section 9, "observer discretization with separation"): the
    // sampled estimation error of the nominal linear model then obeys
    // x~+ = (Phi - Gamma K e1^T) x~ exactly, whatever the state.
    let mut a = cfg.nominal.linear;
    for i in 0..N {
        if let Some(e) = a.get_mut((i, i + 1)) {
            *e += T::one();
        }
    }
    let unstable = Err(ConfigError::ObserverUnstableAtSamplePeriod);
    let (obs_phi, obs_gamma) = match cfg.observer_discretization {
        ObserverDiscretization::ZeroOrderHold => match zoh(&a, dt) {
            Some(p) => p,
            None => return unstable,
        },
        ObserverDiscretization::ForwardEuler => {
            (SMatrix::identity() + a * dt, SMatrix::identity() * dt)
        }
    };
    if !schur(&observer_error_matrix(
        &obs_phi,
        &obs_gamma,
        &cfg.observer_gains,
    ))
    .1
    {
        return unstable;
    }
    let (omega, zeta) = match cfg.derivatives {
        Derivatives::CommandFiltered { omega_n, zeta } => (omega_n, zeta),
        Derivatives::Exact => (T::one() / dt, T::one()),
    };
    let af = SMatrix::<T, 2, 2>::new(
        T::zero(),
        T::one(),
        -omega * omega,
        -c::<T>(2.0) * zeta * omega,
    );
    let bad = Err(ConfigError::OutOfRange {
        field: "derivatives.omega_n",
    });
    let (filt_phi, g) = match zoh(&af, dt) {
        Some(p) => p,
        None => return bad,
    };
    let filt_gamma = g * Vector2::new(T::zero(), omega * omega);
    // compensation: xi_i' = -c_i' xi_i + xi_(i+1) + (p_i - lam_i^0), i < n - 1
    let mut ac = SMatrix::<T, N, N>::zeros();
    for i in 0..N {
        let ci = if i == 0 {
            cfg.gains.c[0] + c(0.5)
        } else {
            cfg.gains.c[i]
        };
        if let Some(e) = ac.get_mut((i, i)) {
            *e = -ci;
        }
        if i + 2 < N {
            if let Some(e) = ac.get_mut((i, i + 1)) {
                *e = T::one();
            }
        }
    }
    let (comp_phi, comp_gamma) = match zoh(&ac, dt) {
        Some(p) => p,
        None => {
            // the largest diagonal entry -c_i' is the one out of range
            // (step 1's is c_1 + 1/2)
            let diag = |i: usize| ac.get((i, i)).map_or(T::zero(), |e| -*e);
            let mut worst = 0;
            for i in 1..N {
                if diag(i) > diag(worst) {
                    worst = i;
                }
            }
            return Err(ConfigError::OutOfRange {
                field: crate::strict::names::name(&crate::strict::names::C, worst),
            });
        }
    };
    Ok(Discrete {
        obs_phi,
        obs_gamma,
        filt_phi,
        filt_gamma,
        comp_phi,
        comp_gamma,
    })
}
