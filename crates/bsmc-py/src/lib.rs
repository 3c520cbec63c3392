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

mod convert;
mod errors;

use std::collections::HashMap;
use std::path::PathBuf;

use bsmc_core::{BacksteppingSmc, Preset, Reference, StepOutput};
use bsmc_sim::{
    run, FaultInjector, LinkParams, Metrics, Plant, Recording, RunOptions, Sample, Scenario,
};
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use rayon::prelude::*;

use crate::convert::{load_scenario, override_pairs, parse_preset, path_str, real_vector};
use crate::errors::{_test_panic, guard, no_panic, Error};

/// The paper's controller: `f64`, 7 fuzzy rules.
type Controller = BacksteppingSmc<f64, 7>;

// ---------------------------------------------------------------------------
// StepOutput
// ---------------------------------------------------------------------------

/// What one `Controller.step` returns: the voltage to hold for one period,
/// its breakdown into terms, the error surfaces and the fault flags.
///
/// All voltages in V, angles in rad. Before saturation
/// `term_backstepping + term_sliding_mode + term_fwnn + term_friction +
/// term_deadzone == v_unsaturated`.
#[pyclass(name = "StepOutput", module = "bsmc", frozen, get_all)]
#[derive(Clone, Debug)]
struct PyStepOutput {
    /// The drive voltage to apply, in [-V_max, V_max] (V). Always finite.
    voltage: f64,
    /// Desired deadzone output V_d (V).
    v_desired: f64,
    /// The voltage before saturation (V).
    v_unsaturated: f64,
    /// Backstepping share of the voltage (V).
    term_backstepping: f64,
    /// Sliding-mode share (V).
    term_sliding_mode: f64,
    /// FWNN share (V).
    term_fwnn: f64,
    /// Friction-compensation share (V).
    term_friction: f64,
    /// Deadzone-inverse share (V).
    term_deadzone: f64,
    /// Tracking error w1 = y - y_d (rad).
    w1: f64,
    /// Second error surface w2 = x2_hat - lambda1 (rad/s).
    w2: f64,
    /// Sliding surface s = gamma1 w1 + w2 (equals w2 without sliding mode).
    s: f64,
    /// Friction estimate F_f_hat used in this step (Nm).
    friction_hat: f64,
    /// The voltage was clipped to [-V_max, V_max].
    saturated: bool,
    /// An input was NaN or infinite: the step was rejected (state unchanged).
    non_finite_input: bool,
    /// Finite inputs gave a non-finite intermediate: the step was rejected.
    numerical: bool,
}

const STEP_FIELDS: [&str; 16] = [
    "voltage",
    "v_desired",
    "v_unsaturated",
    "term_backstepping",
    "term_sliding_mode",
    "term_fwnn",
    "term_friction",
    "term_deadzone",
    "w1",
    "w2",
    "s",
    "friction_hat",
    "saturated",
    "non_finite_input",
    "numerical",
    "rejected",
];

impl From<StepOutput<f64>> for PyStepOutput {
    #[inline]
    fn from(o: StepOutput<f64>) -> Self {
        Self {
            voltage: o.voltage,
            v_desired: o.v_desired,
            v_unsaturated: o.v_unsaturated,
            term_backstepping: o.terms.backstepping,
            term_sliding_mode: o.terms.sliding_mode,
            term_fwnn: o.terms.fwnn,
            term_friction: o.terms.friction,
            term_deadzone: o.terms.deadzone,
            w1: o.w1,
            w2: o.w2,
            s: o.s,
            friction_hat: o.friction_hat,
            saturated: o.faults.saturated,
            non_finite_input: o.faults.non_finite_input,
            numerical: o.faults.numerical,
        }
    }
}

impl PyStepOutput {
    fn values(&self) -> [f64; 16] {
        let b = |x: bool| f64::from(u8::from(x));
        [
            self.voltage,
            self.v_desired,
            self.v_unsaturated,
            self.term_backstepping,
            self.term_sliding_mode,
            self.term_fwnn,
            self.term_friction,
            self.term_deadzone,
            self.w1,
            self.w2,
            self.s,
            self.friction_hat,
            b(self.saturated),
            b(self.non_finite_input),
            b(self.numerical),
            b(self.non_finite_input || self.numerical),
        ]
    }
}

#[pymethods]
impl PyStepOutput {
    /// True if the step was rejected (non_finite_input or numerical): the
    /// controller state is unchanged and `voltage` is the fault voltage (the
    /// last applied one).
    #[getter]
    fn rejected(&self) -> bool {
        self.non_finite_input || self.numerical
    }

