//! The controller's tables: `[gains]`, `[controller]`, `[adaptation]` and
//! `[initial]`.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Gains, MODEL.md symbols.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
#[allow(non_snake_case)]
pub struct GainsSpec {
    /// `c1`.
    pub c1: f64,
    /// `c2` (without sliding mode).
    pub c2: f64,
    /// `gamma1`.
    pub gamma1: f64,
    /// `K1`.
    pub K1: f64,
    /// `K2`.
    pub K2: f64,
    /// `rho1`.
    pub rho1: f64,
    /// `kappa1`.
    pub kappa1: f64,
    /// `rho2`.
    pub rho2: f64,
    /// `kappa2`.
    pub kappa2: f64,
    /// Observer `k1`.
    pub k1: f64,
    /// Observer `k2`.
    pub k2: f64,
}

/// `"rule"` or a number.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(untagged)]
pub enum RuleOr {
    /// A number.
    Value(f64),
    /// The MODEL.md section 8 rule.
    Rule(RuleWord),
}

/// The word `rule`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum RuleWord {
    /// `"rule"`.
    Rule,
}

/// `d2`: `"rule"`, `"per-preset-rule"` or a number.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(untagged)]
pub enum DampingSpec {
    /// A number (`1` = the paper's literal law).
    Value(f64),
    /// A rule of MODEL.md section 8.
    Rule(DampingRule),
}

/// The damping-scale rules.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum DampingRule {
    /// `"rule"`: one `d2` per gain set, the same for every preset (default).
    Rule,
    /// `"per-preset-rule"`: the rule with each preset's own fast gains.
    PerPresetRule,
}

/// A gate in rad or `"off"`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(untagged)]
pub enum GateSpec {
    /// The gate (rad).
    Value(f64),
    /// No gate.
    Off(OffWord),
}

/// The word `off`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum OffWord {
    /// `"off"`.
    Off,
}

/// Which adaptive laws hold while the voltage saturates.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Freeze {
    /// `"all"`: FWNN, friction and deadzone laws (default).
    All,
    /// `"deadzone"`: the deadzone laws only.
    Deadzone,
    /// `"none"`: the paper's literal laws.
    None,
}

/// Controller options.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSpec {
    /// Sample period `T` (s).
    pub dt_secs: f64,
    /// `d2`: `"rule"` (default, one value per gain set), `"per-preset-rule"`
    /// or a number (1 = literal paper law).
    pub damping_scale: DampingSpec,
    /// `phi`: `"rule"` (`4 K2 T`, default) or a width (0 = literal `sgn`).
    pub boundary_layer: RuleOr,
    /// `V_max` (V).
    pub v_max_volts: f64,
    /// `"applied"` (default) or `"desired"` (the paper's `a_d`).
    pub observer_drive: Drive,
    /// `"corrected"` (default) or `"printed"`.
    pub deadzone_law: Law,
    /// Which adaptive laws hold while the voltage saturates: `"all"`
    /// (default), `"deadzone"` or `"none"`.
    pub freeze_when_saturated: Freeze,
    /// `"paper"` (default) or `"matched"` FWNN memberships.
    pub fwnn: FwnnPreset,
    /// Use the channel-1 FWNN.
    pub fwnn1_enabled: bool,
    /// Friction adaptation gate (rad).
    pub friction_gate_rad: f64,
    /// Deadzone adaptation gate (rad) or `"off"`.
    pub deadzone_gate_rad: GateSpec,
    /// Samples the observer must have run since its last (re)sync before
    /// the friction and deadzone gates may open.
    pub gate_settle_samples: u32,
    /// Innovation gate `|y - x1_hat|` (rad); 0 disables it.
    pub innovation_limit_rad: f64,
    /// Consecutive gate rejections before the observer re-synchronises.
    pub max_rejections: u32,
    /// The drive reports the voltage it applied over each period to the
    /// controller (`step_with`: the observer is corrected to it and the
    /// adaptive laws hold while it differs from the command). The report is
    /// the command through the drive's own limit (an `actuator-limit`
    /// fault), without the disturbance voltage, which stays unknown. Default
    /// `false`: the controller assumes its own output was applied. Every
    /// plant, for the presets and the baselines.
    pub report_applied: bool,
}

