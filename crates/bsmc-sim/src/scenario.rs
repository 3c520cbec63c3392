//! Scenarios: TOML files naming gains, plant, reference, disturbances,
//! operating point, duration and initial estimate offsets.
//!
//! Every field has a default (the paper-simulation value), every section is
//! optional, unknown keys are errors. Keys are the MODEL.md symbols
//! (`gains.c1`, `gains.K2`, `plant.v_s`, `controller.damping_scale`, ...);
//! the same dotted paths work with [`Scenario::set`] (the CLI's `--set`).

use std::path::Path;

use bsmc_core::{
    AdhesionModel, BoundaryLayer, ControllerConfig, DampingScale, Deadzone, DeadzoneLaw,
    ElastoPlastic, FuzzyWaveletNetwork, ObserverDrive, Preset, Stribeck,
};
use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::faults::FaultSpec;
use crate::plant::LinkParams;

/// The scenarios shipped in `scenarios/` (embedded in the binary).
pub const SHIPPED: &[(&str, &str)] = &[
    (
        "paper-sim",
        include_str!("../../../scenarios/paper-sim.toml"),
    ),
    (
        "paper-sim-disturbed",
        include_str!("../../../scenarios/paper-sim-disturbed.toml"),
    ),
    (
        "paper-sim-vertical",
        include_str!("../../../scenarios/paper-sim-vertical.toml"),
    ),
    (
        "paper-sim-vertical-disturbed",
        include_str!("../../../scenarios/paper-sim-vertical-disturbed.toml"),
    ),
    (
        "paper-experiment",
        include_str!("../../../scenarios/paper-experiment.toml"),
    ),
    (
        "paper-experiment-disturbed",
        include_str!("../../../scenarios/paper-experiment-disturbed.toml"),
    ),
    (
        "paper-experiment-vertical",
        include_str!("../../../scenarios/paper-experiment-vertical.toml"),
    ),
    (
        "paper-experiment-vertical-disturbed",
        include_str!("../../../scenarios/paper-experiment-vertical-disturbed.toml"),
    ),
];

/// Longest simulated duration accepted (s): a scenario may not make a run
/// record without bound. One hour is 1.8 million control steps.
pub const MAX_DURATION_SECS: f64 = 3600.0;

/// A closed-loop scenario.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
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
    /// Start of the metrics window (s).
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
    /// Offsets of the initial estimates from the truth.
    pub initial: InitialSpec,
    /// Disturbances.
    pub disturbances: Disturbances,
    /// Injected faults (see [`crate::faults`]).
    pub faults: Vec<FaultSpec>,
}

/// `y_d(t) = q0 + amplitude sin(phase(t))`, `phase' = frequency`.
///
/// With a `schedule`, each segment sets amplitude and frequency from its
/// `start_secs` on; the phase is continuous across segments (the reference
/// itself jumps where the amplitude does).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReferenceSpec {
    /// Amplitude (rad).
    pub amplitude_rad: f64,
    /// Angular frequency (rad/s).
    pub frequency_rad_s: f64,
    /// Optional changes of amplitude and frequency over time.
    pub schedule: Vec<ReferenceSegment>,
}

/// One segment of a reference schedule.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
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
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
#[allow(non_snake_case)]
pub struct PlantSpec {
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
    /// Encoder resolution (rad), 0 = ideal.
    pub encoder_resolution_rad: f64,
    /// RK4 sub-step (s).
    pub substep_secs: f64,
}

/// Friction model selector.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FrictionModel {
    /// Elasto-plastic (Dupont et al.).
    ElastoPlastic,
    /// LuGre.
    Lugre,
}

/// Gains, MODEL.md symbols.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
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
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum RuleOr {
    /// A number.
    Value(f64),
    /// The MODEL.md section 8 rule.
    Rule(RuleWord),
}

/// The word `rule`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RuleWord {
    /// `"rule"`.
    Rule,
}

/// `d2`: `"rule"`, `"per-preset-rule"` or a number.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum DampingSpec {
    /// A number (`1` = the paper's literal law).
    Value(f64),
    /// A rule of MODEL.md section 8.
    Rule(DampingRule),
}

/// The damping-scale rules.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DampingRule {
    /// `"rule"`: one `d2` per gain set, the same for every preset (default).
    Rule,
    /// `"per-preset-rule"`: the rule with each preset's own fast gains.
    PerPresetRule,
}

/// A gate in rad or `"off"`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum GateSpec {
    /// The gate (rad).
    Value(f64),
    /// No gate.
    Off(OffWord),
}

