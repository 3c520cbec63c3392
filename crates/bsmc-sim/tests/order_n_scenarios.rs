//! The shipped order-`n` scenarios (`motor-link*`, `flexible-joint*`) with
//! every preset in both derivative modes (issue: two plants of higher
//! order, acceptance 2 and 3):
//! - the sampled-loop analysis gives the spectral radius each scenario's
//!   comment states (`# radius MODE: bc=.. bsc=..`), so the comments cannot
//!   drift; below 1 wherever the scenario says the loop is stable;
//! - every run that the analysis calls stable runs 20 s without diverging
//!   and without saturating after the first second (disturbed scenarios:
//!   outside the 0.1 s after each disturbance event);
//! - the flexible joint's command-filtered mode, which the analysis calls
//!   unstable, is asserted as such: radius > 3, and run it saturates in a
//!   limit cycle, diverges, or (BC and BSC at `q0 = pi/2`) tracks at least
//!   3x worse than the exact mode (the scenarios and the README say so);
//! - at `q0 = pi/2`, the deadzone-compensating presets track better than
//!   BSC in exact mode by at least 2x (measured: 2.9x to 6.3x).

use std::collections::HashMap;

use bsmc_core::Preset;
use bsmc_sim::{analyze_scenario, run_with, DerivativeMode, PlantKind, RunOptions, Scenario};
use rayon::prelude::*;

fn order_n_scenarios() -> Vec<Scenario> {
    let v: Vec<Scenario> = Scenario::shipped_names()
        .map(|n| Scenario::load(n).expect("shipped scenario loads"))
        .filter(|s| s.order() > 2)
        .collect();
    assert_eq!(
        v.len(),
        8,
        "two plants x two operating points x (un)disturbed"
    );
    v
}

fn with_mode(s: &Scenario, mode: DerivativeMode) -> Scenario {
    let mut s = s.clone();
    s.set("order_n.derivatives", &format!("\"{}\"", mode.name()))
        .expect("the derivative mode is a scenario key");
    s
}

/// The radii a scenario's comment states, by mode and preset.
fn stated_radii(name: &str) -> HashMap<(String, String), f64> {
    let text = bsmc_sim::SHIPPED
        .iter()
        .find(|(n, _)| *n == name)
        .expect("shipped")
        .1;
    let mut out = HashMap::new();
    for line in text.lines() {
        let Some(rest) = line.strip_prefix("# radius ") else {
            continue;
        };
        let (mode, values) = rest.split_once(':').expect("`# radius MODE: p=r ..`");
        for pair in values.split_whitespace() {
            let (p, r) = pair.split_once('=').expect("preset=radius");
            out.insert(
                (mode.to_string(), p.to_string()),
                r.parse().expect("a number"),
            );
        }
    }
    out
}

/// Whether the scenario's loop is meant to be stable in `mode`.
fn expected_stable(s: &Scenario, mode: DerivativeMode) -> bool {
    !(s.plant.kind == PlantKind::FlexibleJoint && mode == DerivativeMode::CommandFiltered)
}

#[test]
fn analysis_matches_the_stated_radius_and_is_stable_where_the_scenario_says() {
    for s in order_n_scenarios() {
        let stated = stated_radii(&s.name);
        for mode in [DerivativeMode::Exact, DerivativeMode::CommandFiltered] {
            let sm = with_mode(&s, mode);
            for preset in Preset::ALL {
                let a = analyze_scenario(&sm, preset).expect("analysis runs");
                let want = stated[&(mode.name().to_string(), preset.name().to_string())];
                assert!(
                    (a.spectral_radius - want).abs() < 1e-4,
                    "{} {} {}: radius {} but the scenario states {want}",
                    s.name,
                    mode.name(),
                    preset.name(),
                    a.spectral_radius
                );
                assert_eq!(a.order, s.order());
                assert_eq!(a.derivatives, mode.name());
                assert_eq!(a.damping_scales.len(), s.order());
                if expected_stable(&s, mode) {
                    assert_eq!(a.verdict, "stable", "{} {} {}", s.name, mode.name(), preset);
                } else {
                    assert_eq!(a.verdict, "unstable");
                    assert!(a.spectral_radius > 3.0, "{}", a.spectral_radius);
                }
            }
        }
    }
}

struct Outcome {
    diverged: bool,
    rms: f64,
    /// Saturated instants after 1 s, outside the 0.1 s after each event.
    late_saturations: u64,
    saturation_fraction: f64,
}

fn run_one(s: &Scenario, preset: Preset) -> Outcome {
    let mut events: Vec<f64> = s
        .disturbances
        .voltage_pulses
        .iter()
        .map(|p| p.start_secs)
        .collect();
    events.extend(s.disturbances.mass_changes.iter().map(|m| m.time_secs));
    let mut late = 0u64;
    let m = run_with(s, preset, RunOptions::default(), |x| {
        let near_event = events.iter().any(|&e| x.t >= e && x.t < e + 0.1);
        if x.t >= 1.0 && x.saturated != 0.0 && !near_event {
            late += 1;
        }
    })
    .expect("runs");
    Outcome {
        diverged: m.diverged,
        rms: m.rms_error_rad.unwrap_or(f64::NAN),
        late_saturations: late,
        saturation_fraction: m.saturation_fraction.unwrap_or(f64::NAN),
    }
}

#[test]
fn every_preset_runs_in_both_modes_without_divergence_or_late_saturation() {
    let cases: Vec<(Scenario, Preset, DerivativeMode)> = order_n_scenarios()
        .into_iter()
        .flat_map(|s| {
            [DerivativeMode::Exact, DerivativeMode::CommandFiltered]
                .into_iter()
                .flat_map(move |mode| {
                    let s = with_mode(&s, mode);
                    Preset::ALL.into_iter().map(move |p| (s.clone(), p, mode))
                })
        })
        .collect();
    assert_eq!(cases.len(), 80);
    let failures: Vec<String> = cases
        .par_iter()
        .filter_map(|(s, preset, mode)| {
            let o = run_one(s, *preset);
            let what = format!("{} {} {}", s.name, mode.name(), preset.name());
            if expected_stable(s, *mode) {
                (o.diverged || o.late_saturations > 0 || !o.rms.is_finite()).then(|| {
                    format!(
                        "{what}: diverged {} rms {:.3e} saturated {} times after 1 s",
                        o.diverged, o.rms, o.late_saturations
                    )
                })
            } else {
                // the documented failure: a saturated limit cycle, or (at
                // q0 = pi/2, BC and BSC) a bounded oscillation that tracks
                // at least 3x worse than the exact mode (0.17 mrad RMS)
                (!(o.diverged || o.saturation_fraction > 0.1 || o.rms > 5e-4)).then(|| {
                    format!(
                        "{what}: the scenario says this loop is unstable, but it saturated \
                         on {:.3} of the samples only and tracked to {:.3e} rad RMS: \
                         update the scenario comments and the README",
                        o.saturation_fraction, o.rms
                    )
                })
            }
        })
        .collect();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn deadzone_compensation_beats_bsc_at_the_vertical_operating_point() {
    for name in ["motor-link-vertical", "flexible-joint-vertical"] {
        let s = Scenario::load(name).expect("shipped");
        let bsc = run_one(&s, Preset::Bsc).rms;
        for preset in [Preset::Bsdc, Preset::Bsdfc] {
            let rms = run_one(&s, preset).rms;
            assert!(
                rms * 2.0 < bsc,
                "{name}: {} RMS {rms:.3e} is not 2x better than BSC's {bsc:.3e}",
                preset.name()
            );
        }
    }
}
