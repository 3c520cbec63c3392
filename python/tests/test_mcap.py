"""Run.to_mcap writes the bsmc-log format, readable with the `mcap` package."""

from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path
from typing import Any, Dict, List, Tuple

import numpy as np
import pytest

import bsmc

TOPICS = {"/bsmc/reference", "/bsmc/measurement", "/bsmc/control", "/bsmc/estimates",
          "/bsmc/plant"}


def read_decoded(path: Path) -> Tuple[Any, Dict[str, List[Tuple[int, Any]]],
                                      Dict[str, Dict[str, str]]]:
    """The summary, every message by topic as (log time, decoded message) in
    file order, and the metadata, read with the official `mcap` reader: a
    protobuf message through `mcap-protobuf-support`'s decoder (a generated
    message object), a JSON one with `json.loads` (a dict)."""
    reader_mod = pytest.importorskip("mcap.reader")
    decoder = pytest.importorskip("mcap_protobuf.decoder")
    by_topic: Dict[str, List[Tuple[int, Any]]] = {}
    factory = decoder.DecoderFactory()
    with open(path, "rb") as f:
        reader = reader_mod.make_reader(f)
        summary = reader.get_summary()
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if channel.message_encoding == "json":
                decoded = json.loads(message.data)
            else:
                decoded = factory.decoder_for(channel.message_encoding, schema)(message.data)
            by_topic.setdefault(channel.topic, []).append((message.log_time, decoded))
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        assert reader.get_header().profile == "bsmc.v1"
    return summary, by_topic, meta


def field(message: Any, path: str) -> Any:
    """A (dotted) field of a decoded message, protobuf object or JSON dict."""
    for p in path.split("."):
        message = message[p] if isinstance(message, dict) else getattr(message, p)
    return message


def has(message: Any, name: str) -> bool:
    return name in message if isinstance(message, dict) else message.HasField(name)


# Where each run column is in the log (as tests/mcap_round_trip.rs has it).
FIELDS = {
    "y": ("/bsmc/measurement", "y"), "y_d": ("/bsmc/reference", "y_d"),
    "e": ("/bsmc/control", "w1"), "voltage": ("/bsmc/control", "voltage"),
    "v_d": ("/bsmc/control", "v_desired"), "v_unsat": ("/bsmc/control", "v_unsaturated"),
    "w2": ("/bsmc/control", "w2"), "s": ("/bsmc/control", "s"),
    "friction_hat": ("/bsmc/control", "friction_hat"),
    "term_fwnn": ("/bsmc/control", "terms.fwnn"),
    "term_deadzone": ("/bsmc/control", "terms.deadzone"),
    "saturated": ("/bsmc/control", "faults.saturated"),
    "x1_hat": ("/bsmc/estimates", "x1_hat"), "x2_hat": ("/bsmc/estimates", "x2_hat"),
    "theta2_norm": ("/bsmc/estimates", "theta2_norm"),
    "mr": ("/bsmc/estimates", "deadzone.mr"), "sigma0": ("/bsmc/estimates", "friction.sigma0"),
    "z_hat": ("/bsmc/estimates", "friction.z"),
    "q": ("/bsmc/plant", "q"), "v": ("/bsmc/plant", "v"), "z": ("/bsmc/plant", "z"),
    "friction": ("/bsmc/plant", "friction"), "d_v": ("/bsmc/plant", "d_v"),
    "v_dist": ("/bsmc/plant", "v_dist"),
}