/// The word `off`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OffWord {
    /// `"off"`.
    Off,
}

/// Which adaptive laws hold while the voltage saturates.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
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
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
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
}

/// Observer drive selector.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Drive {
    /// Applied acceleration.
    Applied,
    /// Desired acceleration `a_d`.
    Desired,
}

/// Deadzone law selector.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Law {
    /// Sign-corrected.
    Corrected,
    /// As printed.
    Printed,
}

/// FWNN membership preset.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FwnnPreset {
    /// The paper's memberships (`a = 1`).
    Paper,
    /// Dilations matched to the working range.
    Matched,
}

/// Adaptation rates and projection radius.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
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
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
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
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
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
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MassChange {
    /// When (s).
    pub time_secs: f64,
    /// Mass added to the nominal link mass from then on (kg).
    pub added_kg: f64,
}

/// Disturbance lists.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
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
            initial: InitialSpec::default(),
            disturbances: Disturbances::default(),
            faults: Vec::new(),
        }
    }
}

impl Default for ReferenceSpec {
    fn default() -> Self {
        Self {
            amplitude_rad: 0.005,
            frequency_rad_s: 1.2566,
            schedule: Vec::new(),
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
        }
    }
}

impl Default for GainsSpec {
    fn default() -> Self {
        let g = bsmc_core::Gains::<f64>::paper_simulation();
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
            k1: g.k1,
            k2: g.k2,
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

/// Line number (1-based) of a byte offset.
fn line_of(text: &str, offset: usize) -> usize {
    text.get(..offset).map_or(0, |t| t.matches('\n').count()) + 1
}

/// The dotted key written on the line holding byte `offset` (`table.key`),
/// found from the line's `key =` and the nearest `[table]` header above it.
fn key_at(text: &str, offset: usize) -> Option<String> {
    let before = text.get(..offset)?;
    let start = before.rfind('\n').map_or(0, |i| i + 1);
    let line = text.get(start..)?.lines().next()?;
    let key = line.split_once('=')?.0.trim().trim_matches('"');
    if key.is_empty() || key.starts_with('[') {
        return None;
    }
    let table = before
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with('['))
        .map(|l| l.trim_matches(|c| c == '[' || c == ']').trim().to_string());
    Some(match table {
        Some(t) if !t.is_empty() => format!("{t}.{key}"),
        _ => key.to_string(),
    })
}

/// Condenses a toml error to one line with its line number and, when the
/// message does not name it, the key.
fn toml_error(source: &str, text: &str, e: &toml::de::Error) -> SimError {
    let line = e.span().map(|s| line_of(text, s.start));
    let mut msg = e.message().replace('\n', " ");
    if let Some(key) = e.span().and_then(|s| key_at(text, s.start)) {
        if !msg.contains(&format!("`{key}`")) {
            msg = format!("`{key}`: {msg}");
        }
    }
    SimError::Scenario {
        source_name: source.to_string(),
        line,
        message: msg,
    }
}

impl Scenario {
    /// Names of the shipped scenarios.
    pub fn shipped_names() -> impl Iterator<Item = &'static str> {
        SHIPPED.iter().map(|(n, _)| *n)
    }

    /// Parses TOML text; `source` names the file in errors.
    pub fn from_toml(text: &str, source: &str) -> Result<Self, SimError> {
        let s: Scenario = toml::from_str(text).map_err(|e| toml_error(source, text, &e))?;
        s.validate()?;
        Ok(s)
    }

    /// A shipped scenario by name, or a TOML file by path (anything with a
    /// `.toml` suffix or a path separator, or that exists on disk).
    pub fn load(name_or_path: &str) -> Result<Self, SimError> {
        if let Some((_, text)) = SHIPPED.iter().find(|(n, _)| *n == name_or_path) {
            return Self::from_toml(text, name_or_path);
        }
        let path = Path::new(name_or_path);
        let looks_like_path = name_or_path.ends_with(".toml")
            || name_or_path.contains(std::path::MAIN_SEPARATOR)
            || path.exists();
        if !looks_like_path {
            let known: Vec<&str> = Self::shipped_names().collect();
            return Err(SimError::UnknownScenario {
                name: name_or_path.to_string(),
                known: known.join(", "),
            });
        }
        let text = std::fs::read_to_string(path).map_err(|e| SimError::Io {
            path: name_or_path.to_string(),
            message: e.to_string(),
        })?;
        let mut s = Self::from_toml(&text, name_or_path)?;
        if s.name == "custom" {
            if let Some(stem) = path.file_stem().and_then(|x| x.to_str()) {
                s.name = stem.to_string();
            }
        }
        Ok(s)
    }

