//! `bsmc._bsmc`: the pyo3 shell of the Python package `bsmc`.
//!
//! Thin wrappers only: the control law lives in `bsmc-core`, the plant,
//! scenarios and closed-loop runner in `bsmc-sim`. This crate converts
//! arguments, releases the GIL around whole runs (and runs batches in
//! parallel with rayon), and turns every Rust error, and any panic, into a
//! Python exception of the `bsmc` hierarchy (`bsmc/_errors.py`):
//! `ConfigError` (a `ValueError`) for bad configuration, naming the key;
//! `BsmcError` for failures at run time; `TypeError` and `ValueError` for
//! arguments of the wrong type or shape. A panic never escapes as
//! `pyo3_runtime.PanicException`.
//!
//! The Python-facing API (with `Run`, `RunSpec`, `simulate`, `compare` and
//! `sweep` layered on the private functions here) is documented in
//! `python/bsmc/__init__.py` and typed in `python/bsmc/_bsmc.pyi`.

mod controller;
mod convert;
mod errors;
mod plant;
mod step_output;

use std::collections::HashMap;
use std::path::PathBuf;

use bsmc_core::{Preset, Reference};
use bsmc_sim::{run, Metrics, Recording, RunOptions, Sample, Scenario};
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use rayon::prelude::*;

use crate::controller::{Controller, PyController};
use crate::convert::{load_scenario, override_pairs, parse_preset, real_vector};
use crate::errors::{_test_panic, guard, no_panic, Error};
use crate::plant::PyPlant;
use crate::step_output::{PyStepOutput, STEP_FIELDS};

// ---------------------------------------------------------------------------
// Runs
// ---------------------------------------------------------------------------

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

/// Private: one run. Returns the metrics as the JSON text `bsmc run --json`
/// prints and, if `record`, a dict of numpy arrays (one per column).
#[pyfunction]
#[pyo3(signature = (scenario, preset, t_end = None, overrides = None, record = true))]
fn _simulate<'py>(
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
fn _compare(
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
fn _analyze(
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
                let a = bsmc_sim::analysis::analyze_scenario(&s, p)?;
                serde_json::to_string(&a).map_err(|e| Error::Internal(e.to_string()))
            })
        });
        out.map_err(|e| e.into_pyerr(py))
    })
}

/// One run of a batch: (scenario, preset, t_end, overrides).
type SpecTuple<'py> = (PathBuf, String, Option<f64>, Option<Bound<'py, PyAny>>);

