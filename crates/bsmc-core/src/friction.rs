//! Elasto-plastic friction (Dupont et al. 2002; paper (6)-(10)): the model
//! as pure functions shared with the simulator's plant, and the adaptive
//! friction observer of the controller.

use crate::error::{check, ConfigError};
use crate::scalar::{c, clamp, sgn, sin_cos, Real};

/// The Stribeck curve `g(v) = F_c + (F_s - F_c) exp(-(v/v_s)^2)`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct Stribeck<T> {
    /// Coulomb level `F_c` (Nm).
    pub f_c: T,
    /// Static (breakaway) level `F_s` (Nm).
    pub f_s: T,
    /// Stribeck velocity `v_s` (rad/s).
    pub v_s: T,
}

impl<T: Real> Stribeck<T> {
    /// `g(v)` (Nm).
    #[inline]
    pub fn g(&self, v: T) -> T {
        let r = v / self.v_s;
        self.f_c + (self.f_s - self.f_c) * (-r * r).exp()
    }

    /// `dg/dv = -2 v / v_s^2 (F_s - F_c) exp(-(v/v_s)^2)`.
    #[inline]
    pub fn dg_dv(&self, v: T) -> T {
        let r = v / self.v_s;
        -c::<T>(2.0) * r / self.v_s * (self.f_s - self.f_c) * (-r * r).exp()
    }

    /// `h(v) = |v| / g(v)` (rad/(Nm s)... i.e. 1/(Nm) times rad/s).
    #[inline]
    pub fn h(&self, v: T) -> T {
        v.abs() / self.g(v)
    }

    /// `dh/dv = sgn(v)/g - |v| g'/g^2` (for `v != 0`).
    #[inline]
    pub fn dh_dv(&self, v: T) -> T {
        let g = self.g(v);
        sgn(v) / g - v.abs() * self.dg_dv(v) / (g * g)
    }
}

/// How the bristle deflection drifts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum AdhesionModel {
    /// Elasto-plastic adhesion map `alpha(z, v)`: purely elastic for `|z| <= z_ba`.
    #[default]
    ElastoPlastic,
    /// LuGre: `alpha = 1` everywhere (drifts under any force).
    LuGre,
}

/// The elasto-plastic friction model with its parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct ElastoPlastic<T> {
    /// Bristle stiffness `sigma0` (Nm/rad).
    pub sigma0: T,
    /// Bristle damping `sigma1` (Nm s/rad).
    pub sigma1: T,
    /// Viscous coefficient `sigma2` (Nm s/rad).
    pub sigma2: T,
    /// Stribeck curve.
    pub stribeck: Stribeck<T>,
    /// Breakaway deflection `z_ba` (rad), `0 <= z_ba < F_c / sigma0`.
    pub z_ba: T,
    /// Elasto-plastic or LuGre.
    pub adhesion: AdhesionModel,
}

impl<T: Real> ElastoPlastic<T> {
    /// The paper's values (section 4) with MODEL.md section 8 defaults for
    /// the values it leaves open: `v_s = 1e-3 rad/s`, `z_ba = 0.5 F_c/sigma0`.
    pub fn paper() -> Self {
        let sigma0 = c(2300.0);
        let f_c = c(0.054);
        Self {
            sigma0,
            sigma1: c(5.4),
            sigma2: c(2.3),
            stribeck: Stribeck {
                f_c,
                f_s: c(0.06),
                v_s: c(1e-3),
            },
            z_ba: c::<T>(0.5) * f_c / sigma0,
            adhesion: AdhesionModel::ElastoPlastic,
        }
    }

