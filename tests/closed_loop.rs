//! Closed-loop behaviour of the simulated link: every shipped scenario runs
//! with every preset without diverging; the tracking tables match their
//! fixture; deadzone compensation tracks clearly better at the vertical
//! point; the printed deadzone laws do worse than the corrected ones and the
//! gated laws converge on the horizontal link; runs are bit-identical across
//! repeats and threads.
//!
//! The five-preset tracking tables of `paper-sim` and `paper-sim-vertical`
//! are a fixture, `tests/fixtures/tracking.json`; a change in any number is
//! a visible diff. It was blessed from the hand-written `n = 2` law and
//! holds bit for bit through the order-`n` implementation (`StrictSmc` at
//! `N = 2`, exact mode), which evaluates `Omega_2` in the same operations
//! and order. Regenerate it after an intended change with
//!
//! ```sh
//! BSMC_BLESS=1 cargo test --release --test closed_loop
//! ```

use bsmc::load_scenario;
use bsmc_core::Preset;
use bsmc_sim::{run, Metrics, RunOptions, Scenario};
use rayon::prelude::*;

fn metrics(scenario: &Scenario, p: Preset) -> Metrics {
    run(scenario, p, RunOptions::default()).unwrap().metrics
}

#[test]
fn every_shipped_scenario_and_preset_runs_without_divergence() {
    let cases: Vec<(&str, Preset)> = Scenario::shipped_names()
        .flat_map(|s| Preset::ALL.into_iter().map(move |p| (s, p)))
        .collect();
    let bad: Vec<String> = cases
        .par_iter()
        .filter_map(|(s, p)| {
            let m = metrics(&Scenario::load(s).unwrap(), *p);
            (m.diverged || m.fault_steps > 0 || !m.rms_error_rad.is_some_and(f64::is_finite))
                .then(|| format!("{s}/{p}: diverged {} faults {}", m.diverged, m.fault_steps))
        })
        .collect();
    assert!(bad.is_empty(), "{bad:?}");
}

#[test]
fn tracking_tables_match_fixture() {
    let mut rows = Vec::new();
    for s in ["paper-sim", "paper-sim-vertical"] {
        let scenario = Scenario::load(s).unwrap();
        for p in Preset::ALL {
            let m = metrics(&scenario, p);
            rows.push(serde_json::json!({
                "scenario": s,
                "preset": p.name(),
                "rms_error_rad": m.rms_error_rad.unwrap(),
                "max_error_rad": m.max_error_rad.unwrap(),
                "voltage_chatter_volts": m.voltage_chatter_volts.unwrap(),
                "diverged": m.diverged,
            }));
        }
    }
    let text = serde_json::to_string_pretty(&rows).unwrap() + "\n";
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/tracking.json");
    if std::env::var_os("BSMC_BLESS").is_some() {
        std::fs::write(path, &text).unwrap();
        return;
    }
    let expected = std::fs::read_to_string(path).expect("fixture missing: run with BSMC_BLESS=1");
    assert!(
        expected == text,
        "tracking table changed; if intended, regenerate with `BSMC_BLESS=1 cargo test --release --test closed_loop`\n--- expected\n{expected}\n--- got\n{text}"
    );
}

#[test]
fn deadzone_compensation_tracks_clearly_better_at_the_vertical_point() {
    for s in ["paper-sim-vertical", "paper-experiment-vertical"] {
        let scenario = Scenario::load(s).unwrap();
        let bsc = metrics(&scenario, Preset::Bsc).rms_error_rad.unwrap();
        for p in [Preset::Bsdc, Preset::Bdfc, Preset::Bsdfc] {
            let e = metrics(&scenario, p).rms_error_rad.unwrap();
            assert!(e < bsc / 3.0, "{s}: {p} rms {e:e} vs BSC {bsc:e}");
        }
    }
}

