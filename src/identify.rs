//! `bsmc identify`'s fit report and figure (the estimation itself is
//! [`bsmc_sim::identify`]).

use std::fmt::Write as _;
use std::path::Path;

use bsmc_sim::{Fit, PARAM_NAMES};
use serde::Serialize;

use crate::plot::{draw, Figure, Line, Panel, COLORS};

type BoxError = Box<dyn std::error::Error + Send + Sync>;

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

/// The rows of the report: every estimate, then the derived `b_u`, `m_r`,
/// `m_l`, with `J` times each acceleration-unit term (`K_u = J b_u` in Nm/V,
/// `F_c = J a_c` in Nm, `sigma2 = J a_v` in Nm s/rad, `m L g = J a_g` in Nm).
pub fn report_rows(fit: &Fit, inertia_kg_m2: f64) -> Vec<ReportRow> {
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
pub fn render_report(fit: &Fit, inertia_kg_m2: f64) -> String {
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
    for r in report_rows(fit, inertia_kg_m2) {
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
        "std errors: Gauss-Newton covariance at the optimum with a Newey-West middle over overlapping windows; \
         they assume the model is right (they do not cover static friction, Stribeck or unmodelled dynamics)"
    );
    s
}

/// The fit as one JSON value: estimates, standard errors, the covariance
/// (in [`PARAM_NAMES`] order), derived values, per-run summaries.
pub fn fit_json(fit: &Fit, inertia_kg_m2: f64) -> serde_json::Value {
    serde_json::json!({
        "parameters": PARAM_NAMES,
        "estimates": report_rows(fit, inertia_kg_m2),
        "model": fit.model,
        "std_errors": fit.std_errors,
        "covariance": fit.covariance,
        "inertia_kg_m2": inertia_kg_m2,
        "windows_used": fit.windows_used,
        "condition_number": fit.condition_number,
        "residual_rms": fit.residual_rms,
        "runs": fit.runs,
        "options": fit.options,
    })
}

/// Draws measured vs fitted: one panel per run, the windows' measured
/// `int w q'' dt` (the left-hand side) and the model's at the estimates,
/// over the window centres, and their difference.
pub fn draw_fit(path: &Path, fit: &Fit) -> Result<(), BoxError> {
    let mut ts: Vec<Vec<f64>> = Vec::new();
    let mut measured: Vec<Vec<f64>> = Vec::new();
    let mut fitted: Vec<Vec<f64>> = Vec::new();
    for (i, _) in fit.runs.iter().enumerate() {
        let w: Vec<_> = fit.window_fits.iter().filter(|w| w.run == i).collect();
        ts.push(w.iter().map(|w| w.t).collect());
        measured.push(w.iter().map(|w| w.measured).collect());
        fitted.push(w.iter().map(|w| w.fitted).collect());
    }
    let t_end = ts
        .iter()
        .filter_map(|t| t.last().copied())
        .fold(1e-9, f64::max);
    let mut panels = Vec::new();
    for (i, r) in fit.runs.iter().enumerate() {
        panels.push(Panel {
            title: format!(
                "{}: {} windows, residual {:.2e} of {:.2e} rad/s RMS",
                r.name, r.used, r.residual_rms, r.measured_rms
            ),
            ylabel: "int w q'' dt (rad/s)".into(),
            lines: vec![
                Line {
                    label: "measured (int w'' q dt)".into(),
                    t: &ts[i],
                    y: measured[i].clone(),
                    color: COLORS[0],
                },
                Line {
                    label: "fitted model".into(),
                    t: &ts[i],
                    y: fitted[i].clone(),
                    color: COLORS[1],
                },
                Line {
                    label: "measured - fitted".into(),
                    t: &ts[i],
                    y: measured[i]
                        .iter()
                        .zip(&fitted[i])
                        .map(|(a, b)| a - b)
                        .collect(),
                    color: COLORS[5],
                },
            ],
            hlines: Vec::new(),
        });
    }
    let fig = Figure {
        title: format!(
            "bsmc identify: measured vs fitted modulating-window integrals (b_u = {:.4}, a_c = {:.4}, d_r = {:.3} V, d_l = {:.3} V, a_g = {:.3})",
            fit.model.b_u(),
            fit.model.a_c,
            fit.model.d_r,
            fit.model.d_l,
            fit.model.a_g
        ),
        panels,
        window: (0.0, t_end),
        marks: Vec::new(),
        shared_y: false,
    };
    draw(path, &fig)
}
