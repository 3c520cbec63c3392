//! The MCAP writer under [`Logger`](crate::Logger): chunks built in memory
//! and compressed in one call each.
//!
//! Why not `mcap::Writer`: it streams every field of every message (opcode,
//! length, each header field, the payload) through its CRC and compression
//! writers, a call into the compressor per field. A 20 s `paper-sim` log
//! (50,000 messages of ~60 bytes) took it 7 ms uncompressed and 19-24 ms with
//! zstd, where compressing the same bytes in one call per 256 KiB chunk
//! takes 7.7 ms (and gives a smaller file): `bsmc run --mcap` cost 4.2x the
//! unlogged run with it (issue 34), 2x with this writer. This writer appends each message record to the
//! open chunk's buffer, and on closing the chunk computes its CRC, compresses
//! it in one call and writes it with its message indexes. It writes what the
//! MCAP specification (<https://mcap.dev/spec>) calls a chunked, indexed
//! file: header; schemas and channels inside the chunks that first use them
//! (as `mcap::Writer` does, so a reader of the chunks alone finds them);
//! chunks, each followed by its message indexes; metadata records between
//! chunks; data end; the summary section (schemas, channels, statistics,
//! chunk and metadata indexes, one summary offset per group) with its CRC;
//! footer. The `mcap` crate reads it back in every test.

use std::collections::BTreeMap;
use std::io::{self, Seek, Write};

use crate::Compression;

mod chunk;
mod codec;
mod output;
mod thread;
use chunk::{Bounds, ChunkData, PACK_WHEN_PENDING};
use codec::Codec;
use output::Output;
use thread::OutputThread;

/// The MCAP magic bytes, at both ends of a file.
pub(crate) const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

mod op {
    pub const HEADER: u8 = 0x01;
    pub const FOOTER: u8 = 0x02;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
    pub const MESSAGE_INDEX: u8 = 0x07;
    pub const CHUNK_INDEX: u8 = 0x08;
    pub const STATISTICS: u8 = 0x0B;
    pub const METADATA: u8 = 0x0C;
    pub const METADATA_INDEX: u8 = 0x0D;
    pub const SUMMARY_OFFSET: u8 = 0x0E;
    pub const DATA_END: u8 = 0x0F;
}

/// Opcode and length prefix of a record.
pub(crate) const RECORD_PREFIX: usize = 1 + 8;
/// A message record's fields before its payload: channel id, sequence, log
/// time, publish time.
pub(crate) const MESSAGE_HEADER: usize = 2 + 4 + 8 + 8;

/// Little-endian field encoders over a byte buffer (MCAP's primitive types).
trait Put {
    fn u16(&mut self, v: u16);
    fn u32(&mut self, v: u32);
    fn u64(&mut self, v: u64);
    fn string(&mut self, s: &str);
    /// Starts a record: opcode and a length to patch with [`Put::end_record`].
    fn start_record(&mut self, opcode: u8) -> usize;
    fn end_record(&mut self, start: usize);
}

impl Put for Vec<u8> {
    fn u16(&mut self, v: u16) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32);
        self.extend_from_slice(s.as_bytes());
    }
    fn start_record(&mut self, opcode: u8) -> usize {
        let start = self.len();
        self.push(opcode);
        self.u64(0);
        start
    }
    fn end_record(&mut self, start: usize) {
        let len = (self.len() - start - RECORD_PREFIX) as u64;
        self[start + 1..start + RECORD_PREFIX].copy_from_slice(&len.to_le_bytes());
    }
}

/// A `Map<string, string>`: byte length, then the entries in key order.
fn put_string_map(buf: &mut Vec<u8>, map: &BTreeMap<String, String>) {
    let at = buf.len();
    buf.u32(0);
    for (k, v) in map {
        buf.string(k);
        buf.string(v);
    }
    let len = (buf.len() - at - 4) as u32;
    buf[at..at + 4].copy_from_slice(&len.to_le_bytes());
}

struct Schema {
    id: u16,
    name: String,
    encoding: String,
    data: Vec<u8>,
}

struct Channel {
    id: u16,
    schema_id: u16,
    topic: String,
    message_encoding: String,
}

struct ChunkIndex {
    start_time: u64,
    end_time: u64,
    offset: u64,
    length: u64,
    message_index_offsets: Vec<(u16, u64)>,
    message_index_length: u64,
    compressed_size: u64,
    uncompressed_size: u64,
}

struct MetadataIndex {
    offset: u64,
    length: u64,
    name: String,
}

