//! Fault injection: what a scenario's `[[faults]]` entries do to the loop.
//!
//! | kind | effect during `[start_secs, end_secs)` | `value` |
//! |---|---|---|
//! | `encoder-stuck` | the reading freezes at its last value before the fault | unused |
//! | `encoder-spike` | every `period_secs` one reading is off by `value` rad | rad |
//! | `encoder-dropout` | every reading is NaN | unused |
//! | `actuator-limit` | the drive delivers at most `value` V (either sign), unknown to the controller | V |
//! | `friction-increase` | `F_c`, `F_s`, `sigma1` and `sigma2` of the plant are multiplied by `value` | factor |
//!
//! `end_secs` defaults to never (the fault persists).

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::plant::LinkParams;

/// Kind of fault.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum FaultKind {
    /// The reading freezes at its last value before the fault.
    EncoderStuck,
    /// Every `period_secs` one reading is off by `value` rad.
    EncoderSpike,
    /// Every reading is NaN.
    EncoderDropout,
    /// The drive delivers at most `value` V (either sign), unknown to the controller.
    ActuatorLimit,
    /// `F_c`, `F_s`, `sigma1` and `sigma2` of the plant are multiplied by `value`.
    FrictionIncrease,
}

/// One injected fault.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    /// Kind.
    pub kind: FaultKind,
    /// Start (s).
    pub start_secs: f64,
    /// End (s); absent = until the end of the run.
    #[serde(default = "never", skip_serializing_if = "is_never")]
    pub end_secs: f64,
    /// Magnitude: the spike (rad) for `encoder-spike`, the drive's limit (V)
    /// for `actuator-limit`, the factor for `friction-increase`; unused otherwise.
    #[serde(default)]
    pub value: f64,
    /// Spike period (s), `encoder-spike` only.
    #[serde(default = "default_period")]
    pub period_secs: f64,
}

fn never() -> f64 {
    f64::MAX
}
fn is_never(x: &f64) -> bool {
    *x == f64::MAX
}
fn default_period() -> f64 {
    0.1
}

impl FaultSpec {
    /// `true` while the fault is active.
    pub fn active(&self, t: f64) -> bool {
        t >= self.start_secs && t < self.end_secs
    }

    /// Checks the fields; `field` names the entry (for example `faults[0]`).
    pub fn validate(&self, field: &str) -> Result<(), String> {
        if !(self.start_secs.is_finite() && self.start_secs >= 0.0) {
            return Err(format!("{field}.start_secs must be a finite number >= 0"));
        }
        if self.end_secs.is_nan() || self.end_secs < self.start_secs {
            return Err(format!("{field}.end_secs must not be before start_secs"));
        }
        if !self.value.is_finite() {
            return Err(format!("{field}.value must be a finite number"));
        }
        match self.kind {
            FaultKind::EncoderSpike
                if !(self.period_secs.is_finite() && self.period_secs > 0.0) =>
            {
                Err(format!("{field}.period_secs must be > 0"))
            }
            FaultKind::ActuatorLimit if self.value < 0.0 => {
                Err(format!("{field}.value (volts) must be >= 0"))
            }
            FaultKind::FrictionIncrease if self.value <= 0.0 => {
                Err(format!("{field}.value (factor) must be > 0"))
            }
            _ => Ok(()),
        }
    }
}

/// Applies a scenario's faults step by step.
#[derive(Clone, Debug)]
pub struct FaultInjector {
    faults: Vec<FaultSpec>,
    base: LinkParams,
    last_reading: f64,
    dt: f64,
}

impl FaultInjector {
    /// For a plant with parameters `base`, sampled every `dt` seconds.
    pub fn new(faults: &[FaultSpec], base: LinkParams, dt: f64) -> Self {
        Self {
            faults: faults.to_vec(),
            base,
            last_reading: f64::NAN,
            dt,
        }
    }

    /// The encoder reading at sample time `t` given the true reading.
    pub fn reading(&mut self, t: f64, true_reading: f64) -> f64 {
        let mut y = true_reading;
        for f in self.faults.iter().filter(|f| f.active(t)) {
            match f.kind {
                FaultKind::EncoderStuck if self.last_reading.is_finite() => y = self.last_reading,
                FaultKind::EncoderDropout => y = f64::NAN,
                FaultKind::EncoderSpike => {
                    // one sample per period, at the first sample of each period
                    // (counted in whole samples: no floating-point phase drift)
                    let k = ((t - f.start_secs) / self.dt).round() as i64;
                    let every = ((f.period_secs / self.dt).round() as i64).max(1);
                    if k % every == 0 {
                        y += f.value;
                    }
                }
                _ => {}
            }
        }
        if y.is_finite() {
            self.last_reading = y;
        }
        y
    }

    /// The voltage the drive delivers for a commanded `volts` at time `t`.
    pub fn drive(&self, t: f64, volts: f64) -> f64 {
        self.faults
            .iter()
            .filter(|f| f.kind == FaultKind::ActuatorLimit && f.active(t))
            .fold(volts, |v, f| v.clamp(-f.value, f.value))
    }

    /// The plant parameters at time `t` (friction scaled while a
    /// `friction-increase` is active).
    pub fn plant_params(&self, t: f64) -> LinkParams {
        let mut p = self.base;
        for f in self
            .faults
            .iter()
            .filter(|f| f.kind == FaultKind::FrictionIncrease && f.active(t))
        {
            let fr = &mut p.friction;
            fr.stribeck.f_c *= f.value;
            fr.stribeck.f_s *= f.value;
            fr.sigma1 *= f.value;
            fr.sigma2 *= f.value;
            fr.z_ba *= f.value;
        }
        p
    }

    /// `true` if any fault changes the plant parameters.
    pub fn changes_plant(&self) -> bool {
        self.faults
            .iter()
            .any(|f| f.kind == FaultKind::FrictionIncrease)
    }
}