#[test]
fn printed_deadzone_laws_do_worse_than_corrected() {
    let offsets = [
        "initial.mr_offset=0.2",
        "initial.ml_offset=0.2",
        "initial.dmr_offset=0.1",
        "initial.dml_offset=-0.1",
    ];
    for s in ["paper-sim-vertical", "paper-experiment-vertical"] {
        for p in [Preset::Bsdc, Preset::Bsdfc] {
            let rms = |law: &str| {
                let mut sets: Vec<String> = offsets.iter().map(|o| o.to_string()).collect();
                sets.push(format!("controller.deadzone_law={law}"));
                metrics(&load_scenario(s, &sets).unwrap(), p)
                    .rms_error_rad
                    .unwrap()
            };
            let (c, pr) = (rms("corrected"), rms("printed"));
            assert!(pr > c, "{s}/{p}: printed {pr:e} vs corrected {c:e}");
        }
    }
}

#[test]
fn runs_are_bit_identical_across_repeats_and_threads() {
    let s = Scenario::load("paper-sim-disturbed").unwrap();
    let one = run(
        &s,
        Preset::Bsdfc,
        RunOptions {
            t_end: None,
            record: true,
        },
    )
    .unwrap();
    let many: Vec<_> = (0..4)
        .into_par_iter()
        .map(|_| {
            run(
                &s,
                Preset::Bsdfc,
                RunOptions {
                    t_end: None,
                    record: true,
                },
            )
            .unwrap()
        })
        .collect();
    for r in &many {
        assert_eq!(r, &one);
        let (a, b) = (
            r.recording.as_ref().unwrap(),
            one.recording.as_ref().unwrap(),
        );
        assert!(a
            .voltage
            .iter()
            .zip(&b.voltage)
            .all(|(x, y)| x.to_bits() == y.to_bits()));
    }
}

/// Final `(mr, dmr)` and the `D(V) - V_d` RMS over the metrics window
/// [2 s, 20 s] of a 20 s run.
fn deadzone_outcome(scenario: &Scenario, p: Preset) -> (f64, f64, f64) {
    let mut last = None;
    let m = bsmc_sim::run_with(scenario, p, RunOptions::default(), |x| last = Some(*x)).unwrap();
    let x = last.unwrap();
    assert_eq!(scenario.metrics_start_secs, 2.0);
    assert_eq!(scenario.duration_secs, 20.0);
    (x.mr, x.dmr, m.deadzone_error_rms_volts.unwrap())
}

#[test]
fn gated_deadzone_laws_converge_on_the_horizontal_link() {
    // On the horizontal link the drive sits near +10 V, on the right branch
    // of the deadzone: mr and dmr are the excited estimates. Gravity drops
    // the link at start-up before the observer converges; ungated, the
    // deadzone laws take that load and never recover (MODEL.md section 8).
    let gated = Scenario::load("paper-sim").unwrap();
    let ungated = load_scenario("paper-sim", &["controller.deadzone_gate_rad=off".into()]).unwrap();
    let truth = gated.link_params().deadzone.as_estimate();
    for p in [Preset::Bsdc, Preset::Bdfc, Preset::Bsdfc] {
        let (mr, dmr, dz_rms) = deadzone_outcome(&gated, p);
        assert!(
            (mr - truth.mr).abs() <= 0.03 * truth.mr,
            "{p}: mr {mr} vs {}",
            truth.mr
        );
        assert!(
            (dmr - truth.dmr).abs() <= 0.05,
            "{p}: dmr {dmr} vs {}",
            truth.dmr
        );
        assert!(dz_rms < 0.5, "{p}: D(V) - V_d RMS {dz_rms} V");
        // the same run without the gate drifts (so this test can fail)
        let (mr_u, dmr_u, dz_u) = deadzone_outcome(&ungated, p);
        eprintln!(
            "{p}: gated mr {mr:.4} dmr {dmr:.4} rms {dz_rms:.3} V; ungated mr {mr_u:.4} dmr {dmr_u:.4} rms {dz_u:.3} V"
        );
        assert!(
            (mr_u - truth.mr).abs() > 0.03 * truth.mr && dz_u > 0.5,
            "{p}: ungated mr {mr_u} dmr {dmr_u} D(V) - V_d RMS {dz_u}"
        );
    }
}

