//! Plant identification from recorded runs (`bsmc identify`): the link's
//! model in acceleration units,
//!
//! ```text
//! q'' = b_r max(V - d_r, 0) + b_l min(V - d_l, 0) - a_g cos(q) - a_c sgn(q') - a_v q'
//! ```
//!
//! estimated by least squares with standard errors, from one or more runs of
//! time, applied voltage and angle (docs/IDENTIFY.md).
//!
//! **Method: modulating functions** (integration by parts, no numeric
//! differentiation of the angle). For a window centred at `t_k` with the
//! bump `w(s) = (1 - (s/h)^2)^4` on `|s| <= h` (it and its derivative vanish
//! at the ends),
//!
//! ```text
//! int w''(t - t_k) q dt = b_r int w max(V - d_r, 0) dt + b_l int w min(V - d_l, 0) dt
//!                        - a_g int w cos q dt - a_c int w sgn(q') dt + a_v int w' q dt
//! ```
//!
//! (the viscous term moved onto `q` by one more integration by parts). The
//! angle integrals are trapezoidal sums over the samples; the voltage is a
//! zero-order hold (row `i` applies over `[t_i, t_(i+1))`), so its integrals
//! are exact: `sum_i f(V_i) int_(t_i)^(t_(i+1)) w dt`. `sgn(q')` comes from a
//! central difference over `velocity_span_secs`. A window where the link
//! sticks for more than `max_stuck_fraction` of its samples (`|q'|` below
//! `stick_velocity_rad_s`) is left out: static friction is not
//! `F_c sgn(q')`.
//!
//! The deadzone breakpoints enter nonlinearly: **separable least squares**,
//! 1-D grid searches over `d_r` and `d_l` in turn with the five linear
//! parameters solved inside, then a Gauss-Newton refinement of all seven.
//! The covariance is the Gauss-Newton one at the optimum,
//! `(J'J)^-1 J' Sigma J (J'J)^-1`, with `Sigma` the covariance of the
//! window residuals if they came from white noise on the measured angle
//! (overlapping windows share samples: their residuals are correlated,
//! strongly and negatively, in a way the windows' weights fix), its
//! variance estimated from the residuals.
//! It assumes the model structure is right and the residuals of windows
//! further apart than `2h` are uncorrelated; it does not cover the bias of
//! model error (Stribeck, presliding, unmodelled dynamics).

use std::fmt::Write as _;
use std::path::Path;

use nalgebra::{DMatrix, DVector};
use serde::Serialize;

use crate::{Scenario, SimError};

/// Number of estimated parameters.
pub const N_PARAMS: usize = 7;

/// The parameter names, in the order of [`Fit::estimates`].
pub const PARAM_NAMES: [&str; N_PARAMS] = ["b_r", "b_l", "a_g", "a_c", "a_v", "d_r", "d_l"];

/// The units of [`PARAM_NAMES`].
pub const PARAM_UNITS: [&str; N_PARAMS] = [
    "rad/s^2/V",
    "rad/s^2/V",
    "rad/s^2",
    "rad/s^2",
    "1/s",
    "V",
    "V",
];

/// What can go wrong reading runs or identifying the plant. Every message
/// is one line naming the run, column or option.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum IdentifyError {
    /// A file could not be read or parsed.
    #[error("{source_name}: {message}")]
    Read {
        /// The run (file name).
        source_name: String,
        /// What failed.
        message: String,
    },
    /// A CSV run lacks a column.
    #[error("{source_name}: no column `{column}` (it has: {available}); name it with the column options")]
    MissingColumn {
        /// The run.
        source_name: String,
        /// The column asked for.
        column: String,
        /// The header's columns.
        available: String,
    },
    /// The run's arrays differ in length.
    #[error(
        "{source_name}: t, volts and y must have one value per sample (got {t}, {volts}, {y})"
    )]
    LengthMismatch {
        /// The run.
        source_name: String,
        /// Length of `t`.
        t: usize,
        /// Length of `volts`.
        volts: usize,
        /// Length of `y`.
        y: usize,
    },
    /// A NaN or infinite value.
    #[error("{source_name}: sample {row}: {column} is not finite")]
    NonFinite {
        /// The run.
        source_name: String,
        /// Which array.
        column: &'static str,
        /// 0-based sample.
        row: usize,
    },
    /// Time does not increase strictly.
    #[error("{source_name}: sample {row}: time does not increase ({previous} then {time} s)")]
    TimeNotIncreasing {
        /// The run.
        source_name: String,
        /// 0-based sample.
        row: usize,
        /// The previous time (s).
        previous: f64,
        /// This time (s).
        time: f64,
    },
    /// Too few samples for one modulating window.
    #[error("{source_name}: {duration_secs:.3} s ({samples} samples) is too short: one window needs {needed_secs:.3} s and 20 samples")]
    TooShort {
        /// The run.
        source_name: String,
        /// Its duration (s).
        duration_secs: f64,
        /// Its samples.
        samples: usize,
        /// What one window needs (s).
        needed_secs: f64,
    },
    /// Too few windows in which the link slides.
    #[error("no motion: {usable} of {total} windows have the link sliding (|q'| >= {stick_velocity} rad/s); at least {needed} are needed (a run that moves, e.g. `bsmc excite`)")]
    NoMotion {
        /// Usable windows.
        usable: usize,
        /// All windows.
        total: usize,
        /// The minimum.
        needed: usize,
        /// The sticking threshold (rad/s).
        stick_velocity: f64,
    },
    /// The data do not determine a parameter.
    #[error("`{parameter}` is not identifiable from these runs: {reason}")]
    NotIdentifiable {
        /// The parameter.
        parameter: &'static str,
        /// Why, and what run would help.
        reason: String,
    },
    /// An option out of range.
    #[error("invalid option `{option}`: {message}")]
    BadOption {
        /// The option.
        option: &'static str,
        /// Why.
        message: String,
    },
    /// Building or writing the scenario failed.
    #[error(transparent)]
    Scenario(#[from] SimError),
}

/// One recorded run: time, applied voltage and measured angle per sample.
#[derive(Clone, Debug, PartialEq)]
pub struct RunData {
    /// A name for messages (the file).
    pub name: String,
    /// Sample times (s), strictly increasing.
    pub t: Vec<f64>,
    /// Voltage applied over `[t_i, t_(i+1))` (V).
    pub volts: Vec<f64>,
    /// Measured angle at `t_i` (rad).
    pub y: Vec<f64>,
}

/// The column names of a CSV run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CsvColumns {
    /// Time (s). Default `t`.
    pub time: String,
    /// Applied voltage (V). Default `voltage`.
    pub voltage: String,
    /// Angle (rad). Default `y`.
    pub angle: String,
}

impl Default for CsvColumns {
    /// The columns of `bsmc run --csv`: `t`, `voltage`, `y`.
    fn default() -> Self {
        Self {
            time: "t".into(),
            voltage: "voltage".into(),
            angle: "y".into(),
        }
    }
}

