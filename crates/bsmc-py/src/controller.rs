//! `bsmc.Controller`: the backstepping sliding-mode controller, stepped one
//! sample at a time (`step`) or over whole arrays (`step_many`).

use std::path::PathBuf;

use bsmc_core::{BacksteppingSmc, Preset, Reference};
use numpy::PyArray1;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use std::sync::{Mutex, MutexGuard};

use pyo3::sync::MutexExt;

use crate::convert::{load_scenario_at, numpy_ready, override_pairs, parse_preset, real_vector};
use crate::errors::{guard, no_panic, warn_renamed};
use crate::step_output::{PyStepOutput, STEP_FIELDS};

/// The paper's controller: `f64`, 7 fuzzy rules.
pub(crate) type Controller = BacksteppingSmc<f64, 7>;

/// The adaptive output-feedback backstepping sliding-mode controller of
/// Han & Lee (2013), one instance per control loop.
///
/// Args:
///     preset: "bc", "bsc", "bsdc", "bdfc" or "bsdfc" (the proposed controller).
///     scenario: a shipped scenario name (see `bsmc.scenarios()`) or a path to
///         a scenario TOML file; its gains, adaptation rates, controller
///         options, nominal plant, initial estimates and operating point
///         configure the controller (as `bsmc.simulate` configures it).
///     q0_rad: operating point (rad): the FWNN input is x1_hat - q0_rad.
///         None (the default) takes the scenario's `q0_rad`, the point where
///         `bsmc.Plant(scenario)` starts (pi/2 for the vertical scenarios);
///         a number replaces it.
///     overrides: dotted keys as for the CLI's `--set`, applied after
///         `q0_rad` (e.g. {"gains.c1": 30.0}); str values are parsed like
///         `--set` values.
///
/// Deprecated keywords (a DeprecationWarning; removed in the next release):
/// `gains=` for `scenario=`, `q0=` for `q0_rad=`.
///
/// Raises:
///     ConfigError: an unknown preset, scenario or key, or a bad value (the
///         exception's `key` names it).
///     TypeError: an argument of the wrong type.
///
/// Thread safety: a Controller may be shared between threads. Every method
/// holds an internal lock for its whole call, so concurrent calls run one
/// after another, each seeing the state the previous one left (never an
/// exception); a thread waiting for the lock releases the GIL, and
/// `step_many` releases it while it computes. The order of concurrent steps
/// is the threads' order of arrival: one loop per controller is still the
/// way to get a meaningful trajectory.
#[pyclass(name = "Controller", module = "bsmc", frozen)]
#[derive(Debug)]
pub(crate) struct PyController {
    inner: Mutex<Controller>,
    preset: Preset,
    scenario: String,
}

