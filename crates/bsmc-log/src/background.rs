//! A logger that keeps encoding, compression, file I/O and the flush timer
//! off the control loop's thread.

use std::collections::BTreeMap;
use std::fmt;
use std::io::{Seek, Write};
use std::path::Path;
use std::sync::mpsc::{self, Receiver, SyncSender, TryRecvError, TrySendError};
use std::thread::JoinHandle;
use std::time::Duration;

use bsmc_core::{Estimates, Reference, StepOutput};
use serde::Serialize;
use serde_json::Value;

use crate::logger::log_time_ns;
use crate::options::wall_clock_ns;
use crate::records::{
    AnyRecord, ControlRecord, EstimatesRecord, MeasurementRecord, Record, ReferenceRecord,
    StepRecords,
};
use crate::{AtomicFile, LogError, LogOptions, Logger, PublishTime, RunInfo};

/// Commands queued: room for about 4 s of a 2 ms loop that queues a step
/// as one command ([`BackgroundLogger::log_step`],
/// [`BackgroundLogger::log_step_and_plant`]), 2 s with the plant's record
/// as a second ([`BackgroundLogger::log`]), before a logging call waits. A command is about 480 bytes: the queue is 1 MiB,
/// within a core's L2 cache beside the loop's own data.
pub const QUEUE_CAPACITY: usize = 2048;

// Not boxed: the queue's slots are allocated once, boxing a step would
// allocate on the control thread at every step.
#[allow(clippy::large_enum_variant)]
enum Command {
    Record {
        t_secs: f64,
        publish_ns: Option<u64>,
        record: AnyRecord,
    },
    /// One step's records, each as its own type (an `AnyRecord` is as
    /// large as the largest record: four of them and a plant record in a
    /// second command moved 1.5 KB per step through the queue, and the
    /// copies cost the loop's thread more than encoding them cost the writer).
    Step {
        t_secs: f64,
        publish_ns: Option<u64>,
        records: StepRecords,
        /// `records.plant` is logged too.
        plant: bool,
    },
    Metadata {
        name: String,
        entries: BTreeMap<String, String>,
    },
    RunInfo(Box<RunInfo>),
    Summary(Value),
    Flush(SyncSender<Result<(), LogError>>),
    /// Finish the file (from `finish`/`close`); a queue that closes without
    /// it (the logger dropped) drops the logger unfinished.
    Finish,
}

/// A [`Logger`] on a writer thread.
///
/// The control loop's thread only copies each record into a bounded queue
/// ([`QUEUE_CAPACITY`] commands; a full queue blocks the caller rather than
/// drop data). The writer thread encodes, compresses and writes, and flushes
/// when [`LogOptions::flush_interval`] has passed since the last flush even
/// if the loop stops logging, so the crash-safety bound holds for a stalled
/// loop too. A write error ends the thread; the next call returns it.
///
/// [`BackgroundLogger::finish`] writes what is queued, finishes the file,
/// waits for the thread and returns the writer or the error. Dropping it
/// waits for the thread and then does what dropping its [`Logger`] does
/// (a `Write + Seek` logger finishes its file; one from
/// [`BackgroundLogger::create`] publishes nothing).
pub struct BackgroundLogger<W: Write + Seek + Send + 'static> {
    tx: Option<SyncSender<Command>>,
    worker: Option<JoinHandle<Result<W, LogError>>>,
    wall_clock: bool,
    options: LogOptions,
    start_ns: u64,
}

impl<W: Write + Seek + Send + 'static> fmt::Debug for BackgroundLogger<W> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("BackgroundLogger")
            .field("options", &self.options)
            .field("running", &self.tx.is_some())
            .finish_non_exhaustive()
    }
}

impl BackgroundLogger<AtomicFile> {
    /// Starts a log that replaces the file at `path` when finished (see
    /// [`Logger::create`]: a temporary renamed into place, a second writer
    /// refused) and a writer thread for it.
    pub fn create(path: impl AsRef<Path>, options: LogOptions) -> Result<Self, LogError> {
        Logger::create(path, options)?.into_background()
    }
}

