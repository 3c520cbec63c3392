//! Time-series figures of `bsmc reproduce`: stacked panels over one time
//! window, disturbance events marked, the legend in a column of its own right
//! of the data, and min/max decimation (every peak kept, a bounded SVG size).

use std::path::Path;

use plotters::element::DashedPathElement;
use plotters::prelude::*;

type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// The five preset colours (BC, BSC, BSDC, BDFC, BSDFC) and more.
pub(crate) const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(90, 90, 90),
];

const PULSE_FILL: RGBColor = RGBColor(255, 214, 150);
const MASS_LINE: RGBColor = RGBColor(60, 60, 60);

/// One curve.
pub(crate) struct Line<'a> {
    pub label: String,
    pub t: &'a [f64],
    pub y: Vec<f64>,
    pub color: RGBColor,
}

/// A horizontal reference line (drawn dashed when inside the panel's range).
pub(crate) struct HLine {
    pub y: f64,
    pub label: String,
}

/// One panel: its own y axis.
pub(crate) struct Panel<'a> {
    pub title: String,
    pub ylabel: String,
    pub lines: Vec<Line<'a>>,
    pub hlines: Vec<HLine>,
}

/// A disturbance event.
#[derive(Clone, Debug)]
pub(crate) enum Mark {
    /// A voltage pulse over `[t0, t1)`: shaded.
    Pulse { t0: f64, t1: f64, label: String },
    /// A payload change at `t`: a dashed vertical line.
    Mass { t: f64, label: String },
}

/// A figure of stacked panels sharing the time axis.
pub(crate) struct Figure<'a> {
    pub title: String,
    pub panels: Vec<Panel<'a>>,
    /// The time window drawn (s).
    pub window: (f64, f64),
    pub marks: Vec<Mark>,
    /// One y range for all panels (so that their magnitudes compare).
    pub shared_y: bool,
}

/// At most this many buckets per line (two points each).
const BUCKETS: usize = 700;

/// The points of `(t, y)` inside `[t0, t1]`, reduced to the min and the max
/// of each of at most [`BUCKETS`] consecutive buckets, in time order.
pub(crate) fn decimate(t: &[f64], y: &[f64], (t0, t1): (f64, f64)) -> Vec<(f64, f64)> {
    let pts: Vec<(f64, f64)> = t
        .iter()
        .zip(y)
        .filter(|(a, b)| **a >= t0 && **a <= t1 && b.is_finite())
        .map(|(a, b)| (*a, *b))
        .collect();
    if pts.len() <= 2 * BUCKETS {
        return pts;
    }
    let size = pts.len().div_ceil(BUCKETS);
    let mut out = Vec::with_capacity(2 * BUCKETS);
    for chunk in pts.chunks(size) {
        let (mut lo, mut hi) = (chunk[0], chunk[0]);
        for p in chunk {
            if p.1 < lo.1 {
                lo = *p;
            }
            if p.1 > hi.1 {
                hi = *p;
            }
        }
        if lo.0 <= hi.0 {
            out.push(lo);
            out.push(hi);
        } else {
            out.push(hi);
            out.push(lo);
        }
    }
    out
}

/// An axis tick as plotters prints it, without the `-0.0` of a tick a
/// rounding error below zero.
pub(crate) fn tick(value: &f64) -> String {
    use plotters::coord::ranged1d::ValueFormatter;
    use plotters::coord::types::RangedCoordf64;
    let text = RangedCoordf64::format(value);
    match text.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        _ => text,
    }
}

fn range_of(lines: &[Line<'_>], window: (f64, f64)) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for l in lines {
        for (t, y) in l.t.iter().zip(&l.y) {
            if *t >= window.0 && *t <= window.1 && y.is_finite() {
                lo = lo.min(*y);
                hi = hi.max(*y);
            }
        }
    }
    if !(lo.is_finite() && hi.is_finite()) {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08)
        .max(hi.abs().max(lo.abs()) * 1e-6)
        .max(1e-12);
    (lo - pad, hi + pad)
}

