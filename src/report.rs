//! The figures and the Markdown of `bsmc reproduce`: per-scenario figures in
//! the paper's layout with captions, the column definitions, and every claim
//! (the paper's and the README's) as a verdict computed from the runs.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use bsmc_sim::{Metrics, Recording, Scenario};
use serde::Serialize;

use crate::plot::{self, Figure, HLine, Line, Mark, Panel, COLORS};
use crate::reproduce::{comparison_table, preset_label, Entry, PAPER_SCENARIOS};

type BoxError = Box<dyn std::error::Error + Send + Sync>;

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

/// One claim with its measured verdict.
#[derive(Clone, Debug, Serialize)]
pub(crate) struct Verdict {
    /// Where the claim is made: `paper` (with the figure) or `README`.
    pub source: String,
    /// The claim, with the criterion used to judge it.
    pub claim: String,
    /// `REPRODUCED`, `PARTLY REPRODUCED`, `NOT REPRODUCED` (paper) or
    /// `CONFIRMED`, `DIFFERS` (README statements of this implementation).
    pub verdict: &'static str,
    /// The measured numbers behind the verdict.
    pub evidence: String,
}

fn cmp<'a>(entries: &[&'a Entry], s: &str, p: &str) -> Option<&'a Metrics> {
    entries
        .iter()
        .find(|e| e.study == "comparison" && e.metrics.scenario == s && e.metrics.preset == p)
        .map(|e| &e.metrics)
}

/// `x` rad in mrad, `-` when absent (NaN: a run not scored).
pub(crate) fn mrad(x: f64) -> String {
    if x.is_nan() {
        "-".into()
    } else {
        format!("{:.4}", x * 1e3)
    }
}

fn paper(ok: usize, of: usize) -> &'static str {
    if ok == of {
        "REPRODUCED"
    } else if ok == 0 {
        "NOT REPRODUCED"
    } else {
        "PARTLY REPRODUCED"
    }
}

fn readme(ok: bool) -> &'static str {
    if ok {
        "CONFIRMED"
    } else {
        "DIFFERS"
    }
}

