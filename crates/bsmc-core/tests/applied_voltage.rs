//! `step_with` and the voltage the drive reports it applied
//! (`StepInput::applied_volts`): reporting the controller's own output
//! changes nothing, to the bit; another voltage corrects the observer by the
//! exact input difference, holds the adaptive laws and says so; a
//! non-finite report is rejected like a non-finite measurement.

use bsmc_core::{BacksteppingSmc, ControllerConfig, Preset, StepInput};

fn controller() -> BacksteppingSmc<f64, 7> {
    BacksteppingSmc::new(ControllerConfig::paper_simulation(Preset::Bsdfc)).expect("config")
}

#[path = "common/sine.rs"]
mod sine;
use sine::{reference, y};

#[test]
fn reporting_the_own_output_is_the_plain_step() {
    let (mut a, mut b) = (controller(), controller());
    let mut last = None;
    for k in 0..2000 {
        let oa = a.step(y(k), reference(k));
        let ob = b.step_with(
            y(k),
            reference(k),
            StepInput {
                applied_volts: last,
                ..StepInput::default()
            },
        );
        assert_eq!(oa, ob, "step {k}");
        assert!(!ob.faults.drive_mismatch);
        last = Some(ob.voltage);
    }
    assert_eq!(a.state(), b.state());
}

#[test]
fn another_applied_voltage_corrects_the_observer_and_holds_the_laws() {
    let (mut a, mut b) = (controller(), controller());
    for k in 0..1500 {
        a.step(y(k), reference(k));
        b.step(y(k), reference(k));
    }
    let v = b.state().last_voltage;
    // the drive clipped: it applied 1 V less than commanded
    let applied = v - 1.0;
    let before = *b.state();
    let oa = a.step(y(1500), reference(1500));
    let ob = b.step_with(y(1500), reference(1500), StepInput::applied(applied));
    assert!(ob.faults.drive_mismatch && !oa.faults.drive_mismatch);
    // the laws held: no FWNN, deadzone or friction parameter moved
    let after = b.state();
    assert_eq!(after.theta, before.theta);
    assert_eq!(after.deadzone, before.deadzone);
    for (x, y) in after.friction.iter().zip(before.friction.iter()) {
        assert_eq!(
            (x.sigma0, x.sigma3, x.sigma4, x.alpha),
            (y.sigma0, y.sigma3, y.sigma4, y.alpha)
        );
    }
    assert_ne!(a.state().theta, before.theta, "the unreported laws moved");
    // the observer took the missing acceleration: its velocity estimate
    // comes out lower, and twice as much lower for twice the shortfall
    // (the correction is linear in it)
    let mut c = controller();
    for k in 0..1500 {
        c.step(y(k), reference(k));
    }
    c.step_with(y(1500), reference(1500), StepInput::applied(v - 2.0));
    let dv1 = a.state().x_hat[1] - b.state().x_hat[1];
    let dv2 = a.state().x_hat[1] - c.state().x_hat[1];
    assert!(dv1 > 0.0, "{dv1}");
    // (measured 2.15: the rest of the step is not linear in the state)
    assert!((dv2 / dv1 - 2.0).abs() < 0.25, "{dv1} {dv2}");
}

#[test]
fn a_non_finite_report_is_rejected() {
    let mut c = controller();
    for k in 0..10 {
        c.step(y(k), reference(k));
    }
    let before = *c.state();
    let out = c.step_with(y(10), reference(10), StepInput::applied(f64::NAN));
    assert!(out.faults.non_finite_input && out.faults.rejected());
    assert_eq!(*c.state(), before);
    assert_eq!(out.voltage, before.last_voltage);
}
