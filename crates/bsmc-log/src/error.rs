//! The crate's error type.

use std::path::PathBuf;

/// Everything that can go wrong while logging.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LogError {
    /// The log file could not be created.
    #[error("{path}: {source}")]
    Create {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A file could not be read.
    #[error("{path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The `mcap` crate failed reading a log or writing a recovered one
    /// ([`recover`](crate::recover)). An I/O failure shows the OS error text
    /// (e.g. `No space left on device (os error 28)`).
    #[error("mcap: {}", mcap_text(.0))]
    Mcap(#[from] mcap::McapError),
    /// Writing or flushing the log's file (or other `Write`) failed: the OS
    /// error text (e.g. `i/o: No space left on device (os error 28)`).
    #[error("i/o: {0}")]
    Io(#[from] std::io::Error),
    /// A record or metadata value could not be encoded as JSON.
    #[error("json: {0}")]
    Json(#[from] serde_json::Error),
    /// The live server could not start or serve.
    #[error("live view: {0}")]
    Live(String),
    /// A protobuf message could not be decoded as its channel's record.
    #[error("protobuf: {0}")]
    Decode(#[from] prost::DecodeError),
    /// A channel that is not one of bsmc's (unknown topic or encoding).
    #[error("not a bsmc channel: {0}")]
    UnknownChannel(String),
    /// A record's time cannot be a log time (negative, not finite or past year 2554).
    #[error("time {t_secs} s is not a valid log time (finite, >= 0, < 1.8e10 s)")]
    BadTime {
        /// The offending time (s).
        t_secs: f64,
    },
    /// An option is out of range.
    #[error("option {option}: {message}")]
    BadOption {
        /// Which option.
        option: &'static str,
        /// Why.
        message: String,
    },
    /// The logger was used after an earlier write failed.
    #[error("the log is unusable after an earlier error")]
    Poisoned,
}

/// The MCAP error's text, with the OS error of an I/O failure (mcap's own
/// message for it names no cause).
fn mcap_text(e: &mcap::McapError) -> String {
    match e {
        mcap::McapError::Io(io) => format!("write failed: {io}"),
        other => other.to_string(),
    }
}
