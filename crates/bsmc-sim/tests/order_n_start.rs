//! The shipped order-`n` scenarios start from rest (issue 33, acceptance 3):
//! their sine fades in (`reference.fade_in_secs = 1`), so with an ideal
//! sensor no preset saturates the voltage during the fade or the second
//! after it; and on `flexible-joint-vertical` with the drive's bristle
//! damping removed (`plant.sigma1 = 0`, the case that locked BC into a
//! 100 %-saturated 10 Hz limit cycle on an independent model) BC never
//! saturates over the whole run. Without the fade the reference and its
//! derivatives are the plain sine's, to the bit.

use bsmc_core::Preset;
use bsmc_sim::{run, RunOptions, Scenario};
use rayon::prelude::*;

fn ideal(s: &Scenario) -> Scenario {
    let mut s = s.clone();
    for (k, v) in [
        ("sensor.resolution_rad", "0.0"),
        ("plant.encoder_resolution_rad", "0.0"),
        ("sensor.noise_rad", "0.0"),
        ("sensor.latency_samples", "0"),
    ] {
        s.set(k, v).expect("sensor key");
    }
    s
}

fn saturated_samples(s: &Scenario, preset: Preset, t_end: Option<f64>) -> (usize, usize) {
    let r = run(
        s,
        preset,
        RunOptions {
            t_end,
            record: true,
        },
    )
    .expect("runs");
    let rec = r.recording.expect("recorded");
    let sat = rec.column("saturated").expect("saturated column");
    (sat.iter().filter(|x| **x > 0.0).count(), sat.len())
}

#[test]
fn every_shipped_order_n_scenario_starts_without_saturating() {
    let scenarios: Vec<Scenario> = Scenario::shipped_names()
        .map(|n| Scenario::load(n).expect("shipped scenario loads"))
        .filter(|s| s.order() > 2)
        .collect();
    assert_eq!(scenarios.len(), 8);
    let runs: Vec<(String, Preset, usize, f64)> = scenarios
        .par_iter()
        .flat_map(|s| {
            Preset::ALL.par_iter().map(move |p| {
                let fade = s.reference.fade_in_secs;
                let (n, _) = saturated_samples(&ideal(s), *p, Some(fade + 1.0));
                (s.name.clone(), *p, n, fade)
            })
        })
        .collect();
    for (name, preset, n, fade) in &runs {
        assert_eq!(
            *fade, 1.0,
            "{name}: the shipped order-n scenarios fade in over 1 s"
        );
        assert_eq!(
            *n,
            0,
            "{name} {preset:?}: {n} saturated samples in the first {} s",
            fade + 1.0
        );
    }
    assert_eq!(runs.len(), 40);
}

#[test]
fn bc_without_bristle_damping_on_the_vertical_flexible_joint_never_saturates() {
    let mut s = Scenario::load("flexible-joint-vertical").expect("shipped");
    s.set("plant.sigma1", "0.0").expect("key");
    let (n, total) = saturated_samples(&ideal(&s), Preset::Bc, None);
    assert!(total >= 40_000, "the whole 20 s run ({total} samples)");
    assert_eq!(n, 0, "{n} of {total} samples saturated");
    // and with the shipped sensor (20 bits)
    let (n, _) = saturated_samples(&s, Preset::Bc, None);
    assert_eq!(n, 0, "{n} samples saturated with the 20-bit encoder");
}

#[test]
fn without_the_fade_the_reference_is_the_plain_sine() {
    let mut s = Scenario::load("flexible-joint").expect("shipped");
    s.set("reference.fade_in_secs", "0.0").expect("key");
    let (a, w) = (s.reference.amplitude_rad, s.reference.frequency_rad_s);
    for k in 0..2000 {
        let t = 1e-3 * f64::from(k);
        let r = s.reference_n::<4>(t);
        let plain = [
            a * w * (w * t).cos(),
            -a * w * w * (w * t).sin(),
            -a * w * w * w * (w * t).cos(),
            a * w * w * w * w * (w * t).sin(),
        ];
        assert!((r.y_d - s.q0_rad - a * (w * t).sin()).abs() < 1e-15);
        for (got, want) in r.derivatives.iter().zip(plain) {
            assert!(
                (got - want).abs() <= 1e-15 * (1.0 + want.abs()),
                "t={t}: {got} vs {want}"
            );
        }
    }
    // with it: at rest at t = 0, the plain sine from 1 s on
    let faded = Scenario::load("flexible-joint").expect("shipped");
    let r0 = faded.reference_n::<4>(0.0);
    assert_eq!(r0.y_d, faded.q0_rad);
    assert!(r0.derivatives.iter().all(|d| *d == 0.0));
    let (r, p) = (faded.reference_n::<4>(1.5), s.reference_n::<4>(1.5));
    assert_eq!(r.y_d, p.y_d);
    assert_eq!(r.derivatives, p.derivatives);
}
