//! Command definitions and their execution.

use std::io::{BufWriter, Write};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use bsmc::interrupt::{self, Interrupted};
use bsmc::{load_scenario, parse_presets, Preset};
use bsmc_log::{
    AtomicFile, BackgroundLogger, Compression, Encoding, LiveServer, LogError, LogOptions,
    LogStart, PublishTime,
};
use bsmc_sim::{log_sample, run_info};
use bsmc_sim::{run, run_with_stop, Metrics, Recording, RunOptions};
use clap::{Args, Parser, Subcommand};
use rayon::prelude::*;

/// `println!` that checks the write: a closed stdout (a broken pipe, e.g.
/// piped into `head`) ends the process quietly with status 0, as for other
/// Unix tools; any other failure (a full disk, `/dev/full`) ends it with
/// status 1 and the OS error on stderr.
macro_rules! outln {
    ($($t:tt)*) => { write_out(format_args!("{}\n", format_args!($($t)*))) };
}

/// `print!` with the same broken-pipe handling as [`outln!`].
macro_rules! out {
    ($($t:tt)*) => { write_out(format_args!($($t)*)) };
}

fn write_out(args: std::fmt::Arguments<'_>) {
    let mut o = std::io::stdout().lock();
    match o.write_fmt(args).and_then(|()| o.flush()) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => std::process::exit(0),
        Err(e) => {
            eprintln!("error: stdout: {e}");
            std::process::exit(1);
        }
    }
}

/// Adaptive backstepping sliding-mode control (Han & Lee 2013) on a simulated Scorbot link.
#[derive(Parser, Debug)]
#[command(name = "bsmc", version, about, long_about = None, arg_required_else_help = true)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// List the shipped scenarios, or show one with every default resolved.
    Scenarios(ScenariosArgs),
    /// Run one closed loop and print its metrics.
    Run(RunArgs),
    /// Run several presets on one scenario in parallel and print a table.
    Compare(CompareArgs),
    /// Run a one-parameter sweep in parallel.
    Sweep(SweepArgs),
    /// Run every paper scenario with all five presets and write a report with figures.
    Reproduce(ReproduceArgs),
    /// Will these gains be stable at this sample period? Linearised-loop analysis, no simulation.
    Analyze(AnalyzeArgs),
    /// Rewrite a killed MCAP log (no summary, no footer) as a complete file.
    ///
    /// A `bsmc run --mcap DIR/NAME` that was killed leaves its data in
    /// `DIR/.NAME.partial`: `bsmc recover DIR/.NAME.partial DIR/NAME` writes
    /// every intact message, channel, schema and metadata record to
    /// `DIR/NAME` (plus a `bsmc.recovered` metadata record) and removes the
    /// partial file.
    Recover(RecoverArgs),
}

#[derive(Args, Debug)]
struct RecoverArgs {
    /// The killed log (e.g. `.NAME.partial`).
    input: PathBuf,
    /// Where to write the complete file.
    output: PathBuf,
}

#[derive(Args, Debug)]
struct ScenariosArgs {
    #[command(subcommand)]
    action: Option<ScenariosAction>,
}

#[derive(Subcommand, Debug)]
enum ScenariosAction {
    /// Print the reference of every scenario key (Markdown: type, default,
    /// meaning), generated from the schema; `docs/SCENARIOS.md` is this output.
    Keys,
    /// Print a scenario as TOML with every key set (defaults resolved, `--set`
    /// applied): a complete file to copy and edit; run as a scenario it gives
    /// the same results.
    Show {
        /// Shipped scenario name or path to a TOML file.
        scenario: String,
        /// Override a field first (as for `run`). Repeatable.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
}

/// `--t-end`: a duration in (0, MAX_DURATION_SECS] s (negative numbers are
/// parsed as values, so `--t-end -5` is named as a bad duration).
fn parse_t_end(text: &str) -> Result<f64, String> {
    let max = bsmc_sim::MAX_DURATION_SECS;
    match text.trim().parse::<f64>() {
        Ok(t) if t.is_finite() && t > 0.0 && t <= max => Ok(t),
        Ok(_) => Err(format!("must be a duration in (0, {max}] s")),
        Err(_) => Err("not a number (a duration in seconds)".into()),
    }
}

fn parse_log_start(text: &str) -> Result<LogStart, String> {
    text.parse::<LogStart>().map_err(|_| {
        "expected `now` or a UNIX time in seconds in [0, 1.8e10) (e.g. 0 or 1700000000)".into()
    })
}

/// Chunk compression of an MCAP log.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum Codec {
    /// No compression.
    None,
    /// LZ4 frames (fast).
    Lz4,
    /// Zstandard (smaller; the default).
    Zstd,
}