impl<W: Write + Seek + Send + 'static> Logger<W> {
    /// Moves this logger onto a writer thread.
    pub fn into_background(self) -> Result<BackgroundLogger<W>, LogError> {
        let options = self.options().clone();
        let start_ns = self.start_ns();
        let (tx, rx) = mpsc::sync_channel(QUEUE_CAPACITY);
        let worker = std::thread::Builder::new()
            .name("bsmc-log-writer".into())
            .spawn(move || serve(self, rx))?;
        Ok(BackgroundLogger {
            tx: Some(tx),
            worker: Some(worker),
            wall_clock: options.get_publish_time() == PublishTime::WallClock,
            options,
            start_ns,
        })
    }
}

fn apply<W: Write + Seek>(log: &mut Logger<W>, cmd: Command) -> Result<(), LogError> {
    match cmd {
        Command::Record {
            t_secs,
            publish_ns,
            record,
        } => log.log_any_at(t_secs, publish_ns, &record),
        Command::Step {
            t_secs,
            publish_ns,
            records,
            plant,
        } => log.log_step_at(t_secs, publish_ns, &records, plant),
        Command::Metadata { name, entries } => log.write_metadata(&name, entries),
        Command::RunInfo(info) => log.write_run_info(&info),
        Command::Summary(v) => log.write_summary(&v),
        Command::Flush(reply) => {
            let r = log.flush();
            let failed = r.is_err();
            let _ = reply.send(r);
            if failed {
                Err(LogError::Poisoned)
            } else {
                Ok(())
            }
        }
        // handled by `serve`
        Command::Finish => Ok(()),
    }
}

/// How long a logging call waits before it tries a full queue again.
const FULL_QUEUE_NAP: Duration = Duration::from_micros(100);

/// How often the writer thread (and the live view's publisher) looks for
/// queued commands. It polls rather than blocks so that queuing a record
/// never has to wake a thread (a syscall per record would cost more than
/// encoding it, and a woken writer thread is put on the waker's core: the
/// loop and the writer then took turns on one core while the other idled).
pub(crate) const POLL_INTERVAL: Duration = Duration::from_millis(2);

/// How soon the writer thread looks again after it found more than one
/// command (a loop logging faster than real time); each look that finds
/// none doubles the nap, up to [`POLL_INTERVAL`], and one that finds a
/// single command (a real-time loop's step) keeps it. A simulation fills
/// the queue in about 1 ms, well within [`POLL_INTERVAL`]: with a fixed
/// 2 ms nap it waited, queue full, for the writer's next look (a run logged
/// to MCAP took 17 ms instead of 9); a 2 ms real-time loop still wakes the
/// writer about once a step.
const BUSY_POLL_INTERVAL: Duration = Duration::from_micros(50);

fn serve<W: Write + Seek>(mut log: Logger<W>, rx: Receiver<Command>) -> Result<W, LogError> {
    // from the start as if busy: a run's first steps come at once
    let mut poll = BUSY_POLL_INTERVAL;
    loop {
        let mut found = 0usize;
        loop {
            match rx.try_recv() {
                Ok(Command::Finish) => return log.finish(),
                Ok(cmd) => {
                    found += 1;
                    apply(&mut log, cmd)?;
                }
                Err(TryRecvError::Empty) => break,
                // dropped without finish: see `Logger`'s `Drop`
                Err(TryRecvError::Disconnected) => return Err(LogError::Poisoned),
            }
        }
        log.flush_if_due()?;
        poll = match found {
            0 => (poll * 2).min(POLL_INTERVAL),
            1 => poll,
            _ => BUSY_POLL_INTERVAL,
        };
        let nap = log.time_to_next_flush().map_or(poll, |d| d.min(poll));
        std::thread::sleep(nap);
    }
}