    /// Validates the parameters. Errors name them `plant.<symbol>` (`plant.z_ba`
    /// for the breakaway deflection), as the simulator's `[plant]` table does.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check::positive(self.sigma0, "plant.sigma0")?;
        check::non_negative(self.sigma1, "plant.sigma1")?;
        check::non_negative(self.sigma2, "plant.sigma2")?;
        check::positive(self.stribeck.f_c, "plant.F_c")?;
        check::positive(self.stribeck.f_s, "plant.F_s")?;
        check::positive(self.stribeck.v_s, "plant.v_s")?;
        check::non_negative(self.z_ba, "plant.z_ba")?;
        if self.z_ba >= self.stribeck.f_c.min(self.stribeck.f_s) / self.sigma0 {
            return Err(ConfigError::OutOfRange {
                field: "plant.z_ba",
            });
        }
        Ok(())
    }

    /// Steady-state deflection `z_ss(v) = g(v) / sigma0` (rad).
    #[inline]
    pub fn z_ss(&self, v: T) -> T {
        self.stribeck.g(v) / self.sigma0
    }

    /// The adhesion map `alpha(z, v)` (MODEL.md section 1).
    #[inline]
    pub fn alpha(&self, z: T, v: T) -> T {
        self.alpha_with_g(z, v, || self.stribeck.g(v))
    }

    /// `alpha(z, v)` with the Stribeck level `g(v)` supplied (evaluated only
    /// where it is needed), so [`Self::z_dot`] evaluates the curve once.
    #[inline]
    fn alpha_with_g(&self, z: T, v: T, g: impl FnOnce() -> T) -> T {
        match self.adhesion {
            AdhesionModel::LuGre => T::one(),
            AdhesionModel::ElastoPlastic => {
                if sgn(v) != sgn(z) {
                    return T::zero();
                }
                let az = z.abs();
                let z_ss = g() / self.sigma0;
                if az <= self.z_ba {
                    T::zero()
                } else if az >= z_ss {
                    T::one()
                } else {
                    let half = c::<T>(0.5);
                    let arg = T::pi() * (az - half * (z_ss + self.z_ba)) / (z_ss - self.z_ba);
                    half * sin_cos(arg).0 + half
                }
            }
        }
    }

    /// Bristle rate `z' = v - alpha(z, v) sigma0 h(v) z` (rad/s).
    ///
    /// `g(v)` (one `exp`) is evaluated once and shared by `alpha` (through
    /// `z_ss = g / sigma0`) and `h = |v| / g`: the same operations as
    /// [`Self::alpha`] and [`Stribeck::h`] separately, so the same result bit
    /// for bit, one `exp` cheaper. The plant calls this four times per RK4
    /// sub-step; it is the simulator's hot path.
    #[inline]
    pub fn z_dot(&self, z: T, v: T) -> T {
        let g = self.stribeck.g(v);
        v - self.alpha_with_g(z, v, || g) * self.sigma0 * (v.abs() / g) * z
    }

    /// Friction torque `F_f = sigma0 z + sigma1 z' + sigma2 v` (Nm).
    #[inline]
    pub fn force(&self, z: T, v: T) -> T {
        self.sigma0 * z + self.sigma1 * self.z_dot(z, v) + self.sigma2 * v
    }

    /// `z'` and `F_f` together (one evaluation of the map).
    #[inline]
    pub fn z_dot_and_force(&self, z: T, v: T) -> (T, T) {
        let zd = self.z_dot(z, v);
        (zd, self.sigma0 * z + self.sigma1 * zd + self.sigma2 * v)
    }

    /// The bristle relaxation rate `sigma0 h(v)` (1/s): how stiff `z'` is.
    #[inline]
    pub fn bristle_rate(&self, v: T) -> T {
        self.sigma0 * self.stribeck.h(v)
    }
}

/// The friction observer's estimates.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct FrictionEstimate<T> {
    /// `sigma0_hat` (Nm/rad).
    pub sigma0: T,
    /// `sigma3_hat = (sigma0 sigma1)_hat` (Nm^2 s/rad^2... as in (8)).
    pub sigma3: T,
    /// `sigma4_hat = (sigma1 + sigma2)_hat` (Nm s/rad).
    pub sigma4: T,
    /// `alpha_hat` (-).
    pub alpha: T,
    /// Observed bristle deflection `z_hat` (rad).
    pub z: T,
}

impl<T: Real> FrictionEstimate<T> {
    /// `F_f_hat = sigma0 z - alpha sigma3 h(v) z + sigma4 v` (Nm), `h` from the nominal Stribeck curve.
    #[inline]
    pub fn force(&self, stribeck: &Stribeck<T>, v_hat: T) -> T {
        self.force_with_h(stribeck.h(v_hat), v_hat)
    }