/// Observer drive selector.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Drive {
    /// Applied acceleration.
    Applied,
    /// Desired acceleration `a_d`.
    Desired,
}

/// Deadzone law selector.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Law {
    /// Sign-corrected.
    Corrected,
    /// As printed.
    Printed,
}

/// FWNN membership preset.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum FwnnPreset {
    /// The paper's memberships (`a = 1`).
    Paper,
    /// Dilations matched to the working range.
    Matched,
}

/// Adaptation rates and projection radius. For an order-n plant
/// (`motor-link`, `flexible-joint`) they are given in the units of the
/// `n = 2` link it is built from and scaled so that each law keeps the
/// link's adaptation bandwidth (docs/MODEL.md 9.13): the deadzone rates are
/// divided by `b_u / (K_u/J)`, the friction rates by `b_i / (1/J)` of the
/// friction channel, the last channel's FWNN radius is multiplied by
/// `b_u / (K_u/J)`; `order_n.eta_theta` is the FWNN rate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct AdaptationSpec {
    /// `eta_theta` (channel 2; channel 1 uses the same).
    pub eta_theta: f64,
    /// `eta_mr`.
    pub eta_mr: f64,
    /// `eta_ml`.
    pub eta_ml: f64,
    /// `eta_dr`.
    pub eta_dr: f64,
    /// `eta_dl`.
    pub eta_dl: f64,
    /// `eta_0`.
    pub eta_0: f64,
    /// `eta_3`.
    pub eta_3: f64,
    /// `eta_4`.
    pub eta_4: f64,
    /// `eta_alpha`.
    pub eta_alpha: f64,
    /// `M_theta`.
    pub m_theta: f64,
}

/// Initial estimates relative to the truth.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct InitialSpec {
    /// Added to the true `m_r`.
    pub mr_offset: f64,
    /// Added to the true `m_l`.
    pub ml_offset: f64,
    /// Added to the true `m_r d_r` (V).
    pub dmr_offset: f64,
    /// Added to the true `m_l d_l` (V).
    pub dml_offset: f64,
    /// Multiplies the true `sigma0`.
    pub sigma0_factor: f64,
    /// Multiplies the true `sigma0 sigma1`.
    pub sigma3_factor: f64,
    /// Multiplies the true `sigma1 + sigma2`.
    pub sigma4_factor: f64,
    /// Initial `alpha_hat`.
    pub alpha: f64,
}

impl Default for GainsSpec {
    fn default() -> Self {
        let g = bsmc_core::Gains::<f64>::paper_simulation();
        let o = bsmc_core::ObserverGains::<f64>::paper_simulation();
        Self {
            c1: g.c1,
            c2: g.c2,
            gamma1: g.gamma1,
            K1: g.big_k1,
            K2: g.big_k2,
            rho1: g.rho1,
            kappa1: g.kappa1,
            rho2: g.rho2,
            kappa2: g.kappa2,
            k1: o.k1,
            k2: o.k2,
        }
    }
}

impl Default for ControllerSpec {
    fn default() -> Self {
        Self {
            dt_secs: bsmc_core::paper::SAMPLE_PERIOD_SECS,
            damping_scale: DampingSpec::Rule(DampingRule::Rule),
            boundary_layer: RuleOr::Rule(RuleWord::Rule),
            v_max_volts: 24.0,
            observer_drive: Drive::Applied,
            deadzone_law: Law::Corrected,
            freeze_when_saturated: Freeze::All,
            fwnn: FwnnPreset::Paper,
            fwnn1_enabled: false,
            friction_gate_rad: 1e-3,
            deadzone_gate_rad: GateSpec::Value(1e-3),
            gate_settle_samples: 10,
            innovation_limit_rad: 0.2,
            max_rejections: 25,
            report_applied: false,
        }
    }
}

