//! `bsmc.identify`: the plant's model estimated from recorded runs
//! (`bsmc identify`), as an `Identification` holding the fit.

use std::path::PathBuf;

use bsmc_sim::{
    identify_with_stop, CsvColumns, Fit, IdentifyError, IdentifyOptions, RunData, Scenario,
    PARAM_NAMES,
};
use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

use crate::convert::{load_scenario, override_pairs, real_vector};
use crate::errors::{guard, no_panic, Error};

impl From<IdentifyError> for Error {
    fn from(e: IdentifyError) -> Self {
        match e {
            IdentifyError::Scenario(s) => s.into(),
            IdentifyError::BadOption {
                option: "stick_velocity_rad_s",
                message,
            } => Error::config("min_speed", format!("min_speed {message}")),
            IdentifyError::BadOption { option, .. } => {
                let key = match option {
                    "half_width_secs" | "stride_secs" => "half_width",
                    "inertia" => "inertia",
                    other => other,
                };
                Error::config(key, e.to_string())
            }
            IdentifyError::MissingColumn { .. } => Error::config("columns", e.to_string()),
            IdentifyError::Read { .. } => Error::config("runs", e.to_string()),
            other => Error::Config {
                key: None,
                message: other.to_string(),
            },
        }
    }
}

/// The result of `bsmc.identify`: the estimated model of the link in
/// acceleration units,
/// `q'' = b_r max(V - d_r, 0) + b_l min(V - d_l, 0) - a_g cos q - a_c sgn q' - a_v q'`,
/// with standard errors and covariance (docs/IDENTIFY.md).
///
/// Attributes:
///     parameters: the seven names, in the covariance's order:
///         b_r, b_l, a_g, a_c, a_v, d_r, d_l.
///     estimates: name -> estimate, the seven and the derived b_u (the mean
///         of b_r and b_l), m_r = b_r / b_u, m_l = b_l / b_u.
///     std_errors: name -> standard error (the same names).
///     covariance: 7x7 float64 array, the parameters' covariance.
///     physical: J times each term with the inertia J: K_u (Nm/V), F_c
///         (Nm), sigma2 (Nm s/rad), tau_g (Nm).
///     inertia: the inertia J (kg m^2) taken as known.
///     condition_number, windows_used, residual_rms: fit diagnostics.
///     angle_noise_rad: the white angle noise (rad RMS) the standard errors
///         take the residuals to be.
///     runs: one dict per run (samples, windows, used, residual_rms,
///         measured_rms).
#[pyclass(name = "Identification", module = "bsmc", frozen)]
#[derive(Debug)]
pub(crate) struct PyIdentification {
    fit: Fit,
    inertia: f64,
    base: Option<Scenario>,
}

