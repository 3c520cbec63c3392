//! Actuator deadzone: the model `D(V)` (paper (2)), its adaptive inverse
//! (paper (3)-(5)) and the adaptation laws (paper (53)-(54), sign-corrected).

use crate::error::{check, ConfigError};
use crate::scalar::{clamp, Real};

/// A deadzone `D(V)` with slopes `m_r, m_l` and break points `d_l < 0 <= d_r`
/// (volts). This is the truth model; the simulator uses it as the plant.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct Deadzone<T> {
    /// Right slope `m_r` (-).
    pub m_r: T,
    /// Left slope `m_l` (-).
    pub m_l: T,
    /// Right break point `d_r` (V).
    pub d_r_volts: T,
    /// Left break point `d_l` (V).
    pub d_l_volts: T,
}

impl<T: Real> Deadzone<T> {
    /// The paper's values: `m_r = m_l = 1`, `d_r = 0.3 V`, `d_l = -0.32 V`.
    pub fn paper() -> Self {
        Self {
            m_r: T::one(),
            m_l: T::one(),
            d_r_volts: crate::scalar::c(0.3),
            d_l_volts: crate::scalar::c(-0.32),
        }
    }

    /// `D(V)`.
    #[inline]
    pub fn output(&self, v: T) -> T {
        deadzone(v, self.m_r, self.m_l, self.d_r_volts, self.d_l_volts)
    }

    /// The parameters in the estimator's form: `mr, ml, dmr = m_r d_r, dml = m_l d_l`.
    pub fn as_estimate(&self) -> DeadzoneEstimate<T> {
        DeadzoneEstimate {
            mr: self.m_r,
            ml: self.m_l,
            dmr: self.m_r * self.d_r_volts,
            dml: self.m_l * self.d_l_volts,
        }
    }
}

/// The deadzone `D(V)` as a pure function (paper (2)).
#[inline]
pub fn deadzone<T: Real>(v: T, m_r: T, m_l: T, d_r: T, d_l: T) -> T {
    if v >= d_r {
        m_r * (v - d_r)
    } else if v <= d_l {
        m_l * (v - d_l)
    } else {
        T::zero()
    }
}

/// Estimated deadzone parameters `mr, ml, dmr = m_r d_r, dml = m_l d_l`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct DeadzoneEstimate<T> {
    /// Right slope estimate.
    pub mr: T,
    /// Left slope estimate.
    pub ml: T,
    /// `m_r d_r` estimate (V).
    pub dmr: T,
    /// `m_l d_l` estimate (V).
    pub dml: T,
}

impl<T: Real> DeadzoneEstimate<T> {
    /// The inverse (3)-(4): `V = (V_d + dmr)/mr` if `V_d >= 0`, else
    /// `(V_d + dml)/ml`. With exact estimates `D(inverse(V_d)) = V_d`.
    #[inline]
    pub fn inverse(&self, v_d: T) -> T {
        if v_d >= T::zero() {
            (v_d + self.dmr) / self.mr
        } else {
            (v_d + self.dml) / self.ml
        }
    }

    /// The estimated model `D_hat(V)` (break points `dmr/mr`, `dml/ml`):
    /// what the controller believes the actuator delivers for `V`. It is the
    /// left inverse of [`Self::inverse`].
    #[inline]
    pub fn model(&self, v: T) -> T {
        deadzone(v, self.mr, self.ml, self.dmr / self.mr, self.dml / self.ml)
    }
}

/// Which sign convention the deadzone laws use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum DeadzoneLaw {
    /// The laws derived from `D(V) - V_d = upsilon (mr~ V - dmr~) + ...`
    /// (MODEL.md section 5): estimates move toward the truth.
    #[default]
    Corrected,
    /// The laws as printed in the paper ((5), (53)-(54)): both with the
    /// opposite sign, which drives the estimates away from the truth. Kept to
    /// demonstrate the difference.
    Printed,
}

