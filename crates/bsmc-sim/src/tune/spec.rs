//! What a search is asked to do: the objective, the screen, the spec.

use super::{default_parameters, Perturbation, TuneParam};
use crate::LoopLaw;
use crate::Scenario;
use serde::{Deserialize, Serialize};

/// What a candidate is scored on (lower is better), relative to the
/// shipped gains' run (1 = as good as the shipped gains).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Objective {
    /// RMS tracking error `rms_error_rad`.
    Rms,
    /// Peak tracking error `max_error_rad`.
    Max,
    /// `rms / rms_shipped + w chatter / chatter_shipped` with
    /// `voltage_chatter_volts` and the weight [`TuneSpec::chatter_weight`].
    RmsChatter,
}

impl Objective {
    /// The names `--objective` takes.
    pub const NAMES: [&'static str; 3] = ["rms", "max", "rms+chatter"];

    /// Its name.
    pub fn name(self) -> &'static str {
        match self {
            Objective::Rms => "rms",
            Objective::Max => "max",
            Objective::RmsChatter => "rms+chatter",
        }
    }
}

impl std::str::FromStr for Objective {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "rms" => Ok(Objective::Rms),
            "max" => Ok(Objective::Max),
            "rms+chatter" => Ok(Objective::RmsChatter),
            _ => Err(format!(
                "unknown objective {s:?}: one of {}",
                Objective::NAMES.join(", ")
            )),
        }
    }
}

/// The candidates' screen: what the analysis must say before a candidate
/// is simulated.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Screen {
    /// Largest spectral radius of the linearised sampled loop accepted
    /// (default 0.999: the analysis' own `stable`, within 1e-3 of 1 is
    /// `marginal`).
    pub max_radius: f64,
    /// Largest chatter (V; MODEL.md section 10's noise budget, 0.5 V):
    /// the analysis' prediction for the scenario's sensor (a preset's
    /// candidate, before it runs; an ideal sensor predicts none) and the
    /// chatter measured in its run (every candidate, the baselines too).
    pub chatter_budget_volts: f64,
    /// Simulated duration (s; `None`: the scenario's).
    pub t_end: Option<f64>,
    /// Perturbed plants each candidate also runs on (the controller's model
    /// kept, [`Perturbation::apply`]); the scores are then the worst over
    /// the scenario's own plant and these, and a candidate that loses
    /// tracking on any is rejected. Empty: the scenario's plant alone.
    pub robust: Vec<Perturbation>,
}

impl Default for Screen {
    fn default() -> Self {
        Self {
            max_radius: 0.999,
            chatter_budget_volts: 0.5,
            t_end: None,
            robust: Vec::new(),
        }
    }
}

/// What to tune and how.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TuneSpec {
    /// The preset whose gains are tuned.
    #[serde(with = "preset_name")]
    pub preset: LoopLaw,
    /// The gains searched ([`default_parameters`] for the preset's list).
    pub params: Vec<TuneParam>,
    /// The objective.
    pub objective: Objective,
    /// Weight of the chatter in [`Objective::RmsChatter`].
    pub chatter_weight: f64,
    /// Closed-loop evaluations (the shipped gains' run included).
    pub evaluations: usize,
    /// The optimizer's seed.
    pub seed: u64,
    /// CMA-ES population (`None`: its default `4 + 3 ln d`).
    pub population: Option<usize>,
    /// Initial step size in normalized coordinates (each range is `[0, 1]`).
    pub sigma0: f64,
    /// The screen.
    pub screen: Screen,
}

mod preset_name {
    use crate::LoopLaw;
    use serde::{Deserialize, Deserializer, Serializer};
    pub fn serialize<S: Serializer>(p: &LoopLaw, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(p.name())
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<LoopLaw, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

impl TuneSpec {
    /// The preset's default list of gains ([`default_parameters`]), 300
    /// evaluations, seed 1, the RMS error.
    pub fn new(scenario: &Scenario, preset: impl Into<LoopLaw>) -> Self {
        let preset = preset.into();
        Self {
            preset,
            params: default_parameters(scenario, preset),
            objective: Objective::Rms,
            chatter_weight: 1.0,
            evaluations: 300,
            seed: 1,
            population: None,
            sigma0: 0.15,
            screen: Screen::default(),
        }
    }

    pub(super) fn check(&self) -> Result<(), String> {
        if self.params.is_empty() {
            return Err("nothing to tune: give at least one parameter".into());
        }
        for p in &self.params {
            p.check()?;
        }
        for (i, p) in self.params.iter().enumerate() {
            if self.params[..i].iter().any(|q| q.key == p.key) {
                return Err(format!("{} is tuned twice", p.key));
            }
        }
        if self.evaluations < 2 {
            return Err("at least 2 evaluations (the shipped gains and one candidate)".into());
        }
        if !(self.sigma0.is_finite() && self.sigma0 > 0.0) {
            return Err(format!("sigma0 must be > 0 (got {})", self.sigma0));
        }
        if !(self.chatter_weight.is_finite() && self.chatter_weight >= 0.0) {
            return Err(format!(
                "the chatter weight must be >= 0 (got {})",
                self.chatter_weight
            ));
        }
        if matches!(self.population, Some(p) if !(2..=10_000).contains(&p)) {
            return Err("the population must be 2 .. 10000".into());
        }
        let s = &self.screen;
        if !(s.max_radius > 0.0 && s.max_radius <= 1.0) {
            return Err(format!(
                "max radius must be in (0, 1] (got {})",
                s.max_radius
            ));
        }
        for p in &s.robust {
            let f = [p.inertia, p.payload, p.friction, p.deadzone];
            if f.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(format!(
                    "a perturbed plant's factors must be > 0 (got {p:?})"
                ));
            }
        }
        if !(s.chatter_budget_volts.is_finite() && s.chatter_budget_volts > 0.0) {
            return Err(format!(
                "the chatter budget must be > 0 V (got {})",
                s.chatter_budget_volts
            ));
        }
        Ok(())
    }
}
