//! `bsmc.Plant`: the simulated link of a scenario, with its disturbances and
//! faults, stepped one control period at a time.

use std::path::PathBuf;

use bsmc_sim::{AnyPlant, FaultInjector, Scenario, Sensor, SimPlant};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use std::sync::{Mutex, MutexGuard};

use pyo3::sync::MutexExt;

use crate::convert::{load_scenario_at, override_pairs};
use crate::errors::{guard, no_panic, warn_renamed, Error};

/// The simulated Scorbot link of a scenario (deadzone on the voltage,
/// elasto-plastic friction, gravity), stepped one control period at a time;
/// or the scenario's order-n plant built from it (`motor-link`, order 3:
/// the drive's armature current; `flexible-joint`, order 4: an elastic
/// joint between the drive and the link), started as `bsmc.simulate` starts
/// it, at rest in its static equilibrium at `q0_rad`.
///
/// `step(voltage)` holds the voltage for one period `dt_secs` (zero-order
/// hold, the scenario's `plant.integrator`) and returns the measured angle. The scenario's disturbances
/// and injected faults are applied by time exactly as `bsmc.simulate` applies
/// them: at the instant t = k dt (after k steps) the link mass is the
/// scenario's mass at t (a payload change takes effect at the first instant
/// at or after its time), the voltage pulses active at t are added to the
/// voltage that `step` holds from t, and `[[faults]]` act on the reading
/// (`measure()`), the drive and the friction as in the runner, on every
/// plant. A loop of `Controller.step` and `Plant.step`
/// with the same scenario and preset reproduces `bsmc.simulate` to the bit.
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
///
/// Thread safety: a Plant may be shared between threads. Every method holds
/// an internal lock for its whole call, so concurrent calls run one after
/// another (never an exception); a thread waiting for the lock releases the
/// GIL.
#[pyclass(name = "Plant", module = "bsmc", frozen)]
#[derive(Debug)]
pub(crate) struct PyPlant {
    inner: Mutex<PlantInner>,
}

/// The state behind a `Plant`'s lock.
#[derive(Debug)]
pub(crate) struct PlantInner {
    body: AnyPlant,
    scenario: Scenario,
    k: u64,
    dt: f64,
    /// The scenario's angle sensor, read once per instant (entering it).
    sensor: Sensor,
    /// The sensor's output at this instant (before encoder faults).
    reading: f64,
    /// The scenario's `[[faults]]`, on the reading, the drive and the friction.
    injector: FaultInjector,
}

impl PyPlant {
    /// The plant, locked; waits (without the GIL) for another thread's call.
    fn lock(&self, py: Python<'_>) -> MutexGuard<'_, PlantInner> {
        // a failed step restores the state before it: the lock stays usable
        self.inner
            .lock_py_attached(py)
            .unwrap_or_else(|e| e.into_inner())
    }
}

impl PlantInner {
    fn measure(&mut self) -> f64 {
        let t = self.time();
        self.injector.reading(t, self.reading)
    }

    fn time(&self) -> f64 {
        // the runner's instants are k dt, not a running sum
        self.k as f64 * self.dt
    }

    /// What the runner sets at the start of an instant: the mass and the
    /// (fault-modified) parameters at the current time.
    fn enter_instant(&mut self) {
        let t = self.time();
        let mass = self.scenario.disturbances.mass_at(self.scenario.plant.m, t);
        if mass != self.body.mass_kg() {
            self.body.set_mass_kg(mass);
        }
        if self.injector.changes_plant() {
            // the loop's `set_friction`: a frictionless plant stays so
            self.body
                .set_friction(self.injector.plant_params(t).friction);
        }
        // the sensor takes this instant's reading, as the runner does
        self.reading = self.sensor.read(self.body.link().0);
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
                let dt = s.controller.dt_secs;
                let mut p = PlantInner {
                    body: s.any_plant(),
                    injector: FaultInjector::new(&s.faults, s.link_params(), dt),
                    dt,
                    sensor: s.sensor(),
                    reading: f64::NAN,
                    scenario: s,
                    k: 0,
                };
                p.enter_instant();
                Ok(Self {
                    inner: Mutex::new(p),
                })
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
    fn step(&self, py: Python<'_>, voltage: f64) -> PyResult<f64> {
        let mut locked = self.lock(py);
        let this = &mut *locked;
        if !voltage.is_finite() {
            return Err(PyValueError::new_err(format!(
                "voltage must be a finite number (V), got {voltage}"
            )));
        }
        guard(|| {
            let t = this.time();
            let applied = voltage + this.scenario.disturbances.voltage_at(t);
            let before = this.body.clone();
            let driven = this.injector.drive(t, applied);
            this.body.advance(driven, this.dt);
            if !this.body.is_finite() {
                this.body = before;
                return Err(Error::Runtime(format!(
                    "the plant state became non-finite at t = {t} s with {voltage} V; the step was undone"
                ))
                .into());
            }
            this.k += 1;
            this.enter_instant();
            Ok(this.measure())
        })
    }

    /// The measured angle now (rad): the scenario's sensor reading of the true
    /// angle (`[sensor]`: resolution, seeded noise, latency; taken once per
    /// instant, so repeated calls agree), through any encoder fault
    /// active now); what a controller sees. NaN during an encoder dropout.
    fn measure(&self, py: Python<'_>) -> f64 {
        let mut locked = self.lock(py);
        locked.measure()
    }

    /// The reference of the scenario at time `t` (s): (y_d, y_d_dot,
    /// y_d_ddot) in rad, rad/s, rad/s^2 for the link, followed by y_d^(3)
    /// (rad/s^3) for `motor-link` and y_d^(4) (rad/s^4) for
    /// `flexible-joint` (y_d and `order` derivatives), computed as
    /// `bsmc.simulate` computes it; the arguments `Controller.step` takes
    /// after `y`.
    fn reference_at<'py>(&self, py: Python<'py>, t: f64) -> PyResult<Bound<'py, PyTuple>> {
        let this = self.lock(py);
        let values = this.scenario.reference_values(t);
        PyTuple::new(py, values)
    }

