//! Physics of the two higher-order plants: energy balance without drive and
//! friction, static equilibrium under gravity, step-halving convergence
//! (a 10x smaller sub-step agrees with the default), the elastic mode's
//! frequency, and the stiff-friction split rule.
//!
//! Measured: energy drift 2e-14 (motor-link, 2 s) and the resistive balance
//! to 3e-10 of `E(0)`; a 10x smaller sub-step moves the motor-link's `q` by
//! 1.7e-10 rad and `i` by 2.1e-10 A after 1 s of gross sliding (asserted:
//! 1e-8), the flexible joint's `q1`, `q2` by 1e-11 rad (asserted: 1e-9); the
//! elastic mode rings at 11.80015 Hz against 11.80015 Hz predicted (1e-4).

use super::*;

fn frictionless() -> JointParams {
    JointParams {
        friction: None,
        ..JointParams::default()
    }
}

#[test]
fn motor_link_conserves_energy_without_resistance_drive_and_friction() {
    // R_m = 0 and V = 0: the armature and the link exchange energy through
    // the back-EMF and the torque, gravity through m L g sin q; nothing is lost.
    let params = JointParams {
        resistance_ohm: 0.0,
        ..frictionless()
    };
    let mut p = MotorLink::new(params, 0.3, MotorLink::SUBSTEP_SECS);
    p.set_state(MotorLinkState {
        q: 0.3,
        v: 0.5,
        i: 2.0,
        z: 0.0,
    });
    let e0 = p.energy(&p.state());
    let mut worst: f64 = 0.0;
    for _ in 0..10_000 {
        p.advance(0.0, 2e-4);
        worst = worst.max((p.energy(&p.state()) - e0).abs() / e0.abs());
    }
    eprintln!("motor-link energy drift {worst:e}");
    assert!(worst < 1e-9, "relative energy drift {worst:e} over 2 s");
}

#[test]
fn motor_link_dissipates_exactly_the_resistive_power() {
    // with R_m: E(t) + int R i^2 dt = E(0) (trapezoidal sum of the power)
    let mut p = MotorLink::new(frictionless(), 0.3, MotorLink::SUBSTEP_SECS / 10.0);
    p.set_state(MotorLinkState {
        q: 0.3,
        v: 0.5,
        i: 2.0,
        z: 0.0,
    });
    let e0 = p.energy(&p.state());
    let r = p.params.resistance_ohm;
    let (mut lost, mut i_prev) = (0.0, p.state().i);
    let dt = 2e-6;
    for _ in 0..100_000 {
        p.advance(0.0, dt);
        let i = p.state().i;
        lost += 0.5 * r * (i * i + i_prev * i_prev) * dt;
        i_prev = i;
    }
    let balance = (p.energy(&p.state()) + lost - e0).abs() / e0.abs();
    eprintln!("motor-link energy balance {balance:e}, dissipated {lost} of {e0} J");
    assert!(balance < 1e-6, "energy balance off by {balance:e} of E(0)");
}

#[test]
fn flexible_joint_conserves_energy_without_drive_and_friction() {
    let mut p = FlexibleJoint::new(frictionless(), 0.2, FlexibleJoint::SUBSTEP_SECS);
    p.set_state(FlexibleJointState {
        q1: 0.2,
        v1: -0.4,
        q2: 0.25,
        v2: 1.0,
        z: 0.0,
    });
    let e0 = p.energy(&p.state());
    let mut worst: f64 = 0.0;
    for _ in 0..4_000 {
        p.advance(0.0, 5e-4);
        worst = worst.max((p.energy(&p.state()) - e0).abs() / e0.abs());
    }
    assert!(worst < 1e-9, "relative energy drift {worst:e} over 2 s");
}

#[test]
fn both_plants_hold_a_static_equilibrium_under_gravity() {
    let params = JointParams::default();
    let q0 = 0.0; // horizontal: the largest gravity torque
    let g = params.gravity_torque(q0);
    let dz = params.deadzone;
    // the voltage whose deadzone output is u (u > 0)
    let volts = |u: f64| dz.d_r_volts + u / dz.m_r;

    // motor-link: n k_t i = G, D(V) = R_m i
    let mut m = MotorLink::new(params, q0, MotorLink::SUBSTEP_SECS);
    let i = g / m.link_torque_constant();
    m.set_state(MotorLinkState {
        q: q0,
        v: 0.0,
        i,
        z: 0.0,
    });
    let v = volts(params.resistance_ohm * i);
    for _ in 0..5_000 {
        m.advance(v, 2e-4);
    }
    let s = m.state();
    assert!((s.q - q0).abs() < 1e-9 && s.v.abs() < 1e-9, "{s:?}");

    // flexible joint: k (q2 - q1) = G, K_u D(V) = G
    let mut f = FlexibleJoint::new(params, q0, FlexibleJoint::SUBSTEP_SECS);
    let q2 = q0 + g / f.stiffness_nm_per_rad;
    f.set_state(FlexibleJointState {
        q1: q0,
        v1: 0.0,
        q2,
        v2: 0.0,
        z: 0.0,
    });
    let v = volts(g / params.torque_gain());
    for _ in 0..2_000 {
        f.advance(v, 5e-4);
    }
    let s = f.state();
    assert!(
        (s.q1 - q0).abs() < 1e-9 && (s.q2 - q2).abs() < 1e-9,
        "{s:?}"
    );
}

