//! The baselines' closed loop (issue 31): PID and linear ADRC on every
//! plant, with the scenario's sensor, through the same metrics as the
//! presets.

#![allow(clippy::unwrap_used)]

use bsmc_core::Preset;
use bsmc_sim::{run_law, Baseline, LoopLaw, RunOptions, Scenario};

fn metrics(s: &Scenario, law: LoopLaw) -> bsmc_sim::Metrics {
    run_law(s, law, RunOptions::default()).unwrap()
}

#[test]
fn names_parse_and_print() {
    for n in LoopLaw::NAMES {
        assert_eq!(n.parse::<LoopLaw>().unwrap().name(), n);
    }
    assert_eq!("PID".parse::<LoopLaw>().unwrap(), Baseline::Pid.into());
    assert_eq!("bsdfc".parse::<LoopLaw>().unwrap(), Preset::Bsdfc.into());
    let e = "lqr".parse::<LoopLaw>().unwrap_err();
    assert!(e.contains("pid") && e.contains("bsdfc"), "{e}");
}

#[test]
fn pid_designs_with_the_links_input_gain() {
    // on the link, K_u / J is the law's own b_u_hat
    let s = Scenario::load("paper-sim").unwrap();
    let b = s.controller_config(Preset::Bc).unwrap().nominal.b_u_hat;
    assert!((s.pid_b0() - b).abs() <= 1e-12 * b);
    // and the closed-loop polynomial's gains follow from it and omega_c
    let c = s.pid_config().unwrap();
    let w = s.baseline.pid_omega_rad_s;
    assert!((c.kp - 3.0 * w * w / b).abs() <= 1e-9 * c.kp);
    assert!((c.ki - w * w * w / b).abs() <= 1e-9 * c.ki);
    assert!((c.kd - 3.0 * w / b).abs() <= 1e-9 * c.kd);
}

#[test]
fn both_baselines_track_the_paper_link_with_their_default_gains() {
    let s = Scenario::load("paper-sim").unwrap();
    for b in Baseline::ALL {
        let m = metrics(&s, b.into());
        assert_eq!(m.preset, b.name());
        assert_eq!(m.lost_tracking, Some(false), "{b}: {m:?}");
        // a 5 mrad sine tracked to well under a tenth of it
        assert!(m.rms_error_rad.unwrap() < 5e-4, "{b}: {m:?}");
    }
}

#[test]
fn pid_tracks_the_higher_order_plants_and_ladrc_of_their_order_with_a_fast_observer() {
    for name in ["motor-link", "flexible-joint"] {
        let mut s = Scenario::load(name).unwrap();
        let m = metrics(&s, Baseline::Pid.into());
        assert_eq!(m.lost_tracking, Some(false), "{name}: {m:?}");
        // LADRC of order n needs an observer past the plant's fast dynamics
        let (wc, wo) = if name == "motor-link" {
            (20.0, 1000.0)
        } else {
            (20.0, 200.0)
        };
        s.baseline.omega_c_rad_s = wc;
        s.baseline.omega_o_rad_s = wo;
        let m = metrics(&s, Baseline::Ladrc.into());
        assert_eq!(m.lost_tracking, Some(false), "{name}: {m:?}");
    }
}

#[test]
fn the_loop_is_deterministic_and_injects_the_scenarios_faults() {
    let s = Scenario::load("paper-sim").unwrap();
    assert_eq!(
        metrics(&s, Baseline::Ladrc.into()),
        metrics(&s, Baseline::Ladrc.into())
    );
    let mut f = s.clone();
    f.set(
        "faults",
        r#"[{kind = "encoder-dropout", start_secs = 1.0, end_secs = 1.1}]"#,
    )
    .unwrap();
    for law in [Baseline::Pid, Baseline::Ladrc] {
        let m = metrics(&f, law.into());
        // every sample of the 0.1 s dropout at 500 Hz rejected, and only those
        assert_eq!(m.fault_steps, 50, "{law:?}");
        assert_eq!(m, metrics(&f, law.into()), "{law:?}: deterministic");
        assert_eq!(metrics(&s, law.into()).fault_steps, 0);
    }
}

#[test]
fn baseline_gains_are_checked_with_their_key() {
    let mut s = Scenario::load("paper-sim").unwrap();
    let e = s.set("baseline.omega_c_rad_s", "-1").unwrap_err();
    assert!(e.to_string().contains("baseline.omega_c_rad_s"), "{e}");
    let e = s.set("baseline.pid_kp", "-3").unwrap_err();
    assert!(e.to_string().contains("baseline.pid_kp"), "{e}");
}

/// A baseline follows the scenario's reference whatever its kind, the same
/// `y_d` the presets' loop of that order follows (it used to track the sine of
/// `[reference]` on every scenario: `csv-trajectory` with `-p pid` ran a
/// sine), on the link and on both order-`n` plants.
#[test]
fn a_baseline_follows_every_reference_kind() {
    let csv = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/pick-and-place.csv"
    );
    let kinds: [&[(&str, &str)]; 5] = [
        &[
            ("reference.kind", "\"step\""),
            ("reference.amplitude_rad", "0.02"),
        ],
        &[
            ("reference.kind", "\"ramp\""),
            ("reference.rate_rad_s", "0.01"),
        ],
        &[
            ("reference.kind", "\"chirp\""),
            ("reference.sweep_secs", "2.0"),
        ],
        &[
            ("reference.kind", "\"min-jerk\""),
            ("reference.amplitude_rad", "0.02"),
        ],
        &[
            ("reference.kind", "\"csv\""),
            ("reference.file", &format!("\"{csv}\"")),
        ],
    ];
    for base in ["paper-sim", "motor-link", "flexible-joint"] {
        for keys in kinds {
            let mut s = Scenario::load(base).unwrap();
            let mut pairs = keys.to_vec();
            pairs.push(("reference.fade_in_secs", "0"));
            s.set_all(&pairs).unwrap();
            s.duration_secs = 2.0;
            for law in [Baseline::Pid, Baseline::Ladrc] {
                let (mut worst, mut moved) = (0.0f64, 0.0f64);
                bsmc_sim::run_law_with_stop(&s, law.into(), RunOptions::default(), |x| {
                    // what the presets' loop of this order follows
                    let y_d = match s.order() {
                        2 => s.reference_at(x.t).y_d,
                        3 => s.reference_n::<3>(x.t).y_d,
                        _ => s.reference_n::<4>(x.t).y_d,
                    };
                    worst = worst.max((x.y_d - y_d).abs());
                    moved = moved.max((x.y_d - s.q0_rad).abs());
                    std::ops::ControlFlow::Continue(())
                })
                .unwrap();
                assert!(
                    worst <= 1e-15,
                    "{base} {keys:?} {law:?}: y_d off by {worst}"
                );
                assert!(moved > 1e-3, "{base} {keys:?} {law:?}: the reference moves");
            }
        }
    }
}
