//! The order-`n` controller from a plant's physical constants
//! ([`StrictConfig::for_plant`], and [`StrictConfig::motor_link`] /
//! [`StrictConfig::flexible_joint`] in one call), as
//! [`ControllerConfig::for_joint`](crate::ControllerConfig::for_joint) is for
//! `n = 2`: the nominal model in the controller's coordinates (docs/MODEL.md
//! section 9.13), the observer placed on it, the adaptation scaled to the
//! plant's input gain (MODEL.md section 9, "adaptation scaled to the plant"),
//! and every other field the section 8 default.
#![allow(clippy::indexing_slicing)]

use nalgebra::{SMatrix, SVector};

use crate::config::{
    BoundaryLayer, DampingScale, FaultOutput, FwnnChannel, MeasurementGate, ObserverDrive,
    SaturationFreeze,
};
use crate::deadzone::{Deadzone, DeadzoneConfig, DeadzoneLaw, DeadzoneRates};
use crate::error::{check, ConfigError};
use crate::friction::{ElastoPlastic, FrictionObserverConfig, FrictionRates};
use crate::fwnn::{FuzzyWaveletNetwork, FwnnWeights};
use crate::paper;
use crate::preset::Preset;
use crate::scalar::{c, Real};

use super::config::{
    Derivatives, FrictionChannel, LawForm, ObserverDiscretization, StrictConfig, StrictGains,
    StrictNominal,
};
use super::placement::observer_gains_for;

/// A link driven by a DC motor through a gearbox: what both benchmark plants
/// of MODEL.md section 9 share with the paper's Scorbot link.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(bound = "T: crate::serde_arrays::Value"))]
pub struct DrivenLink<T> {
    /// Link inertia `J` about the joint (kg m^2).
    pub inertia_kg_m2: T,
    /// Peak gravity torque `tau_g` of `G(q) = tau_g cos q` (Nm; 0 without gravity).
    pub gravity_torque_nm: T,
    /// Gear ratio `n`.
    pub gear_ratio: T,
    /// Motor torque constant `k_t` (Nm/A).
    pub torque_constant_nm_per_a: T,
    /// Armature resistance `R_m` (ohm).
    pub resistance_ohm: T,
    /// The drive's deadzone (the initial estimates; the bounds are set around it).
    pub deadzone: Deadzone<T>,
    /// Nominal friction of the moving side the motor turns (Nm).
    pub friction: ElastoPlastic<T>,
}

impl<T: Real> DrivenLink<T> {
    /// The paper's Scorbot link: `J = m L^2 / 3`, `tau_g = m L g`, its
    /// gearbox, motor, deadzone and friction.
    pub fn scorbot() -> Self {
        Self {
            inertia_kg_m2: paper::inertia_kg_m2(),
            gravity_torque_nm: c(paper::MASS_KG * paper::LENGTH_M * paper::GRAVITY_M_S2),
            gear_ratio: c(paper::GEAR_RATIO),
            torque_constant_nm_per_a: c(paper::TORQUE_CONSTANT_NM_PER_A),
            resistance_ohm: c(paper::RESISTANCE_OHM),
            deadzone: Deadzone::paper(),
            friction: ElastoPlastic::paper(),
        }
    }

    fn validate(&self) -> Result<(), ConfigError> {
        check::positive(self.inertia_kg_m2, "link.inertia_kg_m2")?;
        check::non_negative(self.gravity_torque_nm, "link.gravity_torque_nm")?;
        check::positive(self.gear_ratio, "link.gear_ratio")?;
        check::positive(
            self.torque_constant_nm_per_a,
            "link.torque_constant_nm_per_a",
        )?;
        check::positive(self.resistance_ohm, "link.resistance_ohm")?;
        check::positive(self.deadzone.m_r, "link.deadzone.m_r")?;
        check::positive(self.deadzone.m_l, "link.deadzone.m_l")?;
        check::non_negative(self.deadzone.d_r_volts, "link.deadzone.d_r_volts")?;
        check::non_positive(self.deadzone.d_l_volts, "link.deadzone.d_l_volts")?;
        self.friction.validate()
    }
}