/// A chunked, indexed MCAP file being written to `W`.
///
/// Messages are appended to the open chunk here; a closed chunk is
/// compressed and written by the [`Output`], in the call that closes it or
/// on the output's own thread ([`McapWriter::write_on_thread`], for a
/// caller that logs faster than real time; see [`thread`]), which then
/// writes as they are the chunks compressed here while it was behind
/// ([`McapWriter::close_chunk`]). Behind a
/// [`BackgroundLogger`](crate::BackgroundLogger) the output stays in line:
/// a third thread beside its writer and the loop made a logged 20 s
/// `paper-sim` run slower on the 2-core machine (16.5 ms against 13): two
/// of the three threads share a core whichever they are.
pub(crate) struct McapWriter<W: Write + Seek> {
    /// The output, written here (`None` while it is on its thread).
    out: Option<Output<W>>,
    /// The output on a thread of its own ([`McapWriter::write_on_thread`]).
    thread: Option<OutputThread<W>>,
    /// The open chunk.
    chunk: ChunkData,
    /// A record moved from a full chunk into the next.
    moved: Vec<u8>,
    /// The caller's own codec, for chunks it compresses while the output's
    /// thread is busy (made at the first; `Err`: it could not be made).
    packer: Option<io::Result<Codec>>,
    codec_config: (Compression, i32),
    /// See [`PACK_WHEN_PENDING`] (tests set 0: every chunk here).
    pack_when_pending: usize,
    #[cfg(test)]
    packed_here: usize,
    schemas: Vec<Schema>,
    channels: Vec<Channel>,
    message_count: u64,
    channel_message_counts: Vec<u64>,
    times: Bounds,
}

impl<W: Write + Seek> McapWriter<W> {
    /// Starts the file: magic and header record, written at `out`'s position.
    pub(crate) fn new(
        mut out: W,
        profile: &str,
        library: &str,
        compression: Compression,
        level: i32,
    ) -> io::Result<Self> {
        let pos = out.stream_position()?;
        let mut output = Output {
            out,
            pos,
            codec: Codec::new(compression, level)?,
            compressed: Vec::new(),
            record: Vec::with_capacity(4096),
            chunk_indexes: Vec::new(),
            metadata_indexes: Vec::new(),
        };
        let mut head = MAGIC.to_vec();
        let at = head.start_record(op::HEADER);
        head.string(profile);
        head.string(library);
        head.end_record(at);
        output.write_out(&head)?;
        Ok(Self {
            out: Some(output),
            thread: None,
            moved: Vec::new(),
            chunk: ChunkData::new(0),
            packer: None,
            codec_config: (compression, level),
            pack_when_pending: PACK_WHEN_PENDING,
            #[cfg(test)]
            packed_here: 0,
            schemas: Vec::new(),
            channels: Vec::new(),
            message_count: 0,
            channel_message_counts: Vec::new(),
            times: Bounds::EMPTY,
        })
    }

    /// Room for `bytes` of records in the open chunk and in each new one
    /// ([`LogOptions::chunk_buffer_bytes`](crate::LogOptions), called on a
    /// new writer): a chunk then never grows while it fills. Without it
    /// the first chunk doubled its way up from nothing, a copy (and fresh
    /// pages) at every power of two, to twice the limit, and every buffer
    /// after it was made that large.
    pub(crate) fn reserve_chunks(&mut self, bytes: usize) {
        self.chunk.records.reserve_exact(bytes);
    }

    /// The open chunk's buffer size.
    #[cfg(test)]
    pub(crate) fn chunk_capacity(&self) -> usize {
        self.chunk.records.capacity()
    }

    /// Whether the output is on its thread ([`McapWriter::write_on_thread`]).
    pub(crate) fn on_thread(&self) -> bool {
        self.thread.is_some()
    }

    /// Uncompressed bytes in the open chunk.
    pub(crate) fn chunk_len(&self) -> usize {
        self.chunk.records.len()
    }

    /// Registers a schema (written into the open chunk) and returns its id (from 1).
    pub(crate) fn add_schema(&mut self, name: &str, encoding: &str, data: &[u8]) -> u16 {
        let id = self.schemas.len() as u16 + 1;
        let s = Schema {
            id,
            name: name.to_string(),
            encoding: encoding.to_string(),
            data: data.to_vec(),
        };
        put_schema(&mut self.chunk.records, &s);
        self.schemas.push(s);
        id
    }

