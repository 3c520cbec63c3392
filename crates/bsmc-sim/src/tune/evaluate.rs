//! One candidate's evaluation: the analysis' screen, then the closed loop.

use super::Screen;
use crate::{analyze_scenario, RunOptions, Scenario, SimError};
use crate::{run_law, LoopLaw};
use bsmc_core::Preset;
use bsmc_core::Verdict;
use serde::{Deserialize, Serialize};

/// One candidate: the values of the tuned keys.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    /// Its index in the run (0: the shipped gains).
    pub index: usize,
    /// `(key, value)` per tuned parameter, in [`super::TuneSpec::params`] order.
    pub assignments: Vec<(String, f64)>,
}

/// Why a candidate was not scored.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum Rejection {
    /// The scenario does not accept the values.
    Invalid {
        /// The error.
        message: String,
    },
    /// The analysis finds the loop unstable or too close to it.
    Unstable {
        /// Spectral radius (`None`: not finite, the analysis failed).
        radius: Option<f64>,
        /// The analysis' verdict.
        verdict: String,
    },
    /// The predicted chatter (the analysis'), or the chatter measured in
    /// the run, exceeds the budget.
    Chatter {
        /// Predicted (or measured) chatter (V).
        predicted_volts: f64,
    },
    /// The run diverged or lost tracking (MODEL.md section 10).
    LostTracking {
        /// Its RMS error, if it has one (rad).
        rms_error_rad: Option<f64>,
    },
}

impl std::fmt::Display for Rejection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Rejection::Invalid { message } => write!(f, "invalid: {message}"),
            Rejection::Unstable { radius, verdict } => match radius {
                Some(r) => write!(f, "analysis: {verdict} (radius {r:.6})"),
                None => write!(f, "analysis: {verdict} (no finite radius)"),
            },
            Rejection::Chatter { predicted_volts } => {
                write!(
                    f,
                    "predicted chatter {predicted_volts:.3} V over the budget"
                )
            }
            Rejection::LostTracking { .. } => write!(f, "lost tracking"),
        }
    }
}

/// A candidate's closed-loop numbers.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scores {
    /// RMS tracking error (rad).
    pub rms_error_rad: f64,
    /// Peak tracking error (rad).
    pub max_error_rad: f64,
    /// Chatter, the std of the per-sample voltage change (V).
    pub chatter_volts: f64,
    /// Spectral radius by the analysis (a baseline's: its linear loop,
    /// [`crate::analyze_baseline`]; `None` only in summaries written before
    /// the baselines were analysed).
    pub radius: Option<f64>,
    /// Predicted chatter for the sensor (V; 0 without a noise model;
    /// `None` for a baseline).
    pub predicted_chatter_volts: Option<f64>,
    /// RMS tracking error on the scenario's own plant (rad): `rms_error_rad`
    /// itself unless perturbed plants ([`Screen::robust`]) are scored too,
    /// when the three numbers above it are the worst over all of them.
    pub nominal_rms_error_rad: f64,
}

/// A candidate's evaluation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// The candidate's index.
    pub index: usize,
    /// Its numbers, or why it was rejected.
    pub outcome: Result<Scores, Rejection>,
}

/// Evaluates one candidate: applies its values to `base`, screens it by the
/// analysis, then simulates it. Pure: the same inputs give the same result
/// on any thread or machine process.
pub fn evaluate(
    base: &Scenario,
    preset: impl Into<LoopLaw>,
    candidate: &Candidate,
    screen: &Screen,
) -> Evaluation {
    Evaluation {
        index: candidate.index,
        outcome: evaluate_outcome(base, preset.into(), &candidate.assignments, screen),
    }
}

fn evaluate_outcome(
    base: &Scenario,
    law: LoopLaw,
    assignments: &[(String, f64)],
    screen: &Screen,
) -> Result<Scores, Rejection> {
    let s = apply(base, assignments).map_err(|e| Rejection::Invalid {
        message: e.to_string(),
    })?;
    let (radius, predicted) = match law {
        LoopLaw::Preset(p) => {
            let (r, c) = screen_by_analysis(&s, p, screen)?;
            (Some(r), Some(c))
        }
        LoopLaw::Baseline(b) => (Some(screen_baseline(&s, b, screen)?), None),
    };
    let own = run_scored(&s, law, screen.t_end)?;
    let mut worst = Scores {
        rms_error_rad: own.0,
        max_error_rad: own.1,
        chatter_volts: own.2,
        radius,
        predicted_chatter_volts: predicted,
        nominal_rms_error_rad: own.0,
    };
    // the measured chatter against the same budget: the baselines have no
    // prediction to screen by, and the budget binds every controller alike
    if worst.chatter_volts > screen.chatter_budget_volts {
        return Err(Rejection::Chatter {
            predicted_volts: worst.chatter_volts,
        });
    }
    for p in &screen.robust {
        let perturbed = p.apply(base).map_err(|e| Rejection::Invalid {
            message: format!("perturbed plant {p:?}: {e}"),
        })?;
        let t = apply(&perturbed, assignments).map_err(|e| Rejection::Invalid {
            message: e.to_string(),
        })?;
        let (rms, max, chatter) = run_scored(&t, law, screen.t_end)?;
        worst.rms_error_rad = worst.rms_error_rad.max(rms);
        worst.max_error_rad = worst.max_error_rad.max(max);
        worst.chatter_volts = worst.chatter_volts.max(chatter);
    }
    Ok(worst)
}

