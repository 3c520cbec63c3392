//! `bsmc analyze` sees the scenario's own joint (issue 33, acceptance 2):
//! joints that differ in inertia, deadzone and the controller's model of
//! them get different analyses, and each verdict agrees with a simulation
//! of that joint:
//! - the paper's link: stable, 10.3 V holds it; the run tracks;
//! - a joint with 3x the inertia (mass) and twice the deadzone: 30.7 V would
//!   hold it, beyond V_max = 24 V, so the verdict is unstable however small
//!   the radius; the run diverges;
//! - the vertical link under BC: the holding voltage (0) is inside the
//!   uncompensated deadzone, the drive's gain there is 0 and the loop
//!   marginal; the run's error is more than 10x BSDFC's, whose gain is 1;
//! - the paper's link with the controller's mass 50 % high: a robustness
//!   line against the true plant with the drive gain `J_hat / J = 1.5`,
//!   stable; the run tracks.

use bsmc_core::Preset;
use bsmc_sim::{analyze_scenario, run, Analysis, RunOptions, Scenario};

fn scenario(name: &str, sets: &[(&str, &str)]) -> Scenario {
    let mut s = Scenario::load(name).expect("shipped");
    s.set_all(sets).expect("keys");
    s
}

fn analysis(s: &Scenario, p: Preset) -> Analysis {
    analyze_scenario(s, p).expect("analysis")
}

fn simulate(s: &Scenario, p: Preset) -> bsmc_sim::Metrics {
    run(s, p, RunOptions::default()).expect("runs").metrics
}

const HEAVY: [(&str, &str); 3] = [
    ("plant.m", "10.77"),
    ("plant.d_r", "0.6"),
    ("plant.d_l", "-0.6"),
];

#[test]
fn joints_that_differ_get_different_analyses() {
    let my_joint = Scenario::load("scenarios/my-joint.toml")
        .or_else(|_| {
            Scenario::load(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../scenarios/my-joint.toml"
            ))
        })
        .expect("my-joint");
    let joints = [
        scenario("paper-sim", &[]),
        my_joint,
        scenario("paper-sim", &HEAVY),
        scenario("paper-sim", &[("nominal.m", "5.385")]),
    ];
    let texts: Vec<String> = joints
        .iter()
        .map(|s| bsmc_sim::render(&analysis(s, Preset::Bsdfc)))
        .collect();
    for i in 0..texts.len() {
        for j in i + 1..texts.len() {
            assert_ne!(texts[i], texts[j], "joints {i} and {j} analysed alike");
        }
    }
}

#[test]
fn the_paper_link_is_stable_and_tracks() {
    let s = scenario("paper-sim", &[]);
    let a = analysis(&s, Preset::Bsdfc);
    assert_eq!(a.verdict, "stable");
    assert!(
        (a.holding_volts - 10.34).abs() < 0.01,
        "{}",
        a.holding_volts
    );
    assert_eq!(a.drive_gain, 1.0);
    assert!(a.joint.is_none(), "the controller knows the plant");
    let m = simulate(&s, Preset::Bsdfc);
    assert!(!m.diverged && m.lost_tracking == Some(false), "{m:?}");
}

#[test]
fn a_joint_the_drive_cannot_hold_is_unstable_and_diverges() {
    let s = scenario("paper-sim", &HEAVY);
    for p in [Preset::Bc, Preset::Bsdfc] {
        let a = analysis(&s, p);
        assert!(
            a.spectral_radius < 1.0,
            "the linearised loop alone is stable"
        );
        assert_eq!(a.verdict, "unstable", "{}", a.summary);
        assert!(a.holding_volts > 30.0, "{}", a.holding_volts);
        assert!(a.summary.contains("cannot hold"), "{}", a.summary);
        let m = simulate(&s, p);
        assert!(m.diverged, "{p:?}: {m:?}");
    }
}

#[test]
fn an_uncompensated_deadzone_at_rest_opens_the_loop() {
    let s = scenario("paper-sim-vertical", &[]);
    let bc = analysis(&s, Preset::Bc);
    let bsdfc = analysis(&s, Preset::Bsdfc);
    assert_eq!(bc.drive_gain, 0.0);
    assert_eq!(bc.verdict, "marginal", "{}", bc.summary);
    assert_eq!(bsdfc.drive_gain, 1.0);
    assert_eq!(bsdfc.verdict, "stable");
    // horizontal, the same BC holds ~10 V beyond the deadzone: slope m_r = 1
    assert_eq!(
        analysis(&scenario("paper-sim", &[]), Preset::Bc).drive_gain,
        1.0
    );
    let (e_bc, e_bsdfc) = (
        simulate(&s, Preset::Bc).rms_error_rad.expect("rms"),
        simulate(&s, Preset::Bsdfc).rms_error_rad.expect("rms"),
    );
    assert!(e_bc > 10.0 * e_bsdfc, "BC {e_bc} vs BSDFC {e_bsdfc}");
}

#[test]
fn a_wrong_model_gets_a_robustness_line_with_its_drive_gain() {
    let s = scenario("paper-sim", &[("nominal.m", "5.385")]);
    let a = analysis(&s, Preset::Bsdfc);
    let j = a.joint.as_ref().expect("the model differs from the plant");
    assert_eq!(j.differs, ["m 3.59/5.385"]);
    // the law divides by b_u_hat = K_u / J_hat: the true gain is J_hat / J
    assert!((j.drive_gain - 1.5).abs() < 1e-12, "{}", j.drive_gain);
    assert!((j.holding_volts - 10.34).abs() < 0.01);
    assert!(
        (a.holding_volts - 15.36).abs() < 0.02,
        "{}",
        a.holding_volts
    );
    assert_eq!(j.verdict, "stable");
    assert_ne!(j.spectral_radius, a.spectral_radius);
    let m = simulate(&s, Preset::Bsdfc);
    assert!(!m.diverged && m.lost_tracking == Some(false), "{m:?}");
}

#[test]
fn the_order_n_analysis_sees_the_deadzone_and_the_model_too() {
    let s = scenario("flexible-joint-vertical", &[]);
    assert_eq!(analysis(&s, Preset::Bc).drive_gain, 0.0);
    assert_eq!(analysis(&s, Preset::Bsdfc).drive_gain, 1.0);
    let wrong = scenario("flexible-joint", &[("nominal.J_m", "0.03")]);
    let a = analysis(&wrong, Preset::Bsdfc);
    let j = a.joint.expect("the model differs");
    assert_eq!(j.differs, ["J_m 0.02/0.03"]);
    assert!((j.drive_gain - 1.5).abs() < 1e-12, "{}", j.drive_gain);
    assert!(j.spectral_radius.is_finite());
}