#[pymethods]
impl PyIdentification {
    /// The seven parameter names, in the covariance's order.
    #[getter]
    fn parameters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        PyTuple::new(py, PARAM_NAMES)
    }

    /// name -> estimate (the seven parameters, then b_u, m_r, m_l).
    #[getter]
    fn estimates<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for e in self.fit.estimates().iter().chain(&self.fit.derived) {
            d.set_item(e.name, e.value)?;
        }
        Ok(d)
    }

    /// name -> standard error (the names of `estimates`).
    #[getter]
    fn std_errors<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for e in self.fit.estimates().iter().chain(&self.fit.derived) {
            d.set_item(e.name, e.std_error)?;
        }
        Ok(d)
    }

    /// The 7x7 covariance of `parameters`.
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        PyArray2::from_vec2(py, &self.fit.covariance)
            .map_err(|e| Error::Internal(e.to_string()).into_pyerr(py))
    }

    /// The physical values with the inertia: K_u, F_c, sigma2, "tau_g", and
    /// "m_r K_u", "m_l K_u". "m L g", the gravity torque's name before
    /// `tau_g` (it is not a mass times a length for a uniform rod), is kept
    /// beside it for now, with the same value.
    #[getter]
    fn physical<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for r in self.fit.report_rows(self.inertia) {
            if let (Some(name), Some(v)) = (r.physical, r.physical_value) {
                d.set_item(name, v)?;
                if name == "tau_g" {
                    d.set_item("m L g", v)?;
                }
            }
        }
        Ok(d)
    }

    /// The inertia J (kg m^2) taken as known.
    #[getter]
    fn inertia(&self) -> f64 {
        self.inertia
    }

    /// Condition number of the scaled Jacobian at the optimum.
    #[getter]
    fn condition_number(&self) -> f64 {
        self.fit.condition_number
    }

    /// Windows used (the link sliding).
    #[getter]
    fn windows_used(&self) -> usize {
        self.fit.windows_used
    }

    /// Residual RMS over the windows (rad/s).
    #[getter]
    fn residual_rms(&self) -> f64 {
        self.fit.residual_rms
    }

    /// The white noise on the angle (rad RMS) that would explain the
    /// residuals, which the standard errors assume; far above the
    /// encoder's resolution / sqrt(12) it is model error, which they do not
    /// cover.
    #[getter]
    fn angle_noise_rad(&self) -> f64 {
        self.fit.angle_noise_rad
    }

    /// One dict per run.
    #[getter]
    fn runs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let l = PyList::empty(py);
        for r in &self.fit.runs {
            let d = PyDict::new(py);
            d.set_item("name", &r.name)?;
            d.set_item("samples", r.samples)?;
            d.set_item("windows", r.windows)?;
            d.set_item("used", r.used)?;
            d.set_item("residual_rms", r.residual_rms)?;
            d.set_item("measured_rms", r.measured_rms)?;
            l.append(d)?;
        }
        Ok(l)
    }

    /// The used windows as arrays, for a measured-vs-fitted plot: `run`
    /// (index), `t` (centre, s), `measured` (int w'' q dt) and `fitted`
    /// (the model's int w q'' dt), in rad/s.
    fn windows<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let w = &self.fit.window_fits;
        let d = PyDict::new(py);
        d.set_item(
            "run",
            PyArray1::from_vec(py, w.iter().map(|x| x.run as f64).collect()),
        )?;
        d.set_item("t", PyArray1::from_vec(py, w.iter().map(|x| x.t).collect()))?;
        d.set_item(
            "measured",
            PyArray1::from_vec(py, w.iter().map(|x| x.measured).collect()),
        )?;
        d.set_item(
            "fitted",
            PyArray1::from_vec(py, w.iter().map(|x| x.fitted).collect()),
        )?;
        Ok(d)
    }

    /// The fit report as `bsmc identify` prints it.
    fn report(&self) -> String {
        self.fit.render_report(self.inertia)
    }

    /// The fit as the JSON of `bsmc identify --json`.
    fn to_json(&self) -> String {
        self.fit.to_json(self.inertia).to_string()
    }

    /// The scenario TOML of `bsmc identify --toml`: with the base scenario
    /// given to `identify` (or `scenario` here), its `[plant]` stays and the
    /// identified values go into `[nominal]`; without one they are the
    /// `[plant]`. Writes it to `path` when given; returns the text, which
    /// `bsmc.simulate(path, ...)` and `bsmc.Controller(preset, path)` accept.
    ///
    /// Raises:
    ///     ConfigError: an unknown base scenario, or a scenario the values
    ///         do not make valid.
    ///     OSError: the file could not be written.
    #[pyo3(signature = (path = None, scenario = None))]
    fn to_toml(
        &self,
        py: Python<'_>,
        path: Option<PathBuf>,
        scenario: Option<PathBuf>,
    ) -> PyResult<String> {
        guard(|| {
            let base = match &scenario {
                Some(s) => Some(load_scenario(s, &[]).map_err(|e| e.into_pyerr(py))?),
                None => self.base.clone(),
            };
            let text = no_panic(|| {
                self.fit
                    .to_scenario_toml(base.as_ref(), self.inertia)
                    .map_err(Error::from)
            })
            .map_err(|e| e.into_pyerr(py))?;
            if let Some(p) = &path {
                std::fs::write(p, &text).map_err(|e| {
                    pyo3::exceptions::PyOSError::new_err(format!("{}: {e}", p.display()))
                })?;
            }
            Ok(text)
        })
    }

    fn __repr__(&self) -> String {
        let m = &self.fit.model;
        format!(
            "Identification(b_u={:.6}, a_c={:.6}, a_v={:.6}, a_g={:.6}, d_r={:.6}, d_l={:.6}, windows_used={})",
            m.b_u(),
            m.a_c,
            m.a_v,
            m.a_g,
            m.d_r,
            m.d_l,
            self.fit.windows_used
        )
    }
}

