//! The MCAP logger: channels, chunking, flushing, metadata.

mod messages;

use std::collections::BTreeMap;
use std::fmt;
use std::io::{Seek, Write};
use std::path::Path;
use std::time::{Duration, Instant};

use serde::Serialize;
use serde_json::Value;

use crate::atomic::AtomicFile;
use crate::options::{LogOptions, RunInfo};
use crate::records::Kind;
use crate::writer::{McapWriter, RECORD_PREFIX};
use crate::{Encoding, LogError, VERSION};

/// Name of the metadata record with the scenario, preset and versions.
pub const METADATA_RUN: &str = "bsmc.run";
/// Name of the metadata record with the full configuration.
pub const METADATA_CONFIG: &str = "bsmc.config";
/// Name of the metadata record with the run's summary metrics (written last).
pub const METADATA_SUMMARY: &str = "bsmc.summary";

/// An MCAP log of a control loop. See the [crate docs](crate) for the
/// channels and the crash-safety guarantee.
///
/// [`Logger::finish`] or [`Logger::close`] finishes the file (summary
/// section, indexes, footer) and reports errors. Dropped unfinished, a
/// logger of any `Write + Seek` finishes its file all the same; one from
/// [`Logger::create`] publishes nothing (see its `Drop`).
pub struct Logger<W: Write + Seek> {
    writer: Option<McapWriter<W>>,
    channels: [Option<u16>; Kind::ALL.len()],
    sequences: [u32; Kind::ALL.len()],
    options: LogOptions,
    last_flush: Instant,
    messages: u64,
    flushes: u64,
    /// Something was written since the last flush.
    dirty: bool,
    /// `log_time` of the control instant 0, ns since the UNIX epoch.
    start_ns: u64,
    /// Run on the writer once the file is finished (an [`AtomicFile`]'s rename).
    on_finish: Option<fn(&mut W) -> std::io::Result<()>>,
    /// Run on the writer when a write fails (an [`AtomicFile`] keeps its temporary).
    on_failure: Option<fn(&mut W)>,
}

impl<W: Write + Seek> fmt::Debug for Logger<W> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Logger")
            .field("options", &self.options)
            .field("channels", &self.channels)
            .field("messages", &self.messages)
            .field("flushes", &self.flushes)
            .field("start_ns", &self.start_ns)
            .field("open", &self.writer.is_some())
            .finish_non_exhaustive()
    }
}

impl Logger<AtomicFile> {
    /// Starts a log that will replace the file at `path` when finished: it
    /// is written to `.NAME.partial` beside it ([`crate::partial_path`]) and
    /// renamed onto `path` by [`Logger::finish`]/[`Logger::close`]. Until
    /// then `path` keeps its old content; a failed write (a full disk)
    /// leaves `path` as it was and removes the temporary, or with
    /// [`LogOptions::keep_partial_on_error`] keeps it, with everything
    /// flushed before the failure (`bsmc recover` makes it a complete
    /// file); dropped unfinished, the logger removes it. A second logger
    /// (or any [`AtomicFile`]) for the same `path` fails while this one is
    /// open; a killed process leaves its data in the temporary, crash-safe
    /// up to the last flush (`bsmc recover` makes it a complete file; see
    /// [`crate::recover`]). A `path` that is a device or a FIFO is written in
    /// place.
    pub fn create(path: impl AsRef<Path>, options: LogOptions) -> Result<Self, LogError> {
        let path = path.as_ref();
        options.validate()?;
        let mut file = AtomicFile::create(path).map_err(|source| LogError::Create {
            path: path.to_path_buf(),
            source,
        })?;
        file.keep_on_error(options.keep_partial_on_error);
        file.sync_on_commit(options.sync_on_finish);
        let mut log = Self::new(file, options)?;
        log.on_finish = Some(AtomicFile::commit);
        if log.options.keep_partial_on_error {
            log.on_failure = Some(|f| drop(f.keep_temporary()));
        }
        Ok(log)
    }
}