    /// [`Self::force`] with `h = h(v_hat)` supplied: the controller evaluates
    /// `h` once per step for `force`, `advance_z` and `adapt` (the same
    /// value bit for bit, two `exp` fewer).
    #[inline]
    pub fn force_with_h(&self, h: T, v_hat: T) -> T {
        self.sigma0 * self.z - self.alpha * self.sigma3 * h * self.z + self.sigma4 * v_hat
    }

    /// Advances `z_hat' = v - alpha sigma0 h(v) z` exactly over `dt` with
    /// `v` frozen: `z <- z e^{-r dt} + v (1 - e^{-r dt})/r`, `r = alpha sigma0 h`.
    /// Forward Euler is unstable once `r dt > 2` (already at |v| ~ 0.05 rad/s).
    #[inline]
    pub fn advance_z(&mut self, stribeck: &Stribeck<T>, v_hat: T, dt: T) {
        self.advance_z_with_h(stribeck.h(v_hat), v_hat, dt);
    }

    /// [`Self::advance_z`] with `h = h(v_hat)` supplied.
    #[inline]
    pub fn advance_z_with_h(&mut self, h: T, v_hat: T, dt: T) {
        let r = self.alpha * self.sigma0 * h;
        let x = r * dt;
        // (1 - e^{-x}) / r without cancellation; its series for tiny x.
        let phi = if x > c(1e-6) {
            -(-x).exp_m1() / r
        } else {
            dt * (T::one() - c::<T>(0.5) * x)
        };
        self.z = self.z * (-x).exp() + v_hat * phi;
    }
}

/// Rates of the friction adaptation (continuous time).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct FrictionRates<T> {
    /// `eta_0`.
    pub eta_0: T,
    /// `eta_3`.
    pub eta_3: T,
    /// `eta_4`.
    pub eta_4: T,
    /// `eta_alpha`.
    pub eta_alpha: T,
}

/// Configuration of the friction observer.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct FrictionObserverConfig<T> {
    /// Nominal Stribeck curve used inside `h(v_hat)`.
    pub stribeck: Stribeck<T>,
    /// Initial estimates (`z` is the initial `z_hat`, normally 0).
    pub initial: FrictionEstimate<T>,
    /// Bounds `[min, max]` of `sigma0_hat`.
    pub sigma0_bounds: (T, T),
    /// Bounds of `sigma3_hat`.
    pub sigma3_bounds: (T, T),
    /// Bounds of `sigma4_hat`.
    pub sigma4_bounds: (T, T),
    /// Bounds of `alpha_hat`.
    pub alpha_bounds: (T, T),
    /// Adaptation rates.
    pub rates: FrictionRates<T>,
    /// Convergence gate (rad): the laws adapt only while `|y - x1_hat| < gate`.
    pub gate_rad: T,
}

impl<T: Real> FrictionObserverConfig<T> {
    /// Nominal estimates from a friction model: `sigma3 = sigma0 sigma1`,
    /// `sigma4 = sigma1 + sigma2`, `alpha = 0.9`, bounds `[0.5, 2] x nominal`
    /// and `alpha in [0.05, 1]` (MODEL.md section 8).
    pub fn nominal(model: &ElastoPlastic<T>, rates: FrictionRates<T>) -> Self {
        let s3 = model.sigma0 * model.sigma1;
        let s4 = model.sigma1 + model.sigma2;
        let b = |x: T| (c::<T>(0.5) * x, c::<T>(2.0) * x);
        Self {
            stribeck: model.stribeck,
            initial: FrictionEstimate {
                sigma0: model.sigma0,
                sigma3: s3,
                sigma4: s4,
                alpha: c(0.9),
                z: T::zero(),
            },
            sigma0_bounds: b(model.sigma0),
            sigma3_bounds: b(s3),
            sigma4_bounds: b(s4),
            alpha_bounds: (c(0.05), T::one()),
            rates,
            gate_rad: c(1e-3),
        }
    }