/// Projection bounds of the deadzone estimates (Assumption 2).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct DeadzoneBounds<T> {
    /// `[mr_min, mr_max]`.
    pub mr: (T, T),
    /// `[ml_min, ml_max]`.
    pub ml: (T, T),
    /// `[0, dmr_max]` (V).
    pub dmr: (T, T),
    /// `[dml_min, 0]` (V).
    pub dml: (T, T),
}

impl<T: Real> DeadzoneBounds<T> {
    /// MODEL.md section 8: `mr, ml in [0.5, 1.5]`, `0 <= dmr <= 1 V`, `-1 V <= dml <= 0`.
    pub fn default_bounds() -> Self {
        let (h, o) = (crate::scalar::c(0.5), crate::scalar::c(1.5));
        Self {
            mr: (h, o),
            ml: (h, o),
            dmr: (T::zero(), T::one()),
            dml: (-T::one(), T::zero()),
        }
    }

    /// Clamps an estimate into the bounds.
    #[inline]
    pub fn project(&self, e: &mut DeadzoneEstimate<T>) {
        e.mr = clamp(e.mr, self.mr.0, self.mr.1);
        e.ml = clamp(e.ml, self.ml.0, self.ml.1);
        e.dmr = clamp(e.dmr, self.dmr.0, self.dmr.1);
        e.dml = clamp(e.dml, self.dml.0, self.dml.1);
    }

    /// `true` if the estimate lies inside the bounds.
    pub fn contains(&self, e: &DeadzoneEstimate<T>) -> bool {
        let inside = |x: T, b: (T, T)| x >= b.0 && x <= b.1;
        inside(e.mr, self.mr)
            && inside(e.ml, self.ml)
            && inside(e.dmr, self.dmr)
            && inside(e.dml, self.dml)
    }
}

/// Deadzone adaptation rates `eta_mr, eta_ml, eta_dr, eta_dl` (continuous-time;
/// the discrete update is `T * eta * ...`).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct DeadzoneRates<T> {
    /// `eta_mr`.
    pub eta_mr: T,
    /// `eta_ml`.
    pub eta_ml: T,
    /// `eta_dr`.
    pub eta_dr: T,
    /// `eta_dl`.
    pub eta_dl: T,
}

/// Configuration of the adaptive deadzone inverse.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct DeadzoneConfig<T> {
    /// Initial estimates.
    pub initial: DeadzoneEstimate<T>,
    /// Projection bounds.
    pub bounds: DeadzoneBounds<T>,
    /// Adaptation rates.
    pub rates: DeadzoneRates<T>,
    /// Sign convention of the laws.
    pub law: DeadzoneLaw,
    /// Convergence gate (rad): the laws adapt only while `|y - x1_hat| <
    /// gate`, like the friction laws (MODEL.md section 8, default `1e-3`).
    /// `None` adapts whatever the innovation (the paper's ungated laws). On
    /// the horizontal link the ungated laws take the start-up sag of the
    /// link, before the observer has converged, and end far from the truth.
    pub gate_rad: Option<T>,
}

