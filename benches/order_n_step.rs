//! One `StrictSmc::step` of the order-`n` controller, for `n = 2, 3, 4`,
//! exact and command-filtered derivatives, `f64` and `f32`, on the
//! configurations of `common/order_n_configs.rs` (`n2`: the paper's BSDFC
//! controller; `n3`, `n4`: the motor-link and flexible-joint controllers
//! built from the Scorbot's constants, `StrictConfig::motor_link` and
//! `StrictConfig::flexible_joint`).
//!
//! Input: the shared trajectory (`common/trajectory.rs`) with its first `n`
//! derivatives. Target: command-filtered `n = 4` in `f64`, median <= 1 us.
//!
//! Run: `cargo bench --bench order_n_step` (one case: `-- f64/n4-filtered`).

use std::hint::black_box;
use std::time::Duration;

use bsmc_core::{Order, Real, StrictConfig, StrictSmc, SupportedOrder};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};

#[path = "common/trajectory.rs"]
mod trajectory;
use trajectory::Trajectory;

#[path = "common/order_n_configs.rs"]
mod configs;
use configs::{n2, n3, n4};

fn bench_case<T: Real, const N: usize>(
    c: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    config: fn(bool) -> StrictConfig<T, N, 7>,
) where
    Order<N>: SupportedOrder,
{
    for filtered in [false, true] {
        let mut ctl = match StrictSmc::new(config(filtered)) {
            Ok(ctl) => ctl,
            Err(e) => panic!("n = {N} configuration invalid: {e}"),
        };
        let mut traj = Trajectory::<T>::new();
        for _ in 0..500 {
            let (y, r) = traj.next_sample_n::<N>();
            ctl.step(y, r);
        }
        let name = format!("n{N}-{}", if filtered { "filtered" } else { "exact" });
        c.bench_function(BenchmarkId::from_parameter(name), |b| {
            b.iter(|| {
                let (y, r) = traj.next_sample_n::<N>();
                black_box(ctl.step(black_box(y), black_box(r)))
            })
        });
    }
}

fn bench_scalar<T: Real>(c: &mut Criterion, group_name: &str) {
    let mut group = c.benchmark_group(group_name);
    bench_case::<T, 2>(&mut group, n2::<T>);
    bench_case::<T, 3>(&mut group, n3::<T>);
    bench_case::<T, 4>(&mut group, n4::<T>);
    group.finish();
}

fn order_n_step(c: &mut Criterion) {
    bench_scalar::<f64>(c, "order_n_step/f64");
    bench_scalar::<f32>(c, "order_n_step/f32");
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    targets = order_n_step
}
criterion_main!(benches);