/// The known part of an order-`N` plant in the controller's coordinates
/// (every coefficient on the next state 1), and the `n = 2` link's gains the
/// adaptation is scaled from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StrictModel<T, const N: usize> {
    /// Input gain `b_u` of the last channel.
    pub b_u_hat: T,
    /// Lower-triangular couplings `a_ij`.
    pub linear: SMatrix<T, N, N>,
    /// Coefficients of `cos(x1)`.
    pub gravity: SVector<T, N>,
    /// The channel (0-based) whose state is the velocity friction acts on.
    pub friction_channel: usize,
    /// That channel's gain `b_i` on the friction torque.
    pub friction_gain: T,
    /// Physical velocity per unit of that channel's state.
    pub velocity_scale: T,
    /// The same link's `n = 2` model (`b = 1/J`, `b_u = K_u/J`, `q0` unused):
    /// `[adaptation]` rates and `M_theta` are given in its units.
    pub link: crate::config::NominalPlant<T>,
}

impl<T: Real> StrictModel<T, 3> {
    /// `motor-link` (docs/MODEL.md 9.13): `x = (q, q', (n k_t / J) i)`, so
    /// that `x3' = b_u D(V) - (R_m/L_m) x3 - (n k_t)^2/(J L_m) x2` with
    /// `b_u = n k_t / (J L_m)`; gravity `-tau_g/J` and friction `-F_f/J`
    /// on channel 2.
    pub fn motor_link(link: &DrivenLink<T>, inductance_h: T) -> Self {
        let j = link.inertia_kg_m2;
        let kn = link.gear_ratio * link.torque_constant_nm_per_a;
        let mut linear = SMatrix::<T, 3, 3>::zeros();
        let mut gravity = SVector::<T, 3>::zeros();
        gravity[1] = -link.gravity_torque_nm / j;
        linear[(2, 2)] = -link.resistance_ohm / inductance_h;
        linear[(2, 1)] = -kn * kn / (j * inductance_h);
        Self {
            b_u_hat: kn / (j * inductance_h),
            linear,
            gravity,
            friction_channel: 1,
            friction_gain: T::one() / j,
            velocity_scale: T::one(),
            link: link_model(link),
        }
    }
}

impl<T: Real> StrictModel<T, 4> {
    /// `flexible-joint` (docs/MODEL.md 9.13): `x = (q1, q1', (k/J) q2,
    /// (k/J) q2')`, so that `x2' = x3 - (k/J) x1 - G/J` and
    /// `x4' = b_u D(V) + k^2/(J J_m) x1 - (k/J_m) x3 - k/(J J_m) F_f(q2')`
    /// with `b_u = k K_u / (J J_m)`; the drive velocity is `q2' = (J/k) x4`.
    pub fn flexible_joint(link: &DrivenLink<T>, stiffness_nm_per_rad: T, drive_inertia: T) -> Self {
        let (j, k, jm) = (link.inertia_kg_m2, stiffness_nm_per_rad, drive_inertia);
        let kn = link.gear_ratio * link.torque_constant_nm_per_a;
        let mut linear = SMatrix::<T, 4, 4>::zeros();
        let mut gravity = SVector::<T, 4>::zeros();
        gravity[1] = -link.gravity_torque_nm / j;
        linear[(1, 0)] = -k / j;
        linear[(3, 0)] = k * k / (j * jm);
        linear[(3, 2)] = -k / jm;
        Self {
            b_u_hat: k * (kn / link.resistance_ohm) / (j * jm),
            linear,
            gravity,
            friction_channel: 3,
            friction_gain: k / (j * jm),
            velocity_scale: j / k,
            link: link_model(link),
        }
    }
}

/// The `n = 2` model of the same link, in the order of operations of the
/// simulator's `LinkParams` (bit-identical scenarios).
fn link_model<T: Real>(link: &DrivenLink<T>) -> crate::config::NominalPlant<T> {
    let j = link.inertia_kg_m2;
    let k_u = link.gear_ratio * link.torque_constant_nm_per_a / link.resistance_ohm;
    crate::config::NominalPlant {
        b_hat: T::one() / j,
        b_u_hat: k_u / j,
        q0_rad: T::zero(),
    }
}

