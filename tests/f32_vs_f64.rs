//! f32 and f64 controllers agree: given identical inputs, their desired
//! voltage `V_d` and voltage stay within the tolerance below (apart from the
//! rare deadzone-branch flips explained there).
//!
//! Both controllers get the same inputs: the measurements and references of
//! a 1,000-step (2 s) f64 closed loop on the simulated link (replayed open
//! loop into the f32 controller, so both see identical inputs).
//!
//! Tolerance. f32 rounds at 6e-8 relative. The law multiplies the input by
//! gains up to ~(c1 + 1/2)^2 d2 + k2 ~ 1.5e3 (1/s^2) and divides by b_u ~ 7:
//! an input rounding of 6e-8 x 5e-3 rad = 3e-10 rad becomes ~1e-7 V per
//! step, and the adaptive states integrate such errors over the run; the
//! observer and surfaces contract them (spectral radius < 1), so they do not
//! grow geometrically. Measured worst differences: 3.3e-5 V of 12.0 V
//! (paper-sim), 2.8e-4 V of 0.60 V (vertical, where the voltage sits at the
//! deadzone edge and the rounding shows most). The bound is 2e-3 of the
//! largest |V| (0.2 %) plus 1e-4 V absolute for near-zero voltages: 4x to
//! 2,000x above what is observed, far below any physical effect (the
//! deadzone alone is 0.3 V).
//!
//! One exception, by design: the deadzone inverse (paper (3)) jumps from
//! `-dml/ml` to `dmr/mr` (~0.6 V) where `V_d` crosses 0, so a `V_d` within
//! rounding of 0 may take the other branch in f32 (seen once in the vertical
//! BSDFC run: `V_d` 5.6e-5 V in f64, -1.0e-5 V in f32). `V_d` itself is
//! continuous and is compared at every step; the voltage is compared at
//! every step except such branch flips (`|V_d| < 1e-3 V` with opposite
//! signs), and the flips must stay rare (at most 5 of 1,000 steps).

use bsmc_core::{BacksteppingSmc, ControllerConfig, Preset, Reference};
use bsmc_sim::{run_with, RunOptions, Scenario};

#[test]
fn f32_and_f64_agree_over_1000_steps() {
    for (scenario, preset) in [
        ("paper-sim", Preset::Bsdfc),
        ("paper-sim-vertical", Preset::Bsdfc),
        ("paper-sim-vertical", Preset::Bsc),
        ("paper-experiment", Preset::Bdfc),
    ] {
        let s = Scenario::load(scenario).unwrap();
        let mut inputs = Vec::new();
        run_with(
            &s,
            preset,
            RunOptions {
                t_end: Some(2.0),
                record: false,
            },
            |x| inputs.push((x.y, x.t, x.voltage)),
        )
        .unwrap();
        assert_eq!(inputs.len(), 1000);
        let cfg64 = s.controller_config(preset).unwrap();
        let mut c64 = BacksteppingSmc::new(cfg64).unwrap();
        let mut cfg32 = ControllerConfig::<f32, 7>::paper_simulation(preset);
        // same numbers as the scenario's f64 config, narrowed
        cfg32.gains = bsmc_core::Gains {
            c1: cfg64.gains.c1 as f32,
            c2: cfg64.gains.c2 as f32,
            gamma1: cfg64.gains.gamma1 as f32,
            big_k1: cfg64.gains.big_k1 as f32,
            big_k2: cfg64.gains.big_k2 as f32,
            rho1: cfg64.gains.rho1 as f32,
            kappa1: cfg64.gains.kappa1 as f32,
            rho2: cfg64.gains.rho2 as f32,
            kappa2: cfg64.gains.kappa2 as f32,
        };
        cfg32.observer = bsmc_core::ObserverGains {
            k1: cfg64.observer.k1 as f32,
            k2: cfg64.observer.k2 as f32,
        };
        cfg32.nominal.q0_rad = cfg64.nominal.q0_rad as f32;
        if scenario == "paper-experiment" {
            let e = ControllerConfig::<f32, 7>::paper_experiment(preset);
            cfg32.fwnn2.rate = e.fwnn2.rate;
            cfg32.fwnn1.rate = e.fwnn1.rate;
            cfg32.deadzone.rates = e.deadzone.rates;
            cfg32.friction.rates = e.friction.rates;
        }
        let mut c32 = BacksteppingSmc::new(cfg32).unwrap();
        let (mut worst, mut vmax, mut worst_vd, mut flips) = (0.0f64, 0.0f64, 0.0f64, 0);
        for (y, t, v_logged) in &inputs {
            let r = s.reference_at(*t);
            let a = c64.step(*y, r);
            assert_eq!(a.voltage, *v_logged, "the replay reproduces the run");
            // the f32 controller sees the measurement relative to q0 rounded once
            let r32 = Reference {
                y_d: r.y_d as f32,
                y_d_dot: r.y_d_dot as f32,
                y_d_ddot: r.y_d_ddot as f32,
            };
            let b = c32.step(*y as f32, r32);
            let vd32 = f64::from(b.v_desired);
            worst_vd = worst_vd.max((a.v_desired - vd32).abs());
            vmax = vmax.max(a.voltage.abs());
            let flip = a.v_desired.abs() < 1e-3
                && vd32.abs() < 1e-3
                && (a.v_desired >= 0.0) != (vd32 >= 0.0);
            if flip {
                flips += 1;
            } else {
                worst = worst.max((a.voltage - f64::from(b.voltage)).abs());
            }
        }
        eprintln!(
            "{scenario}/{preset}: max |V64 - V32| = {worst:e} V, max |Vd64 - Vd32| = {worst_vd:e} V, max |V| = {vmax:.3} V, {flips} branch flips"
        );
        assert!(
            worst <= 2e-3 * vmax + 1e-4 && worst_vd <= 2e-3 * vmax + 1e-4,
            "{scenario}/{preset}: max |V64 - V32| = {worst:e} V, |Vd64 - Vd32| = {worst_vd:e} V (max |V| {vmax})"
        );
        assert!(
            flips <= 5,
            "{scenario}/{preset}: {flips} deadzone branch flips"
        );
    }
}
