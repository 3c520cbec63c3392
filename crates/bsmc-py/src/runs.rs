//! The private batch functions under `bsmc.simulate`, `compare`, `sweep` and
//! `analyze` (whole runs without the GIL, batches in parallel), and the
//! step timing for the benches.

use std::path::PathBuf;

use bsmc_core::{Preset, Reference};
use bsmc_sim::{run, Metrics, Recording, RunOptions};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;

use crate::controller::Controller;
use crate::convert::{load_scenario, override_pairs, parse_preset};
use crate::errors::{guard, no_panic, Error};

/// One closed-loop run, all in Rust (no GIL needed).
fn run_one(
    scenario: &std::path::Path,
    preset: &str,
    t_end: Option<f64>,
    sets: &[(String, String)],
    record: bool,
) -> Result<(Metrics, Option<Recording>), Error> {
    no_panic(|| {
        let preset = parse_preset(preset, "preset")?;
        let s = load_scenario(scenario, sets)?;
        let res = run(&s, preset, RunOptions { t_end, record })?;
        Ok((res.metrics, res.recording))
    })
}

fn metrics_json(m: &Metrics) -> Result<String, Error> {
    serde_json::to_string(m).map_err(|e| Error::Internal(e.to_string()))
}

fn columns_dict<'py>(py: Python<'py>, rec: &Recording) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for name in Recording::COLUMNS {
        let col = rec.column(name).unwrap_or(&[]);
        d.set_item(*name, PyArray1::from_slice(py, col))?;
    }
    Ok(d)
}

type RunTuple<'py> = (String, Option<Bound<'py, PyDict>>);

/// One run of a sweep, before it becomes Python objects.
type RunResult = Result<(Metrics, Option<Recording>), Error>;

/// Private: one run. Returns the metrics as the JSON text `bsmc run --json`
/// prints and, if `record`, a dict of numpy arrays (one per column).
#[pyfunction]
#[pyo3(signature = (scenario, preset, t_end = None, overrides = None, record = true))]
pub(crate) fn _simulate<'py>(
    py: Python<'py>,
    scenario: PathBuf,
    preset: String,
    t_end: Option<f64>,
    overrides: Option<&Bound<'py, PyAny>>,
    record: bool,
) -> PyResult<RunTuple<'py>> {
    guard(|| {
        let sets = override_pairs(overrides)?;
        let (metrics, rec) = py
            .detach(|| run_one(&scenario, &preset, t_end, &sets, record))
            .map_err(|e| e.into_pyerr(py))?;
        let json = metrics_json(&metrics).map_err(|e| e.into_pyerr(py))?;
        let cols = rec.as_ref().map(|r| columns_dict(py, r)).transpose()?;
        Ok((json, cols))
    })
}

/// Private: several presets on one scenario, in parallel without the GIL.
/// Returns the JSON text `bsmc compare --json` prints.
#[pyfunction]
#[pyo3(signature = (scenario, presets = None, t_end = None, overrides = None))]
pub(crate) fn _compare(
    py: Python<'_>,
    scenario: PathBuf,
    presets: Option<Vec<String>>,
    t_end: Option<f64>,
    overrides: Option<&Bound<'_, PyAny>>,
) -> PyResult<String> {
    guard(|| {
        let sets = override_pairs(overrides)?;
        let out = py.detach(|| {
            no_panic(|| {
                let s = load_scenario(&scenario, &sets)?;
                let presets: Vec<Preset> = match &presets {
                    Some(list) => list
                        .iter()
                        .map(|p| parse_preset(p, "presets"))
                        .collect::<Result<_, _>>()?,
                    None => Preset::ALL.to_vec(),
                };
                let results: Vec<Metrics> = presets
                    .par_iter()
                    .map(|p| {
                        no_panic(|| {
                            Ok(run(
                                &s,
                                *p,
                                RunOptions {
                                    t_end,
                                    record: false,
                                },
                            )?
                            .metrics)
                        })
                    })
                    .collect::<Result<_, _>>()?;
                let v = serde_json::json!({ "scenario": s.name, "results": results });
                serde_json::to_string(&v).map_err(|e| Error::Internal(e.to_string()))
            })
        });
        out.map_err(|e| e.into_pyerr(py))
    })
}

/// Private: `bsmc analyze --json` for one scenario and preset.
#[pyfunction]
#[pyo3(signature = (scenario, preset, overrides = None))]
pub(crate) fn _analyze(
    py: Python<'_>,
    scenario: PathBuf,
    preset: String,
    overrides: Option<&Bound<'_, PyAny>>,
) -> PyResult<String> {
    guard(|| {
        let sets = override_pairs(overrides)?;
        let out = py.detach(|| {
            no_panic(|| {
                let s = load_scenario(&scenario, &sets)?;
                let p = parse_preset(&preset, "preset")?;
                let a = bsmc_sim::analyze_scenario(&s, p)?;
                serde_json::to_string(&a).map_err(|e| Error::Internal(e.to_string()))
            })
        });
        out.map_err(|e| e.into_pyerr(py))
    })
}