impl From<Codec> for Compression {
    fn from(c: Codec) -> Self {
        match c {
            Codec::None => Compression::None,
            Codec::Lz4 => Compression::Lz4,
            Codec::Zstd => Compression::Zstd,
        }
    }
}

/// `--log-encoding`.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum LogEncoding {
    /// Protobuf messages, FileDescriptorSet schemas (the default: compact,
    /// decoded natively by Foxglove and the official MCAP readers).
    Protobuf,
    /// JSON messages, JSON Schemas (for plain text tools).
    Json,
}

impl From<LogEncoding> for Encoding {
    fn from(e: LogEncoding) -> Self {
        match e {
            LogEncoding::Protobuf => Encoding::Protobuf,
            LogEncoding::Json => Encoding::Json,
        }
    }
}

#[derive(Args, Debug, Clone)]
struct ScenarioArgs {
    /// Shipped scenario name (see `bsmc scenarios`) or path to a TOML file.
    #[arg(long, short = 's', default_value = "paper-sim")]
    scenario: String,
    /// Override a scenario field: dotted key as in the TOML files (e.g. `gains.c1=30`,
    /// `plant.v_s=0.01`, `controller.damping_scale=1`). Repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
}

#[derive(Args, Debug)]
struct RunArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Controller preset: bc, bsc, bsdc, bdfc or bsdfc.
    #[arg(long, short = 'p', default_value = "bsdfc")]
    preset: String,
    /// Simulated duration (s), overriding the scenario's.
    #[arg(long, value_name = "SECS", allow_negative_numbers = true, value_parser = parse_t_end)]
    t_end: Option<f64>,
    /// Write every control instant as CSV.
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
    /// Print the metrics as one JSON object.
    #[arg(long)]
    json: bool,
    /// Write the run as an MCAP log (channels `/bsmc/reference`,
    /// `/bsmc/measurement`, `/bsmc/control`, `/bsmc/estimates`, `/bsmc/plant`,
    /// protobuf by default; crash-safe: chunks <= 256 KiB and, with
    /// --realtime, a flush at least every 0.5 s).
    #[arg(long, value_name = "FILE", group = "sink")]
    mcap: Option<PathBuf>,
    /// Chunk compression of the --mcap log.
    #[arg(
        long,
        value_name = "CODEC",
        value_enum,
        default_value = "zstd",
        requires = "mcap"
    )]
    mcap_compression: Codec,
    /// Message encoding of the --mcap log: `protobuf` (FileDescriptorSet
    /// schemas) or `json` (JSON Schemas; a non-finite value is `null`).
    #[arg(
        long,
        value_name = "ENCODING",
        value_enum,
        default_value = "protobuf",
        requires = "mcap"
    )]
    log_encoding: LogEncoding,
    /// Where the clock of the --mcap log and the --live messages starts:
    /// `now` (the run's wall-clock start, so Foxglove shows when it ran) or
    /// a UNIX time in seconds (`0`: log time = simulated time; any fixed
    /// value: identical simulated runs write byte-identical files; with
    /// --realtime the timed flushes make chunk boundaries differ). Message
    /// log time = start + t.
    #[arg(
        long,
        value_name = "now|SECS",
        default_value = "now",
        value_parser = parse_log_start,
        requires = "sink"
    )]
    log_start: LogStart,
    /// Serve the run live to Foxglove over its WebSocket protocol on ADDR
    /// (default 127.0.0.1:8765; in Foxglove: Open connection -> Foxglove
    /// WebSocket -> ws://ADDR): the --mcap log's channels and protobuf
    /// messages, while the run lasts. Needs --realtime.
    #[arg(
        long,
        value_name = "ADDR",
        num_args = 0..=1,
        default_missing_value = "127.0.0.1:8765",
        requires = "realtime",
        group = "sink"
    )]
    live: Option<std::net::SocketAddr>,
    /// Pace the loop to wall-clock time (one control period per period, as a
    /// live controller runs); with --mcap, each message's publish time is the
    /// wall clock.
    #[arg(long)]
    realtime: bool,
}

