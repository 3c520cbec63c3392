//! The adaptive friction observer of one control step, piece by piece and
//! whole, in `f64` and `f32`, with the paper's nominal observer
//! (`ControllerConfig::paper_simulation(Preset::Bsdfc).friction`):
//!
//! * `force`: `F_f_hat = sigma0 z - alpha sigma3 h(v) z + sigma4 v` (one Stribeck `exp`);
//! * `advance_z`: the exact exponential update of `z_hat` (`exp`, `exp_m1`);
//! * `adapt`: the four projected adaptive laws (one Stribeck `exp`);
//! * `period`: the three together, as `BacksteppingSmc::step` runs them
//!   (one `h(v)`, i.e. one Stribeck `exp`, shared by the three: `*_with_h`).
//!
//! The velocity estimate and the surface cycle through 64 values of the
//! operating range (`|v| <= 6.3 mrad/s`, `|s| <= 1 mrad/s`).
//!
//! Run: `cargo bench --bench friction_observer`
//! (short run: `cargo bench --bench friction_observer -- --warm-up-time 1 --measurement-time 3`).

use std::hint::black_box;
use std::time::Duration;

use bsmc_core::{ControllerConfig, FrictionObserverConfig, Preset, Real};
use criterion::{criterion_group, criterion_main, Criterion};

fn inputs<T: Real>() -> Vec<(T, T)> {
    (0..64)
        .map(|k| {
            let t = f64::from(k) * 0.0981;
            (
                nalgebra::convert(6.3e-3 * (1.3 * t).cos()),
                nalgebra::convert(1e-3 * (2.9 * t).sin()),
            )
        })
        .collect()
}

fn bench_scalar<T: Real>(c: &mut Criterion, name: &str) {
    let obs: FrictionObserverConfig<T> =
        ControllerConfig::<T, 7>::paper_simulation(Preset::Bsdfc).friction;
    let dt: T = nalgebra::convert(0.002);
    let vs = inputs::<T>();
    let mut est = obs.initial;
    est.z = nalgebra::convert(1e-5);
    let mut group = c.benchmark_group(format!("friction_observer/{name}"));
    let mut k = 0usize;
    group.bench_function("force", |b| {
        b.iter(|| {
            k = (k + 1) & 63;
            black_box(black_box(&est).force(&obs.stribeck, black_box(vs[k].0)))
        })
    });
    group.bench_function("advance_z", |b| {
        b.iter(|| {
            k = (k + 1) & 63;
            let mut e = black_box(est);
            e.advance_z(&obs.stribeck, black_box(vs[k].0), dt);
            black_box(e)
        })
    });
    group.bench_function("adapt", |b| {
        b.iter(|| {
            k = (k + 1) & 63;
            let mut e = black_box(est);
            obs.adapt(&mut e, black_box(vs[k].0), black_box(vs[k].1), dt);
            black_box(e)
        })
    });
    group.bench_function("period", |b| {
        b.iter(|| {
            k = (k + 1) & 63;
            let (v, s) = black_box(vs[k]);
            let e0 = black_box(est);
            let h = obs.stribeck.h(v);
            let f_hat = e0.force_with_h(h, v);
            let mut e = e0;
            obs.adapt_with_h(&mut e, h, v, s, dt);
            let mut z = e0;
            z.advance_z_with_h(h, v, dt);
            e.z = z.z;
            black_box((f_hat, e))
        })
    });
    group.finish();
}

fn friction_observer(c: &mut Criterion) {
    bench_scalar::<f64>(c, "f64");
    bench_scalar::<f32>(c, "f32");
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    targets = friction_observer
}
criterion_main!(benches);
