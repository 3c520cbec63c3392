//! Physics of the simulated plant: below breakaway the elasto-plastic
//! friction does not drift (LuGre does); steady sliding friction is the
//! Stribeck curve plus viscous friction; the presliding displacement is force
//! over sigma0; a free link only loses energy; the RK4 sub-steps converge at
//! fourth order, the default one is accurate, and stiff sub-steps are split
//! and counted.

use bsmc_core::{AdhesionModel, Deadzone, Preset};
use bsmc_sim::{run, LinkParams, Plant, PlantState, RunOptions, Scenario};

const DT: f64 = 0.002;

/// A link without gravity or deadzone, so the voltage maps to a torque `K_u V`.
fn bare(adhesion: AdhesionModel) -> LinkParams {
    let mut p = LinkParams {
        gravity_enabled: false,
        deadzone: Deadzone {
            m_r: 1.0,
            m_l: 1.0,
            d_r_volts: 0.0,
            d_l_volts: 0.0,
        },
        ..LinkParams::default()
    };
    p.friction.adhesion = adhesion;
    p
}

/// Drives the bare link with a torque profile and returns the angle at every sample.
fn drive(params: LinkParams, secs: f64, torque: impl Fn(f64) -> f64) -> Vec<f64> {
    let ku = params.torque_gain();
    let mut plant = Plant::new(params, 0.0, 1e-4);
    let n = (secs / DT) as usize;
    let mut q = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 * DT;
        plant.advance(torque(t) / ku, DT);
        q.push(plant.state().q);
    }
    q
}

#[test]
fn below_breakaway_elasto_plastic_does_not_drift_but_lugre_does() {
    // Zero-mean, asymmetric oscillating torque, peak ~0.75 F_c < F_s: its
    // bristle deflection stays below z_ba (= 0.5 F_c / sigma0)... for the
    // elasto-plastic model, so the motion is purely elastic; LuGre slips a
    // little every cycle, more in the direction of the larger peak.
    let f_c = LinkParams::default().friction.stribeck.f_c;
    let w = 2.0 * std::f64::consts::PI;
    let torque = move |t: f64| 0.3 * f_c * ((w * t).sin() + 0.6 * (2.0 * w * t + 0.5).sin());
    let cycle = (1.0 / DT) as usize;
    let ep = drive(bare(AdhesionModel::ElastoPlastic), 20.0, torque);
    let lg = drive(bare(AdhesionModel::LuGre), 20.0, torque);
    // position at the same phase, cycle by cycle
    let drift = |q: &[f64]| (q[19 * cycle] - q[4 * cycle]).abs();
    let z_ba = 0.5 * f_c / LinkParams::default().friction.sigma0;
    assert!(
        drift(&ep) < 1e-3 * z_ba,
        "elasto-plastic drifted {} rad (z_ba {z_ba})",
        drift(&ep)
    );
    assert!(
        drift(&lg) > 0.05 * z_ba,
        "LuGre did not drift: {} rad",
        drift(&lg)
    );
    assert!(drift(&lg) > 1000.0 * drift(&ep));
}

#[test]
fn constant_sliding_velocity_settles_to_stribeck_plus_viscous() {
    let f = LinkParams::default().friction;
    for v in [-0.2, -3e-3, 1e-3, 5e-3, 0.05, 0.5] {
        // integrate z' at constant v (RK4) for 40 bristle time constants
        let rate = f.bristle_rate(v);
        let h = 0.01 / rate;
        let mut z = 0.0;
        for _ in 0..4000 {
            let k1 = f.z_dot(z, v);
            let k2 = f.z_dot(z + 0.5 * h * k1, v);
            let k3 = f.z_dot(z + 0.5 * h * k2, v);
            let k4 = f.z_dot(z + h * k3, v);
            z += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        }
        let expected = f.stribeck.g(v) * v.signum() + f.sigma2 * v;
        let got = f.force(z, v);
        assert!(
            (got - expected).abs() < 1e-9 + 1e-6 * expected.abs(),
            "v = {v}: F = {got}, expected {expected}"
        );
    }
}

