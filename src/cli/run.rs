//! `bsmc run`: one closed loop, printed, and optionally recorded (CSV),
//! logged (MCAP), served live (Foxglove) and paced in real time.

use super::*;
use bsmc_log::{
    AnyRecord, ControlRecord, EstimatesRecord, LogSink, Logger, MeasurementRecord, ReferenceRecord,
    RunInfo, StepRecords,
};

pub(super) fn cmd_run(a: RunArgs) -> Result<(), BoxError> {
    let scenario = load_scenario(&a.scenario.scenario, &a.scenario.set)?;
    let law: bsmc_sim::LoopLaw = a
        .preset
        .parse()
        .map_err(|e| format!("--preset {}: {e}", a.preset))?;
    if let (Some(csv), Some(mcap)) = (&a.csv, &a.mcap) {
        if same_file(csv, mcap) {
            return Err(format!(
                "--csv {} and --mcap {} are the same file: give each output its own path",
                csv.display(),
                mcap.display()
            )
            .into());
        }
    }
    // Ctrl-C / SIGTERM stop the loop at the next control step (see run_instrumented).
    interrupt::defer();
    let (metrics, recording, live) = run_instrumented(&a, &scenario, law)?;
    write_outputs(&a, &scenario, &metrics, recording.as_ref())?;
    if let Some(l) = live {
        // --live-keep: every output is written; serve until Ctrl-C
        eprintln!(
            "live: the run is over; still serving on ws://{} until Ctrl-C",
            l.local_addr()
        );
        while !interrupt::requested() {
            std::thread::sleep(Duration::from_millis(50));
        }
        l.stop();
        eprintln!("live: stopped");
    }
    Ok(())
}

/// A run's `--csv` file and its metrics on stdout (`--json` or the table).
fn write_outputs(
    a: &RunArgs,
    scenario: &bsmc_sim::Scenario,
    metrics: &Metrics,
    recording: Option<&Recording>,
) -> Result<(), BoxError> {
    if let (Some(path), Some(rec)) = (&a.csv, recording) {
        write_csv(path, rec).map_err(|e| format!("--csv {}: {e}", path.display()))?;
    }
    if a.json {
        outln!("{}", serde_json::to_string(metrics)?);
    } else {
        print_table(&scenario.name, std::slice::from_ref(metrics));
    }
    Ok(())
}

/// Two paths name one file (the same path, or the same file through another
/// spelling of its directory).
pub(super) fn same_file(a: &Path, b: &Path) -> bool {
    fn resolved(p: &Path) -> Option<PathBuf> {
        let dir = match p.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        Some(std::fs::canonicalize(dir).ok()?.join(p.file_name()?))
    }
    a == b || matches!((resolved(a), resolved(b)), (Some(x), Some(y)) if x == y)
}

