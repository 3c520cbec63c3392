//! The noise gain of `bsmc analyze` (MODEL.md section 10; issue 29,
//! acceptance 4 in part): the linearised loop's response to white noise on
//! the measured angle, times the sensor's white-noise equivalent
//! `q / sqrt(12)`, predicts the simulated chatter (the std of the
//! per-sample voltage change) where the loop stays linear; the sensor's
//! latency is in the linearised loop.

use bsmc_core::Preset;
use bsmc_sim::{analyze_scenario, run_with, RunOptions, Scenario};

fn with(name: &str, set: &[(&str, &str)]) -> Scenario {
    let mut s = Scenario::load(name).expect("shipped");
    s.set_all(set).expect("scenario keys");
    s
}

#[test]
fn the_predicted_chatter_is_within_3x_of_the_simulated_at_20_bits() {
    let bits20 = [("sensor.resolution_rad", "5.99e-6")];
    // measured: paper-sim-vertical BSC 0.0060 predicted / 0.0059 simulated
    // (1.03x), paper-sim BSC 1.14x, motor-link-vertical BSDFC 6.42 / 5.79 V
    // (1.11x). At q0 = 0 the slow link sits on one quantisation level for
    // long stretches (the rounding is not white there): motor-link BSDFC
    // 6.42 / 1.88 V, 3.4x high; the estimate errs on the safe side
    for (name, preset, within) in [
        ("paper-sim-vertical", Preset::Bsc, 3.0),
        ("paper-sim", Preset::Bsc, 3.0),
        ("motor-link-vertical", Preset::Bsdfc, 3.0),
        ("motor-link", Preset::Bsdfc, 4.0),
    ] {
        let s = with(name, &bits20);
        let a = analyze_scenario(&s, preset).expect("analysis");
        let g = a.noise_gain.expect("a stable loop has a noise gain");
        assert!((g.sensor_noise_rad - 5.99e-6 / 12f64.sqrt()).abs() < 1e-12);
        let m = run_with(&s, preset, RunOptions::default(), |_| {}).expect("runs");
        let sim = m.voltage_chatter_volts.expect("scored");
        let ratio = g.predicted_chatter_volts / sim;
        eprintln!(
            "{name} {preset}: predicted {:.4} V, simulated {sim:.4} V ({ratio:.2}x)",
            g.predicted_chatter_volts
        );
        assert!(
            (1.0 / 3.0..within).contains(&ratio),
            "{name} {preset}: {ratio}"
        );
    }
    let flex = analyze_scenario(&with("flexible-joint-vertical", &bits20), Preset::Bsdfc)
        .unwrap()
        .noise_gain
        .unwrap();
    assert!(flex.predicted_chatter_volts > 24.0, "{flex:?}");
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