/// The entries of a `bsmc.summary` record (see [`Logger::write_summary`]):
/// the whole value as JSON under `metrics`, and each top-level field of an
/// object under its own key. For a caller that adds entries of its own
/// (`bsmc run` adds `interrupted`) before [`Logger::write_metadata`].
pub fn summary_entries<S: Serialize + ?Sized>(
    metrics: &S,
) -> Result<BTreeMap<String, String>, LogError> {
    let value = serde_json::to_value(metrics)?;
    let mut entries = BTreeMap::new();
    entries.insert("metrics".to_string(), serde_json::to_string(&value)?);
    if let Value::Object(map) = &value {
        for (k, v) in map {
            let text = match v {
                Value::String(s) => s.clone(),
                other => other.to_string(),
            };
            entries.insert(k.clone(), text);
        }
    }
    Ok(entries)
}

pub(crate) fn log_time_ns(t_secs: f64) -> Result<u64, LogError> {
    if t_secs.is_finite() && (0.0..1.8e10).contains(&t_secs) {
        Ok((t_secs * 1e9).round() as u64)
    } else {
        Err(LogError::BadTime { t_secs })
    }
}

impl<W: Write + Seek> Logger<W> {
    /// Starts a log in `writer` (any `Write + Seek`: a `BufWriter<File>`, a
    /// `Cursor<Vec<u8>>`, ...).
    pub fn new(writer: W, options: LogOptions) -> Result<Self, LogError> {
        options.validate()?;
        let mut writer = McapWriter::new(
            writer,
            crate::PROFILE,
            &format!("bsmc-log {VERSION}"),
            options.compression,
            options.get_compression_level(),
        )?;
        writer.reserve_chunks(options.chunk_buffer_bytes());
        let start_ns = options.start.resolve();
        Ok(Self {
            start_ns,
            writer: Some(writer),
            channels: [None; Kind::ALL.len()],
            sequences: [0; Kind::ALL.len()],
            options,
            last_flush: Instant::now(),
            messages: 0,
            flushes: 0,
            dirty: true,
            on_finish: None,
            on_failure: None,
        })
    }

    /// The `log_time` of the control instant 0 in ns since the UNIX epoch
    /// (see [`LogOptions::start`](crate::LogOptions::start)); also written
    /// into `bsmc.run` as `log_start_ns`.
    pub fn start_ns(&self) -> u64 {
        self.start_ns
    }

    /// The options in use.
    pub fn options(&self) -> &LogOptions {
        &self.options
    }

    /// The open chunk's buffer size (`None`: no writer).
    #[cfg(test)]
    pub(crate) fn chunk_capacity(&self) -> Option<usize> {
        self.writer.as_ref().map(McapWriter::chunk_capacity)
    }

    /// Messages written so far (all channels).
    pub fn messages_written(&self) -> u64 {
        self.messages
    }

    /// Flushes so far (on time, on a full chunk, or asked for; with
    /// [`Logger::compress_on_thread`] a full chunk counts when it is
    /// handed to the output thread).
    pub fn flushes(&self) -> u64 {
        self.flushes
    }

    fn writer(&mut self) -> Result<&mut McapWriter<W>, LogError> {
        self.writer.as_mut().ok_or_else(|| LogError::Poisoned)
    }

    /// Runs `f` on the writer; an error leaves the logger unusable.
    fn with_writer<R>(
        &mut self,
        f: impl FnOnce(&mut McapWriter<W>) -> Result<R, LogError>,
    ) -> Result<R, LogError> {
        let w = self.writer()?;
        let r = f(w);
        if r.is_err() {
            // Keep what is on disk as it is: release the stream without
            // writing a summary over a failed one (a file keeps its
            // temporary: what was flushed is recoverable).
            if let Some(mut inner) = self.writer.take().and_then(McapWriter::into_inner) {
                if let Some(keep) = self.on_failure {
                    keep(&mut inner);
                }
            }
        }
        r
    }

    /// Closes the open chunk (if any) and flushes the underlying writer:
    /// everything logged so far is readable even if the process dies now.
    pub fn flush(&mut self) -> Result<(), LogError> {
        self.with_writer(|w| w.flush().map_err(LogError::from))?;
        self.flushes += 1;
        self.last_flush = Instant::now();
        self.dirty = false;
        Ok(())
    }

