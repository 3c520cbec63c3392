//! `Logger::compress_on_thread`: the same file as a logger that compresses
//! in line, a flush that still means "written", and a write error that
//! comes back from a later call instead of being lost with the thread.

use std::io::{self, Cursor, Seek, SeekFrom, Write};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use bsmc_log::{
    Compression, Encoding, LogError, LogOptions, LogStart, Logger, PlantRecord, RunInfo,
    StepRecords,
};

fn step(k: usize) -> StepRecords {
    let t = k as f64 * 0.002;
    let mut r = StepRecords::default();
    r.reference.y_d = t.sin();
    r.measurement.y = 0.9 * t.sin();
    r.control.voltage = (3.0 * t).cos();
    r.estimates.x1_hat = t.sin() - 1e-3;
    r.plant.q = 0.9 * t.sin();
    r.plant.v = 0.9 * t.cos();
    r
}

fn options(compression: Compression, encoding: Encoding) -> LogOptions {
    LogOptions::new()
        .compression(compression)
        .encoding(encoding)
        .start(LogStart::UnixNs(0))
        .flush_interval(Duration::MAX)
        // small chunks: many closed by size on the way
        .chunk_size_bytes(8 * 1024)
}

fn log(threaded: bool, compression: Compression, encoding: Encoding) -> Vec<u8> {
    let mut log =
        Logger::new(Cursor::new(Vec::new()), options(compression, encoding)).expect("logger");
    if threaded {
        log.compress_on_thread().expect("thread");
    }
    log.write_run_info(&RunInfo::new("s", "p")).expect("info");
    for k in 0..3000 {
        log.log_step_and_plant(k as f64 * 0.002, &step(k))
            .expect("step");
        if k == 1500 {
            log.flush().expect("flush");
        }
    }
    log.write_summary(&serde_json::json!({ "steps": 3000 }))
        .expect("summary");
    log.finish().expect("finish").into_inner()
}

#[test]
fn the_file_is_the_same_bytes_as_when_compressed_in_line() {
    for compression in Compression::ALL {
        for encoding in Encoding::ALL {
            let here = log(false, compression, encoding);
            let there = log(true, compression, encoding);
            assert!(here == there, "{compression}, {encoding}");
            let n = mcap::MessageStream::new(&there).expect("stream").count();
            assert_eq!(n, 5 * 3000, "{compression}, {encoding}");
        }
    }
}

/// A file whose bytes the test can read while the logger holds it.
#[derive(Clone, Default)]
struct Shared {
    bytes: Arc<Mutex<Vec<u8>>>,
    pos: u64,
    /// Writes past this many bytes fail.
    room: Option<usize>,
}

impl Write for Shared {
    fn write(&mut self, b: &[u8]) -> io::Result<usize> {
        let mut v = self.bytes.lock().expect("lock");
        if self.room.is_some_and(|room| v.len() + b.len() > room) {
            return Err(io::Error::new(io::ErrorKind::StorageFull, "no room"));
        }
        let at = self.pos as usize;
        if v.len() < at + b.len() {
            v.resize(at + b.len(), 0);
        }
        v[at..at + b.len()].copy_from_slice(b);
        self.pos += b.len() as u64;
        Ok(b.len())
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl Seek for Shared {
    fn seek(&mut self, to: SeekFrom) -> io::Result<u64> {
        let len = self.bytes.lock().expect("lock").len() as u64;
        self.pos = match to {
            SeekFrom::Start(p) => p,
            SeekFrom::End(d) => len.saturating_add_signed(d),
            SeekFrom::Current(d) => self.pos.saturating_add_signed(d),
        };
        Ok(self.pos)
    }
}

/// Messages readable from an unfinished file (chunks written so far).
fn readable(bytes: &[u8]) -> usize {
    mcap::MessageStream::new_with_options(bytes, mcap::read::Options::IgnoreEndMagic.into())
        .expect("stream")
        .map_while(Result::ok)
        .count()
}

#[test]
fn a_flush_returns_once_everything_logged_is_written() {
    let file = Shared::default();
    let mut log =
        Logger::new(file.clone(), options(Compression::Zstd, Encoding::Protobuf)).expect("logger");
    log.compress_on_thread().expect("thread");
    for k in 0..2000 {
        log.log(k as f64 * 0.002, &step(k).plant).expect("log");
        if k % 500 == 499 {
            log.flush().expect("flush");
            let bytes = file.bytes.lock().expect("lock").clone();
            assert_eq!(readable(&bytes), k + 1, "after the flush at {k}");
        }
    }
    // the timed flush too: a zero interval flushes at every record
    let file = Shared::default();
    let mut log = Logger::new(
        file.clone(),
        options(Compression::Zstd, Encoding::Protobuf).flush_interval(Duration::ZERO),
    )
    .expect("logger");
    log.compress_on_thread().expect("thread");
    for k in 0..50 {
        log.log(k as f64 * 0.002, &PlantRecord::default())
            .expect("log");
        let bytes = file.bytes.lock().expect("lock").clone();
        assert_eq!(readable(&bytes), k + 1);
    }
    log.close().expect("close");
}

#[test]
fn a_write_error_on_the_thread_comes_back_and_poisons_the_logger() {
    let file = Shared {
        room: Some(40_000),
        ..Shared::default()
    };
    let mut log =
        Logger::new(file.clone(), options(Compression::None, Encoding::Protobuf)).expect("logger");
    log.compress_on_thread().expect("thread");
    let mut failed_at = None;
    for k in 0..100_000 {
        if let Err(e) = log.log_step_and_plant(k as f64 * 0.002, &step(k)) {
            assert!(
                matches!(&e, LogError::Io(io) if io.kind() == io::ErrorKind::StorageFull),
                "{e}"
            );
            failed_at = Some(k);
            break;
        }
    }
    // 40 kB of a few hundred bytes a step: the error comes back within the
    // chunks queued behind the one that did not fit
    let k = failed_at.expect("the error came back");
    assert!(k < 1000, "after {k} steps");
    assert!(matches!(
        log.log_step_and_plant(1.0, &step(0)),
        Err(LogError::Poisoned)
    ));
    // what was written before the error is still a readable prefix
    let bytes = file.bytes.lock().expect("lock").clone();
    assert!(bytes.len() <= 40_000);
    assert!(readable(&bytes) > 0);
}
