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
use std::time::Duration;

use foxglove::websocket::Capability;
use foxglove::{
    ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, WebSocketServer,
    WebSocketServerHandle,
};
use serde_json::Value;

use crate::logger::log_time_ns;
use crate::records::{AnyRecord, Kind};
use crate::{Encoding, LogError, LogSink, LogStart, RunInfo};

/// Records the live view's queue holds (about 1.6 s of a 2 ms loop's five
/// records a step) before it drops new ones ([`LiveServer::dropped`]).
pub const LIVE_QUEUE_CAPACITY: usize = 4096;

/// How often the clients' clock (the Time capability) is advanced, in log
/// time: 50 times a second, whatever the loop's rate. Each broadcast is a
/// control message queued for every client, and the server disconnects a
/// client whose control queue fills.
const TIME_BROADCAST_NS: u64 = 20_000_000;

/// How often the publisher thread looks for queued records: it polls, so
/// that queuing a record never has to wake a thread (a syscall).
const POLL_INTERVAL: Duration = Duration::from_millis(2);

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
    tx: Option<SyncSender<(u64, AnyRecord)>>,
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
    rx: Receiver<(u64, AnyRecord)>,
    channels: Vec<Arc<RawChannel>>,
    handle: Arc<WebSocketServerHandle>,
) -> Vec<Arc<RawChannel>> {
    let mut buf = Vec::with_capacity(1024);
    let mut clock: Option<u64> = None;
    loop {
        loop {
            match rx.try_recv() {
                Ok((log_time, record)) => {
                    // the clients' clock follows the loop, at most 50 Hz
                    if clock.is_none_or(|c| log_time >= c.saturating_add(TIME_BROADCAST_NS)) {
                        clock = Some(log_time);
                        handle.broadcast_time(log_time);
                    }
                    let channel = channels.get(record.kind().index());
                    // protobuf encoding into a Vec cannot fail
                    if let (Some(channel), Ok(())) =
                        (channel, record.encode(Encoding::Protobuf, &mut buf))
                    {
                        channel.log_with_meta(
                            &buf,
                            PartialMetadata {
                                log_time: Some(log_time),
                            },
                        );
                    }
                }
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => return channels,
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
        let handle = Arc::new(
            WebSocketServer::new()
                .name(format!("bsmc {}", crate::VERSION))
                .context(&context)
                .capabilities([Capability::Time])
                .bind(addr.ip().to_string(), addr.port())
                .start_blocking()
                .map_err(live_err)?,
        );
        let addr = SocketAddr::new(addr.ip(), handle.port());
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

    /// Records dropped from the view so far because its queue was full.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Queues `record` at the control instant `t_secs` for the clients
    /// subscribed to its channel (a full queue drops it, see the type's
    /// docs). Errors: a bad time; the publisher thread gone.
    pub fn log_any(&mut self, t_secs: f64, record: &AnyRecord) -> Result<(), LogError> {
        let log_time = log_time_ns(t_secs)?
            .checked_add(self.start_ns)
            .ok_or(LogError::BadTime { t_secs })?;
        let Some(tx) = &self.tx else {
            return Err(LogError::Poisoned);
        };
        match tx.try_send((log_time, *record)) {
            Ok(()) => Ok(()),
            Err(TrySendError::Full(_)) => {
                self.dropped += 1;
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
            // the publisher has ended, so this is the last reference
            if let Ok(h) = Arc::try_unwrap(h) {
                h.stop().wait_blocking();
            }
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
    /// Nothing: a live view has no metadata records.
    fn write_run_info(&mut self, _info: &RunInfo) -> Result<(), LogError> {
        Ok(())
    }
    /// Nothing: a live view has no metadata records.
    fn write_summary_value(&mut self, _metrics: &Value) -> Result<(), LogError> {
        Ok(())
    }
}