    /// Flushes if something was written and the flush interval has passed
    /// since the last flush.
    pub fn flush_if_due(&mut self) -> Result<(), LogError> {
        // no clock read when flushes are by size only (a simulated run)
        if self.dirty
            && self.options.flush_interval != Duration::MAX
            && self.last_flush.elapsed() >= self.options.flush_interval
        {
            self.flush()
        } else {
            Ok(())
        }
    }

    /// How long until a flush is due (`None`: nothing to flush).
    pub(crate) fn time_to_next_flush(&self) -> Option<Duration> {
        self.dirty.then(|| {
            self.options
                .flush_interval
                .saturating_sub(self.last_flush.elapsed())
        })
    }

    /// Makes room for `bytes` more in the open chunk, closing it if needed:
    /// a flush, or with the output on its thread
    /// ([`Logger::compress_on_thread`]) the chunk handed over without a
    /// wait for it to be written; the logger then stays dirty and the time
    /// of the last flush unchanged, so that the flush interval still bounds
    /// what a crash can lose.
    fn reserve(&mut self, bytes: usize) -> Result<(), LogError> {
        let open = self.writer()?.chunk_len() as u64;
        if open > 0 && open + bytes as u64 > self.options.chunk_size_bytes {
            self.with_writer(|w| w.close_chunk().map_err(LogError::from))?;
            self.chunk_closed()?;
        }
        Ok(())
    }

    /// After a chunk closed because it was full (see [`Logger::reserve`]).
    fn chunk_closed(&mut self) -> Result<(), LogError> {
        self.flushes += 1;
        if !self.writer()?.on_thread() {
            // written: a flush like any other
            self.with_writer(|w| w.flush_here().map_err(LogError::from))?;
            self.last_flush = Instant::now();
            self.dirty = false;
        }
        Ok(())
    }

    fn register(&mut self, kind: Kind) -> Result<u16, LogError> {
        let encoding = self.options.encoding;
        let schema = match encoding {
            Encoding::Protobuf => prost::Message::encode_to_vec(&kind.protobuf_schema()),
            Encoding::Json => serde_json::to_vec(&kind.json_schema())?,
        };
        let (schema_encoding, message_encoding) =
            (encoding.schema_encoding(), encoding.message_encoding());
        let (name, topic) = (kind.schema_name(), kind.topic());
        let string = |s: &str| 4 + s.len();
        let schema_bytes =
            RECORD_PREFIX + 2 + string(name) + string(schema_encoding) + 4 + schema.len();
        let channel_bytes = RECORD_PREFIX + 2 + 2 + string(topic) + string(message_encoding) + 4;
        self.reserve(schema_bytes + channel_bytes)?;
        let w = self.writer()?;
        let schema_id = w.add_schema(name, schema_encoding, &schema);
        let id = w.add_channel(schema_id, topic, message_encoding);
        self.channels[kind.index()] = Some(id);
        Ok(id)
    }