/// What [`StrictConfig::for_plant`] is built from: the plant's model and
/// constants, the gains and the few design choices MODEL.md section 10
/// makes per plant. Everything else is derived.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StrictSpec<T, const N: usize, const M: usize> {
    /// Sample period `T` (s).
    pub dt_secs: T,
    /// The nominal model ([`StrictModel::motor_link`], [`StrictModel::flexible_joint`]).
    pub model: StrictModel<T, N>,
    /// Operating point `q0` (rad).
    pub q0_rad: T,
    /// Nominal deadzone (initial estimates; the bounds are set around it).
    pub deadzone: Deadzone<T>,
    /// Nominal friction on the model's friction channel (Nm).
    pub friction: ElastoPlastic<T>,
    /// The law's gains.
    pub gains: StrictGains<T, N>,
    /// Every observer pole at `-p` (rad/s), placed on the nominal linear
    /// model; chosen per plant by the noise budget (MODEL.md section 10).
    pub observer_pole_rad_s: T,
    /// Factor in `[0, 1]` on the damping beyond step 2 (MODEL.md section 10).
    pub damping_beyond_step2: T,
    /// Boundary layer of `K2 sat(s/phi)`.
    pub boundary_layer: BoundaryLayer<T>,
    /// Output saturation `V_max` (V).
    pub v_max_volts: T,
    /// Which channels carry an FWNN (`fwnn_channels[i]` is channel `i + 1`).
    pub fwnn_channels: [bool; N],
    /// The FWNNs' network (every channel).
    pub network: FuzzyWaveletNetwork<T, 2, M>,
    /// FWNN adaptation rate `eta_theta` of every channel.
    pub eta_theta: T,
    /// `M_theta` in the `n = 2` link's units (an acceleration); the last
    /// channel's radius is `M_theta b_u / (K_u/J)`.
    pub m_theta: T,
    /// Deadzone rates in the `n = 2` link's units (divided by `b_u / (K_u/J)`).
    pub deadzone_rates: DeadzoneRates<T>,
    /// Friction rates in the `n = 2` link's units (divided by `b_i / (1/J)`).
    pub friction_rates: FrictionRates<T>,
    /// The friction laws' gate `|y - x1_hat| <` this (rad); 0 keeps them off.
    pub friction_gate_rad: T,
    /// Correction gain of the friction observer's `z_hat` by the innovation.
    pub friction_innovation_gain: T,
    /// Which parts of the law are on.
    pub preset: Preset,
}

/// The paper's simulation rate table (MODEL.md section 8), in the `n = 2`
/// link's units.
fn paper_deadzone_rates<T: Real>() -> DeadzoneRates<T> {
    let r = crate::joint::Rates::<T>::paper_simulation();
    DeadzoneRates {
        eta_mr: r.eta_m,
        eta_ml: r.eta_m,
        eta_dr: r.eta_d,
        eta_dl: r.eta_d,
    }
}

impl<T: Real, const N: usize> StrictSpec<T, N, 7> {
    /// The parts both benchmark designs share: the paper's printed network,
    /// sliding-mode gains `K1 = 5`, `K2 = 0.25`, `phi = 0.005` (the noise
    /// budget), 24 V, `eta_theta = 10`, `M_theta = 100` and the paper's
    /// rate table in the link's units, an FWNN on the last channel.
    fn benchmark(dt_secs: T, model: StrictModel<T, N>, link: &DrivenLink<T>, c_i: f64) -> Self {
        let mut fwnn_channels = [false; N];
        fwnn_channels[N - 1] = true;
        Self {
            dt_secs,
            model,
            q0_rad: T::zero(),
            deadzone: link.deadzone,
            friction: link.friction,
            gains: StrictGains {
                c: [c(c_i); N],
                gamma: [c(0.5); N],
                rho: [c(0.1); N],
                kappa: [c(0.1); N],
                big_k1: c(5.0),
                big_k2: c(0.25),
            },
            observer_pole_rad_s: c(300.0),
            damping_beyond_step2: T::one(),
            boundary_layer: BoundaryLayer::Width(c(0.005)),
            v_max_volts: c(24.0),
            fwnn_channels,
            network: FuzzyWaveletNetwork::paper(),
            eta_theta: c(10.0),
            m_theta: c(100.0),
            deadzone_rates: paper_deadzone_rates(),
            friction_rates: crate::joint::Rates::<T>::paper_simulation().friction,
            friction_gate_rad: c(1e-3),
            friction_innovation_gain: T::zero(),
            preset: Preset::Bsdfc,
        }
    }
}