impl RunData {
    /// A run from arrays, checked: equal lengths, finite values, strictly
    /// increasing time.
    pub fn new(
        name: impl Into<String>,
        t: Vec<f64>,
        volts: Vec<f64>,
        y: Vec<f64>,
    ) -> Result<Self, IdentifyError> {
        let name = name.into();
        if t.len() != volts.len() || t.len() != y.len() {
            return Err(IdentifyError::LengthMismatch {
                source_name: name,
                t: t.len(),
                volts: volts.len(),
                y: y.len(),
            });
        }
        for (column, xs) in [("t", &t), ("volts", &volts), ("y", &y)] {
            if let Some(row) = xs.iter().position(|x| !x.is_finite()) {
                return Err(IdentifyError::NonFinite {
                    source_name: name,
                    column,
                    row,
                });
            }
        }
        if let Some(i) = t.windows(2).position(|w| w[1] <= w[0]) {
            return Err(IdentifyError::TimeNotIncreasing {
                source_name: name,
                row: i + 1,
                previous: t[i],
                time: t[i + 1],
            });
        }
        Ok(Self { name, t, volts, y })
    }

    /// Reads a run: a bsmc MCAP log (`.mcap`) or else a CSV file.
    pub fn load(path: &Path, columns: &CsvColumns) -> Result<Self, IdentifyError> {
        if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
        {
            Self::from_mcap(path)
        } else {
            Self::from_csv(path, columns)
        }
    }

    /// Reads a CSV run with a header row (`#` starts a comment line).
    pub fn from_csv(path: &Path, columns: &CsvColumns) -> Result<Self, IdentifyError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| IdentifyError::Read {
            source_name: name.clone(),
            message: e.to_string(),
        })?;
        Self::from_csv_text(&name, &text, columns)
    }

    /// Parses CSV text (see [`RunData::from_csv`]).
    pub fn from_csv_text(
        name: &str,
        text: &str,
        columns: &CsvColumns,
    ) -> Result<Self, IdentifyError> {
        let read = |message: String| IdentifyError::Read {
            source_name: name.to_string(),
            message,
        };
        let mut reader = csv::ReaderBuilder::new()
            .comment(Some(b'#'))
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let header = reader
            .headers()
            .map_err(|e| read(format!("header: {e}")))?
            .clone();
        let find = |col: &str| {
            header
                .iter()
                .position(|h| h == col)
                .ok_or_else(|| IdentifyError::MissingColumn {
                    source_name: name.to_string(),
                    column: col.to_string(),
                    available: header.iter().collect::<Vec<_>>().join(", "),
                })
        };
        let (it, iv, iy) = (
            find(&columns.time)?,
            find(&columns.voltage)?,
            find(&columns.angle)?,
        );
        let (mut t, mut v, mut y) = (Vec::new(), Vec::new(), Vec::new());
        for (row, rec) in reader.records().enumerate() {
            let rec = rec.map_err(|e| read(format!("row {}: {e}", row + 1)))?;
            let get = |i: usize, col: &str| -> Result<f64, IdentifyError> {
                let s = rec.get(i).unwrap_or("");
                s.parse::<f64>()
                    .map_err(|_| read(format!("row {}: `{col}` = {s:?} is not a number", row + 1)))
            };
            t.push(get(it, &columns.time)?);
            v.push(get(iv, &columns.voltage)?);
            y.push(get(iy, &columns.angle)?);
        }
        Self::new(name, t, v, y)
    }

    /// Reads a bsmc MCAP log: the angle from `/bsmc/measurement` (`y`), the
    /// applied voltage from `/bsmc/control` (`voltage`), paired by log
    /// time; time counts from the first pair.
    pub fn from_mcap(path: &Path) -> Result<Self, IdentifyError> {
        use bsmc_log::AnyRecord;
        let name = path.display().to_string();
        let read = |message: String| IdentifyError::Read {
            source_name: name.clone(),
            message,
        };
        let bytes = std::fs::read(path).map_err(|e| read(e.to_string()))?;
        let stream = mcap::MessageStream::new(&bytes).map_err(|e| read(e.to_string()))?;
        let mut ys: Vec<(u64, f64)> = Vec::new();
        let mut vs: Vec<(u64, f64)> = Vec::new();
        for m in stream {
            let m = m.map_err(|e| read(e.to_string()))?;
            let topic = m.channel.topic.as_str();
            if topic != "/bsmc/measurement" && topic != "/bsmc/control" {
                continue;
            }
            let rec = AnyRecord::decode(topic, &m.channel.message_encoding, &m.data)
                .map_err(|e| read(e.to_string()))?;
            match rec {
                AnyRecord::Measurement(r) => ys.push((m.log_time, r.y)),
                AnyRecord::Control(r) => vs.push((m.log_time, r.voltage)),
                _ => {}
            }
        }
        if ys.is_empty() || vs.is_empty() {
            return Err(read(format!(
                "no messages on /bsmc/measurement ({}) or /bsmc/control ({}): not a bsmc run log",
                ys.len(),
                vs.len()
            )));
        }
        ys.sort_by_key(|p| p.0);
        vs.sort_by_key(|p| p.0);
        let mut t = Vec::with_capacity(ys.len());
        let mut volts = Vec::with_capacity(ys.len());
        let mut y = Vec::with_capacity(ys.len());
        let mut j = 0usize;
        let t0 = ys[0].0;
        for (lt, yv) in ys {
            while j < vs.len() && vs[j].0 < lt {
                j += 1;
            }
            if let Some((vt, v)) = vs.get(j) {
                if *vt == lt {
                    t.push((lt - t0) as f64 * 1e-9);
                    volts.push(*v);
                    y.push(yv);
                }
            }
        }
        Self::new(name, t, volts, y)
    }

    /// Duration (s).
    pub fn duration_secs(&self) -> f64 {
        match (self.t.first(), self.t.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }
}

/// The link's model in acceleration units (the parameters of
/// [`PARAM_NAMES`]): what [`identify`] estimates, and the truth of a
/// scenario for comparison ([`AccelModel::of_plant`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct AccelModel {
    /// Right slope times the gain, `m_r K_u / J` (rad/s^2 per V).
    pub b_r: f64,
    /// Left slope times the gain, `m_l K_u / J` (rad/s^2 per V).
    pub b_l: f64,
    /// Gravity amplitude `m L g / J` (rad/s^2).
    pub a_g: f64,
    /// Coulomb friction `F_c / J` (rad/s^2).
    pub a_c: f64,
    /// Viscous friction `sigma2 / J` (1/s).
    pub a_v: f64,
    /// Right breakpoint (V).
    pub d_r: f64,
    /// Left breakpoint (V).
    pub d_l: f64,
}

impl AccelModel {
    /// The model of a scenario's `[plant]` (`nominal = false`) or of what its
    /// controller believes (`[nominal]` over `[plant]`, `nominal = true`).
    pub fn of_scenario(s: &Scenario, nominal: bool) -> Self {
        let p = if nominal {
            s.nominal_link_params()
        } else {
            s.link_params()
        };
        let j = p.inertia_kg_m2(p.mass_kg);
        let ku = p.torque_gain();
        let g = if p.gravity_enabled {
            p.mass_kg * p.length_m * p.gravity_m_s2 / j
        } else {
            0.0
        };
        Self {
            b_r: p.deadzone.m_r * ku / j,
            b_l: p.deadzone.m_l * ku / j,
            a_g: g,
            a_c: p.friction.stribeck.f_c / j,
            a_v: p.friction.sigma2 / j,
            d_r: p.deadzone.d_r_volts,
            d_l: p.deadzone.d_l_volts,
        }
    }

