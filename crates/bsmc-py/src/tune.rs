//! The private tuner under `bsmc.tune`: the ask/tell search of
//! `bsmc_sim::Tuner`, its batches as JSON jobs that any executor's workers
//! evaluate with `_tune_evaluate`, or evaluated here (rayon, no GIL).

use std::path::PathBuf;
use std::sync::atomic::Ordering;

use bsmc_sim::{
    evaluate, Candidate, Evaluation, LoopLaw, Rejection, Scenario, Screen, TuneParam, TuneSpec,
    Tuner,
};
use pyo3::prelude::*;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::convert::{load_scenario, override_pairs};
use crate::errors::{guard, no_panic, Error};
use crate::runs::interruptible;

/// One candidate's job: everything a worker needs, as plain JSON.
#[derive(Serialize, Deserialize)]
struct Job {
    scenario: String,
    preset: String,
    candidate: Candidate,
    screen: Screen,
}

fn internal(e: impl std::fmt::Display) -> Error {
    Error::Internal(e.to_string())
}

/// Private: the tuner of `bsmc.tune`.
#[pyclass(name = "_Tuner", module = "bsmc._bsmc")]
pub(crate) struct PyTuner {
    inner: Tuner,
    /// The base scenario as TOML (what the jobs carry).
    base_toml: String,
}

#[pymethods]
impl PyTuner {
    #[new]
    #[pyo3(signature = (scenario, preset, overrides, evaluations, seed, objective,
        chatter_weight, params, max_radius, chatter_budget, population, t_end, robust))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        scenario: PathBuf,
        preset: String,
        overrides: Option<&Bound<'_, PyAny>>,
        evaluations: usize,
        seed: u64,
        objective: String,
        chatter_weight: f64,
        params: Option<Vec<(String, f64, f64)>>,
        max_radius: f64,
        chatter_budget: f64,
        population: Option<usize>,
        t_end: Option<f64>,
        robust: usize,
    ) -> PyResult<Self> {
        guard(|| {
            let sets = override_pairs(overrides)?;
            {
                let s = load_scenario(&scenario, &sets)?;
                let p: LoopLaw = preset
                    .parse()
                    .map_err(|m: String| Error::config("preset", m))?;
                let mut spec = TuneSpec::new(&s, p);
                if let Some(params) = params {
                    spec.params = params
                        .into_iter()
                        .map(|(key, lo, hi)| {
                            TuneParam::parse(&format!("{key}={lo:?}:{hi:?}"))
                                .map_err(|m| Error::config(key.clone(), m))
                        })
                        .collect::<Result<_, Error>>()?;
                }
                spec.objective = objective
                    .parse()
                    .map_err(|m: String| Error::config("objective", m))?;
                spec.chatter_weight = chatter_weight;
                spec.evaluations = evaluations;
                spec.seed = seed;
                spec.population = population;
                spec.screen.max_radius = max_radius;
                spec.screen.chatter_budget_volts = chatter_budget;
                spec.screen.t_end = t_end;
                spec.screen.robust =
                    bsmc_sim::Perturbation::halton(robust, 0, &bsmc_sim::Spread::default());
                let base_toml = s.to_toml().map_err(Error::from)?;
                let inner = Tuner::new(s, spec).map_err(Error::from)?;
                Ok(PyTuner { inner, base_toml })
            }
        })
    }

    /// The next batch as JSON jobs, or None when the search is over.
    fn ask_jobs(&mut self, py: Python<'_>) -> PyResult<Option<Vec<String>>> {
        guard(|| {
            let Some(batch) = self.inner.ask() else {
                return Ok(None);
            };
            let preset = self.inner.spec().preset.name().to_string();
            let screen = self.inner.spec().screen.clone();
            let jobs = batch
                .into_iter()
                .map(|candidate| {
                    serde_json::to_string(&Job {
                        scenario: self.base_toml.clone(),
                        preset: preset.clone(),
                        candidate,
                        screen: screen.clone(),
                    })
                })
                .collect::<Result<Vec<_>, _>>()
                .map_err(|e| internal(e).into_pyerr(py))?;
            Ok(Some(jobs))
        })
    }

    /// Evaluates the pending batch here: in parallel (rayon), the GIL
    /// released; Ctrl-C raises KeyboardInterrupt (the batch is dropped).
    fn evaluate_here(&mut self, py: Python<'_>) -> PyResult<Vec<String>> {
        // ask() returns the pending batch again until it is told
        let batch = self.inner.ask().unwrap_or_default();
        let (base, preset, screen) = (
            self.inner.base(),
            self.inner.spec().preset,
            &self.inner.spec().screen,
        );
        interruptible(py, |cancel| {
            let evals: Option<Vec<Evaluation>> = batch
                .par_iter()
                .map(|c| {
                    if cancel.load(Ordering::Relaxed) {
                        None
                    } else {
                        Some(evaluate(base, preset, c, screen))
                    }
                })
                .collect();
            let evals = evals.ok_or(Error::Cancelled)?;
            evals
                .iter()
                .map(|e| serde_json::to_string(e).map_err(internal))
                .collect()
        })
    }

    /// Takes the evaluations (JSON, as `_tune_evaluate` returns them) of
    /// the pending batch, in any order.
    fn tell(&mut self, py: Python<'_>, results: Vec<String>) -> PyResult<()> {
        guard(|| {
            let evals = results
                .iter()
                .map(|r| serde_json::from_str::<Evaluation>(r))
                .collect::<Result<Vec<_>, _>>()
                .map_err(|e| {
                    pyo3::exceptions::PyValueError::new_err(format!("not an evaluation: {e}"))
                })?;
            self.inner
                .tell(evals)
                .map_err(|m| Error::Runtime(m).into_pyerr(py))
        })
    }

    /// The summary (JSON, as `bsmc tune --json` prints it).
    fn summary_json(&self, py: Python<'_>, interrupted: bool) -> PyResult<String> {
        serde_json::to_string(&self.inner.summary(interrupted))
            .map_err(|e| internal(e).into_pyerr(py))
    }

    /// The tuned scenario as TOML (the bytes `bsmc tune --out` writes).
    fn tuned_toml(&self, py: Python<'_>, interrupted: bool) -> PyResult<String> {
        self.inner
            .tuned_toml(interrupted)
            .map_err(|e| Error::from(e).into_pyerr(py))
    }
}

/// Private: evaluates one job of `_Tuner.ask_jobs` (any process, the GIL
/// released); returns the evaluation as JSON for `_Tuner.tell`.
#[pyfunction]
pub(crate) fn _tune_evaluate(py: Python<'_>, job: String) -> PyResult<String> {
    guard(|| {
        let r = py.detach(|| {
            no_panic(|| {
                let job: Job = serde_json::from_str(&job).map_err(internal)?;
                // a job whose scenario does not load here (a reference file
                // this worker cannot see) is that candidate's rejection, not
                // the search's end
                let e = match Scenario::from_toml(&job.scenario, "a tune job") {
                    Ok(base) => {
                        let law: LoopLaw = job
                            .preset
                            .parse()
                            .map_err(|m: String| Error::config("preset", m))?;
                        evaluate(&base, law, &job.candidate, &job.screen)
                    }
                    Err(err) => Evaluation {
                        index: job.candidate.index,
                        outcome: Err(Rejection::Invalid {
                            message: format!("the worker could not load the scenario: {err}"),
                        }),
                    },
                };
                serde_json::to_string(&e).map_err(internal)
            })
        });
        r.map_err(|e| e.into_pyerr(py))
    })
}