    /// Writes a metadata record (outside chunks; it closes the open chunk).
    pub fn write_metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), LogError> {
        self.with_writer(|w| Ok(w.metadata(name, &entries)?))?;
        self.dirty = true;
        Ok(())
    }

    /// Writes `bsmc.run` (scenario, preset, versions, topics, options) and,
    /// when it has any content, `bsmc.config` (controller and scenario
    /// configuration as JSON strings).
    pub fn write_run_info(&mut self, info: &RunInfo) -> Result<(), LogError> {
        let mut run = BTreeMap::new();
        run.insert("scenario".to_string(), info.scenario.clone());
        run.insert("preset".to_string(), info.preset.clone());
        run.insert("application".to_string(), info.application.clone());
        run.insert("bsmc_log_version".to_string(), VERSION.to_string());
        run.insert("topics".to_string(), Kind::ALL.map(Kind::topic).join(","));
        run.insert("log_start_ns".to_string(), self.start_ns.to_string());
        run.insert("profile".to_string(), crate::PROFILE.to_string());
        run.insert(
            "compression".to_string(),
            self.options.compression.name().to_string(),
        );
        run.insert(
            "encoding".to_string(),
            self.options.encoding.name().to_string(),
        );
        if let Some(dt) = info.controller.as_ref().and_then(|c| c.get("dt_secs")) {
            run.insert("dt_secs".to_string(), dt.to_string());
        }
        for (k, v) in &info.extra {
            run.insert(k.clone(), v.clone());
        }
        self.write_metadata(crate::METADATA_RUN, run)?;
        let mut config = BTreeMap::new();
        if let Some(c) = &info.controller {
            config.insert("controller".to_string(), serde_json::to_string(c)?);
        }
        if let Some(d) = &info.controller_debug {
            config.insert("controller_debug".to_string(), d.clone());
        }
        if let Some(s) = &info.scenario_definition {
            config.insert("scenario".to_string(), serde_json::to_string(s)?);
        }
        if !config.is_empty() {
            self.write_metadata(crate::METADATA_CONFIG, config)?;
        }
        Ok(())
    }

    /// Writes the run's summary metrics as the `bsmc.summary` metadata
    /// record: the whole value as JSON under `metrics`, and each top-level
    /// field of an object under its own key.
    pub fn write_summary<S: Serialize + ?Sized>(&mut self, metrics: &S) -> Result<(), LogError> {
        let entries = summary_entries(metrics)?;
        self.write_metadata(crate::METADATA_SUMMARY, entries)
    }

    /// Finishes the file (summary section with schemas, channels,
    /// statistics and indexes; footer) and returns the writer.
    /// For a logger from [`Logger::create`], this is when the file appears
    /// at its path (renamed from its temporary); on error the path keeps
    /// its old content and the temporary is removed (or kept, with
    /// [`LogOptions::keep_partial_on_error`], if writing the summary failed).
    pub fn finish(mut self) -> Result<W, LogError> {
        let mut w = self.writer.take().ok_or(LogError::Poisoned)?;
        if let Err(e) = w.finish() {
            // as a failed write: the stream released, a kept temporary kept
            if let (Some(mut inner), Some(keep)) = (w.into_inner(), self.on_failure) {
                keep(&mut inner);
            }
            return Err(e.into());
        }
        let mut inner = w.into_inner().ok_or(LogError::Poisoned)?;
        if let Some(commit) = self.on_finish.take() {
            commit(&mut inner)?;
        }
        Ok(inner)
    }

    /// [`Logger::finish`], dropping the writer.
    pub fn close(self) -> Result<(), LogError> {
        self.finish().map(drop)
    }
}

