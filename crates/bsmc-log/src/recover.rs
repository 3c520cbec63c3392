//! Rewriting a killed log (the chunks up to its last flush, no summary
//! section, no footer) into a complete MCAP file.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use mcap::records::{MessageHeader, Metadata, Record};

use crate::{partial_path, AtomicFile, LogError, VERSION};

/// Name of the metadata record [`recover`] adds to the files it writes.
pub const METADATA_RECOVERED: &str = "bsmc.recovered";

/// What [`recover`] found and wrote.
#[derive(Clone, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub struct Recovered {
    /// Messages copied (every complete one, in file order).
    pub messages: u64,
    /// Channels copied.
    pub channels: usize,
    /// Names of the metadata records copied, in file order.
    pub metadata: Vec<String>,
    /// Why reading stopped before a footer (the truncated tail), or `None`
    /// when the input was a complete file.
    pub tail: Option<String>,
}

/// `p` with its directory made canonical (the file itself need not exist).
fn resolved(p: &Path) -> Option<std::path::PathBuf> {
    let dir = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    Some(std::fs::canonicalize(dir).ok()?.join(p.file_name()?))
}

/// Largest file [`recover`] reads (bytes): 4 GiB. It reads the whole input;
/// larger files, and inputs that are not regular files (`/dev/zero`, a
/// FIFO), are refused before they are read.
pub const MAX_RECOVER_INPUT_BYTES: u64 = 4 << 30;