impl<T: Real> DeadzoneConfig<T> {
    /// Validates every field; the bound pairs and the initial estimate.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let b = &self.bounds;
        check::bounds(b.mr.0, b.mr.1, "deadzone.bounds.mr")?;
        check::bounds(b.ml.0, b.ml.1, "deadzone.bounds.ml")?;
        check::bounds(b.dmr.0, b.dmr.1, "deadzone.bounds.dmr")?;
        check::bounds(b.dml.0, b.dml.1, "deadzone.bounds.dml")?;
        check::positive(b.mr.0, "deadzone.bounds.mr")?;
        check::positive(b.ml.0, "deadzone.bounds.ml")?;
        check::non_negative(b.dmr.0, "deadzone.bounds.dmr")?;
        check::non_positive(b.dml.1, "deadzone.bounds.dml")?;
        let i = &self.initial;
        check::within(i.mr, b.mr.0, b.mr.1, "deadzone.initial.mr")?;
        check::within(i.ml, b.ml.0, b.ml.1, "deadzone.initial.ml")?;
        check::within(i.dmr, b.dmr.0, b.dmr.1, "deadzone.initial.dmr")?;
        check::within(i.dml, b.dml.0, b.dml.1, "deadzone.initial.dml")?;
        let r = &self.rates;
        check::non_negative(r.eta_mr, "deadzone.rates.eta_mr")?;
        check::non_negative(r.eta_ml, "deadzone.rates.eta_ml")?;
        check::non_negative(r.eta_dr, "deadzone.rates.eta_dr")?;
        check::non_negative(r.eta_dl, "deadzone.rates.eta_dl")?;
        if let Some(g) = self.gate_rad {
            check::non_negative(g, "deadzone.gate_rad")?;
        }
        Ok(())
    }

    /// One discrete adaptation step of the laws (53)-(54) over `dt`, driven
    /// by the surface `s` (or `w2` without sliding mode) and the drive voltage
    /// `v`, then projected onto the bounds.
    ///
    /// Corrected: `mr' = eta_mr ups V s`, `ml' = eta_ml (1-ups) V s`,
    /// `dmr' = -eta_dr ups s`, `dml' = -eta_dl (1-ups) s`; printed: negated.
    #[inline]
    pub fn adapt(&self, e: &mut DeadzoneEstimate<T>, upsilon: bool, v: T, s: T, dt: T) {
        let sign = match self.law {
            DeadzoneLaw::Corrected => T::one(),
            DeadzoneLaw::Printed => -T::one(),
        };
        let k = sign * dt * s;
        if upsilon {
            e.mr += k * self.rates.eta_mr * v;
            e.dmr -= k * self.rates.eta_dr;
        } else {
            e.ml += k * self.rates.eta_ml * v;
            e.dml -= k * self.rates.eta_dl;
        }
        self.bounds.project(e);
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn inverse_is_exact_with_exact_estimates() {
        for dz in [
            Deadzone::<f64>::paper(),
            Deadzone {
                m_r: 1.3,
                m_l: 0.7,
                d_r_volts: 0.5,
                d_l_volts: -0.1,
            },
        ] {
            let est = dz.as_estimate();
            for k in -2400..=2400 {
                let v_d = k as f64 * 0.01;
                let v = est.inverse(v_d);
                assert!(
                    (dz.output(v) - v_d).abs() <= 1e-12 * (1.0 + v_d.abs()),
                    "{v_d}"
                );
                assert!((est.model(v) - v_d).abs() <= 1e-12 * (1.0 + v_d.abs()));
            }
        }
    }

    #[test]
    fn inverse_is_exact_in_f32() {
        let dz = Deadzone::<f32>::paper();
        let est = dz.as_estimate();
        for k in -240..=240 {
            let v_d = k as f32 * 0.1;
            assert!(
                (dz.output(est.inverse(v_d)) - v_d).abs() <= 4.0 * f32::EPSILON * (1.0 + v_d.abs())
            );
        }
    }

    #[test]
    fn model_zero_inside_band() {
        let dz = Deadzone::<f64>::paper();
        assert_eq!(dz.output(0.29), 0.0);
        assert_eq!(dz.output(-0.31), 0.0);
        assert!((dz.output(1.3) - 1.0).abs() < 1e-12);
        assert!((dz.output(-1.32) + 1.0).abs() < 1e-12);
    }

    #[test]
    fn adapt_stays_in_bounds() {
        let cfg = DeadzoneConfig {
            initial: Deadzone::<f64>::paper().as_estimate(),
            bounds: DeadzoneBounds::default_bounds(),
            rates: DeadzoneRates {
                eta_mr: 1e6,
                eta_ml: 1e6,
                eta_dr: 1e6,
                eta_dl: 1e6,
            },
            law: DeadzoneLaw::Corrected,
            gate_rad: None,
        };
        let mut e = cfg.initial;
        for k in 0..1000 {
            let s = if k % 3 == 0 { 5.0 } else { -7.0 };
            cfg.adapt(&mut e, k % 2 == 0, 20.0 * s, s, 0.002);
            assert!(cfg.bounds.contains(&e));
        }
    }
}