/// Dropped without [`Logger::finish`] or [`Logger::close`] (an error path, a
/// panic): a logger writing any `Write + Seek` finishes its file; one from
/// [`Logger::create`] publishes nothing: its temporary is removed and the
/// path keeps its old content (only a killed process leaves the temporary,
/// for `bsmc recover`).
impl<W: Write + Seek> Drop for Logger<W> {
    fn drop(&mut self) {
        if let Some(mut w) = self.writer.take() {
            if self.on_finish.is_some() {
                // unfinished: dropping the writer's file removes the temporary
                return;
            }
            let _ = w.finish();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::options::wall_clock_ns;
    use crate::{Compression, LogStart};
    use std::io::{Cursor, SeekFrom};

    /// A `Write + Seek` that counts `flush` calls.
    #[derive(Default)]
    struct Counting {
        inner: Cursor<Vec<u8>>,
        flushes: usize,
    }
    impl Write for Counting {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.inner.write(b)
        }
        fn flush(&mut self) -> std::io::Result<()> {
            self.flushes += 1;
            Ok(())
        }
    }
    impl Seek for Counting {
        fn seek(&mut self, p: SeekFrom) -> std::io::Result<u64> {
            self.inner.seek(p)
        }
    }

    fn plant(t: f64) -> crate::PlantRecord {
        crate::PlantRecord {
            q: t.sin(),
            ..Default::default()
        }
    }

    #[test]
    fn zero_interval_flushes_every_record_and_a_long_one_only_full_chunks() {
        let mut log = Logger::new(
            Counting::default(),
            LogOptions::new().flush_interval(Duration::ZERO),
        )
        .expect("logger");
        for k in 0..10 {
            log.log(k as f64 * 0.002, &plant(0.1)).expect("log");
        }
        assert_eq!(log.flushes(), 10);
        let w = log.finish().expect("finish");
        assert!(w.flushes >= 10);

        let mut log = Logger::new(
            Counting::default(),
            LogOptions::new().flush_interval(Duration::from_secs(3600)),
        )
        .expect("logger");
        for k in 0..10 {
            log.log(k as f64 * 0.002, &plant(0.1)).expect("log");
        }
        assert_eq!(log.flushes(), 0, "10 small records fit one chunk");
    }

    #[test]
    fn chunks_stay_within_the_bound() {
        let limit = 4096;
        for encoding in Encoding::ALL {
            let mut log = Logger::new(
                Cursor::new(Vec::new()),
                LogOptions::new()
                    .encoding(encoding)
                    .compression(Compression::None)
                    .chunk_size_bytes(limit),
            )
            .expect("logger");
            for k in 0..2000 {
                log.log(k as f64 * 0.002, &plant(0.1)).expect("log");
            }
            let bytes = log.finish().expect("finish").into_inner();
            let mut sizes = Vec::new();
            for rec in mcap::read::LinearReader::new(&bytes).expect("reader") {
                if let mcap::records::Record::Chunk { header, .. } = rec.expect("record") {
                    sizes.push(header.uncompressed_size);
                }
            }
            assert!(sizes.len() > 10, "{encoding}: {} chunks", sizes.len());
            assert!(sizes.iter().all(|&s| s <= limit), "{sizes:?}");
            let small = sizes.iter().filter(|&&s| s <= limit / 2).count();
            assert!(small <= 1, "chunks are filled: {sizes:?}");
            let n = mcap::MessageStream::new(&bytes).expect("stream").count();
            assert_eq!(n, 2000);
        }
    }

    #[test]
    fn bad_times_and_options_are_errors() {
        let mut log = Logger::new(Cursor::new(Vec::new()), LogOptions::new()).expect("logger");
        for t in [-1e-3, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                log.log(t, &plant(0.1)),
                Err(LogError::BadTime { .. })
            ));
        }
        assert!(Logger::new(
            Cursor::new(Vec::new()),
            LogOptions::new().chunk_size_bytes(10)
        )
        .is_err());
        // compression levels: within the codec's range, defaults by encoding
        assert!(Logger::new(
            Cursor::new(Vec::new()),
            LogOptions::new().compression_level(23)
        )
        .is_err());
        assert!(Logger::new(
            Cursor::new(Vec::new()),
            LogOptions::new()
                .compression(Compression::Lz4)
                .compression_level(-1)
        )
        .is_err());
        assert!(Logger::new(
            Cursor::new(Vec::new()),
            LogOptions::new().compression_level(-5)
        )
        .is_ok());
        // without compression the level is not used, whatever it is
        assert!(Logger::new(
            Cursor::new(Vec::new()),
            LogOptions::new()
                .compression_level(30)
                .compression(Compression::None)
        )
        .is_ok());
        assert_eq!(LogOptions::new().get_compression_level(), -3);
        assert_eq!(
            LogOptions::new()
                .encoding(Encoding::Json)
                .get_compression_level(),
            1
        );
        assert_eq!("LZ4".parse::<Compression>().ok(), Some(Compression::Lz4));
        assert!("gzip".parse::<Compression>().is_err());
    }

    #[test]
    fn log_time_is_the_control_instant_in_ns() {
        assert_eq!(log_time_ns(0.0).ok(), Some(0));
        assert_eq!(log_time_ns(3.0 * 0.002).ok(), Some(6_000_000));
        assert_eq!(log_time_ns(19_999.0 * 0.002).ok(), Some(39_998_000_000));
    }

    #[test]
    fn log_time_starts_at_the_configured_instant_and_the_header_names_the_profile() {
        let before = wall_clock_ns();
        let mut log = Logger::new(Cursor::new(Vec::new()), LogOptions::new()).expect("logger");
        let start = log.start_ns();
        assert!(
            start >= before && start <= wall_clock_ns(),
            "wall clock by default"
        );
        log.write_run_info(&RunInfo::new("s", "p")).expect("info");
        log.log(0.004, &plant(0.0)).expect("log");
        let bytes = log.finish().expect("finish").into_inner();
        let m = mcap::MessageStream::new(&bytes)
            .expect("stream")
            .next()
            .expect("one")
            .expect("message");
        assert_eq!(m.log_time, start + 4_000_000);
        let mut profile = None;
        let mut logged_start = None;
        for rec in mcap::read::LinearReader::new(&bytes).expect("reader") {
            match rec.expect("record") {
                mcap::records::Record::Header(h) => profile = Some(h.profile),
                mcap::records::Record::Metadata(md) if md.name == crate::METADATA_RUN => {
                    logged_start = md.metadata.get("log_start_ns").cloned();
                }
                _ => {}
            }
        }
        assert_eq!(profile.as_deref(), Some(crate::PROFILE));
        assert_eq!(logged_start, Some(start.to_string()));

        let fixed = 1_700_000_000_000_000_000;
        let mut log = Logger::new(
            Cursor::new(Vec::new()),
            LogOptions::new().start(LogStart::UnixNs(fixed)),
        )
        .expect("logger");
        log.log(0.002, &plant(0.0)).expect("log");
        let bytes = log.finish().expect("finish").into_inner();
        let m = mcap::MessageStream::new(&bytes)
            .expect("stream")
            .next()
            .expect("one")
            .expect("message");
        assert_eq!(
            (m.log_time, m.publish_time),
            (fixed + 2_000_000, fixed + 2_000_000)
        );

        assert_eq!("now".parse::<LogStart>().ok(), Some(LogStart::WallClock));
        assert_eq!("0".parse::<LogStart>().ok(), Some(LogStart::UnixNs(0)));
        assert_eq!(
            "1700000000.5".parse::<LogStart>().ok(),
            Some(LogStart::UnixNs(1_700_000_000_500_000_000))
        );
        for bad in ["-1", "yesterday", "inf", "2e10"] {
            assert!(bad.parse::<LogStart>().is_err(), "{bad}");
        }
    }

    #[test]
    fn dropping_finishes_the_file() {
        let mut buf = Vec::new();
        {
            let mut log = Logger::new(Cursor::new(&mut buf), LogOptions::new()).expect("logger");
            log.log(0.0, &plant(0.0)).expect("log");
        }
        let summary = mcap::read::Summary::read(&buf)
            .expect("summary")
            .expect("present");
        assert_eq!(summary.stats.map(|s| s.message_count), Some(1));
    }

    #[test]
    fn a_file_logger_dropped_unfinished_publishes_nothing() {
        let dir = std::env::temp_dir().join(format!("bsmc-drop-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("run.mcap");
        std::fs::write(&path, b"the good old log").expect("old");
        {
            let mut log = Logger::create(&path, LogOptions::new()).expect("logger");
            log.log(0.0, &plant(0.0)).expect("log");
            // an error path: the logger goes out of scope unfinished
        }
        {
            let mut log =
                crate::BackgroundLogger::create(&path, LogOptions::new()).expect("background");
            log.log(0.0, &plant(0.0)).expect("log");
        }
        assert_eq!(std::fs::read(&path).expect("read"), b"the good old log");
        assert!(!crate::partial_path(&path).exists(), "temporary removed");
        // finished, it replaces the old file
        let mut log = crate::BackgroundLogger::create(&path, LogOptions::new()).expect("bg");
        log.log(0.0, &plant(0.0)).expect("log");
        log.close().expect("close");
        let bytes = std::fs::read(&path).expect("read");
        assert_eq!(mcap::MessageStream::new(&bytes).expect("stream").count(), 1);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
