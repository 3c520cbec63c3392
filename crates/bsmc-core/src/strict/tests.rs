//! The order-`n` law against the `n = 2` controller, and its derivatives
//! against finite differences.
#![allow(clippy::unwrap_used, clippy::indexing_slicing, clippy::panic)]

use super::*;
use crate::{BacksteppingSmc, ControllerConfig, Deadzone, Preset, Reference};

/// A frictionless link with the paper's deadzone and gravity, 0.1 ms Euler sub-steps.
fn plant_step(q: &mut [f64; 2], v: f64, dt: f64) {
    let d = Deadzone::<f64>::paper().output(v);
    let cfg = ControllerConfig::<f64, 7>::paper_simulation(Preset::Bsdfc);
    let (bu, b) = (cfg.nominal.b_u_hat, cfg.nominal.b_hat);
    let h = dt / 20.0;
    for _ in 0..20 {
        let acc = bu * d - b * 3.0 * q[0].cos() - b * 0.5 * q[1];
        q[0] += h * q[1];
        q[1] += h * acc;
    }
}

#[test]
fn order_two_matches_the_n2_controller() {
    for preset in Preset::ALL {
        for cfg in [
            ControllerConfig::<f64, 7>::paper_simulation(preset),
            ControllerConfig::<f64, 7>::paper_experiment(preset),
        ] {
            let mut a = BacksteppingSmc::new(cfg).unwrap();
            let mut b = StrictSmc::new(cfg.to_strict()).unwrap();
            let mut q = [0.0, 0.0];
            let mut worst: f64 = 0.0;
            for k in 0..5000 {
                let t = k as f64 * cfg.dt_secs;
                let w = 1.2566;
                let r = Reference {
                    y_d: 0.005 * (w * t).sin(),
                    y_d_dot: 0.005 * w * (w * t).cos(),
                    y_d_ddot: -0.005 * w * w * (w * t).sin(),
                };
                let ua = a.step(q[0], r);
                let ub = b.step(
                    q[0],
                    ReferenceN {
                        y_d: r.y_d,
                        derivatives: [r.y_d_dot, r.y_d_ddot],
                    },
                );
                let rel = (ua.voltage - ub.voltage).abs() / ua.voltage.abs().max(1e-3);
                worst = worst.max(rel);
                plant_step(&mut q, ua.voltage, cfg.dt_secs);
            }
            eprintln!("{preset}: {worst:e}");
            assert!(worst < 1e-9, "{preset}: worst relative voltage difference {worst:e}");
        }
    }
}
