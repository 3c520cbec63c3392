//! Steady-state Kalman gains for the order-n observer (MODEL.md section 10;
//! issue 29): an option beside pole placement, compared on both plants.
//! The gains follow the sensor (a coarser encoder, a slower observer), the
//! ideal sensor is refused with the key to set, and on both plants at
//! q0 = pi/2 with a 16-bit encoder BSDFC with Kalman gains keeps tracking
//! and chatters less than with the shipped poles (measured: motor-link
//! 0.14 against 0.32 V, flexible joint 0.14 against 0.38 V).

use bsmc_core::Preset;
use bsmc_sim::{run_with, RunOptions, Scenario};

const BITS16: &str = "9.587379924285257e-5";

fn with(name: &str, set: &[(&str, &str)]) -> Scenario {
    let mut s = Scenario::load(name).expect("shipped");
    s.set_all(set).expect("scenario keys");
    s
}

#[test]
fn the_gains_follow_the_sensor_and_need_one() {
    let kalman = ("order_n.observer", "\"kalman\"");
    let k20 = with("flexible-joint", &[kalman])
        .strict_config::<4>(Preset::Bsdfc)
        .unwrap()
        .observer_gains;
    let k16 = with(
        "flexible-joint",
        &[kalman, ("sensor.resolution_rad", BITS16)],
    )
    .strict_config::<4>(Preset::Bsdfc)
    .unwrap()
    .observer_gains;
    assert!(k16[0] < k20[0], "{k16:?} against {k20:?}");
    let e = Scenario::load("motor-link")
        .unwrap()
        .set_all(&[kalman, ("sensor.resolution_rad", "0")])
        .unwrap_err();
    assert!(e.to_string().contains("order_n.observer"), "{e}");
    assert!(e.to_string().contains("sensor.resolution_rad"), "{e}");
    let e = Scenario::load("motor-link")
        .unwrap()
        .set_all(&[("order_n.kalman_input_noise_volts", "-1")])
        .unwrap_err();
    assert!(e.to_string().contains("kalman_input_noise_volts"), "{e}");
}

#[test]
fn kalman_gains_chatter_less_than_the_poles_at_16_bits_on_both_plants() {
    for name in ["motor-link-vertical", "flexible-joint-vertical"] {
        let run = |set: &[(&str, &str)]| {
            run_with(
                &with(name, set),
                Preset::Bsdfc,
                RunOptions::default(),
                |_| {},
            )
            .unwrap()
        };
        let poles = run(&[("sensor.resolution_rad", BITS16)]);
        let kalman = run(&[
            ("sensor.resolution_rad", BITS16),
            ("order_n.observer", "\"kalman\""),
        ]);
        let (cp, ck) = (
            poles.voltage_chatter_volts.unwrap(),
            kalman.voltage_chatter_volts.unwrap(),
        );
        eprintln!(
            "{name}: poles {:.4} mrad / {cp:.3} V, Kalman {:.4} mrad / {ck:.3} V",
            poles.rms_error_rad.unwrap() * 1e3,
            kalman.rms_error_rad.unwrap() * 1e3
        );
        assert_eq!(kalman.lost_tracking, Some(false), "{name}");
        assert!(ck < cp, "{name}: Kalman {ck} V against the poles' {cp} V");
    }
}
