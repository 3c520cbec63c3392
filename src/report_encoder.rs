//! `bsmc reproduce`'s encoder study (issue 29): which encoder does each
//! plant need? RMS error and voltage chatter against encoder bits per turn
//! (10 to 24), the five presets, the shipped law, at `q0 = pi/2` (where the
//! command crosses the deadzone: the hardest case for chatter); one figure,
//! one table and one sentence per plant, computed from the runs.

use std::fmt::Write as _;
use std::path::Path;

use bsmc_core::Preset;
use plotters::prelude::*;

use crate::plot::COLORS;
use crate::report::Captioned;
use crate::results::Entry;

type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// The plants of the study: scenario (`q0 = pi/2`), label.
pub(crate) const PLANTS: [(&str, &str); 3] = [
    ("paper-sim-vertical", "link (n = 2, paper-sim)"),
    ("motor-link-vertical", "motor-link (n = 3)"),
    ("flexible-joint-vertical", "flexible joint (n = 4)"),
];

/// Encoder resolutions: bits per turn.
pub(crate) const BITS: [u32; 8] = [10, 12, 14, 16, 18, 20, 22, 24];

/// The chatter budget of MODEL.md section 10 (V).
pub(crate) const BUDGET_VOLTS: f64 = 0.5;

/// `2 pi / 2^bits` (rad).
pub(crate) fn resolution(bits: u32) -> f64 {
    2.0 * std::f64::consts::PI / f64::from(1u32 << bits)
}

/// Every run of the study: variant (the bits), scenario, overrides, preset.
pub(crate) fn jobs() -> Vec<(String, String, Vec<String>, Preset)> {
    let mut v = Vec::new();
    for (s, _) in PLANTS {
        for b in BITS {
            for p in Preset::ALL {
                v.push((
                    b.to_string(),
                    s.to_string(),
                    vec![format!("sensor.resolution_rad={:e}", resolution(b))],
                    p,
                ));
            }
        }
    }
    v
}

/// One point: bits, RMS error (rad), chatter (V), lost tracking.
#[derive(Clone, Copy, Debug)]
struct Point {
    bits: u32,
    rms: f64,
    chatter: f64,
    lost: bool,
}

fn points(entries: &[&Entry], scenario: &str, preset: &str) -> Vec<Point> {
    let mut v: Vec<Point> = entries
        .iter()
        .filter(|e| {
            e.study == "encoder" && e.metrics.scenario == scenario && e.metrics.preset == preset
        })
        .filter_map(|e| {
            Some(Point {
                bits: e.variant.parse().ok()?,
                rms: e.metrics.rms_error_rad.unwrap_or(f64::NAN),
                chatter: e.metrics.voltage_chatter_volts.unwrap_or(f64::NAN),
                lost: e.metrics.lost_tracking != Some(false),
            })
        })
        .collect();
    v.sort_by_key(|p| p.bits);
    v
}

/// The fewest bits from which on (every coarser-to-finer step of [`BITS`])
/// `preset` keeps tracking with at most [`BUDGET_VOLTS`] of chatter.
fn needed(pts: &[Point]) -> Option<&Point> {
    let ok = |p: &Point| !p.lost && p.chatter <= BUDGET_VOLTS;
    let first_bad_from_top = pts.iter().rposition(|p| !ok(p));
    match first_bad_from_top {
        None => pts.first(),
        Some(i) => pts.get(i + 1),
    }
}

