//! `bsmc.Controller`: the backstepping sliding-mode controller, stepped one
//! sample at a time (`step`) or over whole arrays (`step_many`).

use std::path::PathBuf;
use std::sync::{Mutex, MutexGuard};

use bsmc_core::{Preset, StepInput};
use numpy::PyArray1;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::MutexExt;
use pyo3::types::{PyDict, PyTuple};

use crate::convert::{load_scenario_at, numpy_ready, override_pairs, parse_preset, real_vector};
use crate::ctl::{check_derivatives, Ctl};
use crate::errors::{guard, no_panic, warn_renamed};
use crate::step_output::{is_flag, PyStepOutput, STEP_FIELDS};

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
/// The two positional arguments may come in either order:
/// `Controller("motor-link", "bsc")` is the order of `bsmc.simulate`,
/// `bsmc.Plant` and the CLI (scenario, then preset), `Controller("bsc",
/// "motor-link")` this signature's; a preset is one of the five names, so
/// the two never mix up. A lone scenario takes the default preset:
/// `Controller("motor-link")` is BSDFC on the motor-link.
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
    inner: Mutex<Ctl>,
    preset: Preset,
    scenario: String,
    /// What built it, for pickling: the resolved scenario (file, `q0_rad`
    /// and overrides applied) as TOML, so that a pickle depends on no file.
    scenario_toml: String,
}

impl PyController {
    /// The controller of the resolved scenario `s`.
    fn build(mut s: bsmc_sim::Scenario, preset: Preset) -> Result<Self, crate::errors::Error> {
        let inner = s.any_controller(preset)?;
        // the controller reads no reference: a pickle carries none, so
        // that it names no trajectory file
        if s.reference.kind == bsmc_sim::ReferenceKind::Csv {
            s.reference = Default::default();
        }
        let scenario_toml = s.to_toml()?;
        Ok(Self {
            inner: Mutex::new(inner),
            preset,
            scenario: s.name,
            scenario_toml,
        })
    }

