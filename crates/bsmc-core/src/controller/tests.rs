//! Unit tests of the law: the damping rule, the partials of the virtual
//! control against finite differences, the channel-1 term of Omega2, the
//! gates after a resync, validation, fault handling.

#![allow(clippy::unwrap_used, clippy::indexing_slicing)]
use super::*;
use crate::*;

#[test]
fn presets_round_trip_names() {
    for p in Preset::ALL {
        assert_eq!(p.name().parse::<Preset>().unwrap(), p);
    }
    assert!("bsdfx".parse::<Preset>().is_err());
}

#[test]
fn damping_rule_matches_model_md() {
    let sim = ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc);
    let exp = ControllerConfig::<f64, 7>::paper_experiment(Preset::Bsdfc);
    assert!(
        (sim.damping_scale() - 0.373).abs() < 0.005,
        "{}",
        sim.damping_scale()
    );
    assert!(
        (exp.damping_scale() - 0.042).abs() < 0.003,
        "{}",
        exp.damping_scale()
    );
    assert!((sim.phi() - 0.002).abs() < 1e-12);
}

#[test]
fn default_damping_scale_is_one_value_per_gain_set() {
    type Cfg = ControllerConfig<f64, 7>;
    for (name, make, rule) in [
        (
            "simulation",
            Cfg::paper_simulation as fn(Preset) -> Cfg,
            0.373,
        ),
        (
            "experiment",
            Cfg::paper_experiment as fn(Preset) -> Cfg,
            0.042,
        ),
    ] {
        let reference = make(Preset::Bsdfc);
        // section 8 rule with the sliding-mode fast gains, by hand
        let g = &reference.gains;
        let cb = g.c1 + 0.5 + g.rho1 * g.rho1 / g.kappa1;
        let fast = g.big_k1 + g.rho2 * g.rho2 / g.kappa2 + 1.0 / (4.0 * 0.002) + g.gamma1;
        let by_hand = ((0.8 / 0.002 - fast) / (cb * cb)).clamp(0.0, 1.0);
        assert!((by_hand - rule).abs() < 0.003, "{name}: {by_hand}");
        for p in Preset::ALL {
            let cfg = make(p);
            assert_eq!(cfg.damping_scale, DampingScale::Rule, "{name}/{p}");
            let ctl = BacksteppingSmc::new(cfg).unwrap();
            assert!(
                (ctl.damping_scale() - by_hand).abs() <= 1e-12,
                "{name}/{p}: d2 {} vs {by_hand}",
                ctl.damping_scale()
            );
        }
        // the per-preset rule stays reachable and differs without sliding mode
        let mut bc = make(Preset::Bc);
        bc.damping_scale = DampingScale::PerPresetRule;
        assert!(
            bc.damping_scale() > by_hand,
            "{name}: {}",
            bc.damping_scale()
        );
    }
}

#[test]
fn gates_stay_shut_right_after_a_resync() {
    // Re-homed encoder: measurement and reference jump by 0.3 rad; after
    // `max_rejections` rejected samples the observer resyncs (x1_hat = y,
    // so |y - x1_hat| = 0). Neither the friction nor the deadzone laws may
    // adapt on that sample or the ones right after it.
    let run = |settle: u32| {
        let mut cfg = ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc);
        cfg.gate_settle_samples = settle;
        let mut ctl = BacksteppingSmc::new(cfg).unwrap();
        let at = |k: usize, offset: f64| {
            let t = k as f64 * 0.002;
            let y = offset + 2e-4 * (3.0 * t).sin();
            let r = Reference {
                y_d: offset + 2e-4 * (3.0 * t).sin() + 1e-4,
                y_d_dot: 6e-4 * (3.0 * t).cos(),
                y_d_ddot: -1.8e-3 * (3.0 * t).sin(),
            };
            (y, r)
        };
        let mut k = 0;
        for _ in 0..300 {
            let (y, r) = at(k, 0.0);
            assert!(!ctl.step(y, r).faults.any());
            k += 1;
        }
        let mut resync_at = None;
        let mut changes = Vec::new();
        for _ in 0..40 {
            let (y, r) = at(k, 0.3);
            let before = *ctl.state();
            let out = ctl.step(y, r);
            assert!(!out.faults.saturated);
            if out.faults.observer_resync {
                resync_at = Some(changes.len());
            }
            let after = ctl.state();
            let f = |e: &FrictionEstimate<f64>| (e.sigma0, e.sigma3, e.sigma4, e.alpha);
            changes.push((
                f(&before.friction[1]) != f(&after.friction[1]),
                before.deadzone != after.deadzone,
            ));
            k += 1;
        }
        let i = resync_at.unwrap();
        (changes, i)
    };
    let (changes, i) = run(10);
    assert_eq!(i, 25);
    // the resync sample and the next nine: both gates shut
    for (j, c) in changes[i..i + 10].iter().enumerate() {
        assert_eq!(*c, (false, false), "sample {j} after the resync");
    }
    // without the wait the gates open on the resync's say-so (the test can fail)
    let (changes, i) = run(0);
    assert!(changes[i].0 && changes[i].1, "{:?}", changes[i]);
    assert!(changes[i + 1].0 && changes[i + 1].1, "{:?}", changes[i + 1]);
}