    /// The model of a scenario's `[plant]`.
    pub fn of_plant(s: &Scenario) -> Self {
        Self::of_scenario(s, false)
    }

    /// Nominal input gain `b_u = (b_r + b_l) / 2`.
    pub fn b_u(&self) -> f64 {
        0.5 * (self.b_r + self.b_l)
    }

    /// The parameters in [`PARAM_NAMES`] order.
    pub fn to_array(&self) -> [f64; N_PARAMS] {
        [
            self.b_r, self.b_l, self.a_g, self.a_c, self.a_v, self.d_r, self.d_l,
        ]
    }

    /// From the [`PARAM_NAMES`] order.
    pub fn from_array(p: [f64; N_PARAMS]) -> Self {
        Self {
            b_r: p[0],
            b_l: p[1],
            a_g: p[2],
            a_c: p[3],
            a_v: p[4],
            d_r: p[5],
            d_l: p[6],
        }
    }

    /// The model's acceleration at angle `q`, velocity `v`, voltage `volts`.
    pub fn acceleration(&self, q: f64, v: f64, volts: f64) -> f64 {
        self.b_r * (volts - self.d_r).max(0.0) + self.b_l * (volts - self.d_l).min(0.0)
            - self.a_g * q.cos()
            - self.a_c * sgn(v)
            - self.a_v * v
    }
}

fn sgn(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Options of [`identify`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct IdentifyOptions {
    /// Half-width `h` of the modulating windows (s).
    pub half_width_secs: f64,
    /// Spacing of the window centres (s).
    pub stride_secs: f64,
    /// Span of the central difference giving `sgn(q')` (s).
    pub velocity_span_secs: f64,
    /// `|q'|` below which the link counts as sticking (rad/s).
    pub stick_velocity_rad_s: f64,
    /// A window with more sticking samples than this fraction is left out.
    pub max_stuck_fraction: f64,
    /// Estimate the gravity term (`false`: `a_g = 0`, a rig without gravity).
    pub gravity: bool,
    /// The breakpoint searches cover `[0, max_deadzone_volts]` and
    /// `[-max_deadzone_volts, 0]` (V).
    pub max_deadzone_volts: f64,
}

impl Default for IdentifyOptions {
    fn default() -> Self {
        Self {
            half_width_secs: 0.1,
            stride_secs: 0.05,
            velocity_span_secs: 0.04,
            stick_velocity_rad_s: 0.01,
            max_stuck_fraction: 0.05,
            gravity: true,
            max_deadzone_volts: 2.0,
        }
    }
}

impl IdentifyOptions {
    fn check(&self) -> Result<(), IdentifyError> {
        let bad = |option: &'static str, message: &str| {
            Err(IdentifyError::BadOption {
                option,
                message: message.to_string(),
            })
        };
        let pos = |x: f64| x.is_finite() && x > 0.0;
        if !pos(self.half_width_secs) {
            return bad("half_width_secs", "must be a positive duration (s)");
        }
        if !pos(self.stride_secs) {
            return bad("stride_secs", "must be a positive duration (s)");
        }
        if !pos(self.velocity_span_secs) {
            return bad("velocity_span_secs", "must be a positive duration (s)");
        }
        if !(self.stick_velocity_rad_s.is_finite() && self.stick_velocity_rad_s >= 0.0) {
            return bad("stick_velocity_rad_s", "must be >= 0 (rad/s)");
        }
        if !(0.0..=1.0).contains(&self.max_stuck_fraction) {
            return bad("max_stuck_fraction", "must be in [0, 1]");
        }
        if !pos(self.max_deadzone_volts) {
            return bad("max_deadzone_volts", "must be positive (V)");
        }
        Ok(())
    }
}

/// One modulating window of the fit: its left-hand side (the measured
/// `int w'' q dt`) and the fitted right-hand side.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct WindowFit {
    /// Index of the run in the input list.
    pub run: usize,
    /// Window centre (s, the run's clock).
    pub t: f64,
    /// `int w'' q dt`, i.e. `int w q'' dt` measured (rad/s).
    pub measured: f64,
    /// The model's `int w q'' dt` at the estimates (rad/s).
    pub fitted: f64,
}

/// Per-run summary of the fit.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunSummary {
    /// The run's name.
    pub name: String,
    /// Samples.
    pub samples: usize,
    /// Windows that fit inside the run.
    pub windows: usize,
    /// Windows used (the link sliding).
    pub used: usize,
    /// Residual RMS over its used windows (rad/s).
    pub residual_rms: f64,
    /// RMS of its measured window values (rad/s).
    pub measured_rms: f64,
}

/// An estimate with its standard error.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Estimate {
    /// The name.
    pub name: &'static str,
    /// The estimate.
    pub value: f64,
    /// Its standard error.
    pub std_error: f64,
    /// The unit.
    pub unit: &'static str,
}

/// The result of [`identify`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Fit {
    /// The estimates.
    pub model: AccelModel,
    /// Standard errors in [`PARAM_NAMES`] order.
    pub std_errors: [f64; N_PARAMS],
    /// Covariance (row-major, [`PARAM_NAMES`] order).
    pub covariance: Vec<Vec<f64>>,
    /// `b_u`, `m_r`, `m_l` with standard errors (delta method).
    pub derived: Vec<Estimate>,
    /// Windows used in all.
    pub windows_used: usize,
    /// Condition number of the scaled Jacobian at the optimum.
    pub condition_number: f64,
    /// Residual RMS over the used windows (rad/s).
    pub residual_rms: f64,
    /// The white noise on the angle that would explain the residuals (rad
    /// RMS): what the standard errors assume. An ideal encoder of
    /// resolution `r` gives `r / sqrt(12)`; much more means model error,
    /// which the standard errors do not cover.
    pub angle_noise_rad: f64,
    /// Per run.
    pub runs: Vec<RunSummary>,
    /// Every used window (for the measured-vs-fitted figure).
    pub window_fits: Vec<WindowFit>,
    /// The options used.
    pub options: IdentifyOptions,
}

impl Fit {
    /// The seven estimates with their standard errors.
    pub fn estimates(&self) -> Vec<Estimate> {
        let p = self.model.to_array();
        (0..N_PARAMS)
            .map(|i| Estimate {
                name: PARAM_NAMES[i],
                value: p[i],
                std_error: self.std_errors[i],
                unit: PARAM_UNITS[i],
            })
            .collect()
    }

    /// A derived quantity by name (`b_u`, `m_r`, `m_l`).
    pub fn derived(&self, name: &str) -> Option<Estimate> {
        self.derived.iter().copied().find(|e| e.name == name)
    }