/// A voltage that crosses the deadzone and drives the link into gross
/// sliding and back: 6 V at 3 Hz.
fn excitation(t: f64) -> f64 {
    6.0 * (2.0 * std::f64::consts::PI * 3.0 * t).sin()
}

#[test]
fn a_ten_times_smaller_substep_agrees_with_the_default() {
    // motor-link at 5 kHz for 1 s, with friction and gravity (vertical link)
    let run_m = |h: f64| {
        let mut p = MotorLink::new(JointParams::default(), std::f64::consts::FRAC_PI_2, h);
        for k in 0..5_000 {
            p.advance(excitation(k as f64 * 2e-4), 2e-4);
        }
        (p.state(), p.splits())
    };
    let (a, splits) = run_m(MotorLink::SUBSTEP_SECS);
    let (b, _) = run_m(MotorLink::SUBSTEP_SECS / 10.0);
    assert!(splits > 0, "the run reaches gross sliding");
    eprintln!(
        "motor-link: |dq| {:e} rad, |di| {:e} A",
        (a.q - b.q).abs(),
        (a.i - b.i).abs()
    );
    assert!((a.q - b.q).abs() < 1e-8, "motor-link q: {} vs {}", a.q, b.q);
    assert!((a.i - b.i).abs() < 1e-8, "motor-link i: {} vs {}", a.i, b.i);

    // flexible joint at 2 kHz for 1 s
    let run_f = |h: f64| {
        let mut p = FlexibleJoint::new(JointParams::default(), std::f64::consts::FRAC_PI_2, h);
        for k in 0..2_000 {
            p.advance(excitation(k as f64 * 5e-4), 5e-4);
        }
        (p.state(), p.splits())
    };
    let (a, splits) = run_f(FlexibleJoint::SUBSTEP_SECS);
    let (b, _) = run_f(FlexibleJoint::SUBSTEP_SECS / 10.0);
    assert!(splits > 0, "the run reaches gross sliding");
    eprintln!(
        "flexible joint: |dq1| {:e} rad, |dq2| {:e} rad",
        (a.q1 - b.q1).abs(),
        (a.q2 - b.q2).abs()
    );
    assert!(
        (a.q1 - b.q1).abs() < 1e-9,
        "flexible q1: {} vs {}",
        a.q1,
        b.q1
    );
    assert!(
        (a.q2 - b.q2).abs() < 1e-9,
        "flexible q2: {} vs {}",
        a.q2,
        b.q2
    );
}

#[test]
fn the_elastic_mode_rings_at_its_frequency() {
    // no gravity, no friction, no drive: the twist q1 - q2 oscillates at
    // sqrt(k (1/J + 1/J_m)) (11.8 Hz with the defaults)
    let params = JointParams {
        gravity_enabled: false,
        ..frictionless()
    };
    let mut p = FlexibleJoint::new(params, 0.0, FlexibleJoint::SUBSTEP_SECS);
    p.set_state(FlexibleJointState {
        q1: 0.01,
        v1: 0.0,
        q2: 0.0,
        v2: 0.0,
        z: 0.0,
    });
    let w = p.elastic_mode_rad_s();
    let hz = w / (2.0 * std::f64::consts::PI);
    assert!((hz - 11.8).abs() < 0.05, "{hz} Hz");
    // upward zero crossings of the twist over 2 s, interpolated
    let dt = 5e-4;
    let mut crossings = Vec::new();
    let mut prev = p.state().q1 - p.state().q2;
    for k in 1..=4_000 {
        p.advance(0.0, dt);
        let s = p.state();
        let twist = s.q1 - s.q2;
        if prev < 0.0 && twist >= 0.0 {
            crossings.push((k as f64 - twist / (twist - prev)) * dt);
        }
        prev = twist;
    }
    let periods = (crossings.len() - 1) as f64;
    let measured = periods / (crossings[crossings.len() - 1] - crossings[0]);
    eprintln!("elastic mode: measured {measured} Hz, expected {hz} Hz");
    assert!(
        (measured - hz).abs() < 1e-4 * hz,
        "measured {measured} Hz, expected {hz} Hz"
    );
}

#[test]
fn stiff_friction_is_split_and_counted() {
    // in gross sliding the bristle rate sigma0 |v| / g(v) is ~4e4 |v| 1/s:
    // at 1 rad/s a 2e-5 s sub-step is ~0.8 time constants (not split), a
    // 5e-5 s one ~2 (split)
    let mut m = MotorLink::new(JointParams::default(), 0.0, MotorLink::SUBSTEP_SECS);
    m.set_state(MotorLinkState {
        q: 0.0,
        v: 3.0,
        i: 0.0,
        z: 0.0,
    });
    m.advance(0.0, 2e-4);
    assert!(m.splits() > 0);
    assert!(m.state().q.is_finite() && m.state().v.is_finite());
}
