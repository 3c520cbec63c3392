//! `bsmc.Controller`: the backstepping sliding-mode controller, stepped one
//! sample at a time (`step`) or over whole arrays (`step_many`).

use std::path::PathBuf;

use bsmc_core::{BacksteppingSmc, Preset, Reference};
use bsmc_sim::Scenario;
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{override_pairs, parse_preset, path_str, real_vector};
use crate::errors::{guard, no_panic, Error};
use crate::step_output::{PyStepOutput, STEP_FIELDS};

/// The paper's controller: `f64`, 7 fuzzy rules.
pub(crate) type Controller = BacksteppingSmc<f64, 7>;

/// The adaptive output-feedback backstepping sliding-mode controller of
/// Han & Lee (2013), one instance per control loop.
///
/// Args:
///     preset: "bc", "bsc", "bsdc", "bdfc" or "bsdfc" (the proposed controller).
///     gains: a shipped scenario name (see `bsmc.scenarios()`) or a path to a
///         scenario TOML file; its gains, adaptation rates, controller options,
///         nominal plant and initial estimates configure the controller.
///     q0: operating point (rad): the FWNN input is x1_hat - q0. Replaces the
///         scenario's `q0_rad` (pass the plant's operating point, e.g. pi/2
///         for the vertical scenarios).
///     overrides: dotted keys as for the CLI's `--set`, applied after `q0`
///         (e.g. {"gains.c1": 30.0}); str values are parsed like `--set` values.
///
/// Raises:
///     ConfigError: an unknown preset, scenario or key, or a bad value (the
///         exception's `key` names it).
///     TypeError: an argument of the wrong type.
#[pyclass(name = "Controller", module = "bsmc")]
#[derive(Debug)]
pub(crate) struct PyController {
    inner: Controller,
    preset: Preset,
    scenario: String,
}

#[pymethods]
impl PyController {
    #[new]
    #[pyo3(
        signature = (preset = "bsdfc".to_string(), gains = PathBuf::from("paper-sim"), *, q0 = 0.0, overrides = None),
        text_signature = "(preset='bsdfc', gains='paper-sim', *, q0=0.0, overrides=None)"
    )]
    fn new(
        preset: String,
        gains: PathBuf,
        q0: f64,
        overrides: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        guard(|| {
            let sets = override_pairs(overrides)?;
            let built = no_panic(|| {
                let preset = parse_preset(&preset, "preset")?;
                let mut s = Scenario::load(path_str(&gains)?)?;
                if !q0.is_finite() {
                    return Err(Error::config(
                        "q0",
                        format!("q0 must be a finite number (rad), got {q0}"),
                    ));
                }
                s.q0_rad = q0;
                s.validate().map_err(|e| match Error::from(e) {
                    Error::Config { message, .. } => Error::config("q0", message),
                    other => other,
                })?;
                for (k, v) in &sets {
                    s.set(k, v)?;
                }
                let cfg = s.controller_config(preset)?;
                let inner = Controller::new(cfg)?;
                Ok(Self {
                    inner,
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
    ///     yd, yd_dot, yd_ddot: reference angle (rad), velocity (rad/s) and
    ///         acceleration (rad/s^2) at this sample.
    ///
    /// Returns:
    ///     StepOutput; hold its `voltage` for one period `dt`. A NaN or
    ///     infinite input does not raise: the step is rejected (the state is
    ///     left unchanged, `non_finite_input` is set and the last voltage is
    ///     returned) so that a control loop keeps running.
    #[pyo3(signature = (y, yd, yd_dot = 0.0, yd_ddot = 0.0))]
    fn step(&mut self, y: f64, yd: f64, yd_dot: f64, yd_ddot: f64) -> PyResult<PyStepOutput> {
        let r = Reference {
            y_d: yd,
            y_d_dot: yd_dot,
            y_d_ddot: yd_ddot,
        };
        let ctl = &mut self.inner;
        guard(|| Ok(PyStepOutput::from(ctl.step(y, r))))
    }

    /// Steps through whole arrays at once (open loop: for replaying logged
    /// measurements; a closed loop needs `step` or `bsmc.simulate`).
    ///
    /// Args: 1-D array-likes of equal length (`yd_dot`, `yd_ddot` default to
    /// zeros).
    ///
    /// Returns:
    ///     dict of 1-D numpy arrays, one per `StepOutput` field (flags as bool).
    ///
    /// Raises:
    ///     TypeError: not arrays of real numbers. ValueError: not 1-D or of
    ///     different lengths.
    #[pyo3(signature = (y, yd, yd_dot = None, yd_ddot = None))]
    fn step_many<'py>(
        &mut self,
        py: Python<'py>,
        y: &Bound<'py, PyAny>,
        yd: &Bound<'py, PyAny>,
        yd_dot: Option<&Bound<'py, PyAny>>,
        yd_ddot: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let y = real_vector(py, "y", y)?;
        let n = y.len();
        let opt = |name: &str, o: Option<&Bound<'py, PyAny>>| -> PyResult<Vec<f64>> {
            match o.filter(|o| !o.is_none()) {
                Some(o) => real_vector(py, name, o),
                None => Ok(vec![0.0; n]),
            }
        };
        let yd = real_vector(py, "yd", yd)?;
        let yd_dot = opt("yd_dot", yd_dot)?;
        let yd_ddot = opt("yd_ddot", yd_ddot)?;
        for (name, v) in [("yd", &yd), ("yd_dot", &yd_dot), ("yd_ddot", &yd_ddot)] {
            if v.len() != n {
                return Err(PyValueError::new_err(format!(
                    "{name} has length {}, y has length {n}",
                    v.len()
                )));
            }
        }
        let ctl = &mut self.inner;
        let cols = guard(|| {
            let mut cols: Vec<Vec<f64>> = (0..STEP_FIELDS.len())
                .map(|_| Vec::with_capacity(n))
                .collect();
            for i in 0..n {
                let r = Reference {
                    y_d: yd[i],
                    y_d_dot: yd_dot[i],
                    y_d_ddot: yd_ddot[i],
                };
                let out = PyStepOutput::from(ctl.step(y[i], r));
                for (c, v) in cols.iter_mut().zip(out.values()) {
                    c.push(v);
                }
            }
            Ok(cols)
        })?;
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
    fn reset(&mut self) {
        self.inner.reset();
    }

    /// The current estimates: observer states, FWNN weight norms, deadzone
    /// and friction parameter estimates (names as in `bsmc.COLUMNS`, plus
    /// `theta1_norm`).
    #[getter]
    fn estimates<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let e = self.inner.estimates();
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

    /// Name of the scenario the gains came from.
    #[getter]
    fn scenario(&self) -> &str {
        &self.scenario
    }

    /// Sample period T (s): call `step` once per period.
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.config().dt_secs
    }

    /// Voltage limit V_max (V).
    #[getter]
    fn v_max(&self) -> f64 {
        self.inner.config().v_max_volts
    }

    /// Operating point q0 (rad).
    #[getter]
    fn q0(&self) -> f64 {
        self.inner.config().nominal.q0_rad
    }

    fn __repr__(&self) -> String {
        format!(
            "Controller(preset={:?}, gains={:?}, q0={:?})",
            self.preset.name(),
            self.scenario,
            self.inner.config().nominal.q0_rad
        )
    }
}
