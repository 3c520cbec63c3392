//! Persistence (feature `serde`): a controller serialised mid-run and
//! deserialised continues bit-identically to the one that was saved (the
//! paper's controller in f64 and f32, the order-3 law with command filters);
//! a damaged or invalid saved controller is refused with an error; the
//! configuration, snapshot and step output round-trip on their own; the
//! warm start with a fresh observer keeps what was learnt and nothing else;
//! configured initial FWNN weights are where a controller starts and
//! returns to on `reset`; a known feed-forward acceleration is cancelled by
//! the law.
#![cfg(feature = "serde")]

use bsmc_core::{
    BacksteppingSmc, ControllerConfig, Derivatives, Preset, Reference, ReferenceN, StepInput,
    StepOutput, StrictSmc,
};

#[path = "common/sine.rs"]
mod sine;
use sine::{reference, reference_f32, y};

#[path = "common/order_n.rs"]
mod order_n;

fn json<S: serde::Serialize>(x: &S) -> String {
    serde_json::to_string(x).unwrap()
}

#[test]
fn a_deserialised_controller_continues_bit_identically() {
    for preset in Preset::ALL {
        let cfg = ControllerConfig::<f64, 7>::paper_simulation(preset);
        let mut saved = BacksteppingSmc::new(cfg).unwrap();
        for k in 0..3000 {
            saved.step(y(k), reference(k));
        }
        let text = json(&saved);
        let mut restored: BacksteppingSmc<f64, 7> = serde_json::from_str(&text).unwrap();
        assert_eq!(restored.config(), saved.config(), "{preset}");
        assert_eq!(restored.snapshot(), saved.snapshot(), "{preset}");
        for k in 3000..5000 {
            assert_eq!(
                saved.step(y(k), reference(k)),
                restored.step(y(k), reference(k)),
                "{preset} step {k}"
            );
        }
        // and the text is a faithful image: saving the restored one gives it again
        assert_eq!(json(&restored), json(&saved));
    }
}

#[test]
fn f32_and_order_n_controllers_round_trip() {
    let cfg = ControllerConfig::<f32, 7>::paper_simulation(Preset::Bsdfc);
    let r = reference_f32;
    let mut a = BacksteppingSmc::new(cfg).unwrap();
    for k in 0..2000 {
        a.step(y(k) as f32, r(k));
    }
    let mut b: BacksteppingSmc<f32, 7> = serde_json::from_str(&json(&a)).unwrap();
    for k in 2000..2500 {
        assert_eq!(a.step(y(k) as f32, r(k)), b.step(y(k) as f32, r(k)));
    }

    // order 3 with command filters: filter and compensation states are carried
    let strict = order_n::motor_link_like::<f64>(Derivatives::CommandFiltered {
        omega_n: 0.5 / order_n::DT,
        zeta: 1.0,
    });
    let rn = |k: usize| {
        let t = k as f64 * order_n::DT;
        let w = 2.0;
        ReferenceN {
            y_d: 0.05 * (w * t).sin(),
            derivatives: [
                0.05 * w * (w * t).cos(),
                -0.05 * w * w * (w * t).sin(),
                -0.05 * w * w * w * (w * t).cos(),
            ],
        }
    };
    let meas = |k: usize| rn(k.saturating_sub(3)).y_d;
    let mut s1 = StrictSmc::new(strict).unwrap();
    for k in 0..1500 {
        s1.step(meas(k), rn(k));
    }
    let mut s2: StrictSmc<f64, 3, 7> = serde_json::from_str(&json(&s1)).unwrap();
    assert!(s2.state().filters_set);
    for k in 1500..2500 {
        assert_eq!(s1.step(meas(k), rn(k)), s2.step(meas(k), rn(k)), "step {k}");
    }
}

