//! The configuration of the order-`n` controller (MODEL.md section 9).
#![allow(clippy::indexing_slicing)]

use nalgebra::{SMatrix, SVector};

use crate::config::{
    BoundaryLayer, DampingScale, FaultOutput, FwnnChannel, MeasurementGate, ObserverDrive,
    SaturationFreeze,
};
use crate::deadzone::DeadzoneConfig;
use crate::friction::FrictionObserverConfig;
use crate::fwnn::{FuzzyWaveletNetwork, FwnnWeights};
use crate::preset::Switches;
use crate::scalar::Real;

/// The gains of the order-`n` law, one entry per step (`[i]` is step `i + 1`).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct StrictGains<T, const N: usize> {
    /// `c_i > 0`: step 1 uses `c_1 + 1/2` (the observer-error term of (39));
    /// `c_n` is the last step's gain of plain backstepping (presets without
    /// sliding mode).
    #[cfg_attr(feature = "serde", serde(with = "crate::serde_arrays"))]
    pub c: [T; N],
    /// `gamma_i > 0` of the sliding surface `s = sum_(i<n) gamma_i w_i + w_n`
    /// (the last entry is unused).
    #[cfg_attr(feature = "serde", serde(with = "crate::serde_arrays"))]
    pub gamma: [T; N],
    /// `rho_i >= 0` of the robust terms `rho_i tanh(rho_i w_i / kappa_i)`
    /// (the last one acts on `s` with sliding mode).
    #[cfg_attr(feature = "serde", serde(with = "crate::serde_arrays"))]
    pub rho: [T; N],
    /// `kappa_i > 0`.
    #[cfg_attr(feature = "serde", serde(with = "crate::serde_arrays"))]
    pub kappa: [T; N],
    /// `K1 >= 0`, proportional sliding-mode gain.
    pub big_k1: T,
    /// `K2 >= 0`, switching gain (`K2 sat(s/phi)`).
    pub big_k2: T,
}

/// How `Omega_i`, the computable part of `lam_(i-1)'`, is obtained.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub enum Derivatives<T> {
    /// The paper's partial derivatives, computed by forward-mode automatic
    /// differentiation over the recursion (nested dual numbers).
    Exact,
    /// Command-filtered backstepping (Farrell, Polycarpou, Sharma & Dong,
    /// IEEE TAC 54(6), 2009): each virtual control passes the filter
    /// `p'' = omega_n^2 (lam^0 - p) - 2 zeta omega_n p'`, whose `p` and `p'`
    /// replace `lam` and `lam'`; the tracking errors are compensated for
    /// the filters' lag. Filters and compensation are discretised exactly.
    CommandFiltered {
        /// Natural frequency `omega_n` (rad/s).
        omega_n: T,
        /// Damping ratio `zeta` (1 = critically damped).
        zeta: T,
    },
}

impl<T: Real> Derivatives<T> {
    /// Command filters with `omega_n T = 1` and `zeta = 1` (MODEL.md section 9).
    pub fn command_filtered_default(dt: T) -> Self {
        Derivatives::CommandFiltered {
            omega_n: T::one() / dt,
            zeta: T::one(),
        }
    }
}

/// Which order-`n` law runs for `n >= 3` (MODEL.md section 10; at `n = 2`
/// the law is always section 5's, whatever this says).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum LawForm {
    /// Section 10's robust form: `Omega_i` differentiates `lam_(i-1)` along
    /// the observer's estimated dynamics without its output correction
    /// (no `k_k (y - x1_hat)`, no `l (y - x1_hat)` of the friction
    /// observers' `z_hat`); the observer itself keeps its innovation. The
    /// neglected estimation error is a bounded disturbance for the damping
    /// and robust terms. It takes the encoder noise out of the command's
    /// highest-gain path (the placed gains grow like `p^i`).
    #[default]
    Robust,
    /// Section 9's literal derivation: the innovation terms inside every
    /// `Omega_i` and every derivative along the estimated dynamics.
    Literal,
}

/// How the observer (21) is discretised.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum ObserverDiscretization {
    /// Exact zero-order hold of the nominal linear model (the chain and the
    /// linear part of `F`), the innovation `K (y - x1_hat)` and the other
    /// terms held over the period, so that the estimation error of the
    /// nominal linear model obeys `x~+ = (Phi - Gamma K e1^T) x~` exactly
    /// (separation; `validate()` checks that matrix Schur). Default: the gains of a plant of order 3 or 4 are large
    /// (1e5 to 1e8) and forward Euler would be unstable.
    #[default]
    ZeroOrderHold,
    /// Forward Euler, as the `n = 2` controller of the paper's scenarios has
    /// always run (its gains are small: `T k1 = 0.2`).
    ForwardEuler,
}

