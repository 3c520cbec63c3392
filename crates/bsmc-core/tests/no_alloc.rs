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
