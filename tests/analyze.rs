//! `bsmc analyze` agrees with closed-loop simulation: the gain sets it calls
//! stable run without diverging; the ones it calls unstable diverge, saturate
//! or oscillate.
//!
//! A grid of gain sets around both printed sets (c1 scaled, the damping
//! scale fixed or by rule, the FWNN rate scaled): every set the analysis
//! calls stable (radius < 0.98) runs its paper scenario without divergence
//! or sustained saturation (less than 5 % of the samples at the limit;
//! without the FWNN the horizontal link keeps a gravity offset, which is not
//! instability), and every set it calls unstable
//! (radius > 1.02) diverges or saturates: more than 5 % of the samples at
//! the voltage limit, the FWNN weights at their projection bound, or an
//! oscillation with a voltage chatter above 0.12 V per sample (the stable
//! sets stay below 0.08 V). Just above 1 the real plant's Coulomb friction
//! can hold a weakly unstable mode to such a bounded oscillation instead of
//! letting it grow: the double-integrator analysis is conservative there.

use bsmc::analyze::analyze_scenario;
use bsmc::load_scenario;
use bsmc_core::Preset;
use bsmc_sim::{run, RunOptions};
use rayon::prelude::*;

struct Case {
    scenario: &'static str,
    sets: Vec<String>,
}

fn grid() -> Vec<Case> {
    let mut v = Vec::new();
    for (scenario, c1, eta) in [
        ("paper-sim", 25.0, 1000.0),
        ("paper-experiment", 60.0, 200.0),
        ("paper-sim-vertical", 25.0, 1000.0),
        ("paper-experiment-vertical", 60.0, 200.0),
    ] {
        // without the FWNN the horizontal link's equilibrium is off the
        // reference (an uncompensated gravity offset), where a linearisation
        // at the reference says nothing: FWNN-free sets only at the vertical point
        let etas: &[f64] = if scenario.ends_with("vertical") {
            &[0.0, 1.0, 10.0]
        } else {
            &[1.0, 10.0]
        };
        for c1f in [0.6, 1.0, 1.6] {
            for d2 in ["\"rule\"", "0.1", "0.3", "0.6", "1.0"] {
                for etaf in etas {
                    v.push(Case {
                        scenario,
                        sets: vec![
                            format!("gains.c1={}", c1 * c1f),
                            format!("controller.damping_scale={d2}"),
                            format!("adaptation.eta_theta={}", eta * etaf),
                        ],
                    });
                }
            }
        }
    }
    v
}

#[test]
fn analysis_agrees_with_simulation_on_a_grid_of_gain_sets() {
    let cases = grid();
    assert!(cases.len() >= 50);
    let results: Vec<(String, f64, bool, f64, f64, f64, f64)> = cases
        .par_iter()
        .map(|c| {
            let s = load_scenario(c.scenario, &c.sets).unwrap();
            let a = analyze_scenario(&s, Preset::Bsdfc).unwrap();
            let m = run(&s, Preset::Bsdfc, RunOptions::default())
                .unwrap()
                .metrics;
            (
                format!("{} {:?}", c.scenario, c.sets),
                a.spectral_radius,
                m.diverged,
                // a run diverging before the window has none (NaN: fails `< x`)
                m.saturation_fraction.unwrap_or(f64::NAN),
                m.voltage_chatter_volts.unwrap_or(f64::NAN),
                m.rms_error_rad.unwrap_or(f64::NAN),
                m.final_theta2_norm,
            )
        })
        .collect();
    let (mut stable, mut unstable) = (0, 0);
    for (name, radius, diverged, sat, chatter, rms, theta) in &results {
        eprintln!("{radius:8.4} diverged {diverged:5} sat {sat:.3} chatter {chatter:.2e} rms {rms:.2e} theta {theta:.1}  {name}");
        if *radius < 0.98 {
            stable += 1;
            assert!(
                !diverged && *sat < 0.05,
                "{name}: radius {radius:.3} but diverged {diverged}, saturated {sat}, rms {rms:e}"
            );
        } else if *radius > 1.02 {
            unstable += 1;
            assert!(
                *diverged || *sat > 0.05 || *chatter > 0.12 || *theta > 99.0,
                "{name}: radius {radius:.3} but no divergence or saturation (sat {sat}, chatter {chatter}, theta {theta})"
            );
        }
    }
    eprintln!(
        "{} gain sets: {stable} called stable, {unstable} unstable, {} in the marginal band",
        results.len(),
        results.len() - stable - unstable
    );
    assert!(
        stable >= 10 && unstable >= 10,
        "both classes populated: {stable} stable, {unstable} unstable"
    );
}

#[test]
fn literal_experiment_setting_is_unstable_near_minus_seven_and_defaults_stable() {
    let lit = load_scenario("paper-experiment", &["controller.damping_scale=1".into()]).unwrap();
    let a = analyze_scenario(&lit, Preset::Bsdfc).unwrap();
    assert_eq!(a.verdict, "unstable");
    assert!(
        (a.fastest_eigenvalue.re + 7.0).abs() < 0.5,
        "{}",
        a.fastest_eigenvalue.re
    );
    for s in ["paper-sim", "paper-experiment"] {
        let d = analyze_scenario(&load_scenario(s, &[]).unwrap(), Preset::Bsdfc).unwrap();
        assert_eq!(d.verdict, "stable", "{s}: {}", d.summary);
        assert!(d.literal_damping_radius > 1.0 || s == "paper-sim", "{s}");
    }
}