/// Private: `bsmc.identify` (the argument handling is in `bsmc/_identify.py`).
/// `runs`: each a path (str or os.PathLike) or a `(t, volts, y)` tuple of
/// 1-D arrays.
#[pyfunction]
#[pyo3(signature = (runs, columns, half_width, gravity, scenario = None, overrides = None, inertia = None, min_speed = None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn _identify(
    py: Python<'_>,
    runs: Vec<Bound<'_, PyAny>>,
    columns: (String, String, String),
    half_width: f64,
    gravity: bool,
    scenario: Option<PathBuf>,
    overrides: Option<&Bound<'_, PyAny>>,
    inertia: Option<f64>,
    min_speed: Option<f64>,
) -> PyResult<PyIdentification> {
    guard(|| {
        let cols = CsvColumns {
            time: columns.0,
            voltage: columns.1,
            angle: columns.2,
        };
        let sets = override_pairs(overrides)?;
        if scenario.is_none() && !sets.is_empty() {
            return Err(Error::config("overrides", "overrides need a base `scenario`").into());
        }
        let base = match &scenario {
            Some(s) => Some(load_scenario(s, &sets).map_err(|e| e.into_pyerr(py))?),
            None => None,
        };
        let inertia = match inertia {
            Some(j) if j.is_finite() && j > 0.0 => j,
            Some(j) => {
                return Err(Error::config(
                    "inertia",
                    format!("inertia must be a positive inertia (kg m^2), got {j}"),
                )
                .into())
            }
            None => {
                let s = base.clone().unwrap_or_default();
                s.plant.link_inertia_kg_m2()
            }
        };
        enum Item {
            Path(PathBuf),
            Arrays(Vec<f64>, Vec<f64>, Vec<f64>),
        }
        let mut items = Vec::with_capacity(runs.len());
        for (i, r) in runs.iter().enumerate() {
            if let Ok(p) = r.extract::<PathBuf>() {
                items.push(Item::Path(p));
                continue;
            }
            let tuple: (Bound<'_, PyAny>, Bound<'_, PyAny>, Bound<'_, PyAny>) =
                r.extract().map_err(|_| {
                    PyTypeError::new_err(format!(
                        "runs[{i}] must be a path or a (t, volts, y) tuple of arrays"
                    ))
                })?;
            items.push(Item::Arrays(
                real_vector(py, &format!("runs[{i}] t"), &tuple.0)?,
                real_vector(py, &format!("runs[{i}] volts"), &tuple.1)?,
                real_vector(py, &format!("runs[{i}] y"), &tuple.2)?,
            ));
        }
        let defaults = IdentifyOptions::default();
        let options = IdentifyOptions {
            half_width_secs: half_width,
            stride_secs: 0.5 * half_width,
            gravity,
            stick_velocity_rad_s: min_speed.unwrap_or(defaults.stick_velocity_rad_s),
            ..defaults
        };
        // on a worker thread, Ctrl-C stopping the fit at its next step
        let fit = crate::runs::interruptible(py, |cancel| {
            let data = items
                .into_iter()
                .enumerate()
                .map(|(i, it)| match it {
                    Item::Path(p) => RunData::load(&p, &cols),
                    Item::Arrays(t, v, y) => RunData::new(format!("runs[{i}]"), t, v, y),
                })
                .collect::<Result<Vec<_>, _>>()?;
            let stop = || cancel.load(std::sync::atomic::Ordering::Relaxed);
            Ok(identify_with_stop(&data, &options, &stop)?)
        })?;
        Ok(PyIdentification { fit, inertia, base })
    })
}
