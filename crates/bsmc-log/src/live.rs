//! The live view: bsmc's records served over the Foxglove WebSocket
//! protocol (the Foxglove SDK's server), so that Foxglove shows a running
//! loop as it runs: Foxglove -> Open connection -> Foxglove WebSocket ->
//! `ws://127.0.0.1:8765` (the address given to [`LiveServer::start`]).
//!
//! The channels are the log's: the same topics, schema names, protobuf
//! schemas and protobuf messages a [`Logger`](crate::Logger) writes with
//! [`Encoding::Protobuf`], each message's timestamp its log time (`start +
//! t`). A client receives the messages of the channels it subscribes to
//! from then on; with no client connected a record costs its encoding only.

use std::net::SocketAddr;
use std::sync::Arc;

use foxglove::websocket::Capability;
use foxglove::{ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, WebSocketServer};
use serde_json::Value;

use crate::logger::log_time_ns;
use crate::records::{AnyRecord, Kind};
use crate::{Encoding, LogError, LogSink, LogStart, RunInfo};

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
/// Records are encoded on the caller's thread (protobuf, about a
/// microsecond) and handed to the server's own threads, which send them to
/// the subscribed clients. Dropping the server (or [`LiveServer::stop`])
/// closes every connection.
pub struct LiveServer {
    handle: Option<foxglove::WebSocketServerHandle>,
    channels: Vec<Arc<RawChannel>>,
    addr: SocketAddr,
    start_ns: u64,
    /// The latest time broadcast to the clients.
    clock_ns: u64,
    buf: Vec<u8>,
    // keeps the channels' context (not the SDK's global one) alive
    _context: Arc<Context>,
}

impl std::fmt::Debug for LiveServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveServer")
            .field("addr", &self.addr)
            .field("start_ns", &self.start_ns)
            .field("running", &self.handle.is_some())
            .finish_non_exhaustive()
    }
}

fn live_err(e: impl std::fmt::Display) -> LogError {
    LogError::Live(e.to_string())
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
        let handle = WebSocketServer::new()
            .name(format!("bsmc {}", crate::VERSION))
            .context(&context)
            .capabilities([Capability::Time])
            .bind(addr.ip().to_string(), addr.port())
            .start_blocking()
            .map_err(live_err)?;
        let addr = SocketAddr::new(addr.ip(), handle.port());
        Ok(Self {
            handle: Some(handle),
            channels,
            addr,
            start_ns: start.resolve(),
            clock_ns: 0,
            buf: Vec::with_capacity(1024),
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

    /// Sends `record` at the control instant `t_secs` to the clients
    /// subscribed to its channel.
    pub fn log_any(&mut self, t_secs: f64, record: &AnyRecord) -> Result<(), LogError> {
        let log_time = log_time_ns(t_secs)?
            .checked_add(self.start_ns)
            .ok_or(LogError::BadTime { t_secs })?;
        let Some(channel) = self.channels.get(record.kind().index()) else {
            return Err(LogError::Poisoned);
        };
        if self.handle.is_none() {
            return Err(LogError::Poisoned);
        }
        if let Some(h) = &self.handle {
            // the clients' clock follows the loop (the Time capability)
            if log_time > self.clock_ns {
                self.clock_ns = log_time;
                h.broadcast_time(log_time);
            }
        }
        record.encode(Encoding::Protobuf, &mut self.buf)?;
        channel.log_with_meta(
            &self.buf,
            PartialMetadata {
                log_time: Some(log_time),
            },
        );
        Ok(())
    }

    /// Stops the server: closes every connection and waits for it.
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        if let Some(h) = self.handle.take() {
            if h.client_count() > 0 {
                // the server's shutdown drops what its client queues still
                // hold: give them the last messages first
                std::thread::sleep(Self::DRAIN);
            }
            h.stop().wait_blocking();
        }
        for c in &self.channels {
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