/// Draws the figure as SVG.
pub(crate) fn draw(path: &Path, fig: &Figure<'_>) -> Result<(), BoxError> {
    let panel_h: u32 = if fig.panels.len() > 2 { 170 } else { 230 };
    let height = 50 + panel_h * fig.panels.len() as u32;
    // drawn into memory, then written atomically with every write checked
    // (plotters' own file target drops its write errors)
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1100, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let (top, body) = root.split_vertically(40);
        top.draw(&Text::new(
            fig.title.clone(),
            (12, 12),
            ("sans-serif", 18).into_font(),
        ))
        .map_err(|e| e.to_string())?;
        let (plots, legend) = body.split_horizontally(880);
        let areas = plots.split_evenly((fig.panels.len(), 1));
        let shared = if fig.shared_y {
            let all: Vec<Line<'_>> = fig
                .panels
                .iter()
                .flat_map(|p| {
                    p.lines.iter().map(|l| Line {
                        label: String::new(),
                        t: l.t,
                        y: l.y.clone(),
                        color: l.color,
                    })
                })
                .collect();
            Some(range_of(&all, fig.window))
        } else {
            None
        };
        let (w0, w1) = fig.window;
        for (i, (panel, area)) in fig.panels.iter().zip(&areas).enumerate() {
            let (y0, y1) = shared.unwrap_or_else(|| range_of(&panel.lines, fig.window));
            let last = i + 1 == fig.panels.len();
            let mut chart = ChartBuilder::on(area)
                .caption(panel.title.as_str(), ("sans-serif", 14))
                .margin_left(8)
                .margin_right(12)
                .margin_top(4)
                .x_label_area_size(if last { 34 } else { 18 })
                .y_label_area_size(78)
                .build_cartesian_2d(w0..w1, y0..y1)
                .map_err(|e| e.to_string())?;
            let mut mesh = chart.configure_mesh();
            mesh.y_desc(panel.ylabel.as_str())
                .x_label_formatter(&tick)
                .y_label_formatter(&tick)
                .light_line_style(WHITE)
                .bold_line_style(RGBColor(235, 235, 235))
                .y_labels(5);
            if last {
                mesh.x_desc("t (s)");
            }
            mesh.draw().map_err(|e| e.to_string())?;
            // events behind the data
            for m in &fig.marks {
                match m {
                    Mark::Pulse { t0, t1, .. } => {
                        let (a, b) = (t0.max(w0), t1.min(w1));
                        if a < b {
                            chart
                                .draw_series(std::iter::once(Rectangle::new(
                                    [(a, y0), (b, y1)],
                                    PULSE_FILL.mix(0.6).filled(),
                                )))
                                .map_err(|e| e.to_string())?;
                        }
                    }
                    Mark::Mass { t, .. } => {
                        if *t >= w0 && *t <= w1 {
                            chart
                                .draw_series(std::iter::once(DashedPathElement::new(
                                    vec![(*t, y0), (*t, y1)],
                                    6,
                                    4,
                                    MASS_LINE.stroke_width(1),
                                )))
                                .map_err(|e| e.to_string())?;
                        }
                    }
                }
            }
            if y0 < 0.0 && y1 > 0.0 {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(w0, 0.0), (w1, 0.0)],
                        RGBColor(170, 170, 170).stroke_width(1),
                    )))
                    .map_err(|e| e.to_string())?;
            }
            for h in &panel.hlines {
                if h.y > y0 && h.y < y1 {
                    chart
                        .draw_series(std::iter::once(DashedPathElement::new(
                            vec![(w0, h.y), (w1, h.y)],
                            3,
                            3,
                            BLACK.stroke_width(1),
                        )))
                        .map_err(|e| e.to_string())?;
                    chart
                        .draw_series(std::iter::once(Text::new(
                            h.label.clone(),
                            (w0, h.y),
                            ("sans-serif", 11).into_font(),
                        )))
                        .map_err(|e| e.to_string())?;
                }
            }
            // the widest curves first, so that a small error is drawn over
            // a large one instead of under it (the legend keeps its order)
            let mut order: Vec<&Line<'_>> = panel.lines.iter().collect();
            let peak = |l: &Line<'_>| {
                let (lo, hi) = range_of(std::slice::from_ref(l), fig.window);
                hi - lo
            };
            order.sort_by(|a, b| peak(b).total_cmp(&peak(a)));
            for l in order {
                chart
                    .draw_series(LineSeries::new(
                        decimate(l.t, &l.y, fig.window),
                        l.color.stroke_width(1),
                    ))
                    .map_err(|e| e.to_string())?;
            }
            if i == 0 {
                // event labels along the top edge of the first panel
                for m in &fig.marks {
                    let (t, label) = match m {
                        Mark::Pulse { t0, label, .. } => (*t0, label),
                        Mark::Mass { t, label } => (*t, label),
                    };
                    if t >= w0 && t <= w1 {
                        let (x, y) = chart.backend_coord(&(t, y1));
                        area.draw(&Text::new(
                            label.clone(),
                            (
                                x + 3 - area.get_base_pixel().0,
                                y + 2 - area.get_base_pixel().1,
                            ),
                            ("sans-serif", 11).into_font(),
                        ))
                        .map_err(|e| e.to_string())?;
                    }
                }
            }
        }
        // the legend: one entry per distinct curve, then the event markers
        let mut seen: Vec<(String, RGBColor)> = Vec::new();
        for p in &fig.panels {
            for l in &p.lines {
                if !seen.iter().any(|(n, _)| n == &l.label) {
                    seen.push((l.label.clone(), l.color));
                }
            }
        }
        let font = ("sans-serif", 13).into_font();
        let mut y = 16;
        for (name, color) in &seen {
            legend
                .draw(&PathElement::new(
                    vec![(8, y + 7), (30, y + 7)],
                    color.stroke_width(3),
                ))
                .map_err(|e| e.to_string())?;
            legend
                .draw(&Text::new(name.clone(), (36, y), font.clone()))
                .map_err(|e| e.to_string())?;
            y += 20;
        }
        let pulse = fig.marks.iter().any(|m| matches!(m, Mark::Pulse { .. }));
        let mass = fig.marks.iter().any(|m| matches!(m, Mark::Mass { .. }));
        if pulse {
            y += 6;
            legend
                .draw(&Rectangle::new(
                    [(8, y), (30, y + 14)],
                    PULSE_FILL.mix(0.6).filled(),
                ))
                .map_err(|e| e.to_string())?;
            legend
                .draw(&Text::new("voltage pulse", (36, y), font.clone()))
                .map_err(|e| e.to_string())?;
            y += 20;
        }
        if mass {
            legend
                .draw(&DashedPathElement::new(
                    vec![(19, y), (19, y + 14)],
                    4,
                    3,
                    MASS_LINE.stroke_width(1),
                ))
                .map_err(|e| e.to_string())?;
            legend
                .draw(&Text::new("payload change", (36, y), font.clone()))
                .map_err(|e| e.to_string())?;
        }
        root.present().map_err(|e| e.to_string())?;
    }
    bsmc_log::AtomicFile::write_all_to(path, svg.as_bytes())
        .map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_print_no_negative_zero() {
        assert_eq!(tick(&-1e-17), "0.0");
        assert_eq!(tick(&-0.0), "0.0");
        assert_eq!(tick(&-0.05), "-0.05");
        assert_eq!(tick(&0.005), "0.005");
        assert_eq!(tick(&-10.0), "-10.0");
    }

    #[test]
    fn decimation_keeps_every_peak_and_the_window() {
        let t: Vec<f64> = (0..100_000).map(|k| k as f64 * 1e-3).collect();
        let mut y: Vec<f64> = t.iter().map(|x| (x * 3.0).sin()).collect();
        y[54_321] = 7.0;
        y[77_777] = -9.0;
        let p = decimate(&t, &y, (2.0, 90.0));
        assert!(p.len() <= 2 * BUCKETS);
        assert!(p.iter().all(|(a, _)| (2.0..=90.0).contains(a)));
        assert!(p.iter().any(|(_, b)| *b == 7.0) && p.iter().any(|(_, b)| *b == -9.0));
        assert!(p.windows(2).all(|w| w[0].0 <= w[1].0));
    }
}
