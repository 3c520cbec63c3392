//! Gain tuning (`bsmc tune`, `bsmc.tune`): CMA-ES over a preset's tunable
//! gains, every candidate screened by the sampled-loop analysis before it is
//! simulated, the closed loop's metrics as the objective.
//!
//! The search is an ask/tell loop ([`Tuner::ask`], [`Tuner::tell`]) so that
//! whoever runs the evaluations (rayon in the CLI, any `concurrent.futures`
//! executor in Python) gets the same candidates and the same result: a
//! candidate's [`evaluate`] is a pure function of the base scenario, the
//! preset, its assignments and the screen, and the tuner consumes each batch
//! in candidate order, so the tuned scenario depends on the seed alone, not
//! on the number of threads or the order in which evaluations finish.
//!
//! CMA-ES (Hansen's covariance matrix adaptation, the `cmaes` crate) is the
//! optimizer: it needs no gradient (a run's RMS error is not smooth in the
//! gains: the sensor quantizes, the deadzone and friction switch), ranks its
//! candidates only (a rejected candidate needs an order, not a value), and
//! samples a whole generation at once (parallel evaluations). Nelder-Mead
//! evaluates one point at a time. The crate runs its own loop, so
//! [`Tuner::ask`] replays it: a fresh optimizer with the same seed is fed
//! every score told so far (its sampling does not depend on the scores
//! within a generation) and the next generation's points are read off it.
//! Replaying is microseconds per generation at these dimensions.

mod evaluate;
mod params;
mod report;
mod robust;
mod spec;

use crate::{Scenario, SimError};
use cmaes::{CMAESOptions, DVector};
use std::cell::RefCell;
use std::rc::Rc;

pub use evaluate::{apply, current_value, evaluate, Candidate, Evaluation, Rejection, Scores};
pub use params::{default_parameters, TuneParam};
pub use report::{TuneSummary, TunedKey};
pub use robust::{Perturbation, Spread};
pub use spec::{Objective, Screen, TuneSpec};

/// Scores at or above this rank below every scored candidate (rejections).
const REJECTED: f64 = 1e6;

/// The ask/tell tuner.
#[derive(Debug)]
pub struct Tuner {
    base: Scenario,
    spec: TuneSpec,
    /// The initial point, normalized.
    x0: Vec<f64>,
    /// Every candidate told so far with its evaluation, by index (0: the
    /// shipped gains).
    told: Vec<(Candidate, Evaluation)>,
    /// The optimizer's scores, in its evaluation order (indices 1..).
    scores: Vec<f64>,
    /// The batch asked and not told yet.
    pending: Vec<Candidate>,
    /// Why the optimizer stopped early.
    converged: Option<String>,
    /// The normalizers of the objective (from the shipped gains' run).
    norm: Option<(f64, f64, f64)>,
}

impl Tuner {
    /// A tuner of `spec.params` on `base`, starting at the scenario's own
    /// values (clamped into the ranges).
    ///
    /// A range that does not hold the scenario's own value is widened to
    /// hold it (the shipped gains are evaluated unchanged first, and the
    /// search starts there). The run's budget (`screen.t_end`) is checked,
    /// and it must end after the metrics window opens.
    pub fn new(base: Scenario, mut spec: TuneSpec) -> Result<Self, SimError> {
        // PID's gains unset in the scenario start from the bandwidth rule,
        // written out so that they are numbers to search from
        let base = if spec.preset == crate::LoopLaw::Baseline(crate::Baseline::Pid) {
            base.with_pid_gains_resolved()?
        } else {
            base
        };
        spec.check().map_err(|message| SimError::Config {
            field: "tune".into(),
            message,
        })?;
        base.budget(spec.screen.t_end, false)?;
        let end = spec.screen.t_end.unwrap_or(base.duration_secs);
        if end <= base.metrics_start_secs {
            return Err(SimError::Config {
                field: "t_end".into(),
                message: format!(
                    "the runs must last beyond the metrics window's start ({} s), got {end} s",
                    base.metrics_start_secs
                ),
            });
        }
        let mut x0 = Vec::with_capacity(spec.params.len());
        for p in &mut spec.params {
            params::check_key(&base, &p.key)?;
            let v = current_value(&base, &p.key).unwrap_or(p.lo);
            if v.is_finite() && (v < p.lo || v > p.hi) && (!p.log || v > 0.0) {
                p.lo = p.lo.min(v);
                p.hi = p.hi.max(v);
            }
            x0.push(p.coordinate(v));
        }
        // every key must take a value of its range (the scenario's own
        // checks: a gain that must be positive, an order-n key on a link)
        let probe: Vec<(String, f64)> = spec
            .params
            .iter()
            .zip(&x0)
            .map(|(p, &u)| (p.key.clone(), p.value(u)))
            .collect();
        apply(&base, &probe)?;
        Ok(Self {
            base,
            spec,
            x0,
            told: Vec::new(),
            scores: Vec::new(),
            pending: Vec::new(),
            converged: None,
            norm: None,
        })
    }

