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
    /// Write a safe excitation for identifying a rig (steps, slow ramps and a
    /// chirp around `--q0`, sized to `--v-limit`) and run it on the simulator.
    ///
    /// The reference trajectory goes to `--out` (columns
    /// `t,y_d,y_d_dot,y_d_ddot` relative to q0: `reference.kind = "csv"`).
    /// The link is unstable open loop, so the experiment is closed loop: the
    /// controller tracks the reference with its output clipped at the limit.
    /// The simulated run uses the base `--scenario` with that reference,
    /// `controller.v_max_volts = --v-limit` and preset `bc` (no deadzone
    /// inverse: the voltage sweeps through the deadzone); `--run-csv` and
    /// `--mcap` write it for `bsmc identify`.
    Excite(ExciteArgs),
    /// Estimate the plant (input gain, friction, gravity, deadzone) with
    /// standard errors from recorded runs (CSV or bsmc MCAP logs).
    ///
    /// Model, in acceleration units: q'' = b_r max(V - d_r, 0) + b_l min(V -
    /// d_l, 0) - a_g cos q - a_c sgn q' - a_v q'. Prints a fit report (the
    /// physical values given the inertia `--inertia`); `--toml` writes a
    /// scenario that `bsmc run --scenario` accepts (the identified values
    /// in `[nominal]` over the base's `[plant]` with `--scenario`, else in
    /// `[plant]`); `--figure` draws measured vs fitted. docs/IDENTIFY.md.
    Identify(IdentifyArgs),
}

#[derive(Args, Debug)]
struct ExciteArgs {
    /// Operating point q0 (rad), e.g. 1.5708 (link vertical) or 0 (horizontal).
    #[arg(long, allow_negative_numbers = true)]
    q0: f64,
    /// The drive's voltage limit (V): the excitation is sized to half of
    /// what it leaves over gravity and the deadzone, and the controller's
    /// output is clipped there.
    #[arg(long, value_name = "VOLTS", allow_negative_numbers = true)]
    v_limit: f64,
    /// Amplitude of the steps and ramps (rad); the chirp's is half.
    #[arg(
        long,
        value_name = "RAD",
        default_value_t = 0.2,
        allow_negative_numbers = true
    )]
    amplitude: f64,
    /// Where to write the reference trajectory CSV.
    #[arg(long, value_name = "FILE", default_value = "excitation.csv")]
    out: PathBuf,
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Controller preset of the simulated run.
    #[arg(long, short = 'p', default_value = "bc")]
    preset: String,
    /// Quantize the simulated encoder (rad): `sensor.resolution_rad` (noise and latency: `--set sensor.noise_rad=..`, `--set sensor.latency_samples=..`).
    #[arg(long, value_name = "RAD", allow_negative_numbers = true)]
    encoder_resolution: Option<f64>,
    /// Write the simulated run as CSV (the `bsmc run --csv` columns).
    #[arg(long, value_name = "FILE")]
    run_csv: Option<PathBuf>,
    /// Write the simulated run as an MCAP log.
    #[arg(long, value_name = "FILE")]
    mcap: Option<PathBuf>,
    /// Print the design and the simulated run as one JSON object.
    #[arg(long)]
    json: bool,
}