    /// The disturbance voltage the scenario adds at time `t` (s) (V).
    fn disturbance_at(&self, py: Python<'_>, t: f64) -> f64 {
        let this = self.lock(py);
        this.scenario.disturbances.voltage_at(t)
    }

    /// Back to the initial state at t = 0.
    fn reset(&self, py: Python<'_>) {
        let mut locked = self.lock(py);
        let this = &mut *locked;
        this.body = this.scenario.any_plant();
        // a stuck encoder's held reading starts over too
        this.injector =
            FaultInjector::new(&this.scenario.faults, this.scenario.link_params(), this.dt);
        this.k = 0;
        this.sensor.reset();
        this.enter_instant();
    }

    /// The link's true state (q, v, z): angle (rad), velocity (rad/s),
    /// bristle deflection (rad) of its friction (the drive's, on
    /// `flexible-joint`). `full_state` has the rest of an order-n plant's.
    #[getter]
    fn state(&self, py: Python<'_>) -> (f64, f64, f64) {
        self.lock(py).body.link()
    }

    /// The plant's whole true state by name: `q`, `v`, `z` for the link;
    /// `q`, `v`, `i` (armature current, A), `z` for `motor-link`; `q1`,
    /// `v1` (link), `q2`, `v2` (drive, rad and rad/s), `z` for
    /// `flexible-joint`.
    #[getter]
    fn full_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (k, v) in self.lock(py).body.full_state() {
            d.set_item(k, v)?;
        }
        Ok(d)
    }

    /// The order n of the plant: 2 (the link), 3 (`motor-link`) or 4
    /// (`flexible-joint`).
    #[getter]
    fn order(&self, py: Python<'_>) -> usize {
        self.lock(py).scenario.order()
    }

    /// Simulated time (s): k dt after k steps.
    #[getter]
    fn time_secs(&self, py: Python<'_>) -> f64 {
        let this = self.lock(py);
        this.time()
    }

    /// Steps taken since construction or `reset()`.
    #[getter]
    fn steps(&self, py: Python<'_>) -> u64 {
        let this = self.lock(py);
        this.k
    }

    /// The true friction torque F_f at the current state (Nm).
    #[getter]
    fn friction_torque_nm(&self, py: Python<'_>) -> f64 {
        let this = self.lock(py);
        this.body.friction_torque()
    }

    /// The current link mass (kg), payload changes included.
    #[getter]
    fn mass_kg(&self, py: Python<'_>) -> f64 {
        let this = self.lock(py);
        this.body.mass_kg()
    }

    /// Control period T (s) that `step` holds the voltage for.
    #[getter]
    fn dt_secs(&self, py: Python<'_>) -> f64 {
        let this = self.lock(py);
        this.dt
    }

    /// Operating point q0 (rad): where the link starts, at rest.
    #[getter]
    fn q0_rad(&self, py: Python<'_>) -> f64 {
        let this = self.lock(py);
        this.scenario.q0_rad
    }

    /// Deprecated name of `time_secs`.
    #[getter(time)]
    fn deprecated_time(&self, py: Python<'_>) -> PyResult<f64> {
        warn_renamed(py, "Plant", "time", "time_secs")?;
        Ok(self.time_secs(py))
    }

    /// Deprecated name of `friction_torque_nm`.
    #[getter]
    fn friction(&self, py: Python<'_>) -> PyResult<f64> {
        warn_renamed(py, "Plant", "friction", "friction_torque_nm")?;
        Ok(self.friction_torque_nm(py))
    }

    /// Deprecated name of `mass_kg`.
    #[getter]
    fn mass(&self, py: Python<'_>) -> PyResult<f64> {
        warn_renamed(py, "Plant", "mass", "mass_kg")?;
        Ok(self.mass_kg(py))
    }

    /// Deprecated name of `dt_secs`.
    #[getter]
    fn dt(&self, py: Python<'_>) -> PyResult<f64> {
        warn_renamed(py, "Plant", "dt", "dt_secs")?;
        Ok(self.dt_secs(py))
    }

    /// Deprecated name of `q0_rad`.
    #[getter]
    fn q0(&self, py: Python<'_>) -> PyResult<f64> {
        warn_renamed(py, "Plant", "q0", "q0_rad")?;
        Ok(self.q0_rad(py))
    }

    /// Scenario name.
    #[getter]
    fn scenario(&self, py: Python<'_>) -> String {
        self.lock(py).scenario.name.clone()
    }

    /// The physical parameters (SI units) as a dict, at the current link
    /// mass (a payload change moves `mass_kg`, `inertia_kg_m2` and
    /// `gravity_torque_nm`), a friction fault's constants included on the
    /// link.
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let this = self.lock(py);
        // an order-n plant's link, drive, deadzone and friction are the
        // scenario's link constants (at the current mass)
        let (p, extra) = this.body.constants(this.scenario.link_params());
        drop(this);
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
            ("gravity_torque_nm", p.gravity_torque_peak_nm(p.mass_kg)),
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
        for (k, v) in extra {
            d.set_item(k, v)?;
        }
        d.set_item("gravity_enabled", p.gravity_enabled)?;
        Ok(d)
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        let this = self.lock(py);
        format!(
            "Plant(scenario={:?}, time_secs={:?}, state={:?})",
            this.scenario.name,
            this.time(),
            this.body.link()
        )
    }
}
