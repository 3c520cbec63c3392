//! The chunk compressor.

use std::io::{self, Write};

use crate::Compression;

/// The chunk compressor, its context kept from chunk to chunk.
pub(super) enum Codec {
    None,
    Lz4(u32),
    Zstd(Box<zstd::bulk::Compressor<'static>>),
}

impl Codec {
    /// `level` is in the codec's range ([`LogOptions::validate`](crate::LogOptions::validate)).
    pub(super) fn new(compression: Compression, level: i32) -> io::Result<Self> {
        Ok(match compression {
            Compression::None => Codec::None,
            Compression::Lz4 => Codec::Lz4(level.max(0).unsigned_abs()),
            Compression::Zstd => Codec::Zstd(Box::new(zstd::bulk::Compressor::new(level)?)),
        })
    }

    pub(super) fn name(&self) -> &'static str {
        match self {
            Codec::None => "",
            Codec::Lz4(_) => "lz4",
            Codec::Zstd(_) => "zstd",
        }
    }

    /// `data` compressed into `out` (cleared first).
    pub(super) fn compress(&mut self, data: &[u8], out: &mut Vec<u8>) -> io::Result<()> {
        out.clear();
        match self {
            Codec::None => out.extend_from_slice(data),
            Codec::Lz4(level) => {
                // an LZ4 frame without block checksums, as mcap::Writer writes
                // (the chunk's CRC covers the data)
                let mut enc = lz4::EncoderBuilder::new()
                    .level(*level)
                    .block_checksum(lz4::liblz4::BlockChecksum::NoBlockChecksum)
                    .build(std::mem::take(out))?;
                enc.write_all(data)?;
                let (buf, r) = enc.finish();
                *out = buf;
                r?;
            }
            Codec::Zstd(z) => {
                out.reserve(zstd::zstd_safe::compress_bound(data.len()));
                z.compress_to_buffer(data, out)?;
            }
        }
        Ok(())
    }
}
