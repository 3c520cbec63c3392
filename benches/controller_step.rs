//! One `BacksteppingSmc::step` (the whole control law and every adaptive
//! update of one 2 ms period) for each of the paper's five presets, in `f64`
//! and in `f32`, with the paper's simulation gains
//! (`ControllerConfig::paper_simulation`).
//!
//! The controller is fed the `paper-sim` reference and a measurement that
//! tracks it with a 4 ms lag (`common/trajectory.rs`, shared with the
//! callgrind and Cortex-M4F counts), so every branch runs as in operation.
//! The time per iteration is the time per step (the input generator, a
//! 2x2 rotation, is included: about 1 ns).
//!
//! Target: BSDFC in `f64`, median <= 1 us.
//!
//! Run: `cargo bench --bench controller_step`
//! (short run: `cargo bench --bench controller_step -- --warm-up-time 1 --measurement-time 3`;
//! one preset: `cargo bench --bench controller_step -- f64/bsdfc`).

use std::hint::black_box;
use std::time::Duration;

use bsmc_core::{BacksteppingSmc, ControllerConfig, Preset, Real};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};

#[path = "common/trajectory.rs"]
mod trajectory;
use trajectory::Trajectory;

fn bench_scalar<T: Real>(c: &mut Criterion, group_name: &str) {
    let mut group = c.benchmark_group(group_name);
    for preset in Preset::ALL {
        let cfg = ControllerConfig::<T, 7>::paper_simulation(preset);
        let mut ctl = match BacksteppingSmc::new(cfg) {
            Ok(ctl) => ctl,
            Err(e) => panic!("paper_simulation({preset}) is invalid: {e}"),
        };
        let mut traj = Trajectory::<T>::new();
        // Past the start-up transient (1 s), as in operation.
        for _ in 0..500 {
            let (y, r) = traj.next_sample();
            ctl.step(y, r);
        }
        group.bench_function(BenchmarkId::from_parameter(preset.name()), |b| {
            b.iter(|| {
                let (y, r) = traj.next_sample();
                black_box(ctl.step(black_box(y), black_box(r)))
            })
        });
    }
    group.finish();
}

fn controller_step(c: &mut Criterion) {
    bench_scalar::<f64>(c, "controller_step/f64");
    bench_scalar::<f32>(c, "controller_step/f32");
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    targets = controller_step
}
criterion_main!(benches);
