//! `bsmc.Pid` and `bsmc.Ladrc`: the baselines of `bsmc_core` (issue #31)
//! for a loop written in Python, orders 1 to 4.

use std::sync::{Mutex, MutexGuard};

use bsmc_core::{FaultOutput, LadrcConfig, PidConfig, StepInput, StepOutput};
use bsmc_sim::{AnyLadrc, AnyPid};
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use crate::errors::{guard, Error};
use crate::step_output::PyStepOutput;

fn fault_output(name: &str) -> Result<FaultOutput, Error> {
    match name {
        "hold" => Ok(FaultOutput::HoldLast),
        "zero" => Ok(FaultOutput::Zero),
        other => Err(Error::config(
            "fault_output",
            format!("fault_output {other:?}: \"hold\" (the last voltage) or \"zero\""),
        )),
    }
}

fn derivatives(higher: &Bound<'_, PyTuple>) -> PyResult<Vec<f64>> {
    higher.iter().map(|h| h.extract::<f64>()).collect()
}

/// A step of either baseline, whatever its order.
trait Steps {
    fn step_any(
        &mut self,
        y: f64,
        y_d: f64,
        derivatives: &[f64],
        input: StepInput<f64>,
    ) -> Result<StepOutput<f64>, Error>;
}

macro_rules! impl_steps {
    ($($t:ty),*) => {$(
        impl Steps for $t {
            fn step_any(
                &mut self,
                y: f64,
                y_d: f64,
                d: &[f64],
                input: StepInput<f64>,
            ) -> Result<StepOutput<f64>, Error> {
                Ok(self.step(y, y_d, d, input)?)
            }
        }
    )*};
}

impl_steps!(AnyPid, AnyLadrc);

/// `step` of both classes: the arguments as Python gives them.
fn step_on<C: Steps>(
    inner: &Mutex<C>,
    (y, y_d): (f64, f64),
    derivatives: &Bound<'_, PyTuple>,
    applied_volts: Option<f64>,
    known_accel: f64,
    timestamp: Option<f64>,
) -> PyResult<PyStepOutput> {
    let d = self::derivatives(derivatives)?;
    let input = StepInput {
        applied_volts,
        known_accel,
        timestamp_secs: timestamp,
    };
    let mut c = lock(inner);
    guard(|| Ok(PyStepOutput::from(c.step_any(y, y_d, &d, input)?)))
}

/// PID on the measured angle: a filtered derivative on the measurement,
/// clamping anti-windup, feed-forward `y_d^(n) / b0` (`bsmc_core::Pid`).
///
/// Args:
///     dt_secs: sample period (s). v_max_volts: voltage limit (V).
///     kp, ki, kd: gains (V/rad, V/(rad s), V s/rad), each >= 0.
///     derivative_filter_secs: time constant of the derivative's filter (s).
///     feed_forward_gain: the nominal input gain b0 ((rad/s^n)/V) for the
///         feed-forward, or None for none.
///     order: the plant's order n (1 to 4): `step` takes y_d and none or
///         all n of its derivatives.
///     fault_output: "hold" (default) or "zero", the voltage of a rejected step.
///
/// Raises:
///     bsmc.ConfigError: a gain out of its range, naming it.
#[pyclass(name = "Pid", module = "bsmc", frozen)]
#[derive(Debug)]
pub(crate) struct PyPid {
    inner: Mutex<AnyPid>,
    order: usize,
}

