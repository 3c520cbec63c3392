//! The results of `bsmc reproduce`: the runs ([`Entry`]), the paper's
//! scenarios and the five-preset table every report prints; what
//! [`crate::reproduce`] writes and the report modules read.

use std::fmt::Write as _;

use bsmc_sim::Metrics;
use serde::Serialize;

/// The paper scenarios, in report order.
pub const PAPER_SCENARIOS: [&str; 8] = [
    "paper-sim",
    "paper-sim-disturbed",
    "paper-sim-vertical",
    "paper-sim-vertical-disturbed",
    "paper-experiment",
    "paper-experiment-disturbed",
    "paper-experiment-vertical",
    "paper-experiment-vertical-disturbed",
];

/// One run of the report: what was run and its metrics.
#[derive(Clone, Debug, Serialize)]
pub struct Entry {
    /// Which study (`comparison`, `deadzone-laws`, `discretization`,
    /// `deadzone-gate`, `order-n`, `encoder`, `stribeck`).
    pub study: &'static str,
    /// Variant label within the study.
    pub variant: String,
    /// `--set` overrides applied on top of the scenario.
    pub overrides: Vec<String>,
    /// Metrics.
    pub metrics: Metrics,
    /// Final estimates of interest (deadzone), when recorded.
    pub final_deadzone: Option<[f64; 4]>,
    /// Spectral radius of the linearised sampled loop.
    pub spectral_radius: f64,
}

pub(crate) fn preset_label(name: &str) -> &'static str {
    match name {
        "bc" => "BC",
        "bsc" => "BSC",
        "bsdc" => "BSDC",
        "bdfc" => "BDFC",
        _ => "BSDFC",
    }
}

/// A window metric scaled, or `-` when the run has none (not scored).
fn cell(x: Option<f64>, scale: f64, decimals: usize) -> String {
    x.map_or("-".into(), |x| format!("{:.*}", decimals, x * scale))
}

/// The five-preset tracking table of one scenario as Markdown: the ideal
/// sensor's rows (the paper's), then the same presets with a 16-bit encoder.
pub fn comparison_table(entries: &[&Entry], scenario: &str) -> String {
    let mut t = String::from("| preset | sensor | RMS error (mrad) | max error (mrad) | voltage chatter (V) | D(V) - V_d RMS (V) | friction corr. | diverged | lost tracking |\n|---|---|---|---|---|---|---|---|---|\n");
    for e in entries.iter().filter(|e| {
        (e.study == "comparison" || e.study == "paper-16-bit") && e.metrics.scenario == scenario
    }) {
        let m = &e.metrics;
        let _ = writeln!(
            t,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            preset_label(&m.preset),
            if e.study == "comparison" {
                "ideal"
            } else {
                "16-bit"
            },
            cell(m.rms_error_rad, 1e3, 4),
            cell(m.max_error_rad, 1e3, 4),
            cell(m.voltage_chatter_volts, 1.0, 4),
            cell(m.deadzone_error_rms_volts, 1.0, 3),
            m.friction_correlation
                .map_or("-".into(), |c| format!("{c:.3}")),
            match (m.diverged, m.window) {
                (true, bsmc_sim::MetricsWindow::DivergedBefore) => "yes, before the window",
                (true, _) => "yes",
                (false, bsmc_sim::MetricsWindow::Empty) => "no (empty window)",
                (false, _) => "no",
            },
            match m.lost_tracking {
                Some(true) => "**yes**",
                Some(false) => "no",
                None => "-",
            }
        );
    }
    t
}
