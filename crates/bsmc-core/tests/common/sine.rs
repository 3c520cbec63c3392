//! The paper's 5 mrad, 0.2 Hz sine reference at 2 ms steps and a measurement
//! that lags it by two steps with a small ripple, for tests that step a
//! controller without a plant.
#![allow(dead_code)]

use bsmc_core::Reference;

/// The reference at step `k`.
pub fn reference(k: usize) -> Reference<f64> {
    let t = k as f64 * 0.002;
    Reference {
        y_d: 0.005 * (1.2566 * t).sin(),
        y_d_dot: 0.005 * 1.2566 * (1.2566 * t).cos(),
        y_d_ddot: -0.005 * 1.2566 * 1.2566 * (1.2566 * t).sin(),
    }
}

/// [`reference`] in single precision.
pub fn reference_f32(k: usize) -> Reference<f32> {
    let r = reference(k);
    Reference {
        y_d: r.y_d as f32,
        y_d_dot: r.y_d_dot as f32,
        y_d_ddot: r.y_d_ddot as f32,
    }
}

/// The measurement at step `k`: the reference two steps earlier and a ripple.
pub fn y(k: usize) -> f64 {
    reference(k.saturating_sub(2)).y_d + 1e-4 * (k as f64 * 0.37).sin()
}
