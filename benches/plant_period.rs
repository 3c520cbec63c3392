//! One 2 ms control period of the simulated Scorbot link:
//! `Plant::advance(voltage, 0.002)` = the deadzone on the held voltage and
//! the link with gravity and elasto-plastic friction integrated over the
//! period: `/rk4` in 20 RK4 sub-steps of 0.1 ms (a sub-step whose bristle
//! dynamics are stiff is split further), `/adaptive` by the scenario's
//! default Dormand–Prince 5(4) steps; the `paper-sim` scenario's link
//! parameters and sub-step.
//!
//! Each iteration restores one recorded state of the 20 s `paper-sim` BSDFC
//! closed loop and applies the voltage the controller applied there, so the
//! 10,000 periods cycled through are exactly the periods of that run
//! (including its stiff, split sub-steps) and the figure times 10,000 is the
//! plant's share of the closed-loop bench.
//!
//! On an x86 CPU with FMA this is the FMA copy of `Plant::advance` (chosen
//! at run time); the portable copy gives the same bits.
//!
//! Run: `cargo bench --bench plant_period`
//! (short run: `cargo bench --bench plant_period -- --warm-up-time 1 --measurement-time 3`).

use std::hint::black_box;
use std::time::Duration;

use bsmc_core::Preset;
use bsmc_sim::{run, Integrator, Plant, PlantState, RunOptions, Scenario};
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
    // `/rk4`: the fixed sub-steps (`Plant::new`); `/adaptive`: the
    // scenario's default integrator, its step carried from one cycled
    // period to the next as in a run
    for (name, integrator) in [
        ("plant_period/paper-sim/rk4", Integrator::Rk4),
        ("plant_period/paper-sim/adaptive", scenario.integrator()),
    ] {
        let mut plant = Plant::new(
            scenario.link_params(),
            scenario.q0_rad,
            scenario.plant.substep_secs,
        )
        .with_integrator(integrator);
        let mut k = 0usize;
        c.bench_function(name, |b| {
            b.iter(|| {
                k = (k + 1) % periods.len();
                let (state, volts) = periods[k];
                plant.set_state(black_box(state));
                plant.advance(black_box(volts), 0.002);
                black_box(plant.state())
            })
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    targets = plant_period
}
criterion_main!(benches);
