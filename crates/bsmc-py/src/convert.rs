//! Argument conversion: override values as TOML literals, the `overrides`
//! mapping, scenario loading, preset names and array-likes to vectors.

use std::str::FromStr;
use std::sync::atomic::{AtomicBool, Ordering};

use bsmc_core::Preset;
use bsmc_sim::{LoopLaw, Scenario};
use numpy::{PyArray1, PyArrayDescrMethods, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyImportError, PyOverflowError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{IntoPyDict, PyBool, PyFloat, PyInt, PyMapping, PyString};

use crate::errors::Error;

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .qualname()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into())
}

/// A TOML literal that parses back to exactly `x` (shortest round trip).
fn toml_float(x: f64) -> String {
    if x.is_nan() {
        "nan".into()
    } else if x.is_infinite() {
        if x > 0.0 { "inf" } else { "-inf" }.into()
    } else {
        format!("{x:?}")
    }
}

/// One override value as the `VALUE` of the CLI's `--set KEY=VALUE`.
/// An exception raised by the value itself (its `__index__`, `__float__` or
/// `__bool__`: a `KeyboardInterrupt`, a `MemoryError`, ...) propagates
/// unchanged; only "not a number" becomes the `TypeError` below.
fn override_value(key: &str, v: &Bound<'_, PyAny>) -> PyResult<String> {
    let py = v.py();
    let int_literal = |v: &Bound<'_, PyAny>| -> PyResult<String> {
        v.extract::<i64>().map(|i| i.to_string()).map_err(|e| {
            if e.is_instance_of::<PyOverflowError>(py) {
                Error::config(
                    key,
                    format!("overrides[{key:?}]: integer out of range (use a float)"),
                )
                .into()
            } else {
                e
            }
        })
    };
    if v.is_instance_of::<PyBool>() {
        return Ok(if v.is_truthy()? { "true" } else { "false" }.into());
    }
    if v.is_instance_of::<PyInt>() {
        return int_literal(v);
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml_float(v.extract::<f64>()?));
    }
    if v.is_instance_of::<PyString>() {
        // parsed like the CLI's value: a TOML literal, or else a bare word
        return v.extract::<String>();
    }
    let ty = v.get_type();
    let module: String = ty
        .getattr("__module__")
        .and_then(|m| m.extract())
        .unwrap_or_default();
    let name = type_name(v);
    if module == "numpy" && (name == "bool" || name == "bool_") {
        return Ok(if v.is_truthy()? { "true" } else { "false" }.into());
    }
    // a TypeError from the conversion means "not this kind of number": try
    // the next kind; anything else the object raised is its own error
    if v.hasattr("__index__")? {
        match int_literal(v) {
            Ok(s) => return Ok(s),
            Err(e) if !e.is_instance_of::<PyTypeError>(py) => return Err(e),
            Err(_) => {}
        }
    }
    if v.hasattr("__float__")? {
        match v.extract::<f64>() {
            Ok(x) => return Ok(toml_float(x)),
            Err(e) if !e.is_instance_of::<PyTypeError>(py) => return Err(e),
            Err(_) => {}
        }
    }
    Err(PyTypeError::new_err(format!(
        "overrides[{key:?}]: expected bool, int, float or str, got {name}"
    )))
}

/// `overrides` (a mapping of dotted keys to values, or `None`) as
/// `(key, value)` pairs for [`Scenario::set`], in the mapping's order.
pub(crate) fn override_pairs(
    overrides: Option<&Bound<'_, PyAny>>,
) -> PyResult<Vec<(String, String)>> {
    let Some(obj) = overrides.filter(|o| !o.is_none()) else {
        return Ok(Vec::new());
    };
    let mapping = obj.cast::<PyMapping>().map_err(|_| {
        PyTypeError::new_err(format!(
            "overrides must be a mapping of dotted keys to values (like {{\"gains.c1\": 30.0}}), got {}",
            type_name(obj)
        ))
    })?;
    let mut out = Vec::new();
    for item in mapping.items()?.iter() {
        let (k, v): (Bound<'_, PyAny>, Bound<'_, PyAny>) = item.extract()?;
        let key: String = k.extract().map_err(|_| {
            PyTypeError::new_err(format!(
                "override keys must be str (dotted keys like \"gains.c1\"), got {}",
                type_name(&k)
            ))
        })?;
        let value = override_value(&key, &v)?;
        out.push((key, value));
    }
    Ok(out)
}

pub(crate) fn path_str(p: &std::path::Path) -> Result<&str, Error> {
    p.to_str()
        .ok_or_else(|| Error::config("scenario", format!("{}: not valid UTF-8", p.display())))
}

/// A shipped scenario or TOML file, with the overrides applied in order.
pub(crate) fn load_scenario(
    name_or_path: &std::path::Path,
    sets: &[(String, String)],
) -> Result<Scenario, Error> {
    load_scenario_at(name_or_path, None, sets)
}

