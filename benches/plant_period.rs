//! One 2 ms control period of the simulated Scorbot link:
//! `Plant::advance(voltage, 0.002)` = the deadzone on the held voltage and 20
//! RK4 sub-steps of 0.1 ms of the link with gravity and elasto-plastic
//! friction (a sub-step whose bristle dynamics are stiff is split further),
//! with the `paper-sim` scenario's link parameters and sub-step.
//!
//! Each iteration restores one recorded state of the 20 s `paper-sim` BSDFC
//! closed loop and applies the voltage the controller applied there, so the
//! 10,000 periods cycled through are exactly the periods of that run
//! (including its stiff, split sub-steps) and the figure times 10,000 is the
//! plant's share of the closed-loop bench.
//!
//! The `plant_latency/*` group times the operations on the plant's serial
//! chain (`v -> exp -> division -> sin -> v'` through the four RK4 stages),
//! each as a chain of 1,000 dependent evaluations on this machine:
//! `exp(-x)`, `sin(x + 0.5)`, `1/(x + 1)` and `x a + b` (a multiply and an
//! add). Divided by 1,000 they are the latencies `BENCHMARKS.md` uses to
//! say what bounds the closed loop.
//!
//! Run: `cargo bench --bench plant_period`
//! (short run: `cargo bench --bench plant_period -- --warm-up-time 1 --measurement-time 3`).

use std::hint::black_box;
use std::time::Duration;

use bsmc_core::Preset;
use bsmc_sim::{run, Plant, PlantState, RunOptions, Scenario};
use criterion::{criterion_group, criterion_main, Criterion};

fn plant_period(c: &mut Criterion) {
    let scenario = match Scenario::load("paper-sim") {
        Ok(s) => s,
        Err(e) => panic!("paper-sim: {e}"),
    };
    let rec = match run(
        &scenario,
        Preset::Bsdfc,
        RunOptions {
            t_end: None,
            record: true,
        },
    ) {
        Ok(r) => r.recording.unwrap_or_default(),
        Err(e) => panic!("paper-sim run: {e}"),
    };
    let periods: Vec<(PlantState, f64)> = (0..rec.t.len())
        .map(|k| {
            (
                PlantState {
                    q: rec.q[k],
                    v: rec.v[k],
                    z: rec.z[k],
                },
                rec.voltage[k] + rec.v_dist[k],
            )
        })
        .collect();
    assert!(!periods.is_empty(), "empty recording");
    // The scenario's link (paper values; gravity on, the link horizontal at
    // q = 0) and sub-step (0.1 ms), as in the run that was recorded.
    let mut plant = Plant::new(
        scenario.link_params(),
        scenario.q0_rad,
        scenario.plant.substep_secs,
    );
    let mut k = 0usize;
    c.bench_function("plant_period/paper-sim", |b| {
        b.iter(|| {
            k = (k + 1) % periods.len();
            let (state, volts) = periods[k];
            plant.set_state(black_box(state));
            plant.advance(black_box(volts), 0.002);
            black_box(plant.state())
        })
    });
}

/// Latency of `f` in a chain of 1,000 dependent evaluations.
fn chain(c: &mut Criterion, name: &str, x0: f64, f: fn(f64) -> f64) {
    c.bench_function(&format!("plant_latency/{name}"), |b| {
        b.iter(|| {
            let mut x = black_box(x0);
            for _ in 0..1000 {
                x = f(x);
            }
            black_box(x)
        })
    });
}

fn plant_latency(c: &mut Criterion) {
    // fixed points 0.567, 0.93, 0.618, 1: arguments stay in the ranges the plant sees
    chain(c, "exp", 0.5, |x| (-x).exp());
    chain(c, "sin", 0.9, |x| (x + 0.5).sin());
    chain(c, "div", 0.6, |x| 1.0 / (x + 1.0));
    chain(c, "mul_add", 0.9, |x| x * 0.999 + 0.001);
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    targets = plant_period, plant_latency
}
criterion_main!(benches);