    /// Validates every field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check::positive(self.stribeck.f_c, "friction.stribeck.f_c")?;
        check::positive(self.stribeck.f_s, "friction.stribeck.f_s")?;
        check::positive(self.stribeck.v_s, "friction.stribeck.v_s")?;
        let i = &self.initial;
        for (v, b, f, fb) in [
            (
                i.sigma0,
                self.sigma0_bounds,
                "friction.initial.sigma0",
                "friction.sigma0_bounds",
            ),
            (
                i.sigma3,
                self.sigma3_bounds,
                "friction.initial.sigma3",
                "friction.sigma3_bounds",
            ),
            (
                i.sigma4,
                self.sigma4_bounds,
                "friction.initial.sigma4",
                "friction.sigma4_bounds",
            ),
            (
                i.alpha,
                self.alpha_bounds,
                "friction.initial.alpha",
                "friction.alpha_bounds",
            ),
        ] {
            check::bounds(b.0, b.1, fb)?;
            check::non_negative(b.0, fb)?;
            check::within(v, b.0, b.1, f)?;
        }
        check::finite(i.z, "friction.initial.z")?;
        check::non_negative(self.rates.eta_0, "friction.rates.eta_0")?;
        check::non_negative(self.rates.eta_3, "friction.rates.eta_3")?;
        check::non_negative(self.rates.eta_4, "friction.rates.eta_4")?;
        check::non_negative(self.rates.eta_alpha, "friction.rates.eta_alpha")?;
        check::non_negative(self.gate_rad, "friction.gate_rad")?;
        Ok(())
    }

    /// One discrete step of the adaptive laws (46)-(52) over `dt`, driven by
    /// `s` (or `w2`), with `z_hat` and `v_hat` at the current instant:
    /// `sigma0' = -eta_0 z s`, `sigma3' = eta_3 z h s`, `sigma4' = -eta_4 v s`,
    /// `alpha' = eta_alpha sigma3 z h s`; then clamped into the bounds.
    #[inline]
    pub fn adapt(&self, e: &mut FrictionEstimate<T>, v_hat: T, s: T, dt: T) {
        self.adapt_with_h(e, self.stribeck.h(v_hat), v_hat, s, dt);
    }

    /// [`Self::adapt`] with `h = h(v_hat)` (nominal curve) supplied.
    #[inline]
    pub fn adapt_with_h(&self, e: &mut FrictionEstimate<T>, h: T, v_hat: T, s: T, dt: T) {
        let r = &self.rates;
        let zs = e.z * s * dt;
        let d0 = -r.eta_0 * zs;
        let d3 = r.eta_3 * zs * h;
        let d4 = -r.eta_4 * v_hat * s * dt;
        let da = r.eta_alpha * e.sigma3 * zs * h;
        e.sigma0 += d0;
        e.sigma3 += d3;
        e.sigma4 += d4;
        e.alpha += da;
        self.project(e);
    }

    /// Clamps the estimates into their bounds (`z` is not bounded).
    #[inline]
    pub fn project(&self, e: &mut FrictionEstimate<T>) {
        e.sigma0 = clamp(e.sigma0, self.sigma0_bounds.0, self.sigma0_bounds.1);
        e.sigma3 = clamp(e.sigma3, self.sigma3_bounds.0, self.sigma3_bounds.1);
        e.sigma4 = clamp(e.sigma4, self.sigma4_bounds.0, self.sigma4_bounds.1);
        e.alpha = clamp(e.alpha, self.alpha_bounds.0, self.alpha_bounds.1);
    }

    /// `true` if the estimate is inside every bound.
    pub fn contains(&self, e: &FrictionEstimate<T>) -> bool {
        let inside = |x: T, b: (T, T)| x >= b.0 && x <= b.1;
        inside(e.sigma0, self.sigma0_bounds)
            && inside(e.sigma3, self.sigma3_bounds)
            && inside(e.sigma4, self.sigma4_bounds)
            && inside(e.alpha, self.alpha_bounds)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn fd(f: impl Fn(f64) -> f64, x: f64, h: f64) -> f64 {
        (f(x + h) - f(x - h)) / (2.0 * h)
    }

    #[test]
    fn z_dot_is_the_separate_formula_bit_for_bit() {
        for m in [ElastoPlastic::<f64>::paper(), {
            let mut l = ElastoPlastic::<f64>::paper();
            l.adhesion = AdhesionModel::LuGre;
            l
        }] {
            let zs = m.z_ss(0.0);
            for i in -60..=60 {
                for j in -60..=60 {
                    let z = f64::from(i) / 50.0 * zs;
                    let v = f64::from(j) * 7e-5;
                    let separate = v - m.alpha(z, v) * m.sigma0 * m.stribeck.h(v) * z;
                    assert_eq!(
                        m.z_dot(z, v).to_bits(),
                        separate.to_bits(),
                        "z={z:e} v={v:e}"
                    );
                }
            }
        }
    }

    #[test]
    fn stribeck_partials_match_finite_differences() {
        let s = ElastoPlastic::<f64>::paper().stribeck;
        for k in 1..400 {
            for sign in [-1.0, 1.0] {
                let v = sign * k as f64 * 2.5e-5;
                let h = 1e-8;
                let scale = (s.f_s - s.f_c) / s.v_s;
                let (a, n) = (s.dg_dv(v), fd(|x| s.g(x), v, h));
                assert!(
                    (a - n).abs() <= 1e-6 * (a.abs() + scale),
                    "g' at {v}: {a} vs {n}"
                );
                let (a, n) = (s.dh_dv(v), fd(|x| s.h(x), v, h));
                assert!((a - n).abs() <= 1e-5 * a.abs(), "h' at {v}: {a} vs {n}");
            }
        }
    }

    #[test]
    fn force_is_consistent_with_sigma3_sigma4_form() {
        // F = s0 z + s1 z' + s2 v  ==  s0 z - alpha s0 s1 h z + (s1 + s2) v  for a constant alpha = 1 (LuGre).
        let mut m = ElastoPlastic::<f64>::paper();
        m.adhesion = AdhesionModel::LuGre;
        let est = FrictionEstimate {
            sigma0: m.sigma0,
            sigma3: m.sigma0 * m.sigma1,
            sigma4: m.sigma1 + m.sigma2,
            alpha: 1.0,
            z: 1.7e-5,
        };
        for v in [-0.1, -1e-3, 0.0, 3e-4, 0.02] {
            let a = m.force(est.z, v);
            let b = est.force(&m.stribeck, v);
            assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
    }

    #[test]
    fn alpha_map_regions() {
        let m = ElastoPlastic::<f64>::paper();
        let v = 1e-2;
        let z_ss = m.z_ss(v);
        assert_eq!(m.alpha(0.5 * m.z_ba, v), 0.0);
        assert_eq!(m.alpha(z_ss * 1.01, v), 1.0);
        assert_eq!(m.alpha(-z_ss * 1.01, v), 0.0, "opposite signs adhere");
        let mid = m.alpha(0.5 * (z_ss + m.z_ba), v);
        assert!((mid - 0.5).abs() < 1e-12);
        // continuous at both ends
        assert!(m.alpha(m.z_ba * (1.0 + 1e-9), v) < 1e-6);
        assert!(m.alpha(z_ss * (1.0 - 1e-9), v) > 1.0 - 1e-6);
    }

    #[test]
    fn exact_z_update_matches_fine_integration() {
        let m = ElastoPlastic::<f64>::paper();
        for v in [0.0, 1e-4, 5e-2, -0.3] {
            let mut e = FrictionEstimate {
                sigma0: m.sigma0,
                sigma3: 0.0,
                sigma4: 0.0,
                alpha: 0.9,
                z: 1e-5,
            };
            let mut z = e.z;
            let n = 200_000;
            let dt = 0.002 / n as f64;
            for _ in 0..n {
                z += dt * (v - 0.9 * m.sigma0 * m.stribeck.h(v) * z);
            }
            e.advance_z(&m.stribeck, v, 0.002);
            // forward Euler with 1e-8 s steps is accurate to ~1e-6 relative
            assert!(
                (e.z - z).abs() <= 2e-6 * (1e-5 + z.abs()),
                "v={v}: {} vs {z}",
                e.z
            );
            assert!(e.z.is_finite());
        }
    }

    #[test]
    fn exact_z_update_is_stable_where_euler_is_not() {
        let m = ElastoPlastic::<f64>::paper();
        let v = 0.5;
        let r = 0.9 * m.sigma0 * m.stribeck.h(v);
        assert!(r * 0.002 > 2.0, "Euler would be unstable here");
        let mut e = FrictionEstimate {
            sigma0: m.sigma0,
            sigma3: 0.0,
            sigma4: 0.0,
            alpha: 0.9,
            z: 0.0,
        };
        for _ in 0..1000 {
            e.advance_z(&m.stribeck, v, 0.002);
        }
        assert!((e.z - v / r).abs() < 1e-12, "settles at v/r");
    }
}
