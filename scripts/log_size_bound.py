"""How small a lossless log of a run can get: why issue 19's size bound is out of reach.

Issue 19 asks for the default 20 s log (`bsmc run -s paper-sim --mcap`) to be
at most half the size of its zstd JSON log at the time (3.7 MB), i.e. at most
1.85 MB, while every message must equal the `--csv` columns (the same
doubles, bit for bit) and the file must open in Foxglove. This script takes
a real log of that run and measures how small such a file gets at best in
the layouts and codecs tried:

1. **The values.** Every double the messages carry (one column per topic
   and field, in step order), nothing else: no index, message header, field
   tag or time stamp. Compressed with the codec MCAP chunks use (zstd; lz4
   is the other, and weaker) at the writer's level (-3, zstd's third fast level) and at level 19, both
   as rows (a step's values together, as messages hold them) and as columns
   (a field's values together). Then the best of several column layouts that
   suit such signals (as they are, XOR with the previous value, XOR with a
   linear prediction from the two before, each with and without byte
   planes) through `xz -9e` and `zstd -19`: what a codec outside MCAP could
   reach. Exact copies and constant fields cost next to nothing in these
   codecs; a coder that recomputed the fields derived from others (such as
   `w1 = y - y_d`, bit for bit) could leave those out (w1 is one of the 34
   columns).
2. **The message indexes.** Foxglove reads a file with a summary through
   its indexed reader (`@mcap/core` `McapIndexedReader`), whose
   `ChunkCursor` throws on a chunk that holds messages but no message
   indexes ("Encountered a chunk index without message indexes and non-zero
   start and end times"). A message index costs 16 bytes a message (log time
   and offset), written uncompressed after each chunk. Taken from the
   default (zstd) log's own Message Index records. (A file without a
   summary, so without chunk indexes, opens too: Foxglove then reads it
   whole, unindexed, as a stream.)

For comparison it also estimates what the same five channels would take with
every double written as a 32-bit float (lossy, so not equal to the CSV):
the messages re-encoded with `float` fields, in the writer's 64 KiB chunks
at its zstd level, plus the same indexes.

Run by `scripts/bench.sh` (the `logsize` part), which writes BENCHMARKS.md:
    python scripts/log_size_bound.py --log LOG.mcap --uncompressed LOG-none.mcap \
        --json-log LOG-json.mcap --out log-size-bound.json
"""

import argparse
import json
import lzma
import math
import struct
import sys
import time

import zstandard
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

CHUNK_OPCODE = 0x06
MESSAGE_INDEX_OPCODE = 0x07
# the issue's baseline: the 20 s zstd JSON log when it was filed
ISSUE_BASELINE_BYTES = 3.7e6
CHUNK_BYTES = 64 * 1024  # bsmc-log's default (DEFAULT_CHUNK_SIZE_BYTES)
WRITER_ZSTD_LEVEL = -3  # bsmc-log's default (LogOptions::compression_level)


def top_level_records(data):
    """(opcode, length) of every record of an MCAP file, chunks not opened."""
    i = 8  # magic
    while i + 9 <= len(data):
        op = data[i]
        (n,) = struct.unpack_from("<Q", data, i + 1)
        yield op, 9 + n
        i += 9 + n
        if op == 0x02:  # footer
            break


def record_bytes(path):
    """The bytes of a file's Message Index records, of its Chunk records,
    and of the whole file."""
    with open(path, "rb") as f:
        data = f.read()
    records = list(top_level_records(data))
    index = sum(n for op, n in records if op == MESSAGE_INDEX_OPCODE)
    chunks = sum(n for op, n in records if op == CHUNK_OPCODE)
    return index, chunks, len(data)