    /// A scenario carrying the identified plant, with the inertia `J`
    /// (kg m^2) taken as known: `a_g = m L g / J` with `J = m L^2 / 3` gives
    /// `L = 3 g / a_g`, `m = 3 J / L^2`; `k_t = b_u J R_m / n` (keeping `n`,
    /// `R_m`); `F_c = J a_c`, `sigma2 = J a_v`, `F_s = F_c` times the base's
    /// `F_s / F_c`; `m_r = b_r / b_u`, `m_l = b_l / b_u`, `d_r`, `d_l`.
    ///
    /// With a `base`, its `[plant]` stays (the truth of a simulation) and the
    /// values go into `[nominal]` (the controller's model); without one
    /// they go into the `[plant]` of a default scenario. Without gravity in
    /// the fit (`a_g = 0`) `m` and `L` are not written (the base's stay).
    pub fn to_scenario(
        &self,
        base: Option<&Scenario>,
        inertia_kg_m2: f64,
    ) -> Result<Scenario, IdentifyError> {
        if !(inertia_kg_m2.is_finite() && inertia_kg_m2 > 0.0) {
            return Err(IdentifyError::BadOption {
                option: "inertia",
                message: format!("{inertia_kg_m2} is not a positive inertia (kg m^2)"),
            });
        }
        let mut s = base.cloned().unwrap_or_default();
        let p = s.plant;
        let j = inertia_kg_m2;
        let m = &self.model;
        let b_u = m.b_u();
        let k_t = b_u * j * p.R_m / p.n;
        let f_c = j * m.a_c;
        let ratio = if p.F_c > 0.0 { p.F_s / p.F_c } else { 1.0 };
        let geometry = (m.a_g > 0.0).then(|| {
            let l = 3.0 * p.g / m.a_g;
            (3.0 * j / (l * l), l)
        });
        if let Some(base_name) = base.map(|b| b.name.clone()) {
            let n = &mut s.nominal;
            if let Some((mass, l)) = geometry {
                n.m = Some(mass);
                n.L = Some(l);
            } else {
                // J fixed with the base's L: m = 3 J / L^2
                n.m = Some(3.0 * j / (p.L * p.L));
            }
            n.k_t = Some(k_t);
            n.F_c = Some(f_c);
            n.F_s = Some(f_c * ratio);
            n.sigma2 = Some(j * m.a_v);
            n.m_r = Some(m.b_r / b_u);
            n.m_l = Some(m.b_l / b_u);
            n.d_r = Some(m.d_r);
            n.d_l = Some(m.d_l);
            s.description = format!(
                "{base_name} with the controller's model ([nominal]) identified by bsmc identify"
            );
        } else {
            let pl = &mut s.plant;
            if let Some((mass, l)) = geometry {
                pl.m = mass;
                pl.L = l;
            } else {
                pl.m = 3.0 * j / (pl.L * pl.L);
                pl.gravity = false;
            }
            pl.k_t = k_t;
            pl.F_c = f_c;
            pl.F_s = f_c * ratio;
            pl.sigma2 = j * m.a_v;
            pl.m_r = m.b_r / b_u;
            pl.m_l = m.b_l / b_u;
            pl.d_r = m.d_r;
            pl.d_l = m.d_l;
            s.name = "identified".into();
            s.description = "the plant identified by bsmc identify".into();
        }
        s.validate()?;
        Ok(s)
    }

    /// [`Fit::to_scenario`] as TOML text, with a comment header giving the
    /// estimates and their standard errors.
    pub fn to_scenario_toml(
        &self,
        base: Option<&Scenario>,
        inertia_kg_m2: f64,
    ) -> Result<String, IdentifyError> {
        let s = self.to_scenario(base, inertia_kg_m2)?;
        let mut out = String::from("# Written by `bsmc identify` (docs/IDENTIFY.md).\n");
        out.push_str(&format!(
            "# inertia J = {inertia_kg_m2} kg m^2 (taken as known)\n"
        ));
        for e in self.estimates().iter().chain(self.derived.iter()) {
            out.push_str(&format!(
                "# {:<4} = {:>12.6} +- {:.6} {}\n",
                e.name, e.value, e.std_error, e.unit
            ));
        }
        out.push_str(&s.to_toml()?);
        Ok(out)
    }
}

/// One estimate with its physical equivalent given the inertia `J`.
#[derive(Clone, Debug, Serialize)]
pub struct ReportRow {
    /// The parameter (`b_u`, `a_c`, ...).
    pub name: &'static str,
    /// The estimate (acceleration units).
    pub value: f64,
    /// Its standard error.
    pub std_error: f64,
    /// The unit.
    pub unit: &'static str,
    /// The physical quantity it gives with `J` (`K_u`, `F_c`, ...), if any.
    pub physical: Option<&'static str>,
    /// Its value.
    pub physical_value: Option<f64>,
    /// Its standard error.
    pub physical_std_error: Option<f64>,
    /// Its unit.
    pub physical_unit: Option<&'static str>,
}

impl Fit {
    /// The rows of the report: every estimate, then the derived `b_u`, `m_r`,
    /// `m_l`, with `J` times each acceleration-unit term (`K_u = J b_u` in Nm/V,
    /// `F_c = J a_c` in Nm, `sigma2 = J a_v` in Nm s/rad, `m L g = J a_g` in Nm).
    pub fn report_rows(&self, inertia_kg_m2: f64) -> Vec<ReportRow> {
        let fit = self;
        let j = inertia_kg_m2;
        let phys = |name: &str| -> Option<(&'static str, f64, &'static str)> {
            match name {
                "b_r" => Some(("m_r K_u", j, "Nm/V")),
                "b_l" => Some(("m_l K_u", j, "Nm/V")),
                "b_u" => Some(("K_u", j, "Nm/V")),
                "a_g" => Some(("m L g", j, "Nm")),
                "a_c" => Some(("F_c", j, "Nm")),
                "a_v" => Some(("sigma2", j, "Nm s/rad")),
                _ => None,
            }
        };
        fit.estimates()
            .into_iter()
            .chain(fit.derived.iter().copied())
            .map(|e| {
                let p = phys(e.name);
                ReportRow {
                    name: e.name,
                    value: e.value,
                    std_error: e.std_error,
                    unit: e.unit,
                    physical: p.map(|p| p.0),
                    physical_value: p.map(|p| p.1 * e.value),
                    physical_std_error: p.map(|p| p.1 * e.std_error),
                    physical_unit: p.map(|p| p.2),
                }
            })
            .collect()
    }