#[test]
fn all_eight_switch_combinations_step() {
    for bits in 0..8u8 {
        let mut cfg = ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc);
        cfg.switches = Switches {
            sliding_mode: bits & 1 != 0,
            deadzone_compensation: bits & 2 != 0,
            friction_compensation: bits & 4 != 0,
        };
        let mut ctl = BacksteppingSmc::new(cfg).unwrap();
        for k in 0..100 {
            let t = k as f64 * 0.002;
            let out = ctl.step(
                1e-3 * t.sin(),
                Reference {
                    y_d: 0.005 * (1.2566 * t).sin(),
                    y_d_dot: 0.0,
                    y_d_ddot: 0.0,
                },
            );
            assert!(out.voltage.is_finite() && out.voltage.abs() <= 24.0);
            let sum = out.terms.backstepping
                + out.terms.sliding_mode
                + out.terms.fwnn
                + out.terms.friction
                + out.terms.deadzone;
            assert!(
                (sum - out.v_unsaturated).abs() <= 1e-9 * (1.0 + sum.abs()),
                "terms add up"
            );
            if !cfg.switches.sliding_mode {
                assert_eq!(out.terms.sliding_mode, 0.0);
                assert_eq!(out.s, out.w2);
            }
        }
    }
}

#[test]
fn validate_names_fields() {
    let base = ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc);
    let mut c = base;
    c.dt_secs = 0.0;
    assert_eq!(BacksteppingSmc::new(c).unwrap_err().field(), "dt_secs");
    let mut c = base;
    c.gains.c1 = -1.0;
    assert_eq!(
        BacksteppingSmc::new(c).unwrap_err(),
        ConfigError::NotPositive { field: "gains.c1" }
    );
    let mut c = base;
    c.gains.big_k2 = f64::NAN;
    assert_eq!(
        BacksteppingSmc::new(c).unwrap_err(),
        ConfigError::NonFinite {
            field: "gains.big_k2"
        }
    );
    let mut c = base;
    c.observer.k2 = -5.0;
    assert_eq!(
        BacksteppingSmc::new(c).unwrap_err(),
        ConfigError::ObserverNotHurwitz
    );
    let mut c = base;
    c.observer.k1 = 5000.0;
    assert_eq!(
        BacksteppingSmc::new(c).unwrap_err(),
        ConfigError::ObserverUnstableAtSamplePeriod
    );
    let mut c = base;
    c.deadzone.bounds.mr = (1.5, 0.5);
    assert_eq!(
        BacksteppingSmc::new(c).unwrap_err(),
        ConfigError::InvertedBounds {
            field: "deadzone.bounds.mr"
        }
    );
    let mut c = base;
    c.friction.rates.eta_0 = -1.0;
    assert_eq!(
        BacksteppingSmc::new(c).unwrap_err(),
        ConfigError::Negative {
            field: "friction.rates.eta_0"
        }
    );
    let mut c = base;
    c.deadzone.initial.dmr = 2.0;
    assert_eq!(
        BacksteppingSmc::new(c).unwrap_err(),
        ConfigError::OutsideBounds {
            field: "deadzone.initial.dmr"
        }
    );
    let mut c = base;
    c.fwnn2.network.rules[3][1].dilation = 0.0;
    assert_eq!(
        BacksteppingSmc::new(c).unwrap_err().field(),
        "fwnn2.network"
    );
    let mut c = base;
    c.fwnn2.network.rules[2][0].dilation = -0.5;
    assert_eq!(
        BacksteppingSmc::new(c).unwrap_err(),
        ConfigError::NotPositive {
            field: "fwnn2.network"
        }
    );
    let mut c = base;
    c.fwnn1.radius = 0.0;
    assert_eq!(BacksteppingSmc::new(c).unwrap_err().field(), "fwnn1.radius");
    let mut c = base;
    c.fwnn2.radius = -1.0;
    assert_eq!(BacksteppingSmc::new(c).unwrap_err().field(), "fwnn2.radius");
    let mut c = base;
    c.fwnn1.rate = -1.0;
    assert_eq!(BacksteppingSmc::new(c).unwrap_err().field(), "fwnn1.rate");
    let mut c = base;
    c.deadzone.gate_rad = Some(-1e-3);
    assert_eq!(
        BacksteppingSmc::new(c).unwrap_err().field(),
        "deadzone.gate_rad"
    );
    let mut c = base;
    c.v_max_volts = f64::INFINITY;
    assert_eq!(BacksteppingSmc::new(c).unwrap_err().field(), "v_max_volts");
}