#[derive(Args, Debug)]
struct IdentifyArgs {
    /// Recorded runs: CSV files (a header row; time, applied voltage and
    /// angle columns) or bsmc MCAP logs (`.mcap`). Stacked with shared
    /// parameters: a run at the vertical point gives the gain, friction and
    /// deadzone, one near the horizontal the gravity term.
    #[arg(required = true, value_name = "RUN")]
    runs: Vec<PathBuf>,
    /// The time column (s) of CSV runs.
    #[arg(long, default_value = "t")]
    time_column: String,
    /// The applied-voltage column (V) of CSV runs (applied over [t_i, t_i+1)).
    #[arg(long, default_value = "voltage")]
    voltage_column: String,
    /// The angle column (rad) of CSV runs.
    #[arg(long, default_value = "y")]
    angle_column: String,
    /// Base scenario for --toml: its [plant] is kept, the identified values
    /// go into [nominal]; its inertia is the default --inertia.
    #[arg(long, short = 's')]
    scenario: Option<String>,
    /// Override a field of the base scenario (as for `run`). Repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE", requires = "scenario")]
    set: Vec<String>,
    /// The link's inertia J (kg m^2), taken as known: the physical values
    /// (F_c = J a_c, ...) and the TOML's constants. Default: the base
    /// scenario's m L^2 / 3 (the paper's link without one).
    #[arg(long, value_name = "KG_M2", allow_negative_numbers = true)]
    inertia: Option<f64>,
    /// Write a scenario TOML with the identified plant.
    #[arg(long, value_name = "FILE")]
    toml: Option<PathBuf>,
    /// Draw measured vs fitted as SVG.
    #[arg(long, value_name = "FILE")]
    figure: Option<PathBuf>,
    /// Print the fit as one JSON object.
    #[arg(long)]
    json: bool,
    /// Half-width of the modulating windows (s).
    #[arg(
        long,
        value_name = "SECS",
        default_value_t = 0.1,
        allow_negative_numbers = true
    )]
    half_width: f64,
    /// Fix the gravity term at 0 (a rig whose joint axis is vertical).
    #[arg(long)]
    no_gravity: bool,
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
// `sink`: --mcap and --live (what --log-start applies to), either or both
#[command(group(clap::ArgGroup::new("sink").multiple(true)))]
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
        Command::Excite(a) => cmd_excite(a),
        Command::Identify(a) => cmd_identify(a),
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
                BackgroundLogger::create(path, options).map_err(|e| format!("--mcap {e}"))?;
            if let Err(e) = log.write_run_info(&run_info(scenario, preset, opts)?) {
                drop(log);
                return Err(mcap_failure(path, e).into());
            }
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
        if l.dropped() > 0 {
            eprintln!(
                "live: {} records not served (the view fell behind; a --mcap file has them all)",
                l.dropped()
            );
        }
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

/// The one-line error of a failed `--mcap` log, once the logger is gone:
/// the path keeps its old content; the temporary a live run keeps (with
/// what it flushed, see `LogOptions::keep_partial_on_error`) is named with
/// the command that recovers it. A simulated run's temporary is removed.
fn mcap_failure(path: &Path, e: LogError) -> String {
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
            "{:>14} {:>14} {:>14} {:>12} {:>9} {:>5}",
            a.param.rsplit('.').next().unwrap_or(&a.param),
            "rms_err_rad",
            "max_err_rad",
            "chatter_V",
            "diverged",
            "lost"
        );
        for (v, m) in &results {
            outln!(
                "{:>14} {:>14} {:>14} {:>12} {:>9} {:>5}",
                v,
                window_cell(m, m.rms_error_rad, |x| format!("{x:.4e}")),
                window_cell(m, m.max_error_rad, |x| format!("{x:.4e}")),
                window_cell(m, m.voltage_chatter_volts, |x| format!("{x:.4}")),
                m.diverged,
                lost_cell(m)
            );
        }
    }
    Ok(())
}

/// The lost-tracking cell of a table (MODEL.md section 10): `yes`, `no`,
/// or `-` without a window.
fn lost_cell(m: &Metrics) -> &'static str {
    match m.lost_tracking {
        Some(true) => "yes",
        Some(false) => "no",
        None => "-",
    }
}

