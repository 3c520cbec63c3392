//! Reading the records of an MCAP file that may be damaged, in bounded
//! memory: what [`crate::recover`] and `bsmc identify` read a log with.
//!
//! The mcap crate's `ChunkFlattener` and `MessageStream` read with no limit
//! on a record's length, so one flipped bit in a chunk's record length made
//! them reserve up to 1.8e19 bytes (an abort) or overflow a capacity (a
//! panic). This drives the crate's sans-io reader itself with a record
//! length limit tied to the file's size ([`record_length_limit`]) and the
//! chunk CRCs checked before a chunk's records are given out, so a damaged
//! chunk gives out none of its records and reading stops there (a chunk
//! written with a CRC of 0, "none", and records outside chunks have no CRC
//! to check: bsmc writes every chunk's). The crate's record parser also reserves a string's stated length
//! (up to 4 GiB) before reading it, so each record's strings and maps are
//! first checked to lie inside the record (`fits`).

use mcap::records::{op, Record};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

/// The longest record (and a chunk's longest decompressed content) read
/// from a file of `file_len` bytes: 64 MiB plus 16 times the file, and
/// never more than 256 MiB. A longer one is a damaged length; the bound is
/// what keeps a flipped bit from reserving memory the machine does not have
/// (the reader zero-fills a chunk's stated size before it decompresses;
/// bsmc's own chunks are 64 KiB by default, compressed about 2:1).
pub fn record_length_limit(file_len: usize) -> usize {
    (64usize << 20)
        .saturating_add(file_len.saturating_mul(16))
        .min(256 << 20)
}

/// Why a scan stopped before the file's footer, or `None` at a footer.
pub type Tail = Option<String>;

/// Reads the MCAP bytes `bytes` (starting with the magic; the end magic
/// may be missing) record by record in file order, chunks unpacked after
/// their CRC is checked, handing each header, schema, channel, message and
/// metadata record to `f` (indexes, statistics, attachments and unknown
/// records are passed over); the footer ends the scan.
/// Returns `Ok(None)` at a footer, `Ok(Some(why))` when reading stopped at a
/// truncated or damaged record (every record before it was handed on), or
/// the first error of `f`.
pub fn scan_records<E>(
    bytes: &[u8],
    mut f: impl FnMut(Record<'_>) -> Result<(), E>,
) -> Result<Tail, E> {
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_end_magic(true)
            .with_prevalidate_chunk_crcs(true)
            .with_record_length_limit(record_length_limit(bytes.len())),
    );
    let mut rest = bytes;
    while let Some(event) = reader.next_event() {
        match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                let len = rest.len().min(need);
                reader.insert(len).copy_from_slice(&rest[..len]);
                reader.notify_read(len);
                rest = &rest[len..];
            }
            Ok(LinearReadEvent::Record { data, opcode }) => {
                match fits(opcode, data) {
                    Some(true) => {}
                    Some(false) => {
                        return Ok(Some(format!(
                            "stopped at a corrupt record (opcode {opcode:#04x}): \
                             a length runs past its end"
                        )))
                    }
                    None => continue,
                }
                match mcap::parse_record(opcode, data) {
                    Ok(Record::Footer(_)) => return Ok(None),
                    Ok(record) => f(record)?,
                    Err(e) => return Ok(Some(damaged(&e))),
                }
            }
            Err(e) => return Ok(Some(damaged(&e))),
        }
    }
    Ok(Some("the file ends without a footer".into()))
}

/// Whether the strings and string maps of record `opcode` lie inside its
/// `body` (layouts from the MCAP specification), or `None` for a record
/// the scan passes over.
fn fits(opcode: u8, body: &[u8]) -> Option<bool> {
    let mut f = Fields { body, at: 0 };
    Some(match opcode {
        op::HEADER => f.string() && f.string(),
        op::SCHEMA => f.skip(2) && f.string() && f.string(),
        op::CHANNEL => f.skip(4) && f.string() && f.string() && f.map(),
        op::METADATA => f.string() && f.map(),
        op::FOOTER | op::MESSAGE => true,
        _ => return None,
    })
}

/// A cursor over a record's fields that only checks lengths.
struct Fields<'a> {
    body: &'a [u8],
    at: usize,
}

