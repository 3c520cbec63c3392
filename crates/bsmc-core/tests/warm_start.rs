//! Warm start: a controller's estimator state exported as a flat array and
//! imported into a fresh controller of the same configuration continues
//! bit-identically to the one that was saved (f64 and f32, order 2 and the
//! order-n law); wrong lengths and non-finite values are refused, leaving
//! the controller as it was.

use bsmc_core::{BacksteppingSmc, ControllerConfig, Preset, ReferenceN, StepInput, StrictSmc};

#[path = "common/sine.rs"]
mod sine;
use sine::{reference, reference_f32, y};

#[test]
fn an_imported_state_continues_bit_identically() {
    for preset in Preset::ALL {
        let cfg = ControllerConfig::<f64, 7>::paper_simulation(preset);
        let mut saved = BacksteppingSmc::new(cfg).unwrap();
        for k in 0..3000 {
            saved.step(y(k), reference(k));
        }
        let mut flat = vec![0.0; BacksteppingSmc::<f64, 7>::EXPORT_LEN];
        assert_eq!(saved.export(&mut flat).unwrap(), flat.len());
        let mut restored = BacksteppingSmc::new(cfg).unwrap();
        restored.import(&flat).unwrap();
        assert_eq!(restored.state(), saved.state(), "{preset}");
        for k in 3000..5000 {
            let a = saved.step(y(k), reference(k));
            let b = restored.step(y(k), reference(k));
            assert_eq!(a, b, "{preset} step {k}");
        }
        assert_eq!(restored.state(), saved.state());
        // a fresh controller does not: the warm start is what carries it
        let mut cold = BacksteppingSmc::new(cfg).unwrap();
        assert_ne!(
            cold.step(y(5000), reference(5000)),
            saved.step(y(5000), reference(5000))
        );
    }
}

#[test]
fn f32_and_order_n_states_round_trip() {
    let cfg = ControllerConfig::<f32, 7>::paper_simulation(Preset::Bsdfc);
    let mut a = BacksteppingSmc::new(cfg).unwrap();
    let r = reference_f32;
    for k in 0..2000 {
        a.step(y(k) as f32, r(k));
    }
    let mut flat = [0.0f32; BacksteppingSmc::<f32, 7>::EXPORT_LEN];
    a.export(&mut flat).unwrap();
    let mut b = BacksteppingSmc::new(cfg).unwrap();
    b.import(&flat).unwrap();
    for k in 2000..2500 {
        assert_eq!(a.step(y(k) as f32, r(k)), b.step(y(k) as f32, r(k)));
    }
    // order 2 through the order-n law itself, with a reported voltage
    let strict = ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc).to_strict();
    let mut s1 = StrictSmc::new(strict).unwrap();
    let rn = |k: usize| {
        let r = reference(k);
        ReferenceN {
            y_d: r.y_d,
            derivatives: [r.y_d_dot, r.y_d_ddot],
        }
    };
    for k in 0..1000 {
        s1.step(y(k), rn(k));
    }
    let mut flat = vec![0.0; StrictSmc::<f64, 2, 7>::EXPORT_LEN];
    s1.export(&mut flat).unwrap();
    let mut s2 = StrictSmc::new(strict).unwrap();
    s2.import(&flat).unwrap();
    let applied = StepInput::applied(s1.state().last_voltage - 0.5);
    assert_eq!(
        s1.step_with(y(1000), rn(1000), applied),
        s2.step_with(y(1000), rn(1000), applied)
    );
}

#[test]
fn bad_imports_are_refused_and_change_nothing() {
    let cfg = ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc);
    let mut c = BacksteppingSmc::new(cfg).unwrap();
    for k in 0..100 {
        c.step(y(k), reference(k));
    }
    let before = *c.state();
    let n = BacksteppingSmc::<f64, 7>::EXPORT_LEN;
    let mut short = vec![0.0; n - 1];
    assert!(c.export(&mut short).is_err());
    assert!(c.import(&short).is_err());
    let mut flat = vec![0.0; n];
    c.export(&mut flat).unwrap();
    flat[0] = f64::NAN;
    assert!(c.import(&flat).is_err());
    assert_eq!(*c.state(), before);
}
