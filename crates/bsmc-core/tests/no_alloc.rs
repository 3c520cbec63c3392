//! `step()` does not allocate: a counting global
//! allocator counts allocations made by this thread while the controller
//! runs, over finite, non-finite and absurd inputs, for every preset.
#![allow(unsafe_code)] // the counting allocator is the point of this test

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use bsmc_core::{BacksteppingSmc, ControllerConfig, Preset, Reference};

struct Counting;

thread_local! {
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> u64 {
    COUNT.with(|c| c.get())
}

#[test]
fn step_never_allocates() {
    let inputs = [
        0.0,
        1e-3,
        -2e-3,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        1e300,
        -1e300,
        f64::MIN_POSITIVE / 2.0,
    ];
    for p in Preset::ALL {
        for cfg in [
            ControllerConfig::<f64, 7>::paper_simulation(p),
            ControllerConfig::paper_experiment(p),
        ] {
            let mut ctl = BacksteppingSmc::new(cfg).unwrap();
            let mut ctl32 =
                BacksteppingSmc::new(ControllerConfig::<f32, 7>::paper_simulation(p)).unwrap();
            let before = allocations();
            let mut sink = 0.0;
            for k in 0..5000 {
                let t = k as f64 * 0.002;
                let y = if k % 97 == 0 {
                    inputs[k % inputs.len()]
                } else {
                    0.004 * (1.2 * t).sin()
                };
                let r = Reference {
                    y_d: 0.005 * (1.2566 * t).sin(),
                    y_d_dot: 0.0063 * (1.2566 * t).cos(),
                    y_d_ddot: 0.0,
                };
                sink += ctl.step(y, r).voltage;
                sink += f64::from(
                    ctl32
                        .step(
                            y as f32,
                            Reference {
                                y_d: r.y_d as f32,
                                y_d_dot: r.y_d_dot as f32,
                                y_d_ddot: 0.0,
                            },
                        )
                        .voltage,
                );
                ctl.estimates();
                if k == 2500 {
                    ctl.reset();
                }
            }
            assert_eq!(allocations() - before, 0, "{p}: step allocated");
            assert!(sink.is_finite());
        }
    }
}

#[path = "common/order_n.rs"]
mod order_n;

/// Orders 3 and 4, exact and command-filtered, f64 and f32: no allocation
/// over ordinary, non-finite and absurd inputs.
fn order_n_never_allocates<const N: usize>()
where
    bsmc_core::Order<N>: bsmc_core::SupportedOrder,
{
    use bsmc_core::{Derivatives, ReferenceN, StrictSmc};
    let inputs = [
        f64::NAN,
        f64::INFINITY,
        -1e300,
        1e300,
        f64::MIN_POSITIVE / 2.0,
        0.2,
    ];
    for p in Preset::ALL {
        for exact in [true, false] {
            let d64 = if exact {
                Derivatives::Exact
            } else {
                Derivatives::command_filtered_default(order_n::DT)
            };
            let d32 = if exact {
                Derivatives::Exact
            } else {
                Derivatives::command_filtered_default(order_n::DT as f32)
            };
            let mut ctl = StrictSmc::new(order_n::closed_loop::<f64, N>(d64, p)).unwrap();
            let mut ctl32 = StrictSmc::new(order_n::closed_loop::<f32, N>(d32, p)).unwrap();
            let before = allocations();
            let mut sink = 0.0;
            for k in 0..3000 {
                let t = k as f64 * order_n::DT;
                let y = if k % 97 == 0 {
                    inputs[k % inputs.len()]
                } else {
                    0.1 + 0.04 * (2.0 * t).sin()
                };
                let r = ReferenceN {
                    y_d: 0.1 + 0.05 * (2.0 * t).sin(),
                    derivatives: core::array::from_fn(|i| 0.1 * (i as f64 + t).cos()),
                };
                sink += ctl.step(y, r).voltage;
                let r32 = ReferenceN {
                    y_d: r.y_d as f32,
                    derivatives: r.derivatives.map(|x| x as f32),
                };
                sink += f64::from(ctl32.step(y as f32, r32).voltage);
                if k == 1500 {
                    ctl.reset();
                }
            }
            assert_eq!(
                allocations() - before,
                0,
                "n = {N} {p} exact {exact}: step allocated"
            );
            assert!(sink.is_finite());
        }
    }
}

#[test]
fn order_3_and_4_steps_never_allocate() {
    order_n_never_allocates::<3>();
    order_n_never_allocates::<4>();
}

/// The baselines (issue #31), f64 and f32, orders 2 and 4: no allocation
/// in construction-free steps, through rejected inputs and a reset.
#[test]
fn baseline_steps_never_allocate() {
    use bsmc_core::{FaultOutput, Ladrc, LadrcConfig, Pid, PidConfig, ReferenceN};
    fn run<T: bsmc_core::Real, const N: usize>(c: impl Fn(f64) -> T) {
        let mut pid = Pid::<T, N>::new(PidConfig {
            dt_secs: c(5e-4),
            v_max_volts: c(24.0),
            kp: c(80.0),
            ki: c(300.0),
            kd: c(4.0),
            derivative_filter_secs: c(1e-3),
            feed_forward_gain: Some(c(30.0)),
            fault_output: FaultOutput::HoldLast,
        })
        .expect("pid");
        let mut ladrc = Ladrc::<T, N>::new(LadrcConfig {
            dt_secs: c(5e-4),
            v_max_volts: c(24.0),
            omega_c: c(40.0),
            omega_o: c(200.0),
            b0: c(30.0),
            fault_output: FaultOutput::Zero,
        })
        .expect("ladrc");
        let before = allocations();
        for k in 0..5000 {
            let t = k as f64 * 5e-4;
            let y = if k % 97 == 0 {
                f64::NAN
            } else {
                0.004 * (1.2 * t).sin()
            };
            let r = ReferenceN::<T, N>::constant(c(0.005 * (1.2566 * t).sin()));
            let a = pid.step(c(y), r).voltage;
            let b = ladrc.step(c(y), r).voltage;
            assert!(a.is_finite() && b.is_finite());
            if k == 2500 {
                pid.reset();
                ladrc.reset();
            }
        }
        assert_eq!(allocations() - before, 0, "a baseline step allocated");
    }
    run::<f64, 2>(|x| x);
    run::<f64, 4>(|x| x);
    run::<f32, 2>(|x| x as f32);
    run::<f32, 4>(|x| x as f32);
}
