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

mod commission;
mod run;
mod studies;
mod tune;
use commission::{cmd_excite, cmd_identify};
use run::{cmd_run, same_file};
use studies::{cmd_analyze, cmd_compare, cmd_sweep};
use tune::{cmd_tune, TuneArgs};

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
    /// Search a preset's gains (CMA-ES, screened by the analysis) for the
    /// lowest tracking error on a scenario; writes the tuned scenario.
    Tune(TuneArgs),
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
    /// scenario's J (plant.J, or m L^2 / 3; the paper's link without one).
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
    /// The speed |q'| (rad/s) below which a sample counts as sticking: a
    /// window with more than 5 % of such samples is left out. Raise it to
    /// fit only the sliding regime when the joint's low-speed friction is
    /// not the model's (docs/IDENTIFY.md section 8).
    #[arg(
        long,
        value_name = "RAD_S",
        default_value_t = bsmc_sim::IdentifyOptions::default().stick_velocity_rad_s,
        allow_negative_numbers = true
    )]
    min_speed: f64,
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
    /// Controller preset: bc, bsc, bsdc, bdfc or bsdfc, or a baseline: pid
    /// or ladrc (their gains in `[baseline]`; docs/TUNE.md).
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
    /// protobuf by default; crash-safe: chunks <= 64 KiB and, with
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
    /// With --live: keep serving after the run (its last messages and the
    /// channels stay up for a client that connects late) until Ctrl-C, which
    /// then ends the command normally (status 0; the outputs are written
    /// before the wait).
    #[arg(long, requires = "live")]
    live_keep: bool,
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
    /// Comma-separated presets (default: all five), and the baselines
    /// `pid` and `ladrc` (PID and linear ADRC, their gains in `[baseline]`).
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
    /// Controller preset, or a baseline: pid or ladrc (its linear loop's
    /// spectral radius; no --grid).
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
        Command::Tune(a) => cmd_tune(a),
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
        "rms_err_mrad",
        "max_err_mrad",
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
            window_cell(m, m.rms_error_rad, mrad),
            window_cell(m, m.max_error_rad, mrad),
            window_cell(m, m.voltage_chatter_volts, |x| format!("{x:.4}")),
            window_cell(m, m.deadzone_error_rms_volts, |x| format!("{x:.4}")),
            corr,
            m.diverged,
            lost_cell(m)
        );
    }
}

/// An angle (rad) in a table's mrad column, to 4 significant digits (the
/// docs' unit; `--json` keeps radians).
fn mrad(x: f64) -> String {
    let m = 1e3 * x;
    if m == 0.0 || (1e-2..1e4).contains(&m.abs()) {
        format!(
            "{:.*}",
            (3 - m.abs().log10().floor().clamp(-2.0, 3.0) as i32).max(0) as usize,
            m
        )
    } else {
        format!("{m:.3e}")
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
