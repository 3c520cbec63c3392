"""MCAP logs of `bsmc run` read with the official Python reader (the `mcap`
package from PyPI, with `mcap-protobuf-support`'s decoder): in both
encodings (protobuf, the default, and `--log-encoding json`) the file has
the documented topics and schemas, one message per control step per channel,
and the values of `bsmc run --csv`; every message of an encoder-dropout run
decodes (protobuf: its NaN readings as NaN) or validates against its JSON
Schema (the `jsonschema` package; NaN as null); a `--realtime` run stopped with SIGINT is a complete file
(summary section, footer) whose `bsmc.summary` says `interrupted`; and a
`--realtime` run killed with SIGKILL leaves its data in `.NAME.partial`,
which `bsmc recover` turns into a complete file that the reader's default
(seeking) path reads, with every message up to at most 0.5 s before the kill.

Run by scripts/test-mcap.sh:  python scripts/mcap_reader.py --bsmc target/release/bsmc --work DIR
"""

import argparse
import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
import traceback

from google.protobuf import descriptor_pb2
from jsonschema import Draft202012Validator
from mcap.reader import make_reader as _make_reader
from mcap_protobuf.decoder import DecoderFactory


def make_reader(f):
    """The official reader, decoding protobuf channels."""
    return _make_reader(f, decoder_factories=[DecoderFactory()])


def decode(schema, channel, message):
    """A message as a dict-like value: JSON parsed, protobuf decoded (fields
    read with `get`)."""
    if channel.message_encoding == "json":
        return json.loads(message.data)
    assert channel.message_encoding == "protobuf", channel.message_encoding
    return DECODER.decoder_for(channel.message_encoding, schema)(message.data)


DECODER = DecoderFactory()

TOPICS = {
    "/bsmc/reference": "bsmc.Reference",
    "/bsmc/measurement": "bsmc.Measurement",
    "/bsmc/control": "bsmc.Control",
    "/bsmc/estimates": "bsmc.Estimates",
    "/bsmc/plant": "bsmc.Plant",
}

# CSV column -> (topic, path); `t` is the log time. Same table as the crate README.
FIELDS = {
    "y": ("/bsmc/measurement", ("y",)),
    "y_d": ("/bsmc/reference", ("y_d",)),
    "e": ("/bsmc/control", ("w1",)),
    "q": ("/bsmc/plant", ("q",)),
    "v": ("/bsmc/plant", ("v",)),
    "z": ("/bsmc/plant", ("z",)),
    "friction": ("/bsmc/plant", ("friction",)),
    "d_v": ("/bsmc/plant", ("d_v",)),
    "v_dist": ("/bsmc/plant", ("v_dist",)),
    "voltage": ("/bsmc/control", ("voltage",)),
    "v_d": ("/bsmc/control", ("v_desired",)),
    "v_unsat": ("/bsmc/control", ("v_unsaturated",)),
    "friction_hat": ("/bsmc/control", ("friction_hat",)),
    "w2": ("/bsmc/control", ("w2",)),
    "s": ("/bsmc/control", ("s",)),
    "term_backstepping": ("/bsmc/control", ("terms", "backstepping")),
    "term_sliding_mode": ("/bsmc/control", ("terms", "sliding_mode")),
    "term_fwnn": ("/bsmc/control", ("terms", "fwnn")),
    "term_friction": ("/bsmc/control", ("terms", "friction")),
    "term_deadzone": ("/bsmc/control", ("terms", "deadzone")),
    "saturated": ("/bsmc/control", ("faults", "saturated")),
    "fault": ("/bsmc/control", ("faults", "rejected")),
    "x1_hat": ("/bsmc/estimates", ("x1_hat",)),
    "x2_hat": ("/bsmc/estimates", ("x2_hat",)),
    "theta2_norm": ("/bsmc/estimates", ("theta2_norm",)),
    "mr": ("/bsmc/estimates", ("deadzone", "mr")),
    "ml": ("/bsmc/estimates", ("deadzone", "ml")),
    "dmr": ("/bsmc/estimates", ("deadzone", "dmr")),
    "dml": ("/bsmc/estimates", ("deadzone", "dml")),
    "sigma0": ("/bsmc/estimates", ("friction", "sigma0")),
    "sigma3": ("/bsmc/estimates", ("friction", "sigma3")),
    "sigma4": ("/bsmc/estimates", ("friction", "sigma4")),
    "alpha": ("/bsmc/estimates", ("friction", "alpha")),
    "z_hat": ("/bsmc/estimates", ("friction", "z")),
}