#[derive(Args, Debug)]
struct CompareArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Comma-separated presets (default: all five).
    #[arg(long, value_delimiter = ',')]
    presets: Option<Vec<String>>,
    /// Simulated duration (s), overriding the scenario's.
    #[arg(long, value_name = "SECS", allow_negative_numbers = true, value_parser = parse_t_end)]
    t_end: Option<f64>,
    /// Print JSON: {"scenario": ..., "results": [...]}.
    #[arg(long)]
    json: bool,
}

#[derive(Args, Debug)]
struct SweepArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Controller preset.
    #[arg(long, short = 'p', default_value = "bsdfc")]
    preset: String,
    /// The dotted key to sweep (same keys as --set).
    #[arg(long, value_name = "KEY")]
    param: String,
    /// Comma-separated values.
    #[arg(long, value_delimiter = ',', required = true)]
    values: Vec<String>,
    /// Simulated duration (s), overriding the scenario's.
    #[arg(long, value_name = "SECS", allow_negative_numbers = true, value_parser = parse_t_end)]
    t_end: Option<f64>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args, Debug)]
struct ReproduceArgs {
    /// Output directory (REPORT.md, results.json, figures/, logs/).
    #[arg(long, default_value = "results")]
    out: PathBuf,
    /// Do not write the MCAP logs (logs/, about 140 MB).
    #[arg(long)]
    no_logs: bool,
}

#[derive(Args, Debug)]
struct AnalyzeArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Controller preset.
    #[arg(long, short = 'p', default_value = "bsdfc")]
    preset: String,
    /// Print the analysis as one JSON object.
    #[arg(long)]
    json: bool,
    /// A stability map axis `KEY=A:B:N` (N points from A to B); give two
    /// (x, then y) to draw the spectral radius over both as SVG.
    #[arg(long = "grid", value_name = "KEY=A:B:N")]
    grid: Vec<String>,
    /// Where to write the stability map.
    #[arg(long, value_name = "FILE", default_value = "stability-map.svg")]
    out: PathBuf,
}

type BoxError = Box<dyn std::error::Error + Send + Sync>;

pub fn execute(cli: Cli) -> Result<(), BoxError> {
    match cli.command {
        Command::Scenarios(ScenariosArgs { action: None }) => {
            for name in bsmc_sim::Scenario::shipped_names() {
                let s = bsmc_sim::Scenario::load(name)?;
                outln!("{name:<38} {}", s.description);
            }
            Ok(())
        }
        Command::Scenarios(ScenariosArgs {
            action: Some(ScenariosAction::Keys),
        }) => {
            out!("{}", bsmc_sim::key_reference_markdown());
            Ok(())
        }
        Command::Scenarios(ScenariosArgs {
            action: Some(ScenariosAction::Show { scenario, set }),
        }) => {
            let s = load_scenario(&scenario, &set)?;
            out!("{}", s.to_toml()?);
            Ok(())
        }
        Command::Run(a) => cmd_run(a),
        Command::Compare(a) => cmd_compare(a),
        Command::Sweep(a) => cmd_sweep(a),
        Command::Analyze(a) => cmd_analyze(a),
        Command::Recover(a) => {
            let r = bsmc_log::recover(&a.input, &a.output)?;
            outln!(
                "{}: {} messages on {} channels, metadata [{}]{}",
                a.output.display(),
                r.messages,
                r.channels,
                r.metadata.join(", "),
                r.tail.map_or_else(String::new, |t| format!(
                    "; the input's tail was dropped ({t})"
                ))
            );
            Ok(())
        }
        Command::Reproduce(a) => {
            interrupt::defer();
            let options = bsmc::reproduce::Options {
                progress: bsmc::reproduce::Progress::auto(),
                logs: !a.no_logs,
            };
            let summary = bsmc::reproduce::reproduce(&a.out, options)?;
            outln!("{summary}");
            Ok(())
        }
    }
}

