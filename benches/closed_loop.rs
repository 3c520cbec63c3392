//! The whole 20 s `paper-sim` closed loop with BSDFC, as `bsmc run` does it
//! without a recording: 10,000 controller steps, 10,000 plant periods of 20
//! RK4 sub-steps (200,000 sub-steps), the reference, the disturbances and
//! the metrics (`bsmc_sim::run(.., RunOptions { t_end: None, record: false })`).
//! Scenario loading (TOML parsing) is outside the timed loop.
//!
//! Target: <= 20 ms per run on this machine (>= 1,000x real time); the same
//! run through the sensor model (16 bits, noise, a one-sample latency)
//! within 5 % of it.
//!
//! Run: `cargo bench --bench closed_loop`
//! (short run: `cargo bench --bench closed_loop -- --warm-up-time 1 --measurement-time 3`).

use std::hint::black_box;
use std::time::Duration;

use bsmc_core::Preset;
use bsmc_sim::{run, RunOptions, Scenario};
use criterion::{criterion_group, criterion_main, Criterion};

fn closed_loop(c: &mut Criterion) {
    let scenario = match Scenario::load("paper-sim") {
        Ok(s) => s,
        Err(e) => panic!("paper-sim: {e}"),
    };
    let opts = RunOptions {
        t_end: None,
        record: false,
    };
    let mut group = c.benchmark_group("closed_loop");
    // ~20 ms per run: 10 samples of flat sampling fit a 3 s measurement.
    group.sample_size(10);
    group.sampling_mode(criterion::SamplingMode::Flat);
    group.bench_function("paper-sim/bsdfc", |b| {
        b.iter(|| match run(black_box(&scenario), Preset::Bsdfc, opts) {
            Ok(r) => black_box(r.metrics.rms_error_rad),
            Err(e) => panic!("paper-sim run: {e}"),
        })
    });
    // the same run read through the sensor model (MODEL.md section 10): a
    // 16-bit encoder, white noise and a one-sample latency; issue 29 bounds
    // what the model adds at 5 % of the run
    let mut sensed = scenario.clone();
    if let Err(e) = sensed.set_all(&[
        ("sensor.resolution_rad", "9.587379924285257e-5"),
        ("sensor.noise_rad", "1e-5"),
        ("sensor.latency_samples", "1"),
    ]) {
        panic!("sensor keys: {e}");
    }
    group.bench_function("paper-sim/bsdfc/sensor", |b| {
        b.iter(|| match run(black_box(&sensed), Preset::Bsdfc, opts) {
            Ok(r) => black_box(r.metrics.rms_error_rad),
            Err(e) => panic!("paper-sim run with the sensor model: {e}"),
        })
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    targets = closed_loop
}
criterion_main!(benches);