    /// The fit report as text.
    pub fn render_report(&self, inertia_kg_m2: f64) -> String {
        let fit = self;
        let mut s = String::new();
        let _ = writeln!(
        s,
        "model  q'' = b_r max(V - d_r, 0) + b_l min(V - d_l, 0) - a_g cos q - a_c sgn q' - a_v q'"
    );
        let _ = writeln!(
        s,
        "method modulating functions (h = {} s, every {} s), separable least squares + Gauss-Newton",
        fit.options.half_width_secs, fit.options.stride_secs
    );
        for r in &fit.runs {
            let _ = writeln!(
            s,
            "run    {}: {} samples, {} of {} windows used (the link sliding), residual {:.3e} of {:.3e} rad/s RMS",
            r.name, r.samples, r.used, r.windows, r.residual_rms, r.measured_rms
        );
        }
        let _ = writeln!(
            s,
            "fit    {} windows, condition number {:.1}, inertia J = {} kg m^2 (taken as known)",
            fit.windows_used, fit.condition_number, inertia_kg_m2
        );
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "{:<5} {:>12} {:>11} {:<10}   {:<8} {:>11} {:>10} unit",
            "param", "estimate", "std err", "unit", "physical", "value", "std err"
        );
        for r in fit.report_rows(inertia_kg_m2) {
            let _ = write!(
                s,
                "{:<5} {:>12.6} {:>11.3e} {:<10}",
                r.name, r.value, r.std_error, r.unit
            );
            if let (Some(p), Some(v), Some(e), Some(u)) = (
                r.physical,
                r.physical_value,
                r.physical_std_error,
                r.physical_unit,
            ) {
                let _ = write!(s, "   {p:<8} {v:>11.6} {e:>10.3e} {u}");
            }
            let _ = writeln!(s);
        }
        let _ = writeln!(s);
        let _ = writeln!(
        s,
        "std errors: Gauss-Newton covariance at the optimum, the residuals taken as white noise on the angle \
         of {:.2e} rad RMS (what explains them; an encoder of resolution r gives r/sqrt(12)); \
         they do not cover model error (static friction, Stribeck, unmodelled dynamics)",
        fit.angle_noise_rad
    );
        s
    }

    /// The fit as one JSON value: estimates, standard errors, the covariance
    /// (in [`PARAM_NAMES`] order), derived values, per-run summaries.
    pub fn to_json(&self, inertia_kg_m2: f64) -> serde_json::Value {
        let fit = self;
        serde_json::json!({
            "parameters": PARAM_NAMES,
            "estimates": fit.report_rows(inertia_kg_m2),
            "model": fit.model,
            "std_errors": fit.std_errors,
            "covariance": fit.covariance,
            "inertia_kg_m2": inertia_kg_m2,
            "windows_used": fit.windows_used,
            "condition_number": fit.condition_number,
            "residual_rms": fit.residual_rms,
        "angle_noise_rad": fit.angle_noise_rad,
            "runs": fit.runs,
            "options": fit.options,
        })
    }
}

/// Samples of one window: the angle integrals' weights and the voltage's.
struct Window {
    run: usize,
    t: f64,
    lhs: f64,
    /// `int w cos q dt`.
    cos: f64,
    /// `int w sgn(q') dt`.
    sgn: f64,
    /// `int w' q dt`.
    visc: f64,
    /// Range into [`Design::zoh`].
    zoh: std::ops::Range<usize>,
    /// Range into [`Design::angle`].
    angle: std::ops::Range<usize>,
}

/// All windows of all runs.
struct Design {
    windows: Vec<Window>,
    /// `(V_i, int_(t_i)^(t_(i+1)) w dt)` of every window.
    zoh: Vec<(f64, f64)>,
    /// How each window's sums depend on each angle sample: `(sample,
    /// d lhs / d q_i, d visc / d q_i, d cos / d q_i)`.
    angle: Vec<(usize, f64, f64, f64)>,
    gravity: bool,
}

/// `w(u) = (1 - u^2)^4`, `u = s / h`.
fn bump(u: f64) -> f64 {
    if u.abs() >= 1.0 {
        0.0
    } else {
        let a = 1.0 - u * u;
        a * a * a * a
    }
}

/// `dw/ds`.
fn bump_d1(u: f64, h: f64) -> f64 {
    if u.abs() >= 1.0 {
        0.0
    } else {
        let a = 1.0 - u * u;
        -8.0 * u * a * a * a / h
    }
}

/// `d^2w/ds^2`.
fn bump_d2(u: f64, h: f64) -> f64 {
    if u.abs() >= 1.0 {
        0.0
    } else {
        let a = 1.0 - u * u;
        a * a * (56.0 * u * u - 8.0) / (h * h)
    }
}

/// `int_(-1)^u (1 - x^2)^4 dx` (u clipped to [-1, 1]).
fn bump_integral(u: f64) -> f64 {
    let u = u.clamp(-1.0, 1.0);
    let f = |x: f64| {
        let x2 = x * x;
        x * (1.0 + x2 * (-4.0 / 3.0 + x2 * (6.0 / 5.0 + x2 * (-4.0 / 7.0 + x2 / 9.0))))
    };
    f(u) - f(-1.0)
}

/// Central-difference velocity over `m` samples each side.
fn smoothed_velocity(t: &[f64], y: &[f64], m: usize) -> Vec<f64> {
    let n = t.len();
    (0..n)
        .map(|i| {
            let a = i.saturating_sub(m);
            let b = (i + m).min(n - 1);
            if b > a {
                (y[b] - y[a]) / (t[b] - t[a])
            } else {
                0.0
            }
        })
        .collect()
}

fn build_design(
    runs: &[RunData],
    o: &IdentifyOptions,
) -> Result<(Design, Vec<usize>), IdentifyError> {
    let h = o.half_width_secs;
    let mut windows = Vec::new();
    let mut zoh = Vec::new();
    let mut angle = Vec::new();
    let mut totals = Vec::new();
    for (r, run) in runs.iter().enumerate() {
        let n = run.t.len();
        let dur = run.duration_secs();
        if n < 20 || dur < 2.0 * h {
            return Err(IdentifyError::TooShort {
                source_name: run.name.clone(),
                duration_secs: dur,
                samples: n,
                needed_secs: 2.0 * h,
            });
        }
        let dt = dur / (n - 1) as f64;
        if 2.0 * h < 10.0 * dt {
            return Err(IdentifyError::BadOption {
                option: "half_width_secs",
                message: format!(
                    "{h} s: a window needs at least 10 samples ({}: one every {dt:.3e} s on average)",
                    run.name
                ),
            });
        }
        let m = ((0.5 * o.velocity_span_secs / dt).round() as usize).max(1);
        let vel = smoothed_velocity(&run.t, &run.y, m);
        let (t, q, volts) = (&run.t, &run.y, &run.volts);
        let mut total = 0usize;
        let mut tc = t[0] + h;
        let mut lo = 0usize;
        while tc + h <= t[n - 1] {
            total += 1;
            while lo + 1 < n && t[lo + 1] <= tc - h {
                lo += 1;
            }
            // samples lo ..= hi cover [tc - h, tc + h]
            let mut hi = lo;
            while hi + 1 < n && t[hi] < tc + h {
                hi += 1;
            }
            let inside = (lo..=hi).filter(|&i| (t[i] - tc).abs() < h).count();
            let stuck = (lo..=hi)
                .filter(|&i| (t[i] - tc).abs() < h && vel[i].abs() < o.stick_velocity_rad_s)
                .count();
            if inside >= 5 && (stuck as f64) <= o.max_stuck_fraction * inside as f64 {
                let (mut lhs, mut cs, mut sg, mut vi) = (0.0, 0.0, 0.0, 0.0);
                let start = zoh.len();
                let a_start = angle.len();
                // trapezoid weights of the samples lo ..= hi
                let mut trap = vec![0.0; hi - lo + 1];
                for i in lo..hi {
                    let dt_i = t[i + 1] - t[i];
                    trap[i - lo] += 0.5 * dt_i;
                    trap[i + 1 - lo] += 0.5 * dt_i;
                }
                for (j, tw) in trap.iter().enumerate() {
                    let i = lo + j;
                    let u = (t[i] - tc) / h;
                    if u.abs() < 1.0 {
                        angle.push((
                            i,
                            tw * bump_d2(u, h),
                            tw * bump_d1(u, h),
                            -tw * bump(u) * q[i].sin(),
                        ));
                    }
                }
                for i in lo..hi {
                    let (ua, ub) = ((t[i] - tc) / h, (t[i + 1] - tc) / h);
                    let dt_i = t[i + 1] - t[i];
                    let tr = |fa: f64, fb: f64| 0.5 * (fa + fb) * dt_i;
                    lhs += tr(bump_d2(ua, h) * q[i], bump_d2(ub, h) * q[i + 1]);
                    cs += tr(bump(ua) * q[i].cos(), bump(ub) * q[i + 1].cos());
                    sg += tr(bump(ua) * sgn(vel[i]), bump(ub) * sgn(vel[i + 1]));
                    vi += tr(bump_d1(ua, h) * q[i], bump_d1(ub, h) * q[i + 1]);
                    let wz = h * (bump_integral(ub) - bump_integral(ua));
                    if wz != 0.0 {
                        zoh.push((volts[i], wz));
                    }
                }
                windows.push(Window {
                    run: r,
                    t: tc,
                    lhs,
                    cos: cs,
                    sgn: sg,
                    visc: vi,
                    zoh: start..zoh.len(),
                    angle: a_start..angle.len(),
                });
            }
            tc += o.stride_secs;
        }
        totals.push(total);
    }
    Ok((
        Design {
            windows,
            zoh,
            angle,
            gravity: o.gravity,
        },
        totals,
    ))
}