fn cmd_run(a: RunArgs) -> Result<(), BoxError> {
    let scenario = load_scenario(&a.scenario.scenario, &a.scenario.set)?;
    let preset: Preset = a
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
    let (metrics, recording) = run_instrumented(&a, &scenario, preset)?;
    if let (Some(path), Some(rec)) = (&a.csv, &recording) {
        write_csv(path, rec).map_err(|e| format!("--csv {}: {e}", path.display()))?;
    }
    if a.json {
        outln!("{}", serde_json::to_string(&metrics)?);
    } else {
        print_table(&scenario.name, std::slice::from_ref(&metrics));
    }
    Ok(())
}

/// Two paths name one file (the same path, or the same file through another
/// spelling of its directory).
fn same_file(a: &Path, b: &Path) -> bool {
    fn resolved(p: &Path) -> Option<PathBuf> {
        let dir = match p.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        Some(std::fs::canonicalize(dir).ok()?.join(p.file_name()?))
    }
    a == b || matches!((resolved(a), resolved(b)), (Some(x), Some(y)) if x == y)
}

/// `run`: the loop through `run_with_stop`, each instant recorded (for --csv),
/// logged (with --mcap, on the logger's writer thread) and, in real time,
/// released at its wall-clock instant. The loop stops at the first log
/// failure, and at the next control step after an interrupt: the MCAP log
/// is then finished (summary section, footer) with `interrupted = true` in
/// its `bsmc.summary`, and the run returns [`Interrupted`].
fn run_instrumented(
    a: &RunArgs,
    scenario: &bsmc_sim::Scenario,
    preset: Preset,
) -> Result<(Metrics, Option<Recording>), BoxError> {
    let opts = RunOptions {
        t_end: a.t_end,
        record: false,
    };
    // checked against the recording budget and allocated once, in full
    let mut recording = match &a.csv {
        Some(_) => Some(Recording::try_with_capacity(
            scenario.budget(a.t_end, true)?.control_steps,
        )?),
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
    // Sleeps until the instant's wall-clock time (an absolute schedule: no drift).
    let pace = |s: &bsmc_sim::Sample| {
        if realtime {
            let due = start + Duration::from_secs_f64(s.t.max(0.0));
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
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
            if !realtime {
                // chunks closed by size only: the file depends on the run
                // alone, not on how fast the writer thread got through it
                options = options.flush_interval(std::time::Duration::MAX);
            }
            let log_err = |e: LogError| format!("--mcap {}: {e}", path.display());
            // LogError::Create names the path itself
            let mut log =
                BackgroundLogger::create(path, options).map_err(|e| format!("--mcap {e}"))?;
            log.write_run_info(&run_info(scenario, preset, opts)?)
                .map_err(log_err)?;
            let mut failed: Option<LogError> = None;
            let m = run_with_stop(scenario, preset, opts, |s| {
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
                // dropping the logger removes its temporary: the path keeps its old content
                return Err(log_err(e).into());
            }
            if let Some(e) = live_failed.take() {
                // as a log failure: no file
                return Err(format!("--live: {e}").into());
            }
            // read once: the mark in the file and the exit status agree
            let interrupted = interrupt::requested();
            let mut entries = bsmc_log::summary_entries(&m).map_err(log_err)?;
            if interrupted {
                // only then: a finished run's file is what run_logged and
                // Python's Run.to_mcap write
                entries.insert("interrupted".into(), "true".into());
            }
            log.write_metadata(bsmc_log::METADATA_SUMMARY, entries)
                .map_err(log_err)?;
            log.close().map_err(log_err)?;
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
        None => run_with_stop(scenario, preset, opts, |s| {
            pace(s);
            serve(s)?;
            per_sample(s);
            stop_if_interrupted()
        })?,
    };
    if let Some(e) = live_failed {
        return Err(format!("--live: {e}").into());
    }
    // the run is over: close the clients' connections
    if let Some(l) = live.take() {
        l.stop();
    }
    if interrupt::requested() {
        return Err(Box::new(Interrupted(format!(
            "stopped after {} steps ({:.3} s); nothing written",
            metrics.steps, metrics.duration_secs
        ))));
    }
    Ok((metrics, recording))
}

fn stop_if_interrupted() -> ControlFlow<()> {
    if interrupt::requested() {
        ControlFlow::Break(())
    } else {
        ControlFlow::Continue(())
    }
}

fn cmd_compare(a: CompareArgs) -> Result<(), BoxError> {
    let scenario = load_scenario(&a.scenario.scenario, &a.scenario.set)?;
    let presets = match &a.presets {
        Some(list) => parse_presets(list)?,
        None => Preset::ALL.to_vec(),
    };
    let results: Result<Vec<Metrics>, _> = presets
        .par_iter()
        .map(|p| {
            run(
                &scenario,
                *p,
                RunOptions {
                    t_end: a.t_end,
                    record: false,
                },
            )
            .map(|r| r.metrics)
        })
        .collect();
    let results = results?;
    if a.json {
        let v = serde_json::json!({ "scenario": scenario.name, "results": results });
        outln!("{}", serde_json::to_string(&v)?);
    } else {
        print_table(&scenario.name, &results);
    }
    Ok(())
}

fn cmd_sweep(a: SweepArgs) -> Result<(), BoxError> {
    let base = load_scenario(&a.scenario.scenario, &a.scenario.set)?;
    let preset: Preset = a
        .preset
        .parse()
        .map_err(|e| format!("--preset {}: {e}", a.preset))?;
    let mut variants = Vec::new();
    for v in &a.values {
        let mut s = base.clone();
        s.set(&a.param, v).map_err(|e| match e {
            // the value came from --values, not from a --set
            bsmc_sim::SimError::BadSet { key, message } => {
                format!("--values {v:?} (for --param {key}): {message}")
            }
            other => other.to_string(),
        })?;
        variants.push((v.clone(), s));
    }
    // the first failing run stops the sweep (rayon starts no further run)
    // and is named: index, scenario, preset, value
    let results: Result<Vec<(String, Metrics)>, String> = variants
        .par_iter()
        .enumerate()
        .map(|(i, (v, s))| {
            run(
                s,
                preset,
                RunOptions {
                    t_end: a.t_end,
                    record: false,
                },
            )
            .map(|r| (v.clone(), r.metrics))
            .map_err(|e| {
                format!(
                    "runs[{i}] (scenario {}, preset {preset}, {} = {v}): {e}",
                    base.name, a.param
                )
            })
        })
        .collect();
    let results = results?;
    if a.json {
        let rows: Vec<_> = results
            .iter()
            .map(|(v, m)| serde_json::json!({ "value": v, "metrics": m }))
            .collect();
        let out = serde_json::json!({ "scenario": base.name, "preset": preset.name(), "param": a.param, "results": rows });
        outln!("{}", serde_json::to_string(&out)?);
    } else {
        outln!("sweep of {} on {} with {}", a.param, base.name, preset);
        outln!(
            "{:>14} {:>14} {:>14} {:>12} {:>9}",
            a.param.rsplit('.').next().unwrap_or(&a.param),
            "rms_err_rad",
            "max_err_rad",
            "chatter_V",
            "diverged"
        );
        for (v, m) in &results {
            outln!(
                "{:>14} {:>14} {:>14} {:>12} {:>9}",
                v,
                window_cell(m, m.rms_error_rad, |x| format!("{x:.4e}")),
                window_cell(m, m.max_error_rad, |x| format!("{x:.4e}")),
                window_cell(m, m.voltage_chatter_volts, |x| format!("{x:.4}")),
                m.diverged
            );
        }
    }
    Ok(())
}

fn print_table(scenario: &str, rows: &[Metrics]) {
    outln!("scenario: {scenario}");
    outln!(
        "{:<7} {:>13} {:>13} {:>11} {:>10} {:>11} {:>9}",
        "preset",
        "rms_err_rad",
        "max_err_rad",
        "chatter_V",
        "dz_err_V",
        "fric_corr",
        "diverged"
    );
    for m in rows {
        let corr = m
            .friction_correlation
            .map_or("-".to_string(), |c| format!("{c:.3}"));
        outln!(
            "{:<7} {:>13} {:>13} {:>11} {:>10} {:>11} {:>9}",
            m.preset,
            window_cell(m, m.rms_error_rad, |x| format!("{x:.4e}")),
            window_cell(m, m.max_error_rad, |x| format!("{x:.4e}")),
            window_cell(m, m.voltage_chatter_volts, |x| format!("{x:.4}")),
            window_cell(m, m.deadzone_error_rms_volts, |x| format!("{x:.4}")),
            corr,
            m.diverged
        );
    }
}

/// A window metric in a table: its value, or why it has none (`diverged`
/// before the window, `empty` window, `-`).
fn window_cell(m: &Metrics, x: Option<f64>, f: impl Fn(f64) -> String) -> String {
    match (x, m.window) {
        (Some(x), _) => f(x),
        (None, bsmc_sim::MetricsWindow::DivergedBefore) => "diverged".into(),
        (None, bsmc_sim::MetricsWindow::Empty) => "empty".into(),
        (None, _) => "-".into(),
    }
}

/// Writes the CSV atomically (a temporary renamed into place when complete).
fn write_csv(path: &Path, rec: &Recording) -> std::io::Result<()> {
    let mut w = BufWriter::new(AtomicFile::create(path)?);
    // every column the run recorded: the order-n plants add theirs at the end
    let names = rec.column_names();
    writeln!(w, "{}", names.join(","))?;
    let cols: Vec<&[f64]> = names.iter().filter_map(|c| rec.column(c)).collect();
    for i in 0..rec.t.len() {
        let mut first = true;
        for c in &cols {
            if !first {
                w.write_all(b",")?;
            }
            first = false;
            // shortest round-trip representation: the CSV reproduces the f64 exactly
            write!(w, "{}", c.get(i).copied().unwrap_or(f64::NAN))?;
        }
        w.write_all(b"\n")?;
    }
    w.into_inner()
        .map_err(std::io::IntoInnerError::into_error)?
        .commit()
}

fn cmd_analyze(a: AnalyzeArgs) -> Result<(), BoxError> {
    use bsmc::analyze::{analyze_scenario, draw_map, radius_grid, render, GridAxis};
    let scenario = load_scenario(&a.scenario.scenario, &a.scenario.set)?;
    let preset: Preset = a
        .preset
        .parse()
        .map_err(|e| format!("--preset {}: {e}", a.preset))?;
    match a.grid.len() {
        0 => {
            let r = analyze_scenario(&scenario, preset)?;
            if a.json {
                outln!("{}", serde_json::to_string(&r)?);
            } else {
                out!("{}", render(&r));
            }
        }
        2 => {
            let x: GridAxis = a.grid[0].parse()?;
            let y: GridAxis = a.grid[1].parse()?;
            let grid = radius_grid(&scenario, preset, &x, &y)?;
            draw_map(&a.out, &scenario, preset, &x, &y, &grid)
                .map_err(|e| format!("--out {}: {e}", a.out.display()))?;
            let cells = grid.iter().flatten().count();
            let stable = grid
                .iter()
                .flatten()
                .filter(|r| r.is_some_and(|r| r < 1.0))
                .count();
            if a.json {
                let v = serde_json::json!({
                    "scenario": scenario.name, "preset": preset.name(),
                    "x": {"key": x.key, "values": x.values}, "y": {"key": y.key, "values": y.values},
                    "spectral_radius": grid, "figure": a.out.display().to_string(),
                });
                outln!("{}", serde_json::to_string(&v)?);
            } else {
                outln!(
                    "{stable} of {cells} grid points stable; map: {}",
                    a.out.display()
                );
            }
        }
        n => return Err(format!("--grid: give exactly two axes (x and y), got {n}").into()),
    }
    Ok(())
}