fn print_table(scenario: &str, rows: &[Metrics]) {
    outln!("scenario: {scenario}");
    outln!(
        "{:<7} {:>13} {:>13} {:>11} {:>10} {:>11} {:>9} {:>5}",
        "preset",
        "rms_err_rad",
        "max_err_rad",
        "chatter_V",
        "dz_err_V",
        "fric_corr",
        "diverged",
        "lost"
    );
    for m in rows {
        let corr = m
            .friction_correlation
            .map_or("-".to_string(), |c| format!("{c:.3}"));
        outln!(
            "{:<7} {:>13} {:>13} {:>11} {:>10} {:>11} {:>9} {:>5}",
            m.preset,
            window_cell(m, m.rms_error_rad, |x| format!("{x:.4e}")),
            window_cell(m, m.max_error_rad, |x| format!("{x:.4e}")),
            window_cell(m, m.voltage_chatter_volts, |x| format!("{x:.4}")),
            window_cell(m, m.deadzone_error_rms_volts, |x| format!("{x:.4}")),
            corr,
            m.diverged,
            lost_cell(m)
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

fn cmd_excite(a: ExciteArgs) -> Result<(), BoxError> {
    use bsmc_sim::{design_excitation, excitation_scenario, AccelModel, ExciteSpec};
    let base = load_scenario(&a.scenario.scenario, &a.scenario.set)?;
    let preset: Preset = a
        .preset
        .parse()
        .map_err(|e| format!("--preset {}: {e}", a.preset))?;
    if let Some(r) = a.encoder_resolution {
        if !(r.is_finite() && r >= 0.0) {
            return Err(format!("--encoder-resolution {r}: must be >= 0 rad").into());
        }
    }
    let spec = ExciteSpec {
        q0_rad: a.q0,
        v_limit_volts: a.v_limit,
        amplitude_rad: a.amplitude,
        dt_secs: base.controller.dt_secs,
        ..ExciteSpec::default()
    };
    let ex =
        design_excitation(&spec, &AccelModel::of_scenario(&base, true)).map_err(|e| match e {
            bsmc_sim::IdentifyError::BadOption { option, message } => {
                format!("--{}: {message}", option.replace('_', "-"))
            }
            other => other.to_string(),
        })?;
    for (p, what) in [(&a.run_csv, "--run-csv"), (&a.mcap, "--mcap")] {
        if let Some(p) = p {
            if same_file(p, &a.out) {
                return Err(format!(
                    "{what} {} and --out {} are the same file: give each output its own path",
                    p.display(),
                    a.out.display()
                )
                .into());
            }
        }
    }
    if let (Some(c), Some(m)) = (&a.run_csv, &a.mcap) {
        if same_file(c, m) {
            return Err(format!(
                "--run-csv {} and --mcap {} are the same file",
                c.display(),
                m.display()
            )
            .into());
        }
    }
    {
        let mut w = BufWriter::new(
            AtomicFile::create(&a.out).map_err(|e| format!("--out {}: {e}", a.out.display()))?,
        );
        let written = ex.write_csv(&mut w).and_then(|()| {
            w.into_inner()
                .map_err(std::io::IntoInnerError::into_error)?
                .commit()
        });
        written.map_err(|e| format!("--out {}: {e}", a.out.display()))?;
    }
    let out_str = a
        .out
        .to_str()
        .ok_or_else(|| format!("--out {}: not a UTF-8 path", a.out.display()))?;
    let scenario = excitation_scenario(&base, &ex, out_str, a.encoder_resolution)?;
    let opts = RunOptions {
        t_end: None,
        record: false,
    };
    let mut rec = Recording::try_with_capacity(scenario.budget(None, true)?.control_steps)?;
    let metrics = match &a.mcap {
        Some(path) => {
            let log_err = |e: String| format!("--mcap {}: {e}", path.display());
            // a simulated excitation: no sync to disk on finish (it can be run again)
            let options = LogOptions::new()
                .start(LogStart::UnixNs(0))
                .flush_interval(Duration::MAX)
                .sync_on_finish(false);
            let mut log =
                bsmc_log::Logger::create(path, options).map_err(|e| log_err(e.to_string()))?;
            let m = bsmc_sim::run_logged(&scenario, preset, opts, &mut log, |s| rec.push(s))
                .map_err(|e| log_err(e.to_string()))?;
            log.close().map_err(|e| log_err(e.to_string()))?;
            m
        }
        None => run_with_stop(&scenario, preset, opts, |s| {
            rec.push(s);
            ControlFlow::Continue(())
        })?,
    };
    if let Some(path) = &a.run_csv {
        write_csv(path, &rec).map_err(|e| format!("--run-csv {}: {e}", path.display()))?;
    }
    let v_peak = rec.voltage.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let e_peak = rec.e.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    if a.json {
        let v = serde_json::json!({
            "excitation": {
                "file": a.out.display().to_string(),
                "q0_rad": ex.spec.q0_rad,
                "v_limit_volts": ex.spec.v_limit_volts,
                "amplitude_rad": ex.spec.amplitude_rad,
                "duration_secs": ex.duration_secs(),
                "time_constant_secs": ex.time_constant_secs,
                "chirp_rad_s": [ex.chirp_rad_s.0, ex.chirp_rad_s.1],
                "budget_rad_s2": ex.budget_rad_s2,
                "segments": ex.segments,
            },
            "run": {
                "scenario": scenario.name,
                "preset": preset.name(),
                "peak_voltage_volts": v_peak,
                "peak_error_rad": e_peak,
                "metrics": metrics,
                "csv": a.run_csv.as_ref().map(|p| p.display().to_string()),
                "mcap": a.mcap.as_ref().map(|p| p.display().to_string()),
            }
        });
        outln!("{}", serde_json::to_string(&v)?);
    } else {
        outln!(
            "excitation  {} ({:.1} s, q0 = {} rad, amplitude {} rad): steps (prefilter tau = {:.3} s), \
             ramps at {} and {} rad/s, chirp {:.2} -> {:.2} rad/s",
            a.out.display(),
            ex.duration_secs(),
            ex.spec.q0_rad,
            ex.spec.amplitude_rad,
            ex.time_constant_secs,
            ex.spec.slow_rate_rad_s,
            ex.spec.fast_rate_rad_s,
            ex.chirp_rad_s.0,
            ex.chirp_rad_s.1
        );
        outln!(
            "simulated   {} with {}: peak |V| {:.2} V of {} V ({:.1} % of the samples saturated), peak |e| {:.2} mrad",
            base.name,
            preset,
            v_peak,
            ex.spec.v_limit_volts,
            100.0 * metrics.saturation_fraction.unwrap_or(0.0),
            1e3 * e_peak
        );
        for (p, what) in [(&a.run_csv, "run CSV"), (&a.mcap, "run MCAP")] {
            if let Some(p) = p {
                outln!("{what:<11} {}", p.display());
            }
        }
    }
    Ok(())
}

fn cmd_identify(a: IdentifyArgs) -> Result<(), BoxError> {
    use bsmc_sim::{identify, CsvColumns, IdentifyOptions, RunData};
    let base = match &a.scenario {
        Some(s) => Some(load_scenario(s, &a.set)?),
        None => None,
    };
    let inertia = match a.inertia {
        Some(j) if j.is_finite() && j > 0.0 => j,
        Some(j) => {
            return Err(format!("--inertia {j}: must be a positive inertia (kg m^2)").into())
        }
        None => {
            let s = base.clone().unwrap_or_default();
            s.link_params().inertia_kg_m2(s.plant.m)
        }
    };
    let columns = CsvColumns {
        time: a.time_column.clone(),
        voltage: a.voltage_column.clone(),
        angle: a.angle_column.clone(),
    };
    let runs = a
        .runs
        .iter()
        .map(|p| RunData::load(p, &columns))
        .collect::<Result<Vec<_>, _>>()?;
    let options = IdentifyOptions {
        half_width_secs: a.half_width,
        stride_secs: 0.5 * a.half_width,
        gravity: !a.no_gravity,
        ..IdentifyOptions::default()
    };
    let fit = identify(&runs, &options).map_err(|e| match e {
        bsmc_sim::IdentifyError::BadOption {
            option: "half_width_secs" | "stride_secs",
            message,
        } => format!("--half-width {}: {message}", a.half_width),
        other => other.to_string(),
    })?;
    if let Some(path) = &a.toml {
        let text = fit.to_scenario_toml(base.as_ref(), inertia)?;
        bsmc_log::AtomicFile::write_all_to(path, text.as_bytes())
            .map_err(|e| format!("--toml {}: {e}", path.display()))?;
    }
    if let Some(path) = &a.figure {
        bsmc::identify::draw_fit(path, &fit)
            .map_err(|e| format!("--figure {}: {e}", path.display()))?;
    }
    if a.json {
        outln!("{}", serde_json::to_string(&fit.to_json(inertia))?);
    } else {
        out!("{}", fit.render_report(inertia));
        if let Some(path) = &a.toml {
            outln!(
                "scenario    {} (bsmc run --scenario {}{})",
                path.display(),
                path.display(),
                if base.is_some() {
                    ": the identified model in [nominal]"
                } else {
                    ": the identified model as [plant]"
                }
            );
        }
        if let Some(path) = &a.figure {
            outln!("figure      {}", path.display());
        }
    }
    Ok(())
}
