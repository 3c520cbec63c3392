//! What a search found: the summary (`--json`, Python) and the tuned
//! scenario as TOML with a header saying how it was found.

use super::{Rejection, Scores, Tuner};
use crate::SimError;
use serde::Serialize;

/// One tuned key: the shipped value and the best candidate's.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TunedKey {
    /// Scenario key.
    pub key: String,
    /// The scenario's own value (clamped into the range).
    pub shipped: f64,
    /// The best candidate's.
    pub tuned: f64,
    /// The range searched.
    pub range: [f64; 2],
}

/// The result of a search.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TuneSummary {
    /// Base scenario's name.
    pub scenario: String,
    /// Preset tuned.
    pub preset: String,
    /// Objective name.
    pub objective: String,
    /// The optimizer's seed.
    pub seed: u64,
    /// Evaluations run (the shipped gains' included).
    pub evaluations: usize,
    /// The budget asked for.
    pub budget: usize,
    /// Candidates the analysis refused (unstable or marginal).
    pub rejected_unstable: usize,
    /// Candidates over the chatter budget.
    pub rejected_chatter: usize,
    /// Candidates whose run lost tracking or diverged.
    pub rejected_lost_tracking: usize,
    /// Candidates the scenario refused.
    pub rejected_invalid: usize,
    /// Why the optimizer stopped before the budget (`null`: it did not).
    pub converged: Option<String>,
    /// The shipped gains' numbers (`null`: they were rejected, `shipped_rejection` says why).
    pub shipped: Option<Scores>,
    /// Why the shipped gains were rejected.
    pub shipped_rejection: Option<String>,
    /// The best candidate's numbers (the shipped gains' when none beat them).
    pub tuned: Option<Scores>,
    /// Index of the best evaluation (0: the shipped gains).
    pub best_index: usize,
    /// Objective of the best, relative to the shipped gains (1 = as good).
    pub best_score: f64,
    /// The tuned keys.
    pub keys: Vec<TunedKey>,
    /// Perturbed plants each candidate also ran on (0: the scenario's
    /// plant alone; otherwise `shipped` and `tuned` are the worst case over
    /// them and the scenario's own).
    pub robust_plants: usize,
    /// The search was stopped (Ctrl-C) before its end.
    pub interrupted: bool,
}

impl Tuner {
    /// The summary of the search so far.
    pub fn summary(&self, interrupted: bool) -> TuneSummary {
        let count = |f: fn(&Rejection) -> bool| {
            self.told()
                .iter()
                .filter(|(_, e)| e.outcome.as_ref().err().is_some_and(f))
                .count()
        };
        let shipped = self.shipped();
        let best = self.best();
        let keys = self
            .spec()
            .params
            .iter()
            .enumerate()
            .map(|(i, p)| TunedKey {
                key: p.key.clone(),
                shipped: super::current_value(self.base(), &p.key).unwrap_or(f64::NAN),
                tuned: match best {
                    Some((c, _)) if c.index > 0 => c.assignments.get(i).map_or(f64::NAN, |a| a.1),
                    _ => super::current_value(self.base(), &p.key).unwrap_or(f64::NAN),
                },
                range: [p.lo, p.hi],
            })
            .collect();
        TuneSummary {
            scenario: self.base().name.clone(),
            preset: self.spec().preset.name().to_string(),
            objective: self.spec().objective.name().to_string(),
            seed: self.spec().seed,
            evaluations: self.told().len(),
            budget: self.spec().evaluations,
            rejected_unstable: count(|r| matches!(r, Rejection::Unstable { .. })),
            rejected_chatter: count(|r| matches!(r, Rejection::Chatter { .. })),
            rejected_lost_tracking: count(|r| matches!(r, Rejection::LostTracking { .. })),
            rejected_invalid: count(|r| matches!(r, Rejection::Invalid { .. })),
            converged: self.converged().map(str::to_string),
            shipped: shipped.and_then(|(_, e)| e.outcome.clone().ok()),
            shipped_rejection: shipped
                .and_then(|(_, e)| e.outcome.as_ref().err().map(|r| r.to_string())),
            tuned: best.and_then(|(_, e)| e.outcome.clone().ok()),
            best_index: best.map_or(0, |(c, _)| c.index),
            best_score: best.map_or(f64::NAN, |(_, e)| self.score(e)),
            keys,
            robust_plants: self.spec().screen.robust.len(),
            interrupted,
        }
    }

    /// The tuned scenario as TOML (every key written out, as `bsmc
    /// scenarios show` does), headed by comments saying how it was found.
    /// Depends on the seed and the inputs alone: the same bytes from the
    /// CLI and from Python, on any number of threads.
    pub fn tuned_toml(&self, interrupted: bool) -> Result<String, SimError> {
        let s = self.summary(interrupted);
        let mut h = String::new();
        let line = |h: &mut String, t: String| {
            h.push_str("# ");
            h.push_str(&t);
            h.push('\n');
        };
        line(
            &mut h,
            format!(
                "Tuned by bsmc tune: preset {}, scenario {:?}, objective {}, seed {}, \
                 {} of {} evaluations (CMA-ES){}.",
                s.preset,
                s.scenario,
                s.objective,
                s.seed,
                s.evaluations,
                s.budget,
                if interrupted { ", interrupted" } else { "" }
            ),
        );
        let fmt = |x: &Option<Scores>| match x {
            Some(v) => format!(
                "RMS error {:.4e} rad{}, max {:.4e} rad, chatter {:.4} V, radius {}",
                v.rms_error_rad,
                if s.robust_plants > 0 {
                    format!(" ({:.4e})", v.nominal_rms_error_rad)
                } else {
                    String::new()
                },
                v.max_error_rad,
                v.chatter_volts,
                v.radius
                    .map_or("not analysed".to_string(), |r| format!("{r:.6}"))
            ),
            None => "rejected".to_string(),
        };
        if s.robust_plants > 0 {
            line(
                &mut h,
                format!(
                    "scored by the worst case over the scenario's plant and {} perturbed plants \
                     (the controller's model kept); RMS error on its own plant in brackets",
                    s.robust_plants
                ),
            );
        }
        line(&mut h, format!("shipped: {}", fmt(&s.shipped)));
        line(
            &mut h,
            format!("tuned:   {} (evaluation {})", fmt(&s.tuned), s.best_index),
        );
        line(
            &mut h,
            format!(
                "rejected: {} by the analysis, {} over the chatter budget, {} lost tracking, {} invalid",
                s.rejected_unstable, s.rejected_chatter, s.rejected_lost_tracking, s.rejected_invalid
            ),
        );
        for k in &s.keys {
            line(
                &mut h,
                format!(
                    "  {} = {} (shipped {}, searched {}..{})",
                    k.key, k.tuned, k.shipped, k.range[0], k.range[1]
                ),
            );
        }
        h.push('\n');
        let body = self.best_scenario()?.to_toml()?;
        Ok(h + &body)
    }
}
