//! `bsmc.scenarios()` and `bsmc.describe()`: the shipped scenarios.

use std::path::PathBuf;

use bsmc_sim::Scenario;
use pyo3::prelude::*;

use crate::convert::load_scenario;
use crate::errors::{guard, no_panic};

/// The shipped scenario names (pass them, or a path to a TOML file, wherever
/// a scenario is asked for).
#[pyfunction]
pub(crate) fn scenarios() -> Vec<&'static str> {
    Scenario::shipped_names().collect()
}

/// A one-line description of a shipped scenario or scenario file.
///
/// Raises:
///     ConfigError: an unknown scenario or a bad file.
#[pyfunction]
pub(crate) fn describe(scenario: PathBuf) -> PyResult<String> {
    guard(|| Ok(no_panic(|| Ok(load_scenario(&scenario, &[])?.description))?))
}
