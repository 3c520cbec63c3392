//! The writer against the `mcap` crate's readers.

use super::*;
use std::io::Cursor;

fn write(compression: Compression, chunk_every: usize) -> Vec<u8> {
    write_with(compression, chunk_every, false, false)
}

/// `threaded`: the output on its thread; `closes`: chunks also closed
/// without a flush every 50 messages (as the logger closes full ones).
fn write_with(
    compression: Compression,
    chunk_every: usize,
    threaded: bool,
    closes: bool,
) -> Vec<u8> {
    write_packing(compression, chunk_every, threaded, closes, Packing::Default).0
}

/// Which chunks the caller compresses itself (see [`McapWriter::pack_when_pending`]).
#[derive(Clone, Copy, Debug)]
enum Packing {
    /// [`PACK_WHEN_PENDING`].
    Default,
    /// Every one.
    Every,
    /// Every one closed while one waits (as timing has it).
    Pending,
    /// Every other one (each buffer then comes back packed or not in turn).
    Alternate,
}

/// The file, and how many chunks the caller compressed.
fn write_packing(
    compression: Compression,
    chunk_every: usize,
    threaded: bool,
    closes: bool,
    packing: Packing,
) -> (Vec<u8>, usize) {
    let mut w =
        McapWriter::new(Cursor::new(Vec::new()), "p", "lib", compression, 1).expect("writer");
    if threaded {
        w.write_on_thread().expect("thread");
    }
    let mut every_other = false;
    let mut next_packing = |w: &mut McapWriter<Cursor<Vec<u8>>>| match packing {
        Packing::Default => {}
        Packing::Every => w.pack_when_pending(0),
        Packing::Pending => w.pack_when_pending(1),
        Packing::Alternate => {
            every_other = !every_other;
            w.pack_when_pending(if every_other { 0 } else { usize::MAX });
        }
    };
    next_packing(&mut w);
    let s = w.add_schema("a.A", "protobuf", b"schema");
    let a = w.add_channel(s, "/a", "protobuf");
    let s2 = w.add_schema("b.B", "jsonschema", b"{}");
    let b = w.add_channel(s2, "/b", "json");
    let mut md = BTreeMap::new();
    md.insert("k".to_string(), "v".to_string());
    w.metadata("first", &md).expect("metadata");
    next_packing(&mut w);
    for k in 0..1000u64 {
        w.message(a, k as u32, k * 10, k * 10 + 1, &k.to_le_bytes());
        if k % 3 == 0 {
            w.message(b, (k / 3) as u32, k * 10, k * 10, b"{\"x\":1}");
        }
        if k % chunk_every as u64 == chunk_every as u64 - 1 {
            w.flush().expect("flush");
            next_packing(&mut w);
        } else if closes && k % 50 == 49 {
            w.close_chunk().expect("close");
            next_packing(&mut w);
        }
    }
    w.metadata("last", &BTreeMap::new()).expect("metadata");
    w.finish().expect("finish");
    let packed = w.packed_here();
    (w.into_inner().expect("writer").into_inner(), packed)
}

#[test]
fn the_output_thread_writes_the_same_bytes_as_the_caller() {
    for compression in [Compression::None, Compression::Lz4, Compression::Zstd] {
        for every in [7, 100, 5000] {
            let here = write_with(compression, every, false, true);
            let there = write_with(compression, every, true, true);
            assert!(here == there, "{compression}, flush every {every}");
        }
    }
}

#[test]
fn chunks_compressed_by_the_caller_are_the_bytes_the_output_thread_writes() {
    for compression in [Compression::None, Compression::Lz4, Compression::Zstd] {
        for every in [7, 100, 5000] {
            let here = write_with(compression, every, false, true);
            let chunks = mcap::Summary::read(&here)
                .expect("summary")
                .expect("a summary")
                .chunk_indexes
                .len();
            assert!(chunks > 2, "{chunks} chunks");
            for packing in [Packing::Every, Packing::Alternate, Packing::Pending] {
                let (bytes, packed) = write_packing(compression, every, true, true, packing);
                let what = format!("{compression}, flush every {every}, {packing:?}");
                assert!(here == bytes, "{what}");
                // uncompressed chunks are never packed: that would only copy them
                match (compression, packing) {
                    (Compression::None, _) => assert_eq!(packed, 0, "{what}"),
                    (_, Packing::Every) => assert_eq!(packed, chunks, "{what}"),
                    (_, Packing::Alternate) => {
                        assert!(
                            packed > 0 && packed < chunks,
                            "{what}: {packed} of {chunks}"
                        )
                    }
                    _ => {}
                }
            }
        }
    }
}