/// `run`: the loop of a preset or a baseline (`run_law_with_stop`), each
/// instant recorded (for --csv),
/// logged (with --mcap, on the logger's writer thread) and, in real time,
/// released at its wall-clock instant. The loop stops at the first log
/// failure, and at the next control step after an interrupt: the MCAP log
/// is then finished (summary section, footer) with `interrupted = true` in
/// its `bsmc.summary`, and the run returns [`Interrupted`].
pub(super) fn run_instrumented(
    a: &RunArgs,
    scenario: &bsmc_sim::Scenario,
    law: bsmc_sim::LoopLaw,
) -> Result<(Metrics, Option<Recording>, Option<LiveServer>), BoxError> {
    let opts = RunOptions {
        t_end: a.t_end,
        record: false,
    };
    // checked against the recording budget and allocated once, in full
    let mut recording = match &a.csv {
        Some(_) => Some(Recording::try_for(scenario, a.t_end)?),
        None => None,
    };
    let realtime = a.realtime;
    // one clock for the file and the live view
    let log_start = LogStart::UnixNs(a.log_start.resolve());
    let mut live = match a.live {
        Some(addr) => {
            let server =
                LiveServer::start(addr, log_start).map_err(|e| format!("--live {addr}: {e}"))?;
            eprintln!(
                "live: serving on ws://{} (Foxglove: Open connection -> Foxglove WebSocket)",
                server.local_addr()
            );
            Some(server)
        }
        None => None,
    };
    let mut live_failed: Option<LogError> = None;
    // the instant to the live view (a failure stops the run, as a log's does)
    let mut serve = |s: &bsmc_sim::Sample| -> ControlFlow<()> {
        if let Some(l) = live.as_mut() {
            if let Err(e) = log_sample(l, scenario, s) {
                live_failed = Some(e);
                return ControlFlow::Break(());
            }
        }
        ControlFlow::Continue(())
    };
    let start = Instant::now();
    let mut per_sample = |s: &bsmc_sim::Sample| {
        if let Some(r) = recording.as_mut() {
            r.push(s);
        }
    };
    // Sleeps until the instant's wall-clock time (an absolute schedule: no
    // drift), and counts the steps that came later than the controller's
    // period tolerance allows (an overrun: the loop could not keep up).
    let dt = scenario.controller.dt_secs;
    let late_by = Duration::from_secs_f64(dt * bsmc_core::PERIOD_TOLERANCE);
    let overruns = std::cell::Cell::new((0u64, Duration::ZERO));
    let pace = |s: &bsmc_sim::Sample| {
        if realtime {
            let due = start + Duration::from_secs_f64(s.t.max(0.0));
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            } else if now - due > late_by {
                let (n, worst) = overruns.get();
                overruns.set((n + 1, worst.max(now - due)));
            }
        }
    };
    let metrics = match &a.mcap {
        Some(path) => {
            let compression = Compression::from(a.mcap_compression);
            let mut options = LogOptions::new()
                .encoding(a.log_encoding.into())
                .compression(compression)
                .start(log_start)
                .publish_time(if realtime {
                    PublishTime::WallClock
                } else {
                    PublishTime::LogTime
                });
            // a killed run's log left at this path (a live run's data exists
            // nowhere else) is set aside, not replaced
            match bsmc_log::set_aside_killed_log(path) {
                Ok(Some(aside)) => eprintln!(
                    "bsmc: a killed run's log was left at this path; kept as {} \
                     ({} makes it whole)",
                    aside.display(),
                    bsmc_log::recover_hint(&aside, std::path::Path::new("OUT.mcap"))
                ),
                Ok(None) => {}
                Err(e) => return Err(format!("--mcap {}: {e}", path.display()).into()),
            }
            if !realtime {
                // chunks closed by size only: the file depends on the run
                // alone, not on how fast the writer thread got through it
                options = options.flush_interval(std::time::Duration::MAX);
                // a simulated run can be run again: no sync to disk on
                // finish (it was a third of the run's time)
                options = options.sync_on_finish(false);
            } else {
                // a live run cannot be run again: a failed write keeps what
                // was flushed, for `bsmc recover`
                options = options.keep_partial_on_error(true);
            }
            // LogError::Create names the path itself
            let mut log =
                RunLog::create(path, options, realtime).map_err(|e| format!("--mcap {e}"))?;
            if let Err(e) = log.write_run_info(&run_info(scenario, law, opts)?) {
                drop(log);
                return Err(mcap_failure(path, e).into());
            }
            let mut failed: Option<LogError> = None;
            let m = bsmc_sim::run_law_with_stop(scenario, law, opts, |s| {
                // pace first, so each step is queued at its wall-clock instant
                pace(s);
                serve(s)?;
                if let Err(e) = log_sample(&mut log, scenario, s) {
                    failed = Some(e);
                    return ControlFlow::Break(());
                }
                per_sample(s);
                stop_if_interrupted()
            })?;
            if let Some(e) = failed {
                drop(log);
                return Err(mcap_failure(path, e).into());
            }
            let live_error = live_failed.take();
            // read once: the mark in the file and the exit status agree; a
            // failed live view stopped the run, but the file is fine: it is
            // finished, marked interrupted, as a stopped run's is
            let interrupted = interrupt::requested() || live_error.is_some();
            let mut entries = bsmc_log::summary_entries(&m).map_err(|e| format!("--mcap: {e}"))?;
            if interrupted {
                // only then: a finished run's file is what run_logged and
                // Python's Run.to_mcap write
                entries.insert("interrupted".into(), "true".into());
            }
            if let Err(e) = log.write_metadata(bsmc_log::METADATA_SUMMARY, entries) {
                drop(log);
                return Err(mcap_failure(path, e).into());
            }
            log.close().map_err(|e| mcap_failure(path, e))?;
            if let Some(e) = live_error {
                return Err(format!(
                    "--live: {e}; {} is complete up to there (after {} steps), \
                     its bsmc.summary marked interrupted",
                    path.display(),
                    m.steps
                )
                .into());
            }
            if interrupted {
                return Err(Box::new(Interrupted(format!(
                    "stopped after {} steps ({:.3} s); {} is complete up to there, \
                     its bsmc.summary marked interrupted; nothing else written",
                    m.steps,
                    m.duration_secs,
                    path.display()
                ))));
            }
            m
        }
        None => bsmc_sim::run_law_with_stop(scenario, law, opts, |s| {
            pace(s);
            serve(s)?;
            per_sample(s);
            stop_if_interrupted()
        })?,
    };
    report_overruns(realtime, overruns.get(), metrics.steps, dt);
    if let Some(e) = live_failed {
        return Err(format!("--live: {e}").into());
    }
    // the run is over: close the clients' connections (with --live-keep,
    // after the outputs, at Ctrl-C)
    let mut kept = None;
    if let Some(l) = live.take() {
        if l.dropped() > 0 {
            eprintln!(
                "live: {} records not served (the view fell behind; a --mcap file has them all)",
                l.dropped()
            );
        }
        if a.live_keep && !interrupt::requested() {
            kept = Some(l);
        } else {
            l.stop();
        }
    }
    if interrupt::requested() {
        return Err(Box::new(Interrupted(format!(
            "stopped after {} steps ({:.3} s); nothing written",
            metrics.steps, metrics.duration_secs
        ))));
    }
    Ok((metrics, recording, kept))
}