@pytest.mark.parametrize("encoding", ["protobuf", "json"])
def test_to_mcap_round_trip(tmp_path: Path, encoding: str) -> None:
    run = bsmc.simulate("paper-sim-disturbed", "bsdfc", t_end=6.0,
                        overrides={"gains.c1": 30.0})
    path = tmp_path / "run.mcap"
    if encoding == "protobuf":
        run.to_mcap(path)  # the default
    else:
        run.to_mcap(path, encoding="json")
    summary, by_topic, meta = read_decoded(path)
    assert summary is not None
    assert {c.topic for c in summary.channels.values()} == TOPICS
    for c in summary.channels.values():
        schema = summary.schemas[c.schema_id]
        assert c.message_encoding == encoding
        assert schema.encoding == ("protobuf" if encoding == "protobuf" else "jsonschema")
        assert schema.name == "bsmc." + c.topic.split("/")[-1].capitalize()
    n = run.metrics["steps"]
    assert summary.statistics.message_count == 5 * n
    assert set(by_topic) == TOPICS and all(len(v) == n for v in by_topic.values())
    start = int(meta["bsmc.run"]["log_start_ns"])
    assert meta["bsmc.run"]["encoding"] == encoding
    # the log's clock starts at the wall-clock time of the write
    assert abs(start / 1e9 - time.time()) < 600
    for msgs in by_topic.values():
        assert [t - start for t, _ in msgs] == [round(t * 1e9) for t in run.t]
    # every message, in order, equals the run's columns, exactly
    for column, (topic, path_) in FIELDS.items():
        got = [field(m, path_) for _, m in by_topic[topic]]
        want = getattr(run, column)
        if column == "saturated":
            want = want.astype(bool)
        assert np.array_equal(np.asarray(got, dtype=float), want.astype(float)), column
    p = bsmc.Plant("paper-sim-disturbed")
    reference = [m for _, m in by_topic["/bsmc/reference"]]
    assert [field(m, "y_d_dot") for m in reference[:50]] == \
        [p.reference_at(t)[1] for t in run.t[:50]]
    # the recording has no theta1_norm: absent (a proto3 optional, or no key)
    assert not has(by_topic["/bsmc/estimates"][0][1], "theta1_norm")
    assert {"bsmc.run", "bsmc.config", "bsmc.summary"} <= set(meta)
    assert meta["bsmc.run"]["scenario"] == "paper-sim-disturbed"
    assert meta["bsmc.run"]["preset"] == "bsdfc"
    assert json.loads(meta["bsmc.summary"]["metrics"]) == run.metrics
    with pytest.raises(ValueError, match="encoding"):
        run.to_mcap(tmp_path / "bad.mcap", encoding="xml")


def test_non_finite_values_survive_the_protobuf_log(tmp_path: Path) -> None:
    """A dropped-out encoder sample (NaN) is a NaN double in protobuf."""
    run = bsmc.simulate("paper-sim", "bsdfc", t_end=0.2)
    cols = run.to_dict()
    cols["y"] = cols["y"].copy()
    cols["y"][10] = float("nan")
    cols["q"] = cols["q"].copy()
    cols["q"][11] = float("inf")
    bsmc.Run(run.metrics, cols, run.spec).to_mcap(tmp_path / "nan.mcap")
    _summary, by_topic, _meta = read_decoded(tmp_path / "nan.mcap")
    assert np.isnan(by_topic["/bsmc/measurement"][10][1].y)
    assert by_topic["/bsmc/plant"][11][1].q == float("inf")
    assert by_topic["/bsmc/measurement"][9][1].y == run.y[9]


def test_to_mcap_needs_a_recording(tmp_path: Path) -> None:
    (run,) = bsmc.sweep([bsmc.RunSpec(t_end=0.1)])
    with pytest.raises(bsmc.BsmcError, match="record"):
        run.to_mcap(tmp_path / "x.mcap")
    with pytest.raises(bsmc.BsmcError, match="spec"):
        bsmc.Run(run.metrics, bsmc.simulate("paper-sim", t_end=0.1).to_dict()).to_mcap(
            tmp_path / "y.mcap")


def test_to_mcap_start_secs(tmp_path: Path) -> None:
    reader_mod = pytest.importorskip("mcap.reader")
    run = bsmc.simulate("paper-sim", t_end=0.1)
    run.to_mcap(tmp_path / "zero.mcap", start_secs=0)
    msgs, meta = read_all(tmp_path / "zero.mcap")
    assert meta["bsmc.run"]["log_start_ns"] == "0"
    assert sorted({t for _topic, t, _seq, _data in msgs}) == [round(t * 1e9) for t in run.t]
    with open(tmp_path / "zero.mcap", "rb") as f:
        assert reader_mod.make_reader(f).get_header().profile == "bsmc.v1"
    for bad in (-1.0, float("nan"), 2e10):
        with pytest.raises(ValueError, match="start_secs"):
            run.to_mcap(tmp_path / "bad.mcap", start_secs=bad)


def test_to_mcap_bad_path(tmp_path: Path) -> None:
    run = bsmc.simulate("paper-sim", t_end=0.1)
    with pytest.raises(bsmc.BsmcError):
        run.to_mcap(tmp_path / "no" / "such" / "dir" / "x.mcap")