/// Every claim of the paper (Figs. 3-8, Table 1) and of the README, judged on
/// the runs.
pub(crate) fn verdicts(entries: &[&Entry]) -> Vec<Verdict> {
    let mut v = Vec::new();
    let rms = |s: &str, p: &str| {
        cmp(entries, s, p).map_or(f64::NAN, |m| m.rms_error_rad.unwrap_or(f64::NAN))
    };
    // ranked: neither diverged nor lost tracking (MODEL.md section 10)
    let ranked = |s: &str, p: &str| cmp(entries, s, p).is_some_and(Metrics::ranked);
    let tag = |s: &str, p: &str| if ranked(s, p) { "" } else { " (lost tracking)" };
    // "A better than B" in a list of scenarios (RMS error); a run that lost
    // tracking is never ranked: A's is never better, and B's makes A better
    // only for a plain "better than" (a "by a factor" needs both numbers)
    let better = |a: &str, b: &str, scenarios: &[&str], factor: f64| {
        let mut ok = 0;
        let mut ev = Vec::new();
        for s in scenarios {
            let (x, y) = (rms(s, a), rms(s, b));
            let wins = match (ranked(s, a), ranked(s, b)) {
                (true, true) => x * factor < y,
                (true, false) => factor <= 1.0 && cmp(entries, s, b).is_some(),
                _ => false,
            };
            if wins {
                ok += 1;
            }
            ev.push(format!(
                "{s}: {} {}{} vs {} {}{} mrad ({:.2}x)",
                preset_label(a),
                mrad(x),
                tag(s, a),
                preset_label(b),
                mrad(y),
                tag(s, b),
                y / x
            ));
        }
        (ok, ev.join("; "))
    };
    let paper_sim = ["paper-sim"];
    let (ok, ev) = better("bsc", "bc", &paper_sim, 1.0);
    let (ok_all, _) = better("bsc", "bc", &PAPER_SCENARIOS, 1.0);
    v.push(Verdict {
        source: "paper, Fig. 3(a)".into(),
        claim: "Adding sliding mode improves backstepping: BSC has a smaller RMS error than BC (simulation, paper-sim).".into(),
        verdict: paper(ok, 1),
        evidence: format!("{ev}. Over all eight scenarios BSC beats BC in {ok_all} of 8."),
    });
    let (ok, ev) = better("bsdc", "bsc", &paper_sim, 1.0);
    let (ok_all, _) = better("bsdc", "bsc", &PAPER_SCENARIOS, 1.0);
    v.push(Verdict {
        source: "paper, Fig. 4(a)".into(),
        claim: "Deadzone compensation improves on BSC: BSDC has a smaller RMS error than BSC (paper-sim).".into(),
        verdict: paper(ok, 1),
        evidence: format!("{ev}. Over all eight scenarios BSDC beats BSC in {ok_all} of 8."),
    });
    let (ok, ev) = better("bsdfc", "bsdc", &paper_sim, 2.0);
    v.push(Verdict {
        source: "paper, Fig. 4(a)".into(),
        claim: "Friction compensation reduces the error \"significantly\": BSDFC's RMS error is less than half of BSDC's (paper-sim).".into(),
        verdict: paper(ok, 1),
        evidence: ev,
    });
    if let Some(m) = cmp(entries, "paper-sim", "bsdfc") {
        let c = m.friction_correlation.unwrap_or(f64::NAN);
        v.push(Verdict {
            source: "paper, Fig. 4(b)".into(),
            claim: "The friction torque is \"estimated well\": correlation of true and estimated friction at least 0.9 (BSDFC, paper-sim).".into(),
            verdict: paper(usize::from(c >= 0.9), 1),
            evidence: format!(
                "correlation {c:.3}, normalised RMS error {}",
                m.friction_nrmse.map_or("-".into(), |x| format!("{x:.3}"))
            ),
        });
    }
    if let (Some(a), Some(b)) = (
        cmp(entries, "paper-sim", "bsdfc"),
        cmp(entries, "paper-sim", "bsc"),
    ) {
        v.push(Verdict {
            source: "paper, Fig. 4(c)".into(),
            claim: "The controller output approaches the deadzone output: BSDFC's D(V) - V_d RMS is at most a third of the uncompensated BSC's (paper-sim).".into(),
            verdict: paper(usize::from(a.deadzone_error_rms_volts.unwrap_or(f64::NAN) * 3.0 <= b.deadzone_error_rms_volts.unwrap_or(f64::NAN)), 1),
            evidence: format!(
                "BSDFC {:.3} V, BSC {:.3} V (without compensation `D(V) - V_d` is the deadzone itself, about d_r)",
                a.deadzone_error_rms_volts.unwrap_or(f64::NAN), b.deadzone_error_rms_volts.unwrap_or(f64::NAN)
            ),
        });
    }
    // disturbance robustness: BSDFC's peak below each rival's after each event
    let robust = |s: &str, rivals: &[&str]| {
        let Some(a) = cmp(entries, s, "bsdfc") else {
            return (0, 0, String::new());
        };
        let mut ok = 0;
        let mut ev = Vec::new();
        for (i, pa) in a.disturbance_peaks.iter().enumerate() {
            let mut best = true;
            let mut row = format!(
                "{} at {} s: BSDFC {}",
                pa.kind,
                pa.time_secs,
                mrad(pa.peak_error_rad)
            );
            for r in rivals {
                if let Some(pb) = cmp(entries, s, r).and_then(|m| m.disturbance_peaks.get(i)) {
                    best &= pa.peak_error_rad < pb.peak_error_rad;
                    let _ = write!(row, ", {} {}", preset_label(r), mrad(pb.peak_error_rad));
                }
            }
            ok += usize::from(best);
            ev.push(row);
        }
        (ok, a.disturbance_peaks.len(), ev.join("; "))
    };
    let (ok, n, ev) = robust("paper-sim-disturbed", &["bdfc"]);
    v.push(Verdict {
        source: "paper, Fig. 5".into(),
        claim: "Under the 0.5 V pulses and the 1.5x mass, BSDFC is more robust than BDFC: a smaller peak error in the 1 s after every disturbance event (paper-sim-disturbed).".into(),
        verdict: paper(ok, n),
        evidence: format!(
            "smaller after {ok} of {n} events (peaks in mrad: {ev}); RMS BSDFC {} vs BDFC {} mrad",
            mrad(rms("paper-sim-disturbed", "bsdfc")),
            mrad(rms("paper-sim-disturbed", "bdfc"))
        ),
    });
    let e = "paper-experiment";
    let (ok1, ev1) = better("bsdfc", "bsc", &[e], 2.0);
    let (ok2, ev2) = better("bsdfc", "bsdc", &[e], 2.0);
    v.push(Verdict {
        source: "paper, Fig. 6(a) and Table 1".into(),
        claim: "With the experiment gains BSDFC's error is \"reduced considerably\" against BSC and BSDC: less than half of each one's RMS error (paper-experiment; simulated here, the paper's is a measurement). Table 1's numbers are not in the text of the paper available to us, so only this statement is compared.".into(),
        verdict: paper(ok1 + ok2, 2),
        evidence: format!("{ev1}; {ev2}"),
    });
    let (ok, n, ev) = robust("paper-experiment-disturbed", &["bc", "bdfc"]);
    v.push(Verdict {
        source: "paper, Fig. 8".into(),
        claim: "Under the 1.8 kg payload and the 1 V pulses BSDFC is \"the most robust\" of BC, BDFC and BSDFC: the smallest peak error after every event (paper-experiment-disturbed).".into(),
        verdict: paper(ok, n),
        evidence: format!("smallest after {ok} of {n} events (peaks in mrad: {ev})"),
    });
    // best preset per scenario
    let mut best = Vec::new();
    for s in PAPER_SCENARIOS {
        if let Some(b) = entries
            .iter()
            .filter(|e| e.study == "comparison" && e.metrics.scenario == s)
            .filter_map(|e| e.metrics.ranked_rms_error_rad().map(|r| (r, e)))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, e)| e)
        {
            best.push((s, b.metrics.preset.clone()));
        } else {
            best.push((s, String::new()));
        }
    }
    let count = |p: &str| best.iter().filter(|(_, b)| b == p).count();
    let unranked = count("");
    let list = best
        .iter()
        .map(|(s, b)| {
            if b.is_empty() {
                format!("{s} not ranked: every preset lost tracking")
            } else {
                format!("{s} {}", preset_label(b))
            }
        })
        .collect::<Vec<_>>()
        .join(", ");
    v.push(Verdict {
        source: "paper, sections 4.1-4.2 and conclusions".into(),
        claim: "The proposed BSDFC tracks best: the smallest RMS error of the five in every paper scenario.".into(),
        verdict: paper(count("bsdfc"), PAPER_SCENARIOS.len()),
        evidence: format!("BSDFC best in {} of 8 ({list})", count("bsdfc")),
    });

    // The README's statements about this implementation.
    v.push(Verdict {
        source: "README".into(),
        claim: "Of the paper scenarios, the two disturbed ones at q0 = 0 are not ranked (every preset loses tracking there); of the other six BDFC has the lowest RMS error in 5, BSDFC in 1."
            .into(),
        verdict: readme(unranked == 2 && count("bdfc") == 5 && count("bsdfc") == 1),
        evidence: format!(
            "not ranked {unranked} of 8, BDFC {} of 8, BSDFC {} of 8 ({list})",
            count("bdfc"),
            count("bsdfc")
        ),
    });
    let disturbed = [
        "paper-sim-disturbed",
        "paper-sim-vertical-disturbed",
        "paper-experiment-disturbed",
        "paper-experiment-vertical-disturbed",
    ];
    let (mut ok, mut n) = (0, 0);
    for s in disturbed {
        let (a, b, _) = robust(s, &["bdfc"]);
        ok += a;
        n += b;
    }
    v.push(Verdict {
        source: "README".into(),
        claim: "In the four disturbed scenarios BSDFC has the smaller peak error (within 1 s) than BDFC after 9 of the 12 disturbance events.".into(),
        verdict: readme(ok == 9 && n == 12),
        evidence: format!("{ok} of {n} events"),
    });
    let mass_peak = |m: Option<&Metrics>| {
        m.and_then(|m| {
            m.disturbance_peaks
                .iter()
                .find(|p| p.kind == "mass-change")
                .map(|p| p.peak_error_rad)
        })
        .unwrap_or(f64::NAN)
    };
    let ungated = |p: &str| {
        entries
            .iter()
            .find(|e| e.study == "deadzone-gate" && e.metrics.preset == p)
            .map(|e| &e.metrics)
    };
    let s = "paper-sim-disturbed";
    let (g, gb, u) = (
        mass_peak(cmp(entries, s, "bsdfc")),
        mass_peak(cmp(entries, s, "bdfc")),
        mass_peak(ungated("bsdfc")),
    );
    let u_rms = ungated("bsdfc").map_or(f64::NAN, |m| m.rms_error_rad.unwrap_or(f64::NAN));
    v.push(Verdict {
        source: "README".into(),
        claim: "What the deadzone gate costs: on the horizontal link the payload at 10 s throws BSDFC 34.5 mrad (BDFC 51.0) against 11.1 mrad with the ungated laws (RMS 3.07 against 0.63 mrad).".into(),
        verdict: readme(
            (g * 1e3 - 34.5).abs() < 0.05
                && (gb * 1e3 - 51.0).abs() < 0.05
                && (u * 1e3 - 11.1).abs() < 0.05,
        ),
        evidence: format!(
            "peak after the payload change: gated BSDFC {:.1}, BDFC {:.1}, ungated BSDFC {:.1} mrad; RMS gated {:.2}, ungated {:.2} mrad",
            g * 1e3,
            gb * 1e3,
            u * 1e3,
            rms(s, "bsdfc") * 1e3,
            u_rms * 1e3
        ),
    });
    let mut ratios = Vec::new();
    for s in ["paper-sim-vertical", "paper-experiment-vertical"] {
        for p in ["bsdc", "bdfc", "bsdfc"] {
            ratios.push(rms(s, "bsc") / rms(s, p));
        }
    }
    let (lo, hi) = ratios
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), r| (a.min(*r), b.max(*r)));
    v.push(Verdict {
        source: "README".into(),
        claim: "At the vertical point BSDC, BDFC and BSDFC cut the RMS error 8-31x against BSC (paper-sim-vertical, paper-experiment-vertical; a test asserts > 3x).".into(),
        verdict: readme(lo > 3.0 && lo.round() >= 8.0 && hi.round() <= 31.0 && hi.round() >= 30.0),
        evidence: format!("{lo:.1}x to {hi:.1}x"),
    });
    let mut conv = Vec::new();
    let mut conv_ok = true;
    let mut dz_lo = f64::INFINITY;
    let mut dz_hi = 0.0f64;
    for p in ["bsdc", "bdfc", "bsdfc"] {
        if let Some(e) = entries.iter().find(|e| {
            e.study == "comparison" && e.metrics.scenario == "paper-sim" && e.metrics.preset == p
        }) {
            let d = e.final_deadzone.unwrap_or([f64::NAN; 4]);
            conv_ok &= (d[0] - 1.0).abs() < 0.05 && (d[2] - 0.30).abs() < 0.015;
            dz_lo = dz_lo.min(e.metrics.deadzone_error_rms_volts.unwrap_or(f64::NAN));
            dz_hi = dz_hi.max(e.metrics.deadzone_error_rms_volts.unwrap_or(f64::NAN));
            conv.push(format!(
                "{} mr {:.3}, dmr {:.3} V",
                preset_label(p),
                d[0],
                d[2]
            ));
        }
    }
    v.push(Verdict {
        source: "README".into(),
        claim: "On the horizontal link (paper-sim) the gated deadzone estimates converge: after 20 s mr within 5 % of 1 and dmr within 0.015 V of 0.30 V for BSDC, BDFC and BSDFC, with D(V) - V_d 0.04-0.13 V RMS.".into(),
        verdict: readme(conv_ok && dz_lo >= 0.035 && dz_hi < 0.135),
        evidence: format!("{}; D(V) - V_d {dz_lo:.3}-{dz_hi:.3} V RMS", conv.join("; ")),
    });
    let mut worse = 0;
    let mut n = 0;
    let mut pct = Vec::new();
    for s in ["paper-sim-vertical", "paper-experiment-vertical"] {
        for p in ["bsdc", "bsdfc"] {
            let f = |law: &str| {
                entries
                    .iter()
                    .find(|e| {
                        e.study == "deadzone-laws"
                            && e.variant == law
                            && e.metrics.scenario == s
                            && e.metrics.preset == p
                    })
                    .map_or(f64::NAN, |e| e.metrics.rms_error_rad.unwrap_or(f64::NAN))
            };
            let (c, pr) = (f("corrected"), f("printed"));
            n += 1;
            worse += usize::from(pr > c);
            pct.push((pr / c - 1.0) * 100.0);
        }
    }
    let (plo, phi) = pct
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(*x), b.max(*x))
        });
    v.push(Verdict {
        source: "README".into(),
        claim: "The printed deadzone laws track worse than the corrected ones in all four checked cases, by 3-14 %.".into(),
        verdict: readme(worse == n && plo.round() >= 3.0 && phi.round() <= 14.0),
        evidence: format!("worse in {worse} of {n}, by {plo:.1} % to {phi:.1} %"),
    });
    let disc = |label: &str, p: &str| {
        entries
            .iter()
            .find(|e| e.study == "discretization" && e.variant == label && e.metrics.preset == p)
    };
    let lit: Vec<&&Entry> = ["bsc", "bsdfc"]
        .iter()
        .filter_map(|p| disc("d2 = 1, sat(s/phi)", p))
        .chain(
            ["bsc", "bsdfc"]
                .iter()
                .filter_map(|p| disc("literal (d2 = 1, sgn(s))", p)),
        )
        .collect();
    let def = disc("default (d2 rule, sat(s/phi))", "bsdfc");
    let unstable = !lit.is_empty() && lit.iter().all(|e| e.spectral_radius > 1.0);
    let (slo, shi) = lit.iter().fold((f64::INFINITY, 0.0f64), |(a, b), e| {
        (
            a.min(e.metrics.saturation_fraction.unwrap_or(f64::NAN)),
            b.max(e.metrics.saturation_fraction.unwrap_or(f64::NAN)),
        )
    });
    let def_ok = def.is_some_and(|e| e.spectral_radius < 1.0 && !e.metrics.diverged);
    v.push(Verdict {
        source: "README".into(),
        claim: "With d2 = 1 as printed the experiment gains are unstable at 500 Hz (spectral radius > 1, 84-87 % of the samples saturated); with the section 8 damping scale the loop is stable and BSDFC tracks to about 0.008 mrad RMS.".into(),
        verdict: readme(
            unstable
                && (slo * 100.0).round() >= 84.0
                && (shi * 100.0).round() <= 87.0
                && def_ok
                && def.is_some_and(|e| (e.metrics.rms_error_rad.unwrap_or(f64::NAN) * 1e3 - 0.008).abs() < 0.0015),
        ),
        evidence: format!(
            "d2 = 1: spectral radius {}, saturated {:.1}-{:.1} %; default: radius {}, BSDFC RMS {} mrad",
            lit.iter()
                .map(|e| format!("{:.3}", e.spectral_radius))
                .collect::<Vec<_>>()
                .join("/"),
            slo * 100.0,
            shi * 100.0,
            def.map_or("-".into(), |e| format!("{:.4}", e.spectral_radius)),
            def.map_or("-".into(), |e| mrad(e.metrics.rms_error_rad.unwrap_or(f64::NAN)))
        ),
    });
    // relative to the scenario's own v_s (the comparison run)
    let mut spread = 0.0f64;
    for s in ["paper-sim", "paper-sim-vertical"] {
        for p in bsmc_core::Preset::ALL {
            let base = rms(s, p.name());
            for e in entries.iter().filter(|e| {
                e.study == "stribeck" && e.metrics.scenario == s && e.metrics.preset == p.name()
            }) {
                spread =
                    spread.max((e.metrics.rms_error_rad.unwrap_or(f64::NAN) / base - 1.0).abs());
            }
        }
    }
    v.push(Verdict {
        source: "README".into(),
        claim: "The Stribeck velocity v_s in {1e-3, 1e-2, 1e-1} rad/s changes the RMS errors by less than 16 % against the scenario's own v_s = 1e-3 rad/s (paper-sim, paper-sim-vertical, every preset).".into(),
        verdict: readme(spread < 0.16),
        evidence: format!("largest change |RMS / RMS(scenario v_s) - 1| = {:.1} %", spread * 100.0),
    });
    v
}

