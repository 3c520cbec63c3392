//! The order-`n` controller from a plant's physical constants
//! (`StrictConfig::for_plant`, `motor_link`, `flexible_joint`; issue 30):
//! - both benchmark designs are stable on their nominal sampled loops for
//!   every preset (the analysis of MODEL.md section 9);
//! - the adaptation is scaled to the plant by the stated rule: each rate
//!   times its channel's gain ratio gives back the link's table, and the
//!   last channel's `M_theta` is `100 b_u / (K_u / J)`;
//! - every physical constant set to NaN, 0 or -1 (where that is invalid)
//!   gives an error naming it, and no configuration;
//! - the model's couplings are the plant's equations (docs/MODEL.md 9.13)
//!   for a link that is not the Scorbot's.

use bsmc_core::{
    analyze_strict, ConfigError, DrivenLink, Preset, ReferenceN, StrictConfig, StrictModel,
    StrictSmc, StrictSpec,
};

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * b.abs().max(1.0)
}

#[test]
fn both_benchmark_designs_are_stable_for_every_preset() {
    let link = DrivenLink::<f64>::scorbot();
    for preset in Preset::ALL {
        let ml = StrictConfig::<f64, 3, 7>::motor_link(&link, 2e-3, preset).unwrap();
        let r = analyze_strict(&ml).unwrap().spectral_radius;
        assert!(r < 1.0, "motor-link {preset:?}: radius {r}");
        let fj = StrictConfig::<f64, 4, 7>::flexible_joint(&link, 100.0, 0.02, preset).unwrap();
        let r = analyze_strict(&fj).unwrap().spectral_radius;
        assert!(r < 1.0, "flexible-joint {preset:?}: radius {r}");
    }
}

#[test]
fn the_adaptation_is_scaled_by_the_input_and_friction_gains() {
    let mut link = DrivenLink::<f64>::scorbot();
    link.inertia_kg_m2 *= 2.5;
    link.gear_ratio *= 0.7;
    let spec = StrictSpec::<f64, 4, 7>::flexible_joint(&link, 80.0, 0.03, Preset::Bsdfc);
    let cfg = StrictConfig::for_plant(&spec).unwrap();
    let m = spec.model;
    let input = m.b_u_hat / m.link.b_u_hat;
    let friction = m.friction_gain / m.link.b_hat;
    assert!(
        input > 1e3,
        "the flexible joint's b_u is far above the link's"
    );
    let dz = cfg.deadzone.rates;
    assert!(close(dz.eta_mr * input, spec.deadzone_rates.eta_mr));
    assert!(close(dz.eta_dl * input, spec.deadzone_rates.eta_dl));
    let fr = cfg.friction[3]
        .expect("friction on the drive")
        .observer
        .rates;
    assert!(close(fr.eta_0 * friction, spec.friction_rates.eta_0));
    assert!(close(
        fr.eta_alpha * friction,
        spec.friction_rates.eta_alpha
    ));
    assert!(close(cfg.fwnn[3].radius, 100.0 * input));
    assert_eq!(cfg.fwnn[1].radius, 100.0);
    assert!(cfg.fwnn[3].enabled && !cfg.fwnn[1].enabled);
    assert!(cfg.friction[1].is_none(), "no friction on the link side");
}

#[test]
fn the_models_are_the_plants_equations() {
    let mut link = DrivenLink::<f64>::scorbot();
    link.inertia_kg_m2 = 0.3;
    link.gravity_torque_nm = 12.0;
    link.gear_ratio = 50.0;
    link.torque_constant_nm_per_a = 0.02;
    link.resistance_ohm = 1.5;
    let (j, kn) = (0.3, 50.0 * 0.02);
    // motor-link: J q'' = n k_t i - G - F, L i' = V - R i - n k_t q'
    // in x3 = (n k_t / J) i: x3' = (n k_t/(J L)) V - (R/L) x3 - (n k_t)^2/(J L) x2
    let m = StrictModel::<f64, 3>::motor_link(&link, 4e-3);
    assert!(close(m.b_u_hat, kn / (j * 4e-3)));
    assert!(close(m.linear[(2, 2)], -1.5 / 4e-3));
    assert!(close(m.linear[(2, 1)], -kn * kn / (j * 4e-3)));
    assert!(close(m.gravity[1], -12.0 / j));
    assert_eq!((m.friction_channel, m.velocity_scale), (1, 1.0));
    assert!(close(m.friction_gain, 1.0 / j));
    // flexible joint: J q1'' = -G - k (q1 - q2), J_m q2'' = K_u V + k (q1 - q2) - F
    // in x3 = (k/J) q2: x2' = x3 - (k/J) x1 - G/J; x4' = (k K_u/(J J_m)) V + k^2/(J J_m) x1 - (k/J_m) x3 - k/(J J_m) F
    let (k, jm) = (80.0, 0.05);
    let f = StrictModel::<f64, 4>::flexible_joint(&link, k, jm);
    assert!(close(f.b_u_hat, k * (kn / 1.5) / (j * jm)));
    assert!(close(f.linear[(1, 0)], -k / j));
    assert!(close(f.linear[(3, 0)], k * k / (j * jm)));
    assert!(close(f.linear[(3, 2)], -k / jm));
    assert!(close(f.friction_gain, k / (j * jm)));
    assert!(close(f.velocity_scale, j / k), "q2' = (J/k) x4");
    let nonzero = f.linear.iter().filter(|a| **a != 0.0).count();
    assert_eq!(nonzero, 3, "no coupling beyond the spring's");
}

