//! The scenario file's schema: every table and key, their defaults (the
//! paper-simulation values) and the shipped scenarios.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::faults::FaultSpec;

mod controller;
mod plant;
pub use controller::*;
pub use plant::*;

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

/// Largest scenario TOML file read (bytes): 16 MiB, thousands of times a
/// shipped scenario. Larger files, and inputs that are not regular files
/// (`/dev/zero`, a FIFO), are refused before they are read
/// ([`bsmc_log::read_bounded`]).
pub const MAX_SCENARIO_BYTES: u64 = 16 << 20;

/// Largest reference trajectory file (`reference.file`, CSV) read (bytes):
/// 256 MiB, about ten million rows of four columns.
pub const MAX_TRAJECTORY_BYTES: u64 = 256 << 20;

/// Largest recorded run `identify` reads (CSV or MCAP, bytes): 1 GiB, a
/// few hours of a 2 ms loop's log.
pub const MAX_RECORDING_BYTES: u64 = 1 << 30;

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
    /// The baseline controllers' gains (PID, linear ADRC), for every plant.
    pub baseline: BaselineSpec,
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
/// Every kind runs on every plant: for an order-`n` plant (and the
/// baselines) each gives its first `n` derivatives in closed form, the step
/// and the ramp through a prefilter of order `max(3, n)` (a fourth-order
/// one for the flexible joint), the trajectory's from its interpolant
/// (above the second they jump at the samples).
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
    /// The sine's fade-in (s): over the first `fade_in_secs` its amplitude
    /// rises from 0 along the degree-9 smooth step `126 x^5 - 420 x^6 +
    /// 540 x^7 - 315 x^8 + 70 x^9` (`x = t / fade_in_secs`), whose first four
    /// derivatives vanish at both ends, so the reference and all the
    /// derivatives an order-4 law takes start from rest and join the sine
    /// without a jump. 0: the sine starts at full speed (the paper's
    /// reference; the link starts at rest, so the first samples ask for a
    /// jump in velocity). The shipped order-n scenarios fade in over 1 s.
    pub fade_in_secs: f64,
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
    /// Nominal link inertia (kg m^2) at the nominal mass; unset = `plant.J`
    /// scaled by `nominal.m / plant.m` when that is set, else `m L^2 / 3` of
    /// the nominal `m` and `L`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub J: Option<f64>,
    /// Nominal peak gravity torque (Nm) at the nominal mass; unset =
    /// `plant.tau_g` scaled by `nominal.m / plant.m` when that is set, else
    /// `m g L` of the nominal `m`, `g` and `L`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tau_g: Option<f64>,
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
            baseline: BaselineSpec::default(),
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
            fade_in_secs: 0.0,
            file: None,
            trajectory: None,
        }
    }
}