/// One sentence per plant: the encoder it needs (for BSDFC and BDFC, the
/// presets that compensate deadzone and friction), and the presets that
/// lose tracking at every resolution.
pub(crate) fn sentences(entries: &[&Entry]) -> Vec<String> {
    let mut out = Vec::new();
    for (s, label) in PLANTS {
        let need = |p: &str| {
            let pts = points(entries, s, p);
            needed(&pts).map(|x| (x.bits, x.rms, x.chatter))
        };
        let never: Vec<String> = Preset::ALL
            .iter()
            .filter(|p| points(entries, s, p.name()).iter().all(|x| x.lost))
            .map(|p| p.name().to_uppercase())
            .collect();
        let mut t = match (need("bsdfc"), need("bdfc")) {
            (Some((b, rms, ch)), Some((b2, _, _))) => format!(
                "The {label} needs a {b}-bit encoder for BSDFC ({b2} bits for BDFC): from {b} bits on it keeps \
                 tracking with at most {BUDGET_VOLTS} V of chatter ({:.4} mrad RMS, {ch:.3} V at {b} bits, q0 = pi/2)",
                rms * 1e3
            ),
            (Some((b, rms, ch)), None) => format!(
                "The {label} needs a {b}-bit encoder for BSDFC (no resolution of 10 to 24 bits for BDFC): from {b} \
                 bits on it keeps tracking with at most {BUDGET_VOLTS} V of chatter ({:.4} mrad RMS, {ch:.3} V at {b} \
                 bits, q0 = pi/2)",
                rms * 1e3
            ),
            (None, Some((b2, _, _))) => format!(
                "No encoder of 10 to 24 bits keeps BSDFC on the {label} tracking within {BUDGET_VOLTS} V \
                 (BDFC from {b2} bits on)"
            ),
            (None, None) => format!(
                "No encoder of 10 to 24 bits keeps BSDFC or BDFC on the {label} tracking within {BUDGET_VOLTS} V"
            ),
        };
        if !never.is_empty() {
            let verb = if never.len() == 1 { "loses" } else { "lose" };
            let _ = write!(
                t,
                "; {} {verb} tracking at every resolution",
                never.join(" and ")
            );
        }
        t.push('.');
        out.push(t);
    }
    out
}

/// The figure: per plant (a column), the RMS error (top) and the chatter
/// (bottom) against bits, log scales, one line per preset; a run that lost
/// tracking is a cross.
pub(crate) fn figure(dir: &Path, entries: &[&Entry]) -> Result<Captioned, BoxError> {
    let path = dir.join("encoder-bits.svg");
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1200, 640)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let (top, body) = root.split_vertically(40);
        top.draw(&Text::new(
            "Which encoder? RMS error and chatter against encoder bits per turn (q0 = pi/2, shipped law; x = lost tracking)",
            (12, 12),
            ("sans-serif", 16).into_font(),
        ))
        .map_err(|e| e.to_string())?;
        let (plots, legend) = body.split_horizontally(1080);
        let cells = plots.split_evenly((2, PLANTS.len()));
        let x_range = (f64::from(BITS[0]) - 0.5)..(f64::from(BITS[BITS.len() - 1]) + 0.5);
        for (col, (s, label)) in PLANTS.iter().enumerate() {
            for (row, (ylabel, pick)) in [("RMS error (mrad)", 0usize), ("chatter (V)", 1usize)]
                .iter()
                .enumerate()
            {
                let area = &cells[row * PLANTS.len() + col];
                let series: Vec<(usize, Vec<Point>)> = Preset::ALL
                    .iter()
                    .enumerate()
                    .map(|(i, p)| (i, points(entries, s, p.name())))
                    .collect();
                let value = |p: &Point| if *pick == 0 { p.rms * 1e3 } else { p.chatter };
                let vals: Vec<f64> = series
                    .iter()
                    .flat_map(|(_, pts)| pts.iter().map(value))
                    .filter(|v| v.is_finite() && *v > 0.0)
                    .collect();
                let lo = vals.iter().copied().fold(f64::INFINITY, f64::min).max(1e-6);
                let hi = vals.iter().copied().fold(0.0, f64::max).max(lo * 10.0);
                let mut chart = ChartBuilder::on(area)
                    .caption(
                        if row == 0 {
                            label.to_string()
                        } else {
                            String::new()
                        },
                        ("sans-serif", 14),
                    )
                    .margin(8)
                    .x_label_area_size(30)
                    .y_label_area_size(60)
                    .build_cartesian_2d(x_range.clone(), (lo / 1.5..hi * 1.5).log_scale())
                    .map_err(|e| e.to_string())?;
                let mut mesh = chart.configure_mesh();
                mesh.y_desc(*ylabel)
                    .x_desc("encoder bits")
                    .light_line_style(WHITE)
                    .bold_line_style(RGBColor(235, 235, 235))
                    .x_labels(8)
                    .y_labels(5);
                mesh.draw().map_err(|e| e.to_string())?;
                if *pick == 1 {
                    chart
                        .draw_series(std::iter::once(PathElement::new(
                            vec![(x_range.start, BUDGET_VOLTS), (x_range.end, BUDGET_VOLTS)],
                            BLACK.stroke_width(1),
                        )))
                        .map_err(|e| e.to_string())?;
                }
                for (i, pts) in &series {
                    let color = COLORS[*i];
                    let xy: Vec<(f64, f64)> = pts
                        .iter()
                        .map(|p| (f64::from(p.bits), value(p)))
                        .filter(|(_, v)| v.is_finite() && *v > 0.0)
                        .collect();
                    chart
                        .draw_series(LineSeries::new(xy, color.stroke_width(1)))
                        .map_err(|e| e.to_string())?;
                    for p in pts {
                        let v = value(p);
                        if !(v.is_finite() && v > 0.0) {
                            continue;
                        }
                        let at = (f64::from(p.bits), v);
                        if p.lost {
                            chart
                                .draw_series(std::iter::once(Cross::new(
                                    at,
                                    5,
                                    color.stroke_width(2),
                                )))
                                .map_err(|e| e.to_string())?;
                        } else {
                            chart
                                .draw_series(std::iter::once(Circle::new(at, 3, color.filled())))
                                .map_err(|e| e.to_string())?;
                        }
                    }
                }
            }
        }
        let font = ("sans-serif", 13).into_font();
        for (i, p) in Preset::ALL.iter().enumerate() {
            let y = 20 + 22 * i as i32;
            legend
                .draw(&PathElement::new(
                    vec![(8, y + 7), (30, y + 7)],
                    COLORS[i].stroke_width(3),
                ))
                .map_err(|e| e.to_string())?;
            legend
                .draw(&Text::new(p.name().to_uppercase(), (36, y), font.clone()))
                .map_err(|e| e.to_string())?;
        }
        legend
            .draw(&Text::new(
                format!("line: {BUDGET_VOLTS} V"),
                (8, 20 + 22 * 6),
                font.clone(),
            ))
            .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    bsmc_log::AtomicFile::write_all_to(&path, svg.as_bytes())
        .map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(Captioned {
        path,
        caption: format!(
            "The encoder a plant needs, from `bsmc reproduce`: each preset's RMS error (top) and voltage chatter \
             (bottom; the std of the per-sample change, the line at the {BUDGET_VOLTS} V budget) against the encoder's \
             bits per turn, {} to {}, at q0 = pi/2 with the shipped law (exact derivatives, the robust form at order n). \
             A cross is a run that lost tracking. {}",
            BITS[0],
            BITS[BITS.len() - 1],
            sentences(entries).join(" ")
        ),
    })
}

