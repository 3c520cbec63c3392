//! What a log is written with: compression, publish time, chunking and
//! flushing ([`LogOptions`]), and the run's identity ([`RunInfo`]).

use std::collections::BTreeMap;
use std::fmt;
use std::str::FromStr;
use std::time::Duration;

use bsmc_core::{ControllerConfig, Real};
use serde_json::Value;

use crate::{controller_config_json, LogError};

/// Default chunk size: 64 KiB of uncompressed records (about 140 steps
/// of the five protobuf records). The writer pays little per chunk (a
/// 20 s `paper-sim` log in 73 chunks took 0.7 % more instructions to write
/// than in 18 of 256 KiB, and its file is 0.75 % larger), while a smaller
/// chunk is less memory in flight: with the output on its thread
/// ([`Logger::compress_on_thread`](crate::Logger::compress_on_thread)) each
/// chunk on its way has a buffer of its own, whose pages the caller's
/// thread faults in as it fills them (a third fewer page faults in that
/// run), and a chunk compressed in line holds up its logger for a quarter
/// of the time. A crash loses at most what was logged since the last
/// flush, which [`DEFAULT_FLUSH_INTERVAL`] bounds whatever the chunk size.
pub const DEFAULT_CHUNK_SIZE_BYTES: u64 = 64 * 1024;
/// Default flush interval: 0.5 s of wall-clock time.
pub const DEFAULT_FLUSH_INTERVAL: Duration = Duration::from_millis(500);
/// zstd's third fast level: on chunks of these records it compresses in
/// 61 % of level 1's time and 78 % of level -1's, to within 6 % of level
/// 1's size and 5 % of -1's (a 20 s `paper-sim` log's 4.7 MB of records in
/// 64 KiB chunks, one thread: 6.6 ms against 10.8 ms and 8.5 ms; 2.63 MB
/// against 2.48 MB and 2.50 MB; the file 3.46 MB against 3.34 MB at -1).
/// The compression is most of what logging costs (three quarters of the
/// instructions it adds to `bsmc run --mcap`, whose two threads share the
/// 2-core machine's two vCPUs: a busy one slowed the other by about 40 %,
/// so work moved to the second thread is not free): through it, -3 took
/// 1.39x to 1.40x the unlogged run where -1 took 1.46x to 1.49x (4 of 5
/// sets of 25 alternating runs; 1.95x against 2.02x in the fifth). -2 is
/// as large as -3 and slower; -5 takes 83 % of -3's time for 5 % more
/// bytes, and was no faster through `bsmc run --mcap` (three sets of 11
/// alternating runs).
const DEFAULT_ZSTD_LEVEL: i32 = -3;
/// zstd's level for JSON messages: on text the fast levels lose much more
/// (the same log: 3.7 MB at level 1; 5.3 MB at -1, in 256 KiB chunks).
const DEFAULT_ZSTD_LEVEL_JSON: i32 = 1;
/// lz4's levels: 0 fast, up to 12 (high compression).
const LZ4_LEVELS: std::ops::RangeInclusive<i32> = 0..=12;
const MIN_CHUNK_SIZE_BYTES: u64 = 1024;
const MAX_CHUNK_SIZE_BYTES: u64 = 16 * 1024 * 1024;

/// Chunk compression.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Hash)]
pub enum Compression {
    /// Uncompressed chunks.
    None,
    /// LZ4 frames: fastest.
    Lz4,
    /// Zstandard: smallest (default).
    #[default]
    Zstd,
}

impl Compression {
    /// Every setting.
    pub const ALL: [Compression; 3] = [Compression::None, Compression::Lz4, Compression::Zstd];

    /// `none`, `lz4` or `zstd` (the MCAP chunk compression name, `none` for "").
    pub fn name(self) -> &'static str {
        match self {
            Compression::None => "none",
            Compression::Lz4 => "lz4",
            Compression::Zstd => "zstd",
        }
    }
}

impl fmt::Display for Compression {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Compression {
    type Err = LogError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "none" | "" => Ok(Compression::None),
            "lz4" => Ok(Compression::Lz4),
            "zstd" => Ok(Compression::Zstd),
            _ => Err(LogError::BadOption {
                option: "compression",
                message: format!("`{s}`: expected none, lz4 or zstd"),
            }),
        }
    }
}

/// How the messages, and their channels' schemas, are encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Hash)]
pub enum Encoding {
    /// Protobuf messages with `FileDescriptorSet` schemas (default): compact
    /// (0.42x the JSON bytes uncompressed, 0.93x in zstd: BENCHMARKS.md), fast to write, and decoded
    /// natively by Foxglove and the official MCAP readers (Python: `mcap`
    /// with `mcap-protobuf-support`).
    #[default]
    Protobuf,
    /// JSON messages with JSON Schemas: for reading a log with plain text
    /// tools; a non-finite number is written as `null`.
    Json,
}

