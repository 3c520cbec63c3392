//! Every claim (the paper's and the README's) as a verdict computed from the
//! runs of `bsmc reproduce`.

use std::fmt::Write as _;

use bsmc_sim::Metrics;
use serde::Serialize;

use crate::results::{preset_label, Entry, PAPER_SCENARIOS};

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

pub(super) fn cmp<'a>(entries: &[&'a Entry], s: &str, p: &str) -> Option<&'a Metrics> {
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