def columns(path):
    """{(topic, field path): [double, ...]} in log-time order, and the raw
    messages (channel id, sequence, log time, publish time, bytes). Only
    doubles (the fault flags, bools, are left out); an optional field that
    some messages lack is 0.0 in those (none does in a run of the link)."""
    per_topic = {}
    raw = []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            row = {}

            def walk(msg, prefix):
                for fd in msg.DESCRIPTOR.fields:
                    if fd.message_type is not None:
                        walk(getattr(msg, fd.name), prefix + fd.name + ".")
                    elif fd.type == fd.TYPE_DOUBLE and (
                        not fd.has_presence or msg.HasField(fd.name)
                    ):
                        row[prefix + fd.name] = getattr(msg, fd.name)

            walk(decoded, "")
            per_topic.setdefault(channel.topic, []).append(row)
            raw.append(
                (channel.id, message.sequence, message.log_time, message.publish_time, message.data)
            )
    cols = {}
    for topic, rows in per_topic.items():
        for key in sorted({k for r in rows for k in r}):
            cols[(topic, key)] = [r.get(key, 0.0) for r in rows]
    return cols, raw


def bits(x):
    return struct.unpack("<Q", struct.pack("<d", x))[0]


def layouts(cols):
    """Each lossless layout's name and its byte streams (one a column)."""
    plain, xor_prev, xor_lin = [], [], []
    for values in cols.values():
        b = [bits(v) for v in values]
        plain.append(b)
        xor_prev.append([b[0]] + [b[i] ^ b[i - 1] for i in range(1, len(b))])
        lin = b[:2]
        for i in range(2, len(values)):
            p = 2.0 * values[i - 1] - values[i - 2]
            lin.append(b[i] ^ (bits(p) if math.isfinite(p) else 0))
        xor_lin.append(lin)

    def rows(cs):
        return b"".join(struct.pack(f"<{len(c)}Q", *c) for c in cs)

    def planes(cs):
        out = bytearray()
        for c in cs:
            raw = struct.pack(f"<{len(c)}Q", *c)
            for k in range(8):
                out += raw[k::8]
        return bytes(out)

    for name, cs in (("plain", plain), ("xor-previous", xor_prev), ("xor-linear", xor_lin)):
        yield name, rows(cs)
        yield name + "+byte-planes", planes(cs)


def best_lossless(cols):
    best = None
    zc = zstandard.ZstdCompressor(level=19)
    for name, data in layouts(cols):
        for codec, n in (
            ("xz -9e", len(lzma.compress(data, preset=9 | lzma.PRESET_EXTREME))),
            ("zstd -19", len(zc.compress(data))),
        ):
            if best is None or n < best[0]:
                best = (n, f"{name}, {codec}")
    return best


def zstd_layouts(cols):
    """The doubles alone as rows and as columns, through zstd at the
    writer's level and at 19: {(layout, level): (bytes, seconds)}. Each as
    one stream, which compresses at least as well as the writer's 64 KiB
    chunks."""
    cs = list(cols.values())
    steps = len(cs[0])
    if any(len(c) != steps for c in cs):
        raise ValueError("the channels have different numbers of messages")
    rows = b"".join(struct.pack(f"<{len(cs)}d", *(c[i] for c in cs)) for i in range(steps))
    columns = b"".join(struct.pack(f"<{steps}d", *c) for c in cs)
    out = {}
    for layout, data in (("rows", rows), ("columns", columns)):
        for level in (WRITER_ZSTD_LEVEL, 19):
            t = time.perf_counter()
            n = len(zstandard.ZstdCompressor(level=level).compress(data))
            out[(layout, level)] = (n, time.perf_counter() - t)
    return out


def to_float(data):
    """A protobuf message with every double (wire type 1) rewritten as a
    float (wire type 5), nested messages included."""
    out = bytearray()
    i = 0
    while i < len(data):
        key, i = varint(data, i)
        number, wire = key >> 3, key & 7
        if wire == 1:
            (v,) = struct.unpack_from("<d", data, i)
            i += 8
            out += put_varint(number << 3 | 5) + struct.pack("<f", v)
        elif wire == 0:
            v, i = varint(data, i)
            out += put_varint(key) + put_varint(v)
        elif wire == 2:
            n, i = varint(data, i)
            inner = to_float(data[i : i + n])
            i += n
            out += put_varint(key) + put_varint(len(inner)) + inner
        else:
            raise ValueError(f"unexpected wire type {wire}")
    return bytes(out)