/// Private: many runs in parallel (rayon) with the GIL released. Returns one
/// `(metrics_json, columns_or_None)` per run, in order; the first failing run
/// (in order) raises, naming its index.
#[pyfunction]
#[pyo3(signature = (runs, record = false))]
fn _sweep<'py>(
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
        let results: Vec<Result<(Metrics, Option<Recording>), Error>> = py.detach(|| {
            specs
                .par_iter()
                .map(|(s, p, t, sets)| run_one(s, p, *t, sets, record))
                .collect()
        });
        let mut out = Vec::with_capacity(results.len());
        for (i, r) in results.into_iter().enumerate() {
            let (metrics, rec) = r.map_err(|e| e.context(&format!("runs[{i}]")).into_pyerr(py))?;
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
fn _rust_step_ns(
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

/// One recorded instant as the simulator's [`Sample`]. The struct literal
/// lists every field, so a column added to the simulator fails to compile
/// here until the bindings map it.
macro_rules! sample_at {
    ($col:expr, $i:expr; $($name:ident),* $(,)?) => {
        Sample { $( $name: $col(stringify!($name), $i), )* }
    };
}

/// Writes a recorded run as an MCAP file the way `bsmc run --mcap` does
/// (`bsmc_sim::mcap_export`: the same records, topics and metadata), from the
/// recorded columns. The scenario (with its overrides) gives the reference
/// derivatives and the configuration metadata.
fn write_mcap(
    path: &std::path::Path,
    cols: &HashMap<&'static str, Vec<f64>>,
    metrics: &serde_json::Value,
    scenario: &Scenario,
    preset: Preset,
    t_end: Option<f64>,
) -> Result<(), Error> {
    use bsmc_log::{LogOptions, LogSink, Logger};
    use bsmc_sim::mcap_export::{log_sample, run_info};

    let log_err = |e: bsmc_log::LogError| Error::Runtime(format!("to_mcap: {e}"));
    let col = |name: &str, i: usize| -> f64 {
        cols.get(name)
            .and_then(|c| c.get(i))
            .copied()
            .unwrap_or(f64::NAN)
    };
    let n = cols.get("t").map_or(0, Vec::len);
    let opts = RunOptions {
        t_end,
        record: false,
    };
    let info = run_info(scenario, preset, opts)?;
    let mut log = Logger::create(path, LogOptions::new()).map_err(log_err)?;
    log.write_run_info(&info).map_err(log_err)?;
    for i in 0..n {
        let sample = sample_at!(col, i;
            t, y, y_d, e, q, v, z, voltage, v_d, v_unsat, d_v, v_dist, friction, friction_hat,
            x1_hat, x2_hat, w2, s, theta2_norm, mr, ml, dmr, dml, sigma0, sigma3, sigma4, alpha,
            z_hat, term_backstepping, term_sliding_mode, term_fwnn, term_friction, term_deadzone,
            saturated, fault,
        );
        log_sample(&mut log, scenario, &sample).map_err(log_err)?;
    }
    log.write_summary_value(metrics).map_err(log_err)?;
    log.close().map_err(log_err)
}

/// Private: `Run.to_mcap`. Writes `columns` (a recorded run of `preset` on
/// `scenario` with `overrides`) and `metrics_json` to `path`, GIL released.
#[pyfunction]
#[pyo3(signature = (path, columns, metrics_json, scenario, preset, t_end = None, overrides = None))]
#[allow(clippy::too_many_arguments)]
fn _write_mcap(
    py: Python<'_>,
    path: PathBuf,
    columns: &Bound<'_, PyDict>,
    metrics_json: String,
    scenario: PathBuf,
    preset: String,
    t_end: Option<f64>,
    overrides: Option<&Bound<'_, PyAny>>,
) -> PyResult<()> {
    guard(|| {
        let sets = override_pairs(overrides)?;
        let mut cols = HashMap::new();
        let mut n = None;
        for name in Recording::COLUMNS {
            let obj = columns
                .get_item(name)?
                .ok_or_else(|| PyValueError::new_err(format!("columns: missing {name:?}")))?;
            let v = real_vector(py, name, &obj)?;
            if *n.get_or_insert(v.len()) != v.len() {
                return Err(PyValueError::new_err("columns: not all of the same length"));
            }
            cols.insert(*name, v);
        }
        let metrics: serde_json::Value = serde_json::from_str(&metrics_json)
            .map_err(|e| PyValueError::new_err(format!("metrics: {e}")))?;
        py.detach(|| {
            no_panic(|| {
                let preset = parse_preset(&preset, "preset")?;
                let s = load_scenario(&scenario, &sets)?;
                write_mcap(&path, &cols, &metrics, &s, preset, t_end)
            })
        })
        .map_err(|e| e.into_pyerr(py))
    })
}

/// The shipped scenario names (pass them, or a path to a TOML file, wherever
/// a scenario is asked for).
#[pyfunction]
fn scenarios() -> Vec<&'static str> {
    Scenario::shipped_names().collect()
}

/// A one-line description of a shipped scenario or scenario file.
///
/// Raises:
///     ConfigError: an unknown scenario or a bad file.
#[pyfunction]
fn describe(scenario: PathBuf) -> PyResult<String> {
    guard(|| Ok(no_panic(|| Ok(load_scenario(&scenario, &[])?.description))?))
}

/// The extension module `bsmc._bsmc`; import `bsmc` instead.
#[pymodule]
mod _bsmc {
    use super::*;

    #[pymodule_export]
    use super::{
        _analyze, _compare, _rust_step_ns, _simulate, _sweep, _test_panic, _write_mcap, describe,
        scenarios, PyController, PyPlant, PyStepOutput,
    };

    #[pymodule_init]
    fn init(m: &Bound<'_, PyModule>) -> PyResult<()> {
        let py = m.py();
        m.add("__version__", env!("CARGO_PKG_VERSION"))?;
        m.add("COLUMNS", PyTuple::new(py, Recording::COLUMNS)?)?;
        m.add("STEP_FIELDS", PyTuple::new(py, STEP_FIELDS)?)?;
        Ok(())
    }
}
