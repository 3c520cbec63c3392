//! Every reference kind on the order-`n` plants (issue 30, "references for
//! every order"; acceptance 5): on `motor-link` (order 3) and
//! `flexible-joint` (order 4), a sine with a schedule, a prefiltered step and
//! ramp, a chirp, a minimum-jerk move and a CSV trajectory each give `y_d`
//! and its first `n` derivatives, each equal to the central difference of
//! the one below it (away from the instants where the kind's top
//! derivatives may jump), and a BSDFC run with the shipped 20-bit encoder
//! follows it without losing track (RMS error under a tenth of the
//! reference's own RMS about `q0`).

use bsmc_core::Preset;
use bsmc_sim::{run_with, RunOptions, Scenario};

/// The keys a case sets, as `(key, TOML literal)`.
type Keys = Vec<(&'static str, String)>;

/// `(name, keys to set, instants where a top derivative may jump)`.
fn kinds() -> Vec<(&'static str, Keys, Vec<f64>)> {
    let csv = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/pick-and-place.csv"
    );
    let samples: Vec<f64> = (0..=500).map(|k| k as f64 * 0.02).collect();
    let none = |kind: &str| {
        vec![
            ("reference.kind", format!("\"{kind}\"")),
            ("reference.fade_in_secs", "0".into()),
        ]
    };
    let mut step = none("step");
    step.extend([
        ("reference.amplitude_rad", "0.02".into()),
        ("reference.time_constant_secs", "0.2".into()),
        ("reference.start_secs", "0.5".into()),
    ]);
    let mut ramp = none("ramp");
    ramp.extend([
        ("reference.rate_rad_s", "0.01".into()),
        ("reference.time_constant_secs", "0.2".into()),
        ("reference.start_secs", "0.5".into()),
    ]);
    let mut chirp = none("chirp");
    chirp.extend([
        ("reference.amplitude_rad", "0.005".into()),
        ("reference.frequency_rad_s", "0".into()),
        ("reference.end_frequency_rad_s", "6.0".into()),
        ("reference.sweep_secs", "3.0".into()),
    ]);
    let mut min_jerk = none("min-jerk");
    min_jerk.extend([
        ("reference.amplitude_rad", "0.02".into()),
        ("reference.move_secs", "1.0".into()),
        ("reference.start_secs", "0.5".into()),
    ]);
    let mut trajectory = none("csv");
    trajectory.push(("reference.file", format!("\"{csv}\"")));
    vec![
        (
            "sine with schedule",
            vec![(
                "reference.schedule",
                "[{start_secs = 2.0, amplitude_rad = 0.005, frequency_rad_s = 2.5}]".into(),
            )],
            vec![1.0, 2.0], // the fade-in's end (y_d^(5) jumps) and the segment
        ),
        ("step", step, vec![0.5]),
        ("ramp", ramp, vec![0.5]),
        ("chirp", chirp, vec![0.0, 3.0]),
        ("min-jerk", min_jerk, vec![0.5, 1.5]),
        ("csv", trajectory, samples),
    ]
}

fn scenario(base: &str, keys: &[(&str, String)]) -> Scenario {
    let mut s = Scenario::load(base).unwrap();
    let pairs: Vec<(&str, &str)> = keys.iter().map(|(k, v)| (*k, v.as_str())).collect();
    s.set_all(&pairs)
        .unwrap_or_else(|e| panic!("{base} {pairs:?}: {e}"));
    s.duration_secs = 4.0;
    s
}

fn check_derivatives<const N: usize>(name: &str, s: &Scenario, kinks: &[f64]) {
    let h = 1e-5;
    let at = |t: f64| {
        let r = s.reference_n::<N>(t);
        let mut y = vec![r.y_d];
        y.extend(r.derivatives);
        y
    };
    let mut moved = 0.0f64;
    for i in 1..800 {
        let t = 4.0 * f64::from(i) / 800.0;
        if kinks.iter().any(|k| (t - k).abs() < 10.0 * h) {
            continue;
        }
        let (y, p, m) = (at(t), at(t + h), at(t - h));
        for k in 1..=N {
            let fd = (p[k - 1] - m[k - 1]) / (2.0 * h);
            let tol = 1e-4 * (1.0 + y[k].abs()) + 1e-6 * y[k - 1].abs();
            assert!(
                (fd - y[k]).abs() <= tol,
                "{name}, order {N}, t = {t}: y_d^({k}) = {} but the difference of y_d^({}) is {fd}",
                y[k],
                k - 1
            );
        }
        moved = moved.max((y[0] - s.q0_rad).abs());
    }
    assert!(moved > 1e-3, "{name}: the reference moves ({moved} rad)");
}

#[test]
fn every_reference_kind_runs_on_both_order_n_plants_with_consistent_derivatives() {
    for (name, keys, kinks) in kinds() {
        for base in ["motor-link", "flexible-joint"] {
            let s = scenario(base, &keys);
            match s.order() {
                3 => check_derivatives::<3>(name, &s, &kinks),
                _ => check_derivatives::<4>(name, &s, &kinks),
            }
            let (mut e2, mut r2, mut n) = (0.0, 0.0, 0.0);
            let m = run_with(&s, Preset::Bsdfc, RunOptions::default(), |x| {
                if x.t >= 0.5 {
                    e2 += (x.q - x.y_d).powi(2);
                    r2 += (x.y_d - s.q0_rad).powi(2);
                    n += 1.0;
                }
            })
            .unwrap_or_else(|e| panic!("{base} {name}: {e}"));
            let (rms_e, rms_r) = ((e2 / n).sqrt(), (r2 / n).sqrt());
            println!(
                "{base:14} {name:18}: RMS error {rms_e:.3e} rad, reference RMS {rms_r:.3e} rad, \
                 lost tracking {:?}",
                m.lost_tracking
            );
            assert!(!m.diverged, "{base} {name}: diverged");
            assert_eq!(m.lost_tracking, Some(false), "{base} {name}: lost tracking");
            assert!(
                rms_e < 0.1 * rms_r,
                "{base} {name}: RMS error {rms_e} of a reference of RMS {rms_r}"
            );
        }
    }
}