def varint(data, i):
    v = shift = 0
    while True:
        b = data[i]
        i += 1
        v |= (b & 0x7F) << shift
        shift += 7
        if b < 0x80:
            return v, i


def put_varint(v):
    out = bytearray()
    while v >= 0x80:
        out.append(v & 0x7F | 0x80)
        v >>= 7
    out.append(v)
    return bytes(out)


def f32_chunks(raw):
    """The compressed chunk bytes of the messages written as floats."""
    zc = zstandard.ZstdCompressor(level=WRITER_ZSTD_LEVEL)
    total, buf = 0, bytearray()
    for channel, seq, log_time, publish_time, data in raw:
        body = struct.pack("<HIQQ", channel, seq, log_time, publish_time) + to_float(data)
        buf += bytes([0x05]) + struct.pack("<Q", len(body)) + body
        if len(buf) >= CHUNK_BYTES:
            total += len(zc.compress(bytes(buf)))
            buf = bytearray()
    if buf:
        total += len(zc.compress(bytes(buf)))
    return total


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--log", required=True, help="the default log (protobuf, zstd)")
    ap.add_argument("--uncompressed", required=True, help="the same run, --mcap-compression none")
    ap.add_argument("--json-log", required=True, help="the same run, --log-encoding json (zstd)")
    ap.add_argument("--out", required=True, help="where to write the JSON result")
    a = ap.parse_args()

    index, chunks, log_bytes = record_bytes(a.log)
    _, _, json_bytes = record_bytes(a.json_log)
    cols, raw = columns(a.uncompressed)
    n_values = sum(len(c) for c in cols.values())
    values, best_layout = best_lossless(cols)
    floor = index + values
    bound = 0.5 * ISSUE_BASELINE_BYTES
    z = zstd_layouts(cols)
    f32 = f32_chunks(raw) + index
    result = {
        "messages": len(raw),
        "columns": len(cols),
        "doubles": n_values,
        "log_bytes": log_bytes,
        "json_log_bytes": json_bytes,
        "message_index_bytes": index,
        "chunk_bytes": chunks,
        "values_best_bytes": values,
        "values_best_layout": best_layout,
        "floor_bytes": floor,
        "issue_baseline_bytes": ISSUE_BASELINE_BYTES,
        "issue_bound_bytes": bound,
        "floor_over_bound": floor / bound,
        "values_zstd": [
            {"layout": layout, "level": level, "bytes": n, "secs": secs}
            for (layout, level), (n, secs) in z.items()
        ],
        "f32_estimate_bytes": f32,
        "writer_zstd_level": WRITER_ZSTD_LEVEL,
        "writer_chunk_bytes": CHUNK_BYTES,
    }
    with open(a.out, "w") as f:
        json.dump(result, f, indent=1)
    print(
        f"{len(raw)} messages, {len(cols)} columns of doubles ({n_values} values)\n"
        f"message indexes: {index / 1e6:.3f} MB; the values at best: {values / 1e6:.3f} MB ({best_layout})\n"
        f"the bound: {bound / 1e6:.3f} MB; the log itself: {log_bytes / 1e6:.3f} MB\n"
        + "".join(
            f"the values alone as {layout}, zstd level {level}: {n / 1e6:.3f} MB in {secs * 1e3:.0f} ms\n"
            for (layout, level), (n, secs) in z.items()
        )
        + f"message indexes + the values through xz: {floor / 1e6:.3f} MB\n"
        f"the same channels in f32 (lossy, an estimate): {f32 / 1e6:.3f} MB"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
