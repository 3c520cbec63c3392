//! What MCAP logging adds to a closed-loop run.
//!
//! 20 s runs of `paper-sim` with BSDFC (10 000 control steps, 50 000
//! messages): `simulate` (the closed loop alone), `simulate+log/<codec>`
//! (every step logged on all five channels into memory by a `Logger` on the
//! loop's thread: the total work logging adds) and
//! `simulate+background-log/zstd` (a `BackgroundLogger` into memory: what
//! logging adds to the loop's wall-clock time when a second core is free)
//! `simulate+log-on-thread/zstd` (a `Logger` encoding on the loop's thread,
//! compressing and writing on a thread of its own: `compress_on_thread`),
//! and `simulate+log-on-thread/zstd/file`, the path `bsmc run --mcap` of a
//! simulated run takes (src/cli/run.rs, `RunLog`): `Logger::create` on a
//! file (a temporary renamed into place), `compress_on_thread`, the CLI's
//! options (chunks closed by size, no sync on finish), the run's metadata,
//! every step, the summary, `close`; `simulate+background-log/zstd/file`
//! the same behind a `BackgroundLogger` (`bsmc run --realtime --mcap`). `(simulate+log - simulate) /
//! simulate` is the cost of logging relative to the simulation. Each in the
//! default protobuf encoding, and `.../json` in the JSON one.
//!
//! `log_step/enqueue` is what the control thread pays per step with a
//! `BackgroundLogger`: queuing one step's five records as one command
//! (`log_step_and_plant`, what `bsmc run --mcap` queues), timed in batches the
//! queue holds without waiting for the writer (which is flushed between
//! batches, untimed). `log_step/inline-protobuf` is the same step logged by
//! a `Logger` on the caller's thread (encoding included, compression not:
//! `Compression::None`). Run: `cargo bench --bench logging`.
//!
//! The Sample -> record mapping is the simulator's own
//! (`bsmc_sim::mcap_export`), as `bsmc run --mcap` uses.

use std::hint::black_box;
use std::io::Cursor;

use bsmc_core::Preset;
use bsmc_log::{
    BackgroundLogger, Compression, Encoding, LogOptions, LogSink, Logger, QUEUE_CAPACITY,
};
use bsmc_sim::{run_with, RunOptions, Sample, Scenario};
use criterion::{criterion_group, criterion_main, Criterion};

const T_END: f64 = 20.0;

/// A `Write + Seek` that keeps nothing but its length: the per-step benches
/// log millions of steps, which a `Vec` would have to hold.
#[derive(Default)]
struct Discard {
    pos: u64,
    len: u64,
}