impl<T: Real> StrictSpec<T, 3, 7> {
    /// `scenarios/motor-link.toml`'s design for a motor-driven link with
    /// armature inductance `inductance_h`: 5 kHz, `c_i = 25`, poles at
    /// -250 rad/s and the damping beyond step 2 times 0.1 (the noise budget
    /// with a 20-bit encoder), the friction `alpha` rate 30 (1 % of the
    /// paper's: its regressor is large at this rate).
    pub fn motor_link(link: &DrivenLink<T>, inductance_h: T, preset: Preset) -> Self {
        let mut s = Self::benchmark(
            c(2e-4),
            StrictModel::motor_link(link, inductance_h),
            link,
            25.0,
        );
        s.observer_pole_rad_s = c(250.0);
        s.damping_beyond_step2 = c(0.1);
        s.friction_rates.eta_alpha = c(30.0);
        s.preset = preset;
        s
    }
}

impl<T: Real> StrictSpec<T, 4, 7> {
    /// `scenarios/flexible-joint.toml`'s design for a link driven through a
    /// spring of `stiffness_nm_per_rad` by a drive of inertia `drive_inertia`:
    /// 2 kHz, `c_i = 10`, poles at -150 rad/s and the damping beyond step 2
    /// times 0.05 (the noise budget with a 20-bit encoder), the deadzone
    /// rates a twentieth of the paper's, and the friction laws off (their
    /// gate 0: on the drive the encoder does not see they drift, MODEL.md
    /// section 9; the observer runs on the nominal parameters).
    pub fn flexible_joint(
        link: &DrivenLink<T>,
        stiffness_nm_per_rad: T,
        drive_inertia: T,
        preset: Preset,
    ) -> Self {
        let mut s = Self::benchmark(
            c(5e-4),
            StrictModel::flexible_joint(link, stiffness_nm_per_rad, drive_inertia),
            link,
            10.0,
        );
        s.observer_pole_rad_s = c(150.0);
        s.damping_beyond_step2 = c(0.05);
        s.deadzone_rates = DeadzoneRates {
            eta_mr: c(0.5),
            eta_ml: c(0.5),
            eta_dr: c(1.5),
            eta_dl: c(1.5),
        };
        s.friction_gate_rad = T::zero();
        s.preset = preset;
        s
    }
}

impl<T: Real, const N: usize, const M: usize> StrictSpec<T, N, M> {
    fn validate(&self) -> Result<(), ConfigError> {
        check::positive(self.dt_secs, "dt_secs")?;
        check::positive(self.model.b_u_hat, "model.b_u_hat")?;
        check::positive(self.model.link.b_hat, "model.link.b_hat")?;
        check::positive(self.model.link.b_u_hat, "model.link.b_u_hat")?;
        check::positive(self.model.friction_gain, "model.friction_gain")?;
        check::positive(self.model.velocity_scale, "model.velocity_scale")?;
        if self.model.friction_channel >= N {
            return Err(ConfigError::OutOfRange {
                field: "model.friction_channel",
            });
        }
        check::finite(self.q0_rad, "q0_rad")?;
        check::positive(self.observer_pole_rad_s, "observer_pole_rad_s")?;
        check::within(
            self.damping_beyond_step2,
            T::zero(),
            T::one(),
            "damping_beyond_step2",
        )?;
        check::positive(self.v_max_volts, "v_max_volts")?;
        check::non_negative(self.eta_theta, "eta_theta")?;
        check::positive(self.m_theta, "m_theta")?;
        check::non_negative(self.friction_gate_rad, "friction_gate_rad")?;
        check::non_negative(self.friction_innovation_gain, "friction_innovation_gain")?;
        Ok(())
    }
}

