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

mod baseline;
mod controller;
mod convert;
mod ctl;
mod errors;
mod identify;
mod mcap;
mod plant;
mod runs;
mod scenarios;
mod step_output;
mod tune;

use pyo3::prelude::*;

/// The extension module `bsmc._bsmc`; import `bsmc` instead.
#[pymodule]
mod _bsmc {
    use bsmc_sim::Recording;
    use pyo3::prelude::*;
    use pyo3::types::PyTuple;

    use crate::step_output::STEP_FIELDS;

    #[pymodule_export]
    use crate::{
        baseline::{PyLadrc, PyPid},
        controller::{_controller_from_pickle, PyController},
        errors::_test_panic,
        identify::{_identify, PyIdentification},
        mcap::_write_mcap,
        plant::PyPlant,
        runs::{_analyze, _compare, _rust_step_ns, _simulate, _sweep},
        scenarios::{describe, scenarios},
        step_output::PyStepOutput,
        tune::{_tune_evaluate, PyTuner},
    };

    #[pymodule_init]
    fn init(m: &Bound<'_, PyModule>) -> PyResult<()> {
        let py = m.py();
        m.add("__version__", env!("CARGO_PKG_VERSION"))?;
        m.add("COLUMNS", PyTuple::new(py, Recording::COLUMNS)?)?;
        // every order-n column any plant records (each plant records its own subset)
        let order_n = bsmc_sim::all_order_n_columns();
        m.add("ORDER_N_COLUMNS", PyTuple::new(py, order_n)?)?;
        m.add("STEP_FIELDS", PyTuple::new(py, STEP_FIELDS)?)?;
        m.add("PERIOD_TOLERANCE", bsmc_core::PERIOD_TOLERANCE)?;
        Ok(())
    }
}