impl Fields<'_> {
    fn skip(&mut self, n: usize) -> bool {
        match self.at.checked_add(n) {
            Some(end) if end <= self.body.len() => {
                self.at = end;
                true
            }
            _ => false,
        }
    }
    fn u32(&mut self) -> Option<usize> {
        let b = self.body.get(self.at..self.at.checked_add(4)?)?;
        self.at += 4;
        Some(u32::from_le_bytes(b.try_into().ok()?) as usize)
    }
    /// A `u32` length and that many bytes.
    fn string(&mut self) -> bool {
        self.u32().is_some_and(|n| self.skip(n))
    }
    /// A `u32` byte length and key-value strings filling exactly that.
    fn map(&mut self) -> bool {
        let Some(end) = self.u32().and_then(|n| self.at.checked_add(n)) else {
            return false;
        };
        if end > self.body.len() {
            return false;
        }
        let body = self.body;
        let mut inner = Fields {
            body: &body[..end],
            at: self.at,
        };
        while inner.at < end {
            if !(inner.string() && inner.string()) {
                return false;
            }
        }
        self.at = end;
        true
    }
}

fn damaged(e: &mcap::McapError) -> String {
    format!("stopped at a truncated or corrupt record: {e}")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn log(chunk: u64) -> Vec<u8> {
        let mut w = mcap::WriteOptions::new()
            .chunk_size(Some(chunk))
            .compression(None)
            .create(std::io::Cursor::new(Vec::new()))
            .unwrap();
        let ch = w.add_channel(0, "/t", "raw", &Default::default()).unwrap();
        for i in 0..200u32 {
            let header = mcap::records::MessageHeader {
                channel_id: ch,
                sequence: i,
                log_time: u64::from(i),
                publish_time: u64::from(i),
            };
            w.write_to_known_channel(&header, &[7u8; 40]).unwrap();
        }
        w.finish().unwrap();
        w.into_inner().into_inner()
    }

    fn messages(bytes: &[u8]) -> (usize, Tail) {
        let mut n = 0;
        let tail = scan_records::<()>(bytes, |r| {
            n += usize::from(matches!(r, Record::Message { .. }));
            Ok(())
        })
        .unwrap();
        (n, tail)
    }

    #[test]
    fn a_whole_file_reads_to_its_footer() {
        assert_eq!(messages(&log(1024)), (200, None));
    }

    #[test]
    fn a_cut_file_gives_back_the_chunks_before_the_cut() {
        let bytes = log(1024);
        let (n, tail) = messages(&bytes[..bytes.len() / 2]);
        assert!(n > 0 && n < 200, "{n}");
        assert!(tail.is_some());
    }

    #[test]
    fn a_damaged_chunk_stops_the_scan_before_its_records() {
        let mut bytes = log(1 << 20); // one chunk
        let (whole, _) = messages(&bytes);
        assert_eq!(whole, 200);
        // a byte in the middle of the one chunk's messages
        let at = bytes.len() / 3;
        bytes[at] ^= 0x10;
        let (n, tail) = messages(&bytes);
        assert_eq!(n, 0, "a record of a chunk whose CRC fails was handed on");
        assert!(tail.unwrap().contains("corrupt"));
    }

    #[test]
    fn strings_and_maps_must_lie_inside_their_record() {
        let string = |s: &[u8]| [&(s.len() as u32).to_le_bytes()[..], s].concat();
        let map = [string(b"k"), string(b"v")].concat();
        let md = [
            string(b"name"),
            (map.len() as u32).to_le_bytes().to_vec(),
            map,
        ]
        .concat();
        assert_eq!(fits(op::METADATA, &md), Some(true));
        for cut in 0..md.len() {
            assert_eq!(fits(op::METADATA, &md[..cut]), Some(false), "{cut}");
        }
        let mut long = md.clone();
        long[0] = 0x30; // the name's length
        assert_eq!(fits(op::METADATA, &long), Some(false));
        let mut long = md.clone();
        long[8 + 4] = 0x7f; // the map's first key's length
        assert_eq!(fits(op::METADATA, &long), Some(false));
        assert_eq!(fits(op::STATISTICS, &md), None);
    }

    #[test]
    fn a_huge_record_length_is_refused_not_reserved() {
        let mut bytes = log(1 << 20);
        // the chunk record's length (after the magic 8 and the header record)
        let header_len = u64::from_le_bytes(bytes[9..17].try_into().unwrap()) as usize;
        let chunk_len_at = 8 + 1 + 8 + header_len + 1;
        bytes[chunk_len_at..chunk_len_at + 8].copy_from_slice(&(u64::MAX / 3).to_le_bytes());
        let (n, tail) = messages(&bytes);
        assert_eq!(n, 0);
        assert!(tail.is_some());
    }
}