impl<T: Real, const N: usize, const M: usize> StrictConfig<T, N, M> {
    /// The order-`N` configuration of the plant in `spec`: everything not
    /// in `spec` derived as [`ControllerConfig::for_joint`] derives it for
    /// `n = 2` (MODEL.md sections 8-10):
    ///
    /// - **Observer**: every pole at `-spec.observer_pole_rad_s`, placed on
    ///   the nominal linear model ([`observer_gains_for`]), discretized by
    ///   zero-order hold, driven by the applied input; exact derivatives,
    ///   the robust law of section 10.
    /// - **Damping**: section 8's rule at every step, times
    ///   `spec.damping_beyond_step2` beyond step 2.
    /// - **Adaptation scaled to the plant** (section 9): with `s_u = b_u /
    ///   (K_u/J)` and `s_f = b_i / (1/J)` (the friction channel's gain
    ///   over the link's), the deadzone rates are `spec.deadzone_rates /
    ///   s_u`, the friction rates `spec.friction_rates / s_f`, the last
    ///   channel's `M_theta` is `spec.m_theta s_u` (the link's authority in
    ///   volts) and the lower channels' `spec.m_theta`; each law then keeps
    ///   the bandwidth it has on the link.
    /// - **Bounds** around the nominal deadzone and friction as
    ///   `for_joint` sets them; **gates**: deadzone 1 mrad, friction
    ///   `spec.friction_gate_rad`, innovation 0.2 rad for up to 50 ms of
    ///   samples, the laws waiting 20 ms of samples after a (re)sync; the
    ///   last voltage held on a fault, every law frozen while the voltage
    ///   saturates, the sign-corrected deadzone laws.
    ///
    /// The loop's stability is not checked here (the order-`n` analysis
    /// needs `std`): check it with `analyze_strict`. Errors: a field of
    /// `spec` out of range (named), or whatever [`StrictConfig::validate`]
    /// finds in the result.
    ///
    /// [`ControllerConfig::for_joint`]: crate::ControllerConfig::for_joint
    pub fn for_plant(spec: &StrictSpec<T, N, M>) -> Result<Self, ConfigError> {
        spec.validate()?;
        let m = &spec.model;
        let observer_gains = observer_gains_for(&m.linear, spec.observer_pole_rad_s).ok_or(
            ConfigError::OutOfRange {
                field: "observer_pole_rad_s",
            },
        )?;
        let input = m.b_u_hat / m.link.b_u_hat;
        let friction_scale = m.friction_gain / m.link.b_hat;
        let mut fwnn = [FwnnChannel {
            enabled: false,
            network: spec.network,
            rate: spec.eta_theta,
            radius: spec.m_theta,
            initial: FwnnWeights::zeros(),
        }; N];
        fwnn[N - 1].radius = spec.m_theta * input;
        for (f, &on) in fwnn.iter_mut().zip(&spec.fwnn_channels) {
            f.enabled = on;
        }
        let mut rates = spec.friction_rates;
        for eta in [
            &mut rates.eta_0,
            &mut rates.eta_3,
            &mut rates.eta_4,
            &mut rates.eta_alpha,
        ] {
            *eta /= friction_scale;
        }
        let mut observer = FrictionObserverConfig::nominal(&spec.friction, rates);
        observer.gate_rad = spec.friction_gate_rad;
        let mut friction = [None; N];
        friction[m.friction_channel] = Some(FrictionChannel {
            observer,
            b_hat: m.friction_gain,
            velocity_scale: m.velocity_scale,
            innovation_gain: spec.friction_innovation_gain,
        });
        let mut dz_rates = spec.deadzone_rates;
        for eta in [
            &mut dz_rates.eta_mr,
            &mut dz_rates.eta_ml,
            &mut dz_rates.eta_dr,
            &mut dz_rates.eta_dl,
        ] {
            *eta /= input;
        }
        let samples = |secs: f64| -> u32 {
            let n = (c::<T>(secs) / spec.dt_secs).round();
            n.to_subset().map_or(1, |x: f64| x.clamp(1.0, 1e6) as u32)
        };
        let cfg = Self {
            dt_secs: spec.dt_secs,
            switches: spec.preset.switches(),
            gains: spec.gains,
            observer_gains,
            observer_discretization: ObserverDiscretization::ZeroOrderHold,
            derivatives: Derivatives::Exact,
            damping_scale: DampingScale::Rule,
            damping_beyond_step2: spec.damping_beyond_step2,
            form: LawForm::Robust,
            boundary_layer: spec.boundary_layer,
            v_max_volts: spec.v_max_volts,
            nominal: StrictNominal {
                b_u_hat: m.b_u_hat,
                linear: m.linear,
                gravity: m.gravity,
                q0_rad: spec.q0_rad,
            },
            observer_drive: ObserverDrive::AppliedAcceleration,
            fault_output: FaultOutput::HoldLast,
            gate: MeasurementGate {
                innovation_limit_rad: c(0.2),
                max_rejections: samples(0.05),
            },
            fwnn,
            deadzone: DeadzoneConfig {
                initial: spec.deadzone.as_estimate(),
                bounds: crate::joint::bounds_around(&spec.deadzone),
                rates: dz_rates,
                law: DeadzoneLaw::Corrected,
                gate_rad: Some(c(1e-3)),
            },
            friction,
            saturation_freeze: SaturationFreeze::AllLaws,
            gate_settle_samples: samples(0.02),
        };
        cfg.validate()?;
        Ok(cfg)
    }
}