/// Reads the MCAP file `input` as far as it is intact (every record up to
/// the first truncated or corrupt one; chunks are checked against their CRC)
/// and writes `output` as a complete file: the same header profile, schemas,
/// channels (topics, encodings, metadata), messages in their order with
/// their sequence numbers, log and publish times, and metadata records, plus
/// a [`METADATA_RECOVERED`] record (`source`, `messages`, `tail`,
/// `bsmc_log_version`); then a summary section and footer, so a seeking
/// reader (e.g. the official Python reader's `make_reader(f).iter_messages()`)
/// reads it.
///
/// `output` is written atomically (see [`AtomicFile`]). When `input` is
/// `output`'s own temporary (`.NAME.partial`, what a killed
/// [`crate::Logger::create`] leaves), it is removed once `output` is in
/// place, so the path can be written again.
pub fn recover(input: &Path, output: &Path) -> Result<Recovered, LogError> {
    let read_err = |source| LogError::Read {
        path: input.to_path_buf(),
        source,
    };
    if resolved(input).is_some() && resolved(input) == resolved(output) {
        return Err(LogError::Create {
            path: output.to_path_buf(),
            source: std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "is the input file: give another path for the recovered file",
            ),
        });
    }
    // a log still being written (a `--realtime --mcap` run's temporary) is
    // not recovered: the run would lose it, and it is not finished. The
    // input's lock is held to the end, so no writer takes it over (or
    // truncates it) while it is read, and it is removed, if it is removed,
    // while held (only a regular file is opened: a FIFO would block)
    let being_written = || {
        read_err(std::io::Error::new(
            std::io::ErrorKind::WouldBlock,
            "is being written by a running process (it holds the file's lock): \
             recover it after that process ends or is killed",
        ))
    };
    let regular = std::fs::metadata(input).map_err(read_err)?.is_file();
    let held = if regular {
        match crate::atomic::lock_at(input, std::fs::OpenOptions::new().read(true)) {
            Ok(Some(f)) => Some(f),
            Ok(None) => return Err(being_written()),
            Err(e) => return Err(read_err(e)),
        }
    } else {
        None // refused by the bounded read, with its own message
    };
    let bytes = crate::read_bounded(input, MAX_RECOVER_INPUT_BYTES).map_err(read_err)?;
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(LogError::Read {
            path: input.to_path_buf(),
            source: std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                "not an MCAP file (no MCAP magic at its start)",
            ),
        });
    }
    // however the two paths are spelled (`./x`, absolute, relative)
    let own_temp = resolved(&partial_path(output)).is_some()
        && resolved(&partial_path(output)) == resolved(input);
    let create_err = |source| LogError::Create {
        path: output.to_path_buf(),
        source,
    };
    let file = if own_temp {
        let name = output
            .file_name()
            .map_or_else(|| "output".into(), |n| n.to_string_lossy().into_owned());
        AtomicFile::create_at(
            output,
            &output.with_file_name(format!(".{name}.recovering.partial")),
        )
    } else {
        AtomicFile::create(output)
    }
    .map_err(create_err)?;

    // streamed: the writer starts at the header (the first record), each
    // record is copied as it is read, so memory is the input, one chunk
    // and the writer's indexes, whatever the log holds
    let mut file = Some(file);
    let mut w: Option<mcap::Writer<AtomicFile>> = None;
    let start = |file: &mut Option<AtomicFile>, profile: &str, library: &str| {
        mcap::WriteOptions::new()
            .profile(profile)
            .library(format!("{library}; recovered by bsmc-log {VERSION}"))
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(0)
            .create(file.take().expect("the writer starts once"))
    };
    let mut schemas: HashMap<u16, u16> = HashMap::new();
    let mut channels: HashMap<u16, u16> = HashMap::new();
    let mut done = Recovered {
        messages: 0,
        channels: 0,
        metadata: Vec::new(),
        tail: None,
    };
    done.tail = crate::scan_records(&bytes, |rec| -> Result<(), LogError> {
        if let Record::Header(h) = &rec {
            if w.is_none() {
                w = Some(start(&mut file, &h.profile, &h.library)?);
            }
            return Ok(());
        }
        let w = match &mut w {
            Some(w) => w,
            none => none.insert(start(&mut file, "", "")?),
        };
        match rec {
            Record::Schema { header, data } => {
                if let std::collections::hash_map::Entry::Vacant(e) = schemas.entry(header.id) {
                    e.insert(w.add_schema(&header.name, &header.encoding, &data)?);
                }
            }
            Record::Channel(c) => {
                if channels.contains_key(&c.id) {
                    return Ok(());
                }
                // a channel naming a schema never read (a damaged summary
                // record) is left out, with the messages it would carry
                let schema = match c.schema_id {
                    0 => 0,
                    id => match schemas.get(&id) {
                        Some(&s) => s,
                        None => return Ok(()),
                    },
                };
                let metadata: BTreeMap<String, String> = c.metadata.into_iter().collect();
                let id = w.add_channel(schema, &c.topic, &c.message_encoding, &metadata)?;
                channels.insert(c.id, id);
                done.channels += 1;
            }
            Record::Message { header, data } => {
                if let Some(&channel_id) = channels.get(&header.channel_id) {
                    w.write_to_known_channel(
                        &MessageHeader {
                            channel_id,
                            ..header
                        },
                        &data,
                    )?;
                    done.messages += 1;
                }
            }
            Record::Metadata(md) => {
                done.metadata.push(md.name.clone());
                w.write_metadata(&md)?;
            }
            _ => {}
        }
        Ok(())
    })?;
    let mut w = match w {
        Some(w) => w,
        None => start(&mut file, "", "")?,
    };
    let mut entries = BTreeMap::new();
    entries.insert("source".to_string(), input.display().to_string());
    entries.insert("messages".to_string(), done.messages.to_string());
    entries.insert(
        "tail".to_string(),
        done.tail
            .clone()
            .unwrap_or_else(|| "none (complete)".into()),
    );
    entries.insert("bsmc_log_version".to_string(), VERSION.to_string());
    w.write_metadata(&Metadata {
        name: METADATA_RECOVERED.to_string(),
        metadata: entries,
    })?;
    w.finish()?;
    let mut file = w.into_inner();
    file.commit().map_err(create_err)?;
    if own_temp {
        // still the file read (held since), then removed while held
        let same = held
            .as_ref()
            .is_some_and(|f| crate::atomic::same_file(f, input));
        if same {
            std::fs::remove_file(input).map_err(read_err)?;
        }
    }
    Ok(done)
}