#[test]
fn presliding_displacement_is_force_over_sigma0() {
    let p = bare(AdhesionModel::ElastoPlastic);
    let (sigma0, f_c) = (p.friction.sigma0, p.friction.stribeck.f_c);
    for frac in [0.1, 0.3, 0.45] {
        let force = frac * f_c; // below the elastic limit z_ba sigma0 = 0.5 F_c
                                // a slow ramp (quasi-static: the underdamped presliding spring would
                                // overshoot past z_ba on a step), then hold
        let q = drive(p, 4.0, |t| force * (t / 1.5).min(1.0));
        let last = *q.last().unwrap();
        let expected = force / sigma0;
        assert!(
            (last - expected).abs() < 1e-4 * expected,
            "F = {force}: q = {last}, F/sigma0 = {expected}"
        );
    }
}

#[test]
fn free_link_loses_energy_monotonically() {
    for gravity in [false, true] {
        for adhesion in [AdhesionModel::ElastoPlastic, AdhesionModel::LuGre] {
            let mut p = bare(adhesion);
            p.gravity_enabled = gravity;
            let (m, l, g) = (p.mass_kg, p.length_m, p.gravity_m_s2);
            let j = p.inertia_kg_m2(m);
            let sigma0 = p.friction.sigma0;
            let energy = |s: &PlantState| {
                0.5 * j * s.v * s.v
                    + 0.5 * sigma0 * s.z * s.z
                    + if gravity { m * l * g * s.q.sin() } else { 0.0 }
            };
            let mut plant = Plant::new(p, -1.2, 1e-4);
            plant.set_state(PlantState {
                q: -1.2,
                v: 2.0,
                z: 0.0,
            });
            let mut last = energy(&plant.state());
            for k in 0..5000 {
                plant.advance(0.0, DT);
                let e = energy(&plant.state());
                assert!(
                    e <= last + 1e-12 * last.abs().max(1.0),
                    "gravity {gravity}, {adhesion:?}, step {k}: {last} -> {e}"
                );
                last = e;
            }
        }
    }
}

fn trajectory(substep: f64, secs: f64) -> Vec<f64> {
    let mut s = Scenario::load("paper-sim").unwrap();
    s.plant.substep_secs = substep;
    let r = run(
        &s,
        Preset::Bsdfc,
        RunOptions {
            t_end: Some(secs),
            record: true,
        },
    )
    .unwrap();
    r.recording.unwrap().q
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn substep_convergence_is_fourth_order_and_default_is_accurate() {
    let secs = 4.0;
    let q4 = trajectory(4e-4, secs);
    let q2 = trajectory(2e-4, secs);
    let q1 = trajectory(1e-4, secs);
    let fine = trajectory(1e-5, secs);
    let (d1, d2) = (max_diff(&q4, &q2), max_diff(&q2, &q1));
    // RK4: halving the step divides the change by ~16; accept >= 8 (the
    // deadzone and the adhesion map are not smooth everywhere).
    assert!(
        d1 / d2 > 8.0,
        "halving ratio {} (d = {d1:e}, {d2:e})",
        d1 / d2
    );
    let err = max_diff(&q1, &fine);
    assert!(err < 1e-7, "0.1 ms vs 0.01 ms: {err:e} rad");
}

#[test]
fn stiff_substeps_are_split_and_counted() {
    let mut p = bare(AdhesionModel::ElastoPlastic);
    p.friction.stribeck.v_s = 1e-3;
    let mut plant = Plant::new(p, 0.0, 1e-4);
    plant.set_state(PlantState {
        q: 0.0,
        v: 5.0,
        z: 0.0,
    });
    plant.advance(0.0, DT);
    assert!(plant.splits() > 0);
    let first = plant.state();
    let mut again = Plant::new(p, 0.0, 1e-4);
    again.set_state(PlantState {
        q: 0.0,
        v: 5.0,
        z: 0.0,
    });
    again.advance(0.0, DT);
    assert_eq!(again.state(), first, "deterministic");
    assert!(
        first.z.abs() <= p.friction.z_ss(first.v) * 1.01,
        "bristles stay bounded"
    );
}
