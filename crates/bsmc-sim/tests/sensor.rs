//! The angle sensor (MODEL.md section 10; issue 29, acceptance 1) on all
//! three plants, through the closed-loop runner: the reading the controller
//! gets is the true angle rounded to the nearest multiple of the
//! resolution; white noise of the given standard deviation (within 2 % over
//! 1e5 readings), identical for identical seeds; a latency of `L` samples
//! delays the reading by exactly `L` periods. The earlier key
//! `plant.encoder_resolution_rad` keeps working and conflicts are refused.

use bsmc_core::Preset;
use bsmc_sim::{run_with, RunOptions, Scenario};

const PLANTS: [(&str, Preset); 3] = [
    ("paper-sim", Preset::Bsdfc),
    ("motor-link", Preset::Bdfc),
    ("flexible-joint", Preset::Bdfc),
];

/// The (reading, true angle) of every sample of `name` with `set`, over `secs`.
fn readings(name: &str, preset: Preset, secs: f64, set: &[(&str, &str)]) -> Vec<(f64, f64)> {
    let mut s = Scenario::load(name).expect("shipped");
    let secs = secs.to_string();
    // from the ideal sensor (the order-n scenarios ship a 20-bit encoder)
    let mut pairs = vec![
        ("duration_secs", secs.as_str()),
        ("sensor.resolution_rad", "0"),
    ];
    pairs.extend_from_slice(set);
    s.set_all(&pairs).expect("scenario keys");
    let mut out = Vec::new();
    let m = run_with(&s, preset, RunOptions::default(), |x| out.push((x.y, x.q))).expect("runs");
    assert!(!m.diverged, "{name} {set:?}");
    out
}

#[test]
fn the_reading_is_the_angle_rounded_to_the_nearest_multiple() {
    for (name, preset) in PLANTS {
        let r = 6e-6;
        for (y, q) in readings(name, preset, 2.0, &[("sensor.resolution_rad", "6e-6")]) {
            assert_eq!(y, (q / r).round() * r, "{name}");
            assert!((y - q).abs() <= 0.5 * r * (1.0 + 1e-12), "{name}");
        }
        // the earlier key gives the same run
        let old = readings(
            name,
            preset,
            2.0,
            &[("plant.encoder_resolution_rad", "6e-6")],
        );
        let new = readings(name, preset, 2.0, &[("sensor.resolution_rad", "6e-6")]);
        assert_eq!(old, new, "{name}");
    }
}

#[test]
fn the_noise_has_its_standard_deviation_and_follows_its_seed() {
    // 1e5 readings per plant; a small sigma keeps the loops far from their limits
    for (name, preset) in PLANTS {
        let dt = Scenario::load(name).unwrap().controller.dt_secs;
        let secs = 1e5 * dt;
        let sigma = 1e-9;
        let set = [("sensor.noise_rad", "1e-9"), ("sensor.seed", "42")];
        let a = readings(name, preset, secs, &set);
        assert!(a.len() >= 100_000, "{name}: {}", a.len());
        let d: Vec<f64> = a.iter().map(|(y, q)| y - q).collect();
        let n = d.len() as f64;
        let mean = d.iter().sum::<f64>() / n;
        let sd = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        assert!((sd / sigma - 1.0).abs() < 0.02, "{name}: sd {sd:.4e}");
        assert_eq!(a, readings(name, preset, secs, &set), "{name}: same seed");
        let other = readings(
            name,
            preset,
            1.0,
            &[("sensor.noise_rad", "1e-9"), ("sensor.seed", "43")],
        );
        assert_ne!(a[..other.len()], other[..], "{name}: another seed");
    }
}

#[test]
fn a_latency_of_l_samples_delays_the_reading_by_l_periods() {
    for (name, preset) in PLANTS {
        for l in [1usize, 3] {
            let ls = l.to_string();
            let x = readings(
                name,
                preset,
                1.0,
                &[("sensor.latency_samples", ls.as_str())],
            );
            for (k, (y, _)) in x.iter().enumerate() {
                // before the first L samples: the reading of the first
                let taken = x[k.saturating_sub(l)].1;
                assert_eq!(*y, taken, "{name} L = {l}, sample {k}");
            }
            // and the loop saw the late reading: the run differs from L = 0
            assert_ne!(x, readings(name, preset, 1.0, &[]), "{name}");
        }
    }
}

#[test]
fn both_resolution_keys_set_differently_are_refused_by_the_new_name() {
    let mut s = Scenario::load("motor-link").unwrap();
    let e = s
        .set_all(&[
            ("plant.encoder_resolution_rad", "1e-5"),
            ("sensor.resolution_rad", "6e-6"),
        ])
        .and_then(|()| s.validate())
        .expect_err("conflicting resolutions");
    let msg = e.to_string();
    assert!(msg.contains("sensor.resolution_rad"), "{msg}");
    for (key, bad) in [
        ("sensor.noise_rad", "-1"),
        ("sensor.resolution_rad", "nan"),
        ("sensor.latency_samples", "1001"),
    ] {
        let mut s = Scenario::load("paper-sim").unwrap();
        let r = s.set(key, bad).and_then(|()| s.validate());
        let msg = r.expect_err(key).to_string();
        assert!(msg.contains(key), "{key}: {msg}");
    }
}
