//! `Run.to_mcap`: a recorded run written as an MCAP file, the way
//! `bsmc run --mcap` writes one.

use std::collections::HashMap;
use std::path::PathBuf;

use bsmc_sim::{Extra, LoopLaw, Recording, RunOptions, Sample, Scenario};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{load_scenario, override_pairs, parse_law, real_vector};
use crate::errors::{guard, no_panic, Error};

/// One recorded instant as the simulator's [`Sample`]. The struct literal
/// lists every field, so a column added to the simulator fails to compile
/// here until the bindings map it.
macro_rules! sample_at {
    ($col:expr, $i:expr, $extra:expr; $($name:ident),* $(,)?) => {
        Sample { $( $name: $col(stringify!($name), $i), )* extra: $extra }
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
    law: LoopLaw,
    t_end: Option<f64>,
    options: bsmc_log::LogOptions,
) -> Result<(), Error> {
    use bsmc_log::{LogSink, Logger};
    use bsmc_sim::{log_sample, run_info};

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
    let info = run_info(scenario, law, opts)?;
    // chunks closed by size only (no timed flush): identical runs give identical files
    // a simulated run: no sync to disk on finish (it can be made again)
    let options = options
        .flush_interval(std::time::Duration::MAX)
        .sync_on_finish(false);
    let mut log = Logger::create(path, options).map_err(log_err)?;
    log.write_run_info(&info).map_err(log_err)?;
    // the order-n columns of the scenario's plant (none for the link)
    let names = scenario.order_n_columns();
    for i in 0..n {
        let mut extra = Extra {
            names,
            ..Extra::default()
        };
        for (v, name) in extra.values.iter_mut().zip(names) {
            *v = col(name, i);
        }
        let sample = sample_at!(col, i, extra;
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
#[pyo3(
    signature = (path, columns, metrics_json, scenario, preset, t_end = None, overrides = None, start_secs = None, encoding = "protobuf".to_string()),
    text_signature = "(path, columns, metrics_json, scenario, preset, t_end=None, overrides=None, start_secs=None, encoding='protobuf')"
)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn _write_mcap(
    py: Python<'_>,
    path: PathBuf,
    columns: &Bound<'_, PyDict>,
    metrics_json: String,
    scenario: PathBuf,
    preset: String,
    t_end: Option<f64>,
    overrides: Option<&Bound<'_, PyAny>>,
    start_secs: Option<f64>,
    encoding: String,
) -> PyResult<()> {
    guard(|| {
        let sets = override_pairs(overrides)?;
        let encoding: bsmc_log::Encoding = encoding
            .parse()
            .map_err(|e: bsmc_log::LogError| PyValueError::new_err(format!("encoding: {e}")))?;
        let start = match start_secs {
            None => bsmc_log::LogStart::WallClock,
            Some(secs) if secs.is_finite() && (0.0..1.8e10).contains(&secs) => {
                bsmc_log::LogStart::UnixNs((secs * 1e9).round() as u64)
            }
            Some(secs) => {
                return Err(PyValueError::new_err(format!(
                    "start_secs: {secs} is not a UNIX time in seconds in [0, 1.8e10)"
                )))
            }
        };
        let s = py
            .detach(|| no_panic(|| load_scenario(&scenario, &sets)))
            .map_err(|e| e.into_pyerr(py))?;
        let mut cols = HashMap::new();
        let mut n = None;
        // every shared column, and an order-n run's own (the log records them)
        for name in Recording::COLUMNS
            .iter()
            .chain(bsmc_sim::order_n_columns(s.plant.kind))
        {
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
                let law = parse_law(&preset, "preset")?;
                let options = bsmc_log::LogOptions::new().encoding(encoding).start(start);
                write_mcap(&path, &cols, &metrics, &s, law, t_end, options)
            })
        })
        .map_err(|e| e.into_pyerr(py))
    })
}