/// The controller's nominal model of the plant in its coordinates (MODEL.md
/// section 9): `x_i' = x_(i+1) + F_i(x) + ...`, `x_n' = b_u D(V) + F_n(x) + ...`
/// with `F_i(x) = sum_(j <= i) a_ij x_j + g_i cos(x_1)`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct StrictNominal<T, const N: usize> {
    /// `b_u_hat > 0`: input gain of the last channel ((units of `x_n`)/s per V).
    pub b_u_hat: T,
    /// The known linear couplings `a_ij`; only the lower triangle (`j <= i`)
    /// is allowed (strict feedback), checked by `validate()`.
    pub linear: SMatrix<T, N, N>,
    /// The known gravity coefficients `g_i` of `cos(x_1)` (0 = left to the FWNNs).
    pub gravity: SVector<T, N>,
    /// Operating point `q0` (rad): the FWNN position input is `x1_hat - q0`.
    pub q0_rad: T,
}

/// A friction observer on one channel whose state is a mechanical velocity.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct FrictionChannel<T> {
    /// The observer (nominal Stribeck curve, initial estimates, bounds, rates, gate).
    pub observer: FrictionObserverConfig<T>,
    /// `b_i > 0`: the channel's gain on the friction torque, `x_i' = .. - b_i F_f,i`.
    pub b_hat: T,
    /// Physical velocity per unit of the channel's state, `v = scale x_i_hat`
    /// (1 when the state is the velocity itself).
    pub velocity_scale: T,
    /// Correction of `z_hat` by the output innovation,
    /// `z_hat' = v - alpha sigma0 h(v) z_hat + l (y - x1_hat)`; 0 is the
    /// paper's observer.
    pub innovation_gain: T,
}

/// The complete configuration of the order-`N` controller with `M` fuzzy rules.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct StrictConfig<T: Real, const N: usize, const M: usize> {
    /// Sample period `T` (s).
    pub dt_secs: T,
    /// Active parts of the law (the paper's presets).
    pub switches: Switches,
    /// Gains of the law.
    pub gains: StrictGains<T, N>,
    /// Observer gains `k_1 .. k_n` of (21).
    pub observer_gains: SVector<T, N>,
    /// Discretisation of the observer.
    pub observer_discretization: ObserverDiscretization,
    /// Exact or command-filtered derivatives of the virtual controls.
    pub derivatives: Derivatives<T>,
    /// Nonlinear-damping scales `d_i`: [`DampingScale::Rule`] applies the
    /// MODEL.md section 8 rule at every step; `Fixed(d)` uses `d` at every
    /// step. Beyond step 2, `(dlam_(i-1)/dy)^2` is of the order of the
    /// squared observer gains, so a fixed `d` near 1 makes an order-3 or
    /// higher loop unstable at any practical sample period (the rule gives
    /// `d_i ~ 1e-5` and less there; `analyze_strict` shows the radius).
    pub damping_scale: DampingScale<T>,
    /// A factor in `[0, 1]` on the damping scales of steps 3 .. n, on top
    /// of `damping_scale` (MODEL.md section 10: those terms multiply the
    /// encoder noise along the chain); 1 keeps section 8's rule as it is.
    /// No effect at `n = 2`.
    pub damping_beyond_step2: T,
    /// The robust (default) or the literal order-`n` law.
    pub form: LawForm,
    /// Boundary layer `phi` of `K2 sat(s/phi)`.
    pub boundary_layer: BoundaryLayer<T>,
    /// Output saturation `V_max` (V).
    pub v_max_volts: T,
    /// Nominal model.
    pub nominal: StrictNominal<T, N>,
    /// What drives the observer's last channel.
    pub observer_drive: ObserverDrive,
    /// Output on a rejected step.
    pub fault_output: FaultOutput,
    /// Innovation gate on the measurement.
    pub gate: MeasurementGate<T>,
    /// One FWNN per channel on the physical link states `(x1_hat - q0,
    /// x2_hat)`. Channel 1 (`fwnn[0]`) uses the first input only (its
    /// memberships `rules[l][0]` and the first sigmoid weight): `f_1`
    /// depends on `x_1` alone in strict feedback.
    #[cfg_attr(feature = "serde", serde(with = "crate::serde_arrays"))]
    pub fwnn: [FwnnChannel<T, 2, M>; N],
    /// Adaptive deadzone inverse at the input.
    pub deadzone: DeadzoneConfig<T>,
    /// Friction observers, on the channels that carry a mechanical velocity.
    #[cfg_attr(feature = "serde", serde(with = "crate::serde_arrays"))]
    pub friction: [Option<FrictionChannel<T>>; N],
    /// Which adaptive laws hold while the voltage saturates.
    pub saturation_freeze: SaturationFreeze,
    /// Samples the observer must have run before the friction and deadzone
    /// gates may open.
    pub gate_settle_samples: u32,
}

