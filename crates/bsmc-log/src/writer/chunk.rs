//! A chunk being filled or closed: its records, their log-time bounds and
//! message index, and its compression where it was closed.

use std::io;

use super::Codec;

/// A chunk's records (uncompressed) and its message index: the open chunk,
/// or a closed one on its way to the output, compressed already or not.
pub(super) struct ChunkData {
    pub(super) records: Vec<u8>,
    /// The messages' log-time bounds.
    pub(super) times: Bounds,
    /// Per channel id (the index): (log time, offset in `records`).
    pub(super) messages: Vec<Vec<(u64, u64)>>,
    /// The CRC of `records` when they were compressed where the chunk was
    /// closed, into `compressed` (the output's thread was behind, see
    /// [`McapWriter::close_chunk`](super::McapWriter::close_chunk));
    /// `None`: the output compresses them.
    pub(super) packed: Option<u32>,
    /// The compressed bytes when `packed` (kept for the next chunk).
    pub(super) compressed: Vec<u8>,
}

impl ChunkData {
    pub(super) fn new(records_capacity: usize) -> Self {
        Self {
            records: Vec::with_capacity(records_capacity),
            times: Bounds::EMPTY,
            messages: Vec::new(),
            packed: None,
            compressed: Vec::new(),
        }
    }

    pub(super) fn clear(&mut self) {
        self.records.clear();
        self.times = Bounds::EMPTY;
        self.messages.iter_mut().for_each(Vec::clear);
        self.packed = None;
        self.compressed.clear();
    }

    /// Compresses the records here, as the output would (the same bytes:
    /// the codec and level are the output's, each chunk compressed alone).
    pub(super) fn pack(&mut self, codec: &mut Codec) -> io::Result<()> {
        let crc = crc32fast::hash(&self.records);
        codec.compress(&self.records, &mut self.compressed)?;
        self.packed = Some(crc);
        Ok(())
    }
}

/// How many chunks handed to the output's thread and not yet written make
/// the caller compress the chunk it closes itself, rather than queue it
/// uncompressed. At three, the caller helps only once the output's thread
/// has fallen three chunks behind (zstd on the output's thread took about
/// as long per chunk as the simulation took to fill one, on the 2-core
/// machine), and at the end, when it has nothing else to do, once one is
/// pending. Against never
/// (`bsmc run --mcap` of a 20 s `paper-sim` run, 5 sets of 11 alternating
/// runs on one day): 1.66x, 1.56x, 1.25x, 1.77x and 1.58x the unlogged
/// run's time against 1.73x, 1.40x, 1.52x, 2.04x and 1.71x; from one chunk
/// behind (the caller compressing about every other chunk) it was slower
/// than at three in all five sets, and than never in three: the caller's
/// thread is the busier of the two. (Measured with 256 KiB chunks at zstd
/// -1; at 64 KiB and -3, packing the last chunk at the finish from one
/// waiting or from three made no difference, 3 sets of 40 pairs.)
pub(super) const PACK_WHEN_PENDING: usize = 3;

/// The log-time bounds of a set of messages (empty: `lo > hi`); widened
/// without a branch, once per message.
#[derive(Clone, Copy)]
pub(super) struct Bounds {
    lo: u64,
    hi: u64,
}

impl Bounds {
    pub(super) const EMPTY: Bounds = Bounds {
        lo: u64::MAX,
        hi: 0,
    };

    #[inline]
    pub(super) fn widen(&mut self, t: u64) {
        self.lo = self.lo.min(t);
        self.hi = self.hi.max(t);
    }

    /// `(first, last)`, `(0, 0)` when empty (as MCAP writes no messages).
    pub(super) fn get(self) -> (u64, u64) {
        if self.lo > self.hi {
            (0, 0)
        } else {
            (self.lo, self.hi)
        }
    }
}
