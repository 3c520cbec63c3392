//! The file's side of a [`McapWriter`](super::McapWriter) on a thread of
//! its own: closed chunks compressed (unless the writer did) and written,
//! metadata records and flushes, in the order the writer hands them over.
//!
//! For a loop that logs faster than real time (a simulation), where the
//! caller has no deadline: the caller encodes the messages into the open
//! chunk, this thread compresses and writes the closed ones, and the work
//! splits over two cores at one hand-over per chunk. On the 2-core
//! machine, for a 20 s `paper-sim` log, zstd and the file's system calls
//! were about as much work as the simulation, and encoding a third of it.
//! When this thread falls behind ([`OutputThread::pending`]), the caller
//! compresses the chunks it closes itself and hands them over ready to
//! write (see [`McapWriter::close_chunk`](super::McapWriter::close_chunk)).
//!
//! Both sides poll rather than block: a thread blocked in a channel is
//! woken by a system call, onto the waker's core, where the two then took
//! turns while the other core idled (compression on a thread woken that
//! way gave no gain over compressing in line).

use std::collections::BTreeMap;
use std::io::{self, Write};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TryRecvError, TrySendError};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use super::{ChunkData, Output};

/// Closed chunks queued before the caller waits (256 KiB of records at
/// the default chunk size).
const DEPTH: usize = 4;

/// The thread's first nap after it found work, and the caller's while it
/// waits; each empty look doubles the thread's, up to [`NAP_MAX`].
const NAP_MIN: Duration = Duration::from_micros(50);
/// The longest nap of an idle thread (a real-time loop of 2 ms steps
/// closes a 64 KiB chunk about every 0.3 s); a flush or the finish wakes
/// it at once.
const NAP_MAX: Duration = Duration::from_millis(2);

enum Job {
    Chunk(ChunkData),
    Metadata(String, BTreeMap<String, String>),
    Flush,
}

/// What the thread hands back when it ends: the output, and the error it
/// stopped at.
type Ended<W> = (Output<W>, io::Result<()>);

pub(super) struct OutputThread<W: Write> {
    jobs: Option<SyncSender<Job>>,
    /// Written chunks' buffers, cleared, for the next ones.
    recycled: Receiver<ChunkData>,
    flushed: Receiver<()>,
    /// Chunks handed over and not yet written.
    pending: Arc<AtomicUsize>,
    /// `None` from the thread: it never received the output (`spawn`
    /// reports that case itself).
    worker: Option<JoinHandle<Option<Ended<W>>>>,
}

fn stopped() -> io::Error {
    io::Error::other("the log's output thread stopped")
}

impl<W: Write + Send + 'static> OutputThread<W> {
    /// Starts the thread with `out`; gives `out` back with the error (a
    /// failed start is rare and the output large: boxed).
    pub(super) fn spawn(out: Output<W>) -> Result<Self, Box<(io::Error, Output<W>)>> {
        let (jobs, work) = mpsc::sync_channel(DEPTH);
        let (recycle, recycled) = mpsc::sync_channel(DEPTH + 1);
        let (flush_done, flushed) = mpsc::sync_channel(1);
        // `out` goes to the thread once it runs, so a failed spawn keeps it
        let (give, take) = mpsc::sync_channel::<Output<W>>(1);
        let pending = Arc::new(AtomicUsize::new(0));
        let written = Arc::clone(&pending);
        let worker = std::thread::Builder::new()
            .name("bsmc-log-output".into())
            .spawn(move || {
                let out = take.recv().ok()?;
                Some(serve(out, &work, &recycle, &flush_done, &written))
            });
        let worker = match worker {
            Ok(w) => w,
            Err(e) => return Err(Box::new((e, out))),
        };
        if let Err(mpsc::SendError(out)) = give.send(out) {
            return Err(Box::new((stopped(), out)));
        }
        Ok(Self {
            jobs: Some(jobs),
            recycled,
            flushed,
            pending,
            worker: Some(worker),
        })
    }
}

