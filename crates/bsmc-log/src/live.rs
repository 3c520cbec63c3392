//! The live view: bsmc's records served over the Foxglove WebSocket
//! protocol (the Foxglove SDK's server), so that Foxglove shows a running
//! loop as it runs: Foxglove -> Open connection -> Foxglove WebSocket ->
//! `ws://127.0.0.1:8765` (the address given to [`LiveServer::start`]).
//!
//! The channels are the log's: the same topics, schema names, protobuf
//! schemas and protobuf messages a [`Logger`](crate::Logger) writes with
//! [`Encoding::Protobuf`], each message's timestamp its log time (`start +
//! t`). A client receives the messages of the channels it subscribes to
//! from then on. The loop's thread only queues each record; a publisher
//! thread encodes and sends them (see [`LiveServer`]).

use std::net::SocketAddr;
use std::sync::mpsc::{self, Receiver, SyncSender, TryRecvError, TrySendError};
use std::sync::Arc;
use std::thread::JoinHandle;

use foxglove::websocket::Capability;
use foxglove::{
    ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, WebSocketServer,
    WebSocketServerHandle,
};
use serde_json::Value;

use crate::background::POLL_INTERVAL;

mod legacy;
use crate::logger::log_time_ns;
use crate::records::{
    AnyRecord, ControlRecord, EstimatesRecord, Kind, MeasurementRecord, ReferenceRecord,
};
use crate::{Encoding, LogError, LogSink, LogStart, RunInfo};
pub use legacy::LEGACY_SUBPROTOCOL;

/// What the loop's thread queues for the publisher: records at a log time.
// Not boxed: the queue's slots are allocated once, boxing a step would
// allocate on the loop's thread at every step.
#[allow(clippy::large_enum_variant)]
enum Item {
    One(u64, AnyRecord),
    /// A step's four controller records: queued (or dropped) together.
    Step(u64, [AnyRecord; 4]),
}

/// Items the live view's queue holds before it drops new ones
/// ([`LiveServer::dropped`]): a record, or a step's four controller records
/// queued together by [`LiveServer::log_step_records`] (two items a step
/// with the plant's: about 4 s of a 2 ms loop).
pub const LIVE_QUEUE_CAPACITY: usize = 4096;

/// How often the clients' clock (the Time capability) is advanced, in log
/// time: 50 times a second, whatever the loop's rate. Each broadcast is a
/// control message queued for every client, and the server disconnects a
/// client whose control queue fills.
const TIME_BROADCAST_NS: u64 = 20_000_000;

/// A Foxglove WebSocket server of bsmc's channels: Foxglove -> Open
/// connection -> Foxglove WebSocket -> `ws://127.0.0.1:8765` (the address
/// given to [`LiveServer::start`]) shows the loop as it runs.
///
/// The channels are the log's: the same topics, schema names, protobuf
/// schemas and protobuf messages a [`Logger`](crate::Logger) writes with
/// [`Encoding::Protobuf`], each message's timestamp its log time (`start +
/// t`). A client receives the messages of the channels it subscribes to
/// from then on.
///
/// The caller's thread only copies each record into a bounded queue
/// ([`LIVE_QUEUE_CAPACITY`]; no allocation, no system call). A publisher
/// thread encodes the records, advances the clients' clock (at most 50
/// times a second) and hands them to the server's own threads, which send
/// them to the subscribed clients. A view is not a record: when the queue
/// is full the new record is dropped and counted ([`LiveServer::dropped`])
/// rather than make the loop wait; a file written beside it (a
/// [`BackgroundLogger`](crate::BackgroundLogger) in a [`Tee`](crate::Tee))
/// loses nothing. Dropping the server (or [`LiveServer::stop`]) publishes
/// what is queued and closes every connection.
pub struct LiveServer {
    handle: Option<Arc<WebSocketServerHandle>>,
    /// The accepting proxy's thread and its stop flag (see `legacy`).
    proxy: Option<(JoinHandle<()>, Arc<std::sync::atomic::AtomicBool>)>,
    tx: Option<SyncSender<Item>>,
    publisher: Option<JoinHandle<Vec<Arc<RawChannel>>>>,
    addr: SocketAddr,
    start_ns: u64,
    dropped: u64,
    // keeps the channels' context (not the SDK's global one) alive
    _context: Arc<Context>,
}

impl std::fmt::Debug for LiveServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveServer")
            .field("addr", &self.addr)
            .field("start_ns", &self.start_ns)
            .field("running", &self.handle.is_some())
            .field("dropped", &self.dropped)
            .finish_non_exhaustive()
    }
}