impl Design {
    /// Number of linear parameters (without gravity: 4).
    fn n_linear(&self) -> usize {
        if self.gravity {
            5
        } else {
            4
        }
    }

    /// The deadzone columns of window `w`.
    fn dz_columns(&self, w: &Window, d_r: f64, d_l: f64) -> (f64, f64) {
        let (mut a, mut b) = (0.0, 0.0);
        for &(v, wz) in &self.zoh[w.zoh.clone()] {
            if v > d_r {
                a += wz * (v - d_r);
            }
            if v < d_l {
                b += wz * (v - d_l);
            }
        }
        (a, b)
    }

    /// `d(col_br)/d(d_r)` and `d(col_bl)/d(d_l)` of window `w`.
    fn dz_slopes(&self, w: &Window, d_r: f64, d_l: f64) -> (f64, f64) {
        let (mut a, mut b) = (0.0, 0.0);
        for &(v, wz) in &self.zoh[w.zoh.clone()] {
            if v > d_r {
                a -= wz;
            }
            if v < d_l {
                b -= wz;
            }
        }
        (a, b)
    }

    /// The linear regressor row of window `w` (`b_r, b_l, [a_g,] a_c, a_v`).
    fn row(&self, w: &Window, d_r: f64, d_l: f64) -> [f64; 5] {
        let (a, b) = self.dz_columns(w, d_r, d_l);
        if self.gravity {
            [a, b, -w.cos, -w.sgn, w.visc]
        } else {
            [a, b, -w.sgn, w.visc, 0.0]
        }
    }

    /// The linear parameters solved for fixed breakpoints, and the residual
    /// sum of squares; `None` when the normal equations are singular.
    fn solve_linear(&self, d_r: f64, d_l: f64) -> Option<([f64; 5], f64)> {
        let k = self.n_linear();
        let n = self.windows.len();
        let mut a = DMatrix::<f64>::zeros(n, k);
        let mut b = DVector::<f64>::zeros(n);
        for (i, w) in self.windows.iter().enumerate() {
            let r = self.row(w, d_r, d_l);
            for j in 0..k {
                a[(i, j)] = r[j];
            }
            b[i] = w.lhs;
        }
        let (theta, _) = lstsq(&a, &b)?;
        let mut out = [0.0; 5];
        for j in 0..k {
            out[j] = theta[j];
        }
        let res = &b - &a * &theta;
        Some((out, res.norm_squared()))
    }

    /// The full parameter vector from linear parameters and breakpoints.
    fn params(&self, lin: &[f64; 5], d_r: f64, d_l: f64) -> [f64; N_PARAMS] {
        if self.gravity {
            [lin[0], lin[1], lin[2], lin[3], lin[4], d_r, d_l]
        } else {
            [lin[0], lin[1], 0.0, lin[2], lin[3], d_r, d_l]
        }
    }

    /// Residuals `lhs - model` of every window at `p`.
    fn residuals(&self, p: &[f64; N_PARAMS]) -> DVector<f64> {
        DVector::from_iterator(
            self.windows.len(),
            self.windows.iter().map(|w| w.lhs - self.predict(w, p)),
        )
    }

    fn predict(&self, w: &Window, p: &[f64; N_PARAMS]) -> f64 {
        let (a, b) = self.dz_columns(w, p[5], p[6]);
        p[0] * a + p[1] * b - p[2] * w.cos - p[3] * w.sgn + p[4] * w.visc
    }

    /// The indices of the estimated parameters (without gravity, `a_g` is fixed).
    fn free(&self) -> Vec<usize> {
        if self.gravity {
            (0..N_PARAMS).collect()
        } else {
            vec![0, 1, 3, 4, 5, 6]
        }
    }

    /// Jacobian of the residuals at `p`, the free parameters' columns.
    fn jacobian(&self, p: &[f64; N_PARAMS]) -> DMatrix<f64> {
        let free = self.free();
        let mut jm = DMatrix::<f64>::zeros(self.windows.len(), free.len());
        for (i, w) in self.windows.iter().enumerate() {
            let (a, b) = self.dz_columns(w, p[5], p[6]);
            let (sa, sb) = self.dz_slopes(w, p[5], p[6]);
            let full = [-a, -b, w.cos, w.sgn, -w.visc, -p[0] * sa, -p[1] * sb];
            for (c, &j) in free.iter().enumerate() {
                jm[(i, c)] = full[j];
            }
        }
        jm
    }
}

/// The SVD of `m`, `None` if it does not converge (non-finite entries)
/// within a bounded number of iterations.
fn svd_of(
    m: DMatrix<f64>,
    u: bool,
    v: bool,
) -> Option<nalgebra::linalg::SVD<f64, nalgebra::Dyn, nalgebra::Dyn>> {
    if m.iter().any(|x| !x.is_finite()) {
        return None;
    }
    m.try_svd(u, v, 5.0 * f64::EPSILON, 10_000)
}

