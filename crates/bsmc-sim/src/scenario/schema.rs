//! The scenario file's schema: every table and key, their defaults (the
//! paper-simulation values) and the shipped scenarios.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::faults::FaultSpec;
use crate::plant::LinkParams;

/// The scenarios shipped in `scenarios/` (embedded in the binary).
pub const SHIPPED: &[(&str, &str)] = &[
    (
        "paper-sim",
        include_str!("../../../../scenarios/paper-sim.toml"),
    ),
    (
        "paper-sim-disturbed",
        include_str!("../../../../scenarios/paper-sim-disturbed.toml"),
    ),
    (
        "paper-sim-vertical",
        include_str!("../../../../scenarios/paper-sim-vertical.toml"),
    ),
    (
        "paper-sim-vertical-disturbed",
        include_str!("../../../../scenarios/paper-sim-vertical-disturbed.toml"),
    ),
    (
        "paper-experiment",
        include_str!("../../../../scenarios/paper-experiment.toml"),
    ),
    (
        "paper-experiment-disturbed",
        include_str!("../../../../scenarios/paper-experiment-disturbed.toml"),
    ),
    (
        "paper-experiment-vertical",
        include_str!("../../../../scenarios/paper-experiment-vertical.toml"),
    ),
    (
        "paper-experiment-vertical-disturbed",
        include_str!("../../../../scenarios/paper-experiment-vertical-disturbed.toml"),
    ),
    (
        "motor-link",
        include_str!("../../../../scenarios/motor-link.toml"),
    ),
    (
        "motor-link-disturbed",
        include_str!("../../../../scenarios/motor-link-disturbed.toml"),
    ),
    (
        "motor-link-vertical",
        include_str!("../../../../scenarios/motor-link-vertical.toml"),
    ),
    (
        "motor-link-vertical-disturbed",
        include_str!("../../../../scenarios/motor-link-vertical-disturbed.toml"),
    ),
    (
        "flexible-joint",
        include_str!("../../../../scenarios/flexible-joint.toml"),
    ),
    (
        "flexible-joint-disturbed",
        include_str!("../../../../scenarios/flexible-joint-disturbed.toml"),
    ),
    (
        "flexible-joint-vertical",
        include_str!("../../../../scenarios/flexible-joint-vertical.toml"),
    ),
    (
        "flexible-joint-vertical-disturbed",
        include_str!("../../../../scenarios/flexible-joint-vertical-disturbed.toml"),
    ),
];

/// Longest simulated duration accepted (s). The duration alone does not bound
/// a run (a short sample period makes many steps of it): the step budgets
/// below do; see [`crate::Scenario::budget`].
pub const MAX_DURATION_SECS: f64 = 3600.0;

/// Most control steps one run may take, `duration / controller.dt_secs`
/// (rounded, as the runner counts them): ten million, a few seconds of CPU
/// without the plant. One hour at the default 2 ms period is 1.8 million.
pub const MAX_CONTROL_STEPS: u64 = 10_000_000;

/// Most plant sub-steps one run may take, control steps times
/// `controller.dt_secs / plant.substep_secs` (rounded, at least one per step):
/// four hundred million, about a minute of CPU. Stiff-bristle splits
/// (`substep_splits`) come on top, at most a fixed factor more.
pub const MAX_PLANT_SUBSTEPS: u64 = 400_000_000;

/// Most values a recorded run may hold: control steps times the
/// [`crate::Recording::COLUMNS`] (35 `f64` columns): 2^28 values, 2 GiB.
/// A recording is allocated once, at its full size, before the run starts,
/// so a run that passes this check never grows it.
pub const MAX_RECORDED_VALUES: u64 = 1 << 28;