fn live_err(e: impl std::fmt::Display) -> LogError {
    LogError::Live(e.to_string())
}

/// The publisher thread: encodes the queued records and sends them to the
/// server until the queue closes (everything queued is published first).
/// Returns the channels, for the caller to close after the server stops.
fn publish(
    rx: Receiver<Item>,
    channels: Vec<Arc<RawChannel>>,
    handle: Arc<WebSocketServerHandle>,
) -> Vec<Arc<RawChannel>> {
    let mut buf = Vec::with_capacity(1024);
    // the clients' clock, and the latest log time queued
    let mut clock: Option<u64> = None;
    let mut latest: Option<u64> = None;
    let mut send = |log_time: u64, record: &AnyRecord| {
        latest = Some(log_time);
        // the clients' clock follows the loop, at most 50 Hz
        if clock.is_none_or(|c| log_time >= c.saturating_add(TIME_BROADCAST_NS)) {
            clock = Some(log_time);
            handle.broadcast_time(log_time);
        }
        let channel = channels.get(record.kind().index());
        // protobuf encoding into a Vec cannot fail
        if let (Some(channel), Ok(())) = (channel, record.encode(Encoding::Protobuf, &mut buf)) {
            channel.log_with_meta(
                &buf,
                PartialMetadata {
                    log_time: Some(log_time),
                },
            );
        }
    };
    loop {
        loop {
            match rx.try_recv() {
                Ok(Item::One(log_time, record)) => send(log_time, &record),
                Ok(Item::Step(log_time, records)) => {
                    records.iter().for_each(|r| send(log_time, r));
                }
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => {
                    // the clock ends at the last message
                    if let Some(t) = latest.filter(|&t| clock.is_none_or(|c| t > c)) {
                        handle.broadcast_time(t);
                    }
                    return channels;
                }
            }
        }
        std::thread::sleep(POLL_INTERVAL);
    }
}

impl LiveServer {
    /// How long [`LiveServer::stop`] lets connected clients receive the last
    /// messages before it closes their connections.
    pub const DRAIN: std::time::Duration = std::time::Duration::from_millis(200);

    /// Starts serving on `addr` (port 0: any free port, see
    /// [`LiveServer::local_addr`]); `start` is the clock of the messages'
    /// timestamps, as [`LogOptions::start`](crate::LogOptions::start) is a
    /// log's.
    pub fn start(addr: SocketAddr, start: LogStart) -> Result<Self, LogError> {
        let context = Context::new();
        let mut channels = Vec::with_capacity(Kind::ALL.len());
        for kind in Kind::ALL {
            let schema = prost::Message::encode_to_vec(&kind.protobuf_schema());
            let channel = ChannelBuilder::new(kind.topic())
                .context(&context)
                .message_encoding(Encoding::Protobuf.message_encoding())
                .schema(Schema::new(
                    kind.schema_name(),
                    Encoding::Protobuf.schema_encoding(),
                    schema,
                ))
                .build_raw()
                .map_err(live_err)?;
            channels.push(channel);
        }
        // the address the clients connect to is ours: the SDK's server sits
        // behind a proxy on the loopback that also lets in clients of the
        // legacy subprotocol (see `legacy`)
        let listener = std::net::TcpListener::bind(addr)?;
        let addr = listener.local_addr()?;
        let handle = Arc::new(
            WebSocketServer::new()
                .name(format!("bsmc {}", crate::VERSION))
                .context(&context)
                .capabilities([Capability::Time])
                .bind("127.0.0.1", 0)
                .start_blocking()
                .map_err(live_err)?,
        );
        let upstream = SocketAddr::from(([127, 0, 0, 1], handle.port()));
        let stop_proxy = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let proxy = match legacy::spawn(listener, upstream, Arc::clone(&stop_proxy)) {
            Ok(p) => p,
            Err(e) => {
                if let Ok(h) = Arc::try_unwrap(handle) {
                    h.stop().wait_blocking();
                }
                return Err(e.into());
            }
        };
        let (tx, rx) = mpsc::sync_channel(LIVE_QUEUE_CAPACITY);
        let for_publisher = Arc::clone(&handle);
        let publisher = std::thread::Builder::new()
            .name("bsmc-live".into())
            .spawn(move || publish(rx, channels, for_publisher));
        let publisher = match publisher {
            Ok(p) => p,
            Err(e) => {
                if let Ok(h) = Arc::try_unwrap(handle) {
                    h.stop().wait_blocking();
                }
                return Err(e.into());
            }
        };
        Ok(Self {
            handle: Some(handle),
            proxy: Some((proxy, stop_proxy)),
            tx: Some(tx),
            publisher: Some(publisher),
            addr,
            start_ns: start.resolve(),
            dropped: 0,
            _context: context,
        })
    }

