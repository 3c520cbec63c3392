//! What MCAP logging adds to a closed-loop run.
//!
//! 20 s runs of `paper-sim` with BSDFC (10 000 control steps, 50 000
//! messages): `simulate` (the closed loop alone), `simulate+log/<codec>`
//! (every step logged on all five channels into memory by a `Logger` on the
//! loop's thread: the total work logging adds) and
//! `simulate+background-log/zstd` (a `BackgroundLogger`, as `bsmc run --mcap`
//! uses: what logging adds to the loop's wall-clock time when a second core
//! is free). `(simulate+log - simulate) / simulate` is the cost of logging
//! relative to the simulation. Run: `cargo bench --bench logging`.
//!
//! The Sample -> record mapping is the simulator's own
//! (`bsmc_sim::mcap_export`), as `bsmc run --mcap` uses.

use std::hint::black_box;
use std::io::Cursor;

use bsmc_core::Preset;
use bsmc_log::{BackgroundLogger, Compression, LogOptions, LogSink, Logger};
use bsmc_sim::{run_with, RunOptions, Sample, Scenario};
use criterion::{criterion_group, criterion_main, Criterion};

const T_END: f64 = 20.0;

fn log_sample<L: LogSink>(log: &mut L, scenario: &Scenario, s: &Sample) {
    bsmc_sim::log_sample(log, scenario, s).expect("log");
}

fn bench(c: &mut Criterion) {
    let scenario = Scenario::load("paper-sim").expect("shipped scenario");
    let opts = RunOptions {
        t_end: Some(T_END),
        record: false,
    };
    let mut g = c.benchmark_group("closed_loop_20s");
    g.sample_size(10);
    g.bench_function("simulate", |b| {
        b.iter(|| {
            run_with(&scenario, Preset::Bsdfc, opts, |s| {
                black_box(s);
            })
        })
    });
    for comp in Compression::ALL {
        g.bench_function(format!("simulate+log/{comp}"), |b| {
            b.iter(|| {
                let mut log = Logger::new(
                    Cursor::new(Vec::with_capacity(16 << 20)),
                    LogOptions::new().compression(comp),
                )
                .expect("logger");
                let m = run_with(&scenario, Preset::Bsdfc, opts, |s| {
                    log_sample(&mut log, &scenario, s)
                })
                .expect("run");
                log.write_summary(&m).expect("summary");
                black_box(log.finish().expect("finish").into_inner().len())
            })
        });
    }
    g.bench_function("simulate+background-log/zstd", |b| {
        b.iter(|| {
            let mut log =
                BackgroundLogger::new(Cursor::new(Vec::with_capacity(16 << 20)), LogOptions::new())
                    .expect("logger");
            let m = run_with(&scenario, Preset::Bsdfc, opts, |s| {
                log_sample(&mut log, &scenario, s)
            })
            .expect("run");
            log.write_summary(&m).expect("summary");
            black_box(log.finish().expect("finish").into_inner().len())
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