#[test]
fn a_damaged_or_invalid_saved_controller_is_refused() {
    let cfg = ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc);
    let mut ctl = BacksteppingSmc::new(cfg).unwrap();
    for k in 0..500 {
        ctl.step(y(k), reference(k));
    }
    let mut value: serde_json::Value = serde_json::to_value(&ctl).unwrap();
    // an invalid configuration: the error is the validation's
    value["config"]["dt_secs"] = serde_json::json!(-1.0);
    let err = serde_json::from_value::<BacksteppingSmc<f64, 7>>(value.clone())
        .unwrap_err()
        .to_string();
    assert!(err.contains("dt_secs"), "{err}");
    value["config"]["dt_secs"] = serde_json::json!(0.002);
    // an array of the wrong length
    value["snapshot"]["last_w"] = serde_json::json!([0.0, 0.0, 0.0]);
    let err = serde_json::from_value::<BacksteppingSmc<f64, 7>>(value.clone())
        .unwrap_err()
        .to_string();
    assert!(err.contains("array of 2 elements"), "{err}");
    value["snapshot"]["last_w"] = serde_json::json!([0.0, 0.0]);
    // a deadzone estimate outside its bounds is projected back, as by set_state
    value["snapshot"]["state"]["deadzone"]["mr"] = serde_json::json!(9.0);
    let back: BacksteppingSmc<f64, 7> = serde_json::from_value(value).unwrap();
    assert_eq!(
        back.state().deadzone.mr,
        cfg.deadzone.bounds.mr.1,
        "projected onto the upper bound"
    );
}

#[test]
fn the_parts_round_trip_on_their_own() {
    let cfg = ControllerConfig::<f64, 7>::paper_experiment(Preset::Bsdc);
    let back: ControllerConfig<f64, 7> = serde_json::from_str(&json(&cfg)).unwrap();
    assert_eq!(back, cfg);
    let mut ctl = BacksteppingSmc::new(cfg).unwrap();
    let out = ctl.step(y(0), reference(0));
    let back: StepOutput<f64> = serde_json::from_str(&json(&out)).unwrap();
    assert_eq!(back, out);
    let est = ctl.estimates();
    assert_eq!(
        serde_json::from_str::<bsmc_core::Estimates<f64>>(&json(&est)).unwrap(),
        est
    );
    let snap = ctl.snapshot();
    assert_eq!(
        serde_json::from_str::<bsmc_core::ControllerSnapshot<f64, 7>>(&json(&snap)).unwrap(),
        snap
    );
}

#[test]
fn a_warm_start_keeps_what_was_learnt_and_starts_a_fresh_observer() {
    let cfg = ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc);
    let mut old = BacksteppingSmc::new(cfg).unwrap();
    for k in 0..4000 {
        old.step(y(k), reference(k));
    }
    let learned = *old.state();
    assert!(learned.theta[1].norm() > 0.0, "the run learnt something");
    let mut warm = BacksteppingSmc::new(cfg).unwrap();
    warm.warm_start(&learned).unwrap();
    let st = warm.state();
    assert_eq!(st.theta, learned.theta);
    assert_eq!(st.deadzone, learned.deadzone);
    assert_eq!(st.friction[1].sigma0, learned.friction[1].sigma0);
    assert_eq!(st.friction[1].alpha, learned.friction[1].alpha);
    // what described the motion at the time of saving starts afresh
    assert!(!st.initialized);
    assert_eq!(st.friction[1].z, 0.0);
    assert_eq!(st.theta_rate[1].norm(), 0.0);
    assert_eq!(st.last_voltage, 0.0);
    // the link has moved while the controller was off: the first step syncs to it
    let out = warm.step(0.3, Reference::constant(0.3));
    assert!(out.voltage.is_finite());
    assert!((warm.state().x_hat[0] - 0.3).abs() < 1e-12);
}

#[test]
fn configured_initial_weights_are_the_start_and_the_reset() {
    let mut cfg = ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc);
    let mut learnt = BacksteppingSmc::new(cfg).unwrap();
    for k in 0..3000 {
        learnt.step(y(k), reference(k));
    }
    cfg.fwnn2.initial = learnt.state().theta[1];
    let mut ctl = BacksteppingSmc::new(cfg).unwrap();
    assert_eq!(ctl.state().theta[1], cfg.fwnn2.initial);
    ctl.step(y(0), reference(0));
    ctl.reset();
    assert_eq!(ctl.state().theta[1], cfg.fwnn2.initial);
    // outside the projection ball: refused, naming the field
    cfg.fwnn2.initial.phi[0] = 1e3;
    let err = BacksteppingSmc::new(cfg).unwrap_err().to_string();
    assert!(err.contains("fwnn2.initial"), "{err}");
    cfg.fwnn2.initial.phi[0] = f64::NAN;
    assert!(BacksteppingSmc::new(cfg).is_err());
}