    /// All fields as a dict (flags as bool).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (name, value) in STEP_FIELDS.iter().zip(self.values()) {
            if matches!(
                *name,
                "saturated" | "non_finite_input" | "numerical" | "rejected"
            ) {
                d.set_item(name, value != 0.0)?;
            } else {
                d.set_item(name, value)?;
            }
        }
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "StepOutput(voltage={:?}, v_desired={:?}, w1={:?}, w2={:?}, s={:?}, saturated={}, rejected={})",
            self.voltage,
            self.v_desired,
            self.w1,
            self.w2,
            self.s,
            py_bool(self.saturated),
            py_bool(self.rejected())
        )
    }
}

fn py_bool(b: bool) -> &'static str {
    if b {
        "True"
    } else {
        "False"
    }
}

// ---------------------------------------------------------------------------
// Controller
// ---------------------------------------------------------------------------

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
struct PyController {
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

// ---------------------------------------------------------------------------
// Plant
// ---------------------------------------------------------------------------

/// The simulated Scorbot link of a scenario (deadzone on the voltage,
/// elasto-plastic friction, gravity), stepped one control period at a time.
///
/// `step(voltage)` holds the voltage for one period `dt` (zero-order hold,
/// RK4 sub-steps) and returns the measured angle. The scenario's disturbances
/// and injected faults are applied by time exactly as `bsmc.simulate` applies
/// them: at the instant t = k dt (after k steps) the link mass is the
/// scenario's mass at t (a payload change takes effect at the first instant
/// at or after its time), the voltage pulses active at t are added to the
/// voltage that `step` holds from t, and `[[faults]]` act on the reading
/// (`measure()`), the drive and the friction as in the runner.
///
/// Args:
///     scenario: a shipped scenario name or a path to a scenario TOML file.
///     overrides: dotted keys as for the CLI's `--set`.
///
/// Raises:
///     ConfigError: an unknown scenario or key, or a bad value.
///     TypeError: an argument of the wrong type.
#[pyclass(name = "Plant", module = "bsmc")]
#[derive(Debug)]
struct PyPlant {
    plant: Plant,
    base: LinkParams,
    injector: FaultInjector,
    scenario: Scenario,
    k: u64,
    dt: f64,
}

impl PyPlant {
    fn time(&self) -> f64 {
        // the runner's instants are k dt, not a running sum
        self.k as f64 * self.dt
    }

