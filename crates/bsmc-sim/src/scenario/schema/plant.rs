//! The `[plant]` table (and its `[plant.order_n]` design): which plant,
//! its parameters, how it is integrated, and the order-n law's form.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::plant::{LinkParams, MassGeometry};

/// Plant parameters (MODEL.md section 1 symbols).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
#[allow(non_snake_case)]
pub struct PlantSpec {
    /// Which plant: `"link"` (the paper's, order 2, default),
    /// `"motor-link"` (with the armature's inductance, order 3) or
    /// `"flexible-joint"` (an elastic joint, order 4): MODEL.md section 9.
    /// The last two take the controller of `[order_n]`.
    pub kind: PlantKind,
    /// `m` (kg).
    pub m: f64,
    /// `L` (m).
    pub L: f64,
    /// `g` (m/s^2).
    pub g: f64,
    /// Link inertia `J` (kg m^2) at mass `m`; unset = the paper's `m L^2 /
    /// 3`. A uniform rod pivoted at an end is `m L^2 / 3`, a point mass at
    /// `L` is `m L^2`; a mass change scales it with the mass.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub J: Option<f64>,
    /// Peak gravity torque `tau_g` (Nm) at mass `m`, `G(q) = tau_g cos q`;
    /// unset = the paper's `m g L`. A uniform rod is `m g L / 2`, a point mass
    /// at `L` is `m g L`; a mass change scales it with the mass; `gravity =
    /// false` turns it off.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tau_g: Option<f64>,
    /// Gear ratio `n`.
    pub n: f64,
    /// `k_t` (Nm/A).
    pub k_t: f64,
    /// `R_m` (Ohm).
    pub R_m: f64,
    /// Gravity torque on/off.
    pub gravity: bool,
    /// Deadzone right slope.
    pub m_r: f64,
    /// Deadzone left slope.
    pub m_l: f64,
    /// Deadzone right break point (V).
    pub d_r: f64,
    /// Deadzone left break point (V).
    pub d_l: f64,
    /// `sigma0` (Nm/rad).
    pub sigma0: f64,
    /// `sigma1` (Nm s/rad).
    pub sigma1: f64,
    /// `sigma2` (Nm s/rad).
    pub sigma2: f64,
    /// `F_c` (Nm).
    pub F_c: f64,
    /// `F_s` (Nm).
    pub F_s: f64,
    /// Stribeck velocity `v_s` (rad/s).
    pub v_s: f64,
    /// Breakaway deflection as a fraction of `F_c / sigma0` (MODEL.md default 0.5).
    pub z_ba_fraction: f64,
    /// `"elasto-plastic"` or `"lugre"`.
    pub friction_model: FrictionModel,
    /// Encoder resolution (rad), 0 = ideal. Superseded by
    /// `sensor.resolution_rad` (read when that is 0; both set to different values
    /// is refused).
    pub encoder_resolution_rad: f64,
    /// RK4 sub-step (s) of `integrator = "rk4"`; with `"adaptive"` the
    /// first step tried, and its 1/2048 the shortest step.
    pub substep_secs: f64,
    /// How the plant is integrated over a control period: `"adaptive"`
    /// (Dormand–Prince 5(4) with error control, the default: steps sized
    /// to `tolerance`, from `substep_secs / 2048` to a whole period) or
    /// `"rk4"` (fixed RK4 sub-steps of `substep_secs`, split where the
    /// bristle state is stiff: the integrator before issue 34).
    pub integrator: IntegratorKind,
    /// Absolute error tolerance per adaptive step (rad for angles, rad/s
    /// for velocities, A for a current, scaled to `F_c / sigma0` for the
    /// bristle deflection); unused by `"rk4"`.
    pub tolerance: f64,
    /// Armature inductance `L_m` (H) of `"motor-link"`.
    pub L_m: f64,
    /// Spring stiffness `k` (Nm/rad) of `"flexible-joint"`.
    pub k_s: f64,
    /// Drive inertia `J_m` (kg m^2, link side) of `"flexible-joint"`.
    pub J_m: f64,
}

/// Plant selector.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum PlantKind {
    /// The paper's Scorbot link, order 2 (MODEL.md section 1).
    #[default]
    Link,
    /// The link driven through its armature (`L_m i' = D(V) - R_m i - n k_t q'`), order 3.
    MotorLink,
    /// Spong's elastic joint (drive, spring, link; friction on the drive), order 4.
    FlexibleJoint,
}

