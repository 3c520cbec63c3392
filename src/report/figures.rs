//! The per-scenario figures of `bsmc reproduce`, in the paper's layout, with
//! their captions.

use std::path::{Path, PathBuf};

use bsmc_sim::{Metrics, Recording, Scenario};

use crate::plot::{self, Figure, HLine, Line, Mark, Panel, COLORS};
use crate::results::preset_label;

use super::BoxError;

/// A figure file and its caption.
pub(crate) struct Captioned {
    pub path: PathBuf,
    pub caption: String,
}

fn color_of(preset: &str) -> plotters::style::RGBColor {
    match preset {
        "bc" => COLORS[0],
        "bsc" => COLORS[1],
        "bsdc" => COLORS[2],
        "bdfc" => COLORS[3],
        _ => COLORS[4],
    }
}

/// The scenario's disturbance events as figure marks.
fn marks(s: &Scenario) -> Vec<Mark> {
    let mut v = Vec::new();
    for p in &s.disturbances.voltage_pulses {
        v.push(Mark::Pulse {
            t0: p.start_secs,
            t1: p.end_secs,
            label: format!("{:+} V", p.volts),
        });
    }
    for m in &s.disturbances.mass_changes {
        v.push(Mark::Mass {
            t: m.time_secs,
            label: format!("{:+} kg", m.added_kg),
        });
    }
    v
}

fn events_sentence(s: &Scenario) -> String {
    let d = &s.disturbances;
    if d.voltage_pulses.is_empty() && d.mass_changes.is_empty() {
        return "No disturbances in this scenario.".into();
    }
    let mut parts = Vec::new();
    for p in &d.voltage_pulses {
        parts.push(format!(
            "a {} V pulse over [{}, {}) s (shaded)",
            p.volts, p.start_secs, p.end_secs
        ));
    }
    for m in &d.mass_changes {
        parts.push(format!(
            "{} kg added to the link at {} s (dashed line)",
            m.added_kg, m.time_secs
        ));
    }
    format!("Disturbances: {}.", parts.join(", "))
}

fn window_max(r: &Recording, col: &[f64], t0: f64, t1: f64) -> f64 {
    r.t.iter()
        .zip(col)
        .filter(|(t, _)| **t >= t0 && **t < t1)
        .fold(0.0f64, |m, (_, v)| m.max(v.abs()))
}