impl Encoding {
    /// Every setting.
    pub const ALL: [Encoding; 2] = [Encoding::Protobuf, Encoding::Json];

    /// `protobuf` or `json`.
    pub fn name(self) -> &'static str {
        match self {
            Encoding::Protobuf => "protobuf",
            Encoding::Json => "json",
        }
    }

    /// The MCAP schema encoding: `protobuf` or `jsonschema`.
    pub fn schema_encoding(self) -> &'static str {
        match self {
            Encoding::Protobuf => "protobuf",
            Encoding::Json => "jsonschema",
        }
    }

    /// The MCAP message encoding: `protobuf` or `json`.
    pub fn message_encoding(self) -> &'static str {
        self.name()
    }
}

impl fmt::Display for Encoding {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Encoding {
    type Err = LogError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "protobuf" => Ok(Encoding::Protobuf),
            "json" => Ok(Encoding::Json),
            _ => Err(LogError::BadOption {
                option: "encoding",
                message: format!("`{s}`: expected protobuf or json"),
            }),
        }
    }
}

/// What goes into each message's `publish_time`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Hash)]
pub enum PublishTime {
    /// The log time (the control-instant time): deterministic files (default).
    #[default]
    LogTime,
    /// Wall-clock time of the write, in ns since the UNIX epoch: shows, in a
    /// live log, when each step was actually recorded.
    WallClock,
}

/// Where a log's clock starts: the `log_time` of the control instant
/// `t_secs` is `start + t_secs` (in ns since the UNIX epoch, as MCAP and
/// Foxglove expect).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Hash)]
pub enum LogStart {
    /// The wall-clock time at which the logger was created (default): Foxglove
    /// shows the run at the date and time it was recorded.
    #[default]
    WallClock,
    /// A fixed instant, in ns since the UNIX epoch. `UnixNs(0)` gives log
    /// times equal to the control instants (shown as 1970 by Foxglove); any
    /// fixed value makes two identical runs write byte-identical files when
    /// chunks are closed by size only ([`LogOptions::flush_interval`] of
    /// `Duration::MAX`; a timed flush makes the chunk boundaries depend on
    /// the wall clock). The summary section's schemas and channels are
    /// written in id order.
    UnixNs(u64),
}

impl LogStart {
    /// The start in ns since the UNIX epoch (reads the clock for `WallClock`).
    pub fn resolve(self) -> u64 {
        match self {
            LogStart::WallClock => wall_clock_ns(),
            LogStart::UnixNs(ns) => ns,
        }
    }
}

impl FromStr for LogStart {
    type Err = LogError;
    /// `now` (the wall clock), or a UNIX time in seconds (`0`, `1700000000.5`).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let s = s.trim();
        if s.eq_ignore_ascii_case("now") {
            return Ok(LogStart::WallClock);
        }
        match s.parse::<f64>() {
            Ok(secs) if secs.is_finite() && (0.0..1.8e10).contains(&secs) => {
                Ok(LogStart::UnixNs((secs * 1e9).round() as u64))
            }
            _ => Err(LogError::BadOption {
                option: "log start",
                message: format!("`{s}`: expected `now` or a UNIX time in seconds in [0, 1.8e10)"),
            }),
        }
    }
}

/// Options of a [`Logger`](crate::Logger): a builder with the crash-safe defaults.
///
/// ```
/// use std::time::Duration;
/// use bsmc_log::{Compression, LogOptions};
///
/// let opts = LogOptions::new()
///     .compression(Compression::Lz4)
///     .chunk_size_bytes(32 * 1024)
///     .flush_interval(Duration::from_millis(200));
/// assert_eq!(opts.get_compression(), Compression::Lz4);
/// ```
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LogOptions {
    pub(crate) encoding: Encoding,
    pub(crate) compression: Compression,
    pub(crate) compression_level: Option<i32>,
    pub(crate) chunk_size_bytes: u64,
    pub(crate) flush_interval: Duration,
    pub(crate) publish_time: PublishTime,
    pub(crate) start: LogStart,
    pub(crate) keep_partial_on_error: bool,
    pub(crate) sync_on_finish: bool,
}

impl Default for LogOptions {
    fn default() -> Self {
        Self {
            encoding: Encoding::Protobuf,
            compression: Compression::Zstd,
            compression_level: None,
            chunk_size_bytes: DEFAULT_CHUNK_SIZE_BYTES,
            flush_interval: DEFAULT_FLUSH_INTERVAL,
            publish_time: PublishTime::LogTime,
            start: LogStart::WallClock,
            keep_partial_on_error: false,
            sync_on_finish: true,
        }
    }
}

impl LogOptions {
    /// The defaults: protobuf, zstd, 64 KiB chunks, a flush at least every 0.5 s.
    pub fn new() -> Self {
        Self::default()
    }