    /// The spec.
    pub fn spec(&self) -> &TuneSpec {
        &self.spec
    }

    /// The base scenario.
    pub fn base(&self) -> &Scenario {
        &self.base
    }

    /// The candidates told so far with their evaluations, by index.
    pub fn told(&self) -> &[(Candidate, Evaluation)] {
        &self.told
    }

    /// Why the optimizer stopped before the budget, if it did.
    pub fn converged(&self) -> Option<&str> {
        self.converged.as_deref()
    }

    fn population(&self) -> usize {
        let d = self.spec.params.len() as f64;
        self.spec
            .population
            .unwrap_or_else(|| 4 + (3.0 * d.ln()).floor() as usize)
    }

    /// The next batch to evaluate, or `None` when the budget is spent or
    /// the optimizer has converged. The first batch is the shipped gains
    /// alone. Asking again before telling returns the same batch.
    pub fn ask(&mut self) -> Option<Vec<Candidate>> {
        if !self.pending.is_empty() {
            return Some(self.pending.clone());
        }
        let done = self.told.len();
        if done == 0 {
            // the scenario as it is: no assignment
            let shipped = Candidate {
                index: 0,
                assignments: Vec::new(),
            };
            self.pending = vec![shipped];
            return Some(self.pending.clone());
        }
        if self.converged.is_some() || done >= self.spec.evaluations {
            return None;
        }
        let batch = self.population().min(self.spec.evaluations - done);
        let points = match self.replay() {
            Ok(p) => p,
            Err(reason) => {
                self.converged = Some(reason);
                return None;
            }
        };
        self.pending = points
            .into_iter()
            .take(batch)
            .enumerate()
            .map(|(i, u)| Candidate {
                index: done + i,
                assignments: self.assign(&u),
            })
            .collect();
        Some(self.pending.clone())
    }

    fn assign(&self, u: &[f64]) -> Vec<(String, f64)> {
        self.spec
            .params
            .iter()
            .zip(u)
            .map(|(p, &u)| (p.key.clone(), p.value(u)))
            .collect()
    }

    /// Replays the optimizer over every score told and returns its next
    /// generation's points; `Err` with the reason when it has terminated.
    fn replay(&self) -> Result<Vec<Vec<f64>>, String> {
        let lambda = self.population();
        let known = Rc::new(self.scores.clone());
        let asked: Rc<RefCell<Vec<Vec<f64>>>> = Rc::new(RefCell::new(Vec::new()));
        let count = Rc::new(RefCell::new(0usize));
        let objective = {
            let (known, asked, count) = (known.clone(), asked.clone(), count.clone());
            move |x: &DVector<f64>| -> f64 {
                let mut i = count.borrow_mut();
                let v = match known.get(*i) {
                    Some(&v) => v,
                    None => {
                        asked.borrow_mut().push(x.iter().copied().collect());
                        0.0
                    }
                };
                *i += 1;
                v
            }
        };
        let mut cma = CMAESOptions::new(self.x0.clone(), self.spec.sigma0)
            .population_size(lambda)
            .seed(self.spec.seed)
            .build(objective)
            .map_err(|e| format!("CMA-ES options: {e:?}"))?;
        while *count.borrow() < known.len() {
            if let Some(t) = cma.next() {
                let reasons: Vec<String> = t.reasons.iter().map(|r| format!("{r:?}")).collect();
                return Err(format!("CMA-ES terminated ({})", reasons.join(", ")));
            }
        }
        // the next generation: its points are sampled before any is
        // scored, so the placeholder scores do not change them
        let _ = cma.next();
        let points = asked.borrow().clone();
        Ok(points)
    }