impl Default for AdaptationSpec {
    fn default() -> Self {
        Self {
            eta_theta: 1000.0,
            eta_mr: 10.0,
            eta_ml: 10.0,
            eta_dr: 30.0,
            eta_dl: 30.0,
            eta_0: 3e9,
            eta_3: 3e10,
            eta_4: 3e4,
            eta_alpha: 3e3,
            m_theta: 100.0,
        }
    }
}

impl Default for InitialSpec {
    fn default() -> Self {
        Self {
            mr_offset: 0.0,
            ml_offset: 0.0,
            dmr_offset: 0.0,
            dml_offset: 0.0,
            sigma0_factor: 1.0,
            sigma3_factor: 1.0,
            sigma4_factor: 1.0,
            alpha: 0.9,
        }
    }
}

/// The baseline controllers' gains (`bsmc run -p pid`, `-p ladrc`): what a
/// joint runs today, for the comparison with the paper's law (issue 31).
/// Both work on the measured angle with the nominal model's input gain `b0`
/// (the link: `K_u / J`; order `n`: the chain's `b_u`) times `b0_scale`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct BaselineSpec {
    /// PID's bandwidth (rad/s): every pole at `-omega` on the nominal
    /// double integrator (`kp = 3 omega^2 / b0`, `ki = omega^3 / b0`, `kd =
    /// 3 omega / b0`, the derivative filtered at `0.1 / omega`) for each of
    /// its gains not set below.
    pub pid_omega_rad_s: f64,
    /// LADRC's law: every closed-loop pole at `-omega_c` (rad/s).
    pub omega_c_rad_s: f64,
    /// LADRC's extended-state observer: every pole at `-omega_o` (rad/s).
    pub omega_o_rad_s: f64,
    /// `b0` over the nominal model's input gain (1: the model's).
    pub b0_scale: f64,
    /// PID's proportional gain (V/rad); unset = from `pid_omega_rad_s`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pid_kp: Option<f64>,
    /// PID's integral gain (V/(rad s)); unset = from `pid_omega_rad_s`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pid_ki: Option<f64>,
    /// PID's derivative gain (V s/rad); unset = from `pid_omega_rad_s`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pid_kd: Option<f64>,
    /// PID's derivative filter time constant (s); unset = `0.1 /
    /// pid_omega_rad_s`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pid_filter_secs: Option<f64>,
}

impl Default for BaselineSpec {
    fn default() -> Self {
        Self {
            pid_omega_rad_s: 10.0,
            omega_c_rad_s: 10.0,
            omega_o_rad_s: 50.0,
            b0_scale: 1.0,
            pid_kp: None,
            pid_ki: None,
            pid_kd: None,
            pid_filter_secs: None,
        }
    }
}

impl BaselineSpec {
    /// Every bandwidth and `b0_scale` finite and > 0, every PID gain set
    /// finite and >= 0; the error names the key.
    pub(crate) fn validate(&self) -> Result<(), crate::SimError> {
        let bad = |field: &str, what: &str| crate::SimError::Config {
            field: format!("baseline.{field}"),
            message: format!("must be a finite number {what}"),
        };
        for (v, f) in [
            (self.pid_omega_rad_s, "pid_omega_rad_s"),
            (self.omega_c_rad_s, "omega_c_rad_s"),
            (self.omega_o_rad_s, "omega_o_rad_s"),
            (self.b0_scale, "b0_scale"),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(f, "> 0"));
            }
        }
        for (v, f) in [
            (self.pid_kp, "pid_kp"),
            (self.pid_ki, "pid_ki"),
            (self.pid_kd, "pid_kd"),
            (self.pid_filter_secs, "pid_filter_secs"),
        ] {
            if v.is_some_and(|v| !(v.is_finite() && v >= 0.0)) {
                return Err(bad(f, ">= 0"));
            }
        }
        Ok(())
    }
}
