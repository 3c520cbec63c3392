//! `bsmc identify`'s figure (the estimation and the report are
//! [`bsmc_sim::identify`] and [`bsmc_sim::Fit::render_report`]).

use std::path::Path;

use bsmc_sim::Fit;

use crate::plot::{draw, Figure, Line, Panel, COLORS};

type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// Draws measured vs fitted: per run, a panel of the windows' measured
/// `int w q'' dt` (the left-hand side) and the model's at the estimates
/// over the window centres, and a panel of their difference.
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
    // the runs' own clocks (a rig's may not start at 0)
    let t_start = ts
        .iter()
        .filter_map(|t| t.first().copied())
        .fold(f64::INFINITY, f64::min);
    let t_end = ts
        .iter()
        .filter_map(|t| t.last().copied())
        .fold(f64::NEG_INFINITY, f64::max);
    let window = if t_start < t_end {
        (t_start, t_end)
    } else {
        (t_start.min(0.0), t_start.max(0.0) + 1.0)
    };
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
            ],
            hlines: Vec::new(),
        });
        panels.push(Panel {
            title: format!("{}: measured - fitted (its own scale)", r.name),
            ylabel: "residual (rad/s)".into(),
            lines: vec![Line {
                label: "measured - fitted".into(),
                t: &ts[i],
                y: measured[i]
                    .iter()
                    .zip(&fitted[i])
                    .map(|(a, b)| a - b)
                    .collect(),
                color: COLORS[5],
            }],
            hlines: Vec::new(),
        });
    }
    let fig = Figure {
        title: format!(
            "bsmc identify, measured vs fitted: b_u = {:.4}, a_c = {:.4}, d_r = {:.3} V, d_l = {:.3} V, a_g = {:.3}",
            fit.model.b_u(),
            fit.model.a_c,
            fit.model.d_r,
            fit.model.d_l,
            fit.model.a_g
        ),
        panels,
        window,
        marks: Vec::new(),
        shared_y: false,
    };
    draw(path, &fig)
}
