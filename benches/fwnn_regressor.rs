//! The channel-2 fuzzy wavelet network: `FuzzyWaveletNetwork::<T, 2, 7>::paper()
//! .regressor(&x)` (7 rules x 2 inputs: 10 wavelets `cos(w z) exp(-z^2)`,
//! 4 bells, 2 sigmoids), the largest share of a controller step, in `f64` and
//! `f32`; and `regressor_with_gradient`, which the channel-1 network (off in
//! the paper presets) uses.
//!
//! The inputs cycle through 64 points of the operating range
//! (`|x1| <= 5 mrad`, `|x2| <= 6.3 mrad/s`) so no result is constant-folded
//! or branch-predicted away.
//!
//! Run: `cargo bench --bench fwnn_regressor`
//! (short run: `cargo bench --bench fwnn_regressor -- --warm-up-time 1 --measurement-time 3`).

use std::hint::black_box;
use std::time::Duration;

use bsmc_core::{FuzzyWaveletNetwork, Real};
use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector2;

fn inputs<T: Real>() -> Vec<Vector2<T>> {
    (0..64)
        .map(|k| {
            let t = f64::from(k) * 0.0981;
            Vector2::new(
                nalgebra::convert(5e-3 * (1.3 * t).sin()),
                nalgebra::convert(6.3e-3 * (0.7 * t).cos()),
            )
        })
        .collect()
}

fn bench_scalar<T: Real>(c: &mut Criterion, name: &str) {
    let net = FuzzyWaveletNetwork::<T, 2, 7>::paper();
    let xs = inputs::<T>();
    let mut group = c.benchmark_group(format!("fwnn_regressor/{name}"));
    let mut k = 0usize;
    group.bench_function("regressor", |b| {
        b.iter(|| {
            k = (k + 1) & 63;
            black_box(net.regressor(black_box(&xs[k])))
        })
    });
    group.bench_function("regressor_with_gradient", |b| {
        b.iter(|| {
            k = (k + 1) & 63;
            black_box(net.regressor_with_gradient(black_box(&xs[k])))
        })
    });
    group.finish();
}

fn fwnn_regressor(c: &mut Criterion) {
    bench_scalar::<f64>(c, "f64");
    bench_scalar::<f32>(c, "f32");
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    targets = fwnn_regressor
}
criterion_main!(benches);