impl<T: Real> StrictConfig<T, 3, 7> {
    /// The motor-link controller of `link` with armature inductance
    /// `inductance_h`, in one call: [`StrictSpec::motor_link`] through
    /// [`StrictConfig::for_plant`].
    ///
    /// ```
    /// use bsmc_core::*;
    /// let cfg = StrictConfig::<f64, 3, 7>::motor_link(&DrivenLink::scorbot(), 2e-3, Preset::Bsdfc)?;
    /// let mut ctl = StrictSmc::new(cfg)?;
    /// let out = ctl.step(0.0, ReferenceN::constant(0.0));
    /// assert!(out.voltage.abs() <= 24.0);
    /// # Ok::<(), ConfigError>(())
    /// ```
    pub fn motor_link(
        link: &DrivenLink<T>,
        inductance_h: T,
        preset: Preset,
    ) -> Result<Self, ConfigError> {
        link.validate()?;
        check::positive(inductance_h, "inductance_h")?;
        Self::for_plant(&StrictSpec::motor_link(link, inductance_h, preset))
    }
}

impl<T: Real> StrictConfig<T, 4, 7> {
    /// The flexible-joint controller of `link` driven through a spring of
    /// `stiffness_nm_per_rad` by a drive of inertia `drive_inertia`, in one
    /// call: [`StrictSpec::flexible_joint`] through [`StrictConfig::for_plant`].
    ///
    /// ```
    /// use bsmc_core::*;
    /// let cfg = StrictConfig::<f64, 4, 7>::flexible_joint(
    ///     &DrivenLink::scorbot(), 100.0, 0.02, Preset::Bsdfc)?;
    /// let mut ctl = StrictSmc::new(cfg)?;
    /// let out = ctl.step(0.0, ReferenceN::constant(0.0));
    /// assert!(out.voltage.abs() <= 24.0);
    /// # Ok::<(), ConfigError>(())
    /// ```
    pub fn flexible_joint(
        link: &DrivenLink<T>,
        stiffness_nm_per_rad: T,
        drive_inertia: T,
        preset: Preset,
    ) -> Result<Self, ConfigError> {
        link.validate()?;
        check::positive(stiffness_nm_per_rad, "stiffness_nm_per_rad")?;
        check::positive(drive_inertia, "drive_inertia")?;
        Self::for_plant(&StrictSpec::flexible_joint(
            link,
            stiffness_nm_per_rad,
            drive_inertia,
            preset,
        ))
    }
}
