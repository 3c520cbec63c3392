//! [`StrictConfig::validate`]: every field, and the discretised observer,
//! command filter and compensation.
#![allow(clippy::indexing_slicing)]

use crate::error::{check, ConfigError};
use crate::scalar::Real;

use super::config::{Derivatives, StrictConfig};
use super::names::*;

impl<T: Real, const N: usize, const M: usize> StrictConfig<T, N, M> {
    /// Checks every field, and that the discretised observer is Schur
    /// ([`ConfigError::ObserverUnstableAtSamplePeriod`]) and the command
    /// filter and compensation can be discretised; the error names the
    /// first offending field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !(2..=8).contains(&N) {
            return Err(ConfigError::OutOfRange { field: "N" });
        }
        check::positive(self.dt_secs, "dt_secs")?;
        let g = &self.gains;
        for i in 0..N {
            check::positive(g.c[i], name(&C, i))?;
            if i + 1 < N {
                check::positive(g.gamma[i], name(&GAMMA, i))?;
            } else {
                // unused (`s` ends with `w_n`), but a NaN there is a mistake
                check::finite(g.gamma[i], name(&GAMMA, i))?;
            }
            check::non_negative(g.rho[i], name(&RHO, i))?;
            check::positive(g.kappa[i], name(&KAPPA, i))?;
            // any finite gain: with a nominal model a Hurwitz observer can
            // have a negative k_i; the Schur test below is the criterion
            check::finite(self.observer_gains[i], name(&K, i))?;
            let f = &self.fwnn[i];
            f.network.validate(name(&FWNN_NET, i))?;
            check::non_negative(f.rate, name(&FWNN_RATE, i))?;
            check::positive(f.radius, name(&FWNN_RADIUS, i))?;
            f.check_initial(name(&FWNN_INITIAL, i))?;
            if let Some(fr) = &self.friction[i] {
                fr.observer.validate()?;
                check::positive(fr.b_hat, name(&FR_B, i))?;
                check::positive(fr.velocity_scale, name(&FR_SCALE, i))?;
                check::finite(fr.innovation_gain, name(&FR_L, i))?;
            }
            for j in 0..N {
                let a = self.nominal.linear[(i, j)];
                check::finite(a, name(&LINEAR, i))?;
                if j > i && a != T::zero() {
                    // x_i' may depend on x_1 .. x_i only (strict feedback)
                    return Err(ConfigError::OutOfRange {
                        field: name(&LINEAR, i),
                    });
                }
            }
            check::finite(self.nominal.gravity[i], name(&GRAVITY, i))?;
        }
        check::non_negative(g.big_k1, "gains.big_k1")?;
        check::non_negative(self.damping_beyond_step2, "damping_beyond_step2")?;
        if self.damping_beyond_step2 > T::one() {
            return Err(ConfigError::OutOfRange {
                field: "damping_beyond_step2",
            });
        }
        check::non_negative(g.big_k2, "gains.big_k2")?;
        if let Derivatives::CommandFiltered { omega_n, zeta } = self.derivatives {
            check::positive(omega_n, "derivatives.omega_n")?;
            check::positive(zeta, "derivatives.zeta")?;
        }
        crate::config::check_shared(
            self.damping_scale,
            self.boundary_layer,
            self.v_max_volts,
            &self.gate,
        )?;
        check::positive(self.nominal.b_u_hat, "nominal.b_u_hat")?;
        check::finite(self.nominal.q0_rad, "nominal.q0_rad")?;
        self.deadzone.validate()?;
        super::law::discretize(self).map(|_| ())
    }
}
