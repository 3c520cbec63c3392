//! Property tests of `step()`: no input, however adversarial, makes the
//! voltage non-finite or out of range or an estimate leave its set.
//!
//! Random and adversarial inputs (NaN, +-inf, subnormals, 1e300, sign flips,
//! jumping references) for every preset and both printed gain sets, after a
//! random warm-up: the voltage is always finite and within `[-V_max, V_max]`,
//! every estimate stays inside its projection set, and a non-finite input
//! sets `non_finite_input` and leaves the state unchanged.
//!
//! 100,000 cases by default (each a warm-up plus 8 adversarial steps); set
//! `PROPTEST_CASES` for more, e.g. the documented 10^6 run:
//! `PROPTEST_CASES=1000000 cargo test --release -p bsmc-core --test proptest_step`.

use bsmc_core::{BacksteppingSmc, ControllerConfig, Preset, Real, Reference};
use proptest::prelude::*;

fn cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// Finite values of every scale, the special values, and mostly ordinary ones.
fn adversarial() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -0.02f64..0.02,
        1 => -1.0f64..1.0,
        1 => proptest::num::f64::ANY,
        1 => prop_oneof![
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(f64::NEG_INFINITY),
            Just(1e300),
            Just(-1e300),
            Just(f64::MIN_POSITIVE / 4.0),
            Just(-f64::MIN_POSITIVE),
            Just(f64::MAX),
            Just(0.0),
            Just(-0.0),
        ],
    ]
}

fn check_invariants<T: Real + Into<f64>>(ctl: &BacksteppingSmc<T, 7>) -> Result<(), TestCaseError> {
    let cfg = ctl.config();
    let st = ctl.state();
    let f = |x: T| -> f64 { x.into() };
    prop_assert!(f(st.theta[1].norm()) <= f(cfg.fwnn2.radius) * (1.0 + 1e-6));
    prop_assert!(f(st.theta[0].norm()) <= f(cfg.fwnn1.radius) * (1.0 + 1e-6));
    prop_assert!(
        cfg.deadzone.bounds.contains(&st.deadzone),
        "deadzone {:?}",
        st.deadzone
    );
    prop_assert!(
        cfg.friction.contains(&st.friction[1]),
        "friction {:?}",
        st.friction
    );
    prop_assert!(f(st.last_voltage).abs() <= f(cfg.v_max_volts));
    Ok(())
}

fn preset(i: usize) -> Preset {
    Preset::ALL[i % 5]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(100_000), failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn step_is_safe_for_any_input(
        p in 0usize..5,
        experiment in any::<bool>(),
        warmup in 0usize..40,
        amplitude in 0.0f64..0.05,
        steps in proptest::collection::vec((adversarial(), adversarial(), adversarial(), adversarial()), 8),
    ) {
        let cfg = if experiment { ControllerConfig::<f64, 7>::paper_experiment(preset(p)) } else { ControllerConfig::paper_simulation(preset(p)) };
        let mut ctl = BacksteppingSmc::new(cfg).unwrap();
        for k in 0..warmup {
            let t = k as f64 * 0.002;
            ctl.step(amplitude * (3.0 * t).cos(), Reference { y_d: amplitude * (1.3 * t).sin(), y_d_dot: 0.0, y_d_ddot: 0.0 });
        }
        let v_max = cfg.v_max_volts;
        for (y, yd, yd1, yd2) in steps {
            let before = *ctl.state();
            let out = ctl.step(y, Reference { y_d: yd, y_d_dot: yd1, y_d_ddot: yd2 });
            prop_assert!(out.voltage.is_finite() && out.voltage.abs() <= v_max, "voltage {}", out.voltage);
            let finite = y.is_finite() && yd.is_finite() && yd1.is_finite() && yd2.is_finite();
            if !finite {
                prop_assert!(out.faults.non_finite_input);
                prop_assert_eq!(*ctl.state(), before);
            }
            if out.faults.rejected() {
                prop_assert_eq!(*ctl.state(), before);
            }
            check_invariants(&ctl)?;
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(100_000) / 10, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn f32_step_is_safe_for_any_input(
        p in 0usize..5,
        steps in proptest::collection::vec((adversarial(), adversarial(), adversarial(), adversarial()), 16),
    ) {
        let cfg = ControllerConfig::<f32, 7>::paper_simulation(preset(p));
        let mut ctl = BacksteppingSmc::new(cfg).unwrap();
        for (y, yd, yd1, yd2) in steps {
            let before = *ctl.state();
            let out = ctl.step(y as f32, Reference { y_d: yd as f32, y_d_dot: yd1 as f32, y_d_ddot: yd2 as f32 });
            prop_assert!(out.voltage.is_finite() && out.voltage.abs() <= 24.0);
            if out.faults.rejected() {
                prop_assert_eq!(*ctl.state(), before);
            }
            check_invariants(&ctl)?;
        }
    }
}

#[path = "common/order_n.rs"]
mod order_n;

/// The invariants of an order-`n` controller's state.
fn check_order_n<const N: usize>(ctl: &bsmc_core::StrictSmc<f64, N, 7>) -> Result<(), TestCaseError>
where
    bsmc_core::Order<N>: bsmc_core::SupportedOrder,
{
    let cfg = ctl.config();
    let st = ctl.state();
    for (th, fw) in st.theta.iter().zip(cfg.fwnn.iter()) {
        prop_assert!(th.norm() <= fw.radius * (1.0 + 1e-6));
    }
    prop_assert!(
        cfg.deadzone.bounds.contains(&st.deadzone),
        "deadzone {:?}",
        st.deadzone
    );
    for (f, c) in st.friction.iter().zip(cfg.friction.iter()) {
        if let Some(c) = c {
            prop_assert!(c.observer.contains(f), "friction {:?}", f);
        }
    }
    prop_assert!(st.last_voltage.abs() <= cfg.v_max_volts);
    Ok(())
}

fn order_n_case<const N: usize>(
    p: usize,
    exact: bool,
    warmup: usize,
    steps: &[(f64, f64, f64, f64)],
) -> Result<(), TestCaseError>
where
    bsmc_core::Order<N>: bsmc_core::SupportedOrder,
{
    use bsmc_core::{Derivatives, ReferenceN, StrictSmc};
    let d = if exact {
        Derivatives::Exact
    } else {
        Derivatives::command_filtered_default(order_n::DT)
    };
    let mut cfg = order_n::closed_loop::<f64, N>(d, preset(p));
    cfg.v_max_volts = 24.0;
    let mut ctl = StrictSmc::new(cfg).unwrap();
    for k in 0..warmup {
        let t = k as f64 * order_n::DT;
        ctl.step(
            0.1 + 0.03 * (3.0 * t).cos(),
            ReferenceN::constant(0.1 + 0.05 * (1.3 * t).sin()),
        );
    }
    for &(y, yd, a, b) in steps {
        let before = *ctl.state();
        let r = ReferenceN {
            y_d: yd,
            derivatives: core::array::from_fn(|i| if i % 2 == 0 { a } else { b }),
        };
        let out = ctl.step(y, r);
        prop_assert!(
            out.voltage.is_finite() && out.voltage.abs() <= 24.0,
            "voltage {}",
            out.voltage
        );
        let finite = y.is_finite() && yd.is_finite() && a.is_finite() && b.is_finite();
        if !finite {
            prop_assert!(out.faults.non_finite_input);
        }
        if out.faults.rejected() {
            prop_assert_eq!(*ctl.state(), before);
        }
        check_order_n(&ctl)?;
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(100_000) / 20, failure_persistence: None, ..ProptestConfig::default() })]

    /// Orders 3 and 4 in both derivative modes: finite, saturated output
    /// for any input, every estimate inside its set.
    #[test]
    fn order_3_and_4_steps_are_safe_for_any_input(
        p in 0usize..5,
        exact in any::<bool>(),
        four in any::<bool>(),
        warmup in 0usize..40,
        steps in proptest::collection::vec((adversarial(), adversarial(), adversarial(), adversarial()), 8),
    ) {
        if four {
            order_n_case::<4>(p, exact, warmup, &steps)?;
        } else {
            order_n_case::<3>(p, exact, warmup, &steps)?;
        }
    }
}

