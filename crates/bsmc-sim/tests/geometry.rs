//! A joint's inertia and gravity torque given directly (`plant.J`,
//! `plant.tau_g`, issue #33 point 5): the paper's model by default, a
//! uniform rod and a point mass by their keys, payload changes scaling
//! both, `[nominal]` following the mass, and every plant (the link, the
//! motor-link, the flexible joint) and the analysis reading them.

use bsmc_core::Preset;
use bsmc_sim::{run, PlantState, RunOptions, Scenario};

fn scenario(name: &str, sets: &[(&str, String)]) -> Scenario {
    let mut s = Scenario::load(name).unwrap();
    s.set_all(sets).unwrap();
    s
}

/// `(J, tau_g)` of the paper's link `(m, L, g)`: `m L^2 / 3` and `m g L`.
fn paper_constants(s: &Scenario) -> (f64, f64) {
    let p = &s.plant;
    (p.m * p.L * p.L / 3.0, p.m * p.L * p.g)
}

/// The link's acceleration at rest at `q` with no drive: `-tau_g cos q / J`
/// (the bristles are relaxed, so friction is 0).
fn free_acceleration(s: &Scenario, q: f64) -> f64 {
    let plant = s.link_plant();
    let st = PlantState { q, v: 0.0, z: 0.0 };
    plant.derivatives(&st, 0.0).v
}

#[test]
fn unset_keys_are_the_papers_model_and_setting_them_to_it_runs_the_same() {
    let base = Scenario::load("paper-sim-vertical").unwrap();
    let (j, tau_g) = paper_constants(&base);
    assert_eq!(base.plant.J, None);
    assert_eq!(base.plant.link_inertia_kg_m2(), j);
    assert_eq!(base.plant.gravity_torque_peak_nm(), tau_g);
    // the same constants given directly: the same run (J / m * m may
    // differ from m L^2 / 3 in the last bit, so the error is compared to a
    // tolerance of that order)
    let direct = scenario(
        "paper-sim-vertical",
        &[
            ("plant.J", j.to_string()),
            ("plant.tau_g", tau_g.to_string()),
        ],
    );
    assert_eq!(direct.plant.J, Some(j));
    let opts = RunOptions {
        t_end: None,
        record: false,
    };
    let a = run(&base, Preset::Bsdfc, opts).unwrap().metrics;
    let b = run(&direct, Preset::Bsdfc, opts).unwrap().metrics;
    let (ra, rb) = (a.rms_error_rad.unwrap(), b.rms_error_rad.unwrap());
    assert!((ra - rb).abs() <= 1e-9 * ra.max(1e-12), "{ra} vs {rb}");
}

#[test]
fn a_uniform_rod_and_a_point_mass_fall_as_their_physics_says() {
    let base = Scenario::load("paper-sim").unwrap();
    let p = base.plant;
    let q = 0.3;
    // the paper's model: -(m g L cos q) / (m L^2 / 3) = -3 g cos q / L
    let paper = free_acceleration(&base, q);
    assert!((paper / (-3.0 * p.g * q.cos() / p.L) - 1.0).abs() < 1e-12);
    // a uniform rod pivoted at an end: J = m L^2 / 3, tau_g = m g L / 2
    let rod = scenario(
        "paper-sim",
        &[("plant.tau_g", (p.m * p.g * p.L / 2.0).to_string())],
    );
    let a_rod = free_acceleration(&rod, q);
    assert!((a_rod / (-1.5 * p.g * q.cos() / p.L) - 1.0).abs() < 1e-12);
    // a point mass at L: J = m L^2, tau_g = m g L (the pendulum, -g cos q / L)
    let point = scenario(
        "paper-sim",
        &[
            ("plant.J", (p.m * p.L * p.L).to_string()),
            ("plant.tau_g", (p.m * p.g * p.L).to_string()),
        ],
    );
    let a_point = free_acceleration(&point, q);
    assert!((a_point / (-p.g * q.cos() / p.L) - 1.0).abs() < 1e-12);
    // gravity off turns a given tau_g off too
    let mut off = rod.clone();
    off.set("plant.gravity", "false").unwrap();
    assert_eq!(free_acceleration(&off, q), 0.0);
    assert_eq!(off.plant.gravity_torque_peak_nm(), 0.0);
}