    /// Registers a channel (written into the open chunk) and returns its id (from 0).
    pub(crate) fn add_channel(&mut self, schema_id: u16, topic: &str, encoding: &str) -> u16 {
        let id = self.channels.len() as u16;
        let c = Channel {
            id,
            schema_id,
            topic: topic.to_string(),
            message_encoding: encoding.to_string(),
        };
        put_channel(&mut self.chunk.records, &c);
        self.channels.push(c);
        self.chunk.messages.push(Vec::new());
        self.channel_message_counts.push(0);
        id
    }

    /// Appends a message record to the open chunk (it is never closed
    /// here). `channel_id` is one that [`McapWriter::add_channel`] returned.
    #[cfg(test)]
    pub(crate) fn message(
        &mut self,
        channel_id: u16,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        data: &[u8],
    ) {
        let appended = self.message_in_place(
            channel_id,
            sequence,
            log_time,
            publish_time,
            u64::MAX,
            |buf| -> io::Result<()> {
                buf.extend_from_slice(data);
                Ok(())
            },
        );
        debug_assert!(matches!(appended, Ok(false)));
    }

    /// Appends a message record whose payload `encode` writes in place,
    /// after the record's header, into the open chunk (no copy of it).
    /// When the open chunk held anything and the record takes it past
    /// `limit` bytes, the chunk is closed without it and the record opens
    /// the next one (as closing first would have): `Ok(true)`. The same
    /// bytes as encoding first and [`McapWriter::message`].
    pub(crate) fn message_in_place<E: From<io::Error>>(
        &mut self,
        channel_id: u16,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        limit: u64,
        encode: impl FnOnce(&mut Vec<u8>) -> Result<(), E>,
    ) -> Result<bool, E> {
        let start = self.chunk.records.len();
        let mut head = [0u8; RECORD_PREFIX + MESSAGE_HEADER];
        head[0] = op::MESSAGE;
        head[9..11].copy_from_slice(&channel_id.to_le_bytes());
        head[11..15].copy_from_slice(&sequence.to_le_bytes());
        head[15..23].copy_from_slice(&log_time.to_le_bytes());
        head[23..31].copy_from_slice(&publish_time.to_le_bytes());
        self.chunk.records.extend_from_slice(&head);
        if let Err(e) = encode(&mut self.chunk.records) {
            self.chunk.records.truncate(start);
            return Err(e);
        }
        let record_len = self.chunk.records.len() - start;
        let len = (record_len - RECORD_PREFIX) as u64;
        self.chunk.records[start + 1..start + RECORD_PREFIX].copy_from_slice(&len.to_le_bytes());
        let closed = start > 0 && self.chunk.records.len() as u64 > limit;
        if closed {
            // once a chunk: the record moves to the next one
            let mut moved = std::mem::take(&mut self.moved);
            moved.clear();
            moved.extend_from_slice(&self.chunk.records[start..]);
            self.chunk.records.truncate(start);
            // a failed close leaves the record out (the logger stops there)
            self.close_chunk()?;
            self.chunk.records.extend_from_slice(&moved);
            self.moved = moved;
        }
        let c = usize::from(channel_id);
        let offset = (self.chunk.records.len() - record_len) as u64;
        self.chunk.messages[c].push((log_time, offset));
        self.chunk.times.widen(log_time);
        self.channel_message_counts[c] += 1;
        self.message_count += 1;
        self.times.widen(log_time);
        Ok(closed)
    }

    /// Flushes `out` when it is written here (on its thread, each chunk
    /// written is flushed there).
    pub(crate) fn flush_here(&mut self) -> io::Result<()> {
        match self.out.as_mut() {
            Some(out) if self.thread.is_none() => out.out.flush(),
            _ => Ok(()),
        }
    }

    /// Closes the open chunk (if it has anything): compresses and writes it
    /// with its message indexes, or hands it to the output's thread.
    ///
    /// With the output on its thread, a chunk closed while
    /// [`PACK_WHEN_PENDING`] earlier ones wait to be written is compressed
    /// here, by a codec of the same kind and level, and handed over ready to
    /// write (the file's bytes do not depend on which thread compressed a
    /// chunk: each is compressed alone). A codec that cannot be made here,
    /// or fails, leaves the chunk to the output's thread (which reports its
    /// own failure, if it has one). Uncompressed chunks are never packed
    /// here: that would only copy them on the busier thread.
    pub(crate) fn close_chunk(&mut self) -> io::Result<()> {
        self.close_chunk_packing(self.pack_when_pending)
    }