/// The analysis' screen of a preset's candidate: `(radius, predicted
/// chatter)`, or the rejection.
fn screen_by_analysis(
    s: &Scenario,
    preset: Preset,
    screen: &Screen,
) -> Result<(f64, f64), Rejection> {
    let a = analyze_scenario(s, preset).map_err(|e| Rejection::Invalid {
        message: e.to_string(),
    })?;
    let joint_ok = a.joint.as_ref().is_none_or(|j| j.verdict == "stable");
    if a.verdict != "stable"
        || a.spectral_radius.is_nan()
        || a.spectral_radius > screen.max_radius
        || !joint_ok
    {
        return Err(Rejection::Unstable {
            radius: Some(a.spectral_radius).filter(|r| r.is_finite()),
            verdict: if joint_ok {
                a.verdict.to_string()
            } else {
                "unstable against the true plant".to_string()
            },
        });
    }
    let predicted = a.noise_gain.map_or(0.0, |g| g.predicted_chatter_volts);
    // (a NaN prediction is refused too; every number here survives JSON)
    if predicted.is_nan() || predicted > screen.chatter_budget_volts {
        return Err(Rejection::Chatter {
            predicted_volts: if predicted.is_finite() {
                predicted
            } else {
                f64::MAX
            },
        });
    }
    Ok((a.spectral_radius, predicted))
}

/// The analysis' screen of a baseline's candidate ([`crate::analyze_baseline`]:
/// its linear loop on the joint while it moves): the radius, or the
/// rejection. It predicts no chatter: the run's measured chatter screens that.
fn screen_baseline(s: &Scenario, b: crate::Baseline, screen: &Screen) -> Result<f64, Rejection> {
    let a = crate::analyze_baseline(s, b).map_err(|e| Rejection::Invalid {
        message: e.to_string(),
    })?;
    // the true plant judged as a preset's is: by the analysis' verdict
    let true_radius = a.true_plant_radius;
    let joint_ok = true_radius.is_none_or(|r| Verdict::of_radius(r) == Verdict::Stable);
    if a.verdict != "stable"
        || a.spectral_radius.is_nan()
        || a.spectral_radius > screen.max_radius
        || !joint_ok
    {
        // the radius that failed: the true plant's when that one did
        let radius = if joint_ok {
            a.spectral_radius
        } else {
            true_radius.unwrap_or(f64::NAN)
        };
        return Err(Rejection::Unstable {
            radius: Some(radius).filter(|r| r.is_finite()),
            verdict: if joint_ok {
                a.verdict.to_string()
            } else {
                "unstable against the true plant".to_string()
            },
        });
    }
    Ok(a.spectral_radius)
}

/// One closed loop's `(rms, max, chatter)`, or the rejection of a run that
/// diverged or lost tracking.
fn run_scored(
    s: &Scenario,
    law: LoopLaw,
    t_end: Option<f64>,
) -> Result<(f64, f64, f64), Rejection> {
    let m = run_law(
        s,
        law,
        RunOptions {
            t_end,
            record: false,
        },
    )
    .map_err(|e| Rejection::Invalid {
        message: e.to_string(),
    })?;
    match (m.ranked(), m.rms_error_rad, m.max_error_rad) {
        (true, Some(rms), Some(max)) => Ok((rms, max, m.voltage_chatter_volts.unwrap_or(0.0))),
        _ => Err(Rejection::LostTracking {
            rms_error_rad: m.rms_error_rad.filter(|v| v.is_finite()),
        }),
    }
}

/// `base` with the assignments applied (an array key set to the value at
/// every index).
pub fn apply(base: &Scenario, assignments: &[(String, f64)]) -> Result<Scenario, SimError> {
    let root = toml::Value::try_from(base).ok();
    let pairs: Vec<(String, String)> = assignments
        .iter()
        .map(|(key, v)| {
            let text = match root.as_ref().and_then(|r| lookup(r, key)) {
                Some(toml::Value::Array(a)) => {
                    format!("[{}]", vec![format!("{v:?}"); a.len()].join(", "))
                }
                _ => format!("{v:?}"),
            };
            (key.clone(), text)
        })
        .collect();
    let mut s = base.clone();
    s.set_all(&pairs)?;
    Ok(s)
}

fn lookup<'a>(root: &'a toml::Value, key: &str) -> Option<&'a toml::Value> {
    key.split('.').try_fold(root, |v, part| v.get(part))
}

/// The current value of a tuned key in `s`: a number, the first entry of an
/// array of numbers, or `None` (a rule word, an unknown key).
pub fn current_value(s: &Scenario, key: &str) -> Option<f64> {
    let root = toml::Value::try_from(s).ok()?;
    let v = lookup(&root, key)?;
    let num = |v: &toml::Value| v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
    match v {
        toml::Value::Array(a) => a.first().and_then(num),
        other => num(other),
    }
}