/// Least squares by SVD with column scaling: the solution and the
/// condition number of the scaled matrix; `None` if rank-deficient.
fn lstsq(a: &DMatrix<f64>, b: &DVector<f64>) -> Option<(DVector<f64>, f64)> {
    let k = a.ncols();
    let scale: Vec<f64> = (0..k)
        .map(|j| {
            let n = a.column(j).norm();
            if n > 0.0 {
                n
            } else {
                1.0
            }
        })
        .collect();
    let mut s = a.clone();
    for (j, sc) in scale.iter().enumerate() {
        s.column_mut(j).unscale_mut(*sc);
    }
    let svd = svd_of(s, true, true)?;
    let smax = svd.singular_values.max();
    let smin = svd.singular_values.min();
    if smax.is_nan() || smax <= 0.0 || smin <= smax * 1e-10 {
        return None;
    }
    let x = svd.solve(b, 0.0).ok()?;
    let x = DVector::from_iterator(k, (0..k).map(|j| x[j] / scale[j]));
    Some((x, smax / smin))
}

/// The Jacobian of the residuals at `p` (rows: windows; columns: the
/// parameters in [`PARAM_NAMES`] order, `a_g`'s left out without gravity)
/// and the residuals themselves. For checks of the fit's derivatives.
pub fn residuals_and_jacobian(
    runs: &[RunData],
    options: &IdentifyOptions,
    p: &AccelModel,
) -> Result<(Vec<f64>, Vec<Vec<f64>>), IdentifyError> {
    options.check()?;
    let (d, _) = build_design(runs, options)?;
    let p = p.to_array();
    let r = d.residuals(&p);
    let j = d.jacobian(&p);
    let rows = (0..j.nrows())
        .map(|i| j.row(i).iter().copied().collect())
        .collect();
    Ok((r.iter().copied().collect(), rows))
}

/// Identifies the link's model from recorded runs, stacked with shared
/// parameters (see the module docs for the method and its assumptions).
///
/// A run at the vertical operating point (the voltage crossing the
/// deadzone, the link moving both ways) determines `b_r`, `b_l`, the
/// friction and the breakpoints; one near the horizontal (gravity large)
/// the gravity amplitude. Errors: [`IdentifyError::TooShort`],
/// [`IdentifyError::NoMotion`], [`IdentifyError::NotIdentifiable`] (e.g.
/// the voltage never below `0`: no left deadzone to see).
pub fn identify(runs: &[RunData], options: &IdentifyOptions) -> Result<Fit, IdentifyError> {
    options.check()?;
    if runs.is_empty() {
        return Err(IdentifyError::BadOption {
            option: "runs",
            message: "give at least one run".into(),
        });
    }
    // the fields are public: check what `RunData::new` checks
    for r in runs {
        RunData::new(r.name.clone(), r.t.clone(), r.volts.clone(), r.y.clone())?;
    }
    let (design, totals) = build_design(runs, options)?;
    let total: usize = totals.iter().sum();
    let needed = 3 * N_PARAMS;
    if design.windows.len() < needed {
        return Err(IdentifyError::NoMotion {
            usable: design.windows.len(),
            total,
            needed,
            stick_velocity: options.stick_velocity_rad_s,
        });
    }
    // each breakpoint needs voltages beyond it
    let vmax = design.zoh.iter().map(|z| z.0).fold(f64::MIN, f64::max);
    let vmin = design.zoh.iter().map(|z| z.0).fold(f64::MAX, f64::min);
    if vmax <= 0.0 {
        return Err(IdentifyError::NotIdentifiable {
            parameter: "d_r",
            reason: format!(
                "the voltage never goes above 0 V in the windows used (max {vmax:.3} V): add a run that drives the link both ways"
            ),
        });
    }
    if vmin >= 0.0 {
        return Err(IdentifyError::NotIdentifiable {
            parameter: "d_l",
            reason: format!(
                "the voltage never goes below 0 V in the windows used (min {vmin:.3} V): add a run where the drive reverses, e.g. `bsmc excite --q0 1.5708` (the vertical link)"
            ),
        });
    }
    let dmax = options.max_deadzone_volts;
    let r_hi = dmax.min(0.95 * vmax);
    let l_lo = (-dmax).max(0.95 * vmin);
    let rss_at = |dr: f64, dl: f64| design.solve_linear(dr, dl).map_or(f64::INFINITY, |s| s.1);
    let search = |f: &dyn Fn(f64) -> f64, lo: f64, hi: f64| -> f64 {
        let grid = |lo: f64, hi: f64, n: usize| -> f64 {
            let mut best = (f64::INFINITY, 0.5 * (lo + hi));
            for i in 0..=n {
                let x = lo + (hi - lo) * i as f64 / n as f64;
                let v = f(x);
                if v < best.0 {
                    best = (v, x);
                }
            }
            best.1
        };
        let x = grid(lo, hi, 100);
        let step = (hi - lo) / 100.0;
        grid((x - 2.0 * step).max(lo), (x + 2.0 * step).min(hi), 40)
    };
    let (mut dr, mut dl) = (0.0, 0.0);
    for _ in 0..3 {
        dr = search(&|x| rss_at(x, dl), 0.0, r_hi);
        dl = search(&|x| rss_at(dr, x), l_lo, 0.0);
    }
    let (lin, _) = design
        .solve_linear(dr, dl)
        .ok_or_else(|| not_identifiable(&design, dr, dl))?;
    let mut p = design.params(&lin, dr, dl);
    // Gauss-Newton refinement of all parameters, step halving on increase
    let free = design.free();
    let mut rss = design.residuals(&p).norm_squared();
    for _ in 0..30 {
        let r = design.residuals(&p);
        let jm = design.jacobian(&p);
        let Some((delta, _)) = lstsq(&jm, &(-&r)) else {
            break;
        };
        let mut step = 1.0;
        let mut improved = false;
        for _ in 0..12 {
            let mut trial = p;
            for (c, &j) in free.iter().enumerate() {
                trial[j] += step * delta[c];
            }
            let t_rss = design.residuals(&trial).norm_squared();
            if t_rss < rss {
                let gain = rss - t_rss;
                p = trial;
                rss = t_rss;
                improved = gain > 1e-12 * rss.max(f64::MIN_POSITIVE);
                break;
            }
            step *= 0.5;
        }
        if !improved {
            break;
        }
    }
    // covariance: (J'J)^-1 J' Sigma J (J'J)^-1
    let r = design.residuals(&p);
    let jm = design.jacobian(&p);
    let k = free.len();
    let n = design.windows.len();
    let scale: Vec<f64> = (0..k)
        .map(|j| jm.column(j).norm().max(f64::MIN_POSITIVE))
        .collect();
    let mut js = jm.clone();
    for (j, sc) in scale.iter().enumerate() {
        js.column_mut(j).unscale_mut(*sc);
    }
    let cond = svd_of(js.clone(), false, false).map_or(f64::INFINITY, |svd| {
        svd.singular_values.max() / svd.singular_values.min()
    });
    let jtj = js.transpose() * &js;
    let inv = jtj
        .clone()
        .try_inverse()
        .filter(|_| cond.is_finite() && cond < 1e10)
        .ok_or_else(|| not_identifiable(&design, p[5], p[6]))?;
    // the middle, J' Sigma J, with the residuals taken as white noise of
    // variance s2 on the measured angle: a window's residual depends on
    // the angle samples through c_i = d lhs/d q_i - a_v d visc/d q_i +
    // a_g d cos/d q_i, so Sigma_kl = s2 sum_i c_ki c_li (nonzero for
    // windows that share samples) and E[r_k^2] = s2 |c_k|^2 gives s2
    let coef = |w: &Window| -> Vec<(usize, f64)> {
        design.angle[w.angle.clone()]
            .iter()
            .map(|&(i, d2, d1, dc)| (i, d2 - p[4] * d1 + p[2] * dc))
            .collect()
    };
    let coefs: Vec<Vec<(usize, f64)>> = design.windows.iter().map(coef).collect();
    let dot = |x: &[(usize, f64)], y: &[(usize, f64)]| {
        let (mut i, mut j, mut acc) = (0, 0, 0.0);
        while i < x.len() && j < y.len() {
            match x[i].0.cmp(&y[j].0) {
                std::cmp::Ordering::Less => i += 1,
                std::cmp::Ordering::Greater => j += 1,
                std::cmp::Ordering::Equal => {
                    acc += x[i].1 * y[j].1;
                    i += 1;
                    j += 1;
                }
            }
        }
        acc
    };
    let norm2: f64 = coefs.iter().map(|c| dot(c, c)).sum();
    let s2 = if norm2 > 0.0 {
        r.norm_squared() / norm2
    } else {
        0.0
    };
    let mut s_mid = DMatrix::<f64>::zeros(k, k);
    for a in 0..n {
        let ga = js.row(a).transpose();
        s_mid += &ga * ga.transpose() * (s2 * dot(&coefs[a], &coefs[a]));
        for b in (a + 1)..n {
            let (wa, wb) = (&design.windows[a], &design.windows[b]);
            if wa.run != wb.run || wb.t - wa.t >= 2.0 * options.half_width_secs {
                break;
            }
            let sab = s2 * dot(&coefs[a], &coefs[b]);
            if sab != 0.0 {
                let gb = js.row(b).transpose();
                let cross = &ga * gb.transpose();
                s_mid += (&cross + cross.transpose()) * sab;
            }
        }
    }
    let dof = n as f64 / (n as f64 - k as f64);
    let cov_s = &inv * s_mid * &inv * dof;
    let mut cov = vec![vec![0.0; N_PARAMS]; N_PARAMS];
    for (ci, &i) in free.iter().enumerate() {
        for (cj, &j) in free.iter().enumerate() {
            cov[i][j] = cov_s[(ci, cj)] / (scale[ci] * scale[cj]);
        }
    }
    let std_errors: [f64; N_PARAMS] = std::array::from_fn(|i| cov[i][i].max(0.0).sqrt());
    let model = AccelModel::from_array(p);
    let derived = derived_estimates(&model, &cov);
    let mut window_fits = Vec::with_capacity(n);
    for (i, w) in design.windows.iter().enumerate() {
        window_fits.push(WindowFit {
            run: w.run,
            t: w.t,
            measured: w.lhs,
            fitted: w.lhs - r[i],
        });
    }
    let runs_summary = runs
        .iter()
        .enumerate()
        .map(|(ri, run)| {
            let (mut sr, mut sm, mut c) = (0.0, 0.0, 0usize);
            for wf in window_fits.iter().filter(|w| w.run == ri) {
                sr += (wf.measured - wf.fitted).powi(2);
                sm += wf.measured.powi(2);
                c += 1;
            }
            let rms = |s: f64| if c > 0 { (s / c as f64).sqrt() } else { 0.0 };
            RunSummary {
                name: run.name.clone(),
                samples: run.t.len(),
                windows: totals[ri],
                used: c,
                residual_rms: rms(sr),
                measured_rms: rms(sm),
            }
        })
        .collect();
    Ok(Fit {
        model,
        std_errors,
        covariance: cov,
        derived,
        windows_used: n,
        condition_number: cond,
        residual_rms: (r.norm_squared() / n as f64).sqrt(),
        angle_noise_rad: (s2 * dof).sqrt(),
        runs: runs_summary,
        window_fits,
        options: *options,
    })
}