#[test]
fn a_nominal_model_20_percent_off_still_tracks() {
    // [nominal] changes what the controller believes, not the plant
    let exact = Scenario::load("paper-sim").unwrap();
    let text = "name = \"off\"\n[nominal]\nm = 4.308\nk_t = 0.01456\nsigma0 = 2760.0\nsigma2 = 1.84\nF_c = 0.0648\nd_r = 0.36\n";
    let off = Scenario::from_toml(text, "off.toml").unwrap();
    assert_eq!(
        off.link_params(),
        exact.link_params(),
        "the plant is the paper's"
    );
    let (c_exact, c_off) = (
        exact.controller_config(Preset::Bsdfc).unwrap(),
        off.controller_config(Preset::Bsdfc).unwrap(),
    );
    // b_u = K_u / J: torque constant 20 % low, mass 20 % high
    assert!(c_off.nominal.b_u_hat < 0.75 * c_exact.nominal.b_u_hat);
    assert!((c_off.deadzone.initial.dmr - 0.36).abs() < 1e-12);
    for p in Preset::ALL {
        let m = metrics(&off, p);
        let e = metrics(&exact, p);
        eprintln!(
            "{p}: rms {:.4} mrad with the model 20 % off, {:.4} exact",
            m.rms_error_rad.unwrap() * 1e3,
            e.rms_error_rad.unwrap() * 1e3
        );
        assert!(!m.diverged && m.fault_steps == 0, "{p}: {m:?}");
        assert!(
            m.rms_error_rad.unwrap() < 1e-3,
            "{p}: {:e}",
            m.rms_error_rad.unwrap()
        );
    }
}

#[test]
fn every_reference_kind_runs_and_tracks() {
    // step, ramp, chirp and minimum-jerk move on the horizontal link, every
    // preset: no divergence, no fault, and the error after the transient
    // small against the motion (their derivatives are checked against finite
    // differences in bsmc-sim's unit tests)
    for (kind, extra, bound_rad) in [
        ("step", "amplitude_rad = 0.05\n", 5e-3),
        ("ramp", "rate_rad_s = 0.02\n", 1e-3),
        (
            "chirp",
            "end_frequency_rad_s = 10.0\nsweep_secs = 4.0\n",
            5e-3,
        ),
        ("min-jerk", "amplitude_rad = -0.2\nmove_secs = 1.5\n", 5e-3),
    ] {
        let text = format!(
            "name = \"{kind}\"\nduration_secs = 6.0\n[reference]\nkind = \"{kind}\"\nstart_secs = 1.0\n{extra}"
        );
        let s = Scenario::from_toml(&text, "ref.toml").unwrap();
        for p in Preset::ALL {
            let m = metrics(&s, p);
            assert!(!m.diverged && m.fault_steps == 0, "{kind}/{p}: {m:?}");
            assert!(
                m.max_error_rad.unwrap() < bound_rad,
                "{kind}/{p}: max error {:e} rad",
                m.max_error_rad.unwrap()
            );
        }
    }
    // a trajectory from a CSV file (scenarios/csv-trajectory.toml: a
    // pick-and-place cycle of 0.15 and 0.25 rad moves, values only, so a
    // spline gives the derivatives): every preset tracks it, and the
    // resolved scenario written as TOML reads back equal, samples included
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/csv-trajectory.toml");
    let s = Scenario::load(path).unwrap();
    let back = Scenario::from_toml(&s.to_toml().unwrap(), "show").unwrap();
    assert_eq!(back, s);
    let peak = (0..5000)
        .map(|k| (s.reference_at(k as f64 * 0.002).y_d - s.q0_rad).abs())
        .fold(0.0, f64::max);
    assert!(
        (peak - 0.15).abs() < 1e-6,
        "the file's largest excursion: {peak}"
    );
    for p in Preset::ALL {
        let m = metrics(&s, p);
        assert!(!m.diverged && m.fault_steps == 0, "csv/{p}: {m:?}");
        assert!(
            m.max_error_rad.unwrap() < 1e-2 && m.rms_error_rad.unwrap() < 2e-3,
            "csv/{p}: max {:e}, rms {:e} rad",
            m.max_error_rad.unwrap(),
            m.rms_error_rad.unwrap()
        );
    }
}
