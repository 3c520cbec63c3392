//! The adaptive integrator against closed forms: its order, its error
//! control, its bounds.

use super::*;
use nalgebra::SVector;

type V2 = SVector<f64, 2>;

/// `x'' = -w^2 x - 2 zeta w x'` from `(1, 0)`, and its closed form.
const W: f64 = 107.0; // the link's elastic bristle mode (rad/s)
const ZETA: f64 = 0.18;

fn oscillator(x: &V2) -> V2 {
    V2::new(x[1], -W * W * x[0] - 2.0 * ZETA * W * x[1])
}

fn oscillator_exact(t: f64) -> V2 {
    let wd = W * (1.0 - ZETA * ZETA).sqrt();
    let a = ZETA * W / wd;
    let e = (-ZETA * W * t).exp();
    let (s, c) = (wd * t).sin_cos();
    V2::new(
        e * (c + a * s),
        e * (-(ZETA * W) * (c + a * s) + (-wd * s + a * wd * c)),
    )
}

fn advance(stepper: &mut Stepper, x: V2, period: f64, atol: f64) -> V2 {
    stepper.advance(&FnRhs(oscillator), x, period, 1e-12, &V2::repeat(atol), 0.0)
}

#[test]
fn follows_the_closed_form_to_the_tolerance() {
    for atol in [1e-8, 1e-10, 1e-12] {
        let mut st = Stepper::new(1e-4);
        let mut x = V2::new(1.0, 0.0);
        let mut worst: f64 = 0.0;
        for k in 1..=250 {
            x = advance(&mut st, x, 0.002, atol);
            let e = (x - oscillator_exact(k as f64 * 0.002)).abs().max();
            worst = worst.max(e);
        }
        // a global error of a few local tolerances (the solution decays)
        assert!(worst < 20.0 * atol, "atol {atol:e}: error {worst:e}");
        // and not far below it: the steps are sized to the tolerance
        assert!(worst > atol / 1e4, "atol {atol:e}: error {worst:e}");
    }
}

#[test]
fn a_tighter_tolerance_takes_more_steps_by_its_fifth_root() {
    let steps = |atol: f64| {
        let mut st = Stepper::new(1e-4);
        let mut x = V2::new(1.0, 0.0);
        // one long period: the steps are the error control's alone
        x = advance(&mut st, x, 0.5, atol);
        assert!(x.iter().all(|v| v.is_finite()));
        st.accepted as f64
    };
    // 5th order: the step scales as atol^(1/5), 1e5 in atol is 10x in steps
    let ratio = steps(1e-13) / steps(1e-8);
    assert!((6.0..16.0).contains(&ratio), "ratio {ratio}");
}

#[test]
fn one_step_is_of_fifth_order() {
    // x' = x over one step of h (a tolerance that accepts it whole):
    // the local error is O(h^6), so halving h divides it by about 64
    let err = |h: f64| {
        let mut st = Stepper::new(h);
        let x = st.advance(
            &FnRhs(|x: &SVector<f64, 1>| *x),
            SVector::<f64, 1>::new(1.0),
            h,
            1e-12,
            &SVector::<f64, 1>::new(1e9),
            0.0,
        );
        assert_eq!(st.accepted, 1);
        (x[0] - h.exp()).abs()
    };
    let r = err(0.2) / err(0.1);
    assert!((50.0..80.0).contains(&r), "error ratio {r}");
}

#[test]
fn a_period_ends_on_its_boundary_and_the_step_carries_over() {
    // the period sums exactly: an undriven x' = 1 lands on t
    let mut st = Stepper::new(3e-4);
    let mut x = SVector::<f64, 1>::new(0.0);
    for _ in 0..1000 {
        x = st.advance(
            &FnRhs(|_: &SVector<f64, 1>| SVector::<f64, 1>::new(1.0)),
            x,
            0.002,
            1e-9,
            &SVector::<f64, 1>::new(1e-12),
            0.0,
        );
    }
    assert!((x[0] - 2.0).abs() < 1e-12, "{}", x[0]);
    // exact for a constant rate: after the first period one step each
    assert!(st.accepted <= 1000 + 10, "{} steps", st.accepted);
    assert!(st.h >= 0.002, "carried step {}", st.h);
}

#[test]
fn a_stiff_or_non_finite_right_hand_side_stays_bounded() {
    // so stiff that no step above h_min is stable: every step is h_min,
    // accepted whatever its error, and the period still ends
    let h_min = 1e-6;
    let mut st = Stepper::new(1e-4);
    let x = st.advance(
        &FnRhs(|x: &SVector<f64, 1>| *x * -1e12),
        SVector::<f64, 1>::new(1.0),
        1e-3,
        h_min,
        &SVector::<f64, 1>::new(1e-12),
        0.0,
    );
    assert!(st.accepted <= 1001, "{} steps", st.accepted);
    assert!(st.rejected < 100, "{} rejections", st.rejected);
    let _ = x; // diverges (explicit method beyond its stability): no hang
               // a NaN state: accepted at once, no hang, NaN out
    let mut st = Stepper::new(1e-4);
    let x = st.advance(
        &FnRhs(oscillator),
        V2::new(f64::NAN, 0.0),
        0.002,
        1e-9,
        &V2::repeat(1e-12),
        0.0,
    );
    assert!(x[0].is_nan());
    assert!(st.accepted <= 25, "{} steps", st.accepted);
    // a NaN or zero carried step restarts from h_min
    let mut st = Stepper::new(f64::NAN);
    let x = advance(&mut st, V2::new(1.0, 0.0), 0.002, 1e-10);
    assert!((x - oscillator_exact(0.002)).abs().max() < 1e-8);
}