    /// Chunks compressed here from now on: those closed with at least
    /// `pending` waiting (0: every one; `usize::MAX`: none, but the last,
    /// which [`McapWriter::finish`] packs once one waits).
    #[cfg(test)]
    pub(crate) fn pack_when_pending(&mut self, pending: usize) {
        self.pack_when_pending = pending;
    }

    /// Chunks compressed here so far.
    #[cfg(test)]
    pub(crate) fn packed_here(&self) -> usize {
        self.packed_here
    }

    fn close_chunk_packing(&mut self, pack_when_pending: usize) -> io::Result<()> {
        if self.chunk.records.is_empty() {
            return Ok(());
        }
        let Some(thread) = self.thread.as_mut() else {
            let r = match self.out.as_mut() {
                Some(out) => out.chunk(&self.chunk),
                None => Err(lost()),
            };
            self.chunk.clear();
            return r;
        };
        let mut next = thread
            .spare()
            .unwrap_or_else(|| ChunkData::new(self.chunk.records.capacity()));
        next.messages
            .resize_with(self.chunk.messages.len(), Vec::new);
        let mut closed = std::mem::replace(&mut self.chunk, next);
        let (compression, level) = self.codec_config;
        if compression != Compression::None && thread.pending() >= pack_when_pending {
            let packer = self
                .packer
                .get_or_insert_with(|| Codec::new(compression, level));
            // on failure `closed` stays unpacked, for the output's thread
            if let Ok(codec) = packer {
                if closed.pack(codec).is_ok() {
                    #[cfg(test)]
                    {
                        self.packed_here += 1;
                    }
                }
            }
        }
        let r = thread.chunk(closed);
        r.map_err(|e| self.thread_failed(e))
    }

    /// The error a failed hand-over stands for: the one the output's thread
    /// stopped at, once it has given the output back.
    fn thread_failed(&mut self, e: io::Error) -> io::Error {
        match self.thread.take().and_then(OutputThread::join) {
            Some((out, r)) => {
                self.out = Some(out);
                r.err().unwrap_or(e)
            }
            None => e,
        }
    }

    /// The output, back from its thread (once that has written everything
    /// handed over) if it is on one.
    fn output(&mut self) -> io::Result<&mut Output<W>> {
        if let Some(thread) = self.thread.take() {
            let (out, r) = thread.join().ok_or_else(lost)?;
            self.out = Some(out);
            r?;
        }
        self.out.as_mut().ok_or_else(lost)
    }

    /// Closes the open chunk, writes every closed one and flushes `out`.
    pub(crate) fn flush(&mut self) -> io::Result<()> {
        self.close_chunk()?;
        match self.thread.as_mut() {
            Some(thread) => {
                let r = thread.flush();
                r.map_err(|e| self.thread_failed(e))
            }
            None => self.output()?.out.flush(),
        }
    }

    /// Writes a metadata record (after closing the open chunk).
    pub(crate) fn metadata(
        &mut self,
        name: &str,
        entries: &BTreeMap<String, String>,
    ) -> io::Result<()> {
        self.close_chunk()?;
        match self.thread.as_mut() {
            Some(thread) => {
                let r = thread.metadata(name, entries);
                r.map_err(|e| self.thread_failed(e))
            }
            None => self.output()?.metadata(name, entries),
        }
    }

