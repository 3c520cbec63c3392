//! The internal [`Error`], its conversion to the `bsmc` Python exceptions,
//! panic catching, deprecation warnings, and the `_test_panic` hook that
//! shows the catching works.

use std::any::Any;
use std::ffi::CString;
use std::panic::{catch_unwind, AssertUnwindSafe};

use bsmc_sim::SimError;
use pyo3::exceptions::{PyDeprecationWarning, PyMemoryError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyType;
use rayon::prelude::*;

/// An error before it becomes a Python exception. `Send`, so it can leave a
/// section that runs without the GIL.
#[derive(Debug)]
pub(crate) enum Error {
    /// Bad configuration -> `bsmc.ConfigError(message, key)`.
    Config {
        key: Option<String>,
        message: String,
    },
    /// A failure at run time -> `bsmc.BsmcError`.
    Runtime(String),
    /// A refused allocation -> `MemoryError`.
    Memory(String),
    /// The run was cancelled (an interrupt or another run's failure); never
    /// shown: the caller raises the reason instead.
    Cancelled,
    /// A bug: a Rust panic -> `bsmc.BsmcError` (never `PanicException`).
    Internal(String),
}

impl Error {
    pub(crate) fn config(key: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Config {
            key: Some(key.into()),
            message: message.into(),
        }
    }

    /// Prefixes the message (used to say which run of a batch failed).
    pub(crate) fn context(self, prefix: &str) -> Self {
        match self {
            Error::Config { key, message } => Error::Config {
                key,
                message: format!("{prefix}: {message}"),
            },
            Error::Runtime(m) => Error::Runtime(format!("{prefix}: {m}")),
            Error::Memory(m) => Error::Memory(format!("{prefix}: {m}")),
            Error::Cancelled => Error::Cancelled,
            Error::Internal(m) => Error::Internal(format!("{prefix}: {m}")),
        }
    }

    pub(crate) fn into_pyerr(self, py: Python<'_>) -> PyErr {
        match self {
            Error::Config { key, message } => config_error(py, message, key),
            Error::Runtime(m) => bsmc_error(py, m),
            Error::Memory(m) => PyMemoryError::new_err(m),
            Error::Cancelled => bsmc_error(py, "cancelled".into()),
            Error::Internal(m) => bsmc_error(
                py,
                format!("internal error (a bug in bsmc, please report it): {m}"),
            ),
        }
    }
}

impl From<SimError> for Error {
    fn from(e: SimError) -> Self {
        let key = match &e {
            SimError::Config { .. } | SimError::Controller(_) => e.key().map(str::to_string),
            SimError::BadSet { key, message } => {
                // The core's message says `--set KEY`; in Python it is an override.
                return Error::Config {
                    key: Some(key.clone()),
                    message: format!("overrides[{key:?}]: {message}"),
                };
            }
            SimError::OutOfMemory { .. } => return Error::Memory(e.to_string()),
            SimError::UnknownScenario { .. } | SimError::Io { .. } => Some("scenario".into()),
            _ => None,
        };
        Error::Config {
            key,
            message: e.to_string(),
        }
    }
}

/// A core error names the Rust field; Python users wrote the scenario key.
impl From<bsmc_core::ConfigError> for Error {
    fn from(e: bsmc_core::ConfigError) -> Self {
        // the simulator's message: the scenario key, or for a derived value
        // the keys it comes from (`bsmc_sim::derived_from`)
        SimError::Controller(e).into()
    }
}

impl From<Error> for PyErr {
    fn from(e: Error) -> Self {
        Python::attach(|py| e.into_pyerr(py))
    }
}

static CONFIG_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();
static BSMC_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();

/// `bsmc.ConfigError(message, key)`; a plain `ValueError` if the package is
/// not importable (the extension loaded on its own).
fn config_error(py: Python<'_>, message: String, key: Option<String>) -> PyErr {
    match CONFIG_ERROR
        .import(py, "bsmc._errors", "ConfigError")
        .and_then(|t| t.call1((message.clone(), key)))
    {
        Ok(instance) => PyErr::from_value(instance),
        Err(_) => PyValueError::new_err(message),
    }
}

/// `bsmc.BsmcError(message)`; a plain `RuntimeError` without the package.
fn bsmc_error(py: Python<'_>, message: String) -> PyErr {
    match BSMC_ERROR
        .import(py, "bsmc._errors", "BsmcError")
        .and_then(|t| t.call1((message.clone(),)))
    {
        Ok(instance) => PyErr::from_value(instance),
        Err(_) => PyRuntimeError::new_err(message),
    }
}

/// Warns that the attribute or keyword `old` of `owner` is deprecated in
/// favour of `new` (a `DeprecationWarning` attributed to the caller's line;
/// an error if warnings are turned into errors).
pub(crate) fn warn_renamed(py: Python<'_>, owner: &str, old: &str, new: &str) -> PyResult<()> {
    let message = format!(
        "{owner}: `{old}` is deprecated and will be removed in the next release; use `{new}`"
    );
    let message = CString::new(message).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    PyErr::warn(
        py,
        py.get_type::<PyDeprecationWarning>().as_any(),
        &message,
        1,
    )
}

pub(crate) fn panic_message(payload: Box<dyn Any + Send>) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "panic".to_string()
    }
}

/// Runs `f`, turning a panic into [`Error::Internal`].
pub(crate) fn no_panic<T>(f: impl FnOnce() -> Result<T, Error>) -> Result<T, Error> {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|p| Err(Error::Internal(panic_message(p))))
}

/// Runs `f` (which holds the GIL), turning a panic into `bsmc.BsmcError`.
pub(crate) fn guard<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    catch_unwind(AssertUnwindSafe(f))
        .unwrap_or_else(|p| Err(Error::Internal(panic_message(p)).into()))
}

/// Private, for the tests: panics inside the bindings (with the GIL held, or
/// on a rayon worker with the GIL released when `parallel`) to show that a
/// panic surfaces as `bsmc.BsmcError`, never as `PanicException`.
#[pyfunction]
#[pyo3(signature = (parallel = false))]
pub(crate) fn _test_panic(py: Python<'_>, parallel: bool) -> PyResult<()> {
    guard(|| {
        if !parallel {
            panic!("a deliberate test panic");
        }
        let results: Vec<Result<(), Error>> = py.detach(|| {
            (0..4)
                .into_par_iter()
                .map(|i| {
                    no_panic(|| {
                        if i == 2 {
                            panic!("a deliberate test panic on a worker");
                        }
                        Ok(())
                    })
                })
                .collect()
        });
        results
            .into_iter()
            .collect::<Result<Vec<()>, _>>()
            .map(drop)
            .map_err(|e| e.into_pyerr(py))
    })
}