impl<T: Real, const N: usize, const M: usize> StrictConfig<T, N, M> {
    /// The innovation `y - x1_hat` enters the derivatives of the virtual
    /// controls: the literal form, or any form at `n = 2` (section 5).
    pub fn innovation_in_derivatives(&self) -> bool {
        N == 2 || self.form == LawForm::Literal
    }

    /// The boundary-layer width `phi` in use (0 means `sgn`).
    pub fn phi(&self) -> T {
        self.boundary_layer.width(self.gains.big_k2, self.dt_secs)
    }

    /// The fast gains of step `i` (0-based) other than its damping term:
    /// `c_i + rho_i^2/kappa_i` for `i < n`; for the last step the sliding
    /// mode's `K1 + rho_n^2/kappa_n + K2/phi + gamma_(n-1)` (whatever the
    /// switches, as MODEL.md section 8's rule).
    pub fn step_fast_gains(&self, i: usize) -> T {
        let g = &self.gains;
        let (rho, kappa) = (g.rho.get(i).copied(), g.kappa.get(i).copied());
        let r = match (rho, kappa) {
            (Some(r), Some(k)) => r * r / k,
            _ => T::zero(),
        };
        if i + 1 == N {
            let phi = self.phi();
            let k2phi = if phi > T::zero() {
                g.big_k2 / phi
            } else {
                T::zero()
            };
            let gam = g.gamma.get(N.wrapping_sub(2)).copied().unwrap_or(T::zero());
            g.big_k1 + r + k2phi + gam
        } else {
            g.c.get(i).copied().unwrap_or(T::zero()) + r
        }
    }
}

impl<T: Real, const M: usize> crate::config::ControllerConfig<T, M> {
    /// The same controller as an order-2 [`StrictConfig`]: the law of
    /// [`crate::BacksteppingSmc`] is [`crate::StrictSmc`] with `N = 2`.
    ///
    /// Channel 1's one-input network becomes `fwnn[0]` (its second
    /// membership column is a copy and is never evaluated); the friction
    /// observer sits on channel 2 with `b_2 = b_hat`; the observer keeps
    /// forward Euler; the damping scale is this configuration's `d2`.
    pub fn to_strict(&self) -> StrictConfig<T, 2, M> {
        let g = &self.gains;
        let f1 = &self.fwnn1;
        let mut rules1 = [[f1.network.rules[0][0]; 2]; M];
        for (r, src) in rules1.iter_mut().zip(f1.network.rules.iter()) {
            *r = [src[0], src[0]];
        }
        StrictConfig {
            dt_secs: self.dt_secs,
            switches: self.switches,
            gains: StrictGains {
                c: [g.c1, g.c2],
                gamma: [g.gamma1, g.gamma1],
                rho: [g.rho1, g.rho2],
                kappa: [g.kappa1, g.kappa2],
                big_k1: g.big_k1,
                big_k2: g.big_k2,
            },
            observer_gains: SVector::<T, 2>::new(self.observer.k1, self.observer.k2),
            observer_discretization: ObserverDiscretization::ForwardEuler,
            derivatives: Derivatives::Exact,
            damping_scale: DampingScale::Fixed(self.damping_scale()),
            damping_beyond_step2: T::one(),
            form: LawForm::Literal,
            boundary_layer: self.boundary_layer,
            v_max_volts: self.v_max_volts,
            nominal: StrictNominal {
                b_u_hat: self.nominal.b_u_hat,
                linear: SMatrix::zeros(),
                gravity: SVector::zeros(),
                q0_rad: self.nominal.q0_rad,
            },
            observer_drive: self.observer_drive,
            fault_output: self.fault_output,
            gate: self.gate,
            fwnn: [
                FwnnChannel {
                    enabled: f1.enabled,
                    network: FuzzyWaveletNetwork { rules: rules1 },
                    rate: f1.rate,
                    radius: f1.radius,
                    // channel 1 has one input: its feed-forward weight is `wf[0]`
                    initial: FwnnWeights {
                        phi: f1.initial.phi,
                        wf: nalgebra::Vector2::new(f1.initial.wf[0], T::zero()),
                    },
                },
                self.fwnn2,
            ],
            deadzone: self.deadzone,
            friction: [
                None,
                Some(FrictionChannel {
                    observer: self.friction,
                    b_hat: self.nominal.b_hat,
                    velocity_scale: T::one(),
                    innovation_gain: T::zero(),
                }),
            ],
            saturation_freeze: self.saturation_freeze,
            gate_settle_samples: self.gate_settle_samples,
        }
    }
}
