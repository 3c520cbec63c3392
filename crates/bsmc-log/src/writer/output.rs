//! The file's side of the writer: chunks compressed and written with
//! their message indexes, metadata records, and the indexes of both that
//! the summary needs.

use std::collections::BTreeMap;
use std::io::{self, Write};

use super::{op, put_string_map, ChunkData, ChunkIndex, Codec, MetadataIndex, Put, RECORD_PREFIX};

/// The file's bytes: what needs the offsets (chunks compressed and written
/// with their message indexes, metadata records, and the indexes of both
/// for the summary).
pub(super) struct Output<W: Write> {
    pub(super) out: W,
    /// Bytes written to `out` (the next record's offset).
    pub(super) pos: u64,
    pub(super) codec: Codec,
    /// Reused by each chunk compressed here, and by the records.
    pub(super) compressed: Vec<u8>,
    pub(super) record: Vec<u8>,
    pub(super) chunk_indexes: Vec<ChunkIndex>,
    pub(super) metadata_indexes: Vec<MetadataIndex>,
}

impl<W: Write> Output<W> {
    pub(super) fn write_out(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.out.write_all(bytes)?;
        self.pos += bytes.len() as u64;
        Ok(())
    }

    /// Writes a chunk record (compressed in one call) and its message
    /// indexes, in channel order; a chunk compressed where it was closed
    /// (`chunk.packed`) is written as it is.
    pub(super) fn chunk(&mut self, chunk: &ChunkData) -> io::Result<()> {
        if let Some(crc) = chunk.packed {
            return self.write_chunk(chunk, crc, &chunk.compressed);
        }
        let crc = crc32fast::hash(&chunk.records);
        let mut compressed = std::mem::take(&mut self.compressed);
        let r = self
            .codec
            .compress(&chunk.records, &mut compressed)
            .and_then(|()| self.write_chunk(chunk, crc, &compressed));
        self.compressed = compressed;
        r
    }

    fn write_chunk(
        &mut self,
        chunk: &ChunkData,
        uncompressed_crc: u32,
        compressed: &[u8],
    ) -> io::Result<()> {
        let (start_time, end_time) = chunk.times.get();
        let offset = self.pos;
        let mut rec = std::mem::take(&mut self.record);
        rec.clear();
        let at = rec.start_record(op::CHUNK);
        rec.u64(start_time);
        rec.u64(end_time);
        rec.u64(chunk.records.len() as u64);
        rec.u32(uncompressed_crc);
        rec.string(self.codec.name());
        rec.u64(compressed.len() as u64);
        // the header, then the compressed records written as they are
        let header_len = rec.len() - at - RECORD_PREFIX;
        let len = (header_len + compressed.len()) as u64;
        rec[at + 1..at + RECORD_PREFIX].copy_from_slice(&len.to_le_bytes());
        let r = self
            .out
            .write_all(&rec)
            .and_then(|()| self.out.write_all(compressed));
        let chunk_length = (rec.len() + compressed.len()) as u64;
        self.pos += chunk_length;
        rec.clear();
        let mut message_index_offsets = Vec::new();
        let index_start = self.pos;
        for (id, entries) in chunk.messages.iter().enumerate() {
            if entries.is_empty() {
                continue;
            }
            message_index_offsets.push((id as u16, index_start + rec.len() as u64));
            let at = rec.start_record(op::MESSAGE_INDEX);
            rec.u16(id as u16);
            rec.u32((entries.len() * 16) as u32);
            for &(t, o) in entries {
                rec.u64(t);
                rec.u64(o);
            }
            rec.end_record(at);
        }
        let r = r.and_then(|()| self.out.write_all(&rec));
        self.pos += rec.len() as u64;
        self.chunk_indexes.push(ChunkIndex {
            start_time,
            end_time,
            offset,
            length: chunk_length,
            message_index_offsets,
            message_index_length: rec.len() as u64,
            compressed_size: compressed.len() as u64,
            uncompressed_size: chunk.records.len() as u64,
        });
        self.record = rec;
        r
    }

    pub(super) fn metadata(
        &mut self,
        name: &str,
        entries: &BTreeMap<String, String>,
    ) -> io::Result<()> {
        let mut rec = std::mem::take(&mut self.record);
        rec.clear();
        let at = rec.start_record(op::METADATA);
        rec.string(name);
        put_string_map(&mut rec, entries);
        rec.end_record(at);
        let offset = self.pos;
        let r = self.write_out(&rec);
        self.metadata_indexes.push(MetadataIndex {
            offset,
            length: rec.len() as u64,
            name: name.to_string(),
        });
        self.record = rec;
        r
    }
}