impl std::io::Write for Discard {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.pos += b.len() as u64;
        self.len = self.len.max(self.pos);
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl std::io::Seek for Discard {
    fn seek(&mut self, to: std::io::SeekFrom) -> std::io::Result<u64> {
        self.pos = match to {
            std::io::SeekFrom::Start(p) => p,
            std::io::SeekFrom::End(d) => self.len.saturating_add_signed(d),
            std::io::SeekFrom::Current(d) => self.pos.saturating_add_signed(d),
        };
        Ok(self.pos)
    }
}

fn log_sample<L: LogSink>(log: &mut L, scenario: &Scenario, s: &Sample) {
    bsmc_sim::log_sample(log, scenario, s).expect("log");
}

/// The 20 s run, every step logged, and its summary.
fn logged_run<L: LogSink>(log: &mut L, scenario: &Scenario, opts: RunOptions) {
    let m = run_with(scenario, Preset::Bsdfc, opts, |s| {
        log_sample(log, scenario, s)
    })
    .expect("run");
    log.write_summary_value(&serde_json::to_value(&m).expect("metrics"))
        .expect("summary");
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
    let cases = Compression::ALL
        .map(|c| (c, Encoding::Protobuf, format!("simulate+log/{c}")))
        .into_iter()
        .chain([(
            Compression::Zstd,
            Encoding::Json,
            "simulate+log/zstd/json".to_string(),
        )]);
    for (comp, encoding, name) in cases {
        g.bench_function(name, |b| {
            b.iter(|| {
                let mut log = Logger::new(
                    Cursor::new(Vec::with_capacity(16 << 20)),
                    LogOptions::new().compression(comp).encoding(encoding),
                )
                .expect("logger");
                logged_run(&mut log, &scenario, opts);
                black_box(log.finish().expect("finish").into_inner().len())
            })
        });
    }
    for (encoding, name) in [
        (Encoding::Protobuf, "simulate+background-log/zstd"),
        (Encoding::Json, "simulate+background-log/zstd/json"),
    ] {
        g.bench_function(name, |b| {
            b.iter(|| {
                let mut log = BackgroundLogger::new(
                    Cursor::new(Vec::with_capacity(16 << 20)),
                    LogOptions::new().encoding(encoding),
                )
                .expect("logger");
                logged_run(&mut log, &scenario, opts);
                black_box(log.finish().expect("finish").into_inner().len())
            })
        });
    }
    g.bench_function("simulate+log-on-thread/zstd", |b| {
        b.iter(|| {
            let mut log = Logger::new(
                Cursor::new(Vec::with_capacity(16 << 20)),
                LogOptions::new().flush_interval(std::time::Duration::MAX),
            )
            .expect("logger");
            log.compress_on_thread().expect("thread");
            logged_run(&mut log, &scenario, opts);
            black_box(log.finish().expect("finish").into_inner().len())
        })
    });
    // what `bsmc run --mcap FILE` does (src/cli/run.rs, a simulated run),
    // into a file
    let dir = std::env::temp_dir().join(format!("bsmc-bench-logging-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("run.mcap");
    // the same into a file behind a BackgroundLogger: what `bsmc run
    // --realtime --mcap` uses, and a simulated run used before
    g.bench_function("simulate+background-log/zstd/file", |b| {
        b.iter(|| {
            let options = LogOptions::new()
                .flush_interval(std::time::Duration::MAX)
                .sync_on_finish(false);
            let mut log = BackgroundLogger::create(&path, options).expect("logger");
            let m = bsmc_sim::run_logged(&scenario, Preset::Bsdfc, opts, &mut log, |s| {
                black_box(s);
            })
            .expect("run");
            log.close().expect("close");
            black_box(m)
        })
    });
    g.bench_function("simulate+log-on-thread/zstd/file", |b| {
        b.iter(|| {
            let options = LogOptions::new()
                .flush_interval(std::time::Duration::MAX)
                .sync_on_finish(false);
            let mut log = Logger::create(&path, options).expect("logger");
            log.compress_on_thread().expect("thread");
            let m = bsmc_sim::run_logged(&scenario, Preset::Bsdfc, opts, &mut log, |s| {
                black_box(s);
            })
            .expect("run");
            log.close().expect("close");
            black_box(m)
        })
    });
    let _ = std::fs::remove_dir_all(&dir);
    g.finish();

    // one step's records, as the simulator's samples give them
    let mut records = Vec::new();
    run_with(&scenario, Preset::Bsdfc, opts, |s| {
        records.push(bsmc_sim::records_from_sample(&scenario, s));
    })
    .expect("run");
    let step = |log: &mut dyn FnMut(f64, &bsmc_sim::StepRecords), k: usize| {
        let r = &records[k % records.len()];
        log(k as f64 * 0.002, r);
    };
    let mut g = c.benchmark_group("log_step");
    g.bench_function("enqueue", |b| {
        let mut log = BackgroundLogger::new(Discard::default(), LogOptions::new()).expect("logger");
        let mut k = 0usize;
        b.iter_custom(|iters| {
            let mut total = std::time::Duration::ZERO;
            let mut left = iters;
            // one command a step (what `log_sample` queues): a batch never
            // fills the queue
            let batch = (QUEUE_CAPACITY - 8) as u64;
            while left > 0 {
                let n = left.min(batch);
                let start = std::time::Instant::now();
                for _ in 0..n {
                    step(
                        &mut |t, r| {
                            log.log_step_and_plant(t, r).expect("queued");
                        },
                        k,
                    );
                    k += 1;
                }
                total += start.elapsed();
                log.flush().expect("flush");
                left -= n;
            }
            total
        });
    });
    g.bench_function("inline-protobuf", |b| {
        let mut log = Logger::new(
            Discard::default(),
            LogOptions::new().compression(Compression::None),
        )
        .expect("logger");
        let mut k = 0usize;
        b.iter(|| {
            step(
                &mut |t, r| {
                    log.log_step_records(t, r.reference, r.measurement, r.control, r.estimates)
                        .expect("logged");
                    log.log(t, &r.plant).expect("logged");
                },
                k,
            );
            k += 1;
        });
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
