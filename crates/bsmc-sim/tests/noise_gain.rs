//! The noise gain of `bsmc analyze` (MODEL.md section 10; issue 29,
//! acceptance 4 in part): the linearised loop's response to white noise on
//! the measured angle, times the sensor's white-noise equivalent
//! `q / sqrt(12)`, predicts the simulated chatter (the std of the
//! per-sample voltage change) within 3x at 20 bits where the loop stays
//! linear (18 cases on three plants; the 16-bit ratios are stated), and
//! misses the deadzone inverse's jump where the command crosses the
//! deadzone; the sensor's latency is in the linearised loop.

use bsmc_core::Preset;
use bsmc_sim::{analyze_scenario, run_with, RunOptions, Scenario};

fn with(name: &str, set: &[(&str, &str)]) -> Scenario {
    let mut s = Scenario::load(name).expect("shipped");
    s.set_all(set).expect("scenario keys");
    s
}

/// 20 and 16 bits per turn (rad).
const BITS: [(u32, &str); 2] = [(20, "5.992112452678286e-6"), (16, "9.587379924285257e-5")];

/// Predicted and simulated chatter (V) of `preset` on `name` with `set`;
/// `None` when the run lost tracking (the loop is not near its linearisation).
fn predicted_and_simulated(name: &str, preset: Preset, set: &[(&str, &str)]) -> Option<(f64, f64)> {
    let s = with(name, set);
    let a = analyze_scenario(&s, preset).expect("analysis");
    let g = a.noise_gain.expect("a stable loop has a noise gain");
    let m = run_with(&s, preset, RunOptions::default(), |_| {}).expect("runs");
    (m.lost_tracking == Some(false)).then(|| {
        (
            g.predicted_chatter_volts,
            m.voltage_chatter_volts.expect("scored"),
        )
    })
}

#[test]
fn the_predicted_chatter_is_within_3x_of_the_simulated_at_20_bits() {
    // the three plants at q0 = 0 with every preset (the n = 2 link, the
    // motor-link, the flexible joint), and BC and BSC at q0 = pi/2: the
    // cases where the loop stays near its linearisation (18 of them).
    // Measured at 20 bits: 0.89x to 1.55x. At 16 bits 1.24x to 4.9x, the
    // estimate high (coarse quantisation of a slow link is not white
    // noise: the reading sits on one level for many samples), on the safe
    // side: the highest on the motor-link (3.5x to 4.9x).
    let mut cases: Vec<(&str, Preset)> = Vec::new();
    for name in ["paper-sim", "motor-link", "flexible-joint"] {
        for p in Preset::ALL {
            cases.push((name, p));
        }
    }
    for name in ["paper-sim-vertical", "motor-link-vertical"] {
        cases.push((name, Preset::Bc));
        cases.push((name, Preset::Bsc));
    }
    let mut checked = 0;
    for (name, preset) in cases {
        for (bits, q) in BITS {
            let Some((predicted, sim)) =
                predicted_and_simulated(name, preset, &[("sensor.resolution_rad", q)])
            else {
                // flexible-joint BSDC loses tracking with the robust form
                // (README): not a linear loop
                assert_eq!(
                    (name, preset),
                    ("flexible-joint", Preset::Bsdc),
                    "{bits} bits"
                );
                continue;
            };
            let ratio = predicted / sim;
            eprintln!("{name} {preset} {bits} bits: predicted {predicted:.4} V, simulated {sim:.4} V ({ratio:.2}x)");
            if bits == 20 {
                assert!(
                    (1.0 / 3.0..3.0).contains(&ratio),
                    "{name} {preset}: {ratio}"
                );
                checked += 1;
            } else {
                assert!(
                    (1.0..6.0).contains(&ratio),
                    "{name} {preset} 16 bits: {ratio}"
                );
            }
        }
    }
    assert!(checked >= 12, "{checked} cases");
}

#[test]
fn the_estimate_misses_the_deadzone_inverse_where_the_command_crosses_it() {
    // at q0 = pi/2 (no gravity) the command of the deadzone-compensating
    // presets crosses the deadzone, and the encoder's steps flip the
    // inverse between its two branches, a jump of the deadzone's width the
    // linearisation does not contain: the simulated chatter is 10-30x the
    // estimate there (README, "Real sensors")
    for name in [
        "paper-sim-vertical",
        "motor-link-vertical",
        "flexible-joint-vertical",
    ] {
        for preset in [Preset::Bdfc, Preset::Bsdfc] {
            let (predicted, sim) =
                predicted_and_simulated(name, preset, &[("sensor.resolution_rad", BITS[0].1)])
                    .expect("tracks");
            eprintln!("{name} {preset}: predicted {predicted:.4} V, simulated {sim:.4} V");
            assert!(
                sim > 5.0 * predicted,
                "{name} {preset}: {predicted} against {sim}"
            );
        }
    }
}

#[test]
fn latency_is_in_the_linearised_loop() {
    for name in ["motor-link", "flexible-joint", "paper-sim"] {
        let none = analyze_scenario(&with(name, &[]), Preset::Bsdfc).unwrap();
        let late = analyze_scenario(
            &with(name, &[("sensor.latency_samples", "1")]),
            Preset::Bsdfc,
        )
        .unwrap();
        let (g0, g1) = (none.noise_gain.unwrap(), late.noise_gain);
        assert_eq!(g0.latency_samples, 0);
        if let Some(cross) = late.radius_by_powers {
            assert!((late.spectral_radius - cross).abs() < 1e-4, "{name}");
            // one more state per sample of delay; the loop is not the same
            assert_eq!(late.eigenvalues.len(), none.eigenvalues.len() + 1, "{name}");
            assert!(late.spectral_radius != none.spectral_radius, "{name}");
        }
        if let Some(g1) = g1 {
            assert_eq!(g1.latency_samples, 1);
            assert!(g1.volts_per_rad != g0.volts_per_rad, "{name}");
        }
    }
}

#[test]
fn the_analysis_refuses_a_latency_it_cannot_linearise_in_time() {
    let s = with("motor-link", &[("sensor.latency_samples", "65")]);
    let e = analyze_scenario(&s, Preset::Bsc).expect_err("65 samples");
    assert!(e.to_string().contains("sensor.latency_samples"), "{e}");
    let ok = with("motor-link", &[("sensor.latency_samples", "64")]);
    let a = analyze_scenario(&ok, Preset::Bsc).expect("64 samples");
    assert_eq!(
        a.eigenvalues.len(),
        analyze_scenario(&with("motor-link", &[]), Preset::Bsc)
            .unwrap()
            .eigenvalues
            .len()
            + 64
    );
}
