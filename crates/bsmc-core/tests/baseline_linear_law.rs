//! The baselines' linear maps (`Pid::linear_law`, `Ladrc::linear_law`,
//! what `bsmc analyze -p pid|ladrc` closes the loop with) are their `step`:
//! replayed on an unsaturated measurement sequence around a zero reference,
//! the map gives the voltage and the state the controller does.

use bsmc_core::{Ladrc, LadrcConfig, LinearLaw, Pid, PidConfig, ReferenceN};

/// A measurement sequence that excites every state (not periodic in a few steps).
fn reading(k: usize) -> f64 {
    let t = k as f64;
    1e-3 * (0.37 * t).sin() + 4e-4 * (0.05 * t * t).cos() + 1e-4 * (k % 7) as f64
}

/// `a` equals `b` to 1e-9 of `peak`, the largest magnitude the series has
/// had (the scaled ESO states are as small as 1e-12: an absolute tolerance
/// would pass anything).
fn close(a: f64, b: f64, peak: &mut f64, what: &str) {
    *peak = peak.max(a.abs());
    assert!(*peak > 0.0 || a == b, "{what}: never moved");
    assert!((a - b).abs() <= 1e-9 * *peak, "{what}: {a} vs {b}");
}

/// Steps the controller and the map side by side from the state after
/// the controller's first step.
fn replay(
    mut step: impl FnMut(f64) -> f64,
    law: LinearLaw,
    mut state: impl FnMut() -> [f64; bsmc_core::LINEAR_LAW_MAX_STATES],
) {
    step(reading(0));
    let mut sigma = state();
    let mut peaks = [0.0; bsmc_core::LINEAR_LAW_MAX_STATES + 1];
    for k in 1..400 {
        let y = reading(k);
        let u = step(y);
        let um = law.step(&mut sigma, y);
        close(u, um, &mut peaks[0], &format!("voltage at step {k}"));
        let now = state();
        for i in 0..law.dim {
            close(
                now[i],
                sigma[i],
                &mut peaks[i + 1],
                &format!("state {i} at step {k}"),
            );
        }
    }
    // every state moved
    assert!(peaks[..=law.dim].iter().all(|p| *p > 0.0), "{peaks:?}");
}

#[test]
fn pid_steps_as_its_linear_map() {
    for (tau, kd) in [(0.004, 2.0), (0.0, 0.5)] {
        let cfg = PidConfig {
            derivative_filter_secs: tau,
            kd,
            ..PidConfig::for_bandwidth(0.002, 1e9, 20.0, 15.0)
        };
        let mut pid = Pid::<f64, 2>::new(cfg).unwrap();
        let law = pid.linear_law();
        assert_eq!(law.dim, 3);
        let shared = std::cell::RefCell::new(pid);
        replay(
            |y| {
                shared
                    .borrow_mut()
                    .step(y, ReferenceN::constant(0.0))
                    .v_unsaturated
            },
            law,
            || shared.borrow().linear_state(),
        );
        pid = *shared.borrow();
        assert!(pid.integral().abs() > 0.0);
    }
}

fn ladrc<const N: usize>() {
    for (omega_c, omega_o) in [(20.0, 100.0), (5.0, 400.0)] {
        let cfg = LadrcConfig {
            omega_o,
            ..LadrcConfig::for_bandwidth(0.001, 1e9, 50.0, omega_c)
        };
        let ctl = Ladrc::<f64, N>::new(cfg).unwrap();
        let law = ctl.linear_law();
        assert_eq!(law.dim, N + 1);
        let shared = std::cell::RefCell::new(ctl);
        replay(
            |y| {
                shared
                    .borrow_mut()
                    .step(y, ReferenceN::constant(0.0))
                    .v_unsaturated
            },
            law,
            || shared.borrow().linear_state(),
        );
    }
}

#[test]
fn ladrc_steps_as_its_linear_map_at_every_order() {
    ladrc::<1>();
    ladrc::<2>();
    ladrc::<3>();
    ladrc::<4>();
}