    /// The controller, locked; waits (without the GIL) for another thread's call.
    fn lock(&self, py: Python<'_>) -> MutexGuard<'_, Ctl> {
        // a panic while locked is already reported as BsmcError; the state
        // a step leaves is whole, so the lock stays usable
        self.inner
            .lock_py_attached(py)
            .unwrap_or_else(|e| e.into_inner())
    }

    /// `apply` with an `export_state()` array, checked to have this
    /// controller's length; a refusal is a `ValueError` naming `state`.
    fn with_state(
        &self,
        py: Python<'_>,
        state: &Bound<'_, PyAny>,
        apply: fn(&mut Ctl, &[f64]) -> Result<(), bsmc_core::ConfigError>,
    ) -> PyResult<()> {
        let v = real_vector(py, "state", state)?;
        let mut ctl = self.lock(py);
        let want = ctl.export().len();
        if v.len() != want {
            return Err(PyValueError::new_err(format!(
                "state has {} values, this controller's has {want}",
                v.len()
            )));
        }
        apply(&mut ctl, &v).map_err(|e| PyValueError::new_err(format!("state: {e}")))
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
            preset = PathBuf::from("bsdfc"),
            scenario = None,
            *,
            q0_rad = None,
            overrides = None,
            **deprecated
        ),
        text_signature = "(preset='bsdfc', scenario=None, *, q0_rad=None, overrides=None)"
    )]
    fn new(
        preset: PathBuf,
        scenario: Option<PathBuf>,
        mut q0_rad: Option<f64>,
        overrides: Option<&Bound<'_, PyAny>>,
        deprecated: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        // the order of bsmc.simulate, Plant and the CLI, (scenario, preset),
        // is accepted too: a preset is one of five names, so the order is
        // never ambiguous; a lone scenario takes the default preset
        let is_preset = |s: &std::path::Path| {
            s.to_str()
                .is_some_and(|s| parse_preset(s, "preset").is_ok())
        };
        // a baseline's name in either place: say where it runs
        let baseline = [Some(&preset), scenario.as_ref()]
            .into_iter()
            .flatten()
            .filter_map(|p| p.to_str())
            .find(|p| <bsmc_sim::Baseline as std::str::FromStr>::from_str(p.trim()).is_ok());
        if let Some(name) = baseline {
            let name = name.to_string();
            return guard(|| {
                Err(crate::errors::Error::config(
                    "preset",
                    format!(
                        "\"{name}\" is a baseline: its controller is bsmc.Pid or \
                         bsmc.Ladrc (bsmc.Controller runs the paper's presets: bc, \
                         bsc, bsdc, bdfc, bsdfc)"
                    ),
                )
                .into())
            });
        }
        let (preset, mut scenario) = match scenario {
            _ if is_preset(&preset) => (
                preset,
                scenario.unwrap_or_else(|| PathBuf::from(DEFAULT_SCENARIO)),
            ),
            Some(s) if is_preset(&s) => (s, preset),
            // a lone scenario: a shipped name or a file (anything else is
            // a preset that is not one, and refused as such)
            None if bsmc_sim::Scenario::shipped_names()
                .any(|n| std::path::Path::new(n) == preset.as_path())
                || preset.is_file() =>
            {
                (PathBuf::from("bsdfc"), preset)
            }
            // a lone name that is neither: say both, not only "unknown preset"
            None => {
                let name = preset.to_string_lossy().into_owned();
                return guard(|| {
                    let why = bsmc_sim::Scenario::load(&name)
                        .err()
                        .map_or_else(String::new, |e| e.to_string());
                    Err(crate::errors::Error::config(
                        "preset",
                        format!(
                            "\"{name}\" is neither a preset (bc, bsc, bsdc, bdfc, bsdfc) nor a scenario: {why}"
                        ),
                    )
                    .into())
                });
            }
            s => (preset, s.unwrap_or_else(|| PathBuf::from(DEFAULT_SCENARIO))),
        };
        let preset = preset.to_string_lossy().into_owned();
        deprecated_keywords(deprecated, &mut scenario, &mut q0_rad)?;
        guard(|| {
            let sets = override_pairs(overrides)?;
            let built = no_panic(|| {
                let preset = parse_preset(&preset, "preset")?;
                let s = load_scenario_at(&scenario, q0_rad, &sets)?;
                Self::build(s, preset)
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
    ///         a run; `Plant.reference_at(t)` returns them).
    ///     *higher: the reference's further derivatives y_d^(3) (rad/s^3)
    ///         and y_d^(4) (rad/s^4), which the controller of an order-n
    ///         plant (`order` 3 or 4) takes. There pass either no
    ///         derivative (a set point: all are 0) or all `order` of them
    ///         (at order 2 `y_d_dot` and `y_d_ddot` default to 0):
    ///         `ctl.step(y, *plant.reference_at(t))` passes exactly what the
    ///         plant's controller takes. Fewer is refused, not filled with
    ///         zeros (a reference whose jerk is silently 0 is tracked with
    ///         the wrong feed-forward).
    ///
    /// Keyword args:
    ///     applied_volts: the voltage the drive actually applied over the
    ///         last period (V), if it reports it (a drive that clips below
    ///         `v_max_volts`, adds its own feed-forward or applies the command
    ///         late): the observer is corrected to it and, when it differs
    ///         from the voltage returned last, the adaptive laws hold this
    ///         step (`drive_mismatch`). None: the last output was applied.
    ///     known_accel: a known part of the last state's derivative this
    ///         period (the link's acceleration, rad/s^2), e.g.
    ///         `-m L g cos(y) / J` from a gravity model: the law cancels it
    ///         and the observer predicts with it, so the FWNN learns only the
    ///         rest. 0 (default): the plain law.
    ///     timestamp: the time of this sample (s, any monotonic clock, e.g.
    ///         `time.monotonic()`): the controller checks the time since the
    ///         last timestamped step against its `dt_secs` and sets the
    ///         output's `timing` flag when they differ by more than 25 %
    ///         (`bsmc.PERIOD_TOLERANCE`). None (default): no check.
    ///
    /// Returns:
    ///     StepOutput; hold its `voltage` for one period `dt_secs`. A NaN or
    ///     infinite input does not raise: the step is rejected (the state is
    ///     left unchanged, `non_finite_input` is set and the last voltage is
    ///     returned) so that a control loop keeps running.
    ///
    /// Raises:
    ///     ValueError: some but not all `order` derivatives of the reference
    ///         (or more than `order`).
    #[pyo3(signature = (y, y_d, y_d_dot = None, y_d_ddot = None, *higher, applied_volts = None, known_accel = 0.0, timestamp = None))]
    #[allow(clippy::too_many_arguments)]
    fn step(
        &self,
        py: Python<'_>,
        y: f64,
        y_d: f64,
        y_d_dot: Option<f64>,
        y_d_ddot: Option<f64>,
        higher: &Bound<'_, PyTuple>,
        applied_volts: Option<f64>,
        known_accel: f64,
        timestamp: Option<f64>,
    ) -> PyResult<PyStepOutput> {
        let mut derivatives = [0.0; 4];
        let given = check_derivatives(
            &self.lock(py),
            y_d_dot.is_some(),
            y_d_ddot.is_some(),
            higher.len(),
        )?;
        for (d, v) in derivatives.iter_mut().zip([y_d_dot, y_d_ddot]) {
            *d = v.unwrap_or(0.0);
        }
        for (d, h) in derivatives[2..].iter_mut().zip(higher.iter()) {
            *d = h.extract()?;
        }
        let mut ctl = self.lock(py);
        let input = StepInput {
            applied_volts,
            known_accel,
            timestamp_secs: timestamp,
        };
        guard(|| {
            Ok(PyStepOutput::from(ctl.step(
                y,
                y_d,
                &derivatives[..given],
                input,
            )))
        })
    }

    /// Steps through whole arrays at once (open loop: for replaying logged
    /// measurements; a closed loop needs `step` or `bsmc.simulate`).
    ///
    /// Args: 1-D array-likes of equal length, as the arguments of `step`
    /// (`y_d_dot`, `y_d_ddot` default to zeros); `y_d_higher`, a sequence
    /// of such arrays, the further derivatives (`y_d^(3)`, `y_d^(4)`) an
    /// order-n controller takes.
    ///
    /// Returns:
    ///     dict of 1-D numpy arrays, one per `StepOutput` field (flags as bool).
    ///
    /// Raises:
    ///     TypeError: not arrays of real numbers. ValueError: not 1-D, of
    ///     different lengths, or some but not all `order` derivatives of the
    ///     reference (none is a set point).
    #[pyo3(signature = (y, y_d, y_d_dot = None, y_d_ddot = None, y_d_higher = None))]
    fn step_many<'py>(
        &self,
        py: Python<'py>,
        y: &Bound<'py, PyAny>,
        y_d: &Bound<'py, PyAny>,
        y_d_dot: Option<&Bound<'py, PyAny>>,
        y_d_ddot: Option<&Bound<'py, PyAny>>,
        y_d_higher: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let passed = |o: Option<&Bound<'py, PyAny>>| o.is_some_and(|o| !o.is_none());
        let (dot_passed, ddot_passed) = (passed(y_d_dot), passed(y_d_ddot));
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
        let mut higher: Vec<Vec<f64>> = Vec::new();
        if let Some(h) = y_d_higher.filter(|h| !h.is_none()) {
            for (k, a) in h.try_iter()?.enumerate() {
                higher.push(real_vector(py, &format!("y_d_higher[{k}]"), &a?)?);
            }
        }
        let given = check_derivatives(&self.lock(py), dot_passed, ddot_passed, higher.len())?;
        let mut columns = vec![
            ("y_d", &y_d),
            ("y_d_dot", &y_d_dot),
            ("y_d_ddot", &y_d_ddot),
        ];
        columns.extend(higher.iter().map(|h| ("y_d_higher", h)));
        for (name, v) in columns {
            if v.len() != n {
                return Err(PyValueError::new_err(format!(
                    "{name} has length {}, y has length {n}",
                    v.len()
                )));
            }
        }
        let mut guard_ = self.lock(py);
        let ctl: &mut Ctl = &mut guard_;
        let cols = py.detach(|| {
            no_panic(|| {
                let mut cols: Vec<Vec<f64>> = (0..STEP_FIELDS.len())
                    .map(|_| Vec::with_capacity(n))
                    .collect();
                let mut derivatives = [0.0; 4];
                for i in 0..n {
                    derivatives[0] = y_d_dot[i];
                    derivatives[1] = y_d_ddot[i];
                    for (d, h) in derivatives[2..].iter_mut().zip(&higher) {
                        *d = h[i];
                    }
                    let out = PyStepOutput::from(ctl.step(
                        y[i],
                        y_d[i],
                        &derivatives[..given],
                        StepInput::default(),
                    ));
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
            if is_flag(name) {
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

    /// The current estimates: observer states `x1_hat .. xn_hat`, FWNN
    /// weight norms `theta1_norm .. thetan_norm`, deadzone and friction
    /// parameter estimates (names as in `bsmc.COLUMNS` and
    /// `bsmc.ORDER_N_COLUMNS`; the friction estimates are the highest
    /// channel's that has a friction observer, as a run records them).
    #[getter]
    fn estimates<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let e = self.lock(py).estimates();
        let d = PyDict::new(py);
        for (k, v) in e {
            d.set_item(k, v)?;
        }
        Ok(d)
    }

    /// The order n of the plant the controller is for: 2 for the paper's
    /// link, 3 for `motor-link`, 4 for `flexible-joint`.
    #[getter]
    fn order(&self, py: Python<'_>) -> usize {
        self.lock(py).order()
    }

    /// The whole estimator state as a 1-D float64 array: observer states,
    /// FWNN weights and their last updates, deadzone and friction estimates,
    /// filters, counters (`StrictSmc::export` in Rust, which documents the
    /// order). `import_state` on a Controller built with the same arguments
    /// continues bit-identically; so does a pickled Controller.
    fn export_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        numpy_ready(py)?;
        let v = self.lock(py).export();
        Ok(PyArray1::from_vec(py, v))
    }

    /// Restores an `export_state()` array (a warm start after a restart).
    ///
    /// Raises:
    ///     ValueError: not of the length `export_state` gives for this
    ///         controller, or a non-finite value (the state is left as it was).
    fn import_state(&self, py: Python<'_>, state: &Bound<'_, PyAny>) -> PyResult<()> {
        self.with_state(py, state, Ctl::import)
    }

    /// A warm start after a restart: the *learned* estimates of an
    /// `export_state()` array (of this controller or an earlier one built
    /// with the same arguments) with a fresh observer. The FWNN weights, the
    /// deadzone and the friction parameters are taken; the observer, the
    /// bristle estimate, the estimates' rates and the last voltage start
    /// afresh, and the next `step` syncs the observer to its measurement
    /// (the link may have moved while the controller was off). For an exact
    /// continuation use `import_state` or pickling.
    ///
    /// Raises:
    ///     ValueError: not of the length `export_state` gives, or a
    ///         non-finite value (the controller is left as it was).
    fn warm_start(&self, py: Python<'_>, state: &Bound<'_, PyAny>) -> PyResult<()> {
        self.with_state(py, state, Ctl::warm_start)
    }

    /// Pickling: the preset, the resolved scenario as TOML (the file it came
    /// from, `q0_rad` and the overrides already applied: unpickling reads no
    /// file and ignores later edits of it) and the estimator state.
    fn __reduce__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let restore = py
            .import("bsmc._bsmc")?
            .getattr("_controller_from_pickle")?;
        let args = PyTuple::new(
            py,
            [
                self.preset.name().into_pyobject(py)?.into_any(),
                self.scenario_toml.as_str().into_pyobject(py)?.into_any(),
                self.export_state(py)?.into_any(),
            ],
        )?;
        Ok((restore, args))
    }

    /// Unpickling a pickle written before the scenario travelled with it
    /// (constructor arguments, then this state).
    fn __setstate__(&self, py: Python<'_>, state: &Bound<'_, PyAny>) -> PyResult<()> {
        self.import_state(py, state)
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
        self.lock(py).constants().0
    }

    /// Voltage limit V_max (V).
    #[getter]
    fn v_max_volts(&self, py: Python<'_>) -> f64 {
        self.lock(py).constants().1
    }

    /// Operating point q0 (rad): the scenario's `q0_rad` unless replaced.
    #[getter]
    fn q0_rad(&self, py: Python<'_>) -> f64 {
        self.lock(py).constants().2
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

/// Unpickles a Controller (see `Controller.__reduce__`).
#[pyfunction]
pub(crate) fn _controller_from_pickle(
    py: Python<'_>,
    preset: &str,
    scenario_toml: &str,
    state: &Bound<'_, PyAny>,
) -> PyResult<PyController> {
    let ctl = guard(|| {
        Ok(no_panic(|| {
            let preset = parse_preset(preset, "preset")?;
            let s = bsmc_sim::Scenario::from_toml(scenario_toml, "the pickled Controller")?;
            PyController::build(s, preset)
        })?)
    })?;
    ctl.import_state(py, state)?;
    Ok(ctl)
}