impl PyController {
    /// The controller, locked; waits (without the GIL) for another thread's call.
    fn lock(&self, py: Python<'_>) -> MutexGuard<'_, Controller> {
        // a panic while locked is already reported as BsmcError; the state
        // a step leaves is whole, so the lock stays usable
        self.inner
            .lock_py_attached(py)
            .unwrap_or_else(|e| e.into_inner())
    }
}

/// The default of `Controller(scenario=...)`.
const DEFAULT_SCENARIO: &str = "paper-sim";

/// Applies the deprecated keywords of `Controller(...)` (`gains=`, `q0=`):
/// each warns and stands for its new name; giving both names is a TypeError,
/// and so is any other unknown keyword.
fn deprecated_keywords(
    kwargs: Option<&Bound<'_, PyDict>>,
    scenario: &mut PathBuf,
    q0_rad: &mut Option<f64>,
) -> PyResult<()> {
    let Some(kwargs) = kwargs else {
        return Ok(());
    };
    for (k, v) in kwargs.iter() {
        let key: String = k.extract()?;
        match key.as_str() {
            "gains" => {
                warn_renamed(k.py(), "Controller()", "gains=", "scenario=")?;
                if scenario.as_os_str() != DEFAULT_SCENARIO {
                    return Err(PyTypeError::new_err(
                        "Controller() got both scenario and its deprecated name gains",
                    ));
                }
                *scenario = v.extract()?;
            }
            "q0" => {
                warn_renamed(k.py(), "Controller()", "q0=", "q0_rad=")?;
                if q0_rad.is_some() {
                    return Err(PyTypeError::new_err(
                        "Controller() got both q0_rad and its deprecated name q0",
                    ));
                }
                *q0_rad = Some(v.extract()?);
            }
            other => {
                return Err(PyTypeError::new_err(format!(
                    "Controller() got an unexpected keyword argument '{other}'"
                )))
            }
        }
    }
    Ok(())
}

#[pymethods]
impl PyController {
    #[new]
    #[pyo3(
        signature = (
            preset = "bsdfc".to_string(),
            scenario = PathBuf::from(DEFAULT_SCENARIO),
            *,
            q0_rad = None,
            overrides = None,
            **deprecated
        ),
        text_signature = "(preset='bsdfc', scenario='paper-sim', *, q0_rad=None, overrides=None)"
    )]
    fn new(
        preset: String,
        mut scenario: PathBuf,
        mut q0_rad: Option<f64>,
        overrides: Option<&Bound<'_, PyAny>>,
        deprecated: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        deprecated_keywords(deprecated, &mut scenario, &mut q0_rad)?;
        guard(|| {
            let sets = override_pairs(overrides)?;
            let built = no_panic(|| {
                let preset = parse_preset(&preset, "preset")?;
                let s = load_scenario_at(&scenario, q0_rad, &sets)?;
                let cfg = s.controller_config(preset)?;
                let inner = Controller::new(cfg)?;
                Ok(Self {
                    inner: Mutex::new(inner),
                    preset,
                    scenario: s.name,
                })
            })?;
            Ok(built)
        })
    }

    /// One control step at the current sample.
    ///
    /// Args:
    ///     y: measured angle (rad).
    ///     y_d, y_d_dot, y_d_ddot: reference angle (rad), velocity (rad/s)
    ///         and acceleration (rad/s^2) at this sample (the `y_d` column of
    ///         a run; `Plant.reference_at(t)` returns all three).
    ///
    /// Returns:
    ///     StepOutput; hold its `voltage` for one period `dt_secs`. A NaN or
    ///     infinite input does not raise: the step is rejected (the state is
    ///     left unchanged, `non_finite_input` is set and the last voltage is
    ///     returned) so that a control loop keeps running.
    #[pyo3(signature = (y, y_d, y_d_dot = 0.0, y_d_ddot = 0.0))]
    fn step(
        &self,
        py: Python<'_>,
        y: f64,
        y_d: f64,
        y_d_dot: f64,
        y_d_ddot: f64,
    ) -> PyResult<PyStepOutput> {
        let r = Reference {
            y_d,
            y_d_dot,
            y_d_ddot,
        };
        let mut ctl = self.lock(py);
        guard(|| Ok(PyStepOutput::from(ctl.step(y, r))))
    }

    /// Steps through whole arrays at once (open loop: for replaying logged
    /// measurements; a closed loop needs `step` or `bsmc.simulate`).
    ///
    /// Args: 1-D array-likes of equal length, as the arguments of `step`
    /// (`y_d_dot`, `y_d_ddot` default to zeros).
    ///
    /// Returns:
    ///     dict of 1-D numpy arrays, one per `StepOutput` field (flags as bool).
    ///
    /// Raises:
    ///     TypeError: not arrays of real numbers. ValueError: not 1-D or of
    ///     different lengths.
    #[pyo3(signature = (y, y_d, y_d_dot = None, y_d_ddot = None))]
    fn step_many<'py>(
        &self,
        py: Python<'py>,
        y: &Bound<'py, PyAny>,
        y_d: &Bound<'py, PyAny>,
        y_d_dot: Option<&Bound<'py, PyAny>>,
        y_d_ddot: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let y = real_vector(py, "y", y)?;
        let n = y.len();
        let opt = |name: &str, o: Option<&Bound<'py, PyAny>>| -> PyResult<Vec<f64>> {
            match o.filter(|o| !o.is_none()) {
                Some(o) => real_vector(py, name, o),
                None => Ok(vec![0.0; n]),
            }
        };
        let y_d = real_vector(py, "y_d", y_d)?;
        let y_d_dot = opt("y_d_dot", y_d_dot)?;
        let y_d_ddot = opt("y_d_ddot", y_d_ddot)?;
        for (name, v) in [
            ("y_d", &y_d),
            ("y_d_dot", &y_d_dot),
            ("y_d_ddot", &y_d_ddot),
        ] {
            if v.len() != n {
                return Err(PyValueError::new_err(format!(
                    "{name} has length {}, y has length {n}",
                    v.len()
                )));
            }
        }
        let mut guard_ = self.lock(py);
        let ctl: &mut Controller = &mut guard_;
        let cols = py.detach(|| {
            no_panic(|| {
                let mut cols: Vec<Vec<f64>> = (0..STEP_FIELDS.len())
                    .map(|_| Vec::with_capacity(n))
                    .collect();
                for i in 0..n {
                    let r = Reference {
                        y_d: y_d[i],
                        y_d_dot: y_d_dot[i],
                        y_d_ddot: y_d_ddot[i],
                    };
                    let out = PyStepOutput::from(ctl.step(y[i], r));
                    for (c, v) in cols.iter_mut().zip(out.values()) {
                        c.push(v);
                    }
                }
                Ok(cols)
            })
        });
        drop(guard_);
        let cols = cols.map_err(|e| e.into_pyerr(py))?;
        numpy_ready(py)?;
        let d = PyDict::new(py);
        for (name, col) in STEP_FIELDS.iter().zip(cols) {
            let arr = PyArray1::from_vec(py, col);
            if matches!(
                *name,
                "saturated" | "non_finite_input" | "numerical" | "rejected"
            ) {
                d.set_item(name, arr.call_method1("astype", ("bool",))?)?;
            } else {
                d.set_item(name, arr)?;
            }
        }
        Ok(d)
    }

    /// Back to the initial estimates; the next step sets x1_hat = y.
    fn reset(&self, py: Python<'_>) {
        self.lock(py).reset();
    }

    /// The current estimates: observer states, FWNN weight norms, deadzone
    /// and friction parameter estimates (names as in `bsmc.COLUMNS`, plus
    /// `theta1_norm`).
    #[getter]
    fn estimates<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let e = self.lock(py).estimates();
        let d = PyDict::new(py);
        for (k, v) in [
            ("x1_hat", e.x1_hat),
            ("x2_hat", e.x2_hat),
            ("theta1_norm", e.theta1_norm),
            ("theta2_norm", e.theta2_norm),
            ("mr", e.deadzone.mr),
            ("ml", e.deadzone.ml),
            ("dmr", e.deadzone.dmr),
            ("dml", e.deadzone.dml),
            ("sigma0", e.friction.sigma0),
            ("sigma3", e.friction.sigma3),
            ("sigma4", e.friction.sigma4),
            ("alpha", e.friction.alpha),
            ("z_hat", e.friction.z),
        ] {
            d.set_item(k, v)?;
        }
        Ok(d)
    }

    /// The preset name ("bsdfc", ...).
    #[getter]
    fn preset(&self) -> &'static str {
        self.preset.name()
    }

    /// Name of the scenario that configured the controller.
    #[getter]
    fn scenario(&self) -> &str {
        &self.scenario
    }

    /// Sample period T (s): call `step` once per period.
    #[getter]
    fn dt_secs(&self, py: Python<'_>) -> f64 {
        self.lock(py).config().dt_secs
    }

    /// Voltage limit V_max (V).
    #[getter]
    fn v_max_volts(&self, py: Python<'_>) -> f64 {
        self.lock(py).config().v_max_volts
    }

    /// Operating point q0 (rad): the scenario's `q0_rad` unless replaced.
    #[getter]
    fn q0_rad(&self, py: Python<'_>) -> f64 {
        self.lock(py).config().nominal.q0_rad
    }

    /// Deprecated name of `dt_secs`.
    #[getter]
    fn dt(&self, py: Python<'_>) -> PyResult<f64> {
        warn_renamed(py, "Controller", "dt", "dt_secs")?;
        Ok(self.dt_secs(py))
    }

    /// Deprecated name of `v_max_volts`.
    #[getter]
    fn v_max(&self, py: Python<'_>) -> PyResult<f64> {
        warn_renamed(py, "Controller", "v_max", "v_max_volts")?;
        Ok(self.v_max_volts(py))
    }

    /// Deprecated name of `q0_rad`.
    #[getter]
    fn q0(&self, py: Python<'_>) -> PyResult<f64> {
        warn_renamed(py, "Controller", "q0", "q0_rad")?;
        Ok(self.q0_rad(py))
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "Controller(preset={:?}, scenario={:?}, q0_rad={:?})",
            self.preset.name(),
            self.scenario,
            self.q0_rad(py)
        )
    }
}