/// A `Write + Seek` that fails once `room` bytes are written.
struct Full {
    inner: Cursor<Vec<u8>>,
    room: usize,
}

impl Write for Full {
    fn write(&mut self, b: &[u8]) -> io::Result<usize> {
        if self.inner.get_ref().len() + b.len() > self.room {
            return Err(io::Error::new(io::ErrorKind::StorageFull, "full"));
        }
        self.inner.write(b)
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl Seek for Full {
    fn seek(&mut self, p: io::SeekFrom) -> io::Result<u64> {
        self.inner.seek(p)
    }
}

#[test]
fn a_write_error_on_the_output_thread_comes_back_and_the_writer_with_it() {
    let full = Full {
        inner: Cursor::new(Vec::new()),
        room: 20_000,
    };
    let mut w = McapWriter::new(full, "p", "lib", Compression::None, 0).expect("writer");
    w.write_on_thread().expect("thread");
    let s = w.add_schema("a.A", "protobuf", b"schema");
    let a = w.add_channel(s, "/a", "protobuf");
    let mut failed = None;
    for k in 0..100_000u64 {
        w.message(a, k as u32, k, k, &[7u8; 100]);
        if k % 10 == 9 {
            if let Err(e) = w.close_chunk() {
                failed = Some((k, e));
                break;
            }
        }
    }
    let (k, e) = failed.expect("the full writer's error came back");
    assert_eq!(e.kind(), io::ErrorKind::StorageFull, "{e}");
    // within a few chunks of the one that did not fit (~150 messages)
    assert!(k < 400, "after {k} messages");
    // the output is back with the caller: what was written is there
    let out = w.into_inner().expect("the writer comes back");
    assert!(out.inner.get_ref().len() <= 20_000);
    assert!(out.inner.get_ref().starts_with(MAGIC));
}

#[test]
fn the_mcap_crate_reads_every_message_index_and_record_back() {
    for compression in [Compression::None, Compression::Lz4, Compression::Zstd] {
        for every in [7, 100, 5000] {
            let bytes = write(compression, every);
            // the messages, in order, with their fields
            let msgs: Vec<_> = mcap::MessageStream::new_with_options(
                &bytes,
                mcap::read::Options::ValidateChunkCrcs.into(),
            )
            .expect("stream")
            .map(|m| m.expect("message"))
            .collect();
            assert_eq!(msgs.len(), 1000 + 334);
            let a: Vec<_> = msgs.iter().filter(|m| m.channel.topic == "/a").collect();
            for (k, m) in a.iter().enumerate() {
                assert_eq!(m.sequence, k as u32);
                assert_eq!(m.log_time, k as u64 * 10);
                assert_eq!(m.publish_time, k as u64 * 10 + 1);
                assert_eq!(&m.data[..], &(k as u64).to_le_bytes());
                assert_eq!(
                    m.channel.schema.as_ref().expect("schema").data.as_ref(),
                    b"schema"
                );
            }
            // the summary: statistics, chunk indexes, metadata indexes
            let summary = mcap::Summary::read(&bytes)
                .expect("summary")
                .expect("has a summary");
            let stats = summary.stats.as_ref().expect("stats");
            assert_eq!(stats.message_count, 1334);
            assert_eq!(stats.channel_count, 2);
            assert_eq!(stats.schema_count, 2);
            assert_eq!(stats.metadata_count, 2);
            assert_eq!(
                (stats.message_start_time, stats.message_end_time),
                (0, 9990)
            );
            assert_eq!(stats.chunk_count as usize, summary.chunk_indexes.len());
            // the schemas and channels' chunk, closed by the first metadata record
            assert_eq!(summary.chunk_indexes.len(), 1 + 1000_usize.div_ceil(every));
            assert_eq!(summary.metadata_indexes.len(), 2);
            // the indexed read: every chunk's message indexes point at its messages
            let mut indexed = 0;
            for ci in summary.chunk_indexes.iter().skip(1) {
                let idx = summary.read_message_indexes(&bytes, ci).expect("indexes");
                for (channel, entries) in idx {
                    for e in entries {
                        let m = summary.seek_message(&bytes, ci, &e).expect("seek");
                        assert_eq!(m.channel.id, channel.id);
                        assert_eq!(m.log_time, e.log_time);
                        indexed += 1;
                    }
                }
            }
            assert_eq!(indexed, 1334);
            for mi in &summary.metadata_indexes {
                let md = mcap::read::metadata(&bytes, mi).expect("metadata");
                assert_eq!(md.name, mi.name);
            }
            // every record, with CRCs checked, linearly
            let mut n = 0;
            for r in mcap::read::LinearReader::new(&bytes).expect("linear") {
                r.expect("record");
                n += 1;
            }
            assert!(n > 10);
        }
    }
}

#[test]
fn a_flush_leaves_every_message_so_far_readable_without_a_summary() {
    let mut w =
        McapWriter::new(Cursor::new(Vec::new()), "p", "lib", Compression::Zstd, 1).expect("writer");
    let s = w.add_schema("a.A", "protobuf", b"x");
    let a = w.add_channel(s, "/a", "protobuf");
    for k in 0..50u64 {
        w.message(a, k as u32, k, k, b"m");
    }
    w.flush().expect("flush");
    assert_eq!(w.chunk_len(), 0);
    w.message(a, 50, 50, 50, b"unflushed");
    let (at, counted) = w.position().expect("pos");
    assert_eq!(at, counted);
    let bytes = w.into_inner().expect("writer").into_inner();
    // an unfinished file: the records up to the flush, read without the summary
    let n = mcap::read::LinearReader::new_with_options(
        &bytes,
        mcap::read::Options::IgnoreEndMagic.into(),
    )
    .expect("linear")
    .filter_map(|r| match r {
        Ok(mcap::records::Record::Chunk { .. }) => Some(()),
        _ => None,
    })
    .count();
    assert_eq!(n, 1);
}

#[test]
fn reserved_chunks_fill_and_close_without_growing() {
    // a record of 131 bytes (31 of header), chunks of at most 4 KiB: the
    // record that overflows one is encoded into it before it moves on
    let limit = 4096u64;
    for threaded in [false, true] {
        let mut w = McapWriter::new(Cursor::new(Vec::new()), "p", "lib", Compression::Zstd, 1)
            .expect("writer");
        w.reserve_chunks(limit as usize + 256);
        if threaded {
            w.write_on_thread().expect("thread");
        }
        let s = w.add_schema("a.A", "protobuf", b"x");
        let a = w.add_channel(s, "/a", "protobuf");
        let capacity = w.chunk.records.capacity();
        assert!(capacity >= limit as usize + 256);
        let mut closed = 0;
        for k in 0..2000u64 {
            let start = w.chunk.records.as_ptr();
            let full = w
                .message_in_place::<io::Error>(a, k as u32, k, k, limit, |buf| {
                    buf.extend_from_slice(&[7u8; 100]);
                    Ok(())
                })
                .expect("message");
            closed += usize::from(full);
            // no chunk grew: every buffer has the reserved room, and a
            // chunk keeps its buffer until it closes
            assert_eq!(w.chunk.records.capacity(), capacity, "threaded: {threaded}");
            if !full {
                assert_eq!(w.chunk.records.as_ptr(), start, "threaded: {threaded}");
            }
        }
        assert!(closed > 50, "{closed} chunks closed");
        w.finish().expect("finish");
        let bytes = w.into_inner().expect("writer").into_inner();
        let n = mcap::MessageStream::new(&bytes).expect("stream").count();
        assert_eq!(n, 2000);
    }
}

#[test]
fn a_logger_reserves_its_chunks_inline_and_with_the_output_on_its_thread() {
    for threaded in [false, true] {
        let options = crate::LogOptions::new().chunk_size_bytes(8 * 1024);
        let room = options.chunk_buffer_bytes();
        let mut log = crate::Logger::new(Cursor::new(Vec::new()), options).expect("logger");
        if threaded {
            log.compress_on_thread().expect("thread");
        }
        let capacity = log.chunk_capacity();
        assert!(capacity >= Some(room), "{capacity:?} < {room}");
        // 3,000 records of 40 bytes: about 15 chunks, none of them grown
        for k in 0..3000u32 {
            let y = f64::from(k);
            log.log(y * 0.002, &crate::MeasurementRecord { y })
                .expect("log");
            assert_eq!(log.chunk_capacity(), capacity, "threaded: {threaded}");
        }
        assert!(log.flushes() > 10, "{} chunks closed", log.flushes());
        log.finish().expect("finish");
    }
}
