//! `bsmc analyze`: the report comes from [`bsmc_sim::analyze_scenario`]; this
//! module draws the two-key stability map.

use std::path::Path;

use bsmc_core::Preset;
use bsmc_sim::Scenario;
use plotters::prelude::*;

pub use bsmc_sim::{
    analyze_config, analyze_scenario, radius_grid, render, Analysis, Eigen, GridAxis, Margin,
};

/// The value of a dotted key in a scenario, as a number (for the damping
/// scale and the boundary layer set to `"rule"`, the value the rule gives).
fn value_of(s: &Scenario, preset: Preset, key: &str) -> Option<f64> {
    // "rule" settings: the value the rule gives
    match key {
        "controller.damping_scale" => {
            return s.controller_config(preset).ok().map(|c| c.damping_scale())
        }
        "controller.boundary_layer" => return s.controller_config(preset).ok().map(|c| c.phi()),
        _ => {}
    }
    let mut v = toml::Value::try_from(s).ok()?;
    for part in key.split('.') {
        v = v.get(part)?.clone();
    }
    v.as_float().or_else(|| v.as_integer().map(|i| i as f64))
}

/// Draws the stability map as SVG, marking the shipped gain sets.
pub fn draw_map(
    path: &Path,
    base: &Scenario,
    preset: Preset,
    x: &GridAxis,
    y: &GridAxis,
    grid: &[Vec<Option<f64>>],
) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
    let root = SVGBackend::new(path, (900, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let (x0, x1) = (x.values[0], *x.values.last().unwrap_or(&x.values[0]));
    let (y0, y1) = (y.values[0], *y.values.last().unwrap_or(&y.values[0]));
    let dx = (x1 - x0) / (x.values.len() - 1) as f64;
    let dy = (y1 - y0) / (y.values.len() - 1) as f64;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "{}: spectral radius of the sampled loop ({})",
                base.name, preset
            ),
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(
            (x0 - dx / 2.0)..(x1 + dx / 2.0),
            (y0 - dy / 2.0)..(y1 + dy / 2.0),
        )
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(x.key.as_str())
        .y_desc(y.key.as_str())
        .disable_mesh()
        .draw()
        .map_err(|e| e.to_string())?;
    let color = |r: f64| -> RGBColor {
        if r < 1.0 {
            // stable: from dark green (fast) to pale green (near 1)
            let t = ((1.0 - r) / 0.2).clamp(0.0, 1.0);
            RGBColor(
                (200.0 - 170.0 * t) as u8,
                (235.0 - 85.0 * t) as u8,
                (200.0 - 150.0 * t) as u8,
            )
        } else {
            // unstable: pale to dark red with log radius
            let t = (r.ln() / 2.0f64.ln()).clamp(0.0, 1.0);
            RGBColor(
                (250.0 - 60.0 * t) as u8,
                (190.0 - 170.0 * t) as u8,
                (190.0 - 170.0 * t) as u8,
            )
        }
    };
    for (row, yv) in grid.iter().zip(&y.values) {
        for (cell, xv) in row.iter().zip(&x.values) {
            let c = cell.map_or(RGBColor(200, 200, 200), color);
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [
                        (xv - dx / 2.0, yv - dy / 2.0),
                        (xv + dx / 2.0, yv + dy / 2.0),
                    ],
                    c.filled(),
                )))
                .map_err(|e| e.to_string())?;
        }
    }
    // the shipped gain sets
    // (on a map of a paper scenario, only its own gain set: the other one
    // differs in gains that are not on the axes)
    for (name, shape) in [("paper-sim", 0), ("paper-experiment", 1)] {
        let family = if base.name.starts_with("paper-sim") {
            "paper-sim"
        } else if base.name.starts_with("paper-experiment") {
            "paper-experiment"
        } else {
            name
        };
        if family != name {
            continue;
        }
        let Ok(s) = Scenario::load(name) else {
            continue;
        };
        let (Some(px), Some(py)) = (value_of(&s, preset, &x.key), value_of(&s, preset, &y.key))
        else {
            continue;
        };
        let label = format!(" {name}");
        let style = BLACK.filled();
        if shape == 0 {
            chart
                .draw_series(std::iter::once(Circle::new((px, py), 7, style)))
                .map_err(|e| e.to_string())?;
        } else {
            chart
                .draw_series(std::iter::once(TriangleMarker::new((px, py), 9, style)))
                .map_err(|e| e.to_string())?;
        }
        chart
            .draw_series(std::iter::once(Text::new(
                label,
                (px, py),
                ("sans-serif", 15).into_font(),
            )))
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())?;
    Ok(())
}