/// [`load_scenario`] at an operating point: `q0_rad` (if given) replaces the
/// scenario's `q0_rad` before the overrides are applied; `None` keeps the
/// scenario's own. A bad `q0_rad` is a config error naming the key "q0_rad".
pub(crate) fn load_scenario_at(
    name_or_path: &std::path::Path,
    q0_rad: Option<f64>,
    sets: &[(String, String)],
) -> Result<Scenario, Error> {
    let mut s = Scenario::load(path_str(name_or_path)?)?;
    if let Some(q0) = q0_rad {
        if !q0.is_finite() {
            return Err(Error::config(
                "q0_rad",
                format!("q0_rad must be a finite number (rad), got {q0}"),
            ));
        }
        s.q0_rad = q0;
        s.validate().map_err(|e| match Error::from(e) {
            Error::Config { message, .. } => Error::config("q0_rad", message),
            other => other,
        })?;
    }
    // all at once: keys that depend on each other may come in any order
    s.set_all(sets)?;
    Ok(s)
}

/// One of the paper's presets (what `bsmc.Controller` and the step
/// timing take); a baseline's name is told where it does run.
pub(crate) fn parse_preset(name: &str, key: &str) -> Result<Preset, Error> {
    Preset::from_str(name.trim()).map_err(|e| {
        if bsmc_sim::Baseline::from_str(name.trim()).is_ok() {
            Error::config(
                key,
                format!(
                    "{key} {name:?} is a baseline: here only the paper's presets \
                     (bc, bsc, bsdc, bdfc, bsdfc) are taken; pid and ladrc run in \
                     simulate, compare, sweep, analyze and tune"
                ),
            )
        } else {
            Error::config(key, format!("{key} {name:?}: {e}"))
        }
    })
}

/// A preset or a baseline (`pid`, `ladrc`): what `simulate`, `compare` and
/// `sweep` run.
pub(crate) fn parse_law(name: &str, key: &str) -> Result<LoopLaw, Error> {
    LoopLaw::from_str(name.trim()).map_err(|e| Error::config(key, format!("{key} {name:?}: {e}")))
}

/// Converts an array-like of real numbers to a 1-D float64 vector: `TypeError`
/// for anything that is not real numbers, `ValueError` for another shape.
pub(crate) fn real_vector(
    py: Python<'_>,
    name: &str,
    obj: &Bound<'_, PyAny>,
) -> PyResult<Vec<f64>> {
    static AS_ARRAY: PyOnceLock<Py<PyAny>> = PyOnceLock::new();
    let as_array = AS_ARRAY
        .get_or_try_init(py, || {
            py.import("numpy")?.getattr("asarray").map(Bound::unbind)
        })?
        .bind(py);
    if obj.is_instance_of::<PyString>() {
        return Err(PyTypeError::new_err(format!(
            "{name} must be a 1-D array of real numbers, got str"
        )));
    }
    numpy_ready(py)?;
    let arr = as_array.call1((obj,)).map_err(|e| {
        if e.is_instance_of::<PyValueError>(py) {
            // numpy's word for a ragged nesting: a shape error
            PyValueError::new_err(format!("{name}: {}", e.value(py)))
        } else if e.is_instance_of::<PyTypeError>(py) {
            PyTypeError::new_err(format!(
                "{name} must be a 1-D array of real numbers, got {}",
                type_name(obj)
            ))
        } else {
            // raised by the object itself (KeyboardInterrupt, MemoryError, ...)
            e
        }
    })?;
    let arr = arr
        .cast_into::<numpy::PyUntypedArray>()
        .map_err(|_| PyTypeError::new_err(format!("{name} must be a 1-D array of real numbers")))?;
    let kind = arr.dtype().kind();
    if !matches!(kind, b'b' | b'i' | b'u' | b'f') {
        return Err(PyTypeError::new_err(format!(
            "{name} must be a 1-D array of real numbers, got dtype {}",
            arr.dtype()
        )));
    }
    if arr.ndim() != 1 {
        return Err(PyValueError::new_err(format!(
            "{name} must be 1-D, got shape {:?}",
            arr.shape()
        )));
    }
    let arr = as_array
        .call((arr,), Some(&[("dtype", "float64")].into_py_dict(py)?))?
        .cast_into::<PyArray1<f64>>()?;
    let ro = arr.readonly();
    Ok(ro.as_array().iter().copied().collect())
}

static NUMPY_READY: AtomicBool = AtomicBool::new(false);

/// Loads the numpy C API that the `numpy` crate uses, once, before its first
/// use. The crate loads it lazily and panics if that fails; loading runs
/// Python code (`numpy.lib.NumpyVersion`), so a Ctrl-C landing then would
/// become a panic and the interrupt would be lost. Loaded here on a helper
/// thread instead, where Python runs no signal handlers: a signal stays
/// pending and is raised in this thread as `KeyboardInterrupt` afterwards.
/// A genuine failure (numpy missing or broken) is an `ImportError`.
pub(crate) fn numpy_ready(py: Python<'_>) -> PyResult<()> {
    if NUMPY_READY.load(Ordering::Acquire) {
        return Ok(());
    }
    let loaded: Result<(), String> = py.detach(|| {
        std::thread::spawn(|| {
            Python::attach(|py| {
                std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    let a = PyArray1::<f64>::zeros(py, 0usize, false);
                    drop(a.readonly());
                }))
                .map_err(crate::errors::panic_message)
            })
        })
        .join()
        .unwrap_or_else(|p| Err(crate::errors::panic_message(p)))
    });
    match loaded {
        Ok(()) => {
            NUMPY_READY.store(true, Ordering::Release);
            Ok(())
        }
        Err(m) => Err(PyImportError::new_err(format!(
            "bsmc needs numpy's C API: {m}"
        ))),
    }
}
