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

mod check;
mod data;
mod design;
mod error;
mod fit;
pub use check::{ModelCheck, FOLDS, MAX_DISPERSION, MAX_PREDICTION_RATIO, MAX_SPREAD};
pub use data::{CsvColumns, RunData};
use design::{build_design, svd_of, Design, Window};
pub use error::IdentifyError;
pub use fit::{order_n_note, Estimate, Fit, ReportRow, RunSummary, WindowFit};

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
        let g = p.gravity_torque_peak_nm(p.mass_kg) / j;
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
    identify_with_stop(runs, options, &|| false)
}

/// [`identify`] that asks `stop` between its steps (each of the breakpoint
/// searches' linear solves, each Gauss-Newton iteration, each refit of the
/// model check) and ends with [`IdentifyError::Interrupted`] once it is
/// `true`: Ctrl-C in `bsmc.identify` (the CLI's first signal ends the
/// process, its outputs written atomically or not at all).
pub fn identify_with_stop(
    runs: &[RunData],
    options: &IdentifyOptions,
    stop: &(dyn Fn() -> bool + Sync),
) -> Result<Fit, IdentifyError> {
    let interrupted = || {
        if stop() {
            Err(IdentifyError::Interrupted)
        } else {
            Ok(())
        }
    };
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
    interrupted()?;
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
    let rss_at = |dr: f64, dl: f64| {
        if stop() {
            return f64::INFINITY;
        }
        design.solve_linear(dr, dl).map_or(f64::INFINITY, |s| s.1)
    };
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
    interrupted()?;
    let (lin, _) = design
        .solve_linear(dr, dl)
        .ok_or_else(|| not_identifiable(&design, dr, dl))?;
    let p = design.params(&lin, dr, dl);
    // Gauss-Newton refinement of all parameters, step halving on increase
    let free = design.free();
    let p = check::gauss_newton(&design, &p, None, 30, stop).unwrap_or(p);
    interrupted()?;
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
    let white_noise_std_errors: [f64; N_PARAMS] =
        std::array::from_fn(|i| cov[i][i].max(0.0).sqrt());
    // does the model fit? widen the standard errors where it does not
    let model_check = check::check(&design, &p, &white_noise_std_errors, stop);
    interrupted()?;
    if let Some(c) = &model_check {
        for (i, row) in cov.iter_mut().enumerate() {
            for (j, x) in row.iter_mut().enumerate() {
                *x *= c.widened_by[i] * c.widened_by[j];
            }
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
        white_noise_std_errors,
        model_check,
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