def read_all(path: Path) -> Tuple[List[Tuple[str, int, int, bytes]], Dict[str, Dict[str, str]]]:
    reader_mod = pytest.importorskip("mcap.reader")
    with open(path, "rb") as f:
        reader = reader_mod.make_reader(f)
        msgs = [(c.topic, m.log_time, m.sequence, m.data)
                for _s, c, m in reader.iter_messages(log_time_order=False)]
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    return msgs, meta


@pytest.mark.parametrize("scenario,preset,t_end", [
    ("paper-sim-disturbed", "bsdfc", 6.0),
    ("paper-experiment", "bc", 1.0),
    ("flexible-joint-disturbed", "bsdfc", 1.0),
    ("motor-link-vertical", "bdfc", 1.0),
    # the baselines (issue 31): their own configuration in bsmc.config
    ("paper-sim", "pid", 1.0),
    ("flexible-joint", "ladrc", 0.5),
])
def test_to_mcap_writes_what_the_cli_writes(tmp_path: Path, scenario: str, preset: str,
                                            t_end: float) -> None:
    exe = os.environ.get("BSMC_BIN")
    if not exe:
        pytest.skip("BSMC_BIN is not set")
    cli_file = tmp_path / "cli.mcap"
    # a fixed log start on both sides: then the files hold the same messages
    subprocess.run([exe, "run", "--scenario", scenario, "--preset", preset, "--t-end",
                    repr(t_end), "--mcap", str(cli_file), "--log-start", "1700000000"],
                   check=True, capture_output=True)
    py_file = tmp_path / "py.mcap"
    bsmc.simulate(scenario, preset, t_end=t_end).to_mcap(py_file, start_secs=1700000000)
    cli_msgs, cli_meta = read_all(cli_file)
    py_msgs, py_meta = read_all(py_file)
    assert len(py_msgs) == len(cli_msgs)
    assert py_msgs == cli_msgs
    assert py_meta == cli_meta


def test_a_to_mcap_failing_midway_leaves_the_old_file_intact(tmp_path: Path) -> None:
    """A write that fails part-way through (a NaN instant 50 steps in: not a
    valid log time) raises, and the logger dropped unfinished publishes
    nothing: the old file stays, and no temporary is left."""
    run = bsmc.simulate("paper-sim", "bsdfc", t_end=0.2)
    path = tmp_path / "run.mcap"
    run.to_mcap(path, start_secs=0)
    old = path.read_bytes()
    cols = run.to_dict()
    cols["t"] = cols["t"].copy()
    cols["t"][50] = float("nan")
    broken = bsmc.Run(run.metrics, cols, run.spec)
    with pytest.raises(bsmc.BsmcError, match="not a valid log time"):
        broken.to_mcap(path, start_secs=0)
    assert path.read_bytes() == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap"]


def test_a_failed_to_mcap_leaves_the_old_file_intact(tmp_path: Path) -> None:
    """The file is written to .NAME.partial and renamed into place when
    complete: a write that cannot proceed (here: another writer holds the
    temporary's lock) raises and leaves the old file as it was; a successful
    one (the temporary no longer held: a killed writer's, taken over)
    replaces it and leaves no temporary."""
    run = bsmc.simulate("paper-sim", "bsdfc", t_end=0.2)
    path = tmp_path / "run.mcap"
    run.to_mcap(path, start_secs=0)
    old = path.read_bytes()
    busy = tmp_path / ".run.mcap.partial"
    busy.write_bytes(b"another writer's data")
    longer = bsmc.simulate("paper-sim", "bsdfc", t_end=0.4)
    fcntl = pytest.importorskip("fcntl")

    # a writer holds its temporary's lock (flock, as bsmc's writers do)
    with open(busy, "rb") as held:
        fcntl.flock(held, fcntl.LOCK_EX)
        with pytest.raises(bsmc.BsmcError, match=r"\.run\.mcap\.partial is being written"):
            longer.to_mcap(path, start_secs=0)
    assert path.read_bytes() == old
    assert busy.read_bytes() == b"another writer's data"
    # unlocked, it was a killed writer's: taken over
    longer.to_mcap(path, start_secs=0)
    assert path.read_bytes() != old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap"]