#[test]
fn a_known_feed_forward_is_cancelled_by_the_law() {
    let cfg = ControllerConfig::<f64, 7>::paper_simulation(Preset::Bc);
    let b_u = cfg.nominal.b_u_hat;
    let (mut plain, mut ff) = (
        BacksteppingSmc::new(cfg).unwrap(),
        BacksteppingSmc::new(cfg).unwrap(),
    );
    // zero known acceleration is the plain step, to the bit
    for k in 0..200 {
        assert_eq!(
            plain.step(y(k), reference(k)),
            ff.step_with(y(k), reference(k), StepInput::known(0.0))
        );
    }
    // a known acceleration `a` on the first step: the command carries -a / b_u more
    let (mut p, mut f) = (
        BacksteppingSmc::new(cfg).unwrap(),
        BacksteppingSmc::new(cfg).unwrap(),
    );
    let a = 3.0;
    let vp = p.step(y(0), reference(0));
    let vf = f.step_with(y(0), reference(0), StepInput::known(a));
    assert!(
        (vf.v_desired - vp.v_desired + a / b_u).abs() < 1e-12,
        "{} vs {}",
        vf.v_desired,
        vp.v_desired
    );
    // and the observer predicted with it: x2_hat differs by T a
    let dx2 = f.state().x_hat[1] - p.state().x_hat[1];
    let expected = cfg.dt_secs * (b_u * (vf.voltage - vp.voltage) + a);
    assert!((dx2 - expected).abs() < 1e-12, "{dx2} vs {expected}");
    // a non-finite one is rejected like a non-finite measurement
    let out = f.step_with(y(1), reference(1), StepInput::known(f64::NAN));
    assert!(out.faults.non_finite_input);
}

#[test]
fn weights_on_the_projection_ball_survive_a_round_trip_to_the_bit() {
    // a small ball: the FWNN weights run onto its surface and stay there
    let mut cfg = ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc);
    cfg.fwnn2.radius = 0.005;
    let mut saved = BacksteppingSmc::new(cfg).unwrap();
    for k in 0..3000 {
        saved.step(y(k), reference(k));
    }
    let norm = saved.state().theta[1].norm();
    assert!((norm - 0.005).abs() < 1e-12, "on the ball: {norm}");
    let mut restored: BacksteppingSmc<f64, 7> = serde_json::from_str(&json(&saved)).unwrap();
    assert_eq!(restored.snapshot(), saved.snapshot());
    let mut flat = vec![0.0; BacksteppingSmc::<f64, 7>::EXPORT_LEN];
    saved.export(&mut flat).unwrap();
    let mut imported = BacksteppingSmc::new(cfg).unwrap();
    imported.import(&flat).unwrap();
    // and weights learnt on the ball are accepted as initial weights
    cfg.fwnn2.initial = saved.state().theta[1];
    assert!(BacksteppingSmc::new(cfg).is_ok());
    for k in 3000..4000 {
        let a = saved.step(y(k), reference(k));
        assert_eq!(a, restored.step(y(k), reference(k)), "step {k}");
        assert_eq!(a, imported.step(y(k), reference(k)), "step {k}");
    }
}

#[test]
fn restoring_does_not_project_weights_the_law_left_on_the_ball() {
    // `project` scales by radius / norm, which may leave the norm a few ulp
    // above the radius; a second projection would change the last bits.
    // Find such weights (deterministically) and restore a state holding them.
    let cfg = ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc);
    let radius = cfg.fwnn2.radius;
    let mut seed = 0x2545_f491_4f6c_dd1d_u64;
    let mut next = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut found = 0;
    for _ in 0..2000 {
        let mut w = bsmc_core::FwnnWeights::<f64, 2, 7>::zeros();
        w.phi
            .iter_mut()
            .chain(w.wf.iter_mut())
            .for_each(|x| *x = 1e3 * next());
        w.project(radius);
        if w.norm() <= radius {
            continue;
        }
        found += 1;
        assert!(w.within(radius));
        let mut twice = w;
        twice.project(radius);
        let mut ctl = BacksteppingSmc::new(cfg).unwrap();
        let mut snap = ctl.snapshot();
        snap.state.theta[1] = w;
        ctl.restore(&snap).unwrap();
        assert_eq!(ctl.state().theta[1], w, "restored to the bit");
        if twice != w {
            // the case the guard exists for: projecting again changes bits
            assert_ne!(ctl.state().theta[1], twice);
        }
    }
    assert!(found > 0, "no weights with a rounded-up norm among 2000");
}