/// Names the parameter the data determine least (the largest component of
/// the smallest singular vector of the scaled Jacobian).
fn not_identifiable(design: &Design, d_r: f64, d_l: f64) -> IdentifyError {
    let free = design.free();
    let p = design
        .solve_linear(d_r, d_l)
        .map_or([1.0; N_PARAMS], |(lin, _)| design.params(&lin, d_r, d_l));
    let jm = design.jacobian(&p);
    let mut js = jm.clone();
    for j in 0..js.ncols() {
        let n = js.column(j).norm();
        if n > 0.0 {
            js.column_mut(j).unscale_mut(n);
        }
    }
    let Some(svd) = svd_of(js, false, true) else {
        return IdentifyError::NotIdentifiable {
            parameter: PARAM_NAMES[0],
            reason: "the regressors have no singular value decomposition (non-finite values)"
                .into(),
        };
    };
    let idx = svd
        .singular_values
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map_or(0, |(i, _)| i);
    let worst = svd
        .v_t
        .as_ref()
        .map(|vt| {
            let row = vt.row(idx);
            (0..row.len())
                .max_by(|a, b| row[*a].abs().total_cmp(&row[*b].abs()))
                .unwrap_or(0)
        })
        .unwrap_or(0);
    let parameter = PARAM_NAMES[free.get(worst).copied().unwrap_or(0)];
    IdentifyError::NotIdentifiable {
        parameter,
        reason: "the runs do not separate it from the other parameters (the regressors are collinear); add an excitation run (`bsmc excite`) at the vertical and at the horizontal operating point".into(),
    }
}

/// `b_u`, `m_r = b_r / b_u`, `m_l = b_l / b_u` with delta-method errors.
fn derived_estimates(m: &AccelModel, cov: &[Vec<f64>]) -> Vec<Estimate> {
    let var = |g: [f64; 2]| {
        let c = |i: usize, j: usize| cov[i][j];
        g[0] * g[0] * c(0, 0) + 2.0 * g[0] * g[1] * c(0, 1) + g[1] * g[1] * c(1, 1)
    };
    let s = m.b_r + m.b_l;
    let b_u = 0.5 * s;
    vec![
        Estimate {
            name: "b_u",
            value: b_u,
            std_error: var([0.5, 0.5]).max(0.0).sqrt(),
            unit: "rad/s^2/V",
        },
        Estimate {
            name: "m_r",
            value: m.b_r / b_u,
            std_error: var([2.0 * m.b_l / (s * s), -2.0 * m.b_r / (s * s)])
                .max(0.0)
                .sqrt(),
            unit: "-",
        },
        Estimate {
            name: "m_l",
            value: m.b_l / b_u,
            std_error: var([-2.0 * m.b_l / (s * s), 2.0 * m.b_r / (s * s)])
                .max(0.0)
                .sqrt(),
            unit: "-",
        },
    ]
}