impl<W: Write + Seek + Send + 'static> BackgroundLogger<W> {
    /// Starts a log in `writer` on a writer thread.
    pub fn new(writer: W, options: LogOptions) -> Result<Self, LogError> {
        Logger::new(writer, options)?.into_background()
    }

    /// The options in use.
    pub fn options(&self) -> &LogOptions {
        &self.options
    }

    /// The `log_time` of the control instant 0 (see [`Logger::start_ns`]).
    pub fn start_ns(&self) -> u64 {
        self.start_ns
    }

    /// The writer thread's error (it has stopped).
    fn failure(&mut self) -> LogError {
        self.tx = None;
        match self.worker.take().map(JoinHandle::join) {
            Some(Ok(Err(e))) => e,
            _ => LogError::Poisoned,
        }
    }

    /// Queues `cmd`, waiting while the queue is full. It waits by polling
    /// (`try_send`, then a nap of [`FULL_QUEUE_NAP`]), not in a blocking
    /// `send`: a sender parked in the channel makes the writer thread wake
    /// it with a system call for every command it takes, which cost more
    /// than encoding the command once a loop outran the writer (a 20 s
    /// `paper-sim` run to MCAP took 40 ms instead of 25).
    fn send(&mut self, cmd: Command) -> Result<(), LogError> {
        let mut cmd = cmd;
        loop {
            let full = match &self.tx {
                Some(tx) => match tx.try_send(cmd) {
                    Ok(()) => return Ok(()),
                    Err(TrySendError::Full(c)) => c,
                    Err(TrySendError::Disconnected(_)) => return Err(self.failure()),
                },
                None => return Err(LogError::Poisoned),
            };
            cmd = full;
            std::thread::sleep(FULL_QUEUE_NAP);
        }
    }

    fn publish_ns(&self) -> Option<u64> {
        self.wall_clock.then(wall_clock_ns)
    }

    /// Queues one record (see [`Logger::log`]).
    pub fn log<R: Record>(&mut self, t_secs: f64, record: &R) -> Result<(), LogError> {
        log_time_ns(t_secs)?;
        let cmd = Command::Record {
            t_secs,
            publish_ns: self.publish_ns(),
            record: (*record).into(),
        };
        self.send(cmd)
    }

    /// Queues a record of any kind.
    pub fn log_any(&mut self, t_secs: f64, record: &AnyRecord) -> Result<(), LogError> {
        log_time_ns(t_secs)?;
        let cmd = Command::Record {
            t_secs,
            publish_ns: self.publish_ns(),
            record: *record,
        };
        self.send(cmd)
    }

    /// Queues one controller step (see [`Logger::log_step`]).
    pub fn log_step<T: Copy + Into<f64>>(
        &mut self,
        t_secs: f64,
        y: T,
        reference: &Reference<T>,
        output: &StepOutput<T>,
        estimates: &Estimates<T>,
    ) -> Result<(), LogError> {
        let records = StepRecords::from_step(y, reference, output, estimates);
        self.send_step(t_secs, records, false)
    }

    /// Queues one step's four controller records as one command.
    pub fn log_step_records(
        &mut self,
        t_secs: f64,
        reference: ReferenceRecord,
        measurement: MeasurementRecord,
        control: ControlRecord,
        estimates: EstimatesRecord,
    ) -> Result<(), LogError> {
        let records = StepRecords::controller(reference, measurement, control, estimates);
        self.send_step(t_secs, records, false)
    }

    /// Queues one step's four controller records and the plant's record as
    /// one command (see [`LogSink::log_step_and_plant`](crate::LogSink::log_step_and_plant)).
    pub fn log_step_and_plant(&mut self, t_secs: f64, r: &StepRecords) -> Result<(), LogError> {
        self.send_step(t_secs, *r, true)
    }

    fn send_step(
        &mut self,
        t_secs: f64,
        records: StepRecords,
        plant: bool,
    ) -> Result<(), LogError> {
        log_time_ns(t_secs)?;
        let cmd = Command::Step {
            t_secs,
            publish_ns: self.publish_ns(),
            records,
            plant,
        };
        self.send(cmd)
    }

    /// Queues a metadata record (see [`Logger::write_metadata`]).
    pub fn write_metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), LogError> {
        self.send(Command::Metadata {
            name: name.to_string(),
            entries,
        })
    }

    /// Queues the run's metadata (see [`Logger::write_run_info`]).
    pub fn write_run_info(&mut self, info: &RunInfo) -> Result<(), LogError> {
        self.send(Command::RunInfo(Box::new(info.clone())))
    }

    /// Queues the summary metrics (see [`Logger::write_summary`]).
    pub fn write_summary<S: Serialize + ?Sized>(&mut self, metrics: &S) -> Result<(), LogError> {
        let v = serde_json::to_value(metrics)?;
        self.send(Command::Summary(v))
    }

    /// Waits until everything queued so far is written, the open chunk
    /// closed and the writer flushed.
    pub fn flush(&mut self) -> Result<(), LogError> {
        let (reply, done) = mpsc::sync_channel(1);
        self.send(Command::Flush(reply))?;
        match done.recv() {
            Ok(r) => r,
            Err(_) => Err(self.failure()),
        }
    }

    /// Writes what is queued, finishes the file and returns the writer.
    pub fn finish(mut self) -> Result<W, LogError> {
        if let Some(tx) = self.tx.take() {
            // a worker that already stopped reports its error below
            let _ = tx.send(Command::Finish);
        }
        match self.worker.take().map(JoinHandle::join) {
            Some(Ok(r)) => r,
            _ => Err(LogError::Poisoned),
        }
    }

    /// [`BackgroundLogger::finish`], dropping the writer.
    pub fn close(self) -> Result<(), LogError> {
        self.finish().map(drop)
    }
}