#[test]
fn every_invalid_constant_is_named() {
    type Edit = fn(&mut DrivenLink<f64>, f64);
    let fields: [(&str, Edit, &[f64]); 9] = [
        (
            "link.inertia_kg_m2",
            |l, v| l.inertia_kg_m2 = v,
            &[f64::NAN, 0.0, -1.0],
        ),
        (
            "link.gravity_torque_nm",
            |l, v| l.gravity_torque_nm = v,
            &[f64::NAN, -1.0],
        ),
        (
            "link.gear_ratio",
            |l, v| l.gear_ratio = v,
            &[f64::NAN, 0.0, -1.0],
        ),
        (
            "link.torque_constant_nm_per_a",
            |l, v| l.torque_constant_nm_per_a = v,
            &[f64::NAN, 0.0, -1.0],
        ),
        (
            "link.resistance_ohm",
            |l, v| l.resistance_ohm = v,
            &[f64::NAN, 0.0, -1.0],
        ),
        (
            "link.deadzone.m_r",
            |l, v| l.deadzone.m_r = v,
            &[f64::NAN, 0.0, -1.0],
        ),
        (
            "link.deadzone.m_l",
            |l, v| l.deadzone.m_l = v,
            &[f64::NAN, 0.0, -1.0],
        ),
        (
            "link.deadzone.d_r_volts",
            |l, v| l.deadzone.d_r_volts = v,
            &[f64::NAN, -1.0],
        ),
        (
            "link.deadzone.d_l_volts",
            |l, v| l.deadzone.d_l_volts = v,
            &[f64::NAN, 1.0],
        ),
    ];
    for (name, edit, values) in fields {
        for &v in values {
            let mut link = DrivenLink::<f64>::scorbot();
            edit(&mut link, v);
            let e = StrictConfig::<f64, 3, 7>::motor_link(&link, 2e-3, Preset::Bsdfc).unwrap_err();
            assert_eq!(e.field(), name, "{name} = {v}: {e}");
            let e = StrictConfig::<f64, 4, 7>::flexible_joint(&link, 100.0, 0.02, Preset::Bsdfc)
                .unwrap_err();
            assert_eq!(e.field(), name, "{name} = {v}: {e}");
        }
    }
    let link = DrivenLink::<f64>::scorbot();
    for v in [f64::NAN, 0.0, -1.0] {
        let e = StrictConfig::<f64, 3, 7>::motor_link(&link, v, Preset::Bsdfc).unwrap_err();
        assert_eq!(e.field(), "inductance_h");
        let e =
            StrictConfig::<f64, 4, 7>::flexible_joint(&link, v, 0.02, Preset::Bsdfc).unwrap_err();
        assert_eq!(e.field(), "stiffness_nm_per_rad");
        let e =
            StrictConfig::<f64, 4, 7>::flexible_joint(&link, 100.0, v, Preset::Bsdfc).unwrap_err();
        assert_eq!(e.field(), "drive_inertia");
        let mut spec = StrictSpec::<f64, 3, 7>::motor_link(&link, 2e-3, Preset::Bsdfc);
        spec.observer_pole_rad_s = v;
        let e: ConfigError = StrictConfig::for_plant(&spec).unwrap_err();
        assert_eq!(e.field(), "observer_pole_rad_s");
    }
}

#[test]
fn a_constructed_controller_steps_in_single_precision() {
    // the embedded build: the same constructor in f32, both orders
    let link = DrivenLink::<f32>::scorbot();
    let ml = StrictConfig::<f32, 3, 7>::motor_link(&link, 2e-3, Preset::Bsdfc).unwrap();
    let fj = StrictConfig::<f32, 4, 7>::flexible_joint(&link, 100.0, 0.02, Preset::Bsdfc).unwrap();
    let mut ml = StrictSmc::new(ml).unwrap();
    let mut fj = StrictSmc::new(fj).unwrap();
    let (mut v3, mut v4) = (0.0f32, 0.0f32);
    for k in 0..100 {
        let r = 1e-3 * (k as f32 * 1e-2).min(1.0);
        v3 = ml.step(0.0, ReferenceN::constant(r)).voltage;
        v4 = fj.step(0.0, ReferenceN::constant(r)).voltage;
        assert!(v3.is_finite() && v3.abs() <= 24.0);
        assert!(v4.is_finite() && v4.abs() <= 24.0);
    }
    assert!(
        v3 > 0.0 && v4 > 0.0,
        "the law pushes toward a reference above y: {v3}, {v4}"
    );
}
