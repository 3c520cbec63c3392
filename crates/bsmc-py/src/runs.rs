//! The private batch functions under `bsmc.simulate`, `compare`, `sweep` and
//! `analyze` (whole runs without the GIL, batches in parallel), and the
//! step timing for the benches.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Condvar, Mutex};
use std::time::Duration;

use bsmc_core::{Preset, Reference};
use bsmc_sim::{run, run_law_until, LoopLaw, Metrics, Recording, RunOptions, Scenario};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;

use crate::convert::{load_scenario, numpy_ready, override_pairs, parse_law, parse_preset};
use crate::ctl::Controller;
use crate::errors::{guard, no_panic, panic_message, Error};

/// How often a thread waiting for runs checks for signals (Ctrl-C).
const SIGNAL_POLL: Duration = Duration::from_millis(20);

/// Runs `work` on a worker thread (which may fan out to rayon) while the
/// calling thread waits for it without the GIL, waking every
/// [`SIGNAL_POLL`] to run Python's signal handlers (`py.check_signals()`).
/// If a handler raises (Ctrl-C: `KeyboardInterrupt`), `cancel` is set, the
/// work (whose runs look at it after every control step) is waited for, and
/// the handler's exception is returned unchanged.
pub(crate) fn interruptible<T: Send>(
    py: Python<'_>,
    work: impl FnOnce(&AtomicBool) -> Result<T, Error> + Send,
) -> PyResult<T> {
    let cancel = AtomicBool::new(false);
    let slot: (Mutex<Option<Result<T, Error>>>, Condvar) = (Mutex::new(None), Condvar::new());
    let wait = |timeout: Option<Duration>| {
        py.detach(|| {
            let g = slot.0.lock().unwrap_or_else(|e| e.into_inner());
            let mut g = match timeout {
                Some(t) => {
                    slot.1
                        .wait_timeout_while(g, t, |v| v.is_none())
                        .unwrap_or_else(|e| e.into_inner())
                        .0
                }
                None => slot
                    .1
                    .wait_while(g, |v| v.is_none())
                    .unwrap_or_else(|e| e.into_inner()),
            };
            g.take()
        })
    };
    std::thread::scope(|sc| {
        sc.spawn(|| {
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| work(&cancel)))
                .unwrap_or_else(|p| Err(Error::Internal(panic_message(p))));
            *slot.0.lock().unwrap_or_else(|e| e.into_inner()) = Some(r);
            slot.1.notify_all();
        });
        loop {
            if let Some(r) = wait(Some(SIGNAL_POLL)) {
                return r.map_err(|e| e.into_pyerr(py));
            }
            if let Err(interrupt) = py.check_signals() {
                cancel.store(true, Ordering::Relaxed);
                // the runs stop at their next step; their results are dropped
                drop(wait(None));
                return Err(interrupt);
            }
        }
    })
}

/// One closed-loop run, all in Rust (no GIL needed), stopped early (as
/// [`Error::Cancelled`]) once `stop()` is true (asked after every step).
fn run_loaded(
    s: &Scenario,
    law: LoopLaw,
    t_end: Option<f64>,
    record: bool,
    stop: &(dyn Fn() -> bool + Sync),
) -> RunResult {
    no_panic(|| {
        if stop() {
            return Err(Error::Cancelled);
        }
        let (res, stopped) = run_law_until(s, law, RunOptions { t_end, record }, stop)?;
        if stopped {
            return Err(Error::Cancelled);
        }
        Ok((res.metrics, res.recording))
    })
}

/// A run's scenario and preset, loaded and checked against the run's budget
/// (steps, sub-steps, and the recording if `record`) before anything runs.
fn load_run(
    scenario: &std::path::Path,
    preset: &str,
    t_end: Option<f64>,
    sets: &[(String, String)],
    record: bool,
) -> Result<(Scenario, LoopLaw), Error> {
    no_panic(|| {
        let preset = parse_law(preset, "preset")?;
        let s = load_scenario(scenario, sets)?;
        s.budget(t_end, record)?;
        Ok((s, preset))
    })
}

fn metrics_json(m: &Metrics) -> Result<String, Error> {
    serde_json::to_string(m).map_err(|e| Error::Internal(e.to_string()))
}