/// A closed-loop scenario.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// Name (defaults to the file stem).
    pub name: String,
    /// One-line description.
    pub description: String,
    /// Simulated duration (s).
    pub duration_secs: f64,
    /// Operating point `q0` (rad): the plant starts at rest there and the
    /// reference oscillates around it.
    pub q0_rad: f64,
    /// Start of the metrics window (s). A run that diverges before it, or
    /// ends at or before it, is not scored: its window metrics are null.
    pub metrics_start_secs: f64,
    /// `|e|` beyond which a run counts as diverged and stops (rad).
    pub divergence_rad: f64,
    /// Reference.
    pub reference: ReferenceSpec,
    /// Plant.
    pub plant: PlantSpec,
    /// Controller gains (MODEL.md symbols).
    pub gains: GainsSpec,
    /// Controller options.
    pub controller: ControllerSpec,
    /// Adaptation rates and bounds.
    pub adaptation: AdaptationSpec,
    /// What the controller believes about the plant, where it differs from
    /// `[plant]`.
    pub nominal: NominalSpec,
    /// Offsets of the initial estimates from the nominal values.
    pub initial: InitialSpec,
    /// Disturbances.
    pub disturbances: Disturbances,
    /// Injected faults, one `[[faults]]` table each (see [`FaultSpec`](crate::FaultSpec)).
    pub faults: Vec<FaultSpec>,
    /// The order-`n` law for `plant.kind = "motor-link"` or
    /// `"flexible-joint"` (MODEL.md section 9); unused for the paper's link.
    pub order_n: OrderNSpec,
    /// The angle sensor the controller reads (MODEL.md section 10), for
    /// every plant.
    pub sensor: SensorSpec,
}

/// The angle sensor (MODEL.md section 10): the controller gets at sample
/// `k` the reading taken at `k - latency_samples`, `round((q + n) /
/// resolution) resolution` with `n` white Gaussian noise of standard
/// deviation `noise_rad` (seeded: a run is reproducible). All zero: the
/// true angle. The same model for the link, `motor-link`, `flexible-joint`
/// and the excitation runs of `bsmc excite`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct SensorSpec {
    /// Encoder resolution (rad), 0 = unquantised: 16 bits per turn are
    /// 9.59e-5 rad, 20 bits 5.99e-6 rad. Replaces
    /// `plant.encoder_resolution_rad`, which is still read when this is 0.
    pub resolution_rad: f64,
    /// Standard deviation of the additive white noise before the rounding (rad).
    pub noise_rad: f64,
    /// Latency in whole samples (0 = the reading of this sample; at most 1000).
    pub latency_samples: u32,
    /// Seed of the noise.
    pub seed: u64,
}

impl Default for SensorSpec {
    fn default() -> Self {
        Self {
            resolution_rad: 0.0,
            noise_rad: 0.0,
            latency_samples: 0,
            seed: 1,
        }
    }
}

