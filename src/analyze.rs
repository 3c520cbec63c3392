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
        // the analysis of every order reports both (d_2 and phi)
        "controller.damping_scale" => {
            return analyze_scenario(s, preset).ok().map(|a| a.damping_scale)
        }
        "controller.boundary_layer" => {
            return analyze_scenario(s, preset).ok().map(|a| a.boundary_layer)
        }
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
    // drawn into memory, then written atomically with every write checked
    // (plotters' own file target drops its write errors)
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1000, 700)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let (map, bar) = root.split_horizontally(880);
        let (x0, x1) = (x.values[0], *x.values.last().unwrap_or(&x.values[0]));
        let (y0, y1) = (y.values[0], *y.values.last().unwrap_or(&y.values[0]));
        let dx = (x1 - x0) / (x.values.len() - 1) as f64;
        let dy = (y1 - y0) / (y.values.len() - 1) as f64;
        let mut chart = ChartBuilder::on(&map)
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
            .x_label_formatter(&crate::plot::tick)
            .y_label_formatter(&crate::plot::tick)
            .disable_mesh()
            .draw()
            .map_err(|e| e.to_string())?;
        let color = radius_color;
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
        draw_color_bar(&bar)?;
        root.present().map_err(|e| e.to_string())?;
    }
    bsmc_log::AtomicFile::write_all_to(path, svg.as_bytes())?;
    Ok(())
}

/// The colour of a spectral radius: greens below 1 (darker = faster decay,
/// saturating at 0.8), reds above (darker = faster growth, log scale,
/// saturating at 2).
fn radius_color(r: f64) -> RGBColor {
    if r < 1.0 {
        let t = ((1.0 - r) / 0.2).clamp(0.0, 1.0);
        RGBColor(
            (200.0 - 170.0 * t) as u8,
            (235.0 - 85.0 * t) as u8,
            (200.0 - 150.0 * t) as u8,
        )
    } else {
        let t = (r.ln() / 2.0f64.ln()).clamp(0.0, 1.0);
        RGBColor(
            (250.0 - 60.0 * t) as u8,
            (190.0 - 170.0 * t) as u8,
            (190.0 - 170.0 * t) as u8,
        )
    }
}

/// Position on the colour bar (0 bottom, 1 top) of a radius: the lower half
/// linear over [0.8, 1], the upper half logarithmic over [1, 2], as the colours.
fn bar_position(r: f64) -> f64 {
    if r < 1.0 {
        0.5 * ((r - 0.8) / 0.2).clamp(0.0, 1.0)
    } else {
        0.5 + 0.5 * (r.ln() / 2.0f64.ln()).clamp(0.0, 1.0)
    }
}

/// The colour bar right of the map: the radius scale, 1 (the stability
/// boundary) marked, and the grey of cells that could not be computed.
fn draw_color_bar(
    area: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
    let (x0, x1, top, bottom) = (14i32, 38i32, 70i32, 560i32);
    let h = f64::from(bottom - top);
    let font = ("sans-serif", 13).into_font();
    area.draw(&Text::new("spectral", (8, 30), font.clone()))
        .map_err(|e| e.to_string())?;
    area.draw(&Text::new("radius", (8, 46), font.clone()))
        .map_err(|e| e.to_string())?;
    let steps = 120;
    for i in 0..steps {
        let u0 = f64::from(i) / f64::from(steps);
        let u1 = f64::from(i + 1) / f64::from(steps);
        let um = 0.5 * (u0 + u1);
        // inverse of bar_position at the middle of the step
        let r = if um < 0.5 {
            0.8 + 0.2 * um / 0.5
        } else {
            2.0f64.powf((um - 0.5) / 0.5)
        };
        let ya = bottom - (u1 * h).round() as i32;
        let yb = bottom - (u0 * h).round() as i32;
        area.draw(&Rectangle::new(
            [(x0, ya), (x1, yb)],
            radius_color(r).filled(),
        ))
        .map_err(|e| e.to_string())?;
    }
    area.draw(&Rectangle::new(
        [(x0, top), (x1, bottom)],
        BLACK.stroke_width(1),
    ))
    .map_err(|e| e.to_string())?;
    for (r, label) in [
        (0.8, "<= 0.8"),
        (0.9, "0.9"),
        (1.0, "1 (boundary)"),
        (1.25, "1.25"),
        (1.5, "1.5"),
        (2.0, ">= 2"),
    ] {
        let y = bottom - (bar_position(r) * h).round() as i32;
        let w = if r == 1.0 { 3 } else { 1 };
        area.draw(&PathElement::new(
            vec![(x0 - 4, y), (x1 + 4, y)],
            BLACK.stroke_width(w),
        ))
        .map_err(|e| e.to_string())?;
        area.draw(&Text::new(label, (x1 + 6, y - 7), font.clone()))
            .map_err(|e| e.to_string())?;
    }
    area.draw(&Text::new(
        "stable",
        (x1 + 6, bottom - (0.38 * h) as i32 - 7),
        font.clone(),
    ))
    .map_err(|e| e.to_string())?;
    area.draw(&Text::new(
        "unstable",
        (x1 + 6, bottom - (0.9 * h) as i32 - 7),
        font.clone(),
    ))
    .map_err(|e| e.to_string())?;
    area.draw(&Rectangle::new(
        [(x0, bottom + 30), (x1, bottom + 46)],
        RGBColor(200, 200, 200).filled(),
    ))
    .map_err(|e| e.to_string())?;
    area.draw(&Text::new(
        "not computed",
        (x1 + 6, bottom + 31),
        font.clone(),
    ))
    .map_err(|e| e.to_string())?;
    Ok(())
}