/// After a `--realtime` run: how many steps started later than the period
/// tolerance (`bsmc_core::PERIOD_TOLERANCE` of `dt`) allows, and the worst.
fn report_overruns(realtime: bool, (late, worst): (u64, Duration), steps: u64, dt: f64) {
    if !realtime {
        return;
    }
    if late == 0 {
        eprintln!(
            "realtime: every one of {steps} steps on time (within {:.0} % of the {:.3} ms period)",
            100.0 * bsmc_core::PERIOD_TOLERANCE,
            1e3 * dt
        );
    } else {
        eprintln!(
            "realtime: {late} of {steps} steps overran (started more than {:.0} % of the {:.3} ms \
             period late; worst {:.3} ms): this machine did not keep the loop's period",
            100.0 * bsmc_core::PERIOD_TOLERANCE,
            1e3 * dt,
            1e3 * worst.as_secs_f64()
        );
    }
}

/// The one-line error of a failed `--mcap` log, once the logger is gone:
/// the path keeps its old content; the temporary a live run keeps (with
/// what it flushed, see `LogOptions::keep_partial_on_error`) is named with
/// the command that recovers it. A simulated run's temporary is removed.
pub(super) fn mcap_failure(path: &Path, e: LogError) -> String {
    let partial = bsmc_log::partial_path(path);
    if partial.exists() {
        format!(
            "--mcap {}: {e}; what was flushed before is in {} ({} makes it a complete file)",
            path.display(),
            partial.display(),
            bsmc_log::recover_hint(&partial, path)
        )
    } else {
        format!("--mcap {}: {e}", path.display())
    }
}