/// The section, appended to REPORT.md: the figure, a table, the sentences.
pub(crate) fn markdown(entries: &[&Entry], figure: &Captioned, out: &Path) -> String {
    let mut r = String::from(
        "\n## Which encoder? Error and chatter against encoder bits\n\nEvery preset with the shipped law at q0 = pi/2 \
         (`PLANT-vertical` scenarios, 20 s, exact derivatives), the encoder's resolution `2 pi / 2^bits` \
         (`sensor.resolution_rad`). Each cell: RMS error (mrad) / chatter (V); **lost** where the run lost tracking.\n\n",
    );
    for s in sentences(entries) {
        let _ = writeln!(r, "- {s}");
    }
    for (s, label) in PLANTS {
        let _ = write!(r, "\n#### {label}\n\n| preset |");
        for b in BITS {
            let _ = write!(r, " {b} bits |");
        }
        r.push_str("\n|---|");
        for _ in BITS {
            r.push_str("---|");
        }
        r.push('\n');
        for p in Preset::ALL {
            let _ = write!(r, "| {} |", p.name().to_uppercase());
            for x in points(entries, s, p.name()) {
                let _ = write!(
                    r,
                    " {} / {:.3}{} |",
                    crate::report::mrad(x.rms),
                    x.chatter,
                    if x.lost { " **lost**" } else { "" }
                );
            }
            r.push('\n');
        }
    }
    let rel = figure.path.strip_prefix(out).unwrap_or(&figure.path);
    let _ = writeln!(
        r,
        "\n![encoder-bits]({})\n\n*{}*\n",
        rel.display(),
        figure.caption
    );
    r
}