    /// Message encoding (default [`Encoding::Protobuf`]).
    pub fn encoding(mut self, encoding: Encoding) -> Self {
        self.encoding = encoding;
        self
    }

    /// The encoding setting.
    pub fn get_encoding(&self) -> Encoding {
        self.encoding
    }

    /// Chunk compression (default [`Compression::Zstd`]).
    pub fn compression(mut self, compression: Compression) -> Self {
        self.compression = compression;
        self
    }

    /// Compression level: zstd's (negative: its fast levels; 0: its
    /// default, 3; up to 22; see `zstd::compression_level_range`) or lz4's
    /// (0 fast, up to 12). Default: zstd -3 (1 for JSON messages), lz4 0.
    /// On chunks of the protobuf records zstd -3 compresses to within 6 % of
    /// level 1's size in 61 % of its time (-1: within 1 %, in 79 %); on JSON
    /// text the fast levels lose much more (-1: 5.3 MB against 3.7 MB at 1
    /// for a 20 s run). A level
    /// outside the codec's range is refused when the logger starts; without
    /// compression the level is ignored.
    pub fn compression_level(mut self, level: i32) -> Self {
        self.compression_level = Some(level);
        self
    }

    /// The compression level that will be used.
    pub fn get_compression_level(&self) -> i32 {
        self.compression_level
            .unwrap_or(match (self.compression, self.encoding) {
                (Compression::Zstd, Encoding::Protobuf) => DEFAULT_ZSTD_LEVEL,
                (Compression::Zstd, Encoding::Json) => DEFAULT_ZSTD_LEVEL_JSON,
                (Compression::Lz4 | Compression::None, _) => 0,
            })
    }

    /// Upper bound on a chunk's uncompressed size, 1 KiB to 16 MiB
    /// (default 64 KiB). A chunk is closed before the record that would
    /// overflow it, so every chunk stays within the bound unless a single
    /// record is larger (ours are < 1 KiB). Finished chunks survive a crash
    /// (with [`Logger::compress_on_thread`](crate::Logger::compress_on_thread),
    /// once the output thread has written them: up to five closed chunks
    /// can be on their way; the flush interval bounds the loss all the same).
    pub fn chunk_size_bytes(mut self, bytes: u64) -> Self {
        self.chunk_size_bytes = bytes;
        self
    }

    /// A chunk's buffer: the size limit and room for the record that
    /// overflows it, which is encoded into the chunk before it moves to
    /// the next (ours are well under 1 KiB, as JSON too; a larger one grows
    /// the buffer once). See `McapWriter::reserve_chunks`.
    pub(crate) fn chunk_buffer_bytes(&self) -> usize {
        const HEADROOM: usize = 4096;
        usize::try_from(self.chunk_size_bytes)
            .unwrap_or(usize::MAX)
            .saturating_add(HEADROOM)
    }

    /// Longest wall-clock time between flushes (default 0.5 s; zero flushes
    /// on every record). A flush closes the open chunk and flushes the
    /// writer, so a killed process loses at most what it logged since.
    pub fn flush_interval(mut self, interval: Duration) -> Self {
        self.flush_interval = interval;
        self
    }

    /// What each message's `publish_time` holds (default [`PublishTime::LogTime`]).
    pub fn publish_time(mut self, publish_time: PublishTime) -> Self {
        self.publish_time = publish_time;
        self
    }

    /// Where the log's clock starts (default [`LogStart::WallClock`]: the
    /// logger's creation time). The start in use is written into `bsmc.run`
    /// as `log_start_ns`, so a reader gets a control instant back as
    /// `(log_time - log_start_ns) / 1e9`.
    pub fn start(mut self, start: LogStart) -> Self {
        self.start = start;
        self
    }

    /// What a file logger ([`Logger::create`](crate::Logger::create)) does
    /// with its temporary `.NAME.partial` when a write fails (a full disk):
    /// `false` (the default) removes it, so the path can be written again at
    /// once (right for a log of data still in memory, a simulated run that
    /// can be re-run); `true` keeps it, with everything flushed before the
    /// failure, for `bsmc recover` (right for a live loop, whose data exists
    /// nowhere else; `bsmc run --realtime --mcap` sets it). The path itself
    /// keeps its old content either way.
    pub fn keep_partial_on_error(mut self, keep: bool) -> Self {
        self.keep_partial_on_error = keep;
        self
    }

    /// Whether a file logger ([`Logger::create`](crate::Logger::create))
    /// syncs the file to disk before it renames it into place on finish
    /// (default `true`: once finished, the file survives a power loss).
    /// `false` skips the sync ([`AtomicFile::sync_on_commit`](crate::AtomicFile::sync_on_commit)):
    /// the rename stays atomic for readers and against a killed process, and
    /// finishing a 20 s simulated run's log takes 1 ms instead of 3.5. The
    /// simulated runs' logs turn it off (`bsmc run --mcap`, `excite --mcap`,
    /// `reproduce`, `Run.to_mcap`: each can be made again); `bsmc run
    /// --realtime --mcap` keeps it.
    pub fn sync_on_finish(mut self, sync: bool) -> Self {
        self.sync_on_finish = sync;
        self
    }