#[test]
fn non_finite_input_leaves_state_unchanged_and_holds() {
    let mut ctl =
        BacksteppingSmc::new(ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc)).unwrap();
    let r = Reference {
        y_d: 0.001,
        y_d_dot: 0.0,
        y_d_ddot: 0.0,
    };
    let first = ctl.step(0.0, r);
    let before = *ctl.state();
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let out = ctl.step(bad, r);
        assert!(out.faults.non_finite_input);
        assert_eq!(out.voltage, first.voltage, "holds the last voltage");
        assert_eq!(*ctl.state(), before);
        let out = ctl.step(0.0, Reference { y_d: bad, ..r });
        assert!(out.faults.non_finite_input);
        assert_eq!(*ctl.state(), before);
    }
    let out = ctl.step(1e300, r);
    assert!(out.voltage.is_finite() && out.voltage.abs() <= 24.0);
    let mut ctl2 =
        BacksteppingSmc::new(ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc)).unwrap();
    ctl2.step(0.0, r);
    // resumes: the next good step is the one an undisturbed controller takes
    let mut clean =
        BacksteppingSmc::new(ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc)).unwrap();
    clean.step(0.0, r);
    ctl2.step(f64::NAN, r);
    assert_eq!(ctl2.step(1e-4, r), clean.step(1e-4, r));
}

#[test]
fn reset_restores_initial_state() {
    let cfg = ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc);
    let mut ctl = BacksteppingSmc::new(cfg).unwrap();
    let fresh = *ctl.state();
    for k in 0..50 {
        ctl.step(1e-4 * k as f64, Reference::default());
    }
    assert_ne!(*ctl.state(), fresh);
    ctl.reset();
    assert_eq!(*ctl.state(), fresh);
}

#[test]
fn innovation_gate_rejects_spikes_and_resyncs_after_a_real_jump() {
    let cfg = ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc);
    let mut ctl = BacksteppingSmc::new(cfg).unwrap();
    let r = Reference::constant(0.0);
    for _ in 0..10 {
        ctl.step(0.0, r);
    }
    let before = *ctl.state();
    let held = ctl.state().last_voltage;
    // a single spike is rejected, nothing changes, the voltage is held
    let out = ctl.step(0.5, r);
    assert!(out.faults.measurement_rejected && out.faults.rejected());
    assert_eq!(out.voltage, held);
    assert_eq!(*ctl.state(), before);
    // normal samples resume as if the spike never happened
    let mut twin = BacksteppingSmc::new(cfg).unwrap();
    for _ in 0..10 {
        twin.step(0.0, r);
    }
    assert_eq!(ctl.step(1e-5, r), twin.step(1e-5, r));
    // a persistent jump: 25 rejections, then the observer follows it
    let mut flags = Vec::new();
    for _ in 0..30 {
        flags.push(ctl.step(0.5, r).faults);
    }
    assert!(flags[..25].iter().all(|f| f.measurement_rejected));
    assert!(flags[25].observer_resync && !flags[25].rejected());
    assert!(flags[26..].iter().all(|f| !f.rejected()));
    assert!((ctl.estimates().x1_hat - 0.5).abs() < 0.05);
    // disabled gate: nothing is rejected
    let mut c2 = cfg;
    c2.gate = MeasurementGate::disabled();
    let mut open = BacksteppingSmc::new(c2).unwrap();
    open.step(0.0, r);
    assert!(!open.step(0.5, r).faults.rejected());
}