    /// Sets the field at dotted path `key` (for example `gains.c1`) from a
    /// TOML literal (`30`, `"lugre"`, `true`); a bare word is taken as a
    /// string. Errors name the key.
    pub fn set(&mut self, key: &str, value: &str) -> Result<(), SimError> {
        let bad = |message: String| SimError::BadSet {
            key: key.to_string(),
            message,
        };
        let mut root = toml::Value::try_from(&*self).map_err(|e| bad(e.to_string()))?;
        let parsed: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {value}")) {
            Ok(mut t) => t
                .remove("v")
                .unwrap_or(toml::Value::String(value.to_string())),
            Err(_) => toml::Value::String(value.to_string()),
        };
        let mut cur = &mut root;
        let parts: Vec<&str> = key.split('.').collect();
        for (i, part) in parts.iter().enumerate() {
            let table = cur
                .as_table_mut()
                .ok_or_else(|| bad("unknown key".into()))?;
            let entry = table
                .get_mut(*part)
                .ok_or_else(|| bad("unknown key".into()))?;
            if i + 1 == parts.len() {
                if entry.is_table() || entry.is_array() {
                    return Err(bad(
                        "not a single value (set its fields, e.g. `gains.c1`)".into()
                    ));
                }
                // accept an integer where a float is expected
                *entry = match (&*entry, parsed) {
                    (toml::Value::Float(_), toml::Value::Integer(i)) => {
                        toml::Value::Float(i as f64)
                    }
                    (_, p) => p,
                };
                break;
            }
            cur = entry;
        }
        let next: Scenario = root
            .try_into()
            .map_err(|e: toml::de::Error| bad(e.message().replace('\n', " ")))?;
        next.validate().map_err(|e| match e {
            SimError::Config { field, message } if field == key => bad(message),
            other => other,
        })?;
        *self = next;
        Ok(())
    }

    /// Checks the values the plant and the runner depend on; the controller
    /// configuration is checked by [`bsmc_core`] when it is built.
    pub fn validate(&self) -> Result<(), SimError> {
        let err = |field: &str, message: &str| SimError::Config {
            field: field.to_string(),
            message: message.to_string(),
        };
        let pos = |x: f64, f: &str| {
            if x.is_finite() && x > 0.0 {
                Ok(())
            } else {
                Err(err(f, "must be a finite number > 0"))
            }
        };
        let nonneg = |x: f64, f: &str| {
            if x.is_finite() && x >= 0.0 {
                Ok(())
            } else {
                Err(err(f, "must be a finite number >= 0"))
            }
        };
        let fin = |x: f64, f: &str| {
            if x.is_finite() {
                Ok(())
            } else {
                Err(err(f, "must be a finite number"))
            }
        };
        pos(self.duration_secs, "duration_secs")?;
        if self.duration_secs > MAX_DURATION_SECS {
            return Err(err(
                "duration_secs",
                &format!("must be <= {MAX_DURATION_SECS} s (runs are recorded in memory)"),
            ));
        }
        fin(self.q0_rad, "q0_rad")?;
        nonneg(self.metrics_start_secs, "metrics_start_secs")?;
        pos(self.divergence_rad, "divergence_rad")?;
        nonneg(self.reference.amplitude_rad, "reference.amplitude_rad")?;
        nonneg(self.reference.frequency_rad_s, "reference.frequency_rad_s")?;
        let p = &self.plant;
        for (x, f) in [
            (p.m, "plant.m"),
            (p.L, "plant.L"),
            (p.n, "plant.n"),
            (p.k_t, "plant.k_t"),
            (p.R_m, "plant.R_m"),
        ] {
            pos(x, f)?;
        }
        nonneg(p.g, "plant.g")?;
        pos(p.m_r, "plant.m_r")?;
        pos(p.m_l, "plant.m_l")?;
        nonneg(p.d_r, "plant.d_r")?;
        if !(p.d_l.is_finite() && p.d_l <= 0.0) {
            return Err(err("plant.d_l", "must be a finite number <= 0"));
        }
        if !(p.z_ba_fraction.is_finite() && (0.0..1.0).contains(&p.z_ba_fraction)) {
            return Err(err("plant.z_ba_fraction", "must be in [0, 1)"));
        }
        nonneg(p.encoder_resolution_rad, "plant.encoder_resolution_rad")?;
        pos(p.substep_secs, "plant.substep_secs")?;
        pos(self.controller.dt_secs, "controller.dt_secs")?;
        if p.substep_secs > self.controller.dt_secs {
            return Err(err(
                "plant.substep_secs",
                "must not exceed controller.dt_secs",
            ));
        }
        if self.controller.dt_secs / p.substep_secs > 10_000.0 {
            return Err(err(
                "plant.substep_secs",
                "must be >= controller.dt_secs / 10000",
            ));
        }
        self.link_params()
            .friction
            .validate()
            .map_err(|e| err(e.field(), &e.to_string()))?;
        for (i, pulse) in self.disturbances.voltage_pulses.iter().enumerate() {
            let f = format!("disturbances.voltage_pulses[{i}]");
            fin(pulse.start_secs, &f)?;
            fin(pulse.end_secs, &f)?;
            fin(pulse.volts, &f)?;
            if pulse.end_secs < pulse.start_secs {
                return Err(err(&f, "end_secs is before start_secs"));
            }
        }
        let mut prev = 0.0;
        for (i, g) in self.reference.schedule.iter().enumerate() {
            let f = format!("reference.schedule[{i}]");
            fin(g.start_secs, &f)?;
            nonneg(g.amplitude_rad, &f)?;
            nonneg(g.frequency_rad_s, &f)?;
            if g.start_secs < prev {
                return Err(err(&f, "segments must be in increasing start_secs order"));
            }
            prev = g.start_secs;
        }
        for (i, fault) in self.faults.iter().enumerate() {
            let f = format!("faults[{i}]");
            fault.validate(&f).map_err(|m| err(&f, &m))?;
        }
        for (i, m) in self.disturbances.mass_changes.iter().enumerate() {
            let f = format!("disturbances.mass_changes[{i}]");
            fin(m.time_secs, &f)?;
            fin(m.added_kg, &f)?;
            if p.m + m.added_kg <= 0.0 {
                return Err(err(&f, "the link mass would not be positive"));
            }
        }
        let _ = self.controller_config(Preset::Bsdfc)?;
        Ok(())
    }

    /// The plant parameters.
    pub fn link_params(&self) -> LinkParams {
        let p = &self.plant;
        LinkParams {
            mass_kg: p.m,
            length_m: p.L,
            gravity_m_s2: p.g,
            gear_ratio: p.n,
            torque_constant_nm_per_a: p.k_t,
            resistance_ohm: p.R_m,
            gravity_enabled: p.gravity,
            deadzone: Deadzone {
                m_r: p.m_r,
                m_l: p.m_l,
                d_r_volts: p.d_r,
                d_l_volts: p.d_l,
            },
            friction: ElastoPlastic {
                sigma0: p.sigma0,
                sigma1: p.sigma1,
                sigma2: p.sigma2,
                stribeck: Stribeck {
                    f_c: p.F_c,
                    f_s: p.F_s,
                    v_s: p.v_s,
                },
                z_ba: p.z_ba_fraction * p.F_c / p.sigma0,
                adhesion: match p.friction_model {
                    FrictionModel::ElastoPlastic => AdhesionModel::ElastoPlastic,
                    FrictionModel::Lugre => AdhesionModel::LuGre,
                },
            },
            encoder_resolution_rad: p.encoder_resolution_rad,
        }
    }

    /// The controller configuration for `preset`: nominal model from the
    /// plant's initial parameters, estimates offset by [`InitialSpec`].
    pub fn controller_config(&self, preset: Preset) -> Result<ControllerConfig<f64, 7>, SimError> {
        let mut c = ControllerConfig::<f64, 7>::paper_simulation(preset);
        let g = &self.gains;
        c.gains = bsmc_core::Gains {
            c1: g.c1,
            c2: g.c2,
            gamma1: g.gamma1,
            big_k1: g.K1,
            big_k2: g.K2,
            rho1: g.rho1,
            kappa1: g.kappa1,
            rho2: g.rho2,
            kappa2: g.kappa2,
            k1: g.k1,
            k2: g.k2,
        };
        let cs = &self.controller;
        c.dt_secs = cs.dt_secs;
        c.damping_scale = match cs.damping_scale {
            DampingSpec::Rule(DampingRule::Rule) => DampingScale::Rule,
            DampingSpec::Rule(DampingRule::PerPresetRule) => DampingScale::PerPresetRule,
            DampingSpec::Value(v) => DampingScale::Fixed(v),
        };
        c.boundary_layer = match cs.boundary_layer {
            RuleOr::Rule(_) => BoundaryLayer::Rule,
            RuleOr::Value(v) => BoundaryLayer::Width(v),
        };
        c.v_max_volts = cs.v_max_volts;
        c.observer_drive = match cs.observer_drive {
            Drive::Applied => ObserverDrive::AppliedAcceleration,
            Drive::Desired => ObserverDrive::DesiredAcceleration,
        };
        c.deadzone.law = match cs.deadzone_law {
            Law::Corrected => DeadzoneLaw::Corrected,
            Law::Printed => DeadzoneLaw::Printed,
        };
        c.saturation_freeze = match cs.freeze_when_saturated {
            Freeze::All => bsmc_core::SaturationFreeze::AllLaws,
            Freeze::Deadzone => bsmc_core::SaturationFreeze::DeadzoneOnly,
            Freeze::None => bsmc_core::SaturationFreeze::Off,
        };
        c.gate_settle_samples = cs.gate_settle_samples;
        c.deadzone.gate_rad = match cs.deadzone_gate_rad {
            GateSpec::Value(v) => Some(v),
            GateSpec::Off(_) => None,
        };
        let (net1, net2) = match cs.fwnn {
            FwnnPreset::Paper => (FuzzyWaveletNetwork::paper(), FuzzyWaveletNetwork::paper()),
            FwnnPreset::Matched => {
                let a = self.reference.amplitude_rad.max(1e-4);
                let w = a * self.reference.frequency_rad_s.max(1e-3);
                (
                    FuzzyWaveletNetwork::matched([a]),
                    FuzzyWaveletNetwork::matched([a, w]),
                )
            }
        };
        c.fwnn1.enabled = cs.fwnn1_enabled;
        c.fwnn1.network = net1;
        c.fwnn2.network = net2;
        let a = &self.adaptation;
        c.fwnn1.rate = a.eta_theta;
        c.fwnn2.rate = a.eta_theta;
        c.fwnn1.radius = a.m_theta;
        c.fwnn2.radius = a.m_theta;
        c.deadzone.rates = bsmc_core::DeadzoneRates {
            eta_mr: a.eta_mr,
            eta_ml: a.eta_ml,
            eta_dr: a.eta_dr,
            eta_dl: a.eta_dl,
        };
        c.friction.rates = bsmc_core::FrictionRates {
            eta_0: a.eta_0,
            eta_3: a.eta_3,
            eta_4: a.eta_4,
            eta_alpha: a.eta_alpha,
        };
        c.friction.gate_rad = cs.friction_gate_rad;
        c.gate = bsmc_core::MeasurementGate {
            innovation_limit_rad: cs.innovation_limit_rad,
            max_rejections: cs.max_rejections,
        };

        let link = self.link_params();
        c.nominal = bsmc_core::NominalPlant {
            b_hat: 1.0 / link.inertia_kg_m2(link.mass_kg),
            b_u_hat: link.torque_gain() / link.inertia_kg_m2(link.mass_kg),
            q0_rad: self.q0_rad,
        };
        // Friction: nominal from the plant, bounds around it, initial offsets.
        let mut fr = bsmc_core::FrictionObserverConfig::nominal(&link.friction, c.friction.rates);
        fr.gate_rad = cs.friction_gate_rad;
        let i = &self.initial;
        fr.initial.sigma0 *= i.sigma0_factor;
        fr.initial.sigma3 *= i.sigma3_factor;
        fr.initial.sigma4 *= i.sigma4_factor;
        fr.initial.alpha = i.alpha;
        c.friction = fr;
        let mut dz = link.deadzone.as_estimate();
        dz.mr += i.mr_offset;
        dz.ml += i.ml_offset;
        dz.dmr += i.dmr_offset;
        dz.dml += i.dml_offset;
        c.deadzone.initial = dz;
        c.validate().map_err(|e| SimError::Config {
            field: spec_field(e.field()).to_string(),
            message: e.to_string(),
        })?;
        Ok(c)
    }

    /// The reference at time `t`.
    pub fn reference_at(&self, t: f64) -> bsmc_core::Reference<f64> {
        let r = &self.reference;
        let (mut a, mut w, mut phase, mut since) = (r.amplitude_rad, r.frequency_rad_s, 0.0, 0.0);
        for seg in r.schedule.iter().take_while(|g| g.start_secs <= t) {
            phase += w * (seg.start_secs - since);
            since = seg.start_secs;
            a = seg.amplitude_rad;
            w = seg.frequency_rad_s;
        }
        let (s, c) = (phase + w * (t - since)).sin_cos();
        bsmc_core::Reference {
            y_d: self.q0_rad + a * s,
            y_d_dot: a * w * c,
            y_d_ddot: -a * w * w * s,
        }
    }
}

