//! Lost tracking (MODEL.md section 10; issue 29, acceptance 5): flagged for
//! a link that never leaves the deadzone and for a loop pinned at the
//! voltage limit (both of which `diverged` misses), and for none of the
//! paper's undisturbed runs with an ideal sensor. The disturbed ones at
//! q0 = 0 have, by the definition (the payload step leaves them 3.1-9.3
//! mrad RMS off a 5 mrad sine), and are therefore not ranked (the report
//! and README say so).

use bsmc_core::Preset;
use bsmc_sim::{run_with, Metrics, RunOptions, Scenario};

fn metrics(name: &str, preset: Preset, set: &[(&str, &str)]) -> Metrics {
    let mut s = Scenario::load(name).expect("shipped");
    s.set_all(set).expect("scenario keys");
    run_with(&s, preset, RunOptions::default(), |_| {}).expect("runs")
}

#[test]
fn a_link_that_never_leaves_the_deadzone_has_lost_tracking() {
    // BC (no deadzone inverse) with the drive limited to 0.25 V, inside the
    // deadzone (0.3 V), at q0 = pi/2 (no gravity to fall by): the link never
    // moves, its error is the reference itself
    let m = metrics(
        "paper-sim-vertical",
        Preset::Bc,
        &[("controller.v_max_volts", "0.25")],
    );
    assert!(!m.diverged, "{m:?}");
    assert_eq!(m.lost_tracking, Some(true), "{m:?}");
}

#[test]
fn a_loop_pinned_at_the_voltage_limit_has_lost_tracking() {
    // the flexible joint's literal order-n law with the settings it had
    // before the robust form (MODEL.md section 10) and its 20-bit encoder:
    // the command sits at +-24 V, the link a few mrad off
    let m = metrics(
        "flexible-joint-vertical",
        Preset::Bsdfc,
        &[
            ("order_n.form", "\"literal\""),
            ("order_n.observer_pole_rad_s", "400"),
            ("order_n.c", "[25, 25, 25, 25]"),
            ("order_n.damping_beyond_step2", "1"),
            ("controller.boundary_layer", "\"rule\""),
        ],
    );
    assert!(!m.diverged, "{m:?}");
    assert!(m.saturation_fraction.unwrap() > 0.01, "{m:?}");
    assert_eq!(m.lost_tracking, Some(true), "{m:?}");
}

#[test]
fn no_undisturbed_paper_run_with_an_ideal_sensor_loses_tracking() {
    for name in [
        "paper-sim",
        "paper-sim-vertical",
        "paper-experiment",
        "paper-experiment-vertical",
    ] {
        for preset in Preset::ALL {
            let m = metrics(name, preset, &[]);
            assert_eq!(m.lost_tracking, Some(false), "{name} {preset}: {m:?}");
        }
    }
}

#[test]
fn the_payload_step_at_q0_0_loses_tracking_by_the_definition() {
    for name in ["paper-sim-disturbed", "paper-experiment-disturbed"] {
        for preset in Preset::ALL {
            let m = metrics(name, preset, &[]);
            assert!(!m.diverged, "{name} {preset}");
            assert_eq!(m.lost_tracking, Some(true), "{name} {preset}: {m:?}");
            // shown (scored) but never ranked
            assert!(m.scored(), "{name} {preset}");
            assert!(
                !m.ranked() && m.ranked_rms_error_rad().is_none(),
                "{name} {preset}"
            );
        }
    }
}
