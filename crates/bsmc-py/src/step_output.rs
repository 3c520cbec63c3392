//! `bsmc.StepOutput`: what one `Controller.step` returns, and the names of
//! its fields (`bsmc.STEP_FIELDS`).

use bsmc_core::StepOutput;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// What one `Controller.step` returns: the voltage to hold for one period,
/// its breakdown into terms, the error surfaces and the fault flags.
///
/// All voltages in V, angles in rad. Before saturation
/// `term_backstepping + term_sliding_mode + term_fwnn + term_friction +
/// term_deadzone == v_unsaturated`.
#[pyclass(name = "StepOutput", module = "bsmc", frozen, get_all)]
#[derive(Clone, Debug)]
pub(crate) struct PyStepOutput {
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
    /// The drive reported (`step(..., applied_volts=...)`) another voltage
    /// than the one returned last: the observer was corrected to it and the
    /// adaptive laws held this step.
    drive_mismatch: bool,
    /// The step was given its `timestamp` and the time since the last one
    /// was off `dt_secs` by more than 25 % (`bsmc.PERIOD_TOLERANCE`): the
    /// controller is not being stepped at the period it was designed for.
    timing: bool,
}

pub(crate) const STEP_FIELDS: [&str; 18] = [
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
    "drive_mismatch",
    "timing",
];

/// The fields of [`STEP_FIELDS`] that are flags (bool in Python).
pub(crate) fn is_flag(name: &str) -> bool {
    matches!(
        name,
        "saturated" | "non_finite_input" | "numerical" | "rejected" | "drive_mismatch" | "timing"
    )
}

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
            drive_mismatch: o.faults.drive_mismatch,
            timing: o.faults.timing,
        }
    }
}

impl PyStepOutput {
    pub(crate) fn values(&self) -> [f64; 18] {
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
            b(self.drive_mismatch),
            b(self.timing),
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
            if is_flag(name) {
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