    /// The sync-on-finish setting.
    pub fn get_sync_on_finish(&self) -> bool {
        self.sync_on_finish
    }

    /// The keep-partial-on-error setting.
    pub fn get_keep_partial_on_error(&self) -> bool {
        self.keep_partial_on_error
    }

    /// The start setting.
    pub fn get_start(&self) -> LogStart {
        self.start
    }

    /// The compression setting.
    pub fn get_compression(&self) -> Compression {
        self.compression
    }

    /// The chunk size bound (bytes).
    pub fn get_chunk_size_bytes(&self) -> u64 {
        self.chunk_size_bytes
    }

    /// The flush interval.
    pub fn get_flush_interval(&self) -> Duration {
        self.flush_interval
    }

    /// The publish-time setting.
    pub fn get_publish_time(&self) -> PublishTime {
        self.publish_time
    }

    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), LogError> {
        let level = self.get_compression_level();
        let levels = match self.compression {
            Compression::Zstd => zstd::compression_level_range(),
            Compression::Lz4 => LZ4_LEVELS,
            // no codec: the level is not used
            Compression::None => i32::MIN..=i32::MAX,
        };
        if !levels.contains(&level) {
            return Err(LogError::BadOption {
                option: "compression_level",
                message: format!(
                    "{level} is outside {}'s levels [{}, {}]",
                    self.compression,
                    levels.start(),
                    levels.end()
                ),
            });
        }
        if !(MIN_CHUNK_SIZE_BYTES..=MAX_CHUNK_SIZE_BYTES).contains(&self.chunk_size_bytes) {
            return Err(LogError::BadOption {
                option: "chunk_size_bytes",
                message: format!(
                    "{} is outside [{MIN_CHUNK_SIZE_BYTES}, {MAX_CHUNK_SIZE_BYTES}]",
                    self.chunk_size_bytes
                ),
            });
        }
        Ok(())
    }
}

/// What a run was: written as the `bsmc.run` and `bsmc.config` metadata
/// records by [`Logger::write_run_info`](crate::Logger::write_run_info).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunInfo {
    /// Scenario name (or a free-form description of the experiment).
    pub scenario: String,
    /// Controller preset (`bsdfc`, ...).
    pub preset: String,
    /// The program that wrote the log, e.g. `bsmc 0.1.0`.
    pub application: String,
    /// The controller configuration as JSON (see [`controller_config_json`]).
    pub controller: Option<Value>,
    /// The controller configuration's `Debug` text (complete by construction).
    pub controller_debug: Option<String>,
    /// The full scenario definition (for simulated runs).
    pub scenario_definition: Option<Value>,
    /// Further key/value pairs for `bsmc.run`.
    pub extra: BTreeMap<String, String>,
}

impl RunInfo {
    /// A run of `preset` on `scenario`.
    pub fn new(scenario: impl Into<String>, preset: impl Into<String>) -> Self {
        Self {
            scenario: scenario.into(),
            preset: preset.into(),
            ..Self::default()
        }
    }

    /// Sets the writing program's name and version.
    pub fn application(mut self, application: impl Into<String>) -> Self {
        self.application = application.into();
        self
    }

    /// Records the full controller configuration.
    pub fn controller_config<T: Real + Into<f64>, const M: usize>(
        mut self,
        cfg: &ControllerConfig<T, M>,
    ) -> Self {
        self.controller = Some(controller_config_json(cfg));
        self.controller_debug = Some(format!("{cfg:?}"));
        self
    }

    /// Records an order-`n` controller configuration (as
    /// [`strict_config_json`](crate::strict_config_json) and `Debug`).
    pub fn strict_config<T: Real + Into<f64>, const N: usize, const M: usize>(
        mut self,
        cfg: &bsmc_core::StrictConfig<T, N, M>,
    ) -> Self {
        self.controller = Some(crate::config::strict_config_json(cfg));
        self.controller_debug = Some(format!("{cfg:?}"));
        self
    }

    /// Records the scenario definition (any JSON).
    pub fn scenario_definition(mut self, definition: Value) -> Self {
        self.scenario_definition = Some(definition);
        self
    }

    /// Adds a key/value pair to `bsmc.run`.
    pub fn with(mut self, key: impl Into<String>, value: impl Into<String>) -> Self {
        self.extra.insert(key.into(), value.into());
        self
    }
}

/// The wall clock now, in nanoseconds since the Unix epoch (0 before it).
pub(crate) fn wall_clock_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}