/// The reference `y_d(t)` around the operating point `q0`. The default, a
/// `"sine"`: `y_d = q0 + amplitude sin(phase(t))`, `phase' = frequency`;
/// with a `schedule`, each segment sets amplitude and frequency from its
/// `start_secs` on, the phase continuous across segments (the reference
/// itself jumps where the amplitude does). The other kinds start at
/// `start_secs` (before it `y_d = q0`) and give `y_d'` and `y_d''` in closed
/// form: `"step"` (height `amplitude_rad` through a critically damped
/// third-order prefilter of time constant `time_constant_secs`), `"ramp"`
/// (slope `rate_rad_s` through the same prefilter), `"chirp"` (amplitude
/// `amplitude_rad`, angular frequency rising linearly from `frequency_rad_s`
/// to `end_frequency_rad_s` over `sweep_secs`, then held) and `"min-jerk"`
/// (a minimum-jerk move by `amplitude_rad` in `move_secs`) and `"csv"` (a
/// trajectory sampled in the CSV file `file`, interpolated: see `file`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct ReferenceSpec {
    /// The kind of reference.
    pub kind: ReferenceKind,
    /// Amplitude (rad): of the sine and the chirp, the height of the step,
    /// the distance of the move.
    pub amplitude_rad: f64,
    /// Angular frequency (rad/s) of the sine; the chirp's start frequency.
    pub frequency_rad_s: f64,
    /// Optional changes of the sine's amplitude and frequency over time.
    pub schedule: Vec<ReferenceSegment>,
    /// When a step, ramp, chirp or move starts (s).
    pub start_secs: f64,
    /// Time constant of the step's and the ramp's prefilter (s).
    pub time_constant_secs: f64,
    /// Slope of the ramp (rad/s).
    pub rate_rad_s: f64,
    /// Duration of the minimum-jerk move (s).
    pub move_secs: f64,
    /// The chirp's final angular frequency (rad/s).
    pub end_frequency_rad_s: f64,
    /// Duration of the chirp's sweep (s).
    pub sweep_secs: f64,
    /// The trajectory file of `kind = "csv"`: a header row, then one row per
    /// sample; columns `t` (s from `start_secs`, strictly increasing, >= 0),
    /// `y_d` (rad, relative to `q0_rad` like every reference) and optionally
    /// both `y_d_dot` (rad/s) and `y_d_ddot` (rad/s^2); `#` starts a comment
    /// line; at most 1,000,000 rows. With the values alone a natural cubic
    /// spline through them gives the derivatives; with both derivatives a
    /// quintic Hermite interpolation matches all three at every sample.
    /// Before the first sample and after the last the trajectory holds its
    /// end values at rest. A relative path is taken from the scenario file's
    /// directory (from the working directory for `--set` and shipped
    /// scenarios) and is written back resolved.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
    /// The samples of `file`, read when the scenario is loaded.
    #[serde(skip)]
    #[schemars(skip)]
    pub(crate) trajectory: Option<std::sync::Arc<super::signals::Trajectory>>,
}

/// Reference kind selector.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum ReferenceKind {
    /// A sine, optionally with a schedule of amplitudes and frequencies.
    #[default]
    Sine,
    /// A prefiltered step.
    Step,
    /// A prefiltered ramp.
    Ramp,
    /// A linear chirp.
    Chirp,
    /// A minimum-jerk point-to-point move.
    MinJerk,
    /// A trajectory sampled in a CSV file.
    Csv,
}

/// One segment of a reference schedule.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ReferenceSegment {
    /// From when (s).
    pub start_secs: f64,
    /// Amplitude (rad).
    pub amplitude_rad: f64,
    /// Angular frequency (rad/s).
    pub frequency_rad_s: f64,
}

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
    /// `false`: the controller assumes its own output was applied. Link
    /// only.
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

/// A voltage pulse added to the drive voltage.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct VoltagePulse {
    /// Start (s).
    pub start_secs: f64,
    /// End (s).
    pub end_secs: f64,
    /// Height (V).
    pub volts: f64,
}

/// A change of the link mass.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MassChange {
    /// When (s).
    pub time_secs: f64,
    /// Mass added to the nominal link mass from then on (kg).
    pub added_kg: f64,
}

