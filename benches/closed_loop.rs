//! The whole 20 s `paper-sim` closed loop with BSDFC, as `bsmc run` does it
//! without a recording: 10,000 controller steps, 10,000 plant periods
//! (integrated by the scenario's adaptive Dormand–Prince 5(4) steps, about
//! 16,000 of them), the reference, the disturbances and the metrics
//! (`bsmc_sim::run(.., RunOptions { t_end: None, record: false })`).
//! Scenario loading (TOML parsing) is outside the timed loop.
//! `/rk4` is the same run on the fixed RK4 sub-steps of 0.1 ms
//! (`plant.integrator = "rk4"`, the integrator before issue 34: 200,000
//! sub-steps), measured in the same bench run for the comparison.
//!
//! Targets: <= 20 ms per run on this machine (>= 1,000x real time); the
//! same run through the sensor model (16 bits, noise, a one-sample latency)
//! within 5 % of it, both on RK4 (`/rk4/sensor` against `/rk4`: the plant's
//! work is then the same); the adaptive integrator's run at most half the
//! RK4 one's (issue 34).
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
    // today's default against the integrator before issue 34
    let mut rk4 = scenario.clone();
    if let Err(e) = rk4.set("plant.integrator", "rk4") {
        panic!("plant.integrator: {e}");
    }
    group.bench_function("paper-sim/bsdfc/rk4", |b| {
        b.iter(|| match run(black_box(&rk4), Preset::Bsdfc, opts) {
            Ok(r) => black_box(r.metrics.rms_error_rad),
            Err(e) => panic!("paper-sim run with RK4: {e}"),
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
    // the same on RK4, whose work does not depend on the voltage: the
    // sensor model's own cost (with the adaptive steps a noisier voltage
    // also costs the plant more steps)
    let mut sensed_rk4 = sensed.clone();
    if let Err(e) = sensed_rk4.set("plant.integrator", "rk4") {
        panic!("plant.integrator: {e}");
    }
    group.bench_function("paper-sim/bsdfc/rk4/sensor", |b| {
        b.iter(|| match run(black_box(&sensed_rk4), Preset::Bsdfc, opts) {
            Ok(r) => black_box(r.metrics.rms_error_rad),
            Err(e) => panic!("paper-sim run with RK4 and the sensor model: {e}"),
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
