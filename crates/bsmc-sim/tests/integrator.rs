//! Issue 34, acceptance 1: the plants' default integrator (adaptive
//! Dormand–Prince 5(4), `plant.integrator = "adaptive"`) keeps the link's
//! angle within 1e-9 rad of a reference run on RK4 sub-steps of 1e-6 s (a
//! hundred times finer than the shipped 1e-4 s, twenty to fifty times
//! finer than the order-n plants' 2e-5 s and 5e-5 s), over a 20 s closed
//! loop: the paper's `paper-sim` BSDFC run and every shipped order-n
//! scenario.
//!
//! The order-n scenarios ship a 20-bit encoder; their runs here read the
//! angle through an ideal sensor (`sensor.resolution_rad = 0`). With a
//! quantized encoder a change of the integrator's last bits moves a
//! reading across a quantization step now and then, and the closed loop
//! from there on is another run (the difference is then the encoder's
//! step fed back, not the integrator's error).
//!
//! The runs of today's RK4 at the shipped sub-steps are measured beside
//! them and printed (`--nocapture`): on `paper-sim` it is 6.4e-10 rad
//! from the reference, the adaptive run under 1e-12.

use bsmc_core::Preset;
use bsmc_sim::{run, RunOptions, Scenario};
use rayon::prelude::*;

/// The run's angles and the plant's steps.
fn angles(s: &Scenario) -> (Vec<f64>, u64) {
    let r = run(
        s,
        Preset::Bsdfc,
        RunOptions {
            t_end: None,
            record: true,
        },
    )
    .unwrap();
    (r.recording.unwrap().q, r.metrics.plant_steps)
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn the_adaptive_integrator_stays_within_1e_9_rad_of_a_1e_6_s_reference() {
    let names = [
        "paper-sim",
        "paper-sim-vertical-disturbed",
        "motor-link",
        "motor-link-vertical",
        "motor-link-disturbed",
        "motor-link-vertical-disturbed",
        "flexible-joint",
        "flexible-joint-vertical",
        "flexible-joint-disturbed",
        "flexible-joint-vertical-disturbed",
    ];
    let rows: Vec<(String, f64, f64, u64, u64)> = names
        .par_iter()
        .map(|name| {
            let mut s = Scenario::load(name).unwrap();
            assert_eq!(s.duration_secs, 20.0, "{name}");
            s.set("sensor.resolution_rad", "0").unwrap();
            let (adaptive, adaptive_steps) = angles(&s);
            let mut rk4 = s.clone();
            rk4.set("plant.integrator", "rk4").unwrap();
            let (today, today_steps) = angles(&rk4);
            rk4.set("plant.substep_secs", "1e-6").unwrap();
            let (reference, _) = angles(&rk4);
            (
                name.to_string(),
                max_diff(&adaptive, &reference),
                max_diff(&today, &reference),
                adaptive_steps,
                today_steps,
            )
        })
        .collect();
    for (name, a, t, sa, st) in &rows {
        eprintln!(
            "{name:36} adaptive {a:.2e} rad ({sa} steps), RK4 at the shipped sub-step {t:.2e} rad ({st} steps)"
        );
    }
    for (name, a, ..) in &rows {
        assert!(*a < 1e-9, "{name}: {a:e} rad from the reference");
    }
}