const COLUMNS: &str = "\
All metrics are computed in `bsmc_sim::run_with` (crates/bsmc-sim/src/runner.rs) from the control instants \
`t_k = k T` (`T` = 2 ms) of the **metrics window** `t_k >= metrics_start_secs` (2 s in every paper scenario) up to \
the end of the run (20 s, 25 s for the experiment scenarios, or the divergence instant). `N` is the number of \
instants in the window.

| column | definition | unit |
|---|---|---|
| sensor | the angle sensor of the run (MODEL.md section 10): `ideal` (the exact angle, the paper's), `16-bit` (`sensor.resolution_rad` = 2 pi / 2^16 = 9.59e-5 rad, read in the same sample), `20-bit` (2 pi / 2^20) | - |
| RMS error | `sqrt( (1/N) sum_k (q(t_k) - y_d(t_k))^2 )`, `q` the true link angle (the encoder reading `y` is its quantised value with a real encoder) | mrad |
| max error | `max_k |q(t_k) - y_d(t_k)|` over the window | mrad |
| voltage chatter | population standard deviation of the sample-to-sample change `V(t_k) - V(t_(k-1))` of the applied (saturated) controller voltage, over consecutive instants of the window | V |
| D(V) - V_d RMS | `sqrt( (1/N) sum_k (D(V(t_k)) - V_d(t_k))^2 )`: `D` the plant's true deadzone applied to the controller voltage (disturbance pulses not included), `V_d` the output the controller asked of the deadzone. Zero when the deadzone inverse is exact; about `d_r` = 0.30 V for the presets without deadzone compensation (BC, BSC), where `V = V_d` | V |
| friction corr. | Pearson correlation of the true friction torque `F_f(t_k)` and the observer's estimate `F_f_hat(t_k)` over the window; `-` for the presets without friction compensation (BC, BSC, BSDC) | 1 |
| friction NRMSE | `sqrt( sum_k (F_f_hat - F_f)^2 / sum_k F_f^2 )` over the window (in results.json and the friction captions) | 1 |
| diverged | `yes` if `|q - y_d|` exceeded `divergence_rad` (0.5 rad) or became NaN at some instant; the run stops there (`yes, before the window`: before the window started, so the window columns show `-`; a run with an empty window shows `-` too). Rankings (lowest RMS error) skip every diverged run | - |
| lost tracking | `yes` if over the window the RMS error exceeds half the RMS of the reference about `q0`, or the voltage is saturated on more than 1 % of the instants outside the 0.5 s after each pulse start, pulse end and payload change, or the run diverged (MODEL.md section 10). A run that lost tracking is shown and never ranked | - |
| peak error after an event (`event`, `t (s)`, per preset) | `max |q(t_k) - y_d(t_k)|` over `t_k` in `[t_event, t_event + 1 s)`, for each pulse start (`pulse-start`) and each payload change (`mass-change`) of the scenario | mrad |
| final mr, ml, dmr, dml | the deadzone estimates `mr_hat`, `ml_hat`, `dmr_hat = (m_r d_r)_hat`, `dml_hat = (m_l d_l)_hat` at the last instant of the run (truth 1, 1, 0.30 V, -0.32 V) | 1, V |
| spectral radius | largest eigenvalue modulus of the linearised sampled closed loop (`bsmc analyze`; below 1 = stable) | 1 |
| saturated | fraction of the window's instants at which the voltage was at its limit | % |
| Stribeck table | RMS error as above, per preset, with `plant.v_s` (plant and controller) set to the row's value | mrad |
";

/// The report.
pub(crate) fn markdown(
    entries: &[&Entry],
    verdicts: &[Verdict],
    secs: f64,
    figures: &[Captioned],
    out: &Path,
) -> String {
    let mut r = String::new();
    let _ = writeln!(r, "# bsmc reproduction report\n");
    let _ = writeln!(r, "Produced by `bsmc reproduce` (bsmc {}): {} closed-loop runs, simulated in {:.1} s wall-clock on {} threads. \
        The committed copy, docs/REPORT.md with docs/figures/, is regenerated by `scripts/figures.sh`. \
        Errors are over the metrics window [2 s, end] (see [Columns](#columns)).\n", env!("CARGO_PKG_VERSION"), entries.len(), secs, rayon::current_num_threads());
    let _ = writeln!(r, "Contents: [Columns](#columns), [Verdicts](#verdicts), [Against the paper](#against-the-paper), \
        [Five-controller comparison](#five-controller-comparison), [Printed vs corrected deadzone laws](#printed-vs-corrected-deadzone-laws), \
        [Discretisation](#literal-vs-default-discretisation-experiment-gains-paper-experiment), [Stribeck](#stribeck-velocity-sensitivity-rms-error-mrad), \
        [Figures](#figures), [Order n](#order-n-motor-link-and-flexible-joint).\n");
    let _ = writeln!(r, "## Columns\n\n{COLUMNS}");

    let _ = writeln!(r, "## Verdicts\n\nEach claim with the criterion it is judged by, and the verdict computed from this run's data. \
        Claims of the paper are REPRODUCED, PARTLY REPRODUCED or NOT REPRODUCED; the README's statements about this implementation \
        are CONFIRMED or DIFFERS (then the README is out of date).\n");
    for (i, v) in verdicts.iter().enumerate() {
        let _ = writeln!(
            r,
            "{}. **Claim** ({}): {}  \n   **Verdict: {}** — {}\n",
            i + 1,
            v.source,
            v.claim,
            v.verdict,
            v.evidence
        );
    }

    let _ = writeln!(r, "## Against the paper\n\nThe paper prints no tracking-error number in the text available to us \
        (the PDF text dump has the caption references to Table 1, but not the table's values), so our numbers are set beside \
        the paper's statements for each figure, and beside the numbers it does print: the plant and disturbance values and \
        the deadzone parameters.\n");
    let _ = writeln!(r, "| paper | paper's statement | our scenario | our numbers (RMS error, mrad) | verdict |\n|---|---|---|---|---|");
    let row = |fig: &str, text: &str, s: &str, presets: &[&str], verdict: &str| {
        let nums = presets
            .iter()
            .filter_map(|p| {
                cmp(entries, s, p).map(|m| {
                    format!(
                        "{} {}",
                        preset_label(p),
                        mrad(m.rms_error_rad.unwrap_or(f64::NAN))
                    )
                })
            })
            .collect::<Vec<_>>()
            .join(", ");
        format!("| {fig} | {text} | {s} | {nums} | {verdict} |\n")
    };
    let vd = |src: &str| {
        verdicts
            .iter()
            .filter(|v| v.source == src)
            .map(|v| v.verdict)
            .collect::<Vec<_>>()
            .join(", ")
    };
    r.push_str(&row(
        "Fig. 3(a)",
        "BSC's error improved over BC's by the sliding mode",
        "paper-sim",
        &["bc", "bsc"],
        &vd("paper, Fig. 3(a)"),
    ));
    r.push_str(&row(
        "Fig. 4(a)",
        "BSDC better than BSC; BSDFC's error reduced significantly",
        "paper-sim",
        &["bsc", "bsdc", "bsdfc"],
        &vd("paper, Fig. 4(a)"),
    ));
    r.push_str(&row(
        "Fig. 5",
        "BSDFC more robust than BDFC to 0.5 V pulses (5 s, 15 s) and a 1.5x mass (10 s)",
        "paper-sim-disturbed",
        &["bdfc", "bsdfc"],
        &vd("paper, Fig. 5"),
    ));
    r.push_str(&row(
        "Fig. 6(a), Table 1",
        "BSDFC's error reduced considerably against BSC and BSDC (Table 1 values not available)",
        "paper-experiment",
        &["bsc", "bsdc", "bsdfc"],
        &vd("paper, Fig. 6(a) and Table 1"),
    ));
    r.push_str(&row(
        "Fig. 8",
        "BSDFC the most robust of BC, BDFC, BSDFC to +1.8 kg and 1 V pulses (5 s, 15 s)",
        "paper-experiment-disturbed",
        &["bc", "bdfc", "bsdfc"],
        &vd("paper, Fig. 8"),
    ));
    let _ = writeln!(r, "\nThe printed values the scenarios take over (paper section 4): reference `y_d = 0.005 sin(1.2566 t)` rad; \
        friction `F_s` = 0.06 Nm, `F_c` = 0.054 Nm, `sigma0` = 2300 Nm/rad, `sigma1` = 5.4, `sigma2` = 2.3 Nm s/rad; \
        sample rate 500 Hz; disturbances as in the captions of Figs. 5 and 8. Deadzone: the paper's values against the \
        final estimates (20 s of paper-sim, gated laws, initial estimates at the truth):\n");
    let _ = writeln!(
        r,
        "| parameter | paper | BSDC | BDFC | BSDFC |\n|---|---|---|---|---|"
    );
    let fin = |p: &str| {
        entries
            .iter()
            .find(|e| {
                e.study == "comparison"
                    && e.metrics.scenario == "paper-sim"
                    && e.metrics.preset == p
            })
            .and_then(|e| e.final_deadzone)
            .unwrap_or([f64::NAN; 4])
    };
    for (i, (name, truth)) in [
        ("m_r", "1"),
        ("m_l", "1"),
        ("m_r d_r (V)", "0.3"),
        ("m_l d_l (V)", "-0.32"),
    ]
    .iter()
    .enumerate()
    {
        let _ = writeln!(
            r,
            "| {name} | {truth} | {:.3} | {:.3} | {:.3} |",
            fin("bsdc")[i],
            fin("bdfc")[i],
            fin("bsdfc")[i]
        );
    }
    let _ = writeln!(r, "\nOn the horizontal link the drive stays on the right branch, so `m_l` and `m_l d_l` are not excited and stay where they start.\n");

    let _ = writeln!(r, "## Five-controller comparison\n");
    for s in PAPER_SCENARIOS {
        let _ = writeln!(r, "### {s}\n\n{}", comparison_table(entries, s));
        let best = entries
            .iter()
            .filter(|e| e.study == "comparison" && e.metrics.scenario == s)
            .filter_map(|e| e.metrics.ranked_rms_error_rad().map(|r| (r, e)))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, e)| e);
        if let Some(b) = best {
            let _ = writeln!(
                r,
                "Lowest RMS error of the runs that keep tracking: **{}**.\n",
                preset_label(&b.metrics.preset)
            );
        } else {
            let _ = writeln!(
                r,
                "Not ranked: every preset lost tracking here (MODEL.md section 10: RMS error above half the \
                 reference's RMS about q0, or over 1 % of the samples saturated outside 0.5 s after an event).\n"
            );
        }
        let peaks = |p: &str| {
            cmp(entries, s, p)
                .map(|m| m.disturbance_peaks.clone())
                .unwrap_or_default()
        };
        let (a, b, c) = (peaks("bsdfc"), peaks("bdfc"), peaks("bc"));
        if !a.is_empty() {
            let _ = writeln!(r, "Peak error within 1 s after each disturbance event (mrad):\n\n| event | t (s) | BC | BDFC | BSDFC |\n|---|---|---|---|---|");
            for ((x, y), z) in a.iter().zip(b.iter()).zip(c.iter()) {
                let _ = writeln!(
                    r,
                    "| {} | {} | {} | {} | {} |",
                    x.kind,
                    x.time_secs,
                    mrad(z.peak_error_rad),
                    mrad(y.peak_error_rad),
                    mrad(x.peak_error_rad)
                );
            }
            let wins = a
                .iter()
                .zip(b.iter())
                .filter(|(x, y)| x.peak_error_rad < y.peak_error_rad)
                .count();
            let _ = writeln!(
                r,
                "\nBSDFC has the smaller peak than BDFC after {wins} of {} events.\n",
                a.len()
            );
        }
    }

    let _ = writeln!(r, "## Printed vs corrected deadzone laws\n\nInitial estimates offset (mr +0.2, ml +0.2, dmr +0.1 V, dml -0.1 V); truth mr = ml = 1, dmr = 0.30 V, dml = -0.32 V.\n\n| scenario | preset | law | RMS error (mrad) | final mr | final ml | final dmr | final dml |\n|---|---|---|---|---|---|---|---|");
    for e in entries.iter().filter(|e| e.study == "deadzone-laws") {
        let d = e.final_deadzone.unwrap_or([f64::NAN; 4]);
        let _ = writeln!(
            r,
            "| {} | {} | {} | {} | {:.3} | {:.3} | {:.3} | {:.3} |",
            e.metrics.scenario,
            preset_label(&e.metrics.preset),
            e.variant,
            mrad(e.metrics.rms_error_rad.unwrap_or(f64::NAN)),
            d[0],
            d[1],
            d[2],
            d[3]
        );
    }
    let _ = writeln!(r, "\n## Deadzone gate under the payload change (paper-sim-disturbed)\n\n| preset | laws | RMS error (mrad) | peak after the payload change (mrad) |\n|---|---|---|---|");
    for p in ["bdfc", "bsdfc"] {
        let gated = cmp(entries, "paper-sim-disturbed", p);
        let ungated = entries
            .iter()
            .find(|e| e.study == "deadzone-gate" && e.metrics.preset == p)
            .map(|e| &e.metrics);
        for (label, m) in [
            ("gated (default)", gated),
            ("ungated (`controller.deadzone_gate_rad=off`)", ungated),
        ] {
            if let Some(m) = m {
                let peak = m
                    .disturbance_peaks
                    .iter()
                    .find(|x| x.kind == "mass-change")
                    .map_or(f64::NAN, |x| x.peak_error_rad);
                let _ = writeln!(
                    r,
                    "| {} | {label} | {} | {} |",
                    preset_label(p),
                    mrad(m.rms_error_rad.unwrap_or(f64::NAN)),
                    mrad(peak)
                );
            }
        }
    }
    let _ = writeln!(r, "\n## Literal vs default discretisation (experiment gains, paper-experiment)\n\n| variant | preset | spectral radius | RMS error (mrad) | voltage chatter (V) | saturated | diverged |\n|---|---|---|---|---|---|---|");
    for e in entries.iter().filter(|e| e.study == "discretization") {
        let m = &e.metrics;
        let _ = writeln!(
            r,
            "| {} | {} | {:.3} | {} | {:.3} | {:.1} % | {} |",
            e.variant,
            preset_label(&m.preset),
            e.spectral_radius,
            mrad(m.rms_error_rad.unwrap_or(f64::NAN)),
            m.voltage_chatter_volts.unwrap_or(f64::NAN),
            m.saturation_fraction.unwrap_or(f64::NAN) * 100.0,
            if m.diverged { "yes" } else { "no" }
        );
    }
    let _ = writeln!(r, "\nThe spectral radius is that of the linearised sampled loop (frictionless double integrator, `sgn` left out when phi = 0).\n\n## Stribeck-velocity sensitivity (RMS error, mrad)\n\n| scenario | v_s (rad/s) | BC | BSC | BSDC | BDFC | BSDFC |\n|---|---|---|---|---|---|---|");
    for s in ["paper-sim", "paper-sim-vertical"] {
        for vs in ["1e-3", "1e-2", "1e-1"] {
            let label = format!("v_s = {vs}");
            let mut row = format!("| {s} | {vs} |");
            for p in bsmc_core::Preset::ALL {
                if let Some(e) = entries.iter().find(|e| {
                    e.study == "stribeck"
                        && e.variant == label
                        && e.metrics.scenario == s
                        && e.metrics.preset == p.name()
                }) {
                    let _ = write!(
                        row,
                        " {}{} |",
                        mrad(e.metrics.rms_error_rad.unwrap_or(f64::NAN)),
                        if e.metrics.diverged {
                            " (diverged)"
                        } else {
                            ""
                        }
                    );
                }
            }
            let _ = writeln!(r, "{row}");
        }
    }
    let _ = writeln!(r, "\n## Figures\n\nOne set per paper scenario: tracking error, voltage, friction estimate and deadzone compensation. \
        Every time axis is the metrics window; voltage pulses are shaded and payload changes dashed, labelled along the top; \
        legends sit right of the data.\n");
    for f in figures {
        let rel = f.path.strip_prefix(out).unwrap_or(&f.path);
        let name = rel
            .file_stem()
            .map_or(String::new(), |s| s.to_string_lossy().into_owned());
        let _ = writeln!(r, "![{name}]({})\n\n*{}*\n", rel.display(), f.caption);
    }
    r
}