    /// Finishes the file: the open chunk, data end, the summary section with
    /// its offsets, the footer and the closing magic; flushes `out`.
    pub(crate) fn finish(&mut self) -> io::Result<()> {
        self.close_chunk_packing(self.pack_when_pending.min(1))?;
        self.output()?;
        let Some(out) = self.out.as_mut() else {
            return Err(lost());
        };
        let mut end = Vec::new();
        let at = end.start_record(op::DATA_END);
        end.u32(0); // no data-section CRC (allowed: 0 means not computed)
        end.end_record(at);
        out.write_out(&end)?;

        let summary_start = out.pos;
        let mut s = Vec::new();
        let mut groups: Vec<(u8, u64, u64)> = Vec::new();
        let mut group = |s: &mut Vec<u8>, opcode: u8, start: usize| {
            if s.len() > start {
                groups.push((
                    opcode,
                    summary_start + start as u64,
                    (s.len() - start) as u64,
                ));
            }
        };
        let g = s.len();
        for schema in &self.schemas {
            put_schema(&mut s, schema);
        }
        group(&mut s, op::SCHEMA, g);
        let g = s.len();
        for c in &self.channels {
            put_channel(&mut s, c);
        }
        group(&mut s, op::CHANNEL, g);
        let g = s.len();
        let at = s.start_record(op::STATISTICS);
        let (start_time, end_time) = self.times.get();
        s.u64(self.message_count);
        s.u16(self.schemas.len() as u16);
        s.u32(self.channels.len() as u32);
        s.u32(0); // attachments
        s.u32(out.metadata_indexes.len() as u32);
        s.u32(out.chunk_indexes.len() as u32);
        s.u64(start_time);
        s.u64(end_time);
        s.u32((self.channel_message_counts.len() * 10) as u32);
        for (id, &n) in self.channel_message_counts.iter().enumerate() {
            s.u16(id as u16);
            s.u64(n);
        }
        s.end_record(at);
        group(&mut s, op::STATISTICS, g);
        let g = s.len();
        let codec = out.codec.name();
        for c in &out.chunk_indexes {
            let at = s.start_record(op::CHUNK_INDEX);
            s.u64(c.start_time);
            s.u64(c.end_time);
            s.u64(c.offset);
            s.u64(c.length);
            s.u32((c.message_index_offsets.len() * 10) as u32);
            for &(id, o) in &c.message_index_offsets {
                s.u16(id);
                s.u64(o);
            }
            s.u64(c.message_index_length);
            s.string(codec);
            s.u64(c.compressed_size);
            s.u64(c.uncompressed_size);
            s.end_record(at);
        }
        group(&mut s, op::CHUNK_INDEX, g);
        let g = s.len();
        for m in &out.metadata_indexes {
            let at = s.start_record(op::METADATA_INDEX);
            s.u64(m.offset);
            s.u64(m.length);
            s.string(&m.name);
            s.end_record(at);
        }
        group(&mut s, op::METADATA_INDEX, g);

        let summary_offset_start = summary_start + s.len() as u64;
        for (opcode, start, length) in groups {
            let at = s.start_record(op::SUMMARY_OFFSET);
            s.push(opcode);
            s.u64(start);
            s.u64(length);
            s.end_record(at);
        }
        // the footer; its CRC covers the summary section up to this field
        s.push(op::FOOTER);
        s.u64(8 + 8 + 4);
        s.u64(summary_start);
        s.u64(summary_offset_start);
        let crc = crc32fast::hash(&s);
        s.u32(crc);
        s.extend_from_slice(MAGIC);
        out.write_out(&s)?;
        out.out.flush()
    }

    /// The underlying writer (`None`: lost with a thread that panicked).
    pub(crate) fn into_inner(mut self) -> Option<W> {
        if let Some(thread) = self.thread.take() {
            self.out = thread.join().map(|(out, _)| out);
        }
        self.out.take().map(|o| o.out)
    }

    /// Where `out` stands against the bytes counted.
    #[cfg(test)]
    pub(crate) fn position(&mut self) -> io::Result<(u64, u64)> {
        let out = self.output()?;
        Ok((out.out.stream_position()?, out.pos))
    }
}

impl<W: Write + Seek + Send + 'static> McapWriter<W> {
    /// From now on compresses and writes each closed chunk (and the
    /// metadata records, and flushes) on a thread of its own, in order, but
    /// for those this thread compresses while that one is behind
    /// ([`McapWriter::close_chunk`]): the file's bytes do not change (see
    /// [`thread`]).
    pub(crate) fn write_on_thread(&mut self) -> io::Result<()> {
        if self.thread.is_some() {
            return Ok(());
        }
        let out = self.out.take().ok_or_else(lost)?;
        match OutputThread::spawn(out) {
            Ok(thread) => {
                self.thread = Some(thread);
                Ok(())
            }
            Err(failed) => {
                let (e, out) = *failed;
                self.out = Some(out);
                Err(e)
            }
        }
    }
}

fn lost() -> io::Error {
    io::Error::other("the log's output was lost with its thread")
}

fn put_schema(buf: &mut Vec<u8>, s: &Schema) {
    let at = buf.start_record(op::SCHEMA);
    buf.u16(s.id);
    buf.string(&s.name);
    buf.string(&s.encoding);
    buf.u32(s.data.len() as u32);
    buf.extend_from_slice(&s.data);
    buf.end_record(at);
}

fn put_channel(buf: &mut Vec<u8>, c: &Channel) {
    let at = buf.start_record(op::CHANNEL);
    buf.u16(c.id);
    buf.u16(c.schema_id);
    buf.string(&c.topic);
    buf.string(&c.message_encoding);
    buf.u32(0); // no channel metadata
    buf.end_record(at);
}

#[cfg(test)]
mod tests;