/// Maps a core field name to the scenario key a user writes.
fn spec_field(core: &str) -> &str {
    match core {
        "deadzone.mr" => "initial.mr_offset",
        "deadzone.ml" => "initial.ml_offset",
        "deadzone.dmr" => "initial.dmr_offset",
        "deadzone.dml" => "initial.dml_offset",
        "friction.sigma0" => "initial.sigma0_factor",
        "friction.sigma3" => "initial.sigma3_factor",
        "friction.sigma4" => "initial.sigma4_factor",
        "friction.alpha" => "initial.alpha",
        "friction.gate_rad" => "controller.friction_gate_rad",
        "fwnn1.rate" | "fwnn2.rate" => "adaptation.eta_theta",
        "fwnn1.radius" | "fwnn2.radius" => "adaptation.m_theta",
        "deadzone.gate_rad" => "controller.deadzone_gate_rad",
        "nominal.q0" => "q0_rad",
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_shipped_scenario_parses() {
        for name in Scenario::shipped_names() {
            let s = Scenario::load(name).unwrap();
            assert_eq!(s.name, name);
        }
    }

    #[test]
    fn unknown_key_names_key_and_line() {
        let e = Scenario::from_toml(
            "duration_secs = 3.0\n[gains]\nc1 = 3.0\nc3 = 4.0\n",
            "x.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("c3") && e.contains("line 4"), "{e}");
        let e = Scenario::from_toml("[gains]\nc1 = \"fast\"\n", "x.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2") && e.contains("`gains.c1`"), "{e}");
    }

    #[test]
    fn bad_value_names_key() {
        let e = Scenario::from_toml("[gains]\nc1 = -3.0\n", "x.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("gains.c1"), "{e}");
        let e = Scenario::from_toml("[plant]\nv_s = 0.0\n", "x.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("plant.v_s"), "{e}");
        // core field paths map to the keys the user wrote
        for (text, key) in [
            ("[adaptation]\nm_theta = 0.0\n", "adaptation.m_theta"),
            ("[adaptation]\neta_theta = -1.0\n", "adaptation.eta_theta"),
            (
                "[controller]\ndeadzone_gate_rad = -1e-3\n",
                "controller.deadzone_gate_rad",
            ),
            (
                "[controller]\nfriction_gate_rad = -1e-3\n",
                "controller.friction_gate_rad",
            ),
        ] {
            let e = Scenario::from_toml(text, "x.toml").unwrap_err().to_string();
            assert!(e.contains(key), "{text}: {e}");
        }
        let e = Scenario::from_toml("duration_secs = 1e9\n", "x.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("duration_secs"), "{e}");
    }

    #[test]
    fn set_overrides_and_rejects() {
        let mut s = Scenario::load("paper-sim").unwrap();
        s.set("gains.c1", "30").unwrap();
        assert_eq!(s.gains.c1, 30.0);
        s.set("plant.friction_model", "lugre").unwrap();
        assert_eq!(s.plant.friction_model, FrictionModel::Lugre);
        s.set("controller.damping_scale", "1").unwrap();
        assert_eq!(s.controller.damping_scale, DampingSpec::Value(1.0));
        s.set("controller.damping_scale", "rule").unwrap();
        assert_eq!(
            s.controller.damping_scale,
            DampingSpec::Rule(DampingRule::Rule)
        );
        s.set("controller.damping_scale", "per-preset-rule")
            .unwrap();
        assert_eq!(
            s.controller.damping_scale,
            DampingSpec::Rule(DampingRule::PerPresetRule)
        );
        s.set("controller.deadzone_gate_rad", "off").unwrap();
        assert_eq!(s.controller.deadzone_gate_rad, GateSpec::Off(OffWord::Off));
        s.set("controller.freeze_when_saturated", "none").unwrap();
        assert_eq!(s.controller.freeze_when_saturated, Freeze::None);
        for (k, v) in [
            ("gains.c9", "1"),
            ("gains.c1", "-1"),
            ("gains.c1", "abc"),
            ("gains", "1"),
            ("plant.v_s", "nan"),
        ] {
            let e = s.set(k, v).unwrap_err().to_string();
            assert!(e.contains(k), "{k}={v}: {e}");
        }
        assert_eq!(s.gains.c1, 30.0, "a failed set changes nothing");
    }
}
