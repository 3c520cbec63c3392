//! `bsmc.Plant`: the simulated link of a scenario, with its disturbances and
//! faults, stepped one control period at a time.

use std::path::PathBuf;

use bsmc_sim::{FaultInjector, LinkParams, Plant, Scenario};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{load_scenario_at, override_pairs};
use crate::errors::{guard, no_panic, warn_renamed, Error};

/// The simulated Scorbot link of a scenario (deadzone on the voltage,
/// elasto-plastic friction, gravity), stepped one control period at a time.
///
/// `step(voltage)` holds the voltage for one period `dt_secs` (zero-order
/// hold, RK4 sub-steps) and returns the measured angle. The scenario's disturbances
/// and injected faults are applied by time exactly as `bsmc.simulate` applies
/// them: at the instant t = k dt (after k steps) the link mass is the
/// scenario's mass at t (a payload change takes effect at the first instant
/// at or after its time), the voltage pulses active at t are added to the
/// voltage that `step` holds from t, and `[[faults]]` act on the reading
/// (`measure()`), the drive and the friction as in the runner.
///
/// Args:
///     scenario: a shipped scenario name or a path to a scenario TOML file.
///     q0_rad: operating point (rad), where the link starts at rest and
///         what the reference oscillates about. None (the default) takes the
///         scenario's `q0_rad`, as `bsmc.simulate` and `bsmc.Controller` do;
///         a number replaces it (pass the same to the Controller).
///     overrides: dotted keys as for the CLI's `--set`, applied after
///         `q0_rad`.
///
/// Raises:
///     ConfigError: an unknown scenario or key, or a bad value.
///     TypeError: an argument of the wrong type.
#[pyclass(name = "Plant", module = "bsmc")]
#[derive(Debug)]
pub(crate) struct PyPlant {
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
        signature = (scenario = PathBuf::from("paper-sim"), *, q0_rad = None, overrides = None),
        text_signature = "(scenario='paper-sim', *, q0_rad=None, overrides=None)"
    )]
    fn new(
        scenario: PathBuf,
        q0_rad: Option<f64>,
        overrides: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        guard(|| {
            let sets = override_pairs(overrides)?;
            let built = no_panic(|| {
                let s = load_scenario_at(&scenario, q0_rad, &sets)?;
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
    /// voltage is added) for one period `dt_secs` and returns the measured angle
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

    /// The reference of the scenario at time `t` (s): (y_d, y_d_dot,
    /// y_d_ddot) in rad, rad/s, rad/s^2, computed as `bsmc.simulate` computes
    /// it; the arguments `Controller.step` takes after `y`.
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
    #[getter]
    fn time_secs(&self) -> f64 {
        self.time()
    }

    /// Steps taken since construction or `reset()`.
    #[getter]
    fn steps(&self) -> u64 {
        self.k
    }

    /// The true friction torque F_f at the current state (Nm).
    #[getter]
    fn friction_torque_nm(&self) -> f64 {
        self.plant.friction_torque()
    }

    /// The current link mass (kg), payload changes included.
    #[getter]
    fn mass_kg(&self) -> f64 {
        self.plant.mass_kg()
    }

    /// Control period T (s) that `step` holds the voltage for.
    #[getter]
    fn dt_secs(&self) -> f64 {
        self.dt
    }

    /// Operating point q0 (rad): where the link starts, at rest.
    #[getter]
    fn q0_rad(&self) -> f64 {
        self.scenario.q0_rad
    }

    /// Deprecated name of `time_secs`.
    #[getter(time)]
    fn deprecated_time(&self, py: Python<'_>) -> PyResult<f64> {
        warn_renamed(py, "Plant", "time", "time_secs")?;
        Ok(self.time())
    }

    /// Deprecated name of `friction_torque_nm`.
    #[getter]
    fn friction(&self, py: Python<'_>) -> PyResult<f64> {
        warn_renamed(py, "Plant", "friction", "friction_torque_nm")?;
        Ok(self.friction_torque_nm())
    }

    /// Deprecated name of `mass_kg`.
    #[getter]
    fn mass(&self, py: Python<'_>) -> PyResult<f64> {
        warn_renamed(py, "Plant", "mass", "mass_kg")?;
        Ok(self.mass_kg())
    }

    /// Deprecated name of `dt_secs`.
    #[getter]
    fn dt(&self, py: Python<'_>) -> PyResult<f64> {
        warn_renamed(py, "Plant", "dt", "dt_secs")?;
        Ok(self.dt)
    }

    /// Deprecated name of `q0_rad`.
    #[getter]
    fn q0(&self, py: Python<'_>) -> PyResult<f64> {
        warn_renamed(py, "Plant", "q0", "q0_rad")?;
        Ok(self.q0_rad())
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
            "Plant(scenario={:?}, time_secs={:?}, state={:?})",
            self.scenario.name,
            self.time(),
            self.state()
        )
    }
}