/// The baselines (issue #31) at order `N`: a finite voltage within
/// `[-V_max, V_max]` for any input, and a non-finite input rejected.
fn baseline_case<const N: usize>(
    pid: bool,
    warmup: usize,
    steps: &[(f64, f64, f64, f64)],
) -> Result<(), TestCaseError> {
    use bsmc_core::{FaultOutput, Ladrc, LadrcConfig, Pid, PidConfig, ReferenceN};
    let mut p = Pid::<f64, N>::new(PidConfig {
        dt_secs: 5e-4,
        v_max_volts: 24.0,
        kp: 80.0,
        ki: 300.0,
        kd: 4.0,
        derivative_filter_secs: 1e-3,
        feed_forward_gain: Some(30.0),
        fault_output: FaultOutput::HoldLast,
    })
    .expect("pid");
    let mut l = Ladrc::<f64, N>::new(LadrcConfig {
        dt_secs: 5e-4,
        v_max_volts: 24.0,
        omega_c: 40.0,
        omega_o: 200.0,
        b0: 30.0,
        fault_output: FaultOutput::HoldLast,
    })
    .expect("ladrc");
    let mut step = |y: f64, r: ReferenceN<f64, N>| {
        if pid {
            p.step(y, r)
        } else {
            l.step(y, r)
        }
    };
    for k in 0..warmup {
        step(0.001 * k as f64, ReferenceN::constant(0.01));
    }
    for &(y, yd, a, b) in steps {
        let r = ReferenceN {
            y_d: yd,
            derivatives: core::array::from_fn(|i| if i % 2 == 0 { a } else { b }),
        };
        let out = step(y, r);
        prop_assert!(
            out.voltage.is_finite() && out.voltage.abs() <= 24.0,
            "voltage {}",
            out.voltage
        );
        if !(y.is_finite() && yd.is_finite() && a.is_finite() && b.is_finite()) {
            prop_assert!(out.faults.non_finite_input);
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(100_000) / 20, failure_persistence: None, ..ProptestConfig::default() })]

    /// PID and linear ADRC at orders 2, 3 and 4.
    #[test]
    fn baseline_steps_are_safe_for_any_input(
        pid in any::<bool>(),
        order in 2usize..5,
        warmup in 0usize..40,
        steps in proptest::collection::vec((adversarial(), adversarial(), adversarial(), adversarial()), 8),
    ) {
        match order {
            2 => baseline_case::<2>(pid, warmup, &steps)?,
            3 => baseline_case::<3>(pid, warmup, &steps)?,
            _ => baseline_case::<4>(pid, warmup, &steps)?,
        }
    }
}