/// The recording as a dict of numpy arrays, one per column: each column's
/// vector is moved into its array (no copy), so the data exist once.
fn columns_dict(py: Python<'_>, rec: Recording) -> PyResult<Bound<'_, PyDict>> {
    numpy_ready(py)?;
    let d = PyDict::new(py);
    for (name, col) in rec.into_columns() {
        d.set_item(name, PyArray1::from_vec(py, col))?;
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
        let (metrics, rec) = interruptible(py, |cancel| {
            let (s, p) = load_run(&scenario, &preset, t_end, &sets, record)?;
            run_loaded(&s, p, t_end, record, &|| cancel.load(Ordering::Relaxed))
        })?;
        let json = metrics_json(&metrics).map_err(|e| e.into_pyerr(py))?;
        let cols = rec.map(|r| columns_dict(py, r)).transpose()?;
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
        interruptible(py, |cancel| {
            no_panic(|| {
                let s = load_scenario(&scenario, &sets)?;
                s.budget(t_end, false)?;
                let presets: Vec<LoopLaw> = match &presets {
                    Some(list) => list
                        .iter()
                        .map(|p| parse_law(p, "presets"))
                        .collect::<Result<_, _>>()?,
                    None => Preset::ALL.iter().map(|&p| p.into()).collect(),
                };
                let results: Vec<Metrics> = presets
                    .par_iter()
                    .map(|p| {
                        run_loaded(&s, *p, t_end, false, &|| cancel.load(Ordering::Relaxed))
                            .map(|(m, _)| m)
                    })
                    .collect::<Result<_, _>>()?;
                let v = serde_json::json!({ "scenario": s.name, "results": results });
                serde_json::to_string(&v).map_err(|e| Error::Internal(e.to_string()))
            })
        })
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
        // bounded (crates/bsmc-sim/tests/analyze_bounded.rs: the slowest
        // extreme setting 0.14 s), on a worker so that Ctrl-C is seen meanwhile
        interruptible(py, |_| {
            let s = load_scenario(&scenario, &sets)?;
            let json = match parse_law(&preset, "preset")? {
                LoopLaw::Preset(p) => serde_json::to_string(&bsmc_sim::analyze_scenario(&s, p)?),
                LoopLaw::Baseline(b) => serde_json::to_string(&bsmc_sim::analyze_baseline(&s, b)?),
            };
            json.map_err(|e| Error::Internal(e.to_string()))
        })
    })
}

/// One run of a batch: (scenario, preset, t_end, overrides).
type SpecTuple<'py> = (PathBuf, String, Option<f64>, Option<Bound<'py, PyAny>>);

/// Private: many runs in parallel (rayon) with the GIL released. Returns one
/// `(metrics_json, columns_or_None)` per run, in order. Every run is loaded
/// and checked against its budget first: the first bad run (in order) raises,
/// named `runs[i] (scenario ..., preset ...)`, before any runs. A failure while running (a refused
/// allocation) cancels the other runs and raises, naming its index; Ctrl-C
/// cancels them all and raises `KeyboardInterrupt`.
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
        let at = |i: usize| {
            let (s, p, ..) = &specs[i];
            format!(
                "runs[{i}] (scenario {:?}, preset {p:?})",
                s.display().to_string()
            )
        };
        let results = interruptible(py, |cancel| {
            let mut loaded = Vec::with_capacity(specs.len());
            for (i, (s, p, t, sets)) in specs.iter().enumerate() {
                if cancel.load(Ordering::Relaxed) {
                    return Err(Error::Cancelled);
                }
                let (scenario, preset) =
                    load_run(s, p, *t, sets, record).map_err(|e| e.context(&at(i)))?;
                loaded.push((scenario, preset, *t));
            }
            let failed = AtomicBool::new(false);
            let stop = || cancel.load(Ordering::Relaxed) || failed.load(Ordering::Relaxed);
            let results: Vec<RunResult> = loaded
                .par_iter()
                .map(|(s, p, t)| {
                    let r = run_loaded(s, *p, *t, record, &stop);
                    if matches!(&r, Err(e) if !matches!(e, Error::Cancelled)) {
                        failed.store(true, Ordering::Relaxed);
                    }
                    r
                })
                .collect();
            // the first real failure, in order (the runs it cancelled are not failures)
            let mut done = Vec::with_capacity(results.len());
            let mut first_failure = None;
            for (i, r) in results.into_iter().enumerate() {
                match r {
                    Ok(v) => done.push(v),
                    Err(Error::Cancelled) => {}
                    Err(e) => {
                        first_failure.get_or_insert_with(|| e.context(&at(i)));
                    }
                }
            }
            match first_failure {
                Some(e) => Err(e),
                None if cancel.load(Ordering::Relaxed) => Err(Error::Cancelled),
                None => Ok(done),
            }
        })?;
        let mut out = Vec::with_capacity(results.len());
        // run by run: each recording moves into its arrays and is gone
        for (metrics, rec) in results {
            let json = metrics_json(&metrics).map_err(|e| e.into_pyerr(py))?;
            let cols = rec.map(|r| columns_dict(py, r)).transpose()?;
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