impl PlantSpec {
    /// The link inertia `J` (kg m^2): `plant.J`, or `m L^2 / 3`.
    pub fn link_inertia_kg_m2(&self) -> f64 {
        self.geometry().inertia_kg_m2(self.m, self.L)
    }

    /// The gravity torque's peak `tau_g` (Nm): `plant.tau_g`, or `m g L`;
    /// 0 with `gravity = false`.
    pub fn gravity_torque_peak_nm(&self) -> f64 {
        if self.gravity {
            self.geometry()
                .gravity_torque_peak_nm(self.m, self.L, self.g)
        } else {
            0.0
        }
    }

    /// `J` and `tau_g` per kilogram of `m`, the form the plants keep.
    pub fn geometry(&self) -> MassGeometry {
        MassGeometry {
            inertia_per_kg_m2: self.J.map(|j| j / self.m),
            gravity_torque_per_kg: self.tau_g.map(|t| t / self.m),
        }
    }
}

impl PlantKind {
    /// The order `n` of the plant in strict-feedback form.
    pub fn order(self) -> usize {
        match self {
            PlantKind::Link => 2,
            PlantKind::MotorLink => 3,
            PlantKind::FlexibleJoint => 4,
        }
    }

    /// The name used in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            PlantKind::Link => "link",
            PlantKind::MotorLink => "motor-link",
            PlantKind::FlexibleJoint => "flexible-joint",
        }
    }
}

/// How the order-`n` law gets the virtual controls' derivatives (MODEL.md 9.6, 9.8).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum DerivativeMode {
    /// The paper's partial derivatives, by forward-mode automatic differentiation.
    #[default]
    Exact,
    /// Command-filtered backstepping (Farrell et al. 2009).
    CommandFiltered,
}

impl DerivativeMode {
    /// The name used in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            DerivativeMode::Exact => "exact",
            DerivativeMode::CommandFiltered => "command-filtered",
        }
    }
}

/// Which order-`n` law runs (MODEL.md section 10).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum LawFormSpec {
    /// Section 10's robust form: no observer output correction inside the
    /// derivatives of the virtual controls (the default).
    #[default]
    Robust,
    /// Section 9's literal derivation, to reproduce it.
    Literal,
}

impl LawFormSpec {
    /// The name used in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            LawFormSpec::Robust => "robust",
            LawFormSpec::Literal => "literal",
        }
    }
}

/// How the order-`n` observer's gains are chosen (MODEL.md sections 9, 10).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum ObserverGainsSpec {
    /// Every pole at `-observer_pole_rad_s` on the nominal model (the default).
    #[default]
    Poles,
    /// Steady-state Kalman gains: the scenario's sensor variance (`q^2/12 +
    /// sigma^2`) against a held input disturbance of `kalman_input_noise_volts`.
    Kalman,
}

impl ObserverGainsSpec {
    /// The name used in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            ObserverGainsSpec::Poles => "poles",
            ObserverGainsSpec::Kalman => "kalman",
        }
    }
}