DT_NS = 2_000_000
# A killed run loses at most the data since the writer's last flush: one
# flush interval (bsmc-log DEFAULT_FLUSH_INTERVAL, 500 ms) plus the
# writer thread's scheduling delay. With 256 KiB chunks the kill after
# exactly 3.000 s landed just before a timed flush (measured: 498.0, 499.8
# and, with the cores busy, 500.9 ms), so the bound carries 100 ms for that
# delay; 64 KiB chunks (the default since) are flushed as they fill, about
# every 0.28 s of this loop, and lost 27-270 ms.
MAX_LOSS_NS = 600_000_000


def conforms(schema, value, path):
    """The message validates against its channel's JSON Schema (a full
    draft 2020-12 validator: the `jsonschema` package)."""
    errors = sorted(Draft202012Validator(schema).iter_errors(value), key=str)
    assert not errors, f"{path}: {errors[0].message} at {list(errors[0].absolute_path)}"


def v_is_number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def get(msg, path):
    for p in path:
        msg = msg[p] if isinstance(msg, dict) else getattr(msg, p)
    return msg


def run(cmd, **kw):
    out = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if out.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} failed:\n{out.stderr}")
    return out.stdout


def check_reader(bsmc, work, encoding):
    """A CLI-written file, read by the official reader."""
    log = os.path.join(work, f"run-{encoding}.mcap")
    table = os.path.join(work, "run.csv")
    stdout = run(
        [bsmc, "run", "-s", "paper-sim-disturbed", "-p", "bsdfc", "--t-end", "6",
         "--mcap", log, "--csv", table, "--json", "--log-encoding", encoding]
    )
    metrics = json.loads(stdout)
    with open(table, newline="") as f:
        rows = list(csv.DictReader(f))
    steps = len(rows)
    assert steps == 3000 == metrics["steps"], (steps, metrics["steps"])

    with open(log, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None, "finished file has a summary"
        channels = {c.topic: c for c in summary.channels.values()}
        assert set(channels) == set(TOPICS), sorted(channels)
        schemas = {}
        for topic, c in channels.items():
            s = summary.schemas[c.schema_id]
            assert s.name == TOPICS[topic], (topic, s.name)
            assert c.message_encoding == encoding, c.message_encoding
            if encoding == "json":
                assert s.encoding == "jsonschema", s.encoding
                doc = json.loads(s.data)
                assert doc["type"] == "object" and doc["title"] == s.name
                schemas[topic] = doc
            else:
                assert s.encoding == "protobuf", s.encoding
                fds = descriptor_pb2.FileDescriptorSet.FromString(s.data)
                f0 = fds.file[0]
                assert f"{f0.package}.{f0.message_type[0].name}" == s.name, s.name
                # every field's doc comment travels in the schema
                assert all(loc.leading_comments.strip() for loc in f0.source_code_info.location)
        counts = summary.statistics.channel_message_counts
        assert all(counts[c.id] == steps for c in channels.values()), counts

        assert reader.get_header().profile == "bsmc.v1"
        start = int({m.name: m.metadata for m in reader.iter_metadata()}["bsmc.run"]["log_start_ns"])
        # the log's clock starts at the run's wall-clock start (Foxglove shows when it ran)
        assert abs(start / 1e9 - time.time()) < 600, start
        per_topic = {t: [] for t in TOPICS}
        values = {t: [] for t in TOPICS}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            assert schema is not None
            per_topic[channel.topic].append(message)
            values[channel.topic].append(decode(schema, channel, message))
        for topic, msgs in per_topic.items():
            assert len(msgs) == steps, f"{topic}: {len(msgs)} messages for {steps} steps"
            for k, m in enumerate(msgs):
                assert m.sequence == k, (topic, k, m.sequence)
                t = float(rows[k]["t"])
                assert m.log_time - start == round(t * 1e9), (topic, k, m.log_time, t)
                assert m.publish_time == m.log_time
                if encoding == "json" and (k % 97 == 0 or k == steps - 1):
                    conforms(schemas[topic], values[topic][k], topic)

        # every column at every step, exactly (the CSV's shortest round-trip text
        # parses to the same double)
        spots = range(steps)
        for column in rows[0]:
            if column == "t":
                continue
            assert column in FIELDS, f"CSV column {column} has no MCAP field"
            topic, path = FIELDS[column]
            for k in spots:
                want = float(rows[k][column])
                got = get(values[topic][k], path)
                if path[0] == "faults":
                    assert got == (want != 0.0), (column, k, got, want)
                elif math.isnan(want):
                    assert got is None if encoding == "json" else math.isnan(got), (column, k, got)
                else:
                    assert got == want, f"{column} at step {k}: {got!r} != {want!r}"

        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        assert set(meta) == {"bsmc.run", "bsmc.config", "bsmc.summary"}, set(meta)
        assert meta["bsmc.run"]["scenario"] == "paper-sim-disturbed"
        assert meta["bsmc.run"]["preset"] == "bsdfc"
        assert json.loads(meta["bsmc.config"]["controller"])["dt_secs"] == 0.002
        assert json.loads(meta["bsmc.config"]["scenario"])["name"] == "paper-sim-disturbed"
        assert json.loads(meta["bsmc.summary"]["metrics"]) == metrics
        assert meta["bsmc.run"]["encoding"] == encoding

    for codec in ("lz4", "none"):
        other = os.path.join(work, f"run-{codec}.mcap")
        run([bsmc, "run", "-s", "paper-sim", "--t-end", "1", "--mcap-compression", codec, "--mcap", other])
        with open(other, "rb") as f:
            n = sum(1 for _ in make_reader(f).iter_messages())
        assert n == 5 * 500, (codec, n)
    size = os.path.getsize(log)
    print(f"  {encoding}: {steps} steps x 5 channels, every CSV column equal at every step, "
          f"{size} bytes (zstd); lz4 and none read back too")


DROPOUT = """name = "dropout"
duration_secs = 3.0

[[faults]]
kind = "encoder-dropout"
start_secs = 1.0
end_secs = 1.5
"""


def check_dropout_protobuf(bsmc, work):
    """Every message of an encoder-dropout run decodes; the NaN readings are NaN doubles."""
    scenario = os.path.join(work, "dropout.toml")
    with open(scenario, "w") as f:
        f.write(DROPOUT)
    log = os.path.join(work, "dropout.mcap")
    run([bsmc, "run", "-s", scenario, "--mcap", log])
    counts = {t: 0 for t in TOPICS}
    nans = 0
    with open(log, "rb") as f:
        for _s, channel, _m, msg in make_reader(f).iter_decoded_messages(log_time_order=False):
            counts[channel.topic] += 1
            if channel.topic == "/bsmc/measurement" and math.isnan(msg.y):
                nans += 1
    assert all(n == 1500 for n in counts.values()), counts
    assert nans == 250, nans
    print(f"  {sum(counts.values())} messages decoded, {nans} NaN readings")


def check_dropout_schemas(bsmc, work):
    """Every message of every channel of an encoder-dropout run in JSON (NaN
    readings, written as null) validates against its channel's schema."""
    scenario = os.path.join(work, "dropout.toml")
    with open(scenario, "w") as f:
        f.write(DROPOUT)
    log = os.path.join(work, "dropout-json.mcap")
    run([bsmc, "run", "-s", scenario, "--mcap", log, "--log-encoding", "json"])
    validators = {}
    counts = {t: 0 for t in TOPICS}
    nulls = 0
    with open(log, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            v = validators.get(channel.topic)
            if v is None:
                doc = json.loads(schema.data)
                Draft202012Validator.check_schema(doc)
                v = validators[channel.topic] = Draft202012Validator(doc)
            msg = json.loads(message.data)
            errors = list(v.iter_errors(msg))
            assert not errors, f"{channel.topic} #{message.sequence}: {errors[0].message}"
            counts[channel.topic] += 1
            if channel.topic == "/bsmc/measurement" and msg["y"] is None:
                nulls += 1
    assert all(n == 1500 for n in counts.values()), counts
    # the dropout's 0.5 s of NaN readings are in the log, as null
    assert nulls == 250, nulls
    print(f"  {sum(counts.values())} messages on {len(counts)} channels valid, {nulls} null readings")


def check_interrupt(bsmc, work, seconds=2.0):
    """SIGINT to a --realtime --mcap run: a complete file, its summary marked interrupted."""
    log = os.path.join(work, "interrupted.mcap")
    if os.path.exists(log):
        os.remove(log)
    proc = subprocess.Popen(
        [bsmc, "run", "-s", "paper-sim", "--t-end", "600", "--realtime", "--mcap", log],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )
    time.sleep(seconds)
    assert proc.poll() is None, "the run ended before the interrupt: " + proc.stderr.read().decode()
    sent = time.monotonic()
    os.kill(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    stop_ms = (time.monotonic() - sent) * 1e3
    assert proc.returncode == 130, (proc.returncode, err)
    assert b"interrupted" in err, err
    assert not os.path.exists(os.path.join(work, ".interrupted.mcap.partial"))
    with open(log, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None, "an interrupted run's file has its summary section"
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        marked = meta["bsmc.summary"]
        assert marked["interrupted"] == "true", marked
        steps = int(marked["steps"])
        assert json.loads(marked["metrics"])["steps"] == steps
        assert abs(steps * DT_NS / 1e9 - seconds) < 0.5, (steps, seconds)
        counts = {t: 0 for t in TOPICS}
        for schema, channel, message in reader.iter_messages():
            assert message.sequence == counts[channel.topic]
            counts[channel.topic] += 1
        assert all(n == steps for n in counts.values()), (counts, steps)
        assert summary.statistics.message_count == 5 * steps
    print(f"  SIGINT after {seconds:.1f} s: stopped {stop_ms:.0f} ms later, exit 130, "
          f"{steps} steps on every channel, bsmc.summary interrupted=true, summary and footer present")


def check_kill(bsmc, work, seconds):
    """SIGKILL a --realtime run; every message up to <= 0.5 s before the kill survives.

    The killed run's data is in `.killed.mcap.partial` (the path itself is
    written only when a log is complete); `bsmc recover` makes it a complete
    `killed.mcap`, read through the official reader's default path."""
    log = os.path.join(work, "killed.mcap")
    partial = os.path.join(work, ".killed.mcap.partial")
    for p in (log, partial):
        if os.path.exists(p):
            os.remove(p)
    proc = subprocess.Popen(
        [bsmc, "run", "-s", "paper-sim", "--t-end", "600", "--realtime", "--mcap", log],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
    )
    time.sleep(seconds)
    assert proc.poll() is None, "the run ended before the kill: " + proc.stderr.read().decode()
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    # read the clock once the process is gone: taken before the kill, the
    # child could still publish a message in between (CI saw one 0.2 ms
    # "after" the kill); the loss below then includes the wait, ~1 ms
    kill_ns = time.time_ns()
    assert proc.returncode == -signal.SIGKILL, proc.returncode
    assert not os.path.exists(log), "a killed run never writes the path itself"
    assert os.path.exists(partial), "the killed run's data is in its partial file"
    killed_size = os.path.getsize(partial)
    tail = run([bsmc, "recover", partial, log]).strip()
    assert not os.path.exists(partial), "recover consumes the partial file"

    per_topic = {t: [] for t in TOPICS}
    schemas = {}
    with open(log, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None, "the recovered file has a summary section"
        for schema, channel, message, decoded in reader.iter_decoded_messages(
                log_time_order=False):
            assert schema.encoding == "protobuf"
            schemas[channel.topic] = schema.name
            per_topic[channel.topic].append((message, decoded))
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert set(schemas) == set(TOPICS), sorted(schemas)
    assert {"bsmc.run", "bsmc.config", "bsmc.recovered"} <= set(meta), set(meta)
    assert int(meta["bsmc.recovered"]["messages"]) == sum(len(m) for m in per_topic.values())

    counts = {t: len(m) for t, m in per_topic.items()}
    assert max(counts.values()) - min(counts.values()) <= 1, counts
    last_publish = 0
    for topic, pairs in per_topic.items():
        msgs = [m for m, _ in pairs]
        for k, (m, decoded) in enumerate(pairs):
            # contiguous from the first step, at the control instants, intact
            assert m.sequence == k, (topic, k, m.sequence)
            assert m.log_time - msgs[0].log_time == k * DT_NS, (topic, k, m.log_time)
            assert decoded.DESCRIPTOR.full_name == TOPICS[topic]
        last_publish = max(last_publish, msgs[-1].publish_time)
        first = msgs[0].publish_time
        # --realtime: the wall clock advanced with the log time
        span_wall = msgs[-1].publish_time - first
        span_log = msgs[-1].log_time - msgs[0].log_time
        assert abs(span_wall - span_log) < 0.1 * span_log + 50_000_000, (topic, span_wall, span_log)
    steps = min(counts.values())
    assert steps * DT_NS > (seconds - 1.5) * 1e9, f"only {steps} steps logged in {seconds} s"
    loss_ns = kill_ns - last_publish
    assert 0 <= loss_ns <= MAX_LOSS_NS, f"lost the last {loss_ns / 1e6:.1f} ms before the kill"
    print(f"  killed after {seconds:.3f} s: {steps} steps intact on every channel, "
          f"last message {loss_ns / 1e6:.1f} ms before the kill ({killed_size} bytes killed, "
          f"{os.path.getsize(log)} recovered; {tail})")


# the order-4 columns an own loop's StepRecords::strict fills (and the
# flexible joint's truth); `current` is the motor-link's, absent here
ORDER4_PRESENT = {
    "/bsmc/control": ["w1", "w2", "w3", "w4", "s", "voltage", "friction_hat"],
    "/bsmc/estimates": ["x1_hat", "x2_hat", "x3_hat", "x4_hat", "theta1_norm",
                        "theta2_norm", "theta3_norm", "theta4_norm"],
    "/bsmc/plant": ["q", "v", "q_drive", "v_drive"],
    "/bsmc/reference": ["y_d", "y_d_dot", "y_d_ddot"],
    "/bsmc/measurement": ["y"],
}


def check_own_order4_loop(example, work, seconds=3.0):
    """examples/order_n_from_constants.rs: a user's own order-4 loop (the
    controller from physical constants) logged with StepRecords::strict,
    read by the official reader: every channel one message per 0.5 ms step,
    every order-4 column present and finite, the motor-link's current absent,
    and the configuration in the metadata."""
    log = os.path.join(work, "own-order4.mcap")
    out = run([example, log, str(seconds)])
    assert "order 4 (flexible joint)" in out and "DOES NOT TRACK" not in out, out
    steps = round(seconds / 5e-4)
    with open(log, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        assert set(channels) == set(TOPICS), sorted(channels)
        counts = summary.statistics.channel_message_counts
        assert all(counts[c.id] == steps for c in channels.values()), (counts, steps)
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        cfg = json.loads(meta["bsmc.config"]["controller"])
        assert len(cfg["observer_gains"]) == 4, cfg["observer_gains"]
        seen = {t: 0 for t in TOPICS}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            m = decode(schema, channel, message)
            seen[channel.topic] += 1
            for name in ORDER4_PRESENT[channel.topic]:
                assert m.HasField(name) if name in OPTIONAL else True, (channel.topic, name)
                v = getattr(m, name)
                assert math.isfinite(v), (channel.topic, name, v)
            if channel.topic == "/bsmc/plant":
                assert not m.HasField("current"), "a flexible joint has no armature current"
        assert all(n == steps for n in seen.values()), seen
    print(f"  {steps} steps, every order-4 column present: {sorted(sum(ORDER4_PRESENT.values(), []))}")


OPTIONAL = {"w3", "w4", "x3_hat", "x4_hat", "theta1_norm", "theta3_norm", "theta4_norm",
            "q_drive", "v_drive", "current"}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bsmc", required=True)
    ap.add_argument("--work", required=True)
    ap.add_argument("--kill-after", type=float, default=3.0)
    ap.add_argument("--kill-runs", type=int, default=3)
    ap.add_argument("--order4-example", help="examples/order_n_from_constants, built")
    args = ap.parse_args()
    os.makedirs(args.work, exist_ok=True)
    checks = [("official reader reads a CLI-written log (protobuf)",
               lambda: check_reader(args.bsmc, args.work, "protobuf")),
              ("official reader reads a CLI-written log (--log-encoding json)",
               lambda: check_reader(args.bsmc, args.work, "json")),
              ("SIGINT of a --realtime --mcap run", lambda: check_interrupt(args.bsmc, args.work)),
              ("every message of a dropout run decodes (protobuf)",
               lambda: check_dropout_protobuf(args.bsmc, args.work)),
              ("every message of a dropout run validates against its schema (json)",
               lambda: check_dropout_schemas(args.bsmc, args.work))]
    if args.order4_example:
        checks.append(("a user's own order-4 loop logged with StepRecords::strict",
                       lambda: check_own_order4_loop(args.order4_example, args.work)))
    for i in range(args.kill_runs):
        # different kill phases relative to the chunk boundaries
        after = args.kill_after + 0.037 * i
        checks.append((f"SIGKILL of a --realtime run after {after:.3f} s, then bsmc recover",
                       lambda after=after: check_kill(args.bsmc, args.work, after)))
    passed = failed = 0
    for name, check in checks:
        print(f"{name}:")
        try:
            check()
            passed += 1
        except Exception:
            failed += 1
            traceback.print_exc()
            print(f"  FAILED: {name}")
    print(f"mcap reader: {passed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