pub(super) fn stop_if_interrupted() -> ControlFlow<()> {
    if interrupt::requested() {
        ControlFlow::Break(())
    } else {
        ControlFlow::Continue(())
    }
}

/// The `--mcap` logger. A simulated run has no deadline: it encodes the
/// records on its own thread and compresses and writes them on a second
/// ([`Logger::compress_on_thread`]; the first compresses a chunk itself
/// when the second falls behind), so that the work splits over two cores
/// (a 20 s `paper-sim` run logs in 1.35x to 2.0x the unlogged run's time,
/// as the shared host's load goes; with the encoding on the writer thread
/// too, that thread had more work than the simulation and the run waited
/// for it). A real-time run keeps its
/// loop's thread to copying records ([`BackgroundLogger`]).
// one per run, on the stack: its size does not matter
#[allow(clippy::large_enum_variant)]
enum RunLog {
    Simulated(Logger<AtomicFile>),
    Realtime(BackgroundLogger<AtomicFile>),
}

impl RunLog {
    fn create(path: &Path, options: LogOptions, realtime: bool) -> Result<Self, LogError> {
        if realtime {
            return BackgroundLogger::create(path, options).map(RunLog::Realtime);
        }
        let mut log = Logger::create(path, options)?;
        if let Err(e) = log.compress_on_thread() {
            // the logger is whole: it writes on this thread instead
            eprintln!("bsmc: --mcap: {e}; compressing on the run's thread");
        }
        Ok(RunLog::Simulated(log))
    }

    fn write_metadata(
        &mut self,
        name: &str,
        entries: std::collections::BTreeMap<String, String>,
    ) -> Result<(), LogError> {
        match self {
            RunLog::Simulated(l) => l.write_metadata(name, entries),
            RunLog::Realtime(l) => l.write_metadata(name, entries),
        }
    }

    fn close(self) -> Result<(), LogError> {
        match self {
            RunLog::Simulated(l) => l.close(),
            RunLog::Realtime(l) => l.close(),
        }
    }
}

impl LogSink for RunLog {
    fn log_any(&mut self, t_secs: f64, record: &AnyRecord) -> Result<(), LogError> {
        match self {
            RunLog::Simulated(l) => LogSink::log_any(l, t_secs, record),
            RunLog::Realtime(l) => LogSink::log_any(l, t_secs, record),
        }
    }
    fn log_step_records(
        &mut self,
        t_secs: f64,
        reference: ReferenceRecord,
        measurement: MeasurementRecord,
        control: ControlRecord,
        estimates: EstimatesRecord,
    ) -> Result<(), LogError> {
        match self {
            RunLog::Simulated(l) => {
                l.log_step_records(t_secs, reference, measurement, control, estimates)
            }
            RunLog::Realtime(l) => {
                l.log_step_records(t_secs, reference, measurement, control, estimates)
            }
        }
    }
    fn log_step_and_plant(&mut self, t_secs: f64, r: &StepRecords) -> Result<(), LogError> {
        match self {
            RunLog::Simulated(l) => l.log_step_and_plant(t_secs, r),
            RunLog::Realtime(l) => l.log_step_and_plant(t_secs, r),
        }
    }
    fn write_run_info(&mut self, info: &RunInfo) -> Result<(), LogError> {
        match self {
            RunLog::Simulated(l) => LogSink::write_run_info(l, info),
            RunLog::Realtime(l) => LogSink::write_run_info(l, info),
        }
    }
    fn write_summary_value(&mut self, metrics: &serde_json::Value) -> Result<(), LogError> {
        match self {
            RunLog::Simulated(l) => l.write_summary_value(metrics),
            RunLog::Realtime(l) => l.write_summary_value(metrics),
        }
    }
}