/// The order-`n` controller (MODEL.md section 9) of the `"motor-link"` and
/// `"flexible-joint"` plants. Every list has one entry per step `1 .. n`.
/// The other sections apply as for the link: `[gains]` gives `K1` and `K2`
/// (its `c1`, `c2`, `gamma1`, `rho*`, `kappa*`, `k1`, `k2` are the link's
/// and unused here), `[adaptation]` the deadzone and friction rates and
/// `M_theta` (its `eta_theta` is the link's: see `eta_theta` here),
/// `[controller]` the period, saturation, gates, damping and boundary-layer
/// rules (its `fwnn1_enabled` is the link's: see `fwnn_channels` here). The nominal model `F_i` and the observer's placement come from the
/// plant's constants (or `[nominal]`): docs/MODEL.md section 9.13.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct OrderNSpec {
    /// `"robust"` (default: MODEL.md section 10, no observer output
    /// correction inside `Omega_i`) or `"literal"` (section 9's derivation).
    pub form: LawFormSpec,
    /// A factor in `[0, 1]` on the nonlinear-damping scales of steps 3 ..
    /// n, on top of `[controller]`'s damping rule (1 = the rule as it is).
    pub damping_beyond_step2: f64,
    /// `"exact"` (default) or `"command-filtered"`.
    pub derivatives: DerivativeMode,
    /// Command filters' natural frequency times the period, `omega_n T`.
    pub filter_omega_n_t: f64,
    /// Command filters' damping ratio `zeta`.
    pub filter_zeta: f64,
    /// `c_1 .. c_n`.
    pub c: Vec<f64>,
    /// `gamma_1 .. gamma_n` of the sliding surface (the last is unused).
    pub gamma: Vec<f64>,
    /// `rho_1 .. rho_n`.
    pub rho: Vec<f64>,
    /// `kappa_1 .. kappa_n`.
    pub kappa: Vec<f64>,
    /// Every observer pole at `-p` (rad/s), placed on the nominal linear model
    /// (with `observer = "poles"`).
    pub observer_pole_rad_s: f64,
    /// `"poles"` (default: `observer_pole_rad_s`) or `"kalman"` (steady-state
    /// Kalman gains on the zero-order-hold nominal model, the measurement
    /// variance from `[sensor]`: it needs a resolution or noise).
    pub observer: ObserverGainsSpec,
    /// The Kalman gains' one knob: the standard deviation (V) of a
    /// disturbance at the input, held over each period (process noise `b_u
    /// w` on `x_n'`). Larger: a faster observer that passes more encoder noise.
    pub kalman_input_noise_volts: f64,
    /// The channels (1-based) that carry an FWNN; channel 1 takes its
    /// position input only.
    pub fwnn_channels: Vec<u32>,
    /// FWNN adaptation rate `eta_theta` of every channel.
    pub eta_theta: f64,
    /// Correction gain of the friction observer's `z_hat` by the output
    /// innovation (1/s per rad; 0 = the paper's observer).
    pub friction_innovation_gain: f64,
}

impl Default for OrderNSpec {
    fn default() -> Self {
        Self {
            form: LawFormSpec::Robust,
            damping_beyond_step2: 1.0,
            derivatives: DerivativeMode::Exact,
            filter_omega_n_t: 1.0,
            filter_zeta: 1.0,
            c: Vec::new(),
            gamma: Vec::new(),
            rho: Vec::new(),
            kappa: Vec::new(),
            observer_pole_rad_s: 300.0,
            observer: ObserverGainsSpec::Poles,
            kalman_input_noise_volts: 0.03,
            fwnn_channels: Vec::new(),
            eta_theta: 10.0,
            friction_innovation_gain: 0.0,
        }
    }
}

/// Plant integrator selector (`plant.integrator`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum IntegratorKind {
    /// Dormand–Prince 5(4) with error control.
    #[default]
    Adaptive,
    /// Fixed RK4 sub-steps.
    Rk4,
}

/// Friction model selector.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum FrictionModel {
    /// Elasto-plastic (Dupont et al.).
    ElastoPlastic,
    /// LuGre.
    Lugre,
}

impl Default for PlantSpec {
    fn default() -> Self {
        let p = LinkParams::default();
        let f = p.friction;
        Self {
            m: p.mass_kg,
            L: p.length_m,
            g: p.gravity_m_s2,
            J: None,
            tau_g: None,
            n: p.gear_ratio,
            k_t: p.torque_constant_nm_per_a,
            R_m: p.resistance_ohm,
            gravity: true,
            m_r: p.deadzone.m_r,
            m_l: p.deadzone.m_l,
            d_r: p.deadzone.d_r_volts,
            d_l: p.deadzone.d_l_volts,
            sigma0: f.sigma0,
            sigma1: f.sigma1,
            sigma2: f.sigma2,
            F_c: f.stribeck.f_c,
            F_s: f.stribeck.f_s,
            v_s: f.stribeck.v_s,
            z_ba_fraction: 0.5,
            friction_model: FrictionModel::ElastoPlastic,
            encoder_resolution_rad: 0.0,
            substep_secs: 1e-4,
            integrator: IntegratorKind::Adaptive,
            tolerance: crate::Tolerance::default().absolute,
            kind: PlantKind::Link,
            L_m: crate::MotorLink::INDUCTANCE_H,
            k_s: crate::FlexibleJoint::STIFFNESS_NM_PER_RAD,
            J_m: crate::FlexibleJoint::DRIVE_INERTIA_KG_M2,
        }
    }
}
