//! What MCAP logging adds to a closed-loop run (bsmc-log acceptance 5).
//!
//! 20 s runs of `paper-sim` with BSDFC (10 000 control steps, 50 000
//! messages): `simulate` (the closed loop alone), `simulate+log/<codec>`
//! (every step logged on all five channels into memory by a `Logger` on the
//! loop's thread: the total work logging adds) and
//! `simulate+background-log/zstd` (a `BackgroundLogger`, as `bsmc run --mcap`
//! uses: what logging adds to the loop's wall-clock time when a second core
//! is free). `(simulate+log - simulate) / simulate` is the cost of logging
//! relative to the simulation. Run: `cargo bench -p bsmc-log --bench logging`.
//!
//! The Sample -> record mapping is repeated here (the crate does not depend
//! on the simulator; the root crate's `bsmc::mcap_export` holds the real one).

use std::hint::black_box;
use std::io::Cursor;

use bsmc_core::Preset;
use bsmc_log::{
    AnyRecord, BackgroundLogger, Compression, ControlRecord, DeadzoneRecord, EstimatesRecord,
    FaultsRecord, FrictionRecord, LogOptions, LogSink, Logger, MeasurementRecord, PlantRecord,
    ReferenceRecord, TermsRecord,
};
use bsmc_sim::{run_with, RunOptions, Sample, Scenario};
use criterion::{criterion_group, criterion_main, Criterion};

const T_END: f64 = 20.0;

/// The Sample -> records mapping (reference derivatives left at 0: the
/// bench measures logging, not the reference).
fn records(s: &Sample) -> [AnyRecord; 5] {
    let control = ControlRecord {
        voltage: s.voltage,
        v_desired: s.v_d,
        v_unsaturated: s.v_unsat,
        terms: TermsRecord {
            backstepping: s.term_backstepping,
            sliding_mode: s.term_sliding_mode,
            fwnn: s.term_fwnn,
            friction: s.term_friction,
            deadzone: s.term_deadzone,
        },
        w1: s.e,
        w2: s.w2,
        s: s.s,
        friction_hat: s.friction_hat,
        faults: FaultsRecord {
            saturated: s.saturated != 0.0,
            rejected: s.fault != 0.0,
            ..Default::default()
        },
    };
    let estimates = EstimatesRecord {
        x1_hat: s.x1_hat,
        x2_hat: s.x2_hat,
        theta1_norm: None,
        theta2_norm: s.theta2_norm,
        deadzone: DeadzoneRecord {
            mr: s.mr,
            ml: s.ml,
            dmr: s.dmr,
            dml: s.dml,
        },
        friction: FrictionRecord {
            sigma0: s.sigma0,
            sigma3: s.sigma3,
            sigma4: s.sigma4,
            alpha: s.alpha,
            z: s.z_hat,
        },
    };
    [
        ReferenceRecord {
            y_d: s.y_d,
            y_d_dot: 0.0,
            y_d_ddot: 0.0,
        }
        .into(),
        MeasurementRecord { y: s.y }.into(),
        control.into(),
        estimates.into(),
        PlantRecord {
            q: s.q,
            v: s.v,
            z: s.z,
            friction: s.friction,
            d_v: s.d_v,
            v_dist: s.v_dist,
        }
        .into(),
    ]
}

fn log_sample<L: LogSink>(log: &mut L, s: &Sample) {
    let [r, m, c, e, p] = records(s);
    let (
        AnyRecord::Reference(r),
        AnyRecord::Measurement(m),
        AnyRecord::Control(c),
        AnyRecord::Estimates(e),
    ) = (r, m, c, e)
    else {
        unreachable!("records() order")
    };
    log.log_step_records(s.t, r, m, c, e).expect("log");
    log.log_any(s.t, &p).expect("log");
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
                let m = run_with(&scenario, Preset::Bsdfc, opts, |s| log_sample(&mut log, s))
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
            let m =
                run_with(&scenario, Preset::Bsdfc, opts, |s| log_sample(&mut log, s)).expect("run");
            log.write_summary(&m).expect("summary");
            black_box(log.finish().expect("finish").into_inner().len())
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