/// The controller's model of the plant: each key, when set, replaces the
/// `[plant]` value in what the controller is built from (its nominal `b_hat =
/// 1/J` and `b_u_hat = K_u/J`, the friction observer's nominal curve and
/// bounds, the initial deadzone estimates), while the simulated plant keeps
/// `[plant]`. Unset keys take the plant's value, so without this section the
/// controller knows the plant exactly (the paper's setting). For robustness
/// studies: a model 20 % off is `[nominal] m = 4.3` for `plant.m = 3.59`.
#[allow(non_snake_case)]
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct NominalSpec {
    /// Nominal link mass (kg); unset = `plant.m`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub m: Option<f64>,
    /// Nominal distance to the centre of mass (m); unset = `plant.L`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub L: Option<f64>,
    /// Nominal gravity (m/s^2); unset = `plant.g`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub g: Option<f64>,
    /// Nominal gear ratio; unset = `plant.n`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub n: Option<f64>,
    /// Nominal torque constant (Nm/A); unset = `plant.k_t`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k_t: Option<f64>,
    /// Nominal armature resistance (Ohm); unset = `plant.R_m`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub R_m: Option<f64>,
    /// Nominal deadzone right slope; unset = `plant.m_r`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub m_r: Option<f64>,
    /// Nominal deadzone left slope; unset = `plant.m_l`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub m_l: Option<f64>,
    /// Nominal deadzone right break point (V); unset = `plant.d_r`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub d_r: Option<f64>,
    /// Nominal deadzone left break point (V); unset = `plant.d_l`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub d_l: Option<f64>,
    /// Nominal bristle stiffness (Nm/rad); unset = `plant.sigma0`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sigma0: Option<f64>,
    /// Nominal bristle damping (Nm s/rad); unset = `plant.sigma1`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sigma1: Option<f64>,
    /// Nominal viscous friction (Nm s/rad); unset = `plant.sigma2`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sigma2: Option<f64>,
    /// Nominal Coulomb friction (Nm); unset = `plant.F_c`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub F_c: Option<f64>,
    /// Nominal static friction (Nm); unset = `plant.F_s`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub F_s: Option<f64>,
    /// Nominal Stribeck velocity (rad/s); unset = `plant.v_s`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub v_s: Option<f64>,
    /// Nominal breakaway deflection as a fraction of `F_c / sigma0`; unset = `plant.z_ba_fraction`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub z_ba_fraction: Option<f64>,
    /// Nominal armature inductance (H); unset = `plant.L_m`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub L_m: Option<f64>,
    /// Nominal spring stiffness (Nm/rad); unset = `plant.k_s`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k_s: Option<f64>,
    /// Nominal drive inertia (kg m^2); unset = `plant.J_m`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub J_m: Option<f64>,
}

/// Disturbance lists.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Disturbances {
    /// Voltage pulses.
    pub voltage_pulses: Vec<VoltagePulse>,
    /// Mass changes.
    pub mass_changes: Vec<MassChange>,
}

impl Disturbances {
    /// Sum of the voltage pulses active at `t` (`start <= t < end`) (V).
    pub fn voltage_at(&self, t: f64) -> f64 {
        self.voltage_pulses
            .iter()
            .filter(|p| t >= p.start_secs && t < p.end_secs)
            .map(|p| p.volts)
            .sum()
    }

    /// The link mass at `t` given the nominal mass: every change with
    /// `time_secs <= t` adds its `added_kg` (kg).
    pub fn mass_at(&self, nominal_kg: f64, t: f64) -> f64 {
        nominal_kg
            + self
                .mass_changes
                .iter()
                .filter(|m| t >= m.time_secs)
                .map(|m| m.added_kg)
                .sum::<f64>()
    }
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            name: "custom".into(),
            description: String::new(),
            duration_secs: 20.0,
            q0_rad: 0.0,
            metrics_start_secs: 2.0,
            divergence_rad: 0.5,
            reference: ReferenceSpec::default(),
            plant: PlantSpec::default(),
            gains: GainsSpec::default(),
            controller: ControllerSpec::default(),
            adaptation: AdaptationSpec::default(),
            nominal: NominalSpec::default(),
            initial: InitialSpec::default(),
            disturbances: Disturbances::default(),
            faults: Vec::new(),
            order_n: OrderNSpec::default(),
            sensor: SensorSpec::default(),
        }
    }
}

impl Default for ReferenceSpec {
    fn default() -> Self {
        Self {
            kind: ReferenceKind::Sine,
            amplitude_rad: 0.005,
            frequency_rad_s: 1.2566,
            schedule: Vec::new(),
            start_secs: 0.0,
            time_constant_secs: 0.05,
            rate_rad_s: 0.01,
            move_secs: 1.0,
            end_frequency_rad_s: 12.566,
            sweep_secs: 10.0,
            file: None,
            trajectory: None,
        }
    }
}

impl Default for PlantSpec {
    fn default() -> Self {
        let p = LinkParams::default();
        let f = p.friction;
        Self {
            m: p.mass_kg,
            L: p.length_m,
            g: p.gravity_m_s2,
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