impl<W: Write + Seek + Send + 'static> Drop for BackgroundLogger<W> {
    fn drop(&mut self) {
        self.tx = None;
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::PlantRecord;
    use std::io::Cursor;
    use std::time::Instant;

    #[test]
    fn everything_queued_is_written_in_order() {
        let mut log =
            BackgroundLogger::new(Cursor::new(Vec::new()), LogOptions::new()).expect("logger");
        log.write_run_info(&RunInfo::new("s", "p")).expect("info");
        for k in 0..3000 {
            let t = k as f64 * 0.002;
            log.log(
                t,
                &PlantRecord {
                    q: t,
                    ..Default::default()
                },
            )
            .expect("log");
        }
        log.write_summary(&serde_json::json!({"steps": 3000}))
            .expect("summary");
        let start = log.start_ns();
        let bytes = log.finish().expect("finish").into_inner();
        let msgs: Vec<_> = mcap::MessageStream::new(&bytes)
            .expect("stream")
            .collect::<Result<_, _>>()
            .expect("messages");
        assert_eq!(msgs.len(), 3000);
        for (k, m) in msgs.iter().enumerate() {
            assert_eq!(m.sequence as usize, k);
            assert_eq!(m.log_time - start, k as u64 * 2_000_000);
        }
        let summary = mcap::read::Summary::read(&bytes)
            .expect("summary")
            .expect("present");
        let names: Vec<_> = summary
            .metadata_indexes
            .iter()
            .map(|m| m.name.as_str())
            .collect();
        assert_eq!(names, ["bsmc.run", "bsmc.summary"]);
    }

    /// A writer whose contents the test can see while the logger runs.
    #[derive(Clone, Default)]
    struct Shared(std::sync::Arc<std::sync::Mutex<Cursor<Vec<u8>>>>);
    impl Write for Shared {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0
                .lock()
                .map_err(|_| std::io::ErrorKind::Other)?
                .write(b)
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }
    impl Seek for Shared {
        fn seek(&mut self, p: std::io::SeekFrom) -> std::io::Result<u64> {
            self.0
                .lock()
                .map_err(|_| std::io::ErrorKind::Other)?
                .seek(p)
        }
    }

    #[test]
    fn a_stalled_loop_is_still_flushed_on_time() {
        let shared = Shared::default();
        let mut log = BackgroundLogger::new(
            shared.clone(),
            LogOptions::new().flush_interval(Duration::from_millis(50)),
        )
        .expect("logger");
        log.log(0.0, &PlantRecord::default()).expect("log");
        // nothing else is logged: the writer thread must close the chunk by itself
        let start = Instant::now();
        let readable = loop {
            let bytes = shared.0.lock().expect("lock").get_ref().clone();
            let n = mcap::read::LinearReader::new(&bytes)
                .expect("magic")
                .take_while(Result::is_ok)
                .filter(|r| matches!(r, Ok(mcap::records::Record::Chunk { .. })))
                .count();
            if n == 1 || start.elapsed() > Duration::from_secs(5) {
                break n;
            }
            std::thread::sleep(Duration::from_millis(10));
        };
        assert_eq!(readable, 1, "the chunk was closed without further writes");
        assert!(start.elapsed() < Duration::from_secs(2));
        drop(log);
    }
}