    /// What the runner sets at the start of an instant: the mass and the
    /// (fault-modified) parameters at the current time.
    fn enter_instant(&mut self) {
        let t = self.time();
        let mass = self.scenario.disturbances.mass_at(self.scenario.plant.m, t);
        if mass != self.plant.mass_kg() {
            self.plant.set_mass_kg(mass);
        }
        if self.injector.changes_plant() {
            self.plant.params = self.injector.plant_params(t);
        }
    }
}

#[pymethods]
impl PyPlant {
    #[new]
    #[pyo3(
        signature = (scenario = PathBuf::from("paper-sim"), *, overrides = None),
        text_signature = "(scenario='paper-sim', *, overrides=None)"
    )]
    fn new(scenario: PathBuf, overrides: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        guard(|| {
            let sets = override_pairs(overrides)?;
            let built = no_panic(|| {
                let s = load_scenario(&scenario, &sets)?;
                let base = s.link_params();
                let dt = s.controller.dt_secs;
                let mut p = Self {
                    plant: Plant::new(base, s.q0_rad, s.plant.substep_secs),
                    base,
                    injector: FaultInjector::new(&s.faults, base, dt),
                    dt,
                    scenario: s,
                    k: 0,
                };
                p.enter_instant();
                Ok(p)
            })?;
            Ok(built)
        })
    }

    /// Holds `voltage` (V, the controller's output; the scenario's disturbance
    /// voltage is added) for one period `dt` and returns the measured angle
    /// (rad) at the end of it (what `measure()` then returns).
    ///
    /// Raises:
    ///     ValueError: `voltage` is NaN or infinite.
    ///     BsmcError: the state would become non-finite (the step is undone).
    fn step(&mut self, voltage: f64) -> PyResult<f64> {
        if !voltage.is_finite() {
            return Err(PyValueError::new_err(format!(
                "voltage must be a finite number (V), got {voltage}"
            )));
        }
        guard(|| {
            let t = self.time();
            let drive = self
                .injector
                .drive(t, voltage + self.scenario.disturbances.voltage_at(t));
            let before = self.plant.clone();
            self.plant.advance(drive, self.dt);
            let s = self.plant.state();
            if !(s.q.is_finite() && s.v.is_finite() && s.z.is_finite()) {
                self.plant = before;
                return Err(Error::Runtime(format!(
                    "the plant state became non-finite at t = {t} s with {voltage} V; the step was undone"
                ))
                .into());
            }
            self.k += 1;
            self.enter_instant();
            Ok(self.measure())
        })
    }

    /// The measured angle now (rad): the encoder reading of the true angle
    /// (quantised if the scenario says so, and through any encoder fault
    /// active now); what a controller sees. NaN during an encoder dropout.
    fn measure(&mut self) -> f64 {
        let t = self.time();
        self.injector.reading(t, self.plant.measure())
    }

    /// The reference of the scenario at time `t` (s): (yd, yd_dot, yd_ddot)
    /// in rad, rad/s, rad/s^2, computed as `bsmc.simulate` computes it.
    fn reference_at(&self, t: f64) -> (f64, f64, f64) {
        let r = self.scenario.reference_at(t);
        (r.y_d, r.y_d_dot, r.y_d_ddot)
    }

    /// The disturbance voltage the scenario adds at time `t` (s) (V).
    fn disturbance_at(&self, t: f64) -> f64 {
        self.scenario.disturbances.voltage_at(t)
    }

    /// Back to the initial state at t = 0.
    fn reset(&mut self) {
        let s = &self.scenario;
        self.plant = Plant::new(self.base, s.q0_rad, s.plant.substep_secs);
        self.injector = FaultInjector::new(&s.faults, self.base, self.dt);
        self.k = 0;
        self.enter_instant();
    }

    /// The true state (q, v, z): angle (rad), velocity (rad/s), bristle
    /// deflection (rad).
    #[getter]
    fn state(&self) -> (f64, f64, f64) {
        let s = self.plant.state();
        (s.q, s.v, s.z)
    }

    /// Simulated time (s): k dt after k steps.
    #[getter(time)]
    fn get_time(&self) -> f64 {
        self.time()
    }

    /// Steps taken since construction or `reset()`.
    #[getter]
    fn steps(&self) -> u64 {
        self.k
    }

    /// The true friction torque F_f at the current state (Nm).
    #[getter]
    fn friction(&self) -> f64 {
        self.plant.friction_torque()
    }

    /// The current link mass (kg), payload changes included.
    #[getter]
    fn mass(&self) -> f64 {
        self.plant.mass_kg()
    }

    /// Control period T (s) that `step` holds the voltage for.
    #[getter]
    fn dt(&self) -> f64 {
        self.dt
    }

    /// Operating point q0 (rad): where the link starts, at rest.
    #[getter]
    fn q0(&self) -> f64 {
        self.scenario.q0_rad
    }

    /// Scenario name.
    #[getter]
    fn scenario(&self) -> &str {
        &self.scenario.name
    }

    /// The physical parameters (SI units) as a dict.
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = &self.plant.params;
        let f = &p.friction;
        let d = PyDict::new(py);
        for (k, v) in [
            ("mass_kg", p.mass_kg),
            ("length_m", p.length_m),
            ("gravity_m_s2", p.gravity_m_s2),
            ("gear_ratio", p.gear_ratio),
            ("torque_constant_nm_per_a", p.torque_constant_nm_per_a),
            ("resistance_ohm", p.resistance_ohm),
            ("inertia_kg_m2", p.inertia_kg_m2(p.mass_kg)),
            ("torque_gain_nm_per_v", p.torque_gain()),
            ("deadzone_m_r", p.deadzone.m_r),
            ("deadzone_m_l", p.deadzone.m_l),
            ("deadzone_d_r_volts", p.deadzone.d_r_volts),
            ("deadzone_d_l_volts", p.deadzone.d_l_volts),
            ("friction_sigma0", f.sigma0),
            ("friction_sigma1", f.sigma1),
            ("friction_sigma2", f.sigma2),
            ("friction_f_c", f.stribeck.f_c),
            ("friction_f_s", f.stribeck.f_s),
            ("friction_v_s", f.stribeck.v_s),
            ("encoder_resolution_rad", p.encoder_resolution_rad),
        ] {
            d.set_item(k, v)?;
        }
        d.set_item("gravity_enabled", p.gravity_enabled)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "Plant(scenario={:?}, time={:?}, state={:?})",
            self.scenario.name,
            self.time(),
            self.state()
        )
    }
}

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