/// One run of a batch: (scenario, preset, t_end, overrides).
type SpecTuple<'py> = (PathBuf, String, Option<f64>, Option<Bound<'py, PyAny>>);

/// Private: many runs in parallel (rayon) with the GIL released. Returns one
/// `(metrics_json, columns_or_None)` per run, in order. After a run fails no
/// further run starts, and the lowest-index failing run raises, named
/// `runs[i] (scenario ..., preset ...)`.
#[pyfunction]
#[pyo3(signature = (runs, record = false))]
pub(crate) fn _sweep<'py>(
    py: Python<'py>,
    runs: Vec<SpecTuple<'py>>,
    record: bool,
) -> PyResult<Vec<RunTuple<'py>>> {
    guard(|| {
        let mut specs = Vec::with_capacity(runs.len());
        for (scenario, preset, t_end, overrides) in &runs {
            specs.push((
                scenario.clone(),
                preset.clone(),
                *t_end,
                override_pairs(overrides.as_ref())?,
            ));
        }
        // the first failure stops the sweep: runs not yet started are skipped
        // (`None`); the error names the lowest-index run that failed
        let failed = std::sync::atomic::AtomicBool::new(false);
        let results: Vec<Option<RunResult>> = py.detach(|| {
            specs
                .par_iter()
                .map(|(s, p, t, sets)| {
                    if failed.load(std::sync::atomic::Ordering::Relaxed) {
                        return None;
                    }
                    let r = run_one(s, p, *t, sets, record);
                    if r.is_err() {
                        failed.store(true, std::sync::atomic::Ordering::Relaxed);
                    }
                    Some(r)
                })
                .collect()
        });
        let mut out = Vec::with_capacity(results.len());
        for (i, r) in results.into_iter().enumerate() {
            // `None` (skipped) only after a failure, which is reported
            let Some(r) = r else { continue };
            let (metrics, rec) = r.map_err(|e| {
                let (s, p, ..) = &specs[i];
                let at = format!(
                    "runs[{i}] (scenario {:?}, preset {p:?})",
                    s.display().to_string()
                );
                e.context(&at).into_pyerr(py)
            })?;
            let json = metrics_json(&metrics).map_err(|e| e.into_pyerr(py))?;
            let cols = rec.as_ref().map(|r| columns_dict(py, r)).transpose()?;
            out.push((json, cols));
        }
        Ok(out)
    })
}

/// Private, for `python/benches/timing.py`: the Rust cost of one controller
/// step. Records the measurements and references of a closed-loop run of
/// `scenario` with `preset`, then replays them `repeats` times through a
/// fresh controller, timing each replay as a whole. Returns the mean
/// nanoseconds per step of each replay.
#[pyfunction]
#[pyo3(signature = (scenario = PathBuf::from("paper-sim"), preset = "bsdfc".to_string(), repeats = 20), text_signature = "(scenario='paper-sim', preset='bsdfc', repeats=20)")]
pub(crate) fn _rust_step_ns(
    py: Python<'_>,
    scenario: PathBuf,
    preset: String,
    repeats: usize,
) -> PyResult<Vec<f64>> {
    guard(|| {
        let out = py.detach(|| {
            no_panic(|| {
                let p = parse_preset(&preset, "preset")?;
                let s = load_scenario(&scenario, &[])?;
                let rec = run(
                    &s,
                    p,
                    RunOptions {
                        t_end: None,
                        record: true,
                    },
                )?
                .recording
                .unwrap_or_default();
                let inputs: Vec<(f64, Reference<f64>)> = rec
                    .t
                    .iter()
                    .zip(&rec.y)
                    .map(|(t, y)| (*y, s.reference_at(*t)))
                    .collect();
                let cfg = s.controller_config(p)?;
                let mut times = Vec::with_capacity(repeats);
                for _ in 0..repeats {
                    let mut ctl = Controller::new(cfg)?;
                    let start = std::time::Instant::now();
                    let mut acc = 0.0;
                    for (y, r) in &inputs {
                        acc += std::hint::black_box(ctl.step(*y, *r)).voltage;
                    }
                    let ns = start.elapsed().as_secs_f64() * 1e9;
                    std::hint::black_box(acc);
                    times.push(ns / inputs.len().max(1) as f64);
                }
                Ok(times)
            })
        });
        out.map_err(|e| e.into_pyerr(py))
    })
}