impl<W: Write> OutputThread<W> {
    /// A cleared chunk to fill next: a written one's, or a new one.
    pub(super) fn spare(&mut self) -> Option<ChunkData> {
        self.recycled.try_recv().ok()
    }

    fn send(&mut self, job: Job) -> io::Result<()> {
        let mut job = job;
        loop {
            let tx = self.jobs.as_ref().ok_or_else(stopped)?;
            match tx.try_send(job) {
                Ok(()) => return Ok(()),
                Err(TrySendError::Full(j)) => {
                    job = j;
                    std::thread::sleep(NAP_MIN);
                }
                Err(TrySendError::Disconnected(_)) => return Err(stopped()),
            }
        }
    }

    fn wake(&self) {
        if let Some(w) = &self.worker {
            w.thread().unpark();
        }
    }

    /// Chunks handed over that the thread has not written yet.
    pub(super) fn pending(&self) -> usize {
        self.pending.load(Ordering::Acquire)
    }

    /// Hands over a closed chunk (compressed already or not).
    pub(super) fn chunk(&mut self, chunk: ChunkData) -> io::Result<()> {
        self.pending.fetch_add(1, Ordering::AcqRel);
        let r = self.send(Job::Chunk(chunk));
        if r.is_err() {
            self.pending.fetch_sub(1, Ordering::AcqRel);
        }
        r
    }

    /// Hands over a metadata record.
    pub(super) fn metadata(
        &mut self,
        name: &str,
        entries: &BTreeMap<String, String>,
    ) -> io::Result<()> {
        self.send(Job::Metadata(name.to_string(), entries.clone()))
    }

    /// Waits until everything handed over is written and the output flushed.
    pub(super) fn flush(&mut self) -> io::Result<()> {
        self.send(Job::Flush)?;
        self.wake();
        loop {
            match self.flushed.try_recv() {
                Ok(()) => return Ok(()),
                Err(TryRecvError::Empty) => std::thread::sleep(NAP_MIN),
                Err(TryRecvError::Disconnected) => return Err(stopped()),
            }
        }
    }

    /// Ends the thread once it has written everything handed over, and
    /// takes the output back with the error the thread stopped at (`None`:
    /// the output was lost with the thread, which only a panic in it does).
    pub(super) fn join(mut self) -> Option<Ended<W>> {
        self.end()
    }

    fn end(&mut self) -> Option<Ended<W>> {
        self.jobs = None;
        self.wake();
        self.worker.take()?.join().ok().flatten()
    }
}

impl<W: Write> Drop for OutputThread<W> {
    fn drop(&mut self) {
        // the output comes back and is dropped here (an unfinished file)
        let _ = self.end();
    }
}

/// The thread: each job in turn until the queue closes or a write fails.
fn serve<W: Write>(
    mut out: Output<W>,
    work: &Receiver<Job>,
    recycle: &SyncSender<ChunkData>,
    flush_done: &SyncSender<()>,
    pending: &AtomicUsize,
) -> Ended<W> {
    let mut nap = NAP_MIN;
    loop {
        let job = match work.try_recv() {
            Ok(job) => job,
            Err(TryRecvError::Empty) => {
                std::thread::park_timeout(nap);
                nap = (nap * 2).min(NAP_MAX);
                continue;
            }
            Err(TryRecvError::Disconnected) => return (out, Ok(())),
        };
        nap = NAP_MIN;
        let r = match job {
            Job::Chunk(mut chunk) => {
                // flushed after each chunk, as a chunk closed in line is
                let r = out.chunk(&chunk).and_then(|()| out.out.flush());
                pending.fetch_sub(1, Ordering::AcqRel);
                chunk.clear();
                let _ = recycle.try_send(chunk);
                r
            }
            Job::Metadata(name, entries) => out.metadata(&name, &entries),
            Job::Flush => out.out.flush().map(|()| {
                let _ = flush_done.try_send(());
            }),
        };
        if let Err(e) = r {
            return (out, Err(e));
        }
    }
}
