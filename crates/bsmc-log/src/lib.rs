// The crate root: its docs are README.md; it declares the modules and
// exports the public items.
#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

pub(crate) mod atomic;
mod background;
mod config;
mod error;
#[cfg(feature = "live")]
mod live;
mod logger;
mod options;
mod records;
mod recover;
mod scan;
mod sink;
mod writer;

pub use atomic::{
    is_being_written, partial_path, read_bounded, recover_hint, remove_open_temporaries,
    set_aside_killed_log, AtomicFile,
};
pub use background::{BackgroundLogger, QUEUE_CAPACITY};
pub use config::{controller_config_json, strict_config_json};
pub use error::LogError;
pub use logger::{summary_entries, Logger, METADATA_CONFIG, METADATA_RUN, METADATA_SUMMARY};
pub use options::{
    Compression, Encoding, LogOptions, LogStart, PublishTime, RunInfo, DEFAULT_CHUNK_SIZE_BYTES,
    DEFAULT_FLUSH_INTERVAL,
};

#[cfg(feature = "live")]
pub use live::{LiveServer, LEGACY_SUBPROTOCOL, LIVE_QUEUE_CAPACITY};
pub use records::{
    topics, AnyRecord, ControlRecord, DeadzoneRecord, EstimatesRecord, FaultsRecord, FieldType,
    FrictionRecord, Kind, MeasurementRecord, PlantRecord, ProtoMessage, Record, ReferenceRecord,
    StepRecords, TermsRecord, PROTO_PACKAGE,
};
pub use recover::{recover, Recovered, MAX_RECOVER_INPUT_BYTES, METADATA_RECOVERED};
pub use scan::{record_length_limit, scan_records, Tail};
pub use sink::{LogSink, Tee};

/// This crate's version, written into every log's `bsmc.run` metadata.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
/// The MCAP header's profile: names bsmc's record schemas and their version
/// (bumped when a record's fields change incompatibly).
pub const PROFILE: &str = "bsmc.v1";