/// The four figures of one paper scenario (tracking error, voltage, friction,
/// deadzone), drawn into `dir`, with captions.
pub(crate) fn scenario_figures(
    dir: &Path,
    s: &Scenario,
    runs: &[(&Metrics, &Recording)],
) -> Result<Vec<Captioned>, BoxError> {
    let name = s.name.as_str();
    let w = (s.metrics_start_secs, s.duration_secs);
    let mut out = Vec::new();
    let events = events_sentence(s);

    // Tracking error over the metrics window, one panel per preset, one scale.
    let peak = runs
        .iter()
        .map(|(_, r)| window_max(r, &r.e, w.0, f64::INFINITY))
        .fold(0.0f64, f64::max);
    let (scale, unit) = if peak < 1e-3 {
        (1e6, "µrad")
    } else {
        (1e3, "mrad")
    };
    let transient = runs
        .iter()
        .map(|(_, r)| window_max(r, &r.e, 0.0, w.0))
        .fold(0.0f64, f64::max);
    let panels = runs
        .iter()
        .map(|(m, r)| Panel {
            title: format!(
                "{}: RMS {:.2} {unit}, max {:.2} {unit}",
                preset_label(&m.preset),
                m.rms_error_rad.unwrap_or(f64::NAN) * scale,
                m.max_error_rad.unwrap_or(f64::NAN) * scale
            ),
            ylabel: format!("e ({unit})"),
            lines: vec![Line {
                label: preset_label(&m.preset).into(),
                t: &r.t,
                y: r.e.iter().map(|x| x * scale).collect(),
                color: color_of(&m.preset),
            }],
            hlines: vec![],
        })
        .collect();
    let path = dir.join(format!("tracking-error-{name}.svg"));
    plot::draw(
        &path,
        &Figure {
            title: format!(
                "{name}: tracking error e = y - y_d after the start-up transient (t >= {} s)",
                w.0
            ),
            panels,
            window: w,
            marks: marks(s),
            shared_y: true,
        },
    )?;
    out.push(Captioned {
        path,
        caption: format!(
            "Tracking error `e = y - y_d` of the five controllers over the metrics window [{} s, {} s], one panel per \
             controller (BC at the top, BSDFC at the bottom), all on the same y scale in {unit} so that the panels compare \
             directly; each panel's title gives the RMS and the max error of the table. The start-up transient before {} s \
             (up to {:.1} mrad) is left out: on its scale the differences between the controllers vanish. {events} \
             The paper's counterparts are Fig. 3(a)/4(a) (simulation), Fig. 5 (simulated disturbances), Fig. 6(a) and \
             Fig. 8 (experiment).",
            w.0, w.1, w.0, transient * 1e3
        ),
    });

    // Voltage, all five overlaid.
    let path = dir.join(format!("voltage-{name}.svg"));
    plot::draw(
        &path,
        &Figure {
            title: format!("{name}: control voltage V (t >= {} s)", w.0),
            panels: vec![Panel {
                title: "applied (saturated) controller voltage".into(),
                ylabel: "V (V)".into(),
                lines: runs
                    .iter()
                    .map(|(m, r)| Line {
                        label: preset_label(&m.preset).into(),
                        t: &r.t,
                        y: r.voltage.clone(),
                        color: color_of(&m.preset),
                    })
                    .collect(),
                hlines: vec![],
            }],
            window: w,
            marks: marks(s),
            shared_y: false,
        },
    )?;
    out.push(Captioned {
        path,
        caption: format!(
            "Controller voltage `V` of the five controllers over [{} s, {} s], overlaid (legend right of the plot). The \
             spread between the curves is what each controller adds to hold the link on the reference; the \
             `voltage chatter` column is the standard deviation of its sample-to-sample change. {events} Paper: \
             Fig. 6(e) (`u_d` of BSDFC, experiment).",
            w.0, w.1
        ),
    });

    let Some((m, r)) = runs.iter().find(|(m, _)| m.preset == "bsdfc") else {
        return Ok(out);
    };
    // Friction: truth vs estimate, and the estimation error.
    let err: Vec<f64> = r
        .friction_hat
        .iter()
        .zip(&r.friction)
        .map(|(a, b)| a - b)
        .collect();
    let path = dir.join(format!("friction-{name}.svg"));
    plot::draw(
        &path,
        &Figure {
            title: format!(
                "{name}, BSDFC: friction torque, true and estimated (t >= {} s)",
                w.0
            ),
            panels: vec![
                Panel {
                    title: "true F_f and the observer's estimate F_f_hat".into(),
                    ylabel: "F_f (Nm)".into(),
                    lines: vec![
                        Line {
                            label: "true F_f".into(),
                            t: &r.t,
                            y: r.friction.clone(),
                            color: COLORS[0],
                        },
                        Line {
                            label: "estimate F_f_hat".into(),
                            t: &r.t,
                            y: r.friction_hat.clone(),
                            color: COLORS[3],
                        },
                    ],
                    hlines: vec![],
                },
                Panel {
                    title: "estimation error F_f_hat - F_f".into(),
                    ylabel: "error (Nm)".into(),
                    lines: vec![Line {
                        label: "F_f_hat - F_f".into(),
                        t: &r.t,
                        y: err,
                        color: COLORS[5],
                    }],
                    hlines: vec![],
                },
            ],
            window: w,
            marks: marks(s),
            shared_y: false,
        },
    )?;
    out.push(Captioned {
        path,
        caption: format!(
            "BSDFC's friction observer over [{} s, {} s]: top, the plant's true friction torque and its estimate; \
             bottom, their difference on its own scale. Correlation {} and normalised RMS error {} (columns \
             `friction corr.` and `friction NRMSE`). {events} Paper: Fig. 4(b) (simulation), Fig. 6(d) (experiment).",
            w.0,
            w.1,
            m.friction_correlation
                .map_or("-".into(), |c| format!("{c:.3}")),
            m.friction_nrmse.map_or("-".into(), |c| format!("{c:.3}")),
        ),
    });

    // Deadzone: V_d and D(V), their difference.
    let dz = s.link_params().deadzone;
    let diff: Vec<f64> = r.d_v.iter().zip(&r.v_d).map(|(a, b)| a - b).collect();
    let (vmin, vmax) =
        r.t.iter()
            .zip(&r.voltage)
            .filter(|(t, _)| **t >= w.0)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (_, v)| {
                (lo.min(*v), hi.max(*v))
            });
    let inside =
        r.t.iter()
            .zip(&r.voltage)
            .filter(|(t, v)| **t >= w.0 && **v > dz.d_l_volts && **v < dz.d_r_volts)
            .count();
    let n_win = r.t.iter().filter(|t| **t >= w.0).count().max(1);
    let path = dir.join(format!("deadzone-{name}.svg"));
    plot::draw(
        &path,
        &Figure {
            title: format!(
                "{name}, BSDFC: deadzone output D(V) against the desired V_d (t >= {} s)",
                w.0
            ),
            panels: vec![
                Panel {
                    title: "desired deadzone output V_d and the true deadzone output D(V) of the voltage".into(),
                    ylabel: "volts".into(),
                    lines: vec![
                        Line {
                            label: "V_d".into(),
                            t: &r.t,
                            y: r.v_d.clone(),
                            color: COLORS[0],
                        },
                        Line {
                            label: "D(V)".into(),
                            t: &r.t,
                            y: r.d_v.clone(),
                            color: COLORS[3],
                        },
                    ],
                    hlines: vec![
                        HLine {
                            y: dz.d_r_volts,
                            label: format!(" d_r = {} V", dz.d_r_volts),
                        },
                        HLine {
                            y: dz.d_l_volts,
                            label: format!(" d_l = {} V", dz.d_l_volts),
                        },
                    ],
                },
                Panel {
                    title: "compensation error D(V) - V_d (zero with exact deadzone estimates)".into(),
                    ylabel: "D(V) - V_d (V)".into(),
                    lines: vec![Line {
                        label: "D(V) - V_d".into(),
                        t: &r.t,
                        y: diff,
                        color: COLORS[5],
                    }],
                    hlines: vec![],
                },
            ],
            window: w,
            marks: marks(s),
            shared_y: false,
        },
    )?;
    let regime = if inside == 0 {
        format!(
            "Here the drive never enters the deadzone: over the window `V` stays in [{vmin:.2}, {vmax:.2}] V, outside \
             [d_l, d_r] = [{}, {}] V (gravity on the horizontal link holds it there), so `D(V) = m_r (V - d_r)` throughout \
             and the top panel shows two nearly equal curves. That is not a failure: the compensation is judged by the \
             bottom panel, which is only the error of the estimates `mr_hat`, `dmr_hat` seen through the inverse.",
            dz.d_l_volts, dz.d_r_volts
        )
    } else {
        format!(
            "Here the drive crosses the deadzone with the reference: over the window `V` spans [{vmin:.2}, {vmax:.2}] V and \
             lies inside [d_l, d_r] = [{}, {}] V (the dashed lines) in {:.1} % of the samples, where the deadzone \
             swallows the voltage unless the inverse jumps across it; spikes in the bottom panel are the crossings.",
            dz.d_l_volts,
            dz.d_r_volts,
            inside as f64 * 100.0 / n_win as f64
        )
    };
    out.push(Captioned {
        path,
        caption: format!(
            "BSDFC's deadzone compensation over [{} s, {} s]: top, the output `V_d` the controller wants from the \
             deadzone and the output `D(V)` the true deadzone gives for the voltage it sends; bottom, `D(V) - V_d` \
             on its own scale (RMS {:.3} V, column `D(V) - V_d RMS`). {regime} {events} Paper: Fig. 4(c).",
            w.0, w.1, m.deadzone_error_rms_volts.unwrap_or(f64::NAN)
        ),
    });
    Ok(out)
}
