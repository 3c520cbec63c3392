//! What the logger writes per message: one record, or one step's records
//! at one instant (the hot path of a logged loop).

use std::io::{Seek, Write};

use bsmc_core::{Estimates, Reference, StepOutput};

use super::{log_time_ns, Logger};
use crate::options::{wall_clock_ns, PublishTime};
use crate::records::{AnyRecord, Record, StepRecords};
use crate::LogError;

impl<W: Write + Seek> Logger<W> {
    /// Logs one record on its channel (registered on first use), with log
    /// time = `t_secs` (the control-instant time) in ns and the channel's next
    /// sequence number (from 0: the step index when every step is logged).
    pub fn log<R: Record>(&mut self, t_secs: f64, record: &R) -> Result<(), LogError> {
        self.log_at(t_secs, None, record)
    }

    /// Logs a record of any kind (see [`Logger::log`]).
    pub fn log_any(&mut self, t_secs: f64, record: &AnyRecord) -> Result<(), LogError> {
        self.log_any_at(t_secs, None, record)
    }

    pub(crate) fn log_any_at(
        &mut self,
        t_secs: f64,
        publish_ns: Option<u64>,
        record: &AnyRecord,
    ) -> Result<(), LogError> {
        match record {
            AnyRecord::Reference(r) => self.log_at(t_secs, publish_ns, r),
            AnyRecord::Measurement(r) => self.log_at(t_secs, publish_ns, r),
            AnyRecord::Control(r) => self.log_at(t_secs, publish_ns, r),
            AnyRecord::Estimates(r) => self.log_at(t_secs, publish_ns, r),
            AnyRecord::Plant(r) => self.log_at(t_secs, publish_ns, r),
        }
    }

    /// [`Logger::log`] with the publish time given (the background logger
    /// takes the wall clock on the caller's thread).
    pub(crate) fn log_at<R: Record>(
        &mut self,
        t_secs: f64,
        publish_ns: Option<u64>,
        record: &R,
    ) -> Result<(), LogError> {
        let (log_time, publish_time) = self.times(t_secs, publish_ns)?;
        self.put(log_time, publish_time, record)?;
        self.flush_if_due()
    }

    /// One step's records at one instant, as one call: the time stamps and
    /// the flush check once for all of them (per message they were a fifth
    /// of the logger's work), and no copy into an [`AnyRecord`] each.
    /// `plant`: `r.plant` is logged too.
    pub(crate) fn log_step_at(
        &mut self,
        t_secs: f64,
        publish_ns: Option<u64>,
        r: &StepRecords,
        plant: bool,
    ) -> Result<(), LogError> {
        let (log_time, publish_time) = self.times(t_secs, publish_ns)?;
        self.put(log_time, publish_time, &r.reference)?;
        self.put(log_time, publish_time, &r.measurement)?;
        self.put(log_time, publish_time, &r.control)?;
        self.put(log_time, publish_time, &r.estimates)?;
        if plant {
            self.put(log_time, publish_time, &r.plant)?;
        }
        self.flush_if_due()
    }

    /// Logs one step's four controller records and the plant's record at
    /// `t_secs` (a simulated step), as [`Logger::log`] of each would.
    pub fn log_step_and_plant(&mut self, t_secs: f64, r: &StepRecords) -> Result<(), LogError> {
        self.log_step_at(t_secs, None, r, true)
    }

    /// A message's log time and publish time (the wall clock's, read once
    /// here when the caller did not give it).
    fn times(&self, t_secs: f64, publish_ns: Option<u64>) -> Result<(u64, u64), LogError> {
        let log_time = log_time_ns(t_secs)?
            .checked_add(self.start_ns)
            .ok_or_else(|| LogError::BadTime { t_secs })?;
        let publish_time = match (self.options.publish_time, publish_ns) {
            (PublishTime::LogTime, _) => log_time,
            (PublishTime::WallClock, Some(ns)) => ns,
            (PublishTime::WallClock, None) => wall_clock_ns(),
        };
        Ok((log_time, publish_time))
    }

    /// Appends one message to the open chunk (its channel registered on
    /// first use), closing the chunk first when it is full.
    fn put<R: Record>(
        &mut self,
        log_time: u64,
        publish_time: u64,
        record: &R,
    ) -> Result<(), LogError> {
        let k = R::KIND.index();
        let channel_id = match self.channels[k] {
            Some(id) => id,
            None => self.register(R::KIND)?,
        };
        let (sequence, encoding) = (self.sequences[k], self.options.encoding);
        let limit = self.options.chunk_size_bytes;
        let closed = self.with_writer(|w| {
            w.message_in_place(channel_id, sequence, log_time, publish_time, limit, |buf| {
                crate::records::append_record(record, encoding, buf)
            })
        })?;
        if closed {
            self.chunk_closed()?;
        }
        self.sequences[k] = self.sequences[k].wrapping_add(1);
        self.messages += 1;
        self.dirty = true;
        Ok(())
    }

    /// Logs one controller step: the reference, the measurement `y`, the
    /// output and the estimates after the step, all at `t_secs`.
    pub fn log_step<T: Copy + Into<f64>>(
        &mut self,
        t_secs: f64,
        y: T,
        reference: &Reference<T>,
        output: &StepOutput<T>,
        estimates: &Estimates<T>,
    ) -> Result<(), LogError> {
        let r = StepRecords::from_step(y, reference, output, estimates);
        self.log_step_at(t_secs, None, &r, false)
    }
}

impl<W: Write + Seek + Send + 'static> Logger<W> {
    /// From now on compresses and writes each closed chunk (and the
    /// metadata records, and the flushes) on a thread of its own, in order,
    /// while the caller encodes the next chunk: for a loop that logs faster
    /// than real time, such as a simulation (`bsmc run --mcap`), whose
    /// caller has no deadline, so that logging splits over two cores (a
    /// chunk closed while three wait to be written is compressed by the
    /// caller, and at the finish the last chunk once one waits). The
    /// file's bytes do not change; [`Logger::flush`] still returns once
    /// everything logged is written; a write error on the thread comes back
    /// from a later call (the next chunk handed over, metadata record,
    /// flush or finish), which poisons the logger as any write error does.
    /// A thread that cannot be started is an error that leaves the logger
    /// as it was, writing on the caller's thread. A control loop with a deadline uses a
    /// [`BackgroundLogger`](crate::BackgroundLogger) instead, which takes
    /// the encoding off its thread too.
    ///
    /// ```
    /// use std::io::Cursor;
    /// use bsmc_log::{LogOptions, Logger, PlantRecord};
    ///
    /// let mut log = Logger::new(Cursor::new(Vec::new()), LogOptions::new()).unwrap();
    /// log.compress_on_thread().unwrap();
    /// for k in 0..10_000 {
    ///     let t = k as f64 * 0.002;
    ///     log.log(t, &PlantRecord { q: t.sin(), ..Default::default() }).unwrap();
    /// }
    /// let bytes = log.finish().unwrap().into_inner();
    /// assert_eq!(mcap::MessageStream::new(&bytes).unwrap().count(), 10_000);
    /// ```
    pub fn compress_on_thread(&mut self) -> Result<(), LogError> {
        // a failed start gives the output back: nothing to poison
        Ok(self.writer()?.write_on_thread()?)
    }
}
