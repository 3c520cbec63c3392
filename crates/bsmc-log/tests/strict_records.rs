//! `StepRecords::strict`: an order-`n` controller's step from a user's own
//! loop, mapped onto the log's columns (issue 30, "logging for any order"):
//! each column is the controller's own value, the states and errors above
//! the order absent, the friction columns the observed channel's.

use bsmc_core::{DrivenLink, Preset, ReferenceN, StrictConfig, StrictSmc};
use bsmc_log::StepRecords;

#[test]
fn an_order_4_step_fills_every_order_4_column() {
    let cfg = StrictConfig::<f64, 4, 7>::flexible_joint(
        &DrivenLink::scorbot(),
        100.0,
        0.02,
        Preset::Bsdfc,
    )
    .unwrap();
    let mut ctl = StrictSmc::new(cfg).unwrap();
    let r = ReferenceN {
        y_d: 1e-3,
        derivatives: [2e-3, 3e-3, 4e-3, 5e-3],
    };
    let mut out = ctl.step(0.0, r);
    for _ in 0..20 {
        out = ctl.step(2e-4, r);
    }
    let rec = StepRecords::strict(2e-4, &r, &out, &ctl);
    let (st, w) = (ctl.state(), ctl.errors());
    assert_eq!(rec.measurement.y, 2e-4);
    assert_eq!(
        (
            rec.reference.y_d,
            rec.reference.y_d_dot,
            rec.reference.y_d_ddot
        ),
        (1e-3, 2e-3, 3e-3)
    );
    assert_eq!(rec.control.voltage, out.voltage);
    assert_eq!((rec.control.w1, rec.control.w2), (out.w1, out.w2));
    assert_eq!((rec.control.w3, rec.control.w4), (Some(w[2]), Some(w[3])));
    assert!(w[2] != 0.0 && w[3] != 0.0, "the errors moved: {w:?}");
    let e = &rec.estimates;
    assert_eq!((e.x1_hat, e.x2_hat), (st.x_hat[0], st.x_hat[1]));
    assert_eq!((e.x3_hat, e.x4_hat), (Some(st.x_hat[2]), Some(st.x_hat[3])));
    assert_eq!(e.theta4_norm, Some(st.theta[3].norm()));
    assert!(
        e.theta4_norm.unwrap() > 0.0,
        "the last channel's FWNN adapts"
    );
    assert_eq!(e.theta1_norm, Some(st.theta[0].norm()));
    assert_eq!(e.theta3_norm, Some(st.theta[2].norm()));
    // the flexible joint's friction observer is on the drive (channel 4)
    assert_eq!(e.friction.sigma0, st.friction[3].sigma0);
    assert_eq!(e.friction.z, st.friction[3].z);
    assert_eq!(e.deadzone.dmr, st.deadzone.dmr);
}

#[test]
fn an_order_3_step_leaves_the_fourth_state_out() {
    let cfg =
        StrictConfig::<f32, 3, 7>::motor_link(&DrivenLink::scorbot(), 2e-3, Preset::Bsdfc).unwrap();
    let mut ctl = StrictSmc::new(cfg).unwrap();
    let r = ReferenceN::constant(1e-3f32);
    let out = ctl.step(0.0, r);
    let rec = StepRecords::strict(0.0f32, &r, &out, &ctl);
    assert!(rec.control.w3.is_some() && rec.control.w4.is_none());
    assert!(rec.estimates.x3_hat.is_some() && rec.estimates.x4_hat.is_none());
    assert!(rec.estimates.theta3_norm.is_some() && rec.estimates.theta4_norm.is_none());
    assert_eq!(
        rec.estimates.friction.sigma0,
        f64::from(ctl.state().friction[1].sigma0)
    );
    assert_eq!(rec.reference.y_d_ddot, 0.0);
}