#[pymethods]
impl PyPid {
    #[new]
    #[pyo3(signature = (dt_secs, v_max_volts, kp, ki, kd, derivative_filter_secs = 0.0, feed_forward_gain = None, *, order = 2, fault_output = "hold"))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        dt_secs: f64,
        v_max_volts: f64,
        kp: f64,
        ki: f64,
        kd: f64,
        derivative_filter_secs: f64,
        feed_forward_gain: Option<f64>,
        order: usize,
        fault_output: &str,
    ) -> PyResult<Self> {
        guard(|| {
            let cfg = PidConfig {
                dt_secs,
                v_max_volts,
                kp,
                ki,
                kd,
                derivative_filter_secs,
                feed_forward_gain,
                fault_output: self::fault_output(fault_output)?,
            };
            let inner = AnyPid::new(order, cfg).map_err(Error::from)?;
            Ok(Self {
                inner: Mutex::new(inner),
                order,
            })
        })
    }

    /// One step: the measured angle `y` (rad), the reference `y_d` and none
    /// or all `order` of its derivatives; `applied_volts`, `known_accel`
    /// and `timestamp` as for `Controller.step`.
    #[pyo3(signature = (y, y_d, *derivatives, applied_volts = None, known_accel = 0.0, timestamp = None))]
    fn step(
        &self,
        y: f64,
        y_d: f64,
        derivatives: &Bound<'_, PyTuple>,
        applied_volts: Option<f64>,
        known_accel: f64,
        timestamp: Option<f64>,
    ) -> PyResult<PyStepOutput> {
        step_on(
            &self.inner,
            (y, y_d),
            derivatives,
            applied_volts,
            known_accel,
            timestamp,
        )
    }

    /// Back to the state before the first step.
    fn reset(&self) {
        lock(&self.inner).reset();
    }

    /// The integral term (V).
    #[getter]
    fn integral(&self) -> f64 {
        lock(&self.inner).integral()
    }

    /// The plant's order n.
    #[getter]
    fn order(&self) -> usize {
        self.order
    }
}

/// Linear ADRC of order n (Gao 2003; `bsmc_core::Ladrc`): an extended-state
/// observer of order n + 1 with every pole at `-omega_o`, discretized
/// exactly, and the law with every pole at `-omega_c`.
///
/// Args:
///     dt_secs: sample period (s). v_max_volts: voltage limit (V).
///     omega_c: controller bandwidth (rad/s). omega_o: observer bandwidth
///         (rad/s, commonly 3 to 10 times omega_c). b0: the input gain of
///         the chain, y^(n) = .. + b0 u ((rad/s^n)/V).
///     order: the plant's order n (1 to 4).
///     fault_output: "hold" (default) or "zero".
///
/// Raises:
///     bsmc.ConfigError: a parameter out of its range, naming it.
#[pyclass(name = "Ladrc", module = "bsmc", frozen)]
#[derive(Debug)]
pub(crate) struct PyLadrc {
    inner: Mutex<AnyLadrc>,
    order: usize,
}

#[pymethods]
impl PyLadrc {
    #[new]
    #[pyo3(signature = (dt_secs, v_max_volts, omega_c, omega_o, b0, *, order = 2, fault_output = "hold"))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        dt_secs: f64,
        v_max_volts: f64,
        omega_c: f64,
        omega_o: f64,
        b0: f64,
        order: usize,
        fault_output: &str,
    ) -> PyResult<Self> {
        guard(|| {
            let cfg = LadrcConfig {
                dt_secs,
                v_max_volts,
                omega_c,
                omega_o,
                b0,
                fault_output: self::fault_output(fault_output)?,
            };
            let inner = AnyLadrc::new(order, cfg).map_err(Error::from)?;
            Ok(Self {
                inner: Mutex::new(inner),
                order,
            })
        })
    }

    /// One step, as `Pid.step`.
    #[pyo3(signature = (y, y_d, *derivatives, applied_volts = None, known_accel = 0.0, timestamp = None))]
    fn step(
        &self,
        y: f64,
        y_d: f64,
        derivatives: &Bound<'_, PyTuple>,
        applied_volts: Option<f64>,
        known_accel: f64,
        timestamp: Option<f64>,
    ) -> PyResult<PyStepOutput> {
        step_on(
            &self.inner,
            (y, y_d),
            derivatives,
            applied_volts,
            known_accel,
            timestamp,
        )
    }

    /// Back to the state before the first step.
    fn reset(&self) {
        lock(&self.inner).reset();
    }

    /// The observer's estimates z_1 .. z_(n+1): the angle, its first n - 1
    /// derivatives and the total disturbance (rad/s^n).
    #[getter]
    fn estimates(&self) -> Vec<f64> {
        lock(&self.inner).estimates()
    }

    /// The plant's order n.
    #[getter]
    fn order(&self) -> usize {
        self.order
    }
}

/// The lock (a panic inside a step is already a `BsmcError`; the state a
/// step leaves is whole, so a poisoned lock stays usable).
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}