    /// The address the server listens on (`ws://` + this).
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// The timestamp of the control instant 0 (ns since the UNIX epoch).
    pub fn start_ns(&self) -> u64 {
        self.start_ns
    }

    /// Clients connected now.
    pub fn clients(&self) -> usize {
        self.handle.as_ref().map_or(0, |h| h.client_count())
    }

    /// Records dropped from the view so far because its queue was full (a
    /// step's four controller records count four).
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Queues `record` at the control instant `t_secs` for the clients
    /// subscribed to its channel (a full queue drops it, see the type's
    /// docs). Errors: a bad time; the publisher thread gone.
    pub fn log_any(&mut self, t_secs: f64, record: &AnyRecord) -> Result<(), LogError> {
        let log_time = self.log_time(t_secs)?;
        self.queue(Item::One(log_time, *record), 1)
    }

    /// Queues one step's four controller records together (all served, or
    /// all dropped).
    pub fn log_step_records(
        &mut self,
        t_secs: f64,
        reference: ReferenceRecord,
        measurement: MeasurementRecord,
        control: ControlRecord,
        estimates: EstimatesRecord,
    ) -> Result<(), LogError> {
        let log_time = self.log_time(t_secs)?;
        let records = [
            reference.into(),
            measurement.into(),
            control.into(),
            estimates.into(),
        ];
        self.queue(Item::Step(log_time, records), 4)
    }

    fn log_time(&self, t_secs: f64) -> Result<u64, LogError> {
        log_time_ns(t_secs)?
            .checked_add(self.start_ns)
            .ok_or(LogError::BadTime { t_secs })
    }

    /// Queues `item` (of `records` records) for the publisher.
    fn queue(&mut self, item: Item, records: u64) -> Result<(), LogError> {
        let Some(tx) = &self.tx else {
            return Err(LogError::Poisoned);
        };
        match tx.try_send(item) {
            Ok(()) => Ok(()),
            Err(TrySendError::Full(_)) => {
                self.dropped += records;
                Ok(())
            }
            Err(TrySendError::Disconnected(_)) => {
                self.tx = None;
                Err(LogError::Live(
                    "the live view's publisher thread stopped".into(),
                ))
            }
        }
    }

    /// Stops the server: publishes what is queued, then closes every
    /// connection and waits for it.
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        // closing the queue ends the publisher once it has sent the rest
        self.tx = None;
        let channels = self
            .publisher
            .take()
            .and_then(|p| p.join().ok())
            .unwrap_or_default();
        if let Some(h) = self.handle.take() {
            if h.client_count() > 0 {
                // the server's shutdown drops what its client queues still
                // hold: give them the last messages first
                std::thread::sleep(Self::DRAIN);
            }
            // the publisher has ended (joined above, or never started), so
            // this is the last reference
            match Arc::try_unwrap(h) {
                Ok(h) => h.stop().wait_blocking(),
                Err(_) => debug_assert!(false, "the live publisher still holds the server"),
            }
        }
        // the SDK has closed its sockets: the proxied connections end; stop
        // accepting new ones
        if let Some((accept, stop)) = self.proxy.take() {
            stop.store(true, std::sync::atomic::Ordering::Relaxed);
            let _ = accept.join();
        }
        for c in &channels {
            c.close();
        }
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        self.shutdown();
    }
}

impl LogSink for LiveServer {
    fn log_any(&mut self, t_secs: f64, record: &AnyRecord) -> Result<(), LogError> {
        LiveServer::log_any(self, t_secs, record)
    }
    fn log_step_records(
        &mut self,
        t_secs: f64,
        reference: ReferenceRecord,
        measurement: MeasurementRecord,
        control: ControlRecord,
        estimates: EstimatesRecord,
    ) -> Result<(), LogError> {
        LiveServer::log_step_records(self, t_secs, reference, measurement, control, estimates)
    }
    /// Nothing: a live view has no metadata records.
    fn write_run_info(&mut self, _info: &RunInfo) -> Result<(), LogError> {
        Ok(())
    }
    /// Nothing: a live view has no metadata records.
    fn write_summary_value(&mut self, _metrics: &Value) -> Result<(), LogError> {
        Ok(())
    }
}