#[test]
fn a_payload_scales_the_given_inertia_and_gravity_torque_with_the_mass() {
    let (j, tau_g) = (0.5, 7.0);
    let s = scenario(
        "paper-sim",
        &[
            ("plant.J", j.to_string()),
            ("plant.tau_g", tau_g.to_string()),
        ],
    );
    let m = s.plant.m;
    let mut plant = s.link_plant();
    let ku = plant.params.torque_gain();
    let st = PlantState::default();
    let u = 2.0;
    assert!((plant.derivatives(&st, u).v - (ku * u - tau_g) / j).abs() < 1e-12);
    plant.set_mass_kg(2.0 * m);
    let doubled = (ku * u - 2.0 * tau_g) / (2.0 * j);
    assert!((plant.derivatives(&st, u).v - doubled).abs() < 1e-12);
}

#[test]
fn the_nominal_model_follows_its_mass_unless_given_its_own_inertia() {
    let s = scenario(
        "paper-sim",
        &[
            ("plant.J", "0.5".to_string()),
            ("plant.tau_g", "7".to_string()),
            ("nominal.m", (2.0 * Scenario::default().plant.m).to_string()),
        ],
    );
    let n = s.nominal_link_params();
    assert!((n.inertia_kg_m2(n.mass_kg) - 1.0).abs() < 1e-12);
    assert!((n.gravity_torque_peak_nm(n.mass_kg) - 14.0).abs() < 1e-12);
    // the controller's b_hat = 1 / J_hat reads it
    let cfg = s.controller_config(Preset::Bsdfc).unwrap();
    assert!((cfg.nominal.b_hat - 1.0).abs() < 1e-12);
    // an explicit nominal inertia wins; the mismatch names J and tau_g
    let mut own = s.clone();
    own.set("nominal.J", "0.6").unwrap();
    let n = own.nominal_link_params();
    assert!((n.inertia_kg_m2(n.mass_kg) - 0.6).abs() < 1e-12);
    let analysis = bsmc_sim::analyze_scenario(&own, Preset::Bsdfc).unwrap();
    let text = bsmc_sim::render(&analysis);
    assert!(text.contains("J 0.5/0.6"), "{text}");
    assert!(text.contains("tau_g 7/14"), "{text}");
}

#[test]
fn bad_values_name_their_key() {
    for (key, value) in [
        ("plant.J", "0"),
        ("plant.J", "-1"),
        ("plant.J", "nan"),
        ("plant.tau_g", "-1"),
        ("nominal.J", "-0.2"),
        ("nominal.tau_g", "inf"),
    ] {
        let mut s = Scenario::load("paper-sim").unwrap();
        let e = s.set(key, value).unwrap_err().to_string();
        assert!(e.contains(key), "{key} = {value}: {e}");
    }
}

#[test]
fn the_order_n_plants_and_their_analysis_read_the_keys() {
    for name in ["motor-link", "flexible-joint-vertical"] {
        let base = Scenario::load(name).unwrap();
        let (_, tau_g) = paper_constants(&base);
        let rod = scenario(name, &[("plant.tau_g", (tau_g / 2.0).to_string())]);
        let jp = rod.joint_params();
        assert!(
            (jp.gravity_torque(0.0) - tau_g / 2.0).abs() < 1e-12,
            "{name}"
        );
        assert_eq!(jp.link_inertia_kg_m2(), rod.plant.link_inertia_kg_m2());
        // the held voltage at the operating point halves with the torque
        let (a, b) = (
            bsmc_sim::analyze_scenario(&base, Preset::Bsdfc).unwrap(),
            bsmc_sim::analyze_scenario(&rod, Preset::Bsdfc).unwrap(),
        );
        let (ha, hb) = (a.holding_volts, b.holding_volts);
        eprintln!("{name}: holding {ha:.4} V paper, {hb:.4} V rod");
        if ha.abs() > 1e-6 {
            assert!(hb.abs() < ha.abs(), "{name}: {ha} vs {hb}");
        }
        // the simulation starts at its static equilibrium either way
        let r = run(
            &rod,
            Preset::Bsdfc,
            RunOptions {
                t_end: Some(1.0),
                record: false,
            },
        )
        .unwrap();
        assert!(!r.metrics.diverged, "{name}");
    }
}