    /// Takes the evaluations of the batch [`Tuner::ask`] returned (any
    /// order). Errors if they are not that batch's.
    pub fn tell(&mut self, mut batch: Vec<Evaluation>) -> Result<(), String> {
        batch.sort_by_key(|e| e.index);
        let expected: Vec<usize> = self.pending.iter().map(|c| c.index).collect();
        let got: Vec<usize> = batch.iter().map(|e| e.index).collect();
        if expected.is_empty() || expected != got {
            return Err(format!(
                "told evaluations {got:?}, but the batch asked is {expected:?}"
            ));
        }
        let candidates = std::mem::take(&mut self.pending);
        for (c, e) in candidates.into_iter().zip(batch) {
            if e.index == 0 {
                self.norm = Some(match &e.outcome {
                    Ok(s) => (s.rms_error_rad, s.max_error_rad, s.chatter_volts),
                    Err(_) => (f64::NAN, f64::NAN, f64::NAN),
                });
                if let Err(Rejection::Invalid { message }) = &e.outcome {
                    // every candidate would fail the same way
                    self.converged = Some(format!("the scenario itself does not run: {message}"));
                }
            } else {
                let score = self.score(&e);
                self.scores.push(score);
            }
            self.told.push((c, e));
        }
        Ok(())
    }

    /// The objective of an evaluation relative to the shipped gains' run (1
    /// = as good), 1e6 and more for a rejection (ordered: a run
    /// that lost tracking before one the analysis refused).
    pub fn score(&self, e: &Evaluation) -> f64 {
        let (rms0, max0, chatter0) = self.norm.unwrap_or((f64::NAN, f64::NAN, f64::NAN));
        let pos = |v: f64, fallback: f64| {
            if v.is_finite() && v > 0.0 {
                v
            } else {
                fallback
            }
        };
        match &e.outcome {
            Ok(s) => {
                let rms = s.rms_error_rad / pos(rms0, 1e-3);
                let v = match self.spec.objective {
                    Objective::Rms => rms,
                    Objective::Max => s.max_error_rad / pos(max0, 1e-3),
                    Objective::RmsChatter => {
                        rms + self.spec.chatter_weight * s.chatter_volts
                            / pos(chatter0, self.spec.screen.chatter_budget_volts)
                    }
                };
                if v.is_finite() {
                    v.min(REJECTED * 0.5)
                } else {
                    REJECTED * 0.5
                }
            }
            Err(r) => match r {
                Rejection::LostTracking { rms_error_rad } => {
                    REJECTED + rms_error_rad.map_or(1e3, |v| (v / pos(rms0, 1e-3)).min(1e3))
                }
                Rejection::Chatter { predicted_volts } => 2.0 * REJECTED + predicted_volts.min(1e6),
                Rejection::Unstable { radius, .. } => {
                    4.0 * REJECTED + radius.map_or(1e6, |r| r.min(1e6))
                }
                Rejection::Invalid { .. } => 8.0 * REJECTED,
            },
        }
    }

    /// The shipped gains' candidate and evaluation (after the first batch).
    pub fn shipped(&self) -> Option<(&Candidate, &Evaluation)> {
        self.told.first().map(|(c, e)| (c, e))
    }

    /// The best candidate so far and its evaluation (lowest score, the
    /// earliest of equals: the shipped gains unless a candidate beat them).
    /// A candidate must have been scored (not rejected) to beat them.
    pub fn best(&self) -> Option<(&Candidate, &Evaluation)> {
        let mut best: Option<(&Candidate, &Evaluation, f64)> = None;
        for (c, e) in &self.told {
            if c.index > 0 && e.outcome.is_err() {
                continue;
            }
            let s = self.score(e);
            if best.is_none_or(|(_, _, b)| s < b) {
                best = Some((c, e, s));
            }
        }
        best.map(|(c, e, _)| (c, e))
    }

    /// Runs the search to its end: each batch [`Tuner::ask`] gives goes to
    /// `evaluate_batch`, whose evaluations are told back. `evaluate_batch`
    /// returns `None` to stop (an interrupt): that batch is dropped and the
    /// best so far kept. Returns `false` if it was stopped.
    pub fn run_with(
        &mut self,
        mut evaluate_batch: impl FnMut(&Tuner, &[Candidate]) -> Option<Vec<Evaluation>>,
    ) -> Result<bool, String> {
        while let Some(batch) = self.ask() {
            match evaluate_batch(self, &batch) {
                Some(evals) => self.tell(evals)?,
                None => {
                    self.pending.clear();
                    return Ok(false);
                }
            }
        }
        Ok(true)
    }

    /// The base scenario with the best candidate's values.
    pub fn best_scenario(&self) -> Result<Scenario, SimError> {
        match self.best() {
            Some((c, _)) if c.index > 0 => apply(&self.base, &c.assignments),
            _ => Ok(self.base.clone()),
        }
    }
}

#[cfg(test)]
mod tests;
